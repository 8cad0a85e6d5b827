"""Design files (``--compensator FILE``, ``design.read_design_file``): the two forms, the
family a design's values give, every one-line error, and the CLI taking a design (the
conflicts checked before any computation; a computing run in the long tier)."""

import json

import numpy as np
import pytest
from helpers import strict_loads

import motovg_jax as mv
from motovg_jax import design as D
from motovg_jax.app.cli import main


def _toml(tmp_path, body, name="d.toml"):
    p = tmp_path / name
    p.write_text(body)
    return p


def test_toml_and_summary_forms(tmp_path):
    p = _toml(tmp_path, "[design]\nkc_m_rad = -4.0\nda0_m = 0.018\n")
    d = D.read_design_file(p)
    assert d.family == "K(s)" and d.da0_m == 0.018 and not d.moves_geometry()
    # a variable left out keeps the paper's value
    assert d.values == dict(D.PAPER_DESIGN, kc_m_rad=-4.0, da0_m=0.018)
    comp = d.apply_compensator()
    assert isinstance(comp, mv.control.CompensatorParams)
    assert (float(comp.kc), float(comp.da0_m), float(comp.omega_rad_s)) == (-4.0, 0.018, 10.0)
    # the blended family from its gains; mounts move the model's points
    b = D.read_design_file(_toml(tmp_path, "[design]\nk_roll_m_rad = 1.5\np13_dz_m = 0.01\n",
                                 "b.toml"))
    assert b.family == "blended" and b.moves_geometry()
    model = mv.SELModel(mv.calibrated_parameters())
    m2, c2 = b.apply(model)
    assert isinstance(c2, mv.control.BlendedCompensator)
    np.testing.assert_allclose(np.asarray(m2.params.points.p13)
                               - np.asarray(model.params.points.p13), [0.0, 0.01], atol=1e-15)
    # what `motovg optimise` writes
    j = tmp_path / "compensator_summary.json"
    j.write_text(json.dumps({"optimised": {"x": dict(D.PAPER_DESIGN, kc_m_rad=3.0)}}))
    s = D.read_design_file(j)
    assert s.values["kc_m_rad"] == 3.0 and s.summary()["family"] == "K(s)"
    assert s.summary()["file"] == str(j)


@pytest.mark.parametrize("body, name, match", [
    ("[design]\nkc = -4.0\n", "a.toml", r"unknown design variable\(s\) \['kc'\]"),
    ("[design]\nkc_m_rad = 'big'\n", "a.toml", r"`kc_m_rad` must be a finite number"),
    ("[design]\nkc_m_rad = nan\n", "a.toml", r"`kc_m_rad` must be a finite number"),
    ("[design]\nkc_m_rad = true\n", "a.toml", r"`kc_m_rad` must be a finite number"),
    ("[design]\nda0_m = -0.015\n", "a.toml", r"da0_m=-0.015 not in \[0, 0.02\]"),
    ("[design]\nkc_m_rad = -30\n", "a.toml", r"kc_m_rad=-30 not in \[-12, 12\]"),
    ("[compensator]\nkc_m_rad = -4\n", "a.toml", r"has no \[design\] \(or \[schedule\]\) table"),
    ("[design]\n", "a.toml", r"non-empty table"),
    ("[design\n", "a.toml", r"not valid TOML"),
    ('{"optimised": {}}', "a.json", r"not a `motovg optimise` summary"),
    ("{", "a.json", r"not a `motovg optimise` summary"),
    ("kc_m_rad = 1", "a.txt", r"must end in .toml or .json"),
])
def test_bad_design_files(tmp_path, body, name, match):
    p = _toml(tmp_path, body, name)
    with pytest.raises(ValueError, match=match) as e:
        D.read_design_file(p)
    assert "\n" not in str(e.value) and str(p) in str(e.value)


def test_missing_design_file(tmp_path):
    with pytest.raises(ValueError, match="cannot be read"):
        D.read_design_file(tmp_path / "none.toml")


