"""Run a particles-in-fluid case and write the standard run directory.

``run_case(config, output_dir)`` runs one of three modes (see ``particles_in_fluid.config``):

* free particles: ``ParticleInFluid(...).run(end_time, dt)``;
* ``[wall] enabled``: the same semi-implicit scheme as ``ParticleInFluid`` for a quiescent
  fluid (implicit drag with the coefficient lagged, implicit added mass, history split into
  explicit + implicit parts) plus a soft-sphere floor whose force is the DEM engine's
  pointwise normal law ``grainflow.physics.contact.normal.linear_spring_dashpot`` (evaluated
  with the overlap and approach velocity at the start of the step, m* = m_p, R* = r, damping
  factor from ``damping_factor_from_restitution``). The floor's normal is -gravity. With
  ``forces.activate_at_contact`` a particle falls under weight and buoyancy only until its
  first contact; there the force set is switched on and its history state reset (the
  history force starts from zero at the collision, dissertation 3.5.3). The wall is
  frictionless (normal impacts);
* ``[motion] kind = "oscillating"``: x = A cos(w t) along x; drag, added mass and inertia from
  ``particles_in_fluid.tables.oscillating_forces``, the history force of the configured model
  on the same prescribed slip (``split`` then ``commit``, as there).

Run directory: ``config.toml`` (resolved config), ``versions.json``, ``timeseries.csv``
(particle 0: time, velocity components, the force terms [N], Re = |U| d / nu),
``summary.png`` and ``summary.json``.
"""

from __future__ import annotations

import json
import math
import sys
import time as _time
from pathlib import Path

import numpy as np

from grainflow.io.case_text import to_toml
from grainflow.io.plots import plot_xy
from grainflow.io.rundir import atomic_write_text, prepare_run_directory
from grainflow.io.timeseries import TimeSeriesWriter
from grainflow.particles_in_fluid.config import history_options, table_row
from grainflow.particles_in_fluid.driver import (FORCE_TERMS, STEPS_PER_RELAXATION_TIME,
                                                 ParticleInFluid, drag_coefficients,
                                                 sphere_volume, terminal_velocity)
from grainflow.particles_in_fluid.tables import ADDED_MASS, oscillating_forces
from grainflow.physics.contact.normal import linear_spring_dashpot
from grainflow.physics.contact.parameters import (damping_factor_from_restitution,
                                                  linear_collision_time)
from grainflow.physics.history import history_force_for_prescribed_slip, make_history_model

#: steps per period of the automatic dt of a prescribed oscillation
MOTION_STEPS_PER_PERIOD = 800
#: automatic dt of free particles: finite-Re drag relaxation time tau_e / this
#: (``ParticleInFluid.default_time_step``)
STEPS_PER_RESPONSE_TIME = STEPS_PER_RELAXATION_TIME


def mode(config):
    """'motion', 'wall' or 'free'."""
    if config.motion.kind == "oscillating":
        return "motion"
    return "wall" if config.wall.enabled else "free"


def _masses(config):
    d = config.particle.diameter
    vol = float(sphere_volume(d))
    return vol * config.particle.density, vol * config.fluid.density


def _wall_contact(config):

    m_p, _ = _masses(config)
    alpha = damping_factor_from_restitution(config.wall.restitution_coefficient)
    return alpha, linear_collision_time(config.wall.stiffness, m_p, alpha)


def _driver(config, record_every=1):
    name, opts = history_options(config.forces)
    f = config.forces
    return ParticleInFluid(
        config.particle.diameter, config.particle.density, config.fluid.density,
        config.fluid.dynamic_viscosity, gravity=tuple(config.gravity), forces=f.set,
        history_model=name, history_options=opts, history_initial_slip=f.history_initial_slip,
        added_mass_coefficient=f.added_mass_coefficient, lift=f.lift, flow=config.fluid.flow,
        fluid_velocity=tuple(config.fluid.velocity),
        angular_frequency=config.fluid.angular_frequency,
        velocity_gradient=tuple(config.fluid.velocity_gradient),
        initial_velocity=tuple(config.particle.initial_velocity),
        initial_position=tuple(config.particle.initial_position),
        initial_angular_velocity=tuple(config.particle.initial_angular_velocity),
        n_particles=config.particle.count, record_every=record_every)


