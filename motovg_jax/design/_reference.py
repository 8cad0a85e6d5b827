"""The full-state reference: at each operating point, the weave damping that linear
feedback of the *whole* plant state through this actuator reaches at a given actuator
demand, by LQR swept over its weights (docs/design.md "The full-state reference").

A reference, not a proof of a limit: what a controller that measures everything (and may
change its gain at every operating point) reaches with a quadratic design, against which
a family's damping gain is reported as a fraction.

At a point the plant (A, B) is augmented with the actuator as an integrator of its rate,
z = (x, d = da - da0), v = da_dot:

    z' = [[A, b_da], [0, 0]] z + [b_dadot; 1] v,

and v = -K z is the LQR gain for the cost integral of q |eta|^2 + rho d^2 + v^2, with eta
= l^T x the weave's modal coordinate (l its left eigenvector, scaled so that the right
eigenvector's largest entry is 1) plus 1e-9 |x|^2 (so that the Riccati equation is
well-posed). For each travel weight rho, q is swept upwards and the weave followed from
the open loop's by the nearest eigenvalue; each (rho, q) gives the closed-loop weave
damping ratio and the demand: the steady-state amplitudes of d and v under the road
forcing (the design's proxies ``da_amp_m`` and ``va_amp_m_s``). The reference at a
budget B (m of d amplitude, and a rate budget in m/s) is, per point, the best weave
damping over the weights whose demand is within the budgets and whose wobble damping
ratio is at most ``wobble_margin`` below the
open loop's (the families' wobble constraint); its worst case over the points is what a
family's worst case is compared with.
"""

import dataclasses

import numpy as np

from ..analysis import (
    DISTANCE_STATES,
    ForcingSpec,
    damping_ratio,
    grid_modes,
    road_input,
    root_loci,
)
from ._point import _force_terms
from ._spec import named_index

#: LQR weights of the sweep: the weave weight q (per unit of the modal coordinate) and
#: the travel weight rho (per m^2 of d; the rate weight is 1 per (m/s)^2)
REFERENCE_Q = tuple(np.logspace(-4.0, 8.0, 49))
REFERENCE_RHO = (1e-2, 1.0, 1e2, 1e4)
#: the actuator offsets (m) the reference takes its best over, per point: the design box
REFERENCE_OFFSETS_M = (0.0, 0.005, 0.010, 0.015, 0.020)


