"""Reduced series of SSCP-I runs and the numbers re-derived from them (``grainflow validate
sscp1``).

A full SSCP-I run (``grainflow run sscp1``) leaves gigabytes of snapshots in an ignored run
folder; what its headline numbers are computed from fits in a few hundred kB. ``reduce_run``
keeps, in ``validation/sscp1/series/<label>/``:

* ``timeseries.csv.gz``: every output sample (50 Hz) of the probe pressures (ports 1 and 2,
  bottom and top [Pa]), the fluid CFL number and fluid steps per coupled step, the solids'
  vertical momentum [kg m/s], the walls' force on the particles (``contact_force_y``: the
  pair forces cancel in the sum) and the fluid's force on them (``fluid_force_y``) [N];
* ``frames.csv.gz``: per snapshot (20 Hz) the solids volume fractions below the bottom probe,
  below port 1, between the ports, above port 2 and above the top probe, the mean and
  99th-percentile particle heights [m], and the cell-plane means of the pressure at the four
  probe heights [Pa] (the probes themselves are points);
* ``config.toml`` (the run's case) and ``window.json`` (the averaging window and the
  commands that made the run).

``analyse_series`` re-derives from these alone the port pressure drop (mean, rms, standard
errors), the whole-bed drop over the buoyant weight and the particles' vertical momentum
budget that explains it (``momentum_budget``)::

    W - F_walls - F_fluid + dP/dt = 0      (all particles, y; F_fluid = drag + buoyancy)

with the drag then set against the whole-bed probe drop: what the probes do not see (solids
below the bottom probe, the difference between the point probes and the plane means) and what
they see besides the drag (the gas's wall friction and momentum flux).

Usage::

    python -m grainflow.validation.sscp1_series reduce RUN_DIR LABEL --discard 1.5 \\
        [--end T] [--command "grainflow run sscp1 ..."]
    grainflow validate sscp1        # every series folder -> metrics.json, pressure.png, table.md
"""

from __future__ import annotations

import argparse
import csv
import gzip
import json
import shutil
import tomllib
from pathlib import Path

import numpy as np

from grainflow.io.fields import count_field_snapshots, read_field_grid, read_field_snapshot
from grainflow.io.timeseries import read_timeseries
from grainflow.numerics.grids import cell_plane_mean
from grainflow.validation.sscp1 import GRAVITY, PORT_BANDS, bed_properties, \
    particle_snapshots, reference_rows, solids_by_height, solids_weight_kpa
from grainflow.validation.statistics import mean_with_uncertainty

SERIES = "series"
SERIES_COLUMNS = ("time", "p_port1", "p_port2", "p_bottom", "p_top", "fluid_cfl",
                  "fluid_cycles", "momentum_y", "contact_force_y", "fluid_force_y")
PROBES = ("bottom", "port1", "port2", "top")
FRAME_COLUMNS = ("time", "below_bottom_probe", "below_port1", "between_ports", "above_port2",
                 "above_top_probe", "mean_height_m", "height_99_percent_m") + \
    tuple(f"plane_p_{name}" for name in PROBES)


