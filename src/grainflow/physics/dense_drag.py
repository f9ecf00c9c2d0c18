"""Dense-suspension drag laws: the interphase momentum-exchange coefficient beta (models.md 3.1).

Every law returns the coefficient in two forms:

* ``beta`` [kg/(m^3 s)], the **model-A (MFiX) exchange coefficient**: the drag force per
  unit mixture volume is ``beta (u - v)``;
* ``beta_p = beta / eps_s`` [kg/(m^3 s)], the **per-particle-volume coefficient**: the drag on
  one particle of volume V_p is ``F = beta_p V_p (u - v)`` (model A). It stays finite as
  eps_s -> 0, so kernels use it (``*_particle_coefficient`` and ``DenseDragLaw.pointwise``).

Convention (checked against the Ergun pressure drop in tests/unit/test_dense_drag.py)::

    model A:  F_p = beta/eps_s V_p (u - v)          fluid:  -eps_f grad p ... - sum F_p / V
              (the particle also feels -V_p grad p)
    model B:  F_p = beta/(eps_s eps_f) V_p (u - v)  fluid:  -grad p ... - sum F_p / V
              (beta_B = beta_A / eps_f, Gidaspow 1994; this is the seed's eq. 2.3 form
              f = beta V_p (u - v) / (eps (1 - eps)); the drag then carries the buoyancy)

so ``models.md`` 3.1's ``beta'`` (its Ergun term is 150 (1-eps) mu/(eps d^2) + 1.75 rho|U|/d)
is ``beta_p`` here. :func:`particle_drag_force` applies either model.

Slip Reynolds numbers (notation of models.md): ``Re = eps_f rho_f d |u - v| / mu_f`` for
Wen-Yu, Gidaspow, Di Felice and BVK (superficial slip); ``Re_s = rho_f d |u - v| / mu_f`` for
Syamlal-O'Brien (its own definition). Laws (eps = eps_f, phi = eps_s = 1 - eps_f)::

    ergun        beta = 150 phi^2 mu/(eps d^2) + 1.75 phi rho |U| / d
    wen-yu       beta = 0.75 C_D phi eps rho |U| eps^-2.65 / d,
                 C_D = 24/Re (1 + 0.15 Re^0.687) (Re <= 1000), 0.44 (Re > 1000)
    gidaspow     ergun for eps < 0.8, wen-yu for eps >= 0.8 (discontinuous at 0.8)
    gidaspow-blend (Huilin-Gidaspow, the dissertation's)
                 psi = arctan(150 * 1.75 (eps - 0.8)) / pi + 0.5
                 beta = (1 - psi) beta_ergun + psi beta_wen-yu
    di-felice    F_p = (pi/8) C_D rho d^2 eps^2 |U| U eps^-chi, i.e.
                 beta = 0.75 C_D phi eps^2 rho |U| eps^-chi / d,
                 C_D = (0.63 + 4.8 Re^-1/2)^2 (Dallavalle),
                 chi = 3.7 - 0.65 exp(-(1.5 - log10 Re)^2 / 2)
    beetstra     (Beetstra, van der Hoef & Kuipers 2007; "bvk")
                 F = 10 phi/eps^2 + eps^2 (1 + 1.5 phi^1/2)
                     + 0.413 Re/(24 eps^2) (1/eps + 3 eps phi + 8.4 Re^-0.343)
                       / (1 + 10^(3 phi) Re^-(1 + 4 phi)/2)
                 beta = 18 mu eps phi F / d^2     (F = F_d / (3 pi mu d eps |U|))
    syamlal-obrien (Syamlal & O'Brien 1987, MFiX defaults C1 = 0.8, D1 = 2.65)
                 A = eps^4.14, B = 0.8 eps^1.28 (eps <= 0.85) or eps^2.65 (eps > 0.85)
                 V_r = (A - 0.06 Re_s + sqrt((0.06 Re_s)^2 + 0.12 Re_s (2B - A) + A^2)) / 2
                 C_D = (0.63 + 4.8 sqrt(V_r / Re_s))^2
                 beta = 0.75 phi eps rho |U| C_D / (V_r^2 d)

Limits (tested): as eps -> 1 the per-particle force of wen-yu (and gidaspow-blend) becomes the
single-sphere Schiller-Naumann drag (pi/8) C_D rho d^2 |U| U; di-felice and syamlal-obrien
become the single-sphere Dallavalle drag (not Schiller-Naumann: 4 % below Stokes at Re -> 0,
up to 13 % above Schiller-Naumann at Re ~ 100); beetstra becomes Stokes drag 3 pi mu d U at
Re -> 0. Ergun has no dilute limit (valid for eps_f <~ 0.8).

References: Ergun (1952) Chem. Eng. Prog. 48; Wen & Yu (1966) Chem. Eng. Prog. Symp. Ser. 62;
Gidaspow (1994) Multiphase Flow and Fluidization; Huilin & Gidaspow (2003) Chem. Eng. Sci. 58;
Di Felice (1994) Int. J. Multiphase Flow 20; Beetstra, van der Hoef & Kuipers (2007) AIChE J.
53; Syamlal & O'Brien (1987) AIChE Symp. Ser. 85 / MFiX theory guide (2012).

Kernel-local names: ``eps`` fluid fraction [-], ``phi`` solids fraction [-], ``w`` slip speed
|u - v| [m/s], ``d`` diameter [m], ``rho`` fluid density [kg/m^3], ``mu`` dynamic viscosity
[Pa s], ``re`` Reynolds number [-].
"""

