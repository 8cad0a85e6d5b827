"""The supported operating range, written once: the CLI and the Python API check their
arguments against these bounds with :func:`check_range`, and ``docs/ranges.md`` and
``motovg --help`` quote them.

- forward speed: ``SPEED_MIN_M_S <= u <= SPEED_MAX_M_S`` (5 to 100 m/s). Below 5 m/s the
  tyre-lag relaxation rates (proportional to the speed) make the model stiff and the
  paper's analysis stops; above 100 m/s is beyond the machine's top speed. :func:`trim`
  also takes ``u = 0`` (the static equilibrium).
- roll angle: ``|roll| < ROLL_MAX_DEG`` (60 deg, open). Negative roll is a left-hand
  corner (the mirror image: tests/test_properties.py). Beyond ~55 deg at high speed the
  tyres cannot hold the corner and the trim fails: that is a failed computation, not a
  usage error.
- a speed grid may reach ``SPEED_MAX_M_S + GRID_MARGIN_M_S``: a single point is named by
  tracking its modes down from at least 1 m/s above it (``analysis.point_line``).
"""

import math

SPEED_MIN_M_S = 5.0
SPEED_MAX_M_S = 100.0
ROLL_MAX_DEG = 60.0
GRID_MARGIN_M_S = 1.0

#: the CLI's other bounds (docs/ranges.md): |da0| within the actuator travel (paper §II,
#: +-25 mm), the road forcing, the simulation, the sweep size, the compensator
DA0_MAX_M = 0.025
AMPLITUDE_MAX_M = 0.05
FORCING_FREQ_MAX_RAD_S = 200.0
FORCE_DURATION_MAX_S = 30.0
SIM_DURATION_MAX_S = 60.0
SIM_RATE_MAX_HZ = 1e5
SIM_MAX_STEPS = 100_000_000
SWEEP_N_MAX = 1000
ZETA_MAX = 10.0
OMEGA_MAX_RAD_S = 1e4
FREQ_MAX_RAD_S = 1e6


def check_range(name, value, lo, hi, unit="", lo_open=False, hi_open=False):
    """``float(value)``, or ``ValueError("`name` must lie in [lo, hi] unit, got value")``;
    NaN and infinities always fail (also where a bound is infinite)."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"`{name}` must be a number, got {value!r}") from None
    ok = math.isfinite(v) and (v > lo if lo_open else v >= lo) and (v < hi if hi_open else v <= hi)
    if not ok:
        lb, rb = "(" if lo_open else "[", ")" if hi_open else "]"
        raise ValueError(f"`{name}` must lie in {lb}{lo:g}, {hi:g}{rb}"
                         f"{' ' + unit if unit else ''}, got {v:g}")
    return v


def check_finite(name, value, unit=""):
    """``float(value)``, or ``ValueError`` naming ``name`` for NaN / infinity."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"`{name}` must be a number, got {value!r}") from None
    if not math.isfinite(v):
        raise ValueError(f"`{name}` must be a finite number{' (' + unit + ')' if unit else ''}"
                         f", got {v:g}")
    return v


def check_speed(value, name="speed", static_ok=False):
    """Forward speed in m/s inside [5, 100] (``static_ok``: 0 also allowed)."""
    if static_ok and value == 0:
        return 0.0
    return check_range(name, value, SPEED_MIN_M_S, SPEED_MAX_M_S, "m/s")


def check_roll_deg(value, name="roll"):
    """Roll angle in deg inside (-60, 60)."""
    return check_range(name, value, -ROLL_MAX_DEG, ROLL_MAX_DEG, "deg", True, True)


def check_roll_rad(value, name="roll"):
    """Roll angle in rad inside (-60, 60) deg; the message quotes degrees."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"`{name}` must be a number (rad), got {value!r}") from None
    if not (math.isfinite(v) and abs(v) < math.radians(ROLL_MAX_DEG)):
        raise ValueError(f"`{name}` must lie in (-60, 60) deg, i.e. |{name}| < "
                         f"{math.radians(ROLL_MAX_DEG):.6g} rad, got {v:g} rad")
    return v
