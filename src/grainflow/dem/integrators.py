"""Time integrators for particle translation and rotation (spheres, so I is scalar).

* ``euler`` (the dissertation's): symplectic Euler, ``v += (F/m + g) dt``, ``x += v dt``;
  first order.
* ``velocity_verlet``: ``v += a dt/2``, ``x += v dt``, forces, ``v += a dt/2``; second order
  for conservative forces (dashpots see the half-step velocity, as in LAMMPS/LIGGGHTS).

Positions on periodic axes are wrapped into ``[lower, lower + L)`` after every drift.
"""

import math

from numba import prange

from grainflow.numerics.compile import parallel_and_serial


def _kick(velocity, angular_velocity, force, external, torque, mass, inertia, gravity, dt):
    """``v += ((F + F_ext)/m + g) dt``, ``w += T/I dt`` for every particle; ``external``
    (N, 3) [N] (e.g. the fluid force) or an empty (0, 3) array for none."""
    has_external = external.shape[0] == velocity.shape[0]
    for i in prange(velocity.shape[0]):
        inv_m = dt / mass[i]
        inv_i = dt / inertia[i]
        for d in range(3):
            f = force[i, d] + external[i, d] if has_external else force[i, d]
            velocity[i, d] += f * inv_m + gravity[d] * dt
            angular_velocity[i, d] += torque[i, d] * inv_i


def _drift(position, velocity, lower, period, dt, path_length, rounding):
    """``x += v dt`` then wrap periodic axes; ``path_length += |v| dt + rounding`` [m] (each
    particle's travel bound, ``soft_sphere``: skipped tests; ``rounding`` covers the
    round-off of the position update)."""
    for i in prange(position.shape[0]):
        step2 = 0.0
        for d in range(3):
            step = velocity[i, d] * dt
            x = position[i, d] + step
            if period[d] > 0.0:
                x -= period[d] * math.floor((x - lower[d]) / period[d])
            position[i, d] = x
            step2 += step * step
        path_length[i] += math.sqrt(step2) + rounding


kick, kick_serial = parallel_and_serial(_kick, cache=True)
drift, drift_serial = parallel_and_serial(_drift, cache=True)

INTEGRATORS = ("euler", "velocity_verlet")
