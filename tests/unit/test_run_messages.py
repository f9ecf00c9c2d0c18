"""Run messages (issue 26, item 5): the banner gives particle step, fluid step and collision
time apart and the end time in force; a 'compiling kernels' line comes before the first step
and the ETA leaves the compilation out; errors about particles name the config key."""

import io

import pytest

import grainflow.simulation.simulation as simulation
from grainflow.cases import load_case
from grainflow.cases.builder import build_model
from grainflow.cli import main
from grainflow.config import ConfigError
from grainflow.cases import build_simulation
from grainflow.simulation.simulation import RunStopped

TINY = ["particles.insert.0.count=50", "output.plot=false"]


def _sets(values):
    return [a for v in values for a in ("--set", v)]


def test_banner_of_a_dem_run_under_stop_time(tmp_path, capsys):
    assert main(["run", "settle-box", "--quiet", "--stop-time", "0.002", "--output",
                 str(tmp_path / "r"), *_sets(TINY)]) == 0
    banner = capsys.readouterr().err.splitlines()[0]
    assert "dt = 2e-05 s (collision time t_c = 0.000356 s = 17.8 dt)" in banner
    assert "end time 0.002 s (--stop-time; the case's time.end_time = 0.6 s)" in banner


def test_banner_of_a_coupled_run_separates_the_steps(tmp_path, capsys):
    assert main(["run", "fluidized-column", "--quiet", "--smoke", "--output",
                 str(tmp_path / "r"), "--set", "output.plot=false", "--stop-time",
                 "0.001"]) == 0
    banner = capsys.readouterr().err.splitlines()[0]
    assert "particle step dt_p = 2.5e-05 s (collision time t_c = 0.00026 s = 10.4 dt_p)" \
        in banner
    assert "fluid step dt_f = 0.00025 s (10 sub-steps)" in banner
    assert "end time 0.001 s (--stop-time; the case's time.end_time = 0.3 s)" in banner


def test_compiling_line_first_and_eta_without_the_compilation(tmp_path, monkeypatch):
    config = load_case("settle-box", TINY + ["time.end_time=0.004",
                                             "output.progress_interval=5"])
    stream = io.StringIO()
    sim = build_simulation(config, tmp_path, progress=True, stream=stream)

    class Clock:  # 0.1 wall seconds per reading; the first step takes 60 s (compilation)
        now = 0.0

        def perf_counter(self):
            self.now += 0.1
            return self.now

    clock = Clock()
    monkeypatch.setattr(simulation, "_time", clock)
    step = sim.model.step

    def first_step_compiles():
        if sim.model.step_count == 0:
            clock.now += 60.0
        step()

    monkeypatch.setattr(sim.model, "step", first_step_compiles)
    sim.run()
    lines = stream.getvalue().splitlines()
    assert lines[0].startswith("compiling kernels")
    assert lines[1].startswith("first step done after 60 s")
    progress = [line for line in lines if line.startswith("t = ")]
    assert progress and all("ETA" in line for line in progress)
    # 10 steps per wall second after the compilation: the first ETA is seconds, not hours
    eta = progress[0].split("ETA ")[1]
    assert eta.endswith("s") and "m" not in eta and "h" not in eta


def test_particle_outside_the_domain_names_its_insertion():
    config = load_case("settle-box", TINY + [
        "particles.insert.1.method=cubic", "particles.insert.1.count=0",
        "particles.insert.1.region_lower=[0.0, 0.0, 0.0]",
        "particles.insert.1.region_upper=[0.06, 0.01, 0.05]"])
    with pytest.raises(ConfigError) as error:
        build_model(config)
    assert str(error.value).startswith("particles.insert[1]: particle")
    assert "particles.insert[1].region_lower / region_upper" in str(error.value)


def test_escaped_particle_message_names_the_keys(tmp_path):
    config = load_case("settle-box", TINY + [
        "domain.walls=['x-']", "particles.insert.0.region_lower=[0.0, 0.001, 0.0]",
        "particles.insert.0.region_upper=[0.05, 0.006, 0.05]", "time.end_time=0.1"])
    with pytest.raises(RunStopped) as stop:
        build_simulation(config, tmp_path, progress=False).run()
    message = str(stop.value)
    assert stop.value.exit_code == 3 and "\n" not in message
    assert "left the domain" in message and "domain.walls" in message and "time.dt" in message
