"""The parameter schema: every value of the parameter file, once.

Each entry (:class:`ParameterSpec`) says the value's dotted key in the file, its unit, its
constraint, its shape and the field of :class:`~motovg_jax.params.MotorcycleParams` it
goes to. Loading and validation (:func:`check_value`), the assembly of the typed records
and its inverse (:func:`assemble`, :func:`values_of`), saving, ``--set`` and the sampling
rules of the uncertainty analysis (:meth:`ParameterSpec.sampling_rule`) all derive from it.

Fields: a dotted attribute path; ``[i,j]`` picks an element of a body's inertia tensor
(the tensor is symmetric, built by :func:`~motovg_jax.params.inertia_tensor` from its four
entries), ``mf.NAME`` an entry of a tyre's MF-MC coefficient table.
"""

import dataclasses
import math

import jax.numpy as jnp
import numpy as np

from ._records import (
    BODY_NAMES,
    MF_NAMES,
    POINT_NAMES,
    AeroParams,
    Bodies,
    ForkParams,
    Geometry,
    JointParams,
    MotorcycleParams,
    Points,
    RearUnitParams,
    RigidBody,
    SteeringDamperParams,
    TyreParams,
    inertia_tensor,
)


@dataclasses.dataclass(frozen=True)
class ParameterSpec:
    """One value of the parameter file.

    ``constraint``: ``"pos"`` (> 0), ``"nonneg"`` (>= 0), ``"any"`` (finite) or
    ``("range", lo, hi)`` (the open interval); ``shape``: ``()`` or ``(2,)`` (a point's
    x and z); ``field``: where it goes in :class:`~motovg_jax.params.MotorcycleParams`."""

    key: str
    unit: str
    constraint: object
    shape: tuple
    field: str

    def sampling_rule(self):
        """How the uncertainty analysis draws the value (docs/uncertainty.md):
        ``("lognormal", 0, inf)`` for a positive or non-negative value, ``("logit", lo,
        hi)`` inside an open interval, ``("normal", -inf, inf)`` otherwise."""
        if self.constraint in ("pos", "nonneg"):
            return "lognormal", 0.0, math.inf
        if isinstance(self.constraint, tuple) and self.constraint[0] == "range":
            return "logit", float(self.constraint[1]), float(self.constraint[2])
        return "normal", -math.inf, math.inf


_SPECS = []


def _add(key, unit, field, constraint="any", shape=()):
    _SPECS.append(ParameterSpec(key, unit, constraint, shape, field))


_HALF_PI = math.pi / 2
for _p in POINT_NAMES:
    _add(f"points.{_p}", "m", f"points.{_p}", "any", (2,))
_add("geometry.caster", "rad", "geometry.caster_rad", ("range", 0.0, _HALF_PI))
_add("geometry.fork_offset", "m", "geometry.fork_offset_m")
for _b in BODY_NAMES:
    _add(f"bodies.{_b}.mass", "kg", f"bodies.{_b}.mass_kg", "pos")
    for _c, _ij in (("I_roll", "0,0"), ("I_pitch", "1,1"), ("I_yaw", "2,2")):
        _add(f"bodies.{_b}.{_c}", "kg m^2", f"bodies.{_b}.inertia_kgm2[{_ij}]", "pos")
    _add(f"bodies.{_b}.I_roll_yaw", "kg m^2", f"bodies.{_b}.inertia_kgm2[0,2]")
    _add(f"bodies.{_b}.inertia_axes_tilt", "rad", f"bodies.{_b}.inertia_axes_tilt_rad",
         ("range", -_HALF_PI, _HALF_PI))
_add("rear_unit.stiffness", "N/m", "rear_unit.stiffness_N_per_m", "pos")
_add("rear_unit.damping", "N s/m", "rear_unit.damping_Ns_per_m", "nonneg")
_add("rear_unit.free_length", "m", "rear_unit.free_length_m", "pos")
_add("rear_unit.theta_bump", "rad", "rear_unit.theta_bump_rad", ("range", -_HALF_PI, _HALF_PI))
_add("rear_unit.theta_rebound", "rad", "rear_unit.theta_rebound_rad",
     ("range", -_HALF_PI, _HALF_PI))
