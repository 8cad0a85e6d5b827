"""Design variables, per-point mode damping and actuator proxies, and the grid objective
Conventions and the protocol: docs/design.md.

The pipeline for one design ``x`` (a flat float64 vector, :data:`DESIGN_VARS`) at one
operating point (speed, roll):

    params(x) -> trim (Newton) -> jacfwd linearisation (A, B)
      -> closed loop with K(s) (kc, zeta, omega) -> eigvals -> the weave, wobble and
         compensator eigenvalues (nearest to references, selection not differentiated)
      -> damping ratios; the linear actuator proxies for the road forcing.

Its derivative is a hand-written JVP (:func:`_point_jvp`: implicit trim tangent from
(A, B), eigenvalue perturbation with left/right eigenvectors, second-order directional
derivatives of the vector field instead of the JVP of the whole Jacobian).

:func:`point_outputs` returns the vector :data:`OUTPUT_NAMES` at one point;
:func:`grid_outputs_and_jacobian` evaluates it at every point of a grid (one compiled
per-point program, called point by point, not vmapped: the trim's root-find under vmap
deadlocks jaxlib 0.10.2's CPU LAPACK, docs/reference/jax_numerics.md) with its forward-mode Jacobian
w.r.t. ``x`` in the same pass. The objective and constraints are
cheap jnp functions of those outputs (:func:`design_loss`), so their gradient is the chain
rule through the per-point Jacobian: one compiled program serves every objective.
"""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from .._errors import traced_checks
from .._programs import exported_program
from ..analysis._forced import wheelbase_on_ground
from ..analysis._linearise import linearise
from ..analysis._loci import closed_loop_matrix
from ..analysis._trim import trim
from ..control import YAW_RATE_SIGN, CompensatorParams
from ..forces import rear_suspension
from ..models import Inputs

#: Design variables, units, physical bounds (lo, hi) and the paper's design.
#: p13 is the spring/actuator top mount on the main frame (the actuator of eq (2) acts
#: there); p21 is the spring's lower attachment on the rocker. Neither enters the four-bar
#: closure (p11-p22-p20-p19), so moving them cannot break the linkage's assembly; they
#: change l0(theta), dl/dtheta and dl/dda, i.e. the spring's installation ratio and the
#: actuator's leverage. Offsets (m) from the shipped points, in the main-frame x-z plane.
DESIGN_VARS = ("kc_m_rad", "zeta", "omega_rad_s", "da0_m",
               "p13_dx_m", "p13_dz_m", "p21_dx_m", "p21_dz_m")
BOUNDS = {
    "kc_m_rad": (-12.0, -0.5),
    "zeta": (0.1, 1.5),
    "omega_rad_s": (2.0, 40.0),
    "da0_m": (-0.015, 0.015),  # leaves >= 10 mm of the +-25 mm travel for control
    "p13_dx_m": (-0.02, 0.02),
    "p13_dz_m": (-0.02, 0.02),
    "p21_dx_m": (-0.015, 0.015),
    "p21_dz_m": (-0.015, 0.015),
}
PAPER_DESIGN = {"kc_m_rad": -5.0, "zeta": 0.5, "omega_rad_s": 10.0, "da0_m": 0.015,
                "p13_dx_m": 0.0, "p13_dz_m": 0.0, "p21_dx_m": 0.0, "p21_dz_m": 0.0}
COMPENSATOR_VARS = DESIGN_VARS[:4]
GEOMETRY_VARS = DESIGN_VARS[4:]

#: Outputs of :func:`point_outputs` (all real): damping ratios of the closed-loop weave,
#: wobble and compensator modes; the trimmed swing-arm angle (rad); and the linear
#: actuator proxies for the road forcing (steady-state amplitudes of da - da0 (m) and
#: da_dot (m/s), peak actuator force |F0| + |F1| (N) and the power bound
#: (|F0| + |F1|) |va| (W)).
OUTPUT_NAMES = ("zeta_weave", "zeta_wobble", "zeta_compensator", "swingarm_angle_rad",
                "da_amp_m", "va_amp_m_s", "force_peak_N", "power_peak_W")
REF_NAMES = ("weave", "wobble", "compensator")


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
    """(model, comp) with the design ``x`` applied: kc, zeta, omega, da0 into ``comp``;
    the p13 and p21 offsets added to the model's linkage points. Traceable in ``x``."""
    x = jnp.asarray(x, dtype=jnp.float64)
    comp = eqx.tree_at(lambda c: (c.kc, c.zeta, c.omega_rad_s, c.da0_m), comp,
                       (x[0], x[1], x[2], x[3]))
    pts = model.params.points
    params = eqx.tree_at(lambda p: (p.points.p13, p.points.p21), model.params,
                         (pts.p13 + x[4:6], pts.p21 + x[6:8]))
    return eqx.tree_at(lambda m: m.params, model, params), comp


