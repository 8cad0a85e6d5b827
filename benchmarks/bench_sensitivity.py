"""Cost of the mode sensitivities w.r.t. every value of the parameter file.

Baseline, in the same process: one trim (Newton from the neighbouring trim, compiled) +
one jacfwd linearisation + numpy eig at 75 m/s, 15 deg. Measured: the sensitivity program
(weave and wobble, every file value) in its forward form (batched JVPs) and its reverse
form (adjoint), first call (compile + run) and warm median, and the ratio warm / baseline.

Usage: python benchmarks/bench_sensitivity.py [--modes forward reverse] [--out FILE]
"""

import argparse
import time

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from _common import report, timed

import motovg_jax as mv
from motovg_jax import analysis as an
from motovg_jax.models import SELModel
from motovg_jax.params import parameter_values

MODES = ("forward", "reverse")  # the two forms of analysis.mode_sensitivities

if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--modes", nargs="+", default=["forward", "reverse"], choices=list(MODES))
    ap.add_argument("--out", default="benchmarks/results/bench_sensitivity.json")
    args = ap.parse_args()
    model = SELModel(mv.calibrated_parameters())
    t0 = time.perf_counter()
    tr, named = an.named_modes_at(model, 75.0, np.deg2rad(15.0))
    t_line = time.perf_counter() - t0
    lin = eqx.filter_jit(lambda m, y, i: an.linearise(m, y, i).A)
    retrim = eqx.filter_jit(lambda m, v, r, i, g: an.trim(m, v, r, i, y_guess=g,
                                                         check_result=False))

    def baseline(m, y):
        t = retrim(m, jnp.asarray(75.0), jnp.asarray(np.deg2rad(15.0)), tr.inputs, y)
        return np.linalg.eigvals(np.asarray(lin(m, t.y, t.inputs)))

    b_first, b_warm = timed(baseline, model, tr.y, n=20)
    values = {k: jnp.asarray(v) for k, v in parameter_values(model.params).items()}
    res = {"case": "75 m/s, 15 deg, weave + wobble, every file value",
           "n_values": int(sum(np.size(v) for v in values.values())),
           "naming_line_first_call_s": t_line,
           "baseline_trim_linearise_eig": {"first_s": b_first, "warm_s": b_warm}}
    ref_d = None
    modes = {"weave": named["weave"], "wobble": named["wobble"]}
    for mode in args.modes:
        def run(mode=mode):
            return an.mode_sensitivities(model, tr, modes, mode=mode)

        first, warm = timed(lambda: run(), n=10)
        d = run().d_eigenvalue
        flat = np.stack([np.asarray(d[k]) for k in modes])
        res[mode] = {"first_call_s": first, "warm_s": warm, "ratio_warm_to_baseline":
                     warm / b_warm}
        if ref_d is None:
            ref_d = flat
        else:
            res[mode]["max_rel_diff_to_first_mode"] = float(
                np.max(np.abs(flat - ref_d)) / np.max(np.abs(ref_d)))
    res["jax"] = jax.__version__
    report(res, args.out)
