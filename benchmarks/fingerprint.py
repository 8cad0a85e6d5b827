"""Numerical fingerprint of the package: the numbers a refactoring must not change.

    python benchmarks/fingerprint.py --out fp.npz [--part grid sens design]
    python benchmarks/fingerprint.py --compare base.npz new.npz
    python benchmarks/fingerprint.py --compare-summary base/summary.json new/summary.json
    python benchmarks/fingerprint.py --gradient-floor fp.npz [--save-forward g.npy]

``--out`` computes, with the public API only, and saves:

- ``grid``: trim, A, B and the eigenvalues (nominal and with the paper's K(s)) of a
  3 x 69 grid (15, 30, 45 deg x 7-75 m/s), the weave's G(j omega) and phase needed at
  75 m/s, 15 deg (Fig. 6), and a 3 x 3 (kc, omega) landscape over the grid's 75 m/s points;
- ``sens``: d lambda / d (every value of the parameter file) of the weave and the wobble at
  75 m/s, 15 deg (forward form), and the forward-mode derivative of ``mode_eigenvalue`` in
  kc, zeta, omega and da0;
- ``design``: the design outputs, their forward-mode Jacobian and the reverse-mode loss
  gradient at the paper design on the 2-point spec of the design tests.

``--compare`` prints, per array, the largest relative difference (|a - b| / max(|a|, 1e-300)
elementwise; eigenvalues matched to their nearest counterpart first) and the normwise one
(||a - b|| / ||a||), and exits 1 when an elementwise one exceeds ``--rtol`` (default
1e-12). ``--compare-summary`` does the same for every number
of two ``motovg reproduce`` summaries (wall times excluded). ``--gradient-floor`` measures,
within one record, how far the forward-mode loss gradient (the chain rule through the
recorded Jacobian) and the recorded reverse-mode gradient disagree: the round-off floor of
the gradient, below which two orders of the same operations cannot be told apart.
"""

import argparse
import json
import sys
import time

import numpy as np

ROLLS_DEG = (15.0, 30.0, 45.0)
SPEEDS = np.linspace(7.0, 75.0, 69)
EIG_KEYS = ("eig_nominal", "eig_controlled", "landscape_zeta")


def _grid(out):
    import motovg_jax as mv
    from motovg_jax import analysis as an
    from motovg_jax import design as D
    from motovg_jax.models import SELModel

    model = SELModel(mv.calibrated_parameters())
    res = an.sweep_grid(model, SPEEDS, np.deg2rad(ROLLS_DEG), 0.015)
    for k in ("y", "A", "B", "eig_nominal", "eig_controlled", "residual"):
        out[k] = np.asarray(getattr(res, k))
    nyq = an.nyquist_data(res, model.params, 0, SPEEDS.size - 1)
    out["G"] = np.asarray(nyq["G"])
    out["nyquist_scalars"] = np.array([nyq["G_at_weave"], nyq["phase_needed_deg"],
                                       nyq["K_phase_at_weave_deg"], nyq["weave"]])
    gm = an.grid_modes(res, model.params)
    refs = np.array([gm["controlled"][i]["weave"][-1] for i in range(len(ROLLS_DEG))])
    land = D.kc_omega_landscape(np.asarray(res.A[:, -1]), np.asarray(res.B[:, -1]), refs,
                                res.lin_state_names, res.input_names,
                                [-7.0, -5.0, -3.0], [6.0, 10.0, 14.0])
    out["landscape_zeta"] = land["zeta"]
    out["landscape_soft"] = land["soft_worst"]


