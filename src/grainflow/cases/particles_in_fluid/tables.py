"""The set-ups of the dissertation's single-sphere tables and the run rules of their cases.

The particles-in-fluid cases (``[case] table = "settling" | "oscillating" | "bouncing"``) and
the validations of the same names read them from here:

* settling spheres (table 3.1 and ten Cate et al. 2002, E1-E4; ``settling_cases``): time step
  tau_e / ``SETTLING_DT_PER_TAU`` with the finite-Re response time tau_e, run to
  max(``SETTLING_END_TAU`` tau_e, ``SETTLING_END_TAU_D`` tau_d);
* the oscillating sphere (Odar & Hamilton 1964, table 3.2; ``oscillating_runs``):
  ``OSCILLATING_STEPS_PER_PERIOD`` steps per period over ``OSCILLATING_PERIODS`` periods;
  ``oscillating_forces`` gives drag, added-mass, history and inertia forces on the prescribed
  motion;
* bouncing spheres (Gondret et al. 2002, table 3.3; ``bouncing_cases``): linear wall contact of
  stiffness ``BOUNCING_STIFFNESS`` and dry restitution ``BOUNCING_DRY_RESTITUTION``,
  t_c / ``BOUNCING_STEPS_PER_CONTACT`` per step, run to ``BOUNCING_END_TIME`` r / U_i after
  the impact.

Units SI; the tables are the package data of ``grainflow.data`` (provenance in their headers).
"""

import math
import re

import numpy as np

from grainflow.coupling.particle_forces import drag_coefficients
from grainflow.coupling.point_particles import sphere_volume, terminal_velocity
from grainflow.data import experiment_file, read_reference_csv, table_file
from grainflow.physics.drag import drag_force_coefficient
from grainflow.physics.history import history_force_for_prescribed_slip, make_history_model

GRAVITY = 9.81
#: the added-mass coefficient of a sphere, c_m
ADDED_MASS = 0.5

SETTLING_TABLE = "settling_spheres.csv"
TENCATE_VELOCITY = "tencate2002_{}_velocity_vs_time.csv"
SETTLING_DT_PER_TAU = 100
#: simulated time: max(END_TAU response times, END_TAU_D diffusion times)
SETTLING_END_TAU = 20.0
SETTLING_END_TAU_D = 1.0

OSCILLATING_TABLE = "oscillating_sphere.csv"
#: arbitrary: every normalised force is independent of it
OSCILLATING_REFERENCE_DENSITY = 1000.0
OSCILLATING_HISTORY_MODELS = ("basset", "mei-adrian", "window", "reduced")
OSCILLATING_STEPS_PER_PERIOD = 800
OSCILLATING_PERIODS = 6

BOUNCING_TABLE = "bouncing_spheres.csv"
BOUNCING_STIFFNESS = 800.0
BOUNCING_DRY_RESTITUTION = 0.97
BOUNCING_STEPS_PER_CONTACT = 100
#: in r / U_i
BOUNCING_END_TIME = 120.0

_NUMBER = r"([-+]?\d*\.?\d+(?:[eE][-+]?\d+)?)"


def _header_value(header, name, path):
    match = re.search(re.escape(name) + r"\s*=\s*" + _NUMBER, header)
    if not match:
        raise ValueError(f"{path}: cannot read {name} from the header")
    return float(match.group(1))


