"""Road-forced nonlinear simulation, controlled vs uncontrolled (paper §IV-B, Figs 12, 13).

How the forcing enters (docs/forced.md): a sinusoidal road height under each wheel as a
function of *that wheel's* travelled distance s (the model's distance states),

    h(s) = 0                                   s < 0
    h(s) = A sin(2 pi s / lambda)              0 <= s <= n lambda
    h(s) = A sin(2 pi n)                       s > n lambda   (held: continuous profile)

with wavelength lambda = 2 pi V / omega so that at the forward speed V it excites omega
(rad/s), n = 2.75 cycles (the paper: 0 to 0.623 s at 27.7 rad/s). The front wheel starts at
s = 0 and the rear wheel at s = -wheelbase (the ground distance between the contacts), so
the rear wheel meets the profile a wheelbase later. After 2.75 cycles the road stays at
A sin(5.5 pi) = -A: a constant height offset, which changes nothing in the dynamics (a
step back to zero would be a 5 mm kerb).

Start: the trim (steady cornering) with the steering and drive torques held at their trim
values and no other controller. Uncontrolled: da held at da0. Controlled: the anti-windup
compensator of Fig. 8 (``control.compensator_*``) in the loop, fed by the simulated yaw
rate, starting from its equilibrium at the trim yaw rate.
"""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from .._errors import traced_checks
from .._programs import exported_program
from ..control import (
    block_at,
    compensator_drive,
    compensator_equilibrium,
    compensator_outputs,
    compensator_vector_field,
    offset_at,
)
from ..forces import rear_suspension
from ._simulate import simulate

N_CYCLES = 2.75


def sine_road(distance_m, args):
    """The forcing profile above; ``args = (amplitude_m, wavelength_m, n_cycles)``."""
    amp, lam, n = args
    s = distance_m
    inside = amp * jnp.sin(2 * jnp.pi * s / lam)
    after = amp * jnp.sin(2 * jnp.pi * n) * jnp.ones_like(s)
    return jnp.where(s < 0, 0.0, jnp.where(s <= n * lam, inside, after))


class _CompensatorLoop(eqx.Module):
    """The Fig. 8 block ``block`` fed with ``weights @ y[idx]`` (control.compensator_drive:
    the paper's yaw rate for K(s), a blend of rates for the blended compensator); a
    scheduled block's parameters read at the simulated state (control.block_at)."""

    block: object
    weights: jnp.ndarray
    idx: tuple = eqx.field(static=True)
    state_names: tuple = eqx.field(static=True)

    def signal(self, y):
        return jnp.dot(self.weights, y[jnp.array(self.idx)])

    def params(self, y):
        return block_at(self.block, self.state_names, y)

    def outputs(self, y, c):
        return compensator_outputs(self.params(y), c, self.signal(y))

    def step(self, y, c, inputs):
        """``(inputs, dc/dt, outputs)`` at the plant state ``y`` and block state ``c``."""
        r = self.signal(y)
        blk = self.params(y)
        out = compensator_outputs(blk, c, r)
        inp = eqx.tree_at(lambda i: (i.da_m, i.da_dot_m_s), inputs,
                          (out.da_m * jnp.ones_like(inputs.da_m),
                           out.da_dot_m_s * jnp.ones_like(inputs.da_dot_m_s)))
        return inp, compensator_vector_field(blk, c, r), out

    def __call__(self, t, y, c, inputs):
        inp, dc, _ = self.step(y, c, inputs)
        return inp, dc


def near_limit(x, limit, rel=0.01, width_rel=0.001):
    """Smooth indicator (0 to 1) of ``|x|`` within ``rel`` of ``limit``:
    sigmoid((|x| - (1 - rel) limit) / (width_rel limit)), |x| smoothed as
    sqrt(x^2 + (width_rel limit)^2); its time integral is :func:`time_near_limit`."""
    w = width_rel * limit
    ax = jnp.sqrt(jnp.asarray(x, dtype=jnp.float64) ** 2 + w * w)
    return jax.nn.sigmoid((ax - (1.0 - rel) * limit) / w)


