"""Wide (toroidal) tyre contact geometry on a locally flat road.

The tyre is a torus: a centre circle of radius ``rim_radius`` (the "rim" radius R - r_c) in
the wheel plane, swept by a crown circle of radius ``crown_radius`` (r_c). On a horizontal
road (normal n = +z) the contact point is found in closed form at every instant:

    e_r = unit(-n + (n.a) a)                     in-plane direction towards the road
    P   = C + rim_radius e_r - crown_radius n    lowest point of the torus

with C the wheel centre and a the spin-axis unit vector. As the wheel cambers by gamma,
P migrates sideways by crown_radius sin(gamma) relative to the wheel plane (the SEL
"contact migration"), and the height of C above P is rim_radius cos(gamma) + crown_radius.

Contact frame: e_long = unit(a x n) (forward), e_lat = n x e_long (left), n (up).
Camber gamma = asin(-a . n): positive when the wheel top leans towards +e_lat.
A knife-edge wheel is crown_radius = 0.
"""

import jax.numpy as jnp


def _unit(v):
    return v / jnp.sqrt(jnp.sum(v * v, -1, keepdims=True))


def torus_contact(centre, axle, rim_radius, crown_radius, road_height=0.0):
    """Contact point and frame of a toroidal tyre on a horizontal road at ``road_height``.

    Args:
        centre: wheel centre (3,), m. axle: spin-axis unit vector (3,).
        rim_radius, crown_radius: m. road_height: road z under the wheel, m.

    Returns:
        dict with ``point`` (3,), ``e_long``, ``e_lat``, ``normal`` (3,), ``camber`` (rad),
        ``penetration`` (m, > 0 when the tyre is compressed) and ``arm`` = point - centre.
    """
    n = jnp.array([0.0, 0.0, 1.0])
    an = jnp.dot(axle, n)
    e_r = _unit(-n + an * axle)
    point = centre + rim_radius * e_r - crown_radius * n
    e_long = _unit(jnp.cross(axle, n))
    e_lat = jnp.cross(n, e_long)
    camber = jnp.arcsin(-an)
    return {
        "point": point,
        "e_long": e_long,
        "e_lat": e_lat,
        "normal": n,
        "camber": camber,
        "penetration": road_height - point[2],
        "arm": point - centre,
    }
