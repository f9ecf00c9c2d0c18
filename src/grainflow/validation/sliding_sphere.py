"""Sphere sliding on a rough floor until it rolls: MFiX verification test DEM04.

A sphere (radius a) rests on a floor under gravity g with a tangential speed u0 and no spin.
Coulomb friction f decelerates it and spins it up (models.md 4.2)::

    v(t) = u0 - f g t,    omega(t) a = (5/2) f g t        until  t* = 2 u0 / (7 f g),
    then rolling without slip at v = omega a = (5/7) u0.

So ``f g t* / u0 = 2/7`` for every f. For every tangential model (linear normal law) and every
friction coefficient of the MFiX file we measure:

* the end of slip ``t*``: the first time the contact-point slip ``s = v - omega a`` falls
  to ``SLIP_THRESHOLD * u0`` (linear interpolation between steps). During sliding s falls
  linearly at (7/2) f g, so this reads t* early by SLIP_THRESHOLD * t* (0.1 %). Only the first
  crossing counts: after sticking, an elastic tangential spring (A-limited, B) rings with a
  slip amplitude of 1.6e-3 to 7.9e-3 u0 for mu = 0.2 to 1 (undamped, e = 1), which must not
  be mistaken for slip;
* ``v/u0`` and ``omega a/u0`` at 3 t*, averaged over [2.75, 3.25] t* (tens of periods of
  that ringing) against 5/7;
* the drift of v in a long rolling phase: mean v over [9.5, 10] t* minus mean v over
  [2.75, 3.25] t*, and the largest |v/u0 - 5/7| over [1.5, 10] t*. "Rolling held" means that
  this deviation stays below ``ROLLING_TOLERANCE``.

Set-up from the provenance header of
``reference/experiments/mfix_DEM04_sliding_sphere_slip_to_roll.csv`` (d, rho, u0, k_n, e, g);
the friction coefficients are that file's ``mu`` column. Not stated there, chosen here:
k_t = (2/7) k_n (the MFiX default KT_FAC); for model B (Mindlin stiffness, needs moduli)
both materials get Poisson ratio 0.3 and the Young's modulus for which
8 G* sqrt(a delta_eq) equals that k_t at the resting overlap delta_eq = m g / k_n.

The sphere starts at its equilibrium overlap (centre at y = a - m g / k_n), so it does not
bounce. Axes: y up (floor y = 0), motion along +x; forward rolling is omega_z < 0 and is
reported as omega a = -omega_z a.
"""

import math
import re
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from grainflow.dem.interactions import Material, PairParameters, pair_table
from grainflow.dem.model import DEMModel
from grainflow.dem.particles import Particles
from grainflow.dem.walls import PlaneWall
from grainflow.physics.contact.parameters import (damping_factor_from_restitution,
                                                  effective_shear_modulus,
                                                  linear_collision_time)
from grainflow.validation import experiment_file, read_reference_csv, write_csv, write_json

DATA_FILE = "mfix_DEM04_sliding_sphere_slip_to_roll.csv"

TANGENTIAL_MODELS = ("A", "A-limited", "B", "C", "D")

#: slip-end threshold, fraction of u0
SLIP_THRESHOLD = 1e-3
#: largest |v/u0 - 5/7| (relative to 5/7) over [1.5, 10] t* for "rolling held"
ROLLING_TOLERANCE = 0.01
#: k_t / k_n (MFiX default KT_FAC; DEM04 does not state k_t)
TANGENTIAL_STIFFNESS_RATIO = 2.0 / 7.0
#: Poisson ratio given to both materials for model B
POISSON_RATIO = 0.3
#: time step = sphere-floor collision time / DT_FRACTION
DT_FRACTION = 50
#: simulated time in units of the analytic t*
END_FACTOR = 10.0

_NUMBER = r"([-+]?\d*\.?\d+(?:[eE][-+]?\d+)?)"


