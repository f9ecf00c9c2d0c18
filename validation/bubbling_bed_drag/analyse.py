"""Drag-law and contact sensitivity of the small default bubbling bed (issue 5: which modelling choices
move the SSCP-I port pressure drop).

The registered ``bubbling-bed`` case (3000 nylon beads of 3.256 mm, 1131 kg/m^3, in a
0.08 x 0.4 x 0.0163 m box, U = 2.2 m/s after a 0.4 s ramp; 12 x 61 x 2 cells), 3 s per drag
law with two extra pressure probes at 0.018 and 0.149 m (the SSCP-I ports 0.0413 / 0.3461 m
scaled by the static bed heights, 0.069 / 0.16 m), run by ``run.sh`` (``runs/dragstudy``);
then the reference law with friction 0.1 (0.35) and with k = 8000 N/m (800; 30 sub-steps).
Window 1-3 s. Per law: the mean port drop and the whole-bed drop (bottom - top probe) over
the buoyant weight of the beads per bed area, with standard errors from the integral time
scale (``validation.statistics``); the mean and 90th-percentile bead height and the share of
the solids between the ports from the particle snapshots (every 0.02 s).

Usage: ``python validation/bubbling_bed_drag/analyse.py runs/dragstudy``; writes
``metrics.json`` and ``drag_laws.png`` here.
"""

import json
import sys
import tomllib
from pathlib import Path

import numpy as np

from grainflow.io.snapshots import count_snapshots, read_snapshot
from grainflow.io.timeseries import read_timeseries
from grainflow.validation.statistics import mean_with_uncertainty

#: run directories under the study root: the six drag laws (contacts of the case: k = 800 N/m,
#: e = 0.84, f = 0.35), then the Huilin-Gidaspow blend with f = 0.1 and with k = 8000 N/m
RUNS = ["gidaspow-blend", "gidaspow", "wen-yu", "di-felice", "beetstra", "syamlal-obrien",
        "friction0.1", "stiffness8000"]
WINDOW = (1.0, 3.0)
PORTS = (0.018, 0.149)


def analyse(run):
    run = Path(run)
    cfg = tomllib.loads((run / "config.toml").read_text())
    ts = read_timeseries(run / "timeseries.csv")
    t = ts["time"]
    sel = (t >= WINDOW[0]) & (t <= WINDOW[1] + 1e-9)
    dt = float(np.median(np.diff(t[sel])))
    lower, upper = cfg["domain"]["lower"], cfg["domain"]["upper"]
    area = (upper[0] - lower[0]) * (upper[2] - lower[2])
    rho_p, rho_f = cfg["materials"][0]["density"], cfg["fluid"]["density"]
    out = {"run": str(run), "name": run.name, "drag_law": cfg["coupling"]["drag_law"],
           "normal_stiffness": cfg["contact"]["normal_stiffness"],
           "friction_coefficient": cfg["contact"]["friction_coefficient"],
           "simulated_time": float(t[-1])}
    heights, between = [], []
    path = run / "particles.h5"
    mass = None
    for k in range(count_snapshots(path)):
        time, _, data = read_snapshot(path, k)
        if WINDOW[0] <= time <= WINDOW[1] + 1e-9:
            y = data["position"][:, 1]
            heights.append((np.mean(y), np.percentile(y, 90)))
            between.append(np.mean((y > PORTS[0]) & (y < PORTS[1])))
        if mass is None:
            r = data["radius"]
            mass = float(np.sum(rho_p * 4.0 / 3.0 * np.pi * r ** 3))
    weight = mass * 9.81 * (1.0 - rho_f / rho_p) / area  # buoyant weight per area [Pa]
    port = ts["p_port1"][sel] - ts["p_port2"][sel]
    bed = ts["p_bottom"][sel] - ts["p_top"][sel]
    out["buoyant_weight_Pa"] = weight
    out["port_drop_Pa"] = mean_with_uncertainty(port, dt)
    out["bed_drop_over_weight"] = float(np.mean(bed) / weight)
    out["port_drop_over_weight"] = float(np.mean(port) / weight)
    h = np.array(heights)
    out["mean_height_m"] = float(h[:, 0].mean())
    out["height_p90_m"] = float(h[:, 1].mean())
    out["solids_between_ports"] = float(np.mean(between))
    out["snapshots"] = len(heights)
    return out


def main(root):
    root = Path(root)
    rows = [analyse(root / name) for name in RUNS if (root / name / "summary.json").exists()
            and (root / name / "timeseries.csv").exists()]  # finished runs only
    here = Path(__file__).resolve().parent
    ref = rows[0]
    for r in rows:
        r["port_drop_change_percent"] = 100.0 * (r["port_drop_Pa"]["mean"]
                                                 / ref["port_drop_Pa"]["mean"] - 1.0)
        r["mean_height_change_percent"] = 100.0 * (r["mean_height_m"] / ref["mean_height_m"]
                                                   - 1.0)
    (here / "metrics.json").write_text(json.dumps(
        {"window_s": WINDOW, "ports_m": PORTS, "reference": ref["name"], "runs": rows},
        indent=2))
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(11, 3.8))
    names = [r["name"] for r in rows]
    x = np.arange(len(rows))
    axes[0].bar(x, [r["port_drop_over_weight"] for r in rows],
                yerr=[r["port_drop_Pa"]["standard_error_from_time_scale"] / r["buoyant_weight_Pa"]
                      for r in rows], capsize=3)
    axes[0].set_ylabel("port drop / buoyant weight [-]")
    axes[1].bar(x, [1e3 * r["mean_height_m"] for r in rows])
    axes[1].set_ylabel("mean bead height [mm]")
    axes[2].bar(x, [r["solids_between_ports"] for r in rows])
    axes[2].set_ylabel("solids between the ports [-]")
    for ax in axes:
        ax.set_xticks(x)
        ax.set_xticklabels(names, rotation=40, ha="right", fontsize=8)
    fig.tight_layout()
    fig.savefig(here / "drag_laws.png", dpi=120)
    for r in rows:
        p = r["port_drop_Pa"]
        print(f"{r['name']:15s} port dp {p['mean']:7.1f} +- "
              f"{p['standard_error_from_time_scale']:5.1f} Pa ({r['port_drop_change_percent']:+5.1f} %)"
              f"  bed/W {r['bed_drop_over_weight']:.3f}  <y> {1e3 * r['mean_height_m']:.1f} mm "
              f"({r['mean_height_change_percent']:+.1f} %)  between {r['solids_between_ports']:.3f}")


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "runs/dragstudy")
