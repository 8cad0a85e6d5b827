"""The design studies with their files: ``run_study`` and ``run_landscape`` write the
histories, summaries, arrays and figures behind ``motovg optimise`` and the design rows of
``motovg reproduce`` (protocol in docs/design.md; the computations in
:mod:`motovg_jax.design`)."""

import dataclasses
import time
from pathlib import Path

import equinox as eqx
import jax.numpy as jnp
import numpy as np

from ..analysis import damping_ratio
from ..design import (
    BOUNDS,
    DEFAULT_GRID,
    DESIGN_VARS,
    FAMILIES,
    OUTPUT_NAMES,
    ROLLS_DEG,
    SCHEDULED_FAMILY,
    SLSQP,
    STUDIES,
    Adam,
    DesignProblem,
    StartResult,
    StopRule,
    best_start,
    check_design,
    continue_spec,
    convergence,
    design_dict,
    design_loci,
    design_vector,
    forced_metrics,
    forced_window_peaks,
    loci_metrics,
    named_values,
    optimise,
    setup_problem,
    start_designs,
)
from .io import save_figure, save_npz, source_commit, write_json


def _study_model(out_dir, params, actuator_path):
    """The output folder (created) and the studies' model: ``params`` (default the
    calibrated set) on ``actuator_path`` (default the models' default)."""
    from ..models import DEFAULT_ACTUATOR_PATH, SELModel
    from ..params import calibrated_parameters

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    return out, SELModel(calibrated_parameters() if params is None else params,
                         actuator_path=actuator_path or DEFAULT_ACTUATOR_PATH)


def _protocol_record(cfg, grid, spec):
    """A study summary's grids, loss configuration, actuator limits and compensator-mode
    selection."""
    return {"compensator_mode": spec.compensator_mode,
            "optimisation_grid": {"rolls_deg": list(ROLLS_DEG),
                                  "speeds_m_s": grid.speeds_m_s[list(grid.opt_speed_index)]
                                  .tolist()},
            "verification_grid": {"rolls_deg": list(ROLLS_DEG),
                                  "speeds_m_s": grid.speeds_m_s.tolist()},
            "config": {k: getattr(cfg, k) for k in (
                "tau", "wobble_margin", "zeta_comp_min", "ride_tol_rad", "da_ratio",
                "va_ratio", "force_ratio", "power_ratio", "da_ref_m", "va_ref_m_s",
                "force_ref_N", "power_ref_W", "penalty", "forced_weave",
                "forced_weave_ref")},
            "actuator_limits": {"mode": cfg.actuator_limits, "da_limit_m": cfg.da_limit_m,
                                "va_limit_m_s": cfg.va_limit_m_s}}


def _design_record(ev, loci, loci_paper, cfg, grid):
    """A design's entries in a study summary: its evaluation on the optimisation grid
    (worst case, violations, the proxies at the forced point and their largest) and its
    verification on the verification grid."""
    k = cfg.forcing_index
    return dict(
        opt_grid_worst_weave_zeta=ev.worst_weave_zeta,
        opt_grid_max_violation=ev.max_violation,
        opt_grid_violations={g: float(np.max(v)) for g, v in ev.constraints.items()},
        proxies_75_15={n: float(ev.outputs[k, j]) for j, n in enumerate(OUTPUT_NAMES)},
        proxies_max={n: float(np.nanmax(np.asarray(ev.outputs)[:, j]))
                     for j, n in enumerate(OUTPUT_NAMES) if j >= 4},
        verification=loci_metrics(loci, loci_paper, grid))


def _row_of(hist, x, names):
    """The history row of the design ``x`` (the minimax's best is one of its iterates)."""
    want = dict(zip(names, np.asarray(x, dtype=float).tolist(), strict=True))
    for row in hist:
        if row["x"] == want:
            return row
    raise ValueError("the optimum is not among the history's iterates")


def _family_of(family):
    """A family object from itself or its study name (``STUDIES``' or "scheduled")."""
    if isinstance(family, str):
        if family == SCHEDULED_FAMILY.name:
            return SCHEDULED_FAMILY
        if family not in FAMILIES:
            raise ValueError(f"`family` must be one of {sorted(FAMILIES)} or "
                             f"{SCHEDULED_FAMILY.name!r} (or a family object), got {family!r}")
        return FAMILIES[family]
    if not hasattr(family, "free") or not hasattr(family, "name"):
        raise ValueError(f"`family` must be a design family (design.Family, "
                         f"design.ScheduledFamily) or its name, got {family!r}")
    return family


