"""Uncertainty bands from the provenance: the sampling rules, the Monte Carlo
pipeline, and its first-order cross-check."""

import numpy as np
import pytest
from helpers import strict_loads

from motovg_jax.analysis import DEFAULT_FIXED, sample_parameters
from motovg_jax.params import KIND_RELATIVE_UNCERTAINTY, parameter_provenance, parameter_values


@pytest.fixture(scope="module")
def cal():
    import motovg_jax as mv

    return mv.calibrated_parameters()


@pytest.fixture(scope="module")
def draws(cal):
    return sample_parameters(cal, 3000, seed=7)


def test_sampling_is_seeded(cal):
    a, b = sample_parameters(cal, 5, seed=3), sample_parameters(cal, 5, seed=3)
    c = sample_parameters(cal, 5, seed=4)
    for k in a.values:
        assert np.array_equal(a.values[k], b.values[k])
    assert not np.array_equal(a.values["bodies.main_frame.mass"],
                              c.values["bodies.main_frame.mass"])


def test_sampling_follows_the_provenance(cal, draws):
    """Log-normal positive values: median x0 and s.d. of ln x = the kind's relative
    uncertainty; normal values (coordinates): mean x0, s.d. rel |x0|; fixed values held;
    zero values stay zero. 3000 draws: bounds at ~4 standard errors."""
    x0 = parameter_values(cal)
    prov = parameter_provenance()
    v = draws.values
    n = draws.n
    assert n == 3000 and set(draws.sampled).isdisjoint(DEFAULT_FIXED)
    for k in DEFAULT_FIXED:
        assert np.all(v[k] == x0[k])
    for k in ("bodies.main_frame.mass", "rear_unit.stiffness", "twist.damping",
              "tyres.front.radial_stiffness"):
        rel = KIND_RELATIVE_UNCERTAINTY[prov[k]["kind"]]
        ln = np.log(v[k] / x0[k])
        assert np.all(v[k] > 0)
        assert abs(np.median(ln)) < 4 * 1.25 * rel / np.sqrt(n), k
        assert abs(ln.std() / rel - 1) < 4 / np.sqrt(2 * n), k
    k = "points.p21"
    rel = KIND_RELATIVE_UNCERTAINTY[prov[k]["kind"]]
    sd = v[k].std(axis=0) / (rel * np.abs(np.asarray(x0[k])))
    assert np.all(np.abs(sd - 1) < 4 / np.sqrt(2 * n))
    assert np.all(np.abs(v[k].mean(axis=0) - x0[k]) < 4 * rel * np.abs(x0[k]) / np.sqrt(n))
    assert np.all(v["bodies.main_frame.inertia_axes_tilt"] == 0.0)  # zero: no relative error
    assert "bodies.main_frame.inertia_axes_tilt" not in draws.sampled
    assert all(np.any(v[k].std(axis=0) > 0) for k in draws.sampled)
    # logit-normal inside (0, pi/2): median x0, first-order s.d. rel |x0| (5 %: the
    # curvature of the logistic changes the s.d. by well under 1 %)
    k = "geometry.caster"
    rel = KIND_RELATIVE_UNCERTAINTY[prov[k]["kind"]]
    assert abs(np.median(v[k]) - x0[k]) < 4 * 1.25 * rel * x0[k] / np.sqrt(n)
    assert abs(v[k].std() / (rel * x0[k]) - 1) < 4 / np.sqrt(2 * n) + 0.01


def test_sampling_respects_the_physical_bounds(cal, draws):
    """Every accepted draw has positive-definite inertia tensors whose principal moments
    satisfy the triangle inequality, the caster inside (0, pi/2), theta_bump <
    theta_rebound and the identified values inside their identification ranges; the
    rejected draws are counted by bound."""
    from motovg_jax.params import BODY_NAMES, identification_file, read_calibration

    v = draws.values
    for b in BODY_NAMES:
        g = f"bodies.{b}."
        t = np.zeros((draws.n, 3, 3))
        t[:, 0, 0], t[:, 1, 1], t[:, 2, 2] = v[g + "I_roll"], v[g + "I_pitch"], v[g + "I_yaw"]
        t[:, 0, 2] = t[:, 2, 0] = v[g + "I_roll_yaw"]
        ev = np.linalg.eigvalsh(t)
        assert np.all(ev[:, 0] > 0) and np.all(ev[:, 2] <= ev[:, 0] + ev[:, 1]), b
    c = v["geometry.caster"]
    assert np.all((c > 0) & (c < np.pi / 2))
    assert np.all(v["rear_unit.theta_bump"] < v["rear_unit.theta_rebound"])
    for k, e in read_calibration(identification_file()).items():
        if "range" in e and k in draws.sampled:
            lo, hi = e["range"]
            assert np.all((v[k] > lo) & (v[k] < hi)), k
    why = dict(draws.rejected_by)
    assert sum(why.values()) == draws.rejected > 0
    # the front unsprung inertias (estimate, 30 %: I_roll = I_pitch = 0.1 against I_yaw =
    # 0.02) break the triangle inequality most often
    assert max(why, key=why.get) == "front_unsprung inertia triangle inequality"
    small = sample_parameters(cal, 200, seed=1, scale=0.05)
    assert small.rejected == 0


