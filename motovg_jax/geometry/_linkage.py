"""Closed-form kinematics of the GSX-R1000 rear monoshock four-bar linkage and the
variable-geometry spring length (paper §II-B, eqs 1-4).

Topology (paper Fig. 1): the swing arm pivots at p11 on the main frame and carries p22 and
the wheel centre p7; a rigid connecting link joins p22 and p20; the rocker pivots at p19 on
the main frame and carries p20 and p21; the spring/damper unit runs p21 -> p13 (main frame).

Swing-arm angle convention (see docs/conventions.md): ``theta`` is the absolute angle of the
line p11 -> p7 below the main-frame x-axis, in rad. At the nominal (unloaded-linkage)
geometry theta = atan2(z11 - z7, x11 - x7) = 0.1157 rad; theta decreases in bump
(compression) and increases in rebound, and dl0/dtheta > 0.

All functions are elementwise in ``theta`` and ``da`` (any broadcastable shapes), and
differentiable in ``theta``, ``da`` and every point coordinate.
"""

import equinox as eqx
import jax
import jax.numpy as jnp

from .._errors import check
from .._types import Point2


class LinkagePoints(eqx.Module):
    """The rear-linkage points at the nominal geometry, each ``(x, z)`` in m."""

    p7: Point2
    p11: Point2
    p13: Point2
    p19: Point2
    p20: Point2
    p21: Point2
    p22: Point2

    @classmethod
    def from_params(cls, params) -> "LinkagePoints":
        pts = params.points
        return cls(p7=pts.p7, p11=pts.p11, p13=pts.p13, p19=pts.p19, p20=pts.p20,
                   p21=pts.p21, p22=pts.p22)


def _as_linkage(points) -> LinkagePoints:
    if isinstance(points, LinkagePoints):
        return points
    if hasattr(points, "points") and hasattr(points, "rear_unit"):
        return LinkagePoints.from_params(points)
    raise ValueError(
        "`points` must be a LinkagePoints or a MotorcycleParams, got "
        f"{type(points).__name__}"
    )


def _rot(angle, vx, vz):
    """Rotate (vx, vz) by ``angle`` counter-clockwise in the x-z plane (x towards z)."""
    c, s = jnp.cos(angle), jnp.sin(angle)
    return c * vx - s * vz, s * vx + c * vz


def swingarm_angle_nominal(points):
    """Swing-arm angle theta (rad) at the nominal geometry: line p11 -> p7 below x."""
    lp = _as_linkage(points)
    return jnp.arctan2(lp.p11[1] - lp.p7[1], lp.p11[0] - lp.p7[0])


def _solve(lp: LinkagePoints, theta):
    """Positions of p22, p20, p21 at swing-arm angle theta, and the four-bar discriminant."""
    theta = jnp.asarray(theta, dtype=jnp.float64)
    dth = theta - swingarm_angle_nominal(lp)
    # p22 rotates with the swing arm about p11 (CCW in x-z increases theta).
    rx, rz = _rot(dth, lp.p22[0] - lp.p11[0], lp.p22[1] - lp.p11[1])
    q22x, q22z = lp.p11[0] + rx, lp.p11[1] + rz
    l1 = jnp.linalg.norm(lp.p20 - lp.p19)  # rocker p19-p20
    l2 = jnp.linalg.norm(lp.p22 - lp.p20)  # connecting link p20-p22
    dx, dz = q22x - lp.p19[0], q22z - lp.p19[1]
    D2 = dx * dx + dz * dz
    D = jnp.sqrt(D2)
    a = (l1 * l1 - l2 * l2 + D2) / (2.0 * D)
    h2 = l1 * l1 - a * a  # > 0 iff the two circles intersect (the linkage assembles)
    # Branch: the side of the line p19 -> p22 on which p20 sits at the nominal geometry.
    d0 = lp.p22 - lp.p19
    u0 = lp.p20 - lp.p19
    branch = jnp.sign(d0[0] * u0[1] - d0[1] * u0[0])
    h = jnp.sqrt(jnp.where(h2 > 0, h2, 1.0))
    ex, ez = dx / D, dz / D
    q20x = lp.p19[0] + a * ex - branch * h * ez
    q20z = lp.p19[1] + a * ez + branch * h * ex
    # Rocker rotation phi (rad, CCW) from the nominal p19->p20 direction.
    ux, uz = q20x - lp.p19[0], q20z - lp.p19[1]
    phi = jnp.arctan2(u0[0] * uz - u0[1] * ux, u0[0] * ux + u0[1] * uz)
    sx, sz = _rot(phi, lp.p21[0] - lp.p19[0], lp.p21[1] - lp.p19[1])
    q21x, q21z = lp.p19[0] + sx, lp.p19[1] + sz
    # Branch continuity: h2 > 0 at theta is not enough, the linkage must stay assembled on
    # the whole path from the nominal angle. With psi the angle between (p11 - p19) and the
    # swing-arm vector p22 - p11, D^2 = |a|^2 + l3^2 + 2 |a| l3 cos(psi) is monotone between
    # multiples of pi, so the path is assembled iff both ends are and the extremes at the
    # multiples of pi it crosses (D = |a| + l3 at even, ||a| - l3| at odd) are reachable.
    ax, az = lp.p11[0] - lp.p19[0], lp.p11[1] - lp.p19[1]
    an = jnp.sqrt(ax * ax + az * az)
    l3 = jnp.linalg.norm(lp.p22 - lp.p11)
    r0 = lp.p22 - lp.p11
    psi_n = jnp.arctan2(ax * r0[1] - az * r0[0], ax * r0[0] + az * r0[1])
    psi_e = psi_n + dth
    kmin = jnp.ceil(jnp.minimum(psi_n, psi_e) / jnp.pi)
    kmax = jnp.floor(jnp.maximum(psi_n, psi_e) / jnp.pi)
    count = kmax - kmin + 1
    kmin_even = jnp.mod(kmin, 2) == 0
    crosses_even = (count >= 2) | ((count == 1) & kmin_even)
    crosses_odd = (count >= 2) | ((count == 1) & ~kmin_even)
    max_ok = an + l3 < l1 + l2
    min_ok = jnp.abs(an - l3) > jnp.abs(l1 - l2)
    path_ok = ~(crosses_even & ~max_ok) & ~(crosses_odd & ~min_ok) & (jnp.abs(dth) < 2 * jnp.pi)
    margin = jnp.where(path_ok, h2, -jnp.ones_like(h2))
    return (q22x, q22z), (q20x, q20z), (q21x, q21z), margin


