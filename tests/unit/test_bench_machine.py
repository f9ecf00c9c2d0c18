"""``grainflow bench machine``: both kernels give their exact results at every thread count
(the bench checks them and raises otherwise) and the figures are consistent."""

import numba
import pytest

from grainflow.bench.machine import format_machine_bench, run_machine_bench


def test_machine_bench_rows_are_consistent():
    threads = sorted({1, numba.config.NUMBA_NUM_THREADS})
    result = run_machine_bench(threads=threads, repeats=1, megabytes=4.0, elements=20_000)
    rows = result["rows"]
    assert [r["threads"] for r in rows] == threads
    assert rows[0]["compute_speedup"] == 1.0 and rows[0]["stream_speedup"] == 1.0
    for r in rows:
        # GB/s is the bytes read plus written (two arrays of 4 MB) over the time
        assert r["stream_gb_per_second"] == pytest.approx(2 * 4.0e6 / r["stream_seconds"] / 1e9)
    assert "threads | compute" in format_machine_bench(result)


def test_machine_bench_rejects_a_thread_count_numba_does_not_have():
    with pytest.raises(ValueError, match="threads = 0"):
        run_machine_bench(threads=[0], repeats=1, megabytes=1.0, elements=100)
