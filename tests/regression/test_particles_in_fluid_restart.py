"""Particles-in-fluid cases in the run loop: a run stopped at t1 with its checkpoint and
continued with --restart to the end equals the straight run bit for bit (timeseries.csv text,
summary.json figures, the final checkpoint's arrays), for each mode: free particles, the
bouncing sphere (stopped during its wall contact) and the prescribed oscillation."""

import json

import numpy as np
import pytest

from grainflow.cases import build_simulation, load_case
from grainflow.cases.particles_in_fluid.model import (FreeParticlesModel, OscillationModel,
                                                      WallModel, build_particles_in_fluid)
from grainflow.cases.particles_in_fluid.runner import run_case
from grainflow.cli import main
from grainflow.errors import ConfigError
from grainflow.io.timeseries import read_timeseries
from grainflow.simulation.checkpoint import CheckpointError

#: summary entries of the run itself (wall clock), not of the simulation
RUN_ENTRIES = ("wall_time", "steps_this_run", "particle_steps_per_second", "timers")


def _figures(folder):
    summary = json.loads((folder / "summary.json").read_text())
    return {k: v for k, v in summary.items() if k not in RUN_ENTRIES}


def _same_run(straight, restarted):
    a = (straight / "timeseries.csv").read_text().splitlines()
    b = (restarted / "timeseries.csv").read_text().splitlines()
    first = next((i for i, (x, y) in enumerate(zip(a, b)) if x != y), None)
    same = first is None and len(a) == len(b)
    assert same, f"timeseries.csv: {len(a)} and {len(b)} lines, first difference at {first}"
    assert _figures(restarted) == _figures(straight)
    with np.load(straight / "checkpoint.npz") as fa, np.load(restarted / "checkpoint.npz") as fb:
        a = {k: fa[k] for k in fa.files}
        b = {k: fb[k] for k in fb.files}
    assert a.keys() == b.keys()
    for key in a:       # the same bits (NaN included)
        assert a[key].dtype == b[key].dtype and a[key].shape == b[key].shape, key
        assert a[key].tobytes() == b[key].tobytes(), key


def _stopped_and_restarted(config, tmp_path, t1):
    straight, split = tmp_path / "straight", tmp_path / "split"
    run_case(config, straight)
    first = run_case(config, split, stop_time=t1)
    assert not first["completed"] and first["time"] < json.loads(
        (straight / "summary.json").read_text())["time"]
    assert (split / "checkpoint.npz").exists()
    summary = run_case(config, split, restart=True)
    assert summary["completed"]
    _same_run(straight, split)
    return straight


@pytest.mark.parametrize("overrides", [
    ["output.timeseries_interval=0.0013"],            # rows every 5 steps, t99 on them
    ["case.run=E1", "forces.history_model=basset", "time.end_time=0.12"],
])
def test_free_particles_restart_bit_for_bit(overrides, tmp_path):
    config = load_case("settling-sphere", ["output.plot=false", *overrides])
    model, _ = build_particles_in_fluid(config)
    assert isinstance(model, FreeParticlesModel)
    t1 = 0.37 * config.time.end_time + 0.3 * model.dt    # off the row schedule
    straight = _stopped_and_restarted(config, tmp_path, t1)
    summary = json.loads((straight / "summary.json").read_text())
    assert summary["mode"] == "free" and summary["v_terminal"] > 0


def test_free_particles_in_shear_with_lift_restart_bit_for_bit(tmp_path):
    config = load_case("settling-sphere", [
        "case.table=", "gravity=[0.0, 0.0, 0.0]", "fluid.flow=linear",
        "fluid.velocity_gradient=[0.0, 10.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]",
        "particle.diameter=0.5e-3", "particle.count=2",
        "particle.initial_position=[0.0, 2e-3, 0.0]",
        "particle.initial_angular_velocity=[0.0, 0.0, 50.0]", "forces.set=all",
        "forces.history_model=window", "forces.lift=saffman-mei+magnus", "time.end_time=0.01",
        "time.dt=1e-4", "output.plot=false"])
    straight = _stopped_and_restarted(config, tmp_path, 0.0043)
    series = read_timeseries(straight / "timeseries.csv")
    assert np.all(series["step"] == np.arange(101)) and np.all(series["force_lift_y"][1:] != 0)


