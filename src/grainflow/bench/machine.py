"""``grainflow bench machine``: how the cores of this machine scale, to read the other benches.

Two Numba kernels, each timed at 1, 2, ... threads (best of ``repeats``):

- *compute*: per element a chain of dependent multiply-adds and divisions (a Newton
  iteration for a square root) on values held in registers: no memory traffic, so it
  scales with the cores that really run in parallel;
- *stream*: ``b = 2 a + 1`` over two arrays of ``megabytes`` each (far above the last-level
  cache by default): bound by the memory bandwidth, reported as GB/s of bytes read plus
  written.

A machine whose compute kernel scales with the threads but whose stream kernel does not
is bandwidth-bound: kernels that sweep large particle arrays (the DEM of a 93k-bead bed)
will scale like the stream kernel, the arithmetic-heavy ones like the compute kernel.
"""

from __future__ import annotations

import os
import platform
import time

import numba
import numpy as np
from numba import njit, prange

#: Newton iterations per element of the compute kernel
NEWTON_ITERATIONS = 40


@njit(parallel=True, cache=True)
def _compute_kernel(n):
    """``sum_i sqrt(2 + i 1e-9)`` by ``NEWTON_ITERATIONS`` Newton steps per element."""
    total = 0.0
    for i in prange(n):
        a = 2.0 + i * 1e-9
        x = a
        for _ in range(NEWTON_ITERATIONS):
            x = 0.5 * (x + a / x)
        total += x
    return total


@njit(parallel=True, cache=True)
def _stream_kernel(a, b):
    for i in prange(a.size):
        b[i] = 2.0 * a[i] + 1.0


def _best(function, repeats):
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        function()
        times.append(time.perf_counter() - start)
    return min(times)


def run_machine_bench(threads=None, repeats=3, megabytes=160.0, elements=5_000_000):
    """Time both kernels at each thread count of ``threads`` (default 1 up to Numba's
    maximum); returns a dict with one row per count: seconds, speed-up over the first
    count and, for the stream kernel, GB/s. Checks both kernels' results (the parallel
    sum against the closed form, every element of ``b``) and raises on a mismatch."""
    maximum = numba.config.NUMBA_NUM_THREADS
    threads = list(threads) if threads else list(range(1, maximum + 1))
    for t in threads:
        if not 1 <= int(t) <= maximum:
            raise ValueError(f"threads = {t}: allowed 1 to {maximum} (NUMBA_NUM_THREADS)")
    n_stream = max(1, int(megabytes * 1e6 / 8))
    a = np.arange(n_stream, dtype=np.float64)
    b = np.empty_like(a)
    expected_sum = float(np.sum(np.sqrt(2.0 + np.arange(elements) * 1e-9)))
    previous = numba.get_num_threads()
    rows = []
    try:
        for t in threads:
            numba.set_num_threads(int(t))
            total = _compute_kernel(elements)  # compiles on the first call
            if not np.isclose(total, expected_sum, rtol=1e-9):
                raise RuntimeError(f"compute kernel: sum {total} != {expected_sum}")
            _stream_kernel(a, b)
            if not np.array_equal(b, 2.0 * a + 1.0):
                raise RuntimeError("stream kernel: wrong b")
            compute = _best(lambda: _compute_kernel(elements), repeats)
            stream = _best(lambda: _stream_kernel(a, b), repeats)
            rows.append({"threads": int(t), "compute_seconds": compute,
                         "stream_seconds": stream,
                         "stream_gb_per_second": 2.0 * a.nbytes / stream / 1e9})
    finally:
        numba.set_num_threads(previous)
    for row in rows:
        row["compute_speedup"] = rows[0]["compute_seconds"] / row["compute_seconds"]
        row["stream_speedup"] = rows[0]["stream_seconds"] / row["stream_seconds"]
    return {"rows": rows, "elements": elements, "stream_megabytes": a.nbytes / 1e6,
            "repeats": repeats,
            "machine": {"cores": os.cpu_count(), "platform": platform.platform(),
                        "processor": platform.processor(), "load_average": os.getloadavg()}}


def format_machine_bench(result):
    m = result["machine"]
    lines = [f"machine: {m['cores']} cores, {m['platform']}, load average "
             f"{m['load_average'][0]:.1f}; compute {result['elements']:,} elements x "
             f"{NEWTON_ITERATIONS} Newton steps, stream 2 x {result['stream_megabytes']:.0f} MB, "
             f"best of {result['repeats']}",
             "threads | compute [s] | speed-up | stream [s] | GB/s | speed-up",
             "---|---|---|---|---|---"]
    for r in result["rows"]:
        lines.append(f"{r['threads']} | {r['compute_seconds']:.3f} | {r['compute_speedup']:.2f} | "
                     f"{r['stream_seconds']:.4f} | {r['stream_gb_per_second']:.1f} | "
                     f"{r['stream_speedup']:.2f}")
    return "\n".join(lines)
