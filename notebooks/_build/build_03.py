"""Build (and execute) notebooks/03_design_optimisation.ipynb. Run from the repo root."""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))
from _nb import code, md, write_executed  # noqa: E402

cells = [
    md("# 03 — Differentiable design optimisation\n\n"
       "Gradients of the closed-loop weave damping w.r.t. the compensator (kc, ζ, ω), the "
       "actuator offset da0 and the variable-geometry mechanism (the spring/actuator mounts "
       "p13 and p21), and a few projected-Adam steps. A *small* problem (two operating "
       "points, four steps) so that the notebook runs in minutes; the full studies are "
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
    md("## A few projected-Adam steps (compensator variables)"),
    code("best, hist = D.optimise(model, spec, cfg, sref, free=D.COMPENSATOR_VARS, steps=4,\n"
         "                        jacobian_free=D.DESIGN_VARS)  # reuse the compiled program\n"
         "for h in hist:\n"
         "    print(h['iteration'], round(h['loss'], 5), round(h['worst_weave_zeta'], 5),\n"
         "          {k: round(x, 4) for k, x in h['x'].items() if k in D.COMPENSATOR_VARS})\n"
         "display(plots.plot_design_convergence(hist, 'notebook: 4 steps, 2 points'))\n"
         "print('returned (best feasible iterate): worst-case weave zeta',\n"
         "      round(best.worst_weave_zeta, 5))"),
    md("On the default actuator path (`spring`) the paper's design sits on this small "
       "problem's actuator-proxy constraints (their references are the paper design's own "
       "proxies, so g = 0 there): the first step lowers the loss, the later fixed-size steps "
       "trade the penalty against the weave and the iterates' worst-case weave damping "
       "falls; `optimise` returns the best feasible iterate. The full studies, on 21 points "
       "and 60 + 40 steps, do improve on the paper's design (docs/design.md, \"Results on the "
       "default `spring` actuator path\"); making the studies converge is the design work "
       "that follows (docs/roadmap.md)."),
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
         "                            np.linspace(-12, -0.5, 12), np.geomspace(2, 40, 12))\n"
         "print('best cell: worst-case weave zeta', land['worst'].max().round(4))\n"
         "display(plots.plot_landscape(land))"),
]

if __name__ == "__main__":
    write_executed(cells, "notebooks/03_design_optimisation.ipynb")
