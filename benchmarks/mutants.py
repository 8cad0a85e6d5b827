"""Mutation testing of the physics: does the test suite notice when a law is broken?

    python benchmarks/mutants.py [--baseline] [--all] [--only ID[,ID]] [--timeout S]
                                 [--json PATH] [--workers N] [--list] [--keep] [--strict]

Each entry of :data:`MUTANTS` breaks one piece of physics by a textual change of one source
(or data) file of the package: an exact ``old`` snippet, which must occur exactly once in
its file (checked for every selected mutant before anything runs; the script stops with an
error otherwise), and its ``new`` replacement. For each mutant the script copies the
repository into a fresh temporary folder (the files ``git ls-files --cached --others
--exclude-standard`` lists, read from the working tree: the tracked files and the new ones
that are not ignored, nothing else), applies the mutant to that copy only, and runs pytest
there with this repository's interpreter, one process at a time::

    python -m pytest -q --no-header -p no:cacheprovider -n N -rf --junitxml=...
        -m 'not slow and not heavy and not full' <tests>

from the copy's root with ``PYTHONPATH=<copy>`` (``PYTHONSAFEPATH`` removed), so that the
copy's package is the one imported; a one-time check in the unmutated copy asserts that
``import motovg_jax`` resolves into the copy, and the run stops if it does not.
``MOTOVG_TEST_CACHE_DIR`` is one private (0700) folder for the whole run, shared by the
mutants: the persistent compilation cache keys programs by their content and the exported
programs by the package's source hash, so a mutant never reuses another's program.

Test selection: by default each mutant runs its own curated list of relevant test files
and node ids (``tests``), ``-n 0``; with ``--all`` every mutant runs the whole fast tier
(the repository's default ``pytest`` command; ``-n 2`` unless ``--workers`` says
otherwise). Each mutant also names its *physics catchers* (``physics``): tests that state a
sign, a balance, a conservation law or compare against an independent computation, not a
pinned regression number. A mutant is

- ``CAUGHT``: at least one physics catcher failed;
- ``NON-PHYSICS``: tests failed, but none of its physics catchers (only pinned numbers or
  cross-checks against another part of the package);
- ``SURVIVED``: no test failed (``SURVIVED (timeout)``: the run timed out without a
  failure; ``SURVIVED (no tests)``: ``--exclude`` left it nothing to run).

``--baseline`` first runs the unmutated copy on the union of the selected tests (or the
fast tier with ``--all``); it must pass, or the script stops. The table (mutant -> failing
tests, the physics catchers among them) is printed and, with ``--json``, written as strict
JSON (benchmarks/results/mutants.json holds the last recorded run; docs/mutants.md
describes it). Exit status 1 if a mutant survived (with ``--strict`` also if one was
caught by non-physics tests only), 2 for a broken set-up (a snippet not found once, a failing
baseline, the package imported from outside the copy).

No module of the package is imported here: the script only edits text and runs pytest.
"""

import argparse
import datetime
import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
PYTHON = ROOT / ".venv" / "bin" / "python"
MARKS = "not slow and not heavy and not full"

PM = "tests/test_physics_mutants.py"
MODEL = "tests/test_model.py"
LINK = "tests/test_linkage.py"
COMP = "tests/test_compensator.py"
PARAMS = "tests/test_params.py"


@dataclass(frozen=True)
class Mutant:
    id: str
    area: str
    breaks: str  # the physics it breaks
    file: str  # relative to the repository root
    old: str
    new: str
    tests: tuple  # the relevant tests (default mode)
    physics: tuple  # the physics catchers among them (node ids, parameters optional)
    notes: str = field(default="")


TYRE = "motovg_jax/forces/_tyre.py"
REAR = "motovg_jax/forces/_rear_unit.py"
LINKAGE = "motovg_jax/geometry/_linkage.py"
SEL = "motovg_jax/models/_sel.py"
KANE = "motovg_jax/multibody/_kane.py"
TREE = "motovg_jax/multibody/_tree.py"
COMPENSATOR = "motovg_jax/control/_compensator.py"
BLENDED = "motovg_jax/control/_blended.py"
TRIM = "motovg_jax/analysis/_trim.py"
LINEARISE = "motovg_jax/analysis/_linearise.py"
PIPELINE = "motovg_jax/analysis/_pipeline.py"
RECORDS = "motovg_jax/params/_records.py"
DATA = "motovg_jax/params/data/gsxr1000.toml"

T_MF = f"{PM}::test_mf_mc_matches_the_reference_formulas"
T_SLOPES = f"{PM}::test_cornering_and_camber_stiffness_are_the_slopes_at_zero"
T_RELAX = f"{PM}::test_relaxation_length_is_its_formula"
T_CAMBER_MODEL = f"{PM}::test_front_tyre_camber_thrust_points_into_the_turn"
T_POINTS = f"{PM}::test_body_points_follow_their_joints"
T_ENERGY_MASS = f"{PM}::test_kinetic_and_potential_energy_count_every_mass"
T_AERO = f"{PM}::test_aerodynamic_generalised_forces"
T_DAMPER = f"{PM}::test_model_rear_damper_on_each_actuator_path"
T_EQ8 = f"{PM}::test_compensator_block_small_signal_is_eq8_by_hand"
T_WINDUP = f"{PM}::test_anti_windup_keeps_the_block_out_of_windup"
T_YAW = f"{PM}::test_compensator_measures_the_yaw_rate_about_sels_downward_axis"
T_NEWTON = f"{PM}::test_cornering_trim_obeys_newtons_second_law"
T_LIN = f"{PM}::test_linearisation_matches_central_differences"
T_TYRE_SIGNS = f"{MODEL}::test_tyre_signs"
T_FREE_ENERGY = f"{MODEL}::test_energy_conserved_in_free_flight"
T_MOMENTA = f"{MODEL}::test_momenta_conserved_without_gravity"
T_STATIC = f"{MODEL}::test_static_loads"
EQREF = "tests/test_equations_reference.py"
T_LAGRANGE = f"{EQREF}::test_mass_matrix_and_velocity_terms_are_lagranges"
T_POWER = f"{EQREF}::test_power_balance_with_dissipation"
T_LAGS = f"{EQREF}::test_tyre_lags_relax_towards_the_steady_forces"
CRIT = "tests/test_criteria.py"
T_PHASE = f"{CRIT}::test_phase_needed_against_the_perturbed_closed_loop"
T_LOCI_CRIT = f"{CRIT}::test_each_loci_criterion_on_both_sides"
T_FORCED_CRIT = f"{CRIT}::test_each_forced_criterion_on_both_sides"
T_TOL_ROWS = f"{CRIT}::test_tolerance_rows_on_both_sides"
T_RANGE_ROWS = f"{CRIT}::test_range_row_each_end_within_5_percent"
LOCI = "motovg_jax/analysis/_loci.py"
SUMMARY = "motovg_jax/app/summary.py"
T_SHARES = "tests/test_scheduled.py::test_compensator_mode_damping_reads_participation_not_position"

