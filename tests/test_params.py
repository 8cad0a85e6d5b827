import math
import re

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import motovg_jax as mv
from motovg_jax.params import (
    PARAMETER_KEYS,
    ParameterError,
    build_parameters,
    default_parameter_file,
    parameter_provenance,
    parameter_values,
)


def test_loaded_parameters_are_float64_pytree(params):
    leaves = jax.tree_util.tree_leaves(params)
    assert len(leaves) > 100
    assert all(x.dtype == jnp.float64 for x in leaves)


def test_every_value_has_unit_and_provenance():
    prov = parameter_provenance()
    assert set(prov) == set(PARAMETER_KEYS)
    for key, e in prov.items():
        assert e["kind"] in ("measured", "derived", "estimate"), key
        assert e["unit"] and e["citation"], key


def test_roundtrip_values(params):
    rebuilt = build_parameters(parameter_values(params))
    assert eqx.tree_equal(rebuilt, params)


def test_overrides_from_python(params):
    p2 = mv.load_parameters(overrides={"rear_unit.stiffness": 60000.0, "points.p21": [0.445, 0.18]})
    assert float(p2.rear_unit.stiffness_N_per_m) == 60000.0
    assert np.allclose(p2.points.p21, [0.445, 0.18])
    p3 = mv.replace_values(params, {"bodies.rider_upper.mass": 44.5})
    assert float(p3.bodies.rider_upper.mass_kg) == 44.5
    assert float(params.bodies.rider_upper.mass_kg) == 33.68  # original untouched


def test_grad_and_vmap_pass_through_points(params):
    def f(p):
        return mv.geometry.leverage_ratio(p, 0.0794, 0.015) + p.rear_unit.stiffness_N_per_m * 0.0

    g = jax.grad(f)(params)
    assert np.all(np.isfinite(np.asarray(g.points.p21)))
    assert np.any(np.asarray(g.points.p21) != 0)
    xs = jnp.linspace(0.44, 0.45, 3)
    batch = jax.vmap(
        lambda x: eqx.tree_at(lambda p: p.points.p21, params, jnp.stack([x, params.points.p21[1]]))
    )(xs)
    out = jax.vmap(lambda p: mv.geometry.spring_length(p, 0.0794, 0.0))(batch)
    assert out.shape == (3,) and len(set(np.round(np.asarray(out), 12))) == 3


def _write_modified(tmp_path, pattern, repl, count=1):
    text = default_parameter_file().read_text()
    new, n = re.subn(pattern, repl, text, count=count, flags=re.M)
    assert n == count, pattern
    path = tmp_path / "p.toml"
    path.write_text(new)
    return path


BAD_FILES = [
    (r"^p22 = .*$", "", "missing parameter key"),
    (r"^\[geometry\]$", "[geometry]\nfoo = { value = 1.0, unit = \"m\", source = \"motovg\", "
     "kind = \"estimate\" }", "unknown parameter key"),
    (r'mass       = \{ value = 165.13, unit = "kg"', 'mass       = { value = 165.13, unit = "g"',
     "unit must be 'kg'"),
    (r"value = 165.13", "value = nan", "must be finite"),
    (r"value = 165.13", "value = -1.0", "must be > 0"),
    (r"value = 58570.0", "value = 0.0", "'rear_unit.stiffness'.*must be > 0"),
    (r"I_roll_yaw = \{ value = 3.691", "I_roll_yaw = { value = -30.0", "not positive definite"),
    (r"value = \[0.4946, 0.1522\]", "value = [0.4556, 0.2313]", "cannot assemble"),
    (r"value = \[0.4946, 0.1522\]", "value = [0.539, 0.1878]", "cannot assemble"),
    (r'source = "thesis", kind = "measured", note = "55000',
     'source = "nowhere", kind = "measured", note = "55000', "is not in \\[sources\\]"),
    (r'kind = "measured", note = "55000', 'kind = "guess", note = "55000', "kind must be"),
]  # fmt: skip


