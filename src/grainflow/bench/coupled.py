"""``grainflow bench sscp1``: wall time per simulated second of a coupled case.

Builds the registered case (default ``sscp1``: 92,948 beads, 40 x 100 x 6 fluid cells,
10 sub-steps), runs ``warmup`` fluid steps (compilation, start-up), then times ``steps``
fluid steps and reports the wall time per simulated second with the split into fluid
(momentum / LES / pressure), coupling (interpolation, drag, deposition) and DEM
(neighbours / forces / integration), the particle-steps per second, the peak resident
memory and the machine. The bed starts from its packed state, so the first steps are the
start-up of fluidization; ``--from-run RUN_DIR`` starts from a run's checkpoint instead
(the developed bubbling bed: faster particles, so more neighbour-list rebuilds).
``profile = k`` also lists the ``k`` functions (Numba kernels included) that took the most
wall time inside the timed steps (``cProfile`` with a wall clock), in ms per fluid step.

``repeats = R`` times the same ``steps`` fluid steps R times, each from the state after the
warm-up (reloaded), and reports the median with the fastest and slowest: the work is the
same in every repetition, so their spread is the machine's (on the 2-core development
machine up to 25 % within minutes). The split is summed over all repetitions.
"""

from __future__ import annotations

import cProfile
import os
import platform
import pstats
import resource
import time
from pathlib import Path

import numba

from grainflow.cases import load_case
from grainflow.cases.coupled_builder import build_coupled
from grainflow.simulation.checkpoint import load_checkpoint


def kernel_profile(profiler, steps, top):
    """The ``top`` functions of a finished ``cProfile.Profile`` by their own time (not
    counting callees): ``[{"function", "calls_per_step", "ms_per_step", "share"}]`` with
    ``share`` the fraction of all profiled time, per step of ``steps``."""
    stats = pstats.Stats(profiler).stats
    total = sum(entry[2] for entry in stats.values())
    rows = []
    for (filename, line, name), (_, calls, own, _, _) in stats.items():
        where = f"{Path(filename).name}:{line}" if line else filename
        rows.append({"function": f"{name} ({where})", "calls_per_step": calls / steps,
                     "ms_per_step": 1e3 * own / steps,
                     "share": own / total if total > 0 else 0.0})
    rows.sort(key=lambda r: -r["ms_per_step"])
    return rows[:top]


def warmed_up_model(case, warmup, overrides=(), from_run=None, comm=None, dims=None):
    """The coupled model of ``case`` (or of ``from_run``'s ``config.toml`` at its
    ``checkpoint.npz``) with ``overrides``, ``warmup`` fluid steps on, its timers zeroed:
    ``(model, build seconds, simulated time of the start [s])``."""
    source = case if from_run is None else str(Path(from_run) / "config.toml")
    config = load_case(source, list(overrides))
    start = time.perf_counter()
    model, _ = build_coupled(config, comm=comm, dims=dims)
    build = time.perf_counter() - start
    simulated_start = 0.0
    if from_run is not None:
        state, _ = load_checkpoint(Path(from_run) / "checkpoint.npz")
        model.load_state_dict(state)
        simulated_start = model.time
    for _ in range(warmup):
        model.step()
    for timers in (model.timings, model.flow.timings, model.dem.timers):
        for key in timers:
            timers[key] = 0.0
    return model, build, simulated_start


