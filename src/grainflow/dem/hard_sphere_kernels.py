"""Numba kernels of the time-driven hard-sphere collision model (``grainflow.dem.hard_sphere``).

Tiers as in the soft-sphere code: a pointwise impulse law (``collision_impulse``), pair and
wall collision routines, and one sweep driver ``resolve`` (parallel and serial builds) that
the launcher ``HardSphereCollisions.resolve`` calls once per time step.

Local names: ``i, j`` particles (``j < 0``: wall ``-1 - j``), ``n`` unit normal from i to j
(to the wall), ``g`` contact-point relative velocity ``v_i - v_j + (l_i w_i + l_j w_j) x n``,
``gn = g . n`` (> 0 approaching), ``tau`` time since first contact, ``l`` lever arms,
``m_eff`` = m*, ``m_tan`` tangential effective mass ``1/(1/m_i + 1/m_j + l_i^2/I_i +
l_j^2/I_j)`` (= 2/7 m* for solid spheres with l = r).

Race freedom: the collision list of a sweep is coloured greedily so that no particle appears
twice in a colour (63 colours, bit masks); the pairs of one colour are processed by a
``prange`` (each writes only its own two particles), colours one after another. Pairs that
find no free colour among the 63 go into an overflow colour processed serially. The colouring
follows the list order, which does not depend on the thread count, so results are bit-for-bit
reproducible for any number of threads.

Active set. A pair can only become a collision again after one of its particles was hit, so
only the first sweep of a ``resolve`` call scans all n rows of the (half) neighbour list.
The particles hit in a sweep form the next sweep's *active list* (built from the collided
pairs, in ascending index order, never by a loop over n), and the next candidate list holds
only the pairs with an active particle: for each active particle a, its own row, the pairs
(i, a) of rows it appears in (from a reverse CSR adjacency of the half list, built once per
``resolve`` call before the second sweep) whose owner i is inactive (an active owner lists
the pair in its own row, so no pair is listed twice), and its walls. A later sweep costs
O(active particles x neighbours + pairs), not O(n x neighbours).
"""

import math

import numpy as np
from numba import njit, prange

from grainflow.dem.soft_sphere import (P_EFFECTIVE_YOUNGS, P_FRICTION, P_RESTITUTION,
                                       P_TANGENTIAL_RESTITUTION, WALL_PLANE)
from grainflow.numerics.compile import parallel_and_serial
from grainflow.numerics.neighbors import minimum_image
from grainflow.physics.restitution import thornton_restitution_coefficient

#: colours with a bit in the per-particle mask; colour OVERFLOW_COLOUR is processed serially
PARALLEL_COLOURS = 63
OVERFLOW_COLOUR = 63
N_COLOURS = 64

#: below this many items a loop of ``resolve`` runs serially even in the parallel build
#: (a thread barrier costs 10 us - 1 ms on shared cores; late sweeps hold few pairs)
PARALLEL_MINIMUM = 2048

#: ``result`` entries written by ``resolve``
R_SWEEPS, R_COLLISIONS, R_STATUS, R_I, R_J, R_OVERLAP, R_APPROACH = range(7)
N_RESULT = 7