@dataclass(frozen=True)
class SlidingSetup:
    """Sliding-sphere parameters (SI): radius [m], density [kg/m^3], speed u0 [m/s],
    normal_stiffness [N/m], restitution [-], gravity g [m/s^2], k_t/k_n [-]."""

    radius: float
    density: float
    speed: float
    normal_stiffness: float
    restitution: float
    gravity: float
    tangential_stiffness_ratio: float = TANGENTIAL_STIFFNESS_RATIO

    @property
    def mass(self):
        return self.density * 4.0 / 3.0 * math.pi * self.radius**3

    @property
    def tangential_stiffness(self):
        return self.tangential_stiffness_ratio * self.normal_stiffness

    @property
    def resting_overlap(self):
        return self.mass * self.gravity / self.normal_stiffness

    def t_star(self, friction):
        """Analytic end of slip 2 u0 / (7 f g) [s]."""
        return 2.0 * self.speed / (7.0 * friction * self.gravity)

    def collision_time(self):
        return linear_collision_time(self.normal_stiffness, self.mass,
                                     damping_factor_from_restitution(self.restitution))

    def youngs_for_model_b(self):
        """Young's modulus [Pa] making 8 G* sqrt(a delta_eq) equal k_t (both materials alike)."""
        g_star = self.tangential_stiffness / (8.0 * math.sqrt(self.radius * self.resting_overlap))
        return 4.0 * (2.0 - POISSON_RATIO) * (1.0 + POISSON_RATIO) * g_star


def _find(pattern, header, what):
    match = re.search(pattern, header)
    if not match:
        raise ValueError(f"{DATA_FILE}: cannot read {what} from the header")
    return float(match.group(1))


def setup_from_header(header):
    """SlidingSetup from the provenance header of the DEM04 CSV."""
    diameter_mm = _find(r"\bd=" + _NUMBER + r"\s*mm", header, "the diameter d")
    return SlidingSetup(
        radius=0.5e-3 * diameter_mm,
        density=_find(r"rho=" + _NUMBER, header, "the density rho"),
        speed=_find(r"u0=" + _NUMBER, header, "the speed u0"),
        normal_stiffness=_find(r"kn=" + _NUMBER, header, "the stiffness kn"),
        restitution=_find(r"[\s,;]e=" + _NUMBER, header, "the restitution e"),
        gravity=_find(r"\bg=" + _NUMBER, header, "gravity g"),
    )


def load_reference():
    """``(setup, frictions, mfix)``; mfix[quantity] = {mu: (analytical, mfix value)}."""
    header, rows = read_reference_csv(experiment_file(DATA_FILE))
    mfix = {}
    for row in rows:
        mfix.setdefault(row["quantity"], {})[round(row["mu"], 10)] = (row["analytical"],
                                                                     row["mfix"])
    frictions = sorted(mfix["mu_g_t_over_u0"])
    return setup_from_header(header), frictions, mfix


def build_sliding(setup, friction, tangential_model, dt):
    """DEMModel of the sphere resting at its equilibrium overlap, moving at u0 along +x."""
    r = setup.radius
    youngs = setup.youngs_for_model_b()
    materials = [Material("sphere", setup.density, youngs, POISSON_RATIO),
                 Material("floor", setup.density, youngs, POISSON_RATIO)]
    params = PairParameters(setup.normal_stiffness, setup.tangential_stiffness,
                            setup.restitution, friction)
    table = pair_table(materials, lambda i, j: params)
    particles = Particles.from_spheres([[0.0, r - setup.resting_overlap, 0.0]], r,
                                       setup.density, material=0,
                                       velocity=[[setup.speed, 0.0, 0.0]])
    # generous along x (model D never stops decelerating), thin across to keep the cell grid small
    reach = 2.0 * setup.speed * END_FACTOR * setup.t_star(friction) + 20.0 * r
    return DEMModel(particles, table, [PlaneWall((0.0, 0.0, 0.0), (0.0, 1.0, 0.0), 1)],
                    (-reach, -10.0 * r, -10.0 * r), (reach, 10.0 * r, 10.0 * r), [False] * 3,
                    gravity=(0.0, -setup.gravity, 0.0), dt=dt, normal_model="linear",
                    tangential_model=tangential_model, integrator="velocity_verlet")


