"""Cartesian block decomposition of a structured grid over ranks, split along grid lines.

Rank ``r`` of a ``dims = (px, py, pz)`` decomposition sits at block coordinates
``(i, j, k)`` with ``r = (i py + j) pz + k`` (row-major, the order of ``MPI_Cart_create``
without reordering). Along each axis the blocks' cell ranges come from split positions
``splits[a] = (0, s_1, ..., n_a)``; a block owns cells ``splits[a][c] <= index <
splits[a][c + 1]``. The particles of a rank are those whose centres lie in its block, so the
particle subdomain of a rank is its fluid block.

For dense beds the split positions follow the particle count (:func:`weighted_splits`): along
each axis, the marginal weight per grid line is cut into equal parts, so the blocks stay a
tensor product (each rank keeps six face neighbours) while the count per slab is balanced.
:func:`imbalance` measures the result; a run rebalances when it exceeds a bound.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np


class DecompositionError(ValueError):
    """A decomposition that cannot be made (ranks, dims, splits or block sizes)."""


def _factor_triples(n):
    for px in range(1, n + 1):
        if n % px:
            continue
        for py in range(1, n // px + 1):
            if (n // px) % py:
                continue
            yield px, py, n // (px * py)


#: cut cell faces that one cell of a split line-solve axis costs (``automatic_dims``): the
#: line transposition (``parallel.lines``) sends 8 numbers per cell moved (5 there, 3 back)
#: per step, a halo exchange about 70-95 per cut face and step (the SSCP-I bed on 2 ranks,
#: blocks 1,1,2 and 2,1,1: 2.3 MB over 4,000 faces and 0.46 MB over 600 faces per fluid
#: step, ``grainflow bench sscp1 --decomposition``), so a moved cell weighs about 0.1 face
LINE_CELL_FACES = 0.1


def cut_faces(shape, dims, line_axis=None):
    """The cell faces that blocks ``dims`` of a grid of ``shape`` cells cut, ``sum_a (p_a -
    1) prod_{b != a} n_b``, plus ``LINE_CELL_FACES N (p_m - 1) / p_m`` for the N cells of
    the grid when the blocks split the line-solve axis ``line_axis`` = m (the share of
    them that leaves its block twice a step, ``parallel.lines``)."""
    area = sum((dims[a] - 1) * math.prod(shape[b] for b in range(3) if b != a)
               for a in range(3))
    if line_axis is not None and dims[line_axis] > 1:
        area += LINE_CELL_FACES * math.prod(shape) * (dims[line_axis] - 1) / dims[line_axis]
    return area


def automatic_dims(ranks, shape, min_cells=1, keep_whole=(), line_axis=None):
    """The ``(px, py, pz)`` with ``px py pz = ranks`` that cuts the fewest cell faces.

    Parameters
    ----------
    ranks : int
        Number of ranks (>= 1).
    shape : tuple of int
        Cells per axis of the grid.
    min_cells : int
        Fewest cells a block may have along an axis (at least the halo width).
    keep_whole : tuple of int
        Axes that stay in one block (a solver's whole-line axis).
    line_axis : int, optional
        An axis solved in whole lines that may be split at the cost of transposing its
        lines (``parallel.lines``): a split of it counts ``LINE_CELL_FACES`` cut faces per
        cell moved.

    Returns
    -------
    tuple of int
        The split counts; ties go to splitting the earlier axis more.

    Notes
    -----
    The cut area (``cut_faces``) is ``sum_a (p_a - 1) prod_{b != a} n_b`` cell faces, the
    cells a halo exchange moves per layer, plus the cost of a split ``line_axis``.
    """
    ranks = int(ranks)
    if ranks < 1:
        raise DecompositionError(f"ranks = {ranks}: allowed an integer >= 1")
    best = None
    for dims in _factor_triples(ranks):
        if any(shape[a] < dims[a] * min_cells for a in range(3)) or \
                any(dims[a] != 1 for a in keep_whole):
            continue
        key = (cut_faces(shape, dims, line_axis), tuple(-d for d in dims))
        if best is None or key < best[0]:
            best = (key, dims)
    if best is None:
        whole = f" with axes {list(keep_whole)} unsplit" if keep_whole else ""
        raise DecompositionError(
            f"{ranks} ranks cannot split a grid of {tuple(shape)} cells into blocks of at "
            f"least {min_cells} cells per axis{whole}; allowed at most "
            f"{math.prod(max(1, shape[a] // min_cells) for a in range(3) if a not in keep_whole)}"
            f" ranks")
    return best[1]


def even_splits(cells, parts):
    """Split positions cutting ``cells`` grid lines into ``parts`` ranges as equal as
    possible (the first ``cells % parts`` ranges one cell longer)."""
    base, extra = divmod(int(cells), int(parts))
    sizes = [base + (1 if c < extra else 0) for c in range(parts)]
    return tuple(int(v) for v in np.concatenate([[0], np.cumsum(sizes)]))


def weighted_splits(weights, parts, min_cells=1):
    """Split positions along one axis that give each of ``parts`` ranges about the same
    weight.

    Parameters
    ----------
    weights : array_like
        Non-negative weight of each grid line of the axis (for example particles per cell
        slab plus a cost per fluid cell).
    parts : int
    min_cells : int
        Fewest grid lines per range (the halo width).

    Returns
    -------
    tuple of int
        ``(0, s_1, ..., n)``: cut ``k`` at the grid line where the cumulative weight first
        reaches ``k / parts`` of the total (the nearer of the two lines around it), moved as
        little as needed to keep every range at least ``min_cells`` long.
    """
    w = np.asarray(weights, np.float64)
    n = w.size
    parts = int(parts)
    if parts < 1 or n < parts * min_cells:
        raise DecompositionError(f"cannot split {n} grid lines into {parts} ranges of at "
                                 f"least {min_cells}")
    if np.any(w < 0) or not np.all(np.isfinite(w)):
        raise DecompositionError("weights must be finite and >= 0")
    total = float(w.sum())
    if total <= 0.0:
        return even_splits(n, parts)
    cumulative = np.concatenate([[0.0], np.cumsum(w)])
    cuts = [0]
    for k in range(1, parts):
        target = total * k / parts
        line = int(np.searchsorted(cumulative, target))
        if line > 0 and target - cumulative[line - 1] < cumulative[line] - target:
            line -= 1
        low = cuts[-1] + min_cells                      # room for this range
        high = n - (parts - k) * min_cells              # room for the ranges after it
        cuts.append(int(min(max(line, low), high)))
    cuts.append(n)
    return tuple(cuts)


def imbalance(loads):
    """``max(load) / mean(load) - 1`` [-]: 0 for a perfect balance."""
    loads = np.asarray(loads, np.float64)
    mean = float(loads.mean())
    return float(loads.max() / mean - 1.0) if mean > 0 else 0.0


@dataclass(frozen=True)
class BlockDecomposition:
    """A Cartesian split of a grid of ``shape`` cells into ``dims`` blocks.

    Parameters
    ----------
    shape : tuple of int
        Cells per axis of the whole grid.
    dims : tuple of int
        Blocks per axis.
    periodic : tuple of bool
        Periodic axes: the first and the last block of such an axis are neighbours (also
        when the axis holds one block: it is then its own neighbour).
    splits : tuple of tuple of int, optional
        Split positions per axis (``even_splits`` by default).
    """

    shape: tuple
    dims: tuple
    periodic: tuple = (False, False, False)
    splits: tuple = None

    def __post_init__(self):
        shape = tuple(int(v) for v in self.shape)
        dims = tuple(int(v) for v in self.dims)
        if len(shape) != 3 or len(dims) != 3 or min(dims) < 1:
            raise DecompositionError(f"dims = {self.dims}: allowed three integers >= 1")
        splits = self.splits
        if splits is None:
            splits = tuple(even_splits(shape[a], dims[a]) for a in range(3))
        splits = tuple(tuple(int(v) for v in s) for s in splits)
        for a in range(3):
            s = splits[a]
            if len(s) != dims[a] + 1 or s[0] != 0 or s[-1] != shape[a] or \
                    any(hi <= lo for lo, hi in zip(s[:-1], s[1:])):
                raise DecompositionError(
                    f"splits along axis {a} = {s}: allowed {dims[a] + 1} increasing grid "
                    f"lines from 0 to {shape[a]}")
        object.__setattr__(self, "shape", shape)
        object.__setattr__(self, "dims", dims)
        object.__setattr__(self, "periodic", tuple(bool(p) for p in self.periodic))
        object.__setattr__(self, "splits", splits)

    @classmethod
    def automatic(cls, ranks, shape, periodic=(False, False, False), dims=None, min_cells=1,
                  weights=None, line_weights=None):
        """The decomposition of ``ranks``: ``dims`` given or :func:`automatic_dims`; the
        split positions from ``weights`` (a cell array of ``shape``, e.g. particles per
        cell) by :func:`weighted_splits` of its marginals, or from ``line_weights`` (those
        marginals: three arrays, the weight of each grid line of each axis), else even."""
        dims = tuple(dims) if dims is not None else automatic_dims(ranks, shape, min_cells)
        if math.prod(dims) != ranks:
            raise DecompositionError(f"decomposition {','.join(map(str, dims))} makes "
                                     f"{math.prod(dims)} blocks for {ranks} ranks; allowed "
                                     f"three integers whose product is {ranks}")
        if weights is not None:
            w = np.asarray(weights, np.float64)
            line_weights = [w.sum(axis=tuple(b for b in range(3) if b != a))
                            for a in range(3)]
        splits = None
        if line_weights is not None:
            splits = tuple(weighted_splits(line_weights[a], dims[a], min_cells)
                           for a in range(3))
        return cls(tuple(shape), dims, tuple(periodic), splits)

    @property
    def size(self):
        """Number of blocks (ranks)."""
        return math.prod(self.dims)

    def coordinates(self, rank):
        """Block coordinates ``(i, j, k)`` of ``rank``."""
        px, py, pz = self.dims
        return rank // (py * pz), (rank // pz) % py, rank % pz

    def rank_of(self, coordinates):
        """The rank at block ``coordinates`` (wrapped on periodic axes; None outside)."""
        c = list(coordinates)
        for a in range(3):
            if self.periodic[a]:
                c[a] %= self.dims[a]
            elif not 0 <= c[a] < self.dims[a]:
                return None
        return (c[0] * self.dims[1] + c[1]) * self.dims[2] + c[2]

    def neighbour(self, rank, axis, side):
        """The rank across the ``side`` (-1 lower, +1 upper) face of ``rank``'s block along
        ``axis``; None at a non-periodic boundary."""
        c = list(self.coordinates(rank))
        c[axis] += side
        return self.rank_of(c)

    def block(self, rank):
        """``((lo_x, hi_x), (lo_y, hi_y), (lo_z, hi_z))``: the cells ``rank`` owns."""
        c = self.coordinates(rank)
        return tuple((self.splits[a][c[a]], self.splits[a][c[a] + 1]) for a in range(3))

    def block_shape(self, rank):
        return tuple(hi - lo for lo, hi in self.block(rank))

    def owner_of_cells(self, index):
        """Rank owning each cell of ``index`` (an (n, 3) integer array of global cells)."""
        index = np.asarray(index, np.int64).reshape(-1, 3)
        coord = [np.searchsorted(self.splits[a], index[:, a], side="right") - 1
                 for a in range(3)]
        return (coord[0] * self.dims[1] + coord[1]) * self.dims[2] + coord[2]

    def loads(self, weights):
        """Sum of the cell array ``weights`` (shape ``shape``) over each block, by rank."""
        w = np.asarray(weights, np.float64)
        out = np.empty(self.size)
        for rank in range(self.size):
            (x0, x1), (y0, y1), (z0, z1) = self.block(rank)
            out[rank] = w[x0:x1, y0:y1, z0:z1].sum()
        return out

    def slab_imbalance(self, line_weights):
        """The largest ``imbalance`` over the split axes of the slab loads, ``line_weights``
        (three arrays: the weight of each grid line of each axis) summed over each block's
        range of lines [-]. With one split axis it is the blocks' own imbalance; with more
        it measures each axis's splits by their marginals (the blocks are a tensor product
        of them)."""
        worst = 0.0
        for a in range(3):
            if self.dims[a] > 1:
                cumulative = np.concatenate([[0.0], np.cumsum(line_weights[a])])
                worst = max(worst, imbalance(np.diff(cumulative[list(self.splits[a])])))
        return worst

    def describe(self):
        """``"2,1,1"``: the split as ``--decomposition`` takes it."""
        return ",".join(str(d) for d in self.dims)


def all_dims(ranks):
    """Every ``(px, py, pz)`` with product ``ranks`` (for tests and the CLI's message)."""
    return list(_factor_triples(int(ranks)))


def parse_dims(text, ranks, key="--decomposition"):
    """``"2,1,1"`` -> (2, 1, 1), checked against the rank count; "auto" -> None. ``key``
    names the setting in the messages (the option, or a case key such as
    ``parallel.decomposition``)."""
    if text in (None, "", "auto"):
        return None
    try:
        dims = tuple(int(v) for v in str(text).split(","))
    except ValueError:
        dims = ()
    if len(dims) != 3 or min(dims, default=0) < 1:
        raise DecompositionError(f"{key} {text!r}: allowed three integers >= 1 "
                                 f"separated by commas (e.g. 2,1,1) or 'auto'")
    if math.prod(dims) != ranks:
        options = " ".join(",".join(map(str, d)) for d in itertools.islice(all_dims(ranks), 6))
        raise DecompositionError(f"{key} {text}: makes {math.prod(dims)} blocks "
                                 f"for {ranks} ranks; allowed a product of {ranks} (e.g. "
                                 f"{options})")
    return dims
