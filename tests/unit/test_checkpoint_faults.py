"""Checkpoints (issue 26, item 4): the first comes after a minute of wall time, then on
schedule; a full disk or a refused write stops the run cleanly with one line and the last
good checkpoint in place (checkpoints go to a temporary file, then os.replace)."""

import errno

import numpy as np
import pytest

import grainflow.simulation.simulation as simulation
from grainflow.cases import load_case
from grainflow.cli import main
from grainflow.io.snapshots import SnapshotWriter
from grainflow.io.timeseries import TimeSeriesWriter
from grainflow.simulation.checkpoint import load_checkpoint
from grainflow.cases import build_simulation
from grainflow.simulation.simulation import RunStopped

BASE = ["particles.insert.0.count=50", "output.plot=false", "time.end_time=0.004",
        "output.snapshot_interval=0.001", "output.timeseries_interval=0.0004"]


def test_first_checkpoint_after_a_minute_of_wall_time_then_on_schedule(tmp_path, monkeypatch):
    assert load_case("settle-box").output.checkpoint_first_wall == 60.0
    config = load_case("settle-box", BASE + ["output.checkpoint_wall_interval=50"])
    sim = build_simulation(config, tmp_path, progress=False)

    class Clock:  # one wall second per reading
        now = 0.0

        def perf_counter(self):
            self.now += 1.0
            return self.now

    monkeypatch.setattr(simulation, "_time", Clock())
    written = []
    original = sim.write_checkpoint

    def record(path=None):
        written.append(sim.model.step_count)
        return original(path)

    monkeypatch.setattr(sim, "write_checkpoint", record)
    sim.run()
    # stepping starts with the first step's reading; 60 readings later the first, then every
    # 50, then the final checkpoint
    assert written[:3] == [61, 111, 161] and written[-1] == 200


def _fail_nth_savez(monkeypatch, n):
    """np.savez writes half a file, then ENOSPC, from the n-th checkpoint on."""
    import grainflow.simulation.checkpoint as checkpoint

    calls = []
    real = np.savez

    def savez(handle, **arrays):
        calls.append(1)
        if len(calls) >= n:
            handle.write(b"PK\x03\x04 half a checkpoint")
            raise OSError(errno.ENOSPC, "No space left on device")
        return real(handle, **arrays)

    monkeypatch.setattr(checkpoint.np, "savez", savez)
    return calls


def test_disk_full_while_checkpointing_keeps_the_last_good_checkpoint(tmp_path, monkeypatch):
    config = load_case("settle-box", BASE + ["output.checkpoint_interval=0.001"])
    sim = build_simulation(config, tmp_path, progress=False)
    _fail_nth_savez(monkeypatch, 3)  # checkpoints at 0.001 and 0.002 s, then the disk is full
    with pytest.raises(RunStopped) as stop:
        sim.run()
    message = str(stop.value)
    assert stop.value.exit_code == 1 and "\n" not in message
    assert "No space left on device" in message and "checkpoint.npz" in message
    assert "last good checkpoint" in message and "t = 0.002 s" in message
    assert "--restart" in message
    monkeypatch.undo()  # space freed
    state, _ = load_checkpoint(tmp_path / "checkpoint.npz")
    assert int(state["counters"][0]) == 100 and float(state["time"][0]) == 0.002
    assert not list(tmp_path.glob("*.tmp"))
    resumed = build_simulation(config, tmp_path, restart=True, progress=False)
    assert resumed.run()["completed"]


@pytest.mark.parametrize("writer, method, step, kept", [
    (SnapshotWriter, "write", 100, 75), (TimeSeriesWriter, "append", 60, 50)])
def test_refused_output_write_stops_the_run_cleanly(tmp_path, monkeypatch, writer, method,
                                                    step, kept):
    """Writes refused from step 60 on: snapshots come every 50 steps, rows every 20,
    checkpoints every 25."""
    config = load_case("settle-box", BASE + ["output.checkpoint_interval=0.0005"])
    sim = build_simulation(config, tmp_path, progress=False)
    real = getattr(writer, method)

    def refuse(self, *args):
        if sim.model.step_count >= 60:
            raise PermissionError(errno.EACCES, "Permission denied")
        return real(self, *args)

    monkeypatch.setattr(writer, method, refuse)
    with pytest.raises(RunStopped) as stop:
        sim.run()
    message = str(stop.value)
    assert stop.value.exit_code == 1 and "Permission denied" in message
    assert f"(step {step})" in message and f"t = {kept * 2e-5:g} s) is kept" in message
    state, _ = load_checkpoint(tmp_path / "checkpoint.npz")
    assert int(state["counters"][0]) == kept


def test_disk_full_through_the_cli_is_one_line_exit_1(tmp_path, monkeypatch, capsys):
    _fail_nth_savez(monkeypatch, 2)
    rc = main(["run", "settle-box", "--quiet", "--output", str(tmp_path / "run"),
               *[a for s in BASE + ["output.checkpoint_interval=0.001"] for a in ("--set", s)]])
    err = capsys.readouterr().err
    lines = [line for line in err.splitlines() if line.strip()]
    assert rc == 1
    assert len(lines) == 2  # the banner, then the one-line message
    assert "No space left on device" in lines[1] and "Traceback" not in err
    assert "t = 0.001 s" in lines[1]