TYRE_TESTS = (T_MF, T_SLOPES, T_RELAX, T_CAMBER_MODEL, T_TYRE_SIGNS)
LINKAGE_TESTS = (LINK, T_DAMPER)
COMP_TESTS = (COMP, "tests/test_loop.py", T_EQ8, T_WINDUP, T_YAW)

MUTANTS = (
    # ------------------------------------------------------------------ tyres
    Mutant(
        "tyre-kya0-fz0", "tyre",
        "MF-MC aligning moment: the reference cornering stiffness K_ya0 inside B_r (and the "
        "equivalent slip) divided by Fz0 instead of multiplied",
        TYRE,
        'kya0 = c["pKy1"] * fz0 * jnp.sin(c["pKy2"] * jnp.arctan(fz / (c["pKy3"] * fz0)))',
        'kya0 = c["pKy1"] / fz0 * jnp.sin(c["pKy2"] * jnp.arctan(fz / (c["pKy3"] * fz0)))',
        TYRE_TESTS, (T_MF,)),
    Mutant(
        "tyre-bt-camber", "tyre",
        "MF-MC aligning moment: the camber term of B_t, + qBz5 |gamma| -> - qBz5 |gamma|",
        TYRE,
        '(c["qBz1"] + c["qBz2"] * dfz) * (1.0 + c["qBz5"] * ag + c["qBz6"] * g2)',
        '(c["qBz1"] + c["qBz2"] * dfz) * (1.0 - c["qBz5"] * ag + c["qBz6"] * g2)',
        TYRE_TESTS, (T_MF,)),
    Mutant(
        "tyre-camber-thrust-sign", "tyre",
        "MF-MC side force: camber thrust points away from the lean",
        TYRE,
        '+ c["pCy2"] * jnp.arctan(bgg - eg * (bgg - jnp.arctan(bgg)))',
        '- c["pCy2"] * jnp.arctan(bgg - eg * (bgg - jnp.arctan(bgg)))',
        TYRE_TESTS, (T_MF, T_SLOPES, T_CAMBER_MODEL, T_TYRE_SIGNS)),
    Mutant(
        "tyre-mz-sign", "tyre",
        "MF-MC aligning moment: overall sign flipped (a dealigning moment)",
        TYRE,
        "mz = -trail * fy00w + dr * jnp.cos(jnp.arctan(br * ar))",
        "mz = trail * fy00w - dr * jnp.cos(jnp.arctan(br * ar))",
        TYRE_TESTS, (T_MF, T_TYRE_SIGNS)),
    Mutant(
        "tyre-relaxation-doubled", "tyre",
        "relaxation length sigma = 2 K_ya (c1 + c2 V + c3 V^2): the tyre lags twice as long",
        TYRE,
        "return kya * (tyre.relax_c1 + tyre.relax_c2 * speed + tyre.relax_c3 * speed * speed)",
        "return 2.0 * kya * (tyre.relax_c1 + tyre.relax_c2 * speed"
        " + tyre.relax_c3 * speed * speed)",
        TYRE_TESTS, (T_RELAX,)),
    Mutant(
        "tyre-load-sensitivity", "tyre",
        "MF-MC load sensitivity: dfz = (Fz0 - Fz)/Fz0, every load-dependent coefficient "
        "acts the wrong way off the nominal load",
        TYRE,
        "dfz = (fz - fz0) / fz0",
        "dfz = (fz0 - fz) / fz0",
        TYRE_TESTS, (T_MF, T_SLOPES)),
    Mutant(
        "tyre-by-stiffness", "tyre",
        "MF-MC side force: B_y = K_ya / D_y without C_y, so the slope at zero slip is no "
        "longer the cornering stiffness",
        TYRE,
        'by = kya / (c["pCy1"] * dy)',
        "by = kya / dy",
        TYRE_TESTS, (T_MF, T_SLOPES)),
    # ---------------------------------------------------------------- inertia
    Mutant(
        "inertia-main-frame-ixz-sign", "inertia",
        "main-frame product of inertia I_xz sign flipped (principal roll axis nose-up)",
        DATA,
        "I_roll_yaw = { value = 3.691,",
        "I_roll_yaw = { value = -3.691,",
        (PARAMS,), (f"{PARAMS}::test_main_frame_principal_roll_axis_is_nose_down",)),
    Mutant(
        "inertia-axes-tilt-sign", "inertia",
        "inertia data axes tilted forward instead of back (front frame's small axis off "
        "the steering axis)",
        RECORDS,
        "return jnp.stack([jnp.stack([c, z, -s]), jnp.stack([z, o, z]), jnp.stack([s, z, c])])",
        "return jnp.stack([jnp.stack([c, z, s]), jnp.stack([z, o, z]), jnp.stack([-s, z, c])])",
        (PARAMS,),
        (f"{PARAMS}::test_front_frame_small_principal_axis_along_steering_axis",
         f"{PARAMS}::test_inertia_axes_tilt_rotates_tensor")),
    Mutant(
        "mass-front-wheel", "inertia",
        "a mass: the model gives the front wheel the front frame's mass",
        SEL,
        "m = jnp.stack([x.mass_kg for x in b])",
        "m = jnp.stack([x.mass_kg for x in b[:6]] + [b[4].mass_kg])",
        (T_ENERGY_MASS, T_STATIC, T_FREE_ENERGY, T_NEWTON), (T_ENERGY_MASS, T_NEWTON)),
    Mutant(
        "kane-gyroscopic-sign", "inertia",
        "Kane's equations: the gyroscopic term w x I w with the wrong sign (the one "
        "assembly both engines use)",
        TREE,
        'gyro = jnp.einsum("bij,bj->bi", world_inertias, aw) + jnp.cross(w, Iw_w)',
        'gyro = jnp.einsum("bij,bj->bi", world_inertias, aw) - jnp.cross(w, Iw_w)',
        (T_FREE_ENERGY, T_MOMENTA, T_LAGRANGE), (T_FREE_ENERGY, T_MOMENTA, T_LAGRANGE)),
    # ------------------------------------------------------------- kinematics
    Mutant(
        "kin-caster-axis", "kinematics",
        "steering axis leaning forward (caster sign): the front frame turns about the "
        "wrong axis",
        SEL,
        "d = jnp.stack([-jnp.sin(eps), 0.0 * eps, jnp.cos(eps)])",
        "d = jnp.stack([jnp.sin(eps), 0.0 * eps, jnp.cos(eps)])",
        (T_POINTS, T_FREE_ENERGY), (T_POINTS,)),
    Mutant(
        "kin-rider-lean-pivot", "kinematics",
        "a body point: the rider's upper body leans about the swing-arm pivot p11, not p9",
        SEL,
        '"pivots": (jnp.zeros(3) + 0.0 * o, p9, p11, p11, p2, p2, p2),',
        '"pivots": (jnp.zeros(3) + 0.0 * o, p11, p11, p11, p2, p2, p2),',
        (T_POINTS, T_FREE_ENERGY), (T_POINTS,)),
    # ---------------------------------------------------------------- linkage
    Mutant(
        "linkage-rocker-rotation", "linkage",
        "eq (1): p21 turns against the rocker (p19-p20-p21 no longer one rigid body), so "
        "l0(theta) is wrong away from the nominal angle",
        LINKAGE,
        "phi = jnp.arctan2(u0[0] * uz - u0[1] * ux, u0[0] * ux + u0[1] * uz)",
        "phi = -jnp.arctan2(u0[0] * uz - u0[1] * ux, u0[0] * ux + u0[1] * uz)",
        LINKAGE_TESTS,
        (f"{LINK}::test_closure_residual", f"{LINK}::test_spring_length_by_construction")),
    Mutant(
        "linkage-eq2-length", "linkage",
        "eq (2): l = sqrt(l0^2 + da^2) (the actuator lengthens the unit)",
        LINKAGE,
        "return jnp.sqrt(l0 * l0 - da * da)",
        "return jnp.sqrt(l0 * l0 + da * da)",
        LINKAGE_TESTS + (T_POWER,),
        (f"{LINK}::test_spring_length_by_construction",
         f"{LINK}::test_actuator_path_damper_coupling", T_POWER)),
    Mutant(
        "linkage-eq3-leverage", "linkage",
        "eq (3): dl/dtheta = (l/l0) dl0/dtheta (the ratio inverted)",
        LINKAGE,
        "return l0 / l * dl0",
        "return l / l0 * dl0",
        LINKAGE_TESTS + (T_POWER,),
        (f"{LINK}::test_leverage_ratio_matches_finite_difference",
         f"{LINK}::test_virtual_work", T_DAMPER, T_POWER)),
    Mutant(
        "linkage-eq4-dl-dda", "linkage",
        "eq (4): dl/dda = +da/l (sign)",
        LINKAGE,
        "return -da / l",
        "return da / l",
        LINKAGE_TESTS + (T_POWER,),
        (f"{LINK}::test_dl_dda_eq4", f"{LINK}::test_actuator_path_damper_coupling",
         T_DAMPER, T_POWER)),
    Mutant(
        "linkage-eq7-moment-arm", "linkage",
        "eq (7): the swing-arm moment uses dl0/dtheta instead of dl/dtheta",
        REAR,
        "moment_Nm=fs * lt,",
        "moment_Nm=fs * dl0_dtheta(params, theta),",
        LINKAGE_TESTS,
        (f"{LINK}::test_virtual_work", f"{LINK}::test_actuator_path_damper_coupling",
         T_DAMPER)),
    # -------------------------------------------------------------- rear unit
    Mutant(
        "rear-spring-sign", "rear unit",
        "spring force k (l - free length): the spring pulls when compressed",
        REAR,
        "ru.stiffness_N_per_m * (ru.free_length_m - l)",
        "ru.stiffness_N_per_m * (l - ru.free_length_m)",
        LINKAGE_TESTS + (T_FREE_ENERGY,),
        (f"{LINK}::test_actuator_path_damper_coupling", T_FREE_ENERGY)),
    Mutant(
        "rear-damper-sign", "rear unit",
        "damper force + c l_dot: the damper feeds energy in",
        REAR,
        "return -ru.damping_Ns_per_m * rate",
        "return ru.damping_Ns_per_m * rate",
        LINKAGE_TESTS + (T_POWER,),
        (f"{LINK}::test_actuator_path_damper_coupling", T_DAMPER, T_POWER)),
    Mutant(
        "rear-da-dot-dropped", "rear unit",
        "eq (7): the actuator rate term dl/dda da_dot dropped from the damper's stroke rate",
        REAR,
        "rate = lt * theta_dot + kappa * ld * da_dot",
        "rate = lt * theta_dot",
        LINKAGE_TESTS, (f"{LINK}::test_actuator_path_damper_coupling", T_DAMPER)),
    Mutant(
        "rear-path-ignored", "rear unit",
        "the model ignores its actuator path: the damper always sees the actuator's rate",
        SEL,
        "st = rear_suspension(p, q[7], inputs.da_m, qd[7], inputs.da_dot_m_s,\n"
        "                                 self.damper_coupling)",
        "st = rear_suspension(p, q[7], inputs.da_m, qd[7], inputs.da_dot_m_s)",
        (T_DAMPER,), (T_DAMPER,)),
    # ------------------------------------------------------------ compensator
    Mutant(
        "comp-yaw-rate-fed", "compensator",
        "the yaw rate fed to K(s) in the model's z-up axes, not SEL's z-down ones",
        BLENDED,
        'return YAW_RATE_SIGN if name == "yaw_rate" else 1.0',
        "return 1.0",
        COMP_TESTS, (T_YAW,)),
    Mutant(
        "comp-kc-sign", "compensator",
        "K(s) sign: the anti-windup block feeds -kc r through",
        COMPENSATOR,
        "va_t = w + params.kc * yaw_rate",
        "va_t = w - params.kc * yaw_rate",
        COMP_TESTS, (T_EQ8,)),
    Mutant(
        "comp-antiwindup-sign", "compensator",
        "anti-windup: the back-calculation gain kv with the wrong sign (winds up)",
        COMPENSATOR,
        "- params.kv_per_s * (va_t - va)",
        "+ params.kv_per_s * (va_t - va)",
        COMP_TESTS, (T_WINDUP, f"{COMP}::test_property_outputs_stay_within_limits")),
    Mutant(
        "comp-ss-input", "compensator",
        "linear realisation of eq (8): the velocity state's input with the wrong sign",
        COMPENSATOR,
        "B = jnp.stack([jnp.stack([-tz * params.kc]), jnp.stack([params.kc * one])])",
        "B = jnp.stack([jnp.stack([tz * params.kc]), jnp.stack([params.kc * one])])",
        COMP_TESTS,
        (T_EQ8, "tests/test_loop.py::test_k_s_loop_equals_the_paper_written_out")),
    # ------------------------------------------------------------------- trim
    Mutant(
        "trim-roll-not-held", "trim",
        "trim residual solved at the guess's roll: continuation never leaves upright",
        TRIM,
        'y0 = y0.at[model.index("u")].set(speed).at[model.index("roll")].set(roll)',
        'y0 = y0.at[model.index("u")].set(speed)',
        (T_NEWTON,), (T_NEWTON,)),
    # ---------------------------------------------------------- linearisation
    Mutant(
        "lin-input-columns-swapped", "linearisation",
        "input matrix B: the steering and drive torque columns swapped",
        LINEARISE,
        "i.da_dot_m_s), inputs, tuple(u[:4]))",
        "i.da_dot_m_s), inputs, (u[1], u[0], u[2], u[3]))",
        (T_LIN,), (T_LIN,)),
    Mutant(
        "lin-about-zero-inputs", "linearisation",
        "A and B taken about zero inputs (no torques, da = 0) instead of the trim's",
        LINEARISE,
        "argnums=(0, 1))(y[jnp.array(keep)], u0)",
        "argnums=(0, 1))(y[jnp.array(keep)], 0.0 * u0)",
        (T_LIN,), (T_LIN,)),
    # ---------------------------------------------------------- gravity, aero
    Mutant(
        "gravity-sign", "gravity/aero",
        "gravity pointing up in the generalised forces",
        SEL,
        "g = jnp.array([0.0, 0.0, -1.0]) * p.gravity_m_s2",
        "g = jnp.array([0.0, 0.0, 1.0]) * p.gravity_m_s2",
        (T_FREE_ENERGY, T_STATIC), (T_FREE_ENERGY, T_STATIC)),
    Mutant(
        "aero-pitch-moment-sign", "gravity/aero",
        "aerodynamic pitching moment nose-down instead of nose-up",
        SEL,
        "bm.append((0, -qdyn * a.pitch_area_m3 * R0[:, 1]))",
        "bm.append((0, qdyn * a.pitch_area_m3 * R0[:, 1]))",
        (T_AERO,), (T_AERO,)),
    Mutant(
        "aero-force-point", "gravity/aero",
        "drag and lift applied at the main frame's centre of mass p8 instead of p1",
        SEL,
        'p1 = self._frames(q)["main"](_p3(p.points.p1))',
        'p1 = self._frames(q)["main"](_p3(p.points.p8))',
        (T_AERO,), (T_AERO,)),
    # ------------------------------------------------------------- dissipation
    Mutant(
        "damp-lean-sign", "dissipation",
        "rider lean damper with the wrong sign (feeds energy in)",
        SEL,
        "- c * p.lean.damping_Nms_per_rad * qd[6])",
        "+ c * p.lean.damping_Nms_per_rad * qd[6])",
        (T_POWER,), (T_POWER,)),
    Mutant(
        "damp-twist-sign", "dissipation",
        "frame twist damper with the wrong sign",
        SEL,
        "- c * p.twist.damping_Nms_per_rad * qd[9])",
        "+ c * p.twist.damping_Nms_per_rad * qd[9])",
        (T_POWER,), (T_POWER,)),
    Mutant(
        "damp-steering-sign", "dissipation",
        "steering damper with the wrong sign",
        SEL,
        "- c * p.steering_damper.damping_Nms_per_rad * qd[10])",
        "+ c * p.steering_damper.damping_Nms_per_rad * qd[10])",
        (T_POWER,), (T_POWER,)),
    Mutant(
        "damp-fork-factor", "dissipation",
        "fork damping doubled (a factor, not a sign)",
        SEL,
        "- c * p.fork.damping_Ns_per_m * qd[11])",
        "- 2.0 * c * p.fork.damping_Ns_per_m * qd[11])",
        (T_POWER,), (T_POWER,)),
    Mutant(
        "tyre-radial-damping-sign", "dissipation",
        "tyre radial damping with the wrong sign (k rho - c rho_dot)",
        TYRE,
        "return softplus(f, width_N)",
        "return softplus(f - 2.0 * tyre.radial_damping_Ns_per_m * penetration_rate_m_s, "
        "width_N)",
        (T_POWER,), (T_POWER,)),
    Mutant(
        "tyre-penetration-rate-sign", "dissipation",
        "the tyre's penetration rate with the wrong sign: its damper pushes as the tyre "
        "rebounds",
        SEL,
        'pen_rate = dg["penetration"] + slope * speed',
        'pen_rate = -dg["penetration"] + slope * speed',
        (T_POWER,), (T_POWER,)),
    Mutant(
        "rolling-resistance-sign", "dissipation",
        "rolling resistance drives the wheel's spin instead of resisting it",
        SEL,
        'moment = moment - rr * g["axle"]',
        'moment = moment + rr * g["axle"]',
        (T_POWER,), (T_POWER,)),
    Mutant(
        "aero-drag-sign", "dissipation",
        "aerodynamic drag pushes the machine forward",
        SEL,
        "fa = -qdyn * a.drag_area_m2 * fwd",
        "fa = qdyn * a.drag_area_m2 * fwd",
        (T_AERO, T_POWER), (T_AERO, T_POWER)),
    Mutant(
        "drive-reaction-sign", "dissipation",
        "the drive torque's reaction on the main frame with the wrong sign (the couple no "
        "longer internal: it does work at the swing-arm rate)",
        SEL,
        "Q = Q.at[7].add(-inputs.drive_torque_Nm)",
        "Q = Q.at[7].add(inputs.drive_torque_Nm)",
        (T_POWER,), (T_POWER,)),
    Mutant(
        "lag-sign", "dissipation",
        "tyre lateral-force lag runs away from the steady force (lag - steady)",
        SEL,
        'dlag += [(tw["Fy_ss"] - tw["Fy"]) * rate, (tw["Mz_ss"] - tw["Mz"]) * rate]',
        'dlag += [(tw["Fy"] - tw["Fy_ss"]) * rate, (tw["Mz_ss"] - tw["Mz"]) * rate]',
        (T_LAGS,), (T_LAGS,)),
    Mutant(
        "lag-rate-inverted", "dissipation",
        "tyre lag rate sigma / V instead of V / sigma",
        SEL,
        'return tyre_out["vref"] / tyre_out["sigma"]',
        'return tyre_out["sigma"] / tyre_out["vref"]',
        (T_LAGS,), (T_LAGS,)),
    # ------------------------------------------------------------ Nyquist, C1
    Mutant(
        "nyquist-phase-sign", "criteria",
        "C1: the phase needed as pi + angle(residue): the gain of that phase moves the "
        "weave to the right",
        LOCI,
        "np.rad2deg(np.pi - np.angle(residue))",
        "np.rad2deg(np.pi + np.angle(residue))",
        (CRIT,), (T_PHASE,)),
    Mutant(
        "nyquist-left-eigenvector", "criteria",
        "C1: the residue formed with a right eigenvector of A in place of the left one",
        LOCI,
        "ev, W = np.linalg.eig(A.T)  # left eigenvectors of A",
        "ev, W = np.linalg.eig(A)",
        (CRIT,), (T_PHASE,)),
    # ------------------------------------------------------- summary verdicts
    Mutant(
        "criteria-tolerance-row", "criteria",
        "a tolerance row holds within ten times its tolerance",
        SUMMARY,
        'verdict = "holds" if abs(rel) <= tol_rel else "does not hold"',
        'verdict = "holds" if abs(rel) <= 10 * tol_rel else "does not hold"',
        (CRIT,), (T_TOL_ROWS,)),
    Mutant(
        "criteria-range-end-tolerance", "criteria",
        "the frequency-range rows' 5 % per end widened to 6 %",
        SUMMARY,
        "RANGE_TOL = 0.05",
        "RANGE_TOL = 0.06",
        (CRIT,), (T_RANGE_ROWS,)),
    Mutant(
        "criteria-c1-upper-bound", "criteria",
        "C1 holds for any phase above the window's lower end",
        SUMMARY,
        "PHASE_WINDOW_DEG[0] <= ph <= PHASE_WINDOW_DEG[1]),",
        "PHASE_WINDOW_DEG[0] <= ph),",
        (CRIT,), (T_LOCI_CRIT,)),
    Mutant(
        "criteria-c8-stability-dropped", "criteria",
        "C8 holds with an unstable low-speed wobble",
        SUMMARY,
        'lo < 0 and -lo <= WOBBLE_SLIGHT_REL and d["wobble_low_ctl_stable_45"]',
        "lo < 0 and -lo <= WOBBLE_SLIGHT_REL",
        (CRIT,), (T_LOCI_CRIT,)),
    Mutant(
        "criteria-c9-ratio-inverted", "criteria",
        "C9: the decay-time reduction as 1 - t_unc / t_ctl",
        SUMMARY,
        "red = 100 * (1 - tc / tu)",
        "red = 100 * (1 - tu / tc)",
        (CRIT,), (T_FORCED_CRIT,)),
    Mutant(
        "criteria-c10-build-up-dropped", "criteria",
        "C10 no longer asks that da reach its limit within the build-up time",
        SUMMARY,
        "first <= DA_BUILD_UP_S and t_lo <= last <= t_hi),",
        "t_lo <= last <= t_hi),",
        (CRIT,), (T_FORCED_CRIT,)),
    Mutant(
        "criteria-c11-reach-dropped", "criteria",
        "C11 holds for any peak below the limit (the half that does not hold by construction "
        "dropped)",
        SUMMARY,
        '0.99 * a["va_limit_m_s"] <= a["va_peak_m_s"]',
        '0.0 * a["va_limit_m_s"] <= a["va_peak_m_s"]',
        (CRIT,), (T_FORCED_CRIT,)),
    # ------------------------------------------------------------- design protocol
    Mutant(
        "compensator-share-states", "design",
        "the compensator mode's participation share read from the first states (the plant's "
        "lateral velocity and yaw) instead of the compensator's own last states",
        PIPELINE,
        "    return pf[-n_compensator:].sum(axis=0) / pf.sum(axis=0)",
        "    return pf[:n_compensator].sum(axis=0) / pf.sum(axis=0)",
        (T_SHARES,), (T_SHARES,)),
)