@njit(cache=True)
def collision_impulse(gx, gy, gz, nx, ny, nz, m_eff, m_tan, e, f, beta0):
    """Impulse on particle i of a binary collision with Coulomb friction [N s].

    ``J = -(1 + e) m* g_n n + J_t``; sticking when
    ``(1 + beta_0) m_t |v_t| <= f (1 + e) m* g_n``, then ``J_t = -(1 + beta_0) m_t v_t``
    (the contact point's tangential velocity becomes ``-beta_0 v_t``), else sliding,
    ``J_t = -f (1 + e) m* g_n t`` with ``t = v_t/|v_t|``. For solid spheres with lever arms
    equal to the radii ``m_t = (2/7) m*`` and the sticking test reads
    ``(1 + beta_0)|v_t| <= (7/2) f (1 + e) g_n`` (models.md 4.3; Walton 1993). Particle j
    receives ``-J``.

    Parameters
    ----------
    gx, gy, gz : float  contact-point relative velocity v_i - v_j + rotation [m/s]
    nx, ny, nz : float  unit normal from i to j
    m_eff : float  m* [kg];  m_tan : float  tangential effective mass [kg]
    e : float  normal restitution [-];  f : float  friction coefficient [-]
    beta0 : float  tangential restitution in [-1, 1] [-]

    Returns
    -------
    (Jx, Jy, Jz, sticking) : float, float, float, bool
    """
    gn = gx * nx + gy * ny + gz * nz
    tx = gx - gn * nx
    ty = gy - gn * ny
    tz = gz - gn * nz
    vt = math.sqrt(tx * tx + ty * ty + tz * tz)
    jn = (1.0 + e) * m_eff * gn
    if (1.0 + beta0) * m_tan * vt <= f * jn:
        c = -(1.0 + beta0) * m_tan
        return -jn * nx + c * tx, -jn * ny + c * ty, -jn * nz + c * tz, True
    c = -f * jn / vt
    return -jn * nx + c * tx, -jn * ny + c * ty, -jn * nz + c * tz, False


@njit(cache=True)
def _restitution(kind, table, mi, mj, gn, r_eff, m_eff, yield_pressure):
    if kind == 1:
        return thornton_restitution_coefficient(gn, table[mi, mj, P_EFFECTIVE_YOUNGS],
                                                yield_pressure, r_eff, m_eff)
    return table[mi, mj, P_RESTITUTION]


@njit(cache=True)
def _pair_test(i, j, position, velocity, radius, period, inv_period, tol_overlap, tol_velocity):
    """``(candidate, overlap, gn)`` of pair (i, j) in its current state."""
    dx = minimum_image(position[j, 0] - position[i, 0], period[0], inv_period[0])
    dy = minimum_image(position[j, 1] - position[i, 1], period[1], inv_period[1])
    dz = minimum_image(position[j, 2] - position[i, 2], period[2], inv_period[2])
    sigma = radius[i] + radius[j]
    d2 = dx * dx + dy * dy + dz * dz
    if d2 >= sigma * sigma or d2 == 0.0:
        return False, 0.0, 0.0
    dist = math.sqrt(d2)
    overlap = sigma - dist
    gn = ((velocity[i, 0] - velocity[j, 0]) * dx + (velocity[i, 1] - velocity[j, 1]) * dy
          + (velocity[i, 2] - velocity[j, 2]) * dz) / dist
    return overlap > tol_overlap * sigma, overlap, gn


@njit(cache=True)
def _wall_geometry(x, y, z, kind, g):
    """Distance from the centre to wall ``g`` and the unit normal towards the wall."""
    if kind == WALL_PLANE:
        dist = (x - g[0]) * g[3] + (y - g[1]) * g[4] + (z - g[2]) * g[5]
        return dist, -g[3], -g[4], -g[5]
    cx = min(max(x, g[0]), g[3]) - x
    cy = min(max(y, g[1]), g[4]) - y
    cz = min(max(z, g[2]), g[5]) - z
    dist = math.sqrt(cx * cx + cy * cy + cz * cz)
    if dist == 0.0:
        return 0.0, 0.0, 0.0, 0.0
    return dist, cx / dist, cy / dist, cz / dist


@njit(cache=True)
def _wall_test(i, w, position, velocity, radius, wall_type, wall_geometry, tol_overlap,
               tol_velocity):
    dist, nx, ny, nz = _wall_geometry(position[i, 0], position[i, 1], position[i, 2],
                                      wall_type[w], wall_geometry[w])
    if dist >= radius[i] or (nx == 0.0 and ny == 0.0 and nz == 0.0):
        return False, 0.0, 0.0
    overlap = radius[i] - dist
    gn = velocity[i, 0] * nx + velocity[i, 1] * ny + velocity[i, 2] * nz
    return overlap > tol_overlap * 2.0 * radius[i], overlap, gn


