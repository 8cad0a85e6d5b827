"""Parameter sets drawn from the provenance of the parameter file (docs/uncertainty.md).

Every value of the file carries a provenance kind, and each kind a stated relative
(1 sigma) uncertainty (:data:`KIND_RELATIVE_UNCERTAINTY`: measured 5 %, derived 10 %,
estimate 30 %). Per scalar value x0 (a point's x and z separately), sigma = scale x
rel(kind), drawn by the rule of its schema entry (:meth:`ParameterSpec.sampling_rule`):

- ``pos`` / ``nonneg`` values (masses, inertias, stiffnesses, dampings, lengths, ...):
  log-normal, x = x0 exp(sigma z): positive, median x0, first-order s.d. sigma |x0|;
- values bounded to an open interval (lo, hi) (caster, tilts of inertia axes, the rear
  unit's bump/rebound angles): logit-normal on (lo, hi) with first-order s.d.
  sigma |x0|;
- the others (point coordinates, offsets, the tyre coefficients): normal, s.d. sigma |x0|;
- the identified values (``gsxr1000_identified.toml``) keep their kind's sigma and are
  bounded to the identification's physical range;
- a draw that breaks a physical bound the kinds cannot express is rejected and redrawn,
  and counted (``rejected``): a body's inertia tensor must be positive definite with
  principal moments that satisfy the triangle inequality, and theta_bump < theta_rebound;
- held at their value (:data:`DEFAULT_FIXED`): gravity, and the rear unit's free length,
  which the ride-height calibration fixes (its 30 % "estimate" would move the static
  swing-arm angle by 3.1 rad/m x 0.1 m = 0.3 rad).
"""

import math

import equinox as eqx
import numpy as np

from .._limits import check_range
from ._load import (
    KIND_RELATIVE_UNCERTAINTY,
    identification_file,
    parameter_provenance,
    parameter_values,
    read_calibration,
)
from ._records import BODY_NAMES
from ._schema import COMPONENTS, SCHEMA, split_key, unknown_keys

#: held at their value by default: gravity, and the free length the calibration fixes
DEFAULT_FIXED = ("environment.gravity", "rear_unit.free_length")


def sampling_rules(fixed=DEFAULT_FIXED, relative_uncertainty=None, parameter_file=None):
    """``{key: (rel, rule, lo, hi)}`` for every sampled key: the kinds of
    ``parameter_file`` (default the shipped file), the identification's ranges only for
    the shipped file (they bound the values fitted to it)."""
    rel_kind = KIND_RELATIVE_UNCERTAINTY if relative_uncertainty is None else relative_uncertainty
    prov = parameter_provenance(parameter_file)
    ranges = {}
    if parameter_file is None and identification_file().exists():
        for k, e in read_calibration(identification_file()).items():
            if "range" in e:
                ranges[k] = tuple(float(v) for v in e["range"])
    rules = {}
    for k, spec in SCHEMA.items():
        if k in fixed or spec.shape and all(f"{k}[{c}]" in fixed for c in COMPONENTS):
            continue
        rel = float(rel_kind[prov[k]["kind"]])
        lo, hi = ranges.get(k, (-math.inf, math.inf))
        rule, r_lo, r_hi = spec.sampling_rule()  # the physical range, from the schema
        rules[k] = (rel, rule, max(lo, r_lo), min(hi, r_hi))
    return rules


def _draw(x0, rel, rule, lo, hi, z):
    s = rel * np.abs(x0)
    if rule == "lognormal":
        return x0 * np.exp(rel * z)
    if rule == "logit":
        t0 = (x0 - lo) / (hi - lo)
        u = np.log(t0 / (1 - t0)) + z * s / ((hi - lo) * t0 * (1 - t0))
        return lo + (hi - lo) / (1 + np.exp(-u))
    return x0 + s * z


def _violation(draw, x0, rules):
    """The first physical bound ``draw`` breaks (a short name), or None."""
    for k, (_rel, _rule, lo, hi) in rules.items():
        if not (np.all((draw[k] > lo) & (draw[k] < hi)) or np.all(draw[k] == x0[k])):
            return f"range of {k}"
    for b in BODY_NAMES:
        g = f"bodies.{b}."
        t = np.array([[draw[g + "I_roll"], 0, draw[g + "I_roll_yaw"]],
                      [0, draw[g + "I_pitch"], 0],
                      [draw[g + "I_roll_yaw"], 0, draw[g + "I_yaw"]]], dtype=float)
        ev = np.linalg.eigvalsh(t)
        if ev[0] <= 0:
            return f"{b} inertia not positive definite"
        if ev[2] > ev[0] + ev[1]:
            return f"{b} inertia triangle inequality"
    if not draw["rear_unit.theta_bump"] < draw["rear_unit.theta_rebound"]:
        return "theta_bump < theta_rebound"
    return None


