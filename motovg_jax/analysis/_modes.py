"""Mode identification by eigenvector participation, and mode tracking along speed.

Identification (at one reference point per roll line, the top speed by default): every
eigenvector is expressed at *position level* over the physical coordinates (a rate state
r is turned into a displacement r / lambda, with |lambda| floored at 1 1/s so that slow
modes are not swamped by their rate states; the yaw angle, lateral and longitudinal
displacement come from their rates), translations in metres (1 m weighs as 1 rad), wheel
spin as rim travel relative to rolling (R phi - x), and the tyre lag states as equivalent
slip angles Fy / (15 Fz0) and Mz / (15 Fz0 x 0.03 m) (Fz0 the static wheel load, 15 /rad a
typical cornering coefficient, 0.03 m a typical pneumatic trail). The normalised squared
magnitudes are the *participation* of each coordinate. The named modes of
:data:`TEMPLATES` are assigned to eigenvalues by a linear assignment (scipy's Hungarian
algorithm) that maximises the total template score, each template admitting only
oscillatory or only real eigenvalues and a frequency band; mechanical templates score on
the mechanical coordinates only (renormalised), times one minus the tyre-state fraction.
Names of the fast real modes (tyre lags, spins, wheel hops beyond ~100 1/s) are the least
reliable: they lie close together and exchange shapes along speed.

Tracking: from the reference point outwards, the eigenvalues at each neighbouring speed
are matched one-to-one to the previous point's by a linear assignment on the cost
``|lambda_i - lambda_j| / (1 + |lambda_i|) + (1 - MAC_ij)`` (MAC: modal assurance
criterion of the participation vectors). A mode thus keeps its name through frequency
crossings (the shapes differ) and through real/complex transitions (both eigenvalues of a
pair carry the name). A mode's reported eigenvalue is, among the eigenvalues carrying its
name, the one with the largest imaginary part (the largest real part if all are real).
"""

import numpy as np
from scipy.optimize import linear_sum_assignment

from .._errors import ComputationError
from ._pipeline import damping_ratio

COORDS = ("x", "y", "z", "yaw", "roll", "pitch", "lean", "swingarm_angle", "twist", "steer",
          "fork", "rear_spin", "front_spin", "rear_Fy", "rear_Mz", "front_Fy", "front_Mz")
_FROM_RATE = {"x": "u", "y": "v", "yaw": "yaw_rate", "rear_spin": "rear_spin_rate",
              "front_spin": "front_spin_rate"}

#: name -> (weights over COORDS, "osc" | "real", (min, max) |Im| or |Re| band, 1/s or rad/s)
TEMPLATES = {
    "weave": ({"roll": 1.0, "yaw": 1.0, "y": 1.0, "steer": 0.3}, "osc", (1.0, 40.0)),
    "wobble": ({"steer": 1.0, "twist": 0.3}, "osc", (25.0, 120.0)),
    "capsize": ({"roll": 1.0, "y": 1.0, "yaw": 0.5}, "real", (0.0, 10.0)),
    "rider lean": ({"lean": 1.0}, "osc", (1.0, 40.0)),
    "frame twist": ({"twist": 1.0}, "osc", (60.0, 600.0)),
    "bounce": ({"z": 1.0, "pitch": 0.3}, "osc", (5.0, 40.0)),
    "pitch": ({"pitch": 1.0, "z": 0.3}, "osc", (5.0, 60.0)),
    "front wheel hop": ({"fork": 1.0}, "any", (20.0, 600.0)),
    "rear wheel hop": ({"swingarm_angle": 1.0}, "any", (20.0, 600.0)),
    "rear drive line": ({"rear_spin": 1.0}, "real", (5.0, 3000.0)),
    "front spin": ({"front_spin": 1.0}, "real", (5.0, 3000.0)),
    "speed": ({"x": 1.0}, "real", (0.0, 5.0)),
    "rear lateral lag": ({"rear_Fy": 1.0}, "real", (5.0, 5000.0)),
    "rear aligning lag": ({"rear_Mz": 1.0}, "real", (5.0, 5000.0)),
    "front lateral lag": ({"front_Fy": 1.0}, "real", (5.0, 5000.0)),
    "front aligning lag": ({"front_Mz": 1.0}, "real", (5.0, 5000.0)),
}
COMPENSATOR = "compensator"
TYRE = ("rear_Fy", "rear_Mz", "front_Fy", "front_Mz")
CORNERING_COEFF_PER_RAD = 15.0  # typical C_alpha / Fz: tyre forces -> equivalent slip (rad)
TRAIL_M = 0.03  # typical pneumatic trail: aligning moments -> equivalent slip