@njit(cache=True)
def _pair_candidate(i, j, fill, slot, position, velocity, radius, period, inv_period,
                    tol_overlap, tol_velocity, pair_i, pair_j):
    """1 if pair (i, j) is a candidate (stored at ``slot`` when ``fill``), else 0."""
    hit, overlap, gn = _pair_test(i, j, position, velocity, radius, period, inv_period,
                                  tol_overlap, tol_velocity)
    if not hit:
        return 0
    if fill:
        pair_i[slot] = i
        pair_j[slot] = j
    return 1


@njit(cache=True)
def _particle_candidates(a, fill, start, position, velocity, radius, neighbors, neighbor_count,
                         reverse_start, reverse_owner, wall_type, wall_geometry, period,
                         inv_period, tol_overlap, tol_velocity, active, pair_i, pair_j):
    """Count (``fill`` False) or store from ``start`` the candidate pairs of active particle a.

    Its own row, the pairs (i, a) of the rows it appears in (``reverse_start``,
    ``reverse_owner``) whose owner i is inactive (an active owner lists them itself), and its
    walls (j = -1 - wall). Call it with a literal ``fill``: inlined with a constant, each pass
    compiles to its own loop (measured: a run-time flag made the passes several times slower).
    """
    count = 0
    for k in range(neighbor_count[a]):
        count += _pair_candidate(a, neighbors[a, k], fill, start + count, position, velocity,
                                 radius, period, inv_period, tol_overlap, tol_velocity,
                                 pair_i, pair_j)
    for r in range(reverse_start[a], reverse_start[a + 1]):
        i = reverse_owner[r]
        if active[i] == 0:
            count += _pair_candidate(i, a, fill, start + count, position, velocity, radius,
                                     period, inv_period, tol_overlap, tol_velocity, pair_i,
                                     pair_j)
    for w in range(wall_type.shape[0]):
        hit, overlap, gn = _wall_test(a, w, position, velocity, radius, wall_type,
                                      wall_geometry, tol_overlap, tol_velocity)
        if hit:
            if fill:
                pair_i[start + count] = a
                pair_j[start + count] = -1 - w
            count += 1
    return count


@njit(cache=True)
def _build_reverse(neighbors, neighbor_count, reverse_start, reverse_owner, cursor):
    """Reverse (transposed) CSR adjacency of the half list: the owners i of the pairs (i, a)
    are ``reverse_owner[reverse_start[a]:reverse_start[a + 1]]``, in ascending row order."""
    n = neighbor_count.shape[0]
    reverse_start[:] = 0
    for i in range(n):
        for k in range(neighbor_count[i]):
            reverse_start[neighbors[i, k] + 1] += 1
    for a in range(n):
        reverse_start[a + 1] += reverse_start[a]
        cursor[a] = reverse_start[a]
    for i in range(n):
        for k in range(neighbor_count[i]):
            a = neighbors[i, k]
            reverse_owner[cursor[a]] = i
            cursor[a] += 1


@njit(cache=True)
def _offsets(count, start, items):
    """Exclusive prefix sum of ``count[:items]`` into ``start``; returns the total."""
    total = 0
    for q in range(items):
        start[q] = total
        total += count[q]
    return total


@njit(cache=True)
def _next_active(total, pair_i, pair_j, active, next_active, active_list, n_active):
    """The particles hit in this sweep (``next_active``, set by ``_collide``) become the active
    list, in ascending index order; the flags of the previous list are cleared. O(active +
    pairs). Returns the new list's length."""
    for q in range(n_active):
        active[active_list[q]] = 0
    count = 0
    for p in range(total):
        for x in (pair_i[p], pair_j[p]):
            if x >= 0 and next_active[x] != 0:
                next_active[x] = 0
                active[x] = 1
                active_list[count] = x
                count += 1
    active_list[:count].sort()
    return count


