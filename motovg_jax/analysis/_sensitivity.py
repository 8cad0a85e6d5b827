"""Sensitivities of the named modes to every parameter of the file (docs/analysis.md).

At a trim x* (the trim unknowns: states and the steering/drive torques) the eigenvalue
lambda of a simple mode of A(x*, p), with right and left eigenvectors v, w (w^T v = 1),
moves by first-order perturbation theory as

    d lambda = w^T dA v,   dA = (dA/dp) dp + (dA/dx) dx*,   dx* = -F_x^{-1} F_p dp,

with F(x, p) = 0 the trim equations: the derivative rule of
:func:`~motovg_jax.analysis.modes_at_trim`. Two ways to apply it, written independently,
the same numbers (:data:`CORES`):

- ``"forward"``: ``jax.jacfwd`` of :func:`~motovg_jax.analysis.modes_at_trim` over every
  value of the file (one batched JVP program over the 224 directions);
- ``"reverse"``: the rule transposed and written out (the adjoint), whatever the number of
  parameters: per mode and part (real, imaginary) the gradient of
  ``h = a^T (df/dx) b`` over the values and the trim unknowns, then
  ``d lambda = h_p - mu^T F_p`` with ``J^T mu = h_z``, ``J`` the trim's Jacobian. It
  does not pass through ``modes_at_trim``'s rule, so the two forms check each other
  (benchmarks/bench_sensitivity.py; figures in docs/analysis.md).

Parameters are the file's values (:data:`motovg_jax.params.PARAMETER_KEYS`) mapped to the
model by :func:`motovg_jax.params.assemble_parameters`, so derivatives are w.r.t. exactly
what the file states (a point's x and z, a body's four inertia values in its data axes and
the tilt of those axes, each MF-MC coefficient, ...).

Valid for simple eigenvalues (away from coalescence); the trim must be converged.
"""

import dataclasses

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from .._errors import ComputationError, traced_checks
from .._programs import exported_program
from ..models import Inputs
from ..params import (
    PARAMETER_KEYS,
    SCALAR_KEYS,
    assemble_parameters,
    parameter_provenance,
    parameter_values,
    split_key,
)
from ._linearise import input_vector, kept_indices, linearise, state_input_field
from ._pipeline import damping_ratio, modes_at_trim, trim_jacobian
from ._trim import TRIM_TOL

#: Modes per compiled call (requests are padded to a multiple of it: one program).
MODE_CHUNK = 2
#: Quantities a sensitivity is reported for (per mode).
QUANTITIES = ("real_1_s", "frequency_rad_s", "damping_ratio")


def _layout():
    """``((key, first index, None | number of components), ...)`` of the flat vector of
    the file's values (:data:`SCALAR_KEYS` order)."""
    first, count, comp = {}, {}, {}
    for i, s in enumerate(SCALAR_KEYS):
        base, c = split_key(s)
        first.setdefault(base, i)
        count[base] = count.get(base, 0) + 1
        comp.setdefault(base, c)
    return tuple((k, first[k], None if comp[k] is None else count[k]) for k in PARAMETER_KEYS)


_LAYOUT = _layout()


def _unflatten(flat):
    """The flat vector of the file's values (:data:`SCALAR_KEYS` order) -> ``{key: value}``
    (a point's x and z as one (2,) array)."""
    return {k: flat[i] if n is None else flat[i:i + n] for k, i, n in _LAYOUT}


def _with_values(model, flat):
    return eqx.tree_at(lambda m: m.params, model, assemble_parameters(_unflatten(flat)))


def _eigenvalues(model, values, y, inputs, lam_refs):
    """The open-loop eigenvalues nearest ``lam_refs`` at the trim, as functions of the
    file's values ``values`` (n,) (:data:`SCALAR_KEYS` order)."""
    return modes_at_trim(_with_values(model, values), None, y, inputs, lam_refs).eigenvalues


def _to_complex(total):
    """(2M, n) rows [Re_1, Im_1, Re_2, ...] -> (M, n) complex."""
    d = total.reshape((-1, 2) + total.shape[1:])
    return d[:, 0] + 1j * d[:, 1]