def simulate_sliding(setup, friction, tangential_model, end_factor=END_FACTOR, dt=None):
    """Run to ``end_factor * t*``; returns time series t, v, omega_a (forward), v_y."""
    if dt is None:
        dt = setup.collision_time() / DT_FRACTION
    model = build_sliding(setup, friction, tangential_model, dt)
    steps = int(math.ceil(end_factor * setup.t_star(friction) / dt))
    t = np.empty(steps + 1)
    v = np.empty(steps + 1)
    wa = np.empty(steps + 1)
    vy = np.empty(steps + 1)
    p = model.particles
    t[0], v[0], wa[0], vy[0] = 0.0, p.velocity[0, 0], -p.angular_velocity[0, 2] * p.radius[0], 0.0
    for k in range(1, steps + 1):
        model.step()
        t[k] = model.time
        v[k] = p.velocity[0, 0]
        wa[k] = -p.angular_velocity[0, 2] * p.radius[0]
        vy[k] = p.velocity[0, 1]
    return {"t": t, "v": v, "omega_a": wa, "v_y": vy, "dt": dt, "friction": friction,
            "model": tangential_model}


def slip_end_time(t, slip, threshold):
    """First time the slip falls to ``threshold`` (linear between samples); nan if never."""
    below = np.nonzero(slip <= threshold)[0]
    if below.size == 0 or below[0] == 0:
        return math.nan
    k = below[0]
    s0, s1 = slip[k - 1], slip[k]
    return float(t[k - 1] + (s0 - threshold) / (s0 - s1) * (t[k] - t[k - 1]))


def _window_mean(t, y, lo, hi):
    sel = (t >= lo) & (t <= hi)
    return float(np.mean(y[sel])) if sel.any() else math.nan


def analyse(setup, run):
    """Slip end, rolling velocities and drift of one run (dimensionless by u0 and t*)."""
    u0, f = setup.speed, run["friction"]
    t_a = setup.t_star(f)
    t, v, wa = run["t"], run["v"], run["omega_a"]
    slip = v - wa
    t_star = slip_end_time(t, slip, SLIP_THRESHOLD * u0)
    rolling = 5.0 / 7.0
    tail = t >= 1.5 * t_a
    out = {
        "model": run["model"], "mu": f,
        "t_star_s": t_star, "t_star_analytic_s": t_a,
        "mu_g_t_over_u0": f * setup.gravity * t_star / u0,
        "t_star_rel_err_percent": 100.0 * (t_star / t_a - 1.0),
        "v_over_u0_3tstar": _window_mean(t, v, 2.75 * t_a, 3.25 * t_a) / u0,
        "omegaR_over_u0_3tstar": _window_mean(t, wa, 2.75 * t_a, 3.25 * t_a) / u0,
        "v_drift_over_u0": (_window_mean(t, v, 9.5 * t_a, 10.0 * t_a)
                            - _window_mean(t, v, 2.75 * t_a, 3.25 * t_a)) / u0,
        "max_dev_v_over_u0": float(np.max(np.abs(v[tail] / u0 - rolling))),
        "max_dev_omegaR_over_u0": float(np.max(np.abs(wa[tail] / u0 - rolling))),
        "max_slip_after_tstar_over_u0": float(np.max(np.abs(slip[tail]))) / u0,
        "max_abs_vy_over_u0": float(np.max(np.abs(run["v_y"]))) / u0,
        "t_end_over_tstar": float(t[-1] / t_a),
    }
    out["v_rel_err_percent"] = 100.0 * (out["v_over_u0_3tstar"] / rolling - 1.0)
    out["omegaR_rel_err_percent"] = 100.0 * (out["omegaR_over_u0_3tstar"] / rolling - 1.0)
    out["rolling_held"] = bool(max(out["max_dev_v_over_u0"], out["max_dev_omegaR_over_u0"])
                               <= ROLLING_TOLERANCE * rolling)
    return out


_STYLES = {"A": ("tab:blue", "-"), "A-limited": ("tab:orange", "--"), "B": ("tab:green", ":"),
           "C": ("tab:red", "-."), "D": ("tab:purple", "-")}


