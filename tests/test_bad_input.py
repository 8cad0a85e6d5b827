"""The bad-input corpus: one table of command lines and one of Python calls,
each with the exact expectation.

A command line case gives the exit status (2: bad input, a usage error; 1: asked for
correctly, the computation failed), a pattern the one-line message on stderr must match
(it names the argument and the allowed range), and the output path that must not exist
afterwards (no partial output). A Python case gives the exception class and the pattern.
The supported ranges are those of ``motovg_jax._limits`` (docs/ranges.md), the same for the
CLI and the API. Every case but the infeasible trim fails before any program is compiled.
"""

import json
import re

import numpy as np
import pytest

import motovg_jax as mv
from motovg_jax import _limits
from motovg_jax import design as D
from motovg_jax._errors import ComputationError
from motovg_jax.app.cli import main
from motovg_jax.design import PAPER_DESIGN
from motovg_jax.params import ParameterError

SHIPPED = mv.params.default_parameter_file()


def _files(tmp):
    """Input files the cases refer to by name ({name} in the argv)."""
    text = SHIPPED.read_text()
    files = {
        "malformed": "x = [1, 2\n",
        "not_table": "[bodies.main_frame]\nmass = 165.13\n",
        "non_numeric": text.replace("value = 165.13", 'value = "heavy"', 1),
        "unknown_key": text + '\n[extra]\nthing = { value = 1.0, unit = "m", '
                              'source = "motorcyclelib", kind = "measured" }\n',
        "bump_rebound": re.sub(r"(theta_bump\s*=\s*\{ value = )[-0-9.e]+", r"\g<1>0.3", text,
                               count=1),
        "truncated_start": '{"optimised": {"x": {"kc_m_rad": -5.0, "zeta',
        "start_no_x": '{"paper": {}}',
        "not_a_folder": "",
        "calibration_unit": '[calibrated."rear_unit.free_length"]\nvalue = 340.4\nunit = "mm"\n',
        "calibration_key": '[calibrated."rear_unit.free_lenght"]\nvalue = 0.34\nunit = "m"\n',
        "calibration_empty": "# no table\n",
        "start_blended": json.dumps({"study": "blended", "actuator_path": "spring",
                                     "optimised": {"x": dict(PAPER_DESIGN),
                                                   "opt_grid_worst_weave_zeta": 0.04}}),
        "start_out_of_bounds": json.dumps({"optimised": {"x": {
            **{k: v for k, v in PAPER_DESIGN.items()}, "kc_m_rad": 99.0}}}),
    }
    assert files["non_numeric"] != text and files["bump_rebound"] != text
    out = {}
    for k, v in files.items():
        p = tmp / (f"{k}.json" if "start" in k else f"{k}.toml")
        p.write_text(v)
        out[k] = str(p)
    out["missing"] = str(tmp / "no_such_file.toml")
    (tmp / "a_folder").mkdir()
    out["folder"] = str(tmp / "a_folder")
    out["out"] = str(tmp / "out")  # must not exist after a failed command
    out["unwritable"] = str(tmp / "not_a_folder.toml" / "out")
    return out


