"""Gradient-based design: ``optimise``."""


import json
import math
from pathlib import Path

from ._common import (
    add_model_options,
    check_out,
    emit,
    model_from_args,
)


def cmd_optimise(args):
    from ..studies import run_front, run_landscape, run_study

    if args.method is None:  # the protocol's solver; the robust design's is Adam
        args.method = "adam" if args.robust is not None else "slsqp"
    if args.steps is None:  # the budget of the protocol's solver
        args.steps = 30 if args.method == "slsqp" else 200
    if not 1 <= args.steps <= 10_000:
        raise ValueError(f"`--steps` must lie in [1, 10000], got {args.steps}")
    if not 0 < args.lr <= 0.5:
        raise ValueError(f"`--lr` must lie in (0, 0.5] (fraction of each bound range per "
                         f"step), got {args.lr}")
    check_out(args)
    if args.transient:
        bad = [f for f, on in (("--study scheduled", args.study == "scheduled"),
                               ("--robust", args.robust is not None),
                               ("--starts", args.starts is not None),
                               ("--front", args.front), ("--landscape", args.landscape),
                               ("--method adam",
                                args.method != "slsqp" and args.robust is None)) if on]
        if bad:
            raise ValueError(f"`--transient` optimises a fixed family by the minimax from "
                             f"`--start`: drop {', '.join(bad)}")
        if args.start is None:
            raise ValueError("`--transient` starts from the family's default-protocol "
                             "optimum: pass `--start` with its *_summary.json")
    if args.robust is None and (args.robust_references != "per_set"
                                or args.robust_start != "paper"):
        raise ValueError("`--robust-references` and `--robust-start` go with `--robust`")
    if not args.transient and (args.transient_floor != "paper"
                               or args.transient_limits != "paper"):
        raise ValueError("`--transient-floor` and `--transient-limits` go with `--transient`")
    if args.study == "scheduled":
        return _scheduled(args)
    if args.robust is not None:
        if args.start is None:
            raise ValueError("`--robust` starts from a nominal optimum: pass `--start` with "
                             "its *_summary.json")
        if not 1 <= args.robust <= 256 or not 1 <= args.held_out <= 1024:
            raise ValueError(f"`--robust` must lie in [1, 256] and `--held-out` in "
                             f"[1, 1024], got {args.robust}, {args.held_out}")
        if args.starts is not None or args.landscape or args.no_stop or args.front:
            raise ValueError("`--robust` takes neither `--starts`, `--landscape`, "
                             "`--front` nor `--no-stop`")
        if args.method != "adam":
            raise ValueError("`--robust` optimises by `--method adam` only")
    if args.front and args.actuator_limits != "envelope":
        raise ValueError("`--front` scales the envelope budget: use it with "
                         "--actuator-limits envelope")
    if args.starts is not None and args.start is not None:
        raise ValueError("`--starts` (the multi-start study) and `--start` exclude each other")
    if args.starts is not None and not 0 <= args.starts <= 64:
        raise ValueError(f"`--starts` must lie in [0, 64], got {args.starts}")
    model, src = model_from_args(args)
    x0 = cont = None
    if args.start is not None:
        from ...design import DESIGN_VARS, check_design, continuation_of, design_vector

        try:
            prev = json.loads(Path(args.start).read_text())
            xs = prev["optimised"]["x"]
            try:
                # a summary from before the blend gains existed: those at the paper's (0)
                x0 = check_design(design_vector({k: v for k, v in xs.items()
                                                 if k in DESIGN_VARS}))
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
    from ...design import SLSQP, Adam, StopRule, design_vector

    if args.robust is not None:
        return _robust(args, model, src)
    stop = None if args.no_stop else StopRule()
    solver = (SLSQP(steps=args.steps, stop=stop) if args.method == "slsqp" else
              Adam(steps=args.steps, learning_rate=args.lr, stop=stop))
    starts = ({"start": (design_vector() if x0 is None else x0, cont)}
              if args.starts is None else args.starts)
    transient = None
    if args.transient:
        if prev.get("study") != args.study:
            raise ValueError(f"`--start` {args.start} is a {prev.get('study')!r} study; the "
                             f"transient protocol starts from the {args.study!r} family's "
                             f"own default-protocol optimum")
        # the linear floor: the paper design's worst case on the optimisation points
        # (default), the start's own, or none (docs/design.md "The transient protocol")
        tag = {"paper": "paper", "start": "optimised"}.get(args.transient_floor)
        floor = None if tag is None else prev.get(tag, {}).get("opt_grid_worst_weave_zeta")
        if tag is not None and not (isinstance(floor, float) and math.isfinite(floor)):
            raise ValueError(f"`--start` {args.start} has no finite "
                             f"{tag}.opt_grid_worst_weave_zeta for the linear floor "
                             f"(or pass --transient-floor none)")
        transient = {"worst_zeta_min": floor, "limits": args.transient_limits}
    shared = {}
    s = run_study(args.study, args.out, model=model, solver=solver, starts=starts,
                  seed=args.seed, options=_loss_options(args), forced=not args.no_forced,
                  progress=not args.json, shared=shared, transient=transient)
    lp = shared["loci_paper"]
    s.pop("continuation", None)
    if args.front:
        # the front's protocol: from the paper's design at the paper's demand, the
        # minimax with this run's budget (docs/design.md "Pareto fronts")
        s["front"] = run_front(args.out, studies=(args.study,), params=model.params,
                               loci_paper=lp, progress=not args.json,
                               actuator_path=model.actuator_path,
                               steps=args.steps if args.method == "slsqp" else 30)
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
    cv = s["convergence"]
    starts = "\n".join(
        f"start {r['name']:10s} " + (f"error: {r['error']}" if r["error"] else
                                     f"worst weave zeta {r['start_worst_weave_zeta']:.4f} -> "
                                     f"{r['opt_grid_worst_weave_zeta']:.4f} (opt grid), "
                                     f"{'feasible' if r['feasible'] else 'infeasible'}, "
                                     f"{r['stop_reason']} after {r['steps']} steps")
        for r in s["starts"])
    text = (f"study {args.study} ({src}; actuator path {model.actuator_path}), "
            f"budget {args.steps} steps, optimise {s['optimise_s']:.1f} s, setup "
            f"{s['setup_s']:.1f} s\n{starts}\nbest start {s['best_start']}: "
            f"{cv['stop_reason']} after {cv['steps']} steps\n" + "\n".join(rows)
            + f"\nwritten to {args.out}")
    if transient is not None:
        tr = s["transient"]
        text += "".join(
            f"\ntransient {tag:10s} sigma_w {v['weave_sigma_1_s']:.4f} 1/s, at the d limit "
            f"{v['time_at_da_limit_s']:.3f} s, at the da_dot limit "
            f"{v['time_at_va_limit_s']:.3f} s"
            for tag, v in (("paper", tr["paper"]), ("start", tr["starts"].get("start")),
                           ("optimised", tr["optimised"])) if v is not None)
    for tag in ("paper", "optimised"):
        s[tag]["verification"].pop("zeta_weave", None)
        s[tag]["verification"].pop("zeta_wobble", None)
    emit(args, s, text)