@exported_program
def _sensitivity_core_reverse(model, values, y, inputs, lam_refs):
    """The rule transposed, written out (the adjoint): for each mode and part (real,
    imaginary) a gradient of ``a^T (df/dx) b`` over the values and the trim unknowns (one
    reverse pass of the field, differentiated along ``b``), then one solve with the trim's
    transposed Jacobian and one reverse pass of the field for the trim's motion."""
    lin = linearise(_with_values(model, values), y, inputs)
    n = lin.A.shape[0]
    xs0, u0 = y[jnp.array(kept_indices(model))], input_vector(inputs)
    ev, V = jnp.linalg.eig(lin.A)
    ks = jnp.stack([jnp.argmin(jnp.abs(ev - jax.lax.stop_gradient(lam_refs[i])))
                    for i in range(lam_refs.shape[0])])
    k = ks.shape[0]
    L = jnp.linalg.solve(V.T, jnp.eye(n, dtype=V.dtype)[:, ks])  # columns l_k, l_k^T v_k = 1
    J, unk, torques = trim_jacobian(model, lin)
    torques = jnp.array(torques)

    def field(vals, xs, u):
        return state_input_field(_with_values(model, vals), y, inputs, xs, u)

    def bilinear_gradient(a, b):
        """d/d(values, xs, u) of a^T (df/dxs) b: the reverse pass of a^T f, along b."""
        pull = lambda xs: jax.vjp(field, values, xs, u0)[1](a)  # noqa: E731
        return jax.jvp(pull, (xs0,), (b,))[1]

    # Re(l^T dA v) = lr.dA.vr - li.dA.vi and Im = lr.dA.vi + li.dA.vr: four real pairs a
    # mode, rows summed in pairs into [Re_1, Im_1, Re_2, ...]
    a_all = jnp.concatenate([L.real.T, L.imag.T])
    b_all = jnp.concatenate([V[:, ks].real.T, V[:, ks].imag.T])
    ia = np.array([[i, k + i, i, k + i] for i in range(k)]).reshape(-1)
    ib = np.array([[i, k + i, k + i, i] for i in range(k)]).reshape(-1)
    sign = np.tile([1.0, -1.0, 1.0, 1.0], k)
    g_v, g_x, g_u = jax.vmap(bilinear_gradient)(a_all[ia], b_all[ib])

    def pairs(g):
        return (sign[:, None] * g).reshape(2 * k, 2, -1).sum(axis=1)

    g_v, g_x, g_u = pairs(g_v), pairs(g_x), pairs(g_u)
    # the trim moves with the values: dz = -J^-1 (df/dvalues) dvalues, so the adjoint
    # mu = J^-T g_z enters as -mu^T df/dvalues
    mu = jnp.linalg.solve(J.T, jnp.concatenate([g_x[:, unk], g_u[:, torques]], axis=1).T).T
    trim_part = jax.vmap(jax.vjp(lambda v: field(v, xs0, u0), values)[1])(mu)[0]
    return ev[ks], _to_complex(g_v - trim_part)


@exported_program
def _sensitivity_core_forward(model, values, y, inputs, lam_refs):
    """``jax.jacfwd`` of the eigenvalues over every value (one batched JVP program)."""
    def f(vals):
        lam = _eigenvalues(model, vals, y, inputs, lam_refs)
        return lam, lam

    d, lam = jax.jacfwd(f, has_aux=True)(values)
    return lam, d


CORES = {"forward": _sensitivity_core_forward, "reverse": _sensitivity_core_reverse}


