"""Normal restitution laws for the hard-sphere collision model (models.md 4.3).

Pointwise laws (``@njit``, scalars in, scalars out). Notation: ``V_i`` impact speed, the
normal approach speed at first contact [m/s]; ``V_y`` yield velocity [m/s]; ``E*`` effective
Young's modulus, ``1/E* = (1 - nu_i^2)/E_i + (1 - nu_j^2)/E_j`` (a rigid wall has
``1/E_j = 0``) [Pa]; ``p_y`` limiting contact pressure [Pa]; ``R* = R_i R_j/(R_i + R_j)``
(wall: ``R_i``) [m]; ``m* = m_i m_j/(m_i + m_j)`` (wall: ``m_i``) [kg].

Constant law::

    e = e_0

Thornton (1997) elastic-perfectly-plastic law. Hertzian loading until the central pressure
``p_0 = 2 E* a/(pi R*)`` reaches ``p_y`` (contact radius ``a_y = pi R* p_y/(2 E*)``, overlap
``alpha_y = a_y^2/R*``); then the pressure is capped at ``p_y`` and the force grows linearly,
``F = F_y + pi p_y R* (alpha - alpha_y)``; unloading is Hertzian with an enlarged radius of
curvature. Equating the elastic work up to ``alpha_y`` with the kinetic energy gives::

    V_y = sqrt(pi^5 p_y^5 R*^3 / (30 E*^4 m*))
        = (pi^2/sqrt(40)) sqrt(p_y^5 / (E*^4 rho))     (sphere of density rho on a wall;
                                                        pi^2/sqrt(40) = 1.5605, Thornton's 1.56)

and the ratio of rebound to impact kinetic energy gives (``x = V_y/V_i``)::

    e = 1                                                              for V_i <= V_y
    e = (6 sqrt(3)/5)^(1/2) [1 - x^2/6]^(1/2) {x / [x + 2 sqrt(6/5 - x^2/5)]}^(1/4)
                                                                       for V_i >  V_y

The curve is continuous at ``V_i = V_y`` (e = 1) and decays as ``V_i^(-1/4)`` for
``V_i >> V_y``. Valid for a perfectly plastic contact (no strain hardening, no rate
dependence), quasi-static contact mechanics (impact speed far below the elastic wave speed)
and plastic zones small against the radius (Thornton 1997 compares up to ``V_i ~ 100 V_y``).

``p_y`` is the limiting contact pressure of Thornton's model, not the uniaxial yield stress
``Y``; first yield under a Hertzian contact occurs at ``p_0 = 1.60 Y`` for ``nu = 0.3``
(Johnson 1985, section 6.2), a common estimate ``p_y ~ 1.6 Y`` (Thornton and Ning 1998 use
values of 1.6-3 Y).

References
----------
Thornton, C. (1997). Coefficient of restitution for collinear collisions of
elastic-perfectly plastic spheres. J. Appl. Mech. 64, 383-386.
Johnson, K. L. (1985). Contact Mechanics. Cambridge University Press.
"""

import math

from numba import njit

#: Thornton's 1.56, exactly: pi^2 / sqrt(40)
YIELD_VELOCITY_FACTOR = math.pi**2 / math.sqrt(40.0)


@njit(cache=True)
def constant_restitution(impact_speed, restitution_coefficient):
    """Constant normal restitution: ``e = e_0`` whatever the impact speed.

    Parameters
    ----------
    impact_speed : float
        Normal approach speed [m/s] (unused; kept for a common signature).
    restitution_coefficient : float
        e_0 in [0, 1] [-].

    Returns
    -------
    float
        e [-].
    """
    return restitution_coefficient