class ParameterSamples(eqx.Module):
    """Parameter sets drawn by :func:`sample_parameters`.

    ``values``: ``{dotted key: (N, ...) array}`` (every key of the file; fixed keys
    repeated); ``sampled``: the keys that were drawn (not the fixed ones, nor those whose
    value is zero: a relative uncertainty of zero is zero); ``rejected``: draws redrawn because
    they broke a physical bound, ``rejected_by``: ``((bound, count), ...)``; ``seed``,
    ``scale``."""

    values: dict
    sampled: tuple = eqx.field(static=True)
    rejected: int = eqx.field(static=True)
    rejected_by: tuple = eqx.field(static=True)
    seed: int = eqx.field(static=True)
    scale: float = eqx.field(static=True)

    @property
    def n(self):
        return int(next(iter(self.values.values())).shape[0])


def _check_inside(x0, rules):
    """Every sampled value must lie inside the interval its draws are bounded to (else
    every draw would be rejected)."""
    for k, (_rel, rule, lo, hi) in rules.items():
        v = x0[k]
        if np.all(v == 0) and rule != "logit":
            continue  # a zero has no spread
        if not np.all((v > lo) & (v < hi)):
            raise ValueError(f"`params`: {k} = {np.round(v, 6).tolist()} lies outside "
                             f"({lo:g}, {hi:g}), the interval its draws are bounded to "
                             f"(its physical range, or the identification's range for the "
                             f"shipped file); hold it with `fixed` (CLI: --fix {k})")


def sample_parameters(params, n_samples, seed=0, scale=1.0, fixed=DEFAULT_FIXED,
                      relative_uncertainty=None, parameter_file=None):
    """Draw ``n_samples`` parameter sets around ``params`` from the provenance
    uncertainties (rules: module docstring), seeded (``numpy.random.default_rng(seed)``).

    Args:
        params: ``MotorcycleParams``, the point the draws are centred on.
        n_samples: number of sets (>= 1).
        seed: integer seed; the same seed gives the same sets.
        scale: multiplies every relative uncertainty (> 0; e.g. 0.1 for the first-order
            cross-check).
        fixed: keys held at their value; a key may name one coordinate of a point
            (``points.p6[x]``, :data:`~motovg_jax.params.SCALAR_KEYS`).
        relative_uncertainty: ``{kind: rel}`` instead of the file's statement.
        parameter_file: the parameter file whose provenance kinds set each value's
            sigma (default: the shipped file; the identification's ranges bound only
            its draws). ``params`` need not be that file's values.

    Returns:
        :class:`ParameterSamples`.
    """
    if isinstance(n_samples, bool) or not isinstance(n_samples, (int, np.integer)) \
            or n_samples < 1:
        raise ValueError(f"`n_samples` must be an integer >= 1, got {n_samples!r}")
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(f"`seed` must be an integer >= 0, got {seed!r}")
    check_range("scale", scale, 0.0, 10.0, "", lo_open=True)
    unknown = unknown_keys(fixed)
    if unknown:
        raise ValueError(f"`fixed`: unknown parameter key(s) {unknown} (keys: PARAMETER_KEYS; "
                         "a point's coordinate as points.pN[x] or [z])")
    rules = sampling_rules(tuple(fixed), relative_uncertainty, parameter_file)
    held = [split_key(k) for k in fixed if split_key(k)[1] is not None]  # one coordinate
    x0 = {k: np.asarray(v, dtype=float) for k, v in parameter_values(params).items()}
    _check_inside(x0, rules)
    rng = np.random.default_rng(int(seed))
    out = {k: np.empty((n_samples,) + v.shape) for k, v in x0.items()}
    rejected, i, why = 0, 0, {}
    while i < n_samples:
        draw = {}
        for k, v in x0.items():
            if k in rules:
                rel, rule, lo, hi = rules[k]
                draw[k] = _draw(v, rel * scale, rule, lo, hi, rng.standard_normal(v.shape))
            else:
                draw[k] = v
        for k, c in held:
            draw[k] = draw[k].copy()
            draw[k][c] = x0[k][c]
        bad = _violation(draw, x0, rules)
        if bad is None:
            for k, v in draw.items():
                out[k][i] = v
            i += 1
        else:
            rejected += 1
            why[bad] = why.get(bad, 0) + 1
            if rejected > 20 * n_samples + 100:
                raise ValueError(f"sample_parameters: {rejected} draws broke a physical "
                                 f"bound for {i} accepted: lower `scale` (now {scale:g})")
    # a zero has no spread (relative statements): listed as sampled only what varies
    varied = tuple(k for k in rules if np.any(x0[k] != 0))
    return ParameterSamples(values=out, sampled=varied, rejected=rejected,
                            rejected_by=tuple(sorted(why.items(), key=lambda kv: -kv[1])),
                            seed=int(seed), scale=float(scale))
