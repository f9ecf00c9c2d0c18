"""Figure of the particle-time-step test (session 12): q* against time at two particle steps.

Usage (from the repository root)::

    python validation/sediment_channel/medium/timestep/plot.py @15,16.5 \
        "case 1, 66 sub-steps (dt eta/m* 0.45)=runs/sens1_g15/reference" \
        "case 1, 132 sub-steps (0.225)=runs/sens1_dt_half" -- @13.25,14.25 \
        "case 5, 33 sub-steps (0.45)=runs/sens_g15/reference" \
        "case 5, replica=runs/sens_g15_ref2" "case 5, 66 sub-steps (0.225)=runs/sens5_dt_half"

Runs before ``--`` go in the left panel, after it in the right one; ``@START,END`` is a
panel's time range [s]; writes ``timestep.png`` next to this script.
"""

import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from grainflow.io.timeseries import read_timeseries  # noqa: E402


def main(argv):
    groups, current = [], {"range": (-np.inf, np.inf), "runs": []}
    for item in argv:
        if item == "--":
            groups.append(current)
            current = {"range": (-np.inf, np.inf), "runs": []}
        elif item.startswith("@"):
            current["range"] = tuple(float(v) for v in item[1:].split(","))
        else:
            current["runs"].append(item.split("=", 1))
    groups.append(current)
    fig, axes = plt.subplots(1, len(groups), figsize=(5.5 * len(groups), 3.8), squeeze=False)
    for ax, group in zip(axes[0], groups):
        a, b = group["range"]
        for label, run in group["runs"]:
            ts = read_timeseries(Path(run) / "timeseries.csv")
            keep = (ts["time"] >= a) & (ts["time"] <= b + 1e-9)
            t, q = ts["time"][keep], ts["q_star"][keep]
            width = max(1, int(round(0.05 / float(np.median(np.diff(t))))))  # 0.05 s mean
            smooth = np.convolve(q, np.ones(width) / width, mode="valid")
            ax.plot(t[width - 1:], smooth, label=label, lw=1.2)
        ax.set_xlabel("t [s]")
        ax.set_ylabel("q* (0.05 s running mean)")
        ax.legend(fontsize=7)
        ax.grid(alpha=0.3)
    fig.tight_layout()
    out = Path(__file__).parent / "timestep.png"
    fig.savefig(out, dpi=120)
    print(f"-> {out}")


if __name__ == "__main__":
    main(sys.argv[1:])
