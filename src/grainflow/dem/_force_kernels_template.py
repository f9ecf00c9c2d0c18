"""Template of the soft-sphere force kernels; compiled once per choice of contact laws.

``grainflow.dem.soft_sphere.build_force_kernels`` copies this file into the kernel cache
directory with the block between the ``laws`` markers replaced by the chosen laws, imports
the copy and so lets Numba cache the machine code of every law combination on disk (Numba
cannot cache kernels that close over their laws). The file is also valid as it stands (the
default laws below). The equations are in ``grainflow.dem.soft_sphere``.
"""

import math

from numba import njit, prange

from grainflow.dem.soft_sphere import (P_CLIPPED_DAMPING, P_DAMPING_FACTOR,
                                       P_EFFECTIVE_SHEAR, P_EFFECTIVE_YOUNGS, P_FRICTION, P_NORMAL_STIFFNESS,
                                       P_RESTITUTION, P_ROLLING_FRICTION,
                                       P_TANGENTIAL_DAMPING, P_TANGENTIAL_RESTITUTION,
                                       P_TANGENTIAL_STIFFNESS, WALL_PLANE, retest_threshold)
from grainflow.numerics.compile import parallel_and_serial
from grainflow.numerics.neighbors import minimum_image

# --- laws: begin ---
from grainflow.physics.contact.normal import linear_spring_dashpot as normal_law
from grainflow.physics.contact.tangential import model_a_limited as tangential_law
from grainflow.physics.contact.rolling import no_rolling_resistance as rolling_law

FASTMATH = False
CACHE = False
CLIP_NORMAL = False
# --- laws: end ---


@njit(inline="always", fastmath=FASTMATH)
def contact(s0, s1, s2, overlap, nx, ny, nz, vcx, vcy, vcz, wrx, wry, wrz,
            effective_mass, effective_radius, table, mi, mj, dt):
    """Force on i, ``n x F_t``, rolling torque on i, new state. The normal force (spring and
    dashpot) is clipped at zero if ``CLIP_NORMAL``, before the friction bound and the rolling
    torque take it; the normal law then takes the damping factor of ``P_CLIPPED_DAMPING``."""
    vn = vcx * nx + vcy * ny + vcz * nz
    vtx = vcx - vn * nx
    vty = vcy - vn * ny
    vtz = vcz - vn * nz
    # the clipped law's damping is calibrated for the clip (P_CLIPPED_DAMPING, set by DEMModel)
    fn, kn_tangent = normal_law(overlap, vn, effective_mass, effective_radius,
                                table[mi, mj, P_NORMAL_STIFFNESS],
                                table[mi, mj, P_CLIPPED_DAMPING if CLIP_NORMAL
                                      else P_DAMPING_FACTOR],
                                table[mi, mj, P_EFFECTIVE_YOUNGS],
                                table[mi, mj, P_RESTITUTION])
    if CLIP_NORMAL and fn < 0.0:
        fn = 0.0
    ftx, fty, ftz, s0, s1, s2 = tangential_law(
        s0, s1, s2, vtx, vty, vtz, nx, ny, nz, fn, vn, overlap, effective_mass,
        effective_radius, kn_tangent, table[mi, mj, P_TANGENTIAL_STIFFNESS],
        table[mi, mj, P_DAMPING_FACTOR], table[mi, mj, P_TANGENTIAL_DAMPING],
        table[mi, mj, P_FRICTION],
        table[mi, mj, P_EFFECTIVE_SHEAR], table[mi, mj, P_RESTITUTION],
        table[mi, mj, P_TANGENTIAL_RESTITUTION], dt)
    mrx, mry, mrz = rolling_law(wrx, wry, wrz, fn, effective_radius,
                                table[mi, mj, P_ROLLING_FRICTION])
    return (-fn * nx + ftx, -fn * ny + fty, -fn * nz + ftz,
            ny * ftz - nz * fty, nz * ftx - nx * ftz, nx * fty - ny * ftx,
            mrx, mry, mrz, s0, s1, s2)

