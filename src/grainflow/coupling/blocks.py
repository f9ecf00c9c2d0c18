"""The coupling's grid operations on one rank's block of the fluid grid: deposition
(``BlockDeposition``), interpolation (``BlockInterpolation``), the single-grid mapper
made of the two (``BlockGridMapper``), the dual-grid mapper with the particle grid whole on
every rank (``BlockDualGridMapper``) and the implicit exchange's conservative filter
(``block_conservative_filter``).

Deposition
----------
The vertex-weighted deposition of ``coupling.void_fraction`` on one rank's block.

Each rank deposits the particles it owns. Between neighbour-list rebuilds an owned particle
may have drifted out of its block by less than one cell, so the rank deposits on its block
grown by one cell on every side it shares with another block (the *extended* block, the
whole grid's cells there; a periodic axis held by the block stays periodic). A particle puts
its weights on the 8 vertices of its cell, so the rank's vertex sums ``Q_v`` cover the
vertex planes of the extended block; a vertex plane near a block face is also covered by the
neighbour. Along each split axis in turn (x, y, z, each plane over the whole extent of the
other two axes, so edge and corner vertices collect all the ranks that share them) a rank
sends the neighbour the two vertex planes the neighbour's cells read and adds the two it
receives:

    lower face at grid line ``lo``:  send the planes ``lo - 1, lo``,  add into ``lo, lo + 1``
    upper face at grid line ``hi``:  send the planes ``hi, hi + 1``,  add into ``hi - 1, hi``

(a particle of the lower neighbour in cell ``lo`` weights the vertices ``lo`` and ``lo + 1``,
one of this rank in cell ``lo - 1`` weights ``lo - 1`` and ``lo``). Then every vertex that a
cell of the block reads holds the sum over all ranks, the vertex volumes are the whole
grid's (both sides' cells), and the cell values ``(1/8) sum_v Q_v / V_v`` of the block's
cells are the serial deposition's up to the order of the sums. The ranks' totals
``sum_c phi_c V_c`` add up to ``sum_p q_p`` to round-off (tests:
``tests/mpi/check_coupling_blocks.py``).

Interpolation
-------------
The trilinear interpolation of ``coupling.interpolation`` from a block's field to the
particles a rank owns. For a ``Field`` its samples are the cell centres of the grown block
and one ghost layer beyond: across an interface two layers of the neighbour's cells (a halo
exchange two cells deep), at a box face the field's boundary ghost as the serial solver
fills it. A bare cell array (the fused force kernel's stacked fields) has no ghosts: it is
sampled on the block grown by two cells across each interface and bare at box faces, where
the serial ``Interpolator`` extrapolates from the first two centres, as here. The
sample coordinates are the whole grid's (``parallel.blocks.BlockGrid``), so a particle up to
one cell outside its block gets the serial value up to round-off
(``tests/mpi/check_coupling_blocks.py``).
"""

from __future__ import annotations

import numpy as np

from grainflow.coupling.dual_grid import DualGridMapper, SingleGridMapper, overlap_matrix, \
    sparse_rows
from grainflow.coupling.interpolation import Interpolator
from grainflow.coupling.void_fraction import VertexDeposition, _cells_serial
from grainflow.numerics.fields import Field