class _WithLimitTimes(eqx.Module):
    """``loop`` with two quadrature states appended to its block state: the running
    integrals of :func:`near_limit` of the actuator displacement and of the saturated
    velocity command (the times, s, spent within 1 % of each limit), integrated by the
    ODE solver with the run so that they are smooth in the design."""

    loop: _CompensatorLoop
    da_limit_m: jnp.ndarray
    va_limit_m_s: jnp.ndarray

    def outputs(self, y, c):
        return self.loop.outputs(y, c[:-2])

    def params(self, y):
        return self.loop.params(y)

    def __call__(self, t, y, c, inputs):
        inp, dc, out = self.loop.step(y, c[:-2], inputs)
        dq = jnp.stack([near_limit(out.da_m, self.da_limit_m),
                        near_limit(out.va_m_s, self.va_limit_m_s)])
        return inp, jnp.concatenate([dc, dq])


def actuator_limits(comp):
    """``(da_limit_m, va_limit_m_s)`` of a Fig. 8 block (:class:`CompensatorParams`): the
    larger magnitude of each pair of limits."""
    return (jnp.maximum(jnp.abs(comp.da_min_m), jnp.abs(comp.da_max_m)),
            jnp.maximum(jnp.abs(comp.va_min_m_s), jnp.abs(comp.va_max_m_s)))


def wheelbase_on_ground(model, y):
    """Ground distance (m) between the rear and front contact points at state ``y``."""
    g = model.wheel_geometry(model.full_coordinates(y))
    d = g["front"]["point"][:2] - g["rear"]["point"][:2]
    return jnp.sqrt(jnp.sum(d * d))


def forced_simulation(model, trim, comp=None, amplitude_m=0.005, freq_rad_s=27.7,
                      t1_s=5.0, n_save=2001, n_cycles=N_CYCLES, rtol=1e-7, atol=1e-9,
                      max_steps=400_000, throw=True, adjoint=None, constant_step_s=None,
                      limit_times=False):
    """Road-forced run from a trim (module docstring). ``comp=None``: uncontrolled.

    ``model`` is used with its road replaced by :func:`sine_road`. Differentiable with
    respect to ``comp`` (kc, zeta, omega, da0, ...), the amplitude and the model parameters
    (pass ``adjoint=diffrax.ForwardMode()`` for forward mode; ``constant_step_s`` for fixed
    steps, e.g. for finite-difference checks).

    ``comp``: :class:`~motovg_jax.control.CompensatorParams` (K(s), fed with the paper's
    yaw rate ``YAW_RATE_SIGN * yaw_rate``, SEL's z-down axes) or
    :class:`~motovg_jax.control.BlendedCompensator` (the same block fed with its blend of
    rates) or :class:`~motovg_jax.control.ScheduledCompensator` (the block's parameters
    read at the simulated speed and roll; the trim must be at its offset there); the
    plant sees the actuator position da and its true rate da_dot (eq 7's
    damper term), not the saturated velocity command va (they differ at the displacement
    limits; docs/compensator.md).

    Returns a dict of (n_save,) arrays: ``t_s``, every model state by name, and ``da_m``,
    ``va_m_s``, ``da_dot_m_s`` (the actuator displacement, saturated velocity command and
    true rate: da0, 0, 0 when uncontrolled), ``actuator_force_N`` (eq 5 with the dynamic
    forces the actuator carries on the model's actuator path), ``actuator_power_W``
    (Fa x da_dot), ``road_front_m``, ``road_rear_m``; and ``num_steps``.

    ``limit_times=True`` (controlled runs): also ``time_at_da_limit_s`` and
    ``time_at_va_limit_s`` (n_save,), the running time (s) within 1 % of the displacement
    and velocity limits, integrated as two more ODE states (:func:`near_limit`), so that
    their derivatives in the design are those of the continuous-time integral, not of a
    sum over samples.
    """
    import dataclasses

    forced = dataclasses.replace(model, road=sine_road)
    speed = trim["u"]
    lam = 2 * jnp.pi * speed / freq_rad_s
    road_args = (jnp.asarray(amplitude_m, dtype=jnp.float64), lam,
                 jnp.asarray(n_cycles, dtype=jnp.float64))
    y0 = trim.y.at[model.index("rear_distance")].set(-wheelbase_on_ground(model, trim.y))
    y0 = y0.at[model.index("front_distance")].set(0.0)
    ts = jnp.linspace(0.0, t1_s, n_save)
    if comp is None:
        ctl, c0 = None, None
    else:
        block, idx, w = compensator_drive(comp, model.state_names)
        ctl = _CompensatorLoop(block=block, weights=w, idx=idx,
                               state_names=tuple(model.state_names))
        c0 = compensator_equilibrium(ctl.params(trim.y), ctl.signal(trim.y))
        if limit_times:
            ctl = _WithLimitTimes(ctl, *actuator_limits(ctl.params(trim.y)))
            c0 = jnp.concatenate([c0, jnp.zeros(2)])
        trim_inputs = eqx.tree_at(lambda i: i.da_m, trim.inputs,
                                  offset_at(comp, trim["u"], trim["roll"]))
    inputs = trim.inputs if comp is None else trim_inputs
    sim = simulate(forced, y0, t1_s, ts, inputs=inputs, controller=ctl, controller_state0=c0,
                   road_args=road_args, rtol=rtol, atol=atol, max_steps=max_steps,
                   throw=throw, adjoint=adjoint, constant_step_s=constant_step_s)
    n = len(model.state_names)
    out = {"t_s": sim.ts}
    for k, name in enumerate(model.state_names):
        out[name] = sim.ys[:, k]
    if comp is None:
        da = jnp.full_like(sim.ts, trim.inputs.da_m)
        va = dd = jnp.zeros_like(sim.ts)
    else:
        co = jax.vmap(lambda y: ctl.outputs(y[:n], y[n:]))(sim.ys)
        da, va, dd = co.da_m, co.va_m_s, co.da_dot_m_s
        if limit_times:
            out.update(time_at_da_limit_s=sim.ys[:, -2], time_at_va_limit_s=sim.ys[:, -1])
    st = rear_suspension(model.params, out["swingarm_angle"], da, out["swingarm_rate"], dd,
                         model.damper_coupling)
    out.update(da_m=da, va_m_s=va, da_dot_m_s=dd, actuator_force_N=st.actuator_force_N,
               actuator_power_W=st.actuator_force_N * dd,
               road_front_m=sine_road(out["front_distance"], road_args),
               road_rear_m=sine_road(out["rear_distance"], road_args),
               num_steps=sim.num_steps)
    return out


