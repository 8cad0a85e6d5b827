"""The analysis subcommands of ``motovg`` (trim, modes, sweep, force, optimise, sensitivity,
uncertainty, nyquist) and the options they share."""

import json
from pathlib import Path

import numpy as np


def model_from_args(args):
    """SEL model from ``--params`` (as is) or the calibrated shipped set (default) or the
    uncalibrated shipped set (``--no-calibration``), then every ``--set KEY=VALUE``, on the
    actuator path of ``--actuator-path``.

    Returns ``(model, description)``; the description names the set and the overrides
    (every output records it, and the model's ``actuator_path`` beside it)."""
    from .models import SELModel

    path = actuator_path_from_args(args)
    params, src = params_from_args(args)
    return SELModel(params, actuator_path=path), src


def actuator_path_from_args(args):
    """``--actuator-path`` checked (a one-line error naming the allowed paths), or the
    models' default when it is not given."""
    from .forces import ACTUATOR_PATHS
    from .models import DEFAULT_ACTUATOR_PATH

    path = getattr(args, "actuator_path", None)
    if path is None:
        return DEFAULT_ACTUATOR_PATH
    if path not in ACTUATOR_PATHS:
        raise ValueError(f"`--actuator-path` must be one of {sorted(ACTUATOR_PATHS)}, got "
                         f"{path!r}")
    return path


def add_actuator_path_option(p):
    """``--actuator-path {unit,spring}`` (docs/compensator.md, "The actuator path")."""
    from .models import DEFAULT_ACTUATOR_PATH

    p.add_argument("--actuator-path", default=None, metavar="{unit,spring}",
                   help="how the actuator acts on the rear unit: 'unit' (eq 7 as written: "
                        "it moves the whole spring/damper unit, the damper sees its rate) "
                        "or 'spring' (it moves the spring's seat only; the damper sees the "
                        f"swing arm alone); default {DEFAULT_ACTUATOR_PATH!r} "
                        "(docs/compensator.md)")


def params_from_args(args):
    """The parameter set the CLI flags select (see :func:`model_from_args`)."""
    from .params import (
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
                        "e.g. --set twist.stiffness=1e5 --set points.p13=0.49,0.49 "
                        "(repeatable; applied after --params / the calibration)")


def _check_speed_roll(speed, roll_deg, da0=None):
    """The supported operating range (``motovg_jax._limits``, the same bounds as the API)."""
    from ._limits import DA0_MAX_M, check_range, check_roll_deg, check_speed

    check_speed(speed, "--speed")
    check_roll_deg(roll_deg, "--roll")
    if da0 is not None:
        check_range("--da0", da0, -DA0_MAX_M, DA0_MAX_M, "m")  # the actuator's travel


def _check_out(args, kind="dir"):
    """Fail before any computation when ``--out`` (a folder, or with ``kind="file"`` a
    file) cannot be written (creates nothing)."""
    from ._io import check_writable

    if getattr(args, "out", None) is not None:
        check_writable(args.out, "--out", kind)



def _check_reason(err):
    """The message of an ``equinox`` runtime check, without the stack it carries."""
    lines = [ln.strip() for ln in str(err).splitlines() if ln.strip()]
    last = lines[-1] if lines else type(err).__name__
    return last.split("EquinoxRuntimeError: ", 1)[-1]


def _emit(args, obj, text):
    from ._io import dumps

    print(dumps(obj) if args.json else text)  # strict JSON: a non-finite number is null


def cmd_trim(args):
    from .analysis import trim_continuation
    from .models import Inputs

    _check_speed_roll(args.speed, args.roll, args.da0)
    model, src = model_from_args(args)
    # raises ComputationError (exit 1) naming the speed, the roll and the residual
    tr = trim_continuation(model, args.speed, np.deg2rad(args.roll), Inputs(da_m=args.da0))
    res = float(tr.residual)
    names = [n for n in model.state_names if n not in ("rear_distance", "front_distance")]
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
    _emit(args, out, text)


def _line(model, speed, roll_rad, da0):
    from .analysis import point_line

    return point_line(model, speed, roll_rad, da0)


