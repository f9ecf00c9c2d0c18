"""Whole grid lines along a split axis, for solvers that need a line at once.

The fluid's Crank-Nicolson axis is solved line by line (a tridiagonal system per grid line,
``fluid.kernels.implicit_lines``). When the blocks split that axis m into P_m pieces, the
P_m ranks whose blocks share their cells on the two other axes (a *line group*, in rank
order along m) hold the same L lines, each rank a segment of every line.
:class:`LineTranspose` hands each rank of a group whole lines for a share of them:

1. the L lines are cut into P_m contiguous shares (``decomposition.even_splits``);
2. one all-to-all sends every rank of the group its share's segments (the cell values, the
   face values and the per-line values of the line's two ends);
3. the rank joins the segments in order along m into whole lines, and solves them;
4. a second all-to-all returns every segment of the solution to the rank it came from.

Each rank sends (P_m - 1) / P_m of its block's line data twice per solve; the solve itself
is the serial one on whole lines (the same operations, so the same bits as on one rank
wherever the coefficients have the same bits). Ranks of other groups exchange nothing with
each other (zero counts in the same all-to-all call, ``alltoall_rows``).
"""

from __future__ import annotations

import numpy as np

from grainflow.parallel.decomposition import even_splits


class LineTranspose:
    """Segments of lines along ``axis`` to whole lines and back (module docstring).

    Parameters
    ----------
    decomposition : parallel.decomposition.BlockDecomposition
        The blocks.
    comm : communicator (``parallel.communicator``)
        Every rank of the decomposition (collective calls).
    axis : int
        The line axis m.

    Attributes
    ----------
    lines : int
        L, the lines through this rank's block (cells of the block on the other two axes).
    length : int
        N, the cells of a whole line.
    share : tuple of int
        ``(first, end)``: the lines (flat index over the other two axes, C order) this rank
        solves whole.
    """

    def __init__(self, decomposition, comm, axis):
        self.comm = comm
        self.axis = int(axis)
        m = self.axis
        rank = comm.rank
        coords = decomposition.coordinates(rank)
        #: the ranks of this line group, in order along the axis
        self.group = [decomposition.rank_of(tuple(k if a == m else coords[a]
                                                  for a in range(3)))
                      for k in range(decomposition.dims[m])]
        block_shape = decomposition.block_shape(rank)
        self.lines = int(np.prod([block_shape[a] for a in range(3) if a != m]))
        self.segments = [decomposition.block_shape(q)[m] for q in self.group]
        self.offsets = np.concatenate([[0], np.cumsum(self.segments)]).astype(int)
        self.length = int(self.offsets[-1])
        self.segment = block_shape[m]
        cuts = even_splits(self.lines, len(self.group))
        self.shares = [(cuts[g], cuts[g + 1]) for g in range(len(self.group))]
        self.share = self.shares[self.group.index(rank)]

    def _counts(self, per_rank):
        """Counts by rank of the whole communicator: ``per_rank[g]`` to group member g."""
        counts = [0] * self.comm.size
        for g, q in enumerate(self.group):
            counts[q] = int(per_rank[g])
        return counts

    def to_lines(self, cells, faces, lower, upper):
        """Whole lines of this rank's share (collective).

        Parameters
        ----------
        cells : ndarray (k, L, n)
            k cell values of each line's segment (n = this block's cells along the axis).
        faces : ndarray (L, n + 1)
            Face values of each segment, its two end faces included (equal on both sides of
            an interface, so either rank's value serves).
        lower, upper : ndarray (L, e)
            Per-line values of the line's lower and upper end: taken from the group's first
            and last rank (the others' are ignored).

        Returns
        -------
        tuple
            ``(cells (k, c, N), faces (c, N + 1), lower (c, e), upper (c, e))`` for the
            c lines of :attr:`share`.
        """
        k, L, n = cells.shape
        e = lower.shape[1]
        if L != self.lines or n != self.segment:
            raise ValueError(f"LineTranspose.to_lines: cells of shape {cells.shape}, the "
                             f"block holds {self.lines} lines of {self.segment} cells")
        width = k * n + (n + 1) + 2 * e
        rows = np.empty((L, width))
        rows[:, :k * n] = np.moveaxis(cells, 0, 1).reshape(L, k * n)
        rows[:, k * n:k * n + n + 1] = faces
        rows[:, k * n + n + 1:k * n + n + 1 + e] = lower
        rows[:, k * n + n + 1 + e:] = upper
        send = rows.reshape(-1, 1)  # the shares follow one another in group (rank) order
        c = self.share[1] - self.share[0]
        widths = [k * s + (s + 1) + 2 * e for s in self.segments]
        received = self.comm.alltoall_rows(
            send, self._counts([(b - a) * width for a, b in self.shares]),
            self._counts([c * w for w in widths]))[:, 0]
        whole = np.empty((k, c, self.length))
        whole_faces = np.empty((c, self.length + 1))
        start = 0
        for g, s in enumerate(self.segments):
            piece = received[start:start + c * widths[g]].reshape(c, widths[g])
            start += c * widths[g]
            o = self.offsets[g]
            whole[:, :, o:o + s] = np.moveaxis(piece[:, :k * s].reshape(c, k, s), 1, 0)
            whole_faces[:, o:o + s + 1] = piece[:, k * s:k * s + s + 1]
            if g == 0:
                first = piece[:, k * s + s + 1:k * s + s + 1 + e].copy()
            if g == len(self.segments) - 1:
                last = piece[:, k * s + s + 1 + e:].copy()
        return whole, whole_faces, first, last

    def to_blocks(self, whole):
        """The segments of this rank's block from whole lines (collective).

        Parameters
        ----------
        whole : ndarray (k, c, N)
            The share's whole lines (``to_lines``' order).

        Returns
        -------
        ndarray (k, L, n)
        """
        k, c, N = whole.shape
        if c != self.share[1] - self.share[0] or N != self.length:
            raise ValueError(f"LineTranspose.to_blocks: lines of shape {whole.shape}, the "
                             f"share holds {self.share[1] - self.share[0]} lines of "
                             f"{self.length} cells")
        pieces = [np.moveaxis(whole[:, :, self.offsets[g]:self.offsets[g + 1]], 0, 1)
                  .reshape(-1) for g in range(len(self.group))]
        send = np.concatenate(pieces).reshape(-1, 1)
        n = self.segment
        received = self.comm.alltoall_rows(
            send, self._counts([c * k * s for s in self.segments]),
            self._counts([(b - a) * k * n for a, b in self.shares]))[:, 0]
        return np.moveaxis(received.reshape(self.lines, k, n), 1, 0)
