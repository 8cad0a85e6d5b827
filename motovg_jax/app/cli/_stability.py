"""The linearised machine: ``trim``, ``modes``, ``sweep``, ``nyquist``."""


from pathlib import Path

import numpy as np

from ._common import (
    add_model_options,
    add_route_option,
    check_out,
    check_speed_roll,
    compensator_from_args,
    emit,
    model_from_args,
)


def cmd_trim(args):
    from ...analysis import DISTANCE_STATES, trim_continuation
    from ...models import Inputs

    check_speed_roll(args.speed, args.roll, args.da0)
    model, src = model_from_args(args)
    # raises ComputationError (exit 1) naming the speed, the roll and the residual
    tr = trim_continuation(model, args.speed, np.deg2rad(args.roll), Inputs(da_m=args.da0))
    res = float(tr.residual)
    names = [n for n in model.state_names if n not in DISTANCE_STATES]
    out = {"speed_m_s": args.speed, "roll_deg": args.roll, "da0_m": args.da0,
           "parameters": src,
           "actuator_path": model.actuator_path, "residual": res,
           "steer_torque_Nm": float(tr.inputs.steer_torque_Nm),
           "drive_torque_Nm": float(tr.inputs.drive_torque_Nm),
           "state": {n: float(tr[n]) for n in names},
           "state_units": "rad, m, m/s, rad/s, N, N m (docs/model.md)"}
    text = "\n".join([f"trim at {args.speed} m/s, {args.roll} deg, da0 = {args.da0} m "
                      f"(residual {res:.2e}; actuator path {model.actuator_path})",
                      f"  steer torque {out['steer_torque_Nm']:+.4f} N m, drive torque "
                      f"{out['drive_torque_Nm']:+.3f} N m"]
                     + [f"  {n:18s} {v:+.8g}" for n, v in out["state"].items()])
    emit(args, out, text)


def _line(model, speed, roll_rad, da0, route, comp=None):
    from ...analysis import point_line

    return point_line(model, speed, roll_rad, da0, comp=comp, route=route)


def _loop_name(args):
    d = getattr(args, "design", None)
    return "K(s)" if d is None else f"the {d.family} design of {Path(d.path).name}"


def cmd_modes(args):
    from ...analysis import grid_modes, mode_summary
    from ...analysis._line import LINE_POINTS
    from ...analysis._line import LINE_TOP_M_S as TOP_SPEED_M_S

    check_speed_roll(args.speed, args.roll, args.da0)
    model, src = model_from_args(args)
    res = _line(model, args.speed, np.deg2rad(args.roll), args.da0, args.route,
                compensator_from_args(args))
    if not bool(res.converged[0, 0]):
        from ..._errors import ComputationError

        raise ComputationError(f"trim did not converge at speed {args.speed} m/s, roll "
                               f"{args.roll} deg (residual {float(res.residual[0, 0]):.3g}); "
                               "try a lower roll angle or speed")
    gm = grid_modes(res, model.params)
    table = gm["controlled" if args.controlled else "nominal"][0]
    modes = []
    for name, lam in table.items():
        s = mode_summary(lam[0])
        modes.append({"name": name, **s, "stable": s["real_1_s"] < 0})
    modes.sort(key=lambda m: m["natural_frequency_rad_s"])
    out = {"speed_m_s": args.speed, "roll_deg": args.roll, "da0_m": args.da0,
           "controlled": bool(args.controlled), "parameters": src,
           "actuator_path": model.actuator_path,
           "theta_trim_rad": float(res["swingarm_angle"][0, 0]), "modes": modes,
           "naming": f"tracked from {max(TOP_SPEED_M_S, args.speed + 1):.0f} m/s along "
                     f"{LINE_POINTS} speeds (docs/analysis.md)"}
    lines = [f"modes at {args.speed} m/s, {args.roll} deg ("
             f"{('with ' + _loop_name(args)) if args.controlled else 'nominal'}; actuator path "
             f"{model.actuator_path}):",
             f"  {'mode':20s} {'Re (1/s)':>10s} {'Im (rad/s)':>11s} {'f (Hz)':>8s} "
             f"{'zeta':>8s}"]
    for m in modes:
        lines.append(f"  {m['name']:20s} {m['real_1_s']:+10.3f} {m['imag_rad_s']:11.3f} "
                     f"{m['frequency_hz']:8.3f} {m['damping_ratio']:8.4f}"
                     + ("" if m["stable"] else "  UNSTABLE"))
    emit(args, out, "\n".join(lines))