def settling_cases():
    """Set-ups of the 13 table runs plus ten Cate E4 (from its data header), as dicts."""
    _, rows = read_reference_csv(table_file(SETTLING_TABLE))
    cases = []
    for row in rows:
        d = row["d_mm"] * 1e-3
        cases.append({"source": row["source"], "run": str(row["run"]).replace(".0", ""),
                      "diameter": d, "particle_density": row["rho_p"],
                      "fluid_density": row["rho_f"],
                      "dynamic_viscosity": row["nu_f"] * row["rho_f"],
                      "kinematic_viscosity": row["nu_f"], "re_table": row["Re_term"],
                      "tau_d_printed": row["tau_d"], "in_table": True})
    names = [c["run"] for c in cases if c["source"] == "tenCate"]
    for name in ("E1", "E2", "E3", "E4"):
        header, _ = read_reference_csv(experiment_file(TENCATE_VELOCITY.format(name)))
        u_inf = _header_value(header, "u_inf", TENCATE_VELOCITY.format(name))
        if name not in names:
            rho_f = _header_value(header, "rho_f", TENCATE_VELOCITY.format(name))
            mu = _header_value(header, "mu_f", TENCATE_VELOCITY.format(name))
            d = _header_value(header, "d", TENCATE_VELOCITY.format(name)) * 1e-3
            cases.append({"source": "tenCate", "run": name, "diameter": d,
                          "particle_density": _header_value(header, "rho_p",
                                                            TENCATE_VELOCITY.format(name)),
                          "fluid_density": rho_f, "dynamic_viscosity": mu,
                          "kinematic_viscosity": mu / rho_f,
                          "re_table": _header_value(header, "Re", TENCATE_VELOCITY.format(name)),
                          "tau_d_printed": float("nan"), "in_table": False})
        case = next(c for c in cases if c["source"] == "tenCate" and c["run"] == name)
        case["u_inf_measured"] = u_inf
    for case in cases:
        case["label"] = f"{case['source']} {case['run']}"
        case["tau_d"] = case["diameter"] ** 2 / case["kinematic_viscosity"]
        vt = terminal_velocity(case["diameter"], case["particle_density"],
                               case["fluid_density"], case["dynamic_viscosity"], GRAVITY)
        case["v_terminal"] = vt
        case["re_terminal"] = vt * case["diameter"] / case["kinematic_viscosity"]
        case["stokes_number"] = (case["particle_density"] * case["diameter"] * vt
                                 / (18 * case["dynamic_viscosity"]))
        vol = sphere_volume(case["diameter"])
        beta = drag_coefficients(np.array([vt]), case["diameter"], case["fluid_density"],
                                 case["dynamic_viscosity"])[0]
        case["tau_e"] = float((case["particle_density"] + ADDED_MASS * case["fluid_density"])
                              * vol / beta)
    return cases


def oscillating_runs():
    """The table's runs as dicts (SI units) and the density ratio S parsed from the header."""
    header, rows = read_reference_csv(table_file(OSCILLATING_TABLE))
    match = re.search(r"S\s*=\s*" + _NUMBER, header)
    if not match:
        raise ValueError(f"{OSCILLATING_TABLE}: cannot read the density ratio S from the header")
    ratio = float(match.group(1))
    runs = []
    for row in rows:
        runs.append({"run": str(int(row["run"])), "omega": row["omega_rad_s"],
                     "amplitude": row["A0_mm"] * 1e-3, "diameter": row["d_sphere_mm"] * 1e-3,
                     "nu": row["nu_implied_m2_s"], "strouhal_table": row["strouhal"],
                     "re_max_table": row["Re_max"], "density_ratio": ratio})
    return runs


def oscillating_forces(run, steps_per_period, n_periods,
                       fluid_density=OSCILLATING_REFERENCE_DENSITY,
                       models=OSCILLATING_HISTORY_MODELS):
    """Force components [N] over the whole run on the prescribed motion.

    Returns a dict with t, phase (w t), velocity v, acceleration a, drag, added_mass,
    history[model], inertia, and the weight W used for normalisation.
    """
    d, w, a0 = run["diameter"], run["omega"], run["amplitude"]
    rho = fluid_density
    mu = run["nu"] * rho
    vol = math.pi * d**3 / 6.0
    m_f = rho * vol
    period = 2.0 * math.pi / w
    dt = period / steps_per_period
    n = steps_per_period * n_periods
    t = dt * np.arange(n + 1)
    v = -a0 * w * np.sin(w * t)
    acc = -a0 * w * w * np.cos(w * t)
    slip = -v
    drag = np.array([drag_force_coefficient(abs(s), d, rho, mu) * s for s in slip])
    added = -ADDED_MASS * m_f * acc
    history = {}
    for name in models:
        model = make_history_model(name, capacity=n + 2) if name != "reduced" \
            else make_history_model(name)
        history[name] = history_force_for_prescribed_slip(model, slip[: n + 1], d, rho, mu, dt)
    m_eff = run["density_ratio"] * m_f
    return {"t": t, "phase": w * t, "velocity": v, "acceleration": acc, "drag": drag,
            "added_mass": added, "history": history, "inertia": m_eff * acc,
            "weight": m_eff * GRAVITY, "dt": dt, "period": period}


def bouncing_cases():
    """Table 3.3 cases as dicts in SI units."""
    _, rows = read_reference_csv(table_file(BOUNCING_TABLE))
    cases = []
    for row in rows:
        d = row["d_mm"] * 1e-3
        rho_f = row["rho_f"]
        mu = d * d * rho_f / row["tau_d"]
        nu = mu / rho_f
        r = 0.5 * d
        cases.append({"fig": str(row["fig"]), "diameter": d, "particle_density": row["rho_s"],
                      "fluid_density": rho_f, "dynamic_viscosity": mu,
                      "mu_printed": row["mu_f_Pa_s"], "kinematic_viscosity": nu,
                      "re_impact": row["Re_impact"], "re_rebound_table": row["Re_rebound"],
                      "impact_velocity": row["Re_impact"] * nu / r, "tau_d": row["tau_d"]})
    return cases
