"""Linearisation of a model's vector field by forward-mode autodiff (jax.jacfwd).

``dx/dt = A x + B u``, ``y = C x + D u`` about a trim, with named states, inputs and outputs.
Inputs (``INPUT_NAMES``): steering torque (N m), drive torque (N m), actuator displacement
da (m) and its rate (m/s), and the road under each wheel: a height offset (m) and a slope
(dh/ds, dimensionless; the wheel then sees a height rate slope x its rolling speed). The
road inputs perturb the model's own road profile at the trim's travelled distance.
"""

import dataclasses

import equinox as eqx
import jax
import jax.numpy as jnp

from ..models import ROAD_STATES as EXCLUDED  # the travelled distances: never linearised

INPUT_NAMES = ("steer_torque_Nm", "drive_torque_Nm", "da_m", "da_dot_m_s",
               "rear_road_m", "front_road_m", "rear_road_slope", "front_road_slope")
DEFAULT_OUTPUTS = ("yaw_rate", "roll", "steer", "swingarm_angle", "roll_rate", "steer_rate")


class _PerturbedRoad(eqx.Module):
    """``base(s) + h + c s`` per wheel: a differentiable road perturbation for linearisation.
    Hashable and comparable so that jit caches the program."""

    base: object = eqx.field(static=True)

    def __call__(self, s, args):
        base_args, h, c = args
        return self.base(s, base_args) + h + c * s


class Linearisation(eqx.Module):
    """``A`` (n, n), ``B`` (n, m), ``C`` (p, n), ``D`` (p, m) about a trim.

    The travelled-distance states (cyclic on a flat road) are left out of the state.
    ``state_names``, ``input_names`` (:data:`INPUT_NAMES`) and ``output_names`` label rows
    and columns; :meth:`input` and :meth:`output` give column/row indices by name.
    """

    A: jnp.ndarray
    B: jnp.ndarray
    C: jnp.ndarray
    D: jnp.ndarray
    state_names: tuple = eqx.field(static=True)
    input_names: tuple = eqx.field(static=True)
    output_names: tuple = eqx.field(static=True, default=())

    def input(self, name):
        if name not in self.input_names:
            raise ValueError(f"unknown input {name!r}; allowed {self.input_names}")
        return self.input_names.index(name)

    def output(self, name):
        if name not in self.output_names:
            raise ValueError(f"unknown output {name!r}; allowed {self.output_names}")
        return self.output_names.index(name)

    def state(self, name):
        if name not in self.state_names:
            raise ValueError(f"unknown state {name!r}; allowed {self.state_names}")
        return self.state_names.index(name)


def kept_indices(model):
    """Indices (model layout) of the linearised states: all but :data:`EXCLUDED`."""
    return [i for i, n in enumerate(model.state_names) if n not in EXCLUDED]


def input_vector(inputs):
    """The trim's inputs as the (8,) vector of :data:`INPUT_NAMES` (road terms zero)."""
    return jnp.concatenate([jnp.stack([inputs.steer_torque_Nm, inputs.drive_torque_Nm,
                                       inputs.da_m, inputs.da_dot_m_s]) * 1.0, jnp.zeros(4)])


def state_input_field(model, y, inputs, x, u, road_args=None):
    """The vector field as a function of the linearised state ``x`` (states of
    :func:`kept_indices`; the distances held at ``y``'s) and the input vector ``u``
    (:data:`INPUT_NAMES`, the road terms perturbing the model's road), rows of ``x``:
    ``A = d/dx``, ``B = d/du`` at ``(y[kept], input_vector(inputs))``. The model is an
    argument so that derivatives w.r.t. its parameters compose (design tangents)."""
    keep_a = jnp.array(kept_indices(model))
    inp = eqx.tree_at(lambda i: (i.steer_torque_Nm, i.drive_torque_Nm, i.da_m,
                                 i.da_dot_m_s), inputs, tuple(u[:4]))
    if not model.has_tyres:
        return model.vector_field(0.0, y.at[keep_a].set(x), inp)[keep_a]
    pmodel = dataclasses.replace(model, road=_PerturbedRoad(model.road))
    return pmodel.vector_field(0.0, y.at[keep_a].set(x), inp,
                               (road_args, u[4:6], u[6:8]))[keep_a]


def linearise(model, y, inputs, outputs=None, road_args=None):
    """jacfwd of ``model.vector_field`` at ``(y, inputs)`` (a trim).

    Args:
        model: an ``SELModel``.
        y: the reduced state (model layout, distances included; they are held).
        inputs: the trim's ``Inputs``.
        outputs: state names measured by ``C`` (``D`` is zero: no feed-through); default
            those of :data:`DEFAULT_OUTPUTS` that the model has.
        road_args: the model road's own arguments.

    Returns a :class:`Linearisation` (A, B, C, D) over the states without the distances.
    """
    if outputs is None:
        outputs = tuple(o for o in DEFAULT_OUTPUTS if o in model.state_names)
    bad = [o for o in outputs if o not in model.state_names or o in EXCLUDED]
    if bad:
        raise ValueError(f"`outputs`: unknown {bad}; choose from the model's states "
                         f"{tuple(s for s in model.state_names if s not in EXCLUDED)}")
    keep = kept_indices(model)
    names = tuple(model.state_names[i] for i in keep)
    y = jnp.asarray(y)
    u0 = input_vector(inputs)
    A, B = jax.jacfwd(lambda x, u: state_input_field(model, y, inputs, x, u, road_args),
                      argnums=(0, 1))(y[jnp.array(keep)], u0)
    C = jnp.eye(len(names))[jnp.array([names.index(o) for o in outputs])]
    D = jnp.zeros((len(outputs), len(INPUT_NAMES)))
    return Linearisation(A=A, B=B, C=C, D=D, state_names=names, input_names=INPUT_NAMES,
                         output_names=tuple(outputs))