@dataclasses.dataclass(frozen=True)
class FullStateReference:
    """The LQR sweep at each point (arrays indexed [point, rho, q]; with several offsets
    [point, offset x rho, q], offset-major, and ``zeta_wobble0`` [point, offset x rho]): the
    closed-loop weave
    and wobble damping ratios and the demand (d and v amplitudes under the road, m and
    m/s; the actuator's force peak |F0| + |F1|, N, and power bound, W, the families'
    proxies); ``zeta0`` and ``zeta_wobble0`` (P,) the open loop's weave and wobble damping
    ratios; ``wobble_margin`` the drop of the wobble damping a weight may cause and still
    count (as in the families' wobble constraint)."""

    speeds_m_s: np.ndarray
    rolls_rad: np.ndarray
    da0_m: float | tuple
    q: np.ndarray
    rho: np.ndarray
    zeta0: np.ndarray
    zeta_weave: np.ndarray
    zeta_wobble: np.ndarray
    da_amp_m: np.ndarray
    va_amp_m_s: np.ndarray
    zeta_wobble0: np.ndarray
    wobble_margin: float = 0.002
    force_peak_N: np.ndarray | None = None
    power_peak_W: np.ndarray | None = None

    def best_at(self, budget_m, rate_budget_m_s=None, force_budget_N=None,
                power_budget_W=None):
        """(P,) the best weave damping ratio per point over the weights whose d amplitude
        is at most ``budget_m`` (m), whose da_dot amplitude, force peak and power bound are
        at most ``rate_budget_m_s`` (m/s), ``force_budget_N`` (N) and ``power_budget_W``
        (W) (None: not budgeted) and whose wobble stays within ``wobble_margin`` of the
        open loop's (the open loop's weave where none is)."""
        lims = {"budget_m": (budget_m, self.da_amp_m),
                "rate_budget_m_s": (rate_budget_m_s, self.va_amp_m_s),
                "force_budget_N": (force_budget_N, self.force_peak_N),
                "power_budget_W": (power_budget_W, self.power_peak_W)}
        zb0 = np.reshape(self.zeta_wobble0, (self.zeta_wobble0.shape[0], -1, 1))
        ok = self.zeta_wobble >= zb0 - self.wobble_margin
        for name, (b, arr) in lims.items():
            if b is None and name != "budget_m":
                continue
            if b is None or not b >= 0:
                raise ValueError(f"`{name}` must be >= 0, got {b}")
            if arr is None:
                raise ValueError(f"`{name}`: this reference records no {_PROXY[name]} "
                                 "(computed before its force model)")
            ok = ok & (arr <= b)
        z = np.where(ok, self.zeta_weave, -np.inf)
        return np.maximum(np.max(z.reshape(z.shape[0], -1), axis=1), self.zeta0)

    def worst_at(self, budget_m, **budgets):
        """The reference's worst case over the points at a demand budget (m; the other
        budgets as :meth:`best_at`'s keywords)."""
        return float(np.min(self.best_at(budget_m, **budgets)))

    def front(self, budgets):
        """The worst case at each budget: ``budgets`` a sequence of d budgets (m) or of
        dicts of :meth:`best_at`'s keywords."""
        return np.array([self.worst_at(**_budget(b)) for b in budgets])

    def summary(self, budgets):
        """JSON-ready: the front and, per budget (``budgets`` as :meth:`front`'s), the point
        that sets the worst case; ``budgeted`` names the demands the reference was held
        to."""
        rows, held = [], set()
        for b in budgets:
            kw = _budget(b)
            held |= {k for k, v in kw.items() if v is not None}
            best = self.best_at(**kw)
            k = int(np.argmin(best))
            rows.append({"budget_da_amp_m": float(kw["budget_m"]),
                         **{_ROW[k_]: (None if v is None else float(v))
                            for k_, v in kw.items() if k_ != "budget_m"},
                         "worst_weave_zeta": float(best[k]),
                         "worst_at": {"speed_m_s": float(self.speeds_m_s[k]),
                                      "roll_deg": float(np.rad2deg(self.rolls_rad[k]))},
                         "mean_weave_zeta": float(np.mean(best))})
        return {"da0_m": self.da0_m, "points": int(self.speeds_m_s.size),
                "budgeted": [_PROXY[k] for k in _PROXY if k in held],
                "wobble_margin": self.wobble_margin,
                "open_loop_worst_weave_zeta": float(np.min(self.zeta0)),
                "q": self.q.tolist(), "rho": self.rho.tolist(), "front": rows}


#: best_at's budget keywords -> the summary row's key and the proxy they budget
_ROW = {"rate_budget_m_s": "budget_va_amp_m_s", "force_budget_N": "budget_force_peak_N",
        "power_budget_W": "budget_power_peak_W"}
_PROXY = {"budget_m": "da_amp_m", "rate_budget_m_s": "va_amp_m_s",
          "force_budget_N": "force_peak_N", "power_budget_W": "power_peak_W"}


def _budget(b):
    """:meth:`FullStateReference.best_at`'s keywords from a d budget (m) or a dict."""
    if isinstance(b, dict):
        bad = sorted(set(b) - set(_PROXY))
        if bad or "budget_m" not in b:
            raise ValueError(f"a budget dict needs 'budget_m' and may hold "
                             f"{sorted(set(_PROXY) - {'budget_m'})}, got {sorted(b)}")
        return {"rate_budget_m_s": None, "force_budget_N": None, "power_budget_W": None,
                **b}
    return {"budget_m": b, "rate_budget_m_s": None, "force_budget_N": None,
            "power_budget_W": None}


