"""Robust design: the design objective over parameter sets drawn from the provenance, and
the held-out report (docs/design.md, "Robust design").

Each drawn machine gets its own mode references and trims by continuation from the
nominal one (the parameters moved along the straight line in a few steps, the design held),
its own uncontrolled wobble damping (the wobble constraint's reference), ride-height
reference and design-point weave reference (the reference design's own weave damping at
the forced point on that machine); the actuator's limits and rating are the actuator's,
the same for every machine. The held-out report names the weave and the wobble by their
shapes at every point of every set (:func:`mode_names_along`) and counts the weave the
shapes name where the followed one is another mode.
:func:`~motovg_jax.design.optimise` with ``robust=`` maximises the mean over the sets
of the worst-case weave damping, feasible only where every set is.
"""

import dataclasses

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from ..analysis import (
    DISTANCE_STATES,
    ForcingSpec,
    check_mode_names,
    closed_loop_matrix,
    damping_ratio,
    linearise,
    operating_point,
)
from ..control import CompensatorParams
from ..models import Inputs
from ._landscape import continue_spec
from ._optimise import ProblemSet, evaluate_design
from ._variables import (
    BLEND_VARS,
    COMPENSATOR_VARS,
    NO_CONTROL_DESIGN,
    apply_design,
    check_design,
    design_vector,
    index_of,
)

#: how :func:`robust_sets` sets each machine's references (the demand budget, the
#: design-point weave reference, the wobble margin): ``"per_set"`` the reference design's
#: own on that machine (:func:`per_set_config`), ``"nominal"`` the nominal machine's
REFERENCE_RULES = ("per_set", "nominal")
_OPERATING_POINT = eqx.filter_jit(operating_point)
_LINEARISE = eqx.filter_jit(linearise)


def sample_models(model, samples):
    """One model per draw of ``samples`` (:class:`~motovg_jax.params.ParameterSamples`):
    ``model`` with its parameters replaced (a list, in the draws' order)."""
    from ..params import assemble_parameters

    return [eqx.tree_at(lambda m: m.params, model, assemble_parameters(
        {k: np.asarray(v[j]) for k, v in samples.values.items()})) for j in range(samples.n)]


def _between(model_a, model_b, t):
    """The model whose float arrays lie a fraction ``t`` of the way from a's to b's."""
    a, static = eqx.partition(model_a, eqx.is_inexact_array)
    b, _ = eqx.partition(model_b, eqx.is_inexact_array)
    return eqx.combine(jax.tree.map(lambda p, q: p + t * (q - p), a, b), static)


def continue_to_model(model, spec, cfg, swingarm_ref, target, x, n_steps=4,
                      forcing=ForcingSpec(), free=COMPENSATOR_VARS):
    """``(spec, evaluation)`` of design ``x`` on the machine ``target``: the references
    and trims of ``spec`` (valid for ``x`` on ``model``) followed along the straight line
    of the parameters in ``n_steps`` evaluations."""
    ev = None
    for t in np.linspace(0.0, 1.0, n_steps + 1)[1:]:
        ev = evaluate_design(x, _between(model, target, t), spec, cfg, swingarm_ref,
                             forcing, free=free)
        spec = spec.moved_to(ev)
    return spec, ev


def robust_sets(model, spec, cfg, swingarm_ref, models, x_ref=None, n_steps=8,
                forcing=ForcingSpec(), free=COMPENSATOR_VARS, progress=False,
                on_failure="raise", references="per_set"):
    """A :class:`~motovg_jax.design.ProblemSet` per machine of ``models`` (e.g.
    :func:`sample_models`) for a robust objective.

    ``spec`` holds the references and trims of the design ``x_ref`` (default the paper's)
    on ``model``. For each machine: those continued onto it (:func:`continue_to_model`);
    its uncontrolled wobble damping (no control, :data:`NO_CONTROL_DESIGN` with ``x_ref``'s
    offset and mounts, references continued from ``x_ref``) as the wobble constraint's
    reference; ``x_ref``'s trimmed swing-arm angles on it as the ride-height reference;
    ``cfg`` unchanged. ``free`` selects the compiled program (use the study's).

    ``on_failure``: ``"raise"`` (default) or ``"skip"``: a machine whose continuation
    fails (a trim that does not converge at some point: the drawn machine cannot hold that
    speed and roll, or the continuation lost it) is left out; the returned list's
    ``skipped`` attribute then names them as ``(index, reason)``.

    Raises:
        ValueError: naming the machine whose continuation failed (``on_failure="raise"``).
    """
    if on_failure not in ("raise", "skip"):
        raise ValueError(f"`on_failure` must be 'raise' or 'skip', got {on_failure!r}")
    if references not in REFERENCE_RULES:
        raise ValueError(f"`references` must be one of {REFERENCE_RULES}, got "
                         f"{references!r}")
    from tqdm.auto import tqdm

    x_ref = design_vector() if x_ref is None else check_design(x_ref)
    x_nc = np.array(x_ref, dtype=float)
    for k in ("kc_m_rad",) + BLEND_VARS:  # no gains: K = 0
        x_nc[index_of(k)[0]] = NO_CONTROL_DESIGN[k]
    out, skipped = _Sets(), []
    for j, m in enumerate(tqdm(models, desc="robust sets", disable=not progress)):
        try:
            sp, ev = continue_to_model(model, spec, cfg, swingarm_ref, m, x_ref, n_steps,
                                       forcing, free)
            sp_nc = continue_spec(m, sp, cfg, ev.outputs[:, 3], x_ref, x_nc, n_steps,
                                  forcing, free)
            ev_nc = evaluate_design(x_nc, m, sp_nc, cfg, ev.outputs[:, 3], forcing, free=free)
        except ValueError as e:
            why = str(e).splitlines()[0]
            if on_failure == "raise":
                raise ValueError(f"parameter set {j}: {why}") from None
            skipped.append((j, why[:200]))
            continue
        sp = eqx.tree_at(lambda s: s.zeta_wobble_nominal, sp,
                         jnp.asarray(ev_nc.outputs[:, 1]))
        cfg_j = cfg if references == "nominal" else per_set_config(
            cfg, ev.outputs, ev_nc.outputs[:, 1])
        out.append(ProblemSet(model=m, spec=sp, cfg=cfg_j,
                              swingarm_ref=jnp.asarray(ev.outputs[:, 3])))
    out.skipped = skipped
    return out