def resolve_dt(config):
    """The time step [s]: ``time.dt`` or the automatic one of the mode.

    free particles: tau_e / STEPS_PER_RESPONSE_TIME (100), tau_e = (m_p + c_m m_f) /
    beta(U*) the finite-Re drag relaxation time at the expected slip U* (terminal speed,
    initial slip, oscillation amplitude; ``ParticleInFluid.default_time_step``); wall: the
    collision time / ``wall.steps_per_contact``; motion: the period / 800.
    """
    if config.time.dt is not None:
        return float(config.time.dt)
    m = mode(config)
    if m == "motion":
        return 2.0 * math.pi / config.motion.angular_frequency / MOTION_STEPS_PER_PERIOD
    if m == "wall":
        return _wall_contact(config)[1] / config.wall.steps_per_contact
    return _driver(config).default_time_step(STEPS_PER_RESPONSE_TIME)


def _vec_columns(prefix):
    return [f"{prefix}_{c}" for c in "xyz"]


# ---------------------------------------------------------------------- free particles
def _run_free(config, dt, end_time, every):
    p = _driver(config, record_every=every)
    out = p.run(end_time, dt)
    columns = (["time"] + _vec_columns("velocity") + ["slip_speed", "reynolds"]
               + [c for term in FORCE_TERMS for c in _vec_columns("force_" + term)])
    rows = []
    for k, t in enumerate(out["t"]):
        row = {"time": t, "reynolds": out["reynolds"][k, 0],
               "slip_speed": float(np.linalg.norm(out["slip"][k, 0]))}
        row.update(zip(_vec_columns("velocity"), out["velocity"][k, 0]))
        for term in FORCE_TERMS:
            row.update(zip(_vec_columns("force_" + term), out["force_" + term][k, 0]))
        rows.append(row)
    g = float(np.linalg.norm(config.gravity))
    summary = {"mode": "free", "dt": out["dt"], "steps": out["steps"],
               "history_model": out["history_model"], "time": float(out["t"][-1]),
               "velocity": out["velocity"][-1, 0].tolist(),
               "slip_speed": rows[-1]["slip_speed"], "reynolds": float(out["reynolds"][-1, 0])}
    if g > 0 and config.particle.density != config.fluid.density:
        vt = terminal_velocity(config.particle.diameter, config.particle.density,
                               config.fluid.density, config.fluid.dynamic_viscosity, g)
        nu = config.fluid.dynamic_viscosity / config.fluid.density
        speeds = np.array([r["slip_speed"] for r in rows])
        above = np.nonzero(speeds >= 0.99 * vt)[0]
        summary.update({"v_terminal": vt, "v_over_v_terminal": summary["slip_speed"] / vt,
                        "re_terminal": vt * config.particle.diameter / nu,
                        "t99": float(out["t"][above[0]]) if above.size else None})
    plot = {"x": out["t"], "ys": {"|slip| [m/s]": np.array([r["slip_speed"] for r in rows])},
            "xlabel": "t [s]", "ylabel": "slip speed [m/s]"}
    if "v_terminal" in summary:
        plot["reference"] = {"terminal velocity": ([0.0, out["t"][-1]],
                                                   [summary["v_terminal"]] * 2)}
    return columns, rows, summary, plot


