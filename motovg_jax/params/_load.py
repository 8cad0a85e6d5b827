"""Loading, validating and overriding the parameter file (TOML, every value with unit and
provenance)."""

import math
import tomllib
from importlib import resources
from pathlib import Path

import jax.numpy as jnp
import numpy as np

from ._records import (
    BODY_NAMES,
    MF_NAMES,
    POINT_NAMES,
    AeroParams,
    Bodies,
    ForkParams,
    Geometry,
    JointParams,
    MotorcycleParams,
    Points,
    RearUnitParams,
    RigidBody,
    SteeringDamperParams,
    TyreParams,
    inertia_tensor,
)

KINDS = ("measured", "derived", "estimate")
#: Relative (1 sigma) uncertainty stated for each provenance kind: the single statement of
#: it, used to rank parameters by |d lambda / d p| x sigma (docs/parameters.md, "Audit").
KIND_RELATIVE_UNCERTAINTY = {"measured": 0.05, "derived": 0.10, "estimate": 0.30}

# constraint codes: "pos" > 0, "nonneg" >= 0, "any" finite, ("range", lo, hi) open interval
_SCHEMA: dict[str, tuple[str, object, tuple]] = {}


def _add(key, unit, constraint="any", shape=()):
    _SCHEMA[key] = (unit, constraint, shape)


for _p in POINT_NAMES:
    _add(f"points.{_p}", "m", "any", (2,))
_add("geometry.caster", "rad", ("range", 0.0, math.pi / 2))
_add("geometry.fork_offset", "m")
for _b in BODY_NAMES:
    _add(f"bodies.{_b}.mass", "kg", "pos")
    for _c in ("I_roll", "I_pitch", "I_yaw"):
        _add(f"bodies.{_b}.{_c}", "kg m^2", "pos")
    _add(f"bodies.{_b}.I_roll_yaw", "kg m^2")
    _add(f"bodies.{_b}.inertia_axes_tilt", "rad", ("range", -math.pi / 2, math.pi / 2))
_add("rear_unit.stiffness", "N/m", "pos")
_add("rear_unit.damping", "N s/m", "nonneg")
_add("rear_unit.free_length", "m", "pos")
_add("rear_unit.theta_bump", "rad", ("range", -math.pi / 2, math.pi / 2))
_add("rear_unit.theta_rebound", "rad", ("range", -math.pi / 2, math.pi / 2))
_add("fork.stiffness", "N/m", "pos")
_add("fork.preload", "N", "nonneg")
_add("fork.damping", "N s/m", "nonneg")
_add("steering_damper.damping", "N m s/rad", "nonneg")
for _j in ("twist", "lean"):
    _add(f"{_j}.stiffness", "N m/rad", "pos")
    _add(f"{_j}.damping", "N m s/rad", "nonneg")
_add("aero.drag_area", "m^2", "nonneg")
_add("aero.lift_area", "m^2")
_add("aero.pitch_area", "m^3")
_add("aero.air_density", "kg/m^3", "pos")
_add("environment.gravity", "m/s^2", "nonneg")
for _t in ("front", "rear"):
    _add(f"tyres.{_t}.rim_radius", "m", "pos")
    _add(f"tyres.{_t}.crown_radius", "m", "nonneg")
    _add(f"tyres.{_t}.radial_stiffness", "N/m", "pos")
    _add(f"tyres.{_t}.radial_damping", "N s/m", "nonneg")
    _add(f"tyres.{_t}.nominal_load", "N", "pos")
    _add(f"tyres.{_t}.relax_c1", "m/N")
    _add(f"tyres.{_t}.relax_c2", "s/N")
    _add(f"tyres.{_t}.relax_c3", "s^2/(N m)")
    _add(f"tyres.{_t}.rolling_c0", "1", "nonneg")
    _add(f"tyres.{_t}.rolling_c2", "s^2/m^2", "nonneg")
    for _m in MF_NAMES:
        _add(f"tyres.{_t}.mf.{_m}", "1")

PARAMETER_KEYS = tuple(_SCHEMA)


