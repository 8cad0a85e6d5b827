"""Build (and execute) notebooks/03_design_optimisation.ipynb. Run from the repo root."""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))
from _nb import code, md, write_executed  # noqa: E402

cells = [
    md("# 03 — Differentiable design optimisation\n\n"
       "Gradients of the closed-loop weave damping w.r.t. the compensator (kc, ζ, ω), the "
       "actuator offset da0 and the variable-geometry mechanism (the spring/actuator mounts "
       "p13 and p21), the default protocol's minimax and a Pareto front. A *small* problem "
       "(two operating points) so that the notebook runs in minutes; the full studies are "
       "`studies/optimise_compensator.py` and `studies/optimise_geometry.py` (docs/design.md). "
       "float64 throughout."),
    code("%matplotlib inline\nimport time\n\nimport numpy as np\nfrom IPython.display import display\n\n"
         "import motovg_jax as mv\n"
         "from motovg_jax import design as D\nfrom motovg_jax.app import plots\n"
         "from motovg_jax.models import SELModel\n\n"
         "mv.enable_compilation_cache()\nmodel = SELModel(mv.calibrated_parameters())\n"
         "for k in D.DESIGN_VARS:\n"
         "    print(f'{k:12s} paper {D.PAPER_DESIGN[k]:+8.4f}   bounds {D.BOUNDS[k]}')"),
    md("## The problem\nTwo operating points (75 m/s at 15°, 65 m/s at 30°). `spec_at_points` "
       "trims them, names the modes and takes the closed-loop weave, wobble and compensator "
       "eigenvalues as references. `make_config` fixes the actuator references (the paper "
       "design's linear proxies at the forced condition, point 0) and the ride-height "
       "reference."),
    code("points = [(75.0, np.deg2rad(15.0)), (65.0, np.deg2rad(30.0))]\n"
         "spec = D.spec_at_points(model, points)\n"
         "t0 = time.time()\n"
         "cfg, sref = D.make_config(model, spec, forcing_index=0)\n"
         "print(f'{time.time() - t0:.0f} s (compiles the value + Jacobian program once)')\n"
         "print('references (weave, wobble, compensator):')\nprint(np.round(spec.refs, 3))"),
    md("## One pass: outputs and their Jacobian\nThe per-point outputs and their forward-mode "
       "Jacobian w.r.t. all eight variables come from one compiled program; the loss "
       "gradient is the chain rule through it."),
    code("ev = D.evaluate_design(D.design_vector(), model, spec, cfg, sref)  # compiles the loss\n"
         "t0 = time.time()\n"
         "ev = D.evaluate_design(D.design_vector(), model, spec, cfg, sref)\n"
         "print(f'{1e3 * (time.time() - t0):.0f} ms warm (value + 8-direction Jacobian)')\n"
         "for j, n in enumerate(D.OUTPUT_NAMES):\n"
         "    print(f'{n:20s}', np.round(ev.outputs[:, j], 5))\n"
         "print()\nprint('d zeta_weave / d x at 75 m/s, 15 deg:')\n"
         "for k, g in zip(D.DESIGN_VARS, ev.jacobian[0, 0], strict=True):\n"
         "    print(f'  {k:12s} {g:+.4e}')"),
    md("## Check against central differences (one variable)"),
    code("lo, hi = D.bounds_arrays()\nv = D.DESIGN_VARS.index('p13_dz_m')\n"
         "h = 1e-4 * (hi[v] - lo[v])\nxp, xm = D.design_vector(), D.design_vector()\n"
         "xp[v] += h\nxm[v] -= h\n"
         "fd = (D.evaluate_design(xp, model, spec, cfg, sref).outputs[:, 0]\n"
         "      - D.evaluate_design(xm, model, spec, cfg, sref).outputs[:, 0]) / (2 * h)\n"
         "print('forward mode', ev.jacobian[:, 0, v])\nprint('central diff', fd)"),
    md("## The default protocol: the minimax at equal demand, multi-start\n"
       "Four starts — the paper's design, no control (K = 0) and two random designs — for "
       "K(s) and the blended family, each a minimax by SLSQP in trust regions (the true worst "
       "case maximised under every constraint) stopped on its KKT test. The configuration is "
       "the default protocol (docs/design.md, \"The default protocol\"): every linear actuator "
       "proxy under the road at every point at most the paper design's largest (equal "
       "demand), the weave damping at 75 m/s, 15° at least the paper design's, the wobble "
       "within 0.002 of the uncontrolled machine's (or the paper design's own drop), "
       "da0 ∈ [0, 20] mm. The paper's design is feasible by construction."),
    code("cfg_def, sref = D.make_config(model, spec, forcing_index=0)\n"
         "print(cfg_def.actuator_limits, 'forced_weave', cfg_def.forced_weave,\n"
         "      'wobble margin', round(cfg_def.wobble_margin, 4))\n"
         "runs = {}\n"
         "for study in ('compensator', 'blended'):\n"
         "    free = D.STUDIES[study]\n"
         "    res = D.optimise_starts(model, spec, cfg_def, sref, D.start_designs(free, 2, seed=0),\n"
         "                            free=free, jacobian_free=D.STUDIES['blended'], steps=15,\n"
         "                            stop=D.StopRule(), method='slsqp', progress=False)\n"
         "    runs[study] = res\n"
         "    for r in res:\n"
         "        s = r.summary\n"
         "        print(f\"{study:11s} {s['name']:10s} \" + (s['error'] or\n"
         "              f\"zeta {s['start_worst_weave_zeta']:+.4f} -> {s['opt_grid_worst_weave_zeta']:+.4f} \"\n"
         "              f\"{'feasible' if s['feasible'] else 'infeasible'}, \"\n"
         "              f\"{s['stop_reason']} after {s['steps']} iterations\"))\n"
         "    display(plots.plot_design_convergence({r.name: r.history for r in res if r.history},\n"
         "                                          f'{study}: every start'))"),
    md("## The comparison on this problem, at equal demand"),
    code("blend = D.STUDIES['blended']\n"
         "def row(name, e):\n"
         "    return (name, e.worst_weave_zeta, float(np.min(e.outputs[:, 1] - spec.zeta_wobble_nominal)),\n"
         "            1e3 * float(np.max(e.output('da_amp_m'))), e.feasible)\n"
         "x_nc = D.design_vector(D.NO_CONTROL_DESIGN)  # its modes followed from the paper's design\n"
         "spec_nc = D.continue_spec(model, spec, cfg_def, sref, D.design_vector(), x_nc, free=blend)\n"
         "table = [row('no control', D.evaluate_design(x_nc, model, spec_nc, cfg_def, sref, free=blend)),\n"
         "         row('paper', D.evaluate_design(D.design_vector(), model, spec, cfg_def, sref, free=blend))]\n"
         "best = {k: D.best_start(v) for k, v in runs.items()}\n"
         "table += [row(f'{k} optimum ({b.name})', b.best) for k, b in best.items()]\n"
         "print(f\"{'design':28s} {'worst weave zeta':>17s} {'wobble margin':>14s} \"\n"
         "      f\"{'da amp (mm)':>12s} feasible\")\n"
         "for name, zz, wm, da, ok in table:\n"
         "    print(f'{name:28s} {zz:17.4f} {wm:+14.4f} {da:12.2f} {ok}')\n"
         "z = {name: zz for name, zz, *_ in table}\n"
         "ks = z[f\"compensator optimum ({best['compensator'].name})\"]\n"
         "feas = {name: ok for name, *_, ok in table}\n"
         "# at equal demand the paper's design is feasible and the optimum beats it and no control\n"
         "assert feas['paper'] and ks > z['paper'] and ks > z['no control'], (z, feas)\n"
         "assert all(ok for name, *_, ok in table if 'optimum' in name)"),
    md("## A Pareto front: the worst case against the demand budget\n"
       "`demand_front` runs the same minimax at several demand ratios (of the paper design's "
       "largest proxies), by continuation from the paper's demand, without the design-point "
       "constraint. Below: the K(s) front on this two-point problem; then the main job's "
       "fronts on the 21 optimisation points with the full-state (LQR) reference, from its "
       "committed results file (`benchmarks/results/design/spring/front.json`, the command "
       "in docs/design.md)."),
    code("import json\nimport pathlib\n\n"
         "front = D.demand_front(model, spec, cfg_def, sref, (0.5, 1.0, 2.0),\n"
         "                       free=D.STUDIES['compensator'], steps=15, stop=D.StopRule())\n"
         "for fp in front:\n"
         "    print(f'ratio {fp.ratio:4.2f}: budget {1e3 * fp.budget_da_amp_m:6.1f} mm, worst weave zeta '\n"
         "          f'{fp.best.worst_weave_zeta:.4f}, {D.convergence(fp.history)[\"stop_reason\"]}')\n"
         "main_front = pathlib.Path('../benchmarks/results/design/spring/front.json')\n"
         "if main_front.exists():\n"
         "    display(plots.plot_pareto(json.loads(main_front.read_text())))"),
    md("## The landscape: worst-case weave damping over kc × ω in one vmapped call\n"
       "At fixed da0 and geometry the plant does not depend on the compensator, so the "
       "trims and A, B are computed once and the closed loops of every (kc, ω) pair are "
       "batched."),
    code("from motovg_jax.analysis import linearise, trim\n"
         "from motovg_jax.models import Inputs\n\nAs, Bs = [], []\n"
         "for i, (v, r) in enumerate(points):\n"
         "    tr = trim(model, v, r, Inputs(da_m=0.015), y_guess=ev.trim_y[i])\n"
         "    lin = linearise(model, tr.y, tr.inputs)\n"
         "    As.append(np.asarray(lin.A))\n    Bs.append(np.asarray(lin.B))\n"
         "land = D.kc_omega_landscape(np.stack(As), np.stack(Bs), ev.eigenvalues[:, 0],\n"
         "                            lin.state_names, lin.input_names,\n"
         "                            np.linspace(-12, 12, 13), np.geomspace(2, 40, 12),\n"
         "                            groups=[0, 1])\n"
         "print('best cell: worst-case weave zeta', land['worst'].max().round(4))\n"
         "for g, lab in enumerate(('75 m/s, 15 deg', '65 m/s, 30 deg')):\n"
         "    w = land['worst_by_group'][g]\n"
         "    a, b = np.unravel_index(np.argmax(w), w.shape)\n"
         "    print(f'{lab}: best cell kc {land[\"kc_m_rad\"][a]:+.1f} m/rad, omega '\n"
         "          f'{land[\"omega_rad_s\"][b]:.1f} rad/s, zeta {w[a, b]:.4f}')\n"
         "display(plots.plot_landscape(land, group_labels=['75 m/s, 15 deg', '65 m/s, 30 deg']))"),
]

if __name__ == "__main__":
    write_executed(cells, "notebooks/03_design_optimisation.ipynb", timeout=2400)
