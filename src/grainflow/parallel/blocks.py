"""One rank's block of a structured fluid grid, as the fluid engine needs it.

A ``GridBlock`` holds, for the rank of ``comm`` in a ``BlockDecomposition`` of the whole
grid:

* ``grid``: the block's own cells as a ``BlockGrid``, a ``StructuredGrid`` whose ghost
  geometry (``extended_centers`` / ``extended_widths``) across a face shared with another
  block is that of the whole grid there (the neighbour's cells, wrapped by the period across
  a split periodic axis), so every stencil weight of a block cell equals the undivided
  grid's;
* ``interfaces``: the (axis, side) faces shared with a neighbour block (both faces of a
  split periodic axis, the inner faces of a split bounded one); the boundary conditions of
  the whole domain become ``Interface()`` there (``local_conditions``), which
  ``numerics.boundaries.fill_halo`` leaves to the halo exchange;
* ``fill(field, bcs)``: the boundary conditions of the block's own box faces, then the halo
  exchange (``parallel.halo``) of every ghost layer across an interface, edges and corners
  included, in the same order as the serial fill (so ghost values agree with the undivided
  grid's, which the tests check);
* the face means of the fluid fraction across the interfaces (``face_means``);
* the block grown by one or two cells across its interfaces (``grown``) and a field or a
  bare cell array on it with two layers of the neighbours' cells (``grown_field``,
  ``grown_bare``: for the stencils that reach two cells, the dynamic subgrid model's and
  the coupling's interpolation);
* the global reductions (``sum``, ``max``, ``min``, ``plane_sum``) and the whole grid's
  arrays gathered on the root rank (``gather``) or cut from them (``cells``).

An axis held by one block keeps its own periodic wrap (``local_periodic``).
"""

from __future__ import annotations

import numpy as np

from grainflow.numerics.boundaries import fill_halo
from grainflow.numerics.fields import Field
from grainflow.numerics.grids import StructuredGrid
from grainflow.parallel.communicator import SerialCommunicator, agreed_flags, global_max, \
    global_min, global_sum, run_environment
from grainflow.parallel.decomposition import BlockDecomposition, automatic_dims
from grainflow.parallel.halo import HaloExchange
from grainflow.parallel.block_geometry import block_axis_geometry, face_harmonic_means


class BlockGrid(StructuredGrid):
    """The cells ``block`` of ``whole`` with the whole grid's ghost geometry at its
    ``interfaces`` (module docstring). Build it with :meth:`of`."""

    @classmethod
    def of(cls, whole, block, interfaces, whole_periodic):
        """The block ``((lo_x, hi_x), ...)`` of the ``StructuredGrid`` ``whole``;
        ``interfaces``: its (axis, side) faces shared with other blocks; ``whole_periodic``:
        the whole domain's periodic axes. On a periodic axis the range may reach two cells
        past either end (a block grown across the wrap): those cells are the wrapped ones,
        shifted by the period."""
        periodic = tuple(bool(p) for p in whole_periodic)
        grid = cls(*(_faces_between(whole.faces[a], lo, hi, periodic[a])
                     for a, (lo, hi) in enumerate(block)))
        object.__setattr__(grid, "whole", whole)
        object.__setattr__(grid, "block", tuple(tuple(int(v) for v in b) for b in block))
        object.__setattr__(grid, "interfaces", frozenset(interfaces))
        object.__setattr__(grid, "whole_periodic", periodic)
        return grid

    def _whole_ghosts(self, axis, halo, local, whole_of):
        """Replace the ghost entries of ``local`` (the block's extended array) on its
        interface sides by the whole grid's (``whole_of(h)``: its extended array with ``h``
        ghosts per side; more than ``halo`` by as far as a block grown across the wrap
        reaches past the axis's ends, so that it finds its neighbours' cells too)."""
        lo, hi = self.block[axis]
        sides = [(axis, s) in self.interfaces for s in (0, 1)]
        if not any(sides):
            return local
        margin = halo + max(0, -lo, hi - self.whole.shape[axis])
        whole = whole_of(margin)
        if sides[0]:
            local[:halo] = whole[lo - halo + margin:lo + margin]
        if sides[1]:
            local[halo + hi - lo:] = whole[hi + margin:hi + halo + margin]
        return local

    def extended_centers(self, axis, halo, periodic=False):
        """Centres [m] with ``halo`` ghosts per side: at an interface the whole grid's
        cells across it; at a box face mirrored (or wrapped when the block spans a periodic
        axis and ``periodic``), as ``StructuredGrid.extended_centers``."""
        local = super().extended_centers(axis, halo, periodic)
        if halo == 0:
            return local
        return self._whole_ghosts(axis, halo, local, lambda h: self.whole.extended_centers(
            axis, h, self.whole_periodic[axis]))

    def extended_widths(self, axis, halo, periodic=False):
        """Widths [m] with ``halo`` ghosts per side, as :meth:`extended_centers`."""
        local = super().extended_widths(axis, halo, periodic)
        if halo == 0:
            return local
        return self._whole_ghosts(axis, halo, local, lambda h: self.whole.extended_widths(
            axis, h, self.whole_periodic[axis]))


