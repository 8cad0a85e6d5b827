"""Mode sensitivities w.r.t. every value of the parameter file: the adjoint
eigenvalue derivative (``mode="reverse"``) against central differences of re-solved trims
and against the forward form, the provenance ranking, errors, and ``motovg sensitivity``
(the forward form). Two compiled programs (two modes per call) serve every test here."""


import equinox as eqx
import jax.numpy as jnp
import numpy as np
import pytest
from helpers import strict_loads

import motovg_jax as mv
from motovg_jax import analysis as an
from motovg_jax.analysis._trim import _JIT_TRIM
from motovg_jax.app.cli import main
from motovg_jax.models import SELModel
from motovg_jax.params import KIND_RELATIVE_UNCERTAINTY, PARAMETER_KEYS, parameter_values

SPEED, ROLL = 75.0, np.deg2rad(15.0)
# the sensitivity program compiles in 3-8 min: the full tier
pytestmark = [pytest.mark.timeout(1800), pytest.mark.full]


@pytest.fixture(scope="module")
def point():
    model = SELModel(mv.calibrated_parameters())
    tr, named = an.named_modes_at(model, SPEED, ROLL)
    sens = an.mode_sensitivities(model, tr, {"weave": named["weave"],
                                             "wobble": named["wobble"]}, mode="reverse")
    return model, tr, named, sens


_LIN = eqx.filter_jit(lambda m, y, i: an.linearise(m, y, i).A)


def _eig_near(model, params, tr, ref):
    m = SELModel(params)
    t = _JIT_TRIM(m, jnp.asarray(SPEED), jnp.asarray(ROLL), tr.inputs, tr.y)
    assert float(t.residual) < 1e-9
    ev = np.linalg.eigvals(np.asarray(_LIN(m, t.y, t.inputs)))
    return ev[np.argmin(np.abs(ev - ref))]


def test_every_file_value_has_a_derivative(point):
    _, _, _, sens = point
    n_scalars = sum(2 if k.startswith("points.") else 1 for k in PARAMETER_KEYS)
    assert len(sens.keys) == n_scalars > 200
    for mode in ("weave", "wobble"):
        d = sens.d_eigenvalue[mode]
        assert d.shape == (n_scalars,) and np.all(np.isfinite(d))
    # the named eigenvalues are those of the modes table
    assert abs(sens.eigenvalues["weave"] - point[2]["weave"]) < 1e-9


def test_sensitivities_match_central_differences(point):
    """A seeded random sample of 24 file values: d lambda / d p of weave and wobble against
    central differences of fully re-solved trims, step 1e-4 of the value.

    Sampled among the values that matter (|p d lambda / d p| >= 1e-3 1/s for weave or
    wobble, i.e. a 1 % change moves the eigenvalue by >= 1e-5 1/s; 110 of the 224): there
    the relative error |ad - fd| / |fd| must be <= 1e-5. For (value, mode) pairs below that
    threshold the difference scaled by the value, |p (ad - fd)|, must be <= 1e-8 1/s (the
    central difference's round-off: the re-solved eigenvalue carries ~1e-13 1/s)."""
    model, tr, named, sens = point
    vals = parameter_values(model.params)
    v_all = np.abs(sens.values)
    relevant = np.zeros(len(sens.keys), bool)
    for m in ("weave", "wobble"):
        relevant |= v_all * np.abs(sens.d_eigenvalue[m]) >= 1e-3
    assert relevant.sum() > 50
    rng = np.random.default_rng(16)
    sample = rng.choice(np.flatnonzero(relevant), size=24, replace=False)
    worst = 0.0
    for i in sample:
        key = sens.keys[i]
        base, comp = (key.split("[")[0], "xz".index(key[-2])) if "[" in key else (key, None)
        v0 = np.asarray(vals[base], dtype=np.float64)
        h = 1e-4 * abs(float(sens.values[i]))
        lam_pm = {}
        for sgn in (1, -1):
            v = v0.copy()
            if comp is None:
                v = v + sgn * h
            else:
                v[comp] += sgn * h
            p = mv.replace_values(model.params, {base: v.tolist() if v.ndim else float(v)})
            lam_pm[sgn] = {m: _eig_near(model, p, tr, named[m]) for m in ("weave", "wobble")}
        for m in ("weave", "wobble"):
            fd = (lam_pm[1][m] - lam_pm[-1][m]) / (2 * h)
            ad = sens.d_eigenvalue[m][i]
            if v_all[i] * abs(ad) >= 1e-3:
                err = abs(ad - fd) / abs(fd)
                worst = max(worst, err)
                assert err <= 1e-5, (key, m, ad, fd, err)
            else:
                assert v_all[i] * abs(ad - fd) <= 1e-8, (key, m, ad, fd)
    print(f"worst relative error over 24 values x 2 modes: {worst:.2e}")


