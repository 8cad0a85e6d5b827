"""The pipeline every eigenvalue of the package goes through, and its one derivative rule.

    trim (Newton) -> jacfwd linearisation (A, B) -> closed loop (:func:`feedback`)
      -> eig -> the eigenvalues nearest reference values (selection not differentiated)

:func:`modes_at_trim` is that pipeline after the trim, with a hand-written JVP
(docs/design.md "Tangents") used by the design objective and its gradients, by the
parameter sensitivities, by :func:`mode_eigenvalue` and by everything built on them:

- trim (implicit function theorem): ``J dz = -(df/dtheta) dtheta`` with
  ``J = [A[:, unknowns], B[:, steer, drive]]``, the trim's Jacobian, already in (A, B);
- eigenvalues: ``d lambda_k = l_k^T dA_cl v_k`` (right/left eigenvectors,
  ``l_k^T v_k = 1``);
- the response to a sinusoidal road: ``dX = (j w I - A_cl)^-1 (dA_cl X + dB u + B du)``;

where ``dA_cl z`` is one second-order directional derivative of the vector field (a JVP over
the parameters and the trim state of the JVP along ``z``) plus the compensator's part (its
parameters' tangent and, for a compensator whose linearisation reads the trim, such as a
scheduled one, the trim's): a few
real directional derivatives per tangent direction instead of the JVP of the whole
(n x n + m) Jacobian. The rule is linear in the tangents and transposes (reverse mode).
Valid for simple eigenvalues (away from coalescence) at a converged trim.
"""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from ..control import compensator_at
from ..models import Inputs
from ._freq import frequency_response
from ._linearise import input_vector, kept_indices, linearise, state_input_field
from ._loop import ACTUATOR_INPUTS, feedback
from ._trim import EXCLUDED as DISTANCE_STATES
from ._trim import TRIM_TOL, trim, trim_unknowns

#: the trim's unknown inputs, in the order of its unknown vector's last two entries
TORQUE_INPUTS = ("steer_torque_Nm", "drive_torque_Nm")


def damping_ratio(lam):
    """Damping ratio -Re(lambda) / |lambda| of an eigenvalue (smooth away from 0): NumPy
    for host values (Python or NumPy numbers and arrays), jnp for JAX arrays and tracers."""
    if isinstance(lam, (complex, float, int, np.ndarray, np.generic)):
        return -np.real(lam) / np.abs(lam)
    return -jnp.real(lam) / jnp.abs(lam)


def nearest(ev, ref):
    """The eigenvalue of ``ev`` nearest ``ref`` (the choice is held under
    differentiation: ``ref`` is not differentiated)."""
    return ev[jnp.argmin(jnp.abs(ev - jax.lax.stop_gradient(ref)))]


class ForcingSpec(eqx.Module):
    """A sinusoidal road under both wheels (paper §IV-B), the rear a wheelbase later:
    amplitude (m) and frequency (rad/s)."""

    amplitude_m: float = 0.005
    freq_rad_s: float = 27.7


def road_input(model, y, forcing):
    """Complex input phasor (8,) of the sinusoidal road (order :data:`INPUT_NAMES`) at the
    trim ``y``: front height a, front slope j w a / V (the slope times the travelled speed
    is the height rate), the rear the same delayed by the ground wheelbase / V."""
    from ._forced import wheelbase_on_ground

    V, w, a = y[model.index("u")], forcing.freq_rad_s, forcing.amplitude_m
    delay = jnp.exp(-1j * w * wheelbase_on_ground(model, y) / V)
    slope = 1j * w * a / V
    return jnp.stack([0j, 0j, 0j, 0j, a * delay, a + 0j, slope * delay, slope + 0j])


class ModesAtTrim(eqx.Module):
    """What :func:`modes_at_trim` returns: the selected eigenvalues (k,) complex (1/s), the
    trim state ``y`` (its tangent is the trim's, by the implicit function theorem), and,
    with a forcing, the closed loop's steady response to it: ``road_response`` (n + nc,)
    complex (the closed-loop state phasor) and ``actuator_response`` (2,) complex (the
    phasors of da - da0 (m) and da_dot (m/s))."""

    eigenvalues: jnp.ndarray
    y: jnp.ndarray
    road_response: jnp.ndarray | None
    actuator_response: jnp.ndarray | None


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


