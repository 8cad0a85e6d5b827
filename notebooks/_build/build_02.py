"""Build (and execute) notebooks/02_modes_and_root_loci.ipynb. Run from the repo root."""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))
from _nb import code, md, write_executed  # noqa: E402

cells = [
    md("# 02 — Trim, modes, root loci and the Nyquist diagram\n\n"
       "Paper §IV-A (Figs 6, 9–11) with the SEL-type GSX-R1000 model. float64 throughout "
       "(importing `motovg_jax` enables `jax_enable_x64`). The persistent compilation cache "
       "is switched on, so a second run of this notebook does not compile again."),
    code("%matplotlib inline\nimport time\n\nimport jax\nimport jax.numpy as jnp\n"
         "import numpy as np\nfrom IPython.display import display\n\n"
         "import motovg_jax as mv\nfrom motovg_jax import analysis as an\n"
         "from motovg_jax.app import plots\nfrom motovg_jax.models import Inputs, SELModel\n\n"
         "mv.enable_compilation_cache()"),
    md("## The model and its fitted values\nThe default set is the reconstructed file plus "
       "two files of fitted values: `gsxr1000_calibrated.toml` (the rear unit's free length, so "
       "that the full trim at 75 m/s, 15°, da = 15 mm has θ = 0.0794 rad) and "
       "`gsxr1000_identified.toml` (the frame-twist stiffness and rider-lean damping, fitted "
       "to the paper's nominal weave and wobble frequencies at 75 m/s, 15° and a stable "
       "wobble; `studies/identify_parameters.py`, docs/parameters.md)."),
    code("print(mv.params.parameter_set_description())\n"
         "for path in (None, mv.params.identification_file()):\n"
         "    for k, e in mv.params.read_calibration(path).items():\n"
         "        print(f\"{k:24s} {e['value']:.6g} {e['unit']}\")\n"
         "model = SELModel(mv.calibrated_parameters())\n"
         "print('actuator path:', model.actuator_path)"),
    md("## Trim at 75 m/s, 15° roll\nNewton (optimistix) from a physically informed guess, "
       "continuation in roll. The residual is max |f| with the tyre-lag rows in N."),
    code("t0 = time.time()\n"
         "tr = an.trim_continuation(model, 75.0, np.deg2rad(15.0), Inputs(da_m=0.015))\n"
         "print(f'{time.time() - t0:.1f} s (first call compiles)')\n"
         "print('residual', float(tr.residual))\n"
         "for n in ('swingarm_angle', 'steer', 'yaw_rate', 'lean', 'rear_Fy', 'front_Fy'):\n"
         "    print(f'{n:15s} {float(tr[n]):+.6f}')\n"
         "print('steer torque', float(tr.inputs.steer_torque_Nm), 'N m; drive torque',\n"
         "      float(tr.inputs.drive_torque_Nm), 'N m')"),
    md("## The speed line: one compiled program\n`sweep_grid` trims, linearises (jacfwd) and "
       "eigen-analyses all 69 speeds, nominal and with the linear compensator K(s); "
       "`grid_modes` names the modes from eigenvector participation at 75 m/s and tracks them "
       "down in speed."),
    code("speeds = np.linspace(7.0, 75.0, 69)\n"
         "t0 = time.time()\n"
         "res = an.sweep_grid(model, speeds, [np.deg2rad(15.0)])\n"
         "jax.block_until_ready(res.A)\n"
         "print(f'{time.time() - t0:.1f} s, converged {int(res.converged.sum())} of 69')\n"
         "modes = an.grid_modes(res, model.params)\n"
         "nom, ctl = modes['nominal'][0], modes['controlled'][0]\n"
         "print(f\"{'mode':20s} {'Re (1/s)':>9s} {'Im (rad/s)':>10s} {'zeta':>7s}\")\n"
         "for name, lam in nom.items():\n"
         "    s = an.mode_summary(lam[-1])\n"
         "    print(f\"{name:20s} {s['real_1_s']:+9.3f} {s['imag_rad_s']:10.3f} "
         "{s['damping_ratio']:7.3f}\")"),
    md("## Root locus (Fig. 9): nominal × and with K(s) ○"),
    code("loci = {'speeds_m_s': speeds, 'rolls_rad': np.deg2rad([15.0]), 'nominal': [nom],\n"
         "        'controlled': [ctl]}\n"
         "display(plots.plot_root_loci(loci))\n"
         "zn = -nom['weave'].real / abs(nom['weave'])\nzc = -ctl['weave'].real / abs(ctl['weave'])\n"
         "print('speeds where K(s) improves the weave damping ratio:', int((zc > zn).sum()), 'of 69')"),
    md("## The actuator path: `spring` (default) and `unit`\n"
       "Whether the rear damper sees the actuator's rate ḋa is a stated model choice "
       "(docs/compensator.md, \"The actuator path\"): on `spring`, the default, the actuator "
       "moves the spring's seat and the damper beside it sees the swing arm alone; on `unit` "
       "(eq 7 as printed) it moves the whole spring/damper unit. The damper coupling is an "
       "array of the model, so the `unit` line below runs the same compiled program. The "
       "nominal machine (K = 0, ḋa = 0) is the same on both paths."),
    code("unit = SELModel(model.params, actuator_path='unit')\n"
         "res_u = an.sweep_grid(unit, speeds, [np.deg2rad(15.0)])\n"
         "ctl_u = an.grid_modes(res_u, unit.params)['controlled'][0]\n"
         "zu = -ctl_u['weave'].real / abs(ctl_u['weave'])\n"
         "print('nominal modes identical on both paths:',\n"
         "      bool(np.array_equal(np.asarray(res.eig_nominal), np.asarray(res_u.eig_nominal))))\n"
         "print('speeds where K(s) improves the weave: spring', int((zc > zn).sum()),\n"
         "      'of 69; unit', int((zu > zn).sum()), 'of 69')\n"
         "display(plots.plot_root_loci({'speeds_m_s': speeds, 'rolls_rad': np.deg2rad([15.0]),\n"
         "                              'nominal': [nom], 'controlled': [ctl_u]},\n"
         "                             title='actuator path unit: nominal (x), with K(s) (o)'))"),
    md("## Nyquist diagram (Fig. 6) and the phase the compensator must add\n"
       "The frequencies are dense near the lightly damped modes (`an.nyquist_frequencies`), so "
       "the circle at the weave is smooth; the dotted box is the paper's axes."),
    code("ny = an.nyquist_data(res, model.params, 0, 68)\n"
         "ny_u = an.nyquist_data(res_u, unit.params, 0, 68)\n"
         "display(plots.plot_nyquist(ny, 'spring (default): da -> yaw rate, 75 m/s, 15 deg'))\n"
         "display(plots.plot_nyquist(ny_u, 'unit: da -> yaw rate, 75 m/s, 15 deg'))\n"
         "for tag, n in (('spring', ny), ('unit', ny_u)):\n"
         "    print(f\"{tag:6s}: G(j w_weave) {n['G_at_weave']:.2f}; phase needed \"\n"
         "          f\"{n['phase_needed_deg']:.1f} deg (paper ~130); K(s) gives \"\n"
         "          f\"{n['K_phase_at_weave_deg']:.1f} deg\")"),
    md("## Gradients of the weave damping ratio\nWith the trim held (the compensator does not "
       "move it), the closed-loop weave damping ratio is a smooth function of kc, ζ, ω: "
       "`jax.grad` through `closed_loop_matrix` and `eigvals`. Gradients that move the trim "
       "(da0, geometry) go through `an.mode_eigenvalue` (forward mode, implicit function "
       "theorem; tested against finite differences in `tests/test_analysis.py`)."),
    code("lin = an.Linearisation(A=res.A[0, -1], B=res.B[0, -1], C=jnp.zeros((0, 25)),\n"
         "                        D=jnp.zeros((0, 8)), state_names=res.lin_state_names,\n"
         "                        input_names=res.input_names)\n"
         "lam_ref = ctl['weave'][-1]\n\n"
         "def zeta(kc, z, w):\n"
         "    c = mv.CompensatorParams(kc=kc, zeta=z, omega_rad_s=w)\n"
         "    ev = jnp.linalg.eigvals(an.closed_loop_matrix(lin, c))\n"
         "    return an.damping_ratio(ev[jnp.argmin(jnp.abs(ev - lam_ref))])\n\n"
         "g = jax.grad(zeta, argnums=(0, 1, 2))(-5.0, 0.5, 10.0)\n"
         "print('zeta_weave =', float(zeta(-5.0, 0.5, 10.0)))\n"
         "print('d zeta / d (kc, zeta, omega) =', [float(x) for x in g])\n"
         "h = 1e-5\n"
         "fd = (zeta(-5.0 + h, 0.5, 10.0) - zeta(-5.0 - h, 0.5, 10.0)) / (2 * h)\n"
         "print('central difference in kc    =', float(fd))"),
]
write_executed(cells, "notebooks/02_modes_and_root_loci.ipynb")