def per_set_config(cfg, outputs_ref, zeta_wobble_uncontrolled):
    """``cfg`` with every reference :func:`~motovg_jax.design.make_config` derives from
    the reference design re-derived on one drawn machine (docs/design.md "Robust design,
    second protocol"): from the reference design's outputs there ``outputs_ref`` (P, 8),
    the demand references (their largest over the points with ``"envelope"`` limits, else
    at the forced point), the design-point weave reference, and the wobble margin raised
    to the reference design's own largest drop below ``zeta_wobble_uncontrolled`` (P,)
    (no control on that machine), so that the reference design is feasible on every set.
    The values are arrays, not floats: the loss program traces them (one program for
    every set)."""
    out = np.asarray(outputs_ref, dtype=float)
    o = np.nanmax(out, axis=0) if cfg.actuator_limits == "envelope" else out[cfg.forcing_index]
    drop = float(np.nanmax(np.asarray(zeta_wobble_uncontrolled) - out[:, 1]))
    f64 = lambda v: jnp.asarray(v, dtype=jnp.float64)  # noqa: E731
    return dataclasses.replace(
        cfg, da_ref_m=f64(o[4]), va_ref_m_s=f64(o[5]), force_ref_N=f64(o[6]),
        power_ref_W=f64(o[7]), forced_weave_ref=f64(out[cfg.forcing_index, 0]),
        wobble_margin=f64(max(float(cfg.wobble_margin), drop + 1e-12)))


class _Sets(list):
    """A list of :class:`~motovg_jax.design.ProblemSet` with the ``skipped`` machines."""

    skipped = ()


def mode_names_along(model, x, ev, spec):
    """The weave and the wobble of design ``x`` on ``model`` named by their shapes at
    every point of its evaluation ``ev`` on ``spec`` (the trims ``ev.trim_y``; the closed
    loop's eigenvectors, :func:`~motovg_jax.analysis.check_mode_names`) against the
    eigenvalues the evaluation followed: ``{mode: (status (P,) "kept" / "renamed" /
    "missing", the shape-named eigenvalue (P,) complex, NaN where missing)}``."""
    m, c = apply_design(model, CompensatorParams(), np.asarray(x, dtype=float))
    da0 = float(x[index_of("da0_m")[0]])
    out = {k: (np.full(spec.n_points, "missing", dtype=object),
               np.full(spec.n_points, np.nan + 0j)) for k in ("weave", "wobble")}
    for i in range(spec.n_points):
        tr = _OPERATING_POINT(m, jnp.float64(spec.speeds_m_s[i]),
                              jnp.float64(spec.rolls_rad[i]), Inputs(da_m=jnp.float64(da0)),
                              jnp.asarray(ev.trim_y[i]))
        lin = _LINEARISE(m, tr.y, tr.inputs)
        lam, vec = np.linalg.eig(np.asarray(closed_loop_matrix(lin, c)))
        names = tuple(n for n in m.state_names if n not in DISTANCE_STATES)
        checked, status, _ = check_mode_names(
            lam, vec, names, m.params,
            {"weave": ev.eigenvalues[i, 0], "wobble": ev.eigenvalues[i, 1]},
            ("weave", "wobble"))
        for k in out:
            out[k][0][i], out[k][1][i] = status[k], checked[k]
    return out


