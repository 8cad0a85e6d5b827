"""The notebooks execute and reproduce their key results.

Each notebook gets one extra code cell, appended here (the file on disk is not changed),
that asserts on the variables the notebook computed: the paper's numbers where the
notebook reproduces one, within the deviation docs/ documents for this model, and the
internal cross-checks it shows (gradients against central differences, saturation
limits, the optimiser's progress). nbclient raises ``CellExecutionError`` on the first
failing cell, so a failed assertion or any error fails the test with the traceback; the
last cell's marker shows that the checks did run to their end.
"""

from pathlib import Path

import nbclient
import nbformat
import pytest

NOTEBOOKS = sorted((Path(__file__).parent.parent / "notebooks").glob("*.ipynb"))

DONE = "notebook checks passed"

CHECKS = {
    # linkage eqs (1)-(3), the calibration, the compensator and eq (9), paper §II-B and §III
    "01_": f"""
# Fig. 4 neighbourhood at theta = 0.0794 rad, da = 15 mm; the solved linkage closes
_l = float(mv.geometry.spring_length(params, theta, da))
assert 0.298 < _l < 0.303 and 0.310 < float(mv.geometry.leverage_ratio(params, theta, da)) < 0.320
assert float(mv.geometry.linkage_closure_residual(params, theta)) < 1e-12
# jax.grad of the leverage ratio w.r.t. x of p21 against the central difference shown
assert abs(float(g.points.p21[0]) - float(fd)) < 1e-7 * abs(float(fd)), (g.points.p21, fd)
# the provisional calibration's numbers (docs/parameters.md): rear load 1351.4 N, unit
# force 2022.2 N, free length 0.33648 m, at theta = 0.0794 rad
assert info['theta_rad'] == 0.0794 and abs(info['free_length_m'] - 0.33648) < 5e-6
assert abs(info['rear_load_N'] - 1351.4) < 0.05 and abs(info['spring_force_N'] - 2022.2) < 0.05
# the swing-arm moment is Fs times dl/dtheta, here by a central difference of eq (2)
_dl = (float(mv.geometry.spring_length(cal, theta + 1e-6, da))
       - float(mv.geometry.spring_length(cal, theta - 1e-6, da))) / 2e-6
assert abs(float(st.moment_Nm) - float(st.spring_force_N) * _dl) < 1e-6 * float(st.moment_Nm)
# Fig. 7 / §III: |K(j 27.5)| = -14.3 dB, phase 112.7 deg (the paper's numbers)
assert abs(float(mag) - (-14.3)) < 0.05 and abs(float(ph) - 112.7) < 0.05, (mag, ph)
print('grad vs fd', abs(float(g.points.p21[0]) / float(fd) - 1),
      'moment vs fd', abs(float(st.moment_Nm) / (float(st.spring_force_N) * _dl) - 1))
# eq (9): the anti-windup block reaches its limits and stays inside them
_da, _va = float(out.da_m.max()), float(jnp.abs(out.va_m_s).max())
assert 0.0249 < _da <= 0.025 and 1.149 < _va <= 1.15, (_da, _va)
print({DONE!r})
""",
    # trim, modes, loci, Nyquist (paper §IV-A); numbers: docs/analysis.md, docs/parameters.md
    "02_": f"""
import numpy as _np
assert float(tr.residual) < 1e-9 and abs(float(tr['swingarm_angle']) - 0.0794) < 1e-6
assert int(res.converged.sum()) == 69
_w, _b = complex(nom['weave'][-1]), complex(nom['wobble'][-1])
# 75 m/s, 15 deg against the paper's 27.5 and 47.9 rad/s, both stable: this model's weave
# is 1.5 % low, its wobble 0.26 % high (docs/parameters.md, "Identification")
assert _w.real < 0 and abs(_w.imag / 27.5 - 1) < 0.02, _w
assert _b.real < 0 and abs(_b.imag / 47.9 - 1) < 0.005, _b
# and the documented values themselves, -0.836 +- 27.087j and -1.573 +- 48.026j
assert abs(_w - complex(-0.836, 27.087)) < 1e-3 and abs(_b - complex(-1.573, 48.026)) < 1e-3
# the 15 deg weave frequency range, 9.99-27.09 rad/s (paper 9-27.5)
assert abs(float(_np.abs(nom['weave'].imag).min()) - 9.99) < 0.01
# K(s) improves the weave damping at 69 of 69 speeds at 15 deg on the default actuator
# path (spring), at 50 on unit (docs/compensator.md, "The actuator path")
assert model.actuator_path == 'spring' and unit.actuator_path == 'unit'
assert int((zc > zn).sum()) == 69 and int((zu > zn).sum()) == 50
_np.testing.assert_array_equal(_np.asarray(res.eig_nominal), _np.asarray(res_u.eig_nominal))
# Nyquist: the phase the compensator must add at the weave, 110.5 deg on spring, 30.6 on
# unit (paper ~130)
assert abs(ny['phase_needed_deg'] - 110.5) < 0.05, ny['phase_needed_deg']
assert abs(ny_u['phase_needed_deg'] - 30.6) < 0.05, ny_u['phase_needed_deg']
# jax.grad of the closed-loop weave damping ratio in kc against the central difference
assert abs(float(g[0]) - float(fd)) < 1e-6 * abs(float(fd)), (g, fd)
print('weave', _w, 'wobble', _b, 'grad vs fd', abs(float(g[0]) / float(fd) - 1))
print({DONE!r})
""",
    # design gradients and the optimiser (docs/design.md)
    "03_": f"""
import numpy as _np
assert _np.all(_np.isfinite(ev.outputs)) and _np.all(_np.isfinite(ev.jacobian))
_j = D.OUTPUT_NAMES.index('swingarm_angle_rad')
assert abs(ev.outputs[0, _j] - 0.0794) < 1e-6  # the calibration point is point 0
# forward-mode d zeta_weave / d p13_dz against the central differences shown (the
# notebook's `v` is reused by its last cell)
_g = ev.jacobian[:, 0, D.DESIGN_VARS.index('p13_dz_m')]
assert _np.allclose(_g, fd, rtol=2e-8, atol=0), (_g, fd)  # measured 8.2e-9
# the multi-start of the default protocol: four starts per family (paper, no control, two
# random), each ending on its KKT test, its budget or a collapsed trust region, never an
# error; the paper's design is feasible (equal demand) and the K(s) optimum beats it and
# no control (the notebook asserts it too)
assert all(len(r) == 4 and all(x.error is None for x in r) for r in runs.values())
assert [x.name for x in runs['compensator']] == ['paper', 'no_control', 'random_0', 'random_1']
# only the last row of a run has a stop reason; the budget's reason only at its last step
assert all(h['stop_reason'] is None for r in runs.values() for x in r for h in x.history[:-1])
assert all(x.history[-1]['stop_reason'] != 'max_steps' or x.history[-1]['iteration'] == 15
           for r in runs.values() for x in r)
assert feas['paper'] and ks > z['paper'] and ks > z['no control'], (z, feas)
assert D.convergence(best['compensator'].history)['stop_reason'] == 'kkt'
# the start at no control begins at the uncontrolled machine's worst weave damping
_nc = runs['compensator'][1].history[0]['worst_weave_zeta']
assert abs(_nc - z['no control']) < 1e-9, (_nc, z)
# the front: one feasible optimum per budget; a larger budget, started from the smaller
# one's optimum, is no worse
assert [fp.ratio for fp in front] == [0.5, 1.0, 2.0] and all(fp.feasible for fp in front)
assert front[2].best.worst_weave_zeta >= front[1].best.worst_weave_zeta - 1e-12
assert land['worst_by_group'].shape[0] == 2
# the ride figure: the three designs' committed forced runs, on one time base each
# (read again: the landscape cell reuses the name `lin` for a linearisation)
if lin_file is not None and tr_file is not None:
    _lin = mv.app.io.read_forced_runs(lin_file)
    for _r in (_lin['paper'], _lin['optimised'], trn['optimised']):
        assert _r['t_s'].size > 100 and _r['da_m'].shape == _r['t_s'].shape
    assert s_tr['transient']['objective']['time_at_da_limit_max_s'] > 0
print('jacobian vs fd', _np.abs(_g / fd - 1).max(), 'table', z,
      'landscape best', land['worst'].max())
print({DONE!r})
""",
    # uncertainty bands and scale-out; rules: docs/uncertainty.md, docs/scale.md
    "04_": f"""
import numpy as _np
# the sampling: seeded, rejections counted by bound, the front unsprung inertia first
_s2 = A.sample_parameters(model.params, 2000, seed=0)
assert _np.array_equal(_s2.values['twist.stiffness'], s.values['twist.stiffness'])
assert s.rejected == sum(n for _, n in s.rejected_by) > 0
assert s.rejected_by[0][0] == 'front_unsprung inertia triangle inequality', s.rejected_by
# log-normal mass: s.d. of ln(m / m0) = 5 % (measured) within 4 standard errors
_ln = _np.log(s.values['bodies.main_frame.mass'] / x0['bodies.main_frame.mass'])
assert abs(_ln.std() / 0.05 - 1) < 4 / _np.sqrt(2 * 2000), _ln.std()
# every sample accounted for; quantiles ordered; probabilities in [0, 1]
assert res['n_samples'] == 96 and res['n_devices'] == len(jax.devices())
for _c in ('nominal', 'controlled'):
    for _m in ('weave', 'wobble'):
        _b = res[_c][_m]
        assert _b['n'] + res['failed']['trim'] + res['failed'][_c][_m] == 96, (_c, _m)
        for _q in ('real_1_s', 'frequency_rad_s', 'damping_ratio'):
            assert _b[_q]['q05'] <= _b[_q]['q50'] <= _b[_q]['q95'], (_c, _m, _q)
        assert 0 <= _b['p_stable'] <= 1
        _lam = _np.asarray(res['samples'][_c][_m])
        assert _np.isfinite(_lam).sum() == _b['n']
        assert abs(_np.mean(_lam[_np.isfinite(_lam)].real < 0) - _b['p_stable']) < 1e-12
# the nominal machine's weave (docs/parameters.md: -0.836 +- 27.087j at 75 m/s, 15 deg)
# lies inside the 5-95 % band of the samples
_w = res['nominal']['weave']
assert _w['real_1_s']['q05'] < -0.836 < _w['real_1_s']['q95']
assert _w['frequency_rad_s']['q05'] < 27.087 < _w['frequency_rad_s']['q95']
# P(K improves the weave) recomputed from the samples' eigenvalues
_wn, _wc = (_np.asarray(res['samples'][c]['weave']) for c in ('nominal', 'controlled'))
_ok = _np.isfinite(_wn) & _np.isfinite(_wc)
assert res['n_k_compared'] == _ok.sum() > 48
_zn, _zc = (-w[_ok].real / _np.abs(w[_ok]) for w in (_wn, _wc))
assert abs(res['p_k_improves_weave'] - _np.mean(_zc > _zn)) < 1e-12
assert len(res['bands']['nominal']['weave']['real_1_s']['q50']) == 12
assert r1.n_devices == 1 and _np.asarray(r1.converged).shape == (4, 1, 2)
print({DONE!r})
""",
}


