"""``grainflow bench sscp1`` machinery on a small registered case: the packed start and the
``--from-run`` start from a run directory's checkpoint (the developed-bed timing)."""

import numpy as np

from grainflow.bench.coupled import format_coupled_bench, run_coupled_bench
from grainflow.cases import load_case
from grainflow.cases import build_simulation


def test_coupled_bench_from_the_case_start_and_from_a_run(tmp_path):
    config = load_case("fluidized-column", ["time.end_time=0.005", "output.plot=false",
                                            "output.snapshot_interval=0"])
    sim = build_simulation(config, tmp_path / "run", progress=False)
    sim.run()
    assert (tmp_path / "run" / "checkpoint.npz").exists()
    fresh = run_coupled_bench("fluidized-column", steps=2, warmup=1)
    developed = run_coupled_bench("fluidized-column", steps=2, warmup=1,
                                  from_run=tmp_path / "run", profile=5)
    assert fresh["start_time"] == 0.0 and fresh["from_run"] is None
    # the run's checkpoint time (end of the run), not the case's start
    assert developed["start_time"] == sim.model.time > 0.0
    for r in (fresh, developed):
        split = sum(r["split_seconds_per_simulated_second"].values())
        assert 0.0 < split <= r["wall_seconds_per_simulated_second"] * (1 + 1e-9)
        assert r["particle_steps_per_second"] > 0.0 and np.isfinite(r["peak_rss_mb"])
    assert "from " in format_coupled_bench(developed)
    # the profile: the five functions with the most own time, in order, within the step
    kernels = developed["kernels"]
    assert len(kernels) == 5 and fresh["kernels"] == []
    times = [k["ms_per_step"] for k in kernels]
    assert times == sorted(times, reverse=True) and times[-1] > 0.0
    step_ms = 1e3 * developed["wall_seconds_per_simulated_second"] * developed["fluid_dt"]
    assert sum(times) <= step_ms * (1 + 1e-6)
    assert 0.0 < sum(k["share"] for k in kernels) <= 1.0 + 1e-12
    assert "most time per fluid step" in format_coupled_bench(developed)


def test_repeated_bench_times_the_same_steps_from_the_same_state():
    """``--repeat R``: R timings of the same steps, each from the reloaded post-warm-up
    state (the model ends where one repetition ends, not R x steps later); the median lies
    between the fastest and slowest, the split (summed over the repetitions) within their
    mean."""
    once = run_coupled_bench("fluidized-column", steps=2, warmup=1)
    three = run_coupled_bench("fluidized-column", steps=2, warmup=1, repeats=3)
    assert three["repeats"] == 3 and once["repeats"] == 1
    assert three["end_time"] == once["end_time"] == 3 * once["fluid_dt"]
    minutes = three["repeat_minutes_per_simulated_second"]
    assert len(minutes) == 3 and min(minutes) <= three["minutes_per_simulated_second"] <= max(minutes)
    split = sum(three["split_seconds_per_simulated_second"].values())
    assert 0.0 < split <= 60.0 * float(np.mean(minutes)) * (1 + 1e-9)
    assert "median of 3" in format_coupled_bench(three)
