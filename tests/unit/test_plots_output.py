"""Plots and benchmark output (issue 26, item 7): a coupled summary.png adds the pressure
drop and the bed height; void_fraction.png has axes in metres and a labelled colour bar;
``grainflow bench fluid`` writes where --output says, never into ./benchmarks."""

import json

import numpy as np

from grainflow.cases import load_case
from grainflow.cli import main
from grainflow.io.plots import coupled_panels
from grainflow.io.snapshots import count_snapshots
from grainflow.io.timeseries import read_timeseries
from grainflow.cases import build_simulation


def test_coupled_summary_has_pressure_drop_and_bed_height(tmp_path):
    config = load_case("fluidized-column", ["time.end_time=0.005",
                                            "output.snapshot_interval=0.0025"])
    build_simulation(config, tmp_path, progress=False).run()
    for name in ("summary.png", "void_fraction.png"):
        assert (tmp_path / name).stat().st_size > 0
    probes = [(p.name, p.point) for p in config.probes]
    panels = coupled_panels(tmp_path, probes, vertical_axis=1)
    (drop, drop_label), (height, height_label) = panels
    assert drop_label == "pressure drop [Pa]" and height_label == "bed height [m]"
    series = read_timeseries(tmp_path / "timeseries.csv")
    (label, (t, dp)), = drop.items()
    assert label == "p_bottom - p_top"
    assert np.array_equal(dp, series["p_bottom"] - series["p_top"]) and np.all(dp > 0)
    t, mean = height["mean of the centres"]
    assert len(t) == count_snapshots(tmp_path / "particles.h5")
    assert all(0.0 < h < 0.08 for h in mean)
    # without probes: the whole bed's drop from the fluid snapshots
    (label, (t, dp)), = coupled_panels(tmp_path, (), vertical_axis=1)[0][0].items()
    assert label == "bottom - top cell layer" and all(v > 0 for v in dp)


def test_bench_fluid_writes_into_its_output_folder(tmp_path, monkeypatch, capsys):
    import grainflow.bench.fluid as bench_fluid

    monkeypatch.setattr(bench_fluid, "run_fluid_bench", lambda **kw: {"cases": []})
    monkeypatch.setattr(bench_fluid, "format_fluid_bench", lambda result: "table")
    monkeypatch.setattr(bench_fluid, "write_readme_section",
                        lambda path, result: open(path, "w").write("# Benchmarks\n"))
    monkeypatch.chdir(tmp_path)
    assert main(["bench", "fluid"]) == 0
    assert json.loads((tmp_path / "runs" / "bench-fluid" / "fluid_bench.json").read_text())
    assert (tmp_path / "runs" / "bench-fluid" / "README.md").exists()
    assert main(["bench", "fluid", "--output", "elsewhere"]) == 0
    assert (tmp_path / "elsewhere" / "fluid_bench.json").exists()
    assert not (tmp_path / "benchmarks").exists()
    capsys.readouterr()
