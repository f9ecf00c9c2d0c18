"""Sediment-transport formulas: pure, vectorised NumPy functions (models.md 5; ch. 4-5).

Notation: d grain diameter [m], s = rho_p / rho_f specific gravity [-], g gravity [m/s^2],
nu kinematic viscosity [m^2/s], u_tau friction velocity [m/s], u_b bulk velocity [m/s],
q_s volumetric sediment flux per unit bed width [m^2/s]. Every function accepts scalars or
arrays (NumPy broadcasting) and returns a float for scalar input, an ndarray otherwise.

Equations::

    Shields parameter       tau* = u_tau^2 / ((s - 1) g d)     (= tau_w / ((rho_p - rho_f) g d))
    Einstein number         q*   = q_s / sqrt((s - 1) g d^3)
    friction factor         C_f  = (u_tau / u_b)^2
    explicit particle Re    R_p  = sqrt((s - 1) g d) d / nu                  (dissertation 4.2:
                                   "explicit particle Reynolds number", Galileo number)
    shear particle Re       Re*  = u_tau d / nu
    Meyer-Peter & Mueller   q* = 8 (tau* - 0.047)^1.5                         (1948, original)
    Wong & Parker (2006)    q* = 3.97 (tau* - 0.0495)^1.5                     (MPM corrected;
                                   the dissertation uses 3.97 with tau*_c = 0.05)
    Engelund & Hansen       q* = 0.05 tau*^2.5 / C_f                          (1967, total load)
    Brownlie (1981)         tau*_c = 0.22 R_p^-0.6 + 0.06 * 10^(-7.7 R_p^-0.6)  (Shields curve fit)
    Dietrich (1982)         W* = R3 10^(R1 + R2),  D* = (s - 1) g d^3 / nu^2 = R_p^2,
                            W* = w_s^3 / ((s - 1) g nu)
    rough-wall log law      u / u_tau = ln(y / k_s) / kappa + B_r   (Nikuradse 1933: kappa
                            0.41, B_r = 8.5), averaged over the flow depth h:
                            U / u_tau = (ln(h / k_s) - 1) / kappa + B_r

References: Meyer-Peter & Mueller (1948), Proc. 2nd IAHR Congress; Wong & Parker (2006), J.
Hydraul. Eng. 132(11); Engelund & Hansen (1967), A monograph on sediment transport in alluvial
streams, Teknisk Forlag; Brownlie (1981), Caltech W. M. Keck Lab. Report KH-R-43A (form as in
Garcia 2008, ASCE Manual 110, eq. 2-59); Dietrich (1982), Water Resour. Res. 18(6), 1615-1626;
Nikuradse (1933), VDI-Forschungsheft 361 (the rough-wall law as in Garcia 2008, ch. 2).
"""

from __future__ import annotations

import numpy as np

#: standard gravity [m/s^2]
GRAVITY = 9.81
#: quartz in water
QUARTZ_SPECIFIC_GRAVITY = 2.65
#: Dietrich's (1982) values for natural sand: Corey shape factor and Powers roundness
NATURAL_SAND_COREY = 0.7
NATURAL_SAND_POWERS = 3.5
#: von Karman constant
KARMAN = 0.41
#: intercept of the fully rough log law u / u_tau = ln(y / k_s) / kappa + B_r (Nikuradse)
ROUGH_WALL_INTERCEPT = 8.5
#: below this D* Dietrich's fit is not used: Stokes' law (Dietrich 1982: "D* < 0.05")
DIETRICH_STOKES_LIMIT = 0.05


def _out(value):
    value = np.asarray(value, dtype=float)
    return float(value) if value.ndim == 0 else value


def _f(x):
    return np.asarray(x, dtype=float)