@njit(cache=True)
def _apply(i, j, jx, jy, jz, li, lj, nx, ny, nz, tau, velocity, angular_velocity, position,
           mass, inertia):
    """Apply impulse J to i (and -J to j >= 0); relocate by ``tau`` times the velocity change.

    The lever-arm torque on both partners is ``l (n x J)`` (see soft_sphere for the signs).
    """
    cx = ny * jz - nz * jy
    cy = nz * jx - nx * jz
    cz = nx * jy - ny * jx
    a = 1.0 / mass[i]
    b = li / inertia[i]
    velocity[i, 0] += jx * a
    velocity[i, 1] += jy * a
    velocity[i, 2] += jz * a
    angular_velocity[i, 0] += cx * b
    angular_velocity[i, 1] += cy * b
    angular_velocity[i, 2] += cz * b
    position[i, 0] += tau * jx * a
    position[i, 1] += tau * jy * a
    position[i, 2] += tau * jz * a
    if j >= 0:
        a = 1.0 / mass[j]
        b = lj / inertia[j]
        velocity[j, 0] -= jx * a
        velocity[j, 1] -= jy * a
        velocity[j, 2] -= jz * a
        angular_velocity[j, 0] += cx * b
        angular_velocity[j, 1] += cy * b
        angular_velocity[j, 2] += cz * b
        position[j, 0] -= tau * jx * a
        position[j, 1] -= tau * jy * a
        position[j, 2] -= tau * jz * a


@njit(cache=True)
def _separate(i, j, overlap, position, mass, period, inv_period):
    """Push an overlapping, non-approaching pair apart to contact, velocities unchanged.

    Displacements ``-delta m_j/(m_i + m_j) n`` and ``+delta m_i/(m_i + m_j) n`` keep the
    centre of mass (and the linear momentum) fixed.
    """
    dx = minimum_image(position[j, 0] - position[i, 0], period[0], inv_period[0])
    dy = minimum_image(position[j, 1] - position[i, 1], period[1], inv_period[1])
    dz = minimum_image(position[j, 2] - position[i, 2], period[2], inv_period[2])
    inv = 1.0 / math.sqrt(dx * dx + dy * dy + dz * dz)
    a = overlap * mass[j] / (mass[i] + mass[j]) * inv
    b = overlap * mass[i] / (mass[i] + mass[j]) * inv
    position[i, 0] -= a * dx
    position[i, 1] -= a * dy
    position[i, 2] -= a * dz
    position[j, 0] += b * dx
    position[j, 1] += b * dy
    position[j, 2] += b * dz
    return 1


