"""Soft-sphere pair and wall force kernels, built once per choice of contact laws.

``build_force_kernels(normal, tangential, rolling)`` composes three pointwise laws from
``grainflow.physics.contact`` into loop kernels (no per-contact branching on the model):

* particle-particle forces over **half** neighbour rows (each pair once, in the row of the
  particle with the smaller permanent id). The particle range is split into one chunk per
  thread; a chunk adds the pair force to both particles in its own buffer
  ``buffer[chunk, particle, :]``, and ``reduce_buffers`` sums the chunks. No thread writes
  another's memory, and the result depends only on the chunk count (so a restart is exact
  with the same thread count);
* particle-wall forces over the wall list (wall effective mass = particle mass).

Geometry (particle i, partner j, n the unit vector from i to j, delta the overlap)::

    lever arms   l_i = r_i - delta/2,  l_j = r_j - delta/2     (l_i + l_j = |x_j - x_i|)
    v_c = v_i - v_j + (l_i w_i + l_j w_j) x n,  v_n = v_c . n,  v_t = v_c - v_n n
    F_i = -F_n n + F_t = -F_j
    T_i = l_i n x F_t + M_roll,   T_j = l_j n x F_t - M_roll

With these lever arms the pair forces conserve linear and angular momentum exactly.

Pair parameter table ``table[mi, mj, :]`` columns are named by the ``P_*`` constants.
Wall geometry rows: plane ``(px, py, pz, nx, ny, nz)`` with n pointing into the domain;
outside box ``(lo_x, lo_y, lo_z, hi_x, hi_y, hi_z)``.
Buffer columns: force (0-2), torque (3-5), contact count (6), deepest overlap (7).
"""

import math

from numba import njit, prange

from grainflow.numerics.neighbors import minimum_image

P_NORMAL_STIFFNESS = 0
P_TANGENTIAL_STIFFNESS = 1
P_DAMPING_FACTOR = 2
P_FRICTION = 3
P_ROLLING_FRICTION = 4
P_EFFECTIVE_YOUNGS = 5
P_EFFECTIVE_SHEAR = 6
P_RESTITUTION = 7
P_TANGENTIAL_RESTITUTION = 8
N_PAIR_PARAMETERS = 9

WALL_PLANE = 0
WALL_BOX_OUTSIDE = 1

BUFFER_COLUMNS = 8

_KERNELS = {}


def _reduce_buffers(buffer, force, torque, max_overlap, contact_count):
    """Sum the chunk buffers into per-particle force, torque, contact count, overlap."""
    nchunk = buffer.shape[0]
    for i in prange(buffer.shape[1]):
        for d in range(3):
            f = 0.0
            t = 0.0
            for c in range(nchunk):
                f += buffer[c, i, d]
                t += buffer[c, i, 3 + d]
            force[i, d] = f
            torque[i, d] = t
        count = 0.0
        deepest = 0.0
        for c in range(nchunk):
            count += buffer[c, i, 6]
            deepest = max(deepest, buffer[c, i, 7])
        contact_count[i] = int(count)
        max_overlap[i] = deepest


reduce_buffers = njit(parallel=True, cache=True)(_reduce_buffers)
reduce_buffers_serial = njit(cache=True)(_reduce_buffers)


