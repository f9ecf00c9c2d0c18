"""Post-processing of SSCP-I bubbling-bed runs (chapter 2; ``grainflow run sscp1``).

Reads a run directory of the ``sscp1`` case and writes, into ``validation/sscp1/<label>/``:

* ``pressure.png``: the pressure drop between the ports (0.0413 and 0.3461 m above the
  distributor) against time, and its mean and rms over the averaging window next to the
  experiment's and the dissertation's values (``sscp1_bed.csv``);
* ``void_fraction.png``: the time-averaged fluid fraction, averaged over the depth (x-y map),
  with the mean solids velocity vectors; ``void_fraction_frames.png``: snapshots;
* ``solids_velocity.png``: time-averaged solids velocity vectors (depth-averaged, binned on
  the fluid grid) and the PIV-window statistics: five 0.0457 m windows across the width
  centred 0.0762 m above the distributor, particles with centres within 3 mm of the front
  wall (z = 0); per frame the window's mean velocity, then the fluctuations' rms, skewness
  and kurtosis about that frame mean, time-averaged (the experiment's local-averaging method
  as the dissertation describes it);
* ``../summary.png``, ``../summary.json``: every analysed velocity side by side
  (:func:`summarise`);
* ``metrics.json``: every number above, the averaging window, the simulated time and the
  standard errors of the mean pressure drops (integral time scale and batch means,
  ``validation.statistics``).

Usage::

    python -m grainflow.validation.sscp1 RUN_DIR [--discard 1.0] [--label U2.19]
"""

from __future__ import annotations

import argparse
import csv
import json
from pathlib import Path

import numpy as np

from grainflow.io.fields import count_field_snapshots, read_field_grid, read_field_snapshot
from grainflow.io.plots import void_fraction_frames
from grainflow.io.snapshots import count_snapshots, read_snapshot
from grainflow.io.timeseries import read_timeseries
from grainflow.validation import table_file
from grainflow.validation.statistics import mean_with_uncertainty

WINDOW_SIZE = 0.0457  # m
WINDOW_HEIGHT = 0.0762  # m, centre above the distributor
WALL_BAND = 3.0e-3  # m, particle centres within this distance of the front wall
PORT_HEIGHTS = (0.0413, 0.3461)  # m above the distributor
PORT_SPACING = PORT_HEIGHTS[1] - PORT_HEIGHTS[0]  # m
BED_WIDTH = 0.23  # m
SOLIDS_WEIGHT_KPA = 1.081  # the table note's whole-bed reference [kPa]
GRAVITY = 9.81  # m/s^2, the case's |g|
#: height bands ``[lower, upper)`` [m] of the particle centres, split at the ports
PORT_BANDS = {"below_port1": (-np.inf, PORT_HEIGHTS[0]),
              "between_ports": (PORT_HEIGHTS[0], PORT_HEIGHTS[1]),
              "above_port2": (PORT_HEIGHTS[1], np.inf)}


def reference_rows():
    """Rows of ``sscp1_bed.csv`` keyed by superficial velocity (float)."""
    with table_file("sscp1_bed.csv").open() as handle:
        lines = [ln for ln in handle if not ln.startswith("#")]
    return {float(r["U_sup"]): {k: float(v) for k, v in r.items()}
            for r in csv.DictReader(lines)}


def _moments(values):
    """(rms, skewness, kurtosis) of fluctuations ``values`` about zero (their frame mean
    already removed); NaN when fewer than 3 samples."""
    if values.size < 3:
        return np.nan, np.nan, np.nan
    m2 = float(np.mean(values ** 2))
    if m2 <= 0.0:
        return 0.0, np.nan, np.nan
    return np.sqrt(m2), float(np.mean(values ** 3)) / m2 ** 1.5, \
        float(np.mean(values ** 4)) / m2 ** 2


def _nan_mean(values):
    """Mean of the finite entries; NaN (without a warning) when there are none."""
    finite = values[np.isfinite(values)]
    return float(np.mean(finite)) if finite.size else float("nan")


def bed_properties(config):
    """Total particle weight and buoyancy [N] (``N (pi/6) d^3 rho g``, rho the particles' or
    the fluid's density, g = ``GRAVITY``) and the bed cross-section [m^2] of a case config
    (dict of the run's config.toml)."""
    lo, hi = config["domain"]["lower"], config["domain"]["upper"]
    area = (hi[0] - lo[0]) * (hi[2] - lo[2])
    volume = sum(i["count"] * np.pi / 6.0 * i["diameter"] ** 3
                 for i in config["particles"]["insert"])
    rho_p = float(config["materials"][0]["density"])
    return (volume * rho_p * GRAVITY, volume * float(config["fluid"]["density"]) * GRAVITY,
            area)


