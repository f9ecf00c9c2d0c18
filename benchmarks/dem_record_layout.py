"""The pair kernel on per-particle records against separate arrays, on the 100k bed.

The DEM keeps every particle field in its own array (``dem.particles``). A partner's state
is then six cache lines (position, radius, path length; velocity, spin, mass), which
docs/performance.md named as the likely limit of the pair pass. This script measures the
other layout without changing the engine: one 128-byte record per particle (64-byte
aligned; position, radius, path length and mass in the first cache line, velocity and spin
in the second), handed to the same kernel as strided views (Numba layout ``'A'``), so a
partner's state is two cache lines. The bed of ``grainflow bench dem --size 100k`` after
``--warmup`` steps; both layouts run the kernel alternately in one process, ``--rounds``
rounds of ``--calls`` calls each, on the same pair state (restored before each round); the
forces, torques and springs of the two are checked equal bit for bit first.

    NUMBA_NUM_THREADS=1 python benchmarks/dem_record_layout.py --output benchmarks/dem_record_layout

writes ``<output>/results_<threads>t.json``: ns per particle-step per round and layout,
their medians, min and max, and the per-round ratio (arrays / records time).
"""

import argparse
import json
import os
import platform
import statistics
import time
from pathlib import Path

import numba
import numpy as np

from grainflow.bench.dem import SIZES, bench_bed
from grainflow.dem.forces import pair_row_arguments


def aligned_records(count, width=16, alignment=64):
    """A ``(count, width)`` float64 array whose rows start on ``alignment``-byte lines."""
    raw = np.empty(count * width + alignment // 8)
    offset = (-raw.ctypes.data % alignment) // 8
    return raw[offset:offset + count * width].reshape(count, width)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--warmup", type=int, default=2500, help="steps before the timing")
    parser.add_argument("--rounds", type=int, default=7)
    parser.add_argument("--calls", type=int, default=10)
    parser.add_argument("--output", default="runs/dem_record_layout")
    args = parser.parse_args(argv)
    model = bench_bed(SIZES["100k"])
    model.run(args.warmup)
    p, c = model.particles, model.contacts
    rows = model.neighbor_list.rows
    forces = model.collisions.forces
    n = p.count
    history, retest = rows.history.copy(), rows.retest.copy()
    records = aligned_records(n)
    records[:, 0:3] = p.position
    records[:, 3] = p.radius
    records[:, 4] = c.path_length
    records[:, 5] = p.mass
    records[:, 8:11] = p.velocity
    records[:, 11:14] = p.angular_velocity
    layouts = {
        "arrays": (p.position, p.velocity, p.angular_velocity, p.radius, p.mass, p.material,
                   *pair_row_arguments(rows), c.path_length),
        "records": (records[:, 0:3], records[:, 8:11], records[:, 11:14], records[:, 3],
                    records[:, 5], p.material, *pair_row_arguments(rows), records[:, 4]),
    }
    tail = (model.table, model.period, model.inv_period, model.dt, c.force, c.torque,
            c.contact_count, c.max_overlap, forces.spill, forces.band, model.chunk_bounds)
    kernel = forces.pair_kernel

    def restore():
        rows.history[:] = history
        rows.retest[:] = retest

    results = {}
    for name, arguments in layouts.items():  # compiles each layout, checks the same bits
        restore()
        kernel(*arguments, *tail)
        results[name] = (c.force.copy(), c.torque.copy(), rows.history.copy())
    same = all(np.array_equal(a, b) for a, b in zip(results["arrays"], results["records"]))
    if not same:
        raise SystemExit("the two layouts give different forces: the comparison is void")
    times = {name: [] for name in layouts}
    for _ in range(args.rounds):
        for name, arguments in layouts.items():
            restore()
            start = time.perf_counter()
            for _ in range(args.calls):
                kernel(*arguments, *tail)
            times[name].append((time.perf_counter() - start) / args.calls / n * 1e9)
    ratios = [a / b for a, b in zip(times["arrays"], times["records"])]
    summary = {name: {"median": statistics.median(v), "min": min(v), "max": max(v)}
               for name, v in times.items()}
    out = {"threads": numba.get_num_threads(), "particles": n, "warmup_steps": args.warmup,
           "rounds": args.rounds, "calls": args.calls, "same_bits": same,
           "ns_per_particle_step": times, "summary": summary,
           "ratio_arrays_over_records": {"per_round": ratios,
                                         "median": statistics.median(ratios),
                                         "min": min(ratios), "max": max(ratios)},
           "machine": platform.processor() or platform.machine(), "cpus": os.cpu_count()}
    directory = Path(args.output)
    directory.mkdir(parents=True, exist_ok=True)
    path = directory / f"results_{out['threads']}t.json"
    path.write_text(json.dumps(out, indent=1) + "\n")
    for name, s in summary.items():
        print(f"{name:8s} {s['median']:.1f} ns per particle-step ({s['min']:.1f}-{s['max']:.1f})")
    r = out["ratio_arrays_over_records"]
    print(f"arrays / records time per round: median {r['median']:.3f} ({r['min']:.3f}-"
          f"{r['max']:.3f}) -> {path}")


if __name__ == "__main__":
    main()
