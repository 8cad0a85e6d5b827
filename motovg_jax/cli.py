"""The ``motovg`` command.

Subcommands that compute something accept ``--json`` and then print exactly one JSON
object on stdout, with units in the keys.
"""

import argparse
import json
import sys
from pathlib import Path


def _enable_compilation_cache():
    """Persistent XLA compilation cache: ``$MOTOVG_CACHE_DIR`` or ``~/.cache/motovg_jax/xla``."""
    from ._cache import enable_compilation_cache

    enable_compilation_cache()


def _emit(args, obj: dict, text: str):
    if args.json:
        from ._io import dumps

        print(dumps(obj))  # strict JSON: a non-finite number is null
    else:
        print(text)


def _sets(args):
    from .params import parse_assignments

    return parse_assignments(args.set)


def _params(args):
    from . import load_parameters, replace_values
    from .params import parse_assignments

    params = load_parameters(args.params) if args.params else load_parameters()
    sets = parse_assignments(args.set)
    return replace_values(params, sets) if sets else params


def cmd_linkage(args):
    from . import calibrate_rear_free_length
    from ._limits import check_finite
    from .forces import rear_suspension
    from .geometry import linkage_closure_residual, swingarm_angle_nominal

    for name in ("theta", "da", "theta_dot", "da_dot"):
        check_finite("--" + name.replace("_", "-"), getattr(args, name))
    from ._cli_analysis import actuator_path_from_args
    from .forces import damper_coupling_of

    path = actuator_path_from_args(args)
    params = _params(args)
    free_source = "parameter file"
    if not args.no_calibration:
        params, _ = calibrate_rear_free_length(params)
        free_source = "static planar calibration (theta=0.0794 rad, da=15 mm, 15 deg roll)"
    st = rear_suspension(params, args.theta, args.da, args.theta_dot, args.da_dot,
                         damper_coupling_of(path))
    out = {
        "actuator_path": path,
        "theta_rad": args.theta,
        "da_m": args.da,
        "theta_dot_rad_s": args.theta_dot,
        "da_dot_m_s": args.da_dot,
        "l0_m": float(st.l0_m),
        "l_m": float(st.l_m),
        "dl0_dtheta_m_per_rad": float(st.dl0_dtheta_m_per_rad),
        "dl_dtheta_m_per_rad": float(st.dl_dtheta_m_per_rad),
        "dl_dda": float(st.dl_dda),
        "spring_force_N": float(st.spring_force_N),
        "damper_force_N": float(st.damper_force_N),
        "damper_rate_m_s": float(st.damper_rate_m_s),
        "actuator_force_N": float(st.actuator_force_N),
        "moment_Nm": float(st.moment_Nm),
        "actuator_power_W": float(st.actuator_power_W),
        "free_length_m": float(params.rear_unit.free_length_m),
        "free_length_source": free_source,
        "parameter_overrides": {k: v for k, v in _sets(args).items()},
        "theta_nominal_rad": float(swingarm_angle_nominal(params)),
        "closure_residual_m": float(linkage_closure_residual(params, args.theta)),
    }
    text = "\n".join(f"{k:24s} {v}" for k, v in out.items())
    _emit(args, out, text)


