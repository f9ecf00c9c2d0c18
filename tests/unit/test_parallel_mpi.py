"""The MPI halo exchange on 1, 2, 3 and 4 ranks (oversubscribed on a small machine): every
decomposition of each rank count against the serial answer (``tests/mpi/check_halo.py``).

Needs mpi4py and an MPI runtime (``pip install 'grainflow[mpi]'``; the test extra brings
them); the ranks start from the ``mpiexec`` installed beside this Python.
"""

import os
import pathlib
import shutil
import subprocess
import sys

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
    steps of a periodic box of colliding particles, every decomposition of the rank count,
    particles migrating between ranks; positions within 2.5e-15 m, velocities within
    3.5e-12 m/s (10 x the measured), the same contact and rebuild counts."""
    out = run_ranks(ranks, "check_dem.py")
    assert int(out.split("ok")[-1].split()[0]) > 0
