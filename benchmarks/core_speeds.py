"""How fast each core of this machine runs the same single-thread kernel, alone and together.

A static split of the work between two MPI ranks (one per core) runs each step at the pace
of the slower core: every collective (the DEM sub-step's two reductions, the pressure
solve's dot products) waits for it. This script measures how far apart the cores are. A
fixed Numba kernel (400,000 random reads of a 16 MB array with a square root each: the
pair pass's kind of memory access, about 2-4 ms) is timed again and again in one worker
process per core, pinned to it (``os.sched_setaffinity``): first each core alone, then all
cores at once, started on a common wall-clock instant. Reported per phase and core: the
median, 5th and 95th percentile of the call time; for the phase together, the ratio of each
core's mean call time to the fastest core's in windows of 0.2, 1 and 5 s, and the mean
absolute log of the core 0 / core 1 ratio (0.1 means the cores differ by about 10 %).
``results.json`` keeps these and the 1-s window ratios.

Usage (on an otherwise idle machine)::

    python benchmarks/core_speeds.py --seconds 30 --output benchmarks/core_speeds
"""

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np


def worker(core, seconds, start, output):
    """Pinned to ``core``, from wall-clock ``start`` for ``seconds``: (wall time, call
    seconds) of every call, as JSON to ``output``."""
    from numba import njit

    @njit(cache=False)
    def work(values, index):
        total = 0.0
        for k in range(index.size):
            j = index[k]
            total += np.sqrt(values[j] * values[j] + 1.0)
        return total

    os.sched_setaffinity(0, {core})
    values = np.random.default_rng(0).random(2_000_000)
    index = np.random.default_rng(1).integers(0, values.size, 400_000)
    work(values, index)  # compile
    while time.time() < start:
        pass
    calls = []
    while time.time() < start + seconds:
        t = time.perf_counter()
        work(values, index)
        calls.append((time.time(), time.perf_counter() - t))
    Path(output).write_text(json.dumps(calls))


def run_phase(cores, seconds, folder, label):
    """The workers of ``cores`` at once; returns {core: array (calls, 2)}."""
    start = time.time() + 6.0  # after every worker has compiled its kernel
    procs, files = [], {}
    for core in cores:
        files[core] = Path(folder) / f"{label}_core{core}.json"
        procs.append(subprocess.Popen([sys.executable, __file__, "--worker", str(core),
                                       str(seconds), repr(start), str(files[core])]))
    for p in procs:
        if p.wait() != 0:
            raise SystemExit(f"worker failed ({p.args})")
    return {core: np.array(json.loads(files[core].read_text())) for core in cores}


def percentiles(calls):
    ms = calls[:, 1] * 1e3
    return {"calls": int(ms.size), "median_ms": float(np.median(ms)),
            "p5_ms": float(np.percentile(ms, 5)), "p95_ms": float(np.percentile(ms, 95))}


def window_ratios(together, window):
    """Per window of ``window`` s: each core's mean call time over the fastest core's."""
    t0 = max(c[0, 0] for c in together.values())
    t1 = min(c[-1, 0] for c in together.values())
    rows = []
    for edge in np.arange(t0, t1 - window + 1e-9, window):
        means = {core: float(c[(c[:, 0] >= edge) & (c[:, 0] < edge + window), 1].mean())
                 for core, c in together.items()}
        fastest = min(means.values())
        rows.append({str(core): m / fastest for core, m in means.items()})
    return rows


def main(argv=None):
    argv = sys.argv[1:] if argv is None else argv
    if argv and argv[0] == "--worker":
        worker(int(argv[1]), float(argv[2]), float(argv[3]), argv[4])
        return 0
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=30.0, help="length of each phase")
    parser.add_argument("--output", default="runs/core_speeds")
    args = parser.parse_args(argv)
    cores = sorted(os.sched_getaffinity(0))
    if len(cores) < 2:
        parser.error("one core only: nothing to compare")
    folder = Path(args.output)
    folder.mkdir(parents=True, exist_ok=True)
    raw = tempfile.mkdtemp(prefix="core_speeds_")  # the calls (about 1 MB): not kept
    result = {"started": time.strftime("%Y-%m-%d %H:%M:%S"), "cores": cores,
              "seconds": args.seconds, "alone": {}, "together": {}}
    for core in cores:
        result["alone"][str(core)] = percentiles(
            run_phase([core], args.seconds, raw, "alone")[core])
    together = run_phase(cores, args.seconds, raw, "together")
    result["together"] = {str(c): percentiles(calls) for c, calls in together.items()}
    for window in (0.2, 1.0, 5.0):
        rows = window_ratios(together, window)
        slowest = [max(r.values()) for r in rows]
        result[f"slowest_over_fastest_{window:g}s"] = {
            "median": float(np.median(slowest)), "p95": float(np.percentile(slowest, 95)),
            "max": float(np.max(slowest)), "windows": len(rows)}
        if window == 1.0:
            result["windows_1s"] = rows
    a, b = together[cores[0]], together[cores[1]]
    edges = np.arange(max(a[0, 0], b[0, 0]), min(a[-1, 0], b[-1, 0]) - 0.2, 0.2)
    ratio = np.array([a[(a[:, 0] >= e) & (a[:, 0] < e + 0.2), 1].mean()
                      / b[(b[:, 0] >= e) & (b[:, 0] < e + 0.2), 1].mean() for e in edges])
    result["mean_abs_log_ratio_0.2s"] = float(np.mean(np.abs(np.log(ratio))))
    (folder / "results.json").write_text(json.dumps(result, indent=1))
    for phase in ("alone", "together"):
        for core, r in result[phase].items():
            print(f"{phase:>8} core {core}: median {r['median_ms']:.3f} ms per call "
                  f"(5-95 %: {r['p5_ms']:.3f}-{r['p95_ms']:.3f}), {r['calls']} calls")
    for window in (0.2, 1.0, 5.0):
        s = result[f"slowest_over_fastest_{window:g}s"]
        print(f"together, {window:g} s windows: slowest / fastest core median {s['median']:.3f},"
              f" 95 % {s['p95']:.3f}, max {s['max']:.3f} ({s['windows']} windows)")
    print(f"mean |log(core {cores[0]} / core {cores[1]})| over 0.2 s windows: "
          f"{result['mean_abs_log_ratio_0.2s']:.3f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