def cmd_compensator(args):
    import jax.numpy as jnp
    import numpy as np

    from ._limits import (
        DA0_MAX_M,
        FREQ_MAX_RAD_S,
        OMEGA_MAX_RAD_S,
        ZETA_MAX,
        check_finite,
        check_range,
    )
    from .analysis import compensator_bode, frequency_response
    from .control import CompensatorParams, compensator_frequency_response, linearise_compensator

    for f in args.freq:
        check_range("--freq", f, 0, FREQ_MAX_RAD_S, "rad/s", lo_open=True)
    check_finite("--kc", args.kc, "m/rad")
    check_range("--zeta", args.zeta, 0, ZETA_MAX, lo_open=True)
    check_range("--omega", args.omega, 0, OMEGA_MAX_RAD_S, "rad/s", lo_open=True)
    check_range("--da0", args.da0, -DA0_MAX_M, DA0_MAX_M, "m")
    comp = CompensatorParams(kc=args.kc, zeta=args.zeta, omega_rad_s=args.omega, da0_m=args.da0)
    w = jnp.asarray(args.freq, dtype=jnp.float64)
    k = compensator_frequency_response(comp, w)
    mag_db, ph_unwrapped = compensator_bode(comp, w)
    A, B, C, D = linearise_compensator(comp, 0.0)
    g = frequency_response(A, B, C, D, w)[:, 0, 0]
    rel = np.abs(np.asarray(g) / np.asarray(k) - 1.0)
    pts = []
    for i, wi in enumerate(args.freq):
        pts.append({
            "omega_rad_s": wi,
            "magnitude": float(jnp.abs(k[i])),
            "magnitude_db": float(mag_db[i]),
            "phase_deg": float(jnp.mod(jnp.rad2deg(jnp.angle(k[i])), 360.0)),
            "phase_deg_unwrapped": float(ph_unwrapped[i]),
            "real": float(k[i].real),
            "imag": float(k[i].imag),
            "antiwindup_block_small_signal_rel_dev": float(rel[i]),
        })  # fmt: skip
    out = {"kc_m_per_rad": args.kc, "zeta": args.zeta, "omega_rad_s": args.omega,
           "da0_m": args.da0, "units": "K in m per (rad/s) of yaw rate",
           **({"points": pts} if len(pts) > 1 else pts[0])}
    text = "\n".join(
        f"omega {p['omega_rad_s']:g} rad/s: |K| = {p['magnitude']:.6g} ({p['magnitude_db']:.3f}"
        f" dB), phase {p['phase_deg']:.2f} deg (unwrapped {p['phase_deg_unwrapped']:.2f})"
        for p in pts
    )
    _emit(args, out, text)


def cmd_simulate(args):
    from ._errors import traced_checks

    with traced_checks("nan"):  # no host callbacks: the compiled programs are cacheable
        _simulate(args)


def _simulate(args):
    import time

    import jax.numpy as jnp
    import numpy as np

    from ._cli_analysis import _check_out, _check_speed_roll, model_from_args
    from ._errors import ComputationError
    from ._limits import SIM_DURATION_MAX_S, SIM_MAX_STEPS, SIM_RATE_MAX_HZ, check_range
    from .analysis import simulate, trim_continuation
    from .control import TrimLoops
    from .models import Inputs

    _check_speed_roll(args.speed, args.roll, args.da0)  # the same range as every command
    check_range("--duration", args.duration, 0, SIM_DURATION_MAX_S, "s", lo_open=True)
    check_range("--rate", args.rate, 0, SIM_RATE_MAX_HZ, "samples/s", lo_open=True)
    check_range("--max-steps", args.max_steps, 1, SIM_MAX_STEPS)
    if Path(args.out).suffix not in (".npz", ".csv"):
        raise ValueError(f"`--out` must end in .npz or .csv, got {args.out}")
    _check_out(args, "file")

    model, src = model_from_args(args)
    inputs = Inputs(da_m=args.da0)
    roll = np.deg2rad(args.roll)
    t0 = time.time()
    tr = trim_continuation(model, args.speed, roll, inputs, check_result=False)
    t_trim = time.time() - t0
    res = float(tr.residual)
    trimmed = res < 1e-7
    if not trimmed:
        print(f"motovg simulate: warning: trim did not converge (residual {res:.3g}); "
              "starting from the approximate state", file=sys.stderr)
    ctl = TrimLoops.for_model(model, args.speed, roll,
                              drive_torque0_Nm=tr.inputs.drive_torque_Nm,
                              steer_torque0_Nm=tr.inputs.steer_torque_Nm)
    ts = jnp.linspace(0.0, args.duration, int(args.duration * args.rate) + 1)
    sim = simulate(model, tr.y, args.duration, ts, inputs=tr.inputs, controller=ctl,
                   controller_state0=jnp.zeros(2), throw=False, max_steps=args.max_steps,
                   solver=args.solver)
    steps = int(sim.num_steps)
    wall = time.time() - t0
    if steps >= args.max_steps or not np.all(np.isfinite(np.asarray(sim.ys))):
        raise ComputationError(f"simulation failed after {steps} steps (max_steps "
                         f"{args.max_steps}); try --max-steps larger or a shorter --duration")
    cols = {"t_s": np.asarray(sim.ts)}
    cols.update({n: np.asarray(sim[n]) for n in sim.state_names})
    from ._io import atomic_write, save_figure, save_npz

    out = Path(args.out)
    if out.suffix == ".csv":
        with atomic_write(out) as fh:
            np.savetxt(fh, np.column_stack(list(cols.values())), delimiter=",",
                       header=",".join(cols), comments="")
    else:
        save_npz(out, **cols)
    u, r = cols["u"], np.rad2deg(cols["roll"])
    summary = {
        "file": str(out), "parameters": src, "actuator_path": model.actuator_path,
        "speed_m_s": args.speed, "roll_deg": args.roll,
        "duration_s": args.duration, "trim_residual": res, "trimmed": trimmed,
        "solver": args.solver, "solver_steps": steps, "wall_s": wall, "trim_wall_s": t_trim,
        "speed_final_m_s": float(u[-1]),
        "speed_max_rel_dev": float(np.abs(u / args.speed - 1).max()),
        "roll_final_deg": float(r[-1]),
        "roll_max_abs_dev_deg": float(np.abs(r - args.roll).max()),
        "yaw_rate_final_rad_s": float(cols["yaw_rate"][-1]),
        "swingarm_angle_final_rad": float(cols["swingarm_angle"][-1]),
    }  # fmt: skip
    if args.plot:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        chans = [("u", "speed (m/s)", 1), ("roll", "roll (deg)", 57.29577951308232),
                 ("steer", "steer (deg)", 57.29577951308232),
                 ("yaw_rate", "yaw rate (deg/s)", 57.29577951308232),
                 ("swingarm_angle", "swing-arm θ (rad)", 1), ("fork", "fork (m)", 1)]
        fig, axs = plt.subplots(3, 2, figsize=(9, 7), sharex=True)
        for ax, (n, lab, sc) in zip(axs.ravel(), chans, strict=True):
            yv = cols[n] * sc
            ax.plot(cols["t_s"], yv)
            mid, half = 0.5 * (yv.max() + yv.min()), 0.5 * (yv.max() - yv.min())
            half = max(half, 1e-3 * max(abs(mid), 1e-3))  # do not magnify solver noise
            ax.set_ylim(mid - 1.2 * half, mid + 1.2 * half)
            ax.ticklabel_format(axis="y", useOffset=False)
            ax.set_ylabel(lab)
            ax.grid(alpha=0.3)
        for ax in axs[-1]:
            ax.set_xlabel("t (s)")
        fig.suptitle(f"motovg simulate: {args.speed} m/s, {args.roll} deg, trim loops on")
        fig.tight_layout()
        png = out.with_suffix(".png")
        save_figure(fig, png, dpi=110)
        plt.close(fig)
        summary["plot"] = str(png)
    text = "\n".join(f"{k:26s} {v}" for k, v in summary.items())
    _emit(args, summary, text)