def linkage_assembly_margin(points, theta):
    """Four-bar circle-intersection discriminant h^2 (m^2) at theta; > 0 where the linkage
    assembles on a path connected to the nominal geometry (-1 where it is disconnected)."""
    return _solve(_as_linkage(points), theta)[3]


def _check_assembly(lp, theta, h2, value):
    return check(
        value,
        ~(h2 > 0),  # NaN theta fails too
        "rear linkage cannot assemble at the requested swing-arm angle `theta` "
        "(rocker p19-p20 and connecting link p20-p22 cannot reach p22); "
        "keep theta inside the connected assembly range (about -0.162 to 0.547 rad for the "
        "GSX-R1000 points; the bump-to-rebound travel is 0 to 0.2 rad)",
    )


def linkage_positions(points, theta):
    """Positions (x, z) in m of p22, p20, p21 at swing-arm angle ``theta`` (rad).

    Returns a dict ``{"p22": (x, z), "p20": (x, z), "p21": (x, z)}`` of arrays shaped like
    ``theta``. Raises (``ValueError`` eagerly, ``eqx.error_if`` under jit) where the
    linkage cannot assemble.
    """
    lp = _as_linkage(points)
    q22, q20, q21, h2 = _solve(lp, theta)
    q21 = (_check_assembly(lp, theta, h2, q21[0]), q21[1])
    return {"p22": q22, "p20": q20, "p21": q21}


def linkage_closure_residual(points, theta):
    """Largest closure error (m) of the solved linkage: | |p20-p19| - l1 |, | |p22-p20| - l2 |,
    | |p21-p19| - |p21_0-p19| |, | |p21-p20| - l4 | and | |p22-p11| - l3 |."""
    lp = _as_linkage(points)
    q22, q20, q21, _ = _solve(lp, theta)

    def dist(a, bx, bz):
        return jnp.sqrt((a[0] - bx) ** 2 + (a[1] - bz) ** 2)

    def d2(p, q):
        return jnp.sqrt((p[0] - q[0]) ** 2 + (p[1] - q[1]) ** 2)

    res = jnp.stack(
        [
            jnp.abs(dist(lp.p19, *q20) - jnp.linalg.norm(lp.p20 - lp.p19)),
            jnp.abs(d2(q22, q20) - jnp.linalg.norm(lp.p22 - lp.p20)),
            jnp.abs(dist(lp.p19, *q21) - jnp.linalg.norm(lp.p21 - lp.p19)),
            jnp.abs(d2(q21, q20) - jnp.linalg.norm(lp.p21 - lp.p20)),
            jnp.abs(dist(lp.p11, *q22) - jnp.linalg.norm(lp.p22 - lp.p11)),
        ]
    )
    return jnp.max(res, axis=0)


