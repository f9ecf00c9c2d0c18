"""Single-grid and dual-grid void-fraction mappers behind one interface (models.md 3.3-3.4).

``make_void_fraction_mapper(kind, fluid_grid, periodic, particle_cell_size)`` returns an object
with

* ``fluid_fraction(positions, radii) -> (nx, ny, nz)`` eps_f on the *fluid* grid [-];
* ``deposit_force(positions, forces) -> (3, nx, ny, nz)`` force density on the fluid grid
  [N/m^3] (pass the drag on the particles; the fluid source is minus this);
* ``deposit(positions, radii, forces) -> (eps_f, force_density)`` both in one pass;
* ``interpolate(field, positions) -> (N,) | (N, m)`` a fluid-grid field at the particles.

``kind="single"`` (:class:`SingleGridMapper`): vertex weighting on the fluid grid itself and
trilinear interpolation from it.

``kind="dual"`` (:class:`DualGridMapper`, Deb & Tafti 2013): a uniform *particle grid* over
the same box with cells of about ``particle_cell_size`` (3 particle diameters recommended),
``n_a = max(1, round(L_a / particle_cell_size))``. Deposition is vertex weighting on the
particle grid; the particle-grid densities are mapped onto the fluid grid by exact volume
overlap, a tensor product of 1-D overlap matrices::

    O_a[J, I] = |[x_J-1/2, x_J+1/2] n [X_I-1/2, X_I+1/2]|           overlap length [m]
    phi_fluid[J] = sum_I O[J, I] phi_particle[I] / V_J               (prolongation P)
    u_particle[I] = sum_J O[J, I] u_fluid[J] / V_I                   (restriction R)

``sum_J V_J phi_fluid[J] = sum_I V_I phi_particle[I]`` holds for any stretched fluid grid, so
particle volume and force totals are conserved to round-off; a uniform eps stays uniform
(rows of P sum to 1). Interpolation to particles restricts the fluid field to the particle grid
(volume averages, exact for linear fields at the particle-cell centres) and interpolates
trilinearly there; the particles then see the coarse grid's velocity and eps, as in
models.md 3.4 ("transfer the fluid velocity to the particle grid; compute drag on particles
from the particle grid's velocity and eps").
"""

from __future__ import annotations

import numpy as np

from numba import prange

from grainflow.coupling.interpolation import Interpolator
from grainflow.coupling.void_fraction import VertexDeposition, as_rows, sphere_volumes
from grainflow.numerics.compile import parallel_and_serial, runs_parallel
from grainflow.numerics.fields import Field
from grainflow.numerics.grids import StructuredGrid
from grainflow.registry import family

#: recommended particle-grid cell size in particle diameters (Deb & Tafti 2013)
RECOMMENDED_PARTICLE_CELL_DIAMETERS = 3.0


def overlap_matrix(target_faces, source_faces):
    """1-D overlap lengths ``O[J, I]`` [m] of target cells J with source cells I."""
    t = np.asarray(target_faces, dtype=np.float64)
    s = np.asarray(source_faces, dtype=np.float64)
    lo = np.maximum(t[:-1, None], s[None, :-1])
    hi = np.minimum(t[1:, None], s[None, 1:])
    return np.maximum(hi - lo, 0.0)


def particle_grid_for(fluid_grid, particle_cell_size):
    """Uniform particle grid over the fluid grid's box with cells of about
    ``particle_cell_size`` [m] (``n_a = max(1, round(L_a / size))`` per axis)."""
    size = np.broadcast_to(np.asarray(particle_cell_size, dtype=np.float64), (3,))
    if not np.all(np.isfinite(size)) or np.any(size <= 0.0):
        raise ValueError(f"particle_cell_size = {particle_cell_size!r} m: allowed > 0 "
                         f"(about {RECOMMENDED_PARTICLE_CELL_DIAMETERS:g} particle diameters)")
    shape = tuple(max(1, int(round(length / s))) for length, s in zip(fluid_grid.lengths, size))
    return StructuredGrid.uniform(fluid_grid.lower, fluid_grid.upper, shape)


def sparse_rows(matrix):
    """Padded row-sparse form ``(index, weight)`` of a dense 1-D transfer matrix: row J holds
    the columns with non-zero weight (padding: index 0, weight 0)."""
    nonzero = matrix != 0.0
    width = max(1, int(nonzero.sum(axis=1).max()))
    index = np.zeros((matrix.shape[0], width), dtype=np.int64)
    weight = np.zeros((matrix.shape[0], width))
    for row in range(matrix.shape[0]):
        cols = np.flatnonzero(nonzero[row])
        index[row, :cols.size] = cols
        weight[row, :cols.size] = matrix[row, cols]
    return index, weight