@njit(cache=True)
def collide_pair(i, j, position, velocity, angular_velocity, radius, mass, inertia, material,
                 table, period, inv_period, dt, kind, yield_pressure, tol_overlap,
                 tol_velocity):
    """Resolve one particle pair if it still overlaps and approaches; returns 1 if it did.

    Back-track both particles along their pre-collision velocities to first contact,
    ``|x_ij - s u_ij| = r_i + r_j`` with ``u_ij = v_j - v_i`` (the exact root; ``delta/g_n``
    to first order); for ``s <= dt`` evaluate the impulse there (normal, lever arms, contact
    velocity) with ``tau = s``, else (an overlap older than the step) where they are with
    ``tau = delta/g_n``; then ``x <- x + tau (v' - v)``. A pair that overlaps without
    approaching is pushed apart instead (``_separate``).
    """
    hit, overlap, gn = _pair_test(i, j, position, velocity, radius, period, inv_period,
                                  tol_overlap, tol_velocity)
    if not hit:
        return 0
    if gn <= tol_velocity:
        return _separate(i, j, overlap, position, mass, period, inv_period)
    dx = minimum_image(position[j, 0] - position[i, 0], period[0], inv_period[0])
    dy = minimum_image(position[j, 1] - position[i, 1], period[1], inv_period[1])
    dz = minimum_image(position[j, 2] - position[i, 2], period[2], inv_period[2])
    ri = radius[i]
    rj = radius[j]
    sigma = ri + rj
    ux = velocity[j, 0] - velocity[i, 0]
    uy = velocity[j, 1] - velocity[i, 1]
    uz = velocity[j, 2] - velocity[i, 2]
    a = ux * ux + uy * uy + uz * uz
    b = dx * ux + dy * uy + dz * uz
    c = dx * dx + dy * dy + dz * dz - sigma * sigma
    s = (b + math.sqrt(max(b * b - a * c, 0.0))) / a
    tau = max(s, 0.0)
    persistent = tau > dt
    if persistent:  # overlap older than the step: impulse where they are (see hard_sphere)
        tau = 0.0
    for attempt in range(2):
        ex = dx - tau * ux
        ey = dy - tau * uy
        ez = dz - tau * uz
        dist = math.sqrt(ex * ex + ey * ey + ez * ez)
        nx = ex / dist
        ny = ey / dist
        nz = ez / dist
        delta = sigma - dist
        li = ri - 0.5 * delta
        lj = rj - 0.5 * delta
        wx = li * angular_velocity[i, 0] + lj * angular_velocity[j, 0]
        wy = li * angular_velocity[i, 1] + lj * angular_velocity[j, 1]
        wz = li * angular_velocity[i, 2] + lj * angular_velocity[j, 2]
        gx = -ux + (wy * nz - wz * ny)
        gy = -uy + (wz * nx - wx * nz)
        gz = -uz + (wx * ny - wy * nx)
        gn = gx * nx + gy * ny + gz * nz
        if gn > tol_velocity:
            break
        tau = 0.0  # not approaching along the back-tracked normal: collide where they are
        persistent = True
    if persistent:  # remove the overlap along n: the pair ends e * delta apart
        tau = delta / gn
    mi = material[i]
    mj = material[j]
    m_eff = mass[i] * mass[j] / (mass[i] + mass[j])
    m_tan = 1.0 / (1.0 / mass[i] + 1.0 / mass[j] + li * li / inertia[i] + lj * lj / inertia[j])
    e = _restitution(kind, table, mi, mj, gn, ri * rj / sigma, m_eff, yield_pressure)
    jx, jy, jz, stick = collision_impulse(gx, gy, gz, nx, ny, nz, m_eff, m_tan, e,
                                          table[mi, mj, P_FRICTION],
                                          table[mi, mj, P_TANGENTIAL_RESTITUTION])
    _apply(i, j, jx, jy, jz, li, lj, nx, ny, nz, tau, velocity, angular_velocity, position,
           mass, inertia)
    return 1