_add("fork.stiffness", "N/m", "fork.stiffness_N_per_m", "pos")
_add("fork.preload", "N", "fork.preload_N", "nonneg")
_add("fork.damping", "N s/m", "fork.damping_Ns_per_m", "nonneg")
_add("steering_damper.damping", "N m s/rad", "steering_damper.damping_Nms_per_rad", "nonneg")
for _j in ("twist", "lean"):
    _add(f"{_j}.stiffness", "N m/rad", f"{_j}.stiffness_Nm_per_rad", "pos")
    _add(f"{_j}.damping", "N m s/rad", f"{_j}.damping_Nms_per_rad", "nonneg")
_add("aero.drag_area", "m^2", "aero.drag_area_m2", "nonneg")
_add("aero.lift_area", "m^2", "aero.lift_area_m2")
_add("aero.pitch_area", "m^3", "aero.pitch_area_m3")
_add("aero.air_density", "kg/m^3", "aero.air_density_kg_m3", "pos")
_add("environment.gravity", "m/s^2", "gravity_m_s2", "nonneg")
for _t in ("front", "rear"):
    _r, _g = f"{_t}_tyre.", f"tyres.{_t}."
    _add(_g + "rim_radius", "m", _r + "rim_radius_m", "pos")
    _add(_g + "crown_radius", "m", _r + "crown_radius_m", "nonneg")
    _add(_g + "radial_stiffness", "N/m", _r + "radial_stiffness_N_per_m", "pos")
    _add(_g + "radial_damping", "N s/m", _r + "radial_damping_Ns_per_m", "nonneg")
    _add(_g + "nominal_load", "N", _r + "nominal_load_N", "pos")
    _add(_g + "relax_c1", "m/N", _r + "relax_c1")
    _add(_g + "relax_c2", "s/N", _r + "relax_c2")
    _add(_g + "relax_c3", "s^2/(N m)", _r + "relax_c3")
    _add(_g + "rolling_c0", "1", _r + "rolling_c0", "nonneg")
    _add(_g + "rolling_c2", "s^2/m^2", _r + "rolling_c2", "nonneg")
    for _m in MF_NAMES:
        _add(_g + "mf." + _m, "1", _r + "mf." + _m)

#: ``{dotted key: ParameterSpec}`` in the file's order
SCHEMA = {s.key: s for s in _SPECS}
#: the dotted keys of every value of the parameter file, in the file's order
PARAMETER_KEYS = tuple(SCHEMA)

#: the names of a point's two coordinates, in the order of its value ``[x, z]``
COMPONENTS = ("x", "z")
#: every scalar of the parameter file, in the file's order: a scalar value's key, and for
#: a point ``points.pN[x]`` and ``points.pN[z]`` (the key syntax of every output that
#: names one scalar: sensitivities, uncertainty, identification; every one of them is
#: accepted wherever a key is: ``--set``, ``--fix``, ``overrides``, ``fixed``)
SCALAR_KEYS = tuple(k if not SCHEMA[k].shape else f"{k}[{c}]"
                    for k in PARAMETER_KEYS for c in (COMPONENTS if SCHEMA[k].shape else "_"))


def split_key(key):
    """``"points.p6[x]"`` -> ``("points.p6", 0)``; ``"twist.stiffness"`` ->
    ``("twist.stiffness", None)``; None for a key that names no value of the file (an
    unknown key, a component of a scalar, a component other than x or z)."""
    if not isinstance(key, str):
        return None
    base, sep, rest = key.partition("[")
    if not sep:
        return (key, None) if key in SCHEMA else None
    if base not in SCHEMA or not SCHEMA[base].shape or rest[:-1] not in COMPONENTS \
            or not rest.endswith("]"):
        return None
    return base, COMPONENTS.index(rest[:-1])


