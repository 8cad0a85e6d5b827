"""What the parameters do: ``sensitivity``, ``uncertainty``."""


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


def cmd_sensitivity(args):
    import csv

    from ...analysis import QUANTITIES, mode_sensitivities, named_modes_at
    from ...analysis import rank_sensitivities as rank
    from ...params import KIND_RELATIVE_UNCERTAINTY

    check_speed_roll(args.speed, args.roll, args.da0)
    if not 1 <= args.top <= 500:
        raise ValueError(f"`--top` must lie in [1, 500], got {args.top}")
    check_out(args)
    model, src = model_from_args(args)
    tr, named = named_modes_at(model, args.speed, np.deg2rad(args.roll), args.da0,
                               route=args.route)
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
        from ..plots import plot_tornado

        d = Path(args.out)
        stem = f"sensitivity_{args.mode.replace(' ', '_')}_{args.quantity}"
        fields = ["key", "value", "unit", "kind", "sigma", "effect",
                  *[f"d_{q}" for q in QUANTITIES]]


        fig = plot_tornado(rows[:args.top], args.mode, args.quantity, value,
                           f"{args.mode} at {args.speed:g} m/s, {args.roll:g} deg: top "
                           f"{min(args.top, len(rows))} of {len(rows)} (one sigma each)")
        from ..io import atomic_write, save_figure

        with atomic_write(d / f"{stem}.csv", newline="") as fh:
            w = csv.DictWriter(fh, fieldnames=fields, extrasaction="ignore")
            w.writeheader()
            w.writerows(rows)
        save_figure(fig, d / f"{stem}.png", dpi=110)
        out.update(csv=str(d / f"{stem}.csv"), png=str(d / f"{stem}.png"))
        from ..io import write_json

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
    emit(args, out, "\n".join(lines))


def cmd_uncertainty(args):
    from ..._limits import check_range
    from ...analysis import DEFAULT_FIXED, uncertainty
    from ...params import unknown_keys
    from ..io import save_figure, save_npz, write_json
    from ..plots import plot_uncertainty_bands, plot_uncertainty_histograms

    check_speed_roll(args.speed, args.roll, args.da0)
    check_range("--samples", args.samples, 1, 100_000)
    check_range("--seed", args.seed, 0, 2**63 - 1)
    check_range("--scale", args.scale, 0.0, 10.0, lo_open=True)
    check_range("--n-speeds", args.n_speeds, 1, 200)
    unknown = unknown_keys(args.fix)
    if unknown:
        raise ValueError(f"`--fix`: unknown parameter key(s) {unknown} (dotted keys of the "
                         "parameter file, e.g. twist.stiffness, or a point's coordinate "
                         "as points.p6[x])")
    check_out(args)
    model, src = model_from_args(args)
    res = uncertainty(model, args.speed, np.deg2rad(args.roll), args.samples, args.seed,
                      args.scale, args.controlled, comp=compensator_from_args(args),
                      da0_m=args.da0, n_speeds=args.n_speeds,
                      fixed=tuple(DEFAULT_FIXED) + tuple(args.fix), progress=not args.json,
                      parameter_file=getattr(args, "params", None) or None)
    res["parameters"] = src
    res["actuator_path"] = model.actuator_path
    if args.design is not None:  # the results file names the design too
        res["design"] = args.design.summary()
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
        for m in res[c]:
            b = res[c][m]
            q = b["real_1_s"]
            fmt = lambda v: "n/a" if v is None else f"{v:+.3f}"  # noqa: E731
            lines.append(f"  {c:10s} {m:7s} Re 5/50/95 % {fmt(q['q05'])} {fmt(q['q50'])} "
                         f"{fmt(q['q95'])} 1/s; P(stable) {b['p_stable']} (n={b['n']})")
    if "p_k_improves_weave" in res:
        lines.append(f"  P(K(s) improves the weave damping) = {res['p_k_improves_weave']} "
                     f"(n={res['n_k_compared']})")
    for c, block in res.get("mode_check", {}).items():
        lines.append(f"  names checked by mode shape ({c}): " + "; ".join(
            f"{m} {v['renamed']} renamed, {v['missing']} missing, {v['mixed']} mixed"
            if v["checked"] else f"{m} not checked (continued names)"
            for m, v in block.items()))
    lines.append(f"written: {', '.join(str(out / f) for f in files)}")
    emit(args, summary, "\n".join(lines))


def add_parsers(sub):
    p = sub.add_parser("sensitivity",
                       help="d(mode eigenvalue)/d(every file parameter), ranked by provenance")
    add_model_options(p)
    p.add_argument("--mode", default="weave", help="named mode (default weave)")
    p.add_argument("--quantity", default="real_1_s",
                   choices=("real_1_s", "frequency_rad_s", "damping_ratio"),
                   help="what is ranked (default the real part, 1/s)")
    p.add_argument("--top", type=int, default=20, help="rows shown / in the chart")
    add_route_option(p, "kernel")
    p.add_argument("--out", type=Path, default=None,
                   help="directory for the CSV (all parameters), tornado PNG and JSON")
    p.set_defaults(fn=cmd_sensitivity)
    p = sub.add_parser("uncertainty",
                       help="Monte Carlo over the provenance uncertainties: quantiles, "
                            "stability probabilities, bands over speed")
    add_model_options(p)
    p.add_argument("--samples", type=int, default=1000, help="parameter sets (default 1000)")
    p.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    p.add_argument("--scale", type=float, default=1.0,
                   help="multiplies every relative uncertainty (default 1)")
    p.add_argument("--n-speeds", type=int, default=24,
                   help="speeds of the band line 7 -> 75 m/s (1: the point only)")
    p.add_argument("--fix", action="append", default=[], metavar="KEY",
                   help="hold this parameter (a dotted key, or a point's coordinate as "
                        "points.p6[x]) at its value (repeatable; gravity and the "
                        "calibrated free length always are)")
    p.add_argument("--controlled", action="store_true",
                   help="also with the linear K(s) loop, and P(K improves the weave)")
    p.add_argument("--out", type=Path, required=True, help="output directory")
    p.set_defaults(fn=cmd_uncertainty)

