"""Post-processing of sediment-channel runs (issue 6; dissertation chapters 4-5).

Reads one or more run directories of coupled cases with a ``[sediment]`` table (the
registered ``sediment-channel`` case or a scaled-down channel), or reduced runs (their
``config.toml`` with the reduced ``timeseries.csv.gz``: :func:`series_file`), and writes into
``validation/sediment_channel/`` (or ``--output``):

* ``q_star_time.png``: q* and u_b against time per run, with the averaging window;
* ``profiles.png``: solids fraction and streamwise solids velocity in slabs one original
  particle diameter thick (``cases.sediment_channel.channel.slab_profiles``), averaged over the
  particle snapshots in the window (dissertation figs. 4.8-4.9);
* ``q_star_shields.png``: q* against the Shields number: the runs (window mean +- its
  standard error from the integral time scale, ``validation.statistics``; runs of one
  configuration joined as one series), Meyer-Peter & Mueller (8 (tau* - 0.047)^1.5) and its
  Wong-Parker form (3.97 (tau* - 0.05)^1.5, the dissertation's threshold), Engelund-Hansen
  (0.05 tau*^2.5 / C_f, for the dissertation's C_f at tau* = 0.021 and 1.56, and a cross at
  each run's own C_f), and the
  dissertation's values (table 5.4: 4.42e-3, 0.394, 15.06 at tau* = 0.021, 0.288, 1.56;
  table 4.2: 10.95 at 1.58 with partial coupling);
* ``friction_coefficient.png``: C_f = (u_tau / u_b)^2 against u_tau / w_s (w_s = 0.057 m/s,
  the dissertation's Dietrich settling velocity, table 4.1), with the dissertation's C_f
  (table 5.4 u_b; table 4.2);
* ``metrics.json``: per run the configuration facts (Shields number, u_tau / w_s, parcel
  factor, mode, particles, cells), the simulated time, the window, and for q*, u_b, C_f the
  mean, the standard deviation of the samples in the window and the standard error of the
  mean (integral time scale and batch means: the samples are correlated), with a
  ``what_was_run`` note.

Usage::

    python -m grainflow.validation.sediment_channel RUN_DIR [RUN_DIR ...] [--discard 0.5]
        [--output validation/sediment_channel] [--note "what these runs are"]
        [--window START,END ...] [--label LABEL ...] [--compare LABEL=METRICS_JSON ...]

``--window`` (one per run) replaces the discarded fraction by explicit averaging windows,
``--label`` (one per run) names the series (runs with one label are joined), ``--compare``
draws an earlier ``metrics.json`` of this module beside them.
"""

from __future__ import annotations

import argparse
import json
import math
import tomllib
from pathlib import Path

import numpy as np

from grainflow.cases import load_config
from grainflow.cases.sediment_channel import channel as sediment
from grainflow.cases.sediment_channel import quadrant
from grainflow.cases.sediment_channel.sensitivity import run_sensitivity
from grainflow.io.snapshots import count_snapshots, read_snapshot
from grainflow.io.timeseries import read_timeseries
from grainflow.physics.sediment import engelund_hansen, meyer_peter_mueller, wong_parker
from grainflow.validation.statistics import mean_with_uncertainty

#: dissertation values: (tau*, q*, u_b or None, label)
DISSERTATION = [(0.021, 4.42e-3, 0.174, "table 5.4"), (0.288, 0.3944, 0.505, "table 5.4"),
                (1.56, 15.0637, 1.19, "table 5.4"), (1.58, 10.95, None, "table 4.2 (partial)")]
#: C_f = (u_tau / u_b)^2 of the dissertation's runs (u_tau of cases 1 and 10, table 5.4 u_b)
DISSERTATION_CF = {0.021: (584 * sediment.NU_WATER / 0.04 / 0.174) ** 2,
                   1.56: (5080 * sediment.NU_WATER / 0.04 / 1.19) ** 2}
#: (u_tau / w_s, C_f, label) of the dissertation: cases 1, 5, 10 from table 5.4's u_b, the
#: grid study's baseline (table 4.2, partial coupling)
DISSERTATION_CF_POINTS = [(0.239, (0.013 / 0.174) ** 2, "table 5.4"),
                          (0.848, (0.0483 / 0.505) ** 2, "table 5.4"),
                          (1.97, (0.113 / 1.19) ** 2, "table 5.4"),
                          (1.97, 0.0105, "table 4.2 (partial)")]
