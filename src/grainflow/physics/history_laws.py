"""Pointwise laws of the history (Basset) force (models.md 2; dissertation ch. 3).

    K_B(d)          = (3/2) d^2 sqrt(pi rho_f mu_f)                       [kg/s^0.5]
    g(n)            = (1/n) sum_(k<=n) k^-1/2  (decay function, eq. 3.26); fit: eq. 3.28a
    t_h / tau_d     = (a/Re + b)^2  (history time, eq. 3.27), tau_d = d^2/nu_f
    K_MA(s)         Mei & Adrian (1992) finite-Re kernel, Dorgan & Loth (2007) form (eq. 3.15)
    K_Basset(s)     = (4 pi s / tau_d)^-1/2

The loop kernels and the models with their state live in ``grainflow.physics.history``.
"""

import math

import numpy as np
from numba import njit

ZETA_HALF = -1.4603545088095868  # zeta(1/2)
_TABLE_SIZE = 4096

#: history-time constants (a, b) of t_h / tau_d = (a/Re + b)^2
HISTORY_TIME_CONSTANTS = {"dorgan-loth": (0.632, 0.087), "matched": (0.629, 0.088)}


def _exact_partial_sums(n_max):
    k = np.arange(1, n_max + 1, dtype=np.float64)
    return np.concatenate(([0.0], np.cumsum(1.0 / np.sqrt(k))))


_PARTIAL_SUMS = _exact_partial_sums(_TABLE_SIZE)


# ---------------------------------------------------------------- pointwise laws

@njit(cache=True)
def basset_constant(diameter, fluid_density, dynamic_viscosity):
    """Basset prefactor ``K_B = (3/2) d^2 sqrt(pi rho_f mu_f)`` [kg s^-1/2] (models.md 2.1).

    ``F_H = K_B int_0^t (dU/dtau) / sqrt(t - tau) dtau`` (Basset 1888).
    """
    return 1.5 * diameter * diameter * math.sqrt(math.pi * fluid_density * dynamic_viscosity)


@njit(cache=True)
def inverse_sqrt_partial_sum(n):
    """``H(n) = sum_(k=1..n) k^-1/2``: exact table for n <= 4096, Euler-Maclaurin above.

    ``H(n) ~ 2 sqrt(n) + zeta(1/2) + n^-1/2 / 2 - n^-3/2 / 24 + (1.875/720) n^-7/2
    - (29.53125/30240) n^-11/2``, relative error below 1e-15 for n > 64 (checked in the tests).
    """
    if n <= 0:
        return 0.0
    if n <= _TABLE_SIZE:
        return _PARTIAL_SUMS[int(n)]
    root = math.sqrt(float(n))
    r = 1.0 / root
    r2 = r * r
    r3 = r2 * r
    r7 = r3 * r3 * r
    return (2.0 * root + ZETA_HALF + 0.5 * r - r3 / 24.0
            + (1.875 / 720.0) * r7 - (29.53125 / 30240.0) * r7 * r2 * r2)


@njit(cache=True)
def decay_function(n):
    """Exact decay function ``g(n) = (1/n) sum_(k=1..n) k^-1/2`` (dissertation eq. 3.26).

    g(1) = 1, g(10) = 0.5021, g(100) = 0.1859, g(1000) = 0.0618; g ~ 2/sqrt(n) for large n.

    Parameters
    ----------
    n : int
        Number of steps in the memory window, >= 1.
    """
    return inverse_sqrt_partial_sum(n) / n


@njit(cache=True)
def decay_function_fit(n):
    """Dissertation's piecewise fit of g(n) (eq. 3.28a, exponents refitted in models.md 2.4).

    ``1.04 n^-0.305`` (n <= 10), ``1.53 n^-0.463`` (10 < n < 2000); the fit is not stated
    beyond n = 2000, where the exact :func:`decay_function` is returned. For regression
    comparison only (errors of a few per cent against the exact g).
    """
    if n <= 10:
        return 1.04 * float(n) ** -0.305
    if n < 2000:
        return 1.53 * float(n) ** -0.463
    return decay_function(n)


@njit(cache=True)
def history_time(reynolds, diameter, kinematic_viscosity, a=0.632, b=0.087):
    """Dorgan & Loth (2007) history time ``t_h = tau_d (a/Re + b)^2`` [s] (eq. 3.27).

    ``tau_d = d^2 / nu_f``; a = 0.632, b = 0.087 (dissertation); t_h = inf for Re <= 0.

    Parameters
    ----------
    reynolds : float
        Particle Reynolds number [-].
    diameter : float
        d [m].
    kinematic_viscosity : float
        nu_f [m^2/s].
    a, b : float
        Constants of eq. 3.27.
    """
    if reynolds <= 0.0:
        return math.inf
    x = a / reynolds + b
    return diameter * diameter / kinematic_viscosity * x * x


@njit(cache=True)
def mei_adrian_basset_ratio(s, tau_d, reynolds, c1=2.0, c2=0.105):
    """Ratio ``R(s) = K(s) / (4 pi s/tau_d)^-1/2`` of the Mei-Adrian to the Basset kernel.

    ``R = {1 + [(pi/f_H^3) Re^3 (s/tau_d)^2]^(1/c1) / (4 pi s/tau_d)^(1/(2 c1))}^-c1``,
    ``f_H = 0.75 + c2 Re``; R -> 1 as s -> 0 or Re -> 0 (Mei & Adrian 1992; eq. 3.15).
    """
    if s <= 0.0 or reynolds <= 0.0:
        return 1.0
    x = s / tau_d
    fh = 0.75 + c2 * reynolds
    tail = (math.pi / fh ** 3 * reynolds ** 3 * x * x) ** (1.0 / c1)
    head = (4.0 * math.pi * x) ** (0.5 / c1)
    return (1.0 + tail / head) ** (-c1)


@njit(cache=True)
def mei_adrian_kernel(s, diameter, kinematic_viscosity, reynolds, c1=2.0, c2=0.105):
    """Mei & Adrian (1992) finite-Re history kernel K(s) [-] (Dorgan & Loth 2007, eq. 3.15).

    ``K(s) = {(4 pi s/tau_d)^(1/(2c1)) + [(pi/f_H^3) Re^3 (s/tau_d)^2]^(1/c1)}^-c1``,
    ``f_H = 0.75 + c2 Re``, ``tau_d = d^2/nu_f``; ``F_H = 3 pi mu_f d int K(t - tau) dU``.
    c1 = 2, c2 = 0.105 (Mei-Adrian) or 2.5, 0.2 (Dorgan-Loth). Tends to the Basset kernel
    (:func:`basset_kernel`) as s -> 0 and decays as s^-2 for s -> inf.

    Parameters
    ----------
    s : float
        Age t - tau [s], > 0.
    diameter, kinematic_viscosity : float
        d [m], nu_f [m^2/s].
    reynolds : float
        Particle Reynolds number [-].
    c1, c2 : float
        Kernel constants.
    """
    tau_d = diameter * diameter / kinematic_viscosity
    return (4.0 * math.pi * s / tau_d) ** -0.5 * mei_adrian_basset_ratio(s, tau_d, reynolds,
                                                                          c1, c2)


@njit(cache=True)
def basset_kernel(s, diameter, kinematic_viscosity):
    """Basset kernel in the Mei-Adrian normalisation ``(4 pi s/tau_d)^-1/2`` [-].

    ``3 pi mu_f d (4 pi s/tau_d)^-1/2 = K_B / sqrt(s)`` (eq. 3.13-3.14).
    """
    return (4.0 * math.pi * s * kinematic_viscosity / (diameter * diameter)) ** -0.5