def _faces_between(faces, lo, hi, periodic):
    """Face coordinates of the cells ``lo .. hi - 1`` of one axis; on a periodic axis
    ``lo`` may reach -2 and ``hi`` ``n + 2`` (the wrapped cells, shifted by the period)."""
    n = faces.size - 1
    if 0 <= lo and hi <= n:
        return faces[lo:hi + 1]
    if not periodic or lo < -2 or hi > n + 2 or n < 2:
        raise ValueError(f"cells {lo}..{hi - 1} of an axis of {n} cells")
    length = faces[-1] - faces[0]
    wrapped = np.concatenate([faces[n - 2:n] - length, faces, faces[1:3] + length])
    return wrapped[lo + 2:hi + 3]


class GridBlock:
    """This rank's block of the whole grid (module docstring).

    Parameters
    ----------
    grid : StructuredGrid
        The whole grid (every rank holds it: face coordinates only).
    periodic : tuple of 3 bool
        The whole domain's periodic axes.
    comm : communicator (``parallel.communicator``), optional
        Default one rank.
    dims : tuple of int, optional
        Blocks per axis (product = ranks); default ``automatic_dims`` of the grid (the
        flow solver chooses its own, ``fluid.solver.automatic_blocks``).
    line_weights : sequence of 3 arrays, optional
        The cost of each grid line of each axis (``coupling.coupled``: its cells and
        particles); the split positions then cut it into equal parts
        (``parallel.decomposition.weighted_splits``, blocks of at least two cells where
        the grid has room), else the splits are even.
    """

    def __init__(self, grid, periodic, comm=None, dims=None, line_weights=None):
        self.comm = comm if comm is not None else SerialCommunicator()
        self.whole = grid
        self.periodic = tuple(bool(p) for p in periodic)
        if dims is None:
            dims = automatic_dims(self.comm.size, grid.shape)
        self.decomposition = self.decomposition_of(grid.shape, self.periodic, self.comm.size,
                                                   dims, line_weights)
        self.exchange = HaloExchange(self.decomposition, self.comm, 1)
        self.rank = self.comm.rank
        self.block = self.exchange.block
        self.shape = self.exchange.block_shape
        dims = self.decomposition.dims
        self.interfaces = frozenset(
            (a, s) for a in range(3) for s in range(2)
            if dims[a] > 1 and self.exchange.neighbours[a][s] is not None)
        self.local_periodic = tuple(self.periodic[a] and dims[a] == 1 for a in range(3))
        self.grid = BlockGrid.of(grid, self.block, self.interfaces, self.periodic)
        self._face_geometry = [block_axis_geometry(grid.faces[a], self.periodic[a],
                                                   *self.block[a]) for a in range(3)]
        self._exchange2 = None  # two ghost layers (``grown_field``, ``grown_bare``)
        self._grown = {}

    @staticmethod
    def decomposition_of(shape, periodic, ranks, dims, line_weights=None):
        """The ``BlockDecomposition`` of the blocks (the constructor's arguments): even
        splits, or the splits cutting ``line_weights`` into equal parts with blocks of at
        least two cells where every split axis has room for them."""
        min_cells = 2 if all(shape[a] >= 2 * dims[a] for a in range(3)) else 1
        return BlockDecomposition.automatic(ranks, shape, periodic, dims, min_cells,
                                            line_weights=line_weights)

    def holds(self, points):
        """Which of ``points`` (n, 3) [m] lie in this rank's block (half-open cells of the
        whole grid, the upper box face to the last block): each point in exactly one
        block."""
        points = np.atleast_2d(np.asarray(points, np.float64))
        inside = np.ones(len(points), bool)
        for a in range(3):
            faces = self.whole.faces[a]
            cell = np.clip(np.searchsorted(faces, points[:, a], side="right") - 1, 0,
                           faces.size - 2)
            inside &= (cell >= self.block[a][0]) & (cell < self.block[a][1])
        return inside

    def grown(self, cells):
        """``(grid, inner)``: the block grown by ``cells`` (1 or 2) across each interface
        as a ``BlockGrid`` (the coupling's reach: an owned particle drifts less than a cell
        out of its block between rebuilds; two cells for the samples of a bare cell array,
        which has no ghost layer to bracket such a particle with), and the slices of the
        block's own cells within it."""
        if cells in self._grown:
            return self._grown[cells]
        ranges = tuple((lo - cells * ((a, 0) in self.interfaces),
                        hi + cells * ((a, 1) in self.interfaces))
                       for a, (lo, hi) in enumerate(self.block))
        inner = tuple(slice(lo - glo, hi - glo) for (lo, hi), (glo, _)
                      in zip(self.block, ranges))
        self._grown[cells] = (BlockGrid.of(self.whole, ranges, self.interfaces,
                                           self.periodic), inner)
        return self._grown[cells]

    def _two_layer_exchange(self):
        """The halo exchange of two ghost layers (made at the first use)."""
        if self._exchange2 is None:
            self._exchange2 = HaloExchange(self.decomposition, self.comm, 2)
            n = self.shape
            # per axis, the part of a two-layer array that is kept: both layers across an
            # interface (the grown cell and its ghost), one at a box face or on a periodic
            # axis held whole (the field's own ghost) ...
            self._keep_field = (slice(None),) + tuple(
                slice(0 if (a, 0) in self.interfaces else 1,
                      n[a] + 4 if (a, 1) in self.interfaces else n[a] + 3) for a in range(3))
            # ... and for a bare cell array, both layers across an interface, none elsewhere
            self._keep_bare = (slice(None),) + tuple(
                slice(0 if (a, 0) in self.interfaces else 2,
                      n[a] + 4 if (a, 1) in self.interfaces else n[a] + 2) for a in range(3))
        return self._exchange2

    def grown_field(self, field):
        """The ``Field`` on the block grown by one cell (``grown(1)``, halo 1) of a block
        ``Field`` whose halo is filled (``fill``): its cells and box-face ghosts, and two
        layers of the neighbours' cells across each interface, edges and corners included
        (collective). A stencil that reaches two cells gives, on the block's own cells, the
        values of the undivided grid."""
        exchange = self._two_layer_exchange()
        data = np.zeros(exchange.local_shape(field.components))
        data[:, 1:-1, 1:-1, 1:-1] = field.data
        exchange.fill(data)
        return Field(self.grown(1)[0], field.components, 1, field.name,
                     np.ascontiguousarray(data[self._keep_field]))

    def grown_bare(self, values):
        """A bare block cell array ``(m, n_x, n_y, n_z)`` on the block grown by two cells
        (``grown(2)``): two layers of the neighbours' cells across each interface, nothing
        at a box face (collective)."""
        exchange = self._two_layer_exchange()
        values = np.asarray(values, np.float64)
        data = np.zeros(exchange.local_shape(values.shape[0]))
        data[:, 2:-2, 2:-2, 2:-2] = values
        exchange.fill(data)
        return np.ascontiguousarray(data[self._keep_bare])

    @property
    def size(self):
        return self.comm.size

    @property
    def is_root(self):
        return self.comm.rank == 0

    def local_conditions(self, bcs):
        """The whole domain's ``BoundaryConditions`` as this block sees them:
        ``Interface()`` on its interfaces, the others unchanged."""
        return bcs.with_interfaces(sorted(self.interfaces))

    def fill(self, field, bcs):
        """Fill the halo of ``field`` (a ``Field`` on ``grid``, halo 1): ``bcs`` (local
        conditions, ``local_conditions``) on the box faces, then the exchange across the
        interfaces."""
        fill_halo(field, bcs)
        if self.interfaces:
            self.exchange.fill(field.data)
        return field

    def face_means(self, values):
        """The projection's face fluid fraction ``eps_f`` from the cell field ``values`` of
        this block: per axis ``n_a + 1`` faces (face i between cells i - 1 and i), the
        distance-weighted harmonic mean of the two cells (``parallel.pressure``), the
        neighbour's cell across an interface or the wrap of a periodic axis; a box face of a
        bounded axis takes its adjacent cell's value (collective: one halo exchange)."""
        values = np.ascontiguousarray(values, np.float64)
        halo = np.zeros(self.exchange.local_shape(1))
        halo[0, 1:-1, 1:-1, 1:-1] = values
        self.exchange.fill(halo)
        faces = face_harmonic_means(halo[0], self._face_geometry)
        for a in range(3):
            if self.periodic[a]:
                continue
            index = [slice(None)] * 3
            for side, cell, at in ((0, 0, 0), (1, -1, -1)):
                if self.block[a][side] == (0, self.whole.shape[a])[side]:
                    index[a] = at
                    faces[a][tuple(index)] = np.take(values, cell, axis=a)
        return faces

    def sum(self, value):
        """Sum over the ranks (a number, or an array element by element)."""
        return global_sum(self.comm, value)

    def max(self, value):
        return global_max(self.comm, value)

    def min(self, value):
        return global_min(self.comm, value)

    def plane_sum(self, values, axis):
        """Sums over the planes normal to ``axis`` of the whole grid of a block field
        ``(..., n_x, n_y, n_z)`` of this block: ``(..., N_axis)`` on every rank."""
        values = np.asarray(values, np.float64)
        nd = values.ndim - 3
        others = tuple(nd + b for b in range(3) if b != axis)
        local = np.sum(values, axis=others)
        whole = np.zeros(local.shape[:-1] + (self.whole.shape[axis],))
        lo, hi = self.block[axis]
        whole[..., lo:hi] = local
        return self.sum(whole)

    def axes_sum(self, values, axes):
        """Sums over ``axes`` of the whole grid of a block field ``(..., n_x, n_y, n_z)``:
        ``(..., m_x, m_y, m_z)`` with ``m = 1`` along ``axes`` and this block's cells along
        the others, the same on every rank sharing those cells (collective)."""
        values = np.asarray(values, np.float64)
        nd = values.ndim - 3
        axes = tuple(sorted(int(a) for a in axes))
        local = np.sum(values, axis=tuple(nd + a for a in axes), keepdims=True)
        shape = list(local.shape)
        cut = [slice(None)] * values.ndim
        for a in range(3):
            if a not in axes:
                shape[nd + a] = self.whole.shape[a]
                cut[nd + a] = slice(*self.block[a])
        whole = np.zeros(shape)
        whole[tuple(cut)] = local
        return self.sum(whole)[tuple(cut)]

    def cells(self, whole_values):
        """This block's part ``(..., n_x, n_y, n_z)`` of a whole-grid cell array."""
        (x0, x1), (y0, y1), (z0, z1) = self.block
        return np.ascontiguousarray(np.asarray(whole_values)[..., x0:x1, y0:y1, z0:z1])

    def gather_with_halo(self, data, root=0):
        """The whole grid's field with its halo ``(c, N_x + 2, N_y + 2, N_z + 2)`` on
        ``root`` (None elsewhere) from every rank's ``data`` (its block with one halo
        layer): the ghost layers first, then every block's own cells over them, so a ghost
        between two blocks never covers the owner's cell; the box faces' ghosts are those of
        the blocks on them."""
        pieces = self.comm.gather((self.block, np.ascontiguousarray(data)), root=root)
        if pieces is None:
            return None
        whole = np.zeros((data.shape[0],) + tuple(n + 2 for n in self.whole.shape))
        for ((x0, x1), (y0, y1), (z0, z1)), values in pieces:
            whole[:, x0:x1 + 2, y0:y1 + 2, z0:z1 + 2] = values
        for ((x0, x1), (y0, y1), (z0, z1)), values in pieces:
            whole[:, x0 + 1:x1 + 1, y0 + 1:y1 + 1, z0 + 1:z1 + 1] = values[:, 1:-1, 1:-1, 1:-1]
        return whole

    def gather_faces(self, faces, root=0):
        """The whole grid's face arrays (per axis ``N_a + 1`` faces on that axis) on
        ``root`` (None elsewhere) from every rank's three face arrays of its block (a face
        between two blocks is held by both, with the same value)."""
        pieces = self.comm.gather((self.block, [np.asarray(f) for f in faces]), root=root)
        if pieces is None:
            return None
        out = []
        for a in range(3):
            shape = list(self.whole.shape)
            shape[a] += 1
            whole = np.zeros(shape)
            for block, arrays in pieces:
                cut = [slice(lo, hi) for lo, hi in block]
                cut[a] = slice(block[a][0], block[a][1] + 1)
                whole[tuple(cut)] = arrays[a]
            out.append(whole)
        return out

    def gather(self, values, root=0):
        """The whole grid's cell array ``(..., N_x, N_y, N_z)`` on ``root`` (None on the
        other ranks) from every rank's block array ``(..., n_x, n_y, n_z)``."""
        values = np.asarray(values, np.float64)
        lead = values.shape[:-3]
        flat = values.reshape((-1,) + values.shape[-3:])
        whole = self.exchange.gather(flat, root=root)
        return None if whole is None else whole.reshape(lead + whole.shape[1:])


class RanksOfBlock:
    """The run loop's face on ranks (``simulation.Simulation``, "on ranks") for a model
    whose ranks are those of its grid block ``self.block`` (a ``GridBlock``; None on one
    process): ``comm``, ``is_root``, ``agree(flags)`` and ``run_environment()``."""

    @property
    def comm(self):
        """The ranks' communicator, None on one process."""
        return None if self.block is None else self.block.comm

    @property
    def is_root(self):
        """Whether this rank writes the run folder (always on one process)."""
        return self.block is None or self.block.is_root

    def agree(self, flags):
        """``flags`` (ints) as every rank takes them (``parallel.communicator
        .agreed_flags``; themselves on one process)."""
        if self.block is None:
            return tuple(int(f) for f in flags)
        return agreed_flags(self.block.comm, flags)

    def run_environment(self):
        """What versions.json records of a run on ranks (``parallel.communicator
        .run_environment``: ranks, MPI library, threads per rank, blocks); empty on one
        process."""
        if self.block is None:
            return {}
        return run_environment(self.block.comm, self.block.decomposition)