# ---------------------------------------------------------------------- wall (bouncing)
def _run_wall(config, dt, end_time, every):

    n = config.particle.count
    d = config.particle.diameter
    r = 0.5 * d
    rho_f, mu = config.fluid.density, config.fluid.dynamic_viscosity
    m_p, m_f = _masses(config)
    f = config.forces
    cm = f.added_mass_coefficient if f.set != "drag" else 0.0
    g = np.asarray(config.gravity, float)
    up = -g / np.linalg.norm(g)
    weight = (m_p - m_f) * g
    k, e = config.wall.stiffness, config.wall.restitution_coefficient
    alpha, t_c = _wall_contact(config)
    steps = int(math.ceil(end_time / dt - 1e-9))
    name, opts = history_options(f, steps)
    model = make_history_model(name, **opts) if name not in (None, "none") else None
    state = model.init_state(n, dt) if model is not None else None

    x = np.broadcast_to(np.asarray(config.particle.initial_position, float), (n, 3)).copy()
    v = np.broadcast_to(np.asarray(config.particle.initial_velocity, float), (n, 3)).copy()
    active = np.full(n, not f.activate_at_contact)
    touched = np.zeros(n, bool)
    left = np.zeros(n, bool)
    done = np.zeros(n, bool)
    impact = np.full(n, np.nan)
    rebound = np.zeros(n)
    top = np.full(n, -np.inf)
    columns = (["time", "height"] + _vec_columns("position") + _vec_columns("velocity")
               + ["reynolds"]
               + [c for term in ("weight", "drag", "added_mass", "history", "wall")
                  for c in _vec_columns("force_" + term)])
    rows = []
    zeros = np.zeros((n, 3))

    def record(t, forces):
        row = {"time": t, "height": float(x[0] @ up - config.wall.height - r),
               "reynolds": rho_f * float(np.linalg.norm(v[0])) * d / mu}
        row.update(zip(_vec_columns("position"), x[0]))
        row.update(zip(_vec_columns("velocity"), v[0]))
        for term, value in forces.items():
            row.update(zip(_vec_columns("force_" + term), value[0]))
        rows.append(row)

    record(0.0, {"weight": np.broadcast_to(weight, (n, 3)), "drag": zeros,
                 "added_mass": zeros, "history": zeros, "wall": zeros})
    step = 0
    for step in range(1, steps + 1):
        gap = x @ up - config.wall.height          # centre height above the wall
        overlap = r - gap
        start = ~active & (overlap >= 0.0)
        if np.any(start):                          # forces on at the first contact
            active |= start
            if model is not None:
                model.reset(state, start)
        first = ~touched & (overlap >= 0.0)
        impact[first] = -(v[first] @ up)
        touched |= first
        mass = np.where(active, m_p + cm * m_f, m_p)
        beta = drag_coefficients(np.linalg.norm(v, axis=1), d, rho_f, mu) * active
        lhs = mass / dt + beta
        rhs = (mass / dt)[:, None] * v + weight
        if model is not None:
            explicit, implicit = model.split(state, d, rho_f, mu, dt)
            implicit = np.broadcast_to(np.asarray(implicit, float), (n,)) * active
            explicit = explicit * active[:, None]
            lhs = lhs + implicit
            rhs += explicit + implicit[:, None] * v      # slip^n - slip_hist = -v^n + v^(n-1)
        f_wall = np.zeros((n, 3))
        for i in np.nonzero(overlap > 0.0)[0]:
            force, _ = linear_spring_dashpot(overlap[i], -float(v[i] @ up), m_p, r, k, alpha,
                                             0.0, e)
            f_wall[i] = force * up
        rhs += f_wall
        v_new = rhs / lhs[:, None]
        if model is not None:
            increment = -(v_new - v)
            f_hist = explicit + implicit[:, None] * increment
            model.commit(state, increment, np.linalg.norm(v_new, axis=1), d, rho_f, mu, dt)
        else:
            f_hist = zeros
        f_am = -(cm * m_f * active)[:, None] * (v_new - v) / dt
        x = x + dt * v_new
        v = v_new
        gap = x @ up - config.wall.height
        up_speed = v @ up
        rebound = np.where(touched & ~done, np.maximum(rebound, up_speed), rebound)
        top = np.where(touched & ~done, np.maximum(top, gap - r), top)
        left |= touched & (gap > r)
        done |= left & (gap <= r)
        if step % every == 0 or step == steps:
            record(step * dt, {"weight": np.broadcast_to(weight, (n, 3)),
                               "drag": -beta[:, None] * v, "added_mass": f_am,
                               "history": f_hist, "wall": f_wall})
        if config.wall.stop_at_second_contact and np.all(done):
            if step % every:
                record(step * dt, {"weight": np.broadcast_to(weight, (n, 3)),
                                   "drag": -beta[:, None] * v, "added_mass": f_am,
                                   "history": f_hist, "wall": f_wall})
            break
        if not np.all(np.isfinite(v)):
            raise FloatingPointError(f"particle velocity not finite at t = {step * dt:g} s")
    nu = mu / rho_f
    summary = {"mode": "wall", "dt": dt, "steps": step, "time": step * dt,
               "history_model": name or "none", "collision_time": t_c,
               "touched_wall": bool(touched[0]), "second_contact": bool(done[0]),
               "impact_velocity": float(impact[0]) if touched[0] else None,
               "rebound_velocity": float(rebound[0]) if touched[0] else None,
               "max_rebound_height_over_r": float(top[0] / r) if touched[0] else None,
               "re_impact_radius": float(impact[0] * r / nu) if touched[0] else None,
               "re_rebound_radius": float(rebound[0] * r / nu) if touched[0] else None,
               "velocity": v[0].tolist(), "reynolds": rows[-1]["reynolds"]}
    t = np.array([row["time"] for row in rows])
    plot = {"x": t, "ys": {"h / r": np.array([row["height"] for row in rows]) / r},
            "xlabel": "t [s]", "ylabel": "gap to the wall / radius [-]"}
    return columns, rows, summary, plot