import math
from collections import namedtuple

import numpy as np
from numba import njit

from grainflow.physics.drag import NEWTON_DRAG_COEFFICIENT, NEWTON_REYNOLDS
from grainflow.registry import family

#: fluid fraction of the Gidaspow switch / Huilin-Gidaspow blend centre [-]
GIDASPOW_SWITCH_FRACTION = 0.8
#: Reynolds-number floor (keeps Re^-n finite at zero slip; every law's beta_p is then finite)
_RE_FLOOR = 1e-12
#: fluid fraction floor (keeps eps^-n finite for an unphysical eps_f <= 0 from deposition)
_EPS_FLOOR = 1e-6


@njit(cache=True)
def _clip_fraction(eps):
    if eps < _EPS_FLOOR:
        return _EPS_FLOOR
    if eps > 1.0:
        return 1.0
    return eps


# ------------------------------------------------------------------ pointwise laws (beta_p)


@njit(cache=True)
def ergun_particle(eps, w, d, rho, mu):
    """Ergun (1952) ``beta_p = 150 phi mu/(eps d^2) + 1.75 rho |U| / d`` [kg/(m^3 s)]."""
    eps = _clip_fraction(eps)
    phi = 1.0 - eps
    return 150.0 * phi * mu / (eps * d * d) + 1.75 * rho * abs(w) / d


@njit(cache=True)
def wen_yu_particle(eps, w, d, rho, mu):
    """Wen & Yu (1966) ``beta_p = 0.75 C_D eps rho |U| eps^-2.65 / d`` [kg/(m^3 s)],
    C_D Schiller-Naumann of ``Re = eps rho d |U| / mu``. Written with C_D Re/24 so it stays
    finite (``18 mu eps^-2.65 / d^2 (1 + 0.15 Re^0.687)``) at zero slip."""
    eps = _clip_fraction(eps)
    re = eps * rho * d * abs(w) / mu
    if re <= NEWTON_REYNOLDS:
        correction = 1.0 + 0.15 * re ** 0.687
    else:
        correction = NEWTON_DRAG_COEFFICIENT * re / 24.0
    # 0.75 C_D eps rho |U| / d = 0.75 (24/Re) f eps rho |U| / d = 18 mu f / d^2
    return 18.0 * mu * correction / (d * d) * eps ** -2.65


@njit(cache=True)
def gidaspow_particle(eps, w, d, rho, mu):
    """Gidaspow (1994): Ergun below eps_f = 0.8, Wen-Yu from 0.8 up (a jump at 0.8)."""
    if eps < GIDASPOW_SWITCH_FRACTION:
        return ergun_particle(eps, w, d, rho, mu)
    return wen_yu_particle(eps, w, d, rho, mu)