def compensator_shares(eigenvectors, n_compensator=2):
    """(n_modes,) each closed-loop mode's share of its participation factors
    |l_k,i v_k,i| (scale-free; right eigenvectors as the columns of ``eigenvectors``, left
    ones the rows of their inverse) in the last ``n_compensator`` states, the
    compensator's."""
    V = jnp.asarray(eigenvectors)
    pf = jnp.abs(jnp.linalg.inv(V).T * V)  # [state, mode]
    return pf[-n_compensator:].sum(axis=0) / pf.sum(axis=0)


def compensator_dominant(ev, V, n_compensator):
    """Index of the eigenvalue (of ``ev``, right eigenvectors the columns of ``V``) with the
    largest :func:`compensator_shares`, the upper half-plane member of a conjugate pair:
    the compensator mode of docs/design.md ("The compensator mode")."""
    share = compensator_shares(jax.lax.stop_gradient(V), n_compensator)
    # a pair's two shares agree to round-off; the margin picks Im >= 0 without moving
    # any other choice
    return jnp.argmax(jnp.where(jax.lax.stop_gradient(ev).imag >= 0, share, share - 1e-9))


def _selected(ev, V, refs, n_compensator, compensator_ref):
    """Indices of the eigenvalues nearest ``refs``, the ``compensator_ref``-th (if not
    None) replaced by :func:`compensator_dominant`'s (selection not differentiated)."""
    ks = [jnp.argmin(jnp.abs(ev - jax.lax.stop_gradient(refs[i])))
          for i in range(refs.shape[0])]
    if compensator_ref is not None:
        ks[compensator_ref] = compensator_dominant(ev, V, n_compensator)
    return jnp.stack(ks)


def _primal(model, comp, y, inputs, refs, forcing, tangents, compensator_ref=None):
    """The pipeline after the trim. With ``tangents`` (or a ``compensator_ref``, whose
    selection reads them) the eigenvectors are formed (``eig`` with vectors); with
    ``tangents`` the LU factors the derivative rule needs too (``lu_factor``); without,
    the eigenvalues alone (``eigvals``) and the road response by ``frequency_response``."""
    lin = linearise(model, y, inputs)
    loop = (feedback(lin, compensator_at(comp, model.state_names, y)) if comp is not None
            else None)
    if compensator_ref is not None and loop is None:
        raise ValueError("`compensator_ref` selects a compensator mode: pass a compensator")
    A_cl = lin.A if loop is None else loop.A
    if tangents or compensator_ref is not None:
        ev, V = jnp.linalg.eig(A_cl)
    else:
        ev, V = jnp.linalg.eigvals(A_cl), None
    ks = _selected(ev, V, refs, A_cl.shape[0] - lin.A.shape[0], compensator_ref)
    X = U = lu = ur = None
    if forcing is not None:
        ur = road_input(model, y, forcing)
        M = 1j * forcing.freq_rad_s * jnp.eye(A_cl.shape[0]) - A_cl  # for the factors
        B_cl = lin.B if loop is None else loop.B
        if tangents:  # the factors serve the tangents' solves too
            lu = jax.scipy.linalg.lu_factor(M)
            X = jax.scipy.linalg.lu_solve(lu, B_cl @ ur)
        else:
            n_all, m = B_cl.shape
            X = frequency_response(A_cl, B_cl, jnp.eye(n_all), jnp.zeros((n_all, m)),
                                   forcing.freq_rad_s) @ ur
        U = None if loop is None else loop.C_u @ X
    return lin, loop, ev, V, ks, X, U, lu, ur


def trim_jacobian(model, lin):
    """The trim equations' Jacobian ``J`` (n, n) in the trim's unknowns, read from the
    linearisation ``lin``: ``[A[:, unknown states], B[:, steering and drive torque]]``.
    Returns ``(J, unknown state columns, torque input columns)``."""
    unk = jnp.array([lin.state_names.index(s) for s in trim_unknowns(model)])
    torques = [lin.input_names.index(k) for k in TORQUE_INPUTS]
    return jnp.concatenate([lin.A[:, unk], lin.B[:, jnp.array(torques)]], axis=1), unk, torques