#: settling velocity of the 0.5 mm sand of the cases (table 4.1, Dietrich) [m/s]
SETTLING_VELOCITY = 0.057


def window_statistics(values, dt):
    """Mean, standard deviation and standard error of the mean (``validation.statistics.
    mean_with_uncertainty``) of a correlated window sampled every ``dt`` [s], with
    ``std_over_mean`` and ``standard_error`` (the integral-time-scale estimate, or the
    batch-means one where the time scale is undefined)."""
    stats = mean_with_uncertainty(values, dt)
    error = stats["standard_error_from_time_scale"]
    if not np.isfinite(error):
        error = stats["standard_error_batch_means"]
    stats["standard_error"] = error
    stats["std_over_mean"] = stats["std"] / abs(stats["mean"]) if stats["mean"] else None
    return stats


def series_groups(labels):
    """Indices of equal labels in first-seen order: ``{label: [index, ...]}``."""
    groups = {}
    for k, label in enumerate(labels):
        groups.setdefault(label, []).append(k)
    return groups


def series_file(run):
    """The time series of a run directory: its ``timeseries.csv``, or in a reduced run
    (``config.toml``, ``versions.json`` and the reduced ``timeseries.csv.gz`` of a run, as
    committed for re-derivation; no snapshots, so no profiles) ``timeseries.csv.gz``."""
    plain = Path(run) / "timeseries.csv"
    return plain if plain.exists() else Path(run) / "timeseries.csv.gz"


def run_config(run):
    """The configuration a run directory ``run`` stores (``config.toml``)."""
    return load_config(tomllib.loads((Path(run) / "config.toml").read_text()))


def _particles_start(run, config):
    """``sediment.particles_start`` of a run; runs whose stored configuration predates the
    key (added in 636cdb4, 2026-12-14) started their grains at rest."""
    if config.sediment is None:
        return None
    stored = tomllib.loads((Path(run) / "config.toml").read_text()).get("sediment", {})
    return config.sediment.particles_start if "particles_start" in stored else "rest"