@njit(cache=True)
def huilin_gidaspow_weight(eps):
    """Blend weight ``psi = arctan(150 * 1.75 (eps_f - 0.8)) / pi + 0.5`` [-] (Huilin &
    Gidaspow 2003); 0 in dense beds, 1 in dilute ones, 1/2 at eps_f = 0.8."""
    return math.atan(150.0 * 1.75 * (eps - GIDASPOW_SWITCH_FRACTION)) / math.pi + 0.5


@njit(cache=True)
def gidaspow_blend_particle(eps, w, d, rho, mu):
    """Huilin-Gidaspow blend ``(1 - psi) Ergun + psi Wen-Yu`` (models.md 3.1; MFiX
    ``GIDASPOW_BLEND``), continuous in eps_f."""
    psi = huilin_gidaspow_weight(eps)
    return (1.0 - psi) * ergun_particle(eps, w, d, rho, mu) + psi * wen_yu_particle(
        eps, w, d, rho, mu)


@njit(cache=True)
def di_felice_particle(eps, w, d, rho, mu):
    """Di Felice (1994) ``beta_p = 0.75 C_D eps^2 rho |U| eps^-chi / d`` [kg/(m^3 s)],
    Dallavalle ``C_D = (0.63 + 4.8/sqrt(Re))^2``, ``Re = eps rho d |U| / mu``,
    ``chi = 3.7 - 0.65 exp(-(1.5 - log10 Re)^2 / 2)``."""
    eps = _clip_fraction(eps)
    re = max(eps * rho * d * abs(w) / mu, _RE_FLOOR)
    chi = 3.7 - 0.65 * math.exp(-0.5 * (1.5 - math.log10(re)) ** 2)
    # C_D |U| written as (0.63 sqrt(|U|) + 4.8 sqrt(mu/(eps rho d)))^2 stays finite at w = 0
    root = 0.63 * math.sqrt(abs(w)) + 4.8 * math.sqrt(mu / (eps * rho * d))
    return 0.75 * root * root * eps * eps * rho / d * eps ** -chi


@njit(cache=True)
def beetstra_correction(eps, re):
    """Beetstra-van der Hoef-Kuipers (2007) dimensionless drag ``F = F_d/(3 pi mu d eps |U|)``
    [-] of a monodisperse array at solids fraction 1 - eps and ``Re = eps rho d |U|/mu``."""
    phi = 1.0 - eps
    re = max(re, _RE_FLOOR)
    f = 10.0 * phi / (eps * eps) + eps * eps * (1.0 + 1.5 * math.sqrt(phi))
    f += (0.413 * re / (24.0 * eps * eps) * (1.0 / eps + 3.0 * eps * phi + 8.4 * re ** -0.343)
          / (1.0 + 10.0 ** (3.0 * phi) * re ** (-0.5 * (1.0 + 4.0 * phi))))
    return f


@njit(cache=True)
def beetstra_particle(eps, w, d, rho, mu):
    """Beetstra-van der Hoef-Kuipers (2007) ``beta_p = 18 mu eps F / d^2`` [kg/(m^3 s)]."""
    eps = _clip_fraction(eps)
    re = eps * rho * d * abs(w) / mu
    return 18.0 * mu * eps * beetstra_correction(eps, re) / (d * d)


@njit(cache=True)
def syamlal_obrien_particle(eps, w, d, rho, mu):
    """Syamlal & O'Brien (1987) ``beta_p = 0.75 eps rho |U| C_D(Re_s/V_r) / (V_r^2 d)``
    [kg/(m^3 s)], ``Re_s = rho d |U| / mu`` (no eps), MFiX constants C1 = 0.8, D1 = 2.65."""
    eps = _clip_fraction(eps)
    re = max(rho * d * abs(w) / mu, _RE_FLOOR)
    a = eps ** 4.14
    b = 0.8 * eps ** 1.28 if eps <= 0.85 else eps ** 2.65
    vr = 0.5 * (a - 0.06 * re + math.sqrt((0.06 * re) ** 2 + 0.12 * re * (2.0 * b - a) + a * a))
    # |U| C_D = (0.63 sqrt|U| + 4.8 sqrt(vr mu/(rho d)))^2 stays finite at w = 0
    root = 0.63 * math.sqrt(abs(w)) + 4.8 * math.sqrt(vr * mu / (rho * d))
    return 0.75 * eps * rho * root * root / (vr * vr * d)


