"""Spheres settling from rest: Moorman (1955), Mordant & Pinton (2000), ten Cate et al. (2002).

Dissertation section 3.5.1, Table 3.1 (``reference/tables/settling_spheres.csv``, 13 runs).
Each sphere starts at rest in quiescent fluid and settles under gravity (g = 9.81 m/s^2,
downward); ``grainflow.coupling.point_particles.ParticleInFluid`` integrates its equation of
motion (models.md 1) for the force sets

    drag              submerged weight + Schiller-Naumann drag
    drag+added-mass   + added mass (c_m = 0.5, implicit) + fluid stress (zero here)
    basset, mei-adrian, window, reduced-shrink, reduced-literal, reduced-dissertation,
    reduced-fit       "all forces": + the history force of that model (models.md 2);
                      reduced-shrink/-literal: the default sampling "integral" (kernel
                      integrated over each step, first order in dt); reduced-dissertation =
                      shrink with the dissertation's literal sampling (eq. 3.17/3.26, order
                      0.5 in dt); reduced-fit = that with its fitted g (eq. 3.28a)

Quantities:

* v / v_t against t / tau_d, tau_d = d^2 / nu_f (dissertation eq. 3.14, the table's column;
  recomputed from d and nu_f, printed value kept for comparison). v_t is the root of
  beta(v_t) v_t = (m_p - m_f) g with Schiller-Naumann (the steady state of every force set).
* Terminal Reynolds number v_t d / nu_f against the table's Re_term.
* ten Cate E1-E4: simulated speed against the measured curves
  (``reference/experiments/tencate2002_E*_velocity_vs_time.csv``; E4 is not in Table 3.1, its
  set-up is parsed from that file's header, like u_inf of every E case). The sphere settles
  towards the tank bottom; we compare only up to ``t_cut`` = the time of the measured speed
  maximum or the time the gap to the bottom reaches CUT_GAP = 2 diameters (from the
  ``tencate2002_E*_gap_vs_time.csv`` files), whichever is first; after it the bottom
  decelerates the sphere. The rms error over the measured points with t <= t_cut is
  normalised by ten Cate's terminal velocity u_inf (from the header); ``rms_shape`` compares
  v_sim / v_t with v_meas / max(v_meas) (the approach only, without the terminal-speed
  mismatch: the 100 mm tank's side walls keep the measured plateau below u_inf).
* Reduced-order model against the full Mei-Adrian kernel: max_t |v_reduced - v_MA| / v_t
  (and against the window model, its construction target in models.md 2.4).
* Particle Stokes number St = rho_p d v_t / (18 mu_f) (the dissertation's definition).

Time step: dt = tau_e / DT_PER_TAU with tau_e = (m_p + c_m m_f) / beta(v_t) the particle
response time at terminal speed (the dissertation used dt < 0.01 of the particle time scale;
the particles-in-fluid driver's default step, ``ParticleInFluid.default_time_step``);
a half- and quarter-step rerun of two cases measures the time-step error (DT_CHECK_SETS).
"""

import math
import time
from pathlib import Path

import numpy as np

from grainflow.cases.particles_in_fluid.tables import (
    ADDED_MASS, GRAVITY, SETTLING_TABLE, SETTLING_DT_PER_TAU as DT_PER_TAU,
    SETTLING_END_TAU as END_TAU, SETTLING_END_TAU_D as END_TAU_D, TENCATE_VELOCITY as TENCATE,
    settling_cases)
from grainflow.coupling.point_particles import ParticleInFluid
from grainflow.validation import experiment_file, read_reference_csv, write_csv, write_json

GAP = "tencate2002_{}_gap_vs_time.csv"

#: (label, forces, history model, history options)
FORCE_SETS = (
    ("drag", "drag", None, {}),
    ("drag+added-mass", "drag+added-mass", None, {}),
    ("basset", "all", "basset", {}),
    ("mei-adrian", "all", "mei-adrian", {}),
    ("window", "all", "window", {}),
    ("reduced-shrink", "all", "reduced", {"variant": "shrink"}),
    ("reduced-literal", "all", "reduced", {"variant": "literal"}),
    # the dissertation's literal sampling (eq. 3.17, g of eq. 3.26, N_h = int(t_h/dt))
    ("reduced-dissertation", "all", "reduced", {"variant": "shrink",
                                                "sampling": "dissertation"}),
    # the dissertation's own configuration: that with the power-law fit of g (eq. 3.28a)
    ("reduced-fit", "all", "reduced", {"variant": "shrink", "sampling": "dissertation",
                                       "decay": "fit"}),
)
REDUCED = ("reduced-shrink", "reduced-literal", "reduced-dissertation", "reduced-fit")
#: force sets of the time-step check (dt -> dt/2 -> dt/4)
DT_CHECK_SETS = ("drag+added-mass", "mei-adrian", "reduced-shrink", "reduced-dissertation")

