"""Grids by the kernel route, and the tracking line of one operating point (``motovg
modes``/``nyquist``/``sensitivity``). The two routes give the same numbers (docs/analysis.md,
"The tracking line"; their costs: docs/performance.md, "The kernel route, built"):

- ``"kernel"``: one small compiled program, the *point kernel* (the trim rows of the vector
  field, their scaled residual, A, B and the closed loop's A at a state), with the
  continuation and Newton's iteration on the host (NumPy solves) and the eigenvalues from
  a second small program (``jnp.linalg.eig``, the fused route's call). Its compile
  is smaller than the fused program's; each Newton step is one host call of the kernel, so
  its run is longer. The default of :func:`point_line`;
- ``"fused"``: :func:`~motovg_jax.analysis.sweep_grid`'s segment program (Newton,
  linearisation and eig inside one compiled program): the route for a process that runs
  many grids warm. The default of ``sweep_grid``.

The kernel route follows the fused one step by step: the same path (N_ROLL_STEPS roll
steps at the top speed from the upright initial guess, then the speeds downwards, each
trim from its neighbour's, the speed-proportional states rescaled), the same start of
the torques (zero steering torque, the feed-forward drive torque), the same Newton
iteration and stopping rule as :func:`~motovg_jax.analysis.trim` (optimistix's: the step
is taken, then the Cauchy test, every |step| below ``atol + rtol |x|`` with x the iterate
before the step and max |f| below ``atol``; a linear solve without a finite solution ends
it with the non-finite iterate; at most ``max_steps``), the same per-point status
(``converged``: the scaled residual is finite and below TRIM_TOL; a failed point gets NaN
eigenvalues, A = -I and B = 0 and the last good trim is carried past it).
"""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from .._errors import traced_checks
from .._programs import exported_program
from ..control import CompensatorParams, ScheduledCompensator
from ..models import Inputs
from ._grid import N_ROLL_STEPS, _check_grid, _path, _result, sweep_grid
from ._linearise import INPUT_NAMES, kept_indices, linearise
from ._loop import PlantMatrices, closed_loop_matrix
from ._trim import (
    _JIT_GUESS,
    NEWTON_ATOL,
    NEWTON_MAX_STEPS,
    NEWTON_RTOL,
    TRIM_TOL,
    _scaled_residual,
    feedforward_drive_torque,
    trim_unknowns,
)

#: The line every single-point analysis uses: LINE_POINTS speeds from the point up to
#: max(LINE_TOP_M_S, speed + 1), so that the modes are named at the top speed and tracked
#: down to the point.
LINE_TOP_M_S = 75.0
LINE_POINTS = 69



def _point_kernel(model, y, torques, inputs, comp):
    """At the state ``y`` (model layout) and ``inputs`` with the steering and drive torques
    ``torques`` (N m): the trim rows of the vector field (every state but the distances),
    their scaled residual (``_trim._scaled_residual``), the linearisation's A and B, and
    the state matrix of the loop closed with ``comp``."""
    inputs = eqx.tree_at(lambda i: (i.steer_torque_Nm, i.drive_torque_Nm), inputs,
                         (torques[0], torques[1]))
    rows = jnp.array(kept_indices(model))
    f = model.vector_field(0.0, y, inputs)[rows]
    lin = linearise(model, y, inputs)
    return {"f": f, "residual": _scaled_residual(model, y, f, rows), "A": lin.A,
            "B": lin.B, "A_cl": closed_loop_matrix(lin, comp)}


_kernel_program = exported_program(_point_kernel)


def _eigen(A, A_cl):
    """Eigenvalues and right eigenvectors of A and of the closed loop's A, by
    ``jnp.linalg.eig`` as the fused route computes them (the same LAPACK call: the same
    order of the eigenvalues, on which the tracking's tie-breaks depend)."""
    en, vn = jnp.linalg.eig(A)
    ec, vc = jnp.linalg.eig(A_cl)
    return en, vn, ec, vc