@dataclasses.dataclass
class RobustReport:
    """:func:`robust_report`'s result: per design name, the worst-case weave damping ratio
    on each held-out set (``worst``, (N,)), and whether its three selected modes are all
    stable there (``stable``, (N,) bool); with the names checked
    (``robust_report(..., check_names=True)``) also ``worst_followed`` (the worst case of
    the eigenvalue the continuation followed, where ``worst`` counts the shape-named weave
    at the points where they differ), ``renamed`` and ``wobble_renamed`` (the points per
    set where the followed weave or wobble is not the shape-named one, (N,) int),
    ``weave_stable`` and ``wobble_stable`` ((N,) bool: that mode stable at every point);
    :meth:`summary` the statistics."""

    worst: dict
    stable: dict
    reference: str
    worst_followed: dict | None = None
    renamed: dict | None = None
    wobble_renamed: dict | None = None
    weave_stable: dict | None = None
    wobble_stable: dict | None = None

    def summary(self, quantiles=(0.1, 0.5, 0.9)):
        """Per design: P(worst weave damping above the reference design's, set by set),
        P(stable), the quantiles of the worst case, its mean and the number of sets."""
        ref = self.worst[self.reference]
        has_ref = np.isfinite(ref)
        out = {}
        for name, w in self.worst.items():
            fin = w[np.isfinite(w)]
            # a design that failed where the reference did not counts as not better
            better = np.where(np.isfinite(w), w, -np.inf)[has_ref] > ref[has_ref]
            out[name] = {
                "p_better_than_" + self.reference:
                    float(np.mean(better)) if has_ref.any() else float("nan"),
                "p_stable": float(np.mean(self.stable[name])),
                "quantiles": {f"{q:g}": float(np.quantile(fin, q)) if fin.size
                              else float("nan") for q in quantiles},
                "mean": float(np.mean(fin)) if fin.size else float("nan"),
                "n": int(fin.size)}
            if self.renamed is not None:
                out[name].update(
                    p_weave_stable=float(np.mean(self.weave_stable[name])),
                    p_wobble_stable=float(np.mean(self.wobble_stable[name])),
                    n_sets_weave_renamed=int(np.sum(self.renamed[name] > 0)),
                    n_sets_wobble_renamed=int(np.sum(self.wobble_renamed[name] > 0)))
        return out


def robust_report(sets, designs, x_ref=None, reference="no_control", n_steps=4,
                  forcing=ForcingSpec(), free=COMPENSATOR_VARS, progress=False,
                  check_names=False):
    """Evaluate each design of ``designs`` (``{name: x}``; must contain ``reference``) on
    every :class:`~motovg_jax.design.ProblemSet` of ``sets`` (held-out draws, built by
    :func:`robust_sets` for ``x_ref``): references continued from ``x_ref`` to each design
    on each set. A set where a continuation fails counts as NaN (not stable).

    ``check_names``: name the weave and the wobble by their shapes at every point
    (:func:`mode_names_along`); where the followed weave is another mode, the worst case
    and the weave's stability count the shape-named weave (docs/design.md "Robust design,
    second protocol"); the report then holds the renamed points and the weave's and the
    wobble's stability apart."""
    from tqdm.auto import tqdm

    if reference not in designs:
        raise ValueError(f"`designs` must contain the reference {reference!r}")
    x_ref = design_vector() if x_ref is None else check_design(x_ref)
    n = len(sets)
    worst = {k: np.full(n, np.nan) for k in designs}
    stable = {k: np.zeros(n, dtype=bool) for k in designs}
    extra = {f: {k: np.full(n, np.nan) for k in designs} for f in ("worst_followed",)}
    extra.update({f: {k: np.zeros(n, dtype=int) for k in designs}
                  for f in ("renamed", "wobble_renamed")})
    extra.update({f: {k: np.zeros(n, dtype=bool) for k in designs}
                  for f in ("weave_stable", "wobble_stable")})
    for j, p in enumerate(tqdm(sets, desc="held-out sets", disable=not progress)):
        for name, x in designs.items():
            try:
                sp = p.spec if np.array_equal(np.asarray(x), x_ref) else continue_spec(
                    p.model, p.spec, p.cfg, p.swingarm_ref, x_ref, x, n_steps, forcing, free)
                ev = evaluate_design(x, p.model, sp, p.cfg, p.swingarm_ref, forcing,
                                     free=free)
            except ValueError:
                continue
            lam = np.array(ev.eigenvalues)
            if check_names:
                names = mode_names_along(p.model, x, ev, sp)
                st, named = names["weave"]
                swap = st == "renamed"
                extra["worst_followed"][name][j] = ev.worst_weave_zeta
                extra["renamed"][name][j] = int(np.sum(swap))
                extra["wobble_renamed"][name][j] = int(np.sum(names["wobble"][0] == "renamed"))
                lam[swap, 0] = named[swap]  # the weave is the mode of the weave's shape
                wst, wnamed = names["wobble"]
                wswap = wst == "renamed"
                lam[wswap, 1] = wnamed[wswap]  # and the wobble the wobble's
                extra["weave_stable"][name][j] = bool(np.all(lam[:, 0].real < 0))
                extra["wobble_stable"][name][j] = bool(np.all(lam[:, 1].real < 0))
                worst[name][j] = float(np.min(damping_ratio(lam[:, 0])))
            else:
                worst[name][j] = ev.worst_weave_zeta
            stable[name][j] = bool(np.all(lam.real < 0))
    return RobustReport(worst=worst, stable=stable, reference=reference,
                        **(extra if check_names else {}))
