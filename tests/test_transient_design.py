"""The transient protocol's pieces that need no forced run (docs/design.md "The transient
protocol"): the constraint components of ``design.TransientObjective`` and the minimax's
KKT residual on hand-made epigraph problems; the forced run's values, their derivatives
and a minimax step on it are in the long tier (tests/test_forced.py,
tests/test_design.py)."""

import numpy as np
import pytest

from motovg_jax import design as D
from motovg_jax.design._minimax import kkt_residual


def _values(t_da, t_va):
    v = np.zeros(len(D.TRANSIENT_NAMES))
    v[D.TRANSIENT_NAMES.index("time_at_da_limit_s")] = t_da
    v[D.TRANSIENT_NAMES.index("time_at_va_limit_s")] = t_va
    return v


def test_transient_constraints_are_normalised_and_only_those_set():
    obj = D.TransientObjective(worst_zeta_min=0.04, time_at_da_limit_max_s=0.6)
    g = obj.constraints(_values(0.65, 9.0), np.array([0.05, 0.03]))
    assert set(g) == {"worst_zeta_floor", "time_at_da_limit"}  # the va time is free
    np.testing.assert_allclose(g["worst_zeta_floor"], [-1.0, 1.0])  # 100 (floor - zeta)
    np.testing.assert_allclose(g["time_at_da_limit"], 0.5)  # 0.05 s over, / 0.1 s
    g = D.TransientObjective(time_at_va_limit_max_s=0.2, time_scale_s=0.05).constraints(
        _values(9.0, 0.15), np.array([0.0]))
    assert set(g) == {"time_at_va_limit"}
    np.testing.assert_allclose(g["time_at_va_limit"], -1.0)
    assert D.TransientObjective().constraints(_values(1, 1), np.zeros(3)) == {}


def test_named_values_give_the_half_time_beside_the_rate():
    v = _values(0.6, 0.1)
    v[0] = np.log(2.0) / 0.5
    out = D.named_values(v)
    assert out["weave_half_time_s"] == pytest.approx(0.5)
    assert out["time_at_da_limit_s"] == 0.6
    v[0] = -0.1  # a growing envelope has no half time
    assert D.named_values(v)["weave_half_time_s"] is None


def test_kkt_residual_of_hand_made_epigraph_problems():
    jp = np.array([[1.0, 0.0]])
    mid = np.array([0.5, 0.5])
    # one piece, its gradient (norm a) unopposed: the least ||(lam grad, lam - 1)|| is
    # a / sqrt(1 + a^2) (the multipliers' sum is the last, soft, row)
    assert kkt_residual(np.array([1.0]), jp, np.array([-1.0]), np.array([[1.0, 0.0]]),
                        mid) == pytest.approx(np.sqrt(0.5))
    assert kkt_residual(np.array([1.0]), 3.0 * jp, np.zeros(0), np.zeros((0, 2)),
                        mid) == pytest.approx(3.0 / np.sqrt(10.0))
    # the same gradient held by an active constraint: a KKT point
    assert kkt_residual(np.array([1.0]), jp, np.array([0.0]), np.array([[1.0, 0.0]]),
                        mid) == pytest.approx(0.0, abs=1e-12)
    # ... or by the upper bound face of the variable it points along
    assert kkt_residual(np.array([1.0]), jp, np.zeros(0), np.zeros((0, 2)),
                        np.array([1.0, 0.5])) == pytest.approx(0.0, abs=1e-12)
    # two active pieces pulling apart balance (multipliers 1/2, 1/2) ...
    two = np.array([[1.0, 0.0], [-1.0, 0.0]])
    assert kkt_residual(np.array([2.0, 2.005]), two, np.zeros(0), np.zeros((0, 2)),
                        mid) == pytest.approx(0.0, abs=1e-12)
    # ... but not when the second is above the least by more than active_piece
    assert kkt_residual(np.array([2.0, 2.5]), two, np.zeros(0), np.zeros((0, 2)),
                        mid) == pytest.approx(np.sqrt(0.5))