@njit(cache=True)
def collide_wall(i, w, position, velocity, angular_velocity, radius, mass, inertia, material,
                 wall_type, wall_geometry, wall_material, table, dt, kind, yield_pressure,
                 tol_overlap, tol_velocity):
    """Resolve particle i against wall w (infinite mass) if it overlaps and approaches.

    ``tau = delta/g_n`` (exact for a plane). For tau <= dt the impulse is evaluated at the
    back-tracked position, else where the particle is; lever arm = distance from the centre
    to the wall. A non-approaching overlap is moved out along the normal.
    """
    hit, overlap, gn = _wall_test(i, w, position, velocity, radius, wall_type, wall_geometry,
                                  tol_overlap, tol_velocity)
    if not hit:
        return 0
    if gn <= tol_velocity:  # overlapping, not approaching: move out along the normal
        dist, nx, ny, nz = _wall_geometry(position[i, 0], position[i, 1], position[i, 2],
                                          wall_type[w], wall_geometry[w])
        position[i, 0] -= overlap * nx
        position[i, 1] -= overlap * ny
        position[i, 2] -= overlap * nz
        return 1
    tau = overlap / gn
    persistent = tau > dt
    if persistent:
        tau = 0.0
    for attempt in range(2):
        dist, nx, ny, nz = _wall_geometry(position[i, 0] - tau * velocity[i, 0],
                                          position[i, 1] - tau * velocity[i, 1],
                                          position[i, 2] - tau * velocity[i, 2],
                                          wall_type[w], wall_geometry[w])
        lever = min(dist, radius[i])
        wx = lever * angular_velocity[i, 0]
        wy = lever * angular_velocity[i, 1]
        wz = lever * angular_velocity[i, 2]
        gx = velocity[i, 0] + (wy * nz - wz * ny)
        gy = velocity[i, 1] + (wz * nx - wx * nz)
        gz = velocity[i, 2] + (wx * ny - wy * nx)
        gn = gx * nx + gy * ny + gz * nz
        if gn > tol_velocity and lever > 0.0:
            break
        tau = 0.0
        persistent = True
    if persistent:
        tau = (radius[i] - lever) / gn
    mi = material[i]
    mw = wall_material[w]
    m_eff = mass[i]
    m_tan = 1.0 / (1.0 / mass[i] + lever * lever / inertia[i])
    e = _restitution(kind, table, mi, mw, gn, radius[i], m_eff, yield_pressure)
    jx, jy, jz, stick = collision_impulse(gx, gy, gz, nx, ny, nz, m_eff, m_tan, e,
                                          table[mi, mw, P_FRICTION],
                                          table[mi, mw, P_TANGENTIAL_RESTITUTION])
    _apply(i, -1, jx, jy, jz, lever, 0.0, nx, ny, nz, tau, velocity, angular_velocity,
           position, mass, inertia)
    return 1


@njit(cache=True)
def _colour(total, pair_i, pair_j, mask, colour, colour_start, order):
    """Greedy colouring: no particle twice in one colour; counting sort into ``order``."""
    counts = np.zeros(N_COLOURS, np.int64)
    for p in range(total):
        i = pair_i[p]
        j = pair_j[p]
        used = mask[i]
        if j >= 0:
            used |= mask[j]
        c = 0
        while c < PARALLEL_COLOURS and (used >> c) & 1:
            c += 1
        colour[p] = c
        counts[c] += 1
        if c < PARALLEL_COLOURS:
            bit = np.int64(1) << c
            mask[i] |= bit
            if j >= 0:
                mask[j] |= bit
    for p in range(total):
        mask[pair_i[p]] = 0
        if pair_j[p] >= 0:
            mask[pair_j[p]] = 0
    colour_start[0] = 0
    for c in range(N_COLOURS):
        colour_start[c + 1] = colour_start[c] + counts[c]
        counts[c] = colour_start[c]
    for p in range(total):
        c = colour[p]
        order[counts[c]] = p
        counts[c] += 1


