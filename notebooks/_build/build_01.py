import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))
from _nb import code, md, write_executed  # noqa: E402

cells = [
    md("# 01 — Variable-geometry rear suspension and the displacement compensator\n\n"
       "A walk-through of the two self-contained parts of Evangelou (IEEE CCA 2010): the rear "
       "monoshock linkage with the variable-geometry actuator (§II-B, eqs 1–7) and the yaw-rate "
       "compensator K(s) with anti-windup (§III, eqs 8–9). Everything is computed in float64 "
       "(importing `motovg_jax` enables `jax_enable_x64`)."),
    code("import equinox as eqx\nimport jax\nimport jax.numpy as jnp\nimport matplotlib.pyplot as plt\n\n"
         "import motovg_jax as mv"),
    md("## Load the GSX-R1000 parameters\nEvery value in the shipped TOML file carries a unit "
       "and its provenance. The loaded set is a pytree of float64 arrays."),
    code("params = mv.load_parameters()\n"
         "prov = mv.params.parameter_provenance()\n"
         "keys = ('points.p21', 'rear_unit.stiffness', 'rear_unit.free_length', 'twist.stiffness')\n"
         "for key in keys:\n"
         "    e = prov[key]\n"
         "    print(f\"{key:22s} {e['value']} {e['unit']:8s} [{e['kind']}] {e['citation'][:50]}\")"),
    md("## Evaluate the linkage\n`theta` is the absolute swing-arm angle (line p11→p7 below "
       "the main-frame x-axis, rad); `da` the actuator displacement (m)."),
    code("theta, da = 0.0794, 0.015\n"
         "print('nominal theta      ', float(mv.geometry.swingarm_angle_nominal(params)), 'rad')\n"
         "print('l0(theta)          ', float(mv.geometry.spring_length_l0(params, theta)), 'm   eq (1)')\n"
         "print('l(theta, da)       ', float(mv.geometry.spring_length(params, theta, da)), 'm   eq (2)')\n"
         "print('dl/dtheta          ', float(mv.geometry.leverage_ratio(params, theta, da)), 'm/rad eq (3)')\n"
         "print('closure residual   ', float(mv.geometry.linkage_closure_residual(params, theta)), 'm')"),
    md("## Differentiate the leverage ratio with respect to a point coordinate\n"
       "Moving the rocker/spring joint p21 changes the leverage ratio; `jax.grad` gives the "
       "sensitivity of eq (3) to every point at once. We check one component against a "
       "central finite difference."),
    code("g = jax.grad(lambda p: mv.geometry.leverage_ratio(p, theta, da))(params)\n"
         "print('d(dl/dtheta)/d p21 =', g.points.p21, '(per m of x, z)')\n\n"
         "h = 1e-6\n"
         "def with_x21(x):\n"
         "    return eqx.tree_at(lambda p: p.points.p21, params, params.points.p21.at[0].set(x))\n"
         "x0 = params.points.p21[0]\n"
         "up = mv.geometry.leverage_ratio(with_x21(x0 + h), theta, da)\n"
         "down = mv.geometry.leverage_ratio(with_x21(x0 - h), theta, da)\n"
         "fd = (up - down) / (2 * h)\n"
         "print('finite difference  =', float(fd))"),
    md("## Spring force, swing-arm moment and actuator force\nThe rear-unit free length "
       "is not public; `calibrate_rear_free_length` sets it provisionally from a static planar "
       "balance so that the loaded swing arm sits at θ = 0.0794 rad with da = 15 mm."),
    code("cal, info = mv.analysis.calibrate_rear_free_length(params)\n"
         "print({k: round(v, 5) for k, v in info.items()})\n"
         "st = mv.forces.rear_suspension(cal, theta, da)\n"
         "print(f'Fs = {float(st.spring_force_N):.1f} N, M = {float(st.moment_Nm):.1f} N m, '\n"
         "      f'Fa = {float(st.actuator_force_N):.1f} N (eq 5)')"),
    md("## The compensator K(s) (Fig. 7)"),
    code("comp = mv.CompensatorParams()  # kc=-5, zeta=0.5, omega=10 rad/s, da0=15 mm\n"
         "w = jnp.logspace(0, 2, 200)\n"
         "mag_db, phase = mv.analysis.compensator_bode(comp, w)\n"
         "fig, (a1, a2) = plt.subplots(2, 1, sharex=True, figsize=(6, 4.5))\n"
         "a1.semilogx(w, mag_db)\na1.set_ylabel('Magnitude (dB)')\n"
         "a2.semilogx(w, jnp.mod(phase, 360))\na2.set_ylabel('Phase (deg)')\na2.set_xlabel('rad/s')\n"
         "k = mv.control.compensator_frequency_response(comp, 27.5)\n"
         "mag, ph = 20 * jnp.log10(jnp.abs(k)), jnp.mod(jnp.angle(k, deg=True), 360)\n"
         "print(f'|K(j27.5)| = {mag:.2f} dB, phase = {ph:.1f} deg')"),
    md("## The anti-windup block in the time domain\nA large yaw-rate oscillation drives the "
       "block into its ±25 mm and ±1.15 m/s limits; the smooth saturation of eq (9) keeps "
       "both outputs inside."),
    code("def yaw_rate(t, amp):\n    return amp * jnp.sin(27.5 * t)\n\n"
         "ts = jnp.linspace(0, 1.0, 400)\n"
         "_, out = mv.analysis.simulate_compensator(comp, yaw_rate, ts, jnp.array(0.5))\n"
         "plt.figure(figsize=(6, 3))\n"
         "plt.plot(ts, out.da_m, label='da (m)')\nplt.plot(ts, out.va_m_s / 40, '--', label='va / 40 (m/s)')\n"
         "plt.legend()\nplt.xlabel('t (s)')\n"
         "print('max da', float(out.da_m.max()), 'max |va|', float(jnp.abs(out.va_m_s).max()))"),
]
write_executed(cells, "notebooks/01_suspension_and_compensator.ipynb")
