"""Particles-in-fluid cases as stepping models of the run loop (``simulation.Simulation``).

``build_particles_in_fluid(config)`` returns ``(model, info)`` for a ParticlesInFluidConfig;
the model is one of three modes behind one face (:class:`ParticlesInFluidModel`):

* :class:`FreeParticlesModel` (``mode = "free"``): the particles of ``ParticleInFluid``
  in the prescribed flow, stepped by ``driver.FreeParticleStepper`` (the scheme of
  ``ParticleInFluid.run``);
* :class:`WallModel` (``"wall"``, ``[wall] enabled``): the same semi-implicit scheme for a
  quiescent fluid (implicit drag with the coefficient lagged, implicit added mass, history
  split into explicit + implicit parts) plus a soft-sphere floor whose force is the DEM
  engine's pointwise normal law ``grainflow.physics.contact.normal.linear_spring_dashpot``
  (evaluated with the overlap and approach velocity at the start of the step, m* = m_p,
  R* = r, damping factor from ``damping_factor_from_restitution``). The floor's normal is
  -gravity. With ``forces.activate_at_contact`` a particle falls under weight and buoyancy
  only until its first contact; there the force set is switched on and its history state
  reset (the history force starts from zero at the collision, dissertation 3.5.3). The wall
  is frictionless (normal impacts). With ``wall.stop_at_second_contact`` the model is
  ``finished`` once every particle has left the wall and touched it again;
* :class:`OscillationModel` (``"motion"``, ``[motion] kind = "oscillating"``): x = A cos(w t)
  along x; drag, added mass and inertia from ``cases.particles_in_fluid.tables
  .oscillating_forces`` over whole periods, the history force of the configured model on
  the same prescribed slip, one ``split`` / ``commit`` per step (as
  ``physics.history.history_force_for_prescribed_slip``).

Every model has the Simulation face: ``step()``, ``dt`` [s], ``time`` [s], ``step_count``,
``COLUMNS`` and ``diagnostics()`` (one row of timeseries.csv: particle 0), ``state_dict()`` /
``load_state_dict()`` (a restart continues to the bit), ``work_per_step()``,
``summary_figures()`` (the mode's figures of summary.json, from what the model keeps over the
run), ``summary_line(summary, output)`` and ``plot(output_dir, title)`` (summary.png).
"""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

import numpy as np

from grainflow.cases.particles_in_fluid.config import history_options, table_row
from grainflow.cases.particles_in_fluid.tables import ADDED_MASS, oscillating_forces
from grainflow.coupling.point_particles import (FORCE_TERMS, STEPS_PER_RELAXATION_TIME,
                                                NonFiniteVelocity, ParticleInFluid,
                                                drag_coefficients, load_history_state,
                                                sphere_volume, terminal_velocity)
from grainflow.io.plots import plot_xy
from grainflow.io.timeseries import read_timeseries
from grainflow.physics.contact.normal import linear_spring_dashpot
from grainflow.physics.contact.parameters import (damping_factor_from_restitution,
                                                  linear_collision_time)
from grainflow.physics.history import make_history_model

#: steps per period of the automatic dt of a prescribed oscillation
MOTION_STEPS_PER_PERIOD = 800
#: automatic dt of free particles: finite-Re drag relaxation time tau_e / this
#: (``ParticleInFluid.default_time_step``)
STEPS_PER_RESPONSE_TIME = STEPS_PER_RELAXATION_TIME
#: the configuration tables a restart may not change (``wall.stop_at_second_contact`` and
#: ``wall.steps_per_contact`` excepted: run control, and the step is checked by itself)
PHYSICS_TABLES = ("gravity", "fluid", "particle", "forces", "wall", "motion")
_RUN_CONTROL = {("wall", "stop_at_second_contact"), ("wall", "steps_per_contact")}


class RunFinished(Exception):
    """``step()`` of a finished model (``finished``): the run has reached its own end."""


def mode(config):
    """'motion', 'wall' or 'free'."""
    if config.motion.kind == "oscillating":
        return "motion"
    return "wall" if config.wall.enabled else "free"


def _masses(config):
    """(m_p, m_f) [kg]: particle mass and displaced fluid mass."""
    d = config.particle.diameter
    vol = float(sphere_volume(d))
    return vol * config.particle.density, vol * config.fluid.density


