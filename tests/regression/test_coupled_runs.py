"""Whole coupled CFD-DEM runs through the CLI (issue 5): the default case (the small
bubbling bed) writes its fluid files, probe columns and void-fraction snapshots, and a
stopped coupled run continues bit for bit from its checkpoint."""

import numpy as np

from grainflow.cli import main
from grainflow.io.timeseries import read_timeseries
from grainflow.simulation.checkpoint import load_checkpoint


def test_default_case_is_the_bubbling_bed_and_writes_fluid_outputs(tmp_path):
    out = tmp_path / "bb"
    assert main(["run", "--set", "time.end_time=0.004", "--set", "output.snapshot_interval=0.002",
                 "--quiet", "--output", str(out)]) == 0
    for name in ("fluid.h5", "fluid.xdmf", "particles.xdmf", "void_fraction.png",
                 "timeseries.csv", "summary.json"):
        assert (out / name).exists(), name
    ts = read_timeseries(out / "timeseries.csv")
    assert "p_bottom" in ts and "max_continuity_residual" in ts
    # continuity holds to solver tolerance while the particles move
    assert np.all(ts["max_continuity_residual"] < 1e-4)
    # the inflowing gas pushes: the pressure at the distributor exceeds the one at the top
    assert np.all((ts["p_bottom"] - ts["p_top"])[1:] > 0.0)


def test_coupled_restart_is_bit_for_bit(tmp_path):
    args = ["run", "fluidized-column", "--quiet", "--set", "output.snapshot_interval=0",
            "--set", "output.plot=false"]
    straight, split = tmp_path / "straight", tmp_path / "split"
    assert main(args + ["--set", "time.end_time=0.01", "--output", str(straight)]) == 0
    assert main(args + ["--set", "time.end_time=0.01", "--stop-time", "0.005",
                        "--output", str(split)]) == 0
    assert main(args + ["--set", "time.end_time=0.01", "--restart",
                        "--output", str(split)]) == 0
    a, _ = load_checkpoint(straight / "checkpoint.npz")
    b, _ = load_checkpoint(split / "checkpoint.npz")
    for key in ("particles.position", "particles.velocity", "fluid.velocity",
                "fluid.pressure", "coupling.fluid_fraction"):
        assert np.array_equal(a[key], b[key]), key
    ta = read_timeseries(straight / "timeseries.csv")
    tb = read_timeseries(split / "timeseries.csv")
    assert np.array_equal(ta["p_bottom"], tb["p_bottom"])
