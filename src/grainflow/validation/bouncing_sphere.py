"""Sphere bouncing on a wall in a viscous liquid: Gondret, Lance & Petit (2002).

Dissertation section 3.5.3, Table 3.3 (``reference/tables/bouncing_spheres.csv``, 7 cases).
Reynolds numbers are on the particle RADIUS: Re = U r / nu_f (table header).

Set-up (1-D, y vertical up, wall at y = 0, sphere centre y, radius r):

* Dynamic viscosity mu_f = d^2 rho_f / tau_d from the table's d, rho_f and tau_d columns: the
  header explains that the printed mu_f column is a dynamic viscosity and that case 10D's
  printed value contradicts its tau_d (which needs 0.1 Pa s); tau_d reproduces every other
  printed mu_f within rounding.
* Impact velocity U_i = Re_impact nu_f / r. The sphere is "released from rest" at height
  h_0 = U_i^2 / (2 g_b), g_b = (1 - rho_f/rho_p) g, and falls under gravity and buoyancy only
  (closed form); the force set of the run is activated at first contact (y = r, t = 0), where
  the history state is reset (``model.reset``), i.e. the history force starts from zero at
  the incipience of the collision (dissertation: "All forces of interest are activated just
  before the collision ... zero value at the incipience of collision").
* Wall: linear spring-dashpot F_w = k delta + eta v_n for delta = r - y > 0 (v_n = -v the
  approach speed), k = 800 N/m (dissertation 3.5.3), eta = alpha sqrt(m_p k) with alpha of
  ``damping_factor_from_restitution(DRY_RESTITUTION)``. The dissertation does not give e;
  it says the release height "implies a perfectly elastic collision". We use the dry
  restitution DRY_RESTITUTION = 0.97 (about Gondret's value for steel in air) and m* = m_p.
* Equation of motion, semi-implicit like ``coupling/point_particles.py``:
      (m_p + c m_f)(v^n - v^(n-1))/dt = -(m_p - m_f) g - beta(|v^(n-1)|) v^n
                                       + E^n - I^n (v^n - v^(n-1)) + k delta^(n-1) - eta v^n
  (slip U = -v in the quiescent liquid; c = 0.5 with added mass, else 0; E, I from the
  history model's ``split``), then y^n = y^(n-1) + dt v^n, ``commit(-(v^n - v^(n-1)), |v^n|)``.
  dt = t_c / STEPS_PER_CONTACT with t_c the dry collision time.

Force sets: ``gravity`` (gravity + buoyancy only), ``drag``, ``drag+added-mass``, and "all"
(+ history) with each model basset, mei-adrian, window, reduced.

Outputs: rebound height h/r = (y - r)/r against t U_i / r (one panel per case); the rebound
Reynolds number max(v > 0 after the first impact) r / nu_f against the table's Re_rebound
with the relative error; errors.csv, metrics.json. Runs end at the second contact or at
t U_i / r = END_TIME.

Secondary (metrics ``elastic_setup``, figure ``bouncing_sphere_rebound_elastic.png``): the
dissertation's literal set-up, impact velocity = the experiment's rebound velocity (table
Re_rebound) and a perfectly elastic contact (e = 1); only rebound heights, no data to compare.
"""

import math
import time
from pathlib import Path

import numpy as np

from grainflow.cases.particles_in_fluid.tables import (
    ADDED_MASS, GRAVITY, bouncing_cases, BOUNCING_DRY_RESTITUTION as DRY_RESTITUTION,
    BOUNCING_END_TIME as END_TIME, BOUNCING_STEPS_PER_CONTACT as STEPS_PER_CONTACT,
    BOUNCING_STIFFNESS as STIFFNESS)
from grainflow.physics.contact.normal import linear_spring_dashpot
from grainflow.physics.contact.parameters import (damping_factor_from_restitution,
                                                  linear_collision_time)
from grainflow.physics.drag import drag_force_coefficient
from grainflow.physics.history import make_history_model
from grainflow.validation import write_csv, write_json

QUICK_STEPS_PER_CONTACT = 30
QUICK_END_TIME = 40.0     # in r / U_i

#: (label, drag, added mass, history model or None)
FORCE_SETS = (
    ("gravity", False, False, None),
    ("drag", True, False, None),
    ("drag+added-mass", True, True, None),
    ("basset", True, True, "basset"),
    ("mei-adrian", True, True, "mei-adrian"),
    ("window", True, True, "window"),
    ("reduced", True, True, "reduced"),
)



