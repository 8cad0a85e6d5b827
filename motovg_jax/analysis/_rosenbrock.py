"""A linearly implicit Rosenbrock-W solver for diffrax: ROS34PW2 with a reused Jacobian.

Why: the SEL model's in-plane poles near -270 1/s (tyre radial compliance with the wheel
spin/slip coupling) and the frame twist (-15 +- 213j) cap an explicit solver's step at
h|lambda| ~ 3 whatever the tolerance (docs/model.md, Performance). A Rosenbrock method
solves one linear system per stage instead of a Newton iteration, and the W-method
property means its order (3) holds for *any* matrix in place of the Jacobian, so one
``jacfwd`` of the vector field can be reused over many steps.

Method: ROS34PW2 of Rang & Angermann (BIT 45, 2005): 4 stages, order 3 with an embedded
order-2 solution for the error estimate, stiffly accurate, L-stable with the exact
Jacobian, W-method of order 3. In the un-transformed form (Hairer & Wanner, Solving ODEs
II, sec. IV.7, with W in place of J):

    (I - h g W) k_i = h f(t + a_i h, y + sum_j alpha_ij k_j) + h W sum_{j<i} gamma_ij k_j
    y1 = y + sum_i b_i k_i,   error = sum_i (b_i - bhat_i) k_i.

A non-autonomous field is handled as the autonomised system with a zero time column in W,
which the W-method's order conditions allow. Dense output: cubic Hermite from f(y0) and
f(y1) (the latter is kept as the next step's f(y0), so a step costs 4 evaluations).
"""

from typing import ClassVar

import diffrax
import jax
import jax.numpy as jnp
import numpy as np

# ROS34PW2 coefficients (Rang & Angermann 2005, Table 4.2 / the tableau used by PETSc's
# TSROSWRA34PW2): alpha strictly lower, gamma lower with diagonal g.
_G = 4.3586652150845900e-01
_ALPHA = np.array([
    [0.0, 0.0, 0.0, 0.0],
    [8.7173304301691801e-01, 0.0, 0.0, 0.0],
    [8.4457060015369423e-01, -1.1299064236484185e-01, 0.0, 0.0],
    [0.0, 0.0, 1.0, 0.0],
])
_GAMMA = np.array([
    [_G, 0.0, 0.0, 0.0],
    [-8.7173304301691801e-01, _G, 0.0, 0.0],
    [-9.0338057013044082e-01, 5.4180672388095326e-02, _G, 0.0],
    [2.4212380706095346e-01, -1.2232505839045147e+00, 5.4526025533510214e-01, _G],
])
_B = np.array([2.4212380706095346e-01, -1.2232505839045147e+00, 1.5452602553351020e+00, _G])
_BHAT = np.array([3.7810903145819369e-01, -9.6042292212423178e-02, 0.5,
                  2.1793326075422950e-01])
_C = _ALPHA.sum(axis=1)


class ROS34PW2(diffrax.AbstractAdaptiveSolver):
    """Rosenbrock-W solver (order 3, embedded order 2, 4 stages) for a flat-array ODE.

    Args:
        jacobian_every: recompute the Jacobian (``jax.jacfwd`` of the vector field) after
            this many accepted steps; 1 recomputes it every step (a classical Rosenbrock
            method). Between refreshes the stale matrix is used as the method's W, which
            keeps the order but not necessarily L-stability: the step-size controller
            rejects and shrinks a step that goes wrong.
    """

    jacobian_every: int = 10
    term_structure: ClassVar = diffrax.AbstractTerm
    interpolation_cls: ClassVar = diffrax.ThirdOrderHermitePolynomialInterpolation

    def order(self, terms):
        return 3

    def error_order(self, terms):
        return 3  # the embedded solution is order 2: local error O(h^3)

    def _jac(self, terms, t, y, args):
        return jax.jacfwd(lambda z: terms.vf(t, z, args))(y)

    def init(self, terms, t0, t1, y0, args):
        if jnp.ndim(y0) != 1:
            raise ValueError(f"ROS34PW2 needs a 1-D state array, got shape {jnp.shape(y0)}")
        if int(self.jacobian_every) < 1:
            raise ValueError(f"`jacobian_every` must be >= 1, got {self.jacobian_every}")
        f0 = terms.vf(t0, y0, args)
        return f0, self._jac(terms, t0, y0, args), jnp.array(0, dtype=jnp.int32)

    def step(self, terms, t0, t1, y0, args, solver_state, made_jump):
        f0, W, age = solver_state
        f0 = jax.lax.cond(made_jump, lambda: terms.vf(t0, y0, args), lambda: f0)
        refresh = jnp.logical_or(age >= self.jacobian_every, made_jump)
        W = jax.lax.cond(refresh, lambda: self._jac(terms, t0, y0, args), lambda: W)
        age = jnp.where(refresh, 0, age)
        h = t1 - t0
        n = y0.shape[0]
        # One dense inverse per step (27 x 27 for the SEL model), applied to the 4 stages.
        # jnp.linalg.solve rather than lu_factor/lu_solve: the batched LAPACK triangular
        # solve behind lu_solve/cho_solve is the kernel that deadlocked under vmap on this
        # jaxlib (docs/reference/jax_numerics.md).
        Minv = jnp.linalg.solve(jnp.eye(n, dtype=y0.dtype) - (h * _G) * W,
                                jnp.eye(n, dtype=y0.dtype))
        ks = []
        for i in range(4):
            if i == 0:
                fi = f0
            else:
                yi = y0 + sum(_ALPHA[i, j] * ks[j] for j in range(i) if _ALPHA[i, j] != 0.0)
                fi = terms.vf(t0 + _C[i] * h, yi, args)
            rhs = h * fi
            if i > 0:
                rhs = rhs + h * (W @ sum(_GAMMA[i, j] * ks[j] for j in range(i)))
            ks.append(Minv @ rhs)
        y1 = y0 + sum(_B[i] * ks[i] for i in range(4))
        y_error = sum((_B[i] - _BHAT[i]) * ks[i] for i in range(4))
        f1 = terms.vf(t1, y1, args)
        dense_info = dict(y0=y0, y1=y1, k0=h * f0, k1=h * f1)
        return y1, y_error, dense_info, (f1, W, age + 1), diffrax.RESULTS.successful

    def func(self, terms, t0, y0, args):
        return terms.vf(t0, y0, args)
