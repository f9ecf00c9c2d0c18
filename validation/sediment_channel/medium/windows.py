"""Same-window comparison of medium-channel runs.

Each run's q*, u_b and C_f averaged over common windows of simulated time (mean +- the
standard error from the integral time scale, ``grainflow.validation.sediment_channel.
window_statistics``); runs shorter than a window are left out of it. Writes
``windows.csv`` and ``windows.json`` next to this script (or into ``--output``).

Usage (from the repository root)::

    python validation/sediment_channel/medium/windows.py LABEL=RUN_DIR [...] \
        --window 1.5,3.0 --window 3.0,6.5 [--output DIR]

(``RUN_DIR`` may also be a reduced series file ``*.csv.gz``.)
"""

import argparse
import csv
import json
from pathlib import Path

import numpy as np

from grainflow.io.timeseries import read_timeseries
from grainflow.validation.sediment_channel import window_statistics

QUANTITIES = ("q_star", "u_b", "C_f")


def load_series(run):
    """The time series of a run folder (its timeseries.csv) or of a reduced series file
    (``*.csv.gz``, e.g. ``les_rerun/reduce_series.py``), as a dict of float arrays
    (``grainflow.io.timeseries.read_timeseries`` reads both)."""
    path = Path(run)
    return read_timeseries(path if path.suffix == ".gz" else path / "timeseries.csv")


def window_rows(runs, windows):
    rows = []
    for label, run in runs:
        ts = load_series(run)
        t = ts["time"]
        for a, b in windows:
            sel = (t >= a) & (t <= b + 1e-9)
            if t[-1] < b - 1e-6 or np.count_nonzero(sel) < 10:
                continue
            dt = float(np.median(np.diff(t[sel])))
            row = {"run": label, "directory": str(run), "window_start": a, "window_end": b,
                   "samples": int(np.count_nonzero(sel))}
            for q in QUANTITIES:
                s = window_statistics(ts[q][sel], dt)
                row[f"{q}_mean"] = s["mean"]
                row[f"{q}_standard_error"] = s["standard_error"]
            rows.append(row)
    return rows


def write_rows(rows, output):
    """``windows.csv`` and ``windows.json`` of ``rows`` in ``output`` (created)."""
    out = Path(output)
    out.mkdir(parents=True, exist_ok=True)
    with open(out / "windows.csv", "w", newline="") as handle:
        w = csv.DictWriter(handle, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    (out / "windows.json").write_text(json.dumps(rows, indent=2))
    return out


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", nargs="+", help="LABEL=RUN_DIR")
    parser.add_argument("--window", action="append", required=True, help="START,END [s]")
    parser.add_argument("--output", default=str(Path(__file__).resolve().parent))
    args = parser.parse_args(argv)
    runs = [tuple(r.split("=", 1)) for r in args.runs]
    windows = [tuple(float(v) for v in w.split(",")) for w in args.window]
    rows = window_rows(runs, windows)
    write_rows(rows, args.output)
    for r in rows:
        print(f"{r['run']:>12s} {r['window_start']:.2f}-{r['window_end']:.2f} s: "
              f"q* = {r['q_star_mean']:.3f} +- {r['q_star_standard_error']:.3f}, "
              f"u_b = {r['u_b_mean']:.4f} +- {r['u_b_standard_error']:.4f} m/s, "
              f"C_f = {r['C_f_mean']:.5f}")


if __name__ == "__main__":
    main()
