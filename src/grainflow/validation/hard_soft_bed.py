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

from grainflow.cases import build_simulation
from grainflow.cases import load_case
from grainflow.io.fields import count_field_snapshots, read_field_grid, read_field_snapshot
from grainflow.io.snapshots import read_snapshot
from grainflow.io.timeseries import read_timeseries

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


def run_column_variants(variants, end):
    """Run ``fluidized-column`` to ``end`` [s] once per ``{name: [overrides]}`` in a
    temporary folder; returns ``{name: _bed_metrics}``."""
    results = {}
    with tempfile.TemporaryDirectory() as tmp:
        for name, overrides in variants.items():
            config = load_case("fluidized-column", list(overrides) + [
                f"time.end_time={end}", "output.snapshot_interval=0.1", "output.plot=false",
                "output.timeseries_interval=0.005"])
            run_dir = Path(tmp) / name
            build_simulation(config, run_dir, progress=False).run()
            results[name] = _bed_metrics(run_dir, config)
    return results


def plot_column_runs(runs, title, path, discard=None):
    """Dynamic pressure drop / buoyant weight against time of ``{label: _bed_metrics}``,
    with the averaging start ``discard`` [s] marked when given."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4))
    for label, r in runs.items():
        ax.plot(r["time"], r["dp_over_weight"], label=label)
    ax.axhline(1.0, color="k", lw=0.6, ls="--")
    if discard is not None:
        ax.axvline(discard, color="gray", lw=0.6, ls=":")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("dynamic pressure drop / buoyant weight")
    ax.set_title(title)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def run(output_dir, quick=False):
    """Run the four variants and write the comparison; returns the metrics."""
    output_dir = Path(output_dir)
    output_dir.mkdir(parents=True, exist_ok=True)
    end = 0.2 if quick else 0.3
    results = run_column_variants(RUNS, end)
    plot_column_runs({f"{name} (dt_p = {r['particle_dt_s']:.2g} s, {r['wall_time_s']:.0f} s "
                      f"wall)": r for name, r in results.items()},
                     "fluidized-column: hard vs soft spheres", output_dir / "comparison.png",
                     DISCARD)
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


def bubbling_run_metrics(run_dir, discard):
    """Metrics of one ``bubbling-bed`` run directory: the dynamic pressure drop over the bed
    (probes ``bottom`` and ``top``, the air column removed) over the buoyant weight of the
    solids (series, and mean / rms after ``discard`` [s]), the time-averaged fluid-fraction
    profile over the height, the deepest overlap and the wall-time split."""
    import tomllib

    run_dir = Path(run_dir)
    with open(run_dir / "config.toml", "rb") as handle:
        cfg = tomllib.load(handle)
    lo, hi = cfg["domain"]["lower"], cfg["domain"]["upper"]
    area = (hi[0] - lo[0]) * (hi[2] - lo[2])
    ins = cfg["particles"]["insert"][0]
    rho_f, rho_p = cfg["fluid"]["density"], cfg["materials"][0]["density"]
    weight = ins["count"] * np.pi / 6 * ins["diameter"] ** 3 * (rho_p - rho_f) * 9.81 / area
    probes = {p["name"]: p["point"] for p in cfg["probes"]}
    ts = read_timeseries(run_dir / "timeseries.csv")
    dy = probes["top"][1] - probes["bottom"][1]
    ratio = (ts["p_bottom"] - ts["p_top"] - rho_f * 9.81 * dy) / weight
    window = ts["time"] >= discard
    fluid = run_dir / "fluid.h5"
    grid = read_field_grid(fluid)
    eps = [read_field_snapshot(fluid, k)[2]["fluid_fraction"]
           for k in range(count_field_snapshots(fluid))
           if read_field_snapshot(fluid, k)[0] >= discard]
    profile = np.mean(eps, axis=0).mean(axis=(0, 2))
    summary = json.loads((run_dir / "summary.json").read_text())
    return {"particle_dt_s": cfg["time"]["dt"],
            "time": ts["time"].tolist(), "dp_over_weight": ratio.tolist(),
            "mean_dp_over_weight": float(np.mean(ratio[window])),
            "rms_dp_over_weight": float(np.std(ratio[window])),
            "samples": int(np.count_nonzero(window)),
            "fluid_fraction_profile": profile.tolist(),
            "profile_heights_m": grid.centers[1].tolist(),
            "max_overlap_fraction": summary["max_overlap_fraction"],
            "wall_time_s": summary["wall_time"],
            "split_s": {k: v for k, v in summary["timers"].items() if "." not in k}}


def plot_bubbling_runs(runs, discard, title, path):
    """Two panels: the dynamic drop / buoyant weight against time and the time-averaged
    fluid-fraction profile, for ``runs = {label: (t, dp / W, heights, profile)}``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(11, 4), gridspec_kw={"width_ratios": [2, 1]})
    for label, (t, ratio, y, profile) in runs.items():
        axes[0].plot(t, ratio, lw=0.8, label=label)
        axes[1].plot(profile, y, lw=0.8, label=label)
    axes[0].axhline(1.0, color="k", lw=0.6, ls="--")
    axes[0].axvline(discard, color="gray", lw=0.6, ls=":")
    axes[0].set_xlabel("t [s]")
    axes[0].set_ylabel("dynamic pressure drop / buoyant weight")
    if runs:
        axes[0].legend(fontsize=7)
    axes[1].set_xlabel(f"fluid fraction (t > {discard} s)")
    axes[1].set_ylabel("y [m]")
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def compare_bubbling_runs(soft_dir, hard_dir, output_dir, discard=0.2):
    """Compare two ``bubbling-bed`` run directories (soft and hard spheres): dynamic pressure
    drop over the bed / buoyant weight (mean, rms after ``discard``), the time-averaged
    fluid-fraction profile and the wall times; writes ``bubbling.png`` and
    ``bubbling_metrics.json``. The runs (module docstring of the README)::

        grainflow run bubbling-bed --set time.end_time=0.5 --output runs/bb_soft
        grainflow run bubbling-bed --set time.end_time=0.5 --output runs/bb_hard \\
            --set contact.collision_model=hard_sphere --set time.dt=5e-4 \\
            --set coupling.substeps=1 --set time.impact_velocity=0.5
    """
    output_dir = Path(output_dir)
    output_dir.mkdir(parents=True, exist_ok=True)
    out = {name: bubbling_run_metrics(run_dir, discard)
           for name, run_dir in (("soft", Path(soft_dir)), ("hard", Path(hard_dir)))}
    series = {name: (r.pop("time"), r.pop("dp_over_weight"), r["profile_heights_m"],
                     r["fluid_fraction_profile"]) for name, r in out.items()}
    out["wall_time_ratio"] = out["soft"]["wall_time_s"] / out["hard"]["wall_time_s"]
    out["max_profile_difference"] = float(np.max(np.abs(
        np.array(out["soft"]["fluid_fraction_profile"])
        - np.array(out["hard"]["fluid_fraction_profile"]))))
    out["discard_s"] = discard
    plot_bubbling_runs({f"{name} (dt_p = {out[name]['particle_dt_s']:.2g} s)": curves
                        for name, curves in series.items()}, discard,
                       "bubbling-bed: hard vs soft spheres", output_dir / "bubbling.png")
    (output_dir / "bubbling_metrics.json").write_text(json.dumps(out, indent=2))
    return out
