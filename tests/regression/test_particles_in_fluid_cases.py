"""Particles-in-fluid cases from TOML and the CLI: settling, oscillating, bouncing spheres."""

import json
import tomllib

import numpy as np
import pytest

from grainflow.cases import CASES, case_data, load_case
from grainflow.cli import main
from grainflow.config import CaseConfig, ConfigError, to_toml
from grainflow.io.timeseries import read_timeseries
from grainflow.coupling.point_particles import terminal_velocity
from grainflow.cases.particles_in_fluid.config import ParticlesInFluidConfig, load_pif_config

PIF_CASES = ("settling-sphere", "oscillating-sphere", "bouncing-sphere")


def test_settling_run_31_approaches_terminal_velocity(tmp_path, capsys):
    out = tmp_path / "s31"
    assert main(["run", "settling-sphere", "--set", "case.run=31", "--set", "forces.set=drag",
                 "--set", "time.end_time=0.15", "--set", "output.plot=true", "--quiet",
                 "--output", str(out)]) == 0
    line = capsys.readouterr().out
    assert "v_t" in line and "Re" in line
    for name in ("config.toml", "versions.json", "timeseries.csv", "summary.json",
                 "summary.png"):
        assert (out / name).stat().st_size > 0, name
    summary = json.loads((out / "summary.json").read_text())
    config = load_case("settling-sphere", ["case.run=31"])
    vt = terminal_velocity(config.particle.diameter, config.particle.density,
                           config.fluid.density, config.fluid.dynamic_viscosity, 9.81)
    assert summary["v_terminal"] == pytest.approx(vt)
    assert summary["run"] == "31" and summary["re_terminal_table"] == 0.9
    series = read_timeseries(out / "timeseries.csv")
    v = -series["velocity_z"]
    assert np.all(np.diff(v) >= -1e-12)              # monotone approach from rest
    assert v[-1] / vt == pytest.approx(1.0, abs=1e-3)
    # drag balances the submerged weight at the end
    assert series["force_drag_z"][-1] == pytest.approx(-series["force_weight_z"][-1], rel=2e-3)
    # the written config.toml reruns the same case
    saved = load_pif_config(tomllib.loads((out / "config.toml").read_text()))
    assert saved == load_case("settling-sphere", ["case.run=31", "forces.set=drag",
                                                  "time.end_time=0.15", "output.plot=true"])


def test_table_rows_fill_the_case():
    e1 = load_case("settling-sphere", ["case.run=E1"])
    assert e1.particle.diameter == pytest.approx(0.015) and e1.fluid.density == 970
    # explicit keys win over the table
    mine = load_case("settling-sphere", ["case.run=E1", "particle.density=1500"])
    assert mine.particle.density == 1500 and mine.particle.diameter == pytest.approx(0.015)
    bounce = load_case("bouncing-sphere", ["case.run=11A"])
    assert bounce.wall.enabled and bounce.forces.activate_at_contact
    assert bounce.particle.density == 14970 and bounce.particle.initial_position[2] > 0
    osc = load_case("oscillating-sphere", ["case.run=18"])
    assert osc.motion.kind == "oscillating" and osc.motion.angular_frequency == 11.9


@pytest.mark.parametrize("name", PIF_CASES)
def test_registered_cases_round_trip(name, capsys):
    assert name in CASES
    assert case_data(name)["kind"] == "particles-in-fluid"
    config = load_case(name)
    assert isinstance(config, ParticlesInFluidConfig)
    assert main(["show-config", name]) == 0
    text = capsys.readouterr().out
    assert text == to_toml(config)
    again = load_pif_config(tomllib.loads(text))
    assert again == config


def test_oscillating_and_bouncing_runs(tmp_path, capsys):
    assert main(["run", "oscillating-sphere", "--set", "time.end_time=1.5", "--quiet",
                 "--set", "output.plot=false", "--output", str(tmp_path / "o")]) == 0
    osc = json.loads((tmp_path / "o" / "summary.json").read_text())
    assert osc["mode"] == "motion" and osc["peak_history_over_W"] > 0
    assert main(["run", "bouncing-sphere", "--set", "case.run=10D", "--quiet",
                 "--set", "output.plot=false", "--output", str(tmp_path / "b")]) == 0
    bounce = json.loads((tmp_path / "b" / "summary.json").read_text())
    assert bounce["second_contact"]
    assert bounce["re_impact_radius"] == pytest.approx(15.0, rel=0.01)
    # viscous losses: rebound below impact, above the table's (dry restitution 0.97)
    assert bounce["re_rebound_table"] < bounce["re_rebound_radius"] < 15.0
    assert "rebound Re_r" in capsys.readouterr().out


@pytest.mark.parametrize("args, words", [
    (["--set", "forces.sett=drag"], ["forces.sett", "did you mean 'set'"]),
    (["--set", "case.run=99"], ["case.run", "'99'", "31", "E1"]),
    (["--set", "fluid.density=-1"], ["fluid.density", "kg/m^3", "> 0"]),
    (["--set", "forces.set=everything"], ["forces.set", "'all'"]),
    (["--set", "case.table=settlin"], ["case.table", "did you mean 'settling'"]),
])
def test_bad_values_are_configuration_errors(args, words, capsys, tmp_path):
    assert main(["run", "settling-sphere", *args, "--output", str(tmp_path / "x")]) == 2
    err = capsys.readouterr().err
    for word in words:
        assert word in err
    assert not (tmp_path / "x").exists()


def test_dem_cases_unchanged(tmp_path):
    import tomli_w

    from grainflow.cases import load_config

    for name in ("settle-box", "fcc-bed"):
        config = load_case(name)
        assert isinstance(config, CaseConfig) and not hasattr(config, "kind")
        assert config == load_config(case_data(name))
    data = dict(case_data("settle-box"))
    data["kind"] = "dem"                     # an explicit kind = "dem" is accepted
    path = tmp_path / "dem.toml"
    path.write_text(tomli_w.dumps(data))
    assert load_case(str(path)) == load_case("settle-box")
    with pytest.raises(ConfigError, match="kind = 'cfd'"):
        load_config({"kind": "cfd"})