def _failed_closed_loop(B, comp, state_names):
    """The closed loop's A of a failed point, as the fused route forms it: the plant
    A = -I, B = 0 (``B`` zeros of the plant's shape) closed with ``comp``."""
    plant = PlantMatrices(A=-jnp.eye(B.shape[0]), B=B, state_names=state_names,
                          input_names=INPUT_NAMES)
    return closed_loop_matrix(plant, comp)


_eigen_program = exported_program(_eigen)
_failed_closed_loop_program = exported_program(_failed_closed_loop)


def _array_leaves(tree):
    return [x for x in jax.tree.leaves(tree) if eqx.is_array(x)]


class _Line:
    """The host side of the kernel route for one model: the point kernel as a function of
    NumPy arrays, and the state indices the continuation needs (looked up once)."""

    def __init__(self, model, inputs, comp):
        if isinstance(comp, ScheduledCompensator):
            raise ValueError("the kernel route does not take a scheduled compensator (its "
                             "offset moves the trim point by point); use route='fused'")
        self.model, self.inputs, self.comp = model, inputs, comp
        self.program = None  # specialised on the first call
        names = model.state_names
        self.at = {n: names.index(n) for n in names}
        self.rescaled = [self.at[n] for n in ("rear_spin_rate", "front_spin_rate", "v")
                         if n in names]
        kept = [names[i] for i in kept_indices(model)]
        unknowns = trim_unknowns(model)
        self.idx = np.array([self.at[n] for n in unknowns])
        self.cols = np.array([kept.index(n) for n in unknowns])  # A's unknown columns

    def kernel(self, y, torques):
        y, torques = jnp.asarray(y, dtype=jnp.float64), jnp.asarray(torques, jnp.float64)
        if self.program is None:  # the program, its arguments' array leaves around y, torques
            args = (self.model, y, torques, self.inputs, self.comp)
            self.program = _kernel_program.specialise(*args)
            before = len(_array_leaves(self.model))
            arrays = _array_leaves(args)
            self.head, self.tail = arrays[:before], arrays[before + 2:]
        out = self.program(self.head + [y, torques] + self.tail)
        return {k: np.asarray(v) for k, v in out.items()}

    def trim(self, speed, roll, y_prev, td0):
        """One trim of the continuation from ``y_prev`` (model layout), as
        :func:`~motovg_jax.analysis.trim` makes it from ``y_guess=y_prev``: returns ``(y,
        torques, kernel output at the result)``."""
        at, idx = self.at, self.idx
        y = np.array(y_prev, dtype=float)
        ratio = speed / max(y[at["u"]], 0.1)
        y[self.rescaled] *= ratio
        y[at["yaw_rate"]] /= ratio
        y[at["u"]], y[at["roll"]] = speed, roll
        x = np.concatenate([y[idx], [0.0, td0]])
        for _ in range(NEWTON_MAX_STEPS):
            y[idx] = x[:-2]
            out = self.kernel(y, x[-2:])
            f = out["f"]
            J = np.concatenate([out["A"][:, self.cols], out["B"][:, :2]], axis=1)
            try:
                dx = np.linalg.solve(J, f)
            except np.linalg.LinAlgError:  # exactly singular
                dx = np.full_like(f, np.nan)
            # optimistix: the step is taken, then the Cauchy test on the step and on f
            # (scaled by the iterate before the step); a linear solve that fails (a
            # non-finite solution) ends the iteration with the non-finite iterate
            done = (np.max(np.abs(dx) / (NEWTON_ATOL + NEWTON_RTOL * np.abs(x))) < 1
                    and np.max(np.abs(f)) < NEWTON_ATOL)
            x = x - dx
            if done or not np.all(np.isfinite(dx)):
                break
        y[idx] = x[:-2]
        return y, x[-2:], self.kernel(y, x[-2:])