QUICK_DT_PER_TAU = 25
#: simulated time: max(END_TAU response times, END_TAU_D diffusion times, ten Cate's t_cut)
QUICK_END_TAU = 10.0

#: ten Cate comparison ends at the measured speed maximum or when the gap between sphere and
#: tank bottom falls to CUT_GAP diameters, whichever comes first
CUT_GAP = 2.0


def load_tencate(name):
    """Measured (t [s], speed [m/s] downward positive), the cut time and the gap there."""
    _, rows = read_reference_csv(experiment_file(TENCATE.format(name)))
    t = np.array([r["t_s"] for r in rows])
    speed = -np.array([r["u_z_m_per_s"] for r in rows])
    order = np.argsort(t)
    t, speed = t[order], speed[order]
    _, gap_rows = read_reference_csv(experiment_file(GAP.format(name)))
    gt = np.array([r["t_s"] for r in gap_rows])
    gh = np.array([r["h_over_D"] for r in gap_rows])
    order = np.argsort(gt)
    gt, gh = gt[order], gh[order]
    t_cut = float(t[np.argmax(speed)])
    if gh.min() < CUT_GAP:
        # first time the (falling) gap reaches CUT_GAP diameters
        k = int(np.nonzero(gh < CUT_GAP)[0][0])
        t_gap = float(np.interp(CUT_GAP, [gh[k], gh[k - 1]], [gt[k], gt[k - 1]])) if k else gt[0]
        t_cut = min(t_cut, t_gap)
    gap_at_cut = float(np.interp(t_cut, gt, gh))
    return t, speed, t_cut, gap_at_cut


def simulate(case, forces, history, options, dt, end_time):
    p = ParticleInFluid(case["diameter"], case["particle_density"], case["fluid_density"],
                        case["dynamic_viscosity"], gravity=(0.0, 0.0, -GRAVITY),
                        forces=forces, history_model=history, history_options=dict(options),
                        added_mass_coefficient=ADDED_MASS)
    out = p.run(end_time, dt)
    return out["t"], -out["velocity"][:, 0, 2]


def _t_reach(t, v, vt, level=0.99):
    above = np.nonzero(v >= level * vt)[0]
    return float(t[above[0]]) if above.size else float("nan")


def _plot_group(path, group, cases, curves, quick):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    n = len(cases)
    cols = min(4, n)
    rows = int(math.ceil(n / cols))
    fig = Figure(figsize=(4.2 * cols, 3.4 * rows), layout="constrained")
    FigureCanvasAgg(fig)
    axes = np.atleast_1d(fig.subplots(rows, cols, squeeze=False)).ravel()
    for ax, case in zip(axes, cases):
        for label, (t, v) in curves[case["label"]].items():
            ax.plot(t / case["tau_d"], v / case["v_terminal"], _STYLES[label][1],
                    color=_STYLES[label][0], lw=1.3, label=label)
        if "measured" in case:
            t, s, t_cut, _ = case["measured"]
            ax.plot(t / case["tau_d"], s / case["v_terminal"], "ko", mfc="none", ms=4,
                    label="ten Cate 2002")
            ax.axvline(t_cut / case["tau_d"], color="0.6", lw=0.8)
        ax.set_title(f"{case['label']}: Re_t = {case['re_terminal']:.3g} "
                     f"(table {case['re_table']:g}), St = {case['stokes_number']:.3g}",
                     fontsize="small")
        ax.set_xlabel("t / tau_d  (tau_d = d^2/nu)")
        ax.set_ylabel("v / v_t")
        ax.set_ylim(0, 1.1)
        ax.grid(True, alpha=0.3)
    for ax in axes[n:]:
        ax.set_visible(False)
    axes[0].legend(fontsize="x-small", loc="lower right")
    fig.suptitle(f"Settling spheres from rest, {group}" + (" (quick)" if quick else ""))
    fig.savefig(path, dpi=100)


