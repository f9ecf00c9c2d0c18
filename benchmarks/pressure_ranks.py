"""Iterations of the distributed pressure solve (``parallel.pressure``) against the serial
MG-PCG on the sediment channel's kind of grid (periodic x and z, y refined at the bed as
``WallRefined``, a random fluid fraction in 0.5-1), for one decomposition, to a relative
residual of 1e-6:

    mpiexec -n 8 python benchmarks/pressure_ranks.py 24,65,24 8,1,1 [GATHER_CELLS]

Prints on rank 0 the distributed multigrid's block levels, the gathered level's shape,
whether its hierarchy is the serial one, and the iterations and wall time of both solves
(the serial one runs on every rank after the distributed one; the first call of each also
compiles or loads its kernels).
"""

import sys
import time

import numpy as np

from grainflow.numerics.grids import StructuredGrid, Uniform, WallRefined, axis_faces
from grainflow.numerics.poisson import PoissonSolver
from grainflow.parallel.communicator import world
from grainflow.parallel.decomposition import BlockDecomposition
from grainflow.parallel.multigrid import GATHER_CELLS
from grainflow.parallel.pressure import DistributedPoissonSolver


def main():
    comm = world()
    shape = tuple(int(v) for v in sys.argv[1].split(","))
    dims = tuple(int(v) for v in sys.argv[2].split(","))
    gather = int(sys.argv[3]) if len(sys.argv) > 3 else GATHER_CELLS
    faces = StructuredGrid(axis_faces(Uniform(0.0, 0.12, shape[0])),
                           axis_faces(WallRefined(0.0, 0.04, shape[1], 2.0e-4, 20)),
                           axis_faces(Uniform(0.0, 0.06, shape[2]))).faces
    periodic = (True, False, True)
    rng = np.random.default_rng(3)
    eps = rng.uniform(0.5, 1.0, shape)
    rhs = rng.standard_normal(shape)
    solver = DistributedPoissonSolver(faces, periodic, BlockDecomposition(shape, dims, periodic),
                                      comm, gather_cells=gather)
    (x0, x1), (y0, y1), (z0, z1) = solver.block
    solver.set_coefficient(eps[x0:x1, y0:y1, z0:z1])
    start = time.perf_counter()
    _, info = solver.solve(rhs[x0:x1, y0:y1, z0:z1], tolerance=1e-6)
    wall = time.perf_counter() - start
    serial = PoissonSolver(faces, periodic, method="mgpcg")
    serial.set_coefficient(eps)
    start = time.perf_counter()
    _, reference = serial.solve(rhs, tolerance=1e-6)
    serial_wall = time.perf_counter() - start
    if comm.rank == 0:
        grid = solver.multigrid
        print(f"{shape} blocks {dims}: {len(grid.levels)} block levels, gathered "
              f"{grid.serial_levels[0].shape}, serial hierarchy {grid.serial_hierarchy}; "
              f"distributed {info['iterations']} iterations {wall:.3f} s; serial "
              f"{reference['iterations']} iterations {serial_wall:.3f} s")


if __name__ == "__main__":
    main()