# ---------------------------------------------------------------------- prescribed motion
def _run_motion(config, dt, end_time, every):

    w = config.motion.angular_frequency
    period = 2.0 * math.pi / w
    per = max(1, int(round(period / dt)))
    periods = max(1, int(math.ceil(end_time / period - 1e-9)))
    rho = config.fluid.density
    nu = config.fluid.dynamic_viscosity / rho
    d = config.particle.diameter
    run = {"diameter": d, "omega": w, "amplitude": config.motion.amplitude, "nu": nu,
           "density_ratio": config.particle.density / rho}
    res = oscillating_forces(run, per, periods, fluid_density=rho, models=())
    f = config.forces
    steps = per * periods
    dt = res["dt"]
    added = res["added_mass"] * (f.added_mass_coefficient / ADDED_MASS) \
        if f.set != "drag" else np.zeros_like(res["added_mass"])
    history = np.zeros(steps + 1)
    name, opts = history_options(f, steps)
    if name not in (None, "none"):
        # the history force on the prescribed slip, as oscillating_forces computes it
        model = make_history_model(name, **opts)
        slip = -res["velocity"]
        history[: steps + 1] = history_force_for_prescribed_slip(model, slip[: steps + 1], d,
                                                                 rho, nu * rho, dt)
    # effective weight of the moving system, rho_p V |g| (= S rho_f V g of the validation)
    weight = _masses(config)[0] * float(np.linalg.norm(config.gravity)) or float("nan")
    total = res["inertia"] - (res["drag"] + added + history)
    reynolds = np.abs(res["velocity"]) * d / nu
    columns = ["time", "phase", "position_x", "velocity_x", "acceleration_x", "reynolds",
               "force_drag_x", "force_added_mass_x", "force_history_x", "force_inertia_x",
               "force_rod_x"]
    rows = []
    for k in range(0, steps + 1):
        if k % every and k != steps:
            continue
        rows.append({"time": res["t"][k], "phase": res["phase"][k],
                     "position_x": config.motion.amplitude * math.cos(res["phase"][k]),
                     "velocity_x": res["velocity"][k], "acceleration_x": res["acceleration"][k],
                     "reynolds": reynolds[k], "force_drag_x": res["drag"][k],
                     "force_added_mass_x": added[k], "force_history_x": history[k],
                     "force_inertia_x": res["inertia"][k], "force_rod_x": total[k]})
    last = slice(steps - per, steps + 1)

    def peak(a):
        return float(np.max(np.abs(a[last])) / weight)

    summary = {"mode": "motion", "dt": dt, "steps": steps, "periods": periods,
               "time": float(res["t"][-1]), "history_model": name or "none",
               "effective_weight": weight,
               "re_max": config.motion.amplitude * w * d / nu,
               "strouhal": d / (math.sqrt(2.0) * config.motion.amplitude),
               "peak_drag_over_W": peak(res["drag"]), "peak_added_mass_over_W": peak(added),
               "peak_history_over_W": peak(history), "peak_rod_force_over_W": peak(total),
               "reynolds": float(reynolds[-1])}
    sel = res["phase"][last] / (2 * math.pi)
    plot = {"x": sel - sel[0], "ys": {"drag": res["drag"][last] / weight,
                                      "added mass": added[last] / weight,
                                      f"history ({name or 'none'})": history[last] / weight,
                                      "rod force": total[last] / weight},
            "xlabel": "w t / 2 pi (last cycle)", "ylabel": "F / (rho_p V g)"}
    return columns, rows, summary, plot