def key_unit(key):
    """The unit of the value (or component) a key names."""
    return SCHEMA[split_key(key)[0]].unit


def unknown_keys(keys):
    """The keys of ``keys`` that name no value of the file (sorted)."""
    return sorted(str(k) for k in keys if split_key(k) is None)


def key_hint(key):
    """A suggestion for an unknown key: the key of the file with the same last name, or
    for a point's coordinate the component syntax."""
    key = str(key)
    for sep in (".", "_"):
        base, _, comp = key.rpartition(sep)
        if base in SCHEMA and SCHEMA[base].shape and comp in COMPONENTS:
            return f"{base}[{comp}]"
    if key.endswith("]") and key.partition("[")[0] in SCHEMA:
        base = key.partition("[")[0]
        return base if not SCHEMA[base].shape else f"{base}[x]"
    close = [k for k in SCALAR_KEYS if k.endswith("." + key.rsplit(".", 1)[-1])]
    return close[0] if close else None


def apply_values(values: dict, overrides: dict) -> dict:
    """``values`` (``{dotted key: value}``, every key of the file) with ``overrides``
    applied in their order; an override's key may name a point's component
    (``points.p6[x]``), which replaces that coordinate only. The keys must be known
    (:func:`unknown_keys`)."""
    out = dict(values)
    for key, v in overrides.items():
        base, idx = split_key(key)
        if idx is None:
            out[base] = v
        else:
            vec = np.array(out[base], dtype=float)
            vec[idx] = float(v)
            out[base] = vec
    return out


def _split(field):
    """``"a.b[i,j]"`` -> (["a", "b"], (i, j)); ``"x_tyre.mf.N"`` -> (["x_tyre", "mf", "N"],
    None)."""
    index = None
    if field.endswith("]"):
        field, idx = field[:-1].split("[")
        index = tuple(int(i) for i in idx.split(","))
    return field.split("."), index


def values_of(params: MotorcycleParams) -> dict:
    """``{dotted key: numpy value}`` of ``params``, read through each entry's field."""
    out = {}
    for key, spec in SCHEMA.items():
        path, index = _split(spec.field)
        v = params
        for name in path:
            v = v[name] if isinstance(v, dict) else getattr(v, name)
        v = np.asarray(v)
        out[key] = v[index] if index is not None else v
    return {k: np.asarray(x) for k, x in out.items()}


#: the record each top-level field of MotorcycleParams is built with
_RECORDS = {"points": Points, "geometry": Geometry, "rear_unit": RearUnitParams,
            "fork": ForkParams, "steering_damper": SteeringDamperParams, "twist": JointParams,
            "lean": JointParams, "aero": AeroParams, "front_tyre": TyreParams,
            "rear_tyre": TyreParams}


def assemble(values: dict) -> MotorcycleParams:
    """``{dotted key: value}`` -> :class:`MotorcycleParams`, every value put in its field
    (as float64 JAX arrays), without checks: traceable, so derivatives w.r.t. the file's
    values pass through it."""
    tree, tensors = {}, {}
    for key, spec in SCHEMA.items():
        path, index = _split(spec.field)
        v = jnp.asarray(values[key], dtype=jnp.float64)
        if index is not None:  # an inertia element: the tensor is built below
            tensors.setdefault(tuple(path), {})[index] = v
            continue
        node = tree
        for name in path[:-1]:
            node = node.setdefault(name, {})
        node[path[-1]] = v
    for path, el in tensors.items():
        node = tree
        for name in path[:-1]:
            node = node.setdefault(name, {})
        node[path[-1]] = inertia_tensor(el[(0, 0)], el[(1, 1)], el[(2, 2)], el[(0, 2)])
    bodies = Bodies(**{b: RigidBody(**tree["bodies"][b]) for b in BODY_NAMES})
    records = {name: cls(**tree[name]) for name, cls in _RECORDS.items()}
    return MotorcycleParams(bodies=bodies, gravity_m_s2=tree["gravity_m_s2"], **records)