def decay_time(t_s, x, t_start_s, x_ref=None, floor_rel=1e-3):
    """Half-amplitude decay time (s) of an oscillation after ``t_start_s``: a log-linear
    least-squares fit to the magnitudes of its successive extrema (each refined by a
    parabola through the three samples around it), ``x_ref`` (default the last sample)
    removed. Extrema below ``floor_rel`` x the largest are ignored.

    Returns dict(half_time_s, sigma_1_s (decay rate; < 0 means growth), n_peaks, peak_t_s,
    peak_abs). ``half_time_s`` is ln 2 / sigma (inf if not decaying).
    """
    t = np.asarray(t_s, dtype=float)
    e = np.asarray(x, dtype=float)
    e = e - (e[-1] if x_ref is None else x_ref)
    k = np.flatnonzero((t[1:-1] >= t_start_s) & (np.abs(e[1:-1]) >= np.abs(e[:-2]))
                       & (np.abs(e[1:-1]) > np.abs(e[2:]))) + 1
    pt, pa = [], []
    for i in k:
        y0, y1, y2 = np.abs(e[i - 1]), np.abs(e[i]), np.abs(e[i + 1])
        den = y0 - 2 * y1 + y2
        d = 0.5 * (y0 - y2) / den if den != 0 else 0.0
        pt.append(t[i] + d * (t[i + 1] - t[i]))
        pa.append(y1 - 0.25 * (y0 - y2) * d)
    pt, pa = np.array(pt), np.array(pa)
    if pa.size:
        keep = pa >= floor_rel * pa.max()
        pt, pa = pt[keep], pa[keep]
    if pa.size < 3:
        raise ValueError(f"decay_time: only {pa.size} extrema after t = {t_start_s} s above "
                         "the floor; need >= 3 (a longer run or a smaller `floor_rel`)")
    slope, _ = np.polyfit(pt, np.log(pa), 1)
    sigma = -slope
    half = np.log(2.0) / sigma if sigma > 0 else np.inf
    return {"half_time_s": float(half), "sigma_1_s": float(sigma), "n_peaks": int(pa.size),
            "peak_t_s": pt, "peak_abs": pa}