class ForcingSpec(eqx.Module):
    """The road forcing of the actuator proxies (paper §IV-B): amplitude (m) and frequency
    (rad/s) of the sinusoidal road seen by both wheels, the rear a wheelbase later."""

    amplitude_m: float = 0.005
    freq_rad_s: float = 27.7


def _select(ev, ref):
    k = jnp.argmin(jnp.abs(ev - jax.lax.stop_gradient(ref)))
    return ev[k]


def _damping(lam):
    return -jnp.real(lam) / jnp.abs(lam)


PLANT_INDEX = (3, 4, 5, 6, 7)  # da0 and the geometry: they move the trim and A, B


def _force_terms(model, theta0, da0):
    """Actuator force (N) at the trim and its gradient w.r.t. (theta, theta_dot, da,
    da_dot): the linear force proxy's coefficients."""

    def force(t, td, d, dd):
        return rear_suspension(model.params, t, d, td, dd,
                               model.damper_coupling).actuator_force_N

    f0 = force(theta0, 0.0, da0, 0.0)
    gf = jnp.stack(jax.grad(force, argnums=(0, 1, 2, 3))(theta0, 0.0, da0, 0.0))
    return f0, gf


def _plant(m, c, speed_m_s, roll_rad, y_guess):
    """Everything that depends on da0 and the geometry (not on kc, zeta, omega) of the
    designed model ``m``: the trim, A, B, and the quantities the actuator proxies need."""
    tr = trim(m, speed_m_s, roll_rad, Inputs(da_m=c.da0_m),
              y_guess=jax.lax.stop_gradient(y_guess), check_result=False)
    lin = linearise(m, tr.y, tr.inputs)
    th0 = tr.y[m.index("swingarm_angle")]
    f0, gf = _force_terms(m, th0, c.da0_m)
    return {"A": lin.A, "B": lin.B, "y": tr.y, "inputs": tr.inputs,
            "residual": tr.residual, "theta0": th0, "force0": f0, "force_grad": gf,
            "wheelbase": wheelbase_on_ground(m, tr.y), "speed": tr.y[m.index("u")]}


def _lin_names(model):
    from ..analysis._linearise import EXCLUDED, INPUT_NAMES

    return tuple(n for n in model.state_names if n not in EXCLUDED), INPUT_NAMES


def _road_input(p, forcing):
    """Complex input phasor (8,) of the sinusoidal road (order INPUT_NAMES): front height
    a, front slope j w a / V (the slope times the travelled speed is the height rate), the
    rear the same delayed by the ground wheelbase / V."""
    V, w, a = p["speed"], forcing.freq_rad_s, forcing.amplitude_m
    delay = jnp.exp(-1j * w * p["wheelbase"] / V)
    slope = 1j * w * a / V
    return jnp.stack([0j, 0j, 0j, 0j, a * delay, a + 0j, slope * delay, slope + 0j])


def _proxies(X, kc, force0, force_grad, state_names):
    """(da amplitude m, da_dot amplitude m/s, force peak N, power bound W) from the
    closed-loop phasor ``X`` (states plant..., w, x = da - da0)."""
    r = state_names.index("yaw_rate")
    da = X[-1]
    va = X[-2] + kc * YAW_RATE_SIGN * X[r]
    th = X[state_names.index("swingarm_angle")]
    thd = X[state_names.index("swingarm_rate")]
    g = force_grad
    f1 = g[0] * th + g[1] * thd + g[2] * da + g[3] * va
    smooth_abs = lambda z: jnp.sqrt(jnp.real(z * jnp.conj(z)) + 1e-30)  # noqa: E731
    fpk = smooth_abs(force0) + smooth_abs(f1)
    return smooth_abs(da), smooth_abs(va), fpk, fpk * smooth_abs(va)


def actuator_proxies(p, lin, kc, A_cl, forcing=ForcingSpec()):
    """Linear actuator demands under the sinusoidal road: steady-state phasors of the closed
    loop ``A_cl`` (states plant..., w, x = da - da0); ``p`` from :func:`_plant`.

    Road phasors: front height a, front slope j w a / V (the slope input times the travelled
    speed is the height rate), rear the same delayed by the ground wheelbase / V. Returns
    (da amplitude m, da_dot amplitude m/s, force peak N, power bound W)."""
    n = lin.A.shape[0]
    b = jnp.concatenate([jnp.asarray(lin.B) @ _road_input(p, forcing),
                         jnp.zeros(2, dtype=complex)])
    X = jnp.linalg.solve(1j * forcing.freq_rad_s * jnp.eye(n + 2) - A_cl, b)
    return _proxies(X, kc, p["force0"], p["force_grad"], lin.state_names)


