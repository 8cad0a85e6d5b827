"""Steady-running equilibria (trim) of the SEL model by Newton's method (optimistix)."""

import equinox as eqx
import jax
import jax.numpy as jnp
import optimistix as optx

from .._errors import ComputationError, check, is_concrete, traced_checks
from .._limits import SPEED_MAX_M_S, check_range, check_roll_rad, check_speed
from .._programs import exported_program
from ..models import ROAD_STATES, Inputs

#: max |f| (the scaled residual, see :func:`trim`) accepted as a converged trim
TRIM_TOL = 1e-7
#: Newton's default relative and absolute step tolerances and step limit (see :func:`trim`)
NEWTON_RTOL, NEWTON_ATOL, NEWTON_MAX_STEPS = 1e-10, 1e-9, 60
#: the states a trim holds (with the distances); the others and the steering and drive
#: torques are its unknowns
GIVEN = ("u", "roll")
#: the travelled distances (cyclic on a flat road): neither held nor solved for
EXCLUDED = ROAD_STATES


class Trim(eqx.Module):
    """A trim point: the reduced state ``y`` (model layout, distances zero), the inputs that
    hold it, and the final residual norm."""

    y: jnp.ndarray
    inputs: Inputs
    residual: jnp.ndarray
    state_names: tuple = eqx.field(static=True)

    def __getitem__(self, name):
        return self.y[self.state_names.index(name)]


def trim_unknowns(model):
    """Names of the trim's unknown states (all but :data:`GIVEN` and the distances)."""
    return tuple(s for s in model.state_names if s not in GIVEN + EXCLUDED)


def initial_guess(model, speed, roll=0.0):
    """Physically informed starting point: tyres compressed by the static loads, wheels
    rolling at V/R, swing arm at the paper's trim angle, yaw rate -g tan(roll)/V (our z is up:
    positive roll is a right turn, a negative yaw rate; see docs/compensator.md)."""
    p = model.params
    y = jnp.zeros(len(model.state_names))

    def put(y, name, v):
        return y.at[model.index(name)].set(v) if name in model.state_names else y

    y = put(y, "u", speed)
    y = put(y, "roll", roll)
    y = put(y, "z", -0.009)
    y = put(y, "swingarm_angle", 0.0794)
    y = put(y, "fork", 0.005)
    rr = p.rear_tyre.rim_radius_m + p.rear_tyre.crown_radius_m - 0.009
    rf = p.front_tyre.rim_radius_m + p.front_tyre.crown_radius_m - 0.008
    y = put(y, "rear_spin_rate", speed / rr)
    y = put(y, "front_spin_rate", speed / rf)
    y = put(y, "yaw_rate", -p.gravity_m_s2 * jnp.tan(roll) / jnp.maximum(speed, 0.5))
    if model.has_tyres and "z" in model.state_names and "pitch" in model.state_names:
        y = _seat_on_tyres(model, y, roll)
    return y


def feedforward_drive_torque(model, speed):
    """Drive torque (N m) that balances aerodynamic drag and rolling resistance at
    ``speed`` (m/s) in straight running: a feed-forward estimate for trim loops."""
    p = model.params
    w = p.total_mass_kg * p.gravity_m_s2
    drag = 0.5 * p.aero.air_density_kg_m3 * p.aero.drag_area_m2 * speed**2 if model.aero else 0.0
    rr = 0.0
    if model.rolling_resistance:
        rr = (p.rear_tyre.rolling_c0 + p.rear_tyre.rolling_c2 * speed**2) * w
    return (drag + rr) * (p.rear_tyre.rim_radius_m + p.rear_tyre.crown_radius_m)


def _seat_on_tyres(model, y, roll):
    """Choose z and pitch so that each tyre is compressed by its static load / stiffness."""
    import jax

    from ._static import static_wheel_loads

    p = model.params
    n = 1.0 / jnp.cos(roll)
    front, rear = static_wheel_loads(p, n)
    target = jnp.stack([rear / p.rear_tyre.radial_stiffness_N_per_m,
                        front / p.front_tyre.radial_stiffness_N_per_m])
    iz, ip = model.index("z"), model.index("pitch")

    def pens(zp):
        yy = y.at[iz].set(zp[0]).at[ip].set(zp[1])
        g = model.wheel_geometry(model.full_coordinates(yy))
        return jnp.stack([g["rear"]["penetration"], g["front"]["penetration"]]) - target

    zp = jnp.zeros(2)
    for _ in range(4):  # the map is nearly linear: a few Newton steps are exact
        zp = zp - jnp.linalg.solve(jax.jacfwd(pens)(zp), pens(zp))
    return y.at[iz].set(zp[0]).at[ip].set(zp[1])


def unknowns_unpacker(y0, idx, inputs):
    """``x -> (y, inputs)``: the trim unknowns (the states at ``idx``, then the steering and
    drive torques) put into the state ``y0`` and ``inputs``."""

    def unpack(x):
        y = y0.at[idx].set(x[:-2])
        inp = eqx.tree_at(lambda i: (i.steer_torque_Nm, i.drive_torque_Nm), inputs,
                          (x[-2], x[-1]))
        return y, inp

    return unpack


