"""The design variables: names, units, bounds, the paper's design, and how a design
vector is applied to the model and the compensator (docs/design.md).

A design is a flat float64 vector in the order :data:`DESIGN_VARS` (what the optimiser
steps on); :class:`DesignVariables` is the same design with a name per value, and
:func:`apply_design` reads the vector through it, never by position.
"""

import dataclasses

import equinox as eqx
import jax.numpy as jnp
import numpy as np
from jax.flatten_util import ravel_pytree

from ..control import BlendedCompensator, CompensatorParams

#: Design variables, units, physical bounds (lo, hi) and the paper's design.
#: p13 is the spring/actuator top mount on the main frame (the actuator of eq (2) acts
#: there); p21 is the spring's lower attachment on the rocker. Neither enters the four-bar
#: closure (p11-p22-p20-p19), so moving them cannot break the linkage's assembly; they
#: change l0(theta), dl/dtheta and dl/dda, i.e. the spring's installation ratio and the
#: actuator's leverage. Offsets (m) from the shipped points, in the main-frame x-z plane.
DESIGN_VARS = ("kc_m_rad", "zeta", "omega_rad_s", "da0_m",
               "p13_dx_m", "p13_dz_m", "p21_dx_m", "p21_dz_m",
               "k_roll_m_rad", "k_steer_m_rad")
BOUNDS = {
    "kc_m_rad": (-12.0, 12.0),  # either sign: the sign sets K's phase (docs/design.md)
    "zeta": (0.1, 1.5),
    "omega_rad_s": (2.0, 40.0),
    # >= 0: (kc, da0) and (-kc, -da0) are the same closed loop (the spring length depends
    # on da**2, eqs 2-4), so the box holds one copy; <= 20 mm keeps 5 mm of the +-25 mm
    # travel on the short side (docs/design.md "The default protocol")
    "da0_m": (0.0, 0.020),
    "p13_dx_m": (-0.02, 0.02),
    "p13_dz_m": (-0.02, 0.02),
    "p21_dx_m": (-0.015, 0.015),
    "p21_dz_m": (-0.015, 0.015),
    "k_roll_m_rad": (-12.0, 12.0),  # the blended family's roll- and steer-rate gains
    "k_steer_m_rad": (-12.0, 12.0),
}
PAPER_DESIGN = {"kc_m_rad": -5.0, "zeta": 0.5, "omega_rad_s": 10.0, "da0_m": 0.015,
                "p13_dx_m": 0.0, "p13_dz_m": 0.0, "p21_dx_m": 0.0, "p21_dz_m": 0.0,
                "k_roll_m_rad": 0.0, "k_steer_m_rad": 0.0}
#: no control: K = 0 (kc = 0), the actuator held at the paper's offset, shipped linkage
NO_CONTROL_DESIGN = dict(PAPER_DESIGN, kc_m_rad=0.0)
COMPENSATOR_VARS = ("kc_m_rad", "zeta", "omega_rad_s", "da0_m")
GEOMETRY_VARS = ("p13_dx_m", "p13_dz_m", "p21_dx_m", "p21_dz_m")
#: the blended family's extra gains: the roll rate and the steer rate, beside the yaw
#: rate's kc, through the same K1(s) (control.BlendedCompensator); 0 in the paper's K(s)
BLEND_VARS = ("k_roll_m_rad", "k_steer_m_rad")


class DesignVariables(eqx.Module):
    """One design, a field per variable of :data:`DESIGN_VARS` (same order, same units):
    the compensator's gain (m/rad), damping ratio and natural frequency (rad/s), the
    actuator offset (m), the p13 / p21 offsets (m) in the main-frame x-z plane, and the
    roll- and steer-rate gains (m/rad) of the blended family (0: the paper's K(s)).
    ``ravel_pytree`` flattens it into the design vector and back."""

    kc_m_rad: jnp.ndarray
    zeta: jnp.ndarray
    omega_rad_s: jnp.ndarray
    da0_m: jnp.ndarray
    p13_dx_m: jnp.ndarray
    p13_dz_m: jnp.ndarray
    p21_dx_m: jnp.ndarray
    p21_dz_m: jnp.ndarray
    k_roll_m_rad: jnp.ndarray
    k_steer_m_rad: jnp.ndarray

    @staticmethod
    def from_vector(x):
        """The named design of a vector ``x`` (order :data:`DESIGN_VARS`); traceable."""
        x = jnp.asarray(x, dtype=jnp.float64)
        if x.shape != (len(DESIGN_VARS),):
            raise ValueError(f"`x` must have shape ({len(DESIGN_VARS)},) in the order "
                             f"{DESIGN_VARS}, got {x.shape}")
        return _UNRAVEL(x)

    def vector(self):
        """The design vector (order :data:`DESIGN_VARS`)."""
        return ravel_pytree(self)[0]

    @property
    def p13_offset_m(self):
        return jnp.stack([self.p13_dx_m, self.p13_dz_m])

    @property
    def p21_offset_m(self):
        return jnp.stack([self.p21_dx_m, self.p21_dz_m])


_UNRAVEL = ravel_pytree(DesignVariables(*(jnp.zeros(()) for _ in DESIGN_VARS)))[1]
assert tuple(f for f in DesignVariables.__dataclass_fields__) == DESIGN_VARS

#: the variables the plant stage depends on (they move the trim and A, B); the others
#: (the gains, zeta, omega) enter only the closed loop
PLANT_VARS = ("da0_m",) + GEOMETRY_VARS
LOOP_VARS = tuple(v for v in COMPENSATOR_VARS + BLEND_VARS if v not in PLANT_VARS)


