"""Nonlinear simulation of a model with diffrax."""

import diffrax
import equinox as eqx
import jax.numpy as jnp

from .._programs import exported_program
from ..models import Inputs
from ._bdf import bdf_solve
from ._rosenbrock import ROS34PW2

SOLVERS = ("tsit5", "ros34pw2", "bdf")


class Simulation(eqx.Module):
    """Result of :func:`simulate`: save times ``ts`` (n,), states ``ys`` (n, n_state) with the
    model's named layout, the solver's step count (accepted and rejected) and ``stats``:
    diffrax's ``num_steps``/``num_accepted_steps``, or for ``solver="bdf"`` the
    :class:`~motovg_jax.analysis.BDFStats` fields (``nfev``, ``njev``, ``nlu``, ``status``...)."""

    ts: jnp.ndarray
    ys: jnp.ndarray
    num_steps: jnp.ndarray
    state_names: tuple = eqx.field(static=True)
    stats: dict = eqx.field(default_factory=dict)

    def __getitem__(self, name):
        """Time history of a named state, e.g. ``sim["roll"]``."""
        if name not in self.state_names:
            raise ValueError(f"unknown state {name!r}; states are {self.state_names}")
        return self.ys[:, self.state_names.index(name)]


def _rhs(t, y, args):
    model, inputs, controller, road_args = args
    if controller is None:
        return model.vector_field(t, y, inputs, road_args)
    n = len(model.state_names)
    inp, dc = controller(t, y[:n], y[n:], inputs)
    return jnp.concatenate([model.vector_field(t, y[:n], inp, road_args), dc])


