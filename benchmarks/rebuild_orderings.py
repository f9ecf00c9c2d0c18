"""The decomposed rebuild's two orderings, as numpy sorts (the code before de821c3) and as
the counting passes of ``dem.distributed``, alternated.

On the beads of one block of a developed SSCP-I state (x below 18 of 40 fluid cells: rank
0 of 2 after its blocks moved) with search cells of one cut-off, and as many spring records
as the state holds springs for those beads (their idents drawn at random from the block's;
0.23 per bead in the bubbling bed at t = 0.6446 s): the row order by search
cell then ident (``_order_by_cell_then_ident``) and the records grouped by first ident
(``_group_by_first``). Checks that both give the same row order, then prints the median,
min and max of ``--repeat`` alternated timings of each. Usage::

    python benchmarks/rebuild_orderings.py --checkpoint runs/sscp1_dev/checkpoint.npz

(``grainflow run sscp1 --output runs/sscp1_dev --stop-time 0.645`` makes such a state).
"""

import argparse
import statistics
import time

import numpy as np

from grainflow.dem.distributed import _group_by_first, _order_by_cell_then_ident
from grainflow.simulation.checkpoint import load_checkpoint

CUTOFF = 2 * 1.628e-3 + 2e-3  # SSCP-I: two bead radii and the largest skin [m]


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--checkpoint", default="runs/sscp1_dev/checkpoint.npz")
    parser.add_argument("--repeat", type=int, default=7)
    args = parser.parse_args()
    state, _ = load_checkpoint(args.checkpoint)
    x = state["particles.position"]
    ident = state["particles.ident"].astype(np.int64)
    mine = x[:, 0] < 0.23 * 18 / 40
    springs = int((np.abs(state["history"][mine]).sum(axis=-1) > 0).sum())
    x, ident = x[mine], ident[mine]
    index = np.floor((x - x.min(axis=0)) / CUTOFF).astype(np.int64)
    shape = index.max(axis=0) + 1
    cell = (index[:, 0] * shape[1] + index[:, 1]) * shape[2] + index[:, 2]
    rng = np.random.default_rng(1)
    first = rng.choice(ident, springs)
    second = rng.choice(ident, first.size)
    base = int(ident.max()) + 1
    lowest = int(ident.min())

    def sorts():
        rows = np.argsort(cell * base + ident, kind="stable")
        records = np.argsort(first * base + second, kind="stable")
        return rows, records, np.searchsorted(first[records], np.arange(base + 1))

    def counting():
        rows = _order_by_cell_then_ident(cell, int(np.prod(shape)), ident, lowest,
                                         int(ident.max()) - lowest + 1)
        return (rows, *_group_by_first(first, base))

    if not np.array_equal(sorts()[0], counting()[0]):
        raise SystemExit("the two row orders differ")
    times = {"numpy sorts": [], "counting passes": []}
    for _ in range(args.repeat):
        for name, f in (("numpy sorts", sorts), ("counting passes", counting)):
            start = time.perf_counter()
            f()
            times[name].append(time.perf_counter() - start)
    print(f"{ident.size} beads, {first.size} spring records, {int(np.prod(shape))} cells")
    for name, values in times.items():
        print(f"{name}: {1e3 * statistics.median(values):.2f} ms per rebuild "
              f"({1e3 * min(values):.2f}-{1e3 * max(values):.2f}, {len(values)} repetitions)")


if __name__ == "__main__":
    main()
