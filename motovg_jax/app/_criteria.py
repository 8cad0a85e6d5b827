"""What ``motovg reproduce`` compares against: the paper's numbers (with where each comes
from) and the controlled-machine criteria C1-C11, fixed before the numbers
(docs/compensator.md, "The actuator path")."""

#: Numbers stated in, or read from, the paper (and where each comes from). Readings from
#: figures are approximate (to the resolution of the printed axes).
PAPER = {
    "l_da0_m": (0.301, "Fig. 4, l at theta = 0.0794, da = 0 (read)"),
    "l_da30_m": (0.2995, "Fig. 4, l at theta = 0.0794, da = +-30 mm (read)"),
    "dl_dtheta_da0": (0.314, "Fig. 4, dl/dtheta at da = 0 (read)"),
    "dl_dtheta_da30": (0.316, "Fig. 4, dl/dtheta at da = +-30 mm (read)"),
    "K_db_27_5": (-14.28, "eq (8) with kc=-5, zeta=0.5, omega=10 at 27.5 rad/s"),
    "K_phase_27_5": (112.74, "eq (8) at 27.5 rad/s (== -247.26 deg)"),
    "K_peak_db": (-6.02, "eq (8): |K(j omega_n)| = |kc|/(2 zeta omega_n), Fig. 7 peak"),
    "free_length_tum_m": (0.3467, "TUM MBSim (SEL-derived) unloaded length; SEL not public"),
    "weave_75": (27.5, "§IV-A: weave 27.5 rad/s at 75 m/s, 15 deg"),
    "wobble_75": (47.9, "§IV-A: wobble 47.9 rad/s at 75 m/s, 15 deg"),
    "phase_needed": (130.0, "§III: phase compensation ~+130 deg at weave"),
    "theta_trim": (0.0794, "Figs 3, 5: swing-arm angle at the 75 m/s, 15 deg trim"),
    "fa_range_N": (500.0, "Fig. 5 axis range +-500 N over theta 0..0.2, |da| <= 30 mm"),
}

FIG6_WINDOW = ((-1.0, 2.0), (-1.0, 1.0))  # C2: (real, imaginary) ranges of Fig. 6
PHASE_WINDOW_DEG = (100.0, 160.0)  # C1
WOBBLE_UNAFFECTED_REL = 0.10  # C4, C6, C8: |d zeta_wobble| / zeta_wobble
WOBBLE_SLIGHT_REL = 0.50  # C8: "slightly destabilised"
LOW_SPEED_M_S = 30.0  # C8: "low speeds"
HIGH_SPEED_M_S = 50.0  # C7: "high speeds"
REDUCTION_WINDOW_PCT = (24.0, 48.0)  # C9
DA_BUILD_UP_S = 0.5  # C10: at the limit by then
DA_LAST_WINDOW_S = (1.5, 2.5)  # C10: last at the limit
