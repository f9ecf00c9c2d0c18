"""Sphere in prescribed harmonic motion: Odar & Hamilton (1964), dissertation section 3.5.2.

Table 3.2 (``reference/tables/oscillating_sphere.csv``, 8 runs). A sphere of d = 63.5 mm moves
as x = A0 cos(w t) in quiescent fluid (A0 is the table's ``A0_mm`` column, see its header).
The slip is known, U = u - v = -v = A0 w sin(w t), so every force is evaluated on the
prescribed motion (no equation of motion is solved):

    drag        F_D = beta(|U|) U            Schiller-Naumann, instantaneous slip
    added mass  F_A = c_m m_f (Du/Dt - dv/dt) = -c_m m_f a,   c_m = 0.5
    history     F_H = explicit + implicit dU^n from ``split`` (with slip_speed = |U^n|), then
                ``commit(dU^n, |U^n|)``; models basset, mei-adrian, window, reduced
                (grainflow.physics.history defaults)
    inertia     m_eff a,  m_eff = S m_f (the moving system, S = 1.07 from the table header)
    total       m_eff a - (F_D + F_A + F_H[mei-adrian])  (force the rod must apply)

Fluid properties: nu_f from the table (``nu_implied_m2_s``); the fluid density is not given.
Every fluid force is proportional to rho_f at fixed nu_f (beta = 3 pi rho_f nu_f d f(Re),
K_B = 1.5 d^2 rho_f sqrt(pi nu_f), m_f = rho_f V), so we normalise all forces by the effective
weight W = S rho_f V g of the moving mass (the dissertation's fig. 3.9 "effective weight") and
the arbitrary REFERENCE_DENSITY cancels. The added-mass amplitude is then 0.5 A0 w^2 / (S g).

Time: dt = T / STEPS_PER_PERIOD, the motion starts at t = 0 from rest (U(0) = 0, no jump);
N_PERIODS periods are computed and the last one is analysed (the history transient from the
start decays like (w t)^-3/2).

Metrics (model against model; the table holds no measured force curves, so this is NOT a
comparison with data): peak |F_H| / peak |F_D| and / peak |F_A| per model against the
Strouhal number; the difference of each history model from the full Mei-Adrian kernel over
the analysed cycle, rms and max, normalised by the peak total hydrodynamic force
max |F_D + F_A + F_H[mei-adrian]|.
"""

import math
import time
from pathlib import Path

import numpy as np

from grainflow.cases.particles_in_fluid.tables import (
    OSCILLATING_HISTORY_MODELS as HISTORY_MODELS, OSCILLATING_PERIODS as N_PERIODS,
    OSCILLATING_STEPS_PER_PERIOD as STEPS_PER_PERIOD, oscillating_forces, oscillating_runs)
from grainflow.validation import write_csv, write_json

REFERENCE_MODEL = "mei-adrian"
QUICK_STEPS_PER_PERIOD = 200
QUICK_N_PERIODS = 3


def _last_cycle(res, steps_per_period):
    sel = slice(len(res["t"]) - steps_per_period - 1, len(res["t"]))
    return sel