def solids_weight_kpa(config):
    """Buoyant weight of the solids per bed cross-section [kPa] of a case config:
    ``N (pi/6) d^3 (rho_p - rho_f) g / A`` (``bed_properties``). For the full case 1.066 kPa,
    1.4 % below the table's 1.081 kPa (``SOLIDS_WEIGHT_KPA``; the table's bed mass 1.9 kg
    gives 1.066 kPa too)."""
    weight, buoyancy, area = bed_properties(config)
    return (weight - buoyancy) / area / 1000.0


def particle_snapshots(run, start=-np.inf):
    """``(time [s], data)`` of the particle snapshots of ``run`` from time ``start`` [s] on
    (``data``: dict of arrays), in storage order."""
    path = run / "particles.h5"
    for index in range(count_snapshots(path)):
        t, _, data = read_snapshot(path, index)
        if t >= start:
            yield t, data


def particle_frames(run, discard):
    """The particle snapshots of ``run`` from time ``discard`` [s] on (dicts of arrays)."""
    for _, data in particle_snapshots(run, discard):
        yield data


def piv_statistics(run, discard):
    """Frame-averaged window statistics of both velocity components (module docstring)."""
    centres = (np.arange(5) + 0.5) * BED_WIDTH / 5
    per_window = [[] for _ in range(5)]
    frames = 0
    for data in particle_frames(run, discard):
        frames += 1
        x, v = data["position"], data["velocity"]
        near = (x[:, 2] < WALL_BAND) & (np.abs(x[:, 1] - WINDOW_HEIGHT) < 0.5 * WINDOW_SIZE)
        for k, c in enumerate(centres):
            sel = near & (np.abs(x[:, 0] - c) < 0.5 * WINDOW_SIZE)
            if np.count_nonzero(sel) == 0:
                continue
            vs = v[sel][:, :2]
            mean = vs.mean(axis=0)
            stats = [mean[0], mean[1], np.count_nonzero(sel)]
            for comp in range(2):
                stats.extend(_moments(vs[:, comp] - mean[comp]))
            per_window[k].append(stats)
    names = ["mean_u", "mean_v", "count", "rms_u", "skew_u", "kurt_u", "rms_v", "skew_v",
             "kurt_v"]
    out = []
    for k, rows in enumerate(per_window):
        a = np.array(rows) if rows else np.full((1, len(names)), np.nan)
        entry = {"window": k + 1, "x_centre_m": float(centres[k]), "frames": len(rows)}
        entry.update({n: _nan_mean(a[:, j]) for j, n in enumerate(names)})
        out.append(entry)
    return out, frames


def solids_by_height(data, bands=PORT_BANDS):
    """The solids' vertical distribution in one particle snapshot.

    For each band ``[y_lo, y_hi)`` the fraction of the solids volume whose centres lie in it,

        phi_band = sum_{y_lo <= y_p < y_hi} r_p^3 / sum_p r_p^3      [-]

    (``r_p^3``: the particle volume ``4 pi r_p^3 / 3`` up to the constant), and the mean and
    99th-percentile particle centre heights ``y_p`` [m].

    Parameters
    ----------
    data : dict of numpy.ndarray
        A particle snapshot (``position`` [m], ``radius`` [m]); y is vertical.
    bands : dict of str to (float, float)
        Name to ``(y_lo, y_hi)`` [m]; ``-inf`` / ``inf`` for open bands. Default: below port 1,
        between the ports, above port 2 (``PORT_BANDS``).

    Returns
    -------
    dict
        The fraction of each band under its name, in the order of ``bands``, then
        ``mean_height_m`` and ``height_99_percent_m``.
    """
    y, volume = data["position"][:, 1], data["radius"] ** 3
    total = volume.sum()
    out = {name: volume[(y >= lower) & (y < upper)].sum() / total
           for name, (lower, upper) in bands.items()}
    out["mean_height_m"] = float(np.mean(y))
    out["height_99_percent_m"] = float(np.percentile(y, 99))
    return out