# (id, argv, exit status, stderr pattern, output path that must not exist afterwards)
CLI = [
    # parameter files and overrides
    ("toml-malformed", "trim --speed 75 --params {malformed}", 2, r"not valid TOML", None),
    ("toml-entry-not-a-table", "trim --speed 75 --params {not_table}", 2,
     r"'bodies\.main_frame\.mass': expected a table", None),
    ("toml-non-numeric", "trim --speed 75 --params {non_numeric}", 2,
     r"'bodies\.main_frame\.mass': value must be a number \(kg\), got 'heavy'", None),
    ("toml-unknown-key", "trim --speed 75 --params {unknown_key}", 2,
     r"unknown parameter key\(s\) \['extra\.thing'\]", None),
    ("toml-bump-ge-rebound", "trim --speed 75 --params {bump_rebound}", 2,
     r"'rear_unit\.theta_bump' < 'rear_unit\.theta_rebound' required", None),
    ("params-missing", "trim --speed 75 --params {missing}", 2,
     r"parameter file .*no_such_file\.toml: cannot be read \(No such file", None),
    ("set-unknown-key", "trim --speed 75 --set twist.stifness=1e5", 2,
     r"`--set twist\.stifness=1e5`: unknown parameter key 'twist\.stifness'", None),
    ("set-non-numeric", "trim --speed 75 --set twist.stiffness=stiff", 2,
     r"value for 'twist\.stiffness' must be", None),
    ("set-bump-ge-rebound", "linkage --theta 0.08 --set rear_unit.theta_bump=0.3", 2,
     r"'rear_unit\.theta_bump' < 'rear_unit\.theta_rebound' required", None),
    ("set-negative-mass", "trim --speed 75 --set bodies.main_frame.mass=-1", 2,
     r"'bodies\.main_frame\.mass' = -1\.0 kg: must be > 0", None),
    # speed
    ("speed-zero", "trim --speed 0", 2, r"`--speed` must lie in \[5, 100\] m/s, got 0", None),
    ("speed-negative", "modes --speed -10", 2, r"`--speed` must lie in \[5, 100\] m/s", None),
    ("speed-nan", "trim --speed nan", 2, r"`--speed` must lie in \[5, 100\] m/s, got nan", None),
    ("speed-inf", "nyquist --speed inf --out {out}", 2, r"`--speed` must lie in \[5, 100\]",
     "out"),
    ("speed-too-high", "trim --speed 150", 2, r"`--speed` must lie in \[5, 100\] m/s, got 150",
     None),
    ("speed-too-low-simulate", "simulate --speed 3 --out {out}/s.npz", 2,
     r"`--speed` must lie in \[5, 100\] m/s", "out"),
    ("sweep-speed-max-nan", "sweep --speed-max nan --out {out}", 2,
     r"`--speed-max` must lie in \[5, 100\] m/s, got nan", "out"),
    ("sweep-speed-max-below-min", "sweep --speed-min 50 --speed-max 40 --out {out}", 2,
     r"`--speed-max` must be > `--speed-min`", "out"),
    ("sweep-n-one", "sweep --n 1 --out {out}", 2, r"`--n` must lie in \[2, 1000\]", "out"),
    # roll
    ("roll-at-limit", "trim --speed 75 --roll 60", 2, r"`--roll` must lie in \(-60, 60\) deg",
     None),
    ("roll-beyond-limit", "modes --speed 75 --roll 75", 2, r"`--roll` must lie in \(-60, 60\)",
     None),
    ("roll-negative-at-limit", "trim --speed 75 --roll -60", 2,
     r"`--roll` must lie in \(-60, 60\) deg, got -60", None),
    ("roll-at-limit-simulate", "simulate --speed 20 --roll 60 --out {out}/s.npz", 2,
     r"`--roll` must lie in \(-60, 60\) deg", "out"),
    ("roll-nan-sweep", "sweep --roll 15 nan --out {out}", 2, r"`--roll` must lie in \(-60, 60\)",
     "out"),
    # linkage angle and actuator
    ("theta-nan", "linkage --theta nan --json", 2, r"`--theta` must be a finite number", None),
    ("da-nan", "linkage --theta 0.08 --da nan", 2, r"`--da` must be a finite number", None),
    ("theta-out-of-assembly", "linkage --theta 0.9", 2,
     r"cannot assemble at the requested swing-arm angle `theta`.*-0\.162 to 0\.547 rad", None),
    ("da-exceeds-l0", "linkage --theta 0.08 --da 0.5", 2, r"`da` must be finite and satisfy",
     None),
    ("da0-beyond-travel", "trim --speed 75 --da0 0.04", 2,
     r"`--da0` must lie in \(-0\.025, 0\.025\) m, got 0\.04", None),
    ("da0-at-end-stop", "compensator --freq 10 --da0 0.025", 2,
     r"`--da0` must lie in \(-0\.025, 0\.025\) m, got 0\.025", None),
    # other numbers
    ("force-amplitude-zero", "force --speed 75 --amplitude 0 --out {out}", 2,
     r"`--amplitude` must lie in \(0, 0\.05\] m", "out"),
    ("simulate-duration-nan", "simulate --speed 20 --duration nan --out {out}/s.npz", 2,
     r"`--duration` must lie in \(0, 60\] s", "out"),
    ("simulate-bad-suffix", "simulate --speed 20 --out {out}/s.txt", 2,
     r"`--out` must end in \.npz or \.csv", "out"),
    ("compensator-zeta-negative", "compensator --freq 10 --zeta -1", 2,
     r"`--zeta` must lie in \(0, 10\]", None),
    ("compensator-freq-nan", "compensator --freq nan", 2, r"`--freq` must lie in \(0, 1e\+06\]",
     None),
    # output and start files
    ("out-unwritable-sweep", "sweep --out {unwritable}", 2,
     r"`--out` .*: cannot be created \(.*not_a_folder\.toml is not a folder\)", None),
    ("out-unwritable-force", "force --speed 75 --out {unwritable}", 2,
     r"`--out` .*cannot be created", None),
    ("out-unwritable-simulate", "simulate --speed 20 --out {unwritable}/s.npz", 2,
     r"`--out` .*cannot be created", None),
    ("out-unwritable-reproduce", "reproduce --out {unwritable}", 2,
     r"`--out` .*cannot be created", None),
    ("out-unwritable-optimise", "optimise --study compensator --out {unwritable}", 2,
     r"`--out` .*cannot be created", None),
    ("start-truncated", "optimise --study compensator --start {truncated_start} --out {out}", 2,
     r"`--start` must be a \*_summary\.json .*JSONDecodeError", "out"),
    ("start-without-optimum", "optimise --study compensator --start {start_no_x} --out {out}",
     2, r"`--start` must be a \*_summary\.json .*KeyError", "out"),
    ("start-missing", "optimise --study compensator --start {missing} --out {out}", 2,
     r"`--start` must be a \*_summary\.json .*No such file", "out"),
    ("start-out-of-bounds",
     "optimise --study compensator --start {start_out_of_bounds} --out {out}", 2,
     r"`--start` .*: its optimum is not a valid design \(design outside its bounds: kc_m_rad",
     "out"),
    ("optimise-robust-slsqp",
     "optimise --study compensator --robust 2 --start {truncated_start} --method slsqp "
     "--out {out}", 2, r"`--robust` optimises by `--method adam` only", "out"),
    ("optimise-transient-no-start", "optimise --study compensator --transient --out {out}",
     2, r"`--transient` starts from the family's default-protocol optimum: pass `--start`",
     "out"),
    ("optimise-transient-adam",
     "optimise --study compensator --transient --method adam --start {start_no_x} "
     "--out {out}", 2, r"`--transient` optimises a fixed family .*: drop --method adam",
     "out"),
    ("optimise-transient-scheduled",
     "optimise --study scheduled --transient --start {start_no_x} --out {out}", 2,
     r"drop --study scheduled", "out"),
    ("optimise-transient-floor-alone",
     "optimise --study compensator --transient-floor none --out {out}", 2,
     r"`--transient-floor` and `--transient-limits` go with `--transient`", "out"),
    ("optimise-transient-other-family",
     "optimise --study compensator --transient --start {start_blended} --out {out}", 2,
     r"is a 'blended' study; the transient protocol starts from the 'compensator' "
     r"family's own", "out"),
    ("optimise-robust-references-alone",
     "optimise --study compensator --robust-references nominal --out {out}", 2,
     r"`--robust-references` and `--robust-start` go with `--robust`", "out"),
    ("optimise-penalty-0", "optimise --study compensator --penalty 0 --out {out}", 2,
     r"`--penalty` must be finite and > 0, got 0\.0", "out"),
    ("optimise-penalty-nan", "optimise --study compensator --penalty nan --out {out}", 2,
     r"`--penalty` must be finite and > 0, got nan", "out"),
    ("optimise-penalty-inf", "optimise --study compensator --penalty inf --out {out}", 2,
     r"`--penalty` must be finite and > 0, got inf", "out"),
    ("out-is-a-file-sweep", "sweep --out {not_a_folder}", 2,
     r"`--out` .*not_a_folder\.toml: exists and is not a folder", None),
    ("out-is-a-folder-nyquist", "nyquist --speed 75 --out {folder}", 2,
     r"`--out` .*: is a folder, not a file", None),
    # motovg uncertainty
    ("uncertainty-samples-0", "uncertainty --speed 75 --roll 15 --samples 0 --out {out}", 2,
     r"`--samples` must lie in \[1, 100000\], got 0", "out"),
    ("uncertainty-scale-0", "uncertainty --speed 75 --scale 0 --out {out}", 2,
     r"`--scale` must lie in \(0, 10\], got 0", "out"),
    ("uncertainty-scale-nan", "uncertainty --speed 75 --scale nan --out {out}", 2,
     r"`--scale` must lie in", "out"),
    ("uncertainty-seed-negative", "uncertainty --speed 75 --seed -1 --out {out}", 2,
     r"`--seed` must lie in \[0, ", "out"),
    ("uncertainty-n-speeds-0", "uncertainty --speed 75 --n-speeds 0 --out {out}", 2,
     r"`--n-speeds` must lie in \[1, 200\], got 0", "out"),
    ("uncertainty-fix-unknown", "uncertainty --speed 75 --fix twist.stifness --out {out}", 2,
     r"`--fix`: unknown parameter key\(s\) \['twist\.stifness'\]", "out"),
    ("uncertainty-roll-60", "uncertainty --speed 75 --roll 60 --out {out}", 2,
     r"`--roll` must lie in \(-60, 60\) deg, got 60", "out"),
    ("uncertainty-out-unwritable", "uncertainty --speed 75 --out {unwritable}", 2,
     r"`--out`", None),
    ("uncertainty-value-outside-range",
     "uncertainty --speed 75 --samples 2 --set twist.stiffness=400000 --out {out}", 2,
     r"twist\.stiffness = 400000\.0 lies outside \(30000, 300000\).*--fix twist\.stiffness",
     "out"),
    # the actuator path
    ("actuator-path-unknown", "modes --speed 75 --actuator-path damper", 2,
     r"`--actuator-path` must be one of \['spring', 'unit'\], got 'damper'", None),
    ("actuator-path-unknown-reproduce", "reproduce --actuator-path Unit --out {out}", 2,
     r"`--actuator-path` must be one of \['spring', 'unit'\], got 'Unit'", "out"),
    ("actuator-path-unknown-linkage", "linkage --theta 0.08 --actuator-path none", 2,
     r"`--actuator-path` must be one of", None),
    # a failed computation: the tyres cannot hold 59 deg at 100 m/s
    ("trim-infeasible", "trim --speed 100 --roll 59 --json", 1,
     r"trim did not converge at speed 100\.0 m/s, roll 1\.0297\d* rad \(59\.0 deg\)", None),
]


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    return _files(tmp_path_factory.mktemp("corpus"))


