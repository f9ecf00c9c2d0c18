"""The MPI halo exchange on 1, 2, 3 and 4 ranks (oversubscribed on a small machine): every
decomposition of each rank count against the serial answer (``tests/mpi/check_halo.py``).

Needs mpi4py and an MPI runtime (``pip install 'grainflow[mpi]'``; the test extra brings
them); the ranks start from the ``mpiexec`` installed beside this Python.
"""

import json
import os
import pathlib
import shutil
import subprocess
import sys

import numpy as np
import pytest

pytest.importorskip("mpi4py", reason="MPI tests need the mpi extra: pip install "
                                     "'grainflow[mpi]'")

SCRIPTS = pathlib.Path(__file__).parents[1] / "mpi"


def mpiexec():
    here = pathlib.Path(sys.executable).parent
    found = shutil.which("mpiexec", path=str(here)) or shutil.which("mpiexec")
    if found is None:
        pytest.fail("mpi4py is installed but no mpiexec was found beside it or on PATH")
    return found


def run_ranks(n, script, *options, timeout=300):
    env = dict(os.environ, NUMBA_NUM_THREADS="1", OMP_NUM_THREADS="1")
    result = subprocess.run([mpiexec(), "-n", str(n), sys.executable, str(SCRIPTS / script),
                             *options],
                            capture_output=True, text=True, timeout=timeout, env=env)
    assert result.returncode == 0, result.stdout[-2000:] + result.stderr[-4000:]
    return result.stdout


@pytest.mark.parametrize("ranks", [1, 2, 3, 4])
def test_halo_exchange_matches_serial(ranks):
    out = run_ranks(ranks, "check_halo.py")
    cases = int(out.split("ok")[-1].split()[0])
    assert cases > 0


@pytest.mark.parametrize("ranks", [1, 2, 3, 4])
def test_distributed_pressure_solve_matches_serial(ranks):
    # four ranks oversubscribe the two-core CI machine: the rib channel case alone there
    out = run_ranks(ranks, "check_pressure.py", *(["--quick"] if ranks > 3 else []))
    assert int(out.split("ok")[-1].split()[0]) > 0


@pytest.mark.parametrize("ranks", [1, 2, 3, 4])
def test_decomposed_dem_matches_serial(ranks):
    """The decomposed soft-sphere DEM (``dem.distributed``) against the serial model: 300
    steps of a periodic box of colliding particles, every decomposition of the rank count on
    the DEM's own blocks and on a fluid grid's blocks (owned particles within their fluid
    block), and fluid blocks whose upper ranks hold no particle; particles migrating between
    ranks; positions within 2.5e-15 m, velocities within
    3.5e-12 m/s (10 x the measured), the same contact and rebuild counts."""
    out = run_ranks(ranks, "check_dem.py")
    assert int(out.split("ok")[-1].split()[0]) > 0


@pytest.mark.parametrize("ranks", [1, 2, 3, 4])
def test_decomposed_flow_solver_matches_serial(ranks):
    """The decomposed flow solver (``FlowSolver.on_ranks``) against the serial one over 12
    steps of a perturbed channel (AB2/CN + Vreman at a held bulk velocity, y kept whole), the
    channel with the dynamic Smagorinsky model (local and x-z plane-averaged coefficient), the
    same channel with the Heun scheme split along every axis, without and with the
    Smagorinsky model and van Driest damping (on 3 ranks split along y the middle block's
    damping needs the wall blocks' friction velocity: without that line sum the velocity
    differs by 1.4e-4, measured 8.2e-13 with it), the channel and the box with solid
    obstacles whose faces lie on the block faces (without the neighbours' solid cells the
    velocity differs by 0.07-0.18, measured 5.2e-12 with them), an inflow-outflow duct, and
    the duct with a travelling fluid-fraction dip (VANS models B and A): every allowed
    decomposition of the rank count, velocity and pressure within the bounds of
    ``tests/mpi/check_flow.py`` (10 x the measured, set by the pressure tolerance)."""
    out = run_ranks(ranks, "check_flow.py", *(["--quick"] if ranks > 3 else []))
    assert int(out.split("ok")[-1].split()[0]) > 0


@pytest.mark.parametrize("ranks", [2, 3])
def test_flow_solver_with_the_slab_fft_pressure_matches_serial(ranks):
    """A channel of 74,880 cells (too large to gather) on blocks split along x: its pressure
    is the slab FFT solve; 10 steps within 1e-14 of the serial solver's velocity, relative
    (``tests/mpi/check_flow_slab.py``: measured 6.6e-16 and 8.3e-16)."""
    out = run_ranks(ranks, "check_flow_slab.py")
    assert float(out.split("ok")[-1].split()[0]) < 1e-14