# ---------------------------------------------------------------------- dimensionless groups
def shields_parameter(friction_velocity, diameter, specific_gravity=QUARTZ_SPECIFIC_GRAVITY,
                      gravity=GRAVITY):
    """Shields parameter (dimensionless bed shear stress) [-].

    ``tau* = u_tau^2 / ((s - 1) g d)``, equal to ``tau_w / ((rho_p - rho_f) g d)`` with
    ``tau_w = rho_f u_tau^2`` (models.md 5).

    Parameters
    ----------
    friction_velocity : float or array_like
        u_tau [m/s].
    diameter : float or array_like
        d [m], > 0.
    specific_gravity : float or array_like
        s = rho_p / rho_f [-], > 1 (default 2.65, quartz in water).
    gravity : float
        g [m/s^2].

    Returns
    -------
    float or ndarray
        tau* [-].
    """
    u = _f(friction_velocity)
    return _out(u * u / ((_f(specific_gravity) - 1.0) * gravity * _f(diameter)))


def friction_velocity_from_shields(shields, diameter, specific_gravity=QUARTZ_SPECIFIC_GRAVITY,
                                   gravity=GRAVITY):
    """Friction velocity of a Shields parameter, ``u_tau = sqrt(tau* (s - 1) g d)`` [m/s]."""
    return _out(np.sqrt(_f(shields) * (_f(specific_gravity) - 1.0) * gravity * _f(diameter)))


def einstein_number(sediment_flux, diameter, specific_gravity=QUARTZ_SPECIFIC_GRAVITY,
                    gravity=GRAVITY):
    """Einstein number (dimensionless bedload flux) [-].

    ``q* = q_s / sqrt((s - 1) g d^3)`` with q_s the volumetric flux per unit bed width
    (models.md 5: q_s = sum(v_x,p V_p) / bed area).

    Parameters
    ----------
    sediment_flux : float or array_like
        q_s [m^2/s].
    diameter : float or array_like
        d [m].
    specific_gravity, gravity : float
        s [-], g [m/s^2].

    Returns
    -------
    float or ndarray
        q* [-].
    """
    return _out(_f(sediment_flux)
                / np.sqrt((_f(specific_gravity) - 1.0) * gravity * _f(diameter) ** 3))


def sediment_flux_from_einstein(einstein, diameter, specific_gravity=QUARTZ_SPECIFIC_GRAVITY,
                                gravity=GRAVITY):
    """Volumetric flux per unit width of an Einstein number, ``q_s = q* sqrt((s-1) g d^3)``
    [m^2/s] (multiply by rho_p for kg/(m s))."""
    return _out(_f(einstein) * np.sqrt((_f(specific_gravity) - 1.0) * gravity
                                       * _f(diameter) ** 3))


def friction_factor(friction_velocity, bulk_velocity):
    """Friction factor ``C_f = (u_tau / u_b)^2`` [-] (models.md 5; dissertation fig. 4.6)."""
    return _out((_f(friction_velocity) / _f(bulk_velocity)) ** 2)


def rough_wall_mean_velocity(friction_velocity, depth, roughness):
    """Depth-averaged velocity of a fully rough log-law flow [m/s]:
    ``U = u_tau ((ln(h / k_s) - 1) / kappa + B_r)`` (the log law ``u / u_tau = ln(y / k_s) /
    kappa + B_r`` averaged over ``0 < y < h``; module docstring) for the flow depth ``h`` [m]
    and Nikuradse's equivalent sand roughness ``k_s`` [m]."""
    ratio = (np.log(_f(depth) / _f(roughness)) - 1.0) / KARMAN + ROUGH_WALL_INTERCEPT
    return _out(_f(friction_velocity) * ratio)


def equivalent_roughness(friction_velocity, mean_velocity, depth):
    """Nikuradse's equivalent sand roughness ``k_s`` [m] that makes a fully rough log-law
    flow of depth ``h`` carry the depth-averaged velocity ``U`` at ``u_tau``: the inverse of
    :func:`rough_wall_mean_velocity`, ``k_s = h exp(-1 - kappa (U / u_tau - B_r))``. A way to
    read a bed's flow resistance (``C_f``) as a length, in grain diameters."""
    exponent = -1.0 - KARMAN * (_f(mean_velocity) / _f(friction_velocity) - ROUGH_WALL_INTERCEPT)
    return _out(_f(depth) * np.exp(exponent))