# ------------------------------------------------------------------------ machinery
def _die(msg):
    print(f"mutants.py: {msg}", file=sys.stderr)
    sys.exit(2)


def check_mutants(mutants, root=ROOT):
    """Every mutant's ``old`` occurs exactly once in its file and differs from ``new``;
    ids are unique; every declared physics catcher is among its tests (or in a file it
    runs). Stops the script (exit 2) otherwise."""
    ids = [m.id for m in mutants]
    dup = sorted({i for i in ids if ids.count(i) > 1})
    if dup:
        _die(f"duplicate mutant ids {dup}")
    for m in mutants:
        path = root / m.file
        if not path.is_file():
            _die(f"mutant {m.id}: file {m.file} does not exist")
        n = path.read_text().count(m.old)
        if n != 1:
            _die(f"mutant {m.id}: the `old` snippet occurs {n} times in {m.file} (must be "
                 f"exactly once):\n{m.old}")
        if m.old == m.new:
            _die(f"mutant {m.id}: `old` and `new` are the same")
        for p in m.physics:
            if not any(p == t or p.startswith(t + "::") for t in m.tests):
                _die(f"mutant {m.id}: physics catcher {p} is not among its tests")


def repository_files(root=ROOT):
    """Tracked and untracked-but-not-ignored files of the working tree (relative paths)."""
    out = subprocess.run(["git", "ls-files", "-z", "--cached", "--others", "--exclude-standard"],
                         cwd=root, capture_output=True, check=True).stdout
    names = sorted({n for n in out.decode().split("\0") if n})
    return [n for n in names if (root / n).is_file()]