@pytest.mark.parametrize("ranks", [2, 3])
def test_ribbed_channel_on_ranks_matches_one_process(ranks):
    """The ribbed-channel LES (``validation.ribbed_channel``) on ranks: 40 steps of the
    channel of 4 cells per rib height through the run loop, checkpointed half way and
    continued on the ranks and on one process; velocity, mid-span sums and time step
    within 5e-7 of the serial model's, relative (``tests/mpi/check_ribbed_channel.py``:
    measured 3.9e-15 on 2 ranks, 5.2e-8 on 3 by the pressure tolerance)."""
    out = run_ranks(ranks, "check_ribbed_channel.py")
    assert int(out.split("ok")[-1].split()[0]) == 3


@pytest.mark.parametrize("ranks", [1, 2, 3, 4])
def test_block_mapper_matches_serial(ranks):
    """The vertex deposition of each rank's particles on its block (owned particles up to
    0.9 of a cell outside it, centres past a wall) against the serial deposition: solids
    fraction and force density within 6.2e-15 of their largest values, the totals over the
    ranks within 1.1e-14 of sum |q|; a velocity field interpolated to them within 1.2e-14 of
    its largest value; the fused fluid-force pass through the block mapper within 1.9e-14 of
    the serial mapper's; the implicit exchange's conservative filter within 6.2e-15 (10 x
    the measured); blocks of one cell along a split axis refused on every rank
    (``tests/mpi/check_coupling_blocks.py``)."""
    out = run_ranks(ranks, "check_coupling_blocks.py")
    assert int(out.split("ok")[-1].split()[0]) > 0


@pytest.mark.parametrize("ranks", [2, 3])
def test_coupled_model_on_ranks_matches_serial(ranks):
    """The coupled CFD-DEM model on ranks (``build_coupled(config, comm=...)``: the fluid on
    its blocks, the particles of each block, deposition, interpolation and the fused force
    pass through ``coupling.blocks``) against the serial model: 20 coupled steps of the
    bubbling bed on a touching lattice (contacts from the first step; no subgrid model, the
    dynamic model with the frozen sub-step drag, the dual grid) and of a small sediment
    channel (dual grid, dynamic model, periodic axes split, three quadrant probes, and the
    probe's box mean), also in parcels of l = 2, the pressure solved to 1e-10, and the
    channel's grains in a prescribed linear flow (its fluid the same bits on every rank),
    and the channel with added mass, fluid stress, lift and the Basset history force
    (their lagged state and stored increments following the grains through about 100
    migrations per rank: the lagged state reset at each sub-step, the velocities differ by
    5.7e-3 m/s, the increments reset at each migration 4.7e-3 m/s; without the halo
    exchange of the velocity gradient a contact opens where the serial run has none), and
    the channel with a solid rib the grains hit (without the neighbours' solid cells 0.22
    m/s); bounds 4-10 x the measured (``tests/mpi/check_coupled.py``)."""
    out = run_ranks(ranks, "check_coupled.py")
    assert int(out.split("ok")[-1].split()[0]) > 0


def run_cli(ranks, *args, cwd, timeout=300):
    env = dict(os.environ, NUMBA_NUM_THREADS="1", OMP_NUM_THREADS="1")
    command = [sys.executable, "-c", "import sys; from grainflow.cli import main; "
               "sys.exit(main())", *args]
    if ranks > 1:
        command = [mpiexec(), "-n", str(ranks)] + command
    return subprocess.run(command, capture_output=True, text=True, timeout=timeout, env=env,
                          cwd=cwd)


def rows(path):
    with open(path) as handle:
        header, *lines = [line.strip().split(",") for line in handle if line.strip()]
    return {name: [float(line[k]) for line in lines] for k, name in enumerate(header)}


def test_mpiexec_run_and_restart_on_another_rank_count(tmp_path):
    """``mpiexec -n 2 grainflow run`` stopped half way, continued by ``mpiexec -n 3 ...
    --restart``: the time series of the serial run to round-off (measured: contact force
    2e-14 N of 4.2 N, the other columns equal in their 10 printed digits), versions.json
    records the ranks and the blocks."""
    case = ["run", "fcc-bed", "--set", "time.end_time=0.006", "--quiet"]
    serial = run_cli(1, *case, "--output", "serial", cwd=tmp_path)
    assert serial.returncode == 0, serial.stderr
    first = run_cli(2, *case, "--stop-time", "0.003", "--output", "ranks", cwd=tmp_path)
    assert first.returncode == 0, first.stderr
    assert first.stdout.count("grainflow: fcc-bed stopped") == 1  # rank 0 reports alone
    second = run_cli(3, "run", "--output", "ranks", "--restart", "--quiet", cwd=tmp_path)
    assert second.returncode == 0, second.stderr
    a, b = rows(tmp_path / "serial" / "timeseries.csv"), rows(tmp_path / "ranks" /
                                                             "timeseries.csv")
    assert a["step"] == b["step"] and a["step"][-1] == 300
    # (neighbor_rebuilds: the restarted ranks build their lists afresh, one build more)
    for key in ("kinetic_energy", "momentum_y", "contact_count", "max_overlap_fraction",
                "contact_force_y"):
        scale = max(abs(v) for v in a[key]) or 1.0
        assert max(abs(x - y) for x, y in zip(a[key], b[key])) <= 1e-9 * scale, key
    versions = json.loads((tmp_path / "ranks" / "versions.json").read_text())
    assert versions["ranks"] == 3 and versions["decomposition"].count(",") == 2
    assert versions["threads_per_rank"] == 1 and "MPICH" in versions["mpi_library"] \
        or "Open MPI" in versions["mpi_library"]