class BlockDeposition:
    """Vertex deposition of the particles a rank owns onto the cells of its block.

    Parameters
    ----------
    block : grainflow.parallel.blocks.GridBlock
        This rank's block of the whole grid.
    parallel : bool or None
        As ``VertexDeposition`` (the per-thread deposit of the rank's particles).

    Notes
    -----
    Blocks must have at least 2 cells along a split axis (``ValueError`` otherwise).
    ``deposit(positions, values)`` takes the particles this rank owns, each within one cell
    of its block across a shared face (not wrapped across a split periodic axis: the
    coordinates continue past the block's faces) and clamped onto a wall as the serial
    deposition; it returns the block's cell densities [q / m^3] (collective).
    """

    def __init__(self, block, parallel=None):
        self.block = block
        _check_two_cells(block, "deposition")
        self.grid, self.inner = block.grown(1)
        self.below = [(a, 0) in block.interfaces for a in range(3)]
        self.above = [(a, 1) in block.interfaces for a in range(3)]
        self.deposition = VertexDeposition(self.grid, block.local_periodic, parallel)
        self.lower, self.upper = self.grid.lower, self.grid.upper

    def deposit(self, positions, values):
        """The block's cell densities ``(m, n_x, n_y, n_z)`` (``(n_x, n_y, n_z)`` for 1-D
        ``values``) of the owned particles' ``values`` (collective)."""
        scalar = np.ndim(values) == 1
        positions = np.ascontiguousarray(positions, np.float64).reshape(-1, 3)
        self._check_reach(positions)
        q = self.deposition.vertex_values(positions, values)        # (m, nvx, nvy, nvz)
        q = np.ascontiguousarray(q)
        self._sum_shared(q)
        m = q.shape[0]
        buffer = np.ascontiguousarray(np.moveaxis(q, 0, -1).reshape(1, -1, m))
        out = np.empty((m,) + self.grid.shape)
        _cells_serial(buffer, self.deposition.inverse_vertex_volumes,
                      *self.deposition.periodic, out)
        cells = np.ascontiguousarray(out[(slice(None),) + tuple(self.inner)])
        return cells[0] if scalar else cells

    def _check_reach(self, positions):
        """Refuse a particle beyond the extended block on a shared side (it would be
        clamped onto the extension's edge): one line naming it."""
        for a in range(3):
            if self.deposition.periodic[a] or not (self.below[a] or self.above[a]):
                continue
            x = positions[:, a]
            bad = np.flatnonzero((self.below[a] & (x < self.lower[a]))
                                 | (self.above[a] & (x > self.upper[a])))
            if bad.size:
                raise ValueError(f"particle {int(bad[0])} at {positions[bad[0]].tolist()} m "
                                 f"lies more than one cell outside rank {self.block.rank}'s "
                                 f"block along {'xyz'[a]} ([{self.lower[a]}, "
                                 f"{self.upper[a]}] m): migrate it first")

    def _sum_shared(self, q):
        """Add the neighbours' vertex sums into the planes this block's cells read
        (module docstring), axis after axis."""
        comm = self.block.comm
        neighbours = self.block.exchange.neighbours
        for a in range(3):
            if not (self.below[a] or self.above[a]):
                continue
            lower, upper = (neighbours[a][0] if self.below[a] else None,
                            neighbours[a][1] if self.above[a] else None)
            view = np.moveaxis(q, a + 1, 0)                    # (nv_a, m, ...) a view
            n = view.shape[0]
            shape = (2,) + view.shape[1:]
            recv = np.zeros(shape)
            # extended vertex e is grid line lo - 1 + e (with a lower interface): my planes
            # (hi, hi + 1) are the last two, (lo - 1, lo) the first two
            send = np.ascontiguousarray(view[n - 2:n]) if upper is not None \
                else np.zeros(shape)
            comm.sendrecv(send, upper, recv, lower, tag=40 + 2 * a)
            from_below = recv.copy() if lower is not None else None
            send = np.ascontiguousarray(view[0:2]) if lower is not None else np.zeros(shape)
            comm.sendrecv(send, lower, recv, upper, tag=41 + 2 * a)
            if from_below is not None:   # the lower neighbour's (lo, lo + 1) into mine
                view[1:3] += from_below
            if upper is not None:        # the upper neighbour's (hi - 1, hi) into mine
                view[n - 3:n - 1] += recv


