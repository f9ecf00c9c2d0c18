"""Where the DEM step's time goes on the 100k bed, against what the machine allows.

The bed of ``grainflow bench dem --size 100k`` after its warm-up and timed steps (2500 steps,
the state the bench ends in). Then, at one thread count:

* the step's parts, each timed alone on that state (median of ``--repeat`` rounds, each the
  mean of ``--calls`` calls): the kick-drift pass, the pair pass (walk, gather, vectorised
  contacts, scatter, spill sums), the wall pass, one neighbour-list build and one re-sort by
  cell, the last two spread over the steps between them as the run measured;
* the pair pass taken apart with copies of the kernel template in which a part is removed
  (the walk alone; the walk and the gather, with neither the contacts nor the scatter) and
  the block loop alone on a full block of 64 (its time per contact times the touching pairs
  stands for the contact arithmetic; the scatter is the rest): ns per row entry tested and
  per contact;
* the compulsory memory traffic of each pass (every array it reads or writes, once per step)
  in bytes per particle-step, and the time the machine's stream bandwidth (measured here,
  ``grainflow.bench.machine``) needs for it.

    NUMBA_NUM_THREADS=1 python benchmarks/dem_kernel_breakdown.py --output benchmarks/dem_breakdown

writes ``<output>/breakdown_<threads>t.json`` and ``.md``. A copy of the template per part
removed is compiled on the first run (a minute or two).
"""

import argparse
import importlib.util
import json
import os
import platform
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numba
import numpy as np

from grainflow.bench.dem import SIZES, bench_bed
from grainflow.bench.machine import run_machine_bench
from grainflow.dem.forces import body_arguments, pair_row_arguments

TEMPLATE = Path(__file__).resolve().parents[1] / "src/grainflow/dem/_force_kernels_template.py"
LAWS = ("from grainflow.physics.contact.tangential import model_a_limited as tangential_law",
        "from grainflow.physics.contact.tangential import model_a as tangential_law")
#: (name, [(old, new), ...]): template copies with one part of the pair pass removed
VARIANTS = {
    "kernel": [],
    "walk": [("                k = count\n                work[F_DX * B + k] = dx\n",
              "                e += 1\n                continue\n                k = count\n"
              "                work[F_DX * B + k] = dx\n")],
    "walk_gather": [("            contact_block(count, work, dt)\n", "            work[0] = dt\n"),
                    ("            for k in range(count):\n                if owner[k] != current:",
                     "            for k in range(0):\n                if owner[k] != current:")],
}