def cmd_modes(args):
    from .analysis import grid_modes, mode_summary
    from .analysis._grid import LINE_POINTS
    from .analysis._grid import LINE_TOP_M_S as TOP_SPEED_M_S

    _check_speed_roll(args.speed, args.roll, args.da0)
    model, src = model_from_args(args)
    res = _line(model, args.speed, np.deg2rad(args.roll), args.da0)
    if not bool(res.converged[0, 0]):
        from ._errors import ComputationError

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
             f"{'with K(s)' if args.controlled else 'nominal'}; actuator path "
             f"{model.actuator_path}):",
             f"  {'mode':20s} {'Re (1/s)':>10s} {'Im (rad/s)':>11s} {'f (Hz)':>8s} "
             f"{'zeta':>8s}"]
    for m in modes:
        lines.append(f"  {m['name']:20s} {m['real_1_s']:+10.3f} {m['imag_rad_s']:11.3f} "
                     f"{m['frequency_hz']:8.3f} {m['damping_ratio']:8.4f}"
                     + ("" if m["stable"] else "  UNSTABLE"))
    _emit(args, out, "\n".join(lines))


def cmd_sweep(args):
    from ._limits import DA0_MAX_M, SWEEP_N_MAX, check_range, check_roll_deg, check_speed
    from .analysis import root_loci

    check_range("--n", args.n, 2, SWEEP_N_MAX)
    check_speed(args.speed_min, "--speed-min")
    check_speed(args.speed_max, "--speed-max")
    if not args.speed_max > args.speed_min:
        raise ValueError(f"`--speed-max` must be > `--speed-min` ({args.speed_min:g} m/s), "
                         f"got {args.speed_max:g}")
    for r in args.roll:
        check_roll_deg(r, "--roll")
    check_range("--da0", args.da0, -DA0_MAX_M, DA0_MAX_M, "m")
    _check_out(args)
    model, src = model_from_args(args)
    speeds = np.linspace(args.speed_min, args.speed_max, args.n)
    loci = root_loci(model, speeds, np.deg2rad(args.roll), args.da0, progress=not args.json)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    from .analysis import loci_data

    data = loci_data(loci)
    data["parameters"] = src
    data["actuator_path"] = model.actuator_path
    from ._io import save_figure, save_npz, write_json

    write_json(out / "sweep.json", data)  # strict JSON: a non-converged point's values are null
    arrays = {"speeds_m_s": speeds, "rolls_deg": np.asarray(args.roll),
              "converged": loci["converged"], "theta_rad": loci["theta_rad"]}
    for i, line in enumerate(loci["lines"]):
        arrays[f"eig_nominal_roll{i}"] = np.asarray(line.eig_nominal[0])
        arrays[f"eig_controlled_roll{i}"] = np.asarray(line.eig_controlled[0])
    save_npz(out / "sweep.npz", **arrays)  # atomic: an interrupted write leaves no file
    from .plots import plot_root_loci

    fig = plot_root_loci(loci, title="motovg sweep: nominal (x) and with K(s) (o)")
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
        from .analysis import control_effect

        for r, e in zip(args.roll, control_effect(loci), strict=True):
            summary[f"K_improves_weave_{r:g}deg"] = f"{e['weave_improved']} of {e['compared']}"
            summary[f"wobble_max_rel_zeta_change_{r:g}deg"] = e["wobble_max_rel_change"]
    _emit(args, summary, "\n".join(f"{k:28s} {v}" for k, v in summary.items()))


def cmd_nyquist(args):
    from ._io import atomic_write, save_figure
    from .analysis import nyquist_data
    from .plots import plot_nyquist

    _check_speed_roll(args.speed, args.roll, args.da0)
    _check_out(args, "file")
    model, src = model_from_args(args)
    res = _line(model, args.speed, np.deg2rad(args.roll), args.da0)
    if not bool(res.converged[0, 0]):
        from ._errors import ComputationError

        raise ComputationError(f"trim did not converge at speed {args.speed} m/s, roll "
                               f"{args.roll} deg; try a lower roll angle or speed")
    ny = nyquist_data(res, model.params, 0, 0)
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
    _emit(args, summary, "\n".join(f"{k:24s} {v}" for k, v in summary.items()))


