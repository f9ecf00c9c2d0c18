"""Coupling modes, particle sub-stepping and representative-particle scaling (models.md 3.5-3.7).

Coupling modes (what the fluid equations see, and which fluid velocity the particle forces see)::

    mode                  eps in fluid  sources    u seen by the particle forces
    full                  eps_f         -sum F/V   u
    partial               1             -sum F/V   u
    revised-partial       1             -sum F/V   u / eps_f
    revised-partial-flux  1             -sum F/V   (u - (1 - eps_f) v) / eps_f
    one-way               1             0          u

(the drag law uses the deposited eps_f in every mode)

* **full**: the volume-averaged equations with eps_f and the drag sources (four-way with
  collisions); the fluid velocity is the interstitial one.
* **partial / reduced** (Schmeeckle 2014): the fluid is solved as a single phase (eps = 1 in
  its equations) but receives the drag sources; the drag law still uses the deposited eps_f.
* **revised partial** (dissertation ch. 6) [OPEN]: partial coupling, and the force models see
  a velocity that compensates the missing eps. The single-phase velocity u approximates the
  superficial velocity, so the interstitial one is ``u / eps_f`` (``revised-partial``, default,
  "most likely" in models.md) or, if the volume flux ``u`` is shared between fluid and the
  particles moving at v, ``eps_f u_f + (1 - eps_f) v = u`` gives
  ``u_f = (u - (1 - eps_f) v) / eps_f`` (``revised-partial-flux``). Both reduce to u at
  eps_f = 1. For particles moving with the fluid (v = u) the flux form gives u_f = u (no slip,
  no drag) while u / eps_f leaves a spurious slip u (1/eps_f - 1): the physical difference
  between the variants (tested in tests/unit/test_dual_grid.py).
* **one-way**: the particles feel the fluid, the fluid does not feel them.

The modified velocity replaces u in every fluid-particle force evaluated at the particle
(drag, and the history / added-mass / lift models of models.md 1-2); the pressure-gradient
force uses the fluid's own pressure.

Sub-stepping (models.md 3.6): ``N_sub`` particle steps per fluid step, ``dt_p = dt_f / N_sub``,
the fluid velocity at the particle during sub-step k (k = 1..N_sub, ending at
``t_n + k dt_p``) is ``u_n + theta (u_{n+1} - u_n)``; ``theta = k / N_sub`` (end of sub-step,
default, consistent with the backward-Euler drag of the point-force driver) or
``(k - 1/2) / N_sub`` (midpoint).

Representative particles (models.md 3.7, dissertation eq. 4.20-4.31): a parcel of scale
factor l has diameter ``l d`` and holds ``n_p = l^3`` original particles; densities are kept,
so mass and volume scale by n_p; stiffness and damping scale by n_p (same collision time,
``t_c ~ sqrt(m / k)``); the drag on a parcel is n_p times the drag on one original particle
with the exchange coefficient evaluated for the original diameter d (same acceleration as one
original particle). Deposited volume and force are those of the parcel (n_p times the
original), so eps_f and the sources are unchanged by coarse graining.
"""

from __future__ import annotations

import dataclasses
import enum
import math

import numpy as np

from grainflow.registry import family


class CouplingMode(str, enum.Enum):
    """Named coupling mode (see the module docstring)."""

    FULL = "full"
    PARTIAL = "partial"
    REVISED_PARTIAL = "revised-partial"
    REVISED_PARTIAL_FLUX = "revised-partial-flux"
    ONE_WAY = "one-way"

    @property
    def fluid_uses_fraction(self):
        """True when eps_f enters the fluid equations (full coupling only)."""
        return self is CouplingMode.FULL

    @property
    def fluid_receives_sources(self):
        """True when the drag sources act on the fluid (all but one-way)."""
        return self is not CouplingMode.ONE_WAY

    @property
    def modifies_velocity(self):
        return self in (CouplingMode.REVISED_PARTIAL, CouplingMode.REVISED_PARTIAL_FLUX)

    def fluid_fraction_for_fluid(self, eps_f):
        """eps used in the fluid equations: ``eps_f`` (full) or ones."""
        eps_f = np.asarray(eps_f, dtype=np.float64)
        return eps_f if self.fluid_uses_fraction else np.ones_like(eps_f)

    def fluid_sources(self, source):
        """Momentum source given to the fluid [N/m^3]: ``source`` or zeros (one-way)."""
        source = np.asarray(source, dtype=np.float64)
        return source if self.fluid_receives_sources else np.zeros_like(source)

    def particle_fluid_velocity(self, fluid_velocity, fluid_fraction, particle_velocity):
        """Fluid velocity the particle forces see [m/s], ``(N, 3)``.

        Parameters
        ----------
        fluid_velocity : (N, 3) array_like
            u interpolated to the particles [m/s].
        fluid_fraction : (N,) array_like
            eps_f at the particles [-] (floored at 1e-6).
        particle_velocity : (N, 3) array_like
            v [m/s] (used by ``revised-partial-flux`` only).
        """
        u = np.asarray(fluid_velocity, dtype=np.float64)
        if not self.modifies_velocity:
            return u
        eps = np.maximum(np.asarray(fluid_fraction, dtype=np.float64), 1e-6)[..., None]
        if self is CouplingMode.REVISED_PARTIAL:
            return u / eps
        v = np.asarray(particle_velocity, dtype=np.float64)
        return (u - (1.0 - eps) * v) / eps