def solids_distribution(run, discard):
    """Time-averaged fractions of the solids (by particle volume) below port 1, between the
    ports and above port 2, and the mean and 99th-percentile particle heights [m], from the
    particle snapshots after ``discard`` (``solids_by_height``). Without wall friction and
    particle acceleration the port pressure drop is the between-ports fraction times the
    solids weight per area, so this splits an error in the mean port drop into where the bed
    sits."""
    frames = [solids_by_height(data) for data in particle_frames(run, discard)]
    if not frames:
        return {"frames": 0}
    mean = np.mean([list(frame.values()) for frame in frames], axis=0)
    return {"frames": len(frames), **{name: float(v) for name, v in zip(frames[0], mean)}}


def field_averages(run, discard):
    """Time-averaged fluid fraction and solids velocity, depth averaged, on the fluid grid."""
    path = run / "fluid.h5"
    grid = read_field_grid(path)
    eps_sum = np.zeros(grid.shape)
    n = 0
    for index in range(count_field_snapshots(path)):
        t, _, data = read_field_snapshot(path, index)
        if t < discard:
            continue
        eps_sum += data["fluid_fraction"]
        n += 1
    eps = eps_sum / max(n, 1)
    # solids velocity: particle snapshots binned on the x-y cells (depth averaged)
    xf, yf = grid.faces[0], grid.faces[1]
    mom = np.zeros((2, grid.shape[0], grid.shape[1]))
    count = np.zeros((grid.shape[0], grid.shape[1]))
    for data in particle_frames(run, discard):
        x, v = data["position"], data["velocity"]
        i = np.clip(np.searchsorted(xf, x[:, 0]) - 1, 0, grid.shape[0] - 1)
        j = np.clip(np.searchsorted(yf, x[:, 1]) - 1, 0, grid.shape[1] - 1)
        np.add.at(count, (i, j), 1.0)
        np.add.at(mom[0], (i, j), v[:, 0])
        np.add.at(mom[1], (i, j), v[:, 1])
    with np.errstate(invalid="ignore", divide="ignore"):
        vel = np.where(count > 0, mom / np.maximum(count, 1.0), np.nan)
    return grid, eps.mean(axis=2), vel, n


