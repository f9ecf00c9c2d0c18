"""Time integrators for particle translation and rotation (spheres, so I is scalar).

* ``euler`` (the dissertation's): symplectic Euler, ``v += (F/m + g) dt``, ``x += v dt``;
  first order.
* ``velocity_verlet``: ``v += a dt/2``, ``x += v dt``, forces, ``v += a dt/2``; second order
  for conservative forces (dashpots see the half-step velocity, as in LAMMPS/LIGGGHTS).

Positions on periodic axes are wrapped into ``[lower, lower + L)`` after every drift.
"""

import math

from numba import njit, prange

from grainflow.numerics.compile import parallel_and_serial
from grainflow.numerics.neighbors import minimum_image
from grainflow.registry import choices


@njit(cache=True, inline="always")
def _kick_one(i, velocity, angular_velocity, force, external, torque, mass, inertia, gravity,
              dt, has_external):
    """Particle i: ``v += ((F + F_ext)/m + g) dt``, ``w += T/I dt``."""
    inv_m = dt / mass[i]
    inv_i = dt / inertia[i]
    for d in range(3):
        f = force[i, d] + external[i, d] if has_external else force[i, d]
        velocity[i, d] += f * inv_m + gravity[d] * dt
        angular_velocity[i, d] += torque[i, d] * inv_i


def _kick(velocity, angular_velocity, force, external, torque, mass, inertia, gravity, dt):
    """``v += ((F + F_ext)/m + g) dt``, ``w += T/I dt`` for every particle; ``external``
    (N, 3) [N] (e.g. the fluid force) or an empty (0, 3) array for none."""
    has_external = external.shape[0] == velocity.shape[0]
    for i in prange(velocity.shape[0]):
        _kick_one(i, velocity, angular_velocity, force, external, torque, mass, inertia,
                  gravity, dt, has_external)


@njit(cache=True, inline="always")
def coordinate_fault(x, lower, upper, period, margin):
    """0 for a usable coordinate ``x`` [m], 1 when it is not finite, 2 when it lies outside
    [lower - margin, upper + margin] on a non-periodic axis (``period`` 0)."""
    if not math.isfinite(x):
        return 1
    if period == 0.0 and (x < lower - margin or x > upper + margin):
        return 2
    return 0


@njit(cache=True, inline="always")
def coordinate_check(x, reference, lower, upper, period, inv_period, margin):
    """``(fault, dx2)`` of one coordinate ``x`` [m]: ``coordinate_fault`` and the squared
    displacement from ``reference`` [m^2] (minimum image on a periodic axis)."""
    dx = minimum_image(x - reference, period, inv_period)
    return coordinate_fault(x, lower, upper, period, margin), dx * dx


@njit(cache=True, inline="always")
def _drift_one(i, position, velocity, lower, upper, period, inv_period, dt, path_length,
               rounding, reference, margin):
    """Particle i: ``x += v dt`` (periodic axes wrapped), ``path_length += |v| dt +
    rounding``; returns ``(fault, disp2)`` (any ``coordinate_fault`` of the new position,
    squared displacement from ``reference``)."""
    step2 = 0.0
    disp2 = 0.0
    faulty = 0
    for d in range(3):
        step = velocity[i, d] * dt
        x = position[i, d] + step
        if period[d] > 0.0:
            x -= period[d] * math.floor((x - lower[d]) / period[d])
        position[i, d] = x
        step2 += step * step
        fault, dx2 = coordinate_check(x, reference[i, d], lower[d], upper[d], period[d],
                                      inv_period[d], margin)
        if fault:
            faulty = 1
        disp2 += dx2
    path_length[i] += math.sqrt(step2) + rounding
    return faulty, disp2


def _kick_drift(velocity, angular_velocity, force, external, torque, mass, inertia, gravity,
                dt_kick, position, lower, upper, period, inv_period, dt, path_length,
                rounding, reference, margin, allowed2):
    """``_kick`` by ``dt_kick`` then the drift by ``dt``, particle by particle in one pass
    (the same arithmetic as a kick pass then a drift pass, so the same bits): ``x += v dt``
    then wrap periodic axes, and ``path_length += |v| dt + rounding`` [m] (each particle's
    travel bound, ``soft_sphere``: skipped tests; ``rounding`` covers the round-off of the
    position update).

    Returns ``(excess, first_bad)``: the largest ``|x - reference|^2 - allowed2[i]`` [m^2]
    (minimum image; ``reference`` the positions at the last neighbour-list build,
    ``allowed2`` each particle's squared half skin: the list is stale when it is > 0; -inf
    for no particles) and the lowest index of a particle whose new position is non-finite
    or outside the domain on a non-periodic axis by more than ``margin`` (``N`` when none;
    ``coordinate_fault``). One pass for the step's kick, drift and the list's rebuild
    test."""
    n = position.shape[0]
    has_external = external.shape[0] == n
    worst = -math.inf
    first_bad = n
    for i in prange(n):
        _kick_one(i, velocity, angular_velocity, force, external, torque, mass, inertia,
                  gravity, dt_kick, has_external)
        fault, disp2 = _drift_one(i, position, velocity, lower, upper, period, inv_period,
                                  dt, path_length, rounding, reference, margin)
        if fault:
            first_bad = min(first_bad, i)
        worst = max(worst, disp2 - allowed2[i])
    return worst, first_bad


kick, kick_serial = parallel_and_serial(_kick, cache=True)
kick_drift, kick_drift_serial = parallel_and_serial(_kick_drift, cache=True)

INTEGRATORS = choices("integrator", {
    "euler": "symplectic Euler (first order)",
    "velocity_verlet": "velocity Verlet (second order, the default)"})