@pytest.mark.parametrize("pattern,repl,msg", BAD_FILES)
def test_bad_parameter_files(tmp_path, pattern, repl, msg):
    path = _write_modified(tmp_path, pattern, repl)
    with pytest.raises(ParameterError, match=msg):
        mv.load_parameters(path)


def test_bad_overrides(params):
    with pytest.raises(ValueError, match="unknown parameter key"):
        mv.load_parameters(overrides={"rear_unit.stifness": 1.0})
    with pytest.raises(ValueError, match="'bodies.swing_arm.mass'.*must be > 0"):
        mv.replace_values(params, {"bodies.swing_arm.mass": 0.0})
    with pytest.raises(ValueError, match="'geometry.caster'.*must lie in"):
        mv.replace_values(params, {"geometry.caster": 2.0})
    with pytest.raises(ValueError, match="expected shape"):
        mv.replace_values(params, {"points.p13": [1.0, 2.0, 3.0]})


def test_rigid_body_direct_construction_is_checked():
    from motovg_jax.params import RigidBody

    with pytest.raises(ValueError, match="positive definite"):
        RigidBody(mass_kg=jnp.array(1.0), inertia_kgm2=jnp.diag(jnp.array([1.0, -1.0, 1.0])))
    with pytest.raises(ValueError, match="mass_kg"):
        RigidBody(mass_kg=jnp.array(-1.0), inertia_kgm2=jnp.eye(3))


def test_total_mass(params):
    assert math.isclose(float(params.total_mass_kg),
                        165.13 + 33.68 + 9.99 + 7.25 + 8.0 + 11.9 + 14.7, rel_tol=1e-14)


# ---------------------------------------------------------------- inertia conventions
# Physically required facts about the bodies' inertia tensors in machine axes (x forward,
# y left, z up). A sign slip in I_roll_yaw or a wrong data-axes tilt breaks one of these
# (docs/conventions.md, "Inertia tensors"; docs/parameters.md, "Audit").


def _principal_axis_xz(body, which):
    """Unit principal axis in the x-z plane ('min' / 'max' moment among the two in-plane
    ones), sign fixed to x >= 0, and its angle from +x (rad, positive nose-up)."""
    t = np.asarray(body.inertia_machine_kgm2)[np.ix_([0, 2], [0, 2])]
    w, v = np.linalg.eigh(t)
    a = v[:, 0 if which == "min" else 1]
    a = a if a[0] >= 0 else -a
    return a, math.atan2(a[1], a[0])


def test_main_frame_principal_roll_axis_is_nose_down(params):
    """Engine low at the front, tail and rider's seat high at the rear: the main frame's
    principal roll axis (least in-plane moment) points forward and down."""
    _, angle = _principal_axis_xz(params.bodies.main_frame, "min")
    assert -math.radians(45) < angle < -math.radians(10)


def test_front_frame_small_principal_axis_along_steering_axis(params):
    """The steered upper fork (tubes, clamps, bars) is long along the steering axis: its
    least principal moment is about an axis within 3 deg of the steering axis."""
    t = np.asarray(params.bodies.front_frame.inertia_machine_kgm2)
    w, v = np.linalg.eigh(t)
    eps = float(params.geometry.caster_rad)
    steer = np.array([-math.sin(eps), 0.0, math.cos(eps)])
    assert math.degrees(math.acos(abs(v[:, 0] @ steer))) < 3.0
    # and the same holds for the (estimated) lower fork legs
    t = np.asarray(params.bodies.front_unsprung.inertia_machine_kgm2)
    w, v = np.linalg.eigh(t)
    assert math.degrees(math.acos(abs(v[:, 0] @ steer))) < 3.0


def test_rider_torso_leans_forward(params):
    """The rider's upper body is long from hips to shoulders and leans forward: its least
    in-plane principal axis points up and forward (within 0-60 deg of the vertical)."""
    a, angle = _principal_axis_xz(params.bodies.rider_upper, "min")
    assert math.radians(30) < angle < math.radians(90)
    # its centre of mass is forward of and above the lean joint, too
    p9, p10 = np.asarray(params.points.p9), np.asarray(params.points.p10)
    assert p10[0] > p9[0] and p10[1] > p9[1]


