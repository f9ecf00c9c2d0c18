"""Independent particles in a prescribed fluid flow (no coupling back to the fluid).

``ParticleInFluid(...).run(end_time, dt)`` integrates the single-particle equation of motion
of models.md section 1 (submerged weight, Schiller-Naumann drag, implicit added mass, fluid
stress, history force, optional lift) for many particles at once; see ``driver`` for the
scheme.
"""

from grainflow.particles_in_fluid.driver import (DEFAULT_HISTORY_MODEL, FLOWS, FORCE_SETS,
                                                 FORCE_TERMS, LIFT_MODELS, ParticleInFluid,
                                                 lift_forces, sphere_volume, terminal_velocity)

__all__ = ["DEFAULT_HISTORY_MODEL", "FLOWS", "FORCE_SETS", "FORCE_TERMS", "LIFT_MODELS",
           "ParticleInFluid", "lift_forces", "sphere_volume", "terminal_velocity"]
