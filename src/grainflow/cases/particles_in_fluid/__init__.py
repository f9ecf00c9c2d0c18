"""The particles-in-fluid case family: spheres in a prescribed flow (no coupling back).

The cases of ``kind = "particles-in-fluid"`` (``config``) couple a particle set to the
prescribed fluid of ``grainflow.fluid.prescribed`` through the point-particle scheme of
``grainflow.coupling.point_particles`` (``ParticleInFluid``, ``FreeParticleStepper``).
``model.build_particles_in_fluid(config)`` gives the stepping model of a case (free particles,
a sphere bouncing on a wall, a prescribed oscillation), ``runner.run_case`` /
``runner.build_simulation`` run it in ``simulation.Simulation`` (checkpoints, restart), and
``tables`` holds the set-ups and run rules of the single-sphere tables (settling,
oscillating, bouncing) that the cases and the validations of the same names share.
"""
