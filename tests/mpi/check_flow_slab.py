"""Run under ``mpiexec -n N``: the decomposed flow solver on a channel grid too large for
the gathered direct pressure solve (74,880 cells: periodic uniform x and z, walls in y on a
geometric grid; Vreman, AB2/CN, the bulk velocity held), whose blocks split x alone, so
that its pressure is the slab FFT solve (``parallel.fft_pressure``), against the serial
solver (the serial FFT solve) over 10 steps from the same perturbed start. Prints "ok
<relative velocity difference>" on rank 0.
"""

import numpy as np

from grainflow.fluid.solver import FlowSolver
from grainflow.numerics.grids import Geometric, StructuredGrid, Uniform
from grainflow.parallel.communicator import MPICommunicator

from _guard import run_checked  # tests/mpi/_guard.py

STEPS = 10
#: measured 6.6e-16 (2 ranks) and 8.3e-16 (3 ranks) of the largest velocity; 10 x
BOUND = 1e-14


def main():
    comm = MPICommunicator()
    grid = StructuredGrid.stretched(Uniform(0.0, 1.0, 72), Geometric(0.0, 20, 1.08, upper=1.0),
                                    Uniform(0.0, 0.8, 52))
    rng = np.random.default_rng(1)
    u0 = np.zeros((3,) + grid.shape)
    u0[0] = 1.0
    u0 += 0.3 * rng.uniform(-1.0, 1.0, u0.shape)
    options = dict(periodic=(True, False, True), kinematic_viscosity=1e-3, les="vreman",
                   target_bulk_velocity=1.0, pressure_tolerance=1e-10)
    serial = FlowSolver(grid, **options)
    serial.set_velocity(u0)
    ranked = FlowSolver.on_ranks(grid, comm, dims=(comm.size, 1, 1), **options)
    ranked.set_velocity(ranked.block.cells(u0))
    if comm.size > 1 and ranked.projection.solver.slab_fft is None:
        raise AssertionError("the pressure is not the slab FFT solve")
    for _ in range(STEPS):
        serial.step(2e-3)
        ranked.step(2e-3)
    whole = ranked.block.gather(ranked.velocity.interior)
    if comm.rank != 0:
        return 0
    reference = serial.velocity.interior
    difference = float(np.abs(whole - reference).max() / np.abs(reference).max())
    print(f"ok {difference:.2e}")
    return 0 if difference < BOUND else 1


if __name__ == "__main__":
    run_checked(main)
