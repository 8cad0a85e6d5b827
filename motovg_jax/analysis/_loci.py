"""Speed sweeps of trimmed, linearised models; the closed loop with the linear compensator
K(s) (paper §IV-A); frequency response from the actuator to the yaw rate (Fig. 6).

The speed x roll grid program is in ``_grid.py``; mode naming and tracking in ``_modes.py``.
"""

import equinox as eqx
import numpy as np

from .._errors import ComputationError
from ..control import YAW_RATE_SIGN, CompensatorParams
from ._linearise import linearise
from ._loop import da_to_yaw_rate
from ._pipeline import damping_ratio

_JIT_LIN = eqx.filter_jit(linearise)


def phase_needed_at_mode(lin, lam, vec_right, comp_output="yaw_rate"):
    """Phase (deg) a feedback gain da = g e^{j phi} y must have at the mode's frequency to
    move the eigenvalue straight to the left (first-order eigenvalue perturbation:
    d lambda = g e^{j phi} (w^H b)(e_r^T v)/(w^H v), b = B_da + lambda B_dadot). The fed-back
    signal y is the state ``comp_output``; for ``"yaw_rate"`` it is the paper's yaw rate
    psi_dot = YAW_RATE_SIGN * yaw_rate (SEL's z-down axes), for any other state the state
    itself in our axes.
    """
    A, B = np.asarray(lin.A), np.asarray(lin.B)
    ev, W = np.linalg.eig(A.T)  # left eigenvectors of A
    k = int(np.argmin(np.abs(ev - lam)))
    w = W[:, k]
    b = B[:, lin.input_names.index("da_m")] + lam * B[:, lin.input_names.index("da_dot_m_s")]
    r = lin.state_names.index(comp_output)
    sign = YAW_RATE_SIGN if comp_output == "yaw_rate" else 1.0
    residue = sign * (w @ b) * vec_right[r] / (w @ vec_right)
    return float(np.mod(np.rad2deg(np.pi - np.angle(residue)), 360.0))


def nyquist_frequencies(A, omega_min_rad_s=1.0, omega_max_rad_s=200.0, n_base=600,
                        n_per_mode=121, zeta_max=0.3):
    """Frequencies (rad/s, sorted) for a smooth Nyquist curve of a plant with state matrix
    ``A``: ``n_base`` log-spaced points, and near every lightly damped pole lambda (damping
    ratio below ``zeta_max``, frequency inside the range) ``n_per_mode`` points
    omega = Im lambda + |Re lambda| tan(theta), theta uniform in (-86, 86) deg. Near such a
    pole G ~ R / (j omega - lambda) traces a circle, and these points are evenly spaced
    around it, however small |Re lambda| is."""
    lo, hi = float(omega_min_rad_s), float(omega_max_rad_s)
    w = [np.logspace(np.log10(lo), np.log10(hi), n_base)]
    for lam in np.linalg.eigvals(np.asarray(A)):
        if lam.imag > 0 and lo <= lam.imag <= hi and damping_ratio(lam) < zeta_max:
            th = np.linspace(-1.5, 1.5, n_per_mode)
            w.append(lam.imag + abs(lam.real) * np.tan(th))
    return np.unique(np.clip(np.concatenate(w), lo, hi))  # the log-spaced ends exactly


def nyquist_data(res, params, i_roll, i_speed, comp=None, omega_rad_s=None):
    """Fig. 6 data at one point of a :class:`GridResult` (``res``, modes named by tracking
    along its speed line): G(jw) da -> yaw rate (da_dot = jw da), the paper's K(jw), the
    loop K G, the weave eigenvalue, G at the weave frequency, the phase the compensator
    must add there (:func:`phase_needed_at_mode`) and the phase K actually has.
    ``omega_rad_s``: the frequencies (default :func:`nyquist_frequencies` of the plant,
    1-200 rad/s, dense near its lightly damped modes).
    """
    from ..control import compensator_frequency_response
    from ._linearise import Linearisation
    from ._modes import track_modes

    comp = CompensatorParams() if comp is None else comp
    en, vn = np.asarray(res.eig_nominal[i_roll]), np.asarray(res.vec_nominal[i_roll])
    _, names = track_modes(en, vn, res.lin_state_names, params)
    ev = en[i_speed]
    ks = [k for k, n in enumerate(names[i_speed]) if n == "weave" and ev[k].imag > 0]
    if not ks:
        raise ComputationError("no oscillatory weave mode at this condition (the weave is "
                               "overdamped or was not found): the Nyquist diagram of Fig. 6 "
                               "needs one; try another speed or roll angle")
    weave = complex(ev[ks[0]])
    n = res.A.shape[-1]
    lin = Linearisation(A=res.A[i_roll, i_speed], B=res.B[i_roll, i_speed],
                        C=np.zeros((0, n)), D=np.zeros((0, res.B.shape[-1])),
                        state_names=res.lin_state_names, input_names=res.input_names)
    w = nyquist_frequencies(lin.A) if omega_rad_s is None else np.asarray(omega_rad_s)
    g = da_to_yaw_rate(lin, w)
    k = np.asarray(compensator_frequency_response(comp, w))
    gw = complex(da_to_yaw_rate(lin, [abs(weave.imag)])[0])
    kw = complex(compensator_frequency_response(comp, abs(weave.imag)))
    return {"omega_rad_s": w, "G": g, "K": k, "KG": k * g, "weave": weave,
            "weave_real_1_s": weave.real, "weave_imag_rad_s": weave.imag,
            "G_at_weave": gw, "G_at_weave_re": gw.real, "G_at_weave_im": gw.imag,
            "G_at_weave_phase_deg": float(np.rad2deg(np.angle(gw))),
            "phase_needed_deg": phase_needed_at_mode(lin, weave, vn[i_speed][:, ks[0]]),
            "K_phase_at_weave_deg": float(np.mod(np.rad2deg(np.angle(kw)), 360.0))}