@eqx.filter_custom_jvp
def modes_at_trim(model, comp, y, inputs, refs, forcing=None, *, compensator_ref=None):
    """The eigenvalues nearest ``refs`` (k,) of the machine linearised at the trim
    ``(y, inputs)``, closed with the compensator ``comp`` (None: open loop), and with a
    :class:`ForcingSpec` the closed loop's steady response to that road. Returns
    :class:`ModesAtTrim`. ``compensator_ref`` (keyword, an index into ``refs`` or None):
    that entry is instead the compensator mode, the eigenvalue its states dominate
    (:func:`compensator_dominant`; needs ``comp``).

    ``y`` must be a converged trim of ``model`` (e.g. from :func:`trim`, held by
    ``stop_gradient``): the derivative treats it as the solution of the trim equations,
    so it moves with the parameters by the implicit function theorem, whatever tangent
    ``y`` itself carries. Differentiable (forward and reverse) in the model's parameters,
    the compensator's and the actuator offset ``inputs.da_m``; not in the speed, the roll,
    ``refs`` or the forcing."""
    lin, loop, ev, V, ks, X, U, lu, ur = _primal(model, comp, y, inputs, refs, forcing,
                                                  False, compensator_ref)
    return ModesAtTrim(eigenvalues=ev[ks], y=y, road_response=X, actuator_response=U)


@modes_at_trim.def_jvp
def _modes_at_trim_jvp(primals, tangents, **kwargs):
    m, c, y, inp, rf, *rest = primals  # the forcing: by position, by keyword or its default
    tm, tc, _, tinp, _, *trest = tangents
    forcing = rest[0] if rest else kwargs.get("forcing")
    tf = trest[0] if trest else None
    if jax.tree_util.tree_leaves(tf):
        raise NotImplementedError("modes_at_trim is differentiable in the model, the "
                                  "compensator and the actuator offset, not in the forcing")
    lin, loop, ev, V, ks, X, U, lu, ur = _primal(m, c, y, inp, rf, forcing, True,
                                                  kwargs.get("compensator_ref"))
    A, B = lin.A, lin.B
    inames = lin.input_names
    n = A.shape[0]
    keep = jnp.array(kept_indices(m))
    xs0, u0 = y[keep], input_vector(inp)
    dda0 = jnp.zeros(()) if tinp is None or tinp.da_m is None else tinp.da_m
    mvals, mtans, mbuild = _differentiated(m, tm)

    # trim tangent: J dz = -(df/dmodel dm + B[:, da] dda0)
    f_m = jax.jvp(lambda vals: state_input_field(mbuild(vals), y, inp, xs0, u0),
                  (mvals,), (mtans,))[1]
    rhs = f_m + B[:, inames.index("da_m")] * dda0
    J, unk, torques = trim_jacobian(m, lin)
    dz = -jnp.linalg.solve(J, rhs)
    dxs = jnp.zeros(n).at[unk].set(dz[:-2], unique_indices=True)
    du = jnp.zeros(len(inames), dz.dtype).at[torques[0]].set(dz[-2]).at[torques[1]].set(
        dz[-1]).at[inames.index("da_m")].set(dda0 * jnp.ones_like(dz[-1]))
    dy = jnp.zeros_like(y).at[keep].set(dxs, unique_indices=True)

    def d_field(zx, zu):
        """d/d(parameters, trim) of [A zx + B zu] (real zx (n,), zu (8,))."""
        def inner(vals, xs, u):
            mm = mbuild(vals)
            return jax.jvp(lambda a, b: state_input_field(mm, y, inp, a, b), (xs, u),
                           (zx, zu))[1]

        return jax.jvp(inner, (mvals, xs0, u0), (mtans, dxs, du))[1]

    n_all = n if loop is None else loop.A.shape[0]
    if loop is None:
        dA_comp = dCu = None
    else:
        cvals, ctans, cbuild = _differentiated(c, tc)
        # a scheduled compensator's linearisation reads the trim (its yaw rate), so its
        # part moves with the trim's tangent too
        def fb(vals, yy):
            return feedback(lin, compensator_at(cbuild(vals), m.state_names, yy))

        _, dloop = jax.jvp(lambda vals, yy: (fb(vals, yy).A, fb(vals, yy).C_u), (cvals, y),
                           (ctans, dy))
        dA_comp, dCu = dloop
    lams, Vk = ev[ks], V[:, ks]
    L = jnp.linalg.solve(V.T, jnp.eye(n_all, dtype=V.dtype)[:, ks])  # l_k^T v_k = 1

    i_da, i_dd = (inames.index(k) for k in ACTUATOR_INPUTS)

    def u_of(z):  # the plant inputs the loop drives from a closed-loop vector z
        if loop is None:
            return jnp.zeros(len(inames), z.dtype)
        cu = loop.C_u @ z
        return jnp.zeros(len(inames), z.dtype).at[i_da].set(cu[0]).at[i_dd].set(cu[1])

    k = ks.shape[0]
    Z = Vk.T if X is None else jnp.concatenate([Vk.T, X[None]], axis=0)
    U_in = jnp.stack([u_of(Z[i]) for i in range(Z.shape[0])])
    if X is not None:
        U_in = U_in.at[k].add(ur)
    zx = jnp.concatenate([Z[:, :n].real, Z[:, :n].imag])
    zu = jnp.concatenate([U_in.real, U_in.imag])
    Dr = jax.vmap(d_field)(zx, zu)
    nz = Z.shape[0]
    Dz = Dr[:nz] + 1j * Dr[nz:]
    dAZ = Dz if loop is None else (
        jnp.concatenate([Dz, jnp.zeros((nz, n_all - n), Dz.dtype)], axis=1) + Z @ dA_comp.T)
    dlams = jnp.einsum("ik,ki->k", L, dAZ[:k])

    dX = dU = None
    if X is not None:
        dur = jax.jvp(lambda vals, yy: road_input(mbuild(vals), yy, forcing), (mvals, y),
                      (mtans, dy))[1]
        B_cl = B if loop is None else loop.B
        dX = jax.scipy.linalg.lu_solve(lu, dAZ[k] + B_cl @ dur)
        if loop is not None:
            dU = dCu @ X + loop.C_u @ dX
    out = ModesAtTrim(eigenvalues=lams, y=y, road_response=X, actuator_response=U)
    tout = ModesAtTrim(eigenvalues=dlams, y=dy, road_response=dX, actuator_response=dU)
    return out, tout