def source_commit(root=ROOT):
    """The commit of the working tree the copies are made from, with "+dirty" when a
    tracked file differs from it or an untracked file would be copied."""
    head = subprocess.run(["git", "rev-parse", "HEAD"], cwd=root, capture_output=True,
                          text=True, check=True).stdout.strip()
    status = subprocess.run(["git", "status", "--porcelain"], cwd=root, capture_output=True,
                            text=True, check=True).stdout.strip()
    return head + ("+dirty" if status else "")


def make_copy(dest, files, root=ROOT):
    for n in files:
        target = dest / n
        target.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(root / n, target)


def apply_mutant(copy, m):
    path = copy / m.file
    text = path.read_text()
    if text.count(m.old) != 1:
        _die(f"mutant {m.id}: snippet not found exactly once in the copy's {m.file}")
    path.write_text(text.replace(m.old, m.new, 1))


def child_env(copy, cache):
    env = dict(os.environ)
    env.pop("PYTHONSAFEPATH", None)
    env["PYTHONPATH"] = str(copy) + (os.pathsep + env["PYTHONPATH"]
                                     if env.get("PYTHONPATH") else "")
    env["MOTOVG_TEST_CACHE_DIR"] = str(cache)
    env.pop("MOTOVG_NO_CACHE", None)
    env.setdefault("JAX_PLATFORMS", "cpu")
    return env