def _scheduled(args):
    """``--study scheduled``: app.run_study of the scheduled family (the default protocol
    only), from the paper's design and from ``--start``'s K(s) optimum; ``--front`` adds
    its front."""
    from ..studies import run_front, run_study

    off = [o for o, on in (("--robust", args.robust is not None),
                           ("--starts", args.starts is not None),
                           ("--landscape", args.landscape), ("--no-stop", args.no_stop),
                           ("--no-forced", args.no_forced),
                           ("--no-forced-weave", not args.forced_weave),
                           ("--method adam", args.method != "slsqp"),
                           ("--actuator-limits " + args.actuator_limits,
                            args.actuator_limits != "envelope"),
                           ("--penalty", args.penalty != 0.1)) if on]
    if off:
        raise ValueError(f"`--study scheduled` runs the default protocol (docs/design.md "
                         f"\"The scheduled family\"); it does not take {', '.join(off)}")
    model, src = model_from_args(args)
    ks = None
    if args.start is not None:
        try:
            ks = json.loads(Path(args.start).read_text())
            ok = ks.get("study") == "compensator" and "x" in ks["optimised"]
        except (OSError, KeyError, TypeError, AttributeError, UnicodeDecodeError,
                json.JSONDecodeError):
            ok = False
        if not ok:
            raise ValueError(f"`--start` with `--study scheduled` must be the "
                             f"compensator_summary.json of a K(s) study, got {args.start}")
        if ks.get("actuator_path") != model.actuator_path:
            raise ValueError(f"`--start` {args.start} was optimised on actuator path "
                             f"{ks.get('actuator_path')!r}, this run is on "
                             f"{model.actuator_path!r}")
    from ...design import SLSQP, StopRule, continuation_of, design_vector

    starts = {"paper": (design_vector(), None)}
    if ks is not None:  # the K(s) optimum as a constant schedule, on its own path's modes
        starts["compensator_optimum"] = (design_vector(ks["optimised"]["x"]),
                                         continuation_of(ks) if "continuation" in ks else None)
    s = run_study("scheduled", args.out, model=model,
                  solver=SLSQP(steps=args.steps, stop=StopRule()), starts=starts,
                  progress=not args.json)
    if args.front:
        s["front"] = run_front(args.out, studies=("scheduled",), params=model.params,
                               progress=not args.json, actuator_path=model.actuator_path,
                               steps=args.steps, extend=True)
    s.pop("continuation", None)
    cv = s["convergence"]
    rows = [f"{tag:10s} worst weave zeta {s[tag]['verification']['worst_weave_zeta']:.4f} "
            f"(opt grid {s[tag]['opt_grid_worst_weave_zeta']:.4f}), forced half time "
            f"{s[tag]['forced']['ctl_half_time_s']:.3f} s" for tag in ("paper", "optimised")]
    text = (f"study scheduled ({src}; actuator path {model.actuator_path}), best start "
            f"{s['best_start']}: {cv['stop_reason']} after {cv['steps']} steps\n"
            + "\n".join(rows) + f"\nwritten to {args.out}")
    for tag in ("paper", "optimised"):
        s[tag]["verification"].pop("zeta_weave", None)
        s[tag]["verification"].pop("zeta_wobble", None)
    emit(args, s, text)