def _plot(path, setup, series, results, frictions, mfix, plot_mu, quick):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(17, 5.5), layout="constrained")
    FigureCanvasAgg(fig)
    ax_t, ax_e, ax_d = fig.subplots(1, 3)
    u0, g = setup.speed, setup.gravity
    for model, run in series.items():
        color, style = _STYLES[model]
        x = plot_mu * g * run["t"] / u0
        ax_t.plot(x, run["v"] / u0, style, color=color, lw=1.6, label=f"model {model}")
        ax_t.plot(x, run["omega_a"] / u0, style, color=color, lw=0.8, alpha=0.6)
    xa = np.linspace(0.0, plot_mu * g * series["A"]["t"][-1] / u0, 600)
    ax_t.plot(xa, np.where(xa < 2 / 7, 1 - xa, 5 / 7), "k--", lw=1.0, label="analytic v/u0")
    ax_t.plot(xa, np.where(xa < 2 / 7, 2.5 * xa, 5 / 7), "k:", lw=1.0,
              label="analytic $\\omega a$/u0")
    ax_t.set_ylim(-0.3, 1.3)
    ax_t.set_xlabel("$\\mu g t / u_0$")
    ax_t.set_ylabel("$v/u_0$ (thick), $\\omega a/u_0$ (thin)")
    ax_t.set_title(f"mu = {plot_mu:g}: v/u0 thick, $\\omega a$/u0 thin (D leaves the frame)",
                   fontsize="medium")
    fig.legend(*ax_t.get_legend_handles_labels(), loc="outside lower center", ncol=7,
               fontsize="small")

    for model in TANGENTIAL_MODELS:
        rows = [r for r in results if r["model"] == model]
        color, style = _STYLES[model]
        ax_e.plot([r["mu"] for r in rows], [r["t_star_rel_err_percent"] for r in rows],
                  style, marker="o", ms=4, color=color, label=model)
        ax_d.semilogy([r["mu"] for r in rows],
                      [max(r["max_dev_v_over_u0"], 1e-7) for r in rows],
                      style, marker="o", ms=4, color=color, label=model)
    mf = mfix["mu_g_t_over_u0"]
    ax_e.plot(frictions, [100 * (mf[m][1] / mf[m][0] - 1) for m in frictions], "kx",
              label="MFiX (Adams-Bashforth)")
    ax_e.axhline(-100 * SLIP_THRESHOLD, color="0.6", lw=0.8)
    ax_e.axhspan(-1, 1, color="0.9", zorder=0)
    ax_e.set_xlabel("friction coefficient $\\mu$")
    ax_e.set_ylabel("t* relative error [%]  (grey band: 1 %)")
    ax_e.set_ylim(-1.5, 1.5)
    ax_e.legend(fontsize="small")
    ax_e.set_title("slip end: first |v - $\\omega a$| <= 1e-3 u0", fontsize="medium")
    ax_d.axhline(ROLLING_TOLERANCE * 5 / 7, color="0.5", lw=0.8, ls="--")
    ax_d.set_xlabel("friction coefficient $\\mu$")
    ax_d.set_ylabel("max |v/u0 - 5/7| over [1.5, 10] t*")
    ax_d.set_title("rolling phase (dashed: 1 % of 5/7)", fontsize="medium")
    ax_d.legend(fontsize="small")
    for ax in (ax_t, ax_e, ax_d):
        ax.grid(True, alpha=0.3)
    fig.suptitle(f"Sliding sphere (MFiX DEM04): d = {2e3 * setup.radius:g} mm, u0 = "
                 f"{setup.speed:g} m/s, k_n = {setup.normal_stiffness:g} N/m, k_t = "
                 f"{setup.tangential_stiffness:.4g} N/m, e = {setup.restitution:g}"
                 + (" (quick)" if quick else ""))
    fig.savefig(path, dpi=110)