def build_force_kernels(normal_law, tangential_law, rolling_law, fastmath=False):
    """Return ``{"parallel": (pair, wall), "serial": (pair, wall)}`` kernels (cached).

    The serial build serves small systems, where thread start-up costs more than it saves.
    ``fastmath`` lets LLVM reorder floating-point arithmetic (faster; results then differ
    from the strict build in the last bits, and pair antisymmetry holds only to round-off).
    """
    key = (normal_law, tangential_law, rolling_law, fastmath)
    if key in _KERNELS:
        return _KERNELS[key]

    @njit(inline="always", fastmath=fastmath)
    def contact(s0, s1, s2, overlap, nx, ny, nz, vcx, vcy, vcz, wrx, wry, wrz,
                effective_mass, effective_radius, table, mi, mj, dt):
        """Force on i, ``n x F_t``, rolling torque on i, new state."""
        vn = vcx * nx + vcy * ny + vcz * nz
        vtx = vcx - vn * nx
        vty = vcy - vn * ny
        vtz = vcz - vn * nz
        fn, kn_tangent = normal_law(overlap, vn, effective_mass, effective_radius,
                                    table[mi, mj, P_NORMAL_STIFFNESS],
                                    table[mi, mj, P_DAMPING_FACTOR],
                                    table[mi, mj, P_EFFECTIVE_YOUNGS],
                                    table[mi, mj, P_RESTITUTION])
        ftx, fty, ftz, s0, s1, s2 = tangential_law(
            s0, s1, s2, vtx, vty, vtz, nx, ny, nz, fn, vn, overlap, effective_mass,
            effective_radius, kn_tangent, table[mi, mj, P_TANGENTIAL_STIFFNESS],
            table[mi, mj, P_DAMPING_FACTOR], table[mi, mj, P_FRICTION],
            table[mi, mj, P_EFFECTIVE_SHEAR], table[mi, mj, P_RESTITUTION],
            table[mi, mj, P_TANGENTIAL_RESTITUTION], dt)
        mrx, mry, mrz = rolling_law(wrx, wry, wrz, fn, effective_radius,
                                    table[mi, mj, P_ROLLING_FRICTION])
        return (-fn * nx + ftx, -fn * ny + fty, -fn * nz + ftz,
                ny * ftz - nz * fty, nz * ftx - nx * ftz, nx * fty - ny * ftx,
                mrx, mry, mrz, s0, s1, s2)

    def pair_kernel(position, velocity, angular_velocity, radius, mass, material, neighbors,
                    neighbor_count, history, table, period, inv_period, dt, buffer,
                    chunk_bounds):
        nchunk = buffer.shape[0]
        for c in prange(nchunk):
            buf = buffer[c]
            buf[:, :] = 0.0
            for i in range(chunk_bounds[c], chunk_bounds[c + 1]):
                ri = radius[i]
                mi = material[i]
                fxi = 0.0
                fyi = 0.0
                fzi = 0.0
                txi = 0.0
                tyi = 0.0
                tzi = 0.0
                touching = 0.0
                deepest = 0.0
                for k in range(neighbor_count[i]):
                    j = neighbors[i, k]
                    dx = minimum_image(position[j, 0] - position[i, 0], period[0], inv_period[0])
                    dy = minimum_image(position[j, 1] - position[i, 1], period[1], inv_period[1])
                    dz = minimum_image(position[j, 2] - position[i, 2], period[2], inv_period[2])
                    d2 = dx * dx + dy * dy + dz * dz
                    rj = radius[j]
                    rsum = ri + rj
                    if d2 >= rsum * rsum:
                        history[i, k, 0] = 0.0
                        history[i, k, 1] = 0.0
                        history[i, k, 2] = 0.0
                        continue
                    dist = math.sqrt(d2)
                    overlap = rsum - dist
                    inv = 1.0 / dist
                    nx = dx * inv
                    ny = dy * inv
                    nz = dz * inv
                    li = ri - 0.5 * overlap
                    lj = rj - 0.5 * overlap
                    ax = li * angular_velocity[i, 0] + lj * angular_velocity[j, 0]
                    ay = li * angular_velocity[i, 1] + lj * angular_velocity[j, 1]
                    az = li * angular_velocity[i, 2] + lj * angular_velocity[j, 2]
                    vcx = velocity[i, 0] - velocity[j, 0] + (ay * nz - az * ny)
                    vcy = velocity[i, 1] - velocity[j, 1] + (az * nx - ax * nz)
                    vcz = velocity[i, 2] - velocity[j, 2] + (ax * ny - ay * nx)
                    m_eff = mass[i] * mass[j] / (mass[i] + mass[j])
                    r_eff = ri * rj / rsum
                    fx, fy, fz, cx, cy, cz, mx, my, mz, s0, s1, s2 = contact(
                        history[i, k, 0], history[i, k, 1], history[i, k, 2], overlap,
                        nx, ny, nz, vcx, vcy, vcz,
                        angular_velocity[i, 0] - angular_velocity[j, 0],
                        angular_velocity[i, 1] - angular_velocity[j, 1],
                        angular_velocity[i, 2] - angular_velocity[j, 2],
                        m_eff, r_eff, table, mi, material[j], dt)
                    history[i, k, 0] = s0
                    history[i, k, 1] = s1
                    history[i, k, 2] = s2
                    fxi += fx
                    fyi += fy
                    fzi += fz
                    txi += li * cx + mx
                    tyi += li * cy + my
                    tzi += li * cz + mz
                    touching += 1.0
                    deepest = max(deepest, overlap)
                    buf[j, 0] -= fx
                    buf[j, 1] -= fy
                    buf[j, 2] -= fz
                    buf[j, 3] += lj * cx - mx
                    buf[j, 4] += lj * cy - my
                    buf[j, 5] += lj * cz - mz
                    buf[j, 6] += 1.0
                    if overlap > buf[j, 7]:
                        buf[j, 7] = overlap
                buf[i, 0] += fxi
                buf[i, 1] += fyi
                buf[i, 2] += fzi
                buf[i, 3] += txi
                buf[i, 4] += tyi
                buf[i, 5] += tzi
                buf[i, 6] += touching
                if deepest > buf[i, 7]:
                    buf[i, 7] = deepest

    def wall_kernel(position, velocity, angular_velocity, radius, mass, material, wall_type,
                    wall_geometry, wall_material, wall_history, table, dt, force, torque,
                    max_overlap):
        """Add wall forces to ``force``/``torque`` (after the pair forces are reduced)."""
        n = position.shape[0]
        nw = wall_type.shape[0]
        for i in prange(n):
            ri = radius[i]
            for w in range(nw):
                g = wall_geometry[w]
                if wall_type[w] == WALL_PLANE:
                    dist = ((position[i, 0] - g[0]) * g[3] + (position[i, 1] - g[1]) * g[4]
                            + (position[i, 2] - g[2]) * g[5])
                    nx = -g[3]
                    ny = -g[4]
                    nz = -g[5]
                else:
                    cx = min(max(position[i, 0], g[0]), g[3]) - position[i, 0]
                    cy = min(max(position[i, 1], g[1]), g[4]) - position[i, 1]
                    cz = min(max(position[i, 2], g[2]), g[5]) - position[i, 2]
                    dist = math.sqrt(cx * cx + cy * cy + cz * cz)
                    if dist > 0.0:
                        nx = cx / dist
                        ny = cy / dist
                        nz = cz / dist
                    else:
                        nx = 0.0
                        ny = 0.0
                        nz = 0.0
                if dist >= ri:
                    wall_history[i, w, 0] = 0.0
                    wall_history[i, w, 1] = 0.0
                    wall_history[i, w, 2] = 0.0
                    continue
                overlap = ri - dist
                lever = dist
                ax = lever * angular_velocity[i, 0]
                ay = lever * angular_velocity[i, 1]
                az = lever * angular_velocity[i, 2]
                vcx = velocity[i, 0] + (ay * nz - az * ny)
                vcy = velocity[i, 1] + (az * nx - ax * nz)
                vcz = velocity[i, 2] + (ax * ny - ay * nx)
                fx, fy, fz, cx, cy, cz, mx, my, mz, s0, s1, s2 = contact(
                    wall_history[i, w, 0], wall_history[i, w, 1], wall_history[i, w, 2],
                    overlap, nx, ny, nz, vcx, vcy, vcz,
                    angular_velocity[i, 0], angular_velocity[i, 1], angular_velocity[i, 2],
                    mass[i], ri, table, material[i], wall_material[w], dt)
                wall_history[i, w, 0] = s0
                wall_history[i, w, 1] = s1
                wall_history[i, w, 2] = s2
                force[i, 0] += fx
                force[i, 1] += fy
                force[i, 2] += fz
                torque[i, 0] += lever * cx + mx
                torque[i, 1] += lever * cy + my
                torque[i, 2] += lever * cz + mz
                if overlap > max_overlap[i]:
                    max_overlap[i] = overlap

    kernels = {
        "parallel": (njit(parallel=True, fastmath=fastmath)(pair_kernel),
                     njit(parallel=True, fastmath=fastmath)(wall_kernel)),
        "serial": (njit(fastmath=fastmath)(pair_kernel), njit(fastmath=fastmath)(wall_kernel)),
    }
    _KERNELS[key] = kernels
    return kernels