def _sens(out):
    import jax
    import jax.numpy as jnp

    import motovg_jax as mv
    from motovg_jax import analysis as an
    from motovg_jax.control import CompensatorParams
    from motovg_jax.models import SELModel

    model = SELModel(mv.calibrated_parameters())
    tr, modes = an.named_modes_at(model, 75.0, np.deg2rad(15.0), 0.015)
    s = an.mode_sensitivities(model, tr, {k: modes[k] for k in ("weave", "wobble")})
    for k in ("weave", "wobble"):
        out[f"sens_{k}"] = np.asarray(s.d_eigenvalue[k])
        out[f"sens_lambda_{k}"] = np.asarray(s.eigenvalues[k])
    res = an.sweep_grid(model, SPEEDS[-2:], [np.deg2rad(15.0)], 0.015)
    gm = an.grid_modes(res, model.params)
    ref = gm["controlled"][0]["weave"][-1]
    y = jnp.asarray(res.y[0, -1])

    def lam(v):
        comp = CompensatorParams(kc=v[0], zeta=v[1], omega_rad_s=v[2])
        return an.mode_eigenvalue(model, comp, v[3], 75.0, np.deg2rad(15.0), y, ref)

    v0 = jnp.array([-5.0, 0.5, 10.0, 0.015])
    out["mode_eigenvalue"] = np.asarray(lam(v0))
    out["mode_eigenvalue_jacfwd"] = np.asarray(
        jax.jacfwd(lambda v: jnp.stack([jnp.real(lam(v)), jnp.imag(lam(v))]))(v0))


def _design(out):
    import motovg_jax as mv
    from motovg_jax import design as D
    from motovg_jax.control import CompensatorParams
    from motovg_jax.models import SELModel

    model = SELModel(mv.calibrated_parameters())
    spec = D.spec_at_points(model, [(75.0, np.deg2rad(15.0)), (65.0, np.deg2rad(30.0))])
    cfg, sref = D.make_config(model, spec, forcing_index=0)
    x = D.design_vector()
    o, jac, aux = D.grid_outputs_and_jacobian(x, model, CompensatorParams(), spec)
    out["design_outputs"] = np.asarray(o)
    out["design_jacobian"] = np.asarray(jac)
    loss, grad, _, _ = D.grid_loss_and_gradient(x, model, CompensatorParams(), spec, cfg,
                                                sref)
    out["design_loss"] = np.asarray(loss)
    out["design_grad"] = np.asarray(grad)
    out["design_refs"] = np.asarray(spec.refs)


PARTS = {"grid": _grid, "sens": _sens, "design": _design}


def gradient_floor(record, save=None):
    """Forward-mode loss gradient from a record's outputs and Jacobian (the configuration
    rebuilt as ``make_config`` builds it, from the paper design's outputs) against the
    record's reverse-mode gradient."""
    import dataclasses

    import jax
    import jax.numpy as jnp

    import motovg_jax as mv
    from motovg_jax import design as D
    from motovg_jax.models import SELModel

    fp = np.load(record)
    out, jac, g_rev = fp["design_outputs"], fp["design_jacobian"], fp["design_grad"]
    model = SELModel(mv.calibrated_parameters())
    spec = D.spec_at_points(model, [(75.0, np.deg2rad(15.0)), (65.0, np.deg2rad(30.0))])
    cfg = dataclasses.replace(D.LossConfig(forcing_index=0), da_ref_m=float(out[0, 4]),
                              va_ref_m_s=float(out[0, 5]), force_ref_N=float(out[0, 6]),
                              power_ref_W=float(out[0, 7]))
    g_out, g_x = jax.grad(D.design_loss, argnums=(0, 1))(
        jnp.asarray(out), jnp.asarray(D.design_vector()), spec, cfg, jnp.asarray(out[:, 3]))
    g_fwd = np.einsum("po,pov->v", np.asarray(g_out), jac) + np.asarray(g_x)
    r = float(np.max(np.abs(g_fwd - g_rev) / np.abs(g_rev)))
    print(f"forward (chain rule) vs reverse gradient within {record}: max rel {r:.3g}")
    if save:
        np.save(save, g_fwd)
    return r


def _match(a, b):
    """``b`` reordered along its last axis to the nearest counterpart of each ``a``."""
    a2, b2 = a.reshape(-1, a.shape[-1]), b.reshape(-1, b.shape[-1])
    idx = np.argmin(np.abs(a2[:, :, None] - b2[:, None, :]), axis=2)
    return np.take_along_axis(b2, idx, axis=1).reshape(b.shape)


