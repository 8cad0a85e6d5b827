"""Tyre forces: smooth radial contact law, the MF-MC motorcycle Magic Formula (combined
slip, camber) and a linear slip tyre (for the benchmark bicycle).

Axis/sign conventions (ISO-like, docs/model.md): in the contact frame (e_long forward,
e_lat left, n up) the slip angle is alpha = -atan(v_lat / |V|) and the longitudinal slip
kappa = -v_long_material / |V|, with v the velocity of the wheel's material point at the
contact and V the forward speed of the wheel centre; camber gamma > 0 when the wheel top
leans towards +e_lat. Then a positive slip angle gives a positive (restoring) Fy and a
positive camber gives a positive Fy (camber thrust towards the lean). The aligning moment
returned is about +n (up): Mz = -t Fy + Mzr, which aligns the wheel with its velocity. The
reference sheet writes Mz with the opposite overall sign (a z-down moment); see
docs/model.md.

Kinks of the printed formulas (sgn, |.|) are replaced by smooth forms so that gradients
exist everywhere: sgn(x) ~ x / sqrt(x^2 + eps^2), |x| ~ sqrt(x^2 + eps^2); the combined
equivalent slips alpha_t = sgn(alpha) sqrt(alpha^2 + k^2) enter the aligning moment only
through even functions, so their magnitudes sqrt(alpha^2 + k^2 + eps^2) are used (equal to
the printed values; a smooth sgn there put a derivative spike of height ~k/eps at alpha = 0,
which showed as a one-point glitch of the wobble eigenvalue at 37 m/s, 15 deg).
"""

import jax.numpy as jnp

EPS_SLIP = 1e-6
EPS_ABS = 1e-4


def _sgn(x, eps=EPS_SLIP):
    return x / jnp.sqrt(x * x + eps * eps)


def _abs(x, eps=EPS_ABS):
    return jnp.sqrt(x * x + eps * eps)


def softplus(x, width):
    """Smooth max(x, 0) with transition width ``width`` (same units as x)."""
    return width * jnp.logaddexp(0.0, x / width)


def normal_force(tyre, penetration_m, penetration_rate_m_s, width_N=5.0):
    """Radial contact force (N): k rho + c rho_dot, smoothly clipped at zero (never pulls)."""
    f = tyre.radial_stiffness_N_per_m * penetration_m + tyre.radial_damping_Ns_per_m * (
        penetration_rate_m_s
    )
    return softplus(f, width_N)