def test_sampling_uses_the_given_parameter_file(cal, tmp_path):
    """The kinds come from the parameter file given (here a copy of the shipped file in
    which the front unsprung mass is an estimate, 30 %, not measured, 5 %); the
    identification's ranges bound only the shipped file's draws, and a value outside the
    interval its draws are bounded to is refused up front, naming the key."""
    from motovg_jax.params import default_parameter_file, replace_values

    text = default_parameter_file().read_text()
    line = next(ln for ln in text.splitlines() if ln.startswith("mass       = { value = 7.25"))
    own = tmp_path / "own.toml"
    own.write_text(text.replace(line, line.replace('kind = "measured"', 'kind = "estimate"')))
    k = "bodies.front_unsprung.mass"
    x0 = parameter_values(cal)[k]
    for path, rel in ((None, 0.05), (own, 0.30)):
        ln = np.log(sample_parameters(cal, 400, seed=2, parameter_file=path).values[k] / x0)
        assert abs(ln.std() / rel - 1) < 4 / np.sqrt(800), path
    stiff = replace_values(cal, {"twist.stiffness": 4e5})  # above its identified range
    with pytest.raises(ValueError, match=r"`params`: twist\.stiffness = 400000\.0 lies "
                                         r"outside \(30000, 300000\)"):
        sample_parameters(stiff, 3)
    s = sample_parameters(stiff, 50, seed=3, parameter_file=own)
    assert np.any(s.values["twist.stiffness"] > 3e5)


@pytest.mark.parametrize("kw, match", [
    (dict(n_samples=0), "n_samples"), (dict(n_samples=2.5), "n_samples"),
    (dict(n_samples=3, seed=-1), "seed"), (dict(n_samples=3, scale=0.0), "scale"),
    (dict(n_samples=3, scale=float("nan")), "scale"),
    (dict(n_samples=3, fixed=("no.such",)), "fixed"),
])
def test_sampling_bad_input(cal, kw, match):
    with pytest.raises(ValueError, match=match):
        sample_parameters(cal, **kw)


def test_uncertainty_bad_input():
    import motovg_jax as mv
    from motovg_jax.analysis import uncertainty
    from motovg_jax.models import SELModel

    m = SELModel(mv.calibrated_parameters())
    for kw, match in ((dict(speed_m_s=150.0), "speed_m_s"), (dict(roll_rad=1.2), "roll_rad"),
                      (dict(n_speeds=0), "n_speeds"), (dict(n_samples=0), "n_samples")):
        with pytest.raises(ValueError, match=match):
            uncertainty(m, **{"n_samples": 2, **kw})


@pytest.mark.full
def test_cli_uncertainty(tmp_path, capsys):
    """``motovg uncertainty`` end to end on a few samples: strict JSON on stdout and in
    the file, every sample accounted for (found + failed = samples), quantiles ordered,
    probabilities in [0, 1], the bands over the line, the plots and the npz."""
    from motovg_jax.app.cli import main

    rc = main(["uncertainty", "--speed", "75", "--roll", "15", "--samples", "18", "--seed",
               "2", "--n-speeds", "6", "--controlled", "--out", str(tmp_path), "--json"])
    cap = capsys.readouterr()
    assert rc == 0, cap.err
    s = strict_loads(cap.out)
    f = strict_loads((tmp_path / "uncertainty.json").read_text())
    assert s["n_samples"] == f["n_samples"] == 18 and s["n_devices"] == 1
    assert len(f["speeds_m_s"]) == 6 and f["speeds_m_s"][-1] == 75.0
    for c in ("nominal", "controlled"):
        for m in ("weave", "wobble"):
            b = f[c][m]
            assert b["n"] + f["failed"]["trim"] + f["failed"][c][m] == 18
            q = b["real_1_s"]
            assert q["q05"] <= q["q50"] <= q["q95"]
            assert 0.0 <= b["p_stable"] <= 1.0
            assert len(f["bands"][c][m]["real_1_s"]["q50"]) == 6
    assert 0.0 <= f["p_k_improves_weave"] <= 1.0
    for c in ("nominal", "controlled"):  # every converged sample's names were checked
        for m in ("weave", "wobble", "capsize"):
            v = f["mode_check"][c][m]
            if v["checked"]:
                assert v["kept"] + v["renamed"] + v["missing"] == 18 - f["failed"]["trim"]
    assert "names checked by mode shape" not in cap.out  # the text is not the JSON
    npz = np.load(tmp_path / "uncertainty_samples.npz")
    assert npz["nominal_weave"].shape == (18,)
    assert np.sum(np.isfinite(npz["nominal_weave"])) == f["nominal"]["weave"]["n"]
    for name in ("uncertainty_bands.png", "uncertainty_hist.png"):
        assert (tmp_path / name).stat().st_size > 10_000