@njit(cache=True)
def thornton_yield_velocity(effective_youngs_modulus, yield_pressure, effective_radius,
                            effective_mass):
    """Impact speed at which an elastic-perfectly-plastic contact starts to yield [m/s].

    ``V_y = sqrt(pi^5 p_y^5 R*^3 / (30 E*^4 m*))`` (Thornton 1997, generalised to unequal
    spheres through R* and m*; for a sphere on a wall this is
    ``1.5605 sqrt(p_y^5 / (E*^4 rho))``).

    Parameters
    ----------
    effective_youngs_modulus : float
        E* [Pa], > 0.
    yield_pressure : float
        Limiting contact pressure p_y [Pa], > 0.
    effective_radius : float
        R* [m], > 0.
    effective_mass : float
        m* [kg], > 0.

    Returns
    -------
    float
        V_y [m/s].
    """
    p5 = yield_pressure**5
    r3 = effective_radius**3
    e4 = effective_youngs_modulus**4
    return math.sqrt(math.pi**5 * p5 * r3 / (30.0 * e4 * effective_mass))


@njit(cache=True)
def thornton_restitution(impact_speed, yield_velocity):
    """Thornton (1997) restitution coefficient for an impact speed and a yield velocity.

    ``e = 1`` for ``V_i <= V_y``; above, with ``x = V_y/V_i``,
    ``e = (6 sqrt(3)/5)^(1/2) [1 - x^2/6]^(1/2) {x / [x + 2 sqrt(6/5 - x^2/5)]}^(1/4)``
    (Thornton 1997).

    Parameters
    ----------
    impact_speed : float
        Normal approach speed at first contact V_i [m/s], >= 0.
    yield_velocity : float
        V_y [m/s] from ``thornton_yield_velocity``; <= 0 means "never yields" (e = 1).

    Returns
    -------
    float
        e in (0, 1] [-].
    """
    if yield_velocity <= 0.0 or impact_speed <= yield_velocity:
        return 1.0
    x = yield_velocity / impact_speed
    ratio = x / (x + 2.0 * math.sqrt(1.2 - 0.2 * x * x))
    return math.sqrt(1.2 * math.sqrt(3.0)) * math.sqrt(1.0 - x * x / 6.0) * ratio**0.25


@njit(cache=True)
def thornton_restitution_coefficient(impact_speed, effective_youngs_modulus, yield_pressure,
                                     effective_radius, effective_mass):
    """Thornton restitution from contact properties: ``thornton_restitution(V_i, V_y)``.

    Parameters
    ----------
    impact_speed : float
        V_i [m/s].
    effective_youngs_modulus, yield_pressure, effective_radius, effective_mass : float
        E* [Pa], p_y [Pa], R* [m], m* [kg]; see ``thornton_yield_velocity``.

    Returns
    -------
    float
        e [-].
    """
    v_y = thornton_yield_velocity(effective_youngs_modulus, yield_pressure, effective_radius,
                                  effective_mass)
    return thornton_restitution(impact_speed, v_y)


def sphere_restitution(impact_speed, youngs_modulus, poisson_ratio, yield_pressure, density,
                       radius, wall=False):
    """Thornton restitution of two identical spheres (or one sphere on a rigid wall).

    Identical spheres: ``E* = E/(2(1 - nu^2))``, ``R* = R/2``, ``m* = m/2``; rigid wall:
    ``E* = E/(1 - nu^2)``, ``R* = R``, ``m* = m``, with ``m = (4/3) pi R^3 rho``.

    Parameters
    ----------
    impact_speed : float
        V_i [m/s].
    youngs_modulus : float
        E [Pa].
    poisson_ratio : float
        nu [-].
    yield_pressure : float
        p_y [Pa].
    density : float
        rho [kg/m^3].
    radius : float
        R [m].
    wall : bool
        True for a sphere striking a rigid plane.

    Returns
    -------
    float
        e [-].
    """
    mass = 4.0 / 3.0 * math.pi * radius**3 * density
    e_star = youngs_modulus / (1.0 - poisson_ratio**2)
    if wall:
        return thornton_restitution_coefficient(impact_speed, e_star, yield_pressure, radius, mass)
    return thornton_restitution_coefficient(impact_speed, 0.5 * e_star, yield_pressure,
                                            0.5 * radius, 0.5 * mass)


#: names accepted by ``contact.restitution_model``
RESTITUTION_MODELS = {"constant": 0, "thornton": 1}