def _outputs(lams, X, kc, theta0, force0, force_grad, state_names):
    return jnp.stack([_damping(lams[0]), _damping(lams[1]), _damping(lams[2]), theta0,
                      *_proxies(X, kc, force0, force_grad, state_names)])


def closed_stage(xc, p, refs, names, forcing=ForcingSpec()):
    """The part that depends on kc, zeta, omega (``xc``) given the plant stage ``p``: closed
    loop, eigenvalues nearest ``refs``, damping ratios, proxies. Returns (outputs, lams)."""
    import types

    lin = types.SimpleNamespace(A=p["A"], B=p["B"], state_names=names[0],
                                input_names=names[1])
    comp = types.SimpleNamespace(kc=xc[0], zeta=xc[1], omega_rad_s=xc[2])
    A_cl = closed_loop_matrix(lin, comp)
    ev = jnp.linalg.eigvals(A_cl)
    lams = jnp.stack([_select(ev, refs[i]) for i in range(3)])
    prox = actuator_proxies(p, lin, xc[0], A_cl, forcing)
    out = jnp.stack([_damping(lams[0]), _damping(lams[1]), _damping(lams[2]), p["theta0"],
                     *prox])
    return jnp.where(p["residual"] < 1e-7, out, jnp.nan), lams


@eqx.filter_custom_jvp
def _point(m, c, speed_m_s, roll_rad, y_guess, refs, forcing):
    """(outputs, selected eigenvalues, trim state, trim residual) of the designed model
    ``m`` and compensator ``c`` at one point. Its JVP (below) is hand-written."""
    p = _plant(m, c, speed_m_s, roll_rad, y_guess)
    out, lams = closed_stage(jnp.stack([c.kc, c.zeta, c.omega_rad_s]), p, refs,
                             _lin_names(m), forcing)
    return out, lams, p["y"], p["residual"]


def _differentiated(tree, tangent):
    """Leaves of ``tree`` whose tangent is not a symbolic zero: (their values, their
    tangents, a function rebuilding ``tree`` from new values of those leaves)."""
    leaves, tdef = jax.tree_util.tree_flatten(tree)
    tl = [None] * len(leaves) if tangent is None else tdef.flatten_up_to(tangent)
    idx = [i for i, t in enumerate(tl) if t is not None]

    def rebuild(vals):
        ls = list(leaves)
        for i, v in zip(idx, vals, strict=True):
            ls[i] = v
        return tdef.unflatten(ls)

    return [leaves[i] for i in idx], [tl[i] for i in idx], rebuild