def spring_length_l0(points, theta):
    """Distance l0 = |p13 - p21| (m) at swing-arm angle ``theta`` (rad) — eq (1).

    ``points``: a :class:`LinkagePoints` or a ``MotorcycleParams``.
    """
    lp = _as_linkage(points)
    l0, h2 = _l0_and_assembly(lp, theta)
    return _check_assembly(lp, theta, h2, l0)


def _l0_and_assembly(lp, theta):
    """eq (1): l0 = |p13 - p21| at ``theta`` from one solve of the linkage, and the solve's
    assembly discriminant (for :func:`_check_assembly`)."""
    _, _, (x21, z21), h2 = _solve(lp, theta)
    return jnp.sqrt((lp.p13[0] - x21) ** 2 + (lp.p13[1] - z21) ** 2), h2


def spring_length_l0_and_rate(points, theta):
    """``(l0, dl0/dtheta)`` (m, m/rad) of eq (1) from one solve of the linkage and its
    forward-mode derivative, with the assembly check of :func:`spring_length_l0`."""
    lp = _as_linkage(points)
    theta = jnp.asarray(theta, dtype=jnp.float64)

    (l0, h2), (dl0, _) = jax.jvp(lambda t: _l0_and_assembly(lp, t), (theta,),
                                 (jnp.ones_like(theta),))
    return _check_assembly(lp, theta, h2, l0), dl0


def spring_length_from_l0(l0, da):
    """Unit length l = sqrt(l0^2 - da^2) (m) of eq (2) from l0, with the check of
    :func:`spring_length` on ``da``."""
    da = jnp.asarray(da, dtype=jnp.float64)
    l0 = _check_da(l0, da)
    return jnp.sqrt(l0 * l0 - da * da)


def dl0_dtheta(points, theta):
    """Derivative dl0/dtheta (m/rad) of eq (1), by forward-mode autodiff (elementwise)."""
    theta = jnp.asarray(theta, dtype=jnp.float64)
    return jax.jvp(lambda t: spring_length_l0(points, t), (theta,), (jnp.ones_like(theta),))[1]


def _check_da(l0, da):
    return check(
        l0,
        ~(jnp.abs(da) < l0),  # NaN da fails too
        "actuator displacement `da` must be finite and satisfy |da| < l0 (the p13-p21 "
        "distance, about 0.3 m), or the spring unit length sqrt(l0^2 - da^2) of eq (2) "
        "does not exist",
    )


def spring_length(points, theta, da=0.0):
    """Variable-geometry spring/damper unit length l = sqrt(l0(theta)^2 - da^2) (m) — eq (2).

    Args:
        points: :class:`LinkagePoints` or ``MotorcycleParams``.
        theta: swing-arm angle, rad (docs/conventions.md).
        da: actuator displacement of p21' from p21, m (perpendicular to the unit).
    """
    return spring_length_from_l0(spring_length_l0(points, theta), da)


def leverage_from_lengths(l0, dl0, l):
    """dl/dtheta = (l0/l) dl0/dtheta (m/rad) of eq (3) from l0, its derivative and l."""
    return l0 / l * dl0


def dl_dda_from_length(l, da):
    """dl/dda = -da/l (dimensionless) of eq (4) from the unit length l and da."""
    return -da / l


def leverage_ratio(points, theta, da=0.0):
    """Leverage ratio dl/dtheta = (l0/l) dl0/dtheta (m/rad) — eq (3)."""
    da = jnp.asarray(da, dtype=jnp.float64)
    l0 = spring_length_l0(points, theta)
    return leverage_from_lengths(l0, dl0_dtheta(points, theta), spring_length_from_l0(l0, da))


def dl_dda(points, theta, da=0.0):
    """Sensitivity of the unit length to the actuator, dl/dda = -da/l (dimensionless) — eq (4)."""
    da = jnp.asarray(da, dtype=jnp.float64)
    return dl_dda_from_length(spring_length(points, theta, da), da)


def swingarm_point(points, theta, p):
    """Position (x, z) of a point ``p`` (nominal coordinates, fixed to the swing arm) when
    the swing arm is at angle ``theta`` — e.g. the wheel centre p7 or the centre of mass p14."""
    lp = _as_linkage(points)
    dth = jnp.asarray(theta, dtype=jnp.float64) - swingarm_angle_nominal(lp)
    rx, rz = _rot(dth, p[0] - lp.p11[0], p[1] - lp.p11[1])
    return lp.p11[0] + rx, lp.p11[1] + rz