def test_quantities_and_ranking(point):
    _, _, _, sens = point
    lam, d = sens.eigenvalues["wobble"], sens.d_eigenvalue["wobble"]
    i = sens.keys.index("steering_damper.damping")
    # a steering damper damps the wobble
    assert sens.derivative("wobble", "real_1_s")[i] < 0
    assert sens.derivative("wobble", "damping_ratio")[i] > 0
    # zeta = -Re/|lambda|: its derivative from the complex one, by a small complex step
    eps = 1e-7
    lam2 = lam + eps * d[i]
    fd = ((-lam2.real / abs(lam2)) - (-lam.real / abs(lam))) / eps
    assert sens.derivative("wobble", "damping_ratio")[i] == pytest.approx(fd, rel=1e-5)
    rows = an.rank_sensitivities(sens, "wobble")
    eff = [abs(r["effect"]) for r in rows]
    assert eff == sorted(eff, reverse=True)
    for r in rows[:5] + rows[-5:]:
        assert r["sigma"] == pytest.approx(KIND_RELATIVE_UNCERTAINTY[r["kind"]] * abs(r["value"]))
    zero = [r for r in rows if r["value"] == 0.0]
    assert zero and all(r["sigma"] == 0.0 and r["effect"] == 0.0 for r in zero)
    n_effect = sum(1 for r in rows if r["effect"] != 0.0)
    assert all(r["effect"] == 0.0 for r in rows[n_effect:])  # no relative uncertainty: last
    with pytest.raises(ValueError, match="`mode` must be one of"):
        sens.derivative("weeve")
    with pytest.raises(ValueError, match="`quantity` must be one of"):
        sens.derivative("weave", "phase")


def test_errors(point):
    model, tr, named, _ = point
    with pytest.raises(ValueError, match="`lam_refs` must name at least one mode"):
        an.mode_sensitivities(model, tr, {})
    bad = eqx.tree_at(lambda t: t.residual, tr, jnp.asarray(1.0))
    with pytest.raises(ValueError, match="not converged"):
        an.mode_sensitivities(model, bad, {"weave": named["weave"]})
    with pytest.raises(ValueError, match="no eigenvalue of the linearisation matches"):
        an.mode_sensitivities(model, tr, {"weave": 1000.0 + 1000j})


def test_cli_sensitivity(point, tmp_path, capsys):
    _, _, _, sens = point
    rc = main(["sensitivity", "--speed", "75", "--roll", "15", "--mode", "wobble", "--top",
               "10", "--out", str(tmp_path), "--json"])
    out = capsys.readouterr().out
    assert rc == 0
    d = strict_loads(out)
    assert d["mode"] == "wobble" and len(d["top"]) == 10 and d["n_parameters"] == len(sens.keys)
    assert d["top"][0]["key"] == an.rank_sensitivities(sens, "wobble")[0]["key"]
    assert "gsxr1000_calibrated" in d["parameters"]
    stem = tmp_path / "sensitivity_wobble_real_1_s"
    assert stem.with_suffix(".png").stat().st_size > 10_000
    lines = stem.with_suffix(".csv").read_text().splitlines()
    assert len(lines) == len(sens.keys) + 1 and lines[0].startswith("key,value,unit,kind")
    # every key the table prints is one that --set and --fix take (tests/test_params.py
    # sets and holds each of SCALAR_KEYS)
    printed = {ln.split(",", 1)[0] for ln in lines[1:]}
    assert printed == set(mv.params.SCALAR_KEYS) == set(sens.keys)
    assert mv.params.parse_assignments([f"{d['top'][0]['key']}=1.0"])
    strict_loads(stem.with_suffix(".json").read_text())
    assert not list(tmp_path.glob(".*"))  # no temporary files left
    rc = main(["sensitivity", "--speed", "75", "--roll", "15", "--mode", "weeve"])
    assert rc == 2 and "`--mode` 'weeve' was not found" in capsys.readouterr().err


def test_forward_and_reverse_forms_agree(point):
    """The batched-JVP form (through modes_at_trim's rule) gives the adjoint's numbers (the
    rule transposed and written out): each checks the other."""
    model, tr, named, sens = point
    fwd = an.mode_sensitivities(model, tr, {"weave": named["weave"],
                                            "wobble": named["wobble"]}, mode="forward")
    rev = an.mode_sensitivities(model, tr, {"weave": named["weave"],
                                            "wobble": named["wobble"]}, mode="reverse")
    for m in ("weave", "wobble"):
        scale = np.max(np.abs(rev.d_eigenvalue[m]))
        assert np.max(np.abs(fwd.d_eigenvalue[m] - rev.d_eigenvalue[m])) < 1e-9 * scale