def check_import(copy, env):
    """``import motovg_jax`` in the copy resolves into the copy; stops the script if not."""
    r = subprocess.run([str(PYTHON), "-c", "import motovg_jax; print(motovg_jax.__file__)"],
                       cwd=copy, env=env, capture_output=True, text=True, timeout=300)
    where = r.stdout.strip()
    if r.returncode != 0 or not Path(where).resolve().is_relative_to(copy.resolve()):
        _die(f"the copy's package is not the one imported: got {where!r} "
             f"(stderr: {r.stderr.strip()[-500:]})")
    return where


def run_pytest(copy, env, tests, workers, timeout_s, junit):
    """Run pytest in ``copy``; ``(returncode or None on timeout, wall s, failed node ids,
    errored node ids, number of tests run, tail of the output)``."""
    cmd = [str(PYTHON), "-m", "pytest", "-q", "--no-header", "-p", "no:cacheprovider",
           "-n", str(workers), "-rf", f"--junitxml={junit}", "-m", MARKS, *tests]
    t0 = time.perf_counter()
    proc = subprocess.Popen(cmd, cwd=copy, env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True, start_new_session=True)
    try:
        out, _ = proc.communicate(timeout=timeout_s)
        rc = proc.returncode
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        out, _ = proc.communicate()
        rc = None
    wall = time.perf_counter() - t0
    failed, errored, ran = parse_junit(junit, copy)
    if not failed and not errored:  # a crash before the report: read the summary lines
        failed = sorted({line.split()[1] for line in out.splitlines()
                         if line.startswith(("FAILED ", "ERROR ")) and len(line.split()) > 1})
    return rc, wall, failed, errored, ran, out[-3000:]


