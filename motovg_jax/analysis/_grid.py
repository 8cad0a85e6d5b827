"""One jit-compiled segment program: trim + linearisation + eigen-analysis over a speed x
roll grid (and over batches of parameter sets), nominal and with the linear compensator K(s).

Layout of the computation (see docs/analysis.md):

- per roll angle, a ``lax.scan`` *continuation*: the trim at the top speed is reached from
  upright in 20 equal roll steps (<= 0.053 rad up to 60 deg), then the speeds are walked
  downwards, each trim starting from its neighbour's solution (Newton, optimistix). The
  path runs through one compiled program of ``SEGMENT`` steps, called segment after
  segment with the last trim carried over (the last segment padded by repeating its last
  point), so every number of speeds shares one program;
- at each point ``jax.jacfwd`` of the vector field (A, B), ``jnp.linalg.eig`` of A and of
  the closed loop with K(s) (:func:`closed_loop_matrix`);
- the roll angles (and parameter sets) are batched with ``lax.map(..., batch_size=16)``:
  vmapped in chunks of at most 16. jaxlib 0.10.2's CPU LAPACK kernels can deadlock when a
  root-find with linear solves is vmapped over >= 128 members
  (``docs/reference/jax_numerics.md``); chunks of 16 are safe there.

Per-point status: ``converged`` is False where Newton did not reach ``TRIM_TOL``; such a
point's eigenvalues are NaN and the continuation carries the last good trim past it, so
one bad point does not poison the rest.
"""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from .._errors import traced_checks
from .._limits import GRID_MARGIN_M_S, ROLL_MAX_DEG, SPEED_MAX_M_S, SPEED_MIN_M_S
from .._programs import exported_program
from .._shard import local_batch
from ..control import CompensatorParams, ScheduledCompensator, compensator_at
from ..models import Inputs
from ._linearise import linearise
from ._loop import closed_loop_matrix
from ._trim import EXCLUDED, TRIM_TOL, initial_guess, trim

#: how a grid is computed: the segment program (Newton, linearisation and eig compiled
#: together) or the point kernel with Newton on the host (``analysis._line``)
ROUTES = ("fused", "kernel")


def _check_route(route):
    if route not in ROUTES:
        raise ValueError(f"`route` must be one of {ROUTES}, got {route!r}")


N_ROLL_STEPS = 20  # roll continuation at the top speed: <= 0.053 rad per step up to 60 deg
BATCH = 16


class GridResult(eqx.Module):
    """Trim + eigen-analysis on a (roll, speed) grid. Arrays are indexed ``[roll, speed]``
    (a leading parameter-set axis for :func:`sweep_parameter_sets`)."""

    speeds_m_s: jnp.ndarray
    rolls_rad: jnp.ndarray
    y: jnp.ndarray  # trim state (model layout)
    steer_torque_Nm: jnp.ndarray
    drive_torque_Nm: jnp.ndarray
    residual: jnp.ndarray
    converged: jnp.ndarray
    A: jnp.ndarray
    B: jnp.ndarray
    eig_nominal: jnp.ndarray
    vec_nominal: jnp.ndarray
    eig_controlled: jnp.ndarray
    vec_controlled: jnp.ndarray
    state_names: tuple = eqx.field(static=True)
    lin_state_names: tuple = eqx.field(static=True)
    input_names: tuple = eqx.field(static=True)
    n_devices: int = eqx.field(static=True, default=1)  # devices the batch was split over

    def __getitem__(self, name):
        """Trim value of a named state over the grid, e.g. ``res["swingarm_angle"]``."""
        return self.y[..., self.state_names.index(name)]


def _check_grid(speeds, rolls):
    s = np.asarray(speeds, dtype=float)
    r = np.asarray(rolls, dtype=float)
    top = SPEED_MAX_M_S + GRID_MARGIN_M_S
    if (s.ndim != 1 or s.size < 1 or not np.all(np.isfinite(s)) or np.any(np.diff(s) <= 0)
            or s[0] < SPEED_MIN_M_S or s[-1] > top):
        raise ValueError(f"`speeds_m_s` must be a 1-D, strictly increasing array of speeds in "
                         f"[{SPEED_MIN_M_S:g}, {top:g}] m/s, got {s!r}")
    if (r.ndim != 1 or r.size < 1 or not np.all(np.isfinite(r))
            or np.any(np.abs(r) >= np.deg2rad(ROLL_MAX_DEG))):
        raise ValueError(f"`rolls_rad` must be a 1-D array of roll angles in (-60, 60) deg, "
                         f"got {np.rad2deg(r)!r} deg")
    return s, r