@pytest.mark.parametrize("argv, match", [
    (["modes", "--speed", "75", "--roll", "15", "--controlled", "--da0", "0.01"],
     "`--da0` 0.01 m differs from the design's da0_m 0.018 m"),
    (["trim", "--speed", "75", "--roll", "15"], None),
])
def test_cli_design_conflicts(tmp_path, capsys, argv, match):
    """A ``--da0`` that contradicts the design and a bad file are usage errors (exit 2,
    one line, no traceback), found before any computation."""
    p = _toml(tmp_path, "[design]\nkc_m_rad = -4.0\nda0_m = 0.018\n")
    if match is None:  # a bad file on a command that only trims
        bad = _toml(tmp_path, "[design]\nzeta = 9\n", "bad.toml")
        assert main([*argv, "--compensator", str(bad)]) == 2
        err = capsys.readouterr().err
        assert "zeta=9 not in [0.1, 1.5]" in err and len(err.strip().splitlines()) == 1
        return
    assert main([*argv, "--compensator", str(p)]) == 2
    err = capsys.readouterr().err
    assert match in err and len(err.strip().splitlines()) == 1


def test_cli_nyquist_refuses_blended(tmp_path, capsys):
    b = _toml(tmp_path, "[design]\nk_steer_m_rad = 1.0\n")
    assert main(["nyquist", "--speed", "75", "--roll", "15", "--out", str(tmp_path / "n.png"),
                 "--compensator", str(b)]) == 2
    assert "this design is blended" in capsys.readouterr().err


@pytest.mark.full
@pytest.mark.timeout(900)
def test_cli_modes_with_a_design_file(tmp_path, capsys):
    """``modes --controlled --compensator FILE`` gives the closed loop of the design's
    K(s) at its offset, as the API gives it with that compensator, and echoes the design."""
    p = _toml(tmp_path, "[design]\nkc_m_rad = -4.0\nda0_m = 0.018\n")
    assert main(["modes", "--speed", "75", "--roll", "15", "--controlled", "--json",
                 "--compensator", str(p)]) == 0
    out = strict_loads(capsys.readouterr().out)
    assert out["design"]["file"] == str(p) and out["design"]["x"]["kc_m_rad"] == -4.0
    assert out["da0_m"] == 0.018
    weave = next(m for m in out["modes"] if m["name"] == "weave")
    model = mv.SELModel(mv.calibrated_parameters())
    comp = mv.CompensatorParams(kc=-4.0, da0_m=0.018)
    res = mv.analysis.point_line(model, 75.0, np.deg2rad(15.0), 0.018, comp=comp)
    lam = mv.analysis.grid_modes(res, model.params)["controlled"][0]["weave"][0]
    assert weave["real_1_s"] == pytest.approx(lam.real, abs=1e-9)
    assert abs(weave["imag_rad_s"]) == pytest.approx(abs(lam.imag), abs=1e-9)
    # and it differs from the paper's K(s) at the paper's offset
    assert main(["modes", "--speed", "75", "--roll", "15", "--controlled", "--json"]) == 0
    paper = strict_loads(capsys.readouterr().out)
    assert "design" not in paper
    pw = next(m for m in paper["modes"] if m["name"] == "weave")
    assert abs(pw["real_1_s"] - weave["real_1_s"]) > 1e-3


def test_mirrored_offset_is_named(tmp_path):
    """A design with a negative offset (the old box's mirror image) is refused with the
    way to write it in the box."""
    p = _toml(tmp_path, "[design]\nkc_m_rad = 3.3\nda0_m = -0.015\n")
    with pytest.raises(ValueError, match=r"same closed loop: write the design with da0_m"):
        D.read_design_file(p)


SCHEDULE_TOML = """[schedule]
degrees = [1, 2]
kc_m_rad = [[-5.0, -5.0, 4.0], [-8.0, -6.0, 2.0]]
da0_m = 0.012
"""


def test_scheduled_design_files(tmp_path):
    """The [schedule] table (a parameter left out constant at the paper's value, one
    number constant) and the scheduled study's summary read to the same design; the
    offset depends on the point, the compensator is a ScheduledCompensator."""
    d = D.read_design_file(_toml(tmp_path, SCHEDULE_TOML))
    F = D.SCHEDULED_FAMILY
    assert d.family == "scheduled" and d.scheduled and not d.moves_geometry()
    assert d.values["kc_m_rad[1,0]"] == -8.0 and d.values["zeta[0,2]"] == 0.5
    assert d.values["omega_rad_s[1,1]"] == 10.0 and d.values["da0_m[0,1]"] == 0.012
    comp = d.apply_compensator()
    assert isinstance(comp, mv.control.ScheduledCompensator)
    kc45 = float(comp.params_at(20.0, np.deg2rad(45.0)).kc)
    assert kc45 == pytest.approx(4.0, abs=1e-12)
    assert d.offset_at(60.0, 0.5) == pytest.approx(0.012, abs=1e-15)
    with pytest.raises(ValueError, match="depends on the speed and roll"):
        _ = d.da0_m
    assert d.summary()["family"] == "scheduled" and d.summary()["degrees"] == [1, 2]
    j = tmp_path / "scheduled_summary.json"
    j.write_text(json.dumps({"study": "scheduled", "family": {"degrees": [1, 2]},
                             "optimised": {"x": d.values}}))
    s = D.read_design_file(j)
    np.testing.assert_array_equal(s.theta, d.theta)
    assert len(s.theta) == len(F.vector_names)