def analyse_run(run, discard=0.5, window=None):
    """Window statistics and profiles of one run; ``discard`` is the fraction of the
    simulated time left out at the start, or ``window = (start, end)`` [s] the averaging
    window itself (``end`` past the run's last sample: to its end)."""
    run = Path(run)
    config = run_config(run)
    ts = read_timeseries(series_file(run))
    t = ts["time"]
    if window is None:
        t0, t1 = t[0] + discard * (t[-1] - t[0]), t[-1]
    else:
        t0, t1 = float(window[0]), min(float(window[1]), float(t[-1]))
        if t1 <= t0:
            raise ValueError(f"{run}: window {window} s lies beyond its last sample at "
                             f"t = {t[-1]:.4g} s")
    sel = (t >= t0) & (t <= t1 + 1e-9)
    u_tau = sediment.friction_velocity(config)
    out = {"run": str(run), "name": config.name, "simulated_time": float(t[-1]),
           "window": [float(t0), float(t1)], "samples": int(np.sum(sel)),
           "shields": sediment.case_shields(config), "friction_velocity": u_tau,
           "u_tau_over_ws": u_tau / SETTLING_VELOCITY if u_tau else None,
           "case": config.sediment.case if config.sediment else None,
           "parcel_factor": config.coupling.parcel_factor, "mode": config.coupling.mode,
           "particle_dt": config.time.dt,
           "particles_start": _particles_start(run, config),
           "bed": config.sediment.bed if config.sediment else None,
           "fluid_cells": config.fluid.cells,
           "particles": sediment.resolve_config(config).particles.insert[0].count,
           "bed_solid_depth": sediment.bed_solid_depth(config)}
    dt = float(np.median(np.diff(t[sel]))) if np.sum(sel) > 1 else math.nan
    for col in ("q_star", "u_b", "C_f"):
        if col in ts:
            out[col] = window_statistics(ts[col][sel], dt)
    series = {"time": t, "q_star": ts.get("q_star"), "u_b": ts.get("u_b")}
    profiles = None
    path = run / "particles.h5"
    if path.exists():
        diagnostics = sediment.channel_diagnostics(config)
        d = diagnostics.d
        acc, n, floor_sums = None, 0, {}
        for k in range(count_snapshots(path)):
            time, _, data = read_snapshot(path, k)
            if time < t0 - 1e-12 or time > t1 + 1e-9:
                continue
            prof = sediment.slab_profiles(data["position"], data["velocity"], data["radius"],
                                          config.domain.lower, config.domain.upper, d)
            floor = sediment.floor_layer_motion(
                data["position"], data["velocity"], data["angular_velocity"], data["radius"],
                floor=config.domain.lower[1])
            for key in ("count", "velocity", "slip"):
                floor_sums[key] = floor_sums.get(key, 0.0) + floor[key]
            if acc is None:
                acc = {"centre": prof["centre"], "solids_fraction": prof["solids_fraction"],
                       "u_solids": np.nan_to_num(prof["velocity"][:, 0])
                       * prof["solids_fraction"]}
            else:
                acc["solids_fraction"] = acc["solids_fraction"] + prof["solids_fraction"]
                acc["u_solids"] = acc["u_solids"] + np.nan_to_num(prof["velocity"][:, 0]) \
                    * prof["solids_fraction"]
            n += 1
        if acc is not None:
            with np.errstate(invalid="ignore", divide="ignore"):
                u = acc["u_solids"] / acc["solids_fraction"]
            # q* carried by each slab: solids fraction x solids velocity x slab thickness
            flux = acc["u_solids"] / n * d / diagnostics.scale
            profiles = {"y": acc["centre"], "solids_fraction": acc["solids_fraction"] / n,
                        "u_solids": u, "q_star_slab": flux, "snapshots": n}
            out["profile_snapshots"] = n
            out["q_star_by_slab"] = {"y_mm": [round(float(y) * 1e3, 4) for y in acc["centre"]],
                                     "q_star": [float(q) for q in flux]}
            v, slip = floor_sums["velocity"] / n, floor_sums["slip"] / n
            out["floor_layer"] = {
                "grains": floor_sums["count"] / n, "velocity": v, "slip": slip,
                "rolling_fraction": 1.0 - slip / v if v else math.nan,
                "note": "grains touching the floor (gap < 0.1 r), snapshot means: mean "
                        "velocity along the flow, contact-point slip v_x + w_z r, "
                        "1 - slip / velocity (1 = rolling without slip)"}
    return out, series, profiles


def _plot_series(ax, groups, metrics, x_key, y_key, positive=False):
    """One errorbar series per label group: ``metrics[k][x_key]`` against the window mean
    of ``metrics[k][y_key]`` +- its standard error, sorted by x (runs without the value, or
    with a mean <= 0 when ``positive``, are left out)."""
    for label, members in groups.items():
        points = sorted((metrics[k][x_key], metrics[k][y_key]["mean"],
                         metrics[k][y_key]["standard_error"]) for k in members
                        if metrics[k].get(x_key) and y_key in metrics[k]
                        and (metrics[k][y_key]["mean"] > 0 or not positive))
        if points:
            x, y, e = np.array(points).T
            ax.errorbar(x, y, yerr=np.nan_to_num(e), fmt="o-" if len(points) > 1 else "o",
                        capsize=2, label=label)


def read_comparison(path):
    """The run metrics (``runs``) of an earlier ``metrics.json`` of this module, to be drawn
    beside new runs in ``q_star_shields.png`` and ``friction_coefficient.png``."""
    return json.loads(Path(path).read_text())["runs"]


