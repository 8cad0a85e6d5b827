"""A variable-order BDF (NDF) integrator in JAX: scipy's ``BDF`` algorithm in one compiled
``lax.while_loop``.

Why: at 75 m/s the SEL model's fastest poles (tyre lags, frame twist, slip coupling:
-270 ... -3550 1/s) cap an explicit solver's step, so Tsit5 needs ~2900 field evaluations
for 5 s; the diffrax implicit and Rosenbrock solvers pay 4-6 evaluations and a linear solve
per step at order <= 5 (docs/model.md, Performance). A multistep BDF method pays about one
or two evaluations per step, reuses its Jacobian over the whole run unless Newton stalls,
and raises its order to 5 where the solution is smooth: scipy's BDF needs ~550 evaluations
and 2 Jacobians for the 75 m/s benchmark.

Method (Shampine & Reichelt, "The MATLAB ODE suite", SIAM J. Sci. Comput. 18, 1997; the
algorithm of ``scipy.integrate.BDF``, followed step for step so the two can be compared):
numerical differentiation formulas of orders 1-5 in backward-difference form on a
quasi-constant step; the difference array ``D`` (MAX_ORDER + 3 rows) is rescaled when the
step changes; a simplified Newton iteration (at most 4 iterations, convergence-rate test)
with the matrix ``(I - c J)^-1``, ``c = h / alpha_k``, formed again when ``h`` or ``J``
changes; ``J`` recomputed only when Newton fails with a stale one; the local error
``error_const_k * d`` in an RMS norm with ``atol + rtol |y|``; after ``k + 1`` equal steps
the order ``k - 1, k, k + 1`` that allows the longest step is chosen. Dense output is the
method's own interpolating polynomial (``scipy``'s ``BdfDenseOutput``).

Differences from scipy, on purpose: the Jacobian is by default a forward difference formed
as one vmapped batch of n + 1 field evaluations (``jacobian="fd"``; ``"ad"`` uses
``jax.jacfwd``: ROS34PW2, with jacfwd in its loop, compiles about 3x slower than this
solver, docs/model.md); the first Jacobian is formed on the first
step at the predicted state instead of at ``y0``; the orders are traced integers with
masked, fixed-size arrays.

Differentiation: forward mode (``jax.jvp``, ``jax.jacfwd``) through the loop works; the
step sizes, orders and the Newton matrix are held fixed (``stop_gradient``), so the tangent
is that of the discrete scheme on the step sequence taken. Reverse mode (``jax.grad``) is
not available through a ``while_loop``; use ``solver="tsit5"`` for that.
"""

from typing import NamedTuple

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from .._errors import check

MAX_ORDER = 5
NEWTON_MAXITER = 4
MIN_FACTOR = 0.2
MAX_FACTOR = 10.0

_KAPPA = np.array([0.0, -0.1850, -1.0 / 9.0, -0.0823, -0.0415, 0.0])
_GAMMA = np.hstack((0.0, np.cumsum(1.0 / np.arange(1, MAX_ORDER + 1))))
_ALPHA = (1.0 - _KAPPA) * _GAMMA
_ERROR_CONST = _KAPPA * _GAMMA + 1.0 / np.arange(1, MAX_ORDER + 2)

#: status codes of :func:`bdf_solve`
SUCCESS, MAX_STEPS, STEP_TOO_SMALL = 0, 1, 2


class BDFStats(NamedTuple):
    """Counters of one :func:`bdf_solve` run (int32 scalars)."""

    num_steps: jnp.ndarray  # step attempts, accepted and rejected (as diffrax counts)
    num_accepted: jnp.ndarray
    nfev: jnp.ndarray  # field evaluations, the Jacobian's excluded
    njev: jnp.ndarray  # Jacobians (each n + 1 evaluations with jacobian="fd")
    nlu: jnp.ndarray  # inverses of I - c J
    status: jnp.ndarray  # SUCCESS, MAX_STEPS or STEP_TOO_SMALL


def _rms(x):
    return jnp.sqrt(jnp.mean(x * x))