@_point.def_jvp
def _point_jvp(primals, tangents):
    """Forward-mode derivative of :func:`_point` without differentiating through the
    Newton iterations or the linearisation's Jacobian (docs/design.md "Tangents"):

    - trim (implicit function theorem): J dz = -(df/dtheta) dtheta, J = [A[:, unknowns],
      B[:, steer, drive]] is the trim's Jacobian, already in (A, B);
    - eigenvalues: d lambda_k = l_k^T dA_cl v_k (right/left eigenvectors, l_k^T v_k = 1);
    - road phasor: dX = (j w I - A_cl)^-1 (dA_cl X + db);
    where dA_cl z (and dB u) is one second-order directional derivative of the vector field
    (a JVP over parameters and the trim state of the JVP along z): 8 real ones per
    direction (3 eigenvectors and X, real and imaginary parts) instead of the JVP of the
    full (n x n + m) Jacobian. Differentiable in the model's and the compensator's
    parameters; the operating point and the forcing are not differentiated."""
    import types

    from ..analysis._linearise import input_vector, kept_indices, state_input_field
    from ..analysis._trim import _unknown_names

    m, c, v, r, yg, rf, forcing = primals
    tm, tc, tv, tr_, _, _, tf = tangents
    if tv is not None or tr_ is not None or jax.tree_util.tree_leaves(tf):
        raise NotImplementedError("point outputs are differentiable in the model and the "
                                  "compensator, not in the speed, roll or forcing")
    p = _plant(m, c, v, r, yg)
    A, B, y, inp = p["A"], p["B"], p["y"], p["inputs"]
    snames, inames = _lin_names(m)
    n = A.shape[0]
    keep = jnp.array(kept_indices(m))
    xs0, u0 = y[keep], input_vector(inp)

    def tget(name):
        t = None if tc is None else getattr(tc, name, None)
        return jnp.zeros_like(getattr(c, name)) if t is None else t

    kc, ze, om = c.kc, c.zeta, c.omega_rad_s
    dkc, dze, dom, dda0 = tget("kc"), tget("zeta"), tget("omega_rad_s"), tget("da0_m")
    mvals, mtans, mbuild = _differentiated(m, tm)

    # trim tangent: J dz = -(df/dmodel dm + B[:, da] dda0)
    f_m = jax.jvp(lambda vals: state_input_field(mbuild(vals), y, inp, xs0, u0),
                  (mvals,), (mtans,))[1]
    rhs = f_m + B[:, inames.index("da_m")] * dda0
    unk = jnp.array([snames.index(s) for s in _unknown_names(m)])
    J = jnp.concatenate([A[:, unk], B[:, :2]], axis=1)
    dz = -jnp.linalg.solve(J, rhs)
    dxs = jnp.zeros(n).at[unk].set(dz[:-2], unique_indices=True)
    du = jnp.stack([dz[-2], dz[-1], dda0 * jnp.ones_like(dz[-1]), *([jnp.zeros_like(dz[-1])] * 5)])
    dy = jnp.zeros_like(y).at[keep].set(dxs, unique_indices=True)

    def d_field(zx, zu):
        """d/d(design) of [A zx + B zu] (real zx (n,), zu (8,))."""
        def inner(vals, xs, u):
            mm = mbuild(vals)
            return jax.jvp(lambda a, b: state_input_field(mm, y, inp, a, b), (xs, u),
                           (zx, zu))[1]

        return jax.jvp(inner, (mvals, xs0, u0), (mtans, dxs, du))[1]

    # closed loop, eigen-decomposition, road phasor
    lin = types.SimpleNamespace(A=A, B=B, state_names=snames, input_names=inames)
    ns = types.SimpleNamespace
    A_cl = closed_loop_matrix(lin, ns(kc=kc, zeta=ze, omega_rad_s=om))
    dAc_comp = jax.jvp(lambda a, b, d: closed_loop_matrix(lin, ns(kc=a, zeta=b,
                                                                  omega_rad_s=d)),
                       (kc, ze, om), (dkc, dze, dom))[1]
    ev, V = jnp.linalg.eig(A_cl)
    ks = jnp.stack([jnp.argmin(jnp.abs(ev - jax.lax.stop_gradient(rf[i])))
                    for i in range(3)])
    lams, Vk = ev[ks], V[:, ks]
    L = jnp.linalg.solve(V.T, jnp.eye(n + 2, dtype=V.dtype)[:, ks])  # l_k^T v_k = 1
    ur = _road_input(p, forcing)
    w = forcing.freq_rad_s
    M = 1j * w * jnp.eye(n + 2) - A_cl
    lu = jax.scipy.linalg.lu_factor(M)
    X = jax.scipy.linalg.lu_solve(lu, jnp.concatenate([B @ ur, jnp.zeros(2, complex)]))

    ir = snames.index("yaw_rate")

    def u_of(z):  # the plant inputs a closed-loop vector z drives: da = x, da_dot = w + kc r
        return jnp.zeros(8, z.dtype).at[2].set(z[-1]).at[3].set(
            z[-2] + kc * YAW_RATE_SIGN * z[ir])

    Z = jnp.concatenate([Vk.T, X[None]], axis=0)  # (4, n + 2) complex
    U = jnp.stack([u_of(Z[0]), u_of(Z[1]), u_of(Z[2]), u_of(Z[3]) + ur])
    zx = jnp.concatenate([Z[:, :n].real, Z[:, :n].imag])
    zu = jnp.concatenate([U.real, U.imag])
    Dr = jax.vmap(d_field)(zx, zu)
    Dz = Dr[:4] + 1j * Dr[4:]
    dAZ = jnp.concatenate([Dz, jnp.zeros((4, 2), Dz.dtype)], axis=1) + Z @ dAc_comp.T
    dlams = jnp.einsum("ik,ki->k", L, dAZ[:3])

    # road-phasor tangent: the delay moves with the wheelbase
    dwb = jax.jvp(lambda vals, yy: wheelbase_on_ground(mbuild(vals), yy), (mvals, y),
                  (mtans, dy))[1]
    ddelay_over_delay = -1j * w * dwb / p["speed"]
    zero = jnp.zeros_like(ddelay_over_delay)
    dur = jnp.stack([zero, zero, zero, zero, ur[4] * ddelay_over_delay, zero,
                     ur[6] * ddelay_over_delay, zero])
    dX = jax.scipy.linalg.lu_solve(lu, dAZ[3] + jnp.concatenate([B @ dur,
                                                                 jnp.zeros(2, complex)]))

    ism = m.index("swingarm_angle")
    th0, dth0 = y[ism], dy[ism]
    (f0, gf), (df0, dgf) = jax.jvp(
        lambda vals, t, d: _force_terms(mbuild(vals), t, d), (mvals, th0, c.da0_m),
        (mtans, dth0, dda0))
    out, dout = jax.jvp(lambda a, b, k, t, f, g: _outputs(a, b, k, t, f, g, snames),
                        (lams, X, kc, th0, f0, gf), (dlams, dX, dkc, dth0, df0, dgf))
    ok = p["residual"] < 1e-7
    return ((jnp.where(ok, out, jnp.nan), lams, y, p["residual"]),
            (jnp.where(ok, dout, 0.0), dlams, dy, None))


