"""Uncertainty bands from the parameter file's provenance (docs/uncertainty.md).

:func:`~motovg_jax.params.sample_parameters` draws parameter sets from the provenance
(the rules live with the parameters: :mod:`motovg_jax.params._sampling`), and
:func:`uncertainty` runs each through trim -> linearise -> eig along a speed line (the
parameter-set sweep, split over every device: ``motovg_jax._shard``), names the modes and
reduces them to quantiles, stability probabilities and, with K(s), the probability that
the compensator improves the weave damping.

With z ~ N(0, 1) independent, the first-order variance of an output q is
sum_i (dq/dx_i)^2 sigma_i^2 x0_i^2 (:func:`first_order_variance`), to be compared with the
Monte Carlo variance for small ``scale``.
"""


import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from .._limits import check_roll_rad, check_speed
from ..params import parameter_values
from ..params._sampling import (
    DEFAULT_FIXED,
    ParameterSamples,
    sample_parameters,
    sampling_rules,
)
from ._pipeline import damping_ratio

#: Values not sampled by default (see the module docstring).
#: Parameter sets per device per compiled call (the last call is padded): one program
#: serves every number of samples.
SET_CHUNK = 16
#: The speed line of the bands (Fig. 9: 7 -> 75 m/s), continued down from the top.
BAND_LOW_M_S = 7.0
BAND_TOP_M_S = 75.0
#: Modes reported.
MODES = ("weave", "wobble", "capsize")
QUANTILES = (0.05, 0.5, 0.95)


def sampled_models(model, samples):
    """``model`` with its parameters replaced by the stacked draws (every parameter leaf
    with a leading sample axis), for :func:`sweep_parameter_sets`."""
    from ..params import assemble_parameters

    stacked = jax.vmap(assemble_parameters)({k: np.asarray(v) for k, v in
                                             samples.values.items()})
    n = jax.tree.leaves(stacked)[0].shape[0]
    # the model's own array leaves (its damper coupling) get the sample axis too
    return eqx.tree_at(lambda m: (m.params, m.damper_coupling), model,
                       (stacked, jnp.broadcast_to(model.damper_coupling, (n,))))


def band_speeds(speed_m_s, n_speeds):
    """The speed line of :func:`uncertainty`: ``n_speeds`` speeds from min(7, speed) to
    max(75, speed) m/s with the operating point on it (``n_speeds = 1``: the point
    only). Returns ``(speeds, index of the point)``."""
    if n_speeds == 1:
        return np.array([float(speed_m_s)]), 0
    lo, top = min(BAND_LOW_M_S, speed_m_s), max(BAND_TOP_M_S, speed_m_s)
    s = np.linspace(lo, top, n_speeds)
    k = int(np.argmin(np.abs(s - speed_m_s)))
    s[k] = speed_m_s
    return s, k


def _quantities(lam):
    lam = np.asarray(lam)
    with np.errstate(invalid="ignore", divide="ignore"):
        return {"real_1_s": lam.real, "frequency_rad_s": np.abs(lam.imag),
                "damping_ratio": damping_ratio(lam)}