# ---------------------------------------------------------------------- entry point
def run_case(config, output_dir, stop_time=None, progress=False, stream=None):
    """Run ``config`` (a ParticlesInFluidConfig) into ``output_dir``; returns the summary."""

    output = Path(output_dir)
    prepare_run_directory(output, to_toml(config))
    dt = resolve_dt(config)
    end_time = float(config.time.end_time)
    if stop_time is not None:
        end_time = max(dt, min(end_time, float(stop_time)))
    interval = config.output.timeseries_interval
    every = max(1, int(round(interval / dt))) if interval > 0 else 1
    m = mode(config)
    if progress:
        print(f"grainflow: {config.name} ({m}), dt = {dt:.3g} s, end time {end_time:g} s "
              f"-> {output}", file=stream or sys.stderr, flush=True)
    start = _time.perf_counter()
    runner = {"free": _run_free, "wall": _run_wall, "motion": _run_motion}[m]
    columns, rows, summary, plot = runner(config, dt, end_time, every)
    wall = _time.perf_counter() - start
    writer = TimeSeriesWriter(output / "timeseries.csv", columns)
    try:
        for row in rows:
            writer.append(row)
    finally:
        writer.close()
    summary.update({"case": config.name, "kind": config.kind, "particles": config.particle.count,
                    "forces": config.forces.set, "end_time": end_time,
                    "completed": stop_time is None or end_time >= config.time.end_time,
                    "wall_time": wall})
    summary.update(_table_reference(config))
    atomic_write_text(output / "summary.json", json.dumps(_clean(summary), indent=2) + "\n")
    if config.output.plot:
        plot_xy(output / "summary.png", plot["x"], plot["ys"], xlabel=plot["xlabel"],
                ylabel=plot["ylabel"], title=config.name, reference=plot.get("reference"))
    return summary


def _table_reference(config):
    row = table_row(config)
    if row is None:
        return {}
    ref = {"table": config.case.table, "run": config.case.run}
    if config.case.table == "settling":
        ref["re_terminal_table"] = row["re_table"]
    elif config.case.table == "bouncing":
        ref.update({"re_impact_table": row["re_impact"],
                    "re_rebound_table": row["re_rebound_table"]})
    else:
        ref.update({"re_max_table": row["re_max_table"], "strouhal_table": row["strouhal_table"]})
    return ref


def _clean(value):
    if isinstance(value, dict):
        return {k: _clean(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_clean(v) for v in value]
    if isinstance(value, (np.floating, np.integer)):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def summary_line(summary, output):
    """One line for the end of a run."""
    state = "finished" if summary["completed"] else "stopped"
    head = f"grainflow: {summary['case']} {state} at t = {summary['time']:.4g} s"
    m = summary["mode"]
    if m == "free":
        if "v_terminal" in summary:
            body = (f"|U| = {summary['slip_speed']:.4g} m/s = {summary['v_over_v_terminal']:.4f}"
                    f" v_t (v_t = {summary['v_terminal']:.4g} m/s), Re = "
                    f"{summary['reynolds']:.4g} (terminal {summary['re_terminal']:.4g}"
                    + (f", table {summary['re_terminal_table']:g}"
                       if "re_terminal_table" in summary else "") + ")")
        else:
            body = f"|U| = {summary['slip_speed']:.4g} m/s, Re = {summary['reynolds']:.4g}"
    elif m == "wall":
        if summary["touched_wall"]:
            body = (f"impact Re_r = {summary['re_impact_radius']:.4g}, rebound Re_r = "
                    f"{summary['re_rebound_radius']:.4g}"
                    + (f" (table {summary['re_rebound_table']:g})"
                       if "re_rebound_table" in summary else "")
                    + f", max rebound h/r = {summary['max_rebound_height_over_r']:.3g}")
        else:
            body = "no wall contact yet"
    else:
        body = (f"{summary['periods']} periods, last cycle peak |F|/W: drag "
                f"{summary['peak_drag_over_W']:.3g}, added mass "
                f"{summary['peak_added_mass_over_W']:.3g}, history "
                f"{summary['peak_history_over_W']:.3g} ({summary['history_model']}), Re_max "
                f"{summary['re_max']:.3g}")
    return (f"{head}: {body}; {summary['steps']} steps, {summary['wall_time']:.1f} s wall; "
            f"output in {output}")
