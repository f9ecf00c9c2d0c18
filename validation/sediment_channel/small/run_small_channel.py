"""Run the scaled-down sediment channel of the CI tests (``tests/sediment_helpers.
small_channel``: 0.012 x 0.008 x 0.008 m, 12 x 16 x 8 cells, 800 grains of 0.5 mm, u_tau
0.05 m/s, started at 16 u_tau) for the comparisons in this folder, at the packed bed's stable
particle step dt_p = 8e-6 s with 20 sub-steps (dt eta_n/m* = 0.45; the CI tests keep 1.6e-5 s,
0.90, at which a settled bed jitters: docs/cases/sediment-channel.md).

Usage (from the repository root)::

    python validation/sediment_channel/small/run_small_channel.py OUTPUT END [L] [KEY=VALUE ...]

e.g. ``runs/small5/l1 3.0 1``, ``runs/small5/l2 3.0 2``,
``runs/small5/partial 3.0 1 coupling.mode=partial``. Time series every 8 ms, field
snapshots every 0.1 s, overlap bound 0.5 d (k = 100 N/m grains hit at ~1 m/s overlap by
0.1 d); continue with ``grainflow run --output OUTPUT --restart --set time.end_time=...``.
"""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[3] / "tests"))

from sediment_helpers import small_channel  # noqa: E402

from grainflow.cases import build_simulation  # noqa: E402


def main(argv):
    output, end = argv[0], float(argv[1])
    parcel = float(argv[2]) if len(argv) > 2 and "=" not in argv[2] else 1.0
    overrides = [a for a in argv[2:] if "=" in a]
    config = small_channel(parcel, end_time=end, overrides=[
        "output.timeseries_interval=0.008", "output.snapshot_interval=0.1",
        "output.progress_interval=30", "safety.max_overlap_fraction=0.5", "time.dt=8e-6",
        "coupling.substeps=20"] + overrides)
    build_simulation(config, output, progress=True).run()


if __name__ == "__main__":
    main(sys.argv[1:])
