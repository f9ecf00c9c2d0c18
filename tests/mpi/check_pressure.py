"""Run under ``mpiexec -n N``: the distributed pressure solve against the serial solver of
``numerics.poisson`` for every decomposition of N ranks.

1. A stretched grid with a variable fluid fraction: periodic x and z (channel) with and
   without blocked cells (a rib), no periodic axis, every axis periodic with the rib; the
   multigrid's gathered level at its default size and from 8 cells (every level the blocks
   can coarsen a block level), and the Schwarz preconditioner. Each solver and the serial
   MG-PCG solve to a relative residual of 1e-11. Where the distributed multigrid has the
   serial hierarchy (even splits), the solutions agree within 1.1e-15 of max|phi|
   (measured, 1-4 ranks): bound 1e-14. Otherwise (the Schwarz preconditioner; block-wise
   pairs at an odd split; another line axis where the split cuts the serial one) they
   differ by the solve error of each, measured at most 2.3e-11: bound 1e-9.
2. A wall-clustered channel (line relaxation along y) with a deeper hierarchy, gathered from
   16 cells: the same two bounds.
3. The channel with a constant coefficient: the gathered direct solve, the serial solver's
   bits exactly; and, with the gathered solve turned off (a grid too large for it), the
   slab FFT solve (``parallel.fft_pressure``) on the blocks that split x or z alone,
   within 1.0e-15 of max|phi| of the serial FFT solution (bound ``SLAB_BOUND``), the
   multigrid on the others.

Prints "ok <cases> iterations <min>-<max> errors <largest per kind>" on rank 0.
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
BOUND_SAME_CYCLE = 1e-14
#: the slab FFT solve against the serial FFT solve (the same transforms in another order):
#: measured at most 1.0e-15 of max|phi| on 1-4 ranks; bound 10 x
SLAB_BOUND = 1e-14
#: the solver's options: the multigrid with its gathered level at the default size, and
#: small enough that every level of this small grid the blocks can coarsen is a block
#: level; the Schwarz preconditioner
OPTIONS = ({}, {"gather_cells": 8}, {"method": "schwarz-pcg"})


def compare(comm, faces, periodic, dims, coefficient, rhs, reference, worst, label,
            **options):
    """Solve on the blocks of ``dims`` and check against the serial ``reference`` (the
    bound by kind, module docstring); the largest error per kind goes to ``worst``.
    Returns the iterations."""
    shape = tuple(f.size - 1 for f in faces)
    solver = DistributedPoissonSolver(faces, periodic, BlockDecomposition(shape, dims,
                                                                          periodic),
                                      comm, **options)
    (x0, x1), (y0, y1), (z0, z1) = solver.block
    solver.set_coefficient(coefficient[x0:x1, y0:y1, z0:z1])
    phi, info = solver.solve(rhs[x0:x1, y0:y1, z0:z1], tolerance=TOLERANCE)
    whole = solver.halo.gather(phi[None])
    same = solver.method == "mgpcg" and solver.multigrid.serial_hierarchy
    kind = "serial cycle" if same else info["method"]
    if comm.rank == 0:
        error = float(np.abs(whole[0] - reference).max() / np.abs(reference).max())
        worst[kind] = max(worst.get(kind, 0.0), error)
        if not error <= (BOUND_SAME_CYCLE if same else BOUND):
            raise AssertionError(f"{label} dims {dims} {kind}: error {error:.3g}")
        if "-v" in sys.argv:
            levels = len(solver.multigrid.levels) if solver.method == "mgpcg" else "-"
            print(label, dims, kind, levels, info["iterations"])
    return info["iterations"]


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
    worst = {}
    for dims, (periodic, coefficient), options in itertools.product(
            all_dims(comm.size), settings, OPTIONS):
        serial = PoissonSolver(faces, periodic, method="mgpcg")
        serial.set_coefficient(coefficient)
        reference, _ = serial.solve(rhs, tolerance=TOLERANCE)
        label = f"periodic {periodic} blocked {coefficient is blocked}"
        iterations.append(compare(comm, faces, periodic, dims, coefficient, rhs, reference,
                                  worst, label, **options))
        cases += 1
    # a deeper hierarchy: a wall-clustered channel (line relaxation along y), every level
    # down to 16 cells a block level
    faces = (np.linspace(0.0, 1.0, 25), 1.0 - np.cos(np.linspace(0.0, np.pi, 21)),
             np.linspace(0.0, 2.0, 17))
    shape = tuple(f.size - 1 for f in faces)
    periodic = (True, False, True)
    eps, rhs = rng.uniform(0.4, 1.0, shape), rng.standard_normal(shape)
    serial = PoissonSolver(faces, periodic, method="mgpcg")
    serial.set_coefficient(eps)
    reference, _ = serial.solve(rhs, tolerance=TOLERANCE)
    for dims in all_dims(comm.size):
        iterations.append(compare(comm, faces, periodic, dims, eps, rhs, reference, worst,
                                  "channel", gather_cells=16))
        cases += 1
    # a constant coefficient on this small grid: the serial direct solve of the gathered
    # right-hand side on every rank, the serial bits
    serial = PoissonSolver(faces, periodic, method="auto")
    reference, serial_info = serial.solve(rhs)
    for dims in all_dims(comm.size):
        solver = DistributedPoissonSolver(faces, periodic, BlockDecomposition(shape, dims,
                                                                              periodic), comm)
        (x0, x1), (y0, y1), (z0, z1) = solver.block
        phi, info = solver.solve(rhs[x0:x1, y0:y1, z0:z1])
        whole = solver.halo.gather(phi[None])
        if comm.rank == 0 and not (info["method"] == f"gathered-{serial_info['method']}"
                                   and np.array_equal(whole[0], reference)):
            raise AssertionError(f"constant coefficient, dims {dims}: {info['method']}, "
                                 f"error {np.abs(whole[0] - reference).max():.3g}")
        cases += 1
    # the same grid too large to gather (direct_cells=1): the slab FFT solve where the
    # blocks split x or z alone (parallel.fft_pressure), the multigrid elsewhere
    for dims in all_dims(comm.size):
        decomposition = BlockDecomposition(shape, dims, periodic)
        solver = DistributedPoissonSolver(faces, periodic, decomposition, comm,
                                          direct_cells=1)
        (x0, x1), (y0, y1), (z0, z1) = solver.block
        phi, info = solver.solve(rhs[x0:x1, y0:y1, z0:z1], tolerance=TOLERANCE)
        whole = solver.halo.gather(phi[None])
        slab = dims[1] == 1 and min(dims[0], dims[2]) == 1
        if comm.rank == 0:
            error = float(np.abs(whole[0] - reference).max() / np.abs(reference).max())
            kind = info["method"]
            worst[kind] = max(worst.get(kind, 0.0), error)
            if (kind == "slab-fft") != slab or not error <= (SLAB_BOUND if slab else BOUND):
                raise AssertionError(f"constant coefficient, dims {dims}, not gathered: "
                                     f"{kind}, error {error:.3g}")
        cases += 1
    if comm.rank == 0:
        errors = ", ".join(f"{k} {v:.2g}" for k, v in sorted(worst.items()))
        print(f"ok {cases} iterations {min(iterations)}-{max(iterations)} errors {errors}")
    return 0


if __name__ == "__main__":
    run_checked(main)
