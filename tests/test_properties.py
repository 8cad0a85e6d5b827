"""Property-based tests (hypothesis) where a law exists: the mirror symmetry of
the machine, the compensator's K(-jw) = conj K(jw) and its state-space form, the parameter
file round trip and its rejections, the decay-time estimator on random signals, and energy
conservation from random initial states.

Each property draws a few examples only (the model programs compile once per test run and
run in milliseconds to seconds per example); ``derandomize=True`` makes a failure
reproducible from the test id alone.
"""

import math

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from helpers import FREE_FLIGHT_STATE
from hypothesis import HealthCheck, Phase, given, settings
from hypothesis import strategies as st

import motovg_jax as mv
from motovg_jax.analysis import decay_time, linearise, simulate, trim_continuation
from motovg_jax.app.io import save_parameters
from motovg_jax.control import CompensatorParams, linear_compensator_ss
from motovg_jax.models import Inputs, SELModel
from motovg_jax.params import SCHEMA, ParameterError, parameter_values

#: the model properties do not shrink a failure (each example costs seconds; the failing
#: example is printed as drawn)
FEW = settings(max_examples=4, deadline=None, derandomize=True,
               phases=[Phase.explicit, Phase.reuse, Phase.generate],
               suppress_health_check=[HealthCheck.function_scoped_fixture])
MANY = settings(max_examples=60, deadline=None, derandomize=True,
                suppress_health_check=[HealthCheck.function_scoped_fixture])

#: States that change sign in the mirror image (reflection in the machine's x-z plane:
#: lateral translations and rotations about x and z); the others keep theirs.
MIRRORED = ("roll", "lean", "twist", "steer", "v", "yaw_rate", "roll_rate", "lean_rate",
            "twist_rate", "steer_rate", "rear_Fy", "rear_Mz", "front_Fy", "front_Mz")


@pytest.fixture(scope="module")
def symmetric_model():
    """The calibrated machine with the tyres' combined-slip asymmetry rBy3 set to 0.

    The measured tyres are not mirror-symmetric: MF's G_yk uses B_yk = rBy1 cos(atan(rBy2
    (alpha - rBy3))) with rBy3 = -0.059 (thesis data), so a left-hand corner is not the
    mirror image of a right-hand one (steer angle 1.2e-3 relative apart at 40 m/s, 20
    deg; docs/model.md, "Mirror symmetry"). Without it every other term is odd or even
    in (alpha, gamma) as the mirror requires, which is the law tested here."""
    p = mv.replace_values(mv.calibrated_parameters(),
                          {"tyres.front.mf.rBy3": 0.0, "tyres.rear.mf.rBy3": 0.0})
    return SELModel(p)


@pytest.fixture(scope="module")
def jlin():
    return eqx.filter_jit(linearise)


def _mirror(model):
    return np.array([-1.0 if n in MIRRORED else 1.0 for n in model.state_names])


@FEW
@given(speed=st.floats(10.0, 75.0), roll_deg=st.floats(2.0, 40.0))
def test_trim_and_eigenvalues_mirror_in_roll(symmetric_model, jlin, speed, roll_deg):
    """Trim at -roll = the mirror image of the trim at +roll (lateral states negated, the
    steering torque negated, the drive torque equal), and the same eigenvalues."""
    m = symmetric_model
    r = math.radians(roll_deg)
    a = trim_continuation(m, speed, r, Inputs(da_m=0.015))
    b = trim_continuation(m, speed, -r, Inputs(da_m=0.015))
    ya, yb = np.asarray(a.y), np.asarray(b.y)
    scale = np.maximum(np.abs(ya), 1e-9)
    assert np.max(np.abs(ya - _mirror(m) * yb) / scale) < 1e-9
    ta, tb = float(a.inputs.steer_torque_Nm), float(b.inputs.steer_torque_Nm)
    assert abs(ta + tb) < 1e-9 * max(abs(ta), 1.0)
    da_, db_ = float(a.inputs.drive_torque_Nm), float(b.inputs.drive_torque_Nm)
    assert abs(da_ - db_) < 1e-9 * abs(da_)
    ea = np.sort_complex(np.linalg.eigvals(np.asarray(jlin(m, a.y, a.inputs).A)))
    eb = np.sort_complex(np.linalg.eigvals(np.asarray(jlin(m, b.y, b.inputs).A)))
    assert np.max(np.abs(ea - eb) / np.maximum(np.abs(ea), 1.0)) < 1e-9