def run(output_dir, quick=False):
    """Every tangential model at every friction coefficient; write outputs."""
    start = time.perf_counter()
    output_dir = Path(output_dir)
    output_dir.mkdir(parents=True, exist_ok=True)
    setup, frictions, mfix = load_reference()
    if quick:
        frictions = sorted({min(frictions, key=lambda m: abs(m - target))
                            for target in (0.4, 1.0)})
    plot_mu = min(frictions, key=lambda m: abs(m - 0.4))
    results, series = [], {}
    for model in TANGENTIAL_MODELS:
        for mu in frictions:
            record = simulate_sliding(setup, mu, model)
            results.append(analyse(setup, record))
            if mu == plot_mu:
                series[model] = record
    # consistency of the chosen moduli for model B
    youngs = setup.youngs_for_model_b()
    g_star = effective_shear_modulus(youngs, POISSON_RATIO, youngs, POISSON_RATIO)
    kt_b = 8.0 * g_star * math.sqrt(setup.radius * setup.resting_overlap)

    analytic = {"mu_g_t_over_u0": 2.0 / 7.0, "v_over_u0_3tstar": 5.0 / 7.0,
                "omegaR_over_u0_3tstar": 5.0 / 7.0, "v_drift_over_u0": 0.0}
    mfix_key = {"mu_g_t_over_u0": "mu_g_t_over_u0", "v_over_u0_3tstar": "v_over_u0",
                "omegaR_over_u0_3tstar": "omegaR_over_u0"}
    errors = []
    for r in results:
        for quantity, exact in analytic.items():
            value = r[quantity]
            ref = mfix.get(mfix_key.get(quantity, ""), {}).get(round(r["mu"], 10))
            errors.append({
                "model": r["model"], "mu": r["mu"], "quantity": quantity,
                "simulated": value, "analytic": exact, "error": value - exact,
                "rel_err_percent": 100.0 * (value / exact - 1.0) if exact else "",
                "within_1_percent": (abs(value / exact - 1.0) <= 0.01 if exact
                                     else abs(value) <= 0.01 * 5 / 7),
                "mfix": ref[1] if ref else "",
            })
    write_csv(output_dir / "errors.csv", ["model", "mu", "quantity", "simulated", "analytic",
                                          "error", "rel_err_percent", "within_1_percent",
                                          "mfix"], errors)
    _plot(output_dir / "sliding_sphere.png", setup, series, results, frictions, mfix, plot_mu,
          quick)

    summary = {}
    for model in TANGENTIAL_MODELS:
        rows = [r for r in results if r["model"] == model]
        summary[model] = {
            "tstar_max_err_pct": round(max(abs(r["t_star_rel_err_percent"]) for r in rows), 3),
            "v3_max_err_pct": round(max(abs(r["v_rel_err_percent"]) for r in rows), 3),
            "drift_max": float(f"{max(abs(r['v_drift_over_u0']) for r in rows):.3g}"),
            "rolling_held": all(r["rolling_held"] for r in rows),
        }
    dec = max(1, len(series["A"]["t"]) // 400)

    def _short(values):
        return [float(f"{x:.6g}") for x in values[::dec]]

    metrics = {
        "case": "sliding-sphere",
        "quick": bool(quick),
        "data_file": str(experiment_file(DATA_FILE)),
        "setup": asdict(setup) | {"mass": setup.mass,
                                  "tangential_stiffness": setup.tangential_stiffness,
                                  "resting_overlap": setup.resting_overlap},
        "model_b_moduli": {"youngs_modulus": youngs, "poisson_ratio": POISSON_RATIO,
                           "mindlin_kt_at_rest": kt_b},
        "collision_time_s": setup.collision_time(),
        "dt_s": setup.collision_time() / DT_FRACTION,
        "criteria": {"slip_threshold_over_u0": SLIP_THRESHOLD,
                     "slip_end": "first time v - omega a <= threshold*u0, linear interpolation",
                     "rolling_values": "mean over [2.75, 3.25] t*",
                     "drift": "mean v over [9.5, 10] t* minus mean over [2.75, 3.25] t*",
                     "rolling_held": f"max |v/u0 - 5/7| and |omega a/u0 - 5/7| over "
                                     f"[1.5, 10] t* <= {ROLLING_TOLERANCE} * 5/7"},
        "frictions": frictions,
        "results": results,
        "timeseries_mu": plot_mu,
        "timeseries": {m: {"t": _short(s["t"]), "v": _short(s["v"]),
                           "omega_a": _short(s["omega_a"])} for m, s in series.items()},
        "runtime_s": round(time.perf_counter() - start, 2),
        "summary": summary,
    }
    write_json(output_dir / "metrics.json", metrics)
    return metrics