def uncertainty(model, speed_m_s=75.0, roll_rad=float(np.deg2rad(15.0)), n_samples=1000,
                seed=0, scale=1.0, controlled=False, comp=None, da0_m=0.015, n_speeds=24,
                fixed=DEFAULT_FIXED, relative_uncertainty=None, devices=None,
                progress=False, parameter_file=None, check_names=True):
    """Monte Carlo over the provenance uncertainties at one operating point, with bands
    along the speed line (:func:`band_speeds`).

    Each of ``n_samples`` parameter sets (:func:`sample_parameters` around
    ``model.params``) is trimmed, linearised and eigen-analysed along the line at
    ``roll_rad`` (:func:`sweep_parameter_sets` in chunks of :data:`SET_CHUNK` sets per
    device, split over ``devices``), its modes named from the top speed down
    (:func:`grid_modes`) and, with ``check_names`` (default), the weave, wobble and
    capsize at the operating point named again in every sample from its eigenvectors
    (:func:`check_mode_names`), for each mode whose name the rule reproduces on the
    nominal machine at that point (``check_names=False``: the names by continuation
    alone; the bands always use them).

    Returns a dict (JSON-able, arrays as lists):

    - ``point``: the operating point; ``n_samples``, ``seed``, ``scale``, ``sampled``
      (number of parameter keys that vary), ``sampled_scalars`` (their non-zero scalars),
      ``rejected`` (draws redrawn), ``rejected_by``, ``n_devices``;
    - ``failed``: ``{"trim": samples whose trim at the point did not converge,
      "nominal": {mode: samples where it was not found}, ...}`` — every probability and
      quantile is over the samples where the quantity exists, and its count is given;
    - ``nominal`` (and ``controlled`` when asked): per mode the quantiles (5/50/95 %) of
      the real part (1/s), frequency (rad/s) and damping ratio at the point, ``p_stable``
      (share of the found samples with Re < 0), ``n``;
    - ``p_k_improves_weave`` (controlled): share of the samples where both weaves exist
      and the controlled damping ratio is larger;
    - ``bands``: per speed the quantiles of the weave and wobble real parts and
      frequencies (nominal and controlled);
    - ``mode_check``: per case and mode, ``checked`` (whether the rule was applied: it
      reproduces the nominal machine's name at the point) and how many converged samples
      kept the name continued from the top speed (``kept``), had it moved to another
      eigenvalue (``renamed``) or have no eigenvalue of that shape (``missing``), and
      ``mixed``; ``continued``: the point's quantiles and P(stable) with the names by
      continuation alone, for comparison (both only with ``check_names``);
    - ``samples``: per sample and mode the eigenvalue at the point (NaN where missing;
      for the histograms) — stripped from the JSON by the CLI unless asked.
    """
    from .._shard import batch_devices
    from ..control import CompensatorParams
    from ._grid import sweep_parameter_sets
    from ._modes import check_mode_names, grid_modes

    check_speed(speed_m_s, "speed_m_s")
    check_roll_rad(roll_rad, "roll_rad")
    if isinstance(n_speeds, bool) or not isinstance(n_speeds, (int, np.integer)) \
            or not 1 <= n_speeds <= 200:
        raise ValueError(f"`n_speeds` must be an integer in [1, 200], got {n_speeds!r}")
    from tqdm.auto import tqdm

    comp = CompensatorParams() if comp is None else comp
    devs = batch_devices(devices)
    samples = sample_parameters(model.params, n_samples, seed, scale, fixed,
                                relative_uncertainty, parameter_file)
    speeds, k_pt = band_speeds(float(speed_m_s), int(n_speeds))
    chunk = SET_CHUNK * len(devs)
    names = ("nominal", "controlled")
    continued = {m: {c: np.full((n_samples, speeds.size), np.nan + 0j) for c in names}
                 for m in MODES}
    status = {m: {c: np.full(n_samples, "", dtype=object) for c in names} for m in MODES}
    checked = {m: {c: np.full(n_samples, np.nan + 0j) for c in names} for m in MODES}
    converged = np.zeros((n_samples, speeds.size), dtype=bool)

    def run(part):
        res = sweep_parameter_sets(sampled_models(model, part), speeds, [roll_rad], da0_m,
                                   comp, devices=devs)
        return jax.tree.map(np.asarray, res)

    def sample(res, j):
        one = jax.tree.map(lambda a, j=j: a if a.ndim < 2 else a[j], res)
        gm = grid_modes(one, model.params)
        tables = {c: {m: np.asarray(gm[c][0][m]) for m in MODES if m in gm[c][0]}
                  for c in names}
        if not check_names:
            return one, tables, None
        point = {}
        for c in names:
            eig = np.asarray(one.eig_nominal if c == "nominal" else one.eig_controlled)[0]
            vec = np.asarray(one.vec_nominal if c == "nominal" else one.vec_controlled)[0]
            named = {m: t[k_pt] for m, t in tables[c].items()}
            point[c] = check_mode_names(eig[k_pt], vec[k_pt], one.lin_state_names,
                                        model.params, named, MODES)
        return one, tables, point

    applicable = None
    if check_names:  # the rule is used for a mode only where it gives the nominal
        # machine's own (continued) name at this point
        x0 = {k: np.asarray(v) for k, v in parameter_values(model.params).items()}
        nominal_part = ParameterSamples(
            values={k: np.broadcast_to(v, (chunk,) + v.shape) for k, v in x0.items()},
            sampled=(), rejected=0, rejected_by=(), seed=0, scale=0.0)
        _one, _tables, nominal_point = sample(run(nominal_part), 0)
        applicable = {c: {m: nominal_point[c][1][m] == "kept" for m in MODES} for c in names}
    for c0 in tqdm(range(0, n_samples, chunk), desc="uncertainty (parameter sets)",
                   disable=not progress):
        idx = np.arange(c0, c0 + chunk)
        idx = np.minimum(idx, n_samples - 1)  # the last chunk padded by repetition
        part = ParameterSamples(values={k: v[idx] for k, v in samples.values.items()},
                                sampled=samples.sampled, rejected=0, rejected_by=(),
                                seed=samples.seed,
                                scale=samples.scale)
        res = run(part)
        for j in range(min(chunk, n_samples - c0)):
            one, tables, point = sample(res, j)
            converged[c0 + j] = np.asarray(one.converged[0])
            for c in names:
                for m, t in tables[c].items():
                    continued[m][c][c0 + j] = t
                if point is None:
                    continue
                chk, st, mx = point[c]
                for m in MODES:
                    checked[m][c][c0 + j] = chk[m]
                    status[m][c][c0 + j] = st[m] + ("/mixed" if mx[m] else "")
    args = (converged, k_pt, speeds, samples, controlled, devs, float(speed_m_s),
            float(roll_rad), float(da0_m))
    if not check_names:
        return _summarise(continued, *args)
    lam = {m: {c: continued[m][c].copy() for c in names} for m in MODES}
    for m in MODES:
        for c in names:
            if applicable[c][m]:
                lam[m][c][:, k_pt] = checked[m][c]
    out = _summarise(lam, *args)
    ref = _summarise(continued, *args)
    out["continued"] = {c: ref[c] for c in ("nominal", "controlled") if c in ref}
    if "p_k_improves_weave" in ref:
        out["continued"]["p_k_improves_weave"] = ref["p_k_improves_weave"]
    ok = converged[:, k_pt]
    out["mode_check"] = {
        c: {m: ({"checked": True,
                 "kept": _count(ok, status[m][c], "kept"),
                 "renamed": _count(ok, status[m][c], "renamed"),
                 "missing": _count(ok, status[m][c], "missing"),
                 "mixed": _count(ok, status[m][c], "/mixed")}
                if applicable[c][m] else
                {"checked": False,
                 "why": "the shape rule does not give the nominal machine's own name "
                        "at this point; the names by continuation are used"})
            for m in MODES}
        for c in (("nominal", "controlled") if controlled else ("nominal",))}
    return out