def test_measured_tyres_break_the_mirror_only_through_rBy3(symmetric_model):
    """The finding behind the fixture above: with the measured rBy3 the +-roll trims differ
    (steer by more than 1e-4 relative), with rBy3 = 0 they mirror to 1e-9."""
    r = math.radians(20.0)
    s = symmetric_model.index("steer")
    measured = SELModel(mv.calibrated_parameters())
    for m, asym in ((measured, True), (symmetric_model, False)):
        a = np.asarray(trim_continuation(m, 40.0, r, Inputs(da_m=0.015)).y)
        b = np.asarray(trim_continuation(m, 40.0, -r, Inputs(da_m=0.015)).y)
        rel = abs(a[s] + b[s]) / abs(a[s])
        assert (rel > 1e-4) if asym else (rel < 1e-9), (asym, rel)


_comp = st.builds(CompensatorParams, kc=st.floats(-20.0, -0.1), zeta=st.floats(0.05, 2.0),
                  omega_rad_s=st.floats(1.0, 100.0), da0_m=st.floats(-0.015, 0.015))


@MANY
@given(comp=_comp, w=st.floats(0.01, 500.0))
def test_compensator_conjugate_symmetry_and_state_space(comp, w):
    """K(-jw) = conj K(jw) (a real system), and the state-space form C (jw I - A)^-1 B + D
    equals eq (8), K(s) = kc s / (s^2 + 2 zeta omega s + omega^2), written out here."""
    k = complex(mv.control.compensator_frequency_response(comp, jnp.array(w)))
    km = complex(mv.control.compensator_frequency_response(comp, jnp.array(-w)))
    assert abs(km - k.conjugate()) <= 1e-14 * abs(k)
    s = 1j * w
    kc, z, wn = float(comp.kc), float(comp.zeta), float(comp.omega_rad_s)
    eq8 = kc * s / (s * s + 2 * z * wn * s + wn * wn)
    A, B, C, D = (np.asarray(x) for x in linear_compensator_ss(comp))
    ss = (C @ np.linalg.solve(s * np.eye(2) - A, B) + D)[0, 0]
    assert abs(ss - eq8) <= 1e-11 * abs(eq8)
    assert abs(k - eq8) <= 1e-12 * abs(eq8)


#: scalar keys whose only rule is "> 0" (masses, stiffnesses, dampings, ...)
_POSITIVE = [k for k, s in SCHEMA.items() if s.constraint == "pos" and s.shape == ()
             and k.split(".")[-1] in ("mass", "stiffness", "damping")]


@MANY
@given(changes=st.dictionaries(st.sampled_from(_POSITIVE), st.floats(0.5, 2.0),
                               min_size=1, max_size=6))
def test_parameter_file_round_trip(changes, tmp_path_factory):
    """save_parameters then load_parameters gives every value back bit for bit, and marks
    exactly the changed keys as estimates of source 'motovg'."""
    base = mv.default_parameters()
    v0 = parameter_values(base)
    p = mv.replace_values(base, {k: float(v0[k]) * f for k, f in changes.items()})
    path = tmp_path_factory.mktemp("rt") / "set.toml"
    save_parameters(p, path)
    back = parameter_values(mv.load_parameters(path))
    want = parameter_values(p)
    assert all(np.array_equal(back[k], want[k]) for k in want)
    prov = mv.params.parameter_provenance(path)
    marked = {k for k, e in prov.items() if e["source"] == "motovg" and "changed" in
              e.get("note", "")}
    assert marked == {k for k, f in changes.items() if float(v0[k]) * f != float(v0[k])}