def _tensor_map(ix, wx, iy, wy, iz, wz, src, out):
    """``out[q, I, J, K] = sum wx[I, a] wy[J, b] wz[K, c] src[q, ix[I, a], iy[J, b], iz[K, c]]``."""
    for i in prange(out.shape[1]):
        for j in range(out.shape[2]):
            for k in range(out.shape[3]):
                for q in range(out.shape[0]):
                    s = 0.0
                    for a in range(ix.shape[1]):
                        for b in range(iy.shape[1]):
                            wab = wx[i, a] * wy[j, b]
                            for c in range(iz.shape[1]):
                                s += wab * wz[k, c] * src[q, ix[i, a], iy[j, b], iz[k, c]]
                    out[q, i, j, k] = s


_tensor_map_parallel, _tensor_map_serial = parallel_and_serial(_tensor_map, cache=True)


def _apply_axes(sparse, values, parallel=None):
    """Apply one sparse 1-D matrix per axis to the last three axes of ``values`` (m, n0, n1,
    n2). (A dense ``einsum`` or batched ``matmul`` cost 20-60 ms per call here, most of it in
    BLAS threading of tiny products; this loop costs well under 1 ms on the bed grids.)
    ``parallel`` None: ``runs_parallel("grid-map", outputs x stencil)`` (the sediment
    channel's 468,000 fluid cells: 23-26 ms per prolongation or restriction serial)."""
    values = np.ascontiguousarray(values, dtype=np.float64)
    shape = (values.shape[0],) + tuple(index.shape[0] for index, _ in sparse)
    out = np.empty(shape)
    if parallel is None:
        stencil = int(np.prod([index.shape[1] for index, _ in sparse]))
        parallel = runs_parallel("grid-map", out.size * stencil)
    kernel = _tensor_map_parallel if parallel else _tensor_map_serial
    kernel(*sparse[0], *sparse[1], *sparse[2], values, out)
    return out


class SingleGridMapper:
    """Vertex weighting and trilinear interpolation on the fluid grid (models.md 3.3).

    Parameters
    ----------
    fluid_grid : StructuredGrid
    periodic : sequence of 3 bool
    wall : {"extrapolate", "clamp"}
        Interpolation of bare arrays next to walls (Fields with halos use their ghosts).
    parallel : bool or None
        Kernel choice (None: by particle count).
    """

    kind = "single"

    def __init__(self, fluid_grid, periodic=(False, False, False), wall="extrapolate",
                 parallel=None):
        self.fluid_grid = fluid_grid
        self.deposition = VertexDeposition(fluid_grid, periodic, parallel)
        self.periodic = self.deposition.periodic
        self.interpolator = Interpolator(fluid_grid, self.periodic, wall, parallel)

    # deposition on the grid the particles are deposited on; the dual mapper overrides _to_fluid
    def _deposit(self, positions, values):
        return self.deposition.deposit(positions, values)

    def _to_fluid(self, density):
        return density

    def solids_fraction(self, positions, radii):
        """eps_s [-] on the fluid grid, shape ``(nx, ny, nz)``."""
        positions = np.asarray(positions, dtype=np.float64).reshape(-1, 3)
        volumes = np.broadcast_to(sphere_volumes(radii), positions.shape[:1])
        return self._to_fluid(self._deposit(positions, volumes)[None])[0]

    def fluid_fraction(self, positions, radii):
        """eps_f = 1 - eps_s [-] on the fluid grid, shape ``(nx, ny, nz)`` (unclipped)."""
        return 1.0 - self.solids_fraction(positions, radii)

    def deposit_force(self, positions, forces):
        """Force density [N/m^3] of per-particle ``forces`` [N] on the fluid grid,
        shape ``(3, nx, ny, nz)``; ``sum density * V_cell = sum forces``."""
        return self.deposit_density(positions, np.asarray(forces).reshape(-1, 3))

    def deposit_density(self, positions, values):
        """Density [unit/m^3] of per-particle ``values`` (N, m) [unit] on the fluid grid,
        shape ``(m, nx, ny, nz)``, in one pass; ``sum density * V_cell = sum values``."""
        values = np.asarray(values, dtype=np.float64)
        return self._to_fluid(self._deposit(positions, as_rows(values)))

    def deposit(self, positions, radii, forces):
        """``(eps_f, force_density)`` in one deposition pass (4 components)."""
        positions = np.asarray(positions, dtype=np.float64).reshape(-1, 3)
        forces = np.asarray(forces, dtype=np.float64).reshape(-1, 3)
        volumes = np.broadcast_to(sphere_volumes(radii), positions.shape[:1])
        both = self._to_fluid(self._deposit(positions, np.column_stack([volumes, forces])))
        return 1.0 - both[0], both[1:]

    def interpolate(self, field, positions):
        """Trilinear value of a fluid-grid ``field`` (Field, ``(nx, ny, nz)`` or
        ``(m, nx, ny, nz)``) at ``positions`` [m]: ``(N,)`` or ``(N, m)``."""
        return self.interpolator(field, positions)

    def interpolation_samples(self, field):
        """``(values, coordinates, bin tables, axis modes, lower, upper)`` that
        :meth:`interpolate` samples for a bare ``(m, nx, ny, nz)`` fluid-grid ``field``
        (for fused kernels, ``coupling.fluid_force_kernel``)."""
        values, coords, tables, modes, _ = self.interpolator.samples(self._restrict(field))
        return values, coords, tables, modes, self.interpolator.lower, self.interpolator.upper

    def _restrict(self, field):
        return field


