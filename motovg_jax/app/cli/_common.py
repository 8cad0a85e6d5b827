"""What the subcommands share: the one way of choosing the parameter set and building the
model, the options that select them, the input checks, and the one output function."""


from pathlib import Path


def model_from_args(args):
    """SEL model from ``--params`` (as is) or the calibrated shipped set (default) or the
    uncalibrated shipped set (``--no-calibration``), then every ``--set KEY=VALUE``, on the
    actuator path of ``--actuator-path``.

    Returns ``(model, description)``; the description names the set and the overrides
    (every output records it, and the model's ``actuator_path`` beside it)."""
    from ...models import SELModel

    path = actuator_path_from_args(args)
    params, src = params_from_args(args)
    model = SELModel(params, actuator_path=path)
    d = getattr(args, "design", None)
    if d is not None and d.moves_geometry():  # the design's p13 / p21 mounts
        model = d.apply(model)[0]
    return model, src


#: the actuator offset of a command run without ``--da0`` or a design file, m
DEFAULT_DA0_M = 0.015


def resolve_design(args):
    """Read ``--compensator FILE`` (``args.design``: a
    :class:`~motovg_jax.design.DesignFile`, or None) and settle ``--da0``: the design's
    offset, or 0.015 m without a design; a ``--da0`` that differs from the design's is a
    usage error (one-line, naming both)."""
    if not hasattr(args, "compensator"):
        return
    args.design = None
    if args.compensator is not None:
        from ...design import read_design_file

        args.design = read_design_file(args.compensator)
        if args.design.scheduled:
            _resolve_scheduled(args)
            return
        da0 = args.design.da0_m
        if args.da0 is not None and abs(args.da0 - da0) > 1e-12:
            raise ValueError(f"`--da0` {args.da0!r} m differs from the design's da0_m "
                             f"{da0!r} m in `--compensator` {args.compensator}: leave "
                             "`--da0` out")
        args.da0 = da0
    elif args.da0 is None:
        args.da0 = DEFAULT_DA0_M


#: the commands a scheduled design file runs in (the others ask for one offset, gain or
#: loop for the whole run)
SCHEDULED_COMMANDS = ("trim", "modes", "sweep", "force", "simulate", "sensitivity")


def _resolve_scheduled(args):
    """A scheduled design: its offset at the command's operating point (``--da0`` not
    allowed), the fused route (its offset moves the trim point by point, which the kernel
    route does not take)."""
    import numpy as np

    cmd = getattr(args, "command", None)
    if cmd not in SCHEDULED_COMMANDS:
        raise ValueError(f"`--compensator` {args.compensator}: a scheduled design runs in "
                         f"{', '.join(SCHEDULED_COMMANDS)}; `{cmd}` needs one offset, gain "
                         "or loop for the whole run")
    if args.da0 is not None:
        raise ValueError(f"`--da0`: a scheduled design (`--compensator` {args.compensator}) "
                         "sets its own offset at every speed and roll: leave `--da0` out")
    if getattr(args, "speed", None) is not None:
        args.da0 = args.design.offset_at(args.speed, float(np.deg2rad(args.roll)))
    else:  # a sweep: every point at its own offset (the argument is not used)
        args.da0 = args.design.offset_at(47.5, float(np.deg2rad(30.0)))
    if getattr(args, "route", None) == "kernel":
        args.route = "fused"


def compensator_from_args(args):
    """The compensator a command runs: the design file's (in its family) or the paper's
    K(s) at ``--da0``."""
    from ...control import CompensatorParams

    d = getattr(args, "design", None)
    return CompensatorParams(da0_m=args.da0) if d is None else d.apply_compensator()


def actuator_path_from_args(args):
    """``--actuator-path`` checked (a one-line error naming the allowed paths), or the
    models' default when it is not given."""
    from ...forces import ACTUATOR_PATHS
    from ...models import DEFAULT_ACTUATOR_PATH

    path = getattr(args, "actuator_path", None)
    if path is None:
        return DEFAULT_ACTUATOR_PATH
    if path not in ACTUATOR_PATHS:
        raise ValueError(f"`--actuator-path` must be one of {sorted(ACTUATOR_PATHS)}, got "
                         f"{path!r}")
    return path


def add_actuator_path_option(p):
    """``--actuator-path {unit,spring}`` (docs/compensator.md, "The actuator path")."""
    from ...models import DEFAULT_ACTUATOR_PATH

    p.add_argument("--actuator-path", default=None, metavar="{unit,spring}",
                   help="how the actuator acts on the rear unit: 'unit' (eq 7 as written: "
                        "it moves the whole spring/damper unit, the damper sees its rate) "
                        "or 'spring' (it moves the spring's seat only; the damper sees the "
                        f"swing arm alone); default {DEFAULT_ACTUATOR_PATH!r} "
                        "(docs/compensator.md)")