def _plot_cycles(path, runs, results, sel_steps, quick):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 4, figsize=(17, 8), sharex=True)
    styles = {"basset": ("tab:red", "-"), "mei-adrian": ("k", "-"),
              "window": ("tab:purple", "--"), "reduced": ("tab:green", "-.")}
    for ax, run in zip(axes.flat, runs):
        res = results[run["run"]]
        sel = _last_cycle(res, sel_steps)
        phase = (res["phase"][sel] - res["phase"][sel][0]) / (2 * math.pi)
        w = res["weight"]
        ax.plot(phase, res["drag"][sel] / w, color="tab:blue", label="drag")
        ax.plot(phase, res["added_mass"][sel] / w, color="tab:orange", label="added mass")
        for name in HISTORY_MODELS:
            c, ls = styles[name]
            ax.plot(phase, res["history"][name][sel] / w, color=c, ls=ls, lw=1.2,
                    label=f"history {name}")
        ax.plot(phase, res["inertia"][sel] / w, color="0.6", ls=":", label="inertia m_eff a")
        total = res["inertia"] - (res["drag"] + res["added_mass"]
                                  + res["history"][REFERENCE_MODEL])
        ax.plot(phase, total[sel] / w, color="tab:brown", lw=2, alpha=0.6,
                label="total (rod force, MA)")
        ax.set_title(f"run {run['run']}: w = {run['omega']} rad/s, A0 = "
                     f"{run['amplitude'] * 1e3:.1f} mm, St = {run['strouhal_table']}",
                     fontsize=9)
        ax.axhline(0, color="0.8", lw=0.5)
        ax.grid(alpha=0.3)
    for ax in axes[1]:
        ax.set_xlabel("w t / 2 pi (last cycle)")
    for ax in axes[:, 0]:
        ax.set_ylabel("F / (S rho_f V g)")
    axes[0, 0].legend(fontsize=7, loc="best")
    fig.suptitle("Odar & Hamilton oscillating sphere, x = A0 cos(w t): model force components "
                 "(model only, no measured curves)" + (" [quick]" if quick else ""))
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _plot_ratios(path, per_run, quick):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2))
    markers = {"basset": "o", "mei-adrian": "s", "window": "^", "reduced": "x"}
    st = [p["strouhal_table"] for p in per_run]
    for name in HISTORY_MODELS:
        axes[0].plot(st, [p["history"][name]["peak_over_peak_drag"] for p in per_run],
                     markers[name], label=name)
        axes[1].plot(st, [p["history"][name]["peak_over_peak_added_mass"] for p in per_run],
                     markers[name], label=name)
    axes[0].set_ylabel("max |F_H| / max |F_D|")
    axes[1].set_ylabel("max |F_H| / max |F_A|")
    for ax in axes:
        ax.set_xlabel("Strouhal number (table)")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    fig.suptitle("Peak history force relative to drag and added mass" +
                 (" [quick]" if quick else ""))
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def run(output_dir, quick=False):
    """Compute the 8 runs, write figures, errors.csv and metrics.json; return the metrics."""
    start = time.perf_counter()
    output_dir = Path(output_dir)
    output_dir.mkdir(parents=True, exist_ok=True)
    steps = QUICK_STEPS_PER_PERIOD if quick else STEPS_PER_PERIOD
    periods = QUICK_N_PERIODS if quick else N_PERIODS
    runs = oscillating_runs()
    results, per_run, rows = {}, [], []
    for r in runs:
        res = oscillating_forces(r, steps, periods)
        results[r["run"]] = res
        sel = _last_cycle(res, steps)
        w = res["weight"]
        peak_drag = float(np.max(np.abs(res["drag"][sel])))
        peak_added = float(np.max(np.abs(res["added_mass"][sel])))
        ref = res["history"][REFERENCE_MODEL][sel]
        hydro = res["drag"][sel] + res["added_mass"][sel] + ref
        peak_total = float(np.max(np.abs(hydro)))
        v_max = r["amplitude"] * r["omega"]
        info = {"run": r["run"], "omega_rad_s": r["omega"], "A0_m": r["amplitude"],
                "strouhal_table": r["strouhal_table"],
                "strouhal_computed": r["diameter"] / (math.sqrt(2.0) * r["amplitude"]),
                "re_max_table": r["re_max_table"],
                "re_max_computed": v_max * r["diameter"] / r["nu"],
                "dt_s": res["dt"], "periods": periods,
                "peak_drag_over_W": peak_drag / w, "peak_added_mass_over_W": peak_added / w,
                "peak_total_hydro_over_W": peak_total / w, "history": {}}
        for name in HISTORY_MODELS:
            h = res["history"][name][sel]
            diff = h - ref
            peak_h = float(np.max(np.abs(h)))
            entry = {"peak_over_W": peak_h / w,
                     "peak_over_peak_drag": peak_h / peak_drag,
                     "peak_over_peak_added_mass": peak_h / peak_added,
                     "rms_diff_vs_mei_adrian_over_peak_total":
                         float(np.sqrt(np.mean(diff**2)) / peak_total),
                     "max_diff_vs_mei_adrian_over_peak_total":
                         float(np.max(np.abs(diff)) / peak_total)}
            info["history"][name] = entry
            rows.append({"run": r["run"], "strouhal": r["strouhal_table"],
                         "history_model": name,
                         "peak_history_over_W": round(entry["peak_over_W"], 6),
                         "peak_history_over_peak_drag": round(entry["peak_over_peak_drag"], 6),
                         "peak_history_over_peak_added_mass":
                             round(entry["peak_over_peak_added_mass"], 6),
                         "rms_diff_vs_mei_adrian_over_peak_total":
                             round(entry["rms_diff_vs_mei_adrian_over_peak_total"], 6),
                         "max_diff_vs_mei_adrian_over_peak_total":
                             round(entry["max_diff_vs_mei_adrian_over_peak_total"], 6)})
        per_run.append(info)
    _plot_cycles(output_dir / "oscillating_sphere_forces.png", runs, results, steps, quick)
    _plot_ratios(output_dir / "oscillating_sphere_history_ratio.png", per_run, quick)
    write_csv(output_dir / "errors.csv", list(rows[0].keys()), rows)
    red_rms = [p["history"]["reduced"]["rms_diff_vs_mei_adrian_over_peak_total"]
               for p in per_run]
    red_max = [p["history"]["reduced"]["max_diff_vs_mei_adrian_over_peak_total"]
               for p in per_run]
    summary = {
        "comparison": "model vs model (reduced vs full Mei-Adrian), no measured forces",
        "reduced_vs_mei_adrian_rms_over_peak_total_max_over_runs": max(red_rms),
        "reduced_vs_mei_adrian_max_over_peak_total_max_over_runs": max(red_max),
        "peak_history_over_peak_drag_mei_adrian_range": [
            min(p["history"]["mei-adrian"]["peak_over_peak_drag"] for p in per_run),
            max(p["history"]["mei-adrian"]["peak_over_peak_drag"] for p in per_run)],
        "runtime_s": round(time.perf_counter() - start, 2),
        "quick": bool(quick),
    }
    metrics = {"case": "oscillating-sphere (Odar & Hamilton 1964, Table 3.2)",
               "normalisation": "forces / (S rho_f V g), S from the table header",
               "steps_per_period": steps, "periods": periods,
               "runs": per_run, "summary": summary}
    write_json(output_dir / "metrics.json", metrics)
    return metrics
