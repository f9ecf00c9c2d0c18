"""The soft-sphere pair kernel (gather, vectorised block, scatter; ``dem/_force_kernels_template``)
against a plain Python pass over the same packed rows that calls the pointwise contact
function pair by pair, in the order of the rows (``soft_sphere`` module docstring: a chunk's
own sums, the other chunks' into its spill buffer, the buffers added chunk by chunk).

The two must agree bit for bit (IEEE arithmetic in the same order), for the serial and the
threaded build, one to three chunks, one pair type and two (the parameter gather), with rows
that straddle the blocks: the bed below has about 390 touching pairs, seven blocks of 64.
"""

import math

import numpy as np
import pytest

from grainflow.bench.dem import bench_bed
from grainflow.dem.forces import body_arguments, pair_row_arguments
from grainflow.dem.interactions import Material, PairParameters, pair_table
from grainflow.dem.soft_sphere import (BUFFER_COLUMNS, add_spill_serial, build_force_kernels,
                                       retest_threshold)
from grainflow.physics.contact.normal import linear_spring_dashpot
from grainflow.physics.contact.rolling import constant_torque
from grainflow.physics.contact.tangential import model_a_limited


def _two_materials_table():
    materials = [Material("a", 1131.0), Material("b", 2500.0)]
    return pair_table(materials, lambda i, j: PairParameters(
        800.0 + 300.0 * (i + j), 700.0 + 100.0 * i * j, 0.84 - 0.1 * (i + j), 0.35 - 0.05 * i,
        rolling_friction_coefficient=0.01 + 0.02 * j))


def _reference(args, contact):
    """The pair pass in Python: one pass over each chunk's rows, then the spill sums."""
    (position, velocity, omega, radius, mass, material, neighbors, row_start, history,
     retest, path_length, table, period, inv_period, dt, force, torque, contact_count,
     max_overlap, spill, band, bounds) = args
    n = position.shape[0]
    spill[:] = 0.0
    for c in range(spill.shape[0]):
        lo, hi = bounds[c], bounds[c + 1]
        force[lo:hi] = 0.0
        torque[lo:hi] = 0.0
        contact_count[lo:hi] = 0
        max_overlap[lo:hi] = 0.0
        for i in range(lo, hi):
            fi = [0.0, 0.0, 0.0]
            ti = [0.0, 0.0, 0.0]
            touching, deepest = 0, 0.0
            for e in range(row_start[i], row_start[i + 1]):
                j = neighbors[e]
                travel = path_length[i] + path_length[j]
                if retest[e] > travel:
                    continue
                d = [position[j, a] - position[i, a] for a in range(3)]
                d = [x - period[a] * math.floor(x * inv_period[a] + 0.5) for a, x in enumerate(d)]
                d2 = d[0] * d[0] + d[1] * d[1] + d[2] * d[2]
                ri, rj = radius[i], radius[j]
                rsum = ri + rj
                if d2 >= rsum * rsum:
                    history[e] = 0.0
                    retest[e] = retest_threshold(travel, math.sqrt(d2) - rsum, rsum)
                    continue
                dist = math.sqrt(d2)
                overlap = rsum - dist
                inv = 1.0 / dist
                nx, ny, nz = d[0] * inv, d[1] * inv, d[2] * inv
                li, lj = ri - 0.5 * overlap, rj - 0.5 * overlap
                ax, ay, az = (li * omega[i, a] + lj * omega[j, a] for a in range(3))
                vc = (velocity[i, 0] - velocity[j, 0] + (ay * nz - az * ny),
                      velocity[i, 1] - velocity[j, 1] + (az * nx - ax * nz),
                      velocity[i, 2] - velocity[j, 2] + (ax * ny - ay * nx))
                out = contact(history[e, 0], history[e, 1], history[e, 2], overlap, nx, ny, nz,
                              *vc, *(omega[i, a] - omega[j, a] for a in range(3)),
                              mass[i] * mass[j] / (mass[i] + mass[j]), ri * rj / rsum, table,
                              material[i], material[j], dt)
                f, cross, roll = out[0:3], out[3:6], out[6:9]
                history[e] = out[9:12]
                for a in range(3):
                    fi[a] += f[a]
                    ti[a] += li * cross[a] + roll[a]
                touching += 1
                deepest = max(deepest, overlap)
                if lo <= j < hi:
                    for a in range(3):
                        force[j, a] -= f[a]
                        torque[j, a] += lj * cross[a] - roll[a]
                    contact_count[j] += 1
                    max_overlap[j] = max(max_overlap[j], overlap)
                else:
                    for a in range(3):
                        spill[c, j, a] -= f[a]
                        spill[c, j, 3 + a] += lj * cross[a] - roll[a]
                    spill[c, j, 6] += 1.0
                    spill[c, j, 7] = max(spill[c, j, 7], overlap)
            for a in range(3):
                force[i, a] += fi[a]
                torque[i, a] += ti[a]
            contact_count[i] += touching
            max_overlap[i] = max(max_overlap[i], deepest)
    for c in range(spill.shape[0]):
        for i in range(n):
            force[i] += spill[c, i, 0:3]
            torque[i] += spill[c, i, 3:6]
            contact_count[i] += int(spill[c, i, 6])
            max_overlap[i] = max(max_overlap[i], spill[c, i, 7])


