"""Hard- against soft-sphere collisions in a coupled fluidized bed (issue 7, chapter 8).

The dissertation's claim: time-driven hard spheres give the same bubbling-bed results as soft
spheres at a much larger time step (about 23 times cheaper). Here the registered
``fluidized-column`` case (360 glass beads fluidized by water at 0.03 m/s, coupled CFD-DEM,
model B) is run four ways over the same simulated time:

* ``soft``: linear spring-dashpot, k = 100 N/m, dt_p = 2.5e-5 s (t_c / 10), 10 sub-steps per
  fluid step of 2.5e-4 s;
* ``hard``: hard spheres (e = 0.5, f = 0.3), dt_p = dt_f = 2.5e-4 s (10 x the soft step);
* ``hard-large``: hard spheres, dt_p = dt_f = 1e-3 s (40 x);
* ``hard-100x``: hard spheres, dt_p = dt_f = 2.5e-3 s (100 x).

Compared: the dynamic pressure drop over the column divided by the buoyant weight of the
solids (mean and rms after ``DISCARD``), the bed's mean fluid fraction and height, and the
wall time (total and DEM part). Not the SSCP-I bubbling bed: that run is beyond this
machine's time budget (see validation/sscp1).

``grainflow validate hard-soft-fluidized-bed`` writes ``comparison.png`` and ``metrics.json``.
"""

from __future__ import annotations

import json
import tempfile
from pathlib import Path

import numpy as np

from grainflow.cases import load_case
from grainflow.io.timeseries import read_timeseries
from grainflow.simulation.simulation import Simulation

DISCARD = 0.15  # s
RUNS = {
    "soft": [],
    "hard": ["contact.collision_model=hard_sphere", "time.dt=2.5e-4", "coupling.substeps=1",
             "time.impact_velocity=0.1"],
    "hard-large": ["contact.collision_model=hard_sphere", "time.dt=1e-3",
                   "coupling.substeps=1", "time.impact_velocity=0.1"],
    # the time-step check takes t_c = d / impact_velocity for hard spheres: 0.04 m/s (the
    # bed's particle speeds are a few cm/s) admits 100 x the soft step
    "hard-100x": ["contact.collision_model=hard_sphere", "time.dt=2.5e-3",
                  "coupling.substeps=1", "time.impact_velocity=0.04"],
}


def _bed_metrics(run_dir, config):
    ts = read_timeseries(run_dir / "timeseries.csv")
    h = config.domain.upper[1]
    rho = config.fluid.density
    dy = config.probes[1].point[1] - config.probes[0].point[1]
    dp = ts["p_bottom"] - ts["p_top"] - rho * 9.81 * dy
    area = (config.domain.upper[0] - config.domain.lower[0]) * \
        (config.domain.upper[2] - config.domain.lower[2])
    spec = config.particles.insert[0]
    volume = spec.count * np.pi / 6.0 * spec.diameter ** 3
    weight = volume * (config.materials[0].density - rho) * 9.81 / area
    ratio = dp / weight
    window = ts["time"] >= DISCARD
    from grainflow.io.fields import count_field_snapshots, read_field_snapshot
    from grainflow.io.snapshots import read_snapshot

    _, _, fields = read_field_snapshot(run_dir / "fluid.h5", count_field_snapshots(
        run_dir / "fluid.h5") - 1)
    eps_profile = fields["fluid_fraction"].mean(axis=(0, 2))
    _, _, particles = read_snapshot(run_dir / "particles.h5")
    y = particles["position"][:, 1]
    summary = json.loads((run_dir / "summary.json").read_text())
    return {"time": ts["time"].tolist(), "dp_over_weight": ratio.tolist(),
            "mean_dp_over_weight": float(np.mean(ratio[window])),
            "rms_dp_over_weight": float(np.std(ratio[window])),
            "bed_height_m": float(np.percentile(y, 99)),
            "mean_particle_height_m": float(np.mean(y)),
            "bed_fluid_fraction": float(np.mean(eps_profile[eps_profile < 0.95]))
            if np.any(eps_profile < 0.95) else 1.0,
            "max_overlap_fraction": summary["max_overlap_fraction"],
            "wall_time_s": summary["wall_time"], "dem_time_s": summary["timers"]["dem"],
            "coupling_time_s": summary["timers"]["coupling"],
            "fluid_time_s": summary["timers"]["fluid"], "particle_dt_s": config.time.dt,
            "height": h}


def run(output_dir, quick=False):
    """Run the three variants and write the comparison; returns the metrics."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    output_dir = Path(output_dir)
    output_dir.mkdir(parents=True, exist_ok=True)
    end = 0.2 if quick else 0.3
    results = {}
    with tempfile.TemporaryDirectory() as tmp:
        for name, overrides in RUNS.items():
            config = load_case("fluidized-column", overrides + [
                f"time.end_time={end}", "output.snapshot_interval=0.1", "output.plot=false",
                "output.timeseries_interval=0.005"])
            run_dir = Path(tmp) / name
            Simulation(config, run_dir, progress=False).run()
            results[name] = _bed_metrics(run_dir, config)
    fig, ax = plt.subplots(figsize=(7, 4))
    for name, r in results.items():
        ax.plot(r["time"], r["dp_over_weight"],
                label=f"{name} (dt_p = {r['particle_dt_s']:.2g} s, {r['wall_time_s']:.0f} s wall)")
    ax.axhline(1.0, color="k", lw=0.6, ls="--")
    ax.axvline(DISCARD, color="gray", lw=0.6, ls=":")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("dynamic pressure drop / buoyant weight")
    ax.set_title("fluidized-column: hard vs soft spheres")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(output_dir / "comparison.png", dpi=120)
    plt.close(fig)
    soft = results["soft"]
    metrics = {"case": "fluidized-column", "end_time_s": end, "discard_s": DISCARD,
               "runs": {k: {kk: vv for kk, vv in v.items() if kk not in ("time",
                                                                         "dp_over_weight")}
                        for k, v in results.items()}}
    metrics["summary"] = {
        f"{k}: mean dp/W": round(v["mean_dp_over_weight"], 4) for k, v in results.items()}
    for k in ("hard", "hard-large", "hard-100x"):
        metrics["summary"][f"{k}: wall-time speed-up"] = round(
            soft["wall_time_s"] / results[k]["wall_time_s"], 2)
        metrics["summary"][f"{k}: DEM speed-up"] = round(
            soft["dem_time_s"] / results[k]["dem_time_s"], 2)
        metrics["summary"][f"{k}: bed fluid fraction (soft {soft['bed_fluid_fraction']:.3f})"] \
            = round(results[k]["bed_fluid_fraction"], 4)
    (output_dir / "metrics.json").write_text(json.dumps(metrics, indent=2))
    return metrics