def _scaled_residual(model, y, f_rows, rows):
    """max |f| with the tyre-lag rows divided by their relaxation rate: every row is then
    an acceleration (m/s^2, rad/s^2), a rate (rad/s, m/s) or a force/moment mismatch
    steady - lag (N, N m), not a N/s figure inflated by rates of several hundred 1/s."""
    if not model.has_tyres:
        return jnp.max(jnp.abs(f_rows))
    names = [n for n in model.state_names if n not in EXCLUDED]  # the order of `rows`
    lag_rows = jnp.array([names.index(n) for n in ("rear_Fy", "rear_Mz", "front_Fy",
                                                    "front_Mz")])
    scale = jnp.ones(f_rows.shape[0]).at[lag_rows].set(model.lag_rates(y))
    return jax.lax.stop_gradient(jnp.max(jnp.abs(f_rows / scale)))  # a diagnostic


def trim(model, speed, roll=0.0, inputs=None, y_guess=None, rtol=NEWTON_RTOL,
         atol=NEWTON_ATOL, max_steps=NEWTON_MAX_STEPS, check_result=True):
    """Steady running at forward speed ``speed`` (m/s) and roll angle ``roll`` (rad).

    Solves ``f(y, inputs) = 0`` for every reduced state except the distances (speed and roll
    held), with the steering torque and the drive torque as the extra unknowns, the
    actuator displacement ``inputs.da_m`` held. Newton (optimistix, implicit-function
    derivatives), stopping when the step is below ``atol + rtol |x|`` *and* max |f| is
    below ``atol`` (f in state-derivative units: rad/s^2, m/s^2, N/s). The default
    ``atol = 1e-9`` sits just above the round-off floor of f (1e-11 to 3e-9 over the
    Figs 9-11 grid); a smaller one cannot be met and makes Newton run to ``max_steps``.

    ``residual`` (returned): max |f| with the tyre-lag rows divided by their relaxation rate
    (so in m/s^2, rad/s^2, N, N m; see ``_scaled_residual``).

    With ``check_result=False`` no error is raised (the caller inspects ``residual``); the
    compiled program then stays cacheable by JAX's persistent compilation cache.

    ``speed`` must lie in [0, 100] m/s (0: the static equilibrium; below the analysis
    range of 5 m/s for the low-level solver, e.g. the benchmark bicycle at 1-10 m/s),
    ``|roll|`` below 60 deg (``motovg_jax._limits``; checked when the values are concrete).

    Raises:
        ValueError: ``speed`` or ``roll`` outside that range (concrete values).
        ComputationError (a ValueError): not converged, for concrete inputs.
        ValueError (eqx.error_if under jit): "trim did not converge at speed ..., roll ...,
        final residual ...; try a closer `y_guess` (continuation from a neighbouring trim)".
    """
    if is_concrete(speed, roll):
        check_range("speed", speed, 0.0, SPEED_MAX_M_S, "m/s")
        check_roll_rad(roll)
    inputs = Inputs() if inputs is None else inputs
    names = trim_unknowns(model)
    idx = jnp.array([model.index(n) for n in names])
    rows = jnp.array([i for i, n in enumerate(model.state_names) if n not in EXCLUDED])
    if y_guess is None:
        y0 = initial_guess(model, speed, roll)
    else:
        # continuation: rescale the speed-proportional states of the neighbouring trim
        y0 = jnp.asarray(y_guess)
        ratio = speed / jnp.maximum(y0[model.index("u")], 0.1)
        for name in ("rear_spin_rate", "front_spin_rate", "v"):
            if name in model.state_names:
                y0 = y0.at[model.index(name)].multiply(ratio)
        y0 = y0.at[model.index("yaw_rate")].divide(ratio)
    y0 = y0.at[model.index("u")].set(speed).at[model.index("roll")].set(roll)
    td0 = jnp.where(inputs.drive_torque_Nm == 0, feedforward_drive_torque(model, speed),
                    inputs.drive_torque_Nm)
    x0 = jnp.concatenate([y0[idx], jnp.stack([inputs.steer_torque_Nm * 1.0, td0 * 1.0])])

    unpack = unknowns_unpacker(y0, idx, inputs)

    def residual(x, args):
        y, inp = unpack(x)
        return model.vector_field(0.0, y, inp)[rows]

    sol = optx.root_find(residual, optx.Newton(rtol=rtol, atol=atol), x0,
                         max_steps=max_steps, throw=False)
    y, inp = unpack(sol.value)
    res = _scaled_residual(model, y, residual(sol.value, None), rows)
    if not check_result:
        return Trim(y=y, inputs=inp, residual=res, state_names=model.state_names)
    if is_concrete(res) and not float(res) < TRIM_TOL:
        raise ComputationError(
            f"trim did not converge at speed {float(speed)} m/s, roll {float(roll)} rad "
            f"(max |residual| {float(res):.3g} >= {TRIM_TOL:g} after Newton); try a closer "
            "`y_guess` (continuation from a neighbouring trim: trim_continuation) or check "
            "that the speed and roll angle can be held by the tyres")
    y = check(
        y,
        ~(res < TRIM_TOL),
        f"trim did not converge (max |residual| >= {TRIM_TOL:g} after Newton); try a closer "
        "`y_guess` (continuation from a neighbouring trim) or check that the speed and "
        "roll angle can be held by the tyres",
    )
    return Trim(y=y, inputs=inp, residual=res, state_names=model.state_names)


