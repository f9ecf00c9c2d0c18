"""Cell lists and Verlet neighbour lists.

Neighbour pairs are all ``j != i`` with ``|x_j - x_i| < r_i + r_j + skin`` (minimum image on
periodic axes). A *full* list keeps each pair in both rows; a *half* list keeps it only in the
row of its owner: the particle whose search cell comes first (the cell offset to the
partner's cell is positive in x, or zero in x and positive in y, or zero in both and positive
in z), in a shared cell the one with the smaller permanent id (``ident``, so that a re-sort
of the arrays does not change it). Each particle then scans only the forward half of its
block of cells (half the candidates of scanning it all and keeping the pairs of one side).
The builder writes fixed-width ``(N, max_neighbors)`` int32 rows; a row longer than the width
raises the overflow count returned by the builder, and the launcher widens and rebuilds.
The lists and their per-pair state are kept packed (``PackedRows``). Per-contact state
(tangential springs) follows its pair across rebuilds, also when the pair changes owner
because a particle crossed a cell face (``PackedRows.transferred``: the pair is looked up in
the new owner's old row, then in the partner's, and the state components that change sign
with the pair's order are negated).

Periodic axes are described by ``period`` (box length, 0 for non-periodic) and
``inv_period`` (1/length or 0), so minimum imaging is branch-free:
``dx -= L floor(dx/L + 1/2)``.
"""

import math

import numpy as np
from numba import njit, prange

from grainflow.numerics.compile import parallel_and_serial


@njit(cache=True)
def minimum_image(dx, period, inv_period):
    """Shortest periodic image of a separation component [m]."""
    return dx - period * math.floor(dx * inv_period + 0.5)


def cell_grid_shape(lower, upper, cutoff):
    """Number of cells per axis with edge >= cutoff (at least 1)."""
    lengths = np.asarray(upper, float) - np.asarray(lower, float)
    return np.maximum(1, np.floor(lengths / cutoff).astype(np.int64))


@njit(cache=True)
def _bin_particles(position, lower, cell_size, shape, cell_of, cell_start, cell_particles):
    """Counting sort of particles into cells (serial, O(N))."""
    n = position.shape[0]
    ncell = shape[0] * shape[1] * shape[2]
    for c in range(ncell + 1):
        cell_start[c] = 0
    for i in range(n):
        ix = int(math.floor((position[i, 0] - lower[0]) / cell_size[0]))
        iy = int(math.floor((position[i, 1] - lower[1]) / cell_size[1]))
        iz = int(math.floor((position[i, 2] - lower[2]) / cell_size[2]))
        ix = min(max(ix, 0), shape[0] - 1)
        iy = min(max(iy, 0), shape[1] - 1)
        iz = min(max(iz, 0), shape[2] - 1)
        c = (ix * shape[1] + iy) * shape[2] + iz
        cell_of[i] = c
        cell_start[c + 1] += 1
    for c in range(ncell):
        cell_start[c + 1] += cell_start[c]
    fill = cell_start[:ncell].copy()
    for i in range(n):
        c = cell_of[i]
        cell_particles[fill[c]] = i
        fill[c] += 1


#: cells per cutoff length of the search grid: cells of edge >= cutoff / CELL_REACH, and each
#: particle scans the (2 CELL_REACH + 1)^3 block around its cell. Two (a 5^3 block of half-size
#: cells, 15.6 cutoff^3) scans 42 % less volume than one (3^3 cells of the cutoff, 27
#: cutoff^3): the developed SSCP-I bed's serial row build went from about 60 to 40 ms.
CELL_REACH = 2


@njit(cache=True, inline="always")
def _axis_range(index, count, periodic):
    """Offsets ``lo..hi`` of the neighbouring cells along one axis, within ``CELL_REACH``
    (no cell visited twice: a periodic axis of at most ``2 CELL_REACH + 1`` cells is visited
    once, without wrapping)."""
    if periodic and count > 2 * CELL_REACH:
        return -CELL_REACH, CELL_REACH
    if periodic:
        return -index, count - 1 - index
    return -min(CELL_REACH, index), min(CELL_REACH, count - 1 - index)


@njit(cache=True, inline="always")
def _wrap_cell(index, count):
    """``index`` folded into [0, count) for index in [-count, 2 count) (no integer
    division)."""
    if index < 0:
        return index + count
    if index >= count:
        return index - count
    return index


