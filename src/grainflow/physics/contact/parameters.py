"""Closed-form relations between contact parameters.

Equations (models.md 4.1; Tsuji et al. 1992; Johnson 1985)::

    alpha   = 2 |ln e| / sqrt(pi^2 + ln^2 e)           (damping factor, eta = alpha sqrt(m* k))
    t_c     = pi / sqrt(k/m* - (eta / 2 m*)^2)          (damped linear collision time)
    m*      = m_i m_j / (m_i + m_j);   walls: m* = m_i
    R*      = R_i R_j / (R_i + R_j);   walls: R* = R_i
    1/E*    = (1 - nu_i^2)/E_i + (1 - nu_j^2)/E_j
    1/G*    = 2 (2 - nu_i)(1 + nu_i)/E_i + 2 (2 - nu_j)(1 + nu_j)/E_j

All quantities in SI units.
"""

import math

from numba import njit


def damping_factor_from_restitution(restitution_coefficient):
    """Dimensionless linear dashpot factor alpha for a restitution coefficient.

    ``eta = alpha * sqrt(m* k)`` gives restitution ``e`` for a linear spring-dashpot
    whose contact ends when the overlap returns to zero.

    Parameters
    ----------
    restitution_coefficient : float
        e in (0, 1]; e = 0 is mapped to critical damping alpha = 2.

    Returns
    -------
    float
        alpha in [0, 2].
    """
    e = float(restitution_coefficient)
    if e <= 0.0:
        return 2.0
    if e >= 1.0:
        return 0.0
    log_e = math.log(e)
    return 2.0 * abs(log_e) / math.sqrt(math.pi**2 + log_e**2)


@njit(cache=True)
def linear_collision_time(stiffness, effective_mass, damping_factor):
    """Damped collision time of a linear spring-dashpot contact [s].

    ``t_c = pi / sqrt(k/m* (1 - alpha^2/4))``; infinite for alpha >= 2 (overdamped).
    """
    omega2 = stiffness / effective_mass * (1.0 - 0.25 * damping_factor * damping_factor)
    if omega2 <= 0.0:
        return math.inf
    return math.pi / math.sqrt(omega2)


def effective_mass(mass_i, mass_j=None):
    """Reduced mass m* [kg]; ``mass_j=None`` is a wall (m* = m_i)."""
    if mass_j is None:
        return mass_i
    return mass_i * mass_j / (mass_i + mass_j)


def effective_youngs_modulus(youngs_i, poisson_i, youngs_j, poisson_j):
    """Hertz effective modulus E* [Pa]; zero when either modulus is unset (<= 0)."""
    if youngs_i <= 0.0 or youngs_j <= 0.0:
        return 0.0
    return 1.0 / ((1.0 - poisson_i**2) / youngs_i + (1.0 - poisson_j**2) / youngs_j)


def effective_shear_modulus(youngs_i, poisson_i, youngs_j, poisson_j):
    """Mindlin effective shear modulus G* [Pa]; zero when either modulus is unset."""
    if youngs_i <= 0.0 or youngs_j <= 0.0:
        return 0.0
    return 1.0 / (
        2.0 * (2.0 - poisson_i) * (1.0 + poisson_i) / youngs_i
        + 2.0 * (2.0 - poisson_j) * (1.0 + poisson_j) / youngs_j
    )


def clipped_restitution(damping_ratio):
    """Restitution of a contact whose normal force is clipped at zero (it ends when the force
    vanishes, before the overlap does), for the damping ratio zeta.

    Linear spring-dashpot, zeta = alpha/2 = eta / (2 sqrt(m* k)) (Schwager & Poeschel 2007,
    Granular Matter 9, 465), with omega = sqrt(1 - zeta^2) in units of sqrt(k/m*)::

        zeta < 1:  e = exp(-(zeta/omega) (pi - atan2(2 zeta omega, omega^2 - zeta^2)))
        zeta = 1:  e = exp(-2)
        zeta > 1:  r = -zeta +- s, s = sqrt(zeta^2 - 1), T = ln(r_2/r_1)/s,
                   e = (r_2 exp(r_2 T) - r_1 exp(r_1 T)) / (2 s)

    The same function of beta = zeta is exact for Hertz with the Tsuji dashpot
    ``2 sqrt(5/6) beta sqrt(S_n m*)``: in the phase plane (u = delta^(5/4), approach velocity
    p) its trajectory is the linear oscillator's with zeta = beta, up to the scales of u and
    p, and the force vanishes on the image of the linear law's zero-force line (the same map
    gives Tsuji's beta(e) for the unclipped law). e tends to 1/(4 zeta^2) for large zeta.
    """
    z = float(damping_ratio)
    if z <= 0.0:
        return 1.0
    if z < 1.0:
        w = math.sqrt(1.0 - z * z)
        return math.exp(-z / w * (math.pi - math.atan2(2.0 * z * w, w * w - z * z)))
    if z == 1.0:
        return math.exp(-2.0)
    s = math.sqrt(z * z - 1.0)
    r1, r2 = -z + s, -z - s
    t = math.log(r2 / r1) / s
    return (r2 * math.exp(r2 * t) - r1 * math.exp(r1 * t)) / (2.0 * s)


def damping_ratio_for_clipped_restitution(restitution_coefficient):
    """zeta that gives the restitution e with the normal force clipped at zero (the inverse of
    ``clipped_restitution``, by bisection to round-off; once per material pair at set-up):
    the linear law takes alpha = 2 zeta, Hertz-Tsuji beta = zeta. Larger than alpha(e)/2 of
    the unclipped law (for e = 0.1: zeta = 1.243, an overdamped oscillator, against 0.591);
    e <= 0 cannot be reached (zeta -> infinity) and raises ValueError."""
    e = float(restitution_coefficient)
    if e >= 1.0:
        return 0.0
    if not e > 0.0:
        raise ValueError(f"restitution_coefficient = {e}: a clipped normal force needs e > 0")
    lo, hi = 0.0, max(1.0, 1.0 / math.sqrt(e))  # clipped_restitution(hi) < e/4 < e
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if mid <= lo or mid >= hi:
            break
        if clipped_restitution(mid) > e:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)