@pytest.mark.parametrize("body, match", [
    ("[schedule]\nkc = 1\n", r"unknown \[schedule\] key\(s\) \['kc'\]"),
    ("[schedule]\nkc_m_rad = [[1, 2], [3, 4]]\n", r"`kc_m_rad` must be a number or 2 rows"),
    ("[schedule]\ndegrees = [1, -2]\n", r"`degrees` must be two non-negative integers"),
    ("[schedule]\nzeta = [[0.5, 0.5, 0.05], [0.5, 0.5, 0.5]]\n",
     r"zeta\[0,2\]=0.05 not in \[0.1, 1.5\]"),
    ("[schedule]\nkc_m_rad = 'x'\n", r"`kc_m_rad` must be a number or 2 rows"),
    ("[design]\nkc_m_rad = -4\n[schedule]\nkc_m_rad = -4\n", r"both a \[design\] and"),
])
def test_bad_scheduled_design_files(tmp_path, body, match):
    p = _toml(tmp_path, body)
    with pytest.raises(ValueError, match=match) as e:
        D.read_design_file(p)
    assert "\n" not in str(e.value) and str(p) in str(e.value)


@pytest.mark.parametrize("argv, match", [
    (["nyquist", "--speed", "75", "--roll", "15", "--out", "n.png"], "a scheduled design runs in"),
    (["uncertainty", "--speed", "75", "--roll", "15", "--out", "u"],
     "a scheduled design runs in"),
    (["trim", "--speed", "75", "--roll", "15", "--da0", "0.01"], "sets its own offset"),
])
def test_cli_scheduled_design_conflicts(tmp_path, capsys, argv, match):
    p = _toml(tmp_path, SCHEDULE_TOML)
    assert main([*argv, "--compensator", str(p)]) == 2
    err = capsys.readouterr().err
    assert match in err and len(err.strip().splitlines()) == 1


def test_cli_trim_at_a_scheduled_offset(tmp_path, capsys):
    """``trim --compensator`` with a schedule trims at its offset at that point."""
    p = _toml(tmp_path, "[schedule]\nda0_m = [[0.005, 0.010, 0.020], [0.005, 0.010, 0.020]]\n")
    assert main(["trim", "--speed", "75", "--roll", "30", "--json", "--compensator",
                 str(p)]) == 0
    out = strict_loads(capsys.readouterr().out)
    # the middle roll node of a quadratic Bernstein: 0.25 * 5 + 0.5 * 10 + 0.25 * 20 mm
    assert out["da0_m"] == pytest.approx(0.01125, abs=1e-12)
    assert out["design"]["family"] == "scheduled"


@pytest.mark.full
@pytest.mark.timeout(900)
def test_cli_modes_with_a_scheduled_design(tmp_path, capsys):
    """``modes --controlled`` with a schedule: the closed loop of its linearisation at the
    point (fused route), as the API gives it, with the scheduled offset echoed."""
    p = _toml(tmp_path, SCHEDULE_TOML)
    assert main(["modes", "--speed", "60", "--roll", "40", "--controlled", "--json",
                 "--compensator", str(p)]) == 0
    out = strict_loads(capsys.readouterr().out)
    d = D.read_design_file(p)
    assert out["design"]["family"] == "scheduled"
    assert out["da0_m"] == pytest.approx(d.offset_at(60.0, np.deg2rad(40.0)), abs=1e-15)
    model = mv.SELModel(mv.calibrated_parameters())
    res = mv.analysis.point_line(model, 60.0, np.deg2rad(40.0), out["da0_m"],
                                 comp=d.apply_compensator(), route="fused")
    lam = mv.analysis.grid_modes(res, model.params)["controlled"][0]["weave"][0]
    weave = next(m for m in out["modes"] if m["name"] == "weave")
    assert weave["real_1_s"] == pytest.approx(lam.real, abs=1e-9)
