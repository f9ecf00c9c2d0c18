"""Cost of the history-force models: CPU time per particle-step and bytes per particle.

For each model and each elapsed step count n the history is first filled with synthetic
increments through ``commit`` (the same increment every step, slip speed fixed so Re and t_h
are constant), then a few full steps (``split`` + ``commit``) are timed at step n. Shortcuts
that leave the timed work unchanged, reported as ``filled_steps``:

- "reduced": the state after n steps is (S, t_h_prev, m) with m capped at N_h once the window
  is reached, so at most ``reduced_fill`` commits are made (enough to pass N_h);
- "window": once the ring buffer is full (``capacity`` = N_h + 1 increments) the state does
  not change shape or cost, so at most ``capacity`` commits are made;
- "basset", "mei-adrian": all n increments are committed (capacity = n + timed steps).

Combinations whose history buffers would exceed ``memory_limit_bytes`` or whose fill would
take more than ``max_fill_work`` particle-increments are skipped and reported as such.
Performance only: never pass/fail on time. Kernels run single-threaded.

``grainflow bench history --repeat N``: at each n every model is filled, then N rounds time
the models in turn (alternating); the median cost per particle-step is reported with its min
and max over the rounds.
"""

import math
import time

import numpy as np

from grainflow.physics.history import (HISTORY_TIME_CONSTANTS, history_time,
                                       make_history_model)


def _state_bytes(model, state, particles):
    return sum(state[k].nbytes for k in model.per_particle_keys) / particles


def _capacity(name, steps, timed_steps, window_steps):
    if name in ("basset", "mei-adrian"):
        return steps + timed_steps
    if name == "window":
        return min(steps + timed_steps, window_steps + 1)
    return None