def _study_starts(prob, starts, seed):
    """``{name: (fixed design x, spec)}``: each start's fixed design with the mode
    references and trims continued onto it (see :func:`run_study`)."""
    fam = prob.family
    if starts is None:  # the family's default protocol
        starts = {"paper": (design_vector(), None)} if prob.scheduled else 2
    if not isinstance(starts, dict):
        starts = {n: (x, None) for n, x in start_designs(fam.free, int(starts), seed).items()}
    out = {}
    for name, (x, cont) in starts.items():
        x = check_design(np.asarray(x, dtype=float))
        if cont is not None:  # the references its own optimisation path ended with
            sp = eqx.tree_at(lambda q: (q.refs, q.y), prob.spec,
                             (jnp.asarray(cont["refs"]), jnp.asarray(cont["y"])))
        else:  # along the straight line from the paper's design, when the start is run
            sp = None  # (a failed continuation is that start's error)
        out[name] = (x, sp)
    return out


def run_study(family, out_dir, *, model=None, grid=DEFAULT_GRID, solver=None, starts=None,
              seed=0, options=None, forced=True, progress=True, shared=None,
              transient=None):
    """Optimise one design family on the default protocol (docs/design.md) and write its
    files: ``<name>_summary.json``, ``<name>_history.json``, the forced run's arrays and
    the figures (a scheduled family's schedule too) in ``out_dir``; returns the summary.
    The comparison is always against the paper's design, in the same model.

    ``family``: a family object (``design.KS_FAMILY``, ``BLENDED_FAMILY``,
    ``GEOMETRY_FAMILY``, ``SCHEDULED_FAMILY`` or a new one) or its name ("compensator",
    "blended", "geometry", "scheduled"). ``model``: the ``SELModel`` (None: the calibrated
    parameters on the default actuator path), recorded in the summary. ``grid``: the
    verification and optimisation grids (:data:`DEFAULT_GRID`; :data:`QUICK_GRID` for a
    first look). ``solver``: ``design.SLSQP`` (default: the minimax to its KKT stop in at
    most 30 trust-region iterations) or ``design.Adam`` (fixed families only).

    ``starts``: an integer n (fixed families) is the multi-start study: the paper's
    design, no control (K = 0) and n random designs
    (:func:`~motovg_jax.design.start_designs`, reproducible from ``seed``); a dict
    ``{name: (x, continuation)}`` gives the starts as fixed design vectors (a scheduled
    family starts from each one's constant schedule), each with the mode references and
    trims its own optimisation path left at ``x`` (``continuation``: the ``continuation``
    entry of a previous study's summary, :func:`~motovg_jax.design.continuation_of`) or
    None (continued along the straight line from the paper's design, which can swap close
    modes); None is the family's default protocol (n = 2 for a fixed family, the paper's
    design's constant schedule for a scheduled one). Every start's result is in the summary's
    ``starts``, the best feasible one verified on the verification grid (fresh trims) and,
    with ``forced``, in the nonlinear forced run; the summary's ``convergence`` says
    whether it met the solver's stop rule.

    ``options``: keyword arguments of :func:`~motovg_jax.design.setup_problem` beside the
    grid (``LossConfig``'s, e.g. ``{"actuator_limits": "relative"}``, and
    ``compensator_mode``); the defaults are the default protocol. ``shared``: a dict
    shared between the studies of one model and grid: the paper design's verification loci
    (``"loci_paper"``) and forced pair (``"forced_paper"``) are taken from it when there
    and stored in it when computed.

    ``transient``: None (the linear worst case is the objective) or a dict of
    :meth:`~motovg_jax.design.DesignProblem.with_transient`'s keywords
    (``worst_zeta_min``, ``limits``): the forced run's weave decay is the objective
    (docs/design.md "The transient protocol"; fixed families, ``design.SLSQP``); the
    summary's ``transient`` then holds the objective and the forced-run values of the
    paper's design, each start and the optimum."""
    from .plots import (
        plot_design_convergence,
        plot_design_forced,
        plot_design_loci,
        plot_schedule,
    )

    fam = _family_of(family)
    solver = SLSQP(steps=30, stop=StopRule()) if solver is None else solver
    if not hasattr(solver, "run"):
        raise ValueError(f"`solver` must be a design solver (design.SLSQP, design.Adam), "
                         f"got {solver!r}")
    if getattr(solver, "steps", 1) < 1:
        raise ValueError(f"`solver.steps` must be >= 1, got {solver.steps}")
    if hasattr(fam, "vector_names") and not isinstance(solver, SLSQP):
        raise ValueError(f"a scheduled family is optimised by the minimax: pass "
                         f"`solver=design.SLSQP(...)`, got {type(solver).__name__}")
    if isinstance(starts, dict):
        bad = [k for k, v in starts.items() if not (isinstance(v, tuple) and len(v) == 2)]
        if bad:
            raise ValueError(f"`starts` must map each name to (fixed design x, continuation "
                             f"or None), got {bad} otherwise")
    elif starts is not None:
        if hasattr(fam, "vector_names"):
            raise ValueError("`starts` for a scheduled family must be a dict {name: (x, "
                             "continuation)} of fixed designs (its random starts are not "
                             "defined)")
        if isinstance(starts, bool) or not isinstance(starts, int) or not 0 <= starts <= 64:
            raise ValueError(f"`starts` (random starts beside the paper's design and no "
                             f"control) must be an integer in [0, 64] or a dict, got "
                             f"{starts!r}")
    if transient is not None:
        if hasattr(fam, "vector_names") or not isinstance(solver, SLSQP):
            raise ValueError("`transient` takes a fixed family (compensator, blended, "
                             "geometry) and `solver=design.SLSQP(...)`")
        if not isinstance(transient, dict):
            raise ValueError(f"`transient` must be None or a dict of "
                             f"DesignProblem.with_transient's keywords, got {transient!r}")
        if not (isinstance(starts, dict) and len(starts) == 1):
            raise ValueError("`transient` starts from one design: pass `starts={name: (x, "
                             "continuation)}` with one entry (the family's default-protocol "
                             "optimum)")
    shared = {} if shared is None else shared
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    if model is None:
        _, model = _study_model(out, None, None)
    commit = source_commit()  # the tree this process runs
    t0 = time.perf_counter()
    xp = design_vector()
    if shared.get("loci_paper") is None:
        shared["loci_paper"] = design_loci(model, xp, progress, grid)
    loci_paper = shared["loci_paper"]
    prob = DesignProblem.from_loci(model, loci_paper, fam, grid=grid, **(options or {}))
    if transient is not None:  # its bounds from the paper's design on the paper's spec
        prob, transient_paper = prob.with_transient(**transient)
    spec, cfg = prob.spec, prob.cfg
    plan = _study_starts(prob, starts, seed)
    sched = prob.scheduled
    vec = fam.constant if sched else (lambda x: x)
    names = fam.vector_names if sched else DESIGN_VARS
    t_setup = time.perf_counter() - t0
    t1 = time.perf_counter()
    results = []
    for name, (x, sp) in plan.items():
        try:
            pr = prob.continued_to(x) if sp is None else dataclasses.replace(prob, spec=sp)
            best, hist = solver.run(pr, vec(x), progress)
        except ValueError as e:
            results.append(StartResult(name, vec(x), None, None, str(e).splitlines()[0]))
            continue
        results.append(StartResult(name, vec(x), best, hist))
    t_opt = time.perf_counter() - t1
    win = best_start(results)
    best, hist = win.best, win.history

    def named(x):
        return {n: float(v) for n, v in zip(names, x, strict=True)}

    ev_p = prob.evaluate(vec(xp))
    loci_opt = design_loci(model, best.x, progress, grid, family=fam)
    starts_summary = []
    for r in results:
        row = {"name": r.name, "start": named(r.x0), "error": r.error}
        if r.best is not None:
            row.update(x=named(r.best.x), opt_grid_worst_weave_zeta=r.best.worst_weave_zeta,
                       feasible=r.best.feasible, max_violation=r.best.max_violation,
                       start_worst_weave_zeta=r.history[0]["worst_weave_zeta"],
                       **convergence(r.history))
        starts_summary.append(row)
    summ = {"study": fam.name, "actuator_path": model.actuator_path, "commit": commit,
            "free": list(fam.free), "steps": getattr(solver, "steps", None),
            "solver": {"name": type(solver).__name__, **dataclasses.asdict(solver)},
            "method": "slsqp" if isinstance(solver, SLSQP) else "adam",
            "setup_s": t_setup, "optimise_s": t_opt,
            **_protocol_record(cfg, grid, spec),
            "start": named(win.x0), "best_start": win.name, "starts": starts_summary,
            "convergence": convergence(hist),
            "paper": {"x": design_dict(xp)}, "optimised": {"x": named(best.x)}}
    if isinstance(solver, Adam):
        summ["learning_rate"] = solver.learning_rate
    if transient is not None:
        summ["transient"] = {
            "objective": dataclasses.asdict(prob.transient),
            "paper": named_values(transient_paper),
            "starts": {r.name: r.history[0]["transient"] for r in results
                       if r.history is not None},
            "optimised": (row := _row_of(hist, best.x, names))["transient"]}
        # the minimax returns its start when no iterate met every constraint
        summ["transient"].update(optimised_feasible=row["feasible"],
                                 optimised_violations=row["transient_violations"],
                                 optimised_max_violation=row["max_violation"])
    if sched:
        summ["family"] = {"name": fam.name, "degrees": list(fam.degrees),
                          "coefficients": list(names)}
        pts = np.asarray(spec.speeds_m_s), np.asarray(spec.rolls_rad)
        summ["optimised"]["values_at_points"] = {
            "speeds_m_s": pts[0].tolist(), "rolls_deg": np.rad2deg(pts[1]).tolist(),
            **{p: v.tolist() for p, v in zip(("kc_m_rad", "zeta", "omega_rad_s", "da0_m"),
                                              fam.values(best.x, *pts).T, strict=True)}}
    for tag, ev, lo in (("paper", ev_p, loci_paper), ("optimised", best, loci_opt)):
        summ[tag].update(_design_record(ev, lo, loci_paper, cfg, grid))
    if forced:
        if shared.get("forced_paper") is None:
            shared["forced_paper"] = forced_metrics(model, xp)
        fp = shared["forced_paper"]
        fo = forced_metrics(model, best.x, family=fam)
        for tag, f, x, fm in (("paper", fp, xp, None), ("optimised", fo, best.x, fam)):
            summ[tag]["forced"] = {k: v for k, v in f[0].items() if k != "decay_error"}
            summ[tag]["forced"]["forcing_window"] = forced_window_peaks(f, x, family=fm)
        save_npz(out / f"{fam.name}_forced.npz",
                 **{f"{tag}_{k}": np.asarray(f[2][k]) for tag, f in (("paper", fp),
                                                                   ("optimised", fo))
                    for k in ("t_s", "roll", "steer", "yaw_rate", "u", "da_m", "va_m_s",
                              "actuator_force_N", "actuator_power_W") if k in f[2]},
                 uncontrolled_yaw_rate=np.asarray(fp[1]["yaw_rate"]))
        save_figure(plot_design_forced(fp[2], fo[2], fp[1], fp[0]["t_force_end_s"]),
                    out / f"{fam.name}_forced.png", dpi=120)
    hists = {r.name: r.history for r in results if r.history is not None}
    save_figure(plot_design_convergence(hists if len(plan) > 1 else hist,
                                        title=f"{fam.name} study"),
                out / f"{fam.name}_convergence.png", dpi=120)
    save_figure(plot_design_loci(loci_paper, loci_opt), out / f"{fam.name}_root_loci.png",
                dpi=120)
    if sched:
        save_figure(plot_schedule(fam, best.x, spec), out / f"{fam.name}_schedule.png",
                    dpi=120)
    write_json(out / f"{fam.name}_history.json",
               {"study": fam.name, "design_vars": list(names), "best_start": win.name,
                "history": hist, "starts": hists}, indent=1)
    summ["continuation"] = {"refs_re": best.eigenvalues.real.tolist(),
                            "refs_im": best.eigenvalues.imag.tolist(),
                            "y": best.trim_y.tolist()}
    # strict JSON (non-finite numbers null); an object it cannot write raises (TypeError)
    write_json(out / f"{fam.name}_summary.json", summ, indent=1)
    import matplotlib.pyplot as plt

    plt.close("all")
    return summ


