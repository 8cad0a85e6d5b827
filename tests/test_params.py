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
        return mv.leverage_ratio(p, 0.0794, 0.015) + p.rear_unit.stiffness_N_per_m * 0.0

    g = jax.grad(f)(params)
    assert np.all(np.isfinite(np.asarray(g.points.p21)))
    assert np.any(np.asarray(g.points.p21) != 0)
    xs = jnp.linspace(0.44, 0.45, 3)
    batch = jax.vmap(
        lambda x: eqx.tree_at(lambda p: p.points.p21, params, jnp.stack([x, params.points.p21[1]]))
    )(xs)
    out = jax.vmap(lambda p: mv.spring_length(p, 0.0794, 0.0))(batch)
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
    (r"I_roll_yaw = \{ value = -3.691", "I_roll_yaw = { value = -30.0", "not positive definite"),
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
