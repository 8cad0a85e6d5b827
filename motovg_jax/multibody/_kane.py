"""A small tree-structured multibody engine: Kane's equations by automatic differentiation.

A model supplies

- ``kinematics(q) -> (R, p)``: the rotation matrices ``R`` (nb, 3, 3) and centre-of-mass
  positions ``p`` (nb, 3) of its ``nb`` bodies in the inertial frame, as a pure function of
  the generalised coordinates ``q`` (n,);
- ``qdot(q, nu) -> q_dot``: the map from generalised speeds ``nu`` (n,) to coordinate rates
  (linear in ``nu``; it lets a model use yaw-frame velocities as speeds);
- masses (nb,) and body-frame inertia tensors (nb, 3, 3) about the centres of mass.

From these alone the engine derives, by forward-mode autodiff, the body velocities and
partial velocities, the mass matrix ``M(q)`` and the velocity-product terms ``h(q, nu)`` of

    M(q) nu_dot + h(q, nu) = Q(q, nu, t)

(Kane's equations: ``sum_i J_vi^T m_i a_i + J_wi^T (I_i alpha_i + w_i x I_i w_i) = Q``), and
generalised active forces ``Q`` from forces and moments applied to bodies by virtual power
(``Q = d/d nu [ sum_k F_k . v_Pk + M_k . w_bk + tau_j q_dot_j ]``). Nothing is hand-expanded,
so every term is differentiable with respect to the geometry, masses and inertias.
"""

import jax
import jax.numpy as jnp


def rot_x(a):
    c, s = jnp.cos(a), jnp.sin(a)
    o, z = jnp.ones_like(a), jnp.zeros_like(a)
    return jnp.stack([jnp.stack([o, z, z]), jnp.stack([z, c, -s]), jnp.stack([z, s, c])])


def rot_y(a):
    c, s = jnp.cos(a), jnp.sin(a)
    o, z = jnp.ones_like(a), jnp.zeros_like(a)
    return jnp.stack([jnp.stack([c, z, s]), jnp.stack([z, o, z]), jnp.stack([-s, z, c])])


def rot_z(a):
    c, s = jnp.cos(a), jnp.sin(a)
    o, z = jnp.ones_like(a), jnp.zeros_like(a)
    return jnp.stack([jnp.stack([c, -s, z]), jnp.stack([s, c, z]), jnp.stack([z, z, o])])


def rot_axis(axis, a):
    """Rotation by angle ``a`` about the unit vector ``axis`` (Rodrigues)."""
    kx, ky, kz = axis[0], axis[1], axis[2]
    K = jnp.array([[0.0, -kz, ky], [kz, 0.0, -kx], [-ky, kx, 0.0]]) * jnp.ones_like(a)
    return jnp.eye(3) + jnp.sin(a) * K + (1.0 - jnp.cos(a)) * (K @ K)


def vee(S):
    """Axial vector of a (nearly) skew-symmetric matrix, batched over leading axes."""
    return 0.5 * jnp.stack(
        [S[..., 2, 1] - S[..., 1, 2], S[..., 0, 2] - S[..., 2, 0], S[..., 1, 0] - S[..., 0, 1]],
        axis=-1,
    )


def body_velocities(kinematics, qdot, q, nu):
    """Centre-of-mass velocities (nb, 3) and angular velocities (nb, 3), inertial frame."""
    qd = qdot(q, nu)
    (R, _), (Rd, pd) = jax.jvp(kinematics, (q,), (qd,))
    omega = vee(Rd @ jnp.swapaxes(R, -1, -2))
    return pd, omega