def point_outputs(x, model, comp, speed_m_s, roll_rad, y_guess, refs, forcing=ForcingSpec()):
    """:data:`OUTPUT_NAMES` at one operating point for design ``x``, and an aux tuple
    (selected eigenvalues (3,) complex, trim state, trim residual).

    ``refs``: reference eigenvalues (weave, wobble, compensator) of the closed loop at this
    point (from the previous design, or named by :func:`motovg_jax.analysis.grid_modes`);
    the nearest eigenvalue is taken, the choice held fixed under differentiation.
    Failed trims (residual > 1e-7) give NaN outputs. Differentiable (forward and reverse)
    in ``x`` and in the model's and compensator's float parameters, by a hand-written JVP
    (implicit trim tangent, eigenvalue perturbation; docs/design.md "Tangents").
    """
    x = jnp.asarray(x, dtype=jnp.float64)
    m, c = apply_design(model, comp, x)
    out, lams, y, res = _point(m, c, speed_m_s, roll_rad, y_guess, refs, forcing)
    return out, (lams, y, res)


class GridSpec(eqx.Module):
    """Operating points of a design objective: flat arrays of speeds (m/s) and rolls (rad),
    trim guesses ``y`` (n_points, n_states) and reference eigenvalues ``refs``
    (n_points, 3) complex (weave, wobble, compensator), plus the uncontrolled machine's
    wobble damping ``zeta_wobble_nominal`` (n_points,) for the wobble constraint."""

    speeds_m_s: jnp.ndarray
    rolls_rad: jnp.ndarray
    y: jnp.ndarray
    refs: jnp.ndarray
    zeta_wobble_nominal: jnp.ndarray

    @property
    def n_points(self):
        return int(self.speeds_m_s.shape[0])


#: The design programs are compiled for ONE operating point and called once per point of
#: the spec (one program for every grid size, so the tests' 2-point specs, the
#: quick studies' 12 points and the studies' 21 points share the cached executables).
#: The per-point calls run one at a time, as ``lax.map(batch_size=1)`` did: vmapping the
#: trim's LU solves inside jacfwd over 8 points hung at 0 % CPU on the 21-point grid (the
#: jaxlib 0.10.2 CPU LAPACK deadlock of docs/reference/jax_numerics.md).


def plant_directions(free):
    """The plant-stage variables (da0, geometry) among ``free``: the directions that need a
    tangent through the trim and the linearisation (the expensive part)."""
    bad = [v for v in free if v not in DESIGN_VARS]
    if bad:
        raise ValueError(f"`free` must name variables of {DESIGN_VARS}, got {bad}")
    return tuple(i for i in PLANT_INDEX if DESIGN_VARS[i] in free)


def _point_args(spec):
    """Per-point arguments (speed, roll, trim guess, references) as host arrays, so every
    call of a per-point program sees the same argument types and shapes."""
    sp, ro = np.asarray(spec.speeds_m_s), np.asarray(spec.rolls_rad)
    ys, rf = np.asarray(spec.y), np.asarray(spec.refs)
    if sp.ndim != 1 or sp.size < 1:
        raise ValueError(f"`spec` must hold at least one operating point, got {sp.size}")
    return [(sp[i], ro[i], ys[i], rf[i]) for i in range(sp.shape[0])]


def _stack(results):
    """Stack per-point results (pytrees of arrays) along a new leading point axis."""
    return jax.tree.map(lambda *a: jnp.asarray(np.stack([np.asarray(b) for b in a])),
                        *results)


