"""Run under XLA_FLAGS=--xla_force_host_platform_device_count=4 by tests/test_scale.py:
the parameter-set batch and the grid of ``_scale_cases`` on one device and split over the
four, and the landscape; prints one JSON line with the worst relative differences."""

import json
import os
import sys

os.environ["JAX_PLATFORMS"] = "cpu"

import jax  # noqa: E402

jax.config.update("jax_enable_x64", True)
import numpy as np  # noqa: E402
from _scale_cases import grid_case, parameter_batch, result_arrays  # noqa: E402


def rel_diff(a, b, absolute=False):
    """Worst |a - b| over the finite entries, relative to max |a| (``absolute``: not
    scaled; the trim residuals are rounding noise of ~1e-12)."""
    a, b = np.asarray(a), np.asarray(b)
    if a.dtype == bool:
        return 0.0 if np.array_equal(a, b) else float("inf")
    fa, fb = np.isfinite(a), np.isfinite(b)
    if not np.array_equal(fa, fb):
        return float("inf")  # a failed point on one side only
    if not fa.any():
        return 0.0
    d = float(np.max(np.abs(a[fa] - b[fa])))
    return d if absolute else d / max(1e-300, float(np.max(np.abs(a[fa]))))


def main():
    import motovg_jax as mv
    from motovg_jax.analysis import sweep_grid, sweep_parameter_sets
    from motovg_jax.design import kc_omega_landscape

    if len(sys.argv) > 1:
        mv.enable_compilation_cache(sys.argv[1])
    devs = jax.devices()
    assert len(devs) == 4, devs
    out = {"n_devices": len(devs)}
    models, speeds, rolls = parameter_batch()
    one = sweep_parameter_sets(models, speeds, rolls, devices=devs[:1])
    four = sweep_parameter_sets(models, speeds, rolls)
    a1, a4 = result_arrays(one), result_arrays(four)
    out["sets"] = {k: rel_diff(a1[k], a4[k], k == "residual") for k in a1}
    out["sets_n_devices"] = [one.n_devices, four.n_devices]
    out["sets_converged"] = np.asarray(four.converged).tolist()
    model, speeds, rolls = grid_case()
    one = sweep_grid(model, speeds, rolls, devices=devs[:1])
    four = sweep_grid(model, speeds, rolls)
    g1, g4 = result_arrays(one), result_arrays(four)
    out["grid"] = {k: rel_diff(g1[k], g4[k], k == "residual") for k in g1}
    out["grid_n_devices"] = [one.n_devices, four.n_devices]
    out["grid_converged"] = np.asarray(four.converged).tolist()
    # the landscape over kc (5 values: padded to 8) on the converged 15 deg points
    A, B = np.asarray(one.A[0]), np.asarray(one.B[0])
    refs = np.array([e[np.argmin(np.abs(e - (-1 + 27.5j)))] for e in
                     np.asarray(one.eig_nominal[0])])
    args = (A, B, refs, one.lin_state_names, one.input_names, np.linspace(0, 2, 5),
            np.array([20.0, 30.0]))
    l1 = kc_omega_landscape(*args, devices=devs[:1])
    l4 = kc_omega_landscape(*args)
    out["landscape"] = {k: rel_diff(l1[k], l4[k]) for k in ("zeta", "soft_worst",
                                                            "ambiguity")}
    print("RESULT " + json.dumps(out))


if __name__ == "__main__":
    main()