def cmd_force(args):
    from ._limits import AMPLITUDE_MAX_M, FORCE_DURATION_MAX_S, FORCING_FREQ_MAX_RAD_S, check_range
    from .analysis import forced_pair
    from .control import CompensatorParams
    from .plots import plot_forced

    _check_speed_roll(args.speed, args.roll, args.da0)
    check_range("--amplitude", args.amplitude, 0, AMPLITUDE_MAX_M, "m", lo_open=True)
    check_range("--freq", args.freq, 0, FORCING_FREQ_MAX_RAD_S, "rad/s", lo_open=True)
    check_range("--duration", args.duration, 0, FORCE_DURATION_MAX_S, "s", lo_open=True)
    _check_out(args)
    model, src = model_from_args(args)
    res, unc, ctl = forced_pair(model, args.speed, args.roll, args.amplitude, args.freq,
                                args.duration, CompensatorParams(da0_m=args.da0))
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    runs = {"uncontrolled": unc} if args.uncontrolled else {"uncontrolled": unc,
                                                             "controlled": ctl}
    from ._io import save_figure, save_npz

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
    _emit(args, summary, "\n".join(f"{k:30s} {v}" for k, v in summary.items()))


def cmd_optimise(args):
    from .design import run_landscape, run_study

    if not 1 <= args.steps <= 10_000:
        raise ValueError(f"`--steps` must lie in [1, 10000], got {args.steps}")
    if not 0 < args.lr <= 0.5:
        raise ValueError(f"`--lr` must lie in (0, 0.5] (fraction of each bound range per "
                         f"step), got {args.lr}")
    _check_out(args)
    model, src = model_from_args(args)
    x0 = cont = None
    if args.start is not None:
        from .design import DESIGN_VARS, check_design, continuation_of

        try:
            prev = json.loads(Path(args.start).read_text())
            xs = prev["optimised"]["x"]
            try:
                x0 = check_design([xs[k] for k in DESIGN_VARS])
            except ValueError as e:
                raise ValueError(f"`--start` {args.start}: its optimum is not a valid design "
                                 f"({e})") from None
            cont = continuation_of(prev) if "continuation" in prev else None
            # a summary without the field predates the choice: eq (7) as printed
            was = prev.get("actuator_path", "unit")
            if was != model.actuator_path:
                raise ValueError(f"`--start` {args.start} was optimised on actuator path "
                                 f"{was!r}, this run is on {model.actuator_path!r} (its mode "
                                 f"references differ): pass --actuator-path {was} or start "
                                 "from the paper's design")
        except (OSError, KeyError, TypeError, UnicodeDecodeError, json.JSONDecodeError) as e:
            why = e.strerror if isinstance(e, OSError) else f"{type(e).__name__}: {e}"
            raise ValueError(f"`--start` must be a *_summary.json written by `motovg "
                             f"optimise` (with optimised.x), got {args.start} ({why})"
                             ) from None
    s = run_study(args.study, args.out, steps=args.steps, params=model.params,
                  learning_rate=args.lr, forced=not args.no_forced, progress=not args.json,
                  x0=x0, continuation=cont, actuator_path=model.actuator_path)
    lp = s.pop("_loci_paper")
    s.pop("_forced_paper")
    s.pop("continuation", None)
    if args.landscape:
        s["landscape"] = run_landscape(args.out, params=model.params, loci_paper=lp,
                                       progress=not args.json,
                                       actuator_path=model.actuator_path)
    rows = []
    for tag in ("paper", "optimised"):
        v = s[tag]
        ver = v["verification"]
        rows.append(f"{tag:10s} worst weave zeta {ver['worst_weave_zeta']:.4f} "
                    f"(opt grid {v['opt_grid_worst_weave_zeta']:.4f}), wobble margin "
                    f"{ver['wobble_margin_min']:+.4f}, max violation "
                    f"{v['opt_grid_max_violation']:+.2f}; "
                    + ", ".join(f"{k}={x:.4g}" for k, x in v["x"].items()))
    text = (f"study {args.study} ({src}; actuator path {model.actuator_path}), "
            f"{args.steps} steps, optimise {s['optimise_s']:.1f} s, setup "
            f"{s['setup_s']:.1f} s\n" + "\n".join(rows) + f"\nwritten to {args.out}")
    for tag in ("paper", "optimised"):
        s[tag]["verification"].pop("zeta_weave", None)
        s[tag]["verification"].pop("zeta_wobble", None)
    _emit(args, s, text)