def cmd_sweep(args):
    from ..._limits import DA0_MAX_M, SWEEP_N_MAX, check_range, check_roll_deg, check_speed
    from ...analysis import root_loci

    check_range("--n", args.n, 2, SWEEP_N_MAX)
    check_speed(args.speed_min, "--speed-min")
    check_speed(args.speed_max, "--speed-max")
    if not args.speed_max > args.speed_min:
        raise ValueError(f"`--speed-max` must be > `--speed-min` ({args.speed_min:g} m/s), "
                         f"got {args.speed_max:g}")
    for r in args.roll:
        check_roll_deg(r, "--roll")
    check_range("--da0", args.da0, -DA0_MAX_M, DA0_MAX_M, "m", lo_open=True, hi_open=True)
    check_out(args)
    model, src = model_from_args(args)
    speeds = np.linspace(args.speed_min, args.speed_max, args.n)
    loci = root_loci(model, speeds, np.deg2rad(args.roll), args.da0,
                     comp=compensator_from_args(args), progress=not args.json,
                     route=args.route)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    from ...analysis import loci_data

    data = loci_data(loci)
    data["parameters"] = src
    data["actuator_path"] = model.actuator_path
    if args.design is not None:
        data["design"] = args.design.summary()
    from ..io import save_figure, save_npz, write_json

    write_json(out / "sweep.json", data)  # strict JSON: a non-converged point's values are null
    arrays = {"speeds_m_s": speeds, "rolls_deg": np.asarray(args.roll),
              "converged": loci["converged"], "theta_rad": loci["theta_rad"]}
    for i, line in enumerate(loci["lines"]):
        arrays[f"eig_nominal_roll{i}"] = np.asarray(line.eig_nominal[0])
        arrays[f"eig_controlled_roll{i}"] = np.asarray(line.eig_controlled[0])
    save_npz(out / "sweep.npz", **arrays)  # atomic: an interrupted write leaves no file
    from ..plots import plot_root_loci

    fig = plot_root_loci(loci, title=f"motovg sweep: nominal (x) and with {_loop_name(args)} (o)")
    save_figure(fig, out / "root_loci.png", dpi=110)
    summary = {"out_dir": str(out), "files": ["sweep.json", "sweep.npz", "root_loci.png"],
               "points": int(loci["converged"].size),
               "converged": int(loci["converged"].sum()), "parameters": src,
               "actuator_path": model.actuator_path,
               "n_devices": loci["n_devices"]}
    for i, r in enumerate(args.roll):
        for nm in ("weave", "wobble"):
            for case, tag in (("nominal", ""), ("controlled", "controlled_")):
                lam = loci[case][i].get(nm)
                key = f"{tag}{nm}_max_real_{r:g}deg_1_s"
                if lam is None or not np.any(np.isfinite(lam.real)):
                    summary[key] = None
                    summary[f"{tag}{nm}_status_{r:g}deg"] = ("not found" if lam is None
                                                             else "no converged point")
                else:
                    summary[key] = float(np.nanmax(lam.real))
    if all("weave" in t and "wobble" in t for t in loci["nominal"] + loci["controlled"]):
        from ...analysis import control_effect

        for r, e in zip(args.roll, control_effect(loci), strict=True):
            summary[f"K_improves_weave_{r:g}deg"] = f"{e['weave_improved']} of {e['compared']}"
            summary[f"wobble_max_rel_zeta_change_{r:g}deg"] = e["wobble_max_rel_change"]
    emit(args, summary, "\n".join(f"{k:28s} {v}" for k, v in summary.items()))


def cmd_nyquist(args):
    from ...analysis import nyquist_data
    from ..io import atomic_write, save_figure
    from ..plots import plot_nyquist

    check_speed_roll(args.speed, args.roll, args.da0)
    check_out(args, "file")
    comp = compensator_from_args(args)
    if args.design is not None and args.design.family != "K(s)":
        raise ValueError(f"`--compensator` {args.compensator}: nyquist draws the da -> yaw "
                         "rate loop of the K(s) family; this design is "
                         f"{args.design.family}: use modes --controlled or sweep")
    model, src = model_from_args(args)
    res = _line(model, args.speed, np.deg2rad(args.roll), args.da0, args.route, comp)
    if not bool(res.converged[0, 0]):
        from ..._errors import ComputationError

        raise ComputationError(f"trim did not converge at speed {args.speed} m/s, roll "
                               f"{args.roll} deg; try a lower roll angle or speed")
    ny = nyquist_data(res, model.params, 0, 0, comp=comp)
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig = plot_nyquist(ny, f"Fig. 6: G(jω), {args.speed:g} m/s, {args.roll:g} deg")
    save_figure(fig, out.with_suffix(".png"), dpi=110)
    g, lg = ny["G"], ny["KG"]
    with atomic_write(out.with_suffix(".csv")) as fh:
        np.savetxt(fh, np.column_stack([ny["omega_rad_s"], g.real, g.imag, lg.real, lg.imag]),
                   delimiter=",", header="omega_rad_s,G_re,G_im,KG_re,KG_im", comments="")
    summary = {"png": str(out.with_suffix(".png")), "csv": str(out.with_suffix(".csv")),
               "speed_m_s": args.speed, "roll_deg": args.roll, "parameters": src,
               "actuator_path": model.actuator_path,
               **{k: v for k, v in ny.items() if np.ndim(v) == 0}}
    for k in ("weave", "G_at_weave"):
        summary.pop(k, None)
    emit(args, summary, "\n".join(f"{k:24s} {v}" for k, v in summary.items()))


def add_parsers(sub):
    p = sub.add_parser("trim", help="steady-cornering trim (Newton)")
    add_model_options(p)
    p.set_defaults(fn=cmd_trim)
    p = sub.add_parser("modes", help="named modes at a trim (nominal or with K(s))")
    add_model_options(p)
    p.add_argument("--controlled", action="store_true", help="with the linear K(s) loop")
    add_route_option(p, "kernel")
    p.set_defaults(fn=cmd_modes)
    p = sub.add_parser("sweep", help="root loci over speed at several roll angles")
    add_model_options(p, speed=False)
    p.add_argument("--roll", type=float, nargs="+", default=[15.0, 30.0, 45.0], help="deg")
    p.add_argument("--speed-min", type=float, default=7.0, help="m/s")
    p.add_argument("--speed-max", type=float, default=75.0, help="m/s")
    p.add_argument("--n", type=int, default=69, help="number of speeds")
    add_route_option(p, "fused")
    p.add_argument("--out", type=Path, required=True, help="output directory")
    p.set_defaults(fn=cmd_sweep)
    p = sub.add_parser("nyquist", help="da -> yaw-rate Nyquist diagram (Fig. 6)")
    add_model_options(p)
    p.add_argument("--out", type=Path, required=True, help="output file (.png; .csv beside)")
    add_route_option(p, "kernel")
    p.set_defaults(fn=cmd_nyquist)

