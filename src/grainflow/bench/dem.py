"""``grainflow bench dem``: DEM throughput on the dense fluidized-bed particle bed.

The bed (issue 2, section 5): SSCP-I beads (d = 3.256 mm, 1131 kg/m^3), linear
spring-dashpot with tangential history (model A), e = 0.84, f = 0.35, k = 800 N/m,
dt = 2e-5 s, skin 0.5 mm, on an FCC lattice with nearest-neighbour distance 0.99 d, periodic
in x and z, floor wall at y = 0, gravity -y. Timed over ``steps`` after ``warmup`` steps.

``--model hard_sphere`` times the same bed with the time-driven hard-sphere model
(``grainflow.dem.hard_sphere``, same e, f) at its own, larger time step (default 10 x
2e-5 s), and the soft-sphere model A bed beside it, so particle-steps/s and simulated seconds
per wall second compare on one machine.

Started by ``mpiexec -n N`` (N > 1, the ``[mpi]`` extra installed), the same bed runs
decomposed over the N ranks (:func:`run_distributed_dem_bench`, ``dem.distributed``): every
rank builds the whole bed, takes its block and steps it; the rank-0 process reports the
wall time between two barriers around the timed steps, so the figures are those of the
slowest rank, and the state memory summed over the ranks.

``--repeat N`` (:func:`summarize_rounds`): N rounds, each a fresh bed with its own
warm-up and the same timed steps (the same work every round); with ``--model hard_sphere``
the hard- and soft-sphere beds alternate within each round. The summary reports the median,
min and max of particle-steps/s (and of the hard/soft ratio), so that a figure carries the
machine's spread.
"""

import math
import os
import platform
import time

import numba
import numpy as np

from grainflow.dem.distributed import DistributedDEM
from grainflow.dem.insertion import fcc_lattice
from grainflow.dem.interactions import Material, PairParameters, pair_table
from grainflow.dem.model import DEMModel
from grainflow.dem.particles import Particles
from grainflow.dem.walls import PlaneWall
from grainflow.numerics.neighbors import PackedRows
from grainflow.parallel.communicator import global_max, global_sum

DIAMETER = 3.256e-3
DENSITY = 1131.0

#: FCC cells (x, y vertical, z) for the named sizes; 4 particles per cell
SIZES = {"10k": (12, 19, 12), "100k": (25, 40, 25), "1M": (54, 86, 54)}


#: soft-sphere time step of the bed [s]; the hard-sphere default is HARD_SPHERE_DT_FACTOR x
SOFT_SPHERE_DT = 2e-5
HARD_SPHERE_DT_FACTOR = 10.0


def bench_bed(cells, tangential_model="A", fastmath=False, integrator="euler",
              collision_model="soft_sphere", dt=None, spacing_fraction=0.99):
    """Build the benchmark bed with ``cells`` FCC cells per axis (x, y, z).

    ``spacing_fraction``: nearest-neighbour distance / d (the hard-sphere comparison uses
    1.0: hard spheres cannot start 1 % overlapped everywhere, there is no spring to push out).
    """
    spacing = spacing_fraction * DIAMETER
    a = spacing * math.sqrt(2.0)
    cells = np.asarray(cells)
    positions = fcc_lattice(cells, spacing, (0.25 * a, 0.5 * DIAMETER, 0.25 * a))
    particles = Particles.from_spheres(positions, 0.5 * DIAMETER, DENSITY)
    table = pair_table([Material("bead", DENSITY)],
                       lambda i, j: PairParameters(800.0, 800.0, 0.84, 0.35))
    upper = (cells[0] * a, 2.0 * cells[1] * a + 0.05, cells[2] * a)
    if dt is None:
        dt = SOFT_SPHERE_DT * (HARD_SPHERE_DT_FACTOR if collision_model == "hard_sphere" else 1)
    return DEMModel(particles, table, [PlaneWall((0, 0, 0), (0, 1, 0))], (0, 0, 0), upper,
                    (True, False, True), (0, -9.81, 0), dt, tangential_model=tangential_model,
                    integrator=integrator, skin=0.5e-3, fastmath=fastmath,
                    collision_model=collision_model)


