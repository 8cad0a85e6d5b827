"""The Sharp-Evangelou-Limebeer (SEL) type motorcycle assembled on the generic engine.

Bodies (tree): main frame (6 DOF) -> rider upper body (lean about x through p9);
main frame -> swing arm (pitch about y through p11) -> rear wheel (spin about the axle at
p7); main frame -> [massless twist frame: rotation about the twist axis through p2,
perpendicular to the steering axis in the plane of symmetry] -> front frame (steer about
the steering axis through p2) -> front unsprung mass (slides along the steering axis) ->
front wheel (spin about the axle at p6). 13 degrees of freedom.

Coordinates q (13): see :data:`COORDS`. Generalised speeds nu (13): :data:`SPEEDS`; the
first two are the main-frame origin's velocity components in the yaw frame (forward u,
lateral v), the rest are coordinate rates (yaw rate, roll rate, ...). x, y, yaw and the two
wheel spin angles are cyclic: the reduced state leaves them out, so that steady cornering
at constant speed and yaw rate is an equilibrium.

Main-frame orientation R = Rz(yaw) Rx(roll) Ry(pitch): positive roll leans the machine to
its right (towards -y), positive pitch is nose-down, positive steer turns the front wheel
to the left. The swing-arm coordinate is the paper's absolute swing-arm angle theta
(docs/conventions.md); the fork coordinate is the compression along the steering axis.
"""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from .. import multibody as mb
from ..forces import ACTUATOR_PATHS, damper_coupling_of, rear_suspension
from ..forces._tyre import mf_mc, normal_force, relaxation_length, rolling_resistance_coefficient
from ..geometry import swingarm_angle_nominal, torus_contact
from ..params import BODY_COM_POINT

COORDS = ("x", "y", "z", "yaw", "roll", "pitch", "lean", "swingarm_angle", "rear_spin",
          "twist", "steer", "fork", "front_spin")  # fmt: skip
SPEEDS = ("u", "v", "w", "yaw_rate", "roll_rate", "pitch_rate", "lean_rate",
          "swingarm_rate", "rear_spin_rate", "twist_rate", "steer_rate", "fork_rate",
          "front_spin_rate")  # fmt: skip
CYCLIC = ("x", "y", "yaw", "rear_spin", "front_spin")
BODIES = ("main_frame", "rider_upper", "swing_arm", "rear_wheel", "front_frame",
          "front_unsprung", "front_wheel")  # fmt: skip
#: Joints that can be locked (their coordinate frozen at its nominal value).
LOCKABLE = ("lean", "swingarm_angle", "twist", "fork")
TYRE_STATES = ("rear_Fy", "rear_Mz", "front_Fy", "front_Mz")
#: The joints as a tree (:class:`motovg_jax.multibody.JointTree`): joint j, of coordinate
#: ``COORDS[j]``, moves frame j relative to frame ``parent[j]``. Frames 0-4 are the
#: massless frames after x, y, z, yaw and roll; frame 5 is the main frame, frame 9 the
#: massless twist frame.
JOINT_TREE = mb.JointTree(
    parent=(-1, 0, 1, 2, 3, 4, 5, 5, 7, 5, 9, 10, 11),
    revolute=(False, False, False, True, True, True, True, True, True, True, True, False, True))
#: The frame of each body of :data:`BODIES` in :data:`JOINT_TREE`.
BODY_FRAMES = (5, 6, 7, 8, 10, 11, 12)
# The lean engine's tables (:meth:`SELModel.joint_axes`): the nine elementary rotations'
# signs, axes (t: twist, d: steering axis, both set from the caster) and the skew map.
_ANGLE_SIGN = np.array([1.0, 1, 1, 1, -1, 1, 1, 1, 1])
_ANGLE_SIGN_OFFSET = np.array([0.0, 0, 0, 0, 1, 0, 0, 0, 0])
_AXES9 = np.array([[0.0, 0, 1], [1, 0, 0], [0, 1, 0], [1, 0, 0], [0, 1, 0], [0, 1, 0],
                   [0, 0, 0], [0, 0, 0], [0, 1, 0]])
_IS_T = np.array([0.0, 0, 0, 0, 0, 0, 1, 0, 0])
_IS_D = np.array([0.0, 0, 0, 0, 0, 0, 0, 1, 0])
_SKEW = -np.array([[[0.0, 0, 0], [0, 0, 1], [0, -1, 0]], [[0, 0, -1], [0, 0, 0], [1, 0, 0]],
                   [[0, 1, 0], [-1, 0, 0], [0, 0, 0]]])  # K_ij = -eps_ijk a_k