def participation_vectors(eigvals, eigvecs, state_names, params):
    """Position-level, scaled coordinate amplitudes (complex, unit norm) of each eigenvector.

    Returns (k, len(COORDS)) complex for ``eigvecs`` (n_states(+extra), k); rows beyond
    ``len(state_names)`` (compensator states) are ignored.
    """
    from ._static import static_wheel_loads

    lam = np.asarray(eigvals)
    V = np.asarray(eigvecs)[: len(state_names)]
    front, rear = (float(x) for x in static_wheel_loads(params))
    rr = float(params.rear_tyre.rim_radius_m + params.rear_tyre.crown_radius_m)
    rf = float(params.front_tyre.rim_radius_m + params.front_tyre.crown_radius_m)
    k, t = CORNERING_COEFF_PER_RAD, TRAIL_M
    scale = {"rear_spin": rr, "front_spin": rf, "rear_Fy": 1 / (k * rear),
             "rear_Mz": 1 / (k * rear * t), "front_Fy": 1 / (k * front),
             "front_Mz": 1 / (k * front * t)}
    lam_safe = np.where(np.abs(lam) < 1.0, np.where(lam == 0, 1.0, lam / np.abs(lam)), lam)
    F = np.zeros((V.shape[1], len(COORDS)), dtype=complex)
    for j, c in enumerate(COORDS):
        if c in state_names:
            F[:, j] = V[state_names.index(c)]
        elif c in _FROM_RATE and _FROM_RATE[c] in state_names:
            F[:, j] = V[state_names.index(_FROM_RATE[c])] / lam_safe
        F[:, j] *= scale.get(c, 1.0)
        if c in ("rear_spin", "front_spin") and "u" in state_names:
            # wheel spin relative to rolling (R dphi - dx): the slip-like part of the motion
            F[:, j] -= V[state_names.index("u")] / lam_safe
    nrm = np.linalg.norm(F, axis=1, keepdims=True)
    return F / np.where(nrm == 0, 1.0, nrm)


def _osc(lam):
    return abs(lam.imag) > 1e-6 * max(1.0, abs(lam))


def _admits(kind, band, x):
    """Whether a template of ``kind`` ("osc", "real", "any") and ``band`` admits ``x``."""
    osc = _osc(x)
    if kind == "osc" and not osc or kind == "real" and osc:
        return False
    return band[0] <= (abs(x.imag) if osc else abs(x.real)) <= band[1]


def identify_modes(eigvals, eigvecs, state_names, params, templates=None):
    """Name each eigenvalue at one operating point.

    Returns a list of names, one per eigenvalue (a complex pair shares its name; eigenvalues
    no template claims are named ``"other"``)."""
    templates = TEMPLATES if templates is None else templates
    lam = np.asarray(eigvals)
    F = participation_vectors(lam, eigvecs, state_names, params)
    share = np.abs(F) ** 2
    is_tyre = np.array([c in TYRE for c in COORDS])
    tyre_frac = share[:, is_tyre].sum(axis=1)
    mech = share * ~is_tyre
    mech = mech / np.maximum(mech.sum(axis=1, keepdims=True), 1e-300)
    # one entry per complex pair (upper half) or real eigenvalue
    entries = [k for k, x in enumerate(lam) if np.isfinite(x) and x.imag >= -1e-12 * abs(x)
               and not (_osc(x) and x.imag < 0)]
    names = list(templates)
    score = np.full((len(names), len(entries)), -1e6)
    for i, n in enumerate(names):
        w, kind, band = templates[n]
        wv = np.array([w.get(c, 0.0) for c in COORDS])
        for j, k in enumerate(entries):
            if not _admits(kind, band, lam[k]):
                continue
            tyre_template = any(c in TYRE for c in w)
            score[i, j] = share[k] @ wv if tyre_template else (mech[k] @ wv) * (1 - tyre_frac[k])
    rows, cols = linear_sum_assignment(-score)
    out = ["other"] * len(lam)
    for i, j in zip(rows, cols, strict=True):
        if score[i, j] > 0.05:
            k = entries[j]
            out[k] = names[i]
            if _osc(lam[k]):  # the conjugate shares the name
                conj = int(np.argmin(np.abs(lam - np.conj(lam[k])) + (np.arange(len(lam)) == k)))
                out[conj] = names[i]
    return out