# ------------------------------------------------------------------ vectorised public forms


@njit(cache=True)
def pointwise_by_number(law, eps, w, d, rho, mu):
    """``beta_p`` [kg/(m^3 s)] of law number ``law`` (index into ``_LAWS``,
    :func:`law_number`) at one point: the dispatcher for kernels that pick the law at run
    time (``coupling.fluid_force_kernel``)."""
    if law == 0:
        return gidaspow_blend_particle(eps, w, d, rho, mu)
    if law == 1:
        return gidaspow_particle(eps, w, d, rho, mu)
    if law == 2:
        return wen_yu_particle(eps, w, d, rho, mu)
    if law == 3:
        return ergun_particle(eps, w, d, rho, mu)
    if law == 4:
        return di_felice_particle(eps, w, d, rho, mu)
    if law == 5:
        return beetstra_particle(eps, w, d, rho, mu)
    return syamlal_obrien_particle(eps, w, d, rho, mu)


@njit(cache=True)
def _evaluate(law, eps, w, d, rho, mu, exchange, out):
    """Loop kernel: ``out[i] = beta_p`` (or ``beta`` if ``exchange``) of law number ``law``
    (index into ``_LAWS``) for flat, equally long input arrays."""
    for i in range(out.size):
        value = pointwise_by_number(law, eps[i], w[i], d[i], rho[i], mu[i])
        if exchange:
            value *= 1.0 - min(max(eps[i], 0.0), 1.0)
        out[i] = value


def _vectorised(number, name, exchange):
    def law(fluid_fraction, slip_speed, diameter, fluid_density, dynamic_viscosity):
        arrays = np.broadcast_arrays(*(np.asarray(a, dtype=np.float64) for a in (
            fluid_fraction, slip_speed, diameter, fluid_density, dynamic_viscosity)))
        shape = arrays[0].shape
        flat = [np.array(a, dtype=np.float64, order="C").reshape(-1) for a in arrays]
        out = np.empty(flat[0].size)
        _evaluate(number, *flat, exchange, out)
        return out.reshape(shape) if shape else float(out[0])

    what = ("exchange coefficient beta" if exchange else
            "per-particle-volume coefficient beta_p = beta / eps_s")
    law.__name__ = law.__qualname__ = name + ("_exchange_coefficient" if exchange
                                              else "_particle_coefficient")
    law.__doc__ = (f"{name} {what} [kg/(m^3 s)], vectorised (NumPy broadcasting).\n\n"
                   "Parameters: fluid_fraction eps_f [-], slip_speed |u - v| [m/s], diameter "
                   "d [m], fluid_density rho_f [kg/m^3], dynamic_viscosity mu_f [Pa s]. "
                   "Equation: see the module docstring.")
    return law


#: one registry entry: ``pointwise(eps_f, slip, d, rho_f, mu_f) -> beta_p`` (njit, scalars, for
#: kernels), ``particle_coefficient`` (vectorised beta_p = beta/eps_s), ``exchange_coefficient``
#: (vectorised beta)
DenseDragLaw = namedtuple("DenseDragLaw",
                          ["name", "pointwise", "particle_coefficient", "exchange_coefficient",
                           "description"])

DENSE_DRAG_LAWS = family("dense_drag_law")

_LAWS = (
    ("gidaspow-blend", gidaspow_blend_particle,
     "Huilin-Gidaspow blend of Ergun and Wen-Yu around eps_f = 0.8 (the dissertation's)"),
    ("gidaspow", gidaspow_particle, "Ergun below eps_f = 0.8, Wen-Yu above (Gidaspow 1994)"),
    ("wen-yu", wen_yu_particle, "Wen & Yu (1966): Schiller-Naumann C_D times eps_f^-2.65"),
    ("ergun", ergun_particle, "Ergun (1952) packed-bed equation, eps_f <~ 0.8"),
    ("di-felice", di_felice_particle, "Di Felice (1994): Dallavalle C_D times eps_f^(2-chi)"),
    ("beetstra", beetstra_particle,
     "Beetstra, van der Hoef & Kuipers (2007) lattice-Boltzmann fit (BVK)"),
    ("syamlal-obrien", syamlal_obrien_particle,
     "Syamlal & O'Brien (1987) terminal-velocity correlation (MFiX C1 = 0.8, D1 = 2.65)"),
)