@pytest.fixture(scope="module")
def kernel_name(tmp_path_factory):
    """A kernelspec that runs *this* interpreter, so the notebook sees the package under
    test (not whatever 'python3' kernel some other environment registered)."""
    import json
    import os
    import sys

    root = tmp_path_factory.mktemp("jupyter")
    spec = root / "kernels" / "motovg-test"
    spec.mkdir(parents=True)
    (spec / "kernel.json").write_text(json.dumps({
        "argv": [sys.executable, "-m", "ipykernel_launcher", "-f", "{connection_file}"],
        "display_name": "motovg-test", "language": "python"}))
    old = os.environ.get("JUPYTER_PATH")
    os.environ["JUPYTER_PATH"] = str(root) + (os.pathsep + old if old else "")
    yield "motovg-test"
    if old is None:
        os.environ.pop("JUPYTER_PATH", None)
    else:
        os.environ["JUPYTER_PATH"] = old


# notebook 03 compiles the design programs: it runs on the worker of the design tests,
# after them, and finds their programs in the shared cache (tests/conftest.py)
HEAVY = ("03_",)


# notebooks 02 (grids, loci), 03 (design programs) and 04 (the parameter-set sweep)
# compile for minutes: the full tier
FULL = ("02_", "03_", "04_")


def _marks(p):
    marks = [pytest.mark.full] if p.name.startswith(FULL) else []
    if p.name.startswith(HEAVY):
        marks.append(pytest.mark.xdist_group("compile_heavy"))
    return marks


def _checks(path):
    found = [c for prefix, c in CHECKS.items() if path.name.startswith(prefix)]
    assert len(found) == 1, f"{path.name}: write its checks in CHECKS"
    return found[0]


@pytest.mark.timeout(900)
@pytest.mark.parametrize("path", [pytest.param(p, marks=_marks(p)) for p in NOTEBOOKS],
                         ids=[p.name for p in NOTEBOOKS])
def test_notebook_executes(path, kernel_name):
    nb = nbformat.read(path, as_version=4)
    nb.cells.append(nbformat.v4.new_code_cell(_checks(path)))
    client = nbclient.NotebookClient(nb, timeout=600, kernel_name=kernel_name,
                                     resources={"metadata": {"path": str(path.parent)}})
    client.execute()  # raises CellExecutionError at the first failing cell
    text = "".join(o.get("text", "") for o in nb.cells[-1].outputs
                   if o.get("output_type") == "stream")
    print(text)  # the measured deviations the checks print
    assert DONE in text, text


def test_there_is_a_notebook():
    assert any(p.name.startswith("01_") for p in NOTEBOOKS)
    assert all(len([k for k in CHECKS if p.name.startswith(k)]) == 1 for p in NOTEBOOKS)