def pair_kernel(position, velocity, angular_velocity, radius, mass, material, neighbors,
                row_start, history, retest, path_length, table, period, inv_period, dt,
                force, torque, contact_count, max_overlap, spill, band, chunk_bounds):
    """Pair forces over the packed half rows (``numerics.neighbors.PackedRows``: particle
    i's partners ``neighbors[row_start[i]:row_start[i + 1]]``, their springs ``history``
    and test thresholds ``retest`` alike), per particle range (``soft_sphere``, chunks): sums
    for the chunk's own particles go to ``force``, ``torque``, ``contact_count`` and
    ``max_overlap`` (overwritten), those for other chunks' particles to ``spill[c]``
    (zero on entry; ``band[c]`` the range of rows written) for ``add_spill``. A pair found
    apart by a gap g is not tested again until the two particles' path lengths have grown
    by g together (``retest[e]``; skipped tests): it cannot touch before."""
    nchunk = spill.shape[0]
    n = position.shape[0]
    for c in prange(nchunk):
        own_lo = chunk_bounds[c]
        own_hi = chunk_bounds[c + 1]
        for i in range(own_lo, own_hi):
            for d in range(3):
                force[i, d] = 0.0
                torque[i, d] = 0.0
            contact_count[i] = 0
            max_overlap[i] = 0.0
        buf = spill[c]
        band_lo = n
        band_hi = -1
        for i in range(own_lo, own_hi):
            ri = radius[i]
            mi = material[i]
            fxi = 0.0
            fyi = 0.0
            fzi = 0.0
            txi = 0.0
            tyi = 0.0
            tzi = 0.0
            touching = 0
            deepest = 0.0
            path_i = path_length[i]
            for e in range(row_start[i], row_start[i + 1]):
                j = neighbors[e]
                travel = path_i + path_length[j]
                if retest[e] > travel:
                    continue
                dx = minimum_image(position[j, 0] - position[i, 0], period[0], inv_period[0])
                dy = minimum_image(position[j, 1] - position[i, 1], period[1], inv_period[1])
                dz = minimum_image(position[j, 2] - position[i, 2], period[2], inv_period[2])
                d2 = dx * dx + dy * dy + dz * dz
                rj = radius[j]
                rsum = ri + rj
                if d2 >= rsum * rsum:
                    history[e, 0] = 0.0
                    history[e, 1] = 0.0
                    history[e, 2] = 0.0
                    retest[e] = retest_threshold(travel, math.sqrt(d2) - rsum, rsum)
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
                    history[e, 0], history[e, 1], history[e, 2], overlap,
                    nx, ny, nz, vcx, vcy, vcz,
                    angular_velocity[i, 0] - angular_velocity[j, 0],
                    angular_velocity[i, 1] - angular_velocity[j, 1],
                    angular_velocity[i, 2] - angular_velocity[j, 2],
                    m_eff, r_eff, table, mi, material[j], dt)
                history[e, 0] = s0
                history[e, 1] = s1
                history[e, 2] = s2
                fxi += fx
                fyi += fy
                fzi += fz
                txi += li * cx + mx
                tyi += li * cy + my
                tzi += li * cz + mz
                touching += 1
                deepest = max(deepest, overlap)
                if own_lo <= j < own_hi:
                    force[j, 0] -= fx
                    force[j, 1] -= fy
                    force[j, 2] -= fz
                    torque[j, 0] += lj * cx - mx
                    torque[j, 1] += lj * cy - my
                    torque[j, 2] += lj * cz - mz
                    contact_count[j] += 1
                    if overlap > max_overlap[j]:
                        max_overlap[j] = overlap
                else:
                    buf[j, 0] -= fx
                    buf[j, 1] -= fy
                    buf[j, 2] -= fz
                    buf[j, 3] += lj * cx - mx
                    buf[j, 4] += lj * cy - my
                    buf[j, 5] += lj * cz - mz
                    buf[j, 6] += 1.0
                    if overlap > buf[j, 7]:
                        buf[j, 7] = overlap
                    band_lo = min(band_lo, j)
                    band_hi = max(band_hi, j)
            force[i, 0] += fxi
            force[i, 1] += fyi
            force[i, 2] += fzi
            torque[i, 0] += txi
            torque[i, 1] += tyi
            torque[i, 2] += tzi
            contact_count[i] += touching
            if deepest > max_overlap[i]:
                max_overlap[i] = deepest
        band[c, 0] = band_lo
        band[c, 1] = band_hi + 1

def wall_kernel(position, velocity, angular_velocity, radius, mass, material, wall_type,
                wall_geometry, wall_material, wall_history, wall_retest, path_length, table,
                dt, force, torque, max_overlap):
    """Add wall forces to ``force``/``torque`` (after the pair forces are reduced). A
    particle whose nearest wall (static) was a gap g away is not tested again until its path
    length has grown by g (``wall_retest[i]``)."""
    n = position.shape[0]
    nw = wall_type.shape[0]
    for i in prange(n):
        if wall_retest[i] > path_length[i]:
            continue
        ri = radius[i]
        nearest = math.inf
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
            nearest = min(nearest, dist - ri)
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
        wall_retest[i] = retest_threshold(path_length[i], nearest, ri)


pair_kernels = parallel_and_serial(pair_kernel, fastmath=FASTMATH, cache=CACHE)
wall_kernels = parallel_and_serial(wall_kernel, fastmath=FASTMATH, cache=CACHE)