COUPLING_MODES = family("coupling_mode")
for _mode, _text in (
        (CouplingMode.FULL, "eps_f in the fluid equations and drag sources (four-way)"),
        (CouplingMode.PARTIAL, "single-phase fluid (eps = 1) with drag sources (Schmeeckle 2014)"),
        (CouplingMode.REVISED_PARTIAL, "partial; particles see u / eps_f [OPEN, default]"),
        (CouplingMode.REVISED_PARTIAL_FLUX,
         "partial; particles see (u - (1 - eps_f) v) / eps_f [OPEN, flux-consistent]"),
        (CouplingMode.ONE_WAY, "particles feel the fluid, the fluid does not feel them")):
    COUPLING_MODES.register(_mode.value, _mode, _text)
del _mode, _text


def coupling_mode(name):
    """The :class:`CouplingMode` called ``name`` (KeyError with a suggestion otherwise)."""
    if isinstance(name, CouplingMode):
        return name
    return COUPLING_MODES.get(name, "coupling.mode")


# ------------------------------------------------------------------ sub-stepping (3.6)


@dataclasses.dataclass(frozen=True)
class SubStepping:
    """Particle sub-steps within one fluid step (models.md 3.6).

    Parameters
    ----------
    fluid_time_step : float
        dt_f [s].
    substeps : int
        N_sub >= 1; ``dt_p = dt_f / N_sub``.
    time_level : {"end", "midpoint"}
        Fraction theta of sub-step k: ``k / N_sub`` or ``(k - 1/2) / N_sub``.
    """

    fluid_time_step: float
    substeps: int
    time_level: str = "end"

    def __post_init__(self):
        if not (isinstance(self.substeps, (int, np.integer)) and self.substeps >= 1):
            raise ValueError(f"substeps = {self.substeps!r}: allowed an integer >= 1")
        if not (math.isfinite(self.fluid_time_step) and self.fluid_time_step > 0.0):
            raise ValueError(f"fluid_time_step = {self.fluid_time_step!r} s: allowed > 0")
        if self.time_level not in ("end", "midpoint"):
            raise ValueError(f"time_level = {self.time_level!r}: allowed 'end', 'midpoint'")

    @classmethod
    def for_particle_step(cls, fluid_time_step, max_particle_time_step, time_level="end"):
        """Fewest sub-steps with ``dt_f / N_sub <= max_particle_time_step`` [s]."""
        n = max(1, math.ceil(fluid_time_step / max_particle_time_step * (1.0 - 1e-12)))
        return cls(fluid_time_step, n, time_level)

    @property
    def particle_time_step(self):
        """dt_p = dt_f / N_sub [s]."""
        return self.fluid_time_step / self.substeps

    def fraction(self, k):
        """theta of sub-step ``k`` (1..N_sub) [-]."""
        if not 1 <= k <= self.substeps:
            raise ValueError(f"sub-step k = {k!r}: allowed 1..{self.substeps}")
        return (k - (0.5 if self.time_level == "midpoint" else 0.0)) / self.substeps

    def fluid_value(self, old, new, k):
        """``old + theta_k (new - old)``: the fluid quantity (e.g. u at the particles) during
        sub-step ``k`` between the fluid levels ``old`` (t_n) and ``new`` (t_n+1)."""
        return interpolate_in_time(old, new, self.fraction(k))


def interpolate_in_time(old, new, fraction):
    """Linear interpolation in time ``old + fraction (new - old)``, fraction in [0, 1]."""
    old = np.asarray(old, dtype=np.float64)
    return old + fraction * (np.asarray(new, dtype=np.float64) - old)


# ------------------------------------------------------------------ representative particles (3.7)


@dataclasses.dataclass(frozen=True)
class RepresentativeParticle:
    """Coarse-graining parcel of scale factor ``l`` (models.md 3.7).

    Parameters
    ----------
    scale : float
        l >= 1 [-]: parcel diameter ``l d``, ``n_p = l^3`` particles per parcel.
    """

    scale: float

    def __post_init__(self):
        if not (math.isfinite(self.scale) and self.scale >= 1.0):
            raise ValueError(f"scale = {self.scale!r}: allowed l >= 1")

    @property
    def particles_per_parcel(self):
        """n_p = l^3 [-]."""
        return self.scale ** 3

    def diameter(self, particle_diameter):
        """Parcel diameter ``l d`` [m]."""
        return self.scale * np.asarray(particle_diameter, dtype=np.float64)

    def mass(self, particle_mass):
        """Parcel mass ``n_p m`` [kg] (density kept)."""
        return self.particles_per_parcel * np.asarray(particle_mass, dtype=np.float64)

    def stiffness(self, particle_stiffness):
        """Parcel contact stiffness ``n_p k`` [N/m] (collision time kept)."""
        return self.particles_per_parcel * np.asarray(particle_stiffness, dtype=np.float64)

    def damping(self, particle_damping):
        """Parcel contact damping ``n_p eta`` [kg/s]."""
        return self.particles_per_parcel * np.asarray(particle_damping, dtype=np.float64)

    def drag_force(self, single_particle_drag):
        """Parcel drag ``n_p F(d)`` [N] from the drag on one original particle (beta evaluated
        with the original diameter d)."""
        return self.particles_per_parcel * np.asarray(single_particle_drag, dtype=np.float64)