def _window_centres(t, centres_s, width_s, reach):
    """``(c1, c2)`` as floats, checked on concrete times: c1 < c2 and both windows
    (``reach`` widths each side) inside the samples; a one-line error otherwise."""
    c1, c2 = (float(c) for c in centres_s)
    if not isinstance(t, jax.core.Tracer):
        lo, hi = float(t[0]), float(t[-1])
        if not (c2 > c1 and c1 - reach * width_s >= lo and c2 + reach * width_s <= hi):
            raise ValueError(f"`centres_s` {centres_s!r} with `width_s` {width_s!r}: need "
                             f"c1 < c2 and both windows ({reach} widths each side) inside "
                             f"the samples [{lo:g}, {hi:g}] s")
    return c1, c2


def window_decay_rate(t_s, x, centres_s, width_s, x_ref):
    """Envelope decay rate sigma (1/s) of an oscillation ``x`` sampled at ``t_s``, smooth in
    the samples (for gradients): the energies E_i = int w_i(t) (x - x_ref)^2 dt in two
    Gaussian windows w_i of standard deviation ``width_s`` centred at ``centres_s``
    (c1, c2), and sigma = ln(E1 / E2) / (2 (c2 - c1)).

    For x - x_ref = A e^(-sigma t) sin(omega t + phi) this is sigma itself up to the
    oscillating part of sin^2, which a Gaussian window suppresses by
    exp(-2 (omega width)^2) (1e-6 at omega 27.5 rad/s, width 0.1 s) whatever the phase and
    the frequency: the factor exp(2 sigma^2 width^2) the window adds to each energy is the
    same in both and cancels. For a sum of modes it is the energy-weighted rate between
    the windows. Each window must lie inside the samples to 3 ``width_s`` (checked on
    concrete times); the integral is the trapezoidal rule on the samples. The half time
    is ln 2 / sigma.
    """
    t = jnp.asarray(t_s, dtype=jnp.float64)
    c1, c2 = _window_centres(t, centres_s, width_s, 3)
    e2 = (jnp.asarray(x, dtype=jnp.float64) - x_ref) ** 2

    def energy(c):
        return jnp.trapezoid(jnp.exp(-0.5 * ((t - c) / width_s) ** 2) * e2, t)

    return jnp.log(energy(c1) / energy(c2)) / (2.0 * (c2 - c1))


def weave_band_decay_rate(t_s, x, omega_rad_s, centres_s=(1.65, 2.65), width_s=0.25,
                          x_ref=0.0):
    """Decay rate sigma (1/s) of the component of ``x`` at ``omega_rad_s`` (docs/forced.md,
    "The weave's half time in a multi-mode run"): the complex envelope
    Z(c) = int g(t - c) e^(-j omega t) (x - x_ref) dt with g a Gaussian of standard
    deviation ``width_s`` cut at 4 widths, at the two ``centres_s``;
    sigma = ln(|Z(c1)| / |Z(c2)|) / (c2 - c1). For a damped sinusoid at omega the two
    windows see the same shape, so the ratio is exact up to the cut's sidelobe at 2 omega
    (about 3e-4 / (2 omega width)); a component at a distance d omega enters scaled by
    exp(-(d omega width)^2 / 2). Differentiable in the samples and in ``omega_rad_s``.
    Both windows must lie inside the samples (checked on concrete times). The half time
    is ln 2 / sigma.
    """
    t = jnp.asarray(t_s, dtype=jnp.float64)
    c1, c2 = _window_centres(t, centres_s, width_s, 4)
    e = jnp.asarray(x, dtype=jnp.float64) - x_ref
    ph = omega_rad_s * t

    def envelope(c):
        u = (t - c) / width_s
        g = jnp.where(jnp.abs(u) <= 4.0, jnp.exp(-0.5 * u * u), 0.0) * e
        return jnp.hypot(jnp.trapezoid(g * jnp.cos(ph), t), jnp.trapezoid(g * jnp.sin(ph), t))

    return jnp.log(envelope(c1) / envelope(c2)) / (c2 - c1)