def state_bytes(model):
    """Bytes held in the model's per-particle arrays (state, lists, history, buffers; the
    soft-sphere pair pass's spill buffers, 8 doubles per particle and thread chunk when it
    runs in more than one chunk)."""
    total = sum(v.nbytes for v in model.particles.arrays().values())
    total += model.neighbor_list.nbytes  # the rows, the pairs and their springs, scratch
    for owner in (model, model.contacts):  # per-particle arrays of the model and its contacts
        for value in vars(owner).values():
            if isinstance(value, np.ndarray) and value.ndim \
                    and value.shape[0] == model.particles.count:
                total += value.nbytes
            elif isinstance(value, PackedRows):
                total += value.nbytes
    forces = getattr(model.collisions, "forces", None)  # soft spheres: the chunks' spill sums
    if forces is not None:
        total += forces.spill.nbytes
    return total


def resident_bytes():
    """Current resident set size of this process [bytes] (Linux; 0 elsewhere)."""
    try:
        with open("/proc/self/statm") as handle:
            return int(handle.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")
    except (OSError, ValueError, IndexError):
        return 0


def machine_label():
    """``"x86_64 <processor> N cpus"``: the machine a result was measured on."""
    return f"{platform.machine()} {platform.processor() or ''} {os.cpu_count()} cpus".strip()


def run_dem_bench(size="100k", steps=2000, warmup=500, tangential_model="A", fastmath=False,
                  integrator="euler", collision_model="soft_sphere", dt=None,
                  spacing_fraction=0.99, cells=None):
    """Time the bed; returns a dict of figures.

    ``cells``: FCC cells (x, y, z) instead of those of ``size`` (a tiny bed for tests; the
    ``size`` label is kept in the result).
    """
    rss_before = resident_bytes()
    build_start = time.perf_counter()
    model = bench_bed(SIZES[size] if cells is None else cells, tangential_model, fastmath,
                      integrator, collision_model, dt,
                      spacing_fraction)
    n = model.particles.count
    model.run(warmup)
    build_wall = time.perf_counter() - build_start
    for key in model.timers:
        model.timers[key] = 0.0
    rebuilds = model.rebuild_count
    hard = model._hard
    if hard is not None:
        for key in hard.stats:
            hard.stats[key] = 0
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
        "collision_model": collision_model, "dt": model.dt,
        "spacing_fraction": spacing_fraction,
        "simulated_seconds_per_wall_second": steps * model.dt / wall,
        "max_overlap_fraction": float((model.max_overlap / (2 * model.particles.radius)).max()),
        "threads": numba.get_num_threads(),
        "machine": machine_label(),
    }
    if hard is not None:
        result["sweeps_per_step"] = hard.stats["sweeps"] / steps
        result["collisions_per_particle_step"] = hard.stats["collisions"] / (n * steps)
        result["tangential_model"] = "impulse"
    return result