def explicit_particle_reynolds_number(diameter, kinematic_viscosity,
                                      specific_gravity=QUARTZ_SPECIFIC_GRAVITY, gravity=GRAVITY):
    """Explicit particle Reynolds number (Galileo number, fall parameter) [-].

    ``R_p = sqrt((s - 1) g d) d / nu`` (dissertation section 4.2, fig. 4.3; Garcia 2008): the
    abscissa of the Shields diagram in Brownlie's form; it contains no flow quantity.

    Parameters
    ----------
    diameter : float or array_like
        d [m].
    kinematic_viscosity : float or array_like
        nu [m^2/s].
    specific_gravity, gravity : float
        s [-], g [m/s^2].
    """
    d = _f(diameter)
    return _out(np.sqrt((_f(specific_gravity) - 1.0) * gravity * d) * d
                / _f(kinematic_viscosity))


def shear_particle_reynolds_number(friction_velocity, diameter, kinematic_viscosity):
    """Shear (boundary) particle Reynolds number ``Re* = u_tau d / nu`` [-] (the abscissa of
    Shields' original diagram; Re* = R_p sqrt(tau*))."""
    return _out(_f(friction_velocity) * _f(diameter) / _f(kinematic_viscosity))


def dimensionless_grain_size(diameter, kinematic_viscosity,
                             specific_gravity=QUARTZ_SPECIFIC_GRAVITY, gravity=GRAVITY):
    """Dimensionless grain size of van Rijn (1984), ``D_gr = d ((s - 1) g / nu^2)^(1/3)``
    = R_p^(2/3) [-] (not Dietrich's D*, which is R_p^2)."""
    return _out(_f(diameter) * ((_f(specific_gravity) - 1.0) * gravity
                                / _f(kinematic_viscosity) ** 2) ** (1.0 / 3.0))


# ---------------------------------------------------------------------- transport formulas
def meyer_peter_mueller(shields, coefficient=8.0, critical_shields=0.047):
    """Meyer-Peter & Mueller (1948) bedload, original form [-].

    ``q* = 8 (tau* - 0.047)^1.5`` for tau* > tau*_c, zero below the threshold.

    Parameters
    ----------
    shields : float or array_like
        tau* [-].
    coefficient, critical_shields : float
        Prefactor and threshold tau*_c (8, 0.047 in the original).

    Returns
    -------
    float or ndarray
        Einstein number q* [-].
    """
    excess = np.maximum(_f(shields) - critical_shields, 0.0)
    return _out(coefficient * excess ** 1.5)


def wong_parker(shields, critical_shields=0.0495):
    """Meyer-Peter & Mueller as corrected by Wong & Parker (2006) [-].

    ``q* = 3.97 (tau* - 0.0495)^1.5``, zero below the threshold. The dissertation (section 4.5,
    models.md 5) plots it with tau*_c = 0.05: ``wong_parker(tau, critical_shields=0.05)``.

    Parameters
    ----------
    shields : float or array_like
        tau* [-] (skin-friction Shields number, no form drag: Wong & Parker's point).
    critical_shields : float
        tau*_c (0.0495 Wong & Parker; 0.05 the dissertation).
    """
    return meyer_peter_mueller(shields, 3.97, critical_shields)


def engelund_hansen(shields, friction_factor):
    """Engelund & Hansen (1967) total load [-].

    Form used: ``q* = 0.05 tau*^2.5 / C_f`` (models.md 5; dissertation fig. 4.5), with the
    friction factor ``C_f = (u_tau / u_b)^2``. (Engelund and Hansen write it as
    ``C_f q* = 0.05 tau*^2.5`` with C_f = 2 g S H / U^2 = (u_tau/U)^2 for steady uniform flow:
    the same formula.) No threshold.

    Parameters
    ----------
    shields : float or array_like
        tau* [-].
    friction_factor : float or array_like
        C_f [-], > 0.
    """
    return _out(0.05 * _f(shields) ** 2.5 / _f(friction_factor))