def _compute_R(order, factor):
    """scipy's compute_R on a fixed (MAX_ORDER + 1)^2 array, zero outside the leading
    (order + 1)^2 block."""
    i = np.arange(1, MAX_ORDER + 1)[:, None]
    j = np.arange(1, MAX_ORDER + 1)[None, :]
    M = jnp.zeros((MAX_ORDER + 1, MAX_ORDER + 1))
    M = M.at[1:, 1:].set((i - 1 - factor * j) / i)
    M = M.at[0].set(1.0)
    R = jnp.cumprod(M, axis=0)
    idx = jnp.arange(MAX_ORDER + 1)
    block = (idx[:, None] <= order) & (idx[None, :] <= order)
    return jnp.where(block, R, 0.0), block


def _change_D(D, order, factor):
    """Rescale the differences D[:order + 1] to a step ``factor`` times the current one."""
    R, block = _compute_R(order, factor)
    U, _ = _compute_R(order, 1.0)
    RU = jnp.where(block, R @ U, jnp.eye(MAX_ORDER + 1))
    return D.at[: MAX_ORDER + 1].set(RU.T @ D[: MAX_ORDER + 1])


def _fd_jacobian(fun, t, y, args):
    """Forward-difference Jacobian as one vmapped batch of n + 1 evaluations."""
    n = y.shape[0]
    dy = jnp.sqrt(jnp.finfo(y.dtype).eps) * jnp.maximum(jnp.abs(y), 1.0)
    ys = jnp.concatenate([y[None, :], y[None, :] + jnp.diag(dy)], axis=0)
    fs = jax.vmap(lambda z: fun(t, z, args))(ys)
    return ((fs[1:] - fs[0:1]) / dy[:, None]).T.reshape(n, n)


def _initial_step(fun, t0, y0, f0, args, rtol, atol, span):
    """scipy's select_initial_step (Hairer, Norsett & Wanner, sec. II.4) for order 1."""
    scale = atol + jnp.abs(y0) * rtol
    d0, d1 = _rms(y0 / scale), _rms(f0 / scale)
    h0 = jnp.where((d0 < 1e-5) | (d1 < 1e-5), 1e-6, 0.01 * d0 / jnp.maximum(d1, 1e-300))
    h0 = jnp.minimum(h0, span)
    f1 = fun(t0 + h0, y0 + h0 * f0, args)
    d2 = _rms((f1 - f0) / scale) / h0
    h1 = jnp.where((d1 <= 1e-15) & (d2 <= 1e-15), jnp.maximum(1e-6, h0 * 1e-3),
                   (0.01 / jnp.maximum(jnp.maximum(d1, d2), 1e-300)) ** 0.5)
    return jnp.minimum(jnp.minimum(100 * h0, h1), span)


class _State(NamedTuple):
    t: jnp.ndarray
    h: jnp.ndarray
    D: jnp.ndarray
    order: jnp.ndarray
    n_equal: jnp.ndarray
    J: jnp.ndarray
    Minv: jnp.ndarray
    lu_valid: jnp.ndarray
    need_jac: jnp.ndarray
    jac_fresh: jnp.ndarray
    ys: jnp.ndarray
    save_idx: jnp.ndarray
    num_steps: jnp.ndarray
    num_accepted: jnp.ndarray
    nfev: jnp.ndarray
    njev: jnp.ndarray
    nlu: jnp.ndarray
    status: jnp.ndarray