class DualGridMapper(SingleGridMapper):
    """Dual-grid mapper (Deb & Tafti 2013; models.md 3.4), see the module docstring.

    Parameters
    ----------
    fluid_grid : StructuredGrid
    periodic : sequence of 3 bool
    particle_cell_size : float or sequence of 3 float
        Target particle-grid cell size [m] (about 3 particle diameters).
    wall, parallel : see :class:`SingleGridMapper`.
    """

    kind = "dual"

    def __init__(self, fluid_grid, periodic=(False, False, False), particle_cell_size=None,
                 wall="extrapolate", parallel=None):
        if particle_cell_size is None:
            raise ValueError("particle_cell_size [m] is required for kind = 'dual' "
                             f"(about {RECOMMENDED_PARTICLE_CELL_DIAMETERS:g} particle diameters)")
        self.fluid_grid = fluid_grid
        self.particle_grid = particle_grid_for(fluid_grid, particle_cell_size)
        self.deposition = VertexDeposition(self.particle_grid, periodic, parallel)
        self.periodic = self.deposition.periodic
        self.interpolator = Interpolator(self.particle_grid, self.periodic, wall, parallel)
        overlaps = [overlap_matrix(fluid_grid.faces[a], self.particle_grid.faces[a])
                    for a in range(3)]
        self.prolongation = [sparse_rows(o / fluid_grid.widths[a][:, None])
                             for a, o in enumerate(overlaps)]
        self.restriction = [sparse_rows(o.T / self.particle_grid.widths[a][:, None])
                            for a, o in enumerate(overlaps)]

    def _to_fluid(self, density):
        return _apply_axes(self.prolongation, density)

    def to_particle_grid(self, field):
        """Volume averages of a fluid-grid field on the particle grid, ``(m, Nx, Ny, Nz)``."""
        if isinstance(field, Field):
            field = field.interior
        values = np.asarray(field, dtype=np.float64)
        scalar = values.ndim == 3
        out = _apply_axes(self.restriction, values[None] if scalar else values)
        return out[0] if scalar else out

    def to_fluid_grid(self, density):
        """Conservative map of a particle-grid density (``(Nx, Ny, Nz)`` or
        ``(m, Nx, Ny, Nz)``) onto the fluid grid."""
        values = np.asarray(density, dtype=np.float64)
        scalar = values.ndim == 3
        out = self._to_fluid(values[None] if scalar else values)
        return out[0] if scalar else out

    def interpolate(self, field, positions):
        """Fluid-grid ``field`` restricted to the particle grid, then trilinear at
        ``positions`` [m]."""
        return self.interpolator(self._restrict(field), positions)

    def _restrict(self, field):
        return np.ascontiguousarray(self.to_particle_grid(field))


VOID_FRACTION_MAPPERS = family("void_fraction_mapper")
VOID_FRACTION_MAPPERS.register("single", SingleGridMapper,
                               "vertex weighting and trilinear interpolation on the fluid grid")
VOID_FRACTION_MAPPERS.register("dual", DualGridMapper,
                               "coarse particle grid (~3 d) mapped onto the fluid grid by volume "
                               "overlap (Deb & Tafti 2013)")


def make_void_fraction_mapper(kind, fluid_grid, periodic=(False, False, False),
                              particle_cell_size=None, wall="extrapolate", parallel=None):
    """Mapper of ``kind`` "single" or "dual" (see the module docstring).

    Parameters
    ----------
    kind : {"single", "dual"}
    fluid_grid : StructuredGrid
    periodic : sequence of 3 bool
    particle_cell_size : float, optional
        Particle-grid cell size [m]; required for "dual", ignored by "single".
    wall : {"extrapolate", "clamp"}
    parallel : bool or None
    """
    cls = VOID_FRACTION_MAPPERS.get(kind, "coupling.void_fraction")
    if cls is DualGridMapper:
        return cls(fluid_grid, periodic, particle_cell_size, wall, parallel)
    return cls(fluid_grid, periodic, wall, parallel)
