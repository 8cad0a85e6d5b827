"""What sets the forced run's decay-time reduction (paper §IV-B: 0.74 -> 0.47 s, 36 %), and
by how much each factor moves it. Nothing is fitted, nothing is tuned: every variant is a
stated change of the measurement or of the experiment, on both actuator paths.

Factors (docs/forced.md, "What sets the reduction"):
1. the half-time definition and its fitting window: the log-linear fit to the yaw-rate
   extrema from the end of the forcing (the default), from 1 s and from 2 s ("once the
   responses begin to decay", after the paper's ~2 s of distortion), and a reading as from
   the plot (the time from the largest extremum to the first one below half of it);
2. the time at the actuator's limits: the same run with the limits widened to +-10 m and
   +-1000 m/s (the block is then the linear K(s)), and at 1 and 2.5 mm road amplitude;
3. the nominal weave damping at 75 m/s, 15 deg (held out of the identification): the linear
   half times ln 2 / |Re lambda| of the nominal and controlled weave, and the reduction the
   same control would give if the nominal weave were damped as the paper's 0.74 s says, and
   the increment of the weave's decay rate the paper's 0.74 -> 0.47 s implies.

Usage: python studies/forced_decay_factors.py [--out results/forced_decay_factors.json]
"""

import argparse
import json
from pathlib import Path

import numpy as np

import motovg_jax as mv
from motovg_jax.analysis import decay_time, forced_pair, grid_modes, point_line
from motovg_jax.control import CompensatorParams
from motovg_jax.models import SELModel

PATHS = ("spring", "unit")


def _half_times(run, t_end, y_ref):
    t, y = np.asarray(run["t_s"]), np.asarray(run["yaw_rate"])
    out = {}
    for tag, t0 in (("fit_from_forcing_end", t_end), ("fit_from_1s", 1.0),
                    ("fit_from_2s", 2.0)):
        try:
            out[tag] = decay_time(t, y, t0, x_ref=y_ref)["half_time_s"]
        except ValueError:
            out[tag] = None
    d = decay_time(t, y, t_end, x_ref=y_ref, floor_rel=0.0)
    pt, pa = d["peak_t_s"], d["peak_abs"]
    k = int(np.argmax(pa))
    below = np.flatnonzero(pa[k:] < 0.5 * pa[k])
    out["half_of_largest_peak"] = float(pt[k + below[0]] - pt[k]) if below.size else None
    return out


def _clean(x):
    if isinstance(x, dict):
        return {k: _clean(v) for k, v in x.items()}
    if isinstance(x, float) and not np.isfinite(x):
        return None
    return x


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", type=Path, default=Path("results/forced_decay_factors.json"))
    args = ap.parse_args(argv)
    mv.enable_compilation_cache()
    params = mv.calibrated_parameters()
    wide = CompensatorParams(da_min_m=-10.0, da_max_m=10.0, va_min_m_s=-1000.0,
                             va_max_m_s=1000.0)
    variants = {"paper_experiment": (0.005, CompensatorParams()),
                "unsaturated": (0.005, wide),
                "amplitude_2.5mm": (0.0025, CompensatorParams()),
                "amplitude_1mm": (0.001, CompensatorParams())}
    res = {"variants": {}, "linear": {}}
    for path in PATHS:
        model = SELModel(params, actuator_path=path)
        line = point_line(model, 75.0, np.deg2rad(15.0), 0.015)
        gm = grid_modes(line, model.params)
        wn = complex(gm["nominal"][0]["weave"][0])
        wc = complex(gm["controlled"][0]["weave"][0])
        tn, tc = float(np.log(2) / -wn.real), float(np.log(2) / -wc.real)
        paper_sigma = float(np.log(2) / 0.74)
        res["linear"][path] = {
            "weave_nominal": [wn.real, wn.imag], "weave_controlled": [wc.real, wc.imag],
            "half_time_nominal_s": tn, "half_time_controlled_s": tc,
            "reduction_pct": 100 * (1 - tc / tn),
            "control_increment_1_s": wn.real - wc.real,
            "reduction_pct_if_nominal_as_paper": 100 * (
                1 - paper_sigma / (paper_sigma + (wn.real - wc.real))),
            "paper_increment_1_s": float(np.log(2) / 0.47 - paper_sigma)}
        for name, (amp, comp) in variants.items():
            m, unc, ctl = forced_pair(model, amplitude_m=amp, comp=comp)
            y_ref = m["trim_yaw_rate"]
            hu = _half_times(unc, m["t_force_end_s"], y_ref)
            hc = _half_times(ctl, m["t_force_end_s"], y_ref)
            red = {k: (100 * (1 - hc[k] / hu[k]) if hu[k] and hc[k] else None) for k in hu}
            a = m["actuator"]
            res["variants"].setdefault(name, {})[path] = {
                "amplitude_m": amp, "unc_half_time_s": hu, "ctl_half_time_s": hc,
                "reduction_pct": red, "time_at_da_limit_s": a["time_at_da_limit_s"],
                "time_at_va_limit_s": a["time_at_va_limit_s"],
                "da_peak_m": a["da_peak_m"], "va_peak_m_s": a["va_peak_m_s"]}
            print(f"{path:6s} {name:18s} unc {hu} ctl {hc} reduction {red} "
                  f"(at da limit {a['time_at_da_limit_s']:.2f} s)", flush=True)
    for path in PATHS:
        print(path, "linear:", res["linear"][path])
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(_clean(res), indent=1, allow_nan=False))
    print(f"written {args.out}")


if __name__ == "__main__":
    main()
