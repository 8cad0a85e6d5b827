"""The paper's trim controllers (§II-A): speed error -> rear drive torque (PI) and roll-angle
error -> steering torque (PID), as an optional controller for ``analysis.simulate``."""

import equinox as eqx
import jax.numpy as jnp


class TrimLoops(eqx.Module):
    """PI speed loop and PID roll loop.

    drive torque = T_d0 + kp_v e_v + ki_v int(e_v),            e_v = speed_ref - u   (m/s)
    steer torque = T_s0 - (kp_r e_r + ki_r int(e_r) + kd_r roll_rate),  e_r = roll - roll_ref

    The minus sign on the roll loop: a positive steering torque (steering left) makes the
    machine roll to the right (positive roll) at all but walking speeds (counter-steering),
    so roll to the right is corrected by a negative torque. Controller states:
    ``[int(e_v) (m), int(e_r) (rad s)]``. The default gains were chosen by hand to hold
    straight running and mild cornering of the GSX-R1000 from 20 to 75 m/s (tested).
    """

    speed_ref_m_s: jnp.ndarray
    roll_ref_rad: jnp.ndarray
    drive_torque0_Nm: jnp.ndarray = eqx.field(converter=jnp.asarray, default=0.0)
    steer_torque0_Nm: jnp.ndarray = eqx.field(converter=jnp.asarray, default=0.0)
    kp_v: jnp.ndarray = eqx.field(converter=jnp.asarray, default=150.0)  # N m / (m/s)
    ki_v: jnp.ndarray = eqx.field(converter=jnp.asarray, default=60.0)  # N m / m
    kp_r: jnp.ndarray = eqx.field(converter=jnp.asarray, default=300.0)  # N m / rad
    ki_r: jnp.ndarray = eqx.field(converter=jnp.asarray, default=300.0)  # N m / (rad s)
    kd_r: jnp.ndarray = eqx.field(converter=jnp.asarray, default=30.0)  # N m s / rad
    i_u: int = eqx.field(static=True, default=0)
    i_roll: int = eqx.field(static=True, default=1)
    i_roll_rate: int = eqx.field(static=True, default=2)

    @classmethod
    def for_model(cls, model, speed_ref_m_s, roll_ref_rad=0.0, **kw):
        return cls(speed_ref_m_s=jnp.asarray(speed_ref_m_s, dtype=jnp.float64),
                   roll_ref_rad=jnp.asarray(roll_ref_rad, dtype=jnp.float64),
                   i_u=model.index("u"), i_roll=model.index("roll"),
                   i_roll_rate=model.index("roll_rate"), **kw)

    def __call__(self, t, y, c, inputs):
        ev = self.speed_ref_m_s - y[self.i_u]
        er = y[self.i_roll] - self.roll_ref_rad
        drive = self.drive_torque0_Nm + self.kp_v * ev + self.ki_v * c[0]
        steer = self.steer_torque0_Nm - (self.kp_r * er + self.ki_r * c[1]
                                         + self.kd_r * y[self.i_roll_rate])
        inp = eqx.tree_at(lambda i: (i.drive_torque_Nm, i.steer_torque_Nm), inputs,
                          (drive * jnp.ones_like(inputs.drive_torque_Nm),
                           steer * jnp.ones_like(inputs.steer_torque_Nm)))
        return inp, jnp.stack([ev, er])
