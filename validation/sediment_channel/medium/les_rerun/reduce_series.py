"""Reduced series of the medium-channel runs with the subgrid models of issue 24 (the
mean-interpolation fluid): time, u_b, q*, C_f, the fluid CFL number and the largest fluid
speed at every output sample, from each run's timeseries.csv, as gzip CSV files beside this
script (a few hundred kB), so that every window of the README can be re-derived with
``windows.py`` from the repository alone.

Usage (from the repository root)::

    python validation/sediment_channel/medium/les_rerun/reduce_series.py LABEL=RUN_DIR [...] \
        [--into DIR]

(``--into``: write the files into DIR instead, e.g. the folder of a headline figure.)
"""

import csv
import gzip
import sys
from pathlib import Path

COLUMNS = ("time", "u_b", "q_star", "C_f", "fluid_cfl", "max_fluid_speed")


def reduce(run_dir, path):
    with open(Path(run_dir) / "timeseries.csv", newline="") as handle:
        rows = list(csv.DictReader(handle))
    with gzip.open(path, "wt", newline="") as out:
        writer = csv.writer(out)
        writer.writerow(COLUMNS)
        for row in rows:
            writer.writerow([row[c] for c in COLUMNS])
    return len(rows)


def main(argv):
    here = Path(__file__).resolve().parent
    if "--into" in argv:
        k = argv.index("--into")
        here = Path(argv[k + 1])
        argv = argv[:k] + argv[k + 2:]
        here.mkdir(parents=True, exist_ok=True)
    for item in argv:
        label, run_dir = item.split("=", 1)
        n = reduce(run_dir, here / f"{label}.csv.gz")
        print(f"{label}: {n} samples -> {here / (label + '.csv.gz')}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