def _match(lam_a, F_a, lam_b, F_b):
    """Assignment of b's eigenvalues to a's (index into b for each a)."""
    d = np.abs(lam_a[:, None] - lam_b[None, :]) / (1.0 + np.abs(lam_a[:, None]))
    mac = np.abs(np.conj(F_a) @ F_b.T) ** 2  # unit vectors
    cost = d + (1.0 - mac)
    cost = np.where(np.isfinite(cost), cost, 1e6)
    r, c = linear_sum_assignment(cost)
    perm = np.empty(len(lam_a), dtype=int)
    perm[r] = c
    return perm


def _representative(lam, names, name):
    sel = [x for x, n in zip(lam, names, strict=True) if n == name and np.isfinite(x)]
    if not sel:
        return complex("nan")
    return max(sel, key=lambda x: (round(x.imag, 9), x.real))


class ModeTable(dict):
    """``{name: eigenvalue array over speed}`` plus ``names`` (per point, per eigenvalue)."""


def track_modes(eigvals, eigvecs, state_names, params, ref_index=-1, ref_names=None,
                ref_eigvals=None, ref_eigvecs=None):
    """Name and track modes along a 1-D sequence of operating points (e.g. speeds).

    Args:
        eigvals: (S, n) complex; NaN rows (failed trims) are skipped and named "failed".
        eigvecs: (S, n_rows, n) right eigenvectors (columns).
        state_names: the linearisation's state names (rows of ``eigvecs``).
        params: ``MotorcycleParams`` (static loads and wheel radii for the scaling).
        ref_index: the point whose modes are identified by :func:`identify_modes`.
        ref_names, ref_eigvals, ref_eigvecs: instead of identifying the reference point
            from the templates, name it by matching to an already-named eigen-set (used for
            the closed loop: its eigenvalues are matched to the nominal ones at the same
            point; unmatched ones are named ``"compensator"``).

    Returns:
        (table, names): ``table[name]`` is a (S,) complex array of the mode's representative
        eigenvalue; ``names[s][k]`` names eigenvalue k at point s.
    """
    lam = np.asarray(eigvals)
    vec = np.asarray(eigvecs)
    S, n = lam.shape
    ok = np.all(np.isfinite(lam), axis=1)
    if not ok.any():
        raise ComputationError("track_modes: no converged point in the sequence")
    ref = ref_index % S
    if not ok[ref]:
        ref = int(np.flatnonzero(ok)[-1] if ref_index < 0 else np.flatnonzero(ok)[0])
    F = [participation_vectors(lam[s], vec[s], state_names, params) if ok[s] else None
         for s in range(S)]
    if ref_names is None:
        names_ref = identify_modes(lam[ref], vec[ref], state_names, params)
    else:
        Fr = participation_vectors(ref_eigvals, ref_eigvecs, state_names, params)
        lam_r = np.asarray(ref_eigvals)
        perm = _match(lam[ref], F[ref], lam_r, Fr) if len(lam_r) == n else None
        if perm is None:  # sizes differ: assign the reference eigenvalues to a subset
            d = np.abs(lam_r[:, None] - lam[ref][None, :]) / (1.0 + np.abs(lam_r[:, None]))
            mac = np.abs(np.conj(Fr) @ F[ref].T) ** 2
            r, c = linear_sum_assignment(d + 1.0 - mac)
            names_ref = [COMPENSATOR] * n
            for i, j in zip(r, c, strict=True):
                names_ref[j] = ref_names[i]
        else:
            names_ref = [ref_names[p] for p in perm]
    names = [None] * S
    names[ref] = names_ref
    for direction in (-1, 1):
        prev = ref
        s = ref + direction
        while 0 <= s < S:
            if not ok[s]:
                names[s] = ["failed"] * n
            else:
                perm = _match(lam[prev], F[prev], lam[s], F[s])
                cur = ["other"] * n
                for i, j in enumerate(perm):
                    cur[j] = names[prev][i]
                names[s] = cur
                prev = s
            s += direction
    all_names = sorted({x for row in names for x in row} - {"failed", "other"},
                       key=lambda x: (list(TEMPLATES) + [COMPENSATOR]).index(x)
                       if x in TEMPLATES or x == COMPENSATOR else 99)
    table = ModeTable({nm: np.array([_representative(lam[s], names[s], nm) if ok[s]
                                     else complex("nan") for s in range(S)])
                       for nm in all_names})
    return table, names


def mode_summary(lam):
    """Eigenvalue -> dict(eigenvalue, frequency rad/s and Hz, damping ratio)."""
    lam = complex(lam)
    w = abs(lam.imag)
    zeta = float(damping_ratio(lam)) if abs(lam) > 0 else float("nan")
    return {"real_1_s": lam.real, "imag_rad_s": lam.imag, "frequency_rad_s": w,
            "frequency_hz": w / (2 * np.pi), "damping_ratio": zeta,
            "natural_frequency_rad_s": abs(lam)}