def analyse(run, output, discard=1.0, velocity=None):
    """Write the figures and metrics of one run; returns the metrics dict."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    run, output = Path(run), Path(output)
    output.mkdir(parents=True, exist_ok=True)
    ts = read_timeseries(run / "timeseries.csv")
    t = ts["time"]
    dp = (ts["p_port1"] - ts["p_port2"]) / 1000.0  # kPa
    bed = (ts["p_bottom"] - ts["p_top"]) / 1000.0
    with open(run / "config.toml", "rb") as handle:
        import tomllib

        config = tomllib.load(handle)
    u_sup = velocity if velocity is not None else float(config["fluid"]["inflow_velocity"][1])
    rho_f = float(config["fluid"]["density"])
    # remove the hydrostatic part of the gas column between the bottom and top probes (1.2078 m
    # in the registered case)
    heights = {p["name"]: float(p["point"][1]) for p in config.get("probes", [])}
    span = heights["top"] - heights["bottom"]
    bed = bed - rho_f * 9.81 * span / 1000.0
    window = t >= discard
    weight = solids_weight_kpa(config)
    ref = reference_rows().get(round(u_sup, 2))
    metrics = {"case": "sscp1", "superficial_velocity_m_s": u_sup,
               "simulated_time_s": float(t[-1]), "discarded_s": discard,
               "averaging_window_s": float(t[-1] - discard) if t[-1] > discard else 0.0,
               "samples": int(np.count_nonzero(window)),
               "sample_interval_s": float(np.median(np.diff(t))) if t.size > 1 else None}
    if np.count_nonzero(window) >= 2:
        sample_dt = float(np.median(np.diff(t)))
        metrics.update({
            "port_dp_mean_kPa": float(np.mean(dp[window])),
            "port_dp_rms_kPa": float(np.std(dp[window])),
            "bed_dp_mean_kPa": float(np.mean(bed[window])),
            "solids_weight_kPa": weight,
            "bed_dp_over_solids_weight": float(np.mean(bed[window]) / weight),
            # standard error of the window means (correlated samples, validation.statistics)
            "port_dp_uncertainty": mean_with_uncertainty(dp[window], sample_dt),
            "bed_dp_uncertainty": mean_with_uncertainty(bed[window], sample_dt)})
        if ref:
            metrics["port_dp_mean_error_vs_experiment"] = \
                metrics["port_dp_mean_kPa"] / ref["exp_mean_dp_kPa"] - 1.0
            metrics["dissertation_mean_error_vs_experiment"] = \
                ref["sim_mean_dp_kPa"] / ref["exp_mean_dp_kPa"] - 1.0
    if ref:
        metrics["reference"] = {"experiment_mean_kPa": ref["exp_mean_dp_kPa"],
                                "experiment_rms_kPa": ref["exp_rms_dp_kPa"],
                                "dissertation_mean_kPa": ref["sim_mean_dp_kPa"],
                                "dissertation_rms_kPa": ref["sim_rms_dp_kPa"],
                                "dissertation_bed_dp_kPa": ref["sim_bed_dp_kPa"]}
    fig, axes = plt.subplots(1, 2, figsize=(11, 4), gridspec_kw={"width_ratios": [3, 1]})
    axes[0].plot(t, dp, lw=0.8, label="ports 1-2")
    axes[0].plot(t, bed, lw=0.8, label="whole bed (air column removed)")
    axes[0].axvline(discard, color="k", ls=":", lw=0.8)
    axes[0].axhline(weight, color="gray", ls="--", lw=0.8, label="buoyant solids weight / A")
    axes[0].set_xlabel("t [s]")
    axes[0].set_ylabel("pressure drop [kPa]")
    axes[0].set_title(f"SSCP-I, U = {u_sup} m/s")
    axes[0].legend(fontsize=8)
    labels, means, rmss = ["grainflow"], [metrics.get("port_dp_mean_kPa", np.nan)], \
        [metrics.get("port_dp_rms_kPa", np.nan)]
    if ref:
        labels += ["experiment", "dissertation"]
        means += [ref["exp_mean_dp_kPa"], ref["sim_mean_dp_kPa"]]
        rmss += [ref["exp_rms_dp_kPa"], ref["sim_rms_dp_kPa"]]
    pos = np.arange(len(labels))
    axes[1].bar(pos - 0.2, means, 0.4, label="mean")
    axes[1].bar(pos + 0.2, rmss, 0.4, label="rms")
    axes[1].set_xticks(pos, labels, rotation=30, fontsize=8)
    axes[1].set_ylabel("kPa")
    axes[1].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(output / "pressure.png", dpi=120)
    plt.close(fig)
    if (run / "fluid.h5").exists():
        void_fraction_frames(run / "fluid.h5", output / "void_fraction_frames.png", frames=10,
                             title=f"SSCP-I, U = {u_sup} m/s: fluid fraction (depth averaged)")
        grid, eps, vel, frames = field_averages(run, discard)
        metrics["field_frames"] = frames
        x, y = grid.centers[0], grid.centers[1]
        fig, axes = plt.subplots(1, 2, figsize=(8, 7))
        im = axes[0].pcolormesh(grid.faces[0], grid.faces[1], eps.T, vmin=0.35, vmax=1.0,
                                cmap="viridis")
        fig.colorbar(im, ax=axes[0], label="time-averaged fluid fraction")
        axes[0].set_aspect("equal")
        axes[0].set_ylim(0, 0.6)
        axes[0].set_xlabel("x [m]")
        axes[0].set_ylabel("y [m]")
        X, Y = np.meshgrid(x, y, indexing="ij")
        axes[1].quiver(X[::2, ::2], Y[::2, ::2], vel[0, ::2, ::2], vel[1, ::2, ::2])
        axes[1].set_aspect("equal")
        axes[1].set_ylim(0, 0.6)
        axes[1].set_xlabel("x [m]")
        axes[1].set_title("mean solids velocity")
        fig.tight_layout()
        fig.savefig(output / "void_fraction.png", dpi=120)
        plt.close(fig)
        metrics["mean_bed_fluid_fraction_below_0.2m"] = float(np.mean(eps[:, y < 0.2]))
    if (run / "particles.h5").exists():
        split = solids_distribution(run, discard)
        metrics["solids_distribution"] = split
        if "between_ports" in split:
            # the port drop that the solids between the ports alone would carry
            metrics["port_dp_from_solids_between_ports_kPa"] = split["between_ports"] * weight
        windows, frames = piv_statistics(run, discard)
        metrics["piv_windows"] = windows
        metrics["piv_frames"] = frames
        fig, axes = plt.subplots(1, 2, figsize=(9, 3.5))
        xc = [w["x_centre_m"] for w in windows]
        axes[0].plot(xc, [w["mean_v"] for w in windows], "o-", label="vertical")
        axes[0].plot(xc, [w["mean_u"] for w in windows], "s-", label="horizontal")
        axes[0].set_ylabel("frame-averaged mean velocity [m/s]")
        axes[1].plot(xc, [w["rms_v"] for w in windows], "o-", label="vertical")
        axes[1].plot(xc, [w["rms_u"] for w in windows], "s-", label="horizontal")
        axes[1].set_ylabel("rms [m/s]")
        for ax in axes:
            ax.set_xlabel("x [m] (window centres, 0.0762 m above the distributor)")
            ax.legend(fontsize=8)
        fig.tight_layout()
        fig.savefig(output / "solids_velocity.png", dpi=120)
        plt.close(fig)
    (output / "metrics.json").write_text(json.dumps(metrics, indent=2))
    return metrics


def summarise(folder):
    """Bar chart of the mean and rms port pressure drop of every analysed velocity
    (``folder/*/metrics.json``) against the experiment and the dissertation, with the
    standard error of the simulated mean as an error bar; writes ``summary.png`` and
    ``summary.json`` (errors relative to the experiment) into ``folder``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    folder = Path(folder)
    rows = []
    for path in sorted(folder.glob("*/metrics.json")):
        m = json.loads(path.read_text())
        if m.get("case") != "sscp1":  # another validation's metrics in the same folder
            continue
        ref = reference_rows().get(round(m["superficial_velocity_m_s"], 2))
        if "port_dp_mean_kPa" not in m or not ref:
            continue
        unc = m.get("port_dp_uncertainty", {})
        rows.append({
            "label": path.parent.name, "U_m_s": m["superficial_velocity_m_s"],
            "window_s": [m["discarded_s"], m["simulated_time_s"]],
            "mean_kPa": m["port_dp_mean_kPa"], "rms_kPa": m["port_dp_rms_kPa"],
            "mean_standard_error_kPa": unc.get("standard_error_from_time_scale"),
            "experiment_mean_kPa": ref["exp_mean_dp_kPa"],
            "experiment_rms_kPa": ref["exp_rms_dp_kPa"],
            "dissertation_mean_kPa": ref["sim_mean_dp_kPa"],
            "dissertation_rms_kPa": ref["sim_rms_dp_kPa"],
            "mean_error_vs_experiment": m["port_dp_mean_kPa"] / ref["exp_mean_dp_kPa"] - 1,
            "dissertation_error_vs_experiment":
                ref["sim_mean_dp_kPa"] / ref["exp_mean_dp_kPa"] - 1})
    rows.sort(key=lambda r: r["U_m_s"])
    (folder / "summary.json").write_text(json.dumps(rows, indent=2))
    if not rows:
        return rows
    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    x = np.arange(len(rows))
    for ax, key, name in ((axes[0], "mean", "mean"), (axes[1], "rms", "rms")):
        sim = [r[f"{key}_kPa"] for r in rows]
        err = [r["mean_standard_error_kPa"] or 0.0 for r in rows] if key == "mean" else None
        ax.bar(x - 0.27, sim, 0.27, yerr=err, capsize=3, label="grainflow")
        ax.bar(x, [r[f"experiment_{key}_kPa"] for r in rows], 0.27, label="experiment")
        ax.bar(x + 0.27, [r[f"dissertation_{key}_kPa"] for r in rows], 0.27,
               label="dissertation")
        ax.set_xticks(x, [f"U = {r['U_m_s']} m/s\n{r['window_s'][0]:.1f}-"
                          f"{r['window_s'][1]:.1f} s" for r in rows], fontsize=8)
        ax.set_ylabel(f"port pressure drop, {name} [kPa]")
        ax.legend(fontsize=8)
    fig.suptitle("SSCP-I: pressure drop between the ports (error bar: standard error of the "
                 "mean)", fontsize=10)
    fig.tight_layout()
    fig.savefig(folder / "summary.png", dpi=120)
    plt.close(fig)
    return rows


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("run", help="run directory of an sscp1 case")
    parser.add_argument("--discard", type=float, default=1.0, help="start-up to discard [s]")
    parser.add_argument("--label", default=None, help="sub-folder under validation/sscp1/")
    parser.add_argument("--output", default=None, help="output folder")
    args = parser.parse_args(argv)
    run = Path(args.run)
    out = Path(args.output) if args.output else Path("validation") / "sscp1" / (
        args.label or run.name)
    metrics = analyse(run, out, args.discard)
    summarise(out.parent)
    print(json.dumps({k: v for k, v in metrics.items() if k != "piv_windows"}, indent=2))


if __name__ == "__main__":
    main()
