"""Time series of several runs side by side: q* (and u_b) against time.

Usage (from the repository root)::

    python validation/sediment_channel/medium/series_plot.py OUTPUT.png [--quantity q_star]
        [--quantity u_b] @START,END "LABEL=RUN_DIR" ... [-- @START,END "LABEL=RUN_DIR" ...]

Each group of runs (separated by ``--``) is one column of panels, one row per quantity;
``@START,END`` is a group's time range [s]; every curve is a running mean over 0.05 s.
Figures of the particle-step test (``timestep/timestep.png``) and of the tau* = 1.58
forks (``case10/series.png``); the commands are in this folder's README
(section "2026-12-21 (bceea61, 2ba480f)").
"""

import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from grainflow.io.timeseries import read_timeseries  # noqa: E402

LABELS = {"q_star": "q*", "u_b": "u_b [m/s]", "C_f": "C_f"}
AVERAGE = 0.05  # running mean [s]


def groups_of(items):
    groups, current = [], {"range": (-np.inf, np.inf), "runs": []}
    for item in items:
        if item == "--":
            groups.append(current)
            current = {"range": (-np.inf, np.inf), "runs": []}
        elif item.startswith("@"):
            current["range"] = tuple(float(v) for v in item[1:].split(","))
        else:
            current["runs"].append(item.split("=", 1))
    groups.append(current)
    return groups


def main(argv=None):
    argv = list(sys.argv[1:] if argv is None else argv)
    quantities, rest = [], []
    while argv:  # "--" separates groups, so the options are read by hand
        item = argv.pop(0)
        if item == "--quantity":
            quantities.append(argv.pop(0))
        else:
            rest.append(item)
    unknown = [q for q in quantities if q not in LABELS]
    if unknown or not rest:
        raise SystemExit(f"usage: see the module docstring (quantities: {', '.join(LABELS)})")
    output, quantities = rest[0], quantities or ["q_star"]
    groups = groups_of(rest[1:])
    fig, axes = plt.subplots(len(quantities), len(groups), squeeze=False, sharex="col",
                             figsize=(5.5 * len(groups), 3.2 * len(quantities) + 0.6))
    for col, group in enumerate(groups):
        a, b = group["range"]
        for label, run in group["runs"]:
            ts = read_timeseries(Path(run) / "timeseries.csv")
            keep = (ts["time"] >= a) & (ts["time"] <= b + 1e-9)
            t = ts["time"][keep]
            width = max(1, int(round(AVERAGE / float(np.median(np.diff(t))))))
            for row, q in enumerate(quantities):
                smooth = np.convolve(ts[q][keep], np.ones(width) / width, mode="valid")
                axes[row, col].plot(t[width - 1:], smooth, label=label, lw=1.2)
        for row, q in enumerate(quantities):
            axes[row, col].set_ylabel(f"{LABELS[q]} ({AVERAGE:g} s running mean)")
            axes[row, col].grid(alpha=0.3)
        axes[0, col].legend(fontsize=7)
        axes[-1, col].set_xlabel("t [s]")
    fig.tight_layout()
    Path(output).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(output, dpi=120)
    print(f"-> {output}")


if __name__ == "__main__":
    main()