class BlockInterpolation:
    """Trilinear interpolation (``coupling.interpolation``) of a block's cell field to the
    particles a rank owns, each within one cell of its block (module docstring,
    "Interpolation").

    Parameters
    ----------
    block : grainflow.parallel.blocks.GridBlock
    parallel : bool or None
        As ``Interpolator``.
    """

    def __init__(self, block, wall="extrapolate", parallel=None):
        self.block = block
        _check_two_cells(block, "interpolation")
        self.grid, _ = block.grown(1)
        self.interpolator = Interpolator(self.grid, block.local_periodic, wall, parallel)
        # bare arrays (no ghost layer): the block grown by two cells, the box faces bare
        self.bare_grid, _ = block.grown(2)
        self.bare = Interpolator(self.bare_grid, block.local_periodic, wall, parallel)

    def grown_field(self, field):
        """``GridBlock.grown_field``: the block ``Field`` on the grown block (collective)."""
        return self.block.grown_field(field)

    def grown_bare(self, values):
        """``GridBlock.grown_bare``: a bare block array on the block grown by two cells
        (collective)."""
        return self.block.grown_bare(values)

    def __call__(self, field, positions):
        """``field`` at the owned particles' ``positions`` (N, 3) [m]: a block ``Field``
        (halo filled; its boundary ghosts are used at box faces) or a bare block array
        ``(n_x, n_y, n_z)`` / ``(m, n_x, n_y, n_z)`` (interpolated as the serial
        ``Interpolator`` does bare arrays); (N,) or (N, m) (collective)."""
        if isinstance(field, Field):
            return self.interpolator(self.grown_field(field), positions)
        values = np.asarray(field, np.float64)
        grown = self.grown_bare(values[None] if values.ndim == 3 else values)
        return self.bare(grown[0] if values.ndim == 3 else grown, positions)

    def samples(self, field):
        """``(values, coordinates, bin tables, modes, lower, upper)`` of a bare block array
        ``(m, n_x, n_y, n_z)``, for the fused force kernel (``SingleGridMapper
        .interpolation_samples``; collective)."""
        values, coords, tables, modes, _ = self.bare.samples(self.grown_bare(field))
        return values, coords, tables, modes, self.bare.lower, self.bare.upper


class BlockGridMapper(SingleGridMapper):
    """The single-grid mapper (``coupling.dual_grid.SingleGridMapper``: vertex deposition
    and trilinear interpolation on the fluid grid) on one rank's block: the same methods
    (``fluid_fraction``, ``deposit_density``, ``deposit_force``, ``interpolate``,
    ``interpolation_samples``), for the particles the rank owns, on the block's cells
    (``BlockDeposition``, ``BlockInterpolation``; collective).

    Parameters
    ----------
    block : grainflow.parallel.blocks.GridBlock
    wall : {"extrapolate", "clamp"}
        As ``SingleGridMapper``.
    parallel : bool or None
    """

    def __init__(self, block, wall="extrapolate", parallel=None):
        self.block = block
        self.fluid_grid = block.grid
        self.deposition = BlockDeposition(block, parallel)
        self.periodic = tuple(block.local_periodic)
        self.interpolator = BlockInterpolation(block, wall, parallel)

    def interpolation_samples(self, field):
        return self.interpolator.samples(np.asarray(field, np.float64))