def parse_junit(path, root):
    """(failed node ids, errored node ids, number of test cases) from a junit XML report."""
    try:
        tree = ET.parse(path)
    except (OSError, ET.ParseError):
        return [], [], 0
    failed, errored, n = set(), set(), 0
    for case in tree.iter("testcase"):
        n += 1
        tags = {c.tag for c in case}
        if "failure" in tags:
            failed.add(_node_id(case, root))
        elif "error" in tags:
            errored.add(_node_id(case, root))
    return sorted(failed), sorted(errored), n


def _node_id(case, root):
    """pytest node id of a junit test case (classname ``tests.test_file[.Class]``, name
    ``test[params]``; a module that fails to import has an empty classname and the dotted
    module as its name)."""
    classname, name = case.get("classname", ""), case.get("name", "")
    if not classname:
        return name.replace(".", "/") + ".py"
    parts = classname.split(".")
    for k in range(len(parts), 0, -1):
        cand = "/".join(parts[:k]) + ".py"
        if (root / cand).is_file():
            return "::".join([cand, *parts[k:], name])
    return f"{classname}::{name}"


def is_catcher(node, catchers):
    """``node`` (a node id, parameters optional) is one of ``catchers`` or inside one."""
    base = node.split("[", 1)[0]
    return any(base == c or base.startswith(c + "::") for c in catchers)