@pytest.mark.parametrize("body", mv.params.BODY_NAMES)
def test_principal_moments_obey_triangle_inequality(params, body):
    """Every real rigid body has principal moments with I_a + I_b >= I_c."""
    w = np.linalg.eigvalsh(np.asarray(getattr(params.bodies, body).inertia_machine_kgm2))
    assert w[0] + w[1] >= w[2] * (1 - 1e-9), (body, w)


def test_inertia_axes_tilt_rotates_tensor(params):
    """Data axes tilted by the caster: the file's I_yaw is the moment about the steering
    axis; the rotation keeps the tensor's invariants; a tilt of 0 is the identity."""
    ff = params.bodies.front_frame
    eps = float(params.geometry.caster_rad)
    steer = np.array([-math.sin(eps), 0.0, math.cos(eps)])
    t = np.asarray(ff.inertia_machine_kgm2)
    assert steer @ t @ steer == pytest.approx(float(ff.inertia_kgm2[2, 2]), rel=1e-12)
    assert np.trace(t) == pytest.approx(float(np.trace(ff.inertia_kgm2)), rel=1e-12)
    mf = params.bodies.main_frame
    assert np.array_equal(np.asarray(mf.inertia_machine_kgm2), np.asarray(mf.inertia_kgm2))
    with pytest.raises(ParameterError, match="inertia_axes_tilt.*must lie in"):
        mv.replace_values(params, {"bodies.front_frame.inertia_axes_tilt": 2.0})


def test_identification_file_frees_only_estimates_and_is_applied():
    """The shipped identification (studies/identify_parameters.py) may only move entries of
    kind `estimate`, each inside its stated range and with its protocol recorded; the
    default set applies it, the reconstructed set stays loadable without it."""
    from motovg_jax.params import identification_file, parameter_set_description, read_calibration

    ident = read_calibration(identification_file())
    prov = parameter_provenance()
    assert ident and "rear_unit.free_length" in ident
    for k, e in ident.items():
        assert prov[k]["kind"] == "estimate", k
        lo, hi = e["range"]
        assert lo <= e["value"] <= hi, k
        assert e["protocol"] and e["fitted_to"] and e["held_out"], k
    full = parameter_values(mv.calibrated_parameters())
    free_length_only = parameter_values(mv.calibrated_parameters(identified=False))
    raw = parameter_values(mv.default_parameters())
    for k, e in ident.items():
        assert float(full[k]) == e["value"]
        if k != "rear_unit.free_length":
            assert float(free_length_only[k]) == float(raw[k]) != e["value"]
    assert "gsxr1000_identified.toml" in parameter_set_description()
    assert "identified" not in parameter_set_description(identified=False)


def test_every_scalar_key_round_trips_through_set_and_fix(params):
    """Every scalar key an output prints (SCALAR_KEYS: the keys of the sensitivity and
    uncertainty tables, a point's coordinate as ``points.pN[x]``) is accepted by ``--set``
    (parse_assignments), by ``replace_values`` and by ``fixed`` (``--fix``): setting it
    changes that scalar and no other, and fixing it holds it in every draw."""
    from motovg_jax.params import (
        SCALAR_KEYS,
        parse_assignments,
        replace_values,
        sample_parameters,
        split_key,
        values_of,
    )

    base = values_of(params)
    flat0 = np.concatenate([np.ravel(base[k]) for k in PARAMETER_KEYS])
    assert len(SCALAR_KEYS) == flat0.size

    def flat(vals):
        return np.concatenate([np.ravel(vals[k]) for k in PARAMETER_KEYS])

    for i, key in enumerate(SCALAR_KEYS):
        k, c = split_key(key)
        v0 = float(np.ravel(base[k])[0 if c is None else c])
        new = v0 * 1.001 if v0 else 1e-6
        sets = parse_assignments([f"{key}={new!r}"])
        try:
            p2 = replace_values(params, sets)
        except mv.params.ParameterError as e:  # a bound of the set as a whole (e.g. the
            # linkage must assemble): then the message names the key's value
            pytest.fail(f"{key}: {e}")
        changed = np.flatnonzero(flat(values_of(p2)) != flat0)
        assert changed.tolist() == [i], (key, changed)
        assert float(np.ravel(values_of(p2)[k])[0 if c is None else c]) == new
    draws = sample_parameters(params, 3, seed=1, fixed=("environment.gravity",
                                                       "rear_unit.free_length",
                                                       "points.p6[x]", "bodies.swing_arm.mass"))
    assert np.all(draws.values["points.p6"][:, 0] == base["points.p6"][0])
    assert np.all(draws.values["points.p6"][:, 1] != base["points.p6"][1])
    assert np.all(draws.values["bodies.swing_arm.mass"] == base["bodies.swing_arm.mass"])
    held = sample_parameters(params, 1, seed=0, fixed=SCALAR_KEYS)  # every key is accepted
    assert held.sampled == () and all(np.all(held.values[k][0] == base[k]) for k in base)


