"""The operating points of a design objective (:class:`GridSpec`): speeds, rolls, trim
guesses and the reference eigenvalues the modes are followed from."""

import equinox as eqx
import jax.numpy as jnp
import numpy as np

from ..analysis import closed_loop_matrix, damping_ratio, linearise
from ..control import CompensatorParams
from ..models import Inputs
from ._point import REF_NAMES, check_compensator_mode
from ._variables import apply_design, check_design, design_vector, index_of

_LINEARISE = eqx.filter_jit(linearise)

class GridSpec(eqx.Module):
    """Operating points of a design objective: flat arrays of speeds (m/s) and rolls (rad),
    trim guesses ``y`` (n_points, n_states) and reference eigenvalues ``refs``
    (n_points, 3) complex (weave, wobble, compensator), plus the uncontrolled machine's
    wobble damping ``zeta_wobble_nominal`` (n_points,) for the wobble constraint, and
    ``compensator_mode`` (static, :data:`~motovg_jax.design.COMPENSATOR_MODES`): how the
    compensator mode is selected ("dominant": the eigenvalue the compensator's states
    dominate, the reference unused; "followed": the eigenvalue nearest ``refs[:, 2]``;
    docs/design.md "The compensator mode")."""

    speeds_m_s: jnp.ndarray
    rolls_rad: jnp.ndarray
    y: jnp.ndarray
    refs: jnp.ndarray
    zeta_wobble_nominal: jnp.ndarray
    compensator_mode: str = eqx.field(static=True, default="dominant")

    def __check_init__(self):
        check_compensator_mode(self.compensator_mode)

    @property
    def n_points(self):
        return int(self.speeds_m_s.shape[0])

    def moved_to(self, ev):
        """This spec with its references and trim guesses moved onto an evaluation's
        (``ev.eigenvalues``, ``ev.trim_y``): the continuation step of every study."""
        return eqx.tree_at(lambda s: (s.refs, s.y), self,
                           (jnp.asarray(ev.eigenvalues), jnp.asarray(ev.trim_y)))


def named_index(names, eigenvalues, name):
    """The index of the first upper-half-plane eigenvalue named ``name`` (None if none):
    how a grid point's named modes are picked as references."""
    for k, nm in enumerate(names):
        if nm == name and eigenvalues[k].imag > 0:
            return k
    return None


def spec_from_grid(res, params, speed_index=None, compensator_mode="dominant"):
    """A :class:`GridSpec` from :class:`~motovg_jax.analysis.GridResult` (or a list of
    them, e.g. the ``lines`` of :func:`~motovg_jax.analysis.root_loci`) computed with the
    controlled eigenvalues of the starting design: references named by
    :func:`~motovg_jax.analysis.grid_modes` (tracked along each full speed line, then the
    speeds ``speed_index`` kept; upper half-plane members), the nominal wobble damping from
    the uncontrolled eigenvalues of the same grid; ``compensator_mode`` as
    :class:`GridSpec`'s. Points are ordered roll-major. A point where a mode is not named
    raises ``ValueError``."""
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
                    k = named_index(gm["names_controlled"][i][j], ec[i, j], name)
                    if k is None:
                        raise ValueError(f"mode {name!r} not found at {where}")
                    row.append(ec[i, j, k])
                k = named_index(gm["names_nominal"][i][j], en[i, j], "wobble")
                if k is None:
                    raise ValueError(f"uncontrolled wobble not found at {where}")
                lw = en[i, j, k]
                sp.append(float(line.speeds_m_s[j]))
                ro.append(float(line.rolls_rad[i]))
                ys.append(np.asarray(line.y[i, j]))
                refs.append(row)
                zwn.append(damping_ratio(lw))
    return GridSpec(speeds_m_s=jnp.asarray(sp), rolls_rad=jnp.asarray(ro),
                    y=jnp.asarray(np.stack(ys)), refs=jnp.asarray(np.array(refs)),
                    zeta_wobble_nominal=jnp.asarray(zwn), compensator_mode=compensator_mode)


def spec_at_points(model, points, x0=None, compensator_mode="dominant"):
    """A :class:`GridSpec` for a few operating points ``[(speed m/s, roll rad), ...]``
    without a grid sweep (notebooks, tests): trim by continuation, name the uncontrolled
    modes by templates (:func:`~motovg_jax.analysis.identify_modes`), then take as
    references the closed-loop eigenvalues nearest the uncontrolled weave and wobble and
    nearest the compensator's own pole -zeta omega + j omega sqrt(1 - zeta^2);
    ``compensator_mode`` as :class:`GridSpec`'s. Prefer
    :func:`spec_from_grid` on grids (modes tracked along speed)."""
    from ..analysis import identify_modes, trim_continuation

    x0 = design_vector() if x0 is None else check_design(x0)
    m, c = apply_design(model, CompensatorParams(), x0)
    sp, ro, ys, refs, zwn = [], [], [], [], []
    for v, r in points:
        tr = trim_continuation(m, float(v), float(r), Inputs(da_m=float(x0[index_of("da0_m")[0]])))
        lin = _LINEARISE(m, tr.y, tr.inputs)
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
                zwn.append(damping_ratio(en[ks[0]]))
        z, w = float(c.zeta), float(c.omega_rad_s)
        pole = -z * w + 1j * w * np.sqrt(max(1.0 - z * z, 1e-6))
        row.append(ec[np.argmin(np.abs(ec - pole))])
        sp.append(float(v))
        ro.append(float(r))
        ys.append(np.asarray(tr.y))
        refs.append(row)
    return GridSpec(speeds_m_s=jnp.asarray(sp), rolls_rad=jnp.asarray(ro),
                    y=jnp.asarray(np.stack(ys)), refs=jnp.asarray(np.array(refs)),
                    zeta_wobble_nominal=jnp.asarray(zwn), compensator_mode=compensator_mode)