@njit(cache=True, inline="always")
def _z_runs(index, lo, hi, count):
    """The cells ``index + lo .. index + hi`` along the last (fastest) axis as at most two
    runs of consecutive cell indices ``[a0, a1)`` and ``[b0, b1)`` (the second empty unless
    the range wraps on a periodic axis), so that each run is one contiguous slice of the
    cell list."""
    a0 = index + lo
    a1 = index + hi + 1
    if a0 < 0:  # periodic wrap below: [0, a1) and [count + a0, count)
        return 0, a1, count + a0, count
    if a1 > count:  # periodic wrap above: [a0, count) and [0, a1 - count)
        return a0, count, 0, a1 - count
    return a0, a1, 0, 0


@njit(cache=True, inline="always")
def _within_reach(position, radius, period, inv_period, px, py, pz, j, xi, yi, zi, reach_i):
    """Whether particle j lies within ``reach_i + r_j`` of the point (xi, yi, zi) (minimum
    image on the periodic axes ``px, py, pz``)."""
    dx = position[j, 0] - xi
    dy = position[j, 1] - yi
    dz = position[j, 2] - zi
    if px:
        dx = minimum_image(dx, period[0], inv_period[0])
    if py:
        dy = minimum_image(dy, period[1], inv_period[1])
    if pz:
        dz = minimum_image(dz, period[2], inv_period[2])
    reach = reach_i + radius[j]
    return dx * dx + dy * dy + dz * dz < reach * reach


@njit(cache=True, inline="always")
def _scan_cells(position, radius, period, inv_period, px, py, pz, cell_particles, first,
                last, i, xi, yi, zi, reach_i, neighbors, width, count):
    """Append the neighbours of particle i among ``cell_particles[first:last]`` to its
    row; returns the new count."""
    for slot in range(first, last):
        j = cell_particles[slot]
        keep = (j != i) & _within_reach(position, radius, period, inv_period, px, py, pz, j,
                                        xi, yi, zi, reach_i)
        if count < width:
            neighbors[i, count] = j
        count += np.int64(keep)
    return count


@njit(cache=True, inline="always")
def _scan_own_cell(position, radius, period, inv_period, px, py, pz, cell_particles, first,
                   last, i, xi, yi, zi, reach_i, own, ident, neighbors, width, count):
    """``_scan_cells`` for particle i's own cell in a half list: partners of larger
    ``ident`` only."""
    for slot in range(first, last):
        j = cell_particles[slot]
        keep = (ident[j] > own) & _within_reach(position, radius, period, inv_period, px, py,
                                                pz, j, xi, yi, zi, reach_i)
        if count < width:
            neighbors[i, count] = j
        count += np.int64(keep)
    return count


@njit(cache=True, inline="always")
def _scan_run(position, radius, period, inv_period, px, py, pz, cell_particles, cell_start,
              row, index, lo, hi, count_z, i, xi, yi, zi, reach_i, neighbors, width, count):
    """``_scan_cells`` over the cells ``index + lo .. index + hi`` of one column along the
    last axis (``row``: the column's first cell), as one or two runs (``_z_runs``)."""
    if hi < lo:
        return count
    a0, a1, b0, b1 = _z_runs(index, lo, hi, count_z)
    count = _scan_cells(position, radius, period, inv_period, px, py, pz, cell_particles,
                        cell_start[row + a0], cell_start[row + a1], i, xi, yi, zi, reach_i,
                        neighbors, width, count)
    if b1 > b0:
        count = _scan_cells(position, radius, period, inv_period, px, py, pz,
                            cell_particles, cell_start[row + b0], cell_start[row + b1], i,
                            xi, yi, zi, reach_i, neighbors, width, count)
    return count


