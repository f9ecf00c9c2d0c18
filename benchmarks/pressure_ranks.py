"""Iterations of the distributed pressure solve (``parallel.pressure``) against the serial
MG-PCG on a wall-refined channel grid (cosine clustering in y, periodic x and z, a random
fluid fraction in 0.5-1), for one decomposition.

    mpiexec -n 2 python benchmarks/pressure_ranks.py 32,48,32 2,1,1

Prints the blocks, the iterations and the wall time of each solve (rank 0); the serial solve
runs on rank 0 after the distributed one.
"""

import sys
import time

import numpy as np

from grainflow.numerics.poisson import PoissonSolver
from grainflow.parallel.communicator import world
from grainflow.parallel.decomposition import BlockDecomposition
from grainflow.parallel.pressure import DistributedPoissonSolver


def main():
    comm = world()
    shape = tuple(int(v) for v in sys.argv[1].split(","))
    dims = tuple(int(v) for v in sys.argv[2].split(","))
    y = 1.0 - np.cos(np.linspace(0.0, np.pi, shape[1] + 1))
    faces = (np.linspace(0.0, 2 * np.pi, shape[0] + 1), y, np.linspace(0.0, np.pi, shape[2] + 1))
    periodic = (True, False, True)
    rng = np.random.default_rng(0)
    eps = rng.uniform(0.5, 1.0, shape)
    rhs = rng.standard_normal(shape)
    solver = DistributedPoissonSolver(faces, periodic, BlockDecomposition(shape, dims, periodic),
                                      comm)
    (x0, x1), (y0, y1), (z0, z1) = solver.block
    solver.set_coefficient(eps[x0:x1, y0:y1, z0:z1])
    start = time.perf_counter()
    _, info = solver.solve(rhs[x0:x1, y0:y1, z0:z1], tolerance=1e-8)
    wall = time.perf_counter() - start
    if comm.rank == 0:
        serial = PoissonSolver(faces, periodic, method="mgpcg")
        serial.set_coefficient(eps)
        start = time.perf_counter()
        _, reference = serial.solve(rhs, tolerance=1e-8)
        serial_wall = time.perf_counter() - start
        print(f"blocks {dims}: distributed {info['iterations']} iterations {wall:.3f} s; "
              f"serial {reference['iterations']} iterations {serial_wall:.3f} s")


if __name__ == "__main__":
    main()
