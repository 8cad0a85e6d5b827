import csv
import subprocess
import sys

import numpy as np
import pytest
from helpers import strict_loads

import motovg_jax as mv
from motovg_jax.app.cli import main

# Each body's centre-of-mass point, as the notes of the parameter file's [points] table
# name them (written here, not taken from motovg_jax.params.BODY_COM_POINT)
_COM_POINT = {"main_frame": "p8", "rider_upper": "p10", "front_frame": "p3",
              "front_unsprung": "p5", "swing_arm": "p14", "front_wheel": "p6",
              "rear_wheel": "p7"}


def _raw_parameter_file():
    """The shipped parameter file read as plain TOML (no package loader)."""
    import tomllib

    return tomllib.loads(mv.params.default_parameter_file().read_text())


def _loads_by_moments(raw, load_factor):
    """(front, rear) normal loads (N) of the rigid machine on contacts directly below the
    wheel centres p6 and p7, each from its own moment balance: the front load about the
    rear contact, the rear load about the front contact."""
    pts = {k: np.asarray(v["value"], dtype=float) for k, v in raw["points"].items()}
    g = raw["environment"]["gravity"]["value"] * load_factor
    xf, xr = pts["p6"][0], pts["p7"][0]
    weights = {b: raw["bodies"][b]["mass"]["value"] * g for b in _COM_POINT}
    x = {b: pts[p][0] for b, p in _COM_POINT.items()}
    front = sum(weights[b] * (x[b] - xr) for b in weights) / (xf - xr)
    rear = sum(weights[b] * (xf - x[b]) for b in weights) / (xf - xr)
    return front, rear, sum(weights.values())


def test_static_loads_sum_to_weight(params):
    """``static_wheel_loads`` against a balance written here from the raw parameter file:
    the front load from the moments about the rear contact and the rear load from the
    moments about the front contact (the implementation takes rear = weight - front, so a
    check of the sum alone would restate it), at load factors 1 and 1/cos 30 deg. The
    reference's two independent loads carry the weight; every body of the file is
    counted, at a point the file's notes name as its centre of mass."""
    raw = _raw_parameter_file()
    assert set(_COM_POINT) == set(raw["bodies"])
    for b, p in _COM_POINT.items():
        note = raw["points"][p]["note"]
        assert "centre of mass" in note or "wheel centre" in note, (b, p, note)
    for n in (1.0, 1.0 / np.cos(np.deg2rad(30.0))):
        f, r = (float(v) for v in mv.analysis.static_wheel_loads(params, n))
        f_ref, r_ref, w = _loads_by_moments(raw, n)
        assert abs(f_ref + r_ref - w) < 1e-12 * w  # the two balances close
        assert abs(f - f_ref) < 1e-12 * w, (n, f, f_ref)
        assert abs(r - r_ref) < 1e-12 * w, (n, r, r_ref)
    assert 0.45 < f_ref / w < 0.5  # front share of the 250.65 kg: 46.9 %