@MANY
@given(note=st.text(max_size=40))
def test_parameter_file_notes_round_trip(note, tmp_path_factory):
    """Any text (quotes, backslashes, control characters, non-ASCII) as the note of a
    changed value reads back unchanged."""
    base = mv.default_parameters()
    p = mv.replace_values(base, {"twist.stiffness": 1.1e5})
    path = tmp_path_factory.mktemp("note") / "set.toml"
    save_parameters(p, path, note=note or None)
    got = mv.params.parameter_provenance(path)["twist.stiffness"]["note"]
    assert got == (note or "changed from gsxr1000.toml (value 163000.0)")


@MANY
@given(key=st.sampled_from(_POSITIVE), value=st.one_of(
    st.floats(max_value=0.0), st.just(math.nan), st.just(math.inf), st.just(-math.inf)))
def test_out_of_range_values_are_rejected_naming_the_key(key, value):
    with pytest.raises(ParameterError, match=key.replace(".", r"\.")):
        mv.replace_values(mv.default_parameters(), {key: value})


@MANY
@given(sigma=st.one_of(st.floats(0.3, 3.0), st.floats(-2.0, -0.3)),
       omega=st.floats(10.0, 60.0), phase=st.floats(0.0, 2 * math.pi),
       amp=st.floats(1e-4, 1.0), offset=st.floats(-1.0, 1.0))
def test_decay_time_on_random_damped_and_growing_signals(sigma, omega, phase, amp, offset):
    """decay_time recovers sigma of offset + amp e^(-sigma t) sin(omega t + phase) to 1 %
    (the peaks' log is exactly linear in t; the error is the parabolic peak interpolation
    at 1 ms sampling); a growing signal gives a negative sigma and an infinite half time."""
    t = np.arange(0.0, 4.0, 1e-3)
    x = offset + amp * np.exp(-sigma * t) * np.sin(omega * t + phase)
    d = decay_time(t, x, 0.5, x_ref=offset)
    assert abs(d["sigma_1_s"] - sigma) < 0.01 * abs(sigma), d["sigma_1_s"]
    if sigma > 0:
        assert abs(d["half_time_s"] - math.log(2) / sigma) < 0.011 * math.log(2) / sigma
    else:
        assert d["half_time_s"] == math.inf


@pytest.fixture(scope="module")
def free_flight():
    m = SELModel(mv.default_parameters(), tyre_model="none", aero=False, dissipation=False,
                 rolling_resistance=False)

    def energy(y):
        q, nu = m.full_coordinates(y), m.full_speeds(y)
        return m.kinetic_energy(q, nu) + m.potential_energy(q)

    return m, jax.jit(jax.vmap(energy))




@FEW
@given(scale=st.lists(st.floats(-1.5, 1.5), min_size=len(FREE_FLIGHT_STATE),
                      max_size=len(FREE_FLIGHT_STATE)))
def test_energy_conserved_from_random_initial_states(free_flight, scale):
    """No tyres, aero or dissipation: T + V is constant to 1e-8 relative over 1 s from a
    random state: every rate and every lateral angle of the free-flight state scaled by
    a factor in [-1.5, 1.5] (the suspension deflections and the height kept, so the run
    stays in the springs' range; the same program as tests/test_model.py's test)."""
    m, energy = free_flight
    y = jnp.zeros(len(m.state_names))
    keep = ("swingarm_angle", "fork", "z")
    for (k, v), f in zip(FREE_FLIGHT_STATE.items(), scale, strict=True):
        y = y.at[m.index(k)].set(v if k in keep else v * f)
    sim = simulate(m, y, 1.0, jnp.linspace(0, 1, 11), rtol=1e-11, atol=1e-12)
    e = np.asarray(energy(sim.ys))
    assert np.all(np.isfinite(e))
    assert (e.max() - e.min()) / abs(e[0]) < 1e-8