def _nearest(lams, target):
    up = np.where(lams.imag > 0, lams, np.inf)
    return lams[np.argmin(np.abs(up - target))]


def _point_sweep(A, B, input_names, lam_w, l_w, lam_b, b_road, q, rho, omega, force):
    """[quantity, rho, q]: the closed-loop weave and wobble damping ratios, the d and
    da_dot amplitudes, the force peak and the power bound (``force``: the actuator force
    at the trim, its gradient in (swing-arm angle, its rate, d, da_dot) and the angle's and
    rate's state indices)."""
    import scipy.linalg

    f0, gf, i_th, i_thd = force

    n = A.shape[0]
    b_da = B[:, input_names.index("da_m")]
    b_dd = B[:, input_names.index("da_dot_m_s")]
    Ah = np.zeros((n + 1, n + 1))
    Ah[:n, :n], Ah[:n, n] = A, b_da
    bh = np.concatenate([b_dd, [1.0]])[:, None]
    Qw = np.real(np.outer(l_w.conj(), l_w))
    rhs = np.concatenate([b_road, [0.0]])
    out = np.full((6, len(rho), len(q)), np.nan)
    for i, r in enumerate(rho):
        lw, lb = lam_w, lam_b
        for j, qq in enumerate(q):
            Q = np.zeros((n + 1, n + 1))
            Q[:n, :n] = qq * Qw + 1e-9 * np.eye(n)
            Q[n, n] = r
            try:
                P = scipy.linalg.solve_continuous_are(Ah, bh, Q, np.eye(1))
            except (np.linalg.LinAlgError, ValueError):
                continue
            K = bh.T @ P
            Acl = Ah - bh @ K
            lams = np.linalg.eigvals(Acl)
            lw, lb = _nearest(lams, lw), _nearest(lams, lb)
            Z = np.linalg.solve(1j * omega * np.eye(n + 1) - Acl, rhs)
            v = -(K @ Z)[0]
            fpk = abs(f0) + abs(gf[0] * Z[i_th] + gf[1] * Z[i_thd] + gf[2] * Z[n]
                                + gf[3] * v)
            out[:, i, j] = (damping_ratio(lw), damping_ratio(lb), abs(Z[n]), abs(v), fpk,
                            fpk * abs(v))
    return out


def full_state_reference(model, speeds_m_s, rolls_rad, da0_m=REFERENCE_OFFSETS_M,
                         speed_index=None, forcing=ForcingSpec(), q=REFERENCE_Q,
                         rho=REFERENCE_RHO, wobble_margin=0.002, progress=False):
    """The :class:`FullStateReference` of ``model`` with the actuator offset ``da0_m`` (m)
    or, for a sequence of offsets (default :data:`REFERENCE_OFFSETS_M`, the design box),
    the best over them at each point, on the speed lines ``speeds_m_s`` x ``rolls_rad``
    (:func:`~motovg_jax.analysis.root_loci`, the weave and wobble named and tracked along
    each line), at the speeds ``speed_index`` of each line (default all). ``forcing``: the
    road whose steady response is the demand; ``wobble_margin``: see
    :class:`FullStateReference`. Raises ``ValueError`` where a point did not trim or its
    weave or wobble is not named."""
    if np.ndim(da0_m) == 0:
        return _reference_at(model, speeds_m_s, rolls_rad, float(da0_m), speed_index,
                             forcing, q, rho, wobble_margin, progress)
    offs = [float(d) for d in da0_m]
    if not offs:
        raise ValueError("`da0_m` must hold at least one offset")
    refs = [_reference_at(model, speeds_m_s, rolls_rad, d, speed_index, forcing, q, rho,
                          wobble_margin, progress) for d in offs]
    cat = lambda name: np.concatenate([getattr(r, name) for r in refs], axis=1)  # noqa: E731
    nr = len(refs[0].rho)
    return dataclasses.replace(
        refs[0], da0_m=tuple(offs), zeta0=np.max([r.zeta0 for r in refs], axis=0),
        zeta_weave=cat("zeta_weave"), zeta_wobble=cat("zeta_wobble"),
        da_amp_m=cat("da_amp_m"), va_amp_m_s=cat("va_amp_m_s"),
        force_peak_N=cat("force_peak_N"), power_peak_W=cat("power_peak_W"),
        zeta_wobble0=np.concatenate([np.repeat(r.zeta_wobble0[:, None], nr, axis=1)
                                     for r in refs], axis=1))


