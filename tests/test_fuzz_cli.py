"""A fuzz run of the ``motovg`` command (hypothesis): random valid arguments within the
documented ranges (docs/ranges.md, ``motovg_jax/_limits.py``) and random ``--set`` values
within each key's physical bounds. Every run must exit 0, or 1 with one line on stderr
naming what failed; never 2 (the input is valid), never a traceback; and every ``--json``
output is strict JSON.

The number of examples per command is small in the default run; ``MOTOVG_FUZZ_SCALE=N``
multiplies it (the reported fuzz run: docs/ranges.md, "Fuzz run"). Each outcome is
recorded and, with ``MOTOVG_FUZZ_REPORT=path``, written there as JSON at the end.
"""

import json
import os

import numpy as np
import pytest
from helpers import strict_loads
from hypothesis import HealthCheck, Phase, given, settings
from hypothesis import strategies as st

import motovg_jax as mv
from motovg_jax._limits import (
    DA0_MAX_M,
    OMEGA_MAX_RAD_S,
    ROLL_MAX_DEG,
    SPEED_MAX_M_S,
    SPEED_MIN_M_S,
    ZETA_MAX,
)
from motovg_jax.app.cli import main

SCALE = int(os.environ.get("MOTOVG_FUZZ_SCALE", "1"))
OUTCOMES = []


def _settings(n):
    return settings(max_examples=n * SCALE, deadline=None, derandomize=True,
                    phases=[Phase.explicit, Phase.reuse, Phase.generate],
                    suppress_health_check=[HealthCheck.function_scoped_fixture])


#: keys whose every value within the schema's bounds gives a valid parameter set on its
#: own (no linkage geometry, no inertia tensor that must stay positive definite), drawn as
#: the value times a factor in [0.5, 2] (positive and non-negative values) or plus a
#: relative change in [-20 %, 20 %] (the others)
SET_KEYS = ("twist.stiffness", "twist.damping", "lean.stiffness", "lean.damping",
            "steering_damper.damping", "rear_unit.stiffness", "rear_unit.damping",
            "fork.stiffness", "fork.damping", "fork.preload", "aero.drag_area",
            "aero.lift_area", "aero.pitch_area", "bodies.rider_upper.mass",
            "bodies.front_wheel.mass", "tyres.front.mf.pKy1", "tyres.rear.mf.pKy1",
            "tyres.front.radial_stiffness", "tyres.rear.relax_c1", "geometry.fork_offset")


@st.composite
def set_options(draw, max_keys=3):
    base = mv.params.values_of(mv.calibrated_parameters())
    keys = draw(st.lists(st.sampled_from(SET_KEYS), max_size=max_keys, unique=True))
    out = []
    for k in keys:
        v = float(base[k])
        if mv.params.SCHEMA[k].constraint in ("pos", "nonneg"):
            new = v * draw(st.floats(0.5, 2.0))
        else:
            new = v * (1.0 + draw(st.floats(-0.2, 0.2)))
        out += ["--set", f"{k}={new!r}"]
    return out


def _run(capsys, argv):
    """Run ``motovg argv``; check the contract; record the outcome."""
    rc = main(argv)
    cap = capsys.readouterr()
    OUTCOMES.append({"argv": argv, "rc": rc, "stderr": cap.err.strip()})
    assert rc in (0, 1), (argv, rc, cap.err)
    assert "Traceback" not in cap.err, (argv, cap.err)
    if rc == 1:
        lines = cap.err.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith(f"motovg {argv[0]}: error: "), cap.err
        assert len(lines[0]) > len(f"motovg {argv[0]}: error: ") + 10, cap.err
    elif "--json" in argv:
        strict_loads(cap.out)
    return rc, cap


speeds = st.floats(SPEED_MIN_M_S, SPEED_MAX_M_S)
rolls = st.floats(-ROLL_MAX_DEG + 1e-6, ROLL_MAX_DEG - 1e-6)
da0s = st.floats(-DA0_MAX_M, DA0_MAX_M, exclude_min=True, exclude_max=True)
paths = st.sampled_from([[], ["--actuator-path", "unit"], ["--actuator-path", "spring"]])


@_settings(20)
@given(theta=st.floats(-0.15, 0.54), da=st.floats(-DA0_MAX_M, DA0_MAX_M),
       theta_dot=st.floats(-20.0, 20.0), da_dot=st.floats(-2.0, 2.0), path=paths,
       sets=set_options())
def test_fuzz_linkage(capsys, theta, da, theta_dot, da_dot, path, sets):
    _run(capsys, ["linkage", "--theta", repr(theta), "--da", repr(da), "--theta-dot",
                  repr(theta_dot), "--da-dot", repr(da_dot), *path, *sets, "--json"])


@_settings(20)
@given(freqs=st.lists(st.floats(1e-3, 1e4), min_size=1, max_size=4),
       kc=st.floats(-100.0, 100.0), zeta=st.floats(1e-3, ZETA_MAX),
       omega=st.floats(1e-2, OMEGA_MAX_RAD_S), da0=da0s)
def test_fuzz_compensator(capsys, freqs, kc, zeta, omega, da0):
    rc, cap = _run(capsys, ["compensator", "--freq", *map(repr, freqs), "--kc", repr(kc),
                            "--zeta", repr(zeta), "--omega", repr(omega), "--da0", repr(da0),
                            "--json"])
    if rc == 0:  # the output names what was asked for
        d = strict_loads(cap.out)
        assert (d["kc_m_per_rad"], d["zeta"], d["omega_rad_s"], d["da0_m"]) == (
            kc, zeta, omega, da0)
        pts = d["points"] if len(freqs) > 1 else [d]
        assert [p["freq_rad_s"] for p in pts] == freqs


@_settings(4)
@given(speed=speeds, roll=rolls, da0=da0s, path=paths, sets=set_options())
def test_fuzz_trim(capsys, speed, roll, da0, path, sets):
    rc, cap = _run(capsys, ["trim", "--speed", repr(speed), "--roll", repr(roll), "--da0",
                            repr(da0), *path, *sets, "--json"])
    if rc == 0:  # a trim that is reported is one that holds
        assert strict_loads(cap.out)["residual"] < 1e-8


@pytest.fixture(scope="module", autouse=True)
def _report():
    yield
    path = os.environ.get("MOTOVG_FUZZ_REPORT")
    if path:
        by = {}
        for o in OUTCOMES:
            by.setdefault(o["argv"][0], {}).setdefault(str(o["rc"]), 0)
            by[o["argv"][0]][str(o["rc"])] += 1
        with open(path, "w") as fh:
            json.dump({"cases": len(OUTCOMES), "by_command_and_exit": by,
                       "failures_1": [o for o in OUTCOMES if o["rc"] == 1][:50]},
                      fh, indent=1, allow_nan=False, default=str)
    assert np.all([o["rc"] in (0, 1) for o in OUTCOMES])