def _count(ok, st, what):
    """Converged samples whose status (``kept``/``renamed``/``missing``, ``/mixed``
    appended for a mixed shape) starts with ``what`` (or, for ``/mixed``, has it)."""
    st = st.astype(str)
    hit = np.char.endswith(st, what) if what.startswith("/") else np.char.startswith(st, what)
    return int(np.sum(ok & hit))


def _q(x):
    x = x[np.isfinite(x)]
    if x.size == 0:
        return {"q05": None, "q50": None, "q95": None}
    q = np.quantile(x, QUANTILES)
    return {"q05": float(q[0]), "q50": float(q[1]), "q95": float(q[2])}


def _summarise(lam, converged, k, speeds, samples, controlled, devs, speed, roll, da0):
    cases = ("nominal", "controlled") if controlled else ("nominal",)
    n = converged.shape[0]
    out = {"point": {"speed_m_s": speed, "roll_deg": float(np.rad2deg(roll)), "da0_m": da0},
           "n_samples": n, "seed": samples.seed, "scale": samples.scale,
           "sampled": len(samples.sampled),
           "sampled_scalars": int(sum(np.count_nonzero(samples.values[k][0] != 0)
                                      for k in samples.sampled)),
           "rejected": samples.rejected,
           "rejected_by": dict(samples.rejected_by),
           "n_devices": len(devs), "quantiles": list(QUANTILES),
           "speeds_m_s": speeds.tolist(),
           "failed": {"trim": int(np.sum(~converged[:, k]))}}
    for c in cases:
        out["failed"][c] = {m: int(np.sum(converged[:, k] & ~np.isfinite(lam[m][c][:, k])))
                            for m in MODES}
        block = {}
        for m in MODES:
            v = lam[m][c][:, k]
            ok = np.isfinite(v)
            q = _quantities(v[ok])
            block[m] = {name: _q(x) for name, x in q.items()}
            block[m]["n"] = int(ok.sum())
            block[m]["p_stable"] = float(np.mean(v[ok].real < 0)) if ok.any() else None
        out[c] = block
    if controlled:
        wn, wc = lam["weave"]["nominal"][:, k], lam["weave"]["controlled"][:, k]
        ok = np.isfinite(wn) & np.isfinite(wc)
        zn, zc = _quantities(wn[ok])["damping_ratio"], _quantities(wc[ok])["damping_ratio"]
        out["p_k_improves_weave"] = float(np.mean(zc > zn)) if ok.any() else None
        out["n_k_compared"] = int(ok.sum())
    bands = {}
    for c in cases:
        bands[c] = {}
        for m in MODES:
            v = lam[m][c]
            qs = [_quantities(v[:, s]) for s in range(speeds.size)]
            bands[c][m] = {q: {name: [_q(qq[q])[name] for qq in qs]
                               for name in ("q05", "q50", "q95")}
                           for q in ("real_1_s", "frequency_rad_s")}
            bands[c][m]["n"] = [int(np.isfinite(v[:, s]).sum()) for s in range(speeds.size)]
    out["bands"] = bands
    out["samples"] = {c: {m: lam[m][c][:, k] for m in MODES} for c in cases}
    return out


def first_order_variance(sens, mode, quantity="real_1_s", scale=1.0, fixed=DEFAULT_FIXED,
                         relative_uncertainty=None, parameter_file=None):
    """First-order (linearised) variance of ``quantity`` of ``mode`` under the sampling of
    :func:`sample_parameters`: sum_i (dq/dx_i)^2 (scale rel_i x0_i)^2 over the sampled
    values, from a :class:`ModeSensitivities` at the same point."""
    rules = sampling_rules(tuple(fixed), relative_uncertainty, parameter_file)
    d = sens.derivative(mode, quantity)
    var = 0.0
    for i, key in enumerate(sens.keys):
        base = key.split("[")[0]
        if base in rules and key not in fixed:
            sigma = scale * rules[base][0] * abs(float(sens.values[i]))
            var += (float(d[i]) * sigma) ** 2
    return var
