"""The batches the scale-out tests compare (tests/test_scale.py and the subprocesses it
starts). The shapes are those of tests/test_analysis.py (a single-roll line, two parameter
sets) so that the one-device references come from programs the other tests compile."""

import equinox as eqx
import jax.numpy as jnp
import numpy as np

SPEEDS = np.array([66.0, 75.0])
ROLLS = np.deg2rad([15.0, 30.0, 59.9])  # the 59.9 deg trims fail at these speeds
KC = np.linspace(0.0, 2.0, 5)  # the landscape's kc values (padded to 8 on 4 devices)
OMEGA = np.array([20.0, 30.0])


def nominal_model():
    import motovg_jax as mv
    from motovg_jax.models import SELModel

    return SELModel(mv.calibrated_parameters())


def parameter_batch():
    """Two sets: nominal, and one whose twist stiffness is NaN (every point fails)."""
    from motovg_jax.analysis import stack_models

    m = nominal_model()
    bad = eqx.tree_at(lambda q: q.params.twist.stiffness_Nm_per_rad, m, jnp.asarray(np.nan))
    return stack_models([m, bad]), SPEEDS, [ROLLS[0]]


def _sorted_eig(e):
    e = np.asarray(e)
    return np.sort_complex(e.reshape(-1, e.shape[-1])).reshape(e.shape)


def result_arrays(res):
    """The arrays compared: eigenvalues sorted per point (LAPACK's order is not part of
    the result), trims, residuals, flags, A and B."""
    return {"y": np.asarray(res.y), "residual": np.asarray(res.residual),
            "converged": np.asarray(res.converged), "A": np.asarray(res.A),
            "B": np.asarray(res.B), "eig_nominal": _sorted_eig(res.eig_nominal),
            "eig_controlled": _sorted_eig(res.eig_controlled)}


def run_all(devices):
    """Every case on ``devices``: {case: {array name: array}} (flat keys ``case/name``)."""
    from motovg_jax.analysis import root_loci, sweep_parameter_sets
    from motovg_jax.design import kc_omega_landscape

    out = {}
    models, speeds, rolls = parameter_batch()
    res = sweep_parameter_sets(models, speeds, rolls, devices=devices)
    out.update({f"sets/{k}": v for k, v in result_arrays(res).items()})
    out["sets/n_devices"] = np.asarray(res.n_devices)
    loci = root_loci(nominal_model(), SPEEDS, ROLLS, devices=devices)
    for i, line in enumerate(loci["lines"]):
        out.update({f"grid{i}/{k}": v for k, v in result_arrays(line).items()})
    out["grid/n_devices"] = np.asarray(loci["n_devices"])
    good = loci["lines"][0]
    refs = np.array([e[np.argmin(np.abs(e - (-1 + 27.5j)))]
                     for e in np.asarray(good.eig_nominal[0])])
    land = kc_omega_landscape(np.asarray(good.A[0]), np.asarray(good.B[0]), refs,
                              good.lin_state_names, good.input_names, KC, OMEGA,
                              devices=devices)
    out.update({f"landscape/{k}": np.asarray(land[k]) for k in ("zeta", "soft_worst",
                                                                 "ambiguity")})
    return out


def compare(ref, got, tol):
    """{key: worst difference}: relative to max |ref| over the finite entries (absolute
    for the trim residuals, rounding noise of ~1e-12, and for an all-zero array); inf
    where the finite/failed pattern or a flag differs. Raises if a key is missing."""
    diffs = {}
    for k, a in ref.items():
        if k.endswith("n_devices"):
            continue
        a, b = np.asarray(a), np.asarray(got[k])
        if a.dtype == bool:
            diffs[k] = 0.0 if np.array_equal(a, b) else float("inf")
            continue
        fa, fb = np.isfinite(a), np.isfinite(b)
        if not np.array_equal(fa, fb):
            diffs[k] = float("inf")
            continue
        if not fa.any():
            diffs[k] = 0.0
            continue
        d, scale = float(np.max(np.abs(a[fa] - b[fa]))), float(np.max(np.abs(a[fa])))
        diffs[k] = d if k.endswith("residual") or scale == 0.0 else d / scale
    return diffs
