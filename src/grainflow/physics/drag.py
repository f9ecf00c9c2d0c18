"""Single-particle drag laws (pointwise, scalars in and out; models.md 1).

Equations (dissertation eq. 3.3-3.5; Schiller & Naumann 1933; Clift, Grace & Weber 1978)::

    Re     = rho_f |U| d / mu_f                       particle Reynolds number
    C_D    = 24/Re (1 + 0.15 Re^0.687)   Re <= 1000   Schiller-Naumann
           = 0.44                        Re >  1000   Newton regime
    C_D    = 24/Re                                    Stokes
    F_drag = (pi/8) rho_f d^2 C_D |U| U = beta U      beta = 3 pi mu_f d (C_D Re / 24)  [kg/s]

``beta`` is finite as Re -> 0 (it tends to the Stokes value ``3 pi mu_f d``), so drivers
should use :func:`drag_force_coefficient` rather than C_D itself. The Schiller-Naumann
correlation is discontinuous at Re = 1000: the low-Re branch gives C_D = 0.43829 there
against 0.44 above it (a jump of +0.00171, +0.39 %), a property of the published law that is
kept as is.

Kernel-local names: ``re`` Reynolds number, ``cd`` drag coefficient, ``d`` diameter [m],
``rho`` fluid density [kg/m^3], ``mu`` dynamic viscosity [Pa s].
"""

import math
from collections import namedtuple

from numba import njit

from grainflow.registry import family

#: Reynolds number above which Schiller-Naumann switches to the constant Newton value
NEWTON_REYNOLDS = 1000.0
#: Newton-regime drag coefficient of Schiller-Naumann
NEWTON_DRAG_COEFFICIENT = 0.44
#: floor used to keep 24/Re finite at Re = 0 (C_D is then about 2.4e31, large but finite)
_REYNOLDS_FLOOR = 1e-30


@njit(cache=True)
def particle_reynolds_number(slip_speed, diameter, fluid_density, dynamic_viscosity):
    """Particle Reynolds number ``Re = rho_f |U| d / mu_f`` [-].

    Parameters
    ----------
    slip_speed : float
        |u - v| [m/s].
    diameter : float
        d [m].
    fluid_density : float
        rho_f [kg/m^3].
    dynamic_viscosity : float
        mu_f [Pa s].
    """
    return fluid_density * abs(slip_speed) * diameter / dynamic_viscosity


@njit(cache=True)
def schiller_naumann_correction(reynolds):
    """Drag correction ``f = C_D Re / 24`` of Schiller & Naumann (1933) [-].

    ``f = 1 + 0.15 Re^0.687`` for Re <= 1000, ``f = 0.44 Re / 24`` above. Finite (-> 1,
    the Stokes limit) as Re -> 0.

    Parameters
    ----------
    reynolds : float
        Particle Reynolds number, >= 0.
    """
    if reynolds <= NEWTON_REYNOLDS:
        return 1.0 + 0.15 * reynolds ** 0.687
    return NEWTON_DRAG_COEFFICIENT * reynolds / 24.0


@njit(cache=True)
def schiller_naumann_drag_coefficient(reynolds):
    """Schiller-Naumann drag coefficient (dissertation eq. 3.4; Schiller & Naumann 1933).

    ``C_D = 24/Re (1 + 0.15 Re^0.687)`` for Re <= 1000, else ``0.44``. Re is floored at
    1e-30 so Re = 0 returns a large finite value (use :func:`drag_force_coefficient` for
    forces). Valid for a rigid sphere up to Re ~ 2e5 (drag crisis not modelled).

    Parameters
    ----------
    reynolds : float
        Particle Reynolds number [-].

    Returns
    -------
    float
        C_D [-].
    """
    if reynolds > NEWTON_REYNOLDS:
        return NEWTON_DRAG_COEFFICIENT
    re = max(reynolds, _REYNOLDS_FLOOR)
    return 24.0 / re * (1.0 + 0.15 * re ** 0.687)


@njit(cache=True)
def stokes_correction(reynolds):
    """Drag correction ``C_D Re / 24 = 1`` of Stokes drag [-]."""
    return 1.0


@njit(cache=True)
def stokes_drag_coefficient(reynolds):
    """Stokes drag coefficient ``C_D = 24/Re`` (Stokes 1851), valid for Re << 1.

    Re is floored at 1e-30 so Re = 0 returns a large finite value.

    Parameters
    ----------
    reynolds : float
        Particle Reynolds number [-].
    """
    return 24.0 / max(reynolds, _REYNOLDS_FLOOR)


@njit(cache=True)
def drag_force_coefficient(slip_speed, diameter, fluid_density, dynamic_viscosity):
    """Schiller-Naumann drag force coefficient beta [kg/s], ``F_drag = beta U``.

    ``beta = 3 pi mu_f d (C_D Re / 24)`` with C_D of :func:`schiller_naumann_drag_coefficient`;
    equal to ``(pi/8) rho_f d^2 C_D |U|`` and finite (Stokes value) as |U| -> 0.

    Parameters
    ----------
    slip_speed : float
        |u - v| [m/s].
    diameter : float
        d [m].
    fluid_density : float
        rho_f [kg/m^3].
    dynamic_viscosity : float
        mu_f [Pa s].

    Returns
    -------
    float
        beta [kg/s].
    """
    re = particle_reynolds_number(slip_speed, diameter, fluid_density, dynamic_viscosity)
    return 3.0 * math.pi * dynamic_viscosity * diameter * schiller_naumann_correction(re)


@njit(cache=True)
def stokes_drag_force_coefficient(slip_speed, diameter, fluid_density, dynamic_viscosity):
    """Stokes drag force coefficient ``beta = 3 pi mu_f d`` [kg/s] (Stokes 1851), Re << 1.

    Same signature as :func:`drag_force_coefficient`; ``slip_speed`` and ``fluid_density``
    are unused.
    """
    return 3.0 * math.pi * dynamic_viscosity * diameter


#: one registry entry: the C_D(Re) law, the correction C_D Re/24, and beta(|U|, d, rho_f, mu_f)
DragLaw = namedtuple("DragLaw", ["drag_coefficient", "correction", "force_coefficient"])

DRAG_LAWS = family("drag_law")
DRAG_LAWS.register(
    "schiller-naumann",
    DragLaw(schiller_naumann_drag_coefficient, schiller_naumann_correction,
            drag_force_coefficient),
    "C_D = 24/Re (1 + 0.15 Re^0.687), 0.44 above Re = 1000 (Schiller & Naumann 1933)")
DRAG_LAWS.register(
    "stokes",
    DragLaw(stokes_drag_coefficient, stokes_correction, stokes_drag_force_coefficient),
    "C_D = 24/Re, beta = 3 pi mu d (Stokes 1851), Re << 1")