@exported_program
def simulate(
    model,
    y0,
    t1,
    saveat=None,
    inputs=None,
    controller=None,
    controller_state0=None,
    road_args=None,
    rtol=1e-6,
    atol=1e-8,
    max_steps=200_000,
    dt0=1e-3,
    throw=True,
    adjoint=None,
    constant_step_s=None,
    solver="tsit5",
    jacobian_every=10,
):
    """Integrate a model from ``y0`` at t = 0 to ``t1`` (s).

    Solver (``solver``): ``"tsit5"`` (default), explicit 5th-order Runge-Kutta;
    ``"ros34pw2"``, a linearly implicit 3rd-order Rosenbrock-W method with a Jacobian
    (``jax.jacfwd`` of the field) reused over ``jacobian_every`` accepted steps
    (:class:`~motovg_jax.analysis.ROS34PW2`), both diffrax solvers with a PID step-size
    controller; or ``"bdf"``, the JAX-native variable-order BDF integrator
    :func:`~motovg_jax.analysis.bdf_solve` (scipy's BDF algorithm in one compiled loop,
    not a diffrax solver). rtol 1e-6, atol 1e-8 by default.

    Which to use (benchmarks/bench_model.py; the measured times are in docs/model.md,
    Performance): ``"bdf"`` runs fastest at every speed and compiles in between the other
    two; its error at equal tolerances is larger (about 20x Tsit5's at 75 m/s): use rtol
    1e-7 for an error near 3e-6. It differentiates in
    forward mode only (``jax.jvp``/``jax.jacfwd``; ``jax.grad`` cannot pass its
    ``while_loop``), and under ``vmap`` its Jacobian/inverse conditionals run every step, so
    for reverse-mode gradients and vmapped batches use ``"tsit5"``. The fastest poles of the
    SEL model at 20-75 m/s are the tyre relaxation lags (V/sigma ~ 100-250 1/s), the frame
    twist (~330 rad/s) and the longitudinal slip/wheel-spin coupling (~R^2 K_x / (V I), a
    few hundred 1/s above 20 m/s): Tsit5 resolves them with steps of ~10 ms at 75 m/s; below
    ~5 m/s the slip coupling stiffens as 1/V. Gradients are tested against central
    differences: Tsit5 on the SEL model (tests/test_model.py), ROS34PW2 in forward and
    reverse mode and BDF in forward mode on small ODEs (tests/test_rosenbrock.py,
    tests/test_bdf.py).

    Args:
        model: e.g. :class:`~motovg_jax.models.SELModel`.
        y0: initial reduced state (model.state_names layout).
        t1: final time, s.
        saveat: save times (n,), default 501 points on [0, t1].
        inputs: constant :class:`~motovg_jax.models.Inputs` (default zeros).
        controller: optional ``controller(t, y, c, inputs) -> (inputs_t, c_dot)`` with its
            own states ``c`` (initial ``controller_state0``), e.g. the trim loops.
        road_args: pytree passed to the model's road profile.
        adjoint: a diffrax adjoint (diffrax solvers only); default
            ``RecursiveCheckpointAdjoint`` (reverse mode, ``jax.grad``); pass
            ``diffrax.ForwardMode()`` for ``jax.jvp``/``jax.jacfwd``,
            the cheaper choice with a handful of parameters.
        solver: ``"tsit5"``, ``"ros34pw2"`` or ``"bdf"`` (see above).
        jacobian_every: ROS34PW2 only: accepted steps between Jacobian refreshes (>= 1).
        constant_step_s: if given, fixed steps of this size (s) instead of the PID
            controller: the discrete solution is then a smooth function of the parameters
            (adaptive step sequences make central differences noisy at the 1e-8 level);
            diffrax solvers only.
        throw: raise when the solver fails ("The maximum number of solver steps was
            reached. Try increasing `max_steps`."; for "bdf" also a step that fell below
            10 ulp of t); with False, check ``num_steps`` (``stats["status"]`` for "bdf").

    Returns:
        :class:`Simulation` (controller states are appended after the model states).
    """
    if solver not in SOLVERS:
        raise ValueError(f"`solver` must be one of {SOLVERS}, got {solver!r}")
    if int(jacobian_every) < 1:
        raise ValueError(f"`jacobian_every` must be an integer >= 1, got {jacobian_every!r}")
    inputs = Inputs() if inputs is None else inputs
    y0 = jnp.asarray(y0, dtype=jnp.float64)
    n = len(model.state_names)
    if y0.shape != (n,):
        raise ValueError(f"`y0` must have shape ({n},) for this model, got {y0.shape}")
    names = model.state_names
    if controller is not None:
        c0 = jnp.asarray(controller_state0, dtype=jnp.float64)
        y0 = jnp.concatenate([y0, c0])
        names = names + tuple(f"controller_{i}" for i in range(c0.shape[0]))
    ts = jnp.linspace(0.0, t1, 501) if saveat is None else jnp.asarray(saveat)
    args = (model, inputs, controller, road_args)
    if solver == "bdf":
        if constant_step_s is not None:
            raise ValueError("`constant_step_s` is not available with solver='bdf' (a "
                             "variable-order multistep method); use 'tsit5' or 'ros34pw2'")
        if adjoint is not None:
            raise ValueError("`adjoint` applies to the diffrax solvers only; solver='bdf' "
                             "supports forward-mode differentiation (jax.jvp/jacfwd)")
        ys, stats = bdf_solve(_rhs, 0.0, t1, y0, args, ts, rtol=rtol, atol=atol,
                              max_steps=max_steps, throw=throw)
        return Simulation(ts=ts, ys=ys, num_steps=stats.num_steps, state_names=names,
                          stats=stats._asdict())
    sol = diffrax.diffeqsolve(
        diffrax.ODETerm(_rhs),
        diffrax.Tsit5() if solver == "tsit5" else ROS34PW2(jacobian_every=int(jacobian_every)),
        t0=0.0,
        t1=t1,
        dt0=dt0 if constant_step_s is None else constant_step_s,
        y0=y0,
        args=args,
        saveat=diffrax.SaveAt(ts=ts),
        stepsize_controller=diffrax.PIDController(rtol=rtol, atol=atol, pcoeff=0.3,
                                                  icoeff=0.4) if constant_step_s is None
        else diffrax.ConstantStepSize(),
        max_steps=max_steps,
        throw=throw,
        adjoint=diffrax.RecursiveCheckpointAdjoint() if adjoint is None else adjoint,
    )
    return Simulation(ts=sol.ts, ys=sol.ys, num_steps=sol.stats["num_steps"], state_names=names,
                      stats={k: sol.stats[k] for k in ("num_steps", "num_accepted_steps")})