def brownlie_critical_shields(particle_reynolds):
    """Critical Shields parameter of the Shields curve, Brownlie's (1981) fit [-].

    ``tau*_c = 0.22 R_p^-0.6 + 0.06 * 10^(-7.7 R_p^-0.6)`` with the explicit particle Reynolds
    number ``R_p = sqrt((s - 1) g d) d / nu`` (:func:`explicit_particle_reynolds_number`).
    Minimum about 0.032 near R_p = 56; tends to 0.06 for R_p -> inf; grows as 0.22 R_p^-0.6 for
    fine grains. (Parker's variant halves the whole expression; not used here.)

    Parameters
    ----------
    particle_reynolds : float or array_like
        R_p [-], > 0.

    Returns
    -------
    float or ndarray
        tau*_c [-].
    """
    x = _f(particle_reynolds) ** -0.6
    return _out(0.22 * x + 0.06 * 10.0 ** (-7.7 * x))


def brownlie_critical_shields_for_grain(diameter, kinematic_viscosity,
                                        specific_gravity=QUARTZ_SPECIFIC_GRAVITY,
                                        gravity=GRAVITY):
    """Brownlie tau*_c of a grain: :func:`brownlie_critical_shields` at its R_p [-]."""
    return brownlie_critical_shields(explicit_particle_reynolds_number(
        diameter, kinematic_viscosity, specific_gravity, gravity))


# ---------------------------------------------------------------------- settling velocity
def _dietrich_dimensionless_velocity(dstar, corey, powers):
    """W* = w^3 / ((s - 1) g nu) of Dietrich (1982) eqs. 8-10 (fit) / Stokes for D* < 0.05."""
    dstar = _f(dstar)
    safe = np.maximum(dstar, DIETRICH_STOKES_LIMIT)
    x = np.log10(safe)
    r1 = (-3.76715 + 1.92944 * x - 0.09815 * x**2 - 0.00575 * x**3 + 0.00056 * x**4)
    c = 1.0 - corey
    t = np.tanh(x - 4.6)
    r2 = np.log10(1.0 - c / 0.85) - c**2.3 * t + 0.3 * (0.5 - corey) * c**2 * (x - 4.6)
    r3 = (0.65 - corey / 2.83 * t) ** (1.0 + (3.5 - powers) / 2.5)
    fit = r3 * 10.0 ** (r1 + r2)
    # Stokes: w = (s-1) g d^2 / (18 nu)  <=>  W* = D*^2 / 5832; the shape corrections R2, R3
    # (nearly constant there) are carried over so that the curve is continuous in shape
    stokes = dstar**2 / 5832.0 * r3 * 10.0 ** r2
    return np.where(dstar < DIETRICH_STOKES_LIMIT, stokes, fit)