#: the proxies the full-state reference is held to (``run_front``'s ``reference_demand``)
_REFERENCE_BUDGETS = {"all": ["da_amp_m", "va_amp_m_s", "force_peak_N", "power_peak_W"],
                      "travel": ["da_amp_m"]}

#: the demand ratios of the fronts (of the paper design's largest proxies over the grid):
#: 25 mm of d amplitude on the default machine (the demand that never saturates under the
#: road), half the paper's, the paper's and twice it
FRONT_RATIOS = (0.238, 0.5, 1.0, 2.0)


def run_front(out_dir, studies=("compensator", "blended"), ratios=FRONT_RATIOS, params=None,
              loci_paper=None, progress=True, grid=DEFAULT_GRID, actuator_path=None,
              steps=30, starts=None, reference=True, extend=False,
              compensator_mode="dominant", reference_demand="all"):
    """Pareto fronts (docs/design.md "Pareto fronts"): for each family in ``studies`` the
    minimax optimum at each demand ratio (:func:`~motovg_jax.design.demand_front`, from
    ``starts[study]`` — an ``x`` — or the paper's design, by continuation; ``"scheduled"``
    the scheduled family from the paper's design as a constant schedule), each verified
    on the verification grid with fresh trims; and the full-state reference
    (:func:`~motovg_jax.design.full_state_reference`) on the optimisation grid's points at
    the same budgets. Writes ``front.json`` and ``pareto.png``; returns the dict.
    ``extend``: add the families of ``studies`` to the ``front.json`` already in
    ``out_dir`` (same ratios; its other families and its reference kept, each family's
    commit in ``family_commits``) instead of starting a new one. ``compensator_mode``:
    the families' problems' (docs/design.md "The compensator mode"; recorded per family
    in ``compensator_modes``). ``reference_demand``: "all" holds the reference to the
    families' four budgets (d, da_dot, force, power; docs/design.md, the reference's
    second amendment), "travel" to the d budget alone; a kept reference held to other
    budgets is recomputed."""
    from ..design import demand_front, full_state_reference
    from .plots import plot_pareto

    if reference_demand not in ("all", "travel"):
        raise ValueError(f"`reference_demand` must be 'all' or 'travel', got "
                         f"{reference_demand!r}")
    if not studies and not extend:
        raise ValueError("`studies` is empty: name a family, or pass `extend=True` to "
                         "recompute the reference of an existing front.json")
    out, model = _study_model(out_dir, params, actuator_path)
    commit = source_commit()
    if loci_paper is None:
        loci_paper = design_loci(model, design_vector(), progress, grid)
    idx = list(grid.opt_speed_index)
    z0 = float(np.nanmin([damping_ratio(np.asarray(t["weave"])[idx])
                          for t in loci_paper["nominal"]]))
    res = {"commit": commit, "actuator_path": model.actuator_path,
           "ratios": sorted(float(r) for r in ratios),
           "no_control_opt_grid_worst_weave_zeta": z0, "families": {}}
    old_path = out / "front.json"
    if extend and old_path.exists():
        import json

        old = json.loads(old_path.read_text())
        if old["ratios"] != res["ratios"] or old["actuator_path"] != model.actuator_path:
            raise ValueError(f"`extend`: {old_path} has ratios {old['ratios']} on the "
                             f"{old['actuator_path']!r} path, not {res['ratios']} on "
                             f"{model.actuator_path!r}")
        fc = old.get("family_commits") or {f: old["commit"] for f in old["families"]}
        res = dict(old, families=dict(old["families"]), family_commits=fc)
        reference = reference and ("reference" not in old or old["reference"].get(
            "budgeted", ["da_amp_m"]) != _REFERENCE_BUDGETS[reference_demand]
            or np.ndim(old["reference"]["da0_m"]) == 0)
    t0 = time.perf_counter()
    bad = [s for s in studies if s not in STUDIES and s != SCHEDULED_FAMILY.name]
    if bad:
        raise ValueError(f"`studies` must name families of {sorted(STUDIES)} or "
                         f"{SCHEDULED_FAMILY.name!r}, got {bad}")
    for study in studies:
        fam = SCHEDULED_FAMILY if study == SCHEDULED_FAMILY.name else None
        if fam is not None:  # the paper's design as a constant schedule, by continuation
            prob = DesignProblem.from_loci(model, loci_paper, fam, grid=grid,
                                           compensator_mode=compensator_mode)
            cfg = prob.cfg
            pts = prob.front(ratios, solver=SLSQP(steps=steps, stop=StopRule()),
                             progress=progress)
        else:
            free = STUDIES[study]
            spec, cfg, sref = setup_problem(model, loci_paper, free, grid=grid,
                                            compensator_mode=compensator_mode)
            x0 = (None if not starts or study not in starts
                  else np.asarray(starts[study], float))
            if x0 is not None:
                spec = continue_spec(model, spec, cfg, sref, design_vector(), x0, free=free)
            pts = demand_front(model, spec, cfg, sref, ratios, x0=x0, free=free,
                               steps=steps, stop=StopRule(), progress=progress)
        rows = []
        for fp in pts:
            row = fp.summary()
            row["verification"] = {k: v for k, v in loci_metrics(
                design_loci(model, fp.best.x, progress, grid, family=fam), loci_paper,
                grid).items() if k not in ("zeta_weave", "zeta_wobble")}
            rows.append(row)
        res["families"][study] = rows
        res.setdefault("compensator_modes", {})[study] = compensator_mode
        if "family_commits" in res:
            res["family_commits"][study] = commit
        res["paper_demand"] = {"da_amp_m": cfg.da_ref_m, "va_amp_m_s": cfg.va_ref_m_s,
                               "force_peak_N": cfg.force_ref_N, "power_peak_W": cfg.power_ref_W}
    res["families_s"] = time.perf_counter() - t0
    if reference:
        t1 = time.perf_counter()
        # the families' budgets: r x the paper design's largest proxies over the grid
        _, cfg, _ = setup_problem(model, loci_paper, STUDIES["compensator"], grid=grid)
        budgets = [{"budget_m": r * cfg.da_ref_m} if reference_demand == "travel" else
                   {"budget_m": r * cfg.da_ref_m, "rate_budget_m_s": r * cfg.va_ref_m_s,
                    "force_budget_N": r * cfg.force_ref_N,
                    "power_budget_W": r * cfg.power_ref_W} for r in res["ratios"]]
        ref = full_state_reference(model, grid.speeds_m_s, np.deg2rad(ROLLS_DEG),
                                   speed_index=grid.opt_speed_index, progress=progress)
        res["reference"] = ref.summary(budgets)
        res["reference_s"] = time.perf_counter() - t1
        res["reference_commit"] = commit
    if "reference" in res:
        for rows in res["families"].values():  # the fraction of the reference's gain
            for row, rr in zip(rows, res["reference"]["front"], strict=True):
                gain = rr["worst_weave_zeta"] - z0
                row["fraction_of_reference"] = ((row["opt_grid_worst_weave_zeta"] - z0) / gain
                                                if gain > 0 and row["feasible"] else None)
    write_json(out / "front.json", res, indent=1)
    save_figure(plot_pareto(res), out / "pareto.png", dpi=120)
    import matplotlib.pyplot as plt

    plt.close("all")
    return res