def analyse(runs, output, discard=0.5, note="", windows=None, labels=None, compare=()):
    """Figures and ``metrics.json`` of ``runs`` (module docstring).

    Parameters
    ----------
    windows : sequence of (start, end) or None, optional
        Averaging window [s] of each run (default: ``discard``).
    labels : sequence of str or None, optional
        Legend label of each run; runs with one label form one series (default: the
        configuration, so the runs of one configuration form one series).
    compare : sequence of (label, metrics.json path)
        Earlier results drawn as further series in the Shields and C_f figures.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    output = Path(output)
    output.mkdir(parents=True, exist_ok=True)
    windows = list(windows) if windows else [None] * len(runs)
    if len(windows) != len(runs):
        raise ValueError(f"{len(windows)} windows for {len(runs)} runs: give one per run")
    results = [analyse_run(r, discard, w) for r, w in zip(runs, windows)]
    label = [f"{m['name']} l={m['parcel_factor']:g} {m['mode']} dt_p="
             + (f"{m['particle_dt']:.3g} s" if m["particle_dt"] else "auto")
             + (f" from {m['particles_start']}" if m["particles_start"] else "")
             + f" bed {m['bed_solid_depth'] * 1e3:.2f} mm solid"
             + (" poured" if m["bed"] == "poured" else "")
             for m, _, _ in results]
    if labels:
        if len(labels) != len(runs):
            raise ValueError(f"{len(labels)} labels for {len(runs)} runs: give one per run")
        label = list(labels)
    compared = [(lab, read_comparison(path)) for lab, path in compare]

    fig, axes = plt.subplots(2, 1, figsize=(7, 6), sharex=True)
    for (m, s, _), lab in zip(results, label):
        axes[0].plot(s["time"], s["q_star"], label=lab)
        axes[1].plot(s["time"], s["u_b"], label=lab)
        for ax in axes:
            ax.axvline(m["window"][0], color="0.7", ls=":")
    axes[0].set_ylabel("q* [-]")
    axes[1].set_ylabel("u_b [m/s]")
    axes[1].set_xlabel("t [s]")
    axes[0].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(output / "q_star_time.png", dpi=120)
    plt.close(fig)

    fig, axes = plt.subplots(1, 3, figsize=(11, 4), sharey=True)
    for (m, _, p), lab in zip(results, label):
        if p is None:
            continue
        axes[0].plot(p["solids_fraction"], p["y"] * 1e3, label=lab)
        axes[1].plot(p["u_solids"], p["y"] * 1e3, label=lab)
        axes[2].plot(p["q_star_slab"], p["y"] * 1e3, label=lab)
    axes[0].set_xlabel("solids fraction [-]")
    axes[1].set_xlabel("solids velocity u_p [m/s]")
    axes[2].set_xlabel("q* carried per slab of one d [-]")
    tops = [float(np.max(p["y"][p["solids_fraction"] > 1e-3])) for _, _, p in results
            if p is not None and np.any(p["solids_fraction"] > 1e-3)]
    if tops:  # the bed and the transport layer, not the empty water column
        axes[0].set_ylim(0.0, 1.3e3 * max(tops))
    axes[0].set_ylabel("y [mm]")
    if any(p is not None for _, _, p in results):
        axes[2].legend(fontsize=6)
    fig.tight_layout()
    fig.savefig(output / "profiles.png", dpi=120)
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(6.5, 4.5))
    tau = np.logspace(np.log10(0.01), np.log10(3.0), 200)
    ax.loglog(tau, meyer_peter_mueller(tau), "k-", label="MPM 8(tau*-0.047)^1.5")
    ax.loglog(tau, wong_parker(tau, critical_shields=0.05), "k--",
              label="MPM Wong-Parker 3.97(tau*-0.05)^1.5")
    for ts_, cf in DISSERTATION_CF.items():
        ax.loglog(tau, engelund_hansen(tau, cf), ":", label=f"Engelund-Hansen C_f={cf:.2e}")
    for t_, q_, _, src in DISSERTATION:
        ax.loglog([t_], [q_], "s" if "5.4" in src else "D", mfc="none", color="C3",
                  label=f"dissertation {src}" if t_ in (0.021, 1.58) else None)
    groups = series_groups(label)
    metrics_of = [m for m, _, _ in results]
    for lab, ms in compared:
        _plot_series(ax, {lab: range(len(ms))}, ms, "shields", "q_star", positive=True)
    _plot_series(ax, groups, metrics_of, "shields", "q_star", positive=True)
    own = [(m["shields"], float(engelund_hansen(m["shields"], m["C_f"]["mean"])))
           for m in metrics_of if m.get("shields") and "C_f" in m and m["C_f"]["mean"] > 0]
    if own:  # the total-load formula with each run's own friction coefficient
        ax.loglog(*zip(*own), "x", color="C2", ms=8, label="Engelund-Hansen at the run's C_f")
    ax.set_xlabel("Shields number tau* [-]")
    ax.set_ylabel("Einstein number q* [-]")
    ax.set_ylim(1e-5, 1e3)
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(output / "q_star_shields.png", dpi=120)
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(6.0, 4.2))
    labelled = set()
    for x_, cf, src in DISSERTATION_CF_POINTS:
        ax.plot([x_], [cf], "s" if "5.4" in src else "D", mfc="none", color="C3",
                label=None if src in labelled else f"dissertation {src}")
        labelled.add(src)
    for lab, ms in compared:
        _plot_series(ax, {lab: range(len(ms))}, ms, "u_tau_over_ws", "C_f")
    _plot_series(ax, groups, metrics_of, "u_tau_over_ws", "C_f")
    ax.set_xlabel("u_tau / w_s [-]  (w_s = 0.057 m/s)")
    ax.set_ylabel("C_f = (u_tau / u_b)^2 [-]")
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(output / "friction_coefficient.png", dpi=120)
    plt.close(fig)

    metrics = {"what_was_run": note,
               "discard_fraction": discard if not any(windows) else None,
               "runs": [dict(m, label=lab) for (m, _, _), lab in zip(results, label)],
               "compared_with": [{"label": lab, "metrics": str(path)}
                                 for lab, path in compare],
               "dissertation": [{"shields": t_, "q_star": q_, "u_b": u_, "source": s_}
                                for t_, q_, u_, s_ in DISSERTATION],
               "dissertation_C_f": [{"u_tau_over_ws": x_, "C_f": cf, "source": src}
                                    for x_, cf, src in DISSERTATION_CF_POINTS],
               "formulas_at_runs": [
                   {"shields": m["shields"], "mpm": float(meyer_peter_mueller(m["shields"])),
                    "wong_parker": float(wong_parker(m["shields"], critical_shields=0.05)),
                    "engelund_hansen_run_Cf": float(engelund_hansen(
                        m["shields"], m["C_f"]["mean"])) if "C_f" in m else None}
                   for m, _, _ in results if m.get("shields")]}
    (output / "metrics.json").write_text(json.dumps(metrics, indent=2))
    return metrics


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", nargs="+")
    parser.add_argument("--discard", type=float, default=0.5,
                        help="fraction of the simulated time discarded at the start")
    parser.add_argument("--output", default="validation/sediment_channel")
    parser.add_argument("--note", default="", help="what these runs are (goes to metrics)")
    parser.add_argument("--window", action="append", default=None, metavar="START,END",
                        help="averaging window [s], once per run in run order (instead of "
                             "--discard)")
    parser.add_argument("--label", action="append", default=None,
                        help="legend label, once per run in run order (one label, one "
                             "series)")
    parser.add_argument("--compare", action="append", default=[], metavar="LABEL=METRICS",
                        help="draw an earlier metrics.json of this module as a series")
    args = parser.parse_args(argv)
    windows = None if args.window is None else \
        [tuple(float(v) for v in w.split(",")) for w in args.window]
    compare = [tuple(c.rsplit("=", 1)) for c in args.compare]  # labels may hold "="
    metrics = analyse(args.runs, args.output, args.discard, args.note, windows, args.label,
                      compare)
    for m in metrics["runs"]:
        q = m.get("q_star", {})
        print(f"{m['run']}: tau* = {m['shields']}, l = {m['parcel_factor']:g}, "
              f"t = {m['simulated_time']:.4g} s, q* = {q.get('mean', float('nan')):.4g} "
              f"+- {q.get('standard_error', float('nan')):.3g} (std "
              f"{q.get('std', float('nan')):.3g})")


if __name__ == "__main__":
    main()


# ---------------------------------------------------------------------- issue 6 additions
def quadrant_report(probe_csv, output, hole=0.0, reference="time", note=""):
    """Quadrant table (table 4.4) and figure from a
    ``cases.sediment_channel.quadrant.QuadrantProbe`` record (``probe.csv``) into ``output``
    (``quadrant.csv``, ``quadrant.json``,
    ``quadrant.png`` next to the seed's values); returns the rows."""
    a = quadrant.read_probe(probe_csv)
    result = quadrant.quadrant_analysis(a["u"], a["v"], a["flux"], hole, reference,
                                        a["u_plane"], a["v_plane"])
    return quadrant.write_quadrant_table(result, output, note=note)


def sensitivity_report(run_dir, parameter, values, window, output, **options):
    """The chapter-5 sensitivity table and time series (``cases.sediment_channel.sensitivity
    .run_sensitivity``) of one reference run directory, written into ``output``."""
    return run_sensitivity(run_dir, parameter, values, window, output, **options)