@pytest.mark.parametrize("case", CLI, ids=[c[0] for c in CLI])
def test_cli_bad_input(case, files, capsys, tmp_path):
    name, argv, status, pattern, absent = case
    paths = {**files, "out": str(tmp_path / "out")}
    rc = main(argv.format(**paths).split())
    cap = capsys.readouterr()
    assert rc == status, (name, rc, cap.err)
    assert cap.out == ""  # nothing on stdout: no partial JSON
    lines = cap.err.strip().splitlines()
    assert len(lines) == 1, cap.err  # one line, no traceback
    assert lines[0].startswith(f"motovg {argv.split()[0]}: error: "), lines[0]
    assert re.search(pattern, lines[0]), lines[0]
    if absent is not None:
        assert not (tmp_path / absent).exists()  # no partial output, not even the folder
    assert not list(tmp_path.glob("**/.*.tmp"))


def test_cli_unknown_route_is_a_usage_error(capsys):
    """argparse's own refusal: exit 2, the allowed routes named."""
    for cmd in ("modes --speed 75", "nyquist --speed 75 --out x.png", "sweep --out x",
                "sensitivity --speed 75"):
        with pytest.raises(SystemExit) as e:
            main(f"{cmd} --route fast".split())
        assert e.value.code == 2
        err = capsys.readouterr().err
        assert "argument --route: invalid choice: 'fast'" in err and "kernel" in err, err