def cmd_sensitivity(args):
    import csv

    from .analysis import QUANTITIES, mode_sensitivities, named_modes_at
    from .analysis import rank_sensitivities as rank
    from .params import KIND_RELATIVE_UNCERTAINTY

    _check_speed_roll(args.speed, args.roll, args.da0)
    if not 1 <= args.top <= 500:
        raise ValueError(f"`--top` must lie in [1, 500], got {args.top}")
    _check_out(args)
    model, src = model_from_args(args)
    tr, named = named_modes_at(model, args.speed, np.deg2rad(args.roll), args.da0)
    if args.mode not in named:
        raise ValueError(f"`--mode` {args.mode!r} was not found at {args.speed} m/s, "
                         f"{args.roll} deg; named modes there: {sorted(named)}")
    sens = mode_sensitivities(model, tr, {args.mode: named[args.mode]}, args.da0)
    rows = rank(sens, args.mode, args.quantity)
    value = sens.value_of(args.mode, args.quantity)
    lam = sens.eigenvalues[args.mode]
    out = {"speed_m_s": args.speed, "roll_deg": args.roll, "da0_m": args.da0,
           "parameters": src, "actuator_path": model.actuator_path,
           "mode": args.mode, "quantity": args.quantity,
           "eigenvalue": {"real_1_s": lam.real, "imag_rad_s": lam.imag},
           "value": value, "n_parameters": len(rows),
           "relative_uncertainty_by_kind": KIND_RELATIVE_UNCERTAINTY,
           "ranking": "|d quantity / d value| x sigma, sigma = kind's relative uncertainty "
                      "x |value| (docs/parameters.md, Audit)",
           "top": rows[:args.top]}
    if args.out is not None:
        from .plots import plot_tornado

        d = Path(args.out)
        stem = f"sensitivity_{args.mode.replace(' ', '_')}_{args.quantity}"
        fields = ["key", "value", "unit", "kind", "sigma", "effect",
                  *[f"d_{q}" for q in QUANTITIES]]


        fig = plot_tornado(rows[:args.top], args.mode, args.quantity, value,
                           f"{args.mode} at {args.speed:g} m/s, {args.roll:g} deg: top "
                           f"{min(args.top, len(rows))} of {len(rows)} (one sigma each)")
        from ._io import atomic_write, save_figure

        with atomic_write(d / f"{stem}.csv", newline="") as fh:
            w = csv.DictWriter(fh, fieldnames=fields, extrasaction="ignore")
            w.writeheader()
            w.writerows(rows)
        save_figure(fig, d / f"{stem}.png", dpi=110)
        out.update(csv=str(d / f"{stem}.csv"), png=str(d / f"{stem}.png"))
        from ._io import write_json

        write_json(d / f"{stem}.json", out)
    lines = [f"{args.mode} at {args.speed:g} m/s, {args.roll:g} deg: lambda = "
             f"{lam.real:+.4f} {lam.imag:+.4f}j; {args.quantity} = {value:.6g} ({src}; "
             f"actuator path {model.actuator_path})",
             f"  {'parameter':36s} {'value':>11s} {'kind':9s} {'d/dp':>11s} {'1-sigma':>10s}"]
    for r in rows[:args.top]:
        lines.append(f"  {r['key']:36s} {r['value']:11.4g} {r['kind']:9s} "
                     f"{r['derivative']:+11.4g} {r['effect']:+10.4g}")
    if args.out is not None:
        lines.append(f"written: {out['csv']}, {out['png']}")
    _emit(args, out, "\n".join(lines))