def time_near_limit(t_s, x, limit, rel=0.01, width_rel=0.001):
    """Smooth count of the time (s) that ``|x|`` spends within ``rel`` of ``limit`` (what
    :func:`actuator_metrics` counts with a step): the integral of
    sigmoid((|x| - (1 - rel) limit) / (width_rel limit)), |x| smoothed as
    sqrt(x^2 + (width_rel limit)^2). At the limit itself the sigmoid reads
    1 - exp(-rel / width_rel) (1 - 5e-5 at the defaults), so a signal held at the limit
    counts in full. Differentiable in the samples and the limit; a sum over samples,
    whose derivative in a design is only as good as the sampling resolves the crossings
    (:func:`forced_simulation` with ``limit_times=True`` integrates the same indicator in
    the ODE instead)."""
    t = jnp.asarray(t_s, dtype=jnp.float64)
    return jnp.trapezoid(near_limit(x, limit, rel, width_rel), t)


def transient_objectives(model, trim, comp, weave_omega_rad_s, t1_s=3.7, n_save=741,
                         centres_s=(1.65, 2.65), width_s=0.25, **run_kw):
    """The forced run's smooth objectives (docs/forced.md, "Smooth metrics of the
    transient"), differentiable in ``comp``, the model and the trim (pass
    ``adjoint=diffrax.ForwardMode()`` in ``run_kw`` for forward mode): the weave band's
    decay rate (1/s; :func:`weave_band_decay_rate` at ``weave_omega_rad_s``, the design's
    closed-loop weave frequency, about the trim's yaw rate), its half time, and the time
    (s) within 1 % of the displacement and velocity limits (:func:`near_limit` integrated
    in the ODE, ``forced_simulation(..., limit_times=True)``), and the peaks of the
    actuator displacement about zero, its rate, force and power over the samples.
    ``weave_omega_rad_s`` is held (not differentiated): at the component's own frequency
    its envelope is stationary in omega, so the rate's derivative in it vanishes to first
    order. ``run_kw``: :func:`forced_simulation`'s solver keywords."""
    run = forced_simulation(model, trim, comp, t1_s=t1_s, n_save=n_save, limit_times=True,
                            **run_kw)
    t = run["t_s"]
    w = jax.lax.stop_gradient(jnp.asarray(weave_omega_rad_s, dtype=jnp.float64))
    sigma = weave_band_decay_rate(t, run["yaw_rate"], w, centres_s, width_s,
                                  x_ref=trim["yaw_rate"])
    return {"weave_sigma_1_s": sigma, "weave_half_time_s": jnp.log(2.0) / sigma,
            "time_at_da_limit_s": run["time_at_da_limit_s"][-1],
            "time_at_va_limit_s": run["time_at_va_limit_s"][-1],
            "da_peak_m": jnp.max(jnp.abs(run["da_m"])),
            "da_dot_peak_m_s": jnp.max(jnp.abs(run["da_dot_m_s"])),
            "force_peak_N": jnp.max(jnp.abs(run["actuator_force_N"])),
            "power_peak_W": jnp.max(jnp.abs(run["actuator_power_W"]))}


def actuator_metrics(run, comp):
    """Peaks of the actuator displacement (about 0), velocity, force and power, the time
    (s) spent within 1 % of the displacement and velocity limits, and the first and last
    time (s) within 1 % of the displacement limit (inf and 0 if never)."""
    t = np.asarray(run["t_s"])
    dt = np.gradient(t)
    da, va = np.asarray(run["da_m"]), np.asarray(run["va_m_s"])
    dlim = max(abs(float(comp.da_min_m)), abs(float(comp.da_max_m)))
    vlim = max(abs(float(comp.va_min_m_s)), abs(float(comp.va_max_m_s)))
    at_d = np.abs(da) >= 0.99 * dlim
    at_v = np.abs(va) >= 0.99 * vlim
    last_d = float(t[at_d][-1]) if at_d.any() else 0.0
    first_d = float(t[at_d][0]) if at_d.any() else float("inf")
    return {"da_peak_m": float(np.max(np.abs(da))), "va_peak_m_s": float(np.max(np.abs(va))),
            "force_peak_N": float(np.max(np.abs(np.asarray(run["actuator_force_N"])))),
            "power_peak_W": float(np.max(np.abs(np.asarray(run["actuator_power_W"])))),
            "time_at_da_limit_s": float(np.sum(dt[at_d])),
            "time_at_va_limit_s": float(np.sum(dt[at_v])),
            "first_time_at_da_limit_s": first_d,
            "last_time_at_da_limit_s": last_d,
            "da_limit_m": dlim, "va_limit_m_s": vlim}


