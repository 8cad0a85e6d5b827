"""Calibrate the rear-unit free length against the full steady-cornering trim .

Protocol: the free length (SEL value not public) is the only fitted parameter; target the
paper's swing-arm angle theta = 0.0794 rad at the trim at 75 m/s, 15 deg roll, da = 15 mm
(Newton on the free length with d theta / d L from the trim's implicit-function derivative,
jax.grad through optimistix). Starting point: the static planar calibration. Every other
paper number is held out. Writes motovg_jax/params/data/gsxr1000_calibrated.toml with
``--write`` (otherwise prints the result only).

Usage: python studies/calibrate_free_length.py [--write]
"""

import argparse
from datetime import date

import jax

jax.config.update("jax_enable_x64", True)

from motovg_jax import default_parameters  # noqa: E402
from motovg_jax.analysis import calibrate_free_length_trim, calibrate_rear_free_length  # noqa: E402
from motovg_jax.app.io import dumps, write_text  # noqa: E402
from motovg_jax.models import SELModel  # noqa: E402
from motovg_jax.params import calibration_file  # noqa: E402

TEMPLATE = """# Calibrated values (kept apart from the measured/estimated set gsxr1000.toml).
# Written by studies/calibrate_free_length.py on {today}; rerun it to regenerate.

[calibrated."rear_unit.free_length"]
value = {value!r}
unit = "m"
protocol = "Newton on the free length only, d theta/dL from the trim's implicit derivative"
fitted_to = "theta = 0.0794 rad at the full trim, 75 m/s, 15 deg roll, da = 15 mm (paper Figs 3, 5)"
held_out = "every other paper number (weave, wobble, Nyquist, phase needed, Figs 9-13)"
start = "static planar calibration {static!r} m; TUM unloaded length 0.3467 m"
theta_at_trim_rad = {theta!r}
dtheta_dfree_length_rad_per_m = {slope!r}
trim_residual = {res!r}
"""

if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--write", action="store_true")
    args = ap.parse_args()
    static, sinfo = calibrate_rear_free_length(default_parameters())
    model, info = calibrate_free_length_trim(SELModel(static))
    info["static_free_length_m"] = sinfo["free_length_m"]
    print(dumps({k: v for k, v in info.items() if k != "newton_history"}, indent=1))
    if args.write:
        write_text(calibration_file(), TEMPLATE.format(
            today=date.today().isoformat(), value=info["free_length_m"],
            static=sinfo["free_length_m"], theta=info["theta_rad"],
            slope=info["dtheta_dfree_length_rad_per_m"], res=info["trim_residual"]))
        print(f"wrote {calibration_file()}")