def status_of(failed, physics_failed, rc, ran_anything=True):
    if physics_failed:
        return "CAUGHT"
    if failed:
        return "NON-PHYSICS"
    if not ran_anything:
        return "SURVIVED (no tests)"
    return "SURVIVED" + (" (timeout)" if rc is None else "")


def print_table(rows, mode):
    print()
    print(f"mutation table ({mode})")
    w = max(len(r["id"]) for r in rows)
    print(f"{'mutant':<{w}}  {'status':<19} {'wall s':>7}  failing tests "
          "(* = declared physics catcher)")
    for r in rows:
        tests = ", ".join(("*" if t in r["physics_failed"] else "") + t.replace("tests/", "")
                          for t in r["failed"]) or "-"
        print(f"{r['id']:<{w}}  {r['status']:<19} {r['wall_s']:7.1f}  {tests}")
    n = len(rows)
    caught = sum(r["status"] == "CAUGHT" for r in rows)
    other = sum(r["status"] == "NON-PHYSICS" for r in rows)
    print(f"\n{caught}/{n} caught by a physics test, {other} by non-physics tests only, "
          f"{n - caught - other} survived")


def markdown_table(record):
    """A recorded run as a Markdown table: mutant, area, what it breaks (file), status, the
    first physics catcher that failed and how many tests failed, its wall time."""
    lines = [f"Run on {record.get('commit', 'an unrecorded commit')}, {record['date']} "
             f"({record['mode']}); wall time {record['wall_s']:.0f} s.", "",
             "| mutant | area | what it breaks (file) | status | first physics catcher "
             "(failed tests in all) | s |", "|---|---|---|---|---|---|"]
    for m in record["mutants"]:
        first = m["physics_failed"][0].replace("tests/", "") if m["physics_failed"] else "–"
        breaks = m["breaks"].replace("|", "\\|")
        lines.append(f"| `{m['id']}` | {m['area']} | {breaks} "
                     f"(`{m['file'].replace('motovg_jax/', '')}`) | {m['status']} | "
                     f"`{first}` ({len(m['failed'])}) | {m['wall_s']:.0f} |")
    n = len(record["mutants"])
    by = {}
    for m in record["mutants"]:
        by[m["status"]] = by.get(m["status"], 0) + 1
    lines += ["", f"{n} mutants: " + ", ".join(f"{v} {k}" for k, v in sorted(by.items()))]
    return "\n".join(lines)