def _resolve_py(position, velocity, angular_velocity, radius, mass, inertia, material,
                neighbors, neighbor_count, table, wall_type, wall_geometry, wall_material,
                period, inv_period, lower, dt, kind, yield_pressure, tol_overlap,
                tol_velocity, max_sweeps, active, next_active, active_list, reverse_start,
                reverse_owner, row_count, row_start, pair_i, pair_j, mask, colour,
                colour_start, order, result):
    """Sweep until no overlapping pair approaches, at most ``max_sweeps`` times.

    The first sweep tests every pair and wall contact; later ones only those of the
    particles hit in the previous sweep (``active_list``, see the module docstring).
    ``row_count`` and ``row_start`` are indexed by the position in ``active_list``.

    Writes ``result`` (R_* indices): sweeps, collisions, status (0 converged, 1 not), and
    for status 1 the first unresolved pair (i, j; j < 0 a wall), its overlap and approach
    speed. Positions on periodic axes are wrapped at the end.
    """
    n = position.shape[0]
    for i in prange(n):
        active[i] = 1
        next_active[i] = 0
        active_list[i] = i
        reverse_start[i + 1] = 0  # first sweep: no reverse pairs (every owner is active)
    reverse_start[0] = 0
    n_active = n
    sweeps = 0
    collisions = 0
    result[R_STATUS] = 0
    while True:
        if sweeps == 1:
            _build_reverse(neighbors, neighbor_count, reverse_start, reverse_owner, row_count)
        if n_active >= PARALLEL_MINIMUM:  # count, offsets, fill
            for q in prange(n_active):
                row_count[q] = _particle_candidates(active_list[q], False, 0, position, velocity,
                                                    radius, neighbors, neighbor_count,
                                                    reverse_start, reverse_owner, wall_type,
                                                    wall_geometry, period, inv_period,
                                                    tol_overlap, tol_velocity, active, pair_i,
                                                    pair_j)
            total = _offsets(row_count, row_start, n_active)
            if total >= PARALLEL_MINIMUM:
                for q in prange(n_active):
                    if row_count[q] > 0:
                        _particle_candidates(active_list[q], True, row_start[q], position,
                                             velocity, radius, neighbors, neighbor_count,
                                             reverse_start, reverse_owner, wall_type,
                                             wall_geometry, period, inv_period, tol_overlap,
                                             tol_velocity, active, pair_i, pair_j)
            else:
                for q in range(n_active):
                    if row_count[q] > 0:
                        _particle_candidates(active_list[q], True, row_start[q], position,
                                             velocity, radius, neighbors, neighbor_count,
                                             reverse_start, reverse_owner, wall_type,
                                             wall_geometry, period, inv_period, tol_overlap,
                                             tol_velocity, active, pair_i, pair_j)
        else:  # serially in one pass: the same list as count and fill
            total = 0
            for q in range(n_active):
                total += _particle_candidates(active_list[q], True, total, position, velocity,
                                              radius, neighbors, neighbor_count, reverse_start,
                                              reverse_owner, wall_type, wall_geometry, period,
                                              inv_period, tol_overlap, tol_velocity, active,
                                              pair_i, pair_j)
        if total == 0:
            break
        if sweeps >= max_sweeps:
            i = pair_i[0]
            j = pair_j[0]
            if j >= 0:
                hit, overlap, gn = _pair_test(i, j, position, velocity, radius, period,
                                              inv_period, tol_overlap, tol_velocity)
            else:
                hit, overlap, gn = _wall_test(i, -1 - j, position, velocity, radius, wall_type,
                                              wall_geometry, tol_overlap, tol_velocity)
            result[R_STATUS] = 1
            result[R_I] = i
            result[R_J] = j
            result[R_OVERLAP] = overlap
            result[R_APPROACH] = gn
            break
        _colour(total, pair_i, pair_j, mask, colour, colour_start, order)
        for c in range(N_COLOURS):
            lo = colour_start[c]
            hi = colour_start[c + 1]
            hits = 0
            if hi == lo:
                continue
            if c < PARALLEL_COLOURS and hi - lo >= PARALLEL_MINIMUM:
                for q in prange(lo, hi):
                    hits += _collide(order[q], pair_i, pair_j, position, velocity,
                                     angular_velocity, radius, mass, inertia, material, table,
                                     wall_type, wall_geometry, wall_material, period,
                                     inv_period, dt, kind, yield_pressure, tol_overlap,
                                     tol_velocity, next_active)
            else:
                for q in range(lo, hi):
                    hits += _collide(order[q], pair_i, pair_j, position, velocity,
                                     angular_velocity, radius, mass, inertia, material, table,
                                     wall_type, wall_geometry, wall_material, period,
                                     inv_period, dt, kind, yield_pressure, tol_overlap,
                                     tol_velocity, next_active)
            collisions += hits
        n_active = _next_active(total, pair_i, pair_j, active, next_active, active_list,
                                n_active)
        sweeps += 1
    for i in prange(n):
        for d in range(3):
            if period[d] > 0.0:
                position[i, d] -= period[d] * math.floor((position[i, d] - lower[d]) / period[d])
    result[R_SWEEPS] = sweeps
    result[R_COLLISIONS] = collisions


