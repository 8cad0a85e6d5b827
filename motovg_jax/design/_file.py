"""Design files: a design every command and function takes (``--compensator FILE``).

Two forms are read (docs/design.md "Design files"):

- the ``*_summary.json`` that ``motovg optimise`` writes (its ``optimised.x``);
- a TOML file with a ``[design]`` table of design variables (:data:`DESIGN_VARS` names
  and units); a variable left out keeps the paper's value::

      [design]
      kc_m_rad = -5.0        # m/rad
      zeta = 0.5
      omega_rad_s = 10.0     # rad/s
      da0_m = 0.015          # m
      k_roll_m_rad = 0.0     # blended family: roll-rate gain, m/rad
      k_steer_m_rad = 0.0    # blended family: steer-rate gain, m/rad

The design's family follows from its values: the paper's K(s) when the roll- and
steer-rate gains are 0, else the blended family (:func:`design_compensator`).

A scheduled design (docs/design.md "The scheduled family") is the ``scheduled_summary.json``
of the scheduled study, or a TOML file with a ``[schedule]`` table: ``degrees = [speed,
roll]`` (default [1, 2]) and per parameter of ``control.SCHEDULED_PARAMS`` its
coefficients as rows of speed nodes, each a list of roll nodes (or one number: constant);
a parameter left out is the paper's value, constant::

      [schedule]
      degrees = [1, 2]
      kc_m_rad = [[-5.0, -5.0, 4.0], [-8.0, -6.0, 2.0]]   # m/rad; [speed node][roll node]
      da0_m = 0.015                                       # m, constant
"""

import dataclasses
import json
import math
import tomllib
from pathlib import Path

import numpy as np

from ..control import SCHEDULED_PARAMS, CompensatorParams
from ._scheduled import ScheduledFamily
from ._variables import (
    BLEND_VARS,
    DESIGN_VARS,
    GEOMETRY_VARS,
    PAPER_DESIGN,
    apply_design,
    check_design,
    design_compensator,
    design_dict,
    design_vector,
)


@dataclasses.dataclass(frozen=True)
class DesignFile:
    """A design read from a file: the design vector ``x`` (order :data:`DESIGN_VARS`),
    the file it came from and the family its values give ("K(s)" or "blended"); for a
    scheduled design ``theta`` (the schedule's coefficients, ``ScheduledFamily``'s
    order) and its ``degrees``, ``x`` then the paper's design (the shipped mounts)."""

    x: np.ndarray
    path: str
    theta: np.ndarray | None = None
    degrees: tuple | None = None

    @property
    def scheduled(self):
        return self.theta is not None

    @property
    def family(self):
        if self.scheduled:
            return "scheduled"
        return "blended" if any(self.values[k] != 0.0 for k in BLEND_VARS) else "K(s)"

    @property
    def scheduled_family(self):
        return ScheduledFamily(degrees=self.degrees) if self.scheduled else None

    @property
    def values(self):
        if self.scheduled:
            return {n: float(v) for n, v in
                    zip(self.scheduled_family.vector_names, self.theta, strict=True)}
        return design_dict(self.x)

    @property
    def da0_m(self):
        """The offset (m); a scheduled design's depends on the point (:meth:`offset_at`)."""
        if self.scheduled:
            raise ValueError(f"`--compensator` {self.path}: a scheduled design's offset "
                             "depends on the speed and roll (offset_at)")
        return self.values["da0_m"]

    def offset_at(self, speed_m_s, roll_rad):
        """The offset da0 (m) the design holds at (speed m/s, roll rad)."""
        if self.scheduled:
            return float(self.apply_compensator().offset_at(speed_m_s, roll_rad))
        return self.da0_m

    def summary(self):
        """What every output echoes: the file, the family and every variable."""
        out = {"file": self.path, "family": self.family, "x": self.values}
        if self.scheduled:
            out["degrees"] = list(self.degrees)
        return out

    def apply(self, model, comp=None):
        """(model with the design's mounts, the design's compensator in its family);
        ``comp`` (default the paper's) gives the saturations and anti-windup gains."""
        m, _ = apply_design(model, CompensatorParams() if comp is None else comp, self.x)
        return m, self.apply_compensator(comp)

    def apply_compensator(self, comp=None):
        """The design's compensator in its family (:func:`design_compensator`; a
        scheduled design's ``ScheduledCompensator``)."""
        if self.scheduled:
            return self.scheduled_family.compensator(self.theta, comp)
        return design_compensator(self.x, comp)

    def moves_geometry(self):
        return not self.scheduled and any(self.values[k] != 0.0 for k in GEOMETRY_VARS)


