"""Loading, validating and overriding the parameter file (TOML, every value with unit and
provenance)."""

import copy
import functools
import hashlib
import tomllib
from importlib import resources
from pathlib import Path

import jax.numpy as jnp
import numpy as np

from ._records import BODY_NAMES, MotorcycleParams, inertia_tensor
from ._schema import (
    PARAMETER_KEYS,
    SCHEMA,
    apply_values,
    assemble,
    key_hint,
    split_key,
    unknown_keys,
    values_of,
)

KINDS = ("measured", "derived", "estimate")
#: Relative (1 sigma) uncertainty stated for each provenance kind: the single statement of
#: it, used to rank parameters by |d lambda / d p| x sigma (docs/parameters.md, "Audit").
KIND_RELATIVE_UNCERTAINTY = {"measured": 0.05, "derived": 0.10, "estimate": 0.30}

def parameter_schema() -> dict:
    """``{dotted key: (unit, constraint, shape)}`` of every value of the file (the schema,
    :data:`SCHEMA`, without the fields); constraint ``"pos"`` (> 0), ``"nonneg"`` (>= 0),
    ``"any"`` (finite) or ``("range", lo, hi)`` (the open interval)."""
    return {k: (s.unit, s.constraint, s.shape) for k, s in SCHEMA.items()}


class ParameterError(ValueError):
    """A parameter file or override is invalid; the message names the key and the rule."""


def default_parameter_file() -> Path:
    """Path of the shipped GSX-R1000 parameter file."""
    return Path(str(resources.files("motovg_jax.params") / "data" / "gsxr1000.toml"))


def _flatten_file(tree, prefix=""):
    """Yield (dotted key, entry table) for every value entry of a parsed TOML tree."""
    for k, v in tree.items():
        key = f"{prefix}{k}"
        if isinstance(v, dict) and "value" in v:
            yield key, v
        elif isinstance(v, dict):
            yield from _flatten_file(v, key + ".")
        else:
            raise ParameterError(
                f"parameter {key!r}: expected a table {{ value, unit, source, kind }}, got {v!r}"
            )


def _read_toml(path, what):
    """The parsed TOML at ``path``, or a one-line :class:`ParameterError` for a file that
    cannot be read or does not parse."""
    try:
        with open(path, "rb") as fh:
            return tomllib.load(fh)
    except OSError as e:
        raise ParameterError(f"{what} {path}: cannot be read ({e.strerror or e})") from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as e:
        raise ParameterError(f"{what} {path}: not valid TOML ({e})") from None


def read_parameter_file(path=None) -> tuple[dict, dict]:
    """Parse and check a parameter file.

    Returns ``(entries, sources)``: ``entries`` maps every dotted key to its table
    ``{value, unit, source, kind[, note]}``; ``sources`` maps source keys to citations.

    Raises:
        ParameterError: unknown or missing keys, wrong units, unknown source or kind.
    """
    path = Path(path) if path is not None else default_parameter_file()
    raw = _read_toml(path, "parameter file")
    raw.pop("meta", None)
    sources = raw.pop("sources", {})
    entries = dict(_flatten_file(raw))
    unknown = sorted(set(entries) - set(SCHEMA))
    missing = sorted(set(SCHEMA) - set(entries))
    if unknown:
        raise ParameterError(f"{path}: unknown parameter key(s) {unknown}")
    if missing:
        raise ParameterError(f"{path}: missing parameter key(s) {missing}")
    for key, e in entries.items():
        unit = SCHEMA[key].unit
        if e.get("unit") != unit:
            raise ParameterError(
                f"parameter {key!r}: unit must be {unit!r}, got {e.get('unit')!r}"
            )
        if e.get("kind") not in KINDS:
            raise ParameterError(
                f"parameter {key!r}: kind must be one of {KINDS}, got {e.get('kind')!r}"
            )
        if e.get("source") not in sources:
            raise ParameterError(
                f"parameter {key!r}: source {e.get('source')!r} is not in [sources] "
                f"(known: {sorted(sources)})"
            )
    return entries, sources


