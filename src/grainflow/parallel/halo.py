"""Halo exchange of cell fields between the blocks of a decomposition.

A rank's field is the array ``(components, n_x + 2h, n_y + 2h, n_z + 2h)`` of
``numerics.fields.Field``: its block's cells with ``h`` ghost layers per side. The exchange
fills the ghost layers from the neighbours' interior cells, axis after axis (x, y, z), each
slab spanning the whole extent of the other two axes, ghosts included, so edge and corner
ghosts come right after the three passes. A periodic axis is one more neighbour pair; held
by one block, that block is its own neighbour (the exchange then copies its own far side).
Ghosts at a non-periodic boundary are left to the boundary conditions.

The reverse exchange (:meth:`HaloExchange.reverse_add`) is the adjoint: what a rank deposited
into its ghost cells (void fraction, drag and point-force sources of particles near a block
face) is added to the owning neighbour's cells, axis after axis in the opposite order, and
the ghosts are zeroed; the sum over all cells is conserved to round-off.

Buffers are packed and unpacked by Numba kernels; the MPI calls are mpi4py's.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from grainflow.parallel.communicator import SerialCommunicator


@njit(cache=True)
def pack_box(data, lo, hi, buffer):
    """Copy ``data[:, lo0:hi0, lo1:hi1, lo2:hi2]`` into the flat ``buffer`` (C order)."""
    n = 0
    for c in range(data.shape[0]):
        for i in range(lo[0], hi[0]):
            for j in range(lo[1], hi[1]):
                for k in range(lo[2], hi[2]):
                    buffer[n] = data[c, i, j, k]
                    n += 1
    return n


@njit(cache=True)
def unpack_box(buffer, data, lo, hi):
    """Inverse of ``pack_box``: write the flat ``buffer`` into the box of ``data``."""
    n = 0
    for c in range(data.shape[0]):
        for i in range(lo[0], hi[0]):
            for j in range(lo[1], hi[1]):
                for k in range(lo[2], hi[2]):
                    data[c, i, j, k] = buffer[n]
                    n += 1
    return n


@njit(cache=True)
def add_box(buffer, data, lo, hi):
    """Add the flat ``buffer`` into the box of ``data`` (the reverse exchange)."""
    n = 0
    for c in range(data.shape[0]):
        for i in range(lo[0], hi[0]):
            for j in range(lo[1], hi[1]):
                for k in range(lo[2], hi[2]):
                    data[c, i, j, k] += buffer[n]
                    n += 1
    return n


@njit(cache=True)
def zero_box(data, lo, hi):
    for c in range(data.shape[0]):
        for i in range(lo[0], hi[0]):
            for j in range(lo[1], hi[1]):
                for k in range(lo[2], hi[2]):
                    data[c, i, j, k] = 0.0


class HaloExchange:
    """The ghost-layer exchange of one rank's block.

    Parameters
    ----------
    decomposition : grainflow.parallel.decomposition.BlockDecomposition
    comm : communicator (``parallel.communicator``), optional
        Default one rank (``SerialCommunicator``); its rank picks the block.
    halo : int
        Ghost layers per side ``h`` (every block must have at least ``h`` cells per axis).
    """

    def __init__(self, decomposition, comm=None, halo=1):
        self.decomposition = decomposition
        self.comm = comm if comm is not None else SerialCommunicator()
        self.halo = int(halo)
        rank = self.comm.rank
        if self.comm.size != decomposition.size:
            raise ValueError(f"decomposition {decomposition.describe()} has "
                             f"{decomposition.size} blocks for {self.comm.size} ranks")
        self.rank = rank
        self.block = decomposition.block(rank)
        self.block_shape = decomposition.block_shape(rank)
        if min(self.block_shape) < self.halo:
            raise ValueError(f"rank {rank}'s block has {self.block_shape} cells: fewer than "
                             f"the halo of {self.halo} along an axis; use fewer ranks on it")
        self.neighbours = tuple((decomposition.neighbour(rank, a, -1),
                                 decomposition.neighbour(rank, a, +1)) for a in range(3))
        self._buffers = {}

    def local_shape(self, components=1):
        """Shape of this rank's field with its halo."""
        h = self.halo
        return (components,) + tuple(n + 2 * h for n in self.block_shape)

    def _box(self, shape, axis, start, stop):
        lo = np.zeros(3, np.int64)
        hi = np.array(shape[1:], np.int64)
        lo[axis], hi[axis] = start, stop
        return lo, hi

    def _buffer(self, key, size):
        buf = self._buffers.get(key)
        if buf is None or buf.size != size:
            buf = self._buffers[key] = np.empty(size, np.float64)
        return buf

    def _slabs(self, shape, axis):
        """(lower ghost, lowest interior, highest interior, upper ghost) index ranges."""
        h, n = self.halo, self.block_shape[axis]
        return (0, h), (h, 2 * h), (n, n + h), (n + h, n + 2 * h)

    def fill(self, data):
        """Fill the ghost layers of ``data`` (``local_shape``) from the neighbours."""
        shape = data.shape
        for axis in range(3):
            lower, upper = self.neighbours[axis]
            if lower is None and upper is None:
                continue
            ghost_lo, inner_lo, inner_hi, ghost_hi = self._slabs(shape, axis)
            size = shape[0] * self.halo * int(np.prod(
                [shape[1 + b] for b in range(3) if b != axis]))
            send, recv = self._buffer(("s", axis), size), self._buffer(("r", axis), size)
            # upward: my highest interior layers -> the upper neighbour's lower ghosts
            pack_box(data, *self._box(shape, axis, *inner_hi), send)
            self.comm.sendrecv(send, upper, recv, lower, tag=2 * axis)
            if lower is not None:
                unpack_box(recv, data, *self._box(shape, axis, *ghost_lo))
            # downward: my lowest interior layers -> the lower neighbour's upper ghosts
            pack_box(data, *self._box(shape, axis, *inner_lo), send)
            self.comm.sendrecv(send, lower, recv, upper, tag=2 * axis + 1)
            if upper is not None:
                unpack_box(recv, data, *self._box(shape, axis, *ghost_hi))
        return data

    def reverse_add(self, data):
        """Add what lies in the ghost layers of ``data`` to the neighbours' cells it covers
        and zero those ghosts (the adjoint of ``fill``); ghosts at a non-periodic boundary
        stay as they are."""
        shape = data.shape
        for axis in (2, 1, 0):
            lower, upper = self.neighbours[axis]
            if lower is None and upper is None:
                continue
            ghost_lo, inner_lo, inner_hi, ghost_hi = self._slabs(shape, axis)
            size = shape[0] * self.halo * int(np.prod(
                [shape[1 + b] for b in range(3) if b != axis]))
            send, recv = self._buffer(("s", axis), size), self._buffer(("r", axis), size)
            # my lower ghosts -> added to the lower neighbour's highest interior layers
            pack_box(data, *self._box(shape, axis, *ghost_lo), send)
            self.comm.sendrecv(send, lower, recv, upper, tag=10 + 2 * axis)
            if lower is not None:
                zero_box(data, *self._box(shape, axis, *ghost_lo))
            if upper is not None:
                add_box(recv, data, *self._box(shape, axis, *inner_hi))
            # my upper ghosts -> added to the upper neighbour's lowest interior layers
            pack_box(data, *self._box(shape, axis, *ghost_hi), send)
            self.comm.sendrecv(send, upper, recv, lower, tag=11 + 2 * axis)
            if upper is not None:
                zero_box(data, *self._box(shape, axis, *ghost_hi))
            if lower is not None:
                add_box(recv, data, *self._box(shape, axis, *inner_lo))
        return data

    # ------------------------------------------------------------------ whole fields
    def scatter(self, global_interior):
        """This rank's field with halo (ghosts filled) from the whole grid's interior
        values ``(components, n_x, n_y, n_z)`` known on every rank."""
        g = np.asarray(global_interior, np.float64)
        if g.ndim == 3:
            g = g[None]
        h = self.halo
        data = np.zeros(self.local_shape(g.shape[0]))
        (x0, x1), (y0, y1), (z0, z1) = self.block
        data[:, h:h + x1 - x0, h:h + y1 - y0, h:h + z1 - z0] = g[:, x0:x1, y0:y1, z0:z1]
        return self.fill(data)

    def interior(self, data):
        """View of this rank's own cells of ``data``."""
        h = self.halo
        nx, ny, nz = self.block_shape
        return data[:, h:h + nx, h:h + ny, h:h + nz]

    def gather(self, data, root=0):
        """The whole grid's interior ``(components, n_x, n_y, n_z)`` on ``root`` (None on
        the other ranks), from every rank's ``data``: its field with halo
        (``local_shape``) or its cells alone ``(components,) + block_shape``."""
        own = data if tuple(data.shape[1:]) == tuple(self.block_shape) else self.interior(data)
        pieces = self.comm.gather((self.block, np.ascontiguousarray(own)), root=root)
        if pieces is None:
            return None
        out = np.empty((data.shape[0],) + tuple(self.decomposition.shape))
        for ((x0, x1), (y0, y1), (z0, z1)), values in pieces:
            out[:, x0:x1, y0:y1, z0:z1] = values
        return out
