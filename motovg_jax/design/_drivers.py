"""The compiled design programs and their drivers: outputs, their forward-mode Jacobian
and the reverse-mode loss gradient at every point of a :class:`GridSpec`, one compiled
per-point program for every grid size (docs/design.md "Cost").
"""

import jax
import jax.numpy as jnp
import numpy as np

from .._errors import traced_checks
from .._programs import exported_program
from ..analysis import ForcingSpec
from ._loss import loss_and_grads
from ._point import OUTPUT_NAMES, point_outputs
from ._variables import DESIGN_VARS, LOOP_VARS, PLANT_VARS, index_of

#: The design programs are compiled for ONE operating point and called once per point of
#: the spec (one program for every grid size, so the tests' 2-point specs, the
#: quick studies' 12 points and the studies' 21 points share the cached executables).
#: The per-point calls run one at a time, as ``lax.map(batch_size=1)`` did: vmapping the
#: trim's LU solves inside jacfwd over 8 points hung at 0 % CPU on the 21-point grid (the
#: jaxlib 0.10.2 CPU LAPACK deadlock of docs/reference/jax_numerics.md).


def plant_directions(free):
    """The plant-stage variables (da0, geometry) among ``free``: the directions that need a
    tangent through the trim and the linearisation (the expensive part)."""
    bad = [v for v in free if v not in DESIGN_VARS]
    if bad:
        raise ValueError(f"`free` must name variables of {DESIGN_VARS}, got {bad}")
    return tuple(i for i in index_of(*PLANT_VARS) if DESIGN_VARS[i] in free)


def _point_args(spec):
    """Per-point arguments (speed, roll, trim guess, references as host arrays, so every
    call of a per-point program sees the same argument types and shapes; the spec's
    compensator-mode selection)."""
    sp, ro = np.asarray(spec.speeds_m_s), np.asarray(spec.rolls_rad)
    ys, rf = np.asarray(spec.y), np.asarray(spec.refs)
    if sp.ndim != 1 or sp.size < 1:
        raise ValueError(f"`spec` must hold at least one operating point, got {sp.size}")
    return [(sp[i], ro[i], ys[i], rf[i], spec.compensator_mode) for i in range(sp.shape[0])]


def _stack(results):
    """Stack per-point results (pytrees of arrays) along a new leading point axis."""
    return jax.tree.map(lambda *a: jnp.asarray(np.stack([np.asarray(b) for b in a])),
                        *results)


@exported_program
def _point_val(x, model, comp, v, r, yg, rf, sel, forcing):
    return point_outputs(x, model, comp, v, r, yg, rf, forcing, sel)


@exported_program
def _point_jac(x, model, comp, v, r, yg, rf, sel, forcing, plant_idx):
    cols = jnp.array(index_of(*LOOP_VARS) + tuple(plant_idx), dtype=int)

    def f(xf):
        out, aux = point_outputs(x.at[cols].set(xf), model, comp, v, r, yg, rf, forcing, sel)
        return out, (out, aux)

    jac_f, (out, aux) = jax.jacfwd(f, has_aux=True)(x[cols])
    jac = jnp.zeros((out.shape[0], x.shape[0]), dtype=out.dtype).at[:, cols].set(jac_f)
    return out, jac, aux


@exported_program
def _point_vjp(x, model, comp, v, r, yg, rf, sel, forcing, cot):
    out, pull, aux = jax.vjp(
        lambda xx: point_outputs(xx, model, comp, v, r, yg, rf, forcing, sel), x,
        has_aux=True)
    (g,) = pull(cot)
    return out, g, aux


def grid_outputs_and_jacobian(x, model, comp, spec, forcing=ForcingSpec(), free=DESIGN_VARS):
    """Outputs (n_points, 8), their Jacobian (n_points, 8, n_vars) w.r.t. ``x`` and the aux
    (selected eigenvalues (n_points, 3), trim states, residuals), in one compiled pass per
    point (one program for every number of points).

    Columns of da0 / geometry variables not in ``free`` are zero (not computed); kc, zeta,
    omega are always computed. One program per ``free`` set. The tangents are the
    hand-written JVP of :func:`point_outputs` (docs/design.md "Tangents", "Cost").

    The program has no host callbacks, so the persistent compilation cache stores it: a
    model check that fails inside it (a linkage outside its assembly range, a non-finite
    trim) makes that point's outputs NaN instead of raising. Check ``isfinite`` (as
    :func:`~motovg_jax.design.evaluate_design` does). The same holds for
    :func:`grid_outputs` and :func:`grid_loss_and_gradient`."""
    x = jnp.asarray(x, dtype=jnp.float64)
    idx = plant_directions(free)
    with traced_checks("nan"):
        return _stack([_point_jac(x, model, comp, *a, forcing, idx) for a in _point_args(spec)])


def grid_outputs(x, model, comp, spec, forcing=ForcingSpec()):
    """Outputs (n_points, 8) and aux without derivatives (a separate compiled program: use
    it for evaluations only, e.g. as the baseline of the gradient-cost benchmark)."""
    x = jnp.asarray(x, dtype=jnp.float64)
    with traced_checks("nan"):  # cacheable; failed points are NaN (see above)
        return _stack([_point_val(x, model, comp, *a, forcing) for a in _point_args(spec)])


def grid_loss_and_gradient(x, model, comp, spec, cfg, swingarm_ref, forcing=ForcingSpec()):
    """Loss :func:`design_loss` and its gradient w.r.t. all of ``x`` by **reverse mode**
    (the transpose of :func:`point_outputs`' hand-written JVP at each point, whatever the
    number of variables), with the outputs and aux of :func:`grid_outputs`. No per-output
    Jacobian: use :func:`grid_outputs_and_jacobian` for that. Returns
    ``(loss, grad (n_vars,), outputs, aux)``.

    Two passes through one per-point program: the first (zero cotangent) gives the outputs,
    hence d loss / d outputs; the second pulls that cotangent back at each point; the
    gradient is their sum plus the loss's direct dependence on ``x``."""
    x = jnp.asarray(x, dtype=jnp.float64)
    # the configuration's floats as traced arrays: a new cfg (make_config sets the actuator
    # references) must not recompile the loss (forcing_index stays a static int)
    cfg_t = jax.tree_util.tree_map(
        lambda v: jnp.asarray(v, dtype=jnp.float64) if isinstance(v, float) else v, cfg)
    args = _point_args(spec)
    zero = jnp.zeros(len(OUTPUT_NAMES))
    with traced_checks("nan"):  # cacheable; failed points are NaN (see above)
        out, _, aux = _stack([_point_vjp(x, model, comp, *a, forcing, zero) for a in args])
        loss, g_out, g_x = loss_and_grads(out, x, spec, cfg_t,
                                          jnp.asarray(swingarm_ref, dtype=jnp.float64))
        g_out = np.asarray(g_out)
        gs = [_point_vjp(x, model, comp, *a, forcing, jnp.asarray(g_out[i]))[1]
              for i, a in enumerate(args)]
    grad = np.asarray(g_x) + np.sum([np.asarray(g) for g in gs], axis=0)
    return loss, jnp.asarray(grad), out, aux