class BlockDualGridMapper(DualGridMapper):
    """The dual-grid mapper (``coupling.dual_grid.DualGridMapper``: vertex deposition on a
    coarse uniform particle grid, mapped onto the fluid grid by volume overlap) on one
    rank's fluid block: the same methods, for the particles the rank owns, with fluid-grid
    arrays of the block's cells (collective).

    The particle grid is held whole on every rank (its cells are about 3 diameters, some
    tens of times fewer than the fluid's): a rank deposits its particles on it and the
    ranks' grids are summed (one reduction of the grid per deposition); a fluid field is
    restricted by each rank from its block's cells (the restriction's columns of the block)
    and the ranks' parts summed, so every rank interpolates from the whole particle-grid
    field; the restriction computes only the particle cells the block's cells overlap (the
    others get nothing from it), and the prolongation takes the block's rows. The result is
    the serial mapper's up to the order of the sums; the reductions' size is that of the
    whole particle grid, which bounds how far this scales (docs/parallel.md).

    Parameters
    ----------
    block : grainflow.parallel.blocks.GridBlock
    particle_cell_size : float or sequence of 3 float
        As ``DualGridMapper`` [m].
    wall, parallel : as ``DualGridMapper``.
    """

    def __init__(self, block, particle_cell_size, wall="extrapolate", parallel=None):
        super().__init__(block.whole, block.periodic, particle_cell_size, wall, parallel)
        self.block = block
        self.fluid_grid = block.grid
        whole, particle = block.whole, self.particle_grid
        self.prolongation, self.restriction = [], []
        #: per axis the particle cells ``(first, end)`` the block's fluid cells overlap
        self.restriction_rows = []
        for a, (lo, hi) in enumerate(block.block):
            overlap = overlap_matrix(whole.faces[a], particle.faces[a])
            self.prolongation.append(sparse_rows((overlap / whole.widths[a][:, None])[lo:hi]))
            rows = overlap.T[:, lo:hi] / particle.widths[a][:, None]
            touched = np.flatnonzero(np.any(rows != 0.0, axis=1))
            first, end = int(touched[0]), int(touched[-1]) + 1
            self.restriction_rows.append((first, end))
            self.restriction.append(sparse_rows(rows[first:end]))

    def _deposit(self, positions, values):
        """The whole particle grid's densities of every rank's particles (collective)."""
        return self.block.sum(self.deposition.deposit(positions, values))

    def to_particle_grid(self, field):
        """Volume averages of a block field on the whole particle grid (collective): this
        block's share on the particle cells it overlaps, placed in the whole grid and
        summed over the ranks."""
        part = super().to_particle_grid(field)
        whole = np.zeros(part.shape[:-3] + tuple(self.particle_grid.shape))
        (x0, x1), (y0, y1), (z0, z1) = self.restriction_rows
        whole[..., x0:x1, y0:y1, z0:z1] = part
        return self.block.sum(whole)


def block_conservative_filter(block, density, volumes):
    """``numerics.operators.conservative_filter`` of a block's cell density across the
    ranks: the binomial (1/4, 1/2, 1/4) spread of the cell totals along each axis in turn,
    the neighbours across an interface taken from the halo exchange (after the previous
    axes' passes, as the serial filter has them), the quarter at a box wall kept in its cell,
    a periodic axis held by the block wrapped (collective: one exchange per split axis).
    ``density`` (m, n_x, n_y, n_z) [unit/m^3], ``volumes`` the block's cell volumes [m^3]."""
    q = np.asarray(density, dtype=np.float64) * volumes[None]
    for axis in range(3):
        a = axis + 1
        if block.whole.shape[axis] == 1:
            continue
        if block.local_periodic[axis]:
            q = 0.5 * q + 0.25 * (np.roll(q, 1, axis=a) + np.roll(q, -1, axis=a))
            continue
        halo = np.zeros(block.exchange.local_shape(q.shape[0]))
        halo[:, 1:-1, 1:-1, 1:-1] = q
        if block.interfaces:
            block.exchange.fill(halo)
        inner = [slice(None)] + [slice(1, -1)] * 3
        below, above = list(inner), list(inner)
        below[a], above[a] = slice(0, -2), slice(2, None)
        lower, upper = halo[tuple(below)], halo[tuple(above)]
        if (axis, 0) not in block.interfaces:  # a wall: the quarter stays in the cell
            index = [slice(None)] * 4
            index[a] = 0
            lower[tuple(index)] = q[tuple(index)]
        if (axis, 1) not in block.interfaces:
            index = [slice(None)] * 4
            index[a] = -1
            upper[tuple(index)] = q[tuple(index)]
        q = 0.5 * q + 0.25 * (lower + upper)
    return q / volumes[None]


def _check_two_cells(block, what):
    """Refuse (on every rank alike) a decomposition with a block of one cell along a split
    axis: a particle one cell outside its block would reach past the next block."""
    d = block.decomposition
    for a in range(3):
        widths = np.diff(d.splits[a])
        if d.dims[a] > 1 and widths.min() < 2:
            raise ValueError(f"decomposition {d.describe()}: a block of {int(widths.min())} "
                             f"cell along {'xyz'[a]}; the {what} needs blocks of at least 2 "
                             f"cells along a split axis (a particle one cell outside its "
                             f"block reaches the next block's cells only then); use fewer "
                             f"ranks along {'xyz'[a]}")