#: The forced run as one program for any model and design (the model is traced), exported
#: beside the compilation cache (motovg_jax/_programs.py).
_FORCED_RUN = exported_program(forced_simulation)


def forced_pair(model, speed_m_s=75.0, roll_deg=15.0, amplitude_m=0.005, freq_rad_s=27.7,
                t1_s=5.0, comp=None, max_steps=400_000):
    """The §IV-B experiment: uncontrolled and controlled road-forced runs from the trim and
    their metrics (decay times of the yaw rate after the forcing, actuator demands).

    ``{unc,ctl}_half_time_s`` is the yaw-rate half time (s); ``{unc,ctl}_half_time_status``
    says what it is: "decaying", "not decaying" (inf: the oscillation grows or holds),
    "too few peaks" (NaN, ``*_decay_error`` says why), "run failed: ..." (NaN); the decay
    rate ``*_sigma_1_s`` (1/s) is NaN in the last two. Written
    as JSON, the inf/NaN become null and the status explains them."""
    from ..control import CompensatorParams
    from ..models import Inputs
    from ._trim import trim_continuation

    comp = CompensatorParams() if comp is None else comp
    run = _FORCED_RUN
    # traced without host callbacks (cacheable): a failed check in the trim makes its
    # residual NaN (trim_continuation then raises), in the runs (compensator equilibrium,
    # linkage range, diffrax's save-time checks) it gives NaN, reported below as
    # `*_finite` = False
    with traced_checks("nan"):
        tr = trim_continuation(model, speed_m_s, np.deg2rad(roll_deg),
                               Inputs(da_m=offset_at(comp, speed_m_s, np.deg2rad(roll_deg))))
        unc, ctl = (run(model, tr, c, amplitude_m, freq_rad_s, t1_s, throw=False,
                        max_steps=max_steps) for c in (None, comp))
    t_end = 2.75 * 2 * np.pi / freq_rad_s
    res = {"t_force_end_s": t_end, "trim_yaw_rate": float(tr["yaw_rate"])}
    for tag, r in (("unc", unc), ("ctl", ctl)):
        yr = np.asarray(r["yaw_rate"])
        res[f"{tag}_finite"] = bool(np.all(np.isfinite(yr)))
        res[f"{tag}_steps"] = int(r["num_steps"])
        res[f"{tag}_max_steps_reached"] = int(r["num_steps"]) >= max_steps
        res[f"{tag}_steer_peak_deg"] = float(np.nanmax(np.abs(np.rad2deg(
            np.asarray(r["steer"]) - float(tr["steer"])))))
        # `*_half_time_status` says why a half time is not a number (JSON writes it null)
        if not res[f"{tag}_finite"]:
            res[f"{tag}_half_time_s"] = res[f"{tag}_sigma_1_s"] = float("nan")
            res[f"{tag}_half_time_status"] = (
                "run failed: max_steps reached" if res[f"{tag}_max_steps_reached"]
                else "run failed: non-finite state")
            continue
        try:
            d = decay_time(r["t_s"], yr, t_end, x_ref=float(tr["yaw_rate"]))
            res[f"{tag}_half_time_s"] = d["half_time_s"]
            res[f"{tag}_sigma_1_s"] = d["sigma_1_s"]
            res[f"{tag}_half_time_status"] = (
                "decaying" if d["sigma_1_s"] > 0 else "not decaying" if d["sigma_1_s"] <= 0
                else "fit failed")
        except ValueError as e:
            res[f"{tag}_half_time_s"] = res[f"{tag}_sigma_1_s"] = float("nan")
            res[f"{tag}_half_time_status"] = "too few peaks"
            res[f"{tag}_decay_error"] = str(e)
    res["actuator"] = actuator_metrics(ctl, comp)
    return res, unc, ctl