def cmd_reproduce(args):
    from ._cli_analysis import actuator_path_from_args
    from ._io import check_writable
    from .reproduce import reproduce

    path = actuator_path_from_args(args)
    check_writable(args.out, "--out")
    text = reproduce(args.out, progress=not args.json, skip=tuple(args.skip), quick=args.quick,
                     actuator_path=path)
    if args.json:
        rows = json.loads((Path(args.out) / "summary.json").read_text())
        from ._io import dumps

        print(dumps({"out_dir": str(args.out), "quick": bool(args.quick),
                     "actuator_path": path, "summary": rows}))
    else:
        print(text)
        print(f"figures, data and summary written to {args.out}")


def build_parser():
    from ._limits import DA0_MAX_M, ROLL_MAX_DEG, SPEED_MAX_M_S, SPEED_MIN_M_S
    from .analysis._simulate import SOLVERS

    epilog = (f"Supported range (docs/ranges.md): speed {SPEED_MIN_M_S:g} to "
              f"{SPEED_MAX_M_S:g} m/s, |roll| < {ROLL_MAX_DEG:g} deg (negative: a left-hand "
              "corner), the same bounds in the Python API (trim_continuation, the grids); "
              f"--da0 within the actuator travel +-{DA0_MAX_M:g} m. "
              "Exit status: 0 done, 2 bad input (the one-line message names the argument "
              "and its range), 1 the computation failed (e.g. a trim the tyres cannot "
              "hold). --json prints strict JSON: a number that is not finite is null, with "
              "a status field saying why.")
    p = argparse.ArgumentParser(prog="motovg", description=__doc__.split("\n")[0],
                                epilog=epilog)
    sub = p.add_subparsers(dest="command", required=True)

    lk = sub.add_parser("linkage", help="rear linkage and variable-geometry unit (eqs 1-7)")
    lk.add_argument("--theta", type=float, required=True, help="swing-arm angle, rad")
    lk.add_argument("--da", type=float, default=0.0, help="actuator displacement, m")
    lk.add_argument("--theta-dot", type=float, default=0.0, help="swing-arm rate, rad/s")
    lk.add_argument("--da-dot", type=float, default=0.0, help="actuator rate, m/s")
    lk.add_argument("--params", type=Path, default=None, help="parameter TOML file")
    lk.add_argument("--no-calibration", action="store_true",
                    help="use the file's free length instead of the static calibration")
    from ._cli_analysis import add_actuator_path_option, add_set_option

    add_set_option(lk)
    add_actuator_path_option(lk)
    lk.add_argument("--json", action="store_true")
    lk.set_defaults(fn=cmd_linkage)

    cp = sub.add_parser("compensator", help="frequency response of K(s) (eq 8)")
    cp.add_argument("--freq", type=float, nargs="+", required=True, help="rad/s")
    cp.add_argument("--kc", type=float, default=-5.0, help="gain, m/rad")
    cp.add_argument("--zeta", type=float, default=0.5)
    cp.add_argument("--omega", type=float, default=10.0, help="rad/s")
    cp.add_argument("--da0", type=float, default=0.015, help="offset, m")
    cp.add_argument("--json", action="store_true")
    cp.set_defaults(fn=cmd_compensator)

    sm = sub.add_parser("simulate", help="nonlinear simulation held by the trim loops")
    sm.add_argument("--speed", type=float, required=True, help="forward speed, m/s")
    sm.add_argument("--roll", type=float, default=0.0, help="roll angle, deg")
    sm.add_argument("--duration", type=float, default=5.0, help="s")
    sm.add_argument("--out", type=Path, required=True, help="output .npz or .csv")
    sm.add_argument("--da0", type=float, default=0.015, help="actuator offset, m")
    sm.add_argument("--rate", type=float, default=200.0, help="samples per second")
    sm.add_argument("--max-steps", type=int, default=200_000)
    sm.add_argument("--solver", choices=SOLVERS, default="tsit5",
                    help="tsit5 (explicit, default, compiles fastest), ros34pw2 "
                         "(Rosenbrock-W, compiles slowest) or bdf (variable-order BDF: the "
                         "fastest runs; docs/model.md, Performance)")
    sm.add_argument("--params", type=Path, default=None, help="parameter TOML file")
    sm.add_argument("--no-calibration", action="store_true",
                    help="shipped set without the calibrated free length")
    from ._cli_analysis import add_actuator_path_option, add_set_option

    add_set_option(sm)
    add_actuator_path_option(sm)
    sm.add_argument("--plot", action="store_true", help="also write a PNG of main channels")
    sm.add_argument("--json", action="store_true")
    sm.set_defaults(fn=cmd_simulate)

    from ._cli_analysis import add_parsers

    add_parsers(sub)

    rp = sub.add_parser("reproduce", help="run every figure study and the summary table")
    rp.add_argument("--out", type=Path, default=Path("results"))
    rp.add_argument("--json", action="store_true")
    rp.add_argument("--skip", nargs="*", default=[], metavar="STUDY",
                    help="studies to leave out (e.g. design); the summary is still written")
    rp.add_argument("--quick", action="store_true",
                    help="a first look: root loci on 12 speeds, the design studies on a "
                         "12-point grid with 3 + 2 optimiser steps, a 5 x 5 landscape")
    from ._cli_analysis import add_actuator_path_option

    add_actuator_path_option(rp)
    rp.set_defaults(fn=cmd_reproduce)
    return p


def _one_line(e):
    return " ".join(str(e).split())


def main(argv=None):
    args = build_parser().parse_args(argv)
    _enable_compilation_cache()
    import motovg_jax  # noqa: F401  (enables float64)

    from ._errors import ComputationError

    try:
        args.fn(args)
    except ComputationError as e:  # asked for correctly, did not succeed
        print(f"motovg {args.command}: error: {_one_line(e)}", file=sys.stderr)
        return 1
    except ValueError as e:  # bad input (a ParameterError is one): a usage error
        print(f"motovg {args.command}: error: {_one_line(e)}", file=sys.stderr)
        return 2
    except OSError as e:  # a file named on the command line cannot be read or written
        where = f"{e.filename}: " if e.filename else ""
        print(f"motovg {args.command}: error: {where}{e.strerror or e}", file=sys.stderr)
        return 2
    except RuntimeError as e:  # a model check that fired inside a compiled program
        from ._cli_analysis import _check_reason

        print(f"motovg {args.command}: error: the computation failed: {_check_reason(e)}",
              file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