@dataclasses.dataclass(frozen=True)
class ModeSensitivities:
    """Derivatives of named modes w.r.t. every scalar value of the parameter file.

    ``keys``: one entry per scalar (a point contributes ``points.pN[x]`` and ``[z]``);
    ``values``, ``units``, ``kinds``: the file's value, unit and provenance kind of each.
    ``eigenvalues``: ``{mode: complex lambda (1/s)}``; ``d_eigenvalue``: ``{mode: (n,)
    complex d lambda / d value}`` (per unit of each value); :meth:`derivative` gives the
    real part, frequency |Im| and damping ratio.
    """

    keys: tuple
    values: np.ndarray
    units: tuple
    kinds: tuple
    eigenvalues: dict
    d_eigenvalue: dict
    speed_m_s: float
    roll_rad: float
    da0_m: float

    def derivative(self, mode, quantity="real_1_s"):
        """d quantity / d value, (n,), for ``quantity`` in :data:`QUANTITIES`."""
        if mode not in self.eigenvalues:
            raise ValueError(f"`mode` must be one of {sorted(self.eigenvalues)}, got {mode!r}")
        lam, d = complex(self.eigenvalues[mode]), np.asarray(self.d_eigenvalue[mode])
        if quantity == "real_1_s":
            return d.real
        if quantity == "frequency_rad_s":
            return np.sign(lam.imag) * d.imag
        if quantity == "damping_ratio":
            r = abs(lam)
            dr = (lam.real * d.real + lam.imag * d.imag) / r
            return -(d.real * r - lam.real * dr) / r**2
        raise ValueError(f"`quantity` must be one of {QUANTITIES}, got {quantity!r}")

    def value_of(self, mode, quantity="real_1_s"):
        lam = complex(self.eigenvalues[mode])
        return {"real_1_s": lam.real, "frequency_rad_s": abs(lam.imag),
                "damping_ratio": float(damping_ratio(lam))}[quantity]


def _flatten(tree_or_values):
    """{key: array} in PARAMETER_KEYS order -> (keys, flat values) with points split."""
    flat = []
    for k in PARAMETER_KEYS:
        a = np.asarray(tree_or_values[k])
        flat.extend([a[()]] if a.ndim == 0 else list(a))
    return SCALAR_KEYS, np.asarray(flat)


def mode_sensitivities(model, trim, lam_refs: dict, da0_m=None, mode="forward"):
    """d lambda / d (every value of the parameter file) for the modes in ``lam_refs``.

    Args:
        model: an ``SELModel`` (its parameters are the point of expansion).
        trim: a converged :class:`motovg_jax.analysis.Trim` of ``model`` (residual <
            TRIM_TOL).
        lam_refs: ``{mode name: eigenvalue}`` (e.g. from :func:`named_modes_at`); each
            selects the nearest eigenvalue of the linearisation.
        mode: ``"forward"`` (default: batched JVPs over all values; its first call is
            the faster) or ``"reverse"`` (the adjoint: several times faster once
            compiled, for repeated calls); the same numbers (benchmarks/bench_sensitivity.py,
            docs/analysis.md "Sensitivities").

    Returns:
        :class:`ModeSensitivities`.

    Raises:
        ValueError: the trim is not converged, or ``lam_refs`` is empty.
    """
    if mode not in CORES:
        raise ValueError(f"`mode` must be one of {sorted(CORES)}, got {mode!r}")
    if not lam_refs:
        raise ValueError("`lam_refs` must name at least one mode, e.g. {'weave': lam}")
    if not float(trim.residual) < TRIM_TOL:
        raise ValueError(f"`trim` is not converged (residual {float(trim.residual):.3g} >= "
                         f"{TRIM_TOL:g}): re-solve it (trim_continuation) before "
                         "differentiating")
    keys, flat = _flatten(parameter_values(model.params))
    values = jnp.asarray(flat, dtype=jnp.float64)
    names = tuple(lam_refs)
    refs = np.asarray([complex(lam_refs[n]) for n in names])
    # fixed chunks of MODE_CHUNK modes (padded by repeating the first): one compiled
    # program serves every call, whatever the number of modes asked for
    pad = (-len(names)) % MODE_CHUNK
    refs_p = jnp.asarray(np.concatenate([refs, np.repeat(refs[:1], pad)]))
    lams, dlams = [], []
    with traced_checks("nan"):  # no host callbacks: the program stays cacheable
        for c in range(0, refs_p.shape[0], MODE_CHUNK):
            la, dla = CORES[mode](model, values, trim.y, trim.inputs,
                                  refs_p[c:c + MODE_CHUNK])
            lams.append(np.asarray(la))
            dlams.append(np.asarray(dla))
    dlam = np.concatenate(dlams)[:len(names)]
    if not np.all(np.isfinite(dlam)):
        raise ComputationError("mode_sensitivities: a derivative is not finite (a model check "
                         "failed at this trim, e.g. the linkage cannot assemble): check the "
                         "parameters and the operating point")
    lam = np.concatenate(lams)[:len(names)]
    far = np.abs(lam - refs) > 1e-6 * (1.0 + np.abs(refs))
    if np.any(far):
        bad = [n for n, f in zip(names, far, strict=True) if f]
        raise ValueError(f"`lam_refs`: no eigenvalue of the linearisation matches {bad} "
                         "(give the eigenvalues of this trim, e.g. from named_modes_at)")
    prov = parameter_provenance()
    base = [k.split("[")[0] for k in keys]
    dl = {n: dlam[i] for i, n in enumerate(names)}
    return ModeSensitivities(
        keys=keys, values=flat, units=tuple(prov[b]["unit"] for b in base),
        kinds=tuple(prov[b]["kind"] for b in base),
        eigenvalues={n: complex(lam[i]) for i, n in enumerate(names)}, d_eigenvalue=dl,
        speed_m_s=float(trim["u"]), roll_rad=float(trim["roll"]),
        da0_m=float(trim.inputs.da_m) if da0_m is None else float(da0_m))


