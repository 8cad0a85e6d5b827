"""The forced transient as a design objective (docs/design.md "The transient protocol").

:class:`TransientObjective` is the paper's §IV-B experiment at one operating point of a
design problem (its forcing point): the controlled forced run of a design
(:func:`~motovg_jax.analysis.transient_objectives`, the trim re-solved for its offset and
mounts), its weave band's decay rate the objective, the linear worst case and the times
at the actuator limits constraints. :func:`transient_values` gives the values and their
forward-mode Jacobian in the free design variables, which the minimax
(:func:`~motovg_jax.design.optimise_minimax`) steps on.
"""

import dataclasses

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from ..analysis import transient_objectives, trim
from ..control import CompensatorParams
from ..models import Inputs
from ._variables import DESIGN_VARS, apply_design, design_vector, index_of

#: the values :func:`transient_values` returns, in order
TRANSIENT_NAMES = ("weave_sigma_1_s", "time_at_da_limit_s", "time_at_va_limit_s",
                   "da_peak_m", "da_dot_peak_m_s", "force_peak_N", "power_peak_W",
                   "trim_residual")
_DA0 = index_of("da0_m")[0]


@dataclasses.dataclass(frozen=True)
class TransientObjective:
    """The forced run of §IV-B as the design objective (docs/design.md "The transient
    protocol"): its weave band's decay rate maximised, subject to the problem's linear
    constraints and

    - ``worst_zeta_min``: the linear worst-case weave damping ratio on the problem's
      points at least this (None: no floor);
    - ``time_at_da_limit_max_s``, ``time_at_va_limit_max_s``: the times (s) within 1 % of
      the displacement and velocity limits in the run at most these (None: free;
      :func:`paper_limits` sets them to the paper design's).

    The run: ``t1_s`` (s) from the trim at the problem's forcing point, the road of the
    problem's ``forcing``, adaptive Tsit5 at ``rtol`` / ``atol``; the band at the
    design's linear closed-loop weave frequency at that point. ``time_scale_s``: the
    time constraints' normalisation (a violation of 1 is this many seconds)."""

    worst_zeta_min: float | None = None
    time_at_da_limit_max_s: float | None = None
    time_at_va_limit_max_s: float | None = None
    t1_s: float = 3.7
    rtol: float = 1e-7
    atol: float = 1e-9
    time_scale_s: float = 0.1

    def __post_init__(self):
        for k in ("time_at_da_limit_max_s", "time_at_va_limit_max_s"):
            v = getattr(self, k)
            if v is not None and not (np.isfinite(v) and v >= 0):
                raise ValueError(f"`{k}` must be None or a finite time >= 0 s, got {v!r}")
        if self.worst_zeta_min is not None and not -1 < self.worst_zeta_min < 1:
            raise ValueError(f"`worst_zeta_min` must be None or in (-1, 1), got "
                             f"{self.worst_zeta_min!r}")
        if not 3.3 <= self.t1_s <= 10.0:
            raise ValueError(f"`t1_s` must lie in [3.3, 10] s (the band's second window "
                             f"ends at 2.65 + 4 x 0.25 = 3.65 s), got {self.t1_s!r}")
        if not self.time_scale_s > 0:
            raise ValueError(f"`time_scale_s` must be > 0 s, got {self.time_scale_s!r}")

    def constraints(self, values, zeta_weave):
        """The transient's constraint components (g <= 0 feasible, normalised) from its
        ``values`` (by :data:`TRANSIENT_NAMES`) and the linear weave damping ratios
        ``zeta_weave`` (P,): ``{"worst_zeta_floor": 100 (floor - zeta_i) (P,),
        "time_at_da_limit": (T - T_max) / time_scale_s, "time_at_va_limit": ...}``, the
        ones this objective sets."""
        g = {}
        if self.worst_zeta_min is not None:
            g["worst_zeta_floor"] = 100.0 * (self.worst_zeta_min - zeta_weave)
        for key, lim in (("time_at_da_limit", self.time_at_da_limit_max_s),
                         ("time_at_va_limit", self.time_at_va_limit_max_s)):
            if lim is not None:
                g[key] = (values[TRANSIENT_NAMES.index(key + "_s")] - lim) / self.time_scale_s
        return g