def grid_modes(res, params, ref_index=-1):
    """Named, tracked modes for every roll line of a :class:`GridResult`, nominal and
    controlled. Returns ``{"nominal": [table per roll], "controlled": [...],
    "names_nominal": [...], "names_controlled": [...]}``; a roll line on which no point
    converged gets empty tables and every eigenvalue named "failed" (the other lines are
    not affected)."""
    out = {"nominal": [], "controlled": [], "names_nominal": [], "names_controlled": []}
    names_state = res.lin_state_names
    en, vn = np.asarray(res.eig_nominal), np.asarray(res.vec_nominal)
    ec, vc = np.asarray(res.eig_controlled), np.asarray(res.vec_controlled)
    for i in range(en.shape[0]):
        ok = np.all(np.isfinite(en[i]), axis=1)
        if not ok.any():  # a line without a converged point: no modes, every point failed
            failed = [["failed"] * en.shape[2] for _ in range(en.shape[1])]
            for k, v in (("nominal", {}), ("controlled", {}), ("names_nominal", failed),
                         ("names_controlled", failed)):
                out[k].append(v)
            continue
        tn, nn = track_modes(en[i], vn[i], names_state, params, ref_index)
        ref = ref_index % en.shape[1]
        if not ok[ref]:
            ref = int(np.flatnonzero(ok)[-1])
        tc, nc = track_modes(ec[i], vc[i], names_state, params, ref, ref_names=nn[ref],
                             ref_eigvals=en[i, ref], ref_eigvecs=vn[i, ref])
        out["nominal"].append(tn)
        out["controlled"].append(tc)
        out["names_nominal"].append(nn)
        out["names_controlled"].append(nc)
    return out


def control_effect(loci, high_speed_m_s=50.0, low_speed_m_s=30.0):
    """What the loop changes along each roll line of a :func:`root_loci` result: per roll, a
    dict with ``weave_improved`` / ``compared`` (speeds where the controlled weave's damping
    ratio exceeds the nominal one, of the speeds where both are finite), the same at speeds
    >= ``high_speed_m_s`` (``weave_improved_high`` / ``compared_high``), the relative change
    of the wobble's damping ratio (zeta_ctl - zeta_nom) / zeta_nom per speed
    (``wobble_rel_change``, NaN where a side is missing), its largest magnitude
    (``wobble_max_rel_change``), its most negative value at speeds <= ``low_speed_m_s``
    (``wobble_low_min_rel_change``) and whether the controlled wobble is stable there
    (``wobble_low_stable``), and its largest magnitude above (``wobble_rest_max_rel_change``).
    Maxima over no speed are NaN."""
    speeds = np.asarray(loci["speeds_m_s"])

    def zeta(lam):
        return damping_ratio(lam)

    def extreme(f, x, where):
        return float(f(x[where])) if where.any() else float("nan")

    out = []
    for tn, tc in zip(loci["nominal"], loci["controlled"], strict=True):
        zn, zc = zeta(tn["weave"]), zeta(tc["weave"])
        ok = np.isfinite(zn) & np.isfinite(zc)
        hi = ok & (speeds >= high_speed_m_s)
        wn, wc = zeta(tn["wobble"]), zeta(tc["wobble"])
        rel = (wc - wn) / np.abs(wn)
        okw = np.isfinite(rel)
        low = okw & (speeds <= low_speed_m_s)
        out.append({
            "weave_improved": int(np.sum(zc[ok] > zn[ok])), "compared": int(ok.sum()),
            "weave_improved_high": int(np.sum(zc[hi] > zn[hi])), "compared_high": int(hi.sum()),
            "wobble_rel_change": np.where(okw, rel, np.nan),
            "wobble_max_rel_change": extreme(np.max, np.abs(rel), okw),
            "wobble_low_min_rel_change": extreme(np.min, rel, low),
            "wobble_low_stable": bool(np.all(tc["wobble"].real[low] < 0)),
            "wobble_rest_max_rel_change": extreme(np.max, np.abs(rel), okw & ~low)})
    return out


#: The lateral coordinates: weave, wobble and capsize are motions of these.
LATERAL = ("y", "yaw", "roll", "lean", "twist", "steer")
#: An eigenvector with less of its (mechanical, position-level) motion in the lateral
#: coordinates is an in-plane mode and never takes a lateral mode's name.
MIN_LATERAL_SHARE = 0.02
#: Shape checks of the modes the uncertainty analysis reports (docs/uncertainty.md, "Mode
#: names per sample"): ``name -> (coordinates, share)``: the shape score of an eigenvector
#: for the mode is the share of those coordinates in its lateral motion
#: (:func:`lateral_shares`): the weave and the capsize are motions of roll, yaw and lateral
#: displacement, the wobble an oscillation of the steering. A named eigenvector whose
#: score is below the share is *mixed* (e.g. a weave and a wobble at one frequency).
SHAPE_CHECKS = {
    "weave": (("roll", "yaw", "y"), 0.5),
    "wobble": (("steer",), 0.5),
    "capsize": (("roll", "yaw", "y"), 0.5),
}