@pytest.mark.full
def test_first_order_variance_matches_monte_carlo():
    """For small uncertainties (scale 0.05) the Monte Carlo variance of the weave and
    wobble real parts and frequencies at 75 m/s, 15 deg (128 samples) agrees with the
    first-order variance sum (d q / d x_i)^2 sigma_i^2 from the adjoint sensitivities
    within 4 standard errors of a variance estimate (sqrt(2 / (N - 1)) = 12.5 %), and the
    Monte Carlo mean with the nominal value within 4 standard errors of a mean."""
    import motovg_jax as mv
    from motovg_jax.analysis import (
        first_order_variance,
        mode_sensitivities,
        named_modes_at,
        uncertainty,
    )
    from motovg_jax.models import SELModel

    m = SELModel(mv.calibrated_parameters())
    roll = np.deg2rad(15.0)
    tr, named = named_modes_at(m, 75.0, roll)
    sens = mode_sensitivities(m, tr, {k: named[k] for k in ("weave", "wobble")})
    n, scale = 128, 0.05
    res = uncertainty(m, 75.0, roll, n_samples=n, seed=11, scale=scale, n_speeds=1)
    assert res["failed"]["trim"] == 0
    se = np.sqrt(2.0 / (n - 1))
    for mode in ("weave", "wobble"):
        lam = np.asarray(res["samples"]["nominal"][mode])
        assert np.all(np.isfinite(lam))
        for q, x in (("real_1_s", lam.real), ("frequency_rad_s", np.abs(lam.imag))):
            v1 = first_order_variance(sens, mode, q, scale=scale)
            vmc = float(np.var(x, ddof=1))
            print(mode, q, "first order", v1, "Monte Carlo", vmc, "ratio", vmc / v1)
            assert abs(vmc / v1 - 1) < 4 * se, (mode, q, vmc, v1)
            nominal = sens.value_of(mode, q)
            assert abs(x.mean() - nominal) < 4 * np.sqrt(v1 / n), (mode, q)


def _planted_eigensystem():
    """A hand-made eigen-set over a few coordinates: a weave (roll, yaw, lateral), a
    wobble (steer), a capsize (real, roll), an in-plane pitch mode in the wobble's band
    with a touch of steer, and a frame-twist mode (more twist than steer) at 110 rad/s."""
    states = ("y", "yaw", "roll", "lean", "twist", "steer", "pitch", "z")
    shapes = {  # eigenvalue: amplitudes over the states
        -0.8 + 27j: {"y": 0.6, "yaw": 0.3, "roll": 0.5, "steer": 0.3},
        -1.5 + 48j: {"steer": 0.9, "twist": 0.1, "y": 0.1},
        -0.01 + 0j: {"roll": 0.9, "y": 0.4},
        -5.0 + 40j: {"pitch": 0.95, "z": 0.3, "steer": 0.02},
        -14.0 + 110j: {"twist": 0.7, "steer": 0.5},
    }
    lam, cols = [], []
    for x, amp in shapes.items():
        v = np.array([amp.get(s, 0.0) for s in states], dtype=complex)
        v[states.index("roll")] *= 1 + 0.2j  # a phase: complex vectors, as eig gives
        for y, w in ((x, v), (np.conj(x), np.conj(v))) if x.imag else ((x, v),):
            lam.append(complex(y))
            cols.append(w / np.linalg.norm(w))
    return np.array(lam), np.stack(cols, axis=1), states