def parameter_schema() -> dict:
    """``{dotted key: (unit, constraint, shape)}`` of every value of the file; constraint
    ``"pos"`` (> 0), ``"nonneg"`` (>= 0), ``"any"`` (finite) or ``("range", lo, hi)``
    (the open interval)."""
    return dict(_SCHEMA)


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
    unknown = sorted(set(entries) - set(_SCHEMA))
    missing = sorted(set(_SCHEMA) - set(entries))
    if unknown:
        raise ParameterError(f"{path}: unknown parameter key(s) {unknown}")
    if missing:
        raise ParameterError(f"{path}: missing parameter key(s) {missing}")
    for key, e in entries.items():
        unit = _SCHEMA[key][0]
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
    unit, constraint, shape = _SCHEMA[key]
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
    unknown = sorted(set(values) - set(_SCHEMA))
    missing = sorted(set(_SCHEMA) - set(values))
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
    """``{dotted key: value}`` -> :class:`MotorcycleParams` without any check: traceable, so
    ``jax.grad``/``jax.jacfwd`` of a result w.r.t. the file's values (every key of
    :data:`PARAMETER_KEYS`, e.g. for :func:`motovg_jax.analysis.mode_sensitivities`) pass
    through it. Use :func:`build_parameters` for concrete, validated sets."""

    def f(key):
        return jnp.asarray(values[key], dtype=jnp.float64)

    bodies = {}
    for b in BODY_NAMES:
        tensor = inertia_tensor(*(f(f"bodies.{b}.{c}") for c in
                                  ("I_roll", "I_pitch", "I_yaw", "I_roll_yaw")))
        bodies[b] = RigidBody(mass_kg=f(f"bodies.{b}.mass"), inertia_kgm2=tensor,
                              inertia_axes_tilt_rad=f(f"bodies.{b}.inertia_axes_tilt"))

    def tyre(t):
        g = f"tyres.{t}."
        return TyreParams(
            rim_radius_m=f(g + "rim_radius"),
            crown_radius_m=f(g + "crown_radius"),
            radial_stiffness_N_per_m=f(g + "radial_stiffness"),
            radial_damping_Ns_per_m=f(g + "radial_damping"),
            nominal_load_N=f(g + "nominal_load"),
            relax_c1=f(g + "relax_c1"),
            relax_c2=f(g + "relax_c2"),
            relax_c3=f(g + "relax_c3"),
            rolling_c0=f(g + "rolling_c0"),
            rolling_c2=f(g + "rolling_c2"),
            mf={m: f(g + "mf." + m) for m in MF_NAMES},
        )

    return MotorcycleParams(
        points=Points(**{p: f(f"points.{p}") for p in POINT_NAMES}),
        bodies=Bodies(**bodies),
        geometry=Geometry(caster_rad=f("geometry.caster"), fork_offset_m=f("geometry.fork_offset")),
        rear_unit=RearUnitParams(
            stiffness_N_per_m=f("rear_unit.stiffness"),
            damping_Ns_per_m=f("rear_unit.damping"),
            free_length_m=f("rear_unit.free_length"),
            theta_bump_rad=f("rear_unit.theta_bump"),
            theta_rebound_rad=f("rear_unit.theta_rebound"),
        ),
        fork=ForkParams(
            stiffness_N_per_m=f("fork.stiffness"),
            preload_N=f("fork.preload"),
            damping_Ns_per_m=f("fork.damping"),
        ),
        steering_damper=SteeringDamperParams(damping_Nms_per_rad=f("steering_damper.damping")),
        twist=JointParams(f("twist.stiffness"), f("twist.damping")),
        lean=JointParams(f("lean.stiffness"), f("lean.damping")),
        aero=AeroParams(
            drag_area_m2=f("aero.drag_area"),
            lift_area_m2=f("aero.lift_area"),
            pitch_area_m3=f("aero.pitch_area"),
            air_density_kg_m3=f("aero.air_density"),
        ),
        front_tyre=tyre("front"),
        rear_tyre=tyre("rear"),
        gravity_m_s2=f("environment.gravity"),
    )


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
    """Inverse of :func:`build_parameters`: ``{dotted key: numpy value}``."""
    out = {}
    for p in POINT_NAMES:
        out[f"points.{p}"] = np.asarray(getattr(params.points, p))
    out["geometry.caster"] = np.asarray(params.geometry.caster_rad)
    out["geometry.fork_offset"] = np.asarray(params.geometry.fork_offset_m)
    for b in BODY_NAMES:
        body = getattr(params.bodies, b)
        t = np.asarray(body.inertia_kgm2)
        out[f"bodies.{b}.mass"] = np.asarray(body.mass_kg)
        out[f"bodies.{b}.I_roll"], out[f"bodies.{b}.I_pitch"] = t[0, 0], t[1, 1]
        out[f"bodies.{b}.I_yaw"], out[f"bodies.{b}.I_roll_yaw"] = t[2, 2], t[0, 2]
        out[f"bodies.{b}.inertia_axes_tilt"] = np.asarray(body.inertia_axes_tilt_rad)
    ru = params.rear_unit
    out.update({
        "rear_unit.stiffness": ru.stiffness_N_per_m, "rear_unit.damping": ru.damping_Ns_per_m,
        "rear_unit.free_length": ru.free_length_m, "rear_unit.theta_bump": ru.theta_bump_rad,
        "rear_unit.theta_rebound": ru.theta_rebound_rad,
        "fork.stiffness": params.fork.stiffness_N_per_m, "fork.preload": params.fork.preload_N,
        "fork.damping": params.fork.damping_Ns_per_m,
        "steering_damper.damping": params.steering_damper.damping_Nms_per_rad,
        "twist.stiffness": params.twist.stiffness_Nm_per_rad,
        "twist.damping": params.twist.damping_Nms_per_rad,
        "lean.stiffness": params.lean.stiffness_Nm_per_rad,
        "lean.damping": params.lean.damping_Nms_per_rad,
        "aero.drag_area": params.aero.drag_area_m2, "aero.lift_area": params.aero.lift_area_m2,
        "aero.pitch_area": params.aero.pitch_area_m3,
        "aero.air_density": params.aero.air_density_kg_m3,
        "environment.gravity": params.gravity_m_s2,
    })  # fmt: skip
    for t, tp in (("front", params.front_tyre), ("rear", params.rear_tyre)):
        g = f"tyres.{t}."
        out.update({
            g + "rim_radius": tp.rim_radius_m, g + "crown_radius": tp.crown_radius_m,
            g + "radial_stiffness": tp.radial_stiffness_N_per_m,
            g + "radial_damping": tp.radial_damping_Ns_per_m,
            g + "nominal_load": tp.nominal_load_N, g + "relax_c1": tp.relax_c1,
            g + "relax_c2": tp.relax_c2, g + "relax_c3": tp.relax_c3,
            g + "rolling_c0": tp.rolling_c0, g + "rolling_c2": tp.rolling_c2,
        })  # fmt: skip
        for m in MF_NAMES:
            out[g + "mf." + m] = tp.mf[m]
    return {k: np.asarray(x) for k, x in out.items()}


