import csv
import subprocess
import sys

import numpy as np
import pytest
from helpers import strict_loads

import motovg_jax as mv
from motovg_jax.analysis import rear_spring_force_for_balance
from motovg_jax.cli import main


def test_static_loads_sum_to_weight(params):
    f, r = mv.static_wheel_loads(params)
    w = float(params.total_mass_kg * params.gravity_m_s2)
    assert abs(float(f + r) - w) < 1e-9 * w
    # moment balance about the rear contact
    m = sum(float(getattr(params.bodies, b).mass_kg) *
            float(getattr(params.points, mv.params.BODY_COM_POINT[b])[0])
            for b in mv.params.BODY_NAMES) * float(params.gravity_m_s2)
    assert abs(float(f) * float(params.points.p6[0]) - m) < 1e-9 * m


def test_calibrated_free_length_puts_swing_arm_at_trim_angle(params):
    """Independent check: with the calibrated free length, find the static swing-arm angle
    by bisection on the virtual-work residual; it must be the target 0.0794 rad."""
    cal, info = mv.calibrate_rear_free_length(params, 0.0794, 0.015)
    assert 0.31 < info["free_length_m"] < 0.36

    def residual(theta):
        need = rear_spring_force_for_balance(cal, theta, 0.015, info["load_factor"])
        have = mv.rear_unit_force(cal, mv.spring_length(cal, theta, 0.015))
        return float(have - need)

    lo, hi = 0.0, 0.2
    assert residual(lo) > 0 > residual(hi)
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if residual(mid) > 0 else (lo, mid)
    assert abs(0.5 * (lo + hi) - 0.0794) < 1e-10


def _run(capsys, *argv):
    rc = main(list(argv))
    out = capsys.readouterr().out
    return rc, out


def test_cli_linkage_json(capsys):
    rc, out = _run(capsys, "linkage", "--theta", "0.0794", "--da", "0", "--json")
    assert rc == 0
    d = strict_loads(out)
    assert 0.298 <= d["l_m"] <= 0.303
    assert 0.310 <= d["dl_dtheta_m_per_rad"] <= 0.320
    rc, out = _run(capsys, "linkage", "--theta", "0.0794", "--da", "0.02", "--json")
    d2 = strict_loads(out)
    assert abs(d2["l_m"] - np.sqrt(d["l0_m"] ** 2 - 0.02**2)) < 1e-15  # eq (2) exactly


def test_cli_compensator_json(capsys):
    rc, out = _run(capsys, "compensator", "--freq", "27.5", "--json")
    assert rc == 0
    d = strict_loads(out)
    assert abs(d["magnitude_db"] - (-14.3)) < 0.05
    assert abs(d["phase_deg"] - 112.7) < 0.05
    assert abs(d["phase_deg_unwrapped"] - (-247.3)) < 0.05


def test_cli_errors(capsys):
    assert main(["linkage", "--theta", "2.5"]) == 2
    assert "cannot assemble" in capsys.readouterr().err
    assert main(["compensator", "--freq", "10", "--zeta", "-1"]) == 2
    assert "must be positive" in capsys.readouterr().err