def test_calibrated_free_length_puts_swing_arm_at_trim_angle(params):
    """Independent check of the provisional calibration (which solves the virtual-work
    balance Fs dl/dtheta + N_r dz7/dtheta - n g (m_rw dz7/dtheta + m_sa dz14/dtheta) = 0
    with eq (3)'s leverage ratio, autodiff of the swing-arm kinematics and
    ``static_wheel_loads``): with the calibrated free length, the swing arm and rear wheel
    sit at the minimum of their potential energy

        U(theta) = k (free - l(theta))^2 / 2 + n g (m_rw z7 + m_sa z14) - N_r z7

    (spring energy, the weights at load factor n = 1/cos 15 deg, the rear normal load N_r
    as a constant force at the contact below the wheel centre), written here: the swing arm
    rotated about p11 in the test, N_r from the moment balance about the front contact
    (:func:`_loads_by_moments`), l(theta) from eq (2) (checked by construction in
    tests/test_linkage.py). The minimum is found by bisection on central differences of U
    and must be the target 0.0794 rad: measured 4.0e-11 rad off, the O(h^2) truncation of
    the differences (slope -2.6e-7 N m/rad there at h = 1e-5, against U'' = 6.4e3 N m)."""
    cal, info = mv.analysis.calibrate_rear_free_length(params, 0.0794, 0.015)
    assert 0.31 < info["free_length_m"] < 0.36
    n = 1.0 / np.cos(np.deg2rad(15.0))
    assert abs(info["load_factor"] - n) < 1e-15
    _, n_rear, _ = _loads_by_moments(_raw_parameter_file(), n)
    pts = {k: np.asarray(getattr(cal.points, k), dtype=float) for k in ("p7", "p11", "p14")}
    th0 = np.arctan2(pts["p11"][1] - pts["p7"][1], pts["p11"][0] - pts["p7"][0])
    g = n * float(cal.gravity_m_s2)
    m_rw = float(cal.bodies.rear_wheel.mass_kg)
    m_sa = float(cal.bodies.swing_arm.mass_kg)
    k, free = float(cal.rear_unit.stiffness_N_per_m), float(cal.rear_unit.free_length_m)

    def z(p, theta):  # height of a swing-arm point turned about p11 to theta
        c, s = np.cos(theta - th0), np.sin(theta - th0)
        d = pts[p] - pts["p11"]
        return pts["p11"][1] + s * d[0] + c * d[1]

    def energy(theta):
        l = float(mv.geometry.spring_length(cal, theta, 0.015))
        z7 = z("p7", theta)
        return 0.5 * k * (free - l) ** 2 + g * (m_rw * z7 + m_sa * z("p14", theta)) - n_rear * z7

    def slope(theta, h=1e-5):
        return (energy(theta + h) - energy(theta - h)) / (2 * h)

    lo, hi = 0.0, 0.2
    assert slope(lo) < 0 < slope(hi)  # one minimum in the travel
    for _ in range(45):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if slope(mid) < 0 else (lo, mid)
    assert abs(0.5 * (lo + hi) - 0.0794) < 1e-10, 0.5 * (lo + hi)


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
    # --da reaches eq (2) (which tests/test_linkage.py checks by construction)
    assert d2["l_m"] == float(mv.geometry.spring_length(mv.default_parameters(), 0.0794, 0.02))


def test_cli_takes_negative_numbers_in_exponent_form(capsys):
    """``--theta -1e-03`` (argparse alone reads a token like that as an option)."""
    rc, out = _run(capsys, "linkage", "--theta", "-1e-03", "--da", "-2.5E-3", "--json")
    d = strict_loads(out)
    assert rc == 0 and d["theta_rad"] == -1e-3 and d["da_m"] == -2.5e-3


def test_cli_set_accepts_a_coordinate_key(capsys):
    """``--set points.p13[x]=...`` (the key syntax the sensitivity table prints) moves that
    coordinate only: the same numbers as ``--set points.p13=X,Z`` with Z unchanged."""
    z = float(mv.params.values_of(mv.calibrated_parameters())["points.p13"][1])
    outs = []
    for assignment in ("points.p13[x]=0.492", f"points.p13=0.492,{z!r}"):
        rc, out = _run(capsys, "linkage", "--theta", "0.0794", "--set", assignment, "--json")
        assert rc == 0
        outs.append({k: v for k, v in strict_loads(out).items()
                     if k not in ("parameters", "parameter_overrides")})  # the --set text
    rc, base = _run(capsys, "linkage", "--theta", "0.0794", "--json")
    assert outs[0] == outs[1] and outs[0]["l0_m"] != strict_loads(base)["l0_m"]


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
    assert "`--zeta` must lie in (0, 10]" in capsys.readouterr().err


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


#: Every subcommand that builds the model, with the arguments it requires.
MODEL_COMMANDS = {
    "linkage": ["--theta", "0.08"], "trim": ["--speed", "75"], "modes": ["--speed", "75"],
    "sweep": ["--out", "x"], "nyquist": ["--speed", "75", "--out", "x.png"],
    "force": ["--speed", "75", "--out", "x"], "simulate": ["--speed", "20", "--out", "x.npz"],
    "sensitivity": ["--speed", "75"], "uncertainty": ["--speed", "75", "--out", "x"],
    "optimise": ["--study", "compensator", "--out", "x"], "reproduce": []}


def test_every_model_command_takes_the_actuator_path():
    """``--actuator-path`` on every subcommand that builds the model (absent: the models'
    default, decided in docs/compensator.md); the subcommands that do not build one
    (compensator) are the only ones without it."""
    from motovg_jax.app.cli import build_parser
    from motovg_jax.app.cli._common import actuator_path_from_args
    from motovg_jax.models import DEFAULT_ACTUATOR_PATH

    parser = build_parser()
    for cmd, req in MODEL_COMMANDS.items():
        for path in ("unit", "spring"):
            args = parser.parse_args([cmd, *req, "--actuator-path", path])
            assert actuator_path_from_args(args) == path, cmd
        assert actuator_path_from_args(parser.parse_args([cmd, *req])) == DEFAULT_ACTUATOR_PATH
    sub = next(a for a in parser._actions if a.dest == "command")
    assert set(sub.choices) - set(MODEL_COMMANDS) == {"compensator"}
    assert DEFAULT_ACTUATOR_PATH == "spring"


