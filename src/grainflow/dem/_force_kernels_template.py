"""Template of the soft-sphere force kernels; compiled once per choice of contact laws.

``grainflow.dem.soft_sphere.build_force_kernels`` copies this file into the kernel cache
directory with the block between the ``laws`` markers replaced by the chosen laws, imports
the copy and so lets Numba cache the machine code of every law combination on disk (Numba
cannot cache kernels that close over their laws). The file is also valid as it stands (the
default laws below). The equations are in ``grainflow.dem.soft_sphere``.
"""

import math

import numpy as np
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
def contact_with(s0, s1, s2, overlap, nx, ny, nz, vcx, vcy, vcz, wrx, wry, wrz,
                 effective_mass, effective_radius, normal_stiffness, normal_damping,
                 effective_youngs, restitution, tangential_stiffness, damping_factor,
                 tangential_damping, friction, effective_shear, tangential_restitution,
                 rolling_friction, dt):
    """:func:`contact` with the pair's parameters given one by one (``normal_damping``: the
    damping factor the normal law takes, ``P_CLIPPED_DAMPING`` if ``CLIP_NORMAL`` else
    ``P_DAMPING_FACTOR``): the form the vectorised block loop calls."""
    vn = vcx * nx + vcy * ny + vcz * nz
    vtx = vcx - vn * nx
    vty = vcy - vn * ny
    vtz = vcz - vn * nz
    fn, kn_tangent = normal_law(overlap, vn, effective_mass, effective_radius,
                                normal_stiffness, normal_damping, effective_youngs,
                                restitution)
    if CLIP_NORMAL and fn < 0.0:
        fn = 0.0
    ftx, fty, ftz, s0, s1, s2 = tangential_law(
        s0, s1, s2, vtx, vty, vtz, nx, ny, nz, fn, vn, overlap, effective_mass,
        effective_radius, kn_tangent, tangential_stiffness, damping_factor,
        tangential_damping, friction, effective_shear, restitution, tangential_restitution,
        dt)
    mrx, mry, mrz = rolling_law(wrx, wry, wrz, fn, effective_radius, rolling_friction)
    return (-fn * nx + ftx, -fn * ny + fty, -fn * nz + ftz,
            ny * ftz - nz * fty, nz * ftx - nx * ftz, nx * fty - ny * ftx,
            mrx, mry, mrz, s0, s1, s2)


@njit(inline="always", fastmath=FASTMATH)
def contact(s0, s1, s2, overlap, nx, ny, nz, vcx, vcy, vcz, wrx, wry, wrz,
            effective_mass, effective_radius, table, mi, mj, dt):
    """Force on i, ``n x F_t``, rolling torque on i, new state. The normal force (spring and
    dashpot) is clipped at zero if ``CLIP_NORMAL``, before the friction bound and the rolling
    torque take it; the normal law then takes the damping factor of ``P_CLIPPED_DAMPING``."""
    # the clipped law's damping is calibrated for the clip (P_CLIPPED_DAMPING, set by DEMModel)
    return contact_with(s0, s1, s2, overlap, nx, ny, nz, vcx, vcy, vcz, wrx, wry, wrz,
                        effective_mass, effective_radius, table[mi, mj, P_NORMAL_STIFFNESS],
                        table[mi, mj, P_CLIPPED_DAMPING if CLIP_NORMAL else P_DAMPING_FACTOR],
                        table[mi, mj, P_EFFECTIVE_YOUNGS], table[mi, mj, P_RESTITUTION],
                        table[mi, mj, P_TANGENTIAL_STIFFNESS], table[mi, mj, P_DAMPING_FACTOR],
                        table[mi, mj, P_TANGENTIAL_DAMPING], table[mi, mj, P_FRICTION],
                        table[mi, mj, P_EFFECTIVE_SHEAR],
                        table[mi, mj, P_TANGENTIAL_RESTITUTION],
                        table[mi, mj, P_ROLLING_FRICTION], dt)


# Block fields (``BLOCK`` contacts each, field f of contact k at ``f * BLOCK + k`` of one flat
# buffer: a constant stride lets LLVM prove the loop's reads and writes independent and
# vectorise it). Gathered inputs:
F_DX = 0          # separation x_j - x_i (3) [m], minimum image
F_D2 = 3          # its square [m^2]
F_RI = 4          # radii r_i, r_j [m]
F_RJ = 5
F_DV = 6          # v_i - v_j (3) [m/s]
F_WI = 9          # w_i (3), w_j (3) [rad/s]
F_WJ = 12
F_MI = 15         # masses m_i, m_j [kg]
F_MJ = 16
F_S = 17          # the pair's stored state (3)
F_PARAM = 20      # the pair's parameters in contact_with's order (11)
N_PARAM = 11
# results of contact_block:
F_FORCE = 31      # force on i (3) [N]
F_CROSS = 34      # n x F_t (3) [N]
F_ROLL = 37       # rolling torque on i (3) [N m]
F_STATE = 40      # new state (3)
F_LEVER = 43      # lever arms l_i, l_j [m]
F_OVERLAP = 45    # overlap [m]
N_FIELDS = 46
#: contacts per block: the buffer (46 x 64 x 8 B = 23.5 kB) stays in the L1 cache
BLOCK = 64