@pytest.fixture(scope="module")
def sheared_bed():
    """A 180-bead bed of radii 0.97-1.03 r (so that the two lever arms of a pair differ)
    after 400 steps, shaken and spun so that springs slide and the rolling torque acts:
    packed rows, springs and thresholds as the model holds them."""
    model = bench_bed((3, 5, 3))
    p = model.particles
    rng = np.random.default_rng(11)
    scale = rng.uniform(0.97, 1.03, p.count)
    p.radius[:] *= scale
    p.mass[:] *= scale ** 3
    p.inertia[:] *= scale ** 5
    p.velocity[:] += rng.normal(0.0, 0.05, p.velocity.shape)
    p.angular_velocity[:] = rng.normal(0.0, 20.0, (p.count, 3))
    model.run(400)
    return model


@pytest.mark.parametrize("build", ["serial", "parallel"])
@pytest.mark.parametrize("chunks", [1, 2, 3])
@pytest.mark.parametrize("pair_types", [1, 2])
def test_pair_kernel_equals_the_one_pass_reference_bit_for_bit(sheared_bed, build, chunks,
                                                               pair_types):
    model = sheared_bed
    kernels = build_force_kernels(linear_spring_dashpot, model_a_limited, constant_torque)
    pair_kernel = kernels[build][0]
    rows = model.neighbor_list.rows
    n = model.particles.count
    table = model.table if pair_types == 1 else _two_materials_table()
    material = (model.particles.material if pair_types == 1
                else (np.arange(n) % 3 == 0).astype(model.particles.material.dtype))
    position, velocity, omega, radius, mass, _ = body_arguments(model.particles)
    bounds = np.linspace(0, n, chunks + 1).astype(np.int64)
    results = []
    for run in ("kernel", "reference"):
        history = rows.history.copy()
        retest = np.zeros_like(rows.retest)  # every pair tested
        out = dict(force=np.zeros((n, 3)), torque=np.zeros((n, 3)),
                   count=np.zeros(n, model.contacts.contact_count.dtype),
                   deepest=np.zeros(n))
        spill = np.zeros((chunks, n if chunks > 1 else 0, BUFFER_COLUMNS))
        band = np.zeros((chunks, 2), np.int64)
        args = (position, velocity, omega, radius, mass, material,
                *pair_row_arguments(rows)[:2], history, retest, model.contacts.path_length,
                table, model.period, model.inv_period, model.dt, out["force"],
                out["torque"], out["count"], out["deepest"], spill, band, bounds)
        if run == "kernel":
            pair_kernel(*args)
            if chunks > 1:  # the chunks' spill sums, as SoftSphereForces adds them
                add_spill_serial(spill, band, out["force"], out["torque"], out["deepest"],
                                 out["count"])
        else:
            spill = np.zeros((chunks, n, BUFFER_COLUMNS))
            args = args[:19] + (spill,) + args[20:]
            _reference(args, kernels["contact"])
        results.append((out, history, retest))
    (kernel, k_history, k_retest), (reference, r_history, r_retest) = results
    touching = int(reference["count"].sum()) // 2
    assert touching > 4 * 64  # several blocks, rows straddling them
    assert np.any(np.abs(reference["torque"]) > 0.0)
    for key in ("force", "torque", "count", "deepest"):
        np.testing.assert_array_equal(kernel[key], reference[key], err_msg=key)
    np.testing.assert_array_equal(k_history, r_history)
    np.testing.assert_array_equal(k_retest, r_retest)
    # and the pass is a real one: Newton's third law sums the forces to zero (round-off)
    assert np.abs(kernel["force"].sum(axis=0)).max() < 1e-12 * np.abs(kernel["force"]).max() * n
