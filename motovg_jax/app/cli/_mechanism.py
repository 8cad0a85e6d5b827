"""The rear linkage and the compensator on their own (eqs 1-9): ``linkage``, ``compensator``."""



import numpy as np

from ._common import actuator_path_from_args, add_model_options, emit, params_from_args


def cmd_linkage(args):
    from ..._limits import check_finite
    from ...forces import damper_coupling_of, rear_suspension
    from ...geometry import linkage_closure_residual, swingarm_angle_nominal
    from ...params import parse_assignments

    for name in ("theta", "da", "theta_dot", "da_dot"):
        check_finite("--" + name.replace("_", "-"), getattr(args, name))
    path = actuator_path_from_args(args)
    params, src = params_from_args(args)
    st = rear_suspension(params, args.theta, args.da, args.theta_dot, args.da_dot,
                         damper_coupling_of(path))
    out = {
        "actuator_path": path,
        "theta_rad": args.theta,
        "da_m": args.da,
        "theta_dot_rad_s": args.theta_dot,
        "da_dot_m_s": args.da_dot,
        "l0_m": float(st.l0_m),
        "l_m": float(st.l_m),
        "dl0_dtheta_m_per_rad": float(st.dl0_dtheta_m_per_rad),
        "dl_dtheta_m_per_rad": float(st.dl_dtheta_m_per_rad),
        "dl_dda": float(st.dl_dda),
        "spring_force_N": float(st.spring_force_N),
        "damper_force_N": float(st.damper_force_N),
        "damper_rate_m_s": float(st.damper_rate_m_s),
        "actuator_force_N": float(st.actuator_force_N),
        "moment_Nm": float(st.moment_Nm),
        "actuator_power_W": float(st.actuator_power_W),
        "free_length_m": float(params.rear_unit.free_length_m),
        "parameters": src,
        "parameter_overrides": dict(parse_assignments(args.set)),
        "theta_nominal_rad": float(swingarm_angle_nominal(params)),
        "closure_residual_m": float(linkage_closure_residual(params, args.theta)),
    }
    text = "\n".join(f"{k:24s} {v}" for k, v in out.items())
    emit(args, out, text)


def cmd_compensator(args):
    import jax.numpy as jnp

    from ..._limits import (
        DA0_MAX_M,
        FREQ_MAX_RAD_S,
        OMEGA_MAX_RAD_S,
        ZETA_MAX,
        check_finite,
        check_range,
    )
    from ...analysis import compensator_bode, frequency_response
    from ...control import CompensatorParams, compensator_frequency_response, linearise_compensator

    for f in args.freq:
        check_range("--freq", f, 0, FREQ_MAX_RAD_S, "rad/s", lo_open=True)
    check_finite("--kc", args.kc, "m/rad")
    check_range("--zeta", args.zeta, 0, ZETA_MAX, lo_open=True)
    check_range("--omega", args.omega, 0, OMEGA_MAX_RAD_S, "rad/s", lo_open=True)
    check_range("--da0", args.da0, -DA0_MAX_M, DA0_MAX_M, "m", lo_open=True, hi_open=True)
    comp = CompensatorParams(kc=args.kc, zeta=args.zeta, omega_rad_s=args.omega, da0_m=args.da0)
    w = jnp.asarray(args.freq, dtype=jnp.float64)
    k = compensator_frequency_response(comp, w)
    mag_db, ph_unwrapped = compensator_bode(comp, w)
    A, B, C, D = linearise_compensator(comp, 0.0)
    g = frequency_response(A, B, C, D, w)[:, 0, 0]
    g, kk = np.asarray(g), np.asarray(k)
    with np.errstate(divide="ignore", invalid="ignore"):  # K = 0 at kc = 0: absolute
        rel = np.where(np.abs(kk) > 0, np.abs(g / kk - 1.0), np.abs(g - kk))
    pts = []
    for i, wi in enumerate(args.freq):
        pts.append({
            "freq_rad_s": wi,
            "magnitude": float(jnp.abs(k[i])),
            "magnitude_db": float(mag_db[i]),
            "phase_deg": float(jnp.mod(jnp.rad2deg(jnp.angle(k[i])), 360.0)),
            "phase_deg_unwrapped": float(ph_unwrapped[i]),
            "real": float(k[i].real),
            "imag": float(k[i].imag),
            "antiwindup_block_small_signal_rel_dev": float(rel[i]),
        })  # fmt: skip
    out = {"kc_m_per_rad": args.kc, "zeta": args.zeta, "omega_rad_s": args.omega,
           "da0_m": args.da0, "units": "K in m per (rad/s) of yaw rate",
           **({"points": pts} if len(pts) > 1 else pts[0])}
    text = "\n".join(
        f"omega {p['freq_rad_s']:g} rad/s: |K| = {p['magnitude']:.6g} ({p['magnitude_db']:.3f}"
        f" dB), phase {p['phase_deg']:.2f} deg (unwrapped {p['phase_deg_unwrapped']:.2f})"
        for p in pts
    )
    emit(args, out, text)


def add_parsers(sub):
    p = sub.add_parser("linkage", help="rear linkage and variable-geometry unit (eqs 1-7)")
    p.add_argument("--theta", type=float, required=True, help="swing-arm angle, rad")
    p.add_argument("--da", type=float, default=0.0, help="actuator displacement, m")
    p.add_argument("--theta-dot", type=float, default=0.0, help="swing-arm rate, rad/s")
    p.add_argument("--da-dot", type=float, default=0.0, help="actuator rate, m/s")
    add_model_options(p, speed=False, da0=False, design=False)
    p.set_defaults(fn=cmd_linkage)
    p = sub.add_parser("compensator", help="frequency response of K(s) (eq 8)")
    p.add_argument("--freq", type=float, nargs="+", required=True, help="rad/s")
    p.add_argument("--kc", type=float, default=-5.0, help="gain, m/rad")
    p.add_argument("--zeta", type=float, default=0.5)
    p.add_argument("--omega", type=float, default=10.0, help="rad/s")
    p.add_argument("--da0", type=float, default=0.015, help="offset, m")
    p.add_argument("--json", action="store_true")
    p.set_defaults(fn=cmd_compensator)