def run_coupled_bench(case="sscp1", steps=10, warmup=3, overrides=(), from_run=None,
                      profile=0, repeats=1, comm=None, dims=None):
    """Time ``steps`` fluid steps of ``case`` after ``warmup``; returns a dict.

    ``from_run``: a run directory whose ``config.toml`` (with ``overrides``) is built and
    whose ``checkpoint.npz`` is loaded, to time a developed state (``case`` is then only
    its label). ``profile``: also list that many functions by their wall time in the
    timed steps (``kernel_profile``; the profiler adds a few per cent to the wall time).
    ``repeats``: time the same steps that many times from the reloaded post-warm-up state
    (module docstring); the reported wall time is their median. ``comm`` (more than one
    rank, ``mpiexec``): the model on ranks (``build_coupled(config, comm=..., dims=...)``),
    every timed part started together (a barrier) and its wall time the slowest rank's;
    the result (on every rank) adds ``ranks``, ``decomposition``, ``splits`` (the blocks'
    split positions at the end, in cells), ``rebalances`` (their moves,
    ``CoupledModel.rebalance``, warm-up included), ``rebalance_seconds`` (their wall time)
    and ``traffic`` (``_rank_traffic``)."""
    import numpy as np

    if int(repeats) < 1:
        raise ValueError(f"bench sscp1 --repeat = {repeats!r}: must be an integer >= 1")

    ranks = 1 if comm is None else comm.size
    model, build, simulated_start = warmed_up_model(case, warmup, overrides, from_run,
                                                    comm=comm if ranks > 1 else None,
                                                    dims=dims)
    start_state = None
    if repeats > 1:  # the whole state, on every rank
        state = model.state_dict()
        start_state = {k: np.array(v, copy=True) for k, v in state.items()} if ranks == 1 \
            else comm.bcast(state)
    profiler = cProfile.Profile(time.perf_counter) if profile else None
    traffic = getattr(comm, "traffic", None) if ranks > 1 else None
    walls, iterations = [], []  # the pressure iterations of each step's last solve
    for _ in range(int(repeats)):
        if start_state is not None:  # the same work in every repetition
            model.load_state_dict({k: v.copy() for k, v in start_state.items()})
        if ranks > 1:
            comm.barrier()
        if traffic is not None:
            traffic.reset()  # the last repetition's messages
        start = time.perf_counter()
        if profiler is not None:
            profiler.enable()
        for _ in range(steps):
            model.step()
            iterations.append(int(model.flow.pressure_solve_info.get("iterations", 0)))
        if profiler is not None:
            profiler.disable()
        elapsed = time.perf_counter() - start
        walls.append(elapsed if ranks == 1 else float(comm.allreduce(elapsed, "max")))
    wall = float(np.median(walls))
    simulated = steps * model.dt
    total_simulated = simulated * len(walls)
    n = model.particle_count
    per = {k: v / total_simulated for k, v in model.timings.items()}
    extra = {}
    if ranks > 1:
        split = model.flow.block.decomposition
        extra = {"ranks": ranks, "decomposition": split.describe(),
                 "splits": [list(v) for v in split.splits], "rebalances": model.rebalances,
                 "rebalance_seconds": model.rebalance_seconds,
                 "traffic": _rank_traffic(comm, traffic, steps, walls[-1])}
    return {
        **extra,
        "case": case, "from_run": None if from_run is None else str(from_run),
        "start_time": simulated_start, "end_time": model.time, "particles": n,
        "fluid_cells": model.flow.whole_grid.num_cells,
        "fluid_dt": model.dt, "substeps": model.substeps, "timed_fluid_steps": steps,
        "warmup_steps": warmup, "build_seconds": build,
        "wall_seconds_per_simulated_second": wall / simulated,
        "minutes_per_simulated_second": wall / simulated / 60.0,
        "repeats": len(walls),
        "repeat_minutes_per_simulated_second": [w / simulated / 60.0 for w in walls],
        "split_seconds_per_simulated_second": per,
        "fluid_split": {k: v / total_simulated for k, v in model.flow.timings.items()},
        "dem_split": {k: v / total_simulated for k, v in model.dem.timers.items()},
        "particle_steps_per_second": n * model.substeps * steps / wall,
        "pressure_iterations_mean": float(np.mean(iterations)),
        "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0,
        "machine": {"cores": os.cpu_count(), "numba_threads": numba.get_num_threads(),
                    "platform": platform.platform(), "load_average": os.getloadavg()},
        "kernels": kernel_profile(profiler, steps * len(walls), profile)
        if profiler is not None else [],
    }