@njit(cache=True)
def _collide(p, pair_i, pair_j, position, velocity, angular_velocity, radius, mass, inertia,
             material, table, wall_type, wall_geometry, wall_material, period, inv_period, dt,
             kind, yield_pressure, tol_overlap, tol_velocity, next_active):
    i = pair_i[p]
    j = pair_j[p]
    if j >= 0:
        hit = collide_pair(i, j, position, velocity, angular_velocity, radius, mass, inertia,
                           material, table, period, inv_period, dt, kind, yield_pressure,
                           tol_overlap, tol_velocity)
        if hit:
            next_active[j] = 1
    else:
        hit = collide_wall(i, -1 - j, position, velocity, angular_velocity, radius, mass,
                           inertia, material, wall_type, wall_geometry, wall_material, table,
                           dt, kind, yield_pressure, tol_overlap, tol_velocity)
    if hit:
        next_active[i] = 1
    return hit


#: columns of the per-chunk contact summary (count, deepest overlap)
SUMMARY_COLUMNS = 2


def _contact_summary_py(position, radius, neighbors, neighbor_count, period, inv_period,
                        touch, buffer, chunk_bounds):
    """Per-chunk contact counts (column 0) and deepest overlaps (column 1) into ``buffer``
    (chunks, N, ``SUMMARY_COLUMNS``), zeroed first.

    A pair counts as in contact when its gap is below ``touch`` (r_i + r_j).
    """
    for c in prange(buffer.shape[0]):
        buf = buffer[c]
        buf[:, :] = 0.0
        for i in range(chunk_bounds[c], chunk_bounds[c + 1]):
            for k in range(neighbor_count[i]):
                j = neighbors[i, k]
                dx = minimum_image(position[j, 0] - position[i, 0], period[0], inv_period[0])
                dy = minimum_image(position[j, 1] - position[i, 1], period[1], inv_period[1])
                dz = minimum_image(position[j, 2] - position[i, 2], period[2], inv_period[2])
                sigma = radius[i] + radius[j]
                overlap = sigma - math.sqrt(dx * dx + dy * dy + dz * dz)
                if overlap > -touch * sigma:
                    buf[i, 0] += 1.0
                    buf[j, 0] += 1.0
                    if overlap > buf[i, 1]:
                        buf[i, 1] = overlap
                    if overlap > buf[j, 1]:
                        buf[j, 1] = overlap


def _reduce_summary_py(buffer, force, torque, max_overlap, contact_count):
    """Sum the chunk buffers of ``_contact_summary_py`` into per-particle contact counts and
    deepest overlaps; contact force and torque are zero (impulses act in ``resolve``)."""
    nchunk = buffer.shape[0]
    for i in prange(buffer.shape[1]):
        for d in range(3):
            force[i, d] = 0.0
            torque[i, d] = 0.0
        count = 0.0
        deepest = 0.0
        for c in range(nchunk):
            count += buffer[c, i, 0]
            deepest = max(deepest, buffer[c, i, 1])
        contact_count[i] = int(count)
        max_overlap[i] = deepest


def _wall_summary_py(position, radius, wall_type, wall_geometry, max_overlap):
    """Raise ``max_overlap`` by the particle-wall overlaps."""
    for i in prange(position.shape[0]):
        for w in range(wall_type.shape[0]):
            dist, nx, ny, nz = _wall_geometry(position[i, 0], position[i, 1], position[i, 2],
                                              wall_type[w], wall_geometry[w])
            if nx == 0.0 and ny == 0.0 and nz == 0.0:
                overlap = radius[i]  # centre inside a box obstacle
            else:
                overlap = radius[i] - dist
            if overlap > max_overlap[i]:
                max_overlap[i] = overlap


resolve, resolve_serial = parallel_and_serial(_resolve_py, cache=True)
contact_summary, contact_summary_serial = parallel_and_serial(_contact_summary_py, cache=True)
wall_summary, wall_summary_serial = parallel_and_serial(_wall_summary_py, cache=True)
reduce_summary, reduce_summary_serial = parallel_and_serial(_reduce_summary_py, cache=True)
