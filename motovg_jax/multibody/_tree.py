"""Kane's equations for a tree of one-degree-of-freedom joints, in closed form.

The engine of :mod:`motovg_jax.multibody._kane` differentiates a model's kinematics to get
partial velocities and accelerations. For a tree of revolute and prismatic joints they are
known in closed form from each joint's axis and a point on it (docs/model.md, "The lean
engine"), which is what this module computes:

- joint ``j`` moves frame ``j`` relative to its parent frame ``parent[j]`` (``-1``: the
  inertial frame) by a rotation about, or a slide along, the unit axis ``s_j`` (inertial
  coordinates) through the point ``o_j``; its coordinate rate is ``qd_j``;
- the partial velocities of a point X fixed in frame f are, for each joint j on the path
  from the root to f, ``s_j x (X - o_j)`` (revolute) or ``s_j`` (prismatic), and zero for
  every other joint; the partial angular velocities of frame f are ``s_j`` for its revolute
  ancestors;
- the axis is fixed in the parent frame, so ``d s_j / dt = w_parent(j) x s_j``, and the
  velocity-product part of a point's acceleration (the acceleration at zero coordinate
  accelerations) is ``sum_j qd_j [(w_p x s_j) x (X - o_j) + s_j x (v_X - v_oj)]`` over the
  revolute ancestors plus ``sum_j qd_j (w_p x s_j)`` over the prismatic ones; that of the
  angular acceleration is ``sum_j qd_j (w_p x s_j)`` over the revolute ancestors.

No derivative of the kinematics is traced: every term is a handful of cross products over
all (point, joint) pairs at once, so the field and its Jacobian are first-order programs.
"""

import jax.numpy as jnp
import numpy as np


class JointTree:
    """Static structure of a joint tree: ``parent[j]`` (frame index, ``-1`` for the
    inertial frame) and ``revolute[j]`` (else prismatic) for each joint; frame ``j`` is the
    child of joint ``j``. Hashable, so it can be a static field of a model."""

    def __init__(self, parent, revolute):
        parent = tuple(int(p) for p in parent)
        revolute = tuple(bool(r) for r in revolute)
        if len(parent) != len(revolute):
            raise ValueError("`JointTree`: `parent` and `revolute` must have equal lengths")
        for j, p in enumerate(parent):
            if not -1 <= p < j:
                raise ValueError(f"`JointTree`: parent[{j}] = {p} must lie in [-1, {j - 1}] "
                                 "(joints in tree order)")
        self.parent = parent
        self.revolute = revolute
        n = len(parent)
        anc = np.zeros((n + 1, n))  # row n (index -1): the inertial frame, no joints
        for f in range(n):
            k = f
            while k >= 0:
                anc[f, k] = 1.0
                k = parent[k]
        self.ancestors = anc

    def __hash__(self):
        return hash((self.parent, self.revolute))

    def __eq__(self, other):
        return (isinstance(other, JointTree) and self.parent == other.parent
                and self.revolute == other.revolute)

    @property
    def n(self):
        return len(self.parent)


def _cross(a, b):
    """Cross product on the last axis, with explicit broadcasting."""
    shape = jnp.broadcast_shapes(a.shape, b.shape)
    return jnp.cross(jnp.broadcast_to(a, shape), jnp.broadcast_to(b, shape))


def tree_kinematics(tree, axes, origins, points, point_frames, qd):
    """Velocities, partial velocities and velocity-product accelerations of a joint tree.

    Args:
        tree: :class:`JointTree` with ``n`` joints.
        axes: (n, 3) unit joint axes ``s_j``, inertial frame.
        origins: (n, 3) a point on each joint's axis (unused for prismatic joints).
        points: (p, 3) points, inertial frame. point_frames: (p,) static frame indices.
        qd: (n,) coordinate rates.

    Returns:
        dict with, for the points, ``J`` (p, 3, n) partial velocities d v / d qd, ``v``
        (p, 3) velocities and ``a`` (p, 3) accelerations at zero coordinate accelerations;
        for the frames, ``Jw`` (n, 3, n) partial angular velocities, ``w`` (n, 3) angular
        velocities and ``alpha`` (n, 3) angular accelerations at zero coordinate
        accelerations; and ``v_origins`` (n, 3), the velocities of the axis points.
    """
    n = tree.n
    anc = tree.ancestors
    rev = np.asarray(tree.revolute, dtype=float)
    parent = np.asarray(tree.parent)
    # angular velocities: w_f = sum over revolute ancestors j of s_j qd_j
    Jw = jnp.asarray(anc[:n] * rev[None, :])[:, None, :] * axes.T[None, :, :]  # (n, 3, n)
    w = jnp.einsum("fkj,j->fk", Jw, qd)
    w_ext = jnp.concatenate([w, jnp.zeros((1, 3))])  # index -1: the inertial frame
    sdot = _cross(w_ext[parent], axes)  # d s_j / dt = w_parent(j) x s_j
    # every point, with the axis points (fixed in the joints' parents) after them
    X = jnp.concatenate([points, origins])
    frames = np.concatenate([np.asarray(point_frames, dtype=int), parent])
    mask = anc[frames]  # (p + n, n)
    r = X[:, None, :] - origins[None, :, :]  # (p + n, n, 3)
    cols = jnp.where(rev[None, :, None] > 0, _cross(axes[None], r), axes[None])
    cols = jnp.asarray(mask)[:, :, None] * cols
    v_all = jnp.einsum("pjk,j->pk", cols, qd)
    npts = points.shape[0]
    v_o = v_all[npts:]
    dr = v_all[:npts, None, :] - v_o[None, :, :]
    term = jnp.where(rev[None, :, None] > 0,
                     _cross(sdot[None], r[:npts]) + _cross(axes[None], dr), sdot[None])
    a = jnp.einsum("pjk,pj->pk", term, jnp.asarray(mask[:npts]) * qd[None, :])
    alpha = jnp.einsum("fj,jk->fk", jnp.asarray(anc[:n] * rev[None, :]) * qd[None, :], sdot)
    return {"J": jnp.swapaxes(cols[:npts], 1, 2), "v": v_all[:npts], "a": a,
            "Jw": Jw, "w": w, "alpha": alpha, "v_origins": v_o}


def mass_matrix_and_bias_from_partials(masses, world_inertias, Jv, Jw, v, w, av, aw):
    """``M`` (n, n) and ``h`` (n,) of Kane's equations from each body's partial velocities
    ``Jv``, ``Jw`` (nb, 3, n), velocities ``v``, ``w`` (nb, 3) and accelerations at zero
    speed derivatives ``av``, ``aw`` (nb, 3); inertias (nb, 3, 3) in the inertial frame.
    Both engines assemble with it."""
    # M = sum_b Jv_b^T m_b Jv_b + Jw_b^T I_b Jw_b as one (n, 6 nb) x (6 nb, n) product
    nb, n = Jv.shape[0], Jv.shape[-1]
    J = jnp.concatenate([Jv, Jw], axis=1).reshape(6 * nb, n)
    IJw = jnp.matmul(world_inertias, Jw)
    MJ = jnp.concatenate([masses[:, None, None] * Jv, IJw], axis=1).reshape(6 * nb, n)
    M = J.T @ MJ
    Iw_w = jnp.einsum("bij,bj->bi", world_inertias, w)
    gyro = jnp.einsum("bij,bj->bi", world_inertias, aw) + jnp.cross(w, Iw_w)
    h = jnp.concatenate([masses[:, None] * av, gyro], axis=1).reshape(6 * nb) @ J
    return M, h