@pytest.mark.parametrize("env, expect", [
    ({}, "--xla_cpu_use_fusion_emitters=false"),
    ({"XLA_FLAGS": "--xla_cpu_use_fusion_emitters=true"}, "--xla_cpu_use_fusion_emitters=true"),
    ({"XLA_FLAGS": "--xla_cpu_enable_fast_math=false"},
     "--xla_cpu_enable_fast_math=false --xla_cpu_use_fusion_emitters=false"),
    ({"MOTOVG_KEEP_XLA_FLAGS": "1"}, None),
])
def test_import_sets_the_cpu_emitter_flag(env, expect):
    """``import motovg_jax`` adds the legacy-emitter flag to $XLA_FLAGS (docs/performance.md:
    4x fewer memory mappings, large programs load from the cache), keeps a user's own
    setting of it, and leaves $XLA_FLAGS alone with $MOTOVG_KEEP_XLA_FLAGS; after a backend
    exists it warns instead (the flag could not take effect)."""
    import os

    base = {k: v for k, v in os.environ.items()
            if k not in ("XLA_FLAGS", "MOTOVG_KEEP_XLA_FLAGS")}
    code = "import os, motovg_jax; print(repr(os.environ.get('XLA_FLAGS')))"
    r = subprocess.run([sys.executable, "-c", code], env={**base, **env}, capture_output=True,
                       text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == repr(expect)
    code = ("import warnings, jax.numpy as jnp; jnp.ones(2).sum().block_until_ready()\n"
            "with warnings.catch_warnings(record=True) as w:\n"
            "    warnings.simplefilter('always')\n"
            "    import motovg_jax\n"
            "print(any('cannot take effect' in str(x.message) for x in w))")
    r = subprocess.run([sys.executable, "-c", code], env=base, capture_output=True, text=True,
                       timeout=120)
    assert r.returncode == 0 and r.stdout.strip() == "True", r.stderr


def test_console_entry_point_runs():
    r = subprocess.run([sys.executable, "-m", "motovg_jax", "linkage", "--theta", "0.1",
                        "--json"], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    assert strict_loads(r.stdout)["theta_rad"] == 0.1


@pytest.mark.full
@pytest.mark.timeout(900)
def test_reproduce_writes_figures_and_summary(tmp_path, capsys):
    """Every study except the design optimisation, with ``--quick`` (root loci on 12 speeds
    per line): the design studies compile the design programs for minutes (the design
    tests cover those programs; the slow tests below run the complete job and the quick
    job with the design studies)."""
    rc = main(["reproduce", "--out", str(tmp_path), "--json", "--skip", "design", "--quick"])
    assert rc == 0
    d = strict_loads(capsys.readouterr().out)
    assert d["quick"] is True
    names = [r["quantity"] for r in d["summary"]]
    assert any("dl/dtheta" in n for n in names)
    for stem in ("fig03_spring_length_vs_theta", "fig04_spring_length_vs_da",
                 "fig05_actuator_force", "fig07_compensator_bode", "fig09_root_locus_15deg",
                 "fig10_root_locus_30deg", "fig11_root_locus_45deg", "fig06_nyquist",
                 "fig12_forced_response", "fig13_actuator"):
        for ext in ("png", "json", "csv"):
            assert (tmp_path / f"{stem}.{ext}").stat().st_size > 0
    # the quick grid: 12 speeds 7 -> 75 m/s on each roll line
    with open(tmp_path / "fig09_root_locus_15deg.csv") as fh:
        v = [float(r["speed_m_s"]) for r in csv.DictReader(fh)]
    assert len(v) == 12 and v[0] == 7.0 and v[-1] == 75.0
    text = (tmp_path / "summary.md").read_text()
    assert "**Quick run**" in text and text.count("|") > 40
    assert (tmp_path / "benchmark_bicycle.md").stat().st_size > 0
    rows = {r["quantity"]: r for r in d["summary"]}
    wob = rows["wobble frequency, 75 m/s 15 deg"]
    assert 40 < wob["ours"] < 56  # a wobble-like mode was found at the design point
    assert rows["theta at trim, 75 m/s 15 deg, da0 = 15 mm"]["verdict"] == "holds"  # fitted
    assert all(r["verdict"] in ("holds", "does not hold", "") for r in d["summary"])
    assert "decay-time reduction by control (%)" in rows
    assert main(["reproduce", "--out", str(tmp_path), "--skip", "everything"]) == 2


@pytest.mark.slow
@pytest.mark.timeout(1800)
def test_reproduce_quick_with_design(tmp_path, capsys):
    """``motovg reproduce --quick`` with the design studies: 3 + 2 optimiser steps on the
    12-point grid, verification on 36 points, a 5 x 5 landscape."""
    rc = main(["reproduce", "--out", str(tmp_path), "--json", "--quick"])
    assert rc == 0
    d = strict_loads(capsys.readouterr().out)
    assert d["quick"] is True
    h = strict_loads((tmp_path / "compensator_history.json").read_text())["history"]
    assert len(h) == 4  # the start and 3 steps
    s = strict_loads((tmp_path / "geometry_summary.json").read_text())
    assert s["steps"] == 2 and len(s["verification_grid"]["speeds_m_s"]) == 12
    assert s["optimised"]["verification"]["of"] == 36
    land = strict_loads((tmp_path / "landscape.json").read_text())
    assert np.shape(land["kc_omega"]["worst"]) == (5, 5) and land["n_points"] == 12


@pytest.mark.slow
@pytest.mark.timeout(2400)
def test_reproduce_complete_with_design(tmp_path, capsys):
    """The complete main job, design studies included (slow: ~12 min on 2 cores)."""
    rc = main(["reproduce", "--out", str(tmp_path), "--json"])
    assert rc == 0
    d = strict_loads(capsys.readouterr().out)
    # issue 6: the design rows and files
    des = [r for r in d["summary"] if r["paper_source"].startswith("issue 6")]
    assert len(des) >= 8
    for stem in ("compensator_convergence", "compensator_root_loci", "compensator_forced",
                 "geometry_convergence", "geometry_root_loci", "geometry_forced",
                 "landscape"):
        assert (tmp_path / f"{stem}.png").stat().st_size > 0
    for stem in ("compensator_history", "compensator_summary", "geometry_history",
                 "geometry_summary", "landscape"):
        assert strict_loads((tmp_path / f"{stem}.json").read_text())


@pytest.mark.slow
@pytest.mark.timeout(1800)
def test_cli_optimise(tmp_path, capsys):
    """`motovg optimise` (after the reproduce test in the same process, the design program
    is already compiled)."""
    rc = main(["optimise", "--study", "compensator", "--out", str(tmp_path), "--steps", "2",
               "--no-forced", "--json"])
    assert rc == 0
    d = strict_loads(capsys.readouterr().out)
    assert d["study"] == "compensator" and d["steps"] == 2
    h = strict_loads((tmp_path / "compensator_history.json").read_text())["history"]
    assert len(h) == 3 and all("violations" in r for r in h)
    assert d["optimised"]["x"]["p13_dx_m"] == 0.0
    assert (tmp_path / "compensator_convergence.png").stat().st_size > 0
    # the geometry study warm-started from that optimum and its mode references
    rc = main(["optimise", "--study", "geometry", "--out", str(tmp_path), "--steps", "1",
               "--no-forced", "--lr", "0.01", "--json", "--start",
               str(tmp_path / "compensator_summary.json")])
    assert rc == 0
    g = strict_loads(capsys.readouterr().out)
    assert g["start"] == d["optimised"]["x"]
    assert g["free"][-1] == "p21_dz_m"
    assert main(["optimise", "--study", "compensator", "--out", str(tmp_path), "--steps",
                 "0"]) == 2
    assert main(["optimise", "--study", "geometry", "--out", str(tmp_path), "--start",
                 str(tmp_path / "missing.json")]) == 2


@pytest.mark.full
@pytest.mark.timeout(900)
def test_cli_simulate(tmp_path, capsys):
    out = tmp_path / "sim.npz"
    rc = main(["simulate", "--speed", "20", "--roll", "5", "--duration", "0.5", "--out",
               str(out), "--plot", "--json"])
    assert rc == 0
    d = strict_loads(capsys.readouterr().out)
    assert d["trimmed"] and d["trim_residual"] < 1e-7
    assert abs(d["roll_final_deg"] - 5.0) < 0.1 and d["speed_max_rel_dev"] < 0.01
    data = np.load(out)
    assert {"t_s", "roll", "steer", "yaw_rate", "swingarm_angle"} <= set(data.files)
    assert (tmp_path / "sim.png").stat().st_size > 0
    assert main(["simulate", "--speed", "2", "--out", str(out)]) == 2
    # the Rosenbrock-W solver gives the same end state (CSV output this time)
    csv = tmp_path / "sim.csv"
    rc = main(["simulate", "--speed", "20", "--roll", "5", "--duration", "0.5", "--out",
               str(csv), "--json", "--solver", "ros34pw2"])
    assert rc == 0
    d2 = strict_loads(capsys.readouterr().out)
    assert d2["solver"] == "ros34pw2" and d["solver"] == "tsit5"
    assert abs(d2["roll_final_deg"] - d["roll_final_deg"]) < 1e-4
    with pytest.raises(SystemExit):
        main(["simulate", "--speed", "20", "--out", str(out), "--solver", "rk45"])