def _build_rows_py(position, radius, skin, period, inv_period, shape, cell_of, cell_start,
                   cell_particles, neighbors, neighbor_count, ident, half):
    """Fill each particle's neighbour row; counts beyond the row width are still counted.

    A half list scans the forward half of the block (module docstring: the columns with a
    positive x offset, or a zero x and positive y offset, whole; the particle's own column
    from its own cell on, its own cell for larger ids only).

    Written for speed: the cells along the last axis are visited as runs of consecutive
    cells, each one slice of the cell list (``_z_runs``), neighbouring cell indices are
    folded by a compare instead of ``%``, the minimum image is taken only on periodic axes,
    and candidates are appended without a data-dependent branch (the free slot after the
    row's last neighbour takes every candidate; the count advances only for a neighbour).
    Measured on the developed SSCP-I bed of 92,948 beads (commit efd07cb, 2026-12-21):
    threaded build 26 ms on two threads with the whole block and an id filter, 11-16 ms with
    the forward half, 25 ms on one thread; cells of half the cutoff (``CELL_REACH``) 1.5 x
    faster than cells of the cutoff. The serial build of this loop compiles 4-5 x slower (not
    understood) and is not used by the DEM. Pruning the block's columns and z ranges by their
    distance to the particle doubled the cost and was dropped."""
    n = position.shape[0]
    width = neighbors.shape[1]
    s0, s1, s2 = shape[0], shape[1], shape[2]
    px, py, pz = period[0] > 0.0, period[1] > 0.0, period[2] > 0.0
    for i in prange(n):
        c = cell_of[i]
        cz = c % s2
        cy = (c // s2) % s1
        cx = c // (s1 * s2)
        xlo, xhi = _axis_range(cx, s0, px)
        ylo, yhi = _axis_range(cy, s1, py)
        zlo, zhi = _axis_range(cz, s2, pz)
        xi, yi, zi = position[i, 0], position[i, 1], position[i, 2]
        reach_i = radius[i] + skin
        own = ident[i] if half else 0
        count = 0
        for ox in range(0 if half else xlo, xhi + 1):
            nx = _wrap_cell(cx + ox, s0)
            for oy in range(0 if half and ox == 0 else ylo, yhi + 1):
                row = (nx * s1 + _wrap_cell(cy + oy, s1)) * s2
                lo = zlo
                if half and ox == 0 and oy == 0:  # own column: own cell by id, then forward
                    count = _scan_own_cell(position, radius, period, inv_period, px, py, pz,
                                           cell_particles, cell_start[row + cz],
                                           cell_start[row + cz + 1], i, xi, yi, zi, reach_i,
                                           own, ident, neighbors, width, count)
                    lo = 1
                count = _scan_run(position, radius, period, inv_period, px, py, pz,
                                  cell_particles, cell_start, row, cz, lo, zhi, s2, i, xi,
                                  yi, zi, reach_i, neighbors, width, count)
        neighbor_count[i] = count


def _transfer_packed_py(old_start, old_neighbors, old_history, old_retest, new_rows,
                        new_count, new_start, new_neighbors, new_history, new_retest, parity):
    """Per-pair state in the new neighbour order (``PackedRows.transferred``).

    Old entry e of row i (``old_start[i] <= e < old_start[i + 1]``) holds pair
    (i, old_neighbors[e]); new entry ``new_start[i] + k`` gets pair (i, new_rows[i, k])
    (``new_rows`` the fixed-width rows of the builder) with its state: the pair is looked up
    in row i of the old lists, else (it changed owner) in the old row of its partner, its
    state components then multiplied by ``parity`` (-1 for those that change sign with the
    pair's order, such as a tangential spring, +1 for the others); new pairs get zero state
    and a zero test threshold (test at the next pass)."""
    depth = new_history.shape[1]
    for i in prange(new_count.shape[0]):
        base = new_start[i]
        for k in range(new_count[i]):
            j = new_rows[i, k]
            e = base + k
            new_neighbors[e] = j
            source = -1
            sign = 1
            for m in range(old_start[i], old_start[i + 1]):
                if old_neighbors[m] == j:
                    source = m
                    break
            if source < 0:  # the pair changed owner: in j's old row
                for m in range(old_start[j], old_start[j + 1]):
                    if old_neighbors[m] == i:
                        source = m
                        sign = -1
                        break
            if source < 0:
                for d in range(depth):
                    new_history[e, d] = 0.0
                new_retest[e] = 0.0
            else:
                for d in range(depth):
                    new_history[e, d] = parity[d] * old_history[source, d] if sign < 0 \
                        else old_history[source, d]
                new_retest[e] = old_retest[source]


def _permute_packed_py(order, inverse, old_start, old_neighbors, old_history, old_retest,
                       new_start, new_neighbors, new_history, new_retest):
    """Packed rows after reordering the particles (new particle r = old particle
    ``order[r]``, ``inverse`` the inverse permutation): row r becomes old row ``order[r]``
    with its neighbour indices renumbered."""
    depth = old_history.shape[1]
    for r in prange(order.shape[0]):
        o = order[r]
        shift = new_start[r] - old_start[o]
        for e in range(old_start[o], old_start[o + 1]):
            new_neighbors[e + shift] = inverse[old_neighbors[e]]
            new_retest[e + shift] = old_retest[e]
            for d in range(depth):
                new_history[e + shift, d] = old_history[e, d]


def _pack_rows_py(rows, count, history, row_start, packed_neighbors, packed_history):
    """Copy the ``count[i]`` valid entries of fixed-width row i (``rows``, ``history``) to
    ``row_start[i]:row_start[i + 1]`` of the packed arrays."""
    depth = history.shape[2]
    for i in prange(count.shape[0]):
        e = row_start[i]
        for k in range(count[i]):
            packed_neighbors[e + k] = rows[i, k]
            for d in range(depth):
                packed_history[e + k, d] = history[i, k, d]


def _unpack_rows_py(row_start, packed_history, packed_retest, history, retest):
    """The packed per-pair state into fixed-width rows (zero past each row's count)."""
    depth = packed_history.shape[1]
    for i in prange(row_start.shape[0] - 1):
        for e in range(row_start[i], row_start[i + 1]):
            k = e - row_start[i]
            retest[i, k] = packed_retest[e]
            for d in range(depth):
                history[i, k, d] = packed_history[e, d]


_build_rows, _build_rows_serial = parallel_and_serial(_build_rows_py, cache=True)
_transfer_parallel, _transfer_serial = parallel_and_serial(_transfer_packed_py, cache=True)
_permute_parallel, _permute_serial = parallel_and_serial(_permute_packed_py, cache=True)
_pack_parallel, _pack_serial = parallel_and_serial(_pack_rows_py, cache=True)
_unpack_parallel, _unpack_serial = parallel_and_serial(_unpack_rows_py, cache=True)


class PackedRows:
    """Neighbour rows with their per-pair state, packed row after row (CSR): the entries
    ``row_start[i]:row_start[i + 1]`` are particle i's partners (``neighbors``), the pairs'
    contact state (``history``, e.g. the tangential spring) and skipped-test thresholds
    (``retest``).

    The builder writes fixed-width rows (``build_neighbor_list``); the pairs and their state
    are kept packed, so that the force pass, the transfer at a rebuild and the re-sort read
    only the valid entries, consecutively (SSCP-I: 4.4 entries in rows of width 19, a
    quarter of the bytes). The arrays grow by a quarter when the entries outgrow them and
    are never shrunk.

    Parameters
    ----------
    count : int
        Number of particles (rows).
    depth : int
        Per-pair state components.
    """

    def __init__(self, count, depth):
        self.row_start = np.zeros(int(count) + 1, np.int64)
        self.neighbors = np.zeros(0, np.int32)
        self.history = np.zeros((0, int(depth)))
        self.retest = np.zeros(0)

    @property
    def entries(self):
        """Number of pairs held."""
        return int(self.row_start[-1])

    @property
    def nbytes(self):
        """Bytes held (allocated capacity)."""
        return sum(a.nbytes for a in (self.row_start, self.neighbors, self.history,
                                      self.retest))

    @property
    def counts(self):
        """Entries per row (N,)."""
        return np.diff(self.row_start).astype(np.int32)

    def _reserve(self, counts):
        np.cumsum(counts, out=self.row_start[1:])
        total = self.entries
        if total > self.neighbors.shape[0]:
            capacity = total + total // 4 + 16
            self.neighbors = np.zeros(capacity, np.int32)
            self.history = np.zeros((capacity, self.history.shape[1]))
            self.retest = np.zeros(capacity)

    def transferred(self, rows, count, parity, out, parallel=True):
        """``out`` (another PackedRows of the same size) filled with the new fixed-width
        ``rows`` (``count`` valid entries each) and the state of each pair carried over
        from these (``_transfer_packed_py``); returns ``out``."""
        out._reserve(count)
        kernel = _transfer_parallel if parallel else _transfer_serial
        kernel(self.row_start, self.neighbors, self.history, self.retest, rows, count,
               out.row_start, out.neighbors, out.history, out.retest,
               np.asarray(parity, np.float64))
        return out

    def permuted(self, order, inverse, out, parallel=True):
        """``out`` filled with these rows after the particle reordering ``order`` (new
        particle r = old ``order[r]``; ``inverse`` its inverse); returns ``out``."""
        out._reserve(self.counts[order])
        kernel = _permute_parallel if parallel else _permute_serial
        kernel(order, inverse, self.row_start, self.neighbors, self.history, self.retest,
               out.row_start, out.neighbors, out.history, out.retest)
        return out

    def load(self, rows, count, history, parallel=True):
        """Fill from fixed-width ``rows`` and ``history`` (N, W, depth), ``count`` valid
        entries each; zero test thresholds."""
        self._reserve(count)
        kernel = _pack_parallel if parallel else _pack_serial
        kernel(rows, count, history, self.row_start, self.neighbors, self.history)
        self.retest[:self.entries] = 0.0

    def unpacked(self, width, parallel=True):
        """``(history, retest)`` as fixed-width rows (N, width, depth) and (N, width), zero
        past each row's count."""
        n = self.row_start.shape[0] - 1
        history = np.zeros((n, width, self.history.shape[1]))
        retest = np.zeros((n, width))
        kernel = _unpack_parallel if parallel else _unpack_serial
        kernel(self.row_start, self.history, self.retest, history, retest)
        return history, retest


def build_neighbor_list(position, radius, skin, lower, upper, period, inv_period, neighbors,
                        neighbor_count, work=None, parallel=True, ident=None):
    """Build full Verlet lists into ``neighbors``/``neighbor_count``.

    Parameters
    ----------
    position : (N, 3) float64 [m]
    radius : (N,) float64 [m]
    skin : float
        Verlet skin [m].
    lower, upper : (3,) float64
        Domain bounds used for the cell grid [m].
    period, inv_period : (3,) float64
        Box length and its inverse on periodic axes, 0 elsewhere.
    neighbors : (N, W) int32, neighbor_count : (N,) int32
        Output rows.
    work : dict, optional
        Reused cell-list arrays (``cell_of`` also returned for sorting).
    parallel : bool
        Use the multi-threaded row builder (faster at every size measured at commit 58138c6: the
        serial build compiles to a 4-5 x slower loop).
    ident : (N,) int64, optional
        Permanent particle ids; given, the list is a half list (module docstring: owned by
        the particle in the earlier cell, in a shared cell by the smaller id).

    Returns
    -------
    needed_width : int
        Longest row; larger than W means the rows overflowed and must be rebuilt wider.
    work : dict
    """
    n = position.shape[0]
    cutoff = 2.0 * (float(radius.max()) if n else 0.0) + skin
    lower = np.array(lower, np.float64)
    upper = np.array(upper, np.float64)
    if n:  # on non-periodic axes the search grid spans the particles' bounding box: the
        # bed of a tall column fills a third of it (fewer cells to count and sum: 3.2 ->
        # 2.2 ms in the developed SSCP-I bed)
        closed = period == 0.0
        lower[closed] = position[:, closed].min(axis=0)
        upper[closed] = np.maximum(lower[closed] + max(cutoff, 1e-300) / CELL_REACH,
                                   position[:, closed].max(axis=0))
    shape = cell_grid_shape(lower, upper, max(cutoff / CELL_REACH, 1e-300))
    ncell = int(np.prod(shape))
    if work is None or work["cell_of"].shape[0] != n or work["cell_start"].shape[0] < ncell + 1:
        work = {
            "cell_of": np.empty(n, np.int64),
            "cell_start": np.zeros(2 * ncell + 1, np.int64),  # room for the box to grow
            "cell_particles": np.empty(n, np.int64),
        }
    cell_size = (upper - lower) / shape
    _bin_particles(position, lower, cell_size, shape, work["cell_of"], work["cell_start"],
                   work["cell_particles"])
    builder = _build_rows if parallel else _build_rows_serial
    builder(position, radius, skin, period, inv_period, shape, work["cell_of"],
            work["cell_start"], work["cell_particles"], neighbors, neighbor_count,
            np.zeros(0, np.int64) if ident is None else ident, ident is not None)
    needed = int(neighbor_count.max()) if n else 0
    return needed, work