def lateral_shares(eigvals, eigvecs, state_names, params):
    """``(shares, lateral)``: (k, len(COORDS)) the participation of each lateral
    coordinate in each eigenvector's lateral motion (rows sum to 1; other coordinates 0),
    and (k,) the lateral coordinates' share of its mechanical motion (tyre lags left out).
    Participation: :func:`participation_vectors`."""
    share = np.abs(participation_vectors(eigvals, eigvecs, state_names, params)) ** 2
    mech = share * ~np.array([c in TYRE for c in COORDS])
    lat = mech * np.array([c in LATERAL for c in COORDS])
    lat_sum = lat.sum(axis=1)
    return (lat / np.maximum(lat_sum[:, None], 1e-300),
            lat_sum / np.maximum(mech.sum(axis=1), 1e-300))


def shape_score(share_row, name):
    """The share of mode ``name``'s coordinates (:data:`SHAPE_CHECKS`) in one row of
    :func:`lateral_shares`."""
    return float(sum(share_row[COORDS.index(c)] for c in SHAPE_CHECKS[name][0]))


def check_mode_names(eigvals, eigvecs, state_names, params, named, modes=None):
    """Name the modes ``modes`` (default: those of :data:`SHAPE_CHECKS`) at one point
    from the eigenvectors, and compare with the names ``named`` (``{mode: eigenvalue}``,
    e.g. continued along speed from another point).

    The names go to eigenvalues (one per complex pair) by a linear assignment that
    maximises the total share of the modes' coordinates in all the mechanical motion
    (:func:`shape_score` times the lateral share), each mode admitting only
    eigenvalues of its kind and band (:data:`TEMPLATES`) with at least
    :data:`MIN_LATERAL_SHARE` of their motion lateral (and the wobble only those with more
    steer than frame twist: the others are the frame-twist mode). So where a weave and a
    wobble meet
    at one frequency and mix, the eigenvector with more steer is the wobble.

    Returns ``(checked, status, mixed)``: ``checked[mode]`` the eigenvalue (complex, NaN
    when no eigenvalue qualifies); ``status[mode]``: ``"kept"`` (the eigenvalue of
    ``named``), ``"renamed"`` (another) or ``"missing"``; ``mixed[mode]``: the shape
    score is below the mode's share in :data:`SHAPE_CHECKS`."""
    modes = tuple(SHAPE_CHECKS) if modes is None else tuple(modes)
    lam = np.asarray(eigvals)
    nan = complex("nan")
    if not np.all(np.isfinite(lam)):
        return ({m: nan for m in modes}, {m: "missing" for m in modes},
                {m: False for m in modes})
    share, lateral = lateral_shares(lam, eigvecs, state_names, params)
    entries = [k for k, x in enumerate(lam) if not (_osc(x) and x.imag < 0)]
    score = np.full((len(modes), len(entries)), -1e6)
    for i, m in enumerate(modes):
        _w, kind, band = TEMPLATES[m]
        for j, k in enumerate(entries):
            if not _admits(kind, band, lam[k]):
                continue
            if lateral[k] < MIN_LATERAL_SHARE:
                continue
            if m == "wobble" and share[k][COORDS.index("twist")] >= share[k][
                    COORDS.index("steer")]:
                continue  # more frame twist than steer: the frame-twist mode
            score[i, j] = shape_score(share[k], m) * lateral[k]  # of all the motion
    rows, cols = linear_sum_assignment(-score)
    checked = {m: nan for m in modes}
    status = {m: "missing" for m in modes}
    mixed = {m: False for m in modes}
    for i, j in zip(rows, cols, strict=True):
        if score[i, j] < 0:
            continue
        m, k = modes[i], entries[j]
        checked[m] = complex(lam[k])
        ref = complex(named.get(m, nan))
        same = np.isfinite(ref) and min(abs(ref - lam[k]), abs(ref - np.conj(lam[k]))) \
            <= 1e-9 * max(1.0, abs(lam[k]))
        status[m] = "kept" if same else "renamed"
        mixed[m] = shape_score(share[k], m) < SHAPE_CHECKS[m][1]
    return checked, status, mixed
