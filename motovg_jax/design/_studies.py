"""The design studies' grids, set-up and verification metrics (protocol in
docs/design.md): what ``motovg optimise`` and ``motovg reproduce`` run, without the file
writing (:mod:`motovg_jax.app.studies`).

Protocol: the paper's machine (calibrated parameter set) and design (kc = -5 m/rad,
zeta = 0.5, omega = 10 rad/s, da0 = 15 mm, shipped linkage) are swept on the verification
grid (15, 30, 45 deg x 69 speeds 20-75 m/s; modes named and tracked). The optimisation grid
is 7 of those speeds per roll line (21 points); the forced condition (75 m/s, 15 deg) is one
of them. After the optimisation, both designs are re-evaluated from scratch on the full
verification grid (held-out speeds; fresh trims, mode naming by templates) and in the
nonlinear road-forced run at 75 m/s, 15 deg with the saturating Fig. 8 compensator.
"""

import dataclasses

import numpy as np

from ..analysis import compensator_shares, damping_ratio
from ..control import CompensatorParams
from ._optimise import make_config
from ._spec import spec_from_grid
from ._variables import (
    COMPENSATOR_VARS,
    FAMILIES,
    DesignVariables,
    apply_design,
    design_compensator,
)

VERIFY_SPEEDS_M_S = np.linspace(20.0, 75.0, 69)


ROLLS_DEG = (15.0, 30.0, 45.0)


OPT_SPEED_INDEX = (0, 12, 24, 36, 48, 56, 68)


#: the studies' free variables, by family (:data:`FAMILIES`): the paper's K(s) (kc, zeta,
#: omega, da0); the blended family (those and the roll- and steer-rate gains); K(s) with
#: the linkage mounts
STUDIES = {name: f.free for name, f in FAMILIES.items()}


@dataclasses.dataclass(frozen=True, eq=False)
class StudyGrid:
    """The verification grid (``speeds_m_s`` x ``ROLLS_DEG``) and the optimisation grid
    (the speeds at ``opt_speed_index`` on each roll line; the last index must be the
    75 m/s end, the forced condition)."""

    speeds_m_s: np.ndarray
    opt_speed_index: tuple

    def __post_init__(self):
        idx = tuple(int(i) for i in self.opt_speed_index)
        n = len(self.speeds_m_s)
        if not (len(idx) >= 2 and list(idx) == sorted(set(idx)) and idx[0] >= 0
                and idx[-1] == n - 1):
            raise ValueError("`opt_speed_index` must be increasing indices into `speeds_m_s`"
                             f" ending at its last ({n - 1}), got {idx}")


#: the studies' grid (207 verification points, 21 optimisation points)
DEFAULT_GRID = StudyGrid(VERIFY_SPEEDS_M_S, OPT_SPEED_INDEX)


#: ``motovg reproduce --quick``: 12 speeds per line (36 verification points), 4 of them
#: optimised (12 points)
QUICK_GRID = StudyGrid(np.linspace(20.0, 75.0, 12), (0, 4, 8, 11))


def _scheduled(family):
    return family is not None and hasattr(family, "vector_names")


def design_loci(model, x, progress=False, grid=DEFAULT_GRID, family=None):
    """Root loci of design ``x`` on the verification grid (:func:`root_loci`); with a
    scheduled ``family``, ``x`` is its coefficient vector and every point is trimmed at
    the scheduled offset there (the model's own mounts)."""
    from ..analysis import root_loci

    if _scheduled(family):
        return root_loci(model, grid.speeds_m_s, np.deg2rad(ROLLS_DEG), 0.0,
                         family.compensator(x), progress=progress)
    m, _ = apply_design(model, CompensatorParams(), x)
    da0 = float(DesignVariables.from_vector(x).da0_m)
    return root_loci(m, grid.speeds_m_s, np.deg2rad(ROLLS_DEG), da0, design_compensator(x),
                     progress=progress)


#: a closed-loop mode counts as the compensator's where its participation in the
#: compensator's states (the last two of the loop) is above this share
COMPENSATOR_SHARE = 0.5


def compensator_mode_damping(eigenvalues, eigenvectors, n_compensator=2):
    """Least damping ratio of the modes whose
    :func:`~motovg_jax.analysis.compensator_shares` exceed
    :data:`COMPENSATOR_SHARE`, at one point (None if no such mode or a non-finite
    eigenvalue): a check of the compensator-mode constraint that does not depend on a
    followed reference."""
    ev = np.asarray(eigenvalues)
    V = np.asarray(eigenvectors)
    if not np.all(np.isfinite(ev)) or not np.all(np.isfinite(V)):
        return None
    cm = np.asarray(compensator_shares(V, n_compensator)) > COMPENSATOR_SHARE
    return float(np.min(-ev[cm].real / np.abs(ev[cm]))) if cm.any() else None