def _write_csv_gz(path, columns, rows):
    with gzip.open(path, "wt", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(columns)
        for row in rows:
            writer.writerow(["%.10g" % v for v in row])


def _probe_heights(config):
    return {p["name"]: float(p["point"][1]) for p in config.get("probes", [])}


def frame_rows(run, config):
    """Per-snapshot rows of ``FRAME_COLUMNS`` (module docstring) from a run folder: the solids'
    distribution (``sscp1.solids_by_height``, the port bands and the bands below the bottom
    and above the top probe) and the pressure's cell-plane means at the probe heights
    (``numerics.grids.cell_plane_mean``: the layer of cells containing each height; NaN
    where a particle snapshot has no fluid snapshot at its time)."""
    heights = _probe_heights(config)
    plane_means = {}
    if (run / "fluid.h5").exists():
        grid = read_field_grid(run / "fluid.h5")
        for index in range(count_field_snapshots(run / "fluid.h5")):
            t, _, data = read_field_snapshot(run / "fluid.h5", index)
            plane_means[round(t, 6)] = [cell_plane_mean(data["pressure"], grid, 1, heights[name])
                                        for name in PROBES]
    bands = {"below_bottom_probe": (-np.inf, heights["bottom"]), **PORT_BANDS,
             "above_top_probe": (heights["top"], np.inf)}
    rows = []
    for t, data in particle_snapshots(run):
        solids = solids_by_height(data, bands)
        rows.append([t] + [solids[name] for name in FRAME_COLUMNS if name in solids]
                    + plane_means.get(round(t, 6), [np.nan] * len(PROBES)))
    return rows


def reduce_run(run, folder, discard, command="", end=None):
    """Write the reduced series of the run folder ``run`` into ``folder`` (module
    docstring); ``discard`` [s] is the start of the averaging window, ``end`` [s] its end
    (default: the end of the run), e.g. a common end for runs compared side by side."""
    run, folder = Path(run), Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    with open(run / "config.toml", "rb") as handle:
        config = tomllib.load(handle)
    shutil.copyfile(run / "config.toml", folder / "config.toml")
    ts = read_timeseries(run / "timeseries.csv")
    columns = [c for c in SERIES_COLUMNS if c in ts]
    _write_csv_gz(folder / "timeseries.csv.gz", columns,
                  zip(*(ts[c] for c in columns)))
    _write_csv_gz(folder / "frames.csv.gz", FRAME_COLUMNS, frame_rows(run, config))
    window = {"discard_s": float(discard), "command": command}
    if end is not None:
        window["end_s"] = float(end)
    (folder / "window.json").write_text(json.dumps(window, indent=2) + "\n")
    return folder


def momentum_budget(ts, frames, config, discard, end=np.inf):
    """The particles' vertical momentum budget and the whole-bed drop over the window
    ``t >= discard``, every term as a pressure over the bed cross-section [kPa].

    Parameters
    ----------
    ts, frames : dict of arrays
        ``timeseries.csv.gz`` and ``frames.csv.gz`` columns.
    config : dict
        The run's case.
    discard, end : float
        Window start and end [s].

    Returns
    -------
    dict
        ``weight`` (total particle weight), ``walls`` and ``fluid`` (window means of the
        forces on the particles), ``inertia`` ((P_end - P_start) / T), ``residual`` (weight
        - walls - fluid + inertia: sampling error of the 50 Hz means), ``drag`` (fluid -
        buoyancy), ``buoyant_weight``, ``probe_bed_drop`` (bottom - top probe, the gas
        column removed), ``plane_bed_drop`` (the same from the cell-plane means at the
        snapshots), ``solids_below_bottom_probe`` and ``solids_above_top_probe`` (volume
        fractions).
    """
    weight, buoyancy, area = bed_properties(config)
    heights = _probe_heights(config)
    rho_f = float(config["fluid"]["density"])
    gas = rho_f * GRAVITY * (heights["top"] - heights["bottom"])  # Pa
    t = ts["time"]
    w = (t >= discard) & (t <= end)
    kpa = 1.0 / (area * 1000.0)
    span = float(t[w][-1] - t[w][0])
    out = {"weight": weight * kpa, "buoyant_weight": (weight - buoyancy) * kpa,
           "walls": float(np.mean(ts["contact_force_y"][w])) * kpa,
           "fluid": float(np.mean(ts["fluid_force_y"][w])) * kpa,
           "inertia": float(ts["momentum_y"][w][-1] - ts["momentum_y"][w][0]) / span * kpa,
           "probe_bed_drop": float(np.mean(ts["p_bottom"][w] - ts["p_top"][w]) - gas) / 1000.0}
    out["drag"] = out["fluid"] - buoyancy * kpa
    out["residual"] = out["weight"] - out["walls"] - out["fluid"] + out["inertia"]
    f = (frames["time"] >= discard) & (frames["time"] <= end)
    out["plane_bed_drop"] = float(np.nanmean(frames["plane_p_bottom"][f]
                                             - frames["plane_p_top"][f]) - gas) / 1000.0
    out["probe_bed_drop_at_frames"] = float(np.mean(np.interp(
        frames["time"][f], t, ts["p_bottom"] - ts["p_top"])) - gas) / 1000.0
    out["solids_below_bottom_probe"] = float(np.mean(frames["below_bottom_probe"][f]))
    out["solids_above_top_probe"] = float(np.mean(frames["above_top_probe"][f]))
    out["frames"] = int(np.count_nonzero(f))
    return out


def analyse_series(folder):
    """Metrics (``metrics.json``) and ``pressure.png`` of one series folder, from its files
    alone; returns the metrics."""
    from matplotlib.figure import Figure

    folder = Path(folder)
    with open(folder / "config.toml", "rb") as handle:
        config = tomllib.load(handle)
    window = json.loads((folder / "window.json").read_text())
    discard = float(window["discard_s"])
    end = float(window.get("end_s", np.inf))
    ts = read_timeseries(folder / "timeseries.csv.gz")
    frames = read_timeseries(folder / "frames.csv.gz")
    t = ts["time"]
    dp = (ts["p_port1"] - ts["p_port2"]) / 1000.0
    w = (t >= discard) & (t <= end)
    sample_dt = float(np.median(np.diff(t)))
    u_sup = float(config["fluid"]["inflow_velocity"][1])
    ref = reference_rows().get(round(u_sup, 2))
    f = (frames["time"] >= discard) & (frames["time"] <= end)
    between = float(np.mean(frames["between_ports"][f]))
    weight = solids_weight_kpa(config)
    metrics = {
        "case": "sscp1", "series": folder.name, "superficial_velocity_m_s": u_sup,
        "window_s": [discard, float(t[w][-1])], "samples": int(np.count_nonzero(w)),
        "port_dp": mean_with_uncertainty(dp[w], sample_dt),
        "solids_between_ports": between,
        "port_dp_from_solids_between_ports_kPa": between * weight,
        "solids_below_port1": float(np.mean(frames["below_port1"][f])),
        "solids_above_port2": float(np.mean(frames["above_port2"][f])),
        "budget_kPa": momentum_budget(ts, frames, config, discard, end),
        "command": window.get("command", "")}
    if "fluid_cycles" in ts:
        cycles = ts["fluid_cycles"][w]
        metrics["fluid_steps"] = {"max_cfl": float(np.max(ts["fluid_cfl"][w])),
                                  "share_of_samples_split": float(np.mean(cycles > 1)),
                                  "max_cycles": int(np.max(cycles))}
    if ref:
        metrics["reference"] = {"experiment_mean_kPa": ref["exp_mean_dp_kPa"],
                                "experiment_rms_kPa": ref["exp_rms_dp_kPa"],
                                "dissertation_mean_kPa": ref["sim_mean_dp_kPa"],
                                "dissertation_rms_kPa": ref["sim_rms_dp_kPa"]}
        metrics["port_dp_mean_error_vs_experiment"] = \
            metrics["port_dp"]["mean"] / ref["exp_mean_dp_kPa"] - 1.0
    fig = Figure(figsize=(10, 4))
    ax = fig.add_subplot(1, 1, 1)
    ax.plot(t, dp, lw=0.7, label="ports 1-2")
    ax.axvline(discard, color="k", ls=":", lw=0.8)
    if ref:
        ax.axhline(ref["exp_mean_dp_kPa"], color="C2", ls="--", lw=0.8, label="experiment")
        ax.axhline(ref["sim_mean_dp_kPa"], color="C3", ls="--", lw=0.8, label="dissertation")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("port pressure drop [kPa]")
    ax.set_title(f"SSCP-I, U = {u_sup} m/s ({folder.name})")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(folder / "pressure.png", dpi=110)
    (folder / "metrics.json").write_text(json.dumps(metrics, indent=2) + "\n")
    return metrics


def _table(results):
    lines = ["| series | U [m/s] | window [s] | port drop mean +- s.e. [kPa] | rms | vs "
             "experiment | whole-bed (probes) / buoyant weight | walls / weight | "
             "budget residual / weight | max CFL, split samples |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for name, m in results.items():
        b, dp = m["budget_kPa"], m["port_dp"]
        steps = m.get("fluid_steps", {})
        lines.append(
            f"| {name} | {m['superficial_velocity_m_s']} | {m['window_s'][0]:.2f}-"
            f"{m['window_s'][1]:.2f} | {dp['mean']:.3f} +- "
            f"{dp['standard_error_from_time_scale']:.3f} | {dp['std']:.3f} | "
            f"{m.get('port_dp_mean_error_vs_experiment', float('nan')):+.0%} | "
            f"{b['probe_bed_drop'] / b['buoyant_weight']:.3f} | "
            f"{b['walls'] / b['weight']:.3f} | {b['residual'] / b['weight']:+.4f} | "
            f"{steps.get('max_cfl', float('nan')):.2f}, "
            f"{steps.get('share_of_samples_split', float('nan')):.1%} |")
    return "\n".join(lines) + "\n"


def run(output_dir, quick=False):
    """``grainflow validate sscp1``: every series folder ``output_dir/series/*/`` analysed
    from its files alone, and the table ``output_dir/series/table.md``."""
    folders = sorted(p.parent for p in (Path(output_dir) / SERIES).glob("*/window.json"))
    if not folders:
        raise FileNotFoundError(
            f"{Path(output_dir) / SERIES}: no reduced SSCP-I series; make one with `python -m "
            f"grainflow.validation.sscp1_series reduce RUN_DIR LABEL --discard T`")
    results = {p.name: analyse_series(p) for p in folders}
    (Path(output_dir) / SERIES / "table.md").write_text(_table(results))
    return {"series": results, "summary": {
        name: {"port_dp_mean_kPa": round(m["port_dp"]["mean"], 4),
               "vs_experiment": round(m.get("port_dp_mean_error_vs_experiment", np.nan), 4)}
        for name, m in results.items()}}


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    sub = parser.add_subparsers(dest="action", required=True)
    red = sub.add_parser("reduce", help="reduce a run folder into validation/sscp1/series/")
    red.add_argument("run")
    red.add_argument("label")
    red.add_argument("--discard", type=float, required=True, help="window start [s]")
    red.add_argument("--end", type=float, default=None, help="window end [s]")
    red.add_argument("--command", default="", help="the command that made the run")
    red.add_argument("--root", default="validation/sscp1")
    args = parser.parse_args(argv)
    folder = reduce_run(args.run, Path(args.root) / SERIES / args.label, args.discard,
                        args.command, args.end)
    print(json.dumps(analyse_series(folder)["budget_kPa"], indent=2))


if __name__ == "__main__":
    main()