def run_history_bench(particles=100_000, steps_list=(10, 100, 1000, 10000, 100000),
                      models=("basset", "window", "reduced"), timed_steps=3, dt=1e-4,
                      diameter=1e-3, fluid_density=1000.0, dynamic_viscosity=1e-3,
                      slip_speed=0.1, memory_limit_bytes=4e9, max_fill_work=2e9,
                      reduced_fill=1000, seed=0, rounds=1):
    """Time each history model per particle-step at several elapsed step counts.

    Parameters
    ----------
    particles : int
        Number of particles.
    steps_list : sequence of int
        Elapsed step counts n at which a step is timed.
    models : sequence of str
        History model names (``HISTORY_MODELS``).
    timed_steps : int
        Steps timed at each n (the fastest is reported).
    dt : float
        Step [s].
    diameter, fluid_density, dynamic_viscosity, slip_speed : float
        d [m], rho_f [kg/m^3], mu_f [Pa s], |U| [m/s] (defaults: Re = 100, t_h = 8.7 ms,
        N_h = 86 at dt = 1e-4 s).
    memory_limit_bytes : float
        Skip combinations whose state would exceed this [bytes].
    max_fill_work : float
        Skip combinations whose fill needs more particle-increments than this.
    reduced_fill : int
        Commits made for "reduced" before timing (at most n).
    seed : int
        Seed of the synthetic increments.
    rounds : int
        Rounds of timing (``--repeat``): at each n every model is filled first, then the
        rounds time the models in turn (alternating), each the fastest of ``timed_steps``.

    Returns
    -------
    list of dict
        One per (model, n): ``model``, ``steps``, ``particles``, ``skipped`` (reason or None),
        ``ns_per_particle_step``, ``bytes_per_particle``, ``filled_steps``, ``capacity``.
        With ``rounds > 1``: ``ns_per_particle_step`` is the median over the rounds, and
        ``rounds``, ``round_ns_per_particle_step``, ``ns_per_particle_step_median`` / ``_min``
        / ``_max`` and ``particle_steps_per_second_median`` / ``_min`` / ``_max`` are added.
    """
    if int(rounds) < 1:
        raise ValueError(f"bench history --repeat = {rounds!r}: must be an integer >= 1")
    rounds = int(rounds)
    rng = np.random.default_rng(seed)
    du = rng.normal(scale=1e-6, size=(particles, 3))
    speed = np.full(particles, float(slip_speed))
    reynolds = fluid_density * slip_speed * diameter / dynamic_viscosity
    a, b = HISTORY_TIME_CONSTANTS["dorgan-loth"]
    t_h = history_time(reynolds, diameter, dynamic_viscosity / fluid_density, a, b)
    window_steps = max(1, int(t_h / dt)) if math.isfinite(t_h) else max(steps_list)
    args = (diameter, fluid_density, dynamic_viscosity, dt)
    timed_total = timed_steps * rounds  # steps each state advances while timed

    for name in models:
        # compile outside the timings
        warm = make_history_model(name, **({"capacity": 4} if name in
                                           ("basset", "mei-adrian", "window") else {}))
        ws = warm.init_state(2, dt)
        warm.split(ws, *args)
        warm.commit(ws, du[:2], speed[:2], *args)

    rows = {}
    for steps in steps_list:
        # every model's state at step n is filled first, so that the rounds alternate models
        filled = []
        for name in models:
            row = {"model": name, "steps": int(steps), "particles": int(particles),
                   "skipped": None, "ns_per_particle_step": None, "bytes_per_particle": None,
                   "filled_steps": None, "capacity": None}
            rows[name, steps] = row
            capacity = _capacity(name, steps, timed_total, window_steps)
            row["capacity"] = capacity
            if capacity is not None:
                need = particles * (capacity * 3 * 8 + 24)
                if need > memory_limit_bytes:
                    row["skipped"] = (f"memory: {need / 1e9:.1f} GB > "
                                      f"{memory_limit_bytes / 1e9:.1f} GB")
                    continue
                fill = min(steps, capacity) if name == "window" else steps
            else:
                fill = min(steps, reduced_fill)
            if fill * particles > max_fill_work:
                row["skipped"] = f"runtime: fill of {fill * particles:.1e} > {max_fill_work:.0e}"
                continue
            model = make_history_model(name, **({"capacity": capacity} if capacity else {}))
            state = model.init_state(particles, dt)
            for _ in range(fill):
                model.commit(state, du, speed, *args)
            row["filled_steps"] = int(fill)
            filled.append((row, model, state))
        costs = {id(row): [] for row, _, _ in filled}
        for _ in range(rounds):
            for row, model, state in filled:
                best = math.inf
                for _ in range(timed_steps):
                    start = time.perf_counter()
                    model.split(state, *args)
                    model.commit(state, du, speed, *args)
                    best = min(best, time.perf_counter() - start)
                costs[id(row)].append(best / particles * 1e9)
        for row, model, state in filled:
            cost = np.array(costs[id(row)])
            row["ns_per_particle_step"] = float(np.median(cost))
            row["bytes_per_particle"] = _state_bytes(model, state, particles)
            if rounds > 1:
                row.update(rounds=rounds, round_ns_per_particle_step=[float(c) for c in cost],
                           ns_per_particle_step_median=float(np.median(cost)),
                           ns_per_particle_step_min=float(cost.min()),
                           ns_per_particle_step_max=float(cost.max()),
                           particle_steps_per_second_median=float(np.median(1e9 / cost)),
                           particle_steps_per_second_min=float((1e9 / cost).min()),
                           particle_steps_per_second_max=float((1e9 / cost).max()))
        del filled
    return [rows[name, steps] for name in models for steps in steps_list]


def format_history_bench(results):
    """Plain-text table of :func:`run_history_bench` results (with ``rounds > 1``: the
    median cost and its min and max over the rounds)."""
    spread = any(r.get("rounds", 1) > 1 for r in results)
    extra = f"{'min':>9}{'max':>9}" if spread else ""
    lines = [f"{'model':<12}{'steps n':>10}{'ns/particle-step':>18}{extra}{'bytes/particle':>16}"
             f"{'filled':>9}  note"]
    for r in results:
        if r["skipped"]:
            dash = f"{'-':>9}{'-':>9}" if spread else ""
            lines.append(f"{r['model']:<12}{r['steps']:>10}{'-':>18}{dash}{'-':>16}{'-':>9}  "
                         f"skipped ({r['skipped']})")
        else:
            cells = (f"{r['ns_per_particle_step_min']:>9.1f}{r['ns_per_particle_step_max']:>9.1f}"
                     if spread else "")
            lines.append(f"{r['model']:<12}{r['steps']:>10}{r['ns_per_particle_step']:>18.1f}"
                         f"{cells}{r['bytes_per_particle']:>16.0f}{r['filled_steps']:>9}")
    if results:
        if spread:
            n = max(r.get("rounds", 1) for r in results)
            lines.append(f"particles = {results[0]['particles']}; time of one split + commit, "
                         f"single thread, median of {n} alternating rounds (each the fastest "
                         "of its timed steps), min / max over the rounds")
        else:
            lines.append(f"particles = {results[0]['particles']}; time of one split + commit, "
                         "single thread, fastest of the timed steps")
    return "\n".join(lines)