def _wall_contact(config):
    """(damping factor [-], collision time [s]) of the floor contact."""
    m_p, _ = _masses(config)
    alpha = damping_factor_from_restitution(config.wall.restitution_coefficient)
    return alpha, linear_collision_time(config.wall.stiffness, m_p, alpha)


def _driver(config):
    """The ``ParticleInFluid`` of a free-particles configuration."""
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
        n_particles=config.particle.count)


def resolve_dt(config):
    """The time step [s]: ``time.dt`` or the automatic one of the mode.

    free particles: tau_e / STEPS_PER_RESPONSE_TIME (100), tau_e = (m_p + c_m m_f) /
    beta(U*) the finite-Re drag relaxation time at the expected slip U* (terminal speed,
    initial slip, oscillation amplitude; ``ParticleInFluid.default_time_step``); wall: the
    collision time / ``wall.steps_per_contact``; motion: the period / 800 (the model then
    takes period / round(period / dt), a whole number of steps per period).
    """
    if config.time.dt is not None:
        return float(config.time.dt)
    m = mode(config)
    if m == "motion":
        return 2.0 * math.pi / config.motion.angular_frequency / MOTION_STEPS_PER_PERIOD
    if m == "wall":
        return _wall_contact(config)[1] / config.wall.steps_per_contact
    return _driver(config).default_time_step(STEPS_PER_RESPONSE_TIME)


def run_steps(end_time, dt):
    """Steps to reach ``end_time`` [s] with step ``dt`` [s]: ``ceil(end_time / dt)`` (as the
    run loop counts them, ``Simulation``)."""
    return int(math.ceil(end_time / dt - 1e-9))


def _vec_columns(prefix):
    return [f"{prefix}_{c}" for c in "xyz"]


def _floats(row):
    """The row's values as Python numbers (summary.json takes no NumPy scalars)."""
    return {k: (int(v) if k == "step" else float(v)) for k, v in row.items()}