def _toml_value(x):
    if isinstance(x, str):  # a TOML basic string: escape ", \ and the control characters
        esc = {'"': '\\"', "\\": "\\\\"}
        return '"' + "".join(esc.get(c, f"\\u{ord(c):04x}" if ord(c) < 0x20 or ord(c) == 0x7F
                                      else c) for c in x) + '"'
    a = np.asarray(x, dtype=np.float64)
    if a.ndim:
        return "[" + ", ".join(repr(float(v)) for v in a.ravel()) + "]"
    return repr(float(a))  # shortest repr: reads back bit for bit


def save_parameters(params: MotorcycleParams, path, source="motovg", note=None,
                    provenance_from=None):
    """Write ``params`` as a parameter file that :func:`load_parameters` reads back bit for
    bit (atomically: ``motovg_jax._io``).

    Every key keeps the unit, source, kind and note of ``provenance_from`` (default: the
    shipped file); a value that differs from that file's is marked with ``source`` (a key
    of its ``[sources]`` table, default "motovg") and kind "estimate", with ``note`` (default
    "changed from <file>") — so a saved set never claims a measurement it does not hold."""
    from .._io import write_text

    entries, sources = read_parameter_file(provenance_from)
    if source not in sources:
        raise ParameterError(f"`source` must be a key of the [sources] table "
                             f"{sorted(sources)}, got {source!r}")
    base = build_parameters({k: e["value"] for k, e in entries.items()})
    old, new = parameter_values(base), parameter_values(params)
    src_file = Path(provenance_from) if provenance_from else default_parameter_file()
    lines = ["# Parameter file written by motovg_jax.params.save_parameters; format and",
             f"# provenance as in {src_file.name}.", "", "[sources]"]
    lines += [f"{k} = {_toml_value(v)}" for k, v in sources.items()]
    lines.append("")
    tables = {}
    for key in PARAMETER_KEYS:  # one [table] header per table (TOML defines each once)
        tables.setdefault(key.rpartition(".")[0], []).append(key)
    for head, keys in tables.items():
        lines += ["", f"[{head}]"]
        lines += [_entry_line(key, entries, old, new, source, note, src_file) for key in keys]
    write_text(path, "\n".join(lines) + "\n")
    return Path(path)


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
            ``{"rear_unit.stiffness": 60000.0, "points.p21": [0.445, 0.178]}``.

    Raises:
        ParameterError: (a ``ValueError``) naming the key, the value and what is allowed.
    """
    entries, _ = read_parameter_file(path)
    values = {k: e["value"] for k, e in entries.items()}
    if overrides:
        unknown = sorted(set(overrides) - set(_SCHEMA))
        if unknown:
            raise ParameterError(f"`overrides`: unknown parameter key(s) {unknown}")
        values.update(overrides)
    return build_parameters(values)


def parse_assignments(assignments) -> dict:
    """``["KEY=VALUE", ...]`` (the CLI's repeatable ``--set``) -> ``{dotted key: value}``.

    ``KEY`` is a dotted key of the parameter file (:data:`PARAMETER_KEYS`, e.g.
    ``twist.stiffness`` or ``tyres.front.mf.pKy1``); ``VALUE`` a number in the key's unit,
    or ``X,Z`` (m) for a point. Raises :class:`ParameterError` naming the key for an
    unknown key, a value that is not numeric or has the wrong number of components.
    """
    out = {}
    for a in assignments or ():
        key, sep, text = str(a).partition("=")
        key, text = key.strip(), text.strip()
        if not sep or not key:
            raise ParameterError(f"`--set {a}`: expected KEY=VALUE, e.g. twist.stiffness=1e5")
        if key not in _SCHEMA:
            close = [k for k in _SCHEMA if k.endswith("." + key.rsplit(".", 1)[-1])]
            hint = f"; did you mean {close[0]!r}?" if close else " (see PARAMETER_KEYS)"
            raise ParameterError(f"`--set {a}`: unknown parameter key {key!r}{hint}")
        unit, _, shape = _SCHEMA[key]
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
    unknown = sorted(set(overrides) - set(_SCHEMA))
    if unknown:
        raise ParameterError(f"`overrides`: unknown parameter key(s) {unknown}")
    values = parameter_values(params)
    values.update(overrides)
    return build_parameters(values)


_DEFAULT = None


def default_parameters() -> MotorcycleParams:
    """The shipped GSX-R1000 set (cached after the first load)."""
    global _DEFAULT
    if _DEFAULT is None:
        _DEFAULT = load_parameters()
    return _DEFAULT


def parameter_provenance(path=None) -> dict:
    """``{dotted key: {value, unit, source, kind, note, citation}}`` for a parameter file."""
    entries, sources = read_parameter_file(path)
    return {k: {**e, "citation": sources[e["source"]]} for k, e in entries.items()}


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
    unknown = sorted(set(out) - set(_SCHEMA))
    if unknown:
        raise ParameterError(f"calibration file {path}: unknown parameter key(s) {unknown}")
    for k, e in out.items():
        if not isinstance(e, dict) or "value" not in e:
            raise ParameterError(f"calibration file {path}: entry {k!r} has no `value`")
        if "unit" in e and e["unit"] != _SCHEMA[k][0]:
            raise ParameterError(f"calibration file {path}: entry {k!r} has unit "
                                 f"{e['unit']!r}, the parameter's unit is {_SCHEMA[k][0]!r}")
        _check_value(k, e["value"])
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
