"""Build (and execute) notebooks/04_uncertainty_and_scale.ipynb. Run from the repo root."""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))
from _nb import code, md, write_executed  # noqa: E402

cells = [
    md("# 04 — Uncertainty bands from the provenance, and scale-out\n\n"
       "Every value of the parameter file says where it came from (measured, derived, "
       "estimate), and each kind carries a stated one-sigma relative uncertainty (5 %, 10 %, "
       "30 %). Here those statements become what a designer asks first: *how sure are we "
       "that the weave is improved and the wobble stays stable?* Each sampled machine is "
       "trimmed, linearised and eigen-analysed along the 15° speed line (the parameter-set "
       "sweep, split over every device), its modes named from the top speed down. The "
       "sampling rules and their derivation: `docs/uncertainty.md`; devices and hosts: "
       "`docs/scale.md`. A *small* run (96 samples) so that the notebook runs in minutes; "
       "`motovg uncertainty --samples 1000 ...` is the full one. float64 throughout."),
    code("%matplotlib inline\nimport time\n\nimport jax\nimport numpy as np\n"
         "from IPython.display import display\n\n"
         "import motovg_jax as mv\nfrom motovg_jax import analysis as A\n"
         "from motovg_jax.app import plots\nfrom motovg_jax.models import SELModel\n\n"
         "mv.enable_compilation_cache()\nmodel = SELModel(mv.calibrated_parameters())\n"
         "print('devices:', jax.devices())"),
    md("## The sampling\nLog-normal for positive values, logit-normal inside the open "
       "interval of a bounded one (caster, inertia-axis tilts), normal for coordinates and "
       "tyre coefficients, the identified values bounded to their identification range. A "
       "draw whose inertia tensor is not physical (not positive definite, or principal "
       "moments that break the triangle inequality) is redrawn and counted. Gravity and the "
       "calibrated free length are held."),
    code("s = A.sample_parameters(model.params, 2000, seed=0)\n"
         "print(f'{len(s.sampled)} values sampled, {s.rejected} draws rejected:')\n"
         "for why, n in s.rejected_by:\n    print(f'  {n:5d}  {why}')\n"
         "x0 = mv.params.parameter_values(model.params)\n"
         "for k in ('bodies.main_frame.mass', 'twist.stiffness', 'points.p21', "
         "'bodies.front_unsprung.I_yaw'):\n"
         "    v = s.values[k]\n"
         "    med, rel = np.median(v, 0), v.std(0) / np.abs(x0[k])\n"
         "    print(f'{k:30s} nominal {np.round(x0[k], 4)}  median {np.round(med, 4)}'\n"
         "          f'  sd/|x0| {np.round(rel, 3)}')"),
    md("## The Monte Carlo at 75 m/s, 15° roll\nNominal and with K(s) (the paper's "
       "compensator, positive yaw-rate feedback). Failed trims are counted, never dropped "
       "silently: every probability says over how many samples it was taken."),
    code("t0 = time.time()\n"
         "res = A.uncertainty(model, 75.0, np.deg2rad(15.0), n_samples=96, seed=0,\n"
         "                    controlled=True, n_speeds=12)\n"
         "print(f'{time.time() - t0:.0f} s on {res[\"n_devices\"]} device(s); '\n"
         "      f'failed trims {res[\"failed\"][\"trim\"]} of {res[\"n_samples\"]}')\n"
         "rows = []\n"
         "for c in ('nominal', 'controlled'):\n"
         "    for m in ('weave', 'wobble'):\n"
         "        b = res[c][m]\n"
         "        rows.append((c, m, b['n'], b['p_stable'],\n"
         "                     *(round(b['real_1_s'][q], 3) for q in ('q05', 'q50', 'q95')),\n"
         "                     *(round(b['frequency_rad_s'][q], 2) for q in ('q05', 'q50', 'q95'))))\n"
         "print(f\"{'':10s} {'mode':6s} {'n':>4s} {'P(stable)':>9s} {'Re 5%':>8s} {'50%':>8s} \"\n"
         "      f\"{'95%':>8s} {'f 5%':>7s} {'50%':>7s} {'95%':>7s}\")\n"
         "for r in rows:\n"
         "    print(f'{r[0]:10s} {r[1]:6s} {r[2]:4d} {r[3]:9.3f} {r[4]:8.3f} {r[5]:8.3f} '\n"
         "          f'{r[6]:8.3f} {r[7]:7.2f} {r[8]:7.2f} {r[9]:7.2f}')\n"
         "print('P(K(s) improves the weave damping) =', round(res['p_k_improves_weave'], 3),\n"
         "      f\"over {res['n_k_compared']} samples\")"),
    md("## Bands over speed (Fig. 9 style) and the distributions at the point"),
    code("display(plots.plot_uncertainty_bands(res))\n"
         "display(plots.plot_uncertainty_histograms(res))"),
    md("## Several devices, several hosts\nThe batch of parameter sets (and a grid's roll "
       "lines, and the kc × ω landscape) is split over `jax.devices()`: one device runs the "
       "cached single-device program; several run the same program vmapped over a device "
       "axis and partitioned by XLA (a 1-D `Mesh`, `NamedSharding`), the batch padded to a "
       "multiple of the device count. The numbers do not depend on it (1e-10, "
       "`tests/test_scale.py`). On this CPU machine more devices can be forced:\n\n"
       "```bash\n"
       "XLA_FLAGS=--xla_force_host_platform_device_count=4 motovg uncertainty --speed 75 "
       "--roll 15 --samples 1000 --controlled --out out/unc --json\n"
       "```\n\n"
       "Several hosts (or processes): the same script on every host, with, before any other "
       "JAX call,\n\n"
       "```python\n"
       "jax.distributed.initialize(coordinator_address='host0:1234', num_processes=N, "
       "process_id=i)\n"
       "```\n\n"
       "(on CPUs also `jax.config.update('jax_cpu_collectives_implementation', 'gloo')`); "
       "`jax.devices()` then lists every host's devices, every process draws the same "
       "samples (same seed) and gets the gathered result. `benchmarks/bench_scale.py` "
       "measures the throughput on 1, 2 and 4 devices."),
    code("sub = A.sample_parameters(model.params, 4, seed=5)\n"
         "r1 = A.sweep_parameter_sets(A.sampled_models(model, sub), [70.0, 75.0],\n"
         "                            [np.deg2rad(15.0)], devices=jax.devices()[:1])\n"
         "print('sets:', r1.converged.shape[0], 'devices used:', r1.n_devices,\n"
         "      'converged:', np.asarray(r1.converged).all(axis=(1, 2)))"),
]

if __name__ == "__main__":
    out = Path(__file__).resolve().parents[1] / "04_uncertainty_and_scale.ipynb"
    write_executed(cells, out)
    print("wrote", out)