def run_distributed_dem_bench(comm, size="100k", steps=2000, warmup=500, tangential_model="A",
                              fastmath=False, integrator="euler", cells=None, dims=None):
    """Time the soft-sphere bed decomposed over the ranks of ``comm`` (collective).

    Every rank builds the whole bed (:func:`bench_bed`) and a ``DistributedDEM`` of it; the
    warm-up and the timed steps are stepped on all ranks, the timed interval lies between two
    barriers. Returns the figures of :func:`run_dem_bench` that apply to a decomposed run
    (wall time, rates, rebuilds, contacts and state bytes per particle over all ranks) plus
    ``ranks``, ``decomposition`` and ``owned_imbalance`` (largest owned count over the mean,
    minus 1, at the end).
    """
    build_start = time.perf_counter()
    serial = bench_bed(SIZES[size] if cells is None else cells, tangential_model, fastmath,
                       integrator)
    model = DistributedDEM(serial, comm, dims=dims)
    n = model.particle_count
    for _ in range(warmup):
        model.step()
    comm.barrier()
    build_wall = time.perf_counter() - build_start
    rebuilds = model.rebuild_count
    start = time.perf_counter()
    for _ in range(steps):
        model.step()
    comm.barrier()
    wall = time.perf_counter() - start
    local = model.local
    owned = model.owned_count
    contacts = global_sum(comm, float(local.contact_count[:owned].sum()))
    counts = np.array(comm.allgather(owned), dtype=float)
    memory = global_sum(comm, float(state_bytes(local)))
    overlap = global_max(comm, float((local.max_overlap[:owned]
                                      / (2 * local.particles.radius[:owned])).max()))
    return {
        "size": size, "particles": n, "steps": steps, "warmup": warmup,
        "tangential_model": tangential_model, "fastmath": fastmath, "integrator": integrator,
        "wall_seconds": wall, "particle_steps_per_second": n * steps / wall,
        "ns_per_particle_step": wall / (n * steps) * 1e9,
        "wall_seconds_per_simulated_second": wall / (steps * model.dt),
        "simulated_seconds_per_wall_second": steps * model.dt / wall,
        "neighbor_rebuilds": model.rebuild_count - rebuilds,
        "contacts_per_particle": contacts / n,
        "state_bytes_per_particle": memory / n,
        "setup_and_warmup_seconds": build_wall,
        "collision_model": "soft_sphere", "dt": model.dt,
        "max_overlap_fraction": overlap,
        "ranks": comm.size, "decomposition": model.decomposition.describe(),
        "owned_imbalance": float(counts.max() / counts.mean() - 1.0),
        "migrations": int(global_sum(comm, model.migrations)),
        "threads": numba.get_num_threads(),
        "machine": machine_label(),
    }


def format_distributed_result(r):
    """One line of a decomposed bench (:func:`run_distributed_dem_bench`)."""
    return (f"{r['size']:>5} {r['particles']:>8d} particles on {r['ranks']} ranks (blocks "
            f"{r['decomposition']}, owned imbalance {r['owned_imbalance']:.2f})  "
            f"{r['particle_steps_per_second']:.3g} particle-steps/s  "
            f"({r['ns_per_particle_step']:.0f} ns each)  "
            f"{r['wall_seconds_per_simulated_second']:.3g} wall s per simulated s  "
            f"{r['contacts_per_particle']:.1f} contacts/particle  state "
            f"{r['state_bytes_per_particle']:.0f} B/particle  [{r['threads']} threads per "
            f"rank, {r['machine']}]")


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


def format_hard_sphere_comparison(hard, soft):
    """Hard- against soft-sphere lines of ``--model hard_sphere``."""
    lines = []
    for r in (hard, soft):
        extra = (f", {r['sweeps_per_step']:.1f} sweeps and "
                 f"{r['collisions_per_particle_step']:.2f} collisions per particle per step"
                 if "sweeps_per_step" in r else "")
        lines.append(f"{r['collision_model']:>11} {r['particles']:>8d} particles  dt = "
                     f"{r['dt']:.3g} s  {r['particle_steps_per_second']:.3g} particle-steps/s  "
                     f"{r['simulated_seconds_per_wall_second']:.3g} simulated s per wall s  "
                     f"max overlap {r['max_overlap_fraction']:.2%} of d{extra}  "
                     f"[{r['threads']} threads, {r['machine']}]")
    ratio = hard["simulated_seconds_per_wall_second"] / soft["simulated_seconds_per_wall_second"]
    lines.append(f"hard/soft: {ratio:.3g}x simulated time per wall second, "
                 f"{hard['particle_steps_per_second'] / soft['particle_steps_per_second']:.3g}x "
                 f"particle-steps/s, dt ratio {hard['dt'] / soft['dt']:.3g}")
    return "\n".join(lines)


#: per-round figures kept in a repeated bench's ``rounds`` list
ROUND_KEYS = ("wall_seconds", "particle_steps_per_second", "ns_per_particle_step",
              "simulated_seconds_per_wall_second", "contacts_per_particle", "neighbor_rebuilds")