def run_landscape(out_dir, params=None, loci_paper=None, n_kc=15, n_omega=15,
                  da0_values_m=None, progress=True, grid=DEFAULT_GRID, actuator_path=None):
    """Worst-case weave damping over a kc x omega grid (zeta = 0.5, da0 = 15 mm, shipped
    geometry) on the optimisation grid's points, in one vmapped call; and along da0
    (continuation). Writes ``landscape.json`` and ``landscape.png``. ``actuator_path`` as
    :func:`run_study`."""
    from ..design import da0_line, kc_omega_landscape
    from .plots import plot_landscape

    out, model = _study_model(out_dir, params, actuator_path)
    xp = design_vector()
    if loci_paper is None:
        loci_paper = design_loci(model, xp, progress, grid)
    spec, cfg, sref = setup_problem(model, loci_paper, grid=grid)
    lines = loci_paper["lines"]
    idx = list(grid.opt_speed_index)
    A = np.concatenate([np.asarray(ln.A[0])[idx] for ln in lines])
    B = np.concatenate([np.asarray(ln.B[0])[idx] for ln in lines])
    t0 = time.perf_counter()
    land = kc_omega_landscape(A, B, np.asarray(spec.refs)[:, 0], lines[0].lin_state_names,
                              lines[0].input_names, np.linspace(*BOUNDS["kc_m_rad"], n_kc),
                              np.geomspace(*BOUNDS["omega_rad_s"], n_omega),
                              groups=np.repeat(np.arange(len(lines)), len(idx)))
    t_land = time.perf_counter() - t0
    da0s = np.linspace(*BOUNDS["da0_m"], 5) if da0_values_m is None else da0_values_m
    line = da0_line(model, spec, cfg, sref, xp, da0s)
    res = {"actuator_path": model.actuator_path,
           "kc_omega": {k: np.asarray(v).tolist() for k, v in land.items() if k != "zeta"},
           "kc_omega_s": t_land, "n_points": int(A.shape[0]),
           "da0": {"da0_m": line["da0_m"].tolist(), "worst": line["worst"].tolist()}}
    write_json(out / "landscape.json", res, indent=1)
    save_figure(plot_landscape(land, line, [f"roll {r:g} deg" for r in ROLLS_DEG]),
                out / "landscape.png", dpi=120)
    import matplotlib.pyplot as plt

    plt.close("all")
    return res