def write_json(path, data):
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    text = json.dumps(data, indent=1, allow_nan=False) + "\n"
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=path.name + ".")
    with os.fdopen(fd, "w") as fh:
        fh.write(text)
    os.chmod(tmp, 0o644)
    os.replace(tmp, path)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--all", action="store_true",
                    help="run the whole fast tier for every mutant (default: its own tests)")
    ap.add_argument("--only", help="comma-separated mutant ids")
    ap.add_argument("--timeout", type=float, default=900.0, help="seconds per mutant")
    ap.add_argument("--json", help="write the table as strict JSON here")
    ap.add_argument("--baseline", action="store_true",
                    help="first run the unmutated copy; it must pass")
    ap.add_argument("--workers", type=int, default=None,
                    help="pytest-xdist workers (default 0, or 2 with --all)")
    ap.add_argument("--list", action="store_true", help="list the mutants and exit")
    ap.add_argument("--markdown", metavar="JSON",
                    help="print a recorded run (--json's file) as docs/mutants.md's table "
                         "and exit")
    ap.add_argument("--keep", action="store_true", help="keep the temporary copies")
    ap.add_argument("--strict", action="store_true",
                    help="exit 1 also when a mutant is caught by non-physics tests only")
    ap.add_argument("--exclude", default="",
                    help="comma-separated test files or node ids to leave out of every "
                         "selection (e.g. to see what the suite caught without them)")
    args = ap.parse_args(argv)
    excluded = tuple(s.strip() for s in args.exclude.split(",") if s.strip())
    if args.markdown:
        print(markdown_table(json.loads(Path(args.markdown).read_text())))
        return 0

    def kept(names):
        return [t for t in names if not any(t == e or t.startswith(e + "::") for e in excluded)]

    mutants = list(MUTANTS)
    if args.only:
        want = [s.strip() for s in args.only.split(",") if s.strip()]
        unknown = sorted(set(want) - {m.id for m in mutants})
        if unknown:
            _die(f"unknown mutant id(s) {unknown}; --list shows them")
        mutants = [m for m in mutants if m.id in want]
    check_mutants(mutants)
    if args.list:
        for m in mutants:
            print(f"{m.id:<28} {m.area:<14} {m.file}\n    {m.breaks}")
        return 0
    if not PYTHON.exists():
        _die(f"no interpreter at {PYTHON}")
    workers = args.workers if args.workers is not None else (2 if args.all else 0)
    mode = ("fast tier (--all)" if args.all else "default: each mutant's relevant tests") + \
        f", -n {workers}"
    if excluded:
        mode += f"; excluded: {', '.join(excluded)}"
    print(f"mutation testing: {len(mutants)} mutant(s); tests: {mode}; markers '{MARKS}'; "
          f"timeout {args.timeout:g} s per mutant")

    work = Path(tempfile.mkdtemp(prefix="motovg-mutants-"))
    cache = work / "cache"
    cache.mkdir(mode=0o700)
    os.chmod(cache, 0o700)
    files = repository_files()
    t_start = time.perf_counter()
    started = datetime.datetime.now(datetime.UTC)
    record = {"date": started.isoformat(timespec="seconds"), "mode": mode,
              "selection": "all" if args.all else "relevant", "workers": workers,
              "markers": MARKS, "timeout_s": args.timeout,
              "command": "python -m pytest -q --no-header -p no:cacheprovider -n "
                         f"{workers} -rf --junitxml=... -m '{MARKS}' <tests>",
              "files_copied": len(files), "python": str(PYTHON), "commit": source_commit()}
    rows = []
    try:
        base = work / "baseline"
        make_copy(base, files)
        env = child_env(base, cache)
        record["import_check"] = "motovg_jax imported from " + os.path.relpath(
            check_import(base, env), base) + " inside the copy (PYTHONPATH=<copy>, " \
            "PYTHONSAFEPATH unset, cwd = the copy)"
        print(record["import_check"])
        if args.baseline:
            tests = [] if args.all else sorted({t for m in mutants for t in kept(m.tests)})
            print(f"baseline: {len(tests) or 'all'} test selection(s) on the unmutated copy",
                  flush=True)
            rc, wall, failed, errored, ran, tail = run_pytest(
                base, env, tests, workers, args.timeout, work / "baseline.xml")
            failed = failed + errored
            record["baseline"] = {"returncode": rc, "wall_s": round(wall, 1),
                                  "tests_run": ran, "failed": failed}
            print(f"baseline: rc {rc}, {ran} tests, {wall:.0f} s", flush=True)
            if rc != 0 or failed:
                print(tail)
                _die(f"the unmutated copy does not pass ({failed or 'rc ' + str(rc)}); "
                     "aborting")
        if not args.keep:
            shutil.rmtree(base)
        for k, m in enumerate(mutants, 1):
            copy = work / m.id
            make_copy(copy, files)
            apply_mutant(copy, m)
            tests = [] if args.all else kept(m.tests)
            physics = kept(m.physics)
            print(f"[{k}/{len(mutants)}] {m.id}: {m.breaks}", flush=True)
            if args.all or tests:
                rc, wall, failures, errors, ran, tail = run_pytest(
                    copy, child_env(copy, cache), tests, workers, args.timeout,
                    work / f"{m.id}.xml")
            else:  # nothing left to run (--exclude): never run the whole suite instead
                rc, wall, failures, errors, ran, tail = 0, 0.0, [], [], 0, ""
            failed = sorted(set(failures) | set(errors))
            physics_failed = [t for t in failed if is_catcher(t, physics)]
            row = {"id": m.id, "area": m.area, "breaks": m.breaks, "file": m.file,
                   "old": m.old, "new": m.new, "tests": ["(the fast tier)"] if args.all else tests,
                   "physics_catchers": physics, "returncode": rc,
                   "timed_out": rc is None, "tests_run": ran, "failed": failed,
                   "errored": errors, "physics_failed": physics_failed,
                   "caught_by_physics": bool(physics_failed),
                   "status": status_of(failed, physics_failed, rc, bool(args.all or tests)),
                   "wall_s": round(wall, 1)}
            rows.append(row)
            print(f"    -> {row['status']}: {len(failed)} failed of {ran} "
                  f"({len(physics_failed)} physics), {wall:.0f} s", flush=True)
            if rc not in (0, 1) and not failed:
                print(tail)
            if not args.keep:
                shutil.rmtree(copy)
    finally:
        if not args.keep:
            shutil.rmtree(work, ignore_errors=True)
        else:
            print(f"copies kept in {work}")
    record["wall_s"] = round(time.perf_counter() - t_start, 1)
    record["mutants"] = rows
    record["summary"] = {s: sum(r["status"].startswith(s) for r in rows)
                         for s in ("CAUGHT", "NON-PHYSICS", "SURVIVED")}
    print_table(rows, mode)
    print(f"wall time {record['wall_s']:.0f} s")
    if args.json:
        write_json(args.json, record)
        print(f"wrote {args.json}")
    survived = any(r["status"].startswith("SURVIVED") for r in rows)
    other = any(r["status"] == "NON-PHYSICS" for r in rows)
    return 1 if survived or (args.strict and other) else 0


if __name__ == "__main__":
    sys.exit(main())
