"""Identify the genuinely unknown parameters against the paper's nominal design-point modes
.

Protocol (written down before the fit; nothing here is tuned to the result):
- Targets, nominal (uncontrolled) machine at 75 m/s, 15 deg roll, da = 15 mm, only:
  weave frequency 27.5 rad/s and wobble frequency 47.9 rad/s (paper §IV-A), each weighted
  with a 1 % tolerance; the wobble stable (the paper's uncontrolled forced run decays),
  as a one-sided target Re(wobble) <= -0.1 1/s (a margin so that it decays by e in 10 s;
  our choice, not a paper number) with a 0.05 1/s tolerance. The swing-arm angle
  theta = 0.0794 rad (Figs 3, 5) holds the rear free length, re-fitted by Newton after each
  step (the free-length calibration's own target).
- Free: only entries of kind ``estimate``, chosen by the sensitivity ranking (those whose
  one-sigma effect on a target residual is at least 10 % of the largest), each inside the
  physical range of :data:`RANGES`, with a prior: the penalty (ln(p / p0) / 0.30)^2 (the
  estimate kind's stated 30 % uncertainty), so the fit moves as little as it can.
- Method: Levenberg-Marquardt in ln p, projected on the ranges, with the exact Jacobian from
  ``analysis.mode_sensitivities`` (the adjoint eigenvalue derivative through trim ->
  linearise -> eig).
- Reported: residuals, the curvature of the objective at the optimum (posterior sigma of
  each free parameter against its prior sigma: < 1 means the targets determine it), and
  the held-out quantities (weave damping, frequency ranges over 7-75 m/s, the 30 and 45 deg
  loci, the controlled machine, the phase needed at the weave), which are only reported.

Writes ``motovg_jax/params/data/gsxr1000_identified.toml`` with ``--write``; then
``motovg_jax.calibrated_parameters()`` (the default set of the CLI, studies and notebooks)
applies it on top of the free-length calibration.

Usage: python studies/identify_parameters.py [--write] [--out DIR]
"""

import argparse
import json
from datetime import date
from pathlib import Path

import jax

jax.config.update("jax_enable_x64", True)

import equinox as eqx  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

import motovg_jax as mv  # noqa: E402
from motovg_jax import analysis as an  # noqa: E402
from motovg_jax.app.io import dumps, write_json, write_text  # noqa: E402
from motovg_jax.models import Inputs, SELModel  # noqa: E402
from motovg_jax.params import (  # noqa: E402
    KIND_RELATIVE_UNCERTAINTY,
    identification_file,
    parameter_provenance,
    parameter_values,
    replace_values,
)

#: Newton from the previous trim, compiled once
_RETRIM = eqx.filter_jit(lambda m, v, r, i, g: an.trim(m, v, r, i, y_guess=g,
                                                       check_result=False))

SPEED, ROLL, DA0 = 75.0, float(np.deg2rad(15.0)), 0.015
TARGETS = {"weave_freq": 27.5, "wobble_freq": 47.9}
FREQ_TOL = 0.01  # relative
WOBBLE_RE_MAX, WOBBLE_RE_TOL = -0.1, 0.05  # 1/s
THETA_TARGET = 0.0794
PRIOR_SIGMA = KIND_RELATIVE_UNCERTAINTY["estimate"]
#: Physical range of each estimate that may be freed (the basis is in the notes).
RANGES = {
    "twist.stiffness": (3.0e4, 3.0e5, "2001 machine 34 100; MotorcycleLib 1e5; TUM 163 000"),
    "twist.damping": (20.0, 500.0, "2001 machine 99.7; TUM and MotorcycleLib 100"),
    "lean.stiffness": (100.0, 1.0e4, "TUM/MotorcycleLib 380; 2001 machine 10 000"),
    "lean.damping": (10.0, 200.0, "TUM/MotorcycleLib 34; 2001 machine 85.2"),
    "bodies.front_unsprung.I_roll": (0.03, 0.4, "7.25 kg of fork legs, brakes; TUM 0.3 (6.5 kg)"),
    "bodies.front_unsprung.I_pitch": (0.03, 0.4, "as I_roll; TUM 0.25"),
    "bodies.front_unsprung.I_yaw": (0.005, 0.1, "about the steering axis; TUM 0.09"),
    "tyres.front.rolling_c0": (0.01, 0.03, "Sharp 1994 substitute 0.018"),
    "tyres.rear.rolling_c0": (0.01, 0.03, "Sharp 1994 substitute 0.018"),
    "tyres.front.rolling_c2": (1e-6, 2e-5, "Sharp 1994 substitute 6.8e-6"),
    "tyres.rear.rolling_c2": (1e-6, 2e-5, "Sharp 1994 substitute 6.8e-6"),
}


