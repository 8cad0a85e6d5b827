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
"""

import dataclasses
import json
import math
import tomllib
from pathlib import Path

import numpy as np

from ..control import CompensatorParams
from ._variables import (
    BLEND_VARS,
    DESIGN_VARS,
    GEOMETRY_VARS,
    apply_design,
    check_design,
    design_compensator,
    design_dict,
    design_vector,
)


@dataclasses.dataclass(frozen=True)
class DesignFile:
    """A design read from a file: the design vector ``x`` (order :data:`DESIGN_VARS`),
    the file it came from and the family its values give ("K(s)" or "blended")."""

    x: np.ndarray
    path: str

    @property
    def family(self):
        return "blended" if any(self.values[k] != 0.0 for k in BLEND_VARS) else "K(s)"

    @property
    def values(self):
        return design_dict(self.x)

    @property
    def da0_m(self):
        return self.values["da0_m"]

    def summary(self):
        """What every output echoes: the file, the family and every variable."""
        return {"file": self.path, "family": self.family, "x": self.values}

    def apply(self, model, comp=None):
        """(model with the design's mounts, the design's compensator in its family);
        ``comp`` (default the paper's) gives the saturations and anti-windup gains."""
        m, _ = apply_design(model, CompensatorParams() if comp is None else comp, self.x)
        return m, design_compensator(self.x, comp)

    def apply_compensator(self, comp=None):
        """The design's compensator in its family (:func:`design_compensator`)."""
        return design_compensator(self.x, comp)

    def moves_geometry(self):
        return any(self.values[k] != 0.0 for k in GEOMETRY_VARS)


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
            values = json.loads(text)["optimised"]["x"]
        except (json.JSONDecodeError, KeyError, TypeError) as e:
            raise ValueError(f"{where}: not a `motovg optimise` summary with optimised.x "
                             f"({type(e).__name__})") from None
    elif p.suffix.lower() == ".toml":
        try:
            values = tomllib.loads(text)["design"]
        except tomllib.TOMLDecodeError as e:
            raise ValueError(f"{where}: not valid TOML ({e})") from None
        except KeyError:
            raise ValueError(f"{where}: has no [design] table") from None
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