def test_mode_names_are_checked_against_the_eigenvectors(cal):
    """Two branches planted swapped (the weave's eigenvalue named wobble and the other way
    round) are renamed from the eigenvectors; the capsize keeps its name; the in-plane mode
    in the wobble's band and the frame-twist mode never take the wobble's name; a
    weave and a wobble mixed at one frequency are told apart by their steer."""
    from motovg_jax.analysis import check_mode_names

    lam, vec, states = _planted_eigensystem()
    weave, wobble, capsize = -0.8 + 27j, -1.5 + 48j, -0.01 + 0j
    checked, status, mixed = check_mode_names(
        lam, vec, states, cal, {"weave": wobble, "wobble": weave, "capsize": capsize})
    assert checked == {"weave": weave, "wobble": wobble, "capsize": capsize}
    assert status == {"weave": "renamed", "wobble": "renamed", "capsize": "kept"}
    assert not any(mixed.values())
    # names given right are kept (the conjugate is the same mode)
    _, status, _ = check_mode_names(lam, vec, states, cal,
                                    {"weave": np.conj(weave), "wobble": wobble})
    assert status["weave"] == status["wobble"] == "kept" and status["capsize"] == "renamed"
    # without the true wobble: the pitch mode (in-plane) and the frame-twist mode (more
    # twist than steer) both lie in its band, and neither is named wobble
    keep = np.abs(lam - wobble) > 1e-9
    keep &= np.abs(lam - np.conj(wobble)) > 1e-9
    checked, status, _ = check_mode_names(lam[keep], vec[:, keep], states, cal, {})
    assert status["wobble"] == "missing" and np.isnan(checked["wobble"])
    # a mixed pair at one frequency: the one with more steer is the wobble, both flagged
    a = np.array([0.5, 0.2, 0.4, 0, 0, 0.55, 0, 0], dtype=complex)  # more steer
    b = np.array([0.6, 0.25, 0.45, 0, 0, 0.45, 0, 0], dtype=complex)
    lam2 = np.array([-1 + 28j, -1 - 28j, 2 + 29j, 2 - 29j])
    vec2 = np.stack([b, b.conj(), a, a.conj()], axis=1)
    checked, status, mixed = check_mode_names(lam2, vec2, states, cal,
                                              {"weave": 2 + 29j, "wobble": -1 + 28j})
    assert checked["wobble"] == 2 + 29j and checked["weave"] == -1 + 28j
    assert status["weave"] == status["wobble"] == "renamed" and mixed["wobble"]


@pytest.mark.full
def test_uncertainty_renames_planted_swapped_branches(monkeypatch):
    """The Monte Carlo with the weave and wobble branches swapped in every sample's
    tracked tables (as a continuation that jumped branches would leave them) reports the
    same checked weave and wobble as the run without the swap, counts every converged
    sample as renamed, and keeps the swapped values under ``continued``."""
    import motovg_jax as mv
    from motovg_jax.analysis import _modes, uncertainty
    from motovg_jax.models import SELModel

    m = SELModel(mv.calibrated_parameters())
    kw = dict(speed_m_s=75.0, roll_rad=np.deg2rad(15.0), n_samples=6, seed=5, n_speeds=1)
    ref = uncertainty(m, **kw)
    real = _modes.grid_modes
    calls = []

    def swapped(res, params, ref_index=-1):
        out = real(res, params, ref_index)
        calls.append(1)
        if len(calls) == 1:  # the first call names the nominal machine: left as it is
            return out
        for t in out["nominal"]:
            a, b = t.pop("weave", None), t.pop("wobble", None)
            t.update({k: v for k, v in (("weave", b), ("wobble", a)) if v is not None})
        return out

    monkeypatch.setattr(_modes, "grid_modes", swapped)
    res = uncertainty(m, **kw)
    n_ok = kw["n_samples"] - res["failed"]["trim"]
    assert res["mode_check"]["nominal"]["weave"]["checked"]
    for mode, other in (("weave", "wobble"), ("wobble", "weave")):
        assert res["nominal"][mode] == ref["nominal"][mode]
        assert res["continued"]["nominal"][mode] == ref["continued"]["nominal"][other]
        assert res["mode_check"]["nominal"][mode]["renamed"] == n_ok > 0
        assert ref["mode_check"]["nominal"][mode]["kept"] >= n_ok - 1
    np.testing.assert_array_equal(res["samples"]["nominal"]["weave"],
                                  ref["samples"]["nominal"]["weave"])
