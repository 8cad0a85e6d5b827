"""Speed sweeps of trimmed, linearised models; the closed loop with the linear compensator
K(s) (paper §IV-A); frequency response from the actuator to the yaw rate (Fig. 6).

Groundwork for issue 4: the sweep is a Python loop with continuation along speed over
jitted trim/linearise calls (not yet the single vmapped program issue 4 asks for), and
modes are selected by frequency band and participation (not yet tracked by name).
"""

import equinox as eqx
import jax.numpy as jnp
import numpy as np

from ..control import CompensatorParams
from ..models import Inputs
from ._linearise import linearise
from ._trim import _JIT_TRIM, trim_continuation

_JIT_LIN = eqx.filter_jit(linearise)


def closed_loop_matrix(lin, comp: CompensatorParams):
    """State matrix of the plant with the linear compensator da = da0 + K(s) yaw_rate.

    Paper convention (positive feedback, §III): the actuator displacement is K(s) times the
    yaw rate, with no sign change. The compensator states ``[w, x = da - da0]`` follow
    ``linear_compensator_ss``; the plant sees da through ``B[:, da]`` and da_dot = w + kc r
    through ``B[:, da_dot]``. Returns A_cl with states (plant..., w, x). Pure jnp: jit,
    vmap and differentiable in the compensator parameters and in ``lin``.
    """
    A, B = jnp.asarray(lin.A), jnp.asarray(lin.B)
    n = A.shape[0]
    r = lin.state_names.index("yaw_rate")
    b_da = B[:, lin.input_names.index("da_m")]
    b_dd = B[:, lin.input_names.index("da_dot_m_s")]
    kc, tz, w2 = comp.kc, 2 * comp.zeta * comp.omega_rad_s, comp.omega_rad_s**2
    er = jnp.zeros(n).at[r].set(1.0)
    top = jnp.concatenate([A + kc * jnp.outer(b_dd, er), b_dd[:, None], b_da[:, None]], axis=1)
    row_w = jnp.concatenate([-tz * kc * er, jnp.stack([-tz, -w2])])
    row_x = jnp.concatenate([kc * er, jnp.stack([jnp.ones_like(kc), jnp.zeros_like(kc)])])
    return jnp.concatenate([top, row_w[None], row_x[None]], axis=0)


def da_to_yaw_rate(lin, omega_rad_s):
    """G(j omega): actuator displacement (m) -> yaw rate (rad/s), with da_dot = j omega da."""
    A, B = np.asarray(lin.A), np.asarray(lin.B)
    r = lin.state_names.index("yaw_rate")
    b_da = B[:, lin.input_names.index("da_m")]
    b_dd = B[:, lin.input_names.index("da_dot_m_s")]
    eye = np.eye(A.shape[0])
    return np.array([np.linalg.solve(1j * w * eye - A, b_da + 1j * w * b_dd)[r]
                     for w in np.atleast_1d(omega_rad_s)])


def select_mode(lin_or_A, state_names, band_rad_s, dominant):
    """The eigenvalue (upper half plane) in a frequency band whose eigenvector has the
    largest share of the ``dominant`` states (angles, normalised by the vector's position
    part). Returns (eigenvalue, eigenvector)."""
    A = np.asarray(lin_or_A.A if hasattr(lin_or_A, "A") else lin_or_A)
    ev, vec = np.linalg.eig(A)
    pos = [i for i, s in enumerate(state_names) if s in
           ("roll", "pitch", "lean", "swingarm_angle", "twist", "steer", "fork", "z")]
    dom = [state_names.index(s) for s in dominant]
    best, score = None, -1.0
    for k, lam in enumerate(ev):
        if not (band_rad_s[0] <= lam.imag <= band_rad_s[1]):
            continue
        v = vec[: len(state_names), k]
        share = np.sum(np.abs(v[dom]) ** 2) / (np.sum(np.abs(v[pos]) ** 2) + 1e-300)
        if share > score:
            best, score = k, share
    if best is None:
        return complex("nan"), None
    return complex(ev[best]), vec[:, best]


def speed_sweep(model, speeds_m_s, roll_rad, da0_m=0.015, comp=None, progress=False):
    """Trim + linearise + eigenvalues along speed at a roll angle (continuation in speed).

    Returns a dict: ``speeds``, ``eig_nominal`` (n_speeds, n) complex, ``eig_controlled``
    (n_speeds, n + 2) if ``comp`` is given, ``theta`` (trim swing-arm angle), ``residual``,
    a per-point ``converged`` status (a failed point has NaN eigenvalues and does not
    poison its neighbours) and the linearisation per speed (``lins``).
    """
    from tqdm.auto import tqdm

    from .._errors import set_traced_checks

    inputs = Inputs(da_m=da0_m)
    speeds = [float(v) for v in speeds_m_s]
    order = np.argsort(speeds)[::-1]  # continuation from the highest speed downwards
    res = {}
    set_traced_checks("nan")  # a failed point gives NaN (reported), not an exception
    try:
        tr = trim_continuation(model, speeds[order[0]], roll_rad, inputs, check_result=False)
        for i in tqdm(order, disable=not progress, desc=f"roll {np.rad2deg(roll_rad):.0f} deg"):
            tr_i = _JIT_TRIM(model, jnp.array(speeds[i]), jnp.asarray(roll_rad), inputs, tr.y)
            ok = bool(np.isfinite(float(tr_i.residual)) and float(tr_i.residual) < 1e-7)
            if ok:
                tr = tr_i
            lin = _JIT_LIN(model, tr_i.y, tr_i.inputs)
            res[i] = (tr_i, lin, ok)
    finally:
        set_traced_checks("raise")
    out = {"speeds": np.array(speeds), "eig_nominal": [], "eig_controlled": [], "theta": [],
           "residual": [], "converged": [], "lins": []}
    for i in range(len(speeds)):
        tr_i, lin, ok = res[i]
        out["eig_nominal"].append(np.linalg.eigvals(np.asarray(lin.A)) if ok
                                  else np.full(lin.A.shape[0], np.nan + 0j))
        if comp is not None:
            out["eig_controlled"].append(np.linalg.eigvals(closed_loop_matrix(lin, comp)) if ok
                                         else np.full(lin.A.shape[0] + 2, np.nan + 0j))
        out["theta"].append(float(tr_i["swingarm_angle"]))
        out["residual"].append(float(tr_i.residual))
        out["converged"].append(ok)
        out["lins"].append(lin)
    for k in ("eig_nominal", "theta", "residual", "converged"):
        out[k] = np.array(out[k])
    out["eig_controlled"] = np.array(out["eig_controlled"]) if comp is not None else None
    return out


def phase_needed_at_mode(lin, lam, vec_right, comp_output="yaw_rate"):
    """Phase (deg) a feedback gain da = g e^{j phi} yaw_rate must have at the mode's
    frequency to move the eigenvalue straight to the left (first-order eigenvalue
    perturbation: d lambda = g e^{j phi} (w^H b)(e_r^T v)/(w^H v), b = B_da + lambda B_dadot).
    """
    A, B = np.asarray(lin.A), np.asarray(lin.B)
    ev, W = np.linalg.eig(A.T)  # left eigenvectors of A
    k = int(np.argmin(np.abs(ev - lam)))
    w = W[:, k]
    b = B[:, lin.input_names.index("da_m")] + lam * B[:, lin.input_names.index("da_dot_m_s")]
    r = lin.state_names.index(comp_output)
    residue = (w @ b) * vec_right[r] / (w @ vec_right)
    return float(np.mod(np.rad2deg(np.pi - np.angle(residue)), 360.0))