def last_snapshot(path):
    """``(time, {name: array})`` of the last snapshot of an HDF5 snapshot file."""
    h5py = pytest.importorskip("h5py")
    with h5py.File(path, "r") as handle:
        group = handle["snapshots"]
        last = group[sorted(group)[-1]]
        return float(last.attrs["time"]), {k: last[k][()] for k in last}


#: coupled run through the command line: the pressure solved to 1e-10 so that the ranks and
#: the serial run differ by round-off
COUPLED_RUN = ["run", "bubbling-bed", "--set", "time.end_time=0.01", "--set",
               "fluid.pressure_tolerance=1e-10", "--set", "output.timeseries_interval=0.001",
               "--quiet"]


def test_mpiexec_coupled_run_and_restart_on_another_rank_count(tmp_path):
    """``mpiexec -n 2 grainflow run bubbling-bed`` (the default case: dynamic Smagorinsky,
    the inflow ramped up) stopped half way and continued by ``mpiexec -n 3 ... --restart``
    against the serial run: the time series (measured at most 1.5e-12 of a column's largest
    value, a vector's components scaled by their largest; bound 10 x that plus one unit of
    the 10th significant digit that timeseries.csv prints: a column of small values, the
    rotational energy of 7e-15 J, differed by that unit alone, 1e-24 J, once the pressure
    solve took another path to its tolerance), the last particle snapshot
    (by ident; measured 3.8e-13 relative, the velocities) and fluid snapshot (fields of the
    whole grid; measured 5.6e-11, the fluid velocity, set by the pressure tolerance), each
    bound 10 x the measured; versions.json with the ranks and blocks. Solver columns
    (iterations, continuity residual) and the rebuild count (the restarted ranks build
    their lists afresh) are not compared."""
    serial = run_cli(1, *COUPLED_RUN, "--output", "serial", cwd=tmp_path)
    assert serial.returncode == 0, serial.stderr
    first = run_cli(2, *COUPLED_RUN, "--stop-time", "0.005", "--output", "ranks", cwd=tmp_path)
    assert first.returncode == 0, first.stderr
    assert first.stdout.count("grainflow: bubbling-bed stopped") == 1
    second = run_cli(3, "run", "--output", "ranks", "--restart", "--quiet", cwd=tmp_path)
    assert second.returncode == 0, second.stderr
    a, b = rows(tmp_path / "serial" / "timeseries.csv"), rows(tmp_path / "ranks" /
                                                             "timeseries.csv")
    assert a["step"] == b["step"] and a["step"][-1] == 50
    for key in a:
        if key in ("pressure_iterations", "max_continuity_residual", "neighbor_rebuilds"):
            continue
        group = [k for k in a if k[:-1] == key[:-1]] if key[-2:] in ("_x", "_y", "_z") \
            else [key]
        scale = max(abs(v) for k in group for v in a[k]) or 1.0
        # plus one unit of the 10th printed digit: the resolution of timeseries.csv
        assert all(abs(x - y) <= 1.5e-11 * scale + 1e-9 * max(abs(x), abs(y))
                   for x, y in zip(a[key], b[key])), key
    for name, fields, bound in (("particles.h5", ("position", "velocity"), 3.8e-12),
                                ("fluid.h5", ("velocity", "pressure", "fluid_fraction"),
                                 5.6e-10)):
        (t_a, ref), (t_b, got) = (last_snapshot(tmp_path / run / name)
                                  for run in ("serial", "ranks"))
        assert t_a == pytest.approx(0.01) and t_b == pytest.approx(0.01)
        if "ident" in ref:
            assert np.array_equal(ref["ident"], got["ident"])
        for key in fields:
            assert got[key].shape == ref[key].shape
            assert np.abs(got[key] - ref[key]).max() <= bound * np.abs(ref[key]).max(), key
    versions = json.loads((tmp_path / "ranks" / "versions.json").read_text())
    assert versions["ranks"] == 3 and versions["decomposition"] == "3,1,1"