def mass_matrix_and_bias(kinematics, qdot, masses, inertias, q, nu, return_partials=False):
    """``M(q)`` (n, n) and velocity-product terms ``h(q, nu)`` (n,) of Kane's equations.

    With ``return_partials`` also the partial velocities ``(Jv, Jw)`` (nb, 3, n), which
    :func:`generalised_forces_from_partials` reuses.
    """
    def vel(q_, nu_):
        return body_velocities(kinematics, qdot, q_, nu_)

    v, w = vel(q, nu)
    Jv, Jw = jax.jacfwd(vel, argnums=1)(q, nu)  # (nb, 3, n): partial velocities
    qd = qdot(q, nu)
    _, (av, aw) = jax.jvp(lambda q_: vel(q_, nu), (q,), (qd,))  # accelerations at nu_dot = 0
    R, _ = kinematics(q)
    Iw = R @ inertias @ jnp.swapaxes(R, -1, -2)  # world-frame inertia tensors
    M = jnp.einsum("bin,b,bim->nm", Jv, masses, Jv) + jnp.einsum("bin,bij,bjm->nm", Jw, Iw, Jw)
    Iww = jnp.einsum("bij,bj->bi", Iw, w)
    gyro = jnp.einsum("bij,bj->bi", Iw, aw) + jnp.cross(w, Iww)
    h = jnp.einsum("bin,b,bi->n", Jv, masses, av) + jnp.einsum("bin,bi->n", Jw, gyro)
    if return_partials:
        return M, h, (Jv, Jw)
    return M, h


def generalised_forces_from_partials(partials, com, point_forces, body_moments, coord_forces,
                                     qdot_map):
    """Generalised active forces ``Q = sum_b Jv_b^T F_b + Jw_b^T M_b + W^T Q_c`` from the
    partial velocities, with each body's applied forces reduced to a resultant at its
    centre of mass (``F_b``) and a moment about it (``M_b``). Same result as
    :func:`generalised_forces` (tested), without a reverse-mode pass.

    ``qdot_map``: the (n_q, n) matrix W of q_dot = W nu.
    """
    Jv, Jw = partials
    nb = Jv.shape[0]
    F = jnp.zeros((nb, 3))
    Mo = jnp.zeros((nb, 3))
    for b, x, f in point_forces:
        F = F.at[b].add(f)
        Mo = Mo.at[b].add(jnp.cross(x - com[b], f))
    for b, m in body_moments:
        Mo = Mo.at[b].add(m)
    return (jnp.einsum("bin,bi->n", Jv, F) + jnp.einsum("bin,bi->n", Jw, Mo)
            + qdot_map.T @ coord_forces)


def kinetic_energy(kinematics, qdot, masses, inertias, q, nu):
    v, w = body_velocities(kinematics, qdot, q, nu)
    R, _ = kinematics(q)
    Iw = R @ inertias @ jnp.swapaxes(R, -1, -2)
    return 0.5 * jnp.sum(masses * jnp.sum(v * v, -1)) + 0.5 * jnp.sum(
        jnp.einsum("bi,bij,bj->b", w, Iw, w)
    )


def momenta(kinematics, qdot, masses, inertias, q, nu):
    """Total linear momentum and angular momentum about the inertial origin."""
    v, w = body_velocities(kinematics, qdot, q, nu)
    R, p = kinematics(q)
    Iw = R @ inertias @ jnp.swapaxes(R, -1, -2)
    lin = jnp.sum(masses[:, None] * v, 0)
    ang = jnp.sum(jnp.cross(p, masses[:, None] * v) + jnp.einsum("bij,bj->bi", Iw, w), 0)
    return lin, ang


def generalised_forces(kinematics, qdot, q, nu, point_forces, body_moments, coord_forces):
    """Generalised active forces by virtual power.

    Args:
        point_forces: list of ``(body_index, point_world (3,), force_world (3,))``.
        body_moments: list of ``(body_index, moment_world (3,))``.
        coord_forces: (n_q,) generalised forces acting directly on the coordinate rates
            (joint springs/dampers/torques), power ``coord_forces . q_dot``.
    """
    _, p = kinematics(q)

    def power(nu_):
        v, w = body_velocities(kinematics, qdot, q, nu_)
        pw = jnp.dot(coord_forces, qdot(q, nu_))
        for b, x, f in point_forces:
            pw = pw + jnp.dot(f, v[b] + jnp.cross(w[b], x - p[b]))
        for b, m in body_moments:
            pw = pw + jnp.dot(m, w[b])
        return pw

    # power is linear in nu_, so its gradient is exactly the generalised force vector
    return jax.grad(power)(jnp.zeros_like(nu))
