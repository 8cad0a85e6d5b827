"""The landscape the optimiser walks on: worst-case weave damping over a kc x omega grid in
one batched (vmapped) call, and along da0 by continuation (docs/design.md)."""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from ..analysis._loop import PlantMatrices, closed_loop_matrix
from ..analysis._pipeline import damping_ratio
from ..control import CompensatorParams
from ._loss import soft_min
from ._variables import index_of


def _point_weave(A, B, ref, kc, zeta, omega, state_names, input_names):
    lin = PlantMatrices(A=A, B=B, state_names=state_names, input_names=input_names)
    comp = CompensatorParams(kc=kc, zeta=zeta, omega_rad_s=omega)
    ev = jnp.linalg.eigvals(closed_loop_matrix(lin, comp))
    d = jnp.abs(ev - ref)
    k = jnp.argmin(d)
    d2 = jnp.min(jnp.where(jnp.arange(ev.size) == k, jnp.inf, d))
    return damping_ratio(ev[k]), d[k] / d2


def _landscape_core(kcs, replicated):
    """Weave damping for every (kc in ``kcs``, omega, point): the kc axis is the batch
    that :func:`motovg_jax._shard.run_batched` splits over the devices."""
    A, B, refs, oms, zeta, tau, sn, inn = replicated
    f = lambda a, b, r, kc, om: _point_weave(a, b, r, kc, zeta, om, sn, inn)  # noqa: E731
    over_p = jax.vmap(f, in_axes=(0, 0, 0, None, None))
    over_w = jax.vmap(over_p, in_axes=(None, None, None, None, 0))
    over_k = jax.vmap(over_w, in_axes=(None, None, None, 0, None))
    z, amb = over_k(A, B, refs, kcs, oms)
    soft = jax.vmap(jax.vmap(lambda zz: soft_min(zz, tau)))(z)
    return z, soft, amb


_landscape_program = eqx.filter_jit(_landscape_core)


def kc_omega_landscape(A, B, refs_weave, state_names, input_names, kc_values, omega_values,
                       zeta=0.5, tau=0.003, devices=None, groups=None):
    """Weave damping ratio with K(s) = kc s / (s^2 + 2 zeta omega s + omega^2) for every
    (kc, omega) pair at every operating point, in one vmapped call (no trim: the plant's
    A, B at fixed da0 and geometry do not depend on the compensator).

    Args:
        A, B: (P, n, n), (P, n, m) plant matrices of the P operating points (e.g. from a
            :class:`~motovg_jax.analysis.GridResult`), state/input names as there.
        refs_weave: (P,) complex, the weave eigenvalue the selection starts from (the
            nearest closed-loop eigenvalue is taken).
        kc_values (m/rad), omega_values (rad/s): 1-D arrays.
        devices: the devices the kc values are split over (default every device,
            ``jax.devices()``; ``motovg_jax._shard``).
        groups: optional (P,) integer label per point (e.g. its roll line): adds
            ``worst_by_group`` (G, K, W), the minimum over each group's points (labels
            0..G-1).

    Returns dict: ``zeta`` (K, W, P), ``worst`` (K, W) true minimum over points,
    ``soft_worst`` (K, W), ``ambiguity`` (K, W) = the largest ratio over points of the
    distance to the selected eigenvalue over the distance to the next one (values above
    ~0.5 mean the weave may have been confused with a neighbour there).
    """
    kc_values = np.asarray(kc_values, dtype=float)
    omega_values = np.asarray(omega_values, dtype=float)
    if kc_values.ndim != 1 or omega_values.ndim != 1 or np.any(omega_values <= 0):
        raise ValueError("`kc_values` and `omega_values` must be 1-D, omega > 0 (rad/s)")
    from .._shard import batch_devices, pad_batch, run_batched, to_host

    devs = batch_devices(devices)
    kcs, n_kc = pad_batch(kc_values, len(devs))
    rep = (jnp.asarray(A), jnp.asarray(B), jnp.asarray(refs_weave), jnp.asarray(omega_values),
           float(zeta), float(tau), tuple(state_names), tuple(input_names))
    z, soft, amb = to_host(run_batched(_landscape_core, _landscape_program,
                                       jnp.asarray(kcs), rep, devs))
    z, soft, amb = z[:n_kc], soft[:n_kc], amb[:n_kc]
    z = np.asarray(z)
    out = {"kc_m_rad": kc_values, "omega_rad_s": omega_values, "zeta": z,
           "worst": z.min(axis=-1), "soft_worst": np.asarray(soft),
           "ambiguity": np.asarray(amb).max(axis=-1)}
    if groups is not None:
        g = np.asarray(groups, dtype=int)
        if g.shape != (z.shape[-1],) or g.min() < 0:
            raise ValueError(f"`groups` must be ({z.shape[-1]},) labels >= 0, got {g.shape}")
        out["worst_by_group"] = np.stack([z[..., g == i].min(axis=-1)
                                          for i in range(g.max() + 1)])
    return out


def da0_line(model, spec, cfg, swingarm_ref, x_base, da0_values, forcing=None,
             free=("kc_m_rad", "zeta", "omega_rad_s", "da0_m")):
    """Worst-case weave damping (and every output) along da0 with the other variables at
    ``x_base``: the compiled design program at each value, references and trims continued
    from the previous value (the values are visited from the one nearest ``x_base``'s
    da0 outwards). Returns ``{"da0_m", "worst", "outputs" (D, P, 8)}``."""
    from ..analysis import ForcingSpec
    from ._optimise import evaluate_design

    forcing = ForcingSpec() if forcing is None else forcing
    vals = np.asarray(da0_values, dtype=float)
    i_da0 = index_of("da0_m")[0]
    start = int(np.argmin(np.abs(vals - x_base[i_da0])))
    outs = [None] * vals.size
    for order in (range(start, vals.size), range(start - 1, -1, -1)):
        sp = spec
        for i in order:
            x = np.array(x_base, dtype=float)
            x[i_da0] = vals[i]
            ev = evaluate_design(x, model, sp, cfg, swingarm_ref, forcing, free=free)
            outs[i] = ev.outputs
            sp = sp.moved_to(ev)
    o = np.stack(outs)
    return {"da0_m": vals, "worst": o[:, :, 0].min(axis=1), "outputs": o}


def continue_spec(model, spec, cfg, swingarm_ref, x_from, x_to, n_steps=8, forcing=None,
                  free=("kc_m_rad", "zeta", "omega_rad_s", "da0_m")):
    """Move a spec's references and trim guesses from design ``x_from`` to ``x_to`` along
    the straight line in ``n_steps`` evaluations (mode following by continuation)."""
    from ..analysis import ForcingSpec
    from ._optimise import evaluate_design

    forcing = ForcingSpec() if forcing is None else forcing
    a, b = np.asarray(x_from, dtype=float), np.asarray(x_to, dtype=float)
    for t in np.linspace(0.0, 1.0, n_steps + 1)[1:]:
        ev = evaluate_design(a + t * (b - a), model, spec, cfg, swingarm_ref, forcing,
                             free=free)
        spec = spec.moved_to(ev)
    return spec