def summarize_rounds(rounds):
    """One result for N rounds of the same bed.

    The figures are those of the median round (by particle-steps/s; the lower middle one for
    an even N), plus ``repeat``, ``particle_steps_per_second_median`` / ``_min`` / ``_max``,
    ``ns_per_particle_step_median``, ``simulated_seconds_per_wall_second_median`` / ``_min`` /
    ``_max`` and ``rounds`` (the per-round figures of ``ROUND_KEYS``, in the order run).
    """
    rates = np.array([r["particle_steps_per_second"] for r in rounds])
    simulated = np.array([r["simulated_seconds_per_wall_second"] for r in rounds])
    order = np.argsort(rates, kind="stable")
    middle = int(order[(len(rounds) - 1) // 2])
    summary = dict(rounds[middle])
    summary.update({
        "repeat": len(rounds), "median_round": middle,
        "particle_steps_per_second_median": float(np.median(rates)),
        "particle_steps_per_second_min": float(rates.min()),
        "particle_steps_per_second_max": float(rates.max()),
        "ns_per_particle_step_median": float(np.median(
            [r["ns_per_particle_step"] for r in rounds])),
        "simulated_seconds_per_wall_second_median": float(np.median(simulated)),
        "simulated_seconds_per_wall_second_min": float(simulated.min()),
        "simulated_seconds_per_wall_second_max": float(simulated.max()),
        "rounds": [{k: r[k] for k in ROUND_KEYS} for r in rounds],
    })
    return summary


def format_rounds(r):
    """Summary line of a repeated bench (:func:`summarize_rounds`)."""
    return (f"{r['size']:>5} {r['particles']:>8d} particles  median of {r['repeat']}: "
            f"{r['particle_steps_per_second_median']:.3g} particle-steps/s (min "
            f"{r['particle_steps_per_second_min']:.3g}, max "
            f"{r['particle_steps_per_second_max']:.3g}; "
            f"{r['ns_per_particle_step_median']:.0f} ns each)  "
            f"{r['simulated_seconds_per_wall_second_median']:.3g} simulated s per wall s  "
            f"[{r['threads']} threads, {r['machine']}]")


def summarize_hard_sphere_rounds(pairs):
    """``[(hard, soft), ...]`` of alternating rounds -> ``(hard summary, soft summary)``;
    the hard summary also carries the per-round ratio of simulated seconds per wall second,
    ``hard_over_soft_simulated_median`` / ``_min`` / ``_max`` (paired within each round)."""
    hard = summarize_rounds([h for h, _ in pairs])
    soft = summarize_rounds([s for _, s in pairs])
    ratio = np.array([h["simulated_seconds_per_wall_second"]
                      / s["simulated_seconds_per_wall_second"] for h, s in pairs])
    hard.update({"hard_over_soft_simulated_median": float(np.median(ratio)),
                 "hard_over_soft_simulated_min": float(ratio.min()),
                 "hard_over_soft_simulated_max": float(ratio.max())})
    return hard, soft


def format_hard_sphere_rounds(hard, soft):
    """Summary lines of ``--model hard_sphere --repeat N``."""
    lines = [f"{r['collision_model']:>11} median of {r['repeat']}: "
             f"{r['particle_steps_per_second_median']:.3g} particle-steps/s (min "
             f"{r['particle_steps_per_second_min']:.3g}, max "
             f"{r['particle_steps_per_second_max']:.3g})  "
             f"{r['simulated_seconds_per_wall_second_median']:.3g} simulated s per wall s"
             for r in (hard, soft)]
    lines.append(f"hard/soft over {hard['repeat']} alternating rounds: median "
                 f"{hard['hard_over_soft_simulated_median']:.3g}x simulated time per wall "
                 f"second (min {hard['hard_over_soft_simulated_min']:.3g}, max "
                 f"{hard['hard_over_soft_simulated_max']:.3g})")
    return "\n".join(lines)