def _plot_tencate(path, cases, curves, quick):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(16, 4.2), layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(1, len(cases))
    for ax, case in zip(np.atleast_1d(axes), cases):
        t, s, t_cut, gap = case["measured"]
        for label, (ts, v) in curves[case["label"]].items():
            sel = ts <= 1.05 * t.max()
            ax.plot(ts[sel], v[sel], _STYLES[label][1], color=_STYLES[label][0], lw=1.3,
                    label=label)
        ax.plot(t, s, "ko", mfc="none", ms=4, label="ten Cate et al. 2002")
        ax.axvline(t_cut, color="0.6", lw=0.8)
        ax.axhline(case["u_inf_measured"], color="0.6", ls=":", lw=0.8)
        ax.set_title(f"{case['run']}: Re = {case['re_table']:g}; cut t = {t_cut:.2f} s "
                     f"(gap {gap:.1f} D)", fontsize="small")
        ax.set_xlabel("t [s]")
        ax.set_ylabel("settling speed [m/s]")
        ax.grid(True, alpha=0.3)
    np.atleast_1d(axes)[0].legend(fontsize="x-small", loc="lower right")
    fig.suptitle("ten Cate et al. (2002) settling sphere, d = 15 mm: measured (circles) against "
                 f"simulation; grey line: end of the comparison (measured speed maximum or gap "
                 f"{CUT_GAP:g} D), dotted: u_inf"
                 + (" (quick)" if quick else ""))
    fig.savefig(path, dpi=100)


_STYLES = {"drag": ("tab:blue", ":"), "drag+added-mass": ("tab:orange", "--"),
           "basset": ("tab:green", "-"), "mei-adrian": ("k", "-"), "window": ("tab:purple", "-."),
           "reduced-shrink": ("tab:red", "-"), "reduced-literal": ("tab:pink", "--"),
           "reduced-dissertation": ("tab:brown", "-."), "reduced-fit": ("tab:olive", ":")}