def evaluate(params):
    """Trim, named modes and their sensitivities at the design point."""
    model = SELModel(params)
    tr, named = an.named_modes_at(model, SPEED, ROLL, DA0)
    sens = an.mode_sensitivities(model, tr, {"weave": named["weave"],
                                             "wobble": named["wobble"]}, DA0)
    return model, tr, named, sens


def residuals(sens, free, z):
    """Target residuals (scaled), their Jacobian w.r.t. ln p of the free parameters, and the
    prior residuals z / sigma."""
    lw, lb = sens.eigenvalues["weave"], sens.eigenvalues["wobble"]
    r = [(abs(lw.imag) - TARGETS["weave_freq"]) / (FREQ_TOL * TARGETS["weave_freq"]),
         (abs(lb.imag) - TARGETS["wobble_freq"]) / (FREQ_TOL * TARGETS["wobble_freq"]),
         max(0.0, lb.real - WOBBLE_RE_MAX) / WOBBLE_RE_TOL]
    hinge_on = lb.real > WOBBLE_RE_MAX
    idx = [sens.keys.index(k) for k in free]
    vals = sens.values[idx]
    dw = sens.derivative("weave", "frequency_rad_s")[idx] * vals
    db = sens.derivative("wobble", "frequency_rad_s")[idx] * vals
    dr = sens.derivative("wobble", "real_1_s")[idx] * vals
    J = np.stack([dw / (FREQ_TOL * TARGETS["weave_freq"]),
                  db / (FREQ_TOL * TARGETS["wobble_freq"]),
                  dr / WOBBLE_RE_TOL * hinge_on])
    return np.asarray(r), J, np.asarray(z) / PRIOR_SIGMA


def refit_free_length(params):
    """Newton on the free length for theta = 0.0794 rad at the design-point trim (slope by a
    central difference of two re-solved trims)."""
    inputs = Inputs(da_m=DA0)
    model = SELModel(params)
    tr = an.trim_continuation(model, SPEED, ROLL, inputs)
    L = float(params.rear_unit.free_length_m)
    for _ in range(6):
        def theta(Lx):
            m = SELModel(eqx.tree_at(lambda q: q.rear_unit.free_length_m, params,
                                     jnp.asarray(Lx)))
            t = _RETRIM(m, jnp.asarray(SPEED), jnp.asarray(ROLL), inputs, tr.y)
            return float(t["swingarm_angle"])

        th = theta(L)
        if abs(th - THETA_TARGET) < 1e-11:
            break
        slope = (theta(L + 1e-6) - theta(L - 1e-6)) / 2e-6
        L -= (th - THETA_TARGET) / slope
    return replace_values(params, {"rear_unit.free_length": L}), th


def select(sens, candidates):
    """One-sigma effect of each candidate on each target residual; those with at least 10 %
    of the largest are freed."""
    _, J, _ = residuals(sens, candidates, np.zeros(len(candidates)))
    J = J.copy()
    J[2] = (sens.derivative("wobble", "real_1_s")[[sens.keys.index(k) for k in candidates]]
            * sens.values[[sens.keys.index(k) for k in candidates]] / WOBBLE_RE_TOL)
    infl = np.max(np.abs(J), axis=0) * PRIOR_SIGMA
    order = np.argsort(-infl)
    table = [{"key": candidates[i], "one_sigma_effect_on_residuals": float(infl[i]),
              "weave_freq": float(J[0, i] * PRIOR_SIGMA),
              "wobble_freq": float(J[1, i] * PRIOR_SIGMA),
              "wobble_real": float(J[2, i] * PRIOR_SIGMA)} for i in order]
    free = [candidates[i] for i in order if infl[i] >= 0.1 * infl[order[0]]]
    return free, table


