"""Restarts (issue 26, item 3): a checkpoint carries a fingerprint of its case; a restart
refuses what cannot change (case, domain, grid, particle count, materials), listing the
differences, and allows what may (time step, sub-steps, end time, output schedules) with the
simulated time the checkpoint's own, not steps x the new step."""

import numpy as np
import pytest

from grainflow.cases import load_case
from grainflow.io.timeseries import read_timeseries
from grainflow.simulation.checkpoint import CheckpointError, load_checkpoint, save_checkpoint
from grainflow.cases import build_simulation

BASE = ["particles.insert.0.count=50", "output.plot=false", "output.snapshot_interval=0.001",
        "output.timeseries_interval=0.0004"]


def _checkpointed(path, overrides=BASE, case="settle-box"):
    """A run folder with a checkpoint at t = 0 (no stepping)."""
    build_simulation(load_case(case, overrides), path, progress=False).write_checkpoint()
    return path


@pytest.mark.parametrize("changed, words", [
    (["particles.insert.0.count=80"], ["particle count: 50 -> 80"]),
    (["materials.0.density=2600"], ["materials[0].density: 1131.0 -> 2600.0"]),
    (["materials.0.name=glass", "particles.insert.0.material=glass"],
     ["materials[0].name: bead -> glass"]),
    (["domain.upper=[0.06, 0.12, 0.05]", "particles.insert.0.region_upper=[0.06, 0.12, 0.05]"],
     ["domain.upper: [0.05, 0.12, 0.05] -> [0.06, 0.12, 0.05]"]),
    (["name=other-box"], ["case: settle-box -> other-box"]),
])
def test_restart_refuses_a_changed_case_listing_the_differences(tmp_path, changed, words):
    run = _checkpointed(tmp_path / "run")
    before = (run / "checkpoint.npz").read_bytes()
    with pytest.raises(CheckpointError) as refused:
        build_simulation(load_case("settle-box", BASE + changed), run, restart=True,
        progress=False)
    for word in words:
        assert word in str(refused.value)
    assert "new --output" in str(refused.value)
    assert (run / "checkpoint.npz").read_bytes() == before


def test_restart_refuses_a_changed_fluid_grid(tmp_path):
    base = ["output.plot=false", "time.end_time=0.01"]
    run = _checkpointed(tmp_path / "run", base, case="fluidized-column")
    with pytest.raises(CheckpointError) as refused:
        build_simulation(load_case("fluidized-column", base + ["fluid.cells=[4, 20, 4]"]), run,
                   restart=True, progress=False)
    assert "fluid grid cells: [4, 40, 4] -> [4, 20, 4]" in str(refused.value)
    # sub-steps and the end time may change
    sim = build_simulation(load_case("fluidized-column", base + ["coupling.substeps=20",
                                                          "time.end_time=0.02"]),
                     run, restart=True, progress=False)
    assert sim.model.substeps == 20


def test_checkpoint_without_fingerprint_is_checked_from_its_config(tmp_path):
    run = _checkpointed(tmp_path / "run")
    state, toml = load_checkpoint(run / "checkpoint.npz")
    save_checkpoint(run / "checkpoint.npz", state, toml)  # as written before fingerprints
    _, _, stored = load_checkpoint(run / "checkpoint.npz", with_fingerprint=True)
    assert stored is None
    with pytest.raises(CheckpointError, match="particle count: 50 -> 80"):
        build_simulation(load_case("settle-box", BASE + ["particles.insert.0.count=80"]), run,
                   restart=True, progress=False)
    build_simulation(load_case("settle-box", BASE + ["time.end_time=0.01"]), run, restart=True,
               progress=False)


def test_restart_with_a_new_time_step_keeps_the_simulated_time(tmp_path):
    """0.002 s at dt = 2e-5 s (100 steps), then dt = 1e-5 s to 0.003 s: the clock goes on from
    0.002 s (formerly 100 x 1e-5 = 0.001 s), 100 more steps."""
    run = tmp_path / "run"
    config = load_case("settle-box", BASE + ["time.end_time=0.003"])
    first = build_simulation(config, run, progress=False)
    first.run(stop_time=0.002)
    assert first.model.step_count == 100 and first.model.time == 0.002
    finer = load_case("settle-box", BASE + ["time.end_time=0.003", "time.dt=1e-5"])
    second = build_simulation(finer, run, restart=True, progress=False)
    assert second.model.time == 0.002 and second.model.dt == 1e-5
    assert second.end_step == 200
    summary = second.run()
    assert summary["completed"] and second.model.step_count == 200
    assert second.model.time == pytest.approx(0.003, rel=1e-12, abs=0)
    series = read_timeseries(run / "timeseries.csv")
    assert np.all(np.diff(series["time"]) > 0)
    assert series["time"][-1] == pytest.approx(0.003, rel=1e-12)
    # a third leg at the same step continues that clock
    third = build_simulation(load_case("settle-box", BASE + ["time.end_time=0.0035",
                                                       "time.dt=1e-5"]),
                       run, restart=True, progress=False)
    assert third.model.time == second.model.time
    third.run()
    assert third.model.time == pytest.approx(0.0035, rel=1e-12)


def test_restart_may_change_the_output_schedule_and_end_time(tmp_path):
    run = tmp_path / "run"
    build_simulation(load_case("settle-box", BASE + ["time.end_time=0.002"]), run,
               progress=False).run()
    changed = load_case("settle-box", BASE + ["time.end_time=0.004",
                                              "output.timeseries_interval=0.0008",
                                              "output.snapshot_interval=0"])
    sim = build_simulation(changed, run, restart=True, progress=False)
    assert sim.run()["completed"] and sim.model.time == pytest.approx(0.004, rel=1e-12)
    assert "end_time = 0.004" in (run / "config.toml").read_text()