@njit(fastmath=FASTMATH, error_model="numpy", cache=CACHE)
def contact_block(count, work, dt):
    """The contacts of one block, from the gathered inputs to the results (field layout
    above), with the one-pass kernel's arithmetic in its order (so the same bits). No branch
    leaves the loop and every access has the constant stride ``BLOCK``, so LLVM vectorises it
    when the laws allow (``error_model="numpy"``: a division raises no Python exception, the
    check of which would keep the loop scalar; coincident centres give non-finite forces,
    which the model's position check reports)."""
    B = BLOCK
    for k in range(count):
        d2 = work[F_D2 * B + k]
        ri = work[F_RI * B + k]
        rj = work[F_RJ * B + k]
        rsum = ri + rj
        dist = math.sqrt(d2)
        overlap = rsum - dist
        inv = 1.0 / dist
        nx = work[F_DX * B + k] * inv
        ny = work[(F_DX + 1) * B + k] * inv
        nz = work[(F_DX + 2) * B + k] * inv
        li = ri - 0.5 * overlap
        lj = rj - 0.5 * overlap
        wix = work[F_WI * B + k]
        wiy = work[(F_WI + 1) * B + k]
        wiz = work[(F_WI + 2) * B + k]
        wjx = work[F_WJ * B + k]
        wjy = work[(F_WJ + 1) * B + k]
        wjz = work[(F_WJ + 2) * B + k]
        ax = li * wix + lj * wjx
        ay = li * wiy + lj * wjy
        az = li * wiz + lj * wjz
        vcx = work[F_DV * B + k] + (ay * nz - az * ny)
        vcy = work[(F_DV + 1) * B + k] + (az * nx - ax * nz)
        vcz = work[(F_DV + 2) * B + k] + (ax * ny - ay * nx)
        m_i = work[F_MI * B + k]
        m_j = work[F_MJ * B + k]
        P = F_PARAM * B + k
        (fx, fy, fz, cx, cy, cz, mx, my, mz, s0, s1, s2) = contact_with(
            work[F_S * B + k], work[(F_S + 1) * B + k], work[(F_S + 2) * B + k], overlap,
            nx, ny, nz, vcx, vcy, vcz, wix - wjx, wiy - wjy, wiz - wjz,
            m_i * m_j / (m_i + m_j), ri * rj / rsum,
            work[P], work[P + B], work[P + 2 * B], work[P + 3 * B], work[P + 4 * B],
            work[P + 5 * B], work[P + 6 * B], work[P + 7 * B], work[P + 8 * B],
            work[P + 9 * B], work[P + 10 * B], dt)
        # one store per field: a tuple indexed in a loop would keep the loop scalar
        work[F_FORCE * B + k] = fx
        work[(F_FORCE + 1) * B + k] = fy
        work[(F_FORCE + 2) * B + k] = fz
        work[F_CROSS * B + k] = cx
        work[(F_CROSS + 1) * B + k] = cy
        work[(F_CROSS + 2) * B + k] = cz
        work[F_ROLL * B + k] = mx
        work[(F_ROLL + 1) * B + k] = my
        work[(F_ROLL + 2) * B + k] = mz
        work[F_STATE * B + k] = s0
        work[(F_STATE + 1) * B + k] = s1
        work[(F_STATE + 2) * B + k] = s2
        work[F_LEVER * B + k] = li
        work[(F_LEVER + 1) * B + k] = lj
        work[F_OVERLAP * B + k] = overlap


@njit(inline="always")
def _gather_parameters(work, k, table, mi, mj):
    """Copy the parameters of pair type (mi, mj) into block slot k, in contact_with's order."""
    B = BLOCK
    P = F_PARAM * B + k
    work[P] = table[mi, mj, P_NORMAL_STIFFNESS]
    work[P + B] = table[mi, mj, P_CLIPPED_DAMPING if CLIP_NORMAL else P_DAMPING_FACTOR]
    work[P + 2 * B] = table[mi, mj, P_EFFECTIVE_YOUNGS]
    work[P + 3 * B] = table[mi, mj, P_RESTITUTION]
    work[P + 4 * B] = table[mi, mj, P_TANGENTIAL_STIFFNESS]
    work[P + 5 * B] = table[mi, mj, P_DAMPING_FACTOR]
    work[P + 6 * B] = table[mi, mj, P_TANGENTIAL_DAMPING]
    work[P + 7 * B] = table[mi, mj, P_FRICTION]
    work[P + 8 * B] = table[mi, mj, P_EFFECTIVE_SHEAR]
    work[P + 9 * B] = table[mi, mj, P_TANGENTIAL_RESTITUTION]
    work[P + 10 * B] = table[mi, mj, P_ROLLING_FRICTION]


