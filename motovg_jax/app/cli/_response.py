"""Time-domain runs: ``force`` (the road-forced pair of Figs 12-13), ``simulate``."""


import sys
from pathlib import Path

import numpy as np

from ._common import (
    add_model_options,
    check_out,
    check_speed_roll,
    compensator_from_args,
    emit,
    model_from_args,
)


def cmd_force(args):
    from ..._limits import (
        AMPLITUDE_MAX_M,
        FORCE_DURATION_MAX_S,
        FORCING_FREQ_MAX_RAD_S,
        check_range,
    )
    from ...analysis import forced_pair
    from ..plots import plot_forced

    check_speed_roll(args.speed, args.roll, args.da0)
    check_range("--amplitude", args.amplitude, 0, AMPLITUDE_MAX_M, "m", lo_open=True)
    check_range("--freq", args.freq, 0, FORCING_FREQ_MAX_RAD_S, "rad/s", lo_open=True)
    check_range("--duration", args.duration, 0, FORCE_DURATION_MAX_S, "s", lo_open=True)
    check_out(args)
    model, src = model_from_args(args)
    res, unc, ctl = forced_pair(model, args.speed, args.roll, args.amplitude, args.freq,
                                args.duration, compensator_from_args(args))
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    runs = {"uncontrolled": unc} if args.uncontrolled else {"uncontrolled": unc,
                                                             "controlled": ctl}
    from ..io import save_figure, save_npz

    for tag, r in runs.items():
        save_npz(out / f"{tag}.npz", **{k: np.asarray(v) for k, v in r.items()})
    f12, f13 = plot_forced(unc, ctl, res["t_force_end_s"])
    save_figure(f12, out / "fig12_forced_response.png", dpi=110)
    save_figure(f13, out / "fig13_actuator.png", dpi=110)
    import matplotlib.pyplot as plt

    plt.close(f12)
    plt.close(f13)
    summary = {"out_dir": str(out), "parameters": src,
               "actuator_path": model.actuator_path, "speed_m_s": args.speed,
               "roll_deg": args.roll, "amplitude_m": args.amplitude, "freq_rad_s": args.freq,
               **{k: v for k, v in res.items() if k != "actuator"},
               **{f"actuator_{k}": v for k, v in res["actuator"].items()}}
    if args.uncontrolled:
        summary = {k: v for k, v in summary.items()
                   if not (k.startswith("ctl_") or k.startswith("actuator_"))}
    emit(args, summary, "\n".join(f"{k:30s} {v}" for k, v in summary.items()))


def cmd_simulate(args):
    from ..._errors import traced_checks

    with traced_checks("nan"):  # no host callbacks: the compiled programs are cacheable
        _simulate(args)


def _simulate(args):
    import time

    import jax.numpy as jnp
    import numpy as np

    from ..._errors import ComputationError
    from ..._limits import SIM_DURATION_MAX_S, SIM_MAX_STEPS, SIM_RATE_MAX_HZ, check_range
    from ...analysis import TRIM_TOL, simulate, trim_continuation
    from ...control import TrimLoops
    from ...models import Inputs

    check_speed_roll(args.speed, args.roll, args.da0)  # the same range as every command
    check_range("--duration", args.duration, 0, SIM_DURATION_MAX_S, "s", lo_open=True)
    check_range("--rate", args.rate, 0, SIM_RATE_MAX_HZ, "samples/s", lo_open=True)
    check_range("--max-steps", args.max_steps, 1, SIM_MAX_STEPS)
    if Path(args.out).suffix not in (".npz", ".csv"):
        raise ValueError(f"`--out` must end in .npz or .csv, got {args.out}")
    check_out(args, "file")

    model, src = model_from_args(args)
    inputs = Inputs(da_m=args.da0)
    roll = np.deg2rad(args.roll)
    t0 = time.time()
    tr = trim_continuation(model, args.speed, roll, inputs, check_result=False)
    t_trim = time.time() - t0
    res = float(tr.residual)
    trimmed = res < TRIM_TOL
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
    from ..io import atomic_write, save_figure, save_npz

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
    emit(args, summary, text)


def add_parsers(sub):
    from ...analysis._simulate import SOLVERS

    p = sub.add_parser("force", help="road-forced run, controlled vs uncontrolled (Figs 12-13)")
    add_model_options(p)
    p.add_argument("--amplitude", type=float, default=0.005, help="road amplitude, m")
    p.add_argument("--freq", type=float, default=27.7, help="excited frequency, rad/s")
    p.add_argument("--duration", type=float, default=5.0, help="s")
    p.add_argument("--uncontrolled", action="store_true", help="report the uncontrolled run only")
    p.add_argument("--out", type=Path, required=True, help="output directory")
    p.set_defaults(fn=cmd_force)
    p = sub.add_parser("simulate", help="nonlinear simulation held by the trim loops")
    add_model_options(p)
    p.add_argument("--duration", type=float, default=5.0, help="s")
    p.add_argument("--out", type=Path, required=True, help="output .npz or .csv")
    p.add_argument("--rate", type=float, default=200.0, help="samples per second")
    p.add_argument("--max-steps", type=int, default=200_000)
    p.add_argument("--solver", choices=SOLVERS, default="tsit5",
                   help="tsit5 (explicit, default, compiles fastest), ros34pw2 "
                        "(Rosenbrock-W, compiles slowest) or bdf (variable-order BDF: the "
                        "fastest runs; docs/model.md, Performance)")
    p.add_argument("--plot", action="store_true", help="also write a PNG of main channels")
    p.set_defaults(fn=cmd_simulate)

