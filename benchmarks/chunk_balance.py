"""Time the soft-sphere pair kernel of an SSCP-I bed state with different thread-chunk splits.

Usage: ``python benchmarks/chunk_balance.py RUN_DIR`` (a run directory with config.toml and
checkpoint.npz, e.g. a copy of a 2.19 m/s run's checkpoint at t = 5.8 s), 2 Numba threads,
nothing else running. Prints the contacts in each half of the particle (cell) order and,
for the equal-count split and the work-weighted splits ``1 + n_i + w c_i``
(``dem.model.balanced_chunk_bounds`` with ``CONTACT_WORK = w``), the pair kernel's time:
best of 8 calls in each of 6 alternating rounds, and the median over the rounds. Every call
starts from the same springs and test thresholds. 2026-12-21 (bed at 5.8 s): equal 4.97 ms,
w = 6 / 10 / 14 / 20: 4.68 / 4.66 / 4.65 / 4.75 ms with the fixed-width rows (427fe17);
with the packed rows (31f3216) 4.55 against 4.29 / 4.17 / 4.11 / 4.12 ms (the rounds spread
by 1-3 ms on this machine, hence the medians).
"""

import sys
import time
from pathlib import Path

import numpy as np

from grainflow.cases import load_case
from grainflow.cases.coupled_builder import build_coupled
from grainflow.simulation.checkpoint import load_checkpoint

SKINS = ["neighbors.skin=2.0e-3", "neighbors.skin_min=1.0e-3", "neighbors.skin_lookahead=1.0e-3"]


def main(run):
    config = load_case(str(run / "config.toml"), SKINS)
    model, _ = build_coupled(config, prepare_bed=False)
    state, _ = load_checkpoint(run / "checkpoint.npz")
    model.load_state_dict(state)
    for _ in range(3):
        model.step()
    dem = model.dem
    p, rows = dem.particles, dem._rows
    n = p.count
    half = n // 2
    contacts = dem.contact_count
    print("contacts per half of the cell order:", contacts[:half].sum(), contacts[half:].sum())
    springs, thresholds = rows.history.copy(), rows.retest.copy()

    def pair(split):
        rows.history[:] = springs
        rows.retest[:] = thresholds
        start = time.perf_counter()
        dem._pair_kernel(p.position, p.velocity, p.angular_velocity, p.radius, p.mass,
                         p.material, rows.neighbors, rows.row_start, rows.history,
                         rows.retest, dem.path_length, dem.table, dem.period,
                         dem.inv_period, dem.dt, dem.force, dem.torque, dem.contact_count,
                         dem.max_overlap, dem._spill, dem._band, np.array([0, split, n]))
        elapsed = time.perf_counter() - start
        dem._spill[:] = 0.0
        return elapsed

    splits = {"equal": half}
    entries = rows.counts
    for weight in (6.0, 10.0, 14.0, 20.0):
        work = np.cumsum(1.0 + entries + weight * contacts)
        splits[f"w = {weight:g}"] = int(np.searchsorted(work, 0.5 * work[-1])) + 1
    times = {name: [] for name in splits}
    for _ in range(6):
        for name, split in splits.items():
            times[name].append(1e3 * min(pair(split) for _ in range(8)))
    for name, split in splits.items():
        print(f"{name:8s} split at {split / n:.3f}: best of 8 per round "
              + " ".join(f"{t:.2f}" for t in times[name])
              + f" ms; median {np.median(times[name]):.2f} ms")


if __name__ == "__main__":
    main(Path(sys.argv[1]))