def _step(model, inputs, comp):
    """One continuation step: trim from the previous solution, linearise, eig (nominal and
    with K(s)); a failed point carries the last good trim on."""

    def step(y, vr):
        v, r = vr
        inp = inputs
        if isinstance(comp, ScheduledCompensator):  # the actuator at the scheduled offset
            inp = eqx.tree_at(lambda i: i.da_m, inputs, comp.offset_at(v, r))
        tr = trim(model, v, r, inp, y_guess=y, check_result=False)
        ok = jnp.isfinite(tr.residual) & (tr.residual < TRIM_TOL)
        lin = linearise(model, tr.y, tr.inputs)
        n = lin.A.shape[0]
        A = jnp.where(ok, lin.A, -jnp.eye(n))  # never hand NaN to LAPACK
        B = jnp.where(ok, lin.B, 0.0)
        lin = eqx.tree_at(lambda q: (q.A, q.B), lin, (A, B))
        en, vn = jnp.linalg.eig(A)
        ec, vc = jnp.linalg.eig(closed_loop_matrix(
            lin, compensator_at(comp, model.state_names, tr.y)))
        nan = jnp.nan + 0j
        out = dict(y=tr.y, steer=tr.inputs.steer_torque_Nm, drive=tr.inputs.drive_torque_Nm,
                   residual=tr.residual, converged=ok, A=A, B=B,
                   en=jnp.where(ok, en, nan), vn=vn, ec=jnp.where(ok, ec, nan), vc=vc)
        return jnp.where(ok, tr.y, y), out

    return step


def _segment_core(model, y0, rolls, path_v, path_f, fresh, inputs, comp):
    """SEGMENT steps of every roll line's continuation: roll line i visits the speeds
    ``path_v`` at the rolls ``rolls[i] * path_f``, starting from ``y0[i]`` (or, where
    ``fresh``, from the upright initial guess at ``path_v[0]``). Returns the final trims
    (R, n) and the per-step results (R, SEGMENT, ...)."""
    y_start = initial_guess(model, path_v[0], 0.0)

    def one(args):
        y, roll = args
        y = jnp.where(fresh, y_start, y)
        return jax.lax.scan(_step(model, inputs, comp), y, (path_v, roll * path_f))

    return jax.lax.map(one, (y0, rolls), batch_size=local_batch(rolls.shape[0], BATCH))


def _grid_core(batched, replicated):
    """The grid's segment, batched over the roll lines: ``batched = (y0, rolls)``,
    ``replicated = (model, path_v, path_f, fresh, inputs, comp)``."""
    (y0, rolls), (model, path_v, path_f, fresh, inputs, comp) = batched, replicated
    return _segment_core(model, y0, rolls, path_v, path_f, fresh, inputs, comp)


def _param_core(batched, replicated):
    """The segment over a batch of parameter sets: ``batched = (models, y0)`` (a stacked
    model, y0 (sets, R, n)), ``replicated = (rolls, path_v, path_f, fresh, inputs,
    comp)``."""
    (models, y0), (rolls, path_v, path_f, fresh, inputs, comp) = batched, replicated
    arrays, static = eqx.partition(models, eqx.is_array)

    def one(args):
        a, y = args
        return _segment_core(eqx.combine(a, static), y, rolls, path_v, path_f, fresh, inputs,
                             comp)

    n = jax.tree.leaves(arrays)[0].shape[0]
    return jax.lax.map(one, (arrays, y0), batch_size=local_batch(n, BATCH))


_grid_program = exported_program(_grid_core)
_param_program = exported_program(_param_core)
_CORES = {"grid": (_grid_core, _grid_program), "sets": (_param_core, _param_program)}


