"""Robust design: the design objective over parameter sets drawn from the provenance, and
the held-out report (docs/design.md, "Robust design").

Each drawn machine gets its own mode references and trims by continuation from the
nominal one (the parameters moved along the straight line in a few steps, the design held),
its own uncontrolled wobble damping (the wobble constraint's reference) and ride-height
reference; the actuator's limits and rating (the loss configuration) are the actuator's,
the same for every machine. :func:`~motovg_jax.design.optimise` with ``robust=`` then
maximises the mean over the sets of the worst-case weave damping, feasible only where
every set is.
"""

import dataclasses

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from ..analysis import ForcingSpec
from ._landscape import continue_spec
from ._optimise import ProblemSet, evaluate_design
from ._variables import (
    BLEND_VARS,
    COMPENSATOR_VARS,
    NO_CONTROL_DESIGN,
    check_design,
    design_vector,
    index_of,
)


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
                on_failure="raise"):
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
        out.append(ProblemSet(model=m, spec=sp, cfg=cfg,
                              swingarm_ref=jnp.asarray(ev.outputs[:, 3])))
    out.skipped = skipped
    return out


class _Sets(list):
    """A list of :class:`~motovg_jax.design.ProblemSet` with the ``skipped`` machines."""

    skipped = ()


@dataclasses.dataclass
class RobustReport:
    """:func:`robust_report`'s result: per design name, the worst-case weave damping ratio
    on each held-out set (``worst``, (N,)), and whether its three selected modes are all
    stable there (``stable``, (N,) bool); :meth:`summary` the statistics."""

    worst: dict
    stable: dict
    reference: str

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
        return out


def robust_report(sets, designs, x_ref=None, reference="no_control", n_steps=4,
                  forcing=ForcingSpec(), free=COMPENSATOR_VARS, progress=False):
    """Evaluate each design of ``designs`` (``{name: x}``; must contain ``reference``) on
    every :class:`~motovg_jax.design.ProblemSet` of ``sets`` (held-out draws, built by
    :func:`robust_sets` for ``x_ref``): references continued from ``x_ref`` to each design
    on each set. A set where a continuation fails counts as NaN (not stable)."""
    from tqdm.auto import tqdm

    if reference not in designs:
        raise ValueError(f"`designs` must contain the reference {reference!r}")
    x_ref = design_vector() if x_ref is None else check_design(x_ref)
    worst = {k: np.full(len(sets), np.nan) for k in designs}
    stable = {k: np.zeros(len(sets), dtype=bool) for k in designs}
    for j, p in enumerate(tqdm(sets, desc="held-out sets", disable=not progress)):
        for name, x in designs.items():
            try:
                sp = p.spec if np.array_equal(np.asarray(x), x_ref) else continue_spec(
                    p.model, p.spec, p.cfg, p.swingarm_ref, x_ref, x, n_steps, forcing, free)
                ev = evaluate_design(x, p.model, sp, p.cfg, p.swingarm_ref, forcing,
                                     free=free)
            except ValueError:
                continue
            worst[name][j] = ev.worst_weave_zeta
            stable[name][j] = bool(np.all(np.real(ev.eigenvalues) < 0))
    return RobustReport(worst=worst, stable=stable, reference=reference)