def cmd_uncertainty(args):
    from ._io import save_figure, save_npz, write_json
    from ._limits import check_range
    from .analysis import DEFAULT_FIXED, uncertainty
    from .params import PARAMETER_KEYS
    from .plots import plot_uncertainty_bands, plot_uncertainty_histograms

    _check_speed_roll(args.speed, args.roll, args.da0)
    check_range("--samples", args.samples, 1, 100_000)
    check_range("--seed", args.seed, 0, 2**63 - 1)
    check_range("--scale", args.scale, 0.0, 10.0, lo_open=True)
    check_range("--n-speeds", args.n_speeds, 1, 200)
    unknown = sorted(set(args.fix) - set(PARAMETER_KEYS))
    if unknown:
        raise ValueError(f"`--fix`: unknown parameter key(s) {unknown} (dotted keys of the "
                         "parameter file, e.g. twist.stiffness)")
    _check_out(args)
    model, src = model_from_args(args)
    res = uncertainty(model, args.speed, np.deg2rad(args.roll), args.samples, args.seed,
                      args.scale, args.controlled, da0_m=args.da0, n_speeds=args.n_speeds,
                      fixed=tuple(DEFAULT_FIXED) + tuple(args.fix), progress=not args.json,
                      parameter_file=getattr(args, "params", None) or None)
    res["parameters"] = src
    res["actuator_path"] = model.actuator_path
    res["fixed"] = sorted(set(DEFAULT_FIXED) | set(args.fix))
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    samples = res.pop("samples")
    write_json(out / "uncertainty.json", res)  # strict JSON: missing values are null
    save_npz(out / "uncertainty_samples.npz",
             **{f"{c}_{m}": v for c, d in samples.items() for m, v in d.items()})
    files = ["uncertainty.json", "uncertainty_samples.npz", "uncertainty_bands.png",
             "uncertainty_hist.png"]
    save_figure(plot_uncertainty_bands(res), out / files[2], dpi=110)
    save_figure(plot_uncertainty_histograms({**res, "samples": samples}), out / files[3],
                dpi=110)
    summary = {k: v for k, v in res.items() if k not in ("bands", "speeds_m_s")}
    summary.update(out_dir=str(out), files=files)
    lines = [f"{res['n_samples']} samples at {args.speed:g} m/s, {args.roll:g} deg "
             f"(scale {args.scale:g}, seed {args.seed}; {res['rejected']} draws rejected, "
             f"{res['failed']['trim']} failed trims; {res['n_devices']} device(s); {src}; "
             f"actuator path {model.actuator_path})"]
    for c in ("nominal", "controlled"):
        if c not in res:
            continue
        for m in ("weave", "wobble"):
            b = res[c][m]
            q = b["real_1_s"]
            fmt = lambda v: "n/a" if v is None else f"{v:+.3f}"  # noqa: E731
            lines.append(f"  {c:10s} {m:6s} Re 5/50/95 % {fmt(q['q05'])} {fmt(q['q50'])} "
                         f"{fmt(q['q95'])} 1/s; P(stable) {b['p_stable']} (n={b['n']})")
    if "p_k_improves_weave" in res:
        lines.append(f"  P(K(s) improves the weave damping) = {res['p_k_improves_weave']} "
                     f"(n={res['n_k_compared']})")
    lines.append(f"written: {', '.join(str(out / f) for f in files)}")
    _emit(args, summary, "\n".join(lines))


