"""Run under ``mpiexec -n N``: the distributed pressure solve against the serial MG-PCG of
``numerics.poisson`` on a stretched grid with a variable fluid fraction, for every
decomposition of N ranks: periodic x and z (channel) with and without blocked cells (a rib),
no periodic axis, every axis periodic with the rib.

Both solve to a relative residual of 1e-11; the solutions then differ by the solve error of
each, measured at most ~1e-10 of max|phi|: the bound here is 1e-9 (10 x). Prints
"ok <cases> iterations <min>-<max>" on rank 0.
"""

import itertools
import sys

import numpy as np

from grainflow.numerics.poisson import PoissonSolver
from grainflow.parallel.communicator import MPICommunicator
from grainflow.parallel.decomposition import BlockDecomposition, all_dims
from grainflow.parallel.pressure import DistributedPoissonSolver

from _guard import run_checked  # tests/mpi/_guard.py

TOLERANCE = 1e-11
BOUND = 1e-9


def main():
    comm = MPICommunicator()
    rng = np.random.default_rng(7)
    faces = (np.linspace(0.0, 1.0, 13), np.cumsum(np.r_[0.0, rng.uniform(0.5, 1.5, 10)]),
             np.linspace(0.0, 2.0, 9))
    shape = tuple(f.size - 1 for f in faces)
    eps = rng.uniform(0.4, 1.0, shape)
    blocked = eps.copy()
    blocked[4:7, 0:3, :] = 0.0       # a rib on the lower wall, across the span
    rhs = rng.standard_normal(shape)
    cases, iterations = 0, []
    settings = (((True, False, True), eps), ((True, False, True), blocked),
                ((False, False, False), eps), ((True, True, True), blocked))
    if "--quick" in sys.argv:  # the channel with the rib only
        settings = settings[1:2]
    for dims, (periodic, coefficient) in itertools.product(all_dims(comm.size), settings):
        serial = PoissonSolver(faces, periodic, method="mgpcg")
        serial.set_coefficient(coefficient)
        reference, _ = serial.solve(rhs, tolerance=TOLERANCE)
        decomposition = BlockDecomposition(shape, dims, periodic)
        solver = DistributedPoissonSolver(faces, periodic, decomposition, comm)
        (x0, x1), (y0, y1), (z0, z1) = solver.block
        solver.set_coefficient(coefficient[x0:x1, y0:y1, z0:z1])
        phi, info = solver.solve(rhs[x0:x1, y0:y1, z0:z1], tolerance=TOLERANCE)
        whole = solver.halo.gather(phi[None])
        if comm.rank == 0:
            error = float(np.abs(whole[0] - reference).max() / np.abs(reference).max())
            if not error <= BOUND:
                raise AssertionError(f"dims {dims} periodic {periodic} blocked "
                                     f"{coefficient is blocked}: error {error:.3g}")
        iterations.append(info["iterations"])
        if comm.rank == 0 and "-v" in sys.argv:
            print(dims, periodic, coefficient is blocked, info["iterations"])
        cases += 1
    if comm.rank == 0:
        print(f"ok {cases} iterations {min(iterations)}-{max(iterations)}")
    return 0


if __name__ == "__main__":
    run_checked(main)