def _clean(value):
    """``value`` with NumPy scalars as Python numbers and non-finite floats as None."""
    if isinstance(value, dict):
        return {k: _clean(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_clean(v) for v in value]
    if isinstance(value, (np.floating, np.integer)):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def _text(value):
    return np.frombuffer(json.dumps(value, sort_keys=True).encode(), dtype=np.uint8)


def _untext(array):
    return json.loads(bytes(np.asarray(array, dtype=np.uint8)).decode())


def case_physics(config):
    """The configuration a restart may not change, as a JSON-able dict (``PHYSICS_TABLES``
    without the run-control keys)."""
    data = dataclasses.asdict(config)
    out = {}
    for table in PHYSICS_TABLES:
        value = data[table]
        if isinstance(value, dict):
            value = {k: v for k, v in value.items() if (table, k) not in _RUN_CONTROL}
        out[table] = value
    return json.loads(json.dumps(out))


def _differences(saved, current, where=""):
    out = []
    for key in list(saved) + [k for k in current if k not in saved]:
        a, b = saved.get(key, "none"), current.get(key, "none")
        if isinstance(a, dict) and isinstance(b, dict):
            out += _differences(a, b, f"{where}{key}.")
        elif a != b:
            out.append(f"{where}{key}: {a!r} -> {b!r}")
    return out


def table_reference(config):
    """The summary figures of the case's reference table row (``[case] table``), or {}."""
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


# ---------------------------------------------------------------------- the common face
class ParticlesInFluidModel:
    """The face of the three modes towards the run loop; see the module docstring.

    Parameters
    ----------
    config : grainflow.cases.particles_in_fluid.config.ParticlesInFluidConfig
        The checked case.
    dt : float
        Time step [s] (``resolve_dt``).

    Attributes
    ----------
    dt : float
        Time step [s].
    count : int
        Number of particles (``particle.count``); the time series follows particle 0.
    record_every : int
        Steps between the rows of timeseries.csv, as the run loop schedules them
        (``max(1, round(output.timeseries_interval / dt))``).
    COLUMNS : list of str
        The time-series columns.
    """

    mode = ""
    COLUMNS = ()

    def __init__(self, config, dt):
        self.config = config
        self.dt = float(dt)
        self.count = int(config.particle.count)
        self.record_every = max(1, round(config.output.timeseries_interval / self.dt))
        self.end_time = float(config.time.end_time)

    # ------------------------------------------------------------------ face
    @property
    def time(self):
        """Simulated time [s]."""
        return self.step_count * self.dt

    @property
    def finished(self):
        """True once the model has reached its own end before ``time.end_time`` (a bounce's
        second contact); ``step()`` then raises RunFinished."""
        return False

    def work_per_step(self):
        """``(count, unit)`` of the progress rate: the particles, in particle-steps."""
        return self.count, "particle-steps"

    def summary_line(self, summary, output):
        """The line printed at the end of the run (:func:`summary_line`)."""
        return summary_line(summary, output)

    def summary_figures(self):
        """The figures of summary.json: the mode's (``_figures``), the case's reference
        table row and the case's settings; NumPy scalars as numbers, non-finite as None."""
        config = self.config
        figures = {"mode": self.mode, "dt": self.dt, "steps": self.step_count,
                   "time": float(self.time)}
        figures.update(self._figures())
        figures.update({"kind": config.kind, "particles": self.count,
                        "forces": config.forces.set, "end_time": self.end_time})
        figures.update(table_reference(config))
        return _clean(figures)

    def state_dict(self):
        """The checkpoint's arrays: the mode's state (``_state``) and the case settings a
        restart may not change (``pif.case``, ``pif.mode``: JSON text as uint8)."""
        state = {"pif.mode": _text(self.mode), "pif.case": _text(case_physics(self.config))}
        state.update(self._state())
        return state

    def load_state_dict(self, state):
        """Continue from a :meth:`state_dict`; ValueError naming what differs when the
        checkpoint is of another mode, case set-up or time step (KeyError when an array
        is missing)."""
        saved_mode = _untext(state["pif.mode"])
        if saved_mode != self.mode:
            raise ValueError(f"the checkpoint is of a {saved_mode!r} run, the case is "
                             f"{self.mode!r}")
        differences = _differences(_untext(state["pif.case"]), case_physics(self.config))
        if differences:
            raise ValueError("the case differs from the checkpoint's in "
                             + "; ".join(differences))
        self._load(state)

    def plot(self, output_dir, title):
        """summary.png in ``output_dir``: the mode's curve (``_plot``)."""
        output_dir = Path(output_dir)
        spec = self._plot(output_dir)
        plot_xy(output_dir / "summary.png", spec["x"], spec["ys"], xlabel=spec["xlabel"],
                ylabel=spec["ylabel"], title=title, reference=spec.get("reference"))


# ---------------------------------------------------------------------- free particles
    # the checkpoint pieces of the wall and oscillation modes (their keys under ``prefix``)
    def _history_arrays(self, prefix):
        """The history force state as checkpoint arrays ``{prefix}history.<name>``."""
        if self.history_state is None:
            return {}
        return {f"{prefix}history.{k}": np.array(a, copy=True)
                for k, a in self.history_state.items()}

    def _check_saved_dt(self, state, prefix):
        """Refuse a checkpoint written at another time step (``{prefix}dt``)."""
        saved_dt = float(np.asarray(state[f"{prefix}dt"])[0])
        if saved_dt != self.dt:
            raise ValueError(f"time step {self.dt!r} s differs from the checkpoint's "
                             f"{saved_dt!r} s (a particles-in-fluid restart keeps time.dt)")

    def _load_history(self, state, prefix):
        """The history force state from ``{prefix}history.*``; refused when the checkpoint
        has one and the case none."""
        if self.history_state is not None:
            self.history_state = load_history_state(self.history, self.history_state, state,
                                                    f"{prefix}history.")
        elif any(k.startswith(f"{prefix}history.") for k in state):
            raise ValueError("the checkpoint holds a history force state, the case has none")


class FreeParticlesModel(ParticlesInFluidModel):
    """Free particles in the prescribed flow (``mode = "free"``): ``ParticleInFluid``'s scheme
    through ``driver.FreeParticleStepper``.

    Time series (particle 0): time [s], step, velocity [m/s], slip_speed |u - v| [m/s],
    reynolds |U| d / nu [-], the force terms (``FORCE_TERMS``) [N]. Summary figures: the
    final velocity, slip and Re; under gravity with a density contrast also the terminal
    speed v_t of the Schiller-Naumann drag, v / v_t, Re at v_t and ``t99`` [s], the first
    time of a time-series row (or the final state) at which the slip speed of particle 0
    reaches 0.99 v_t (None before).
    """

    mode = "free"

    def __init__(self, config, dt):
        super().__init__(config, dt)
        self.driver = _driver(config)
        self.stepper = self.driver.stepper(self.dt, run_steps(self.end_time, self.dt))
        self.COLUMNS = (["time", "step"] + _vec_columns("velocity") + ["slip_speed", "reynolds"]
                        + [c for term in FORCE_TERMS for c in _vec_columns("force_" + term)])
        g = float(np.linalg.norm(config.gravity))
        self.v_terminal = None
        if g > 0 and config.particle.density != config.fluid.density:
            self.v_terminal = terminal_velocity(config.particle.diameter,
                                                config.particle.density, config.fluid.density,
                                                config.fluid.dynamic_viscosity, g)
        self.t99 = math.nan
        self._check_t99()

    @property
    def step_count(self):
        return self.stepper.step_count

    def _slip_speed(self):
        return float(np.linalg.norm(self.stepper.slip[0]))

    def _check_t99(self):
        """Keep the time of the first row at which particle 0 reaches 0.99 v_t."""
        if self.v_terminal is not None and math.isnan(self.t99) and \
                self._slip_speed() >= 0.99 * self.v_terminal:
            self.t99 = float(self.time)

    def step(self):
        """One step of the scheme (``FreeParticleStepper.step``)."""
        self.stepper.step()
        if self.stepper.step_count % self.record_every == 0:
            self._check_t99()

    def diagnostics(self):
        """The time-series row of particle 0 (``COLUMNS``)."""
        rec = self.stepper.record()
        row = {"time": rec["t"], "step": self.step_count, "reynolds": rec["reynolds"][0],
               "slip_speed": float(np.linalg.norm(rec["slip"][0]))}
        row.update(zip(_vec_columns("velocity"), rec["velocity"][0]))
        for term in FORCE_TERMS:
            row.update(zip(_vec_columns("force_" + term), rec["force_" + term][0]))
        return _floats(row)

    def _figures(self):
        rec = self.stepper.record()
        slip_speed = float(np.linalg.norm(rec["slip"][0]))
        figures = {"history_model": self.stepper.history_name,
                   "velocity": rec["velocity"][0].tolist(), "slip_speed": slip_speed,
                   "reynolds": float(rec["reynolds"][0])}
        vt = self.v_terminal
        if vt is not None:
            config = self.config
            nu = config.fluid.dynamic_viscosity / config.fluid.density
            t99 = self.t99
            if math.isnan(t99) and slip_speed >= 0.99 * vt:   # the final state is a row too
                t99 = float(self.time)
            figures.update({"v_terminal": vt, "v_over_v_terminal": slip_speed / vt,
                            "re_terminal": vt * config.particle.diameter / nu,
                            "t99": None if math.isnan(t99) else t99})
        return figures

    def _state(self):
        state = self.stepper.state_dict("free.")
        state["free.t99"] = np.array([self.t99])
        return state

    def _load(self, state):
        self.stepper.load_state_dict(state, "free.")
        self.t99 = float(np.asarray(state["free.t99"])[0])

    def _plot(self, output_dir):
        series = read_timeseries(output_dir / "timeseries.csv")
        spec = {"x": series["time"], "ys": {"|slip| [m/s]": series["slip_speed"]},
                "xlabel": "t [s]", "ylabel": "slip speed [m/s]"}
        if self.v_terminal is not None:
            spec["reference"] = {"terminal velocity": ([0.0, float(self.time)],
                                                       [self.v_terminal] * 2)}
        return spec


# ---------------------------------------------------------------------- wall (bouncing)
class WallModel(ParticlesInFluidModel):
    """Particles in quiescent fluid above a soft-sphere floor (``mode = "wall"``); see the
    module docstring for the scheme.

    Time series (particle 0): time [s], step, height (gap of the sphere's lowest point to
    the wall) [m], position [m], velocity [m/s], reynolds |v| d / nu [-], the forces
    weight (submerged), drag, added_mass, history, wall [N]. Summary figures: the first
    impact velocity, the largest upward velocity and rebound height (over r) between the
    first contact and the second, their Reynolds numbers on the radius, whether the wall
    was touched and touched again, the collision time [s].
    """

    mode = "wall"

    def __init__(self, config, dt):
        super().__init__(config, dt)
        n = self.count
        d = config.particle.diameter
        self.r = 0.5 * d
        self.m_p, self.m_f = _masses(config)
        f = config.forces
        self.cm = f.added_mass_coefficient if f.set != "drag" else 0.0
        g = np.asarray(config.gravity, float)
        self.up = -g / np.linalg.norm(g)
        self.weight = (self.m_p - self.m_f) * g
        self.alpha, self.collision_time = _wall_contact(config)
        name, opts = history_options(f, run_steps(self.end_time, self.dt))
        self.history_name = name or "none"
        self.history = make_history_model(name, **opts) if name not in (None, "none") else None
        self.history_state = self.history.init_state(n, self.dt) \
            if self.history is not None else None
        self.step_count = 0
        self.x = np.broadcast_to(np.asarray(config.particle.initial_position, float),
                                 (n, 3)).copy()
        self.v = np.broadcast_to(np.asarray(config.particle.initial_velocity, float),
                                 (n, 3)).copy()
        self.active = np.full(n, not f.activate_at_contact)
        self.touched = np.zeros(n, bool)
        self.left = np.zeros(n, bool)
        self.done = np.zeros(n, bool)
        self.impact = np.full(n, np.nan)
        self.rebound = np.zeros(n)
        self.top = np.full(n, -np.inf)
        self.zeros = np.zeros((n, 3))
        # the forces of the last step (diagnostics)
        self.beta = np.zeros(n)
        self.f_am = np.zeros((n, 3))
        self.f_hist = np.zeros((n, 3))
        self.f_wall = np.zeros((n, 3))
        self.COLUMNS = (["time", "step", "height"] + _vec_columns("position")
                        + _vec_columns("velocity") + ["reynolds"]
                        + [c for term in ("weight", "drag", "added_mass", "history", "wall")
                           for c in _vec_columns("force_" + term)])

    @property
    def finished(self):
        """With ``wall.stop_at_second_contact``: every particle has touched the wall, left it
        and touched it again."""
        return bool(self.config.wall.stop_at_second_contact and np.all(self.done))

    def step(self):
        """One step: contact flags, forces on at the first contact (history reset), the
        semi-implicit velocity update with the wall force, position, rebound figures.
        Raises RunFinished when the model is ``finished`` already and NonFiniteVelocity (an
        InstabilityError) when a velocity is no longer finite."""
        if self.finished:
            raise RunFinished(f"the particles touched the wall a second time at t = "
                              f"{self.time:g} s")
        config = self.config
        n, dt, r = self.count, self.dt, self.r
        d = config.particle.diameter
        rho_f, mu = config.fluid.density, config.fluid.dynamic_viscosity
        m_p, m_f, cm, up, weight = self.m_p, self.m_f, self.cm, self.up, self.weight
        k, e = config.wall.stiffness, config.wall.restitution_coefficient
        model, state = self.history, self.history_state
        x, v, active, touched = self.x, self.v, self.active, self.touched
        gap = x @ up - config.wall.height          # centre height above the wall
        overlap = r - gap
        start = ~active & (overlap >= 0.0)
        if np.any(start):                          # forces on at the first contact
            active |= start
            if model is not None:
                model.reset(state, start)
        first = ~touched & (overlap >= 0.0)
        self.impact[first] = -(v[first] @ up)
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
            force, _ = linear_spring_dashpot(overlap[i], -float(v[i] @ up), m_p, r, k,
                                             self.alpha, 0.0, e)
            f_wall[i] = force * up
        rhs += f_wall
        v_new = rhs / lhs[:, None]
        if model is not None:
            increment = -(v_new - v)
            f_hist = explicit + implicit[:, None] * increment
            model.commit(state, increment, np.linalg.norm(v_new, axis=1), d, rho_f, mu, dt)
        else:
            f_hist = self.zeros
        f_am = -(cm * m_f * active)[:, None] * (v_new - v) / dt
        x = x + dt * v_new
        v = v_new
        gap = x @ up - config.wall.height
        up_speed = v @ up
        self.rebound = np.where(touched & ~self.done, np.maximum(self.rebound, up_speed),
                                self.rebound)
        self.top = np.where(touched & ~self.done, np.maximum(self.top, gap - r), self.top)
        self.left |= touched & (gap > r)
        self.done |= self.left & (gap <= r)
        self.x, self.v = x, v
        self.beta, self.f_am, self.f_hist, self.f_wall = beta, f_am, f_hist, f_wall
        self.step_count += 1
        if not self.finished and not np.all(np.isfinite(v)):
            raise NonFiniteVelocity(f"particle velocity not finite at t = {self.time:g} s",
                                    reason="non-finite")

    def diagnostics(self):
        """The time-series row of particle 0 (``COLUMNS``)."""
        config = self.config
        x, v = self.x, self.v
        d = config.particle.diameter
        row = {"time": self.time, "step": self.step_count,
               "height": float(x[0] @ self.up - config.wall.height - self.r),
               "reynolds": config.fluid.density * float(np.linalg.norm(v[0])) * d
               / config.fluid.dynamic_viscosity}
        row.update(zip(_vec_columns("position"), x[0]))
        row.update(zip(_vec_columns("velocity"), v[0]))
        if self.step_count == 0:
            forces = {"weight": self.weight, "drag": self.zeros[0],
                      "added_mass": self.zeros[0], "history": self.zeros[0],
                      "wall": self.zeros[0]}
        else:
            forces = {"weight": self.weight, "drag": (-self.beta[:, None] * v)[0],
                      "added_mass": self.f_am[0], "history": self.f_hist[0],
                      "wall": self.f_wall[0]}
        for term, value in forces.items():
            row.update(zip(_vec_columns("force_" + term), value))
        return _floats(row)

    def _figures(self):
        config = self.config
        r = self.r
        nu = config.fluid.dynamic_viscosity / config.fluid.density
        touched = bool(self.touched[0])
        impact, rebound = self.impact[0], self.rebound[0]
        return {"history_model": self.history_name, "collision_time": self.collision_time,
                "touched_wall": touched, "second_contact": bool(self.done[0]),
                "impact_velocity": float(impact) if touched else None,
                "rebound_velocity": float(rebound) if touched else None,
                "max_rebound_height_over_r": float(self.top[0] / r) if touched else None,
                "re_impact_radius": float(impact * r / nu) if touched else None,
                "re_rebound_radius": float(rebound * r / nu) if touched else None,
                "velocity": self.v[0].tolist(), "reynolds": self.diagnostics()["reynolds"]}

    #: the state arrays (``wall.<name>``)
    _ARRAYS = ("x", "v", "active", "touched", "left", "done", "impact", "rebound", "top",
               "beta", "f_am", "f_hist", "f_wall")

    def _state(self):
        state = {f"wall.{k}": np.array(getattr(self, k), copy=True) for k in self._ARRAYS}
        state["wall.step"] = np.array([self.step_count], dtype=np.int64)
        state["wall.dt"] = np.array([self.dt])
        state.update(self._history_arrays("wall."))
        return state

    def _load(self, state):
        self._check_saved_dt(state, "wall.")
        arrays = {}
        for key in self._ARRAYS:
            saved, current = np.asarray(state[f"wall.{key}"]), np.asarray(getattr(self, key))
            if saved.shape != current.shape or saved.dtype != current.dtype:
                raise ValueError(f"wall.{key}: the checkpoint holds {saved.dtype}"
                                 f"{list(saved.shape)}, the case needs {current.dtype}"
                                 f"{list(current.shape)}")
            arrays[key] = saved.copy()
        self._load_history(state, "wall.")
        for key, value in arrays.items():
            setattr(self, key, value)
        self.step_count = int(np.asarray(state["wall.step"])[0])

    def _plot(self, output_dir):
        series = read_timeseries(output_dir / "timeseries.csv")
        return {"x": series["time"], "ys": {"h / r": series["height"] / self.r},
                "xlabel": "t [s]", "ylabel": "gap to the wall / radius [-]"}


# ---------------------------------------------------------------------- prescribed motion
class OscillationModel(ParticlesInFluidModel):
    """A sphere in prescribed motion x = A cos(w t) along x in quiescent fluid
    (``mode = "motion"``).

    The motion, drag, added-mass and inertia forces are those of
    ``tables.oscillating_forces`` over the whole periods that cover ``time.end_time`` (with
    ``per = round(period / dt)`` steps each, so the model's step is ``period / per``); the
    history force comes one step at a time from the configured history model on the
    prescribed slip U = -v. Time series: time [s], step, phase w t [rad], position,
    velocity, acceleration along x, reynolds |v| d / nu, the forces drag, added_mass,
    history, inertia (m_eff a) and rod (inertia - fluid forces) [N]. Summary figures: the
    peaks of |F| / W over the last cycle (the last ``per`` steps run), W = rho_p V |g| the
    effective weight, Re_max = A w d / nu and the Strouhal number d / (sqrt(2) A).
    """

    mode = "motion"

    def __init__(self, config, dt):
        w = config.motion.angular_frequency
        period = 2.0 * math.pi / w
        per = self.per = max(1, int(round(period / dt)))
        periods = max(1, int(math.ceil(config.time.end_time / period - 1e-9)))
        rho = config.fluid.density
        nu = self.nu = config.fluid.dynamic_viscosity / rho
        d = config.particle.diameter
        run = {"diameter": d, "omega": w, "amplitude": config.motion.amplitude, "nu": nu,
               "density_ratio": config.particle.density / rho}
        res = self.res = oscillating_forces(run, per, periods, fluid_density=rho, models=())
        super().__init__(config, res["dt"])
        f = config.forces
        self.horizon = per * periods
        self.added = res["added_mass"] * (f.added_mass_coefficient / ADDED_MASS) \
            if f.set != "drag" else np.zeros_like(res["added_mass"])
        self.slip = -res["velocity"]
        self.reynolds = np.abs(res["velocity"]) * d / nu
        self.history_force = np.zeros(self.horizon + 1)
        name, opts = history_options(f, self.horizon)
        self.history_name = name or "none"
        self.history = None
        self.history_state = None
        self.mu_arg = nu * rho          # the viscosity the history model is given [Pa s]
        if name not in (None, "none"):
            self.history = make_history_model(name, **opts)
            self.history_state = self.history.init_state(1, self.dt)
        self.increment = np.zeros((1, 3))
        # effective weight of the moving system, rho_p V |g| (= S rho_f V g of the validation)
        self.weight = _masses(config)[0] * float(np.linalg.norm(config.gravity)) \
            or float("nan")
        self.step_count = 0
        self.COLUMNS = ["time", "step", "phase", "position_x", "velocity_x", "acceleration_x",
                        "reynolds", "force_drag_x", "force_added_mass_x", "force_history_x",
                        "force_inertia_x", "force_rod_x"]

    @property
    def time(self):
        """Simulated time [s]: ``dt * step_count`` (the prescribed motion's clock)."""
        return float(self.res["t"][self.step_count])

    def step(self):
        """One step of the prescribed motion and its history force."""
        k = self.step_count + 1
        if k > self.horizon:
            raise ValueError(f"step {k}: the prescribed motion covers {self.horizon} steps "
                             f"(whole periods to time.end_time)")
        if self.history is not None:
            slip, d, rho = self.slip, self.config.particle.diameter, self.config.fluid.density
            speed = np.array([abs(slip[k])])
            explicit, implicit = self.history.split(self.history_state, d, rho, self.mu_arg,
                                                    self.dt, slip_speed=speed)
            self.increment[0, 0] = slip[k] - slip[k - 1]
            self.history_force[k] = explicit[0, 0] + implicit[0] * self.increment[0, 0]
            self.history.commit(self.history_state, self.increment, speed, d, rho, self.mu_arg,
                                self.dt)
        self.step_count = k

    def diagnostics(self):
        """The time-series row (``COLUMNS``)."""
        res, k = self.res, self.step_count
        total = res["inertia"][k] - (res["drag"][k] + self.added[k] + self.history_force[k])
        return _floats({"time": res["t"][k], "step": k, "phase": res["phase"][k],
                        "position_x": self.config.motion.amplitude * math.cos(res["phase"][k]),
                        "velocity_x": res["velocity"][k],
                        "acceleration_x": res["acceleration"][k],
                        "reynolds": self.reynolds[k], "force_drag_x": res["drag"][k],
                        "force_added_mass_x": self.added[k],
                        "force_history_x": self.history_force[k],
                        "force_inertia_x": res["inertia"][k], "force_rod_x": total})

    def _last_cycle(self):
        """The last ``per`` steps run (all of them when fewer): a slice of the arrays."""
        steps = self.step_count
        return slice(max(0, steps - self.per), steps + 1)

    def _total(self):
        res, n = self.res, self.step_count + 1
        return res["inertia"][:n] - (res["drag"][:n] + self.added[:n]
                                     + self.history_force[:n])

    def _figures(self):
        config = self.config
        res, last, weight = self.res, self._last_cycle(), self.weight
        d, amplitude = config.particle.diameter, config.motion.amplitude

        def peak(a):
            return float(np.max(np.abs(a[last])) / weight)

        steps = self.step_count
        periods = steps // self.per if steps % self.per == 0 else steps / self.per
        return {"periods": periods, "history_model": self.history_name,
                "effective_weight": weight,
                "re_max": amplitude * config.motion.angular_frequency * d / self.nu,
                "strouhal": d / (math.sqrt(2.0) * amplitude),
                "peak_drag_over_W": peak(res["drag"]), "peak_added_mass_over_W": peak(self.added),
                "peak_history_over_W": peak(self.history_force),
                "peak_rod_force_over_W": peak(self._total()),
                "reynolds": float(self.reynolds[steps])}

    def _state(self):
        state = {"motion.step": np.array([self.step_count], dtype=np.int64),
                 "motion.dt": np.array([self.dt]),
                 "motion.history_force": self.history_force[:self.step_count + 1].copy()}
        state.update(self._history_arrays("motion."))
        return state

    def _load(self, state):
        self._check_saved_dt(state, "motion.")
        step = int(np.asarray(state["motion.step"])[0])
        force = np.asarray(state["motion.history_force"], dtype=float)
        if force.shape != (step + 1,) or step > self.horizon:
            raise ValueError(f"motion.history_force: {force.shape[0]} values for step {step} "
                             f"(the case's motion covers {self.horizon} steps)")
        self._load_history(state, "motion.")
        self.history_force = np.zeros(self.horizon + 1)
        self.history_force[:step + 1] = force
        self.step_count = step

    def _plot(self, output_dir):
        res, last, weight = self.res, self._last_cycle(), self.weight
        sel = res["phase"][last] / (2 * math.pi)
        return {"x": sel - sel[0], "ys": {"drag": res["drag"][last] / weight,
                                          "added mass": self.added[last] / weight,
                                          f"history ({self.history_name})":
                                              self.history_force[last] / weight,
                                          "rod force": self._total()[last] / weight},
                "xlabel": "w t / 2 pi (last cycle)", "ylabel": "F / (rho_p V g)"}


MODES = {"free": FreeParticlesModel, "wall": WallModel, "motion": OscillationModel}


def build_particles_in_fluid(config):
    """The stepping model of a particles-in-fluid case and the builder's notes.

    Parameters
    ----------
    config : grainflow.cases.particles_in_fluid.config.ParticlesInFluidConfig

    Returns
    -------
    model : FreeParticlesModel, WallModel or OscillationModel
        At t = 0, with the step of :func:`resolve_dt` (a prescribed oscillation: a whole
        number of steps per period).
    info : dict
        ``mode``, ``particles`` (the count); with a wall ``collision_time`` [s].
    """
    m = mode(config)
    model = MODES[m](config, resolve_dt(config))
    info = {"mode": m, "particles": model.count}
    if m == "wall":
        info["collision_time"] = model.collision_time
    return model, info


def summary_line(summary, output):
    """One line for the end of a particles-in-fluid run."""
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