def _check_value(key, value):
    spec = SCHEMA[key]
    unit, constraint, shape = spec.unit, spec.constraint, spec.shape
    try:
        if isinstance(value, (str, bytes, bool)) or (
                isinstance(value, (list, tuple)) and any(isinstance(x, (str, bytes, bool))
                                                         for x in value)):
            raise TypeError
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise ParameterError(f"parameter {key!r}: value must be a number"
                             f"{' or a list of ' + str(shape[0]) + ' numbers' if shape else ''}"
                             f" ({unit}), got {value!r}") from None
    if arr.shape != shape:
        raise ParameterError(f"parameter {key!r}: expected shape {shape}, got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ParameterError(f"parameter {key!r} = {value!r} {unit}: must be finite")
    if constraint == "pos" and not np.all(arr > 0):
        raise ParameterError(f"parameter {key!r} = {value!r} {unit}: must be > 0")
    if constraint == "nonneg" and not np.all(arr >= 0):
        raise ParameterError(f"parameter {key!r} = {value!r} {unit}: must be >= 0")
    if isinstance(constraint, tuple):
        _, lo, hi = constraint
        if not (lo < float(arr) < hi):
            raise ParameterError(
                f"parameter {key!r} = {value!r} {unit}: must lie in ({lo:.6g}, {hi:.6g})"
            )
    return arr


def build_parameters(values: dict) -> MotorcycleParams:
    """Build and validate :class:`MotorcycleParams` from ``{dotted key: value}``.

    Every key of the schema must be present. Raises :class:`ParameterError` naming the key
    for a missing/unknown key, a non-finite value, a non-positive mass/stiffness, an
    inertia tensor that is not positive definite, or linkage points that cannot assemble
    over the swing-arm travel.
    """
    unknown = sorted(set(values) - set(SCHEMA))
    missing = sorted(set(SCHEMA) - set(values))
    if unknown:
        raise ParameterError(f"unknown parameter key(s) {unknown}; allowed: see PARAMETER_KEYS")
    if missing:
        raise ParameterError(f"missing parameter key(s) {missing}")
    v = {k: _check_value(k, x) for k, x in values.items()}
    for b in BODY_NAMES:
        tensor = inertia_tensor(*(v[f"bodies.{b}.{c}"] for c in
                                  ("I_roll", "I_pitch", "I_yaw", "I_roll_yaw")))
        eig = np.linalg.eigvalsh(np.asarray(tensor))
        if not eig.min() > 0:
            raise ParameterError(
                f"parameter 'bodies.{b}.I_*': inertia tensor is not positive definite "
                f"(eigenvalues {np.round(eig, 6).tolist()} kg m^2); check I_roll_yaw "
                f"= {float(v[f'bodies.{b}.I_roll_yaw'])}"
            )
    if not float(v["rear_unit.theta_bump"]) < float(v["rear_unit.theta_rebound"]):
        raise ParameterError(
            "parameters 'rear_unit.theta_bump' < 'rear_unit.theta_rebound' required, got "
            f"{float(v['rear_unit.theta_bump'])} and {float(v['rear_unit.theta_rebound'])}"
        )
    params = assemble_parameters(v)
    _check_linkage(params)
    return params


def assemble_parameters(values: dict) -> MotorcycleParams:
    """``{dotted key: value}`` -> :class:`MotorcycleParams` without any check (each value
    to its schema field, :func:`motovg_jax.params.assemble`): traceable, so
    ``jax.grad``/``jax.jacfwd`` of a result w.r.t. the file's values (every key of
    :data:`PARAMETER_KEYS`, e.g. for :func:`motovg_jax.analysis.mode_sensitivities`) pass
    through it. Use :func:`build_parameters` for concrete, validated sets."""
    return assemble(values)


def _check_linkage(params: MotorcycleParams):
    from ..geometry import LinkagePoints, linkage_assembly_margin

    lp = LinkagePoints.from_params(params)
    names = {"p7": lp.p7, "p11": lp.p11, "p13": lp.p13, "p19": lp.p19, "p20": lp.p20,
             "p21": lp.p21, "p22": lp.p22}
    links = {"p19-p20 (rocker)": ("p19", "p20"), "p20-p22 (connecting link)": ("p20", "p22"),
             "p11-p22 (swing arm)": ("p11", "p22"), "p19-p21 (rocker)": ("p19", "p21"),
             "p13-p21 (spring unit)": ("p13", "p21"), "p11-p7 (swing arm)": ("p11", "p7")}
    for what, (a, b) in links.items():
        length = float(np.linalg.norm(np.asarray(names[a]) - np.asarray(names[b])))
        if length < 1e-3:
            raise ParameterError(
                f"parameters 'points.{a}', 'points.{b}': linkage cannot assemble, link {what} "
                f"has length {length:.3g} m (< 1 mm)"
            )
    theta = np.linspace(float(params.rear_unit.theta_bump_rad),
                        float(params.rear_unit.theta_rebound_rad), 41)
    margin = np.asarray(linkage_assembly_margin(lp, jnp.asarray(theta)))
    if not margin.min() > 0:
        bad = theta[np.argmin(margin)]
        raise ParameterError(
            "parameters 'points.p11', 'points.p19', 'points.p20', 'points.p22': the rear "
            f"four-bar linkage cannot assemble at swing-arm angle theta = {bad:.4f} rad inside "
            f"the travel [{theta[0]:.4f}, {theta[-1]:.4f}] rad (circle-intersection margin "
            f"{margin.min():.3g} m^2)"
        )


def parameter_values(params: MotorcycleParams) -> dict:
    """Inverse of :func:`build_parameters`: ``{dotted key: numpy value}`` (each value read
    from its schema field)."""
    return values_of(params)


def _toml_value(x):
    if isinstance(x, str):  # a TOML basic string: escape ", \ and the control characters
        esc = {'"': '\\"', "\\": "\\\\"}
        return '"' + "".join(esc.get(c, f"\\u{ord(c):04x}" if ord(c) < 0x20 or ord(c) == 0x7F
                                      else c) for c in x) + '"'
    a = np.asarray(x, dtype=np.float64)
    if a.ndim:
        return "[" + ", ".join(repr(float(v)) for v in a.ravel()) + "]"
    return repr(float(a))  # shortest repr: reads back bit for bit


def parameters_toml(params: MotorcycleParams, source="motovg", note=None,
                    provenance_from=None):
    """The text of a parameter file for ``params`` that :func:`load_parameters` reads back
    bit for bit (``motovg_jax.app.save_parameters`` writes it).

    Every key keeps the unit, source, kind and note of ``provenance_from`` (default: the
    shipped file); a value that differs from that file's is marked with ``source`` (a key
    of its ``[sources]`` table, default "motovg") and kind "estimate", with ``note`` (default
    "changed from <file>") — so a saved set never claims a measurement it does not hold."""
    entries, sources = read_parameter_file(provenance_from)
    if source not in sources:
        raise ParameterError(f"`source` must be a key of the [sources] table "
                             f"{sorted(sources)}, got {source!r}")
    base = build_parameters({k: e["value"] for k, e in entries.items()})
    old, new = parameter_values(base), parameter_values(params)
    src_file = Path(provenance_from) if provenance_from else default_parameter_file()
    lines = ["# Parameter file written by motovg_jax.app.save_parameters; format and",
             f"# provenance as in {src_file.name}.", "", "[sources]"]
    lines += [f"{k} = {_toml_value(v)}" for k, v in sources.items()]
    lines.append("")
    tables = {}
    for key in PARAMETER_KEYS:  # one [table] header per table (TOML defines each once)
        tables.setdefault(key.rpartition(".")[0], []).append(key)
    for head, keys in tables.items():
        lines += ["", f"[{head}]"]
        lines += [_entry_line(key, entries, old, new, source, note, src_file) for key in keys]
    return "\n".join(lines) + "\n"


def _entry_line(key, entries, old, new, source, note, src_file):
    e = dict(entries[key])
    if not np.array_equal(np.asarray(new[key]), np.asarray(old[key])):
        e.update(source=source, kind="estimate",
                 note=note or f"changed from {src_file.name} (value {_toml_value(old[key])})")
    cells = [f"value = {_toml_value(new[key])}"] + [
        f"{f} = {_toml_value(e[f])}" for f in ("unit", "source", "kind", "note") if f in e]
    return f"{key.rpartition('.')[2]} = {{ {', '.join(cells)} }}"


def load_parameters(path=None, overrides: dict | None = None) -> MotorcycleParams:
    """Load a parameter file (default: the shipped GSX-R1000 set) into a validated pytree.

    Args:
        path: a TOML file in the format of ``motovg_jax/params/data/gsxr1000.toml``.
        overrides: ``{dotted key: value}`` applied after reading, e.g.
            ``{"rear_unit.stiffness": 60000.0, "points.p21": [0.445, 0.178]}``; a key
            may name one coordinate of a point (``"points.p6[x]": 1.41``,
            :data:`~motovg_jax.params.SCALAR_KEYS`).

    Raises:
        ParameterError: (a ``ValueError``) naming the key, the value and what is allowed.
    """
    entries, _ = read_parameter_file(path)
    values = {k: e["value"] for k, e in entries.items()}
    if overrides:
        _check_override_keys(overrides)
        values = apply_values(values, overrides)
    return build_parameters(values)


def _check_override_keys(overrides, what="`overrides`"):
    unknown = unknown_keys(overrides)
    if unknown:
        hint = key_hint(unknown[0])
        hint = f"; did you mean {hint!r}?" if hint else ""
        raise ParameterError(f"{what}: unknown parameter key(s) {unknown}{hint} (keys: "
                             "PARAMETER_KEYS; a point's coordinate as points.pN[x] or [z])")


def parse_assignments(assignments) -> dict:
    """``["KEY=VALUE", ...]`` (the CLI's repeatable ``--set``) -> ``{dotted key: value}``.

    ``KEY`` is a dotted key of the parameter file (:data:`PARAMETER_KEYS`, e.g.
    ``twist.stiffness`` or ``tyres.front.mf.pKy1``) or one coordinate of a point
    (``points.p6[x]``; every key of :data:`SCALAR_KEYS`, the syntax the sensitivity and
    uncertainty tables print); ``VALUE`` a number in the key's unit, or ``X,Z`` (m) for a
    whole point. Raises :class:`ParameterError` naming the key for an
    unknown key, a value that is not numeric or has the wrong number of components.
    """
    out = {}
    for a in assignments or ():
        key, sep, text = str(a).partition("=")
        key, text = key.strip(), text.strip()
        if not sep or not key:
            raise ParameterError(f"`--set {a}`: expected KEY=VALUE, e.g. twist.stiffness=1e5")
        if split_key(key) is None:
            close = key_hint(key)
            hint = (f"; did you mean {close!r}?" if close else
                    " (see PARAMETER_KEYS; a point's coordinate as points.pN[x] or [z])")
            raise ParameterError(f"`--set {a}`: unknown parameter key {key!r}{hint}")
        base, comp = split_key(key)
        unit = SCHEMA[base].unit
        shape = SCHEMA[base].shape if comp is None else ()
        parts = [t for t in text.strip("[]()").replace(" ", ",").split(",") if t]
        try:
            nums = [float(t) for t in parts]
        except ValueError:
            nums = None
        want = int(np.prod(shape)) if shape else 1
        if nums is None or len(nums) != want:
            form = "X,Z (two numbers, m)" if shape else f"one number ({unit})"
            raise ParameterError(f"`--set {a}`: value for {key!r} must be {form}, got {text!r}")
        out[key] = nums if shape else nums[0]
    return out


def replace_values(params: MotorcycleParams, overrides: dict) -> MotorcycleParams:
    """Return a validated copy of ``params`` with ``{dotted key: value}`` replaced.

    Concrete values only (it validates); to put traced values into a parameter set under
    ``jit``/``grad``, use ``equinox.tree_at`` on the pytree directly.
    """
    _check_override_keys(overrides)
    return build_parameters(apply_values(parameter_values(params), overrides))


_DEFAULT = None


def default_parameters() -> MotorcycleParams:
    """The shipped GSX-R1000 set (cached after the first load)."""
    global _DEFAULT
    if _DEFAULT is None:
        _DEFAULT = load_parameters()
    return _DEFAULT


@functools.lru_cache(maxsize=8)
def _provenance(path_text, digest):
    entries, sources = read_parameter_file(path_text)
    return {k: {**e, "citation": sources[e["source"]]} for k, e in entries.items()}


def parameter_provenance(path=None) -> dict:
    """``{dotted key: {value, unit, source, kind, note, citation}}`` for a parameter file.

    The parsed file is kept per path and SHA-256 of its bytes: a file changed on disk is
    parsed again. Each call returns a fresh copy."""
    path = Path(path) if path is not None else default_parameter_file()
    try:
        data = path.read_bytes()
    except OSError:
        read_parameter_file(path)  # raises the one-line error for a file that cannot be read
        raise
    got = _provenance(str(path.resolve()), hashlib.sha256(data).hexdigest())
    return copy.deepcopy(got)


def calibration_file():
    """The shipped calibration file (``data/gsxr1000_calibrated.toml``)."""
    return Path(__file__).parent / "data" / "gsxr1000_calibrated.toml"


def read_calibration(path=None) -> dict:
    """``{dotted key: {value, unit, protocol, fitted_to, held_out, ...}}`` of a calibration
    file: values fitted by a study script, kept apart from the measured parameter set."""
    path = calibration_file() if path is None else Path(path)
    raw = _read_toml(path, "calibration file")
    out = raw.get("calibrated")
    if not isinstance(out, dict) or not out:
        raise ParameterError(f"calibration file {path}: no [calibrated] table of entries "
                             "(expected [calibrated.\"<dotted key>\"] tables with value, unit)")
    _check_override_keys(out, f"calibration file {path}")
    for k, e in out.items():
        if not isinstance(e, dict) or "value" not in e:
            raise ParameterError(f"calibration file {path}: entry {k!r} has no `value`")
        base, comp = split_key(k)
        if "unit" in e and e["unit"] != SCHEMA[base].unit:
            raise ParameterError(f"calibration file {path}: entry {k!r} has unit "
                                 f"{e['unit']!r}, the parameter's unit is {SCHEMA[base].unit!r}")
        if comp is None:
            _check_value(k, e["value"])
        else:
            _check_value(base, [e["value"]] * 2)
    return out


def identification_file():
    """The shipped identification file (``data/gsxr1000_identified.toml``, written by
    studies/identify_parameters.py; absent until the identification has been run)."""
    return Path(__file__).parent / "data" / "gsxr1000_identified.toml"


_CALIBRATED = {}


def calibrated_parameters(params=None, path=None, identified=True) -> MotorcycleParams:
    """The default analysis set: ``params`` (default: the shipped reconstructed set) with
    the fitted values applied — the calibration file (by default the rear-unit free length
    fitted to theta = 0.0794 rad at the full trim at 75 m/s, 15 deg, da = 15 mm:
    studies/calibrate_free_length.py) and then, with ``identified`` and when the file
    exists, the identification file (the unknown estimates fitted to the paper's nominal
    75 m/s modes, with the free length re-fitted jointly: studies/identify_parameters.py,
    docs/parameters.md "Identification"); not with a calibration file of your own
    (``path``). With ``params`` given, the fitted values replace those of ``params``.
    :func:`parameter_set_description` says which."""
    key = (identified,)
    if params is None and path is None and key in _CALIBRATED:
        return _CALIBRATED[key]
    base = default_parameters() if params is None else params
    values = {k: e["value"] for k, e in read_calibration(path).items()}
    # the identification (which re-fits the free length jointly) belongs to the shipped
    # calibration: with a calibration file of your own it is not applied
    if identified and path is None and identification_file().exists():
        values.update({k: e["value"] for k, e in read_calibration(identification_file()).items()})
    out = replace_values(base, values)
    if params is None and path is None:
        _CALIBRATED[key] = out
    return out


def parameter_set_description(identified=True) -> str:
    """Which files make up :func:`calibrated_parameters` (every output records it)."""
    parts = ["gsxr1000.toml (reconstructed)", "gsxr1000_calibrated.toml"]
    if identified and identification_file().exists():
        parts.append("gsxr1000_identified.toml")
    return " + ".join(parts)