def _variant(name, edits, directory):
    source = TEMPLATE.read_text().replace(*LAWS)
    for old, new in edits:
        if source.count(old) != 1:
            raise RuntimeError(f"variant {name}: the template no longer has the text to edit")
        source = source.replace(old, new)
    path = Path(directory) / f"breakdown_{name}.py"
    path.write_text(source.replace("CACHE = False", "CACHE = True"))
    spec = importlib.util.spec_from_file_location(f"breakdown_{name}", path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    spec.loader.exec_module(module)
    return module


def _timed(function, calls, repeat, reset=None):
    """Median over ``repeat`` rounds of the mean seconds of ``calls`` calls."""
    rounds = []
    for _ in range(repeat):
        if reset:
            reset()
        start = time.perf_counter()
        for _ in range(calls):
            function()
        rounds.append((time.perf_counter() - start) / calls)
    return statistics.median(rounds), min(rounds), max(rounds)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--warmup", type=int, default=2500, help="steps before the timing")
    parser.add_argument("--steps", type=int, default=500, help="steps of the timed run")
    parser.add_argument("--calls", type=int, default=10)
    parser.add_argument("--repeat", type=int, default=7)
    parser.add_argument("--output", default="runs/dem_breakdown")
    args = parser.parse_args(argv)
    threads = numba.get_num_threads()
    model = bench_bed(SIZES["100k"])
    n = model.particles.count
    model.run(args.warmup)
    for key in model.timers:
        model.timers[key] = 0.0
    builds_before = model.rebuild_count
    start = time.perf_counter()
    model.run(args.steps)
    step_wall = (time.perf_counter() - start) / args.steps
    builds_per_step = (model.rebuild_count - builds_before) / args.steps
    lists = model.neighbor_list
    sorts_per_step = builds_per_step / lists.sort_every if lists.sort_every else 0.0
    forces = model.collisions.forces
    c = model.contacts
    rows = lists.rows
    history, retest = rows.history.copy(), rows.retest.copy()
    entries = int(rows.row_start[-1])
    tested = int(np.sum(retest[:entries] <= (c.path_length[np.repeat(np.arange(n), np.diff(
        rows.row_start))] + c.path_length[rows.neighbors[:entries]])))
    contacts = int(c.contact_count.sum()) // 2  # touching pairs (the wall pass counts none)

    def restore():
        rows.history[:] = history
        rows.retest[:] = retest

    def pair_arguments():
        return (*body_arguments(model.particles), *pair_row_arguments(rows), c.path_length,
                model.table, model.period, model.inv_period, model.dt, c.force, c.torque,
                c.contact_count, c.max_overlap, forces.spill, forces.band, model.chunk_bounds)

    parts = {}
    with tempfile.TemporaryDirectory() as directory:
        modules = {name: _variant(name, edits, directory) for name, edits in VARIANTS.items()}
        build = 0 if model.parallel else 1
        for name, module in modules.items():
            kernel = module.pair_kernels[build]
            arguments = pair_arguments()
            kernel(*arguments)
            parts[f"pair_{name}"] = _timed(lambda: kernel(*arguments), args.calls, args.repeat,
                                           restore)
        block = modules["kernel"].contact_block
        width = modules["kernel"].BLOCK
        work = np.empty(modules["kernel"].N_FIELDS * width)
        restore()
        parts["pair_model"] = _timed(lambda: forces.pair_forces(model), args.calls,
                                     args.repeat, restore)
        rng = np.random.default_rng(0)
        work[:] = rng.uniform(0.5, 1.0, work.size) * 1e-3
        block(width, work, model.dt)
        calls = max(1, args.calls * n // width)
        parts["block_alone"] = _timed(lambda: block(width, work, model.dt), calls, args.repeat)
    restore()
    if model.wall_type.size:
        parts["walls"] = _timed(lambda: forces.wall_forces(model), args.calls, args.repeat)
    p = model.particles
    saved = {name: getattr(p, name).copy() for name in ("position", "velocity",
                                                        "angular_velocity")}
    path = c.path_length.copy()

    def restore_motion():
        for name, values in saved.items():
            getattr(p, name)[:] = values
        c.path_length[:] = path

    def kick_drift():  # the kernel of DEMModel.kick_and_drift, without the rebuild it may start
        model._kick_drift_kernel(
            p.velocity, p.angular_velocity, c.force, np.zeros((0, 3)), c.torque, p.mass,
            p.inertia, model.gravity, model.dt, p.position, model.lower, model.upper,
            model.period, model.inv_period, model.dt, c.path_length, model.position_rounding,
            lists.position_at_build, model.escape_margin, lists.half_skin2)

    parts["kick_drift"] = _timed(kick_drift, args.calls, args.repeat, restore_motion)
    restore_motion()
    parts["build"] = _timed(lambda: lists.build(model.particles), 3, args.repeat)
    parts["sort"] = _timed(model._sort_by_cell, 1, args.repeat)
    model._rebuild(sort=False)
    machine = run_machine_bench(threads=[threads], repeats=3)["rows"][0]
    bandwidth = machine["stream_gb_per_second"] * 1e9

    # compulsory bytes per step (each array read or written once)
    f8, i4 = 8, 4
    pair_bytes = (n * (3 * 3 * f8 + 3 * f8 + i4 + f8)  # x, v, w; r, m, path; material; starts
                  + entries * (i4 + 2 * 3 * f8 + 2 * f8)  # partner; spring read+write; retest
                  + n * (6 * f8 + i4 + f8))  # force, torque, count, deepest written
    kick_bytes = n * (2 * 3 * 3 * f8 + 2 * 3 * f8 + 2 * f8 + 2 * 2 * f8 + 3 * f8 + f8)
    median = {k: v[0] for k, v in parts.items()}
    walk = median["pair_walk"]
    gather = median["pair_walk_gather"] - walk
    block_in_kernel = median["block_alone"] / width * contacts
    scatter = median["pair_kernel"] - median["pair_walk_gather"] - block_in_kernel
    result = {
        "threads": threads, "particles": n, "entries": entries, "entries_tested": tested,
        "pair_contacts": contacts,
        "step_seconds": step_wall, "builds_per_step": builds_per_step,
        "sorts_per_step": sorts_per_step,
        "parts_seconds": {k: {"median": v[0], "min": v[1], "max": v[2]} for k, v in parts.items()},
        "ns_per_entry_tested_walk": walk / max(tested, 1) * 1e9,
        "ns_per_contact_gather": gather / max(contacts, 1) * 1e9,
        "ns_per_contact_scatter": scatter / max(contacts, 1) * 1e9,
        "ns_per_contact_block_alone": median["block_alone"] / width * 1e9,
        "pair_bytes_per_particle": pair_bytes / n, "kick_drift_bytes_per_particle": kick_bytes / n,
        "stream_gb_per_second": machine["stream_gb_per_second"],
        "pair_memory_floor_seconds": pair_bytes / bandwidth,
        "kick_drift_memory_floor_seconds": kick_bytes / bandwidth,
        "machine": {"cpus": os.cpu_count(), "platform": platform.platform(),
                    "load_average": os.getloadavg()},
    }
    folder = Path(args.output)
    folder.mkdir(parents=True, exist_ok=True)
    stem = folder / f"breakdown_{threads}t"
    stem.with_suffix(".json").write_text(json.dumps(result, indent=2) + "\n")
    text = format_markdown(result)
    stem.with_suffix(".md").write_text(text)
    print(text, end="")
    return 0


def format_markdown(r):
    n = r["particles"]
    p = {k: v["median"] for k, v in r["parts_seconds"].items()}
    ns = lambda seconds: seconds / n * 1e9  # noqa: E731 (ns per particle-step)
    contact = r["ns_per_contact_block_alone"] * 1e-9 * r["pair_contacts"]
    per_step = {
        "kick-drift (integration, list check)": p["kick_drift"],
        "pair pass: walk (row entries tested, gaps kept)": p["pair_walk"],
        "pair pass: gather of the touching pairs' inputs":
            p["pair_walk_gather"] - p["pair_walk"],
        "pair pass: contact arithmetic (vectorised block)": contact,
        "pair pass: scatter of the results": p["pair_kernel"] - p["pair_walk_gather"] - contact,
        "pair pass: spill sums of the chunks": max(0.0, p["pair_model"] - p["pair_kernel"]),
        "walls": p.get("walls", 0.0),
        "neighbour build (spread over the steps)": p["build"] * r["builds_per_step"],
        "re-sort by cell (spread over the steps)": p["sort"] * r["sorts_per_step"],
    }
    lines = [f"# DEM step on the 100k bed, {r['threads']} thread(s)", "",
             f"{n} particles; {r['entries'] / n:.2f} row entries per particle, "
             f"{r['entries_tested'] / n:.2f} tested, {r['pair_contacts'] / n:.2f} touching "
             f"pairs per particle; {r['builds_per_step']:.4f} builds and "
             f"{r['sorts_per_step']:.4f} re-sorts per step. Whole step as run: "
             f"{ns(r['step_seconds']):.1f} ns per particle-step.", "",
             "| part | ns per particle-step | share of the sum |", "|---|---|---|"]
    total = sum(per_step.values())
    for name, seconds in per_step.items():
        lines.append(f"| {name} | {ns(seconds):.1f} | {seconds / total:.0%} |")
    lines.append(f"| sum of the parts | {ns(total):.1f} | |")
    lines += ["",
              f"- walk: {r['ns_per_entry_tested_walk']:.1f} ns per row entry tested; per touching "
              f"pair: gather {r['ns_per_contact_gather']:.1f} ns, contact arithmetic "
              f"{r['ns_per_contact_block_alone']:.1f} ns (the block loop alone), scatter "
              f"{r['ns_per_contact_scatter']:.1f} ns;",
              f"- compulsory memory traffic: pair pass {r['pair_bytes_per_particle']:.0f} B and "
              f"kick-drift {r['kick_drift_bytes_per_particle']:.0f} B per particle-step; at the "
              f"measured stream bandwidth ({r['stream_gb_per_second']:.1f} GB/s) that is "
              f"{ns(r['pair_memory_floor_seconds']):.1f} and "
              f"{ns(r['kick_drift_memory_floor_seconds']):.1f} ns per particle-step, against "
              f"{ns(p['pair_model']):.1f} and {ns(p['kick_drift']):.1f} measured.", ""]
    return "\n".join(lines)


if __name__ == "__main__":
    sys.exit(main())