def mf_mc(tyre, fz, kappa, alpha, gamma):
    """MF-MC steady-state forces (docs/reference/tyre_mf_mc.md): returns (Fx, Fy, Mz,
    Kya) in N, N, N m, N/rad. ``alpha`` and ``gamma`` in rad, ``kappa`` dimensionless,
    ``fz`` > 0 in N."""
    c = tyre.mf
    fz0 = tyre.nominal_load_N
    r0 = tyre.crown_radius_m
    dfz = (fz - fz0) / fz0
    g2 = gamma * gamma
    # longitudinal, pure slip
    dx = (c["pDx1"] + c["pDx2"] * dfz) * fz
    ex = (c["pEx1"] + c["pEx2"] * dfz + c["pEx3"] * dfz**2) * (1.0 - c["pEx4"] * _sgn(kappa))
    kxk = fz * (c["pKx1"] + c["pKx2"] * dfz) * jnp.exp(c["pKx3"] * dfz)
    bx = kxk / (c["pCx1"] * dx)
    bxk = bx * kappa
    fx0 = dx * jnp.sin(c["pCx1"] * jnp.arctan(bxk - ex * (bxk - jnp.arctan(bxk))))
    # lateral, pure slip with camber
    kya = c["pKy1"] * fz0 * jnp.sin(
        c["pKy2"] * jnp.arctan(fz / ((c["pKy3"] + c["pKy4"] * g2) * fz0))
    ) / (1.0 + c["pKy5"] * g2)
    dy = c["pDy1"] * fz * jnp.exp(c["pDy2"] * dfz) / (1.0 + c["pDy3"] * g2)
    ey = c["pEy1"] + c["pEy2"] * g2 + c["pEy4"] * gamma * _sgn(alpha)
    by = kya / (c["pCy1"] * dy)
    kyg = (c["pKy6"] + c["pKy7"] * dfz) * fz
    bg = kyg / (c["pCy2"] * dy)
    eg = c["pEy5"]
    bya = by * alpha
    bgg = bg * gamma
    fy0 = dy * jnp.sin(
        c["pCy1"] * jnp.arctan(bya - ey * (bya - jnp.arctan(bya)))
        + c["pCy2"] * jnp.arctan(bgg - eg * (bgg - jnp.arctan(bgg)))
    )
    # combined slip (cosine weighting)
    bxa = c["rBx1"] * jnp.cos(jnp.arctan(c["rBx2"] * kappa))
    gxa = jnp.cos(c["rCx1"] * jnp.arctan(bxa * alpha))
    byk = c["rBy1"] * jnp.cos(jnp.arctan(c["rBy2"] * (alpha - c["rBy3"])))
    gyk = jnp.cos(c["rCy1"] * jnp.arctan(byk * kappa))
    fx = gxa * fx0
    fy = gyk * fy0
    # aligning moment
    kya0 = c["pKy1"] * fz0 * jnp.sin(c["pKy2"] * jnp.arctan(fz / (c["pKy3"] * fz0)))
    dy0 = c["pDy1"] * fz * jnp.exp(c["pDy2"] * dfz)
    by0 = kya0 / (c["pCy1"] * dy0)
    b0a = by0 * alpha
    fy00w = gyk * dy0 * jnp.sin(c["pCy1"] * jnp.arctan(b0a - c["pEy1"] * (b0a - jnp.arctan(b0a))))
    shr = (c["qHz3"] + c["qHz4"] * dfz) * gamma
    ag = _abs(gamma)
    bt = (c["qBz1"] + c["qBz2"] * dfz) * (1.0 + c["qBz5"] * ag + c["qBz6"] * g2)
    ct = c["qCz1"]
    dt = fz * (r0 / fz0) * (c["qDz1"] + c["qDz2"] * dfz) * (1.0 + c["qDz3"] * ag + c["qDz4"] * g2)
    et = (c["qEz1"] + c["qEz2"] * dfz) * (
        1.0 + c["qEz5"] * gamma * (2.0 / jnp.pi) * jnp.arctan(bt * ct * alpha)
    )
    br = c["qBz9"] + c["qBz10"] * by0 * c["pCy1"]
    sq = jnp.sqrt(1.0 + alpha * alpha)
    dr = fz * r0 * ((c["qDz8"] + c["qDz9"] * dfz) * gamma
                    + (c["qDz10"] + c["qDz11"] * dfz) * gamma * ag) / sq
    kk = kxk * kappa / kya0
    # The printed equivalent slips carry sgn(alpha), but both enter only through even
    # functions (cos of an odd argument), so only |alpha_t|, |alpha_r| matter: using the
    # magnitudes gives the printed values exactly and no derivative spike at alpha = 0
    # (a smooth sgn of width 1e-6 rad made d Mz / d alpha ~ kappa / 1e-6 there).
    at = jnp.sqrt(alpha * alpha + kk * kk + EPS_SLIP**2)
    ar = jnp.sqrt((alpha + shr) ** 2 + kk * kk + EPS_SLIP**2)
    btat = bt * at
    trail = dt * jnp.cos(ct * jnp.arctan(btat - et * (btat - jnp.arctan(btat)))) / sq
    mz = -trail * fy00w + dr * jnp.cos(jnp.arctan(br * ar))
    return fx, fy, mz, kya


def relaxation_length(tyre, kya, speed):
    """sigma = K_ya (c1 + c2 V + c3 V^2), m."""
    return kya * (tyre.relax_c1 + tyre.relax_c2 * speed + tyre.relax_c3 * speed * speed)


def rolling_resistance_coefficient(tyre, speed):
    return tyre.rolling_c0 + tyre.rolling_c2 * speed * speed