#: Continuation steps per call of the compiled segment program: every grid, whatever its
#: number of speeds, runs the same program; the last segment is padded by
#: repeating the last point (a converged re-trim, dropped from the result).
SEGMENT = 16


def _path(speeds):
    """The continuation path for increasing ``speeds``: N_ROLL_STEPS roll steps at the
    top speed, then the speeds downwards, padded by repeating its last step to whole
    segments of SEGMENT steps. Returns ``(speed per step, roll fraction per step, steps
    before padding, segments)``."""
    sd = speeds[::-1]
    path_v = np.concatenate([np.full(N_ROLL_STEPS, sd[0]), sd[1:]])
    path_f = np.concatenate([np.arange(1, N_ROLL_STEPS + 1) / N_ROLL_STEPS,
                             np.ones(sd.size - 1)])
    n_steps = path_v.size
    n_seg = -(-n_steps // SEGMENT)
    pad = n_seg * SEGMENT - n_steps
    path_v = np.concatenate([path_v, np.full(pad, path_v[-1])])
    path_f = np.concatenate([path_f, np.full(pad, path_f[-1])])
    return path_v, path_f, n_steps, n_seg


def _continuation(kind, model, speeds, rolls, inputs, comp, lead, devices):
    """Every roll line's continuation (N_ROLL_STEPS roll steps at the top speed, then the
    speeds downwards) in segments of SEGMENT steps through the ``kind`` program ("grid":
    batched over the roll lines, "sets": over the parameter sets), the batch split over
    ``devices`` (``motovg_jax._shard``: padded to a multiple of their number, the padding
    dropped here); the per-step results are joined on the host and returned at increasing
    speed. ``lead``: the leading batch shape of the model (parameter sets)."""
    from .._shard import pad_batch, run_batched, to_host

    core, program = _CORES[kind]
    n_dev = len(devices)
    path_v, path_f, n_steps, n_seg = _path(speeds)
    y = np.zeros(lead + (rolls.size, len(model.state_names)))
    if kind == "grid":
        (y, rolls_b), n = pad_batch((y, np.asarray(rolls)), n_dev)
        batch, rep = [y, jnp.asarray(rolls_b)], [model]
    else:
        (model_b, y), n = pad_batch((model, y), n_dev)
        batch, rep = [model_b, y], [jnp.asarray(rolls)]
    carry = 0 if kind == "grid" else 1
    parts = []
    for k in range(n_seg):
        sl = slice(k * SEGMENT, (k + 1) * SEGMENT)
        r = tuple(rep) + (jnp.asarray(path_v[sl]), jnp.asarray(path_f[sl]),
                          jnp.asarray(k == 0), inputs, comp)
        y, out = run_batched(core, program, tuple(batch), r, devices)
        batch[carry] = y
        parts.append(jax.tree.map(lambda a: a[:n], to_host(out)))
    axis = len(lead) + 1  # [set..., roll, step, ...]
    out = jax.tree.map(lambda *a: np.concatenate(a, axis=axis), *parts)
    # the last roll step is the top-speed point; keep it and the speed steps
    keep = np.arange(N_ROLL_STEPS - 1, n_steps)[::-1]  # increasing speed
    return jax.tree.map(lambda a: jnp.asarray(np.take(a, keep, axis=axis)), out)


def _run(kind, model, speeds_m_s, rolls_rad, da0_m, comp, lead=(), devices=None):
    """Validate the grid, run a compiled segment program without host callbacks (failed
    points become NaN, not exceptions; N_ROLL_STEPS and SEGMENT are fixed so every roll
    line and every number of speeds share one program) and wrap the result."""
    from .._shard import batch_devices

    speeds, rolls = _check_grid(speeds_m_s, rolls_rad)
    devs = batch_devices(devices)
    comp = CompensatorParams() if comp is None else comp
    inputs = Inputs(da_m=jnp.asarray(da0_m, dtype=jnp.float64))
    with traced_checks("nan"):
        out = _continuation(kind, model, speeds, rolls, inputs, comp, lead, devs)
    return _result(model, speeds, rolls, out, len(devs))


def _result(model, speeds, rolls, out, n_devices=1):
    lin_names = tuple(s for s in model.state_names if s not in EXCLUDED)
    from ._linearise import INPUT_NAMES

    return GridResult(
        speeds_m_s=jnp.asarray(speeds), rolls_rad=jnp.asarray(rolls), y=out["y"],
        steer_torque_Nm=out["steer"], drive_torque_Nm=out["drive"], residual=out["residual"],
        converged=out["converged"], A=out["A"], B=out["B"], eig_nominal=out["en"],
        vec_nominal=out["vn"], eig_controlled=out["ec"], vec_controlled=out["vc"],
        state_names=model.state_names, lin_state_names=lin_names, input_names=INPUT_NAMES,
        n_devices=n_devices)


def sweep_grid(model, speeds_m_s, rolls_rad, da0_m=0.015, comp=None, devices=None,
               route="fused"):
    """Trim, linearise and eigen-analyse ``model`` on every (roll, speed) point.

    One compiled program of SEGMENT continuation steps, called as often as the grid needs
    (compiled once per number of rolls and model structure, whatever the number of
    speeds). The actuator
    is held at ``da0_m`` (m); the controlled eigenvalues use the linear compensator K(s)
    with ``comp`` (paper defaults if None), positive feedback from the yaw rate.

    Args:
        speeds_m_s: strictly increasing forward speeds (m/s).
        rolls_rad: roll angles (rad), each in (-60, 60) deg.
        devices: the devices the roll lines are split over (``motovg_jax._shard``;
            default every device, ``jax.devices()``; one device: the exported
            single-device program). The numbers do not depend on it (docs/scale.md).
        route: ``"fused"`` (the segment program above: the faster warm call, for many
            grids in one process) or ``"kernel"`` (one small compiled point kernel with
            the continuation and Newton on the host, roll line after roll line on the
            default device, ``devices`` unused: the smaller compile, the longer run). The
            same numbers to round-off (docs/analysis.md, "The tracking line").

    Returns:
        :class:`GridResult`; ``converged`` flags each point, failed points carry NaN
        eigenvalues. Name the modes with :func:`motovg_jax.analysis.track_modes`.
    """
    _check_route(route)
    if route == "kernel":
        from ._line import kernel_grid

        if isinstance(comp, ScheduledCompensator):
            raise ValueError("`route='kernel'` does not take a scheduled compensator (its "
                             "offset moves the trim point by point); use route='fused'")
        return kernel_grid(model, speeds_m_s, rolls_rad, da0_m, comp)
    return _run("grid", model, speeds_m_s, rolls_rad, da0_m, comp, devices=devices)


def stack_models(models):
    """Stack a list of models with the same structure into one whose parameter leaves carry
    a leading batch axis (for :func:`sweep_parameter_sets`)."""
    if not models:
        raise ValueError("`models` must be a non-empty list")
    arrays = [eqx.filter(m, eqx.is_array) for m in models]
    def layout(a):
        return (jax.tree.structure(a, is_leaf=lambda x: x is None),
                [x is None for x in jax.tree.leaves(a, is_leaf=lambda x: x is None)])

    first = layout(arrays[0])
    for i, a in enumerate(arrays[1:], 1):
        if layout(a) != first:
            raise ValueError(f"`models[{i}]` does not have the structure of `models[0]` (a "
                             "parameter that is an array in one is a Python number or "
                             "missing in the other: give every value as an array, e.g. "
                             "jnp.asarray(x) in eqx.tree_at)")
    static = eqx.filter(models[0], eqx.is_array, inverse=True)
    stacked = jax.tree.map(lambda *a: jnp.stack(a), *arrays)
    return eqx.combine(stacked, static)


def sweep_parameter_sets(models, speeds_m_s, rolls_rad, da0_m=0.015, comp=None,
                         devices=None):
    """:func:`sweep_grid` over a batch of parameter sets in one compiled call.

    ``models``: a stacked model (:func:`stack_models`), every array leaf with a leading
    batch axis. Result arrays are indexed ``[set, roll, speed]``. ``devices``: the devices
    the sets are split over (default every device of every host, ``jax.devices()``; the
    batch is padded to a multiple of their number by repeating the last set, and the
    padding dropped); ``n_devices`` of the result records how many were used.
    """
    lead = jax.tree.leaves(eqx.filter(models, eqx.is_array))[0].shape[:1]
    return _run("sets", models, speeds_m_s, rolls_rad, da0_m, comp, lead, devices)


def line_of(res, i):
    """Roll line ``i`` of a :class:`GridResult` as a one-line :class:`GridResult`."""
    return jax.tree.map(lambda a: a if a.ndim == 1 else a[i:i + 1],
                        eqx.tree_at(lambda r: r.rolls_rad, res, res.rolls_rad[i:i + 1]))


def root_loci(model, speeds_m_s, rolls_rad, da0_m=0.015, comp=None, progress=False,
              devices=None, route="fused"):
    """Root loci along speed at each roll angle, nominal and controlled, with named and
    tracked modes: :func:`sweep_grid` on as many roll lines at a time as there are devices
    (one line per call on one device: the same compiled program for every line), then
    :func:`grid_modes`.

    Returns a dict: ``speeds_m_s``, ``rolls_rad``, ``lines`` (one :class:`GridResult`
    with a single roll per roll angle), ``nominal`` / ``controlled`` (per roll: ``{mode
    name: eigenvalue (S,) complex}``), ``converged`` (R, S), ``theta_rad`` (R, S),
    the trim swing-arm angle, and ``n_devices``. ``route``: :func:`sweep_grid`'s
    (``"kernel"``: one line at a time on the default device).
    """
    from tqdm.auto import tqdm

    from .._shard import batch_devices
    from ._modes import grid_modes

    speeds, rolls = _check_grid(speeds_m_s, rolls_rad)
    _check_route(route)
    devs = batch_devices(devices) if route == "fused" else jax.local_devices()[:1]
    groups = [rolls[i:i + len(devs)] for i in range(0, rolls.size, len(devs))]
    lines, nom, ctl = [], [], []
    for g in tqdm(groups, desc="root loci (roll lines)", disable=not progress):
        res = sweep_grid(model, speeds, g, da0_m, comp, devices=devs, route=route)
        for i in range(g.size):
            line = line_of(res, i)
            gm = grid_modes(line, model.params)
            lines.append(line)
            nom.append(gm["nominal"][0])
            ctl.append(gm["controlled"][0])
    return {"speeds_m_s": speeds, "rolls_rad": rolls, "lines": lines, "nominal": nom,
            "controlled": ctl,
            "converged": np.stack([np.asarray(x.converged[0]) for x in lines]),
            "theta_rad": np.stack([np.asarray(x["swingarm_angle"][0]) for x in lines]),
            "n_devices": len(devs)}


def loci_data(loci):
    """JSON-able dict of a :func:`root_loci` result.

    ``status`` (rolls x speeds) says for every point "converged" or "not converged" (the
    trim's Newton residual stayed >= TRIM_TOL, or was NaN): the values of a point that did not
    converge are NaN in the arrays and null in the JSON (``motovg_jax.app.io``)."""
    status = [["converged" if c else "not converged" for c in row]
              for row in np.asarray(loci["converged"]).tolist()]
    out = {"speeds_m_s": loci["speeds_m_s"].tolist(),
           "rolls_deg": np.rad2deg(loci["rolls_rad"]).tolist(),
           "converged": loci["converged"].tolist(), "theta_rad": loci["theta_rad"].tolist(),
           "status": status, "n_devices": int(loci.get("n_devices", 1)),
           "residual": np.stack([np.asarray(x.residual[0]) for x in loci["lines"]]).tolist(),
           "lines": []}
    for r, tn, tc in zip(loci["rolls_rad"], loci["nominal"], loci["controlled"], strict=True):
        out["lines"].append({
            "roll_deg": float(np.rad2deg(r)),
            "nominal": {k: {"re": v.real.tolist(), "im": v.imag.tolist()} for k, v in tn.items()},
            "controlled": {k: {"re": v.real.tolist(), "im": v.imag.tolist()}
                           for k, v in tc.items()}})
    return out