def loci_metrics(loci, loci_nominal, grid=DEFAULT_GRID):
    """Worst controlled weave damping over the grid, and the least wobble damping margin
    (controlled minus the paper machine's uncontrolled) — both over converged points —
    and the least damping of the compensator's own modes (:func:`compensator_mode_damping`
    at every converged point of ``loci["lines"]``; None where no mode is the
    compensator's)."""
    zw = np.stack([damping_ratio(t["weave"]) for t in loci["controlled"]])
    zwob = np.stack([damping_ratio(t["wobble"]) for t in loci["controlled"]])
    zwob_n = np.stack([damping_ratio(t["wobble"]) for t in loci_nominal["nominal"]])
    zw_n = np.stack([damping_ratio(t["weave"]) for t in loci_nominal["nominal"]])
    ok = np.isfinite(zw) & np.isfinite(zwob) & np.isfinite(zwob_n)
    k = np.unravel_index(np.argmin(np.where(ok, zw, np.inf)), zw.shape)
    zc, zc_at = None, None
    for i, line in enumerate(loci.get("lines", [])):
        for j in range(np.asarray(line.eig_controlled).shape[1]):
            z = compensator_mode_damping(line.eig_controlled[0, j], line.vec_controlled[0, j])
            if z is not None and (zc is None or z < zc):
                zc, zc_at = z, {"roll_deg": ROLLS_DEG[i],
                                "speed_m_s": float(grid.speeds_m_s[j])}
    return {"worst_weave_zeta": float(np.min(zw[ok])),
            "compensator_modes_zeta_min": zc, "compensator_modes_zeta_min_at": zc_at,
            "worst_weave_at": {"roll_deg": ROLLS_DEG[k[0]],
                               "speed_m_s": float(grid.speeds_m_s[k[1]])},
            "mean_weave_zeta": float(np.mean(zw[ok])),
            "worst_weave_zeta_uncontrolled": float(np.nanmin(zw_n)),
            "mean_weave_zeta_uncontrolled": float(np.nanmean(zw_n)),
            "wobble_margin_min": float(np.min((zwob - zwob_n)[ok])),
            "points": int(ok.sum()), "of": int(ok.size),
            "zeta_weave": zw.tolist(), "zeta_wobble": zwob.tolist()}


def forced_metrics(model, x, family=None):
    """The §IV-B forced pair (analysis.forced_pair) for design ``x`` (a scheduled
    ``family``'s coefficients: the schedule reads the simulated speed and roll); returns
    (metrics, uncontrolled run, controlled run)."""
    from ..analysis import forced_pair

    if _scheduled(family):
        return forced_pair(model, comp=family.compensator(x))
    m, _ = apply_design(model, CompensatorParams(), x)
    return forced_pair(m, comp=design_compensator(x))


def forced_window_peaks(f, x, family=None):
    """Peaks of |da - da0| and |va| while the road forcing lasts (the linear proxies'
    correspondence: docs/design.md); da0 the offset at the trim (a schedule's at 75 m/s,
    15 deg)."""
    res, _, ctl = f
    t = np.asarray(ctl["t_s"])
    w = t <= res["t_force_end_s"]
    if _scheduled(family):
        da0 = float(family.compensator(x).offset_at(75.0, np.deg2rad(15.0)))
    else:
        da0 = float(DesignVariables.from_vector(x).da0_m)
    return {"da_dev_peak_m": float(np.max(np.abs(np.asarray(ctl["da_m"])[w] - da0))),
            "va_peak_m_s": float(np.max(np.abs(np.asarray(ctl["va_m_s"])[w])))}


def setup_problem(model, loci_paper, free=COMPENSATOR_VARS, mode="forward", grid=DEFAULT_GRID,
                  compensator_mode="dominant", **cfg_kw):
    """(spec, cfg, swingarm_ref) for the studies from the paper design's root loci (``free``
    and ``mode`` select the compiled program the configuration is evaluated with;
    ``compensator_mode`` the spec's, docs/design.md "The compensator mode")."""
    idx = grid.opt_speed_index
    spec = spec_from_grid(loci_paper["lines"], model.params, idx, compensator_mode)
    forcing_index = ROLLS_DEG.index(15.0) * len(idx) + len(idx) - 1  # 75 m/s, 15 deg
    cfg, sref = make_config(model, spec, forcing_index, free=free, mode=mode, **cfg_kw)
    return spec, cfg, sref


def continuation_of(summary):
    """``{"refs", "y"}`` for :func:`run_study` from a study summary (dict or JSON)."""
    c = summary["continuation"]
    return {"refs": np.asarray(c["refs_re"]) + 1j * np.asarray(c["refs_im"]),
            "y": np.asarray(c["y"])}
