"""Interval search on stretched 1-D node arrays by a bin table (shared by the kernels).

``interval_table(nodes, lower, upper)`` cuts ``[lower, upper]`` into M equal bins no wider than
the smallest node spacing and stores, per bin, the interval of its lower end; the interval of
any x in a bin is then the stored one or the next (at most one node lies inside a bin), so
:func:`find_interval` is one table read and two branch-free corrections. A bisection or a
``while`` scan was measured 5-6x slower here (100k particles x 3 axes: 12 ms against 2 ms),
because data-dependent branches and loops stop LLVM from overlapping the iterations.
"""

import numpy as np
from numba import njit

#: largest bin table [entries]; a grid needing more (smallest spacing below L / 2^22) is refused
MAX_BINS = 1 << 22


def interval_table(nodes, lower, upper):
    """Bin table (int64) of increasing ``nodes`` [m] over ``[lower, upper]`` [m]: entry b is
    the index i in [0, len - 2] of the interval [nodes[i], nodes[i + 1]) holding the bin's
    lower end (clipped to the first / last interval outside the nodes)."""
    nodes = np.asarray(nodes, dtype=np.float64)
    length = float(upper) - float(lower)
    if nodes.size < 2:
        return np.zeros(1, dtype=np.int64)
    spacing = float(np.diff(nodes).min())
    needed = int(np.ceil(length / spacing)) + 1
    if needed > MAX_BINS:
        raise ValueError(f"grid spacing {spacing!r} m is below {length!r} m / {MAX_BINS}: "
                         "too strongly stretched for the deposition bin table")
    bins = max(needed, 1)
    starts = lower + length * np.arange(bins) / bins
    index = np.searchsorted(nodes, starts, side="right") - 1
    return np.clip(index, 0, nodes.size - 2).astype(np.int64)


@njit(cache=True, inline="always")
def find_interval(x, nodes, table, lower, upper):
    """Index i in [0, len(nodes) - 2] with nodes[i] <= x < nodes[i + 1] (clipped at the ends)
    for x in [lower, upper], using ``table`` from :func:`interval_table`."""
    last = nodes.size - 2
    if last < 0:
        return 0
    bins = table.size
    b = int((x - lower) / (upper - lower) * bins)
    b = min(max(b, 0), bins - 1)
    a = table[b]
    a += np.int64(nodes[min(a + 1, last + 1)] <= x)
    a = min(a, last)
    a -= np.int64(nodes[a] > x)
    return max(a, 0)
