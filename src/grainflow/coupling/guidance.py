"""Pre-run checks of the coupling ratios users get wrong, with what to change.

``check_coupling(...)`` returns a list of :class:`Advice` (empty when all is well); each names
the quantity, its value, the recommended range and the change to make. ``format_advice`` turns
the list into text for the CLI or a log. Checks and thresholds:

=====================================  ===================  =====================================
ratio                                  recommended          why
=====================================  ===================  =====================================
fluid cell / d (smallest width)        >= 1.5 single grid   vertex weighting spreads a particle
                                       (warning < 1.5,      over 2 cells per axis; below ~1.5 d
                                       severe < 1)          cells eps_f gets noisy and can drop
                                                            below the packing limit or below 0
                                                            (use the dual grid or coarser cells)
fluid cell / d (largest width)         <= 10 (note)         the drag laws assume a cell holds a
                                                            suspension, but flow structures finer
                                                            than the cell are lost
particle-grid cell / d (dual)          2 - 5, ~3            Deb & Tafti (2013): ~3 d
particle-grid cell / smallest fluid    >= 1 (dual)          a particle grid finer than every
cell                                                        fluid cell gains nothing: use
                                                            "single" (on a stretched grid the
                                                            dual grid acts where cells are finer)
particle dt / collision time           <= 1/10, ~1/15-1/50  soft-sphere integration of a contact
                                                            (dissertation: dt ~ t_c / 15);
                                       >= 1/200 (note)      smaller only costs time
particle dt / drag relaxation time     <= 1/2               explicit drag is unstable above ~1
sub-steps dt_f / dt_p                  integer >= 1         the fluid level must be hit exactly
=====================================  ===================  =====================================

The drag relaxation time is ``tau = rho_p / beta_p`` with ``beta_p`` the Ergun/Wen-Yu
per-particle-volume coefficient at the given eps_f (Gidaspow blend at zero slip, its largest
viscous value); it needs the densities and viscosity and is skipped without them.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from grainflow.physics.dense_drag import gidaspow_blend_particle

FLUID_CELL_MIN = 1.5
FLUID_CELL_SEVERE = 1.0
FLUID_CELL_MAX_NOTE = 10.0
PARTICLE_CELL_RANGE = (2.0, 5.0)
DT_COLLISION_MAX = 1.0 / 10.0
DT_COLLISION_NOTE = 1.0 / 200.0
DT_RELAXATION_MAX = 0.5


@dataclasses.dataclass(frozen=True)
class Advice:
    """One finding: ``level`` is "severe", "warning" or "note"."""

    level: str
    quantity: str
    value: float
    recommended: str
    message: str

    def __str__(self):
        return (f"[{self.level}] {self.quantity} = {self.value:.4g} (recommended "
                f"{self.recommended}): {self.message}")


def check_coupling(fluid_grid, particle_diameter, kind="single", particle_cell_size=None,
                   particle_time_step=None, collision_time=None, fluid_time_step=None,
                   particle_density=None, fluid_density=None, dynamic_viscosity=None,
                   packed_fluid_fraction=0.4, parcel_factor=1.0):
    """Check the coupling ratios before a run (see the module docstring).

    Parameters
    ----------
    fluid_grid : StructuredGrid
    particle_diameter : float or array_like
        d [m] (the largest one is used for cell checks, the smallest for time scales).
    kind : {"single", "dual"}
    particle_cell_size : float, optional
        Dual-grid particle cell size [m].
    particle_time_step, collision_time, fluid_time_step : float, optional
        dt_p, t_c (smallest binary collision time), dt_f [s].
    particle_density, fluid_density, dynamic_viscosity : float, optional
        rho_p, rho_f [kg/m^3], mu_f [Pa s] for the drag relaxation check.
    packed_fluid_fraction : float
        eps_f at which the drag relaxation time is evaluated (densest expected, default 0.4).
    parcel_factor : float
        l of representative particles (``particle_diameter`` is then the parcels'): the
        particle-grid cell is judged against the original diameter d_RP / l, the grid the
        dissertation kept for its l = 2 runs (section 4.5).

    Returns
    -------
    list of Advice
    """
    d = np.asarray(particle_diameter, dtype=np.float64).reshape(-1)
    if d.size == 0 or not np.all(np.isfinite(d)) or np.any(d <= 0.0):
        raise ValueError(f"particle_diameter = {particle_diameter!r} m: allowed > 0")
    d_max, d_min = float(d.max()), float(d.min())
    advice = []
    widths = np.concatenate([w for w, n in zip(fluid_grid.widths, fluid_grid.shape)])
    # an axis with a single cell (quasi-2-D) is not a resolution of the particle cloud
    resolved = [w for w, n in zip(fluid_grid.widths, fluid_grid.shape) if n > 1] or \
        list(fluid_grid.widths)
    smallest = float(min(w.min() for w in resolved))
    largest = float(widths.max())
    ratio = smallest / d_max
    if kind == "single" and ratio < FLUID_CELL_MIN:
        level = "severe" if ratio < FLUID_CELL_SEVERE else "warning"
        advice.append(Advice(
            level, "smallest fluid cell / particle diameter", ratio, f">= {FLUID_CELL_MIN:g}",
            f"cells of {smallest:.4g} m are too small for particles of {d_max:.4g} m: eps_f "
            f"will be noisy and may fall below the packing limit. Coarsen the fluid grid to "
            f">= {FLUID_CELL_MIN * d_max:.4g} m, or use coupling.mapper = 'dual' with "
            f"coupling.particle_cell_size = {3 * d_max:.4g} m (3 d)."))
    if largest / d_max > FLUID_CELL_MAX_NOTE:
        advice.append(Advice(
            "note", "largest fluid cell / particle diameter", largest / d_max,
            f"<= {FLUID_CELL_MAX_NOTE:g}",
            f"cells of {largest:.4g} m resolve no structure of the particle phase finer than "
            f"{largest:.4g} m (bubbles, clusters); refine if those matter."))
    if kind == "dual":
        if particle_cell_size is None:
            raise ValueError("particle_cell_size [m] is required to check kind = 'dual'")
        size = float(np.max(particle_cell_size))
        d_original = d_max / float(parcel_factor)
        r = size / d_original
        lo, hi = PARTICLE_CELL_RANGE
        if not lo <= r <= hi:
            what = "particle diameter" if parcel_factor == 1.0 else \
                "original particle diameter (parcel diameter / l)"
            advice.append(Advice(
                "warning", f"particle-grid cell / {what}", r, f"{lo:g} - {hi:g}",
                f"set particle_cell_size to about {3 * d_original:.4g} m (3 d): smaller "
                f"cells give noisy eps_f, larger ones smear the bed structure."))
        finest = float(widths.min())
        if size < finest:
            advice.append(Advice(
                "warning", "particle-grid cell / smallest fluid cell", size / finest, ">= 1",
                f"the particle grid ({size:.4g} m) is finer than every fluid cell "
                f"(smallest {finest:.4g} m), so the dual grid adds nothing: use "
                f"coupling.mapper = 'single'."))
    if particle_time_step is not None and collision_time is not None:
        r = particle_time_step / collision_time
        if r > DT_COLLISION_MAX:
            advice.append(Advice(
                "severe" if r > 0.5 else "warning", "particle time step / collision time", r,
                f"<= {DT_COLLISION_MAX:g} (1/15 - 1/50 typical)",
                f"contacts are resolved by only {1 / r:.3g} steps: reduce the particle time "
                f"step to <= {collision_time / 15:.3g} s (t_c / 15) or use more sub-steps."))
        elif r < DT_COLLISION_NOTE:
            advice.append(Advice(
                "note", "particle time step / collision time", r,
                f">= {DT_COLLISION_NOTE:g}",
                f"{1 / r:.3g} steps per contact cost time without accuracy: a particle step of "
                f"{collision_time / 20:.3g} s (t_c / 20) suffices."))
    if particle_time_step is not None and fluid_time_step is not None:
        n = fluid_time_step / particle_time_step
        if n < 1.0 - 1e-9 or abs(n - round(n)) > 1e-6 * max(1.0, n):
            good = max(1, math.ceil(n - 1e-9))
            advice.append(Advice(
                "warning", "sub-steps fluid dt / particle dt", n, "an integer >= 1",
                f"use {good} sub-steps: particle time step {fluid_time_step / good:.4g} s "
                f"(= fluid dt {fluid_time_step:.4g} s / {good})."))
    if (particle_time_step is not None and particle_density is not None
            and fluid_density is not None and dynamic_viscosity is not None):
        beta_p = gidaspow_blend_particle(packed_fluid_fraction, 0.0, d_min, fluid_density,
                                         dynamic_viscosity)
        tau = particle_density / beta_p
        r = particle_time_step / tau
        if r > DT_RELAXATION_MAX:
            advice.append(Advice(
                "severe" if r > 1.0 else "warning", "particle time step / drag relaxation time",
                r, f"<= {DT_RELAXATION_MAX:g}",
                f"explicit drag relaxes in {tau:.3g} s at eps_f = {packed_fluid_fraction:g}: "
                f"reduce the particle time step below {DT_RELAXATION_MAX * tau:.3g} s or treat "
                f"the drag implicitly."))
    return advice


def format_advice(advice):
    """Text for a list of :class:`Advice` (one line each; "coupling parameters OK" if empty)."""
    if not advice:
        return "coupling parameters OK"
    return "\n".join(str(a) for a in advice)