def _model():
    from motovg_jax.models import SELModel

    return SELModel(mv.calibrated_parameters())


def _trim_continuation(speed, roll):
    from motovg_jax.analysis import trim_continuation

    return lambda: trim_continuation(_model(), speed, roll)


def _trim(speed, roll=0.0):
    from motovg_jax.analysis import trim

    return lambda: trim(_model(), speed, roll)


def _grid(speeds, rolls):
    from motovg_jax.analysis import sweep_grid

    return lambda: sweep_grid(_model(), speeds, rolls)


def _stack_float_leaf():
    import equinox as eqx

    from motovg_jax.analysis import stack_models

    m = _model()
    return stack_models([m, eqx.tree_at(lambda q: q.params.twist.stiffness_Nm_per_rad, m,
                                         float("nan"))])


def _load(name):
    return lambda files: mv.load_parameters(files[name])


def _calibration(name):
    return lambda files: mv.calibrated_parameters(path=files[name])


def _replace(**kv):
    return lambda: mv.replace_values(mv.default_parameters(),
                                     {k.replace("__", "."): v for k, v in kv.items()})


def _linkage(theta, da=0.0):
    return lambda: mv.geometry.spring_length(mv.default_parameters(), theta, da)


R60 = np.deg2rad(60.0)

# (id, call (no argument, or the corpus files), exception class, message pattern)
def _uncertainty(**kw):
    from motovg_jax.analysis import uncertainty
    from motovg_jax.models import SELModel

    return uncertainty(SELModel(mv.calibrated_parameters()), **{"n_samples": 2, **kw})