def fit(params0, free, max_iter=25):
    p0 = {k: float(parameter_values(params0)[k]) for k in free}
    lo = np.log([RANGES[k][0] / p0[k] for k in free])
    hi = np.log([RANGES[k][1] / p0[k] for k in free])
    z, mu = np.zeros(len(free)), 1e-2
    params = params0
    _, _, _, sens = evaluate(params)
    r, J, rp = residuals(sens, free, z)
    cost = float(r @ r + rp @ rp)
    history = [{"iter": 0, "cost": cost, "residuals": r.tolist(), "z": z.tolist()}]
    for it in range(1, max_iter + 1):
        H = J.T @ J + np.eye(len(free)) / PRIOR_SIGMA**2
        g = J.T @ r + z / PRIOR_SIGMA**2
        step = np.linalg.solve(H + mu * np.diag(np.diag(H)), -g)
        z_new = np.clip(z + step, lo, hi)
        cand = replace_values(params, {k: p0[k] * float(np.exp(zi))
                                       for k, zi in zip(free, z_new, strict=True)})
        cand, _ = refit_free_length(cand)
        _, _, _, s_new = evaluate(cand)
        r_new, J_new, rp_new = residuals(s_new, free, z_new)
        c_new = float(r_new @ r_new + rp_new @ rp_new)
        if c_new < cost:
            done = np.max(np.abs(z_new - z)) < 1e-5
            params, sens, z, r, J, rp, cost = cand, s_new, z_new, r_new, J_new, rp_new, c_new
            mu = max(mu / 3, 1e-6)
            history.append({"iter": it, "cost": cost, "residuals": r.tolist(),
                            "z": z.tolist()})
            print(f"iter {it}: cost {cost:.6g}, residuals {np.round(r, 4).tolist()}, "
                  f"changes {np.round(np.exp(z) - 1, 4).tolist()}", flush=True)
            if done:
                break
        else:
            mu *= 10
    H = J.T @ J + np.eye(len(free)) / PRIOR_SIGMA**2
    post = np.sqrt(np.diag(np.linalg.inv(H)))
    w, U = np.linalg.eigh(H)
    curvature = {"posterior_sigma_over_prior": dict(zip(free, (post / PRIOR_SIGMA).tolist(),
                                                        strict=True)),
                 "hessian_eigenvalues": w.tolist(),
                 "hessian_eigenvectors": {k: U[i].tolist() for i, k in enumerate(free)},
                 "prior_curvature": 1 / PRIOR_SIGMA**2}
    at_bound = [k for k, zi, a, b in zip(free, z, lo, hi, strict=True)
                if min(zi - a, b - zi) < 1e-9]
    return params, sens, z, r, history, curvature, at_bound, p0


def held_out(params):
    """Quantities the fit did not see (reported only)."""
    model = SELModel(params)
    speeds = np.linspace(7.0, 75.0, 69)
    loci = an.root_loci(model, speeds, np.deg2rad([15.0, 30.0, 45.0]), DA0)
    out = {}
    for i, r in enumerate((15, 30, 45)):
        nom, ctl = loci["nominal"][i], loci["controlled"][i]
        wn, wc = np.asarray(nom["weave"]), np.asarray(ctl["weave"])
        zn, zc = -wn.real / np.abs(wn), -wc.real / np.abs(wc)
        out[f"{r}deg"] = {
            "weave_freq_range_rad_s": [float(np.nanmin(np.abs(wn.imag))),
                                       float(np.nanmax(np.abs(wn.imag)))],
            "wobble_freq_range_rad_s": [float(np.nanmin(np.abs(nom["wobble"].imag))),
                                        float(np.nanmax(np.abs(nom["wobble"].imag)))],
            "wobble_max_real_1_s": float(np.nanmax(nom["wobble"].real)),
            "weave_zeta_75": float(zn[-1]), "weave_zeta_75_controlled": float(zc[-1]),
            "speeds_improved_by_K": int(np.sum(zc > zn)), "n_speeds": len(speeds),
            "converged": int(loci["converged"][i].sum())}
    ny = an.nyquist_data(loci["lines"][0], params, 0, len(speeds) - 1)
    out["phase_needed_at_weave_75_15_deg"] = ny["phase_needed_deg"]
    out["G_at_weave_abs"] = abs(ny["G_at_weave"])
    return out