@eqx.filter_jit
def _values_and_jacobian(model, x, fi, speed_m_s, roll_rad, y_guess, omega, forcing, t1_s,
                         rtol, atol):
    def run(u):
        xx = x.at[fi].set(u)
        m, c = apply_design(model, CompensatorParams(), xx)
        tr = trim(m, speed_m_s, roll_rad, Inputs(da_m=xx[_DA0]), y_guess=y_guess,
                  check_result=False)
        o = transient_objectives(m, tr, c, omega, t1_s=t1_s, amplitude_m=forcing.amplitude_m,
                                 freq_rad_s=forcing.freq_rad_s, rtol=rtol, atol=atol,
                                 throw=False, adjoint=diffrax.ForwardMode())
        v = jnp.stack([o[k] for k in TRANSIENT_NAMES[:-1]] + [tr.residual])
        return v, v

    return jax.jacfwd(run, has_aux=True)(x[fi])


def transient_values(objective, model, x, free, speed_m_s, roll_rad, y_guess,
                     weave_omega_rad_s, forcing):
    """``(values (8,), jacobian (8, len(free)))`` of the fixed design ``x`` (order
    :data:`~motovg_jax.design.DESIGN_VARS`): :data:`TRANSIENT_NAMES` of its forced run at
    (``speed_m_s``, ``roll_rad``) from the trim near ``y_guess``, and their forward-mode
    derivatives in the variables ``free``.

    Raises:
        ValueError: the trim did not converge (residual) or the run is not finite."""
    fi = np.array([DESIGN_VARS.index(v) for v in free])
    jac, v = _values_and_jacobian(model, jnp.asarray(x, dtype=jnp.float64), fi,
                                  jnp.float64(speed_m_s), jnp.float64(roll_rad),
                                  jnp.asarray(y_guess), jnp.float64(weave_omega_rad_s),
                                  forcing, objective.t1_s, objective.rtol, objective.atol)
    v, jac = np.asarray(v), np.asarray(jac)
    if not v[-1] < 1e-6:
        raise ValueError(f"transient objective: the trim at {speed_m_s:g} m/s, "
                         f"{np.rad2deg(roll_rad):g} deg did not converge (residual "
                         f"{v[-1]:.1e}); try a design nearer the start")
    if not (np.all(np.isfinite(v)) and np.all(np.isfinite(jac))):
        raise ValueError("transient objective: the forced run is not finite (max_steps "
                         "reached or the linkage left its range); try a smaller step")
    return v, jac


def paper_limits(objective, model, spec, cfg, forcing, weave_omega_rad_s, x_paper=None,
                 free=("kc_m_rad",)):
    """``objective`` with its time-at-limit bounds set to the paper design's (``x_paper``,
    default :data:`~motovg_jax.design.PAPER_DESIGN`) in the same run, from the trim guess
    of ``spec`` at the forcing point ``cfg.forcing_index``, the band at
    ``weave_omega_rad_s`` (the paper design's linear closed-loop weave frequency there);
    ``free``: the Jacobian columns computed (pass the optimisation's, whose program is
    then compiled once); returns ``(objective, paper values)``."""
    xp = design_vector() if x_paper is None else x_paper
    i = cfg.forcing_index
    v, _ = transient_values(objective, model, xp, free,
                            float(spec.speeds_m_s[i]), float(spec.rolls_rad[i]),
                            spec.y[i], weave_omega_rad_s, forcing)
    return dataclasses.replace(
        objective, time_at_da_limit_max_s=float(v[TRANSIENT_NAMES.index("time_at_da_limit_s")]),
        time_at_va_limit_max_s=float(v[TRANSIENT_NAMES.index("time_at_va_limit_s")])), v


def named_values(v):
    """``{name: float}`` of :func:`transient_values`' values, with the weave band's half
    time (s) beside its rate."""
    out = {k: float(x) for k, x in zip(TRANSIENT_NAMES, v, strict=True)}
    s = out["weave_sigma_1_s"]
    out["weave_half_time_s"] = float(np.log(2.0) / s) if s > 0 else None
    return out