# points: the bodies' centres of mass (BODIES order), then p9, p11, p2, p1; the carrier
# rotation of each (0 main, 1 lean, 2 swing arm, 3 front), its pivot, and whether the fork
# slide moves it
_POINT_TABLE = ("p8", "p10", "p14", "p7", "p3", "p5", "p6", "p9", "p11", "p2", "p1")
_POINT = np.arange(11)
_CARRIER = np.array([0, 1, 2, 2, 3, 3, 3, 0, 0, 0, 0])
_PIVOT = np.array([0, 7, 8, 8, 9, 9, 9, 0, 0, 0, 0])
_HAS_PIVOT = np.array([0.0, 1, 1, 1, 1, 1, 1, 0, 0, 0, 0])
_FORK_OFFSET = np.array([0.0, 0, 0, 0, 0, 1, 1, 0, 0, 0, 0])
_XZ_TO_XYZ = np.array([[1.0, 0, 0], [0, 0, 1]])
# the speed map W = _W_ONE + cos(yaw) _W_COS + sin(yaw) _W_SIN (SELModel.speed_map)
_W_COS = np.zeros((13, 13))
_W_COS[0, 0] = _W_COS[1, 1] = 1.0
_W_SIN = np.zeros((13, 13))
_W_SIN[0, 1], _W_SIN[1, 0] = -1.0, 1.0
_W_ONE = np.eye(13) - _W_COS

#: The multibody engines (docs/model.md, "The lean engine"): ``"lean"`` forms the partial
#: velocities and accelerations in closed form from the joint axes, ``"reference"`` by
#: automatic differentiation of the kinematics. They agree to rounding (tested).
ENGINES = ("lean", "reference")
ROAD_STATES = ("rear_distance", "front_distance")


def _steering_and_twist_axes(eps):
    """Unit steering axis (pointing up, leaning back by the caster ``eps``) and the twist
    axis perpendicular to it in the plane of symmetry (pointing forward), main-frame axes."""
    d = jnp.stack([-jnp.sin(eps), 0.0 * eps, jnp.cos(eps)])
    t = jnp.stack([jnp.cos(eps), 0.0 * eps, jnp.sin(eps)])
    return d, t


def _relaxation_rate(tyre_out):
    """The tyre lags' rate V/sigma (1/s) from one wheel's :meth:`SELModel.tyre_forces`
    entry: d(lag)/dt = (steady - lag) V/sigma."""
    return tyre_out["vref"] / tyre_out["sigma"]


def _wheel_radii(p):
    """(2, 2): the rim (centre to crown-circle centre) and crown radii of the rear and the
    front tyre, m (the torus of :func:`torus_contact`)."""
    return jnp.stack([jnp.stack([t.rim_radius_m, t.crown_radius_m])
                      for t in (p.rear_tyre, p.front_tyre)])


def _p3(pt):
    """(x, z) point -> (x, 0, z)."""
    return jnp.stack([pt[0], jnp.zeros_like(pt[0]), pt[1]])


class LinearTyre(eqx.Module):
    """Linear slip tyre: Fx = c_kappa Fz kappa, Fy = c_alpha Fz alpha, no camber force, no
    aligning moment, relaxation length ``sigma_m`` (for the benchmark bicycle)."""

    c_alpha_per_rad: jax.Array
    c_kappa: jax.Array
    sigma_m: jax.Array


class Inputs(eqx.Module):
    """Inputs held over a vector-field evaluation (all differentiable arrays).

    steer_torque_Nm: front frame relative to the main frame (positive steers left).
    drive_torque_Nm: on the rear wheel, reacted by the main frame (or by the swing arm:
        ``SELModel(drive_reaction=...)``; chain forces not modelled).
    da_m, da_dot_m_s: variable-geometry actuator displacement and rate (eqs 2-7).
    """

    steer_torque_Nm: jax.Array = eqx.field(converter=jnp.asarray, default=0.0)
    drive_torque_Nm: jax.Array = eqx.field(converter=jnp.asarray, default=0.0)
    da_m: jax.Array = eqx.field(converter=jnp.asarray, default=0.0)
    da_dot_m_s: jax.Array = eqx.field(converter=jnp.asarray, default=0.0)


#: The actuator path a model gets unless told otherwise (docs/compensator.md, "The actuator
#: path": the protocol, the evidence and the decision).
DEFAULT_ACTUATOR_PATH = "spring"


def flat_road(distance_m, road_args=None):
    return jnp.zeros_like(distance_m)


