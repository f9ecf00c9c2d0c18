"""Whole runs: outputs, exact restarts, signals, instabilities, the poured bed, the CLI."""

import json
import os
import signal
import threading
from pathlib import Path

import numpy as np
import pytest

from grainflow.cases import load_case
from grainflow.cli import main
from grainflow.io.snapshots import count_snapshots, read_snapshot
from grainflow.io.timeseries import read_timeseries
from grainflow.simulation.checkpoint import load_checkpoint
from grainflow.cases import build_simulation
from grainflow.simulation.simulation import RunStopped

SHORT = ["time.end_time=0.004", "output.timeseries_interval=0.0004",
         "output.snapshot_interval=0.001", "neighbors.sort_every=2", "neighbors.skin=5e-5",
         "output.plot=false"]


def test_restart_continues_bit_for_bit(tmp_path):
    config = load_case("fcc-bed", SHORT)
    straight = build_simulation(config, tmp_path / "straight", progress=False)
    straight.run()
    split = build_simulation(config, tmp_path / "split", progress=False)
    split.run(stop_time=0.0018)
    assert split.model.step_count == 90
    resumed = build_simulation(config, tmp_path / "split", restart=True, progress=False)
    resumed.run()
    assert resumed.model.rebuild_count > 5  # rebuilds and re-sorts happened on both sides
    a, _ = load_checkpoint(tmp_path / "straight" / "checkpoint.npz")
    b, _ = load_checkpoint(tmp_path / "split" / "checkpoint.npz")
    assert a.keys() == b.keys()
    for key in a:
        assert np.array_equal(a[key], b[key]), key
    ta = read_timeseries(tmp_path / "straight" / "timeseries.csv")
    tb = read_timeseries(tmp_path / "split" / "timeseries.csv")
    for key in ta:
        assert np.array_equal(ta[key], tb[key]), key
    assert count_snapshots(tmp_path / "split" / "particles.h5") == 5
    _, _, last_a = read_snapshot(tmp_path / "straight" / "particles.h5")
    _, _, last_b = read_snapshot(tmp_path / "split" / "particles.h5")
    assert np.array_equal(last_a["position"], last_b["position"])


def test_run_directory_contents(tmp_path):
    config = load_case("fcc-bed", SHORT[:-1])
    summary = build_simulation(config, tmp_path, progress=False).run()
    for name in ("config.toml", "versions.json", "timeseries.csv", "particles.h5",
                 "particles.xdmf", "checkpoint.npz", "summary.png", "summary.json"):
        assert (tmp_path / name).stat().st_size > 0, name
    versions = json.loads((tmp_path / "versions.json").read_text())
    assert "numba" in versions and "git_revision" in versions
    assert summary["particles"] == 2560 and summary["completed"]
    series = read_timeseries(tmp_path / "timeseries.csv")
    assert series["step"][-1] == 200 and np.all(np.diff(series["time"]) > 0)
    assert not list(tmp_path.glob("*.tmp"))


def test_sigint_writes_checkpoint_and_restart_completes(tmp_path):
    config = load_case("fcc-bed", ["time.end_time=0.2", "output.plot=false",
                                   "output.snapshot_interval=0"])
    sim = build_simulation(config, tmp_path, progress=False)
    sim.model.run(1)  # compile before the timer starts
    timer = threading.Timer(1.5, os.kill, (os.getpid(), signal.SIGINT))
    timer.start()
    with pytest.raises(RunStopped) as stop:
        sim.run()
    timer.join()
    assert stop.value.exit_code == 130
    state, _ = load_checkpoint(tmp_path / "checkpoint.npz")
    step = int(state["counters"][0])
    assert 0 < step < sim.end_step
    resumed = build_simulation(config, tmp_path, restart=True, progress=False)
    assert resumed.model.step_count == step
    resumed.run(stop_time=(step + 20) * resumed.model.dt)
    assert resumed.model.step_count == step + 20


def test_instability_stops_with_message_and_checkpoint(tmp_path):
    # overlap bound below the resting overlap of the FCC bed: must stop, naming a particle
    config = load_case("fcc-bed", ["safety.max_overlap_fraction=0.0101", "output.plot=false"])
    sim = build_simulation(config, tmp_path, progress=False)
    with pytest.raises(RunStopped) as stop:
        sim.run()
    assert stop.value.exit_code == 3
    assert "particle" in str(stop.value) and "max_overlap_fraction" in str(stop.value)
    assert (tmp_path / "checkpoint_unstable.npz").exists()


def test_poured_bed_packing_fraction(tmp_path):
    config = load_case("settle-box", [
        "particles.insert.0.count=800", "domain.upper=[0.025, 0.15, 0.025]",
        "particles.insert.0.region_upper=[0.025, 0.15, 0.025]",
        "particles.insert.0.region_lower=[0.0, 0.01, 0.0]", "time.end_time=0.5",
        "output.snapshot_interval=0", "output.plot=false"])
    summary = build_simulation(config, tmp_path, progress=False).run()
    # settled: kinetic energy below 1e-6 of the potential energy released by a 5 cm fall
    assert summary["kinetic_energy"] < 1e-6 * 800 * 2.04e-5 * 9.81 * 0.05
    # a random packing of frictional spheres (0.55-0.64), loosened by the side walls 7.7 d
    # apart: measured 0.5713 at the case's seed (NUMBA_NUM_THREADS=1 and 2, same digits),
    # 0.5603-0.5716 over seeds 2018 and 1-6 (mean 0.5669, standard deviation 0.0049: the
    # packing is random, so the seeds' spread is its error); asserted 0.567 +- 0.015, 3 x the
    # standard deviation
    assert summary["packing_fraction"] == pytest.approx(0.567, abs=0.015)


def test_cli_lists_every_family_the_docs_name(capsys):
    """Each ``grainflow list FAMILY`` named in a docstring or config note must print the
    family (the dense drag laws were once unregistered at ``list`` time)."""
    import re

    root = Path(__file__).resolve().parents[2] / "src" / "grainflow"
    named = set()
    for path in root.rglob("*.py"):
        named.update(re.findall(r"grainflow list ([a-z_]+)", path.read_text()))
    assert "dense_drag_law" in named
    for family in sorted(named):
        assert main(["list", family]) == 0, family
        assert capsys.readouterr().out.startswith(f"{family}:")


def test_cli_commands(tmp_path, capsys):
    assert main(["list", "tangential_model"]) == 0
    out = capsys.readouterr().out
    for name in ("A", "A-limited", "B", "C", "D"):
        assert f"  {name} " in out
    assert main(["show-config", "settle-box", "--set", "time.end_time=0.3"]) == 0
    shown = capsys.readouterr().out
    assert "end_time = 0.3" in shown
    (tmp_path / "case.toml").write_text(shown)
    assert main(["run", str(tmp_path / "case.toml"), "--smoke", "--quiet", "--output",
                 str(tmp_path / "run"), "--set", "output.plot=false"]) == 0
    assert "grainflow: settle-box stopped at t = 0.004 s" in capsys.readouterr().out
    assert main(["run", "settle-box", "--set", "contact.friction_coefficient=-1"]) == 2
    assert "contact.friction_coefficient = -1.0" in capsys.readouterr().err
    assert main(["run", "settle-bx"]) == 2
    assert "did you mean 'settle-box'" in capsys.readouterr().err
