"""A small tree-structured multibody engine: Kane's equations by automatic differentiation.

A model supplies

- ``kinematics(q) -> (R, p)``: the rotation matrices ``R`` (nb, 3, 3) and centre-of-mass
  positions ``p`` (nb, 3) of its ``nb`` bodies in the inertial frame, as a pure function of
  the generalised coordinates ``q`` (n,);
  A model may instead return ``(R_base, R_rel, p)``: a rotation (3, 3) common to all
  bodies (the main frame's) and each body's rotation relative to it (nb, 3, 3), with
  ``R = R_base @ R_rel``. The result is the same (tested); the angular velocities are then
  formed as ``w_base + R_base vee(R_rel_dot R_rel^T)`` without differentiating the products
  ``R_base @ R_rel``;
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

from ._tree import mass_matrix_and_bias_from_partials


def mm(a, b):
    """Product of small matrices, batched over leading axes (broadcast explicitly, as the
    tests run with ``jax_numpy_rank_promotion='raise'``). XLA ``dot`` kernels rather than a
    broadcast multiply and sum: the trade-off is measured in docs/model.md, Performance."""
    lead = jnp.broadcast_shapes(a.shape[:-2], b.shape[:-2])
    a = jnp.broadcast_to(a, lead + a.shape[-2:])
    b = jnp.broadcast_to(b, lead + b.shape[-2:])
    return jnp.matmul(a, b)


def mv(a, x):
    """Small matrix times vector, batched over leading axes (see :func:`mm`)."""
    lead = jnp.broadcast_shapes(a.shape[:-2], x.shape[:-1])
    a = jnp.broadcast_to(a, lead + a.shape[-2:])
    x = jnp.broadcast_to(x, lead + x.shape[-1:])
    return jnp.matmul(a, x[..., None])[..., 0]


def _mat3(rows):
    """3 x 3 matrix from nested lists of equal-shape arrays, batched over their shape."""
    return jnp.stack([jnp.stack(r, axis=-1) for r in rows], axis=-2)


def rot_x(a):
    """Rotation by ``a`` about x; ``a`` of any shape gives (..., 3, 3)."""
    c, s = jnp.cos(a), jnp.sin(a)
    o, z = jnp.ones_like(a), jnp.zeros_like(a)
    return _mat3([[o, z, z], [z, c, -s], [z, s, c]])


def rot_y(a):
    """Rotation by ``a`` about y; ``a`` of any shape gives (..., 3, 3)."""
    c, s = jnp.cos(a), jnp.sin(a)
    o, z = jnp.ones_like(a), jnp.zeros_like(a)
    return _mat3([[c, z, s], [z, o, z], [-s, z, c]])


def rot_z(a):
    """Rotation by ``a`` about z; ``a`` of any shape gives (..., 3, 3)."""
    c, s = jnp.cos(a), jnp.sin(a)
    o, z = jnp.ones_like(a), jnp.zeros_like(a)
    return _mat3([[c, -s, z], [s, c, z], [z, z, o]])


def rot_zxy(yaw, roll, pitch):
    """``rot_z(yaw) @ rot_x(roll) @ rot_y(pitch)`` multiplied out (one elementwise kernel
    instead of two products; equality tested)."""
    cz, sz = jnp.cos(yaw), jnp.sin(yaw)
    cx, sx = jnp.cos(roll), jnp.sin(roll)
    cy, sy = jnp.cos(pitch), jnp.sin(pitch)
    return _mat3([[cz * cy - sz * sx * sy, -sz * cx, cz * sy + sz * sx * cy],
                  [sz * cy + cz * sx * sy, cz * cx, sz * sy - cz * sx * cy],
                  [-cx * sy, sx, cx * cy]])


def rot_axis(axis, a):
    """Rotation by angle ``a`` about the unit vector ``axis`` (Rodrigues)."""
    kx, ky, kz = axis[0], axis[1], axis[2]
    K = jnp.array([[0.0, -kz, ky], [kz, 0.0, -kx], [-ky, kx, 0.0]]) * jnp.ones_like(a)
    return jnp.eye(3) + jnp.sin(a) * K + (1.0 - jnp.cos(a)) * mm(K, K)


def vee(S):
    """Axial vector of a (nearly) skew-symmetric matrix, batched over leading axes."""
    return 0.5 * jnp.stack(
        [S[..., 2, 1] - S[..., 1, 2], S[..., 0, 2] - S[..., 2, 0], S[..., 1, 0] - S[..., 0, 1]],
        axis=-1,
    )


def rotations_positions(kin):
    """``(R, p)`` from a kinematics result, ``(R, p)`` or ``(R_base, R_rel, p)``."""
    if len(kin) == 3:
        return mm(kin[0], kin[1]), kin[2]
    return kin


def _angular_velocity(R, Rd):
    """vee(Rd R^T), batched. Rd R^T is skew-symmetric for a rotation R, so only its
    entries (2, 1), (0, 2), (1, 0) are formed (a third of the full product)."""
    return jnp.sum(Rd[..., (2, 0, 1), :] * R[..., (1, 2, 0), :], axis=-1)


def world_inertias(R, inertias):
    """Inertia tensors in the inertial frame, ``R I R^T`` (nb, 3, 3)."""
    return mm(mm(R, inertias), jnp.swapaxes(R, -1, -2))


def body_velocities(kinematics, qdot, q, nu):
    """Centre-of-mass velocities (nb, 3) and angular velocities (nb, 3), inertial frame."""
    qd = qdot(q, nu)
    kin, dkin = jax.jvp(kinematics, (q,), (qd,))
    if len(kin) == 3:  # R = R_base R_rel: w = w_base + R_base vee(R_rel_dot R_rel^T)
        w_rel = mv(kin[0], _angular_velocity(kin[1], dkin[1]))
        omega = _angular_velocity(kin[0], dkin[0])[None, :] + w_rel
    else:
        omega = _angular_velocity(kin[0], dkin[0])
    return dkin[-1], omega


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
    R, _ = rotations_positions(kinematics(q))
    M, h = mass_matrix_and_bias_from_partials(masses, world_inertias(R, inertias), Jv, Jw,
                                              v, w, av, aw)
    if return_partials:
        return M, h, (Jv, Jw)
    return M, h


def generalised_forces_from_partials(partials, com, point_forces, body_moments, coord_forces,
                                     qdot_map, com_forces=None):
    """Generalised active forces ``Q = sum_b Jv_b^T F_b + Jw_b^T M_b + W^T Q_c`` from the
    partial velocities, with each body's applied forces reduced to a resultant at its
    centre of mass (``F_b``) and a moment about it (``M_b``). Same result as
    :func:`generalised_forces` (tested), without a reverse-mode pass.

    ``qdot_map``: the (n_q, n) matrix W of q_dot = W nu. ``com_forces``: optional (nb, 3)
    forces acting at the centres of mass (gravity), which need no moment arm.
    """
    Jv, Jw = partials
    nb, n = Jv.shape[0], Jv.shape[-1]
    F = [[] for _ in range(nb)]
    Mo = [[] for _ in range(nb)]
    for b, x, f in point_forces:
        F[b].append(f)
        Mo[b].append(jnp.cross(x - com[b], f))
    for b, m in body_moments:
        Mo[b].append(m)
    zero = jnp.zeros(3)
    F = jnp.stack([sum(fs[1:], fs[0]) if fs else zero for fs in F])
    if com_forces is not None:
        F = F + com_forces
    Mo = jnp.stack([sum(ms[1:], ms[0]) if ms else zero for ms in Mo])
    J = jnp.concatenate([Jv, Jw], axis=1).reshape(6 * nb, n)
    return jnp.concatenate([F, Mo], axis=1).reshape(6 * nb) @ J + coord_forces @ qdot_map


def kinetic_energy(kinematics, qdot, masses, inertias, q, nu):
    v, w = body_velocities(kinematics, qdot, q, nu)
    R, _ = rotations_positions(kinematics(q))
    Iw = world_inertias(R, inertias)
    return 0.5 * jnp.sum(masses * jnp.sum(v * v, -1)) + 0.5 * jnp.sum(
        jnp.einsum("bi,bij,bj->b", w, Iw, w)
    )


def momenta(kinematics, qdot, masses, inertias, q, nu):
    """Total linear momentum and angular momentum about the inertial origin."""
    v, w = body_velocities(kinematics, qdot, q, nu)
    R, p = rotations_positions(kinematics(q))
    Iw = world_inertias(R, inertias)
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
    _, p = rotations_positions(kinematics(q))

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
