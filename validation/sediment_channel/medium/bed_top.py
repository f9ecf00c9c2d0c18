"""Bed-top height against time of medium-channel runs.

For every particle snapshot of each run: the slab solids-fraction profile (slabs half a
diameter of the run's particles or parcels thick, ``cases.sediment_channel.channel.slab_profiles``), the
bed top where it first falls below 0.3 (``cases.sediment_channel.channel.bed_top_height``), the mean solids
fraction of the bed below it, and the run's u_b and q* at the snapshot time (nearest
time-series row). Asks whether the deep beds' growing resistance (u_b falling below the
dissertation's while q* falls in the runs of 2026-12-20) comes with a rising bed top, i.e. a shallower
clear-fluid layer. Writes ``bed_top.csv`` and ``bed_top.png`` next to this script (or into
``--output``).

Usage (from the repository root)::

    python validation/sediment_channel/medium/bed_top.py LABEL=RUN_DIR [...] [--output DIR]
"""

import argparse
import csv
from pathlib import Path

import numpy as np

from grainflow.cases.sediment_channel import channel as sediment
from grainflow.dem.insertion import vertical_axis
from grainflow.io.snapshots import count_snapshots, read_snapshot
from grainflow.io.timeseries import read_timeseries
from grainflow.validation.sediment_channel import run_config


def bed_top_rows(label, run):
    run = Path(run)
    config = run_config(run)
    ts = read_timeseries(run / "timeseries.csv")
    lower, upper = np.asarray(config.domain.lower, float), np.asarray(config.domain.upper, float)
    axis = vertical_axis(config.gravity)
    rows = []
    path = run / "particles.h5"
    for k in range(count_snapshots(path)):
        time, _, data = read_snapshot(path, k)
        radius = data["radius"]
        thickness = float(np.median(radius))  # half a diameter: the beds are few deep
        prof = sediment.slab_profiles(data["position"], data["velocity"], radius, lower, upper,
                                      thickness, axis=axis)
        top = sediment.bed_top_height(prof["centre"], prof["solids_fraction"])
        inside = prof["centre"] < top
        i = int(np.argmin(np.abs(ts["time"] - time)))
        rows.append({"run": label, "time": round(float(time), 6), "bed_top_mm": top * 1e3,
                     "clear_depth_mm": (upper[axis] - top) * 1e3,
                     "bed_solids_fraction": float(np.mean(prof["solids_fraction"][inside]))
                     if np.any(inside) else float("nan"),
                     "u_b": float(ts["u_b"][i]), "q_star": float(ts["q_star"][i])})
    return rows


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", nargs="+", help="LABEL=RUN_DIR")
    parser.add_argument("--output", default=str(Path(__file__).parent))
    args = parser.parse_args(argv)
    rows = []
    last = {}
    for item in args.runs:  # a label may name several directories (a run and its restart)
        label, run = item.split("=", 1)
        for row in bed_top_rows(label, run):
            # the end snapshot can follow the last regular one by a few steps: keep one
            if row["time"] > last.get(label, -1.0) + 0.01:
                last[label] = row["time"]
                rows.append(row)
    out = Path(args.output)
    out.mkdir(parents=True, exist_ok=True)
    with open(out / "bed_top.csv", "w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=list(rows[0]))
        writer.writeheader()
        for row in rows:
            writer.writerow({k: f"{v:.6g}" if isinstance(v, float) else v
                             for k, v in row.items()})
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (a, b) = plt.subplots(2, 1, figsize=(7, 6), sharex=True)
    for label in dict.fromkeys(r["run"] for r in rows):
        sel = [r for r in rows if r["run"] == label]
        t = [r["time"] for r in sel]
        a.plot(t, [r["bed_top_mm"] for r in sel], "o-", label=label)
        b.plot(t, [r["u_b"] for r in sel], "o-", label=label)
    b.axhline(0.505, color="k", ls="--", lw=0.8, label="dissertation u_b")
    a.set_ylabel("bed top [mm] (solids fraction 0.3)")
    b.set_ylabel("u_b [m/s]")
    b.set_xlabel("t [s]")
    a.legend(fontsize=8)
    b.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out / "bed_top.png", dpi=120)
    for r in rows:
        print(f"{r['run']:24s} t = {r['time']:6.2f} s  bed top {r['bed_top_mm']:6.3f} mm  "
              f"bed phi {r['bed_solids_fraction']:.3f}  u_b {r['u_b']:.3f}  q* {r['q_star']:.3f}")


if __name__ == "__main__":
    main()