@exported_program
def _point_val(x, model, comp, v, r, yg, rf, forcing):
    return point_outputs(x, model, comp, v, r, yg, rf, forcing)


@exported_program
def _point_jac(x, model, comp, v, r, yg, rf, forcing, plant_idx):
    cols = jnp.array((0, 1, 2) + tuple(plant_idx), dtype=int)

    def f(xf):
        out, aux = point_outputs(x.at[cols].set(xf), model, comp, v, r, yg, rf, forcing)
        return out, (out, aux)

    jac_f, (out, aux) = jax.jacfwd(f, has_aux=True)(x[cols])
    jac = jnp.zeros((out.shape[0], x.shape[0]), dtype=out.dtype).at[:, cols].set(jac_f)
    return out, jac, aux


@exported_program
def _point_vjp(x, model, comp, v, r, yg, rf, forcing, cot):
    out, pull, aux = jax.vjp(
        lambda xx: point_outputs(xx, model, comp, v, r, yg, rf, forcing), x, has_aux=True)
    (g,) = pull(cot)
    return out, g, aux


@eqx.filter_jit
def loss_and_grads(outputs, x, spec, cfg, swingarm_ref):
    """:func:`design_loss` and its gradients w.r.t. the outputs and (directly) ``x``."""
    loss, (g_out, g_x) = jax.value_and_grad(design_loss, argnums=(0, 1))(
        outputs, x, spec, cfg, swingarm_ref)
    return loss, g_out, g_x


def grid_outputs_and_jacobian(x, model, comp, spec, forcing=ForcingSpec(), free=DESIGN_VARS):
    """Outputs (n_points, 8), their Jacobian (n_points, 8, n_vars) w.r.t. ``x`` and the aux
    (selected eigenvalues (n_points, 3), trim states, residuals), in one compiled pass per
    point (one program for every number of points).

    Columns of da0 / geometry variables not in ``free`` are zero (not computed); kc, zeta,
    omega are always computed. One program per ``free`` set. The tangents are the
    hand-written JVP of :func:`point_outputs` (docs/design.md "Tangents", "Cost").

    The program has no host callbacks, so the persistent compilation cache stores it: a
    model check that fails inside it (a linkage outside its assembly range, a non-finite
    trim) makes that point's outputs NaN instead of raising. Check ``isfinite`` (as
    :func:`~motovg_jax.design.evaluate_design` does). The same holds for
    :func:`grid_outputs` and :func:`grid_loss_and_gradient`."""
    x = jnp.asarray(x, dtype=jnp.float64)
    idx = plant_directions(free)
    with traced_checks("nan"):
        return _stack([_point_jac(x, model, comp, *a, forcing, idx) for a in _point_args(spec)])


def grid_outputs(x, model, comp, spec, forcing=ForcingSpec()):
    """Outputs (n_points, 8) and aux without derivatives (a separate compiled program: use
    it for evaluations only, e.g. as the baseline of the gradient-cost benchmark)."""
    x = jnp.asarray(x, dtype=jnp.float64)
    with traced_checks("nan"):  # cacheable; failed points are NaN (see above)
        return _stack([_point_val(x, model, comp, *a, forcing) for a in _point_args(spec)])


def grid_loss_and_gradient(x, model, comp, spec, cfg, swingarm_ref, forcing=ForcingSpec()):
    """Loss :func:`design_loss` and its gradient w.r.t. all of ``x`` by **reverse mode**
    (the transpose of :func:`point_outputs`' hand-written JVP at each point, whatever the
    number of variables), with the outputs and aux of :func:`grid_outputs`. No per-output
    Jacobian: use :func:`grid_outputs_and_jacobian` for that. Returns
    ``(loss, grad (n_vars,), outputs, aux)``.

    Two passes through one per-point program: the first (zero cotangent) gives the outputs,
    hence d loss / d outputs; the second pulls that cotangent back at each point; the
    gradient is their sum plus the loss's direct dependence on ``x``."""
    x = jnp.asarray(x, dtype=jnp.float64)
    # the configuration's floats as traced arrays: a new cfg (make_config sets the actuator
    # references) must not recompile the loss (forcing_index stays a static int)
    cfg_t = jax.tree_util.tree_map(
        lambda v: jnp.asarray(v, dtype=jnp.float64) if isinstance(v, float) else v, cfg)
    args = _point_args(spec)
    zero = jnp.zeros(len(OUTPUT_NAMES))
    with traced_checks("nan"):  # cacheable; failed points are NaN (see above)
        out, _, aux = _stack([_point_vjp(x, model, comp, *a, forcing, zero) for a in args])
        loss, g_out, g_x = loss_and_grads(out, x, spec, cfg_t,
                                          jnp.asarray(swingarm_ref, dtype=jnp.float64))
        g_out = np.asarray(g_out)
        gs = [_point_vjp(x, model, comp, *a, forcing, jnp.asarray(g_out[i]))[1]
              for i, a in enumerate(args)]
    grad = np.asarray(g_x) + np.sum([np.asarray(g) for g in gs], axis=0)
    return loss, jnp.asarray(grad), out, aux