def _clean(value):
    """NaN -> None, so that metrics.json is strict JSON."""
    if isinstance(value, dict):
        return {k: _clean(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_clean(v) for v in value]
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def run(output_dir, quick=False):
    """Simulate every case and force set, compare, write figures, errors.csv, metrics.json."""
    start = time.perf_counter()
    output_dir = Path(output_dir)
    output_dir.mkdir(parents=True, exist_ok=True)
    cases = settling_cases()
    per_tau = QUICK_DT_PER_TAU if quick else DT_PER_TAU
    end_tau = QUICK_END_TAU if quick else END_TAU
    curves, rows, per_case = {}, [], {}
    for case in cases:
        if case["source"] == "tenCate":
            case["measured"] = load_tencate(case["run"])
        dt = case["tau_e"] / per_tau
        end = max(end_tau * case["tau_e"], END_TAU_D * case["tau_d"],
                  case["measured"][0].max() if "measured" in case else 0.0)
        curves[case["label"]] = {}
        info = {"dt_s": dt, "end_time_s": end, "tau_e_s": case["tau_e"],
                "tau_d_s": case["tau_d"], "tau_d_printed_s": case["tau_d_printed"],
                "v_terminal_m_s": case["v_terminal"], "re_terminal": case["re_terminal"],
                "re_table": case["re_table"], "in_table_3_1": case["in_table"],
                "stokes_number": case["stokes_number"],
                "re_rel_diff_percent": 100 * (case["re_terminal"] / case["re_table"] - 1)}
        for label, forces, history, options in FORCE_SETS:
            t, v = simulate(case, forces, history, options, dt, end)
            curves[case["label"]][label] = (t, v)
        full_t, full_v = curves[case["label"]]["mei-adrian"]
        window_v = curves[case["label"]]["window"][1]
        for label, _, _, _ in FORCE_SETS:
            t, v = curves[case["label"]][label]
            row = {"case": case["label"], "force_set": label,
                   "re_terminal_sim": round(case["re_terminal"], 4),
                   "re_table": case["re_table"],
                   "v_end_over_v_t": float(v[-1] / case["v_terminal"]),
                   "t99_over_tau_d": _t_reach(t, v, case["v_terminal"]) / case["tau_d"],
                   "max_dev_vs_mei_adrian": float(np.max(np.abs(v - full_v))
                                                  / case["v_terminal"]),
                   "max_dev_vs_window": float(np.max(np.abs(v - window_v)) / case["v_terminal"]),
                   "rms_vs_measured_over_u_inf": "", "rms_shape": "",
                   "t_cut_s": ""}
            if "measured" in case:
                tm, sm, t_cut, _ = case["measured"]
                sel = tm <= t_cut
                err = np.interp(tm[sel], t, v) - sm[sel]
                row["rms_vs_measured_over_u_inf"] = float(np.sqrt(np.mean(err**2))
                                                          / case["u_inf_measured"])
                row["t_cut_s"] = t_cut
                # shape only: each curve over its own plateau (sim: v_t, measured: its maximum)
                shape = (np.interp(tm[sel], t, v) / case["v_terminal"]
                         - sm[sel] / sm[sel].max())
                row["rms_shape"] = float(np.sqrt(np.mean(shape**2)))
            rows.append(row)
        if "measured" in case:
            tm, sm, t_cut, gap = case["measured"]
            info.update({"u_inf_measured_m_s": case["u_inf_measured"], "t_cut_s": t_cut,
                         "gap_over_d_at_cut": gap, "measured_max_speed_m_s": float(sm.max()),
                         "points_compared": int(np.sum(tm <= t_cut))})
        per_case[case["label"]] = info
    fields = ["case", "force_set", "re_terminal_sim", "re_table", "v_end_over_v_t",
              "t99_over_tau_d", "max_dev_vs_mei_adrian", "max_dev_vs_window",
              "rms_vs_measured_over_u_inf",
              "rms_shape", "t_cut_s"]
    write_csv(output_dir / "errors.csv", fields, rows)

    # time-step check: the same runs at half (and quarter) the step
    dt_check = {}
    check_cases = ([c for c in cases if c["run"] in ("E1", "19")] if not quick else [])
    for case in check_cases:
        entry = {}
        for label, forces, history, options in FORCE_SETS:
            if label not in DT_CHECK_SETS:
                continue
            t0, v0 = curves[case["label"]][label]
            end = t0[-1]
            dt = case["tau_e"] / per_tau
            _, v1 = simulate(case, forces, history, options, dt / 2, end)
            _, v2 = simulate(case, forces, history, options, dt / 4, end)
            e01 = np.max(np.abs(v1[::2] - v0)) / case["v_terminal"]
            e12 = np.max(np.abs(v2[::2] - v1)) / case["v_terminal"]
            entry[label] = {"max_change_dt_to_half": float(e01),
                            "max_change_half_to_quarter": float(e12),
                            "observed_order": float(math.log2(e01 / e12)) if e12 > 0 else None}
        dt_check[case["label"]] = entry

    groups = {}
    for case in cases:
        groups.setdefault(case["source"], []).append(case)
    for group, members in groups.items():
        _plot_group(output_dir / f"settling_sphere_{group.lower()}.png", group, members, curves,
                    quick)
    _plot_tencate(output_dir / "tencate.png", groups["tenCate"], curves, quick)

    def _get(case, label, key):
        for row in rows:
            if row["case"] == case and row["force_set"] == label:
                return row[key]

    summary = {}
    for case in cases:
        entry = {"Re_sim/table": f"{case['re_terminal']:.3g}/{case['re_table']:g}",
                 "St": round(case["stokes_number"], 3)}
        for label in REDUCED:
            entry[f"{label}_maxdev"] = round(_get(case["label"], label, "max_dev_vs_mei_adrian"),
                                             4)
        if "measured" in case:
            entry["rms/u_inf"] = {label: round(_get(case["label"], label,
                                                    "rms_vs_measured_over_u_inf"), 4)
                                  for label, _, _, _ in FORCE_SETS}
            entry["rms_shape"] = {label: round(_get(case["label"], label, "rms_shape"), 4)
                                  for label, _, _, _ in FORCE_SETS}
        summary[case["label"]] = entry
    metrics = {
        "case": "settling-sphere",
        "quick": bool(quick),
        "table_file": f"grainflow/data/tables/{SETTLING_TABLE}",
        "gravity_m_s2": GRAVITY,
        "added_mass_coefficient": ADDED_MASS,
        "dt_per_tau_e": per_tau,
        "time_scale": "tau_d = d^2/nu_f (dissertation eq. 3.14, Table 3.1)",
        "tencate_cut": f"measured points up to the measured speed maximum or a gap of "
                       f"{CUT_GAP:g} D, whichever is first; rms / u_inf (ten Cate's terminal "
                       f"velocity); rms_shape: v_sim/v_t - v_meas/max(v_meas)",
        "force_sets": {label: {"forces": f, "history_model": h, "history_options": o}
                       for label, f, h, o in FORCE_SETS},
        "cases": per_case,
        "errors": rows,
        "dt_check": dt_check,
        "runtime_s": round(time.perf_counter() - start, 1),
        "summary": summary,
    }
    metrics["summary"]["runtime_s"] = metrics["runtime_s"]
    write_json(output_dir / "metrics.json", _clean(metrics))
    return metrics