def history_to_json(hist, path, extra=None):
    """Write the optimiser history as strict JSON (a non-finite value is null), atomically."""
    write_json(path, {"history": hist, **(extra or {})}, indent=1)


def run_robust_study(out_dir, nominal_summary, params=None, n_train=8, n_test=32, seed=0,
                     steps=200, learning_rate=0.03, loci_paper=None, progress=True,
                     grid=DEFAULT_GRID, actuator_path=None, loss_options=None, scale=1.0,
                     references="per_set", check_names=True, start="paper"):
    """Robust design (docs/design.md, "Robust design"): from the nominal optimum in
    ``nominal_summary`` (a ``*_summary.json`` dict of :func:`run_study`, its study's free
    variables), optimise the mean over ``n_train`` parameter sets drawn from the
    provenance (:func:`~motovg_jax.params.sample_parameters`, ``seed``, ``scale``) of the
    worst-case weave damping, feasible on every set; then report on ``n_test`` other draws
    (held out) for no control, the paper's design, the nominal and the robust optimum.
    ``references``: each set's design-point weave reference
    (:data:`~motovg_jax.design.REFERENCE_RULES`, default the paper design's on that
    machine); ``check_names``: the held-out report names the weave and the wobble by
    their shapes at every point (docs/design.md "Robust design, second protocol").
    ``start``: the robust optimisation's start, ``"paper"`` (default: the paper's design,
    feasible on every set under per-set references) or ``"nominal"`` (the nominal
    optimum). Writes ``robust_summary.json``, ``robust_history.json`` and ``robust_heldout.png``;
    returns the summary dict."""
    from ..design import (
        NO_CONTROL_DESIGN,
        StopRule,
        continue_spec,
        robust_report,
        robust_sets,
        sample_models,
    )
    from ..params import sample_parameters
    from .plots import plot_design_convergence, plot_robust_report

    if not (1 <= n_train <= 256 and 1 <= n_test <= 1024):
        raise ValueError(f"`n_train` must lie in [1, 256] and `n_test` in [1, 1024], got "
                         f"{n_train}, {n_test}")
    out, model = _study_model(out_dir, params, actuator_path)
    commit = source_commit()  # the tree this process runs
    if nominal_summary.get("actuator_path") != model.actuator_path:
        raise ValueError(f"`nominal_summary` is on actuator path "
                         f"{nominal_summary.get('actuator_path')!r}, this study on "
                         f"{model.actuator_path!r}")
    free = tuple(nominal_summary["free"])
    x_nom = design_vector(nominal_summary["optimised"]["x"])
    if start not in ("paper", "nominal"):
        raise ValueError(f"`start` must be 'paper' or 'nominal', got {start!r}")
    xp = design_vector()
    t0 = time.perf_counter()
    if loci_paper is None:
        loci_paper = design_loci(model, xp, progress, grid)
    spec, cfg, sref = setup_problem(model, loci_paper, free, grid=grid,
                                    **(loss_options or {}))
    samples = sample_parameters(model.params, n_train + n_test, seed=seed, scale=scale)
    models = sample_models(model, samples)
    train = robust_sets(model, spec, cfg, sref, models[:n_train], free=free,
                        progress=progress, on_failure="skip", references=references)
    test = robust_sets(model, spec, cfg, sref, models[n_train:], free=free,
                       progress=progress, on_failure="skip", references=references)
    if not train or not test:
        raise ValueError(f"every training or every held-out parameter set failed to trim "
                         f"({len(train)} of {n_train}, {len(test)} of {n_test} kept): "
                         "lower `scale` or fix the parameters with the widest spread")
    t_sets = time.perf_counter() - t0
    # the training sets' references continued from the paper's design to the start
    x0 = xp if start == "paper" else x_nom
    sets0 = []
    kept = [j for j in range(n_train) if j not in {i for i, _ in train.skipped}]
    for j, p in zip(kept, train, strict=True):
        if start == "paper":  # the sets' own references are the paper design's
            sets0.append(p)
            continue
        try:
            sets0.append(dataclasses.replace(p, spec=continue_spec(
                p.model, p.spec, p.cfg, p.swingarm_ref, xp, x_nom, free=free)))
        except ValueError as e:  # the nominal optimum does not trim on this machine
            train.skipped.append((j, "the nominal optimum: " + str(e).splitlines()[0][:180]))
    if not sets0:
        raise ValueError("the nominal optimum does not trim on any training set")
    t1 = time.perf_counter()
    best, hist = optimise(model, spec, cfg, sref, x0=x0, free=free, steps=steps,
                          learning_rate=learning_rate, progress=progress, stop=StopRule(),
                          robust=sets0)
    n_train_used = len(sets0)
    t_opt = time.perf_counter() - t1
    designs = {"no_control": design_vector(dict(NO_CONTROL_DESIGN, da0_m=float(xp[3]))),
               "paper": xp, "nominal_optimum": x_nom, "robust_optimum": best.x}
    rep = robust_report(test, designs, free=free, progress=progress,
                        check_names=check_names)
    # the robust optimum on the nominal machine: the verification grid and the forced run
    loci = design_loci(model, best.x, progress, grid)
    f = forced_metrics(model, best.x)
    forced = {k: v for k, v in f[0].items() if k != "decay_error"}
    forced["forcing_window"] = forced_window_peaks(f, best.x)
    summ = {"study": "robust", "actuator_path": model.actuator_path, "commit": commit,
            "free": list(free),
            "seed": seed, "references": references, "check_names": check_names,
            "start": start,
            "scale": scale, "n_train": n_train, "n_test": n_test,
            "sampled_keys": list(samples.sampled), "rejected_draws": samples.rejected,
            "skipped_sets": {"train": [list(t) for t in train.skipped],
                             "held_out": [[j + n_train, w] for j, w in test.skipped]},
            "n_train_kept": n_train_used, "n_test_kept": len(test),
            "sets_s": t_sets, "optimise_s": t_opt,
            "convergence": convergence(hist), "designs": {k: design_dict(v)
                                                          for k, v in designs.items()},
            "train": {"mean_worst_weave_zeta": best.worst_weave_zeta,
                      "worst_per_set": (best.worst_per_set.tolist()
                                        if hasattr(best, "worst_per_set")
                                        else [best.worst_weave_zeta]),
                      "feasible": best.feasible},
            "optimised": {"x": design_dict(best.x),
                          "verification": loci_metrics(loci, loci_paper, grid),
                          "forced": forced},
            "held_out": rep.summary(),
            "held_out_worst": {k: np.asarray(v).tolist() for k, v in rep.worst.items()}}
    if check_names:
        summ["held_out_per_set"] = {
            f: {k: np.asarray(v).tolist() for k, v in getattr(rep, f).items()}
            for f in ("worst_followed", "renamed", "wobble_renamed", "weave_stable",
                      "wobble_stable")}
    write_json(out / "robust_summary.json", summ, indent=1)
    write_json(out / "robust_history.json", {"history": hist}, indent=1)
    save_figure(plot_robust_report(rep.worst, f"held-out sets ({n_test}), actuator path "
                                               f"{model.actuator_path}"),
                out / "robust_heldout.png", dpi=120)
    save_figure(plot_design_convergence(hist, title="robust design"),
                out / "robust_convergence.png", dpi=120)
    import matplotlib.pyplot as plt

    plt.close("all")
    return summ