def trim_continuation(model, speed, roll, inputs=None, n_steps=None, check_result=True):
    """Trim at ``roll`` (rad) by continuation from upright in steps of at most 0.05 rad.

    ``speed`` in [5, 100] m/s, ``|roll|`` < 60 deg (``motovg_jax._limits``); otherwise
    ``ValueError``. A trim that does not converge (``check_result``) raises
    :class:`~motovg_jax._errors.ComputationError` (a ``ValueError``)."""
    import numpy as np

    speed = check_speed(speed)
    roll = check_roll_rad(roll)
    inputs = Inputs() if inputs is None else inputs
    n = int(np.ceil(abs(float(roll)) / 0.05)) if n_steps is None else n_steps
    jt = _JIT_TRIM
    # traced without host callbacks (cacheable): a model check that fails inside Newton
    # makes the residual NaN, reported below
    at = 0.0
    with traced_checks("nan"):
        v = jnp.asarray(speed, dtype=jnp.float64)
        tr = jt(model, v, jnp.array(0.0), inputs, _JIT_GUESS(model, v, jnp.array(0.0)))
        for k in range(1, n + 1):
            if check_result and not float(tr.residual) < TRIM_TOL:
                break  # a failed step: the continuation cannot go on from it
            at = float(roll) * k / n
            tr = jt(model, jnp.asarray(speed, dtype=jnp.float64), jnp.asarray(at), inputs,
                    tr.y)
    res = float(tr.residual)
    if check_result and not res < TRIM_TOL:
        why = ("a model check failed inside Newton (NaN residual)" if np.isnan(res)
               else f"final residual {res:.3g}")
        where = ("" if at == float(roll) else
                 f", at the continuation step to {np.rad2deg(at):.1f} deg")
        raise ComputationError(
            f"trim did not converge at speed {float(speed)} m/s, roll {float(roll)} rad "
            f"({np.rad2deg(float(roll)):.1f} deg){where}: {why}; the tyres may not hold "
            "this condition (try a lower roll angle or speed, or more continuation steps "
            "`n_steps`)")
    return tr


def _trim_program(m, v, r, i, g):
    return trim(m, v, r, i, y_guess=g, check_result=False)


_JIT_TRIM = exported_program(_trim_program)
#: The initial guess as one program (its Newton steps on the tyre seating would otherwise
#: run operation by operation, each traced in every new process).
_JIT_GUESS = exported_program(initial_guess)


def calibrate_free_length_trim(model, speed=75.0, roll=None, da_m=0.015, theta_rad=0.0794,
                               max_iter=8):
    """Rear-unit free length (m) that puts the *full steady-cornering trim* at the paper's
    swing-arm angle (default theta = 0.0794 rad at 75 m/s, 15 deg, da = 15 mm).

    Newton on the free length, with d theta / d free_length from the implicit-function
    derivative of the trim (jax.grad through optimistix). Only the free length is fitted;
    everything else is held out. Returns ``(calibrated_model, info)``.
    """
    import jax
    import numpy as np

    roll = float(np.deg2rad(15.0)) if roll is None else float(roll)
    inputs = Inputs(da_m=da_m)
    tr = trim_continuation(model, speed, roll, inputs)

    @eqx.filter_jit
    def theta_of(L, guess):
        mm = eqx.tree_at(lambda q: q.params.rear_unit.free_length_m, model, L)
        t = trim(mm, jnp.asarray(speed, dtype=jnp.float64), jnp.asarray(roll), inputs,
                 y_guess=guess, check_result=False)
        return t["swingarm_angle"]

    vg = eqx.filter_jit(jax.value_and_grad(theta_of))
    L = model.params.rear_unit.free_length_m
    history = []
    for _ in range(max_iter):
        th, d = vg(L, tr.y)
        history.append((float(L), float(th), float(d)))
        if abs(float(th) - theta_rad) < 1e-12:
            break
        L = L - (th - theta_rad) / d
    else:
        raise ComputationError(
            f"calibrate_free_length_trim: no convergence in {max_iter} Newton steps "
            f"(theta {float(th):.6g} rad, target {theta_rad}); check the trim condition"
        )
    cal = eqx.tree_at(lambda q: q.params.rear_unit.free_length_m, model, L)
    final = trim_continuation(cal, speed, roll, inputs)
    info = {"free_length_m": float(L), "theta_rad": float(final["swingarm_angle"]),
            "dtheta_dfree_length_rad_per_m": history[-1][2], "newton_history": history,
            "speed_m_s": float(speed), "roll_rad": roll, "da_m": float(da_m),
            "trim_residual": float(final.residual)}
    return cal, info