def _samples(**kw):
    from motovg_jax.analysis import sample_parameters

    return sample_parameters(mv.calibrated_parameters(), 3, **kw)


def _sweep_devices(devices):
    from motovg_jax.analysis import sweep_grid
    from motovg_jax.models import SELModel

    return sweep_grid(SELModel(mv.calibrated_parameters()), [70.0, 75.0], [0.2],
                      devices=devices)


def _sel(**kw):
    from motovg_jax.models import SELModel

    return lambda: SELModel(mv.calibrated_parameters(), **kw)


API = [
    ("model-actuator-path-unknown", _sel(actuator_path="damper"), ValueError,
     r"`actuator_path` must be one of \['spring', 'unit'\], got 'damper'"),
    ("model-damper-coupling-above-1", _sel(damper_coupling=1.5), ValueError,
     r"`SELModel\(damper_coupling=...\)` must lie in \[0, 1\], got 1\.5"),
    ("model-damper-coupling-nan", _sel(damper_coupling=float("nan")), ValueError,
     r"must lie in \[0, 1\], got nan"),
    ("model-path-and-coupling", _sel(actuator_path="unit", damper_coupling=1.0), ValueError,
     r"give `actuator_path` or `damper_coupling`, not both"),
    ("load-malformed", _load("malformed"), ParameterError, r"not valid TOML"),
    ("load-entry-not-a-table", _load("not_table"), ParameterError, r"expected a table"),
    ("load-non-numeric", _load("non_numeric"), ParameterError,
     r"'bodies\.main_frame\.mass': value must be a number \(kg\), got 'heavy'"),
    ("load-unknown-key", _load("unknown_key"), ParameterError, r"unknown parameter key"),
    ("load-bump-ge-rebound", _load("bump_rebound"), ParameterError,
     r"'rear_unit\.theta_bump' < 'rear_unit\.theta_rebound'"),
    ("load-missing-file", _load("missing"), ParameterError, r"cannot be read"),
    ("calibration-wrong-unit", _calibration("calibration_unit"), ParameterError,
     r"entry 'rear_unit\.free_length' has unit 'mm', the parameter's unit is 'm'"),
    ("calibration-unknown-key", _calibration("calibration_key"), ParameterError,
     r"unknown parameter key\(s\) \['rear_unit\.free_lenght'\]"),
    ("calibration-no-table", _calibration("calibration_empty"), ParameterError,
     r"no \[calibrated\] table"),
    ("replace-unknown-key", _replace(twist__stifness=1e5), ParameterError,
     r"unknown parameter key"),
    ("replace-non-numeric", _replace(twist__stiffness="stiff"), ParameterError,
     r"'twist\.stiffness': value must be a number"),
    ("replace-nan", _replace(twist__stiffness=float("nan")), ParameterError, r"must be finite"),
    ("replace-bump-ge-rebound", _replace(rear_unit__theta_bump=0.3), ParameterError,
     r"theta_bump' < 'rear_unit\.theta_rebound'"),
    ("trim-continuation-speed-zero", _trim_continuation(0.0, 0.0), ValueError,
     r"`speed` must lie in \[5, 100\] m/s, got 0"),
    ("trim-continuation-speed-nan", _trim_continuation(float("nan"), 0.0), ValueError,
     r"`speed` must lie in \[5, 100\] m/s, got nan"),
    ("trim-continuation-speed-inf", _trim_continuation(float("inf"), 0.0), ValueError,
     r"`speed` must lie in \[5, 100\]"),
    ("trim-continuation-speed-high", _trim_continuation(101.0, 0.0), ValueError,
     r"`speed` must lie in \[5, 100\]"),
    ("trim-continuation-roll-at-limit", _trim_continuation(75.0, R60), ValueError,
     r"`roll` must lie in \(-60, 60\) deg"),
    ("trim-continuation-roll-negative-limit", _trim_continuation(75.0, -R60), ValueError,
     r"`roll` must lie in \(-60, 60\) deg"),
    ("trim-speed-negative", _trim(-1.0), ValueError, r"`speed` must lie in \[0, 100\] m/s"),
    ("trim-speed-too-high", _trim(120.0), ValueError, r"`speed` must lie in \[0, 100\] m/s"),
    ("trim-roll-nan", _trim(20.0, float("nan")), ValueError, r"`roll` must lie in \(-60, 60\)"),
    ("grid-speed-nan", _grid([20.0, float("nan")], [0.2]), ValueError,
     r"`speeds_m_s` must be .* in \[5, 101\] m/s"),
    ("grid-speed-too-high", _grid([50.0, 120.0], [0.2]), ValueError,
     r"`speeds_m_s` must be .* in \[5, 101\] m/s"),
    ("grid-speed-too-low", _grid([1.0, 20.0], [0.2]), ValueError, r"`speeds_m_s`"),
    ("grid-roll-at-limit", _grid([20.0, 30.0], [R60]), ValueError,
     r"`rolls_rad` must be .*\(-60, 60\) deg"),
    ("grid-roll-nan", _grid([20.0, 30.0], [float("nan")]), ValueError, r"`rolls_rad`"),
    ("linkage-theta-nan", _linkage(float("nan")), ValueError,
     r"cannot assemble at the requested swing-arm angle `theta`"),
    ("linkage-da-nan", _linkage(0.08, float("nan")), ValueError,
     r"`da` must be finite and satisfy \|da\| < l0"),
    ("linkage-da-beyond-l0", _linkage(0.08, 0.4), ValueError, r"`da` must be finite"),
    ("limits-speed-check", lambda: _limits.check_speed(100.5), ValueError,
     r"`speed` must lie in \[5, 100\] m/s, got 100\.5"),
    ("limits-roll-check", lambda: _limits.check_roll_deg(-60.0), ValueError,
     r"`roll` must lie in \(-60, 60\) deg"),
    ("limits-not-a-number", lambda: _limits.check_speed("fast"), ValueError,
     r"`speed` must be a number, got 'fast'"),
    ("uncertainty-devices-empty", lambda: _uncertainty(devices=[]), ValueError,
     r"`devices` must be a non-empty sequence of jax\.Device"),
    ("uncertainty-speed", lambda: _uncertainty(speed_m_s=0.0), ValueError,
     r"`speed_m_s` must lie in \[5, 100\] m/s, got 0"),
    ("transient-t1", lambda: D.TransientObjective(t1_s=2.0), ValueError,
     r"`t1_s` must lie in \[3\.3, 10\] s"),
    ("transient-limit-negative",
     lambda: D.TransientObjective(time_at_da_limit_max_s=-0.1), ValueError,
     r"`time_at_da_limit_max_s` must be None or a finite time >= 0 s, got -0\.1"),
    ("transient-floor", lambda: D.TransientObjective(worst_zeta_min=1.5), ValueError,
     r"`worst_zeta_min` must be None or in \(-1, 1\), got 1\.5"),
    ("transient-limits-word", lambda: D.DesignProblem(None, None, None, None).with_transient(
        limits="half"), ValueError, r"`limits` must be 'paper' or 'none', got 'half'"),
    ("robust-references", lambda: D.robust_sets(None, None, None, None, [],
                                                 references="drawn"), ValueError,
     r"`references` must be one of \('per_set', 'nominal'\), got 'drawn'"),
    ("sample-scale", lambda: _samples(scale=-1.0), ValueError, r"`scale` must lie in \(0, 10\]"),
    ("sample-fixed-unknown", lambda: _samples(fixed=("no.key",)), ValueError,
     r"`fixed`: unknown parameter key\(s\) \['no\.key'\]"),
    ("sweep-devices-not-devices", lambda: _sweep_devices(["cpu"]), ValueError,
     r"`devices` must be a non-empty sequence of jax\.Device"),
    ("sweep-devices-twice", lambda: _sweep_devices(__import__("jax").devices()[:1] * 2),
     ValueError, r"`devices` lists a device twice"),
    ("stack-models-mismatch", _stack_float_leaf, ValueError,
     r"`models\[1\]` does not have the structure of `models\[0\]`"),
    ("trim-continuation-infeasible", _trim_continuation(100.0, np.deg2rad(59.0)),
     ComputationError,
     r"trim did not converge at speed 100\.0 m/s, roll 1\.0297\d* rad \(59\.0 deg\), at the "
     r"continuation step to 42\.1 deg: a model check failed inside Newton"),
]