class SELModel(eqx.Module):
    """The SEL motorcycle: parameters (a differentiable pytree) + static configuration.

    Args:
        params: ``MotorcycleParams``.
        locked: names from :data:`LOCKABLE` to freeze at their nominal value.
        tyre_model: ``"mf_mc"`` (default), ``"linear"`` (needs ``linear_tyre``) or ``"none"``
            (no contact at all: free flight).
        aero: include aerodynamic drag, lift and pitching moment.
        rolling_resistance: include rolling resistance.
        dissipation: include joint/suspension/tyre dampers (False for energy checks).
        road: ``road(distance_m, road_args) -> height_m`` under each wheel (default flat).
        drive_reaction: ``"main_frame"`` (default: the drive torque acts between the rear
            wheel and the main frame, as a shaft/engine couple) or ``"swing_arm"`` (a hub
            motor). Chain forces are not modelled (no sprocket data in the parameter set).
        full_state: keep the cyclic coordinates (x, y, yaw, wheel spin angles) in the state
            (for trajectories and momentum checks; steady cornering is then not an
            equilibrium).
        actuator_path: how the variable-geometry actuator acts on the rear unit
            (docs/compensator.md, "The actuator path"): ``"unit"`` (eq (7) as written: the
            actuator displaces the whole spring/damper unit, the damper is stroked at
            dl/dtheta theta_dot + dl/dda da_dot) or ``"spring"`` (the actuator moves the
            spring's seat only; the damper, which it does not move, is stroked at
            dl/dtheta theta_dot). Default :data:`DEFAULT_ACTUATOR_PATH`.
        damper_coupling: instead of ``actuator_path``, the share kappa in [0, 1] of the
            actuator's rate the damper sees (1: ``"unit"``, 0: ``"spring"``). It is an array
            leaf of the model, not a static setting: one compiled program serves both
            paths, and derivatives with respect to it exist.
        engine: how the vector field forms Kane's equations, one of :data:`ENGINES`:
            ``"lean"`` (default: partial velocities in closed form from the joint tree) or
            ``"reference"`` (by automatic differentiation of :meth:`kinematics`, the
            autodiff engine, kept to check the lean one against).
    """

    params: object
    linear_tyre: LinearTyre | None = None
    locked: tuple = eqx.field(static=True, default=())
    tyre_model: str = eqx.field(static=True, default="mf_mc")
    aero: bool = eqx.field(static=True, default=True)
    rolling_resistance: bool = eqx.field(static=True, default=True)
    dissipation: bool = eqx.field(static=True, default=True)
    road: object = eqx.field(static=True, default=flat_road)
    full_state: bool = eqx.field(static=True, default=False)
    drive_reaction: str = eqx.field(static=True, default="main_frame")
    engine: str = eqx.field(static=True, default="lean")
    damper_coupling: jax.Array = None  # always set by __init__ (from the actuator path)

    def __init__(self, params, linear_tyre=None, locked=(), tyre_model="mf_mc", aero=True,
                 rolling_resistance=True, dissipation=True, road=flat_road, full_state=False,
                 drive_reaction="main_frame", actuator_path=None, damper_coupling=None,
                 engine="lean"):
        self.params = params
        self.linear_tyre = linear_tyre
        self.locked = tuple(locked)
        self.tyre_model = tyre_model
        self.aero = aero
        self.rolling_resistance = rolling_resistance
        self.dissipation = dissipation
        self.road = road
        self.full_state = full_state
        self.drive_reaction = drive_reaction
        self.engine = engine
        if actuator_path is not None and damper_coupling is not None:
            raise ValueError("`SELModel`: give `actuator_path` or `damper_coupling`, not both")
        if damper_coupling is None:
            damper_coupling = damper_coupling_of(
                DEFAULT_ACTUATOR_PATH if actuator_path is None else actuator_path)
        elif not isinstance(damper_coupling, jax.core.Tracer):
            k = np.asarray(damper_coupling, dtype=float)
            if not np.all((k >= 0.0) & (k <= 1.0)):  # NaN fails too
                bad = k if k.shape == () else k[~((k >= 0.0) & (k <= 1.0))][0]
                raise ValueError("`SELModel(damper_coupling=...)` must lie in [0, 1], got "
                                 f"{float(bad)!r}")
        self.damper_coupling = jnp.asarray(damper_coupling, dtype=jnp.float64)

    def __check_init__(self):
        bad = sorted(set(self.locked) - set(LOCKABLE))
        if bad:
            raise ValueError(f"`SELModel(locked=...)`: unknown joints {bad}; allowed {LOCKABLE}")
        if self.drive_reaction not in ("main_frame", "swing_arm"):
            raise ValueError("`SELModel(drive_reaction=...)` must be 'main_frame' or "
                             f"'swing_arm', got {self.drive_reaction!r}")
        if self.engine not in ENGINES:
            raise ValueError(f"`SELModel(engine=...)` must be one of {ENGINES}, got "
                             f"{self.engine!r}")
        if self.tyre_model not in ("mf_mc", "linear", "none"):
            raise ValueError(
                "`SELModel(tyre_model=...)` must be 'mf_mc', 'linear' or 'none', "
                f"got {self.tyre_model!r}"
            )
        if self.tyre_model == "linear" and self.linear_tyre is None:
            raise ValueError("`SELModel(tyre_model='linear')` needs `linear_tyre=LinearTyre(...)`")

    # ------------------------------------------------------------------ layout
    @property
    def actuator_path(self):
        """The name of the actuator path (``"unit"`` or ``"spring"``) of a concrete
        :attr:`damper_coupling` of 1 or 0; ``"coupling <kappa>"`` for any other value."""
        k = np.asarray(self.damper_coupling)
        if k.shape != ():
            raise ValueError("`actuator_path` of a stacked model: read `damper_coupling`")
        for name, v in ACTUATOR_PATHS.items():
            if float(k) == v:
                return name
        return f"coupling {float(k):g}"

    @property
    def free_speeds(self):
        return tuple(s for s, c in zip(SPEEDS, COORDS) if c not in self.locked)

    @property
    def position_states(self):
        cyc = () if self.full_state else CYCLIC
        return tuple(c for c in COORDS if c not in cyc and c not in self.locked)

    @property
    def has_tyres(self):
        return self.tyre_model != "none"

    @property
    def state_names(self):
        names = self.position_states + self.free_speeds
        if self.has_tyres:
            names = names + TYRE_STATES + ROAD_STATES
        return names

    def index(self, name):
        """Index of a named state (e.g. ``"roll"``, ``"yaw_rate"``, ``"swingarm_angle"``)."""
        names = self.state_names
        if name not in names:
            raise ValueError(f"unknown state {name!r}; this model's states are {names}")
        return names.index(name)

    # ------------------------------------------------------------ kinematics
    def nominal_coordinates(self):
        """Coordinates of the nominal geometry (all zero except the swing-arm angle)."""
        q = jnp.zeros(len(COORDS))
        return q.at[COORDS.index("swingarm_angle")].set(swingarm_angle_nominal(self.params))

    def full_coordinates(self, y):
        q0 = self.nominal_coordinates()
        pos = {name: i for i, name in enumerate(self.position_states)}
        return jnp.stack([y[pos[c]] if c in pos else q0[j] for j, c in enumerate(COORDS)])

    def full_speeds(self, y):
        n0 = len(self.position_states)
        free = {name: n0 + i for i, name in enumerate(self.free_speeds)}
        zero = jnp.zeros_like(y[0])
        return jnp.stack([y[free[s]] if s in free else zero for s in SPEEDS])

    def _frames(self, q):
        """Rotation and origin of each body frame + the points needed for forces.

        The products are batched, one per level of the body tree: XLA on the CPU runs each
        product as a kernel of its own (docs/model.md, "A cheaper vector field").
        """
        p = self.params
        pts = p.points
        o = q[0:3]
        R0 = mb.rot_zxy(q[3], q[4], q[5])
        th0 = swingarm_angle_nominal(p)
        eps = p.geometry.caster_rad
        d, t = _steering_and_twist_axes(eps)
        Rlean = mb.rot_x(q[6])
        Rsa = mb.rot_y(-(q[7] - th0))  # +theta rotates x towards z about p11
        front = mb.mm(mb.rot_axis(t, q[9]), mb.rot_axis(d, q[10]))  # twist then steer
        spin = mb.mm(jnp.stack([Rsa, front]), mb.rot_y(jnp.stack([q[8], q[12]])))
        # rotations relative to the main frame, in BODIES order, and of the parent frames
        # whose pivots carry each body's points
        eye = jnp.eye(3) + 0.0 * R0
        rel = jnp.stack([eye, Rlean, Rsa, spin[0], front, front, spin[1]])
        R_wheels = mb.mm(R0, spin)
        p2, p9, p11 = _p3(pts.p2), _p3(pts.p9), _p3(pts.p11)
        fork = q[11] * d  # slider displacement (front-frame coordinates)

        def main(pt):
            return o + mb.mv(R0, pt)

        def carried(Rp, pivot, offset=0.0):
            return lambda pt: main(pivot + mb.mv(Rp, pt + offset - pivot))

        return {
            "R0": R0, "o": o, "rel": rel,
            "pivots": (jnp.zeros(3) + 0.0 * o, p9, p11, p11, p2, p2, p2),
            "offsets": (0.0, 0.0, 0.0, 0.0, 0.0, fork, fork),
            "R_rear_wheel": R_wheels[0], "R_front_wheel": R_wheels[1],
            "main": main,
            "swing": carried(Rsa, p11),
            "rider": carried(Rlean, p9),
            "front": carried(front, p2),
            "unsprung": carried(front, p2, fork),
        }  # fmt: skip

    def kinematics(self, q):
        """Body rotations (7, 3, 3) and centre-of-mass positions (7, 3), inertial frame."""
        R0, rel, P = self.kinematics_factored(q)
        return mb.mm(R0, rel), P

    def kinematics_factored(self, q):
        """``(R_main (3, 3), R_rel (7, 3, 3), P (7, 3))``: the body rotations as the main
        frame's times each body's relative to it (the engine's cheaper form, see
        :mod:`motovg_jax.multibody`), and the centre-of-mass positions."""
        f = self._frames(q)
        return f["R0"], f["rel"], self._centres_of_mass(f)

    def _centres_of_mass(self, f):
        """Centre-of-mass positions (7, 3) from :meth:`_frames`' result."""
        pts = self.params.points
        com = jnp.stack([_p3(getattr(pts, BODY_COM_POINT[b])) for b in BODIES])
        pivot = jnp.stack(f["pivots"])
        off = jnp.stack([x + jnp.zeros(3) for x in f["offsets"]])
        # parent-frame rotation carrying each body's centre of mass (the wheels' centres
        # are their spin axes' points, unaffected by spin)
        Rp = f["rel"][jnp.array([0, 1, 2, 2, 4, 4, 4])]
        local = pivot + mb.mv(Rp, com + off - pivot)
        return f["o"][None, :] + mb.mv(f["R0"], local)

    def speed_map(self, q):
        """The (13, 13) matrix W of q_dot = W nu (:meth:`qdot`), and dW/dt nu's factor:
        ``(W, Wd)`` with dW/dt = yaw_rate Wd."""
        c, s = jnp.cos(q[3]), jnp.sin(q[3])
        return _W_ONE + c * _W_COS + s * _W_SIN, c * _W_SIN - s * _W_COS

    def joint_axes(self, q):
        """The lean engine's frames at ``q``: a dict with the main frame's rotation ``R0``
        (3, 3) and origin ``o`` (3,), each body's rotation ``R`` (7, 3, 3), its
        centre-of-mass position ``P`` (7, 3), the aerodynamic centre ``p1`` (3,), and each
        joint's unit axis ``axes`` (13, 3) and a point on it ``origins`` (13, 3), in
        :data:`COORDS` order (:data:`JOINT_TREE`), all in the inertial frame.

        The same kinematics as :meth:`kinematics_factored`, built as one batch: the nine
        elementary rotations by Rodrigues' formula at once, the points by one product.
        """
        p = self.params
        pts = p.points
        eps = p.geometry.caster_rad
        d, t = _steering_and_twist_axes(eps)
        # yaw (z), roll (x), pitch (y), lean (x), swing arm (y, -(theta - theta0)), rear
        # spin (y), twist (t), steer (d), front spin (y)
        ang = q[np.array([3, 4, 5, 6, 7, 8, 9, 10, 12])] * _ANGLE_SIGN
        ang = ang + swingarm_angle_nominal(p) * _ANGLE_SIGN_OFFSET
        axes9 = _AXES9 + _IS_T[:, None] * t[None, :] + _IS_D[:, None] * d[None, :]
        K = jnp.einsum("ijk,nk->nij", _SKEW, axes9)
        c, s = jnp.cos(ang)[:, None, None], jnp.sin(ang)[:, None, None]
        Re = jnp.eye(3)[None] + s * K + (1.0 - c) * jnp.matmul(K, K)
        R0 = Re[0] @ Re[1] @ Re[2]
        front = Re[6] @ Re[7]
        wheels = jnp.matmul(jnp.stack([Re[4], front]), Re[np.array([5, 8])])
        eye = jnp.eye(3) + 0.0 * R0
        rel = jnp.stack([eye, Re[3], Re[4], wheels[0], front, front, wheels[1]])
        R = jnp.matmul(R0[None], rel)
        # points in the main frame: the centres of mass, then p9, p11, p2, p1; each is
        # carried by a parent rotation (main, lean, swing arm, front) about a pivot
        xz = jnp.stack([getattr(pts, n) for n in _POINT_TABLE])
        P3 = xz @ _XZ_TO_XYZ
        carrier = jnp.stack([eye, Re[3], Re[4], front])[_CARRIER]
        pivot = P3[_PIVOT] * _HAS_PIVOT[:, None]
        off = q[11] * _FORK_OFFSET[:, None] * d[None, :]
        local = pivot + jnp.einsum("pij,pj->pi", carrier, P3[_POINT] + off - pivot)
        o = q[0:3]
        X = o[None, :] + local @ R0.T
        # joint axes: x, y, z; yaw (z), roll (Rz x), pitch (R0 y), lean (R0 x), swing arm
        # (-R0 y), rear spin (R0 y), twist (R0 t), steer and fork (R0 Rt d), front spin
        mf = R0 @ jnp.stack([t, Re[6] @ d], axis=1)
        e = eye
        axes = jnp.stack([e[0], e[1], e[2], e[2], Re[0][:, 0], R0[:, 1], R0[:, 0], -R0[:, 1],
                          R0[:, 1], mf[:, 0], mf[:, 1], mf[:, 1], R[6][:, 1]])
        origins = jnp.stack([o, o, o, o, o, o, X[7], X[8], X[3], X[9], X[9], X[9], X[6]])
        return {"R0": R0, "o": o, "R": R, "P": X[:7], "p1": X[10], "axes": axes,
                "origins": origins}

    def lean_kinematics(self, q, nu):
        """The lean engine's kinematics at ``(q, nu)``: a dict with the mass matrix ``M``
        (13, 13) and velocity-product terms ``h`` (13,) of Kane's equations, the bodies'
        partial velocities ``partials`` ((7, 3, 13), (7, 3, 13)) with respect to nu, their
        centre-of-mass positions ``P`` (7, 3), the main frame's rotation ``R0``, the
        aerodynamic centre ``p1`` (3,), ``W`` (:meth:`speed_map`) and the wheels'
        ``contact``: centres (2, 3), their velocities (2, 3), axles (2, 3), the axles'
        rates (2, 3) and the wheels' angular velocities (2, 3), rear first. Closed form,
        no derivative of the kinematics (:mod:`motovg_jax.multibody._tree`)."""
        f = self.joint_axes(q)
        P, origins = f["P"], f["origins"]
        W, Wd = self.speed_map(q)
        qd = W @ nu
        tk = mb.tree_kinematics(JOINT_TREE, f["axes"], origins, P, BODY_FRAMES, qd)
        wdn = nu[3] * (Wd @ nu)  # dW/dt nu
        bf = np.asarray(BODY_FRAMES)
        Jv, Jw = tk["J"] @ W, tk["Jw"][bf] @ W
        av = tk["a"] + jnp.einsum("pkj,j->pk", tk["J"], wdn)
        aw = tk["alpha"][bf] + jnp.einsum("pkj,j->pk", tk["Jw"][bf], wdn)
        v, w = tk["v"], tk["w"][bf]
        m, inertia = self.masses_inertias()
        R = f["R"]
        Iw = mb.world_inertias(R, inertia)
        M, h = mb.mass_matrix_and_bias_from_partials(m, Iw, Jv, Jw, v, w, av, aw)
        axle = jnp.stack([R[3][:, 1], R[6][:, 1]])
        w_wheels = jnp.stack([tk["w"][8], tk["w"][12]])
        contact = {"centre": jnp.stack([origins[8], origins[12]]),
                   "centre_velocity": jnp.stack([tk["v_origins"][8], tk["v_origins"][12]]),
                   "axle": axle, "axle_rate": jnp.cross(w_wheels, axle),
                   "wheel_angular_velocity": w_wheels}
        return {"M": M, "h": h, "partials": (Jv, Jw), "P": P, "R0": f["R0"], "p1": f["p1"],
                "W": W, "contact": contact}

    def qdot(self, q, nu):
        """Coordinate rates from speeds (yaw-frame velocities u, v -> x_dot, y_dot)."""
        c, s = jnp.cos(q[3]), jnp.sin(q[3])
        xd = c * nu[0] - s * nu[1]
        yd = s * nu[0] + c * nu[1]
        return jnp.concatenate([jnp.stack([xd, yd]), nu[2:]])

    def masses_inertias(self):
        """Masses (7,) and inertia tensors in machine axes (7, 3, 3), :data:`BODIES` order:
        each body's :attr:`~motovg_jax.params.RigidBody.inertia_machine_kgm2`, formed for
        all bodies at once."""
        b = [getattr(self.params.bodies, n) for n in BODIES]
        m = jnp.stack([x.mass_kg for x in b])
        tilt = jnp.stack([x.inertia_axes_tilt_rad for x in b])
        R = mb.rot_y(-tilt)  # the data axes' columns in machine axes (tilt_matrix)
        inertia = mb.mm(mb.mm(R, jnp.stack([x.inertia_kgm2 for x in b])),
                        jnp.swapaxes(R, -1, -2))
        return m, inertia

    # ----------------------------------------------------------------- energy
    def potential_energy(self, q, inputs=Inputs()):
        """Gravity + conservative springs (rear unit, fork with preload, twist, lean), J."""
        p = self.params
        m, _ = self.masses_inertias()
        _, P = self.kinematics(q)
        v = p.gravity_m_s2 * jnp.sum(m * P[:, 2])
        ru = p.rear_unit
        st = rear_suspension(p, q[7], inputs.da_m)
        v = v + 0.5 * ru.stiffness_N_per_m * (ru.free_length_m - st.l_m) ** 2
        v = v + p.fork.preload_N * q[11] + 0.5 * p.fork.stiffness_N_per_m * q[11] ** 2
        v = v + 0.5 * p.twist.stiffness_Nm_per_rad * q[9] ** 2
        v = v + 0.5 * p.lean.stiffness_Nm_per_rad * q[6] ** 2
        return v

    def kinetic_energy(self, q, nu):
        m, inertia = self.masses_inertias()
        return mb.kinetic_energy(self.kinematics, self.qdot, m, inertia, q, nu)

    def momenta(self, q, nu):
        m, inertia = self.masses_inertias()
        return mb.momenta(self.kinematics, self.qdot, m, inertia, q, nu)

    # ------------------------------------------------------------------ forces
    def wheel_geometry(self, q, road_h=(0.0, 0.0)):
        """Centre, axle and torus contact (geometry only) of the rear and front wheels."""
        f = self._frames(q)
        pts = self.params.points
        p = self.params
        centre = jnp.stack([f["swing"](_p3(pts.p7)), f["unsprung"](_p3(pts.p6))])
        axle = jnp.stack([f["R_rear_wheel"][:, 1], f["R_front_wheel"][:, 1]])
        radii = _wheel_radii(p)
        geo = jax.vmap(torus_contact)(centre, axle, radii[:, 0], radii[:, 1],
                                      jnp.asarray(road_h) + jnp.zeros(2))
        return {which: {"centre": centre[k], "axle": axle[k],
                        **jax.tree.map(lambda x, k=k: x[k], geo)}
                for k, which in enumerate(("rear", "front"))}

    def tyre_forces(self, q, nu, lag, road_h, road_slope, contact=None):
        """Per-wheel contact quantities and the forces applied at the contact points.

        ``road_h``: road height under each wheel (2,), m; ``road_slope``: dh/ds (2,).
        ``contact``: the wheels' centres, axles, their rates and angular velocities from
        :meth:`lean_kinematics`; without it they come from :meth:`wheel_geometry` and the
        reference engine by automatic differentiation. Both wheels go through one vmapped
        evaluation (stacked tyre parameters) instead of two.
        """
        p = self.params

        def stack(a, b):
            return jax.tree.map(lambda x, y: jnp.stack([x, y]), a, b)

        if contact is None:
            qd = self.qdot(q, nu)
            geo, dgeo = jax.jvp(lambda qq: self.wheel_geometry(qq, road_h), (q,), (qd,))
            _, w_all = mb.body_velocities(self.kinematics_factored, self.qdot, q, nu)
            geo2, dgeo2 = stack(geo["rear"], geo["front"]), stack(dgeo["rear"], dgeo["front"])
            w2 = jnp.stack([w_all[3], w_all[6]])
        else:
            radii = _wheel_radii(p)

            def one(c, a, vc, ad, rim, crown, h):
                def geom(c_, a_):
                    return {"centre": c_, "axle": a_, **torus_contact(c_, a_, rim, crown, h)}
                return jax.jvp(geom, (c, a), (vc, ad))

            geo2, dgeo2 = jax.vmap(one)(contact["centre"], contact["axle"],
                                        contact["centre_velocity"], contact["axle_rate"],
                                        radii[:, 0], radii[:, 1],
                                        jnp.asarray(road_h) + jnp.zeros(2))
            w2 = contact["wheel_angular_velocity"]

        def wheel(tyre, g, dg, w, lag2, slope):
            vc = dg["centre"]
            speed = jnp.dot(vc, g["e_long"])
            vref = jnp.sqrt(speed * speed + 1e-4)  # smooth |V|, 0.01 m/s floor
            pen_rate = dg["penetration"] + slope * speed
            damp = tyre.radial_damping_Ns_per_m * (1.0 if self.dissipation else 0.0)
            fz = normal_force(eqx.tree_at(lambda t: t.radial_damping_Ns_per_m, tyre, damp),
                              g["penetration"], pen_rate)
            vp = vc + jnp.cross(w, g["arm"])  # wheel material point at the contact
            kappa = -jnp.dot(vp, g["e_long"]) / vref
            alpha = -jnp.arctan(jnp.dot(vp, g["e_lat"]) / vref)
            gamma = g["camber"]
            if self.tyre_model == "mf_mc":
                fx, fy_ss, mz_ss, kya = mf_mc(tyre, fz, kappa, alpha, gamma)
                sigma = relaxation_length(tyre, kya, vref)
            else:
                lt = self.linear_tyre
                fx = lt.c_kappa * fz * kappa
                fy_ss = lt.c_alpha_per_rad * fz * alpha
                mz_ss = 0.0 * fz
                sigma = lt.sigma_m + 0.0 * fz
            fy, mz = lag2[0], lag2[1]
            force = fx * g["e_long"] + fy * g["e_lat"] + fz * g["normal"]
            moment = mz * g["normal"]
            if self.rolling_resistance:
                # a moment resisting the spin: the load line shifted ahead of the contact
                rr = rolling_resistance_coefficient(tyre, speed) * fz * jnp.sqrt(
                    jnp.sum(g["arm"] ** 2)) * speed / vref
                moment = moment - rr * g["axle"]
            return {
                "point": g["point"], "force": force, "moment": moment,
                "Fz": fz, "Fx": fx, "Fy": fy, "Mz": mz, "Fy_ss": fy_ss, "Mz_ss": mz_ss,
                "kappa": kappa, "alpha": alpha, "camber": gamma, "sigma": sigma,
                "speed": speed, "vref": vref, "penetration": g["penetration"],
            }  # fmt: skip

        both = jax.vmap(wheel)(stack(p.rear_tyre, p.front_tyre), geo2, dgeo2, w2,
                               jnp.reshape(lag, (2, 2)), jnp.asarray(road_slope) + jnp.zeros(2))
        return {which: {"body": b, **jax.tree.map(lambda x, k=k: x[k], both)}
                for k, (which, b) in enumerate((("rear", 3), ("front", 6)))}

    def coordinate_forces(self, q, nu, inputs):
        """Joint springs, dampers, suspension moment (eq 7) and input torques, per coord."""
        p = self.params
        qd = self.qdot(q, nu)
        c = 1.0 if self.dissipation else 0.0
        Q = jnp.zeros(len(COORDS))
        ru = p.rear_unit
        if self.dissipation:
            st = rear_suspension(p, q[7], inputs.da_m, qd[7], inputs.da_dot_m_s,
                                 self.damper_coupling)
        else:
            st = rear_suspension(eqx.tree_at(lambda r: r.rear_unit.damping_Ns_per_m, p,
                                             0.0 * ru.damping_Ns_per_m), q[7], inputs.da_m)
        Q = Q.at[7].set(st.moment_Nm)
        Q = Q.at[6].set(-p.lean.stiffness_Nm_per_rad * q[6]
                        - c * p.lean.damping_Nms_per_rad * qd[6])
        Q = Q.at[9].set(-p.twist.stiffness_Nm_per_rad * q[9]
                        - c * p.twist.damping_Nms_per_rad * qd[9])
        Q = Q.at[10].set(inputs.steer_torque_Nm
                         - c * p.steering_damper.damping_Nms_per_rad * qd[10])
        Q = Q.at[11].set(-(p.fork.preload_N + p.fork.stiffness_N_per_m * q[11])
                         - c * p.fork.damping_Ns_per_m * qd[11])
        Q = Q.at[8].set(inputs.drive_torque_Nm)
        if self.drive_reaction == "main_frame":
            # wheel spin relative to the main frame is rear_spin_rate - swingarm_rate
            Q = Q.at[7].add(-inputs.drive_torque_Nm)
        return Q

    def generalised_forces(self, q, nu, inputs, tyres=None, partials=None, kin=None):
        """Generalised active forces (13,). With ``partials`` (from the mass-matrix pass)
        they are assembled from the partial velocities; without, by virtual power. ``kin``:
        :meth:`lean_kinematics`' result, whose partial velocities (in place of
        ``partials``), positions and speed map are then used."""
        p = self.params
        m, _ = self.masses_inertias()
        if kin is None:
            R0, _, P = self.kinematics_factored(q)
        else:
            R0, P, partials = kin["R0"], kin["P"], kin["partials"]
        g = jnp.array([0.0, 0.0, -1.0]) * p.gravity_m_s2
        pf, bm = [], []
        if self.aero:
            a = p.aero
            qdyn = 0.5 * a.air_density_kg_m3 * nu[0] ** 2
            fwd = jnp.stack([jnp.cos(q[3]), jnp.sin(q[3]), 0.0 * q[3]])
            if kin is None:
                p1 = self._frames(q)["main"](_p3(p.points.p1))
            else:
                p1 = kin["p1"]
            fa = -qdyn * a.drag_area_m2 * fwd + qdyn * a.lift_area_m2 * jnp.array([0.0, 0, 1])
            pf.append((0, p1, fa))
            # pitching moment, nose-up positive: about -y of the main frame
            bm.append((0, -qdyn * a.pitch_area_m3 * R0[:, 1]))
        if tyres is not None:
            for w in ("rear", "front"):
                t = tyres[w]
                pf.append((t["body"], t["point"], t["force"]))
                bm.append((t["body"], t["moment"]))
        Qc = self.coordinate_forces(q, nu, inputs)
        if partials is not None:
            W = jax.jacfwd(self.qdot, argnums=1)(q, nu) if kin is None else kin["W"]
            return mb.generalised_forces_from_partials(partials, P, pf, bm, Qc, W,
                                                       com_forces=m[:, None] * g[None, :])
        pf = [(i, P[i], m[i] * g) for i in range(len(BODIES))] + pf
        return mb.generalised_forces(self.kinematics, self.qdot, q, nu, pf, bm, Qc)

    # ------------------------------------------------------------ vector field
    def lag_rates(self, y, road_args=None):
        """Relaxation rates V/sigma (1/s) of the four tyre-lag states (rear Fy, rear Mz,
        front Fy, front Mz) at state ``y``: d(lag)/dt = (steady - lag) x rate."""
        q, nu = self.full_coordinates(y), self.full_speeds(y)
        n0, nf = len(self.position_states), len(self.free_speeds)
        lag = y[n0 + nf:n0 + nf + 4]
        dist = y[n0 + nf + 4:n0 + nf + 6]
        h, dh = jax.jvp(lambda s: self.road(s, road_args), (dist,), (jnp.ones_like(dist),))
        contact = self.lean_kinematics(q, nu)["contact"] if self.engine == "lean" else None
        t = self.tyre_forces(q, nu, lag, h, dh, contact)
        rr, rf = (_relaxation_rate(t[w]) for w in ("rear", "front"))
        return jnp.stack([rr, rr, rf, rf])

    def vector_field(self, t, y, inputs=Inputs(), road_args=None):
        """d/dt of the reduced state ``y`` (layout :attr:`state_names`)."""
        y = jnp.asarray(y)
        q = self.full_coordinates(y)
        nu = self.full_speeds(y)
        if self.engine == "lean":
            kin = self.lean_kinematics(q, nu)
            M, h, partials = kin["M"], kin["h"], kin["partials"]
        else:
            kin = None
            m, inertia = self.masses_inertias()
            M, h, partials = mb.mass_matrix_and_bias(self.kinematics_factored, self.qdot, m,
                                                     inertia, q, nu, return_partials=True)
        n0, nf = len(self.position_states), len(self.free_speeds)
        tyres = None
        extra = []
        if self.has_tyres:
            lag = y[n0 + nf:n0 + nf + 4]
            dist = y[n0 + nf + 4:n0 + nf + 6]
            road = lambda s: self.road(s, road_args)  # noqa: E731
            h_road, dh = jax.jvp(road, (dist,), (jnp.ones_like(dist),))
            tyres = self.tyre_forces(q, nu, lag, h_road, dh,
                                     None if kin is None else kin["contact"])
            speeds = jnp.stack([tyres["rear"]["speed"], tyres["front"]["speed"]])
            dlag = []
            for w in ("rear", "front"):
                tw = tyres[w]
                rate = _relaxation_rate(tw)
                dlag += [(tw["Fy_ss"] - tw["Fy"]) * rate, (tw["Mz_ss"] - tw["Mz"]) * rate]
            extra = [jnp.stack(dlag), speeds]
        Q = self.generalised_forces(q, nu, inputs, tyres, partials, kin)
        free = np.array([SPEEDS.index(s) for s in self.free_speeds])
        nud = jnp.linalg.solve(M[free[:, None], free[None, :]], (Q - h)[free])
        qd = self.qdot(q, nu)
        pos_d = jnp.stack([qd[COORDS.index(c)] for c in self.position_states])
        return jnp.concatenate([pos_d, nud] + extra)