def named_modes_at(model, speed_m_s, roll_rad, da0_m=0.015, route="kernel"):
    """Trim and named nominal modes at one operating point, named as ``motovg modes`` names
    them: tracked from the top speed (75 m/s, or speed + 1) down a 69-speed line
    (:func:`~motovg_jax.analysis.point_line`, whose ``route`` this passes on: the compiled
    programs are shared with ``motovg modes``). Returns ``(trim, {mode: lambda})``.

    Raises:
        ValueError: the trim did not converge at the point.
    """
    from ._line import point_line
    from ._modes import grid_modes
    from ._trim import Trim

    res = point_line(model, speed_m_s, roll_rad, da0_m, route=route)
    if not bool(res.converged[0, 0]):
        raise ComputationError(f"trim did not converge at speed {speed_m_s} m/s, roll "
                               f"{np.rad2deg(roll_rad):.4g} deg (residual "
                               f"{float(res.residual[0, 0]):.3g}); try a lower roll angle or "
                               "speed")
    table = grid_modes(res, model.params)["nominal"][0]
    tr = Trim(y=res.y[0, 0], inputs=Inputs(steer_torque_Nm=res.steer_torque_Nm[0, 0],
                                           drive_torque_Nm=res.drive_torque_Nm[0, 0],
                                           da_m=jnp.asarray(da0_m, dtype=jnp.float64)),
              residual=res.residual[0, 0], state_names=model.state_names)
    return tr, {k: complex(v[0]) for k, v in table.items() if np.isfinite(v[0])}


def rank_sensitivities(sens: ModeSensitivities, mode, quantity="real_1_s",
                       relative_uncertainty=None):
    """Rows sorted by |d quantity / d value| x sigma (largest first), sigma = the kind's
    relative uncertainty (:data:`motovg_jax.params.KIND_RELATIVE_UNCERTAINTY`, or
    ``relative_uncertainty``) times |value|. A zero-valued entry has sigma 0 (no relative
    uncertainty) and sorts last, its raw derivative still reported.

    Returns a list of dicts: key, value, unit, kind, sigma, derivative, effect (= derivative
    x sigma, signed), and the derivative of the other quantities.
    """
    from ..params import KIND_RELATIVE_UNCERTAINTY

    rel = KIND_RELATIVE_UNCERTAINTY if relative_uncertainty is None else relative_uncertainty
    der = {q: sens.derivative(mode, q) for q in QUANTITIES}
    rows = []
    for i, k in enumerate(sens.keys):
        sigma = rel[sens.kinds[i]] * abs(float(sens.values[i]))
        rows.append({"key": k, "value": float(sens.values[i]), "unit": sens.units[i],
                     "kind": sens.kinds[i], "sigma": sigma,
                     "derivative": float(der[quantity][i]),
                     "effect": float(der[quantity][i]) * sigma,
                     **{f"d_{q}": float(der[q][i]) for q in QUANTITIES}})
    rows.sort(key=lambda r: (-abs(r["effect"]), -abs(r["derivative"])))
    return rows