def add_parsers(sub):
    def common(p, speed=True):
        if speed:
            p.add_argument("--speed", type=float, required=True, help="forward speed, m/s")
            p.add_argument("--roll", type=float, default=0.0, help="roll angle, deg")
        p.add_argument("--da0", type=float, default=0.015, help="actuator offset, m")
        p.add_argument("--params", type=Path, default=None, help="parameter TOML file")
        p.add_argument("--no-calibration", action="store_true",
                       help="the reconstructed set as shipped: without the calibrated free "
                            "length and the identified values")
        add_set_option(p)
        add_actuator_path_option(p)
        p.add_argument("--json", action="store_true")

    p = sub.add_parser("trim", help="steady-cornering trim (Newton)")
    common(p)
    p.set_defaults(fn=cmd_trim)
    p = sub.add_parser("modes", help="named modes at a trim (nominal or with K(s))")
    common(p)
    p.add_argument("--controlled", action="store_true", help="with the linear K(s) loop")
    p.set_defaults(fn=cmd_modes)
    p = sub.add_parser("sweep", help="root loci over speed at several roll angles")
    common(p, speed=False)
    p.add_argument("--roll", type=float, nargs="+", default=[15.0, 30.0, 45.0], help="deg")
    p.add_argument("--speed-min", type=float, default=7.0, help="m/s")
    p.add_argument("--speed-max", type=float, default=75.0, help="m/s")
    p.add_argument("--n", type=int, default=69, help="number of speeds")
    p.add_argument("--out", type=Path, required=True, help="output directory")
    p.set_defaults(fn=cmd_sweep)
    p = sub.add_parser("force", help="road-forced run, controlled vs uncontrolled (Figs 12-13)")
    common(p)
    p.add_argument("--amplitude", type=float, default=0.005, help="road amplitude, m")
    p.add_argument("--freq", type=float, default=27.7, help="excited frequency, rad/s")
    p.add_argument("--duration", type=float, default=5.0, help="s")
    p.add_argument("--uncontrolled", action="store_true", help="report the uncontrolled run only")
    p.add_argument("--out", type=Path, required=True, help="output directory")
    p.set_defaults(fn=cmd_force)
    p = sub.add_parser("optimise", help="gradient-based design optimisation (optax)")
    common(p, speed=False)
    p.add_argument("--study", choices=("compensator", "geometry"), required=True,
                   help="compensator: kc, zeta, omega, da0; geometry: those + p13, p21")
    p.add_argument("--out", type=Path, required=True, help="output directory")
    p.add_argument("--steps", type=int, default=60, help="Adam iterations")
    p.add_argument("--start", type=Path, default=None,
                   help="start from the optimum in this *_summary.json (default: paper)")
    p.add_argument("--lr", type=float, default=0.03,
                   help="Adam step, fraction of each variable's bound range")
    p.add_argument("--no-forced", action="store_true",
                   help="skip the nonlinear forced runs of both designs")
    p.add_argument("--landscape", action="store_true",
                   help="also the kc x omega heat map and the da0 line")
    p.set_defaults(fn=cmd_optimise)
    p = sub.add_parser("sensitivity",
                       help="d(mode eigenvalue)/d(every file parameter), ranked by provenance")
    common(p)
    p.add_argument("--mode", default="weave", help="named mode (default weave)")
    p.add_argument("--quantity", default="real_1_s",
                   choices=("real_1_s", "frequency_rad_s", "damping_ratio"),
                   help="what is ranked (default the real part, 1/s)")
    p.add_argument("--top", type=int, default=20, help="rows shown / in the chart")
    p.add_argument("--out", type=Path, default=None,
                   help="directory for the CSV (all parameters), tornado PNG and JSON")
    p.set_defaults(fn=cmd_sensitivity)
    p = sub.add_parser("uncertainty",
                       help="Monte Carlo over the provenance uncertainties: quantiles, "
                            "stability probabilities, bands over speed")
    common(p)
    p.add_argument("--samples", type=int, default=1000, help="parameter sets (default 1000)")
    p.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    p.add_argument("--scale", type=float, default=1.0,
                   help="multiplies every relative uncertainty (default 1)")
    p.add_argument("--n-speeds", type=int, default=24,
                   help="speeds of the band line 7 -> 75 m/s (1: the point only)")
    p.add_argument("--fix", action="append", default=[], metavar="KEY",
                   help="hold this parameter at its value (repeatable; gravity and the "
                        "calibrated free length always are)")
    p.add_argument("--controlled", action="store_true",
                   help="also with the linear K(s) loop, and P(K improves the weave)")
    p.add_argument("--out", type=Path, required=True, help="output directory")
    p.set_defaults(fn=cmd_uncertainty)
    p = sub.add_parser("nyquist", help="da -> yaw-rate Nyquist diagram (Fig. 6)")
    common(p)
    p.add_argument("--out", type=Path, required=True, help="output file (.png; .csv beside)")
    p.set_defaults(fn=cmd_nyquist)