def bdf_solve(fun, t0, t1, y0, args, ts, rtol=1e-6, atol=1e-8, max_steps=100_000,
              first_step=None, jacobian="fd", throw=True):
    """Integrate ``dy/dt = fun(t, y, args)`` from ``t0`` to ``t1`` with variable-order BDF.

    Args:
        fun: vector field ``(t, y, args) -> dy/dt`` on a flat float64 array.
        t0, t1: start and end times, s (``t1 > t0``).
        y0: initial state, shape (n,).
        args: pytree passed to ``fun``.
        ts: save times, shape (m,), increasing, within [t0, t1].
        rtol, atol: tolerances of the RMS error norm with scale ``atol + rtol |y|``.
        max_steps: cap on step attempts (accepted and rejected).
        first_step: initial step, s; default scipy's automatic choice (two evaluations).
        jacobian: ``"fd"`` (vmapped forward differences, default) or ``"ad"`` (jacfwd).
        throw: raise (``equinox.error_if``) when the solve fails; with False, read
            ``stats.status`` (``MAX_STEPS`` or ``STEP_TOO_SMALL``); the rows of ``ys``
            after the failure time are then zeros.
        ``rtol`` and ``max_steps`` must be Python numbers (static under jit).

    Returns:
        ``(ys, stats)``: the solution at ``ts`` (m, n) and a :class:`BDFStats`.
    """
    if jacobian not in ("fd", "ad"):
        raise ValueError(f"`jacobian` must be 'fd' or 'ad', got {jacobian!r}")
    if int(max_steps) < 1:
        raise ValueError(f"`max_steps` must be >= 1, got {max_steps!r}")
    y0 = jnp.asarray(y0, dtype=jnp.float64)
    if y0.ndim != 1:
        raise ValueError(f"`y0` must be a 1-D array, got shape {y0.shape}")
    ts = jnp.asarray(ts, dtype=jnp.float64)
    if ts.ndim != 1 or ts.shape[0] < 1:
        raise ValueError(f"`ts` must be a non-empty 1-D array, got shape {ts.shape}")
    n, m = y0.shape[0], ts.shape[0]
    t0 = jnp.asarray(t0, dtype=jnp.float64)
    t1 = jnp.asarray(t1, dtype=jnp.float64)
    t1 = check(t1, t1 <= t0, "`t1` must be greater than `t0`")
    ts = check(ts, (ts < t0) | (ts > t1) | (jnp.diff(ts, prepend=ts[0]) < 0),
               "`ts` must be increasing and within [t0, t1]")
    eye = jnp.eye(n, dtype=y0.dtype)
    sg = jax.lax.stop_gradient
    newton_tol = max(10 * np.finfo(float).eps / rtol, min(0.03, rtol ** 0.5))
    alpha, gamma, error_const = (jnp.asarray(a) for a in (_ALPHA, _GAMMA, _ERROR_CONST))
    rows = jnp.arange(MAX_ORDER + 3)

    def jac_fn(t, y):
        if jacobian == "ad":
            return jax.jacfwd(lambda z: fun(t, z, args))(y)
        return _fd_jacobian(fun, t, y, args)

    f0 = fun(t0, y0, args)
    span = t1 - t0
    h = sg(_initial_step(fun, t0, y0, f0, args, rtol, atol, span)) if first_step is None \
        else jnp.asarray(first_step, dtype=jnp.float64)
    D = jnp.zeros((MAX_ORDER + 3, n), dtype=y0.dtype).at[0].set(y0).at[1].set(f0 * h)
    ys = jnp.where((ts <= t0)[:, None], y0[None, :], jnp.zeros((ts.shape[0], n)))
    i32 = jnp.int32
    s0 = _State(t=t0, h=h, D=D, order=jnp.array(1, i32), n_equal=jnp.array(0, i32),
                J=jnp.zeros((n, n)), Minv=eye, lu_valid=jnp.array(False),
                need_jac=jnp.array(True), jac_fresh=jnp.array(False), ys=ys,
                save_idx=jnp.sum(ts <= t0).astype(i32),
                num_steps=jnp.array(0, i32), num_accepted=jnp.array(0, i32),
                nfev=jnp.array(2 if first_step is None else 1, i32),
                njev=jnp.array(0, i32), nlu=jnp.array(0, i32), status=jnp.array(SUCCESS, i32))

    def newton(t_new, y_pred, c, psi, Minv, scale):
        def cond(c_):
            k, _, _, _, converged, failed = c_
            return (k < NEWTON_MAXITER) & ~converged & ~failed

        def body(c_):
            k, y, d, dy_norm_old, _, _ = c_
            f = fun(t_new, y, args)
            dy = Minv @ (c * f - psi - d)
            dy_norm = sg(_rms(dy / scale))
            rate = dy_norm / jnp.where(k > 0, dy_norm_old, 1.0)
            one_minus = jnp.where(rate < 1.0, 1.0 - rate, 1.0)
            diverging = (k > 0) & ((rate >= 1.0) | (
                rate ** (NEWTON_MAXITER - k) / one_minus * dy_norm > newton_tol))
            failed = ~jnp.all(jnp.isfinite(f)) | diverging
            y = jnp.where(failed, y, y + dy)
            d = jnp.where(failed, d, d + dy)
            converged = ~failed & ((dy_norm == 0.0) | (
                (k > 0) & (rate / one_minus * dy_norm < newton_tol)))
            return k + 1, y, d, dy_norm, converged, failed

        init = (jnp.array(0, i32), y_pred, jnp.zeros_like(y_pred), jnp.array(1.0),
                jnp.array(False), jnp.array(False))
        k, y, d, _, converged, _ = jax.lax.while_loop(cond, body, init)
        return converged, k, y, d

    def step(s):
        order = s.order
        min_step = 10.0 * jnp.abs(jnp.nextafter(s.t, jnp.inf) - s.t)
        too_small = s.h < min_step
        # the last step ends exactly at t1
        over = s.t + s.h > t1
        factor = jnp.where(over, (t1 - s.t) / s.h, 1.0)
        D = jnp.where(over, _change_D(s.D, order, factor), s.D)
        t_new = jnp.where(over, t1, s.t + s.h)
        h = t_new - s.t
        n_equal = jnp.where(over, 0, s.n_equal)
        lu_valid = s.lu_valid & ~over

        upto = rows <= order
        y_pred = jnp.sum(jnp.where(upto[:, None], D, 0.0), axis=0)
        scale = atol + rtol * jnp.abs(y_pred)
        g = jnp.where(upto & (rows >= 1), jnp.concatenate([gamma, jnp.zeros(2)]), 0.0)
        psi = (g @ D) / alpha[order]
        c = h / alpha[order]

        J = jax.lax.cond(s.need_jac, lambda: sg(jac_fn(t_new, y_pred)), lambda: s.J)
        njev = s.njev + s.need_jac.astype(i32)
        jac_fresh = s.jac_fresh | s.need_jac
        lu_valid = lu_valid & ~s.need_jac
        # The inverse instead of lu_factor/lu_solve: the batched LAPACK triangular solve is
        # the kernel that deadlocked under vmap on this jaxlib (docs/reference/
        # jax_numerics.md); for n ~ 30 a matrix-vector product per Newton iteration is cheap.
        Minv = jax.lax.cond(lu_valid, lambda: s.Minv,
                            lambda: sg(jnp.linalg.solve(eye - sg(c) * J, eye)))
        nlu = s.nlu + (~lu_valid).astype(i32)
        converged, n_iter, y_new, d = newton(t_new, y_pred, c, psi, Minv, scale)
        nfev = s.nfev + n_iter

        # Newton failed: a fresh Jacobian first, then halve the step.
        retry_jac = ~converged & ~jac_fresh
        halve = ~converged & jac_fresh
        safety = 0.9 * (2 * NEWTON_MAXITER + 1) / (2 * NEWTON_MAXITER + n_iter)
        scale_new = atol + rtol * jnp.abs(y_new)
        error_norm = sg(_rms(error_const[order] * d / scale_new))
        reject = converged & (error_norm > 1.0)
        accept = converged & ~reject & ~too_small
        shrink = jnp.where(
            halve, 0.5,
            jnp.maximum(MIN_FACTOR, safety * jnp.where(reject, error_norm, 1.0)
                        ** (-1.0 / (order + 1))))

        # accepted: update the differences (scipy: D[k+2] = d - D[k+1]; D[k+1] = d;
        # D[i] += D[i+1] for i = k ... 0)
        Dm = jnp.where(upto[:, None], D, 0.0)
        tail = jnp.cumsum(Dm[::-1], axis=0)[::-1]
        Dk1 = jnp.take(D, order + 1, axis=0)
        D_acc = jnp.where(upto[:, None], tail + d[None, :],
                          jnp.where((rows == order + 1)[:, None], d[None, :],
                                    jnp.where((rows == order + 2)[:, None],
                                              (d - Dk1)[None, :], D)))
        # dense output at the save times in (t, t_new], from the order-k interpolant
        j = jnp.arange(MAX_ORDER)
        shift, denom = t_new - h * j, h * (1 + j)

        def save_cond(c_):
            i, _ = c_
            return accept & (i < m) & (ts[jnp.minimum(i, m - 1)] <= t_new)

        def save_body(c_):
            i, ys_ = c_
            p = jnp.where(j < order, jnp.cumprod((ts[i] - shift) / denom), 0.0)
            return i + 1, ys_.at[i].set(D_acc[0] + p @ D_acc[1: MAX_ORDER + 1])

        save_idx, ys = jax.lax.while_loop(save_cond, save_body, (s.save_idx, s.ys))

        # order and step selection after order + 1 equal steps
        n_eq_acc = n_equal + 1
        choose = accept & (n_eq_acc >= order + 1)
        err_m = jnp.where(order > 1, _rms(error_const[order - 1]
                                          * jnp.take(D_acc, order, axis=0) / scale_new),
                          jnp.inf)
        err_p = jnp.where(order < MAX_ORDER, _rms(error_const[jnp.minimum(order + 1,
                                                                          MAX_ORDER)]
                                                   * jnp.take(D_acc, order + 2, axis=0)
                                                   / scale_new), jnp.inf)
        norms = sg(jnp.stack([err_m, error_norm, err_p]))
        expo = -1.0 / (order + jnp.arange(3)).astype(norms.dtype)
        factors = jnp.where(norms == 0.0, jnp.inf, norms ** expo)
        new_order = jnp.clip(order + jnp.argmax(factors).astype(i32) - 1, 1, MAX_ORDER)
        grow = jnp.minimum(MAX_FACTOR, safety * jnp.max(factors))

        # one rescale of the differences: to the chosen order and step after an accepted
        # step, to the shrunk step after a rejected one (none when only J is refreshed)
        rescale = choose | (~accept & ~retry_jac)
        D_base = jnp.where(accept, D_acc, D)
        D_next = jnp.where(rescale, _change_D(D_base, jnp.where(accept, new_order, order),
                                              jnp.where(accept, grow, shrink)), D_base)
        h_next = jnp.where(accept, jnp.where(choose, h * grow, h),
                           jnp.where(retry_jac, h, h * shrink))
        n_equal_next = jnp.where(accept, jnp.where(choose, 0, n_eq_acc),
                                 jnp.where(retry_jac, n_equal, 0))
        # (I - cJ)^-1 stays valid unless h changed; after a rejection by the error test
        # scipy keeps the stale one; a J refresh invalidates it at the next attempt
        lu_next = jnp.where(accept, ~choose, ~halve)
        status = jnp.where(too_small, STEP_TOO_SMALL, s.status)
        keep = too_small  # a too-small step stops the loop without changing the state
        pick = lambda new, old: jnp.where(keep, old, new)  # noqa: E731
        return _State(
            t=pick(jnp.where(accept, t_new, s.t), s.t),
            h=pick(h_next, s.h), D=pick(D_next, s.D),
            order=pick(jnp.where(choose, new_order, order), order),
            n_equal=pick(n_equal_next, s.n_equal), J=J, Minv=Minv,
            lu_valid=pick(lu_next, s.lu_valid),
            need_jac=pick(retry_jac, s.need_jac),
            jac_fresh=pick(jnp.where(accept, False, jac_fresh), s.jac_fresh),
            ys=ys, save_idx=save_idx, num_steps=s.num_steps + 1,
            num_accepted=s.num_accepted + accept.astype(i32), nfev=nfev, njev=njev,
            nlu=nlu, status=status)

    def cond(s):
        return (s.t < t1) & (s.status == SUCCESS) & (s.num_steps < max_steps)

    s = jax.lax.while_loop(cond, step, s0)
    status = jnp.where((s.status == SUCCESS) & (s.t < t1), MAX_STEPS, s.status)
    ys = s.ys
    if throw:
        ys = eqx.error_if(ys, status == MAX_STEPS,
                          "BDF: the maximum number of steps was reached before t1; increase "
                          "`max_steps` or loosen rtol/atol")
        ys = eqx.error_if(ys, status == STEP_TOO_SMALL,
                          "BDF: the step size fell below 10 ulp of t (Newton keeps failing "
                          "or the error test cannot be met): check the state and inputs for "
                          "NaN or a singular model, or try solver='tsit5'")
    stats = BDFStats(num_steps=s.num_steps, num_accepted=s.num_accepted, nfev=s.nfev,
                     njev=s.njev, nlu=s.nlu, status=status)
    return ys, stats
