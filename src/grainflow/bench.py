"""``grainflow bench dem``: DEM throughput on the dense fluidized-bed particle bed.

The bed (issue 2, section 5): SSCP-I beads (d = 3.256 mm, 1131 kg/m^3), linear
spring-dashpot with tangential history (model A), e = 0.84, f = 0.35, k = 800 N/m,
dt = 2e-5 s, skin 0.5 mm, on an FCC lattice with nearest-neighbour distance 0.99 d, periodic
in x and z, floor wall at y = 0, gravity -y. Timed over ``steps`` after ``warmup`` steps.
"""

import math
import os
import platform
import time

import numba
import numpy as np

from grainflow.dem.insertion import fcc_lattice
from grainflow.dem.interactions import Material, PairParameters, pair_table
from grainflow.dem.model import DEMModel
from grainflow.dem.particles import Particles
from grainflow.dem.walls import PlaneWall

DIAMETER = 3.256e-3
DENSITY = 1131.0

#: FCC cells (x, y vertical, z) for the named sizes; 4 particles per cell
SIZES = {"10k": (12, 19, 12), "100k": (25, 40, 25), "1M": (54, 86, 54)}


def bench_bed(cells, tangential_model="A", fastmath=False, integrator="euler"):
    """Build the benchmark bed with ``cells`` FCC cells per axis (x, y, z)."""
    spacing = 0.99 * DIAMETER
    a = spacing * math.sqrt(2.0)
    cells = np.asarray(cells)
    positions = fcc_lattice(cells, spacing, (0.25 * a, 0.5 * DIAMETER, 0.25 * a))
    particles = Particles.from_spheres(positions, 0.5 * DIAMETER, DENSITY)
    table = pair_table([Material("bead", DENSITY)],
                       lambda i, j: PairParameters(800.0, 800.0, 0.84, 0.35))
    upper = (cells[0] * a, 2.0 * cells[1] * a + 0.05, cells[2] * a)
    return DEMModel(particles, table, [PlaneWall((0, 0, 0), (0, 1, 0))], (0, 0, 0), upper,
                    (True, False, True), (0, -9.81, 0), 2e-5, tangential_model=tangential_model,
                    integrator=integrator, skin=0.5e-3, fastmath=fastmath)


def state_bytes(model):
    """Bytes held in the model's per-particle arrays (state, lists, history, buffers)."""
    total = sum(v.nbytes for v in model.particles.arrays().values())
    for value in vars(model).values():
        if isinstance(value, np.ndarray) and value.ndim and value.shape[0] == model.particles.count:
            total += value.nbytes
    if model._work:
        total += sum(v.nbytes for v in model._work.values())
    return total


def resident_bytes():
    """Current resident set size of this process [bytes] (Linux; 0 elsewhere)."""
    try:
        with open("/proc/self/statm") as handle:
            return int(handle.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")
    except (OSError, ValueError, IndexError):
        return 0


def run_dem_bench(size="100k", steps=2000, warmup=500, tangential_model="A", fastmath=False,
                  integrator="euler"):
    """Time the bed; returns a dict of figures."""
    rss_before = resident_bytes()
    build_start = time.perf_counter()
    model = bench_bed(SIZES[size], tangential_model, fastmath, integrator)
    n = model.particles.count
    model.run(warmup)
    build_wall = time.perf_counter() - build_start
    for key in model.timers:
        model.timers[key] = 0.0
    rebuilds = model.rebuild_count
    start = time.perf_counter()
    model.run(steps)
    wall = time.perf_counter() - start
    timed = sum(model.timers.values())
    rss_growth = resident_bytes() - rss_before
    result = {
        "size": size, "particles": n, "steps": steps, "warmup": warmup,
        "tangential_model": tangential_model, "fastmath": fastmath, "integrator": integrator,
        "wall_seconds": wall, "particle_steps_per_second": n * steps / wall,
        "ns_per_particle_step": wall / (n * steps) * 1e9,
        "wall_seconds_per_simulated_second": wall / (steps * model.dt),
        "share_neighbors": model.timers["neighbors"] / wall,
        "share_forces": model.timers["forces"] / wall,
        "share_integration": model.timers["integration"] / wall,
        "share_other": max(0.0, 1.0 - timed / wall),
        "neighbor_rebuilds": model.rebuild_count - rebuilds,
        "neighbor_width": model.neighbors.shape[1],
        "contacts_per_particle": float(model.contact_count.sum()) / n,
        "state_bytes_per_particle": state_bytes(model) / n,
        "rss_growth_bytes_per_particle": rss_growth / n,
        "setup_and_warmup_seconds": build_wall,
        "threads": numba.get_num_threads(),
        "machine": f"{platform.machine()} {platform.processor() or ''} "
                   f"{os.cpu_count()} cpus".strip(),
    }
    return result


def format_result(r):
    return (f"{r['size']:>5} {r['particles']:>8d} particles  {r['particle_steps_per_second']:.3g} "
            f"particle-steps/s  ({r['ns_per_particle_step']:.0f} ns each; neighbours "
            f"{r['share_neighbors']:.0%}, forces {r['share_forces']:.0%}, integration "
            f"{r['share_integration']:.0%}, other {r['share_other']:.0%})  "
            f"{r['wall_seconds_per_simulated_second']:.3g} wall s per simulated s  "
            f"{r['contacts_per_particle']:.1f} contacts/particle  state "
            f"{r['state_bytes_per_particle']:.0f} B/particle, RSS growth "
            f"{r['rss_growth_bytes_per_particle']:.0f} B/particle  [{r['threads']} threads, "
            f"{r['machine']}]")