def spec_from_grid(res, params, speed_index=None):
    """A :class:`GridSpec` from :class:`~motovg_jax.analysis.GridResult` (or a list of
    them, e.g. the ``lines`` of :func:`~motovg_jax.analysis.root_loci`) computed with the
    controlled eigenvalues of the starting design: references named by
    :func:`~motovg_jax.analysis.grid_modes` (tracked along each full speed line, then the
    speeds ``speed_index`` kept; upper half-plane members), the nominal wobble damping from
    the uncontrolled eigenvalues of the same grid. Points are ordered roll-major. A point
    where a mode is not named raises ``ValueError``."""
    from ..analysis import grid_modes

    lines = res if isinstance(res, (list, tuple)) else [res]
    sp, ro, ys, refs, zwn = [], [], [], [], []
    for line in lines:
        gm = grid_modes(line, params)
        ec = np.asarray(line.eig_controlled)
        en = np.asarray(line.eig_nominal)
        js = range(ec.shape[1]) if speed_index is None else speed_index
        for i in range(ec.shape[0]):
            for j in js:
                where = (f"speed {float(line.speeds_m_s[j]):g} m/s, roll "
                         f"{np.rad2deg(float(line.rolls_rad[i])):g} deg")
                row = []
                for name in REF_NAMES:
                    ks = [k for k, nm in enumerate(gm["names_controlled"][i][j])
                          if nm == name and ec[i, j, k].imag > 0]
                    if not ks:
                        raise ValueError(f"mode {name!r} not found at {where}")
                    row.append(ec[i, j, ks[0]])
                kn = [k for k, nm in enumerate(gm["names_nominal"][i][j])
                      if nm == "wobble" and en[i, j, k].imag > 0]
                if not kn:
                    raise ValueError(f"uncontrolled wobble not found at {where}")
                lw = en[i, j, kn[0]]
                sp.append(float(line.speeds_m_s[j]))
                ro.append(float(line.rolls_rad[i]))
                ys.append(np.asarray(line.y[i, j]))
                refs.append(row)
                zwn.append(-lw.real / abs(lw))
    return GridSpec(speeds_m_s=jnp.asarray(sp), rolls_rad=jnp.asarray(ro),
                    y=jnp.asarray(np.stack(ys)), refs=jnp.asarray(np.array(refs)),
                    zeta_wobble_nominal=jnp.asarray(zwn))


def spec_at_points(model, points, x0=None):
    """A :class:`GridSpec` for a few operating points ``[(speed m/s, roll rad), ...]``
    without a grid sweep (notebooks, tests): trim by continuation, name the uncontrolled
    modes by templates (:func:`~motovg_jax.analysis.identify_modes`), then take as
    references the closed-loop eigenvalues nearest the uncontrolled weave and wobble and
    nearest the compensator's own pole -zeta omega + j omega sqrt(1 - zeta^2). Prefer
    :func:`spec_from_grid` on grids (modes tracked along speed)."""
    from ..analysis import identify_modes
    from ..analysis._loci import _JIT_LIN
    from ..analysis._trim import trim_continuation

    x0 = design_vector() if x0 is None else check_design(x0)
    m, c = apply_design(model, CompensatorParams(), x0)
    sp, ro, ys, refs, zwn = [], [], [], [], []
    for v, r in points:
        tr = trim_continuation(m, float(v), float(r), Inputs(da_m=float(x0[3])))
        lin = _JIT_LIN(m, tr.y, tr.inputs)
        en, vn = np.linalg.eig(np.asarray(lin.A))
        names = identify_modes(en, vn, lin.state_names, m.params)
        ec = np.linalg.eigvals(np.asarray(closed_loop_matrix(lin, c)))
        row = []
        for name in ("weave", "wobble"):
            ks = [k for k, n in enumerate(names) if n == name and en[k].imag > 0]
            if not ks:
                raise ValueError(f"mode {name!r} not named at {v:g} m/s, "
                                 f"{np.rad2deg(r):g} deg")
            row.append(ec[np.argmin(np.abs(ec - en[ks[0]]))])
            if name == "wobble":
                zwn.append(-en[ks[0]].real / abs(en[ks[0]]))
        z, w = float(c.zeta), float(c.omega_rad_s)
        pole = -z * w + 1j * w * np.sqrt(max(1.0 - z * z, 1e-6))
        row.append(ec[np.argmin(np.abs(ec - pole))])
        sp.append(float(v))
        ro.append(float(r))
        ys.append(np.asarray(tr.y))
        refs.append(row)
    return GridSpec(speeds_m_s=jnp.asarray(sp), rolls_rad=jnp.asarray(ro),
                    y=jnp.asarray(np.stack(ys)), refs=jnp.asarray(np.array(refs)),
                    zeta_wobble_nominal=jnp.asarray(zwn))