def _loss_options(args):
    if not (math.isfinite(args.penalty) and args.penalty > 0):
        raise ValueError(f"`--penalty` must be finite and > 0, got {args.penalty}")
    return {"actuator_limits": args.actuator_limits, "forced_weave": args.forced_weave,
            "penalty": args.penalty}


def _robust(args, model, src):
    from ..studies import run_robust_study

    nominal = json.loads(Path(args.start).read_text())
    was = nominal.get("actuator_limits", {}).get("mode", "relative")
    if was != args.actuator_limits:
        raise ValueError(f"`--start` {args.start} was optimised with --actuator-limits {was}, "
                         f"this run uses {args.actuator_limits}: pass --actuator-limits {was}")
    fw = bool(nominal.get("config", {}).get("forced_weave", False))
    if fw != args.forced_weave:
        raise ValueError(f"`--start` {args.start} was optimised "
                         f"{'with' if fw else 'without'} --forced-weave: pass the same")
    pen = nominal.get("config", {}).get("penalty", 0.1)
    if pen != args.penalty:
        raise ValueError(f"`--start` {args.start} was optimised with --penalty {pen}, this "
                         f"run uses {args.penalty}: pass --penalty {pen}")
    if nominal.get("study") != args.study:
        raise ValueError(f"`--start` {args.start} is a {nominal.get('study')!r} study; the "
                         f"robust design keeps its free variables: pass --study "
                         f"{nominal.get('study')}")
    s = run_robust_study(args.out, nominal, params=model.params, n_train=args.robust,
                         n_test=args.held_out, seed=args.seed, steps=args.steps,
                         learning_rate=args.lr, progress=not args.json,
                         actuator_path=model.actuator_path,
                         loss_options=_loss_options(args),
                         references=args.robust_references,
                         start=args.robust_start)
    rows = [f"{k:16s} P(better than no control) {v['p_better_than_no_control']:.2f}, "
            f"P(weave stable) {v['p_weave_stable']:.2f}, P(wobble stable) "
            f"{v['p_wobble_stable']:.2f}, P(all stable) {v['p_stable']:.2f}, worst-case "
            f"zeta 10/50/90 % " + "/".join(f"{q:.4f}" for q in v["quantiles"].values())
            + f", weave renamed on {v['n_sets_weave_renamed']} sets"
            for k, v in s["held_out"].items()]
    cv = s["convergence"]
    text = (f"robust design ({src}; actuator path {model.actuator_path}), {args.robust} "
            f"training sets, {args.held_out} held out; {cv['stop_reason']} after "
            f"{cv['steps']} steps\n" + "\n".join(rows) + f"\nwritten to {args.out}")
    text = text.replace("\nwritten", f"\n{s['n_test_kept']} of {args.held_out} held-out sets "
                                      f"trim\nwritten")
    s.pop("held_out_worst")
    emit(args, s, text)