def dietrich_settling_velocity(diameter, kinematic_viscosity,
                               specific_gravity=QUARTZ_SPECIFIC_GRAVITY, gravity=GRAVITY,
                               corey_shape_factor=NATURAL_SAND_COREY,
                               powers_roundness=NATURAL_SAND_POWERS):
    """Settling velocity of a natural grain, Dietrich (1982) [m/s].

    ``D* = (s - 1) g d^3 / nu^2``, ``W* = w_s^3 / ((s - 1) g nu) = R3 10^(R1 + R2)`` with
    (log = log10, CSF Corey shape factor, P Powers roundness)::

        R1 = -3.76715 + 1.92944 log D* - 0.09815 (log D*)^2 - 0.00575 (log D*)^3
             + 0.00056 (log D*)^4                                   (size, spheres)
        R2 = log(1 - (1 - CSF)/0.85) - (1 - CSF)^2.3 tanh(log D* - 4.6)
             + 0.3 (0.5 - CSF)(1 - CSF)^2 (log D* - 4.6)              (shape)
        R3 = [0.65 - CSF/2.83 tanh(log D* - 4.6)]^(1 + (3.5 - P)/2.5) (roundness)

    Spheres: CSF = 1, P = 6 (R2 = 0, R3 = 1). Natural sand: CSF = 0.7, P = 3.5 (defaults).
    For D* < 0.05 (outside the fit) Stokes' law ``W* = D*^2/5832`` times the shape factors
    R3 10^R2 (exactly Stokes for spheres; the shape factor there is our choice).

    Parameters
    ----------
    diameter : float or array_like
        Nominal diameter d [m].
    kinematic_viscosity : float or array_like
        nu [m^2/s].
    specific_gravity, gravity : float
        s [-], g [m/s^2].
    corey_shape_factor : float
        CSF in (0.2, 1] (Dietrich's data range).
    powers_roundness : float
        P in [2, 6].

    Returns
    -------
    float or ndarray
        w_s [m/s].
    """
    if not 0.0 < corey_shape_factor <= 1.0:
        raise ValueError(f"corey_shape_factor = {corey_shape_factor!r}: allowed (0, 1]")
    if not 0.0 <= powers_roundness <= 6.0:
        raise ValueError(f"powers_roundness = {powers_roundness!r}: allowed [0, 6]")
    rg = (_f(specific_gravity) - 1.0) * gravity
    nu = _f(kinematic_viscosity)
    dstar = rg * _f(diameter) ** 3 / nu**2
    wstar = _dietrich_dimensionless_velocity(dstar, corey_shape_factor, powers_roundness)
    return _out(np.cbrt(wstar * rg * nu))


def stokes_settling_velocity(diameter, kinematic_viscosity,
                             specific_gravity=QUARTZ_SPECIFIC_GRAVITY, gravity=GRAVITY):
    """Stokes settling velocity of a sphere ``w = (s - 1) g d^2 / (18 nu)`` [m/s] (Re << 1)."""
    return _out((_f(specific_gravity) - 1.0) * gravity * _f(diameter) ** 2
                / (18.0 * _f(kinematic_viscosity)))


# ---------------------------------------------------------------------- suspension criteria
def bagnold_suspension_shields(particle_reynolds, **dietrich_options):
    """Bagnold (1966) suspension threshold u_tau = w_s as a Shields number [-].

    ``tau*_s = (w_s / sqrt((s - 1) g d))^2`` with w_s from :func:`dietrich_settling_velocity`;
    a function of R_p only (``D* = R_p^2``, ``w_s / sqrt((s-1) g d) = (W* / R_p)^(1/3)``).
    """
    rp = _f(particle_reynolds)
    wstar = _dietrich_dimensionless_velocity(
        rp**2, dietrich_options.get("corey_shape_factor", NATURAL_SAND_COREY),
        dietrich_options.get("powers_roundness", NATURAL_SAND_POWERS))
    return _out((wstar / rp) ** (2.0 / 3.0))


def van_rijn_suspension_shields(particle_reynolds, **dietrich_options):
    """van Rijn (1984) suspension threshold as a Shields number [-].

    ``u_tau,s / w_s = 4 / D_gr`` for 1 < D_gr <= 10, ``0.4`` for D_gr > 10, with
    ``D_gr = R_p^(2/3)``; NaN for D_gr <= 1 (outside the criterion's range).
    """
    rp = _f(particle_reynolds)
    dgr = rp ** (2.0 / 3.0)
    ratio = np.where(dgr > 10.0, 0.4, 4.0 / dgr)
    ratio = np.where(dgr > 1.0, ratio, np.nan)
    return _out(ratio**2 * _f(bagnold_suspension_shields(rp, **dietrich_options)))
