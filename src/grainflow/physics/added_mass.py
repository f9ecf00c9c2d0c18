"""Added-mass and fluid-stress (undisturbed flow) forces, pointwise (models.md 1).

Equations (dissertation eq. 3.6-3.11; Maxey & Riley 1983; Crowe et al. 2012, ch. 4)::

    F_am = c_m m_f (Du/Dt - dv/dt),   c_m = 1/2 (sphere),  m_f = rho_f V_p = rho_f pi d^3 / 6
    F_fs = m_f Du/Dt                  (pressure + viscous stress of the undisturbed flow,
                                       buoyancy folded into the submerged weight)

The added mass must be treated implicitly, or light particles (rho_p/rho_f < ~1) go unstable:
the ``- c_m m_f dv/dt`` part moves to the left side of the equation of motion, giving

    (m_p + c_m m_f) dv/dt = ... + c_m m_f Du/Dt

:func:`effective_mass` is the left-side mass; :func:`added_mass_explicit_force` the part that
stays on the right. All functions act on one vector component (call them per component).
"""

import math

from numba import njit

#: added-mass coefficient of a sphere (potential flow; Auton, Hunt & Prud'homme 1988)
ADDED_MASS_COEFFICIENT = 0.5


@njit(cache=True)
def displaced_fluid_mass(diameter, fluid_density):
    """Mass of the fluid displaced by a sphere ``m_f = rho_f pi d^3 / 6`` [kg].

    Parameters
    ----------
    diameter : float
        d [m].
    fluid_density : float
        rho_f [kg/m^3].
    """
    return fluid_density * math.pi * diameter ** 3 / 6.0


@njit(cache=True)
def effective_mass(particle_mass, fluid_mass, added_mass_coefficient=ADDED_MASS_COEFFICIENT):
    """Implicit-added-mass effective inertia ``m_p + c_m m_f`` [kg] (dissertation eq. 3.6).

    Parameters
    ----------
    particle_mass : float
        m_p [kg].
    fluid_mass : float
        m_f = rho_f V_p [kg].
    added_mass_coefficient : float
        c_m [-], 0.5 for a sphere.
    """
    return particle_mass + added_mass_coefficient * fluid_mass


@njit(cache=True)
def added_mass_explicit_force(fluid_mass, fluid_acceleration,
                              added_mass_coefficient=ADDED_MASS_COEFFICIENT):
    """Right-side (explicit) part of the added-mass force ``c_m m_f Du/Dt`` [N].

    Used together with :func:`effective_mass` on the left side.

    Parameters
    ----------
    fluid_mass : float
        m_f [kg].
    fluid_acceleration : float
        One component of Du/Dt at the particle [m/s^2].
    added_mass_coefficient : float
        c_m [-].
    """
    return added_mass_coefficient * fluid_mass * fluid_acceleration


@njit(cache=True)
def added_mass_force(fluid_mass, fluid_acceleration, particle_acceleration,
                     added_mass_coefficient=ADDED_MASS_COEFFICIENT):
    """Full added-mass force ``c_m m_f (Du/Dt - dv/dt)`` [N] (for diagnostics only).

    Evaluating this explicitly inside a time step is unstable for light particles; integrate
    with :func:`effective_mass` and :func:`added_mass_explicit_force` instead.

    Parameters
    ----------
    fluid_mass : float
        m_f [kg].
    fluid_acceleration, particle_acceleration : float
        One component of Du/Dt and dv/dt [m/s^2].
    added_mass_coefficient : float
        c_m [-].
    """
    return added_mass_coefficient * fluid_mass * (fluid_acceleration - particle_acceleration)


@njit(cache=True)
def fluid_stress_force(fluid_mass, fluid_acceleration):
    """Undisturbed-flow (fluid stress) force ``m_f Du/Dt`` [N] (dissertation eq. 3.7-3.11).

    Buoyancy (the hydrostatic part) is folded into the submerged weight; in a coupled run the
    equivalent form is ``-V_p grad p (+ V_p div tau)``.

    Parameters
    ----------
    fluid_mass : float
        m_f [kg].
    fluid_acceleration : float
        One component of Du/Dt at the particle [m/s^2].
    """
    return fluid_mass * fluid_acceleration