@pytest.mark.parametrize("case", API, ids=[c[0] for c in API])
def test_api_bad_input(case, files):
    import inspect

    name, call, exc, pattern = case
    with pytest.raises(exc) as info:
        call(files) if inspect.signature(call).parameters else call()
    msg = str(info.value)
    assert "\n" not in msg.strip(), msg  # one line
    assert re.search(pattern, msg), msg


def test_supported_range_accepts_its_edges():
    """The edges of the ranges are accepted (closed at 5 and 100 m/s, open at +-60 deg), so
    the corpus's rejections are at the documented bounds and not inside them."""
    assert _limits.check_speed(5.0) == 5.0 and _limits.check_speed(100.0) == 100.0
    assert _limits.check_speed(0.0, static_ok=True) == 0.0
    assert _limits.check_roll_deg(-59.999) == -59.999 and _limits.check_roll_deg(59.999)
    assert _limits.check_roll_rad(np.deg2rad(-15.0)) < 0  # negative roll: a left corner
    with pytest.raises(ValueError):
        _limits.check_speed(np.nextafter(5.0, 0.0))
    with pytest.raises(ValueError):
        _limits.check_speed(np.nextafter(100.0, 200.0))


def test_help_quotes_the_supported_ranges(capsys):
    with pytest.raises(SystemExit):
        main(["--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert (f"speed {_limits.SPEED_MIN_M_S:g} to {_limits.SPEED_MAX_M_S:g} m/s" in text
            and f"|roll| < {_limits.ROLL_MAX_DEG:g} deg" in text), text