@njit(inline="always", fastmath=FASTMATH)
def _flush_row(i, fxi, fyi, fzi, txi, tyi, tzi, touching, deepest, force, torque,
               contact_count, max_overlap):
    """Add particle i's row sums (its contacts as owner) to its per-particle sums."""
    force[i, 0] += fxi
    force[i, 1] += fyi
    force[i, 2] += fzi
    torque[i, 0] += txi
    torque[i, 1] += tyi
    torque[i, 2] += tzi
    contact_count[i] += touching
    if deepest > max_overlap[i]:
        max_overlap[i] = deepest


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
    by g together (``retest[e]``; skipped tests): it cannot touch before.

    Three passes per block of ``BLOCK`` touching pairs: the row walk tests the pairs and
    gathers the touching ones' inputs, :func:`contact_block` computes their forces
    (vectorised), the scatter adds them in the order gathered: the sums of one particle's
    row first, then, at the row's end, to the particle (the order of a single pass over the
    rows, so the bits do not depend on the blocks)."""
    nchunk = spill.shape[0]
    n = position.shape[0]
    B = BLOCK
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
        work = np.empty(N_FIELDS * B)
        one_pair_type = table.shape[0] == 1 and table.shape[1] == 1
        if one_pair_type:  # the parameters' fields hold the one pair type's, set once
            for k in range(B):
                _gather_parameters(work, k, table, 0, 0)
        entry = np.empty(B, np.int64)
        owner = np.empty(B, np.int64)
        partner = np.empty(B, np.int64)
        # the row being summed in the scatter (-1: none yet) and its sums
        current = -1
        fxi = 0.0
        fyi = 0.0
        fzi = 0.0
        txi = 0.0
        tyi = 0.0
        tzi = 0.0
        touching = 0
        deepest = 0.0
        i = own_lo
        e = row_start[own_lo] if own_hi > own_lo else 0
        while i < own_hi:
            # row walk: test the pairs, gather the touching ones until the block is full
            count = 0
            while i < own_hi and count < B:
                if e >= row_start[i + 1]:
                    i += 1
                    if i < own_hi:
                        e = row_start[i]
                    continue
                j = neighbors[e]
                travel = path_length[i] + path_length[j]
                if retest[e] > travel:
                    e += 1
                    continue
                dx = minimum_image(position[j, 0] - position[i, 0], period[0], inv_period[0])
                dy = minimum_image(position[j, 1] - position[i, 1], period[1], inv_period[1])
                dz = minimum_image(position[j, 2] - position[i, 2], period[2], inv_period[2])
                d2 = dx * dx + dy * dy + dz * dz
                ri = radius[i]
                rj = radius[j]
                rsum = ri + rj
                if d2 >= rsum * rsum:
                    history[e, 0] = 0.0
                    history[e, 1] = 0.0
                    history[e, 2] = 0.0
                    retest[e] = retest_threshold(travel, math.sqrt(d2) - rsum, rsum)
                    e += 1
                    continue
                k = count
                work[F_DX * B + k] = dx
                work[(F_DX + 1) * B + k] = dy
                work[(F_DX + 2) * B + k] = dz
                work[F_D2 * B + k] = d2
                work[F_RI * B + k] = ri
                work[F_RJ * B + k] = rj
                for d in range(3):
                    work[(F_DV + d) * B + k] = velocity[i, d] - velocity[j, d]
                    work[(F_WI + d) * B + k] = angular_velocity[i, d]
                    work[(F_WJ + d) * B + k] = angular_velocity[j, d]
                    work[(F_S + d) * B + k] = history[e, d]
                work[F_MI * B + k] = mass[i]
                work[F_MJ * B + k] = mass[j]
                if not one_pair_type:
                    _gather_parameters(work, k, table, material[i], material[j])
                entry[k] = e
                owner[k] = i
                partner[k] = j
                count += 1
                e += 1
            contact_block(count, work, dt)
            # scatter, in the order gathered
            for k in range(count):
                if owner[k] != current:
                    if current >= 0:
                        _flush_row(current, fxi, fyi, fzi, txi, tyi, tzi, touching,
                                   deepest, force, torque, contact_count, max_overlap)
                    current = owner[k]
                    fxi = 0.0
                    fyi = 0.0
                    fzi = 0.0
                    txi = 0.0
                    tyi = 0.0
                    tzi = 0.0
                    touching = 0
                    deepest = 0.0
                slot = entry[k]
                j = partner[k]
                fx = work[F_FORCE * B + k]
                fy = work[(F_FORCE + 1) * B + k]
                fz = work[(F_FORCE + 2) * B + k]
                cx = work[F_CROSS * B + k]
                cy = work[(F_CROSS + 1) * B + k]
                cz = work[(F_CROSS + 2) * B + k]
                mx = work[F_ROLL * B + k]
                my = work[(F_ROLL + 1) * B + k]
                mz = work[(F_ROLL + 2) * B + k]
                for d in range(3):
                    history[slot, d] = work[(F_STATE + d) * B + k]
                li = work[F_LEVER * B + k]
                lj = work[(F_LEVER + 1) * B + k]
                overlap = work[F_OVERLAP * B + k]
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
        if current >= 0:
            _flush_row(current, fxi, fyi, fzi, txi, tyi, tzi, touching, deepest, force,
                       torque, contact_count, max_overlap)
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