def test_mpiexec_refuses_what_it_cannot_run(tmp_path):
    coupled = run_cli(2, "run", "bubbling-bed", "--set", "output.contact_trace=[[0, 1]]",
                      "--smoke", "--output", "c", cwd=tmp_path)
    assert coupled.returncode == 2
    assert coupled.stderr.count("grainflow: configuration error: output.contact_trace on 2 "
                                "MPI ranks") == 1
    assert "Traceback" not in coupled.stderr
    typo = run_cli(2, "run", "bubbling-bed", "--decomposition", "1,two,1", "--smoke",
                   "--output", "n", cwd=tmp_path)
    assert typo.returncode == 2 and typo.stderr.count("allowed three integers >= 1") == 1
    blocks = run_cli(2, "run", "fcc-bed", "--decomposition", "2,2,1", "--smoke",
                     "--output", "b", cwd=tmp_path)
    assert blocks.returncode == 2 and "makes 4 blocks for 2 ranks" in blocks.stderr
    alone = run_cli(1, "run", "fcc-bed", "--decomposition", "2,1,1", "--smoke",
                    "--output", "a", cwd=tmp_path)
    assert alone.returncode == 2 and "mpiexec -n N" in alone.stderr
    # a folder holding a run: refused on every rank by the root's check, reported once
    first = run_cli(2, "run", "fcc-bed", "--smoke", "--quiet", "--output", "d", cwd=tmp_path)
    assert first.returncode == 0, first.stderr
    again = run_cli(2, "run", "fcc-bed", "--smoke", "--output", "d", cwd=tmp_path)
    assert again.returncode == 2 and again.stderr.count("already holds a run") == 1


ONE_RANK_FAILS = """
import sys
import grainflow.cases as cases
from mpi4py import MPI
from grainflow.cli import main
from grainflow.config import ConfigError
from grainflow.parallel.communicator import RankExit

RankExit.grace_s = 1.0
if MPI.COMM_WORLD.Get_rank() == 1:
    def refuse(*args, **kwargs):
        raise ConfigError("particles.count = 7: refused on rank 1 alone")
    cases.build_simulation = refuse
sys.exit(main())
"""


def test_an_error_on_one_rank_ends_every_rank(tmp_path):
    """A configuration error raised on rank 1 alone while rank 0 goes on into the build's
    collective calls: rank 1 writes its error (which rank 0 cannot report) and ends both
    ranks after ``RankExit.grace_s`` (1 s here) instead of leaving rank 0 waiting for it
    (without the agreement the run hangs until the 120 s limit)."""
    env = dict(os.environ, NUMBA_NUM_THREADS="1", OMP_NUM_THREADS="1")
    done = subprocess.run([mpiexec(), "-n", "2", sys.executable, "-c", ONE_RANK_FAILS, "run",
                           "fcc-bed", "--smoke", "--output", "o"], capture_output=True,
                          text=True, timeout=120, env=env, cwd=tmp_path)
    assert done.returncode != 0
    assert done.stderr.count("grainflow: configuration error: particles.count = 7: refused "
                             "on rank 1 alone") == 1, done.stderr
    assert "Traceback" not in done.stderr


def test_parallel_table_sets_the_blocks_and_the_option_overrides_it(tmp_path):
    """``[parallel] decomposition`` of the case file picks the blocks, ``--decomposition``
    wins over it, and a table that does not fit the rank count is refused once."""
    table = ("--set", "parallel.decomposition=[1,2,1]", "--smoke", "--quiet")
    for name, extra, dims in (("table", (), "1,2,1"),
                              ("option", ("--decomposition", "2,1,1"), "2,1,1")):
        done = run_cli(2, "run", "fcc-bed", *table, *extra, "--output", name, cwd=tmp_path)
        assert done.returncode == 0, done.stderr
        versions = json.loads((tmp_path / name / "versions.json").read_text())
        assert versions["decomposition"] == dims
    wrong = run_cli(2, "run", "fcc-bed", "--set", "parallel.decomposition=[3,1,1]",
                    "--smoke", "--output", "w", cwd=tmp_path)
    assert wrong.returncode == 2 and "Traceback" not in wrong.stderr
    assert wrong.stderr.count("parallel.decomposition = 3,1,1: makes 3 blocks for 2 "
                              "ranks") == 1


@pytest.mark.parametrize("ranks", [2, 3])
def test_blocks_follow_a_falling_bed(ranks):
    """A lattice thrown at the floor of a box split vertically: the rebuilds move the split
    positions after the particles (imbalance 0.4 -> 0.017 on 2 ranks; on 3 the grid lines of
    the search cells allow no better than 0.48), no particle lost, the serial positions to
    1e-15 m (measured 2.6e-16 m)."""
    out = run_ranks(ranks, "check_rebalance.py")
    assert "rebalances" in out.split("ok")[-1]
