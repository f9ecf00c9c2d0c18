"""Impact theory validation: the cases of tests/verification/test_impact_theory.py over finer
sweeps, with figures (PNG) and metrics.json in this folder.

    NUMBA_NUM_THREADS=1 python validation/impact-theory/impact_theory.py [--quick]

The engine is driven and the references are computed by the functions of the test module
(one definition of each case and each reference); this script only sweeps, measures and
plots. README.md quotes the numbers of metrics.json.
"""

import argparse
import json
import math
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parents[1] / "tests" / "verification"))

import test_impact_theory as cases  # noqa: E402


def _figure(shape, size):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=size, layout="constrained")
    FigureCanvasAgg(fig)
    return fig, fig.subplots(*shape, squeeze=False)


def normal_impacts(quick):
    """Hertz elastic and damped force-time curves (wall, pair), the dt study."""
    out = {"elastic": {}, "damped_e0.5": {}, "dt_study": {}}
    curves = {}
    for label, run in (("wall", cases.wall_impact), ("pair", cases.pair_impact)):
        record = run()
        out["elastic"][label] = {k: float(v) for k, v in cases.hertz_errors(record).items()}
        curves[label, 1.0] = record
        record = run(speed=0.5, steps=1000, e=0.5)
        out["damped_e0.5"][label] = {k: float(v) for k, v in
                                     cases.restitution_errors(record, 0.5, "hertz").items()}
        curves[label, 0.5] = record
    steps = [125, 250, 500, 1000, 2000] if not quick else [250, 500]
    errs = [cases.hertz_errors(cases.wall_impact(steps=s)) for s in steps]
    out["dt_study"] = {"steps_per_contact": steps,
                       "force_curve": [float(e["force_curve"]) for e in errs],
                       "contact_time": [float(e["contact_time"]) for e in errs],
                       "peak_force": [float(e["peak_force"]) for e in errs]}

    fig, axes = _figure((1, 3), (16, 4.8))
    for (label, e), record in curves.items():
        ode = cases.hertz_ode(record["m_eff"], record["r_eff"], record["e_star"],
                              record["speed"], e)
        tau = record["t"] - record["t_touch"]
        t_fine = np.linspace(0.0, ode["duration"], 600)
        f_ref = ode["force"](t_fine)
        ax = axes[0, 0 if e == 1.0 else 1]
        stride = max(1, len(tau) // 60)
        ax.plot(t_fine * 1e6, f_ref, "k-", lw=1.0 if label == "wall" else 0.6,
                label=f"Hertz ODE, {label}")
        ax.plot(tau[::stride] * 1e6, record["force"][::stride], "o" if label == "wall" else "x",
                ms=4, mfc="none", label=f"grainflow, {label}")
    axes[0, 0].set_title("elastic Hertz impact at 1 m/s (dt = t_c/2000)")
    axes[0, 1].set_title("Hertz-Tsuji, e = 0.5, 0.5 m/s (dt = t_c/1000)")
    for ax in axes[0, :2]:
        ax.set_xlabel("time from first touch [us]")
        ax.set_ylabel("normal force [N]")
        ax.legend(fontsize="small")
        ax.grid(alpha=0.3)
    ax = axes[0, 2]
    for key, marker in (("force_curve", "o-"), ("contact_time", "s-"), ("peak_force", "^-")):
        ax.loglog(steps, np.abs(out["dt_study"][key]), marker, label=key.replace("_", " "))
    ref = np.array(steps, float)
    ax.loglog(ref, out["dt_study"]["force_curve"][0] * (ref[0] / ref) ** 2, "k:",
              label="slope -2")
    ax.set_xlabel("steps per contact time")
    ax.set_ylabel("relative error")
    ax.set_title("sphere on a rigid wall: error against dt")
    ax.legend(fontsize="small")
    ax.grid(alpha=0.3, which="both")
    fig.savefig(HERE / "hertz_normal_impact.png", dpi=110)
    return out


def restitution(quick):
    values = [0.1, 0.3, 0.5, 0.7, 0.9, 1.0] if quick else list(np.round(
        np.linspace(0.1, 1.0, 19), 3))
    out = {}
    fig, axes = _figure((1, 2), (12, 4.6))
    for normal in ("linear", "hertz"):
        for clip in (False, True):
            key = f"{normal}{'_clipped' if clip else ''}"
            rows = []
            for e in values:
                if clip and e >= 1.0:
                    continue
                row = {"e": float(e)}
                for label, run in (("wall", cases.wall_impact), ("pair", cases.pair_impact)):
                    record = run(speed=0.5, steps=1000, e=e, normal=normal, clip=clip)
                    row[f"{label}_restitution"] = float(record["restitution"])
                    if not clip:
                        err = cases.restitution_errors(record, e, normal)
                        row[f"{label}_contact_time_error"] = float(err["contact_time"])
                        row[f"{label}_force_curve_error"] = float(err["force_curve"])
                rows.append(row)
            out[key] = rows
            rel = [abs(r["wall_restitution"] / r["e"] - 1.0) for r in rows]
            out[key + "_max_rel_error"] = max(rel)
            ax = axes[0, 0]
            ax.plot([r["e"] for r in rows], [r["wall_restitution"] for r in rows],
                    "o" if not clip else "x", mfc="none", label=key.replace("_", ", "))
            axes[0, 1].semilogy([r["e"] for r in rows], np.maximum(rel, 1e-16),
                                "o-" if not clip else "x--", mfc="none",
                                label=key.replace("_", ", "))
    axes[0, 0].plot([0, 1], [0, 1], "k-", lw=0.8, label="requested e")
    axes[0, 0].set_xlabel("requested restitution e")
    axes[0, 0].set_ylabel("measured restitution (sphere on rigid wall)")
    axes[0, 1].set_xlabel("requested restitution e")
    axes[0, 1].set_ylabel("|measured/e - 1|")
    for ax in axes[0]:
        ax.legend(fontsize="small")
        ax.grid(alpha=0.3, which="both")
    fig.suptitle("restitution at dt = t_c/1000, 0.5 m/s (wall and glass-steel pair agree "
                 "to two digits)")
    fig.savefig(HERE / "restitution.png", dpi=110)
    return out


def oblique(quick):
    """Gross sliding against rigid-body impulse theory over the impact angle (clipped normal
    force, e = 0.5 and 1, f = 0.1)."""
    angles = [40.0, 60.0, 80.0] if quick else list(np.arange(30.0, 86.0, 5.0))
    f = 0.1
    out = {}
    fig, axes = _figure((1, 3), (16, 4.6))
    for normal, tangential in (("linear", "A-limited"), ("hertz", "B"), ("linear", "D"),
                               ("hertz", "mindlin-incremental")):
        for e in (0.5, 1.0):
            key = f"{normal}+{tangential}, e = {e:g}"
            rows = []
            for theta in angles:
                if math.tan(math.radians(theta)) <= 3.5 * f * (1.0 + e):
                    continue
                o = cases.oblique_impact(theta, normal, tangential, e=e, friction=f)
                rigid = cases.rigid_body_sliding(o["vn"], o["vt"], e, f)
                rows.append({"theta_deg": float(theta), "e_measured": float(o["e"]),
                             "impulse_ratio_minus_1": float(o["impulse_t"]
                                                            / (f * o["impulse_n"]) - 1.0),
                             "vx_over_vt": float(o["vx"] / o["vt"]),
                             "vx_rigid_over_vt": float(rigid["vx"] / o["vt"]),
                             "spin_rel_error": float(o["wz"] / rigid["wz"] - 1.0),
                             "angle_deg": float(o["angle_deg"]),
                             "angle_rigid_deg": float(rigid["angle_deg"])})
            out[key] = rows
            th = [r["theta_deg"] for r in rows]
            axes[0, 0].plot(th, [r["vx_over_vt"] for r in rows], "o", mfc="none", label=key)
            axes[0, 1].plot(th, [r["angle_deg"] for r in rows], "o", mfc="none", label=key)
            axes[0, 2].semilogy(th, [max(abs(r["impulse_ratio_minus_1"]), 1e-17) for r in rows],
                                "o-", mfc="none", label=key)
            if tangential == "A-limited":
                axes[0, 0].plot(th, [r["vx_rigid_over_vt"] for r in rows], "k-", lw=0.8)
                axes[0, 1].plot(th, [r["angle_rigid_deg"] for r in rows], "k-", lw=0.8)
    axes[0, 0].set_ylabel("tangential restitution v_x'/V_t (lines: rigid body)")
    axes[0, 1].set_ylabel("rebound angle [deg] (lines: rigid body)")
    axes[0, 2].set_ylabel("|J_t / (f J_n) - 1| (clipped normal force)")
    for ax in axes[0]:
        ax.set_xlabel("impact angle from the normal [deg]")
        ax.grid(alpha=0.3, which="both")
    axes[0, 0].legend(fontsize="small")
    fig.suptitle("gross sliding, glass sphere on a rigid wall, 1 m/s, f = 0.1")
    fig.savefig(HERE / "gross_sliding.png", dpi=110)
    for key, rows in out.items():
        out[key] = {"rows": rows,
                    "max_abs_impulse_ratio_minus_1": max(abs(r["impulse_ratio_minus_1"])
                                                         for r in rows),
                    "max_abs_spin_rel_error": max(abs(r["spin_rel_error"]) for r in rows)}
    return out


def stiffness_ratios(quick):
    ratios = [0.1, 2.0 / 7.0, 1.0, 2.0] if quick else list(np.geomspace(0.05, 3.0, 25)) + \
        [2.0 / 7.0]
    ratios = sorted(ratios)
    out = {"ratios": [float(r) for r in ratios], "theory": [], "wall": [], "pair": []}
    for r in ratios:
        out["theory"].append(cases.stuck_oscillator_ratio(r))
        for impact in ("wall", "pair"):
            out[impact].append(float(cases.stuck_impact(r, impact, speed=0.002, steps=4000)))
    out["max_abs_error"] = {impact: float(np.max(np.abs(np.array(out[impact])
                                                         - np.array(out["theory"]))))
                            for impact in ("wall", "pair")}
    fig, axes = _figure((1, 1), (7, 4.6))
    ax = axes[0, 0]
    fine = np.geomspace(0.05, 3.0, 400)
    ax.semilogx(fine, [cases.stuck_oscillator_ratio(r) for r in fine], "k-", lw=1,
                label="cos(pi sqrt(3.5 k_t/k_n))")
    ax.semilogx(ratios, out["wall"], "o", mfc="none", label="grainflow, sphere-wall")
    ax.semilogx(ratios, out["pair"], "x", label="grainflow, glass-steel pair")
    ax.set_xlabel("k_t / k_n")
    ax.set_ylabel("contact-point rebound v_t'/v_t")
    ax.set_title("stuck elastic impact (linear law, A-limited, f = 1e3, zeta_t = 0)")
    ax.legend(fontsize="small")
    ax.grid(alpha=0.3, which="both")
    fig.savefig(HERE / "stiffness_ratio.png", dpi=110)
    return out


def stick_regime(quick):
    """Maw, Barber & Fawcett's chart: psi2 against psi1 for the incremental Mindlin law (and
    models B and D for comparison) against the law's contact ODE and the two limits."""
    psis = [0.05, 0.5, 1.0, 2.0, 4.0, 8.0] if quick else list(np.round(np.concatenate(
        [np.geomspace(0.02, 0.5, 6), np.arange(0.75, 10.01, 0.25)]), 4))
    chi = cases.mbf_chi()
    _, no_slip = cases.mindlin_ode_rebound(1.0, friction=math.inf)
    _, no_slip_rigid_lever = cases.mindlin_ode_rebound(1.0, friction=math.inf,
                                                       deformed_lever=False)
    out = {"psi1": [float(p) for p in psis], "chi": chi, "four_kappa": 7.0 * chi,
           "no_slip_ratio": no_slip, "no_slip_ratio_lever_R": no_slip_rigid_lever,
           "ode": [], "mindlin-incremental": [], "B": [], "D": []}
    for psi in psis:
        out["ode"].append(float(cases.mindlin_ode_rebound(psi)[0]))
        out["mindlin-incremental"].append(float(cases.mbf_engine_rebound(psi, steps=4000)[0]))
        for name in ("B", "D"):
            out[name].append(float(cases.mbf_engine_rebound(psi, steps=4000, tangential=name)[0]))
    diff = np.abs(np.array(out["mindlin-incremental"]) - np.array(out["ode"]))
    psi_arr = np.array(psis)
    out["max_abs_error_vs_ode"] = {"stick (psi1 <= 1)": float(diff[psi_arr <= 1.0].max()),
                                   "psi1 > 1": float(diff[psi_arr > 1.0].max())}
    fig, axes = _figure((1, 2), (13, 4.8))
    ax = axes[0, 0]
    fine = np.linspace(0.0, 10.0, 200)
    ax.plot(fine, no_slip * fine, "k:", lw=1, label=f"no slip: psi2 = {no_slip:.4f} psi1")
    ax.plot(fine, fine - 7.0 * chi, "k--", lw=1, label="gross sliding: psi2 = psi1 - 4 kappa")
    ax.plot(psis, out["ode"], "k-", lw=1.2, label="contact ODE of the law (independent)")
    ax.plot(psis, out["mindlin-incremental"], "o", mfc="none", label="mindlin-incremental")
    ax.plot(psis, out["B"], "x", label="B (total-form Mindlin spring)")
    ax.plot(psis, out["D"], "+", label="D")
    ax.set_ylim(-2.0, 4.5)
    ax.set_xlabel("psi1 = chi u / (f V_n), incidence")
    ax.set_ylabel("psi2 = chi u' / (f V_n), rebound")
    ax.set_title(f"contact-point rebound, Hertz, e = 1, f = {cases.MBF_FRICTION}, "
                 f"nu = {cases.GLASS.poisson_ratio}")
    ax.legend(fontsize="small")
    ax.grid(alpha=0.3)
    ax = axes[0, 1]
    ax.semilogy(psis, np.maximum(diff, 1e-16), "o-", mfc="none")
    ax.set_xlabel("psi1")
    ax.set_ylabel("|psi2 engine - psi2 ODE|")
    ax.set_title("mindlin-incremental against its contact ODE (dt = t_c/4000)")
    ax.grid(alpha=0.3, which="both")
    fig.savefig(HERE / "stick_regime.png", dpi=110)
    return out


def no_spurious_force():
    n = np.asarray(cases.TILTED) / np.linalg.norm(cases.TILTED)
    out = {}
    for normal in ("linear", "hertz"):
        for tangential in cases.TANGENTIAL_MODELS:
            worst, _ = cases.resting_sphere(normal, tangential, cases.TILTED, (0.0, 0.0, 0.0),
                                            300.0 * n)
            out[f"{normal}+{tangential}"] = {"spin_about_normal_max_Ft_over_mg": worst}
    return out


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true")
    args = parser.parse_args(argv)
    start = time.perf_counter()
    metrics = {"case": "impact-theory", "quick": bool(args.quick)}
    metrics["normal_impact"] = normal_impacts(args.quick)
    metrics["restitution"] = restitution(args.quick)
    metrics["gross_sliding"] = oblique(args.quick)
    metrics["stiffness_ratio"] = stiffness_ratios(args.quick)
    metrics["no_spurious_force"] = no_spurious_force()
    metrics["stick_regime"] = stick_regime(args.quick)
    metrics["runtime_s"] = time.perf_counter() - start
    (HERE / "metrics.json").write_text(json.dumps(metrics, indent=1) + "\n")
    print(f"wrote {HERE / 'metrics.json'} in {metrics['runtime_s']:.0f} s")


if __name__ == "__main__":
    main()