def _kernel_line(model, speeds, roll, da0_m, comp):
    """The line by the kernel route: per-point results (NumPy arrays ``[1, speed, ...]``,
    at increasing speed) as :func:`~motovg_jax.analysis.sweep_grid` returns them."""
    inputs = Inputs(da_m=jnp.asarray(da0_m, dtype=jnp.float64))
    line = _Line(model, inputs, comp)
    names = tuple(model.state_names[i] for i in kept_indices(model))
    failed_cl = None
    path_v, path_f, n_steps, _ = _path(speeds)
    y = np.asarray(_JIT_GUESS(model, jnp.asarray(path_v[0], dtype=jnp.float64),
                              jnp.array(0.0)))
    # every step's starting drive torque at once (trim's start: the feed-forward torque)
    td0s = np.asarray(feedforward_drive_torque(model, jnp.asarray(path_v[:n_steps])))
    steps = []
    nan = np.nan + 0j
    for v, frac, td0 in zip(path_v[:n_steps], path_f[:n_steps], td0s, strict=True):
        yt, tq, out = line.trim(float(v), float(roll * frac), y, float(td0))
        res = float(out["residual"])
        ok = bool(np.isfinite(res) and res < TRIM_TOL)
        n = out["A"].shape[0]
        A = out["A"] if ok else -np.eye(n)
        B = out["B"] if ok else np.zeros_like(out["B"])
        # a failed point: A = -I, B = 0, never NaN handed to LAPACK (as the fused route)
        if ok:
            A_cl = out["A_cl"]
        else:
            if failed_cl is None:
                failed_cl = np.asarray(_failed_closed_loop_program(jnp.asarray(B), comp,
                                                                   names))
            A_cl = failed_cl
        en, vn, ec, vc = (np.asarray(x) for x in _eigen_program(jnp.asarray(A),
                                                                jnp.asarray(A_cl)))
        if not ok:
            en, ec = np.full(en.shape, nan), np.full(ec.shape, nan)
        steps.append(dict(y=yt, steer=tq[0], drive=tq[1], residual=res, converged=ok, A=A,
                          B=B, en=en, vn=vn, ec=ec, vc=vc))
        if ok:
            y = yt
    keep = np.arange(N_ROLL_STEPS - 1, n_steps)[::-1]  # increasing speed
    return {k: np.stack([steps[i][k] for i in keep])[None] for k in steps[0]}


def kernel_grid(model, speeds_m_s, rolls_rad, da0_m=0.015, comp=None, progress=False):
    """:func:`~motovg_jax.analysis.sweep_grid` by the kernel route (``route="kernel"``):
    the roll lines one after the other on the host around the point kernel (on the
    default device). Same arguments and result as ``sweep_grid``."""
    from tqdm.auto import tqdm

    speeds, rolls = _check_grid(speeds_m_s, rolls_rad)
    comp = CompensatorParams() if comp is None else comp
    lines = []
    with traced_checks("nan"):
        for r in tqdm(rolls, desc="roll lines", disable=not progress):
            lines.append(_kernel_line(model, speeds, float(r), da0_m, comp))
    out = {k: jnp.asarray(np.concatenate([ln[k] for ln in lines], axis=0)) for k in lines[0]}
    return _result(model, speeds, rolls, out)


def point_line(model, speed_m_s, roll_rad, da0_m=0.015, comp=None, route="kernel"):
    """Trim, linearisation and eigenvalues (nominal and with K(s)) on the tracking line of
    one operating point: :data:`LINE_POINTS` speeds from ``speed_m_s`` up to
    max(:data:`LINE_TOP_M_S`, speed + 1) at ``roll_rad``, the actuator held at ``da0_m``
    (m), ``comp`` the compensator (paper defaults if None). Index ``[0, 0]`` is the point
    itself; name the modes with :func:`~motovg_jax.analysis.grid_modes` (tracked from the
    top speed down to the point).

    ``route``: ``"kernel"`` (one small compiled point kernel, Newton on the host: the
    cheaper first call, for a process that analyses one point) or ``"fused"``
    (:func:`~motovg_jax.analysis.sweep_grid`'s segment program: the faster warm call, for
    many lines in one process). The two give the same trims and eigenvalues to round-off
    (module docstring of ``motovg_jax.analysis._line``; docs/analysis.md).

    Returns:
        A one-line :class:`~motovg_jax.analysis.GridResult` (arrays ``[0, speed]``).
    """
    top = max(LINE_TOP_M_S, float(speed_m_s) + 1.0)
    speeds = np.linspace(float(speed_m_s), top, LINE_POINTS)
    return sweep_grid(model, speeds, [roll_rad], da0_m, comp, route=route)
