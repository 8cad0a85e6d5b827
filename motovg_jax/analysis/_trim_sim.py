"""Trim by nonlinear simulation with the paper's PI/PID trim loops: the paper's own method,
used here as an independent cross-check of the Newton trim (docs/model.md)."""

import jax.numpy as jnp
import numpy as np

from ..models import Inputs
from ._simulate import simulate
from ._trim import EXCLUDED


def trim_by_simulation(model, speed_m_s, roll_rad, y0, inputs=None, t1_s=60.0, rtol=1e-10,
                       atol=1e-10, max_steps=400_000):
    """Run the model with the trim loops (speed PI -> drive torque, roll PID -> steering
    torque) from ``y0`` for ``t1_s`` seconds and return the final state and the loops'
    final torques: at a stable operating point this converges to the steady-cornering
    equilibrium. The loops' feed-forward torques come from ``inputs`` (default zero and
    the drag feed-forward), so the integrators must find the trim torques themselves.

    Returns ``dict(y, steer_torque_Nm, drive_torque_Nm, max_abs_state_rate, num_steps,
    state_names)``; ``max_abs_state_rate`` is max |dy/dt| at the end (distances excluded):
    small only if the simulation has settled.
    """
    from ..control import TrimLoops
    from ._trim import feedforward_drive_torque

    inputs = Inputs(da_m=0.015) if inputs is None else inputs
    td0 = float(feedforward_drive_torque(model, speed_m_s))
    ctl = TrimLoops.for_model(model, speed_m_s, roll_rad, drive_torque0_Nm=td0,
                              steer_torque0_Nm=inputs.steer_torque_Nm)
    sim = simulate(model, y0, t1_s, jnp.array([t1_s]), inputs=inputs, controller=ctl,
                   controller_state0=jnp.zeros(2), rtol=rtol, atol=atol, max_steps=max_steps)
    n = len(model.state_names)
    yc = sim.ys[-1]
    y, c = yc[:n], yc[n:]
    inp, _ = ctl(t1_s, y, c, inputs)
    keep = np.array([i for i, s in enumerate(model.state_names) if s not in EXCLUDED])
    f = model.vector_field(0.0, y, inp)
    return {"y": y, "steer_torque_Nm": float(inp.steer_torque_Nm),
            "drive_torque_Nm": float(inp.drive_torque_Nm),
            "max_abs_state_rate": float(jnp.max(jnp.abs(f[keep]))),
            "num_steps": int(sim.num_steps), "state_names": model.state_names}


def compare_trims(model, newton, simulated):
    """Per-state difference between a Newton trim and a simulated one: the largest
    ``|dy| / (1 + |y|)`` (absolute below 1, relative above) over the states without the
    distances, and the torque differences (N m)."""
    keep = [i for i, s in enumerate(model.state_names) if s not in EXCLUDED]
    a, b = np.asarray(newton.y)[keep], np.asarray(simulated["y"])[keep]
    err = np.abs(a - b) / (1 + np.abs(a))
    worst = int(np.argmax(err))
    return {"max_scaled_diff": float(err.max()),
            "worst_state": model.state_names[keep[worst]],
            "steer_torque_diff_Nm": abs(float(newton.inputs.steer_torque_Nm)
                                        - simulated["steer_torque_Nm"]),
            "drive_torque_diff_Nm": abs(float(newton.inputs.drive_torque_Nm)
                                        - simulated["drive_torque_Nm"])}
