"""The SSCP-I case (issue 5): its set-up against the dissertation's table 2.1
(``sscp1_bed.csv``), and a miniature of it (a thin slice of the bed, 0.04 s) run through the
CLI and the validation post-processing, which reports the port pressure drop with its
statistical uncertainty."""

import dataclasses
import json
import math
import tomllib

import numpy as np
import pytest

from grainflow.cases import load_case
from grainflow.cli import main
from grainflow.io.timeseries import read_timeseries
from grainflow.validation import read_reference_csv, table_file
from grainflow.validation.sscp1 import SOLIDS_WEIGHT_KPA, analyse, solids_weight_kpa, summarise


def test_sscp1_case_matches_table_2_1():
    config = load_case("sscp1", [])
    header, rows = read_reference_csv(table_file("sscp1_bed.csv"))
    insert = config.particles.insert[0]
    assert insert.count == 92948 and insert.diameter == pytest.approx(3.256e-3)
    assert config.materials[0].density == 1131.0
    assert config.fluid.cells == [40, 100, 6]
    assert config.time.dt == pytest.approx(2e-5)
    # the bed mass is the table's 1.9 kg (0.1 %); its weight per bed area, 1.066 kPa, is
    # 1.4 % below the table note's whole-bed reference of 1.081 kPa
    mass = insert.count * config.materials[0].density * math.pi / 6.0 * insert.diameter ** 3
    assert mass == pytest.approx(1.9, rel=1e-3)
    weight = solids_weight_kpa(dataclasses.asdict(config))
    assert weight == pytest.approx(SOLIDS_WEIGHT_KPA, rel=0.015)
    assert weight == pytest.approx(1.9 * 9.81 / (0.23 * 0.076) / 1000.0, rel=2e-3)
    ports = {p.name: p.point for p in config.probes}
    assert ports["port1"][1] == pytest.approx(0.0413) and ports["port2"][1] == pytest.approx(0.3461)
    # two cells from the x = 0 wall: inside the second cell of 0.23 / 40 m
    dx = 0.23 / 40
    assert dx < ports["port1"][0] < 2 * dx
    assert {r["U_sup"] for r in rows} == {2.19, 3.28, 4.38}


def test_sscp1_miniature_runs_and_is_analysed(tmp_path):
    run = tmp_path / "mini"
    overrides = ["domain.upper=[0.046, 0.61, 0.0163]", "fluid.cells=[8, 50, 2]",
                 "particles.insert.0.count=1500",
                 "particles.insert.0.region_upper=[0.046, 0.2, 0.0163]",
                 "probes.2.point=[0.023, 0.0061, 0.00815]",
                 "probes.3.point=[0.023, 0.6039, 0.00815]",
                 "probes.0.point=[0.008625, 0.0413, 0.00815]",
                 "probes.1.point=[0.008625, 0.3461, 0.00815]",
                 "time.end_time=0.04", "output.snapshot_interval=0.02",
                 "output.timeseries_interval=0.002"]
    args = ["run", "sscp1", "--quiet", "--output", str(run)]
    for item in overrides:
        args += ["--set", item]
    assert main(args) == 0
    metrics = analyse(run, tmp_path / "out", discard=0.01)
    assert (tmp_path / "out" / "pressure.png").exists()
    saved = json.loads((tmp_path / "out" / "metrics.json").read_text())
    assert saved["samples"] == metrics["samples"] >= 14
    # the gas at 2.19 m/s lifts the packed slice as a plug. Momentum budget of the solids
    # over the analysed window (t >= 0.01 s): their y momentum gained equals the impulse of
    # the whole-bed drop (p_bottom - p_top less the gas column's hydrostatic part) times the
    # cross-section, less their buoyant weight, less what the walls take by contact friction.
    # Measured (NUMBA_NUM_THREADS=1 and 2, same digits): gain / net impulse 0.810, the mean
    # whole-bed drop 2.06 x the buoyant weight (the slice accelerates upward); with
    # contact.friction_coefficient=0 the budget closes to 0.976, so about 17 % goes to wall
    # friction and 2.4 % is the budget's own error (point probes, 2 ms samples). Asserted
    # 0.81 +- 0.08, 3.3 x that error
    config = tomllib.loads((run / "config.toml").read_text())
    lo, hi = config["domain"]["lower"], config["domain"]["upper"]
    area = (hi[0] - lo[0]) * (hi[2] - lo[2])
    buoyant_weight = solids_weight_kpa(config) * 1000.0 * area  # N
    ts = read_timeseries(run / "timeseries.csv")
    t, window = ts["time"], ts["time"] >= 0.01 - 1e-12
    span = 0.6039 - 0.0061  # the p_bottom and p_top probes of this slice
    bed_drop = ts["p_bottom"] - ts["p_top"] - float(config["fluid"]["density"]) * 9.81 * span
    net = bed_drop[window] * area - buoyant_weight
    impulse = float(np.sum(0.5 * (net[1:] + net[:-1]) * np.diff(t[window])))  # trapezoid
    gained = ts["momentum_y"][window][-1] - ts["momentum_y"][window][0]
    assert np.mean(bed_drop[window]) * area > buoyant_weight  # lifted: more than its weight
    assert gained / impulse == pytest.approx(0.81, abs=0.08), (gained, impulse)
    unc = metrics["port_dp_uncertainty"]
    assert np.isfinite(unc["standard_error_batch_means"])
    assert unc["std"] == pytest.approx(metrics["port_dp_rms_kPa"], rel=1e-12)
    split = metrics["solids_distribution"]
    assert split["below_port1"] + split["between_ports"] + split["above_port2"] == \
        pytest.approx(1.0, abs=1e-12)
    (tmp_path / "other").mkdir()  # another validation's metrics beside it are skipped
    (tmp_path / "other" / "metrics.json").write_text(json.dumps({"case": "channel-180"}))
    rows = summarise(tmp_path)
    assert [r["label"] for r in rows] == ["out"] and (tmp_path / "summary.png").exists()
    assert rows[0]["mean_error_vs_experiment"] == pytest.approx(
        metrics["port_dp_mean_kPa"] / 0.69 - 1.0, rel=1e-12)
