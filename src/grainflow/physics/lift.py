"""Shear (Saffman-Mei) and rotational (Magnus, Rubinow-Keller) lift, pointwise (models.md 1).

Equations::

    Saffman-Mei (Saffman 1965, corrigendum 1968; Mei 1992; Crowe et al. 2012 eq. 4.121):
        F_LS  = 1.61 d^2 sqrt(mu_f rho_f) |w|^-1/2 f(Re, Re_s) (U x w),   w = curl u
        Re_s  = rho_f |w| d^2 / mu_f,   beta = Re_s / (2 Re)
        f     = (1 - 0.3314 beta^1/2) exp(-Re/10) + 0.3314 beta^1/2     Re <= 40
              = 0.0524 (beta Re)^1/2                                    Re >  40
    Magnus (Rubinow & Keller 1961, Re << 1):
        F_LR  = (pi/8) rho_f d^3 (U x Omega),   Omega = w_p - curl(u)/2  (relative rotation)

with the slip ``U = u - v``. For a particle lagging a shear flow (U along +x, du_x/dy > 0,
so w_z < 0) the Saffman force points to the faster fluid (+y); a sphere spinning about +z and
moving along +x through still fluid is lifted to +y. Mei's fit is stated for
0.1 <= Re <= 100 and 0.005 < beta < 0.4. Both are options (not in the seed's runs).

Vector laws take and return components (scalars only, no allocation). ``w`` vorticity [1/s],
``om`` relative rotation [rad/s].
"""

import math

from numba import njit

from grainflow.physics.drag import particle_reynolds_number
from grainflow.registry import choices

#: the lift options of a coupled or particles-in-fluid case (``coupling.lift``, ``forces.lift``)
LIFT_MODELS = choices("lift_model", {
    "none": "no lift force",
    "saffman-mei": "shear lift, Saffman (1965) with Mei's (1992) finite-Re correction",
    "magnus": "rotational lift, Rubinow & Keller (1961)",
    "saffman-mei+magnus": "both"})


@njit(cache=True)
def saffman_mei_correction(reynolds, shear_reynolds):
    """Mei (1992) finite-Re correction f of the Saffman lift [-].

    ``f = (1 - 0.3314 sqrt(beta)) exp(-Re/10) + 0.3314 sqrt(beta)`` (Re <= 40),
    ``f = 0.0524 sqrt(beta Re)`` (Re > 40), ``beta = Re_s / (2 Re)``; f = 1 at Re = 0
    (Saffman's limit).

    Parameters
    ----------
    reynolds : float
        Particle Reynolds number rho_f |U| d / mu_f [-].
    shear_reynolds : float
        Shear Reynolds number rho_f |w| d^2 / mu_f [-].
    """
    if reynolds <= 0.0:
        return 1.0
    beta = 0.5 * shear_reynolds / reynolds
    if reynolds <= 40.0:
        # written as e + c sqrt(beta)(1 - e), e = exp(-Re/10): the same formula, -> 1 at Re -> 0
        e = math.exp(-0.1 * reynolds)
        return e + 0.3314 * math.sqrt(beta) * (1.0 - e)
    return 0.0524 * math.sqrt(beta * reynolds)


@njit(cache=True)
def saffman_mei_lift(ux, uy, uz, wx, wy, wz, diameter, fluid_density, dynamic_viscosity):
    """Saffman shear lift with Mei's correction [N] (Saffman 1965; Mei 1992).

    ``F = 1.61 d^2 sqrt(mu_f rho_f) |w|^-1/2 f (U x w)``.

    Parameters
    ----------
    ux, uy, uz : float
        Slip U = u - v [m/s].
    wx, wy, wz : float
        Fluid vorticity curl(u) at the particle [1/s].
    diameter, fluid_density, dynamic_viscosity : float
        d [m], rho_f [kg/m^3], mu_f [Pa s].

    Returns
    -------
    tuple of float
        (Fx, Fy, Fz) [N]; zero without vorticity.
    """
    wmag = math.sqrt(wx * wx + wy * wy + wz * wz)
    if wmag == 0.0:
        return 0.0, 0.0, 0.0
    slip = math.sqrt(ux * ux + uy * uy + uz * uz)
    re = particle_reynolds_number(slip, diameter, fluid_density, dynamic_viscosity)
    re_s = fluid_density * wmag * diameter * diameter / dynamic_viscosity
    c = (1.61 * diameter * diameter * math.sqrt(dynamic_viscosity * fluid_density)
         / math.sqrt(wmag) * saffman_mei_correction(re, re_s))
    return (c * (uy * wz - uz * wy), c * (uz * wx - ux * wz), c * (ux * wy - uy * wx))


@njit(cache=True)
def rubinow_keller_lift(ux, uy, uz, omx, omy, omz, diameter, fluid_density):
    """Magnus lift of a spinning sphere [N] (Rubinow & Keller 1961), Re << 1.

    ``F = (pi/8) rho_f d^3 (U x Omega)`` with U = u - v and the relative rotation
    ``Omega = w_p - curl(u)/2``.

    Parameters
    ----------
    ux, uy, uz : float
        Slip U = u - v [m/s].
    omx, omy, omz : float
        Relative rotation Omega [rad/s].
    diameter, fluid_density : float
        d [m], rho_f [kg/m^3].

    Returns
    -------
    tuple of float
        (Fx, Fy, Fz) [N].
    """
    c = 0.125 * math.pi * fluid_density * diameter ** 3
    return (c * (uy * omz - uz * omy), c * (uz * omx - ux * omz), c * (ux * omy - uy * omx))