def simulate_bounce(diameter, particle_density, fluid_density, dynamic_viscosity,
                    impact_velocity, drag=True, added_mass=True, history=None,
                    history_options=None, stiffness=STIFFNESS, restitution=DRY_RESTITUTION,
                    gravity=GRAVITY, steps_per_contact=STEPS_PER_CONTACT, end_time=None):
    """Integrate from first contact (y = r, v = -U_i, t = 0) to the second contact.

    ``end_time`` [s] caps the run (default 120 r/U_i). Returns dict with t, y, v [SI], the
    rebound velocity (max upward v after the first impact), dt and the contact time.
    """
    r = 0.5 * diameter
    vol = math.pi * diameter**3 / 6.0
    m_p = particle_density * vol
    m_f = fluid_density * vol
    alpha = damping_factor_from_restitution(restitution)
    t_c = linear_collision_time(stiffness, m_p, alpha)
    dt = t_c / steps_per_contact
    if end_time is None:
        end_time = END_TIME * r / impact_velocity
    n_steps = int(math.ceil(end_time / dt))
    mass = m_p + (ADDED_MASS * m_f if added_mass else 0.0)
    weight = -(m_p - m_f) * gravity
    model = state = None
    if history is not None:
        opts = dict(history_options or {})
        if history != "reduced":
            opts.setdefault("capacity", n_steps + 2)
        model = make_history_model(history, **opts)
        state = model.init_state(1, dt)
        model.reset(state, np.array([True]))      # history starts at the collision
    t = np.zeros(n_steps + 1)
    y = np.zeros(n_steps + 1)
    v = np.zeros(n_steps + 1)
    y[0], v[0] = r, -impact_velocity
    du = np.zeros((1, 3))
    left_wall = False
    last = n_steps
    for n in range(1, n_steps + 1):
        vo, yo = v[n - 1], y[n - 1]
        lhs = mass / dt
        rhs = mass / dt * vo + weight
        if drag:
            lhs += drag_force_coefficient(abs(vo), diameter, fluid_density, dynamic_viscosity)
        if model is not None:
            explicit, implicit = model.split(state, diameter, fluid_density, dynamic_viscosity,
                                             dt)
            lhs += implicit[0]
            rhs += explicit[0, 0] + implicit[0] * vo
        delta = r - yo
        if delta > 0.0:
            # the DEM wall law (m* = m_p); its dashpot, linear in v_n, is taken implicitly
            spring, _ = linear_spring_dashpot(delta, 0.0, m_p, r, stiffness, alpha, 0.0,
                                              restitution)
            damped, _ = linear_spring_dashpot(delta, 1.0, m_p, r, stiffness, alpha, 0.0,
                                              restitution)
            rhs += spring
            lhs += damped - spring
        vn = rhs / lhs
        v[n] = vn
        y[n] = yo + dt * vn
        t[n] = n * dt
        if model is not None:
            du[0, 0] = -(vn - vo)
            model.commit(state, du, np.array([abs(vn)]), diameter, fluid_density,
                         dynamic_viscosity, dt)
        if y[n] > r:
            left_wall = True
        elif left_wall:            # second contact
            last = n
            break
    t, y, v = t[:last + 1], y[:last + 1], v[:last + 1]
    return {"t": t, "y": y, "v": v, "rebound_velocity": float(max(0.0, v.max())),
            "dt": dt, "contact_time": t_c, "left_wall": left_wall}


