"""The batches the scale-out tests compare (tests/test_scale.py and the subprocesses it
starts): a batch of parameter sets with one failing set, and a grid with a failing roll
line. Kept small: every compiled program here is the grid's segment program."""

import equinox as eqx
import jax.numpy as jnp
import numpy as np

SPEEDS = np.array([66.0, 75.0])
ROLL15 = np.deg2rad(15.0)


def nominal_model():
    import motovg_jax as mv
    from motovg_jax.models import SELModel

    return SELModel(mv.calibrated_parameters())


def parameter_batch():
    """Three sets: nominal, a softer twist stiffness, and one whose twist stiffness is NaN
    (every point fails)."""
    from motovg_jax.analysis import stack_models

    m = nominal_model()
    k = m.params.twist.stiffness_Nm_per_rad
    soft = eqx.tree_at(lambda q: q.params.twist.stiffness_Nm_per_rad, m, 0.7 * k)
    bad = eqx.tree_at(lambda q: q.params.twist.stiffness_Nm_per_rad, m, jnp.asarray(np.nan))
    return stack_models([m, soft, bad]), SPEEDS, [ROLL15]


def grid_case():
    """Three roll lines, the last at 59.9 deg (its trims fail at these speeds)."""
    return nominal_model(), SPEEDS, np.deg2rad([15.0, 30.0, 59.9])


def result_arrays(res):
    """The arrays compared: eigenvalues sorted per point (LAPACK's order is not part of
    the result), trims, residuals, flags, A and B."""
    def srt(e):
        e = np.asarray(e)
        return np.sort_complex(e.reshape(-1, e.shape[-1])).reshape(e.shape)

    return {"y": np.asarray(res.y), "residual": np.asarray(res.residual),
            "converged": np.asarray(res.converged), "A": np.asarray(res.A),
            "B": np.asarray(res.B), "eig_nominal": srt(res.eig_nominal),
            "eig_controlled": srt(res.eig_controlled)}