def params_from_args(args):
    """The parameter set the CLI flags select (see :func:`model_from_args`)."""
    from ...params import (
        calibrated_parameters,
        default_parameters,
        load_parameters,
        parameter_set_description,
        parse_assignments,
        replace_values,
    )

    sets = parse_assignments(getattr(args, "set", None))
    if getattr(args, "params", None):
        params, src = load_parameters(args.params), f"parameter file {args.params}"
    elif getattr(args, "no_calibration", False):
        params, src = default_parameters(), "shipped set, uncalibrated"
    else:
        params, src = calibrated_parameters(), parameter_set_description()
    if sets:
        params = replace_values(params, sets)
        src += " with --set " + ", ".join(f"{k}={v}" for k, v in sets.items())
    return params, src


def add_set_option(p):
    """The repeatable ``--set KEY=VALUE`` option of every analysis subcommand."""
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override a parameter by its dotted key in the parameter file, "
                        "e.g. --set twist.stiffness=1e5 --set points.p13=0.49,0.49, or one "
                        "coordinate of a point as the tables print it, --set "
                        "points.p6[x]=1.41 (repeatable; applied after --params / the "
                        "calibration)")


def check_speed_roll(speed, roll_deg, da0=None):
    """The supported operating range (``motovg_jax._limits``, the same bounds as the API)."""
    from ..._limits import DA0_MAX_M, check_range, check_roll_deg, check_speed

    check_speed(speed, "--speed")
    check_roll_deg(roll_deg, "--roll")
    if da0 is not None:
        check_range("--da0", da0, -DA0_MAX_M, DA0_MAX_M, "m", lo_open=True,
                    hi_open=True)  # inside the actuator's travel (the saturation's interior)


def check_out(args, kind="dir"):
    """Fail before any computation when ``--out`` (a folder, or with ``kind="file"`` a
    file) cannot be written (creates nothing)."""
    from ..io import check_writable

    if getattr(args, "out", None) is not None:
        check_writable(args.out, "--out", kind)


def check_reason(err):
    """The message of an ``equinox`` runtime check, without the stack it carries."""
    lines = [ln.strip() for ln in str(err).splitlines() if ln.strip()]
    last = lines[-1] if lines else type(err).__name__
    return last.split("EquinoxRuntimeError: ", 1)[-1]


def emit(args, obj, text):
    from ..io import dumps

    d = getattr(args, "design", None)
    if d is not None and isinstance(obj, dict):  # every output names the design it ran
        obj = {**obj, "design": d.summary()}
        text = (f"{text}\ndesign: {d.path} ({d.family}: "
                + ", ".join(f"{k}={v:g}" for k, v in d.values.items()) + ")")
    print(dumps(obj) if args.json else text)  # strict JSON: a non-finite number is null


def enable_compilation_cache():
    """Persistent XLA compilation cache: ``$MOTOVG_CACHE_DIR`` or ``~/.cache/motovg_jax/xla``."""
    from ..._cache import enable_compilation_cache

    enable_compilation_cache()


def add_route_option(p, default):
    """``--route``: how the trims, linearisations and eigenvalues of the command's speed
    line(s) are computed (``analysis.sweep_grid``'s ``route``; the same numbers)."""
    p.add_argument("--route", choices=("kernel", "fused"), default=default,
                   help="kernel: one small compiled point kernel, Newton on the host (the "
                        "faster first run); fused: the grid's one program (the faster "
                        f"warm run); default {default} (docs/analysis.md)")


def add_model_options(p, speed=True, da0=True, design=True):
    """The options every subcommand that builds the model shares: the operating point
    (``speed``), the actuator offset (``da0``), the design file (``design``:
    ``--compensator FILE``, :func:`resolve_design`), the parameter set (one way of choosing
    it: :func:`params_from_args`), ``--set``, ``--actuator-path`` and ``--json``."""
    if speed:
        p.add_argument("--speed", type=float, required=True, help="forward speed, m/s")
        p.add_argument("--roll", type=float, default=0.0, help="roll angle, deg")
    if da0:
        p.add_argument("--da0", type=float, default=None,
                       help=f"actuator offset, m (default {DEFAULT_DA0_M:g}, or the design's "
                            "with --compensator)")
    if design:
        p.add_argument("--compensator", type=Path, default=None, metavar="FILE",
                       help="a design to run instead of the paper's K(s): the "
                            "*_summary.json of `motovg optimise` or a TOML file with a "
                            "[design] table (docs/design.md, \"Design files\"); sets the "
                            "compensator, its offset da0 and the p13 / p21 mounts")
    p.add_argument("--params", type=Path, default=None, help="parameter TOML file")
    p.add_argument("--no-calibration", action="store_true",
                   help="the reconstructed set as shipped: without the calibrated free "
                        "length and the identified values")
    add_set_option(p)
    add_actuator_path_option(p)
    p.add_argument("--json", action="store_true")

