"""Independent particles in a prescribed fluid flow (no coupling back to the fluid).

``ParticleInFluid(...).run(end_time, dt)`` integrates the single-particle equation of motion
of models.md section 1 (submerged weight, Schiller-Naumann drag, implicit added mass, fluid
stress, history force, optional lift) for many particles at once; see ``driver`` for the
scheme (``FreeParticleStepper``: the same scheme one step at a time).

The cases of ``kind = "particles-in-fluid"`` (``config``) run in the common run loop:
``model.build_particles_in_fluid(config)`` gives the stepping model of the case (free
particles, a sphere bouncing on a wall, a prescribed oscillation) and ``runner.run_case`` /
``runner.build_simulation`` run it in ``simulation.Simulation`` (checkpoints, restart).
"""

from grainflow.particles_in_fluid.driver import (DEFAULT_HISTORY_MODEL, FLOWS, FORCE_SETS,
                                                 FORCE_TERMS, LIFT_MODELS, ParticleInFluid,
                                                 lift_forces, sphere_volume, terminal_velocity)

__all__ = ["DEFAULT_HISTORY_MODEL", "FLOWS", "FORCE_SETS", "FORCE_TERMS", "LIFT_MODELS",
           "ParticleInFluid", "lift_forces", "sphere_volume", "terminal_velocity"]