def test_component_keys_are_refused_where_they_name_nothing(params):
    from motovg_jax.params import parse_assignments, replace_values

    for bad, hint in (("points.p6.x", "points.p6[x]"), ("points.p6[y]", "points.p6[x]"),
                      ("twist.stiffness[x]", "twist.stiffness")):
        with pytest.raises(mv.params.ParameterError, match=re.escape(hint)):
            parse_assignments([f"{bad}=1.0"])
        with pytest.raises(mv.params.ParameterError, match=re.escape(bad)):
            replace_values(params, {bad: 1.0})
    with pytest.raises(mv.params.ParameterError, match="one number"):
        parse_assignments(["points.p6[x]=1.0,2.0"])
    with pytest.raises(ValueError, match=re.escape("points.p6[q]")):
        mv.params.sample_parameters(params, 1, fixed=("points.p6[q]",))


def test_provenance_is_read_again_when_the_file_changes(tmp_path):
    """The parsed provenance is kept per file, but a file changed on disk is read again,
    and a caller's edits to a returned table do not reach the next call."""
    import os

    from motovg_jax.params import default_parameter_file

    path = tmp_path / "set.toml"
    text = default_parameter_file().read_text()
    path.write_text(text)
    first = parameter_provenance(path)
    kinds = {k: e["kind"] for k, e in first.items()}
    key = next(k for k, e in first.items() if e["kind"] == "estimate")
    first[key]["kind"] = "edited by the caller"
    assert parameter_provenance(path)[key]["kind"] == "estimate"
    entry = next(line for line in text.splitlines() if 'kind = "estimate"' in line)
    path.write_text(text.replace(entry, entry.replace('"estimate"', '"measured"'), 1))
    st = path.stat()
    os.utime(path, ns=(st.st_atime_ns, st.st_mtime_ns + 1_000_000_000))
    again = parameter_provenance(path)
    assert [k for k in kinds if again[k]["kind"] != kinds[k]] == [
        k for k in kinds if kinds[k] == "estimate"][:1]
    assert all(again[k]["kind"] == "measured" for k in kinds if again[k]["kind"] != kinds[k])
    with pytest.raises(mv.params.ParameterError, match="cannot be read"):
        parameter_provenance(tmp_path / "missing.toml")


def test_the_flat_value_vector_round_trips():
    """The sensitivities' flat vector of the file's values (SCALAR_KEYS order) goes back to
    every key's value, a point's x and z as one (2,) array."""
    from motovg_jax.analysis._sensitivity import _flatten, _unflatten

    values = parameter_values(mv.calibrated_parameters())
    keys, flat = _flatten(values)
    assert keys == mv.params.SCALAR_KEYS and flat.shape == (len(keys),)
    back = _unflatten(flat)
    assert list(back) == list(values)
    for k, v in values.items():
        assert np.shape(back[k]) == np.shape(v) and np.array_equal(back[k], v), k