def index_of(*names):
    """Positions of the named variables in the design vector."""
    bad = [n for n in names if n not in DESIGN_VARS]
    if bad:
        raise ValueError(f"unknown design variable(s) {bad}; choose from {DESIGN_VARS}")
    return tuple(DESIGN_VARS.index(n) for n in names)

def design_vector(values=None, **kw):
    """Flat design vector (float64, order :data:`DESIGN_VARS`) from the paper's design
    updated with ``values`` / keyword arguments; unknown names raise ``ValueError``."""
    d = dict(PAPER_DESIGN)
    upd = dict(values or {}, **kw)
    bad = [k for k in upd if k not in DESIGN_VARS]
    if bad:
        raise ValueError(f"unknown design variable(s) {bad}; choose from {DESIGN_VARS}")
    d.update({k: float(v) for k, v in upd.items()})
    return np.array([d[k] for k in DESIGN_VARS], dtype=float)


def design_dict(x):
    """``{name: float}`` of a design vector."""
    x = np.asarray(x, dtype=float)
    return {k: float(v) for k, v in zip(DESIGN_VARS, x, strict=True)}


def bounds_arrays():
    lo = np.array([BOUNDS[k][0] for k in DESIGN_VARS])
    hi = np.array([BOUNDS[k][1] for k in DESIGN_VARS])
    return lo, hi


def check_design(x):
    """Raise ``ValueError`` naming each variable outside :data:`BOUNDS` (concrete ``x``)."""
    x = np.asarray(x, dtype=float)
    if x.shape != (len(DESIGN_VARS),):
        raise ValueError(f"`x` must have shape ({len(DESIGN_VARS)},) in the order "
                         f"{DESIGN_VARS}, got {x.shape}")
    lo, hi = bounds_arrays()
    bad = [f"{k}={v:g} not in [{a:g}, {b:g}]" for k, v, a, b in zip(DESIGN_VARS, x, lo, hi,
                                                                     strict=True)
           if not (a - 1e-12 <= v <= b + 1e-12)]
    if bad:
        raise ValueError("design outside its bounds: " + "; ".join(bad))
    return x


def apply_design(model, comp, x):
    """(model, comp) with the design ``x`` applied: zeta, omega, da0 into ``comp`` (a
    :class:`~motovg_jax.control.CompensatorParams`, the saturations' source) and the gains
    (kc, k_roll, k_steer) with it into a :class:`~motovg_jax.control.BlendedCompensator`
    (with zero roll and steer gains the paper's K(s) exactly); the p13 and p21 offsets
    added to the model's linkage points. Traceable in ``x``. :func:`design_compensator`
    gives the compensator of a concrete design in its own family."""
    d = DesignVariables.from_vector(x)
    base = eqx.tree_at(lambda c: (c.kc, c.zeta, c.omega_rad_s, c.da0_m), comp,
                       (d.kc_m_rad, d.zeta, d.omega_rad_s, d.da0_m))
    comp = BlendedCompensator(gains=jnp.stack([d.kc_m_rad, d.k_roll_m_rad, d.k_steer_m_rad]),
                              base=base)
    pts = model.params.points
    params = eqx.tree_at(lambda p: (p.points.p13, p.points.p21), model.params,
                         (pts.p13 + d.p13_offset_m, pts.p21 + d.p21_offset_m))
    return eqx.tree_at(lambda m: m.params, model, params), comp


def design_compensator(x, comp=None):
    """The compensator of a concrete design ``x`` in its family: the paper's K(s)
    (:class:`~motovg_jax.control.CompensatorParams`) when its roll- and steer-rate gains are
    0, else the :class:`~motovg_jax.control.BlendedCompensator` of :func:`apply_design`;
    ``comp`` (default the paper's) gives the saturations and anti-windup gains."""
    comp = CompensatorParams() if comp is None else comp
    d = design_dict(check_design(x))
    base = eqx.tree_at(lambda c: (c.kc, c.zeta, c.omega_rad_s, c.da0_m), comp,
                       tuple(jnp.asarray(d[k], dtype=jnp.float64) for k in COMPENSATOR_VARS))
    if all(d[k] == 0.0 for k in BLEND_VARS):
        return base
    return BlendedCompensator(gains=jnp.array([d["kc_m_rad"], d["k_roll_m_rad"],
                                               d["k_steer_m_rad"]]), base=base)


@dataclasses.dataclass(frozen=True)
class Family:
    """A controller family: its ``name`` (the study's), the design variables it frees
    (the others stay at the paper's values) and a one-line description."""

    name: str
    free: tuple
    description: str = ""

    def compensator(self, x, comp=None):
        """The compensator of design ``x`` (K(s) or blended by its values)."""
        return design_compensator(x, comp)


#: the families of the studies (``design.STUDIES`` is their free variables)
KS_FAMILY = Family("compensator", COMPENSATOR_VARS, "the paper's K(s): kc, zeta, omega, da0")
BLENDED_FAMILY = Family("blended", COMPENSATOR_VARS + BLEND_VARS,
                        "K1(s) driven by the yaw, roll and steer rates")
GEOMETRY_FAMILY = Family("geometry", COMPENSATOR_VARS + GEOMETRY_VARS,
                         "K(s) and the p13, p21 mounts")
FAMILIES = {f.name: f for f in (KS_FAMILY, BLENDED_FAMILY, GEOMETRY_FAMILY)}