def _reference_at(model, speeds_m_s, rolls_rad, da0_m, speed_index, forcing, q, rho,
                  wobble_margin, progress):
    """:func:`full_state_reference` at one offset."""
    from tqdm.auto import tqdm

    q, rho = np.asarray(q, float), np.asarray(rho, float)
    loci = root_loci(model, speeds_m_s, rolls_rad, da0_m, progress=progress)
    jobs = []
    for line in loci["lines"]:
        gm = grid_modes(line, model.params)
        en, vn = np.asarray(line.eig_nominal), np.asarray(line.vec_nominal)
        A, B, Y = np.asarray(line.A), np.asarray(line.B), np.asarray(line.y)
        ok = np.asarray(line.converged)
        js = range(en.shape[1]) if speed_index is None else speed_index
        for i in range(en.shape[0]):
            for j in js:
                where = (f"{float(line.speeds_m_s[j]):g} m/s, "
                         f"{np.rad2deg(float(line.rolls_rad[i])):g} deg")
                if not bool(ok[i, j]):
                    raise ValueError(f"full-state reference: the trim failed at {where}")
                names = gm["names_nominal"][i][j]
                kw, kb = (named_index(names, en[i, j], m) for m in ("weave", "wobble"))
                if kw is None or kb is None:
                    raise ValueError(f"full-state reference: weave or wobble not named at "
                                     f"{where}")
                jobs.append((float(line.speeds_m_s[j]), float(line.rolls_rad[i]), kw, kb,
                             A[i, j], B[i, j], Y[i, j], en[i, j], vn[i, j],
                             line.input_names))
    names = tuple(n for n in model.state_names if n not in DISTANCE_STATES)
    i_th, i_thd = names.index("swingarm_angle"), names.index("swingarm_rate")
    sp, ro, z0, zb0, res = [], [], [], [], []
    for v_, r_, kw, kb, A_, B_, y, e, v, inames in tqdm(
            jobs, desc=f"full-state reference, da0 {1e3 * da0_m:g} mm", disable=not progress):
        lw = np.linalg.inv(v)[kw] * np.max(np.abs(v[:, kw]))  # eta ~ the states' scale
        b_road = B_ @ np.asarray(road_input(model, y, forcing))
        f0, gf = _force_terms(model, y[model.index("swingarm_angle")], da0_m)
        res.append(_point_sweep(A_, B_, inames, e[kw], lw, e[kb], b_road, q, rho,
                                forcing.freq_rad_s,
                                (float(f0), np.asarray(gf, float), i_th, i_thd)))
        sp.append(v_)
        ro.append(r_)
        z0.append(damping_ratio(e[kw]))
        zb0.append(damping_ratio(e[kb]))
    r = np.stack(res)
    return FullStateReference(speeds_m_s=np.array(sp), rolls_rad=np.array(ro),
                              da0_m=float(da0_m), q=q, rho=rho, zeta0=np.array(z0),
                              zeta_weave=r[:, 0], zeta_wobble=r[:, 1], da_amp_m=r[:, 2],
                              va_amp_m_s=r[:, 3], zeta_wobble0=np.array(zb0),
                              wobble_margin=float(wobble_margin), force_peak_N=r[:, 4],
                              power_peak_W=r[:, 5])