for _number, (_name, _law, _text) in enumerate(_LAWS):
    _particle = _vectorised(_number, _name.replace("-", "_"), False)
    _exchange = _vectorised(_number, _name.replace("-", "_"), True)
    DENSE_DRAG_LAWS.register(_name, DenseDragLaw(_name, _law, _particle, _exchange, _text), _text)
    globals()[_name.replace("-", "_") + "_particle_coefficient"] = _particle
    globals()[_name.replace("-", "_") + "_exchange_coefficient"] = _exchange
#: accepted alternative names (not listed as separate laws)
ALIASES = {"bvk": "beetstra", "huilin-gidaspow": "gidaspow-blend"}
del _number, _name, _law, _text, _particle, _exchange


def law_number(name):
    """Index of the law ``name`` (aliases accepted) for :func:`pointwise_by_number`."""
    canonical = dense_drag_law(name).name
    return [entry[0] for entry in _LAWS].index(canonical)


def dense_drag_law(name):
    """The registered :class:`DenseDragLaw` called ``name`` (``grainflow list dense_drag_law``);
    unknown names raise KeyError with a 'did you mean' suggestion."""
    return DENSE_DRAG_LAWS.get(ALIASES.get(name, name), "drag.dense_model")


def exchange_coefficient(name, fluid_fraction, slip_speed, diameter, fluid_density,
                         dynamic_viscosity):
    """Model-A momentum-exchange coefficient beta [kg/(m^3 s)] of the law ``name``.

    Parameters
    ----------
    fluid_fraction : array_like
        eps_f [-] in (0, 1].
    slip_speed : array_like
        |u - v| [m/s].
    diameter : array_like
        d [m].
    fluid_density : array_like
        rho_f [kg/m^3].
    dynamic_viscosity : array_like
        mu_f [Pa s].
    """
    return dense_drag_law(name).exchange_coefficient(
        fluid_fraction, slip_speed, diameter, fluid_density, dynamic_viscosity)


def particle_drag_force(name, fluid_fraction, slip_velocity, diameter, fluid_density,
                        dynamic_viscosity, momentum_model="B"):
    """Drag force on each particle [N], shape ``(N, 3)``.

    ``F = beta_p V_p (u - v)`` (model A) or ``F = beta_p V_p (u - v) / eps_f`` (model B),
    ``V_p = pi d^3 / 6``, ``beta_p = beta / eps_s`` of the law ``name``.

    Parameters
    ----------
    fluid_fraction : (N,) array_like
        eps_f at the particles [-].
    slip_velocity : (N, 3) array_like
        u - v [m/s].
    diameter, fluid_density, dynamic_viscosity : array_like
        d [m], rho_f [kg/m^3], mu_f [Pa s] (broadcast to N).
    momentum_model : {"A", "B"}
        Gidaspow's model A (pressure gradient applied separately, -V_p grad p) or model B
        (the drag carries it, beta_B = beta_A / eps_f).
    """
    if momentum_model not in ("A", "B"):
        raise ValueError(f"momentum_model = {momentum_model!r}: allowed 'A' or 'B'")
    slip = np.asarray(slip_velocity, dtype=np.float64).reshape(-1, 3)
    eps = np.broadcast_to(np.asarray(fluid_fraction, dtype=np.float64), slip.shape[:1])
    d = np.broadcast_to(np.asarray(diameter, dtype=np.float64), slip.shape[:1])
    speed = np.sqrt(np.einsum("ij,ij->i", slip, slip))
    coefficient = dense_drag_law(name).particle_coefficient(
        eps, speed, d, fluid_density, dynamic_viscosity) * (np.pi / 6.0) * d ** 3
    if momentum_model == "B":
        coefficient = coefficient / np.maximum(eps, _EPS_FLOOR)
    return coefficient[:, None] * slip