def _plot(path, cases, curves, quick, velocity_key="impact_velocity",
          title=None):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    if title is None:
        title = f"impact at the table's Re_impact, dry e = {DRY_RESTITUTION:g}"
    styles = {"gravity": ("0.5", ":"), "drag": ("tab:blue", "--"),
              "drag+added-mass": ("tab:orange", "-."), "basset": ("tab:red", "-"),
              "mei-adrian": ("k", "-"), "window": ("tab:purple", "--"),
              "reduced": ("tab:green", "-")}
    fig, axes = plt.subplots(2, 4, figsize=(17, 8))
    for ax, case in zip(axes.flat, cases):
        r, ui = 0.5 * case["diameter"], case[velocity_key]
        g_b = (1 - case["fluid_density"] / case["particle_density"]) * GRAVITY
        # approach under gravity and buoyancy only (closed form), from the release (at rest,
        # tau = -U_i/g_b) or 5 r/U_i before contact, whichever is later
        tau = np.linspace(max(-5.0 * r / ui, -ui / g_b), 0.0, 50)
        ax.plot(tau * ui / r, (-ui * tau - 0.5 * g_b * tau**2) / r, color="0.7", lw=1)
        for label, *_ in FORCE_SETS:
            res = curves[case["fig"]][label]
            c, ls = styles[label]
            ax.plot(res["t"] * ui / r, (res["y"] - r) / r, color=c, ls=ls, lw=1.3, label=label)
        ax.set_title(f"{case['fig']}: Re_i = {ui * r / case['kinematic_viscosity']:.0f}, "
                     f"rho_p/rho_f = "
                     f"{case['particle_density'] / case['fluid_density']:.2f}", fontsize=9)
        ax.set_xlabel("t U_i / r")
        ax.set_ylabel("h / r")
        ax.grid(alpha=0.3)
        top = max((curves[case["fig"]]["drag+added-mass"]["y"].max() - r) / r, 0.5)
        ax.set_ylim(-0.2, 1.5 * top)
    axes.flat[0].legend(fontsize=7)
    ax = axes.flat[7]
    ax.clear()
    labels = [c["fig"] for c in cases]
    x = np.arange(len(cases))
    ax.plot(x, [c["re_rebound_table"] for c in cases], "k*", ms=12, label="table (Gondret)")
    for label, *_ in FORCE_SETS[1:]:
        c, _ = styles[label]
        ax.plot(x, [curves[k["fig"]][label]["re_rebound"] for k in cases], "o", color=c,
                ms=5, label=label, alpha=0.8)
    ax.set_xticks(x)
    ax.set_xticklabels(labels, fontsize=8)
    ax.set_ylabel("Re_rebound (radius)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=6)
    fig.suptitle(f"Gondret et al. bouncing spheres: first rebound (k = {STIFFNESS:g} N/m, "
                 f"{title})" + (" [quick]" if quick else ""))
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def run(output_dir, quick=False):
    """Simulate the 7 cases for every force set; write figure, errors.csv, metrics.json."""
    start = time.perf_counter()
    output_dir = Path(output_dir)
    output_dir.mkdir(parents=True, exist_ok=True)
    steps = QUICK_STEPS_PER_CONTACT if quick else STEPS_PER_CONTACT
    end_units = QUICK_END_TIME if quick else END_TIME
    cases = bouncing_cases()
    curves, alt, rows, per_case = {}, {}, [], []
    for case in cases:
        r, ui, nu = 0.5 * case["diameter"], case["impact_velocity"], case["kinematic_viscosity"]
        curves[case["fig"]] = {}
        g_b = (1 - case["fluid_density"] / case["particle_density"]) * GRAVITY
        info = {"fig": case["fig"], "impact_velocity_m_s": ui,
                "release_height_m": ui * ui / (2 * g_b),
                "mu_used_Pa_s": case["dynamic_viscosity"], "mu_printed": case["mu_printed"],
                "re_impact": case["re_impact"], "re_rebound_table": case["re_rebound_table"],
                "force_sets": {}}
        for label, drag, added, history in FORCE_SETS:
            res = simulate_bounce(case["diameter"], case["particle_density"],
                                  case["fluid_density"], case["dynamic_viscosity"], ui,
                                  drag=drag, added_mass=added, history=history,
                                  steps_per_contact=steps, end_time=end_units * r / ui)
            res["re_rebound"] = res["rebound_velocity"] * r / nu
            curves[case["fig"]][label] = res
            rel = res["re_rebound"] / case["re_rebound_table"] - 1.0
            h_max = float((res["y"].max() - r) / r)
            info["force_sets"][label] = {"re_rebound_sim": res["re_rebound"],
                                         "rel_error": rel, "max_rebound_height_over_r": h_max,
                                         "dt_s": res["dt"]}
            rows.append({"case": case["fig"], "force_set": label,
                         "re_impact": case["re_impact"],
                         "re_rebound_table": case["re_rebound_table"],
                         "re_rebound_sim": round(res["re_rebound"], 3),
                         "rel_error": round(rel, 5),
                         "max_rebound_height_over_r": round(h_max, 5)})
        info["contact_time_s"] = curves[case["fig"]]["drag"]["contact_time"]
        # the dissertation's literal set-up: impact velocity = the experiment's rebound
        # velocity, perfectly elastic contact (e = 1); rebound heights only (no data here)
        case["elastic_velocity"] = case["re_rebound_table"] * nu / r
        alt[case["fig"]] = {}
        info["elastic_setup"] = {}
        for label, drag, added, history in FORCE_SETS:
            u_e = case["elastic_velocity"]
            res = simulate_bounce(case["diameter"], case["particle_density"],
                                  case["fluid_density"], case["dynamic_viscosity"], u_e,
                                  drag=drag, added_mass=added, history=history,
                                  restitution=1.0, steps_per_contact=steps,
                                  end_time=end_units * r / u_e)
            res["re_rebound"] = res["rebound_velocity"] * r / nu
            alt[case["fig"]][label] = res
            info["elastic_setup"][label] = {
                "re_rebound_sim": res["re_rebound"],
                "rel_error": res["re_rebound"] / case["re_rebound_table"] - 1.0,
                "max_rebound_height_over_r": float((res["y"].max() - r) / r)}
        per_case.append(info)
    _plot(output_dir / "bouncing_sphere_rebound.png", cases, curves, quick)
    _plot(output_dir / "bouncing_sphere_rebound_elastic.png", cases, alt, quick,
          velocity_key="elastic_velocity",
          title="dissertation set-up: impact at the table's Re_rebound, e = 1")
    write_csv(output_dir / "errors.csv", list(rows[0].keys()), rows)
    mean_abs = {}
    for label, *_ in FORCE_SETS:
        mean_abs[label] = float(np.mean([abs(p["force_sets"][label]["rel_error"])
                                         for p in per_case]))
    summary = {"mean_abs_rel_error_re_rebound": mean_abs,
               "dry_restitution": DRY_RESTITUTION, "stiffness_N_m": STIFFNESS,
               "runtime_s": round(time.perf_counter() - start, 2), "quick": bool(quick)}
    metrics = {"case": "bouncing-sphere (Gondret, Lance & Petit 2002, Table 3.3)",
               "steps_per_contact": steps, "end_time_r_over_U_i": end_units,
               "cases": per_case, "summary": summary}
    write_json(output_dir / "metrics.json", metrics)
    return metrics