def _rel(a, b):
    a, b = np.asarray(a), np.asarray(b)
    if a.shape != b.shape:
        return np.inf
    both_nan = np.isnan(a) & np.isnan(b)
    d = np.where(both_nan, 0.0, np.abs(a - b))
    scale = np.maximum(np.abs(a), 1e-300)
    r = np.where(d == 0, 0.0, d / scale)
    return float(np.max(r)) if r.size else 0.0


def compare(base, new, rtol):
    a, b = np.load(base), np.load(new)
    worst = 0.0
    for k in sorted(set(a.files) | set(b.files)):
        if k not in a.files or k not in b.files:
            print(f"{k:28s} missing in {'base' if k not in a.files else 'new'}")
            worst = np.inf
            continue
        x, y = a[k], b[k]
        same = x.shape == y.shape and np.array_equal(x, y, equal_nan=True)
        if not same and k in EIG_KEYS and x.shape == y.shape and x.ndim:
            y = _match(x, y)
        r = 0.0 if same else _rel(x, y)
        worst = max(worst, r)
        nw = 0.0 if same else float(np.linalg.norm(np.nan_to_num(x - y).ravel())
                                    / max(np.linalg.norm(np.nan_to_num(x).ravel()), 1e-300))
        print(f"{k:28s} {str(x.shape):16s} "
              + ("bit for bit" if same else f"max rel {r:.3g}, normwise {nw:.3g}"))
    print(f"worst relative difference {worst:.3g} (rtol {rtol:g})")
    return worst <= rtol


def _numbers(tree, prefix=""):
    """{path: number} of every number in a JSON tree, wall times left out."""
    out = {}
    if isinstance(tree, dict):
        for k, v in tree.items():
            if "wall" in k or k.endswith("_s_wall") or k in ("elapsed_s", "timings"):
                continue
            out.update(_numbers(v, f"{prefix}/{k}"))
    elif isinstance(tree, list):
        for i, v in enumerate(tree):
            out.update(_numbers(v, f"{prefix}[{i}]"))
    elif isinstance(tree, bool) or tree is None or isinstance(tree, str):
        out[prefix] = tree
    elif isinstance(tree, (int, float)):
        out[prefix] = float(tree)
    return out


def compare_summary(base, new, rtol):
    with open(base) as f:
        a = _numbers(json.load(f))
    with open(new) as f:
        b = _numbers(json.load(f))
    worst, bad = 0.0, []
    for k in sorted(set(a) | set(b)):
        x, y = a.get(k, "<missing>"), b.get(k, "<missing>")
        if isinstance(x, float) and isinstance(y, float):
            r = 0.0 if x == y else abs(x - y) / max(abs(x), 1e-300)
            worst = max(worst, r)
            if r > rtol:
                bad.append(f"{k}: {x!r} -> {y!r} (rel {r:.3g})")
        elif x != y:
            bad.append(f"{k}: {x!r} -> {y!r}")
    print(f"{len(a)} entries; worst relative difference of the numbers {worst:.3g}")
    for line in bad:
        print("  differs:", line)
    return not bad


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out")
    ap.add_argument("--part", nargs="*", choices=sorted(PARTS), default=sorted(PARTS))
    ap.add_argument("--compare", nargs=2, metavar=("BASE", "NEW"))
    ap.add_argument("--compare-summary", nargs=2, metavar=("BASE", "NEW"))
    ap.add_argument("--gradient-floor", metavar="RECORD")
    ap.add_argument("--save-forward", metavar="NPY")
    ap.add_argument("--rtol", type=float, default=1e-12)
    a = ap.parse_args(argv)
    if a.compare:
        return 0 if compare(*a.compare, a.rtol) else 1
    if a.gradient_floor:
        gradient_floor(a.gradient_floor, a.save_forward)
        return 0
    if a.compare_summary:
        return 0 if compare_summary(*a.compare_summary, a.rtol) else 1
    if not a.out:
        ap.error("give --out, --compare or --compare-summary")
    out = {}
    for p in a.part:
        t0 = time.perf_counter()
        PARTS[p](out)
        print(f"{p}: {time.perf_counter() - t0:.1f} s", flush=True)
    np.savez(a.out, **out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