def _scheduled_file(where, path, theta_of, degrees):
    """A scheduled :class:`DesignFile`: ``theta_of(family)`` gives the coefficients."""
    try:
        fam = ScheduledFamily(degrees=tuple(int(d) for d in degrees))
    except (TypeError, ValueError):
        raise ValueError(f"{where}: `degrees` must be two non-negative integers [speed, "
                         f"roll], got {degrees!r}") from None
    theta = theta_of(fam)
    for n, v in zip(fam.vector_names, theta, strict=True):
        if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
            raise ValueError(f"{where}: `{n}` must be a finite number, got {v!r}")
    try:
        theta = fam.check(np.asarray(theta, dtype=float))
    except ValueError as e:
        raise ValueError(f"{where}: {e}") from None
    return DesignFile(x=design_vector(), path=str(path), theta=theta, degrees=fam.degrees)


def _from_schedule_table(where, table):
    bad = sorted(k for k in table if k not in SCHEDULED_PARAMS + ("degrees",))
    if bad:
        raise ValueError(f"{where}: unknown [schedule] key(s) {bad}; allowed "
                         f"{['degrees', *SCHEDULED_PARAMS]}")

    def theta_of(fam):
        _, ns, nr = fam.shape
        out = []
        for p in SCHEDULED_PARAMS:
            v = table.get(p, PAPER_DESIGN[p])
            if isinstance(v, int | float) and not isinstance(v, bool):
                out += [v] * (ns * nr)
                continue
            if (not isinstance(v, list) or len(v) != ns
                    or any(not isinstance(r, list) or len(r) != nr for r in v)):
                raise ValueError(f"{where}: `{p}` must be a number or {ns} rows (speed "
                                 f"nodes) of {nr} numbers (roll nodes), got {v!r}")
            out += [c for row in v for c in row]
        return out

    return theta_of, table.get("degrees", [1, 2])


def read_design_file(path):
    """The :class:`DesignFile` in ``path`` (a ``motovg optimise`` ``*_summary.json`` or a
    TOML file with a ``[design]`` table). Raises ``ValueError`` naming the file and what is
    wrong (unreadable, no design, an unknown variable, a value that is not a finite number,
    a value outside :data:`~motovg_jax.design.BOUNDS`)."""
    p = Path(path)
    where = f"`--compensator` {p}"
    try:
        text = p.read_text()
    except (OSError, UnicodeDecodeError) as e:
        why = e.strerror if isinstance(e, OSError) else "not UTF-8 text"
        raise ValueError(f"{where}: cannot be read ({why})") from None
    if p.suffix.lower() == ".json":
        try:
            doc = json.loads(text)
            values = doc["optimised"]["x"]
        except (json.JSONDecodeError, KeyError, TypeError) as e:
            raise ValueError(f"{where}: not a `motovg optimise` summary with optimised.x "
                             f"({type(e).__name__})") from None
        if isinstance(doc, dict) and doc.get("study") == "scheduled":
            def theta_of(fam):
                missing = [n for n in fam.vector_names if n not in values]
                if missing:
                    raise ValueError(f"{where}: the scheduled summary lacks {missing[:3]}")
                return [values[n] for n in fam.vector_names]

            return _scheduled_file(where, p, theta_of,
                                   (doc.get("family") or {}).get("degrees", [1, 2]))
    elif p.suffix.lower() == ".toml":
        try:
            doc = tomllib.loads(text)
        except tomllib.TOMLDecodeError as e:
            raise ValueError(f"{where}: not valid TOML ({e})") from None
        if "schedule" in doc:
            if "design" in doc:
                raise ValueError(f"{where}: has both a [design] and a [schedule] table; a "
                                 "file holds one design")
            return _scheduled_file(where, p, *_from_schedule_table(where, doc["schedule"]))
        try:
            values = doc["design"]
        except KeyError:
            raise ValueError(f"{where}: has no [design] (or [schedule]) table") from None
    else:
        raise ValueError(f"{where}: must end in .toml or .json, got {p.suffix or 'no suffix'}")
    if not isinstance(values, dict) or not values:
        raise ValueError(f"{where}: the design must be a non-empty table of variables")
    bad = sorted(k for k in values if k not in DESIGN_VARS)
    if bad:
        raise ValueError(f"{where}: unknown design variable(s) {bad}; allowed {list(DESIGN_VARS)}")
    for k, v in values.items():
        if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
            raise ValueError(f"{where}: `{k}` must be a finite number, got {v!r}")
    try:
        x = check_design(design_vector(values))
    except ValueError as e:
        hint = ""
        if float(values.get("da0_m", 0.0)) < 0:
            hint = ("; (kc, da0) and (-kc, -da0) are the same closed loop: write the design "
                    "with da0_m and the gains' signs flipped")
        raise ValueError(f"{where}: {e}{hint}") from None
    return DesignFile(x=x, path=str(p))