def add_parsers(sub):
    p = sub.add_parser("optimise", help="gradient-based design optimisation (optax)")
    add_model_options(p, speed=False, da0=False, design=False)
    p.add_argument("--study", choices=("compensator", "blended", "geometry", "scheduled"),
                   required=True,
                   help="compensator: K(s)'s kc, zeta, omega and da0; blended: those + "
                        "the roll- and steer-rate gains (control.BlendedCompensator); "
                        "geometry: K(s) + the p13, p21 mounts; scheduled: K(s) with kc, "
                        "zeta, omega, da0 scheduled on the measured speed and roll "
                        "(--start: a K(s) study's summary as a second start)")
    p.add_argument("--out", type=Path, required=True, help="output directory")
    p.add_argument("--steps", type=int, default=None,
                   help="iterations per start at most (the budget; see --no-stop): "
                        "trust-region iterations with --method slsqp (default 30), Adam "
                        "steps with --method adam (default 200)")
    p.add_argument("--starts", type=int, default=None, metavar="N",
                   help="multi-start study: the paper's design, no control (K = 0) and N "
                        "random starts (seeded by --seed); default: one start")
    p.add_argument("--seed", type=int, default=0, help="seed of the random starts")
    p.add_argument("--no-stop", action="store_true",
                   help="run every step instead of stopping on the stationarity test "
                        "(projected gradient < 1e-4, or over 10 steps both the worst case "
                        "gaining and the loss falling < 1e-4)")
    p.add_argument("--actuator-limits", choices=("envelope", "relative", "absolute"),
                   default="envelope",
                   help="the demand budget (linear steady-state proxies under the 5 mm / "
                        "27.7 rad/s road): envelope (default): travel, rate, force and "
                        "power amplitude at every grid point <= the paper design's largest; "
                        "relative: at 75 m/s, 15 deg <= the paper design's there; absolute: "
                        "at 75 m/s, 15 deg travel |da0| + |da - da0| <= 25 mm and rate <= "
                        "1.15 m/s, force and power <= the paper design's")
    p.add_argument("--forced-weave", dest="forced_weave", action="store_true", default=True,
                   help="require the weave damping ratio at 75 m/s, 15 deg (the forced "
                        "run's condition) to be at least the paper design's there (default)")
    p.add_argument("--no-forced-weave", dest="forced_weave", action="store_false",
                   help="drop that design-point constraint")
    p.add_argument("--method", choices=("slsqp", "adam"), default=None,
                   help="slsqp (default): the true worst case maximised under the "
                        "constraints by SLSQP in trust regions, stopped on the KKT "
                        "residual; adam (the default with --robust): projected Adam on "
                        "the penalised loss")
    p.add_argument("--penalty", type=float, default=0.1,
                   help="weight of the squared constraint violations in the loss (> 0)")
    p.add_argument("--start", type=Path, default=None,
                   help="start from the optimum in this *_summary.json (default: paper)")
    p.add_argument("--robust", type=int, default=None, metavar="N",
                   help="robust design from --start's optimum: the mean worst case over N "
                        "parameter sets drawn from the provenance (seed --seed)")
    p.add_argument("--held-out", type=int, default=32, metavar="M",
                   help="with --robust: the held-out draws the designs are compared on")
    p.add_argument("--robust-references", choices=("per_set", "nominal"), default="per_set",
                   help="with --robust: each drawn machine's design-point weave reference: "
                        "the paper design's on that machine (default) or the nominal "
                        "machine's on every set")
    p.add_argument("--robust-start", choices=("paper", "nominal"), default="paper",
                   help="with --robust: start from the paper's design (default; feasible "
                        "on every set under per-set references) or --start's optimum")
    p.add_argument("--lr", type=float, default=0.03,
                   help="Adam step, fraction of each variable's bound range")
    p.add_argument("--no-forced", action="store_true",
                   help="skip the nonlinear forced runs of both designs")
    p.add_argument("--front", action="store_true",
                   help="also the Pareto front of the study's family (worst-case weave "
                        "damping against the demand budget, 0.238-2 x the paper design's) "
                        "with the full-state reference: front.json, pareto.png")
    p.add_argument("--transient", action="store_true",
                   help="the forced run at 75 m/s, 15 deg as the objective: its weave decay "
                        "rate maximised from --start (the family's default-protocol "
                        "optimum) under the protocol's constraints (docs/design.md \"The "
                        "transient protocol\")")
    p.add_argument("--transient-floor", choices=("paper", "start", "none"), default="paper",
                   help="with --transient: the linear worst-case weave zeta on the "
                        "optimisation points at least the paper design's there (default), "
                        "--start's own (its optimum: no room left) or free")
    p.add_argument("--transient-limits", choices=("paper", "none"), default="paper",
                   help="with --transient: the times at the travel and rate limits in the "
                        "run at most the paper design's (default) or free")
    p.add_argument("--landscape", action="store_true",
                   help="also the kc x omega heat map and the da0 line")
    p.set_defaults(fn=cmd_optimise)