TEMPLATE_HEAD = """# Identified values : kept apart from the reconstructed set
# gsxr1000.toml and applied on top of gsxr1000_calibrated.toml by
# motovg_jax.calibrated_parameters().
# Written by studies/identify_parameters.py on {today}; rerun it to regenerate.
# Protocol: docs/parameters.md, "Identification" (and the script's docstring).
"""
TEMPLATE_ENTRY = """
[calibrated."{key}"]
value = {value!r}
unit = "{unit}"
start = {start!r}
range = [{lo!r}, {hi!r}]
protocol = "{protocol}"
fitted_to = "{fitted_to}"
held_out = "{held_out}"
"""
PROTOCOL = ("Levenberg-Marquardt in ln p with the prior (ln(p/p0)/0.30)^2, projected on the "
            "range; exact Jacobian from analysis.mode_sensitivities")
FITTED_TO = ("nominal 75 m/s, 15 deg, da = 15 mm: weave 27.5 rad/s, wobble 47.9 rad/s (1 % "
             "tolerance), Re(wobble) <= -0.1 1/s; free length: theta = 0.0794 rad")
HELD_OUT = ("weave damping, decay times, frequency ranges over 7-75 m/s, the 30 and 45 deg "
            "loci, the controlled machine, the phase needed at the weave, the actuator")


def write_identification(result):
    """Write gsxr1000_identified.toml from an identification result (the dict this script
    stores as identification.json)."""
    prov = parameter_provenance()
    text = TEMPLATE_HEAD.format(today=date.today().isoformat())
    entries = {**result["identified"], "rear_unit.free_length": result["free_length_m"]}
    starts = {**result["start_values"],
              "rear_unit.free_length": result["free_length_start_m"]}
    for k, v in entries.items():
        lo, hi = RANGES[k][:2] if k in RANGES else (0.30, 0.37)
        text += TEMPLATE_ENTRY.format(
            key=k, value=float(v), unit=prov[k]["unit"], start=float(starts[k]), lo=lo, hi=hi,
            protocol=PROTOCOL if k != "rear_unit.free_length"
            else "Newton on the free length after each identification step",
            fitted_to=FITTED_TO, held_out=HELD_OUT)
    write_text(identification_file(), text)
    print(f"wrote {identification_file()}")


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--write", action="store_true", help="write gsxr1000_identified.toml")
    ap.add_argument("--write-from", type=Path, default=None, metavar="JSON",
                    help="only write the file from a saved identification.json (no fit)")
    ap.add_argument("--out", type=Path, default=Path("results/identification"))
    args = ap.parse_args()
    if args.write_from is not None:
        write_identification(json.loads(args.write_from.read_text()))
        raise SystemExit(0)
    base = mv.calibrated_parameters(identified=False)  # reconstructed + free length
    _, _, named0, sens0 = evaluate(base)
    prov = parameter_provenance()
    candidates = [k for k in RANGES if prov[k]["kind"] == "estimate"]
    free, ranking = select(sens0, candidates)
    print("freed:", free, flush=True)
    params, sens, z, r, history, curvature, at_bound, p0 = fit(base, free)
    result = {
        "start": {"weave": [named0["weave"].real, named0["weave"].imag],
                  "wobble": [named0["wobble"].real, named0["wobble"].imag]},
        "candidates_ranking": ranking, "free": free,
        "identified": {k: float(parameter_values(params)[k]) for k in free},
        "start_values": p0, "relative_change": dict(zip(free, (np.exp(z) - 1).tolist(),
                                                        strict=True)),
        "at_range_bound": at_bound,
        "free_length_m": float(params.rear_unit.free_length_m),
        "free_length_start_m": float(base.rear_unit.free_length_m),
        "final": {"weave": [sens.eigenvalues["weave"].real, sens.eigenvalues["weave"].imag],
                  "wobble": [sens.eigenvalues["wobble"].real,
                             sens.eigenvalues["wobble"].imag]},
        "residuals_scaled": r.tolist(), "curvature": curvature, "history": history,
        "held_out": held_out(params), "held_out_before": held_out(base)}
    args.out.mkdir(parents=True, exist_ok=True)
    write_json(args.out / "identification.json", result, indent=1)
    print(dumps({k: v for k, v in result.items() if k not in ("history",)}, indent=1))
    if args.write:
        write_identification(result)
