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