# ---------------------------------------------------------------- objective, constraints


class LossConfig(eqx.Module):
    """Weights and limits of :func:`design_loss` (docs/design.md).

    tau: soft-min temperature (damping ratio units): the smooth worst case is within
    tau ln(N) below the true minimum. wobble_margin: allowed drop of the wobble damping
    ratio below the uncontrolled machine's, at every point. zeta_comp_min: least damping of
    the compensator's own closed-loop mode. ride_tol_rad: allowed change of the trimmed
    swing-arm angle from the starting design's. Actuator demands at the forced condition
    (grid point ``forcing_index``, 75 m/s and 15 deg in the studies) are limited relative
    to the paper design's linear proxies (``*_ref``, set by :func:`make_config`):
    da_ratio, va_ratio, force_ratio, power_ratio (1.0: ask no more of the actuator than the
    paper's design does). penalty: weight of the squared, softplus-smoothed normalised
    violations.
    """

    tau: float = 0.003
    wobble_margin: float = 0.03
    zeta_comp_min: float = 0.2
    ride_tol_rad: float = 0.01
    da_ratio: float = 1.0
    va_ratio: float = 1.0
    force_ratio: float = 1.0
    power_ratio: float = 1.0
    da_ref_m: float = 1.0
    va_ref_m_s: float = 1.0
    force_ref_N: float = 1.0
    power_ref_W: float = 1.0
    forcing_index: int = eqx.field(static=True, default=-1)
    penalty: float = 0.1


def soft_min(z, tau):
    """Smooth worst case -tau log(mean exp(-z / tau)) (between min z and min z + tau ln N)."""
    z = jnp.asarray(z)
    return -tau * (jax.nn.logsumexp(-z / tau) - jnp.log(z.size))


def weighted_mean(z, weights=None):
    z = jnp.asarray(z)
    w = jnp.ones_like(z) if weights is None else jnp.asarray(weights)
    return jnp.sum(w * z) / jnp.sum(w)


def constraint_values(outputs, x, spec, cfg, swingarm_ref):
    """Normalised constraints g <= 0, as a dict of arrays (see :class:`LossConfig`)."""
    o = outputs
    k = cfg.forcing_index

    def rel(j, ratio, ref):
        return jnp.atleast_1d(o[k, j] / (ratio * ref) - 1.0) / 0.05

    return {
        "wobble": (spec.zeta_wobble_nominal - cfg.wobble_margin - o[:, 1]) / 0.01,
        "compensator_mode": (cfg.zeta_comp_min - o[:, 2]) / 0.05,
        "ride_height": ((o[:, 3] - swingarm_ref) ** 2 - cfg.ride_tol_rad**2)
        / cfg.ride_tol_rad**2,
        "actuator_travel": rel(4, cfg.da_ratio, cfg.da_ref_m),
        "actuator_speed": rel(5, cfg.va_ratio, cfg.va_ref_m_s),
        "actuator_force": rel(6, cfg.force_ratio, cfg.force_ref_N),
        "actuator_power": rel(7, cfg.power_ratio, cfg.power_ref_W),
    }


def design_loss(outputs, x, spec, cfg, swingarm_ref):
    """Penalised objective to minimise: -softmin(weave damping) + penalty * sum of
    (softplus-smoothed violations)^2. Pure jnp in ``outputs`` and ``x``."""
    g = constraint_values(outputs, x, spec, cfg, swingarm_ref)
    s = 0.1
    pen = sum(jnp.sum((s * jax.nn.softplus(v / s)) ** 2) for v in g.values())
    return -soft_min(outputs[:, 0], cfg.tau) + cfg.penalty * pen