@pytest.mark.parametrize("overrides", [[], ["forces.history_model=basset"]])
def test_bouncing_sphere_restart_during_the_contact_bit_for_bit(overrides, tmp_path):
    config = load_case("bouncing-sphere", ["case.run=10D", "output.plot=false", *overrides])
    model, info = build_particles_in_fluid(config)
    assert isinstance(model, WallModel) and info["collision_time"] > 0
    probe = tmp_path / "probe"
    run_case(config, probe)
    series = read_timeseries(probe / "timeseries.csv")
    touching = np.nonzero(series["force_wall_z"] != 0)[0]
    t1 = series["time"][touching[0]] + 20.5 * model.dt     # in the first contact
    assert series["force_wall_z"][touching[0] + 20] != 0
    straight = _stopped_and_restarted(config, tmp_path, t1)
    summary = json.loads((straight / "summary.json").read_text())
    assert summary["second_contact"] and summary["completed"]
    assert summary["time"] < config.time.end_time           # ended at the second contact
    # a finished bounce has nothing to continue
    with pytest.raises(ConfigError, match="second wall contact"):
        run_case(config, straight, restart=True)


@pytest.mark.parametrize("overrides", [["output.timeseries_interval=0.012"],
                                       ["forces.history_model=basset"]])
def test_prescribed_oscillation_restart_bit_for_bit(overrides, tmp_path):
    config = load_case("oscillating-sphere", ["time.end_time=2.5", "output.plot=false",
                                              *overrides])
    model, _ = build_particles_in_fluid(config)
    assert isinstance(model, OscillationModel)
    period = model.per * model.dt
    assert config.time.end_time == pytest.approx(2 * period)  # whole periods
    straight = _stopped_and_restarted(config, tmp_path, 1.3 * period)
    summary = json.loads((straight / "summary.json").read_text())
    assert summary["periods"] == 2 and summary["steps"] == 2 * model.per


def test_cli_stop_restart_and_refusals(tmp_path, capsys):
    out, straight = tmp_path / "run", tmp_path / "straight"
    base = ["run", "settling-sphere", "--quiet", "--set", "output.plot=false",
            "--set", "time.end_time=0.05"]
    assert main([*base, "--output", str(straight)]) == 0
    assert main([*base, "--output", str(out), "--stop-time", "0.02"]) == 0
    assert "stopped at t = 0.02" in capsys.readouterr().out
    assert main([*base, "--output", str(out), "--stop-time", "0.01", "--restart"]) == 2
    assert "--stop-time 0.01 s: the run is at t = 0.02" in capsys.readouterr().err
    # another sphere cannot go on from this checkpoint
    assert main([*base, "--output", str(out), "--restart", "--set",
                 "particle.density=3000"]) == 2
    err = capsys.readouterr().err
    assert "particle.density: " in err and "-> 3000.0" in err and err.count("\n") == 1
    assert main([*base, "--output", str(out), "--restart"]) == 0
    assert "finished at t = 0.05" in capsys.readouterr().out
    _same_run(straight, out)


def test_restart_refuses_another_step(tmp_path):
    config = load_case("settling-sphere", ["output.plot=false", "time.end_time=0.02"])
    run_case(config, tmp_path, stop_time=0.01)
    other = load_case("settling-sphere", ["output.plot=false", "time.end_time=0.02",
                                          "time.dt=1e-5"])
    with pytest.raises(CheckpointError, match="keeps time.dt"):
        build_simulation(other, tmp_path, restart=True, progress=False, overwrite=False)
