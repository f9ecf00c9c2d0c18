"""Micro benchmark: vertex-weighted deposition and trilinear interpolation (SSCP-I sizes).

``python -m grainflow.bench.deposition [particles] [repeats]`` times, for ``particles``
spheres (default 1e5, d = 3.256 mm) in the SSCP-I box on its 40 x 100 x 6 fluid grid, the
serial and parallel kernels of: volume deposition (eps_f), force deposition (3 components),
both together (4 components), trilinear interpolation of a 3-component field, the
dual-grid mapper, and the coupled model's fused fluid-force pass
(``coupling.fluid_force_kernel``: u and eps interpolated, Huilin-Gidaspow drag, buoyancy). Prints
the best of ``repeats`` times in ms as "wall / cpu" (cpu: process time of all threads, less
sensitive to other jobs on shared cores) and the thread count.
"""

import sys
import time

import numba
import numpy as np

from grainflow.coupling import fluid_force_kernel as ffk
from grainflow.coupling.dual_grid import make_void_fraction_mapper
from grainflow.coupling.interpolation import Interpolator
from grainflow.coupling.void_fraction import VertexDeposition, sphere_volumes
from grainflow.numerics.compile import PARALLEL_FROM
from grainflow.numerics.grids import StructuredGrid
from grainflow.physics.dense_drag import law_number


def _best(function, repeats, clock=time.perf_counter):
    function()
    best = np.inf
    for _ in range(repeats):
        t0 = clock()
        function()
        best = min(best, clock() - t0)
    return 1e3 * best


def _both(function, repeats):
    """'wall / cpu' best times [ms] (cpu = process time of all threads)."""
    return (f"{_best(function, repeats):6.2f} / "
            f"{_best(function, repeats, time.process_time):6.2f}")


def main(argv=None):
    argv = sys.argv[1:] if argv is None else argv
    n = int(float(argv[0])) if argv else 100_000
    repeats = int(argv[1]) if len(argv) > 1 else 20
    grid = StructuredGrid.uniform((0, 0, 0), (0.23, 1.22, 0.076), (40, 100, 6))
    rng = np.random.default_rng(0)
    positions = rng.uniform(grid.lower, grid.upper * np.array([1.0, 0.3, 1.0]), (n, 3))
    volumes = np.full(n, sphere_volumes(0.5 * 3.256e-3))
    forces = rng.normal(size=(n, 3)) * 1e-4
    both = np.column_stack([volumes, forces])
    field = rng.normal(size=(3,) + grid.shape)
    print(f"{n} particles, grid {grid.shape}, numba threads {numba.get_num_threads()}, "
          f"threading layer {numba.config.THREADING_LAYER}")
    for parallel in (False, True):
        dep = VertexDeposition(grid, (False, False, True), parallel=parallel)
        itp = Interpolator(grid, (False, False, True), parallel=parallel)
        label = "parallel" if parallel else "serial  "
        print(f"{label} volume (eps) {_both(lambda: dep.deposit(positions, volumes), repeats)}"
              f" | force {_both(lambda: dep.deposit(positions, forces), repeats)}"
              f" | volume+force {_both(lambda: dep.deposit(positions, both), repeats)}"
              f" | interpolate u {_both(lambda: itp(field, positions), repeats)}")
    for kind in ("single", "dual"):
        mapper = make_void_fraction_mapper(kind, grid, (False, False, True),
                                           particle_cell_size=3 * 3.256e-3)
        radii = np.full(n, 0.5 * 3.256e-3)
        print(f"mapper {kind:6s} fluid_fraction "
              f"{_both(lambda: mapper.fluid_fraction(positions, radii), repeats)}"
              f" | deposit {_both(lambda: mapper.deposit(positions, radii, forces), repeats)}"
              f" | interpolate {_both(lambda: mapper.interpolate(field, positions), repeats)}")
    _fluid_force_kernel(grid, positions, rng, repeats)


def _fluid_force_kernel(grid, positions, rng, repeats):
    n = positions.shape[0]
    fields = np.concatenate([rng.normal(size=(3,) + grid.shape),
                             rng.uniform(0.4, 1.0, (1,) + grid.shape)])
    velocity = rng.normal(0.0, 0.3, (n, 3))
    radii = np.full(n, 0.5 * 3.256e-3)
    mapper = make_void_fraction_mapper("single", grid, (False, False, True))
    kernel = ffk.FluidForceKernel(mapper, law_number("gidaspow-blend"), 1.205, 1.8e-5, 1.0,
                                  "B", 0.2, "full", np.array([0.0, -9.81, 0.0]))
    threshold = PARALLEL_FROM["fluid-force"]
    try:
        for label, value in (("serial  ", 10 ** 12), ("parallel", 0)):
            PARALLEL_FROM["fluid-force"] = value
            print(f"{label} fluid force kernel (u, eps, drag, buoyancy) "
                  f"{_both(lambda: kernel(positions, velocity, radii, fields), repeats)}")
    finally:
        PARALLEL_FROM["fluid-force"] = threshold


if __name__ == "__main__":
    main()