def _rank_traffic(comm, traffic, steps, wall):
    """Per fluid step of the last timed repetition: every rank's messages sent, bytes
    sent and seconds inside MPI calls (``parallel.communicator.Traffic``), by kind of call
    and in total, as lists by rank, with the share of the wall time spent inside MPI
    (the waits for slower ranks included)."""
    totals = traffic.totals()
    mine = {"messages": totals["messages"] / steps, "bytes": totals["bytes"] / steps,
            "seconds": totals["seconds"] / steps,
            "by_kind": {k: {key: v[key] / steps for key in ("messages", "bytes", "seconds")}
                        for k, v in traffic.by_kind.items() if v["calls"]}}
    every = comm.allgather(mine)
    return {"per_fluid_step": {key: [r[key] for r in every]
                               for key in ("messages", "bytes", "seconds")},
            "by_kind_rank0": every[0]["by_kind"],
            "mpi_share": [r["seconds"] * steps / wall for r in every]}


def _spread(r):
    """`` (median of R; fastest a, slowest b min)`` for a repeated bench, else ``""``."""
    minutes = r.get("repeat_minutes_per_simulated_second", [])
    if len(minutes) < 2:
        return ""
    return (f", median of {len(minutes)}; fastest {min(minutes):.3g}, slowest "
            f"{max(minutes):.3g} min")


def _range(values, spec):
    """``"a"`` or ``"a-b"`` (smallest to largest) of ``values`` in ``spec``."""
    lo, hi = min(values), max(values)
    return f"{lo:{spec}}" if f"{lo:{spec}}" == f"{hi:{spec}}" else f"{lo:{spec}}-{hi:{spec}}"


def format_coupled_bench(r):
    s = r["split_seconds_per_simulated_second"]
    lines = [
        f"{r['case']}: {r['particles']} particles, {r['fluid_cells']} fluid cells, "
        f"fluid dt {r['fluid_dt']:.3g} s x {r['timed_fluid_steps']} steps "
        f"({r['substeps']} sub-steps), {r['machine']['numba_threads']} Numba threads, "
        f"load average {r['machine']['load_average'][0]:.1f}"
        + (f", from {r['from_run']} at t = {r['start_time']:.3g} s" if r.get("from_run") else
           ", from the case's start"),
        f"  wall time per simulated second: {r['wall_seconds_per_simulated_second']:.4g} s "
        f"({r['minutes_per_simulated_second']:.3g} min)" + _spread(r),
        "  split [s per simulated s]: " + ", ".join(f"{k} {v:.4g}" for k, v in s.items()),
        "  fluid: " + ", ".join(f"{k} {v:.4g}" for k, v in r["fluid_split"].items()),
        "  DEM: " + ", ".join(f"{k} {v:.4g}" for k, v in r["dem_split"].items()),
        f"  particle-steps/s {r['particle_steps_per_second']:.3g}, pressure iterations "
        f"{r['pressure_iterations_mean']:.1f} per solve, peak RSS "
        f"{r['peak_rss_mb']:.0f} MB, build {r['build_seconds']:.1f} s",
    ]
    if r.get("traffic"):
        t = r["traffic"]
        per = t["per_fluid_step"]
        moved = [f"{'xyz'[a]} {'/'.join(map(str, v))}" for a, v in enumerate(r["splits"])
                 if len(v) > 2]
        lines.append(f"  {r['ranks']} ranks (blocks {r['decomposition']}, split at "
                     f"{', '.join(moved)} cells; {r['rebalances']} rebalances, "
                     f"{r['rebalance_seconds']:.2f} s), per fluid step and "
                     f"rank: messages {_range(per['messages'], '.0f')}, sent "
                     f"{_range([b / 1e3 for b in per['bytes']], '.1f')} kB, inside MPI "
                     f"{_range([100 * m for m in t['mpi_share']], '.0f')} % of the wall time")
    if r.get("kernels"):
        step_ms = 1e3 * r["wall_seconds_per_simulated_second"] * r["fluid_dt"]
        lines.append(f"  most time per fluid step ({step_ms:.1f} ms, profiled):")
        lines += [f"    {k['ms_per_step']:8.2f} ms {100 * k['share']:5.1f} %  "
                  f"{k['calls_per_step']:6.1f} calls  {k['function']}" for k in r["kernels"]]
    return "\n".join(lines)