def test_linkage_json_on_both_actuator_paths(capsys):
    """``motovg linkage``: the path is recorded; on 'spring' the damper is not stroked by the
    actuator's rate (theta_dot = 0: no damper force), on 'unit' it is (-c dl/dda da_dot)."""
    out = {}
    for path in ("spring", "unit"):
        rc = main(["linkage", "--theta", "0.0794", "--da", "0.015", "--da-dot", "0.5",
                   "--actuator-path", path, "--json"])
        assert rc == 0
        out[path] = strict_loads(capsys.readouterr().out)
        assert out[path]["actuator_path"] == path
    c = float(mv.default_parameters().rear_unit.damping_Ns_per_m)
    assert out["spring"]["damper_rate_m_s"] == 0.0 and out["spring"]["damper_force_N"] == 0.0
    assert abs(out["unit"]["damper_force_N"] + c * out["unit"]["dl_dda"] * 0.5) < 1e-9
    assert out["unit"]["l_m"] == out["spring"]["l_m"]


def test_console_entry_point_runs():
    r = subprocess.run([sys.executable, "-m", "motovg_jax", "linkage", "--theta", "0.1",
                        "--json"], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    assert strict_loads(r.stdout)["theta_rad"] == 0.1


def cells_other(text, start):
    """The last two cells (the other actuator path) of the summary.md row that starts so."""
    ln = next(x for x in text.splitlines() if x.startswith(f"| {start}"))
    cells = [c.strip() for c in ln.strip().strip("|").split(" | ")]
    return cells[-2], cells[-1]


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
    assert "**Quick run**" in text
    # summary.md is the table of summary.json: one row per entry, with its verdict
    table = [ln for ln in text.splitlines() if ln.startswith("| ") and "---" not in ln][1:]
    assert len(table) == len(d["summary"])
    for ln, r in zip(table, d["summary"], strict=True):
        cells = [c.strip() for c in ln.strip("|").split(" | ")]
        assert cells[0] == r["quantity"] and cells[6] == r["verdict"], (ln, r)
    bench = (tmp_path / "benchmark_bicycle.md").read_text().splitlines()
    assert bench[0] == "| C (1/rad) | capsize | weave | castor |" and len(bench) >= 6, bench
    rows = {r["quantity"]: r for r in d["summary"]}
    assert all(r["verdict"] in ("holds", "does not hold", "", "holds (by construction)")
               for r in d["summary"])
    # held-out numbers, recomputed here by an independent route:
    # eq (8) at 27.5 rad/s with the paper's kc = -5, zeta = 0.5, omega = 10
    s_ = 27.5j
    k = -5.0 * s_ / (s_ * s_ + 2 * 0.5 * 10.0 * s_ + 100.0)
    assert abs(rows["abs K(j27.5)"]["ours"] - 20 * np.log10(abs(k))) < 1e-9
    assert abs(rows["phase K(j27.5)"]["ours"] - np.degrees(np.angle(k)) % 360) < 1e-9
    assert rows["abs K(j27.5)"]["verdict"] == "holds"  # paper: -14.28 dB
    # Fig. 4's readings (lengths 0.5 %, slopes 1 %) from the paper's points: not fitted
    for q in ("l at theta=0.0794, da=0", "l at theta=0.0794, da=30 mm",
              "dl/dtheta at theta=0.0794, da=0", "dl/dtheta at theta=0.0794, da=30 mm"):
        assert rows[q]["verdict"] == "holds", rows[q]
    assert abs(rows["l at theta=0.0794, da=0"]["ours"]
               - float(mv.geometry.spring_length(mv.default_parameters(), 0.0794, 0.0))) < 1e-12
    # the verdict column is the tolerance applied to the difference, for every row with one
    for r in d["summary"]:
        if r.get("tolerance_pct") is not None and r["rel_diff_pct"] is not None:
            assert (r["verdict"] == "holds") == (abs(r["rel_diff_pct"]) <= r["tolerance_pct"])
    # the wobble at the design point and the forced rows (values from the runs, not fitted)
    assert 40 < rows["wobble frequency, 75 m/s 15 deg"]["ours"] < 56
    assert rows["actuator displacement within +-25 mm"]["verdict"] == "holds (by construction)"
    # the controlled-machine rows C1-C11 on both actuator paths (docs/compensator.md): the
    # figures on the default path, the other path's beside them and in its own folder
    assert d["actuator_path"] == "spring"
    crit = [r for r in d["summary"] if r["quantity"][:2] in ("C1", "C2", "C3", "C4", "C5",
                                                             "C6", "C7", "C8", "C9")]
    assert len(crit) == 11 and {r["actuator_path"] for r in crit} == {"spring"}
    assert {r["other_path"] for r in crit} == {"unit"}
    assert all(r["verdict"] in ("holds", "does not hold") and r["other_verdict"] in (
        "holds", "does not hold") for r in crit)
    assert all(r["actuator_path"] == "spring" for r in d["summary"])
    c1 = next(r for r in crit if r["quantity"].startswith("C1:"))
    for folder, key in ((tmp_path, "verdict"), (tmp_path / "actuator_path_unit",
                                                "other_verdict")):
        ny = strict_loads((folder / "fig06_nyquist.json").read_text())
        assert ny["actuator_path"] == ("spring" if key == "verdict" else "unit")
        assert (c1[key] == "holds") == (100.0 <= ny["phase_needed_deg"] <= 160.0), (c1, ny)
        for stem in ("fig06_nyquist", "fig09_root_locus_15deg", "fig12_forced_response",
                     "fig13_actuator"):
            assert (folder / f"{stem}.png").stat().st_size > 0
    assert cells_other(text, "C1:") == (c1["other_ours"], c1["other_verdict"])
    assert main(["reproduce", "--out", str(tmp_path), "--skip", "everything"]) == 2


@pytest.mark.slow
@pytest.mark.timeout(1800)
def test_reproduce_quick_with_design(tmp_path, capsys):
    """``motovg reproduce --quick`` with the design studies of the default protocol: K(s)
    and the blended family (four starts each), the scheduled family (from the paper's
    design and the K(s) optimum), 3 trust-region iterations per start on the 12-point grid,
    verification on 36 points, the three fronts, a 5 x 5 landscape."""
    rc = main(["reproduce", "--out", str(tmp_path), "--json", "--quick"])
    assert rc == 0
    d = strict_loads(capsys.readouterr().out)
    assert d["quick"] is True
    for study, n in (("compensator", 4), ("blended", 4), ("scheduled", 2)):
        s = strict_loads((tmp_path / f"{study}_summary.json").read_text())
        assert s["steps"] == 3 and s["method"] == "slsqp" and len(s["starts"]) == n
        assert s["compensator_mode"] == "dominant"
        assert s["actuator_limits"]["mode"] == "envelope" and s["config"]["forced_weave"]
        assert len(s["verification_grid"]["speeds_m_s"]) == 12
        assert s["optimised"]["verification"]["of"] == 36
    front = strict_loads((tmp_path / "front.json").read_text())
    assert set(front["families"]) == {"compensator", "blended", "scheduled"}
    assert (tmp_path / "scheduled_schedule.png").stat().st_size > 0
    assert any(r["quantity"].startswith("scheduled optimum") for r in d["summary"])
    land = strict_loads((tmp_path / "landscape.json").read_text())
    assert np.shape(land["kc_omega"]["worst"]) == (5, 5) and land["n_points"] == 12


@pytest.mark.slow
@pytest.mark.timeout(2400)
def test_reproduce_complete_with_design(tmp_path, capsys):
    """The complete main job, design studies included (slow: ~12 min on 2 cores)."""
    rc = main(["reproduce", "--out", str(tmp_path), "--json"])
    assert rc == 0
    d = strict_loads(capsys.readouterr().out)
    # the design rows and files
    des = [r for r in d["summary"] if r["paper_source"].startswith("design study")]
    assert len(des) >= 8
    for stem in ("compensator_convergence", "compensator_root_loci", "compensator_forced",
                 "blended_convergence", "blended_root_loci", "blended_forced",
                 "scheduled_convergence", "scheduled_root_loci", "scheduled_forced",
                 "scheduled_schedule", "pareto", "landscape"):
        assert (tmp_path / f"{stem}.png").stat().st_size > 0
    for stem in ("compensator_history", "compensator_summary", "blended_history",
                 "blended_summary", "scheduled_history", "scheduled_summary", "front",
                 "landscape"):
        assert strict_loads((tmp_path / f"{stem}.json").read_text())


@pytest.mark.slow
@pytest.mark.timeout(1800)
def test_cli_optimise(tmp_path, capsys):
    """`motovg optimise` (after the reproduce test in the same process, the design program
    is already compiled)."""
    rc = main(["optimise", "--study", "compensator", "--out", str(tmp_path), "--steps", "2",
               "--no-forced", "--json", "--method", "adam"])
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