def operating_point(model, speed_m_s, roll_rad, inputs, y_guess):
    """The trim at (speed, roll) from ``y_guess`` with the parameters and the guess held
    by ``stop_gradient`` (derivatives come from :func:`modes_at_trim`'s rule, not through
    Newton's iterations): a :class:`~motovg_jax.analysis.Trim` whose ``inputs.da_m`` is
    ``inputs.da_m`` itself (carrying its tangent)."""
    held = jax.tree.map(jax.lax.stop_gradient, eqx.filter(model, eqx.is_array))
    m0 = eqx.combine(held, eqx.filter(model, eqx.is_array, inverse=True))
    inp0 = jax.tree.map(jax.lax.stop_gradient, inputs)
    tr = trim(m0, speed_m_s, roll_rad, inp0, y_guess=jax.lax.stop_gradient(y_guess),
              check_result=False)
    return eqx.tree_at(lambda t: t.inputs.da_m, tr, inputs.da_m)


def mode_eigenvalue(model, comp, da0_m, speed_m_s, roll_rad, y_guess, lam_ref, controlled=True):
    """Eigenvalue (complex, 1/s) of the mode nearest ``lam_ref`` at the trim (speed, roll,
    actuator held at ``da0_m``), with the linear compensator ``comp`` in the loop when
    ``controlled`` (positive feedback from the yaw rate, paper §III); NaN where the trim
    does not converge (residual >= :data:`TRIM_TOL`).

    ``y_guess``: a nearby trim state (e.g. from :func:`sweep_grid`); the trim is re-solved
    from it, so the value does not depend on the guess. Differentiable (forward and
    reverse, :func:`modes_at_trim`'s rule) in the compensator (kc, zeta, omega), ``da0_m``
    and every model parameter; valid away from eigenvalue coalescence.
    """
    tr = operating_point(model, speed_m_s, roll_rad,
                         Inputs(da_m=jnp.asarray(da0_m, dtype=jnp.float64)), y_guess)
    r = modes_at_trim(model, comp if controlled else None, tr.y, tr.inputs,
                      jnp.reshape(jnp.asarray(lam_ref, dtype=jnp.complex128), (1,)))
    return jnp.where(tr.residual < TRIM_TOL, r.eigenvalues[0], jnp.nan + 0j)


__all__ = ["DISTANCE_STATES", "TRIM_TOL", "ForcingSpec", "ModesAtTrim", "damping_ratio",
           "feedback", "mode_eigenvalue", "modes_at_trim", "nearest", "operating_point",
           "road_input", "trim_unknowns"]
