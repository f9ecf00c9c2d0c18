"""Coupling modes in a fluidized bed (models.md 3.5, dissertation chapter 6).

The registered ``fluidized-column`` case (360 glass beads fluidized by water, coupled
CFD-DEM) run with full coupling, plain partial coupling and the two revised-partial variants
(``u / eps`` and ``(u - (1 - eps) v) / eps`` seen by the drag), same everything else:
compared are the dynamic pressure drop over the column / buoyant weight, the bed's mean
fluid fraction and height. ``grainflow validate coupling-modes`` writes ``modes.png`` and
``metrics.json``.
"""

from __future__ import annotations

import json
from pathlib import Path


from grainflow.validation.hard_soft_bed import DISCARD, plot_column_runs, run_column_variants

MODES = ("full", "partial", "revised-partial-interstitial", "revised-partial-flux")


def run(output_dir, quick=False):
    output_dir = Path(output_dir)
    output_dir.mkdir(parents=True, exist_ok=True)
    end = 0.2 if quick else 0.3
    results = run_column_variants({m: [f"coupling.mode={m}"] for m in MODES}, end)
    plot_column_runs(results, "fluidized-column: coupling modes", output_dir / "modes.png")
    metrics = {"case": "fluidized-column", "end_time_s": end, "discard_s": DISCARD,
               "runs": {k: {kk: vv for kk, vv in v.items() if kk not in ("time",
                                                                         "dp_over_weight")}
                        for k, v in results.items()}}
    metrics["summary"] = {f"{k}: dp/W, bed eps, mean height [mm]":
                          [round(v["mean_dp_over_weight"], 4),
                           round(v["bed_fluid_fraction"], 4),
                           round(1e3 * v["mean_particle_height_m"], 3)]
                          for k, v in results.items()}
    (output_dir / "metrics.json").write_text(json.dumps(metrics, indent=2))
    return metrics
