"""Time-domain simulation of the anti-windup compensator block alone (Fig. 8), driven by a
prescribed yaw-rate signal."""

import diffrax
import equinox as eqx
import jax.numpy as jnp

from ..control import compensator_init, compensator_outputs, compensator_vector_field


@eqx.filter_jit
def simulate_compensator(
    comp,
    yaw_rate,
    ts,
    args=None,
    y0=None,
    rtol=1e-8,
    atol=1e-10,
    max_steps=200_000,
):
    """Integrate the compensator of Fig. 8 for a yaw-rate input ``yaw_rate(t, args)`` (rad/s).

    Solver: Tsit5 with a PID step-size controller. The block is stiff only while saturated
    (back-calculation poles near -kd = -1e4 1/s), which an explicit solver handles with
    ~1e4 steps per second; the tolerances are tight because the saturation knee is sharp
    (sc = 5000 1/m). Reaching ``max_steps`` raises diffrax's error ("The maximum number of
    solver steps was reached. Try increasing `max_steps`.").

    Args:
        comp: ``CompensatorParams``.
        yaw_rate: callable ``(t, args) -> yaw rate`` (a pure JAX function).
        ts: save times, s, shape (n,), increasing; the solve runs from ts[0] to ts[-1].
        args: pytree passed to ``yaw_rate`` (differentiable).
        y0: initial state ``[w, da~]``; default :func:`compensator_init` at yaw_rate(ts[0]).

    Returns:
        ``(states, outputs)``: states (n, 2) and a ``CompensatorOutputs`` of (n,) arrays.
    """
    ts = jnp.asarray(ts, dtype=jnp.float64)
    if ts.ndim != 1 or ts.shape[0] < 2:
        raise ValueError(f"`ts` must be a 1-D array of at least 2 times, got shape {ts.shape}")
    if y0 is None:
        y0 = compensator_init(comp, yaw_rate(ts[0], args))

    def vf(t, y, a):
        return compensator_vector_field(comp, y, yaw_rate(t, a))

    sol = diffrax.diffeqsolve(
        diffrax.ODETerm(vf),
        diffrax.Tsit5(),
        t0=ts[0],
        t1=ts[-1],
        dt0=1e-4,
        y0=y0,
        args=args,
        saveat=diffrax.SaveAt(ts=ts),
        stepsize_controller=diffrax.PIDController(rtol=rtol, atol=atol),
        max_steps=max_steps,
    )
    outs = eqx.filter_vmap(lambda t, y: compensator_outputs(comp, y, yaw_rate(t, args)))(
        ts, sol.ys
    )
    return sol.ys, outs
