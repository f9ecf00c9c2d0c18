"""Case configuration of a particles-in-fluid run (``kind = "particles-in-fluid"``).

The TOML case file is a serialisation of ``ParticlesInFluidConfig`` with the conventions of
``grainflow.config``: unknown keys are errors with a 'did you mean' suggestion, every numeric
field carries its unit and allowed range, and messages name key, value, unit and range.

Three modes, chosen by the tables that are switched on:

* free particles in a prescribed uniform flow (``[fluid] flow``): ``ParticleInFluid``;
* ``[wall] enabled = true``: the same equation of motion plus a soft-sphere floor (the DEM
  engine's linear spring-dashpot normal law), e.g. the bouncing sphere;
* ``[motion] kind = "oscillating"``: prescribed particle motion x = A cos(w t) along x, the
  fluid forces recorded (the oscillating-sphere experiments); ``time.end_time`` is rounded up
  to whole periods (``whole_periods``).

``[case] table`` fills the set-up from a row of a packaged reference table (through the
validation modules' loaders): ``settling`` (settling_spheres.csv), ``oscillating``
(oscillating_sphere.csv) or ``bouncing`` (bouncing_spheres.csv); ``case.run`` selects the
row. Keys given explicitly in the case file or by ``--set`` win over the table's values.

Units are SI throughout (m, s, kg, N, Pa).
"""

from __future__ import annotations

import copy
import math
import typing
from dataclasses import dataclass, field

from grainflow.cases.particles_in_fluid import tables
from grainflow.config import (ConfigError, apply_override, check_choice, check_ranges,
                              RunScheduleConfig, from_dict, spec)
from grainflow.coupling.point_particles import FORCE_SETS
from grainflow.fluid.prescribed import FLOWS
from grainflow.physics.contact.parameters import (damping_factor_from_restitution,
                                                  linear_collision_time)
from grainflow.physics.history import HISTORY_MODELS, make_history_model
from grainflow.physics.lift import LIFT_MODELS
from grainflow.registry import choices

KIND = "particles-in-fluid"
TABLES = choices("particles_in_fluid_table", {
    "": "no table row (the case's own values)",
    "settling": "dissertation Table 3.1: settling-sphere experiments",
    "oscillating": "dissertation Table 3.2: Odar & Hamilton's oscillating sphere",
    "bouncing": "dissertation Table 3.3: Gondret et al.'s sphere bouncing on a wall"})
MOTIONS = choices("particle_motion", {
    "free": "the particle moves under the forces",
    "oscillating": "the particle's motion is prescribed (oscillating sphere)"})


@dataclass
class FluidConfig:
    """The prescribed, spatially uniform fluid (``[fluid]``)."""

    density: float = spec(1000.0, "kg/m^3", 0.0, None, low_open=True)
    dynamic_viscosity: float = spec(1.0e-3, "Pa s", 0.0, None, low_open=True)
    flow: str = spec("quiescent", note="quiescent | uniform | oscillating | linear")
    velocity: list[float] = spec([0.0, 0.0, 0.0], "m/s",
                                 note="uniform velocity, the oscillation amplitude vector, or "
                                      "the linear flow's velocity at x = 0")
    angular_frequency: float = spec(0.0, "rad/s", 0.0, None, note="> 0 for flow = oscillating")
    velocity_gradient: list[float] = spec(
        [0.0] * 9, "1/s", note="flow = linear: u = velocity + A x, A_ij = du_i/dx_j as 9 "
                               "numbers, row-major (simple shear u_x = G y: [0, G, 0, 0, ...])")


@dataclass
class ParticleConfig:
    """The spheres (``[particle]``): ``count`` identical, independent particles."""

    diameter: float = spec(1.0e-3, "m", 0.0, None, low_open=True)
    density: float = spec(2500.0, "kg/m^3", 0.0, None, low_open=True)
    count: int = spec(1, "-", 1, None)
    initial_velocity: list[float] = spec([0.0, 0.0, 0.0], "m/s")
    initial_position: list[float] = spec([0.0, 0.0, 0.0], "m",
                                         note="centre; used with [wall] and flow = linear")
    initial_angular_velocity: list[float] = spec([0.0, 0.0, 0.0], "rad/s",
                                                 note="spin; enters the Magnus lift")


@dataclass
class ForcesConfig:
    """Force set and model options (``[forces]``)."""

    set: str = spec("drag", note="drag | drag+added-mass | all (all = + history force)")
    history_model: str = spec("", note="basset | mei-adrian | window | reduced | none; "
                                       "'' = reduced (with set = all)")
    reduced_variant: str = spec("shrink", note="reduced: shrink | literal")
    reduced_sampling: str = spec(
        "integral", note="reduced: integral (kernel integrated over each step, first order in "
                         "dt) | dissertation (eq. 3.17/3.26 sampling, order 0.5)")
    decay: str = spec("exact", note="reduced: exact g(n) | fit (eq. 3.28a, needs "
                                    "reduced_sampling = dissertation)")
    history_time: str = spec("dorgan-loth", note="reduced, window: dorgan-loth | matched")
    quadrature: str = spec("exact", note="basset, window: exact | sampled")
    capacity: int = spec(0, "-", 0, None,
                         note="basset, mei-adrian, window: stored increments; 0 = whole run")
    history_initial_slip: bool = True
    added_mass_coefficient: float = spec(0.5, "-", 0.0, None)
    lift: str = spec("none", note="none | saffman-mei | magnus | saffman-mei+magnus "
                                  "(free particles only; Saffman-Mei needs flow = linear)")
    activate_at_contact: bool = spec(
        False, note="with [wall]: fall under weight and buoyancy only until the first contact, "
                    "then switch the force set on (history starts at the collision)")


@dataclass
class WallPlaneConfig:
    """Optional soft-sphere floor (``[wall]``), normal opposite to gravity."""

    enabled: bool = False
    stiffness: float = spec(800.0, "N/m", 0.0, None, low_open=True)
    restitution_coefficient: float = spec(0.97, "-", 0.0, 1.0, note="dry restitution")
    height: float = spec(0.0, "m", note="wall position along the upward (-gravity) axis")
    steps_per_contact: float = spec(100.0, "-", 10.0, None,
                                    note="automatic dt = collision time / this")
    stop_at_second_contact: bool = True


@dataclass
class MotionConfig:
    """Prescribed particle motion (``[motion]``): x = amplitude cos(w t) along x."""

    kind: str = spec("free", note="free | oscillating")
    amplitude: float = spec(0.0, "m", 0.0, None, note="> 0 for kind = oscillating")
    angular_frequency: float = spec(0.0, "rad/s", 0.0, None,
                                    note="> 0 for kind = oscillating")


@dataclass
class PifTimeConfig:
    """Time stepping (``[time]``)."""

    end_time: float = spec(1.0, "s", 0.0, None, low_open=True)
    dt: typing.Optional[float] = spec(
        None, "s", 0.0, None, low_open=True,
        note="unset = finite-Re drag relaxation time (m_p + c_m m_f)/beta(Re at the "
             "terminal or initial slip) / 100; wall: collision time / steps_per_contact; "
             "motion: period / 800")


@dataclass
class CaseTableConfig:
    """Set-up from a packaged reference table (``[case]``, ``grainflow.data``)."""

    table: str = spec("", note="'' | settling | oscillating | bouncing")
    run: str = spec("", note="the table's run / case id, e.g. '31', 'E1', '9', '10A'")


@dataclass
class PifOutputConfig(RunScheduleConfig):
    """Outputs (``[output]``); intervals in simulated seconds unless noted (the run loop's
    schedules, ``simulation.Simulation``)."""

    timeseries_interval: float = spec(0.0, "s", 0.0, None, note="0 = every step")


@dataclass
class ParticlesInFluidConfig:
    """A whole particles-in-fluid case."""

    kind: str = KIND
    name: str = "particles-in-fluid"
    description: str = ""
    gravity: list[float] = spec([0.0, 0.0, -9.81], "m/s^2")
    fluid: FluidConfig = field(default_factory=FluidConfig)
    particle: ParticleConfig = field(default_factory=ParticleConfig)
    forces: ForcesConfig = field(default_factory=ForcesConfig)
    wall: WallPlaneConfig = field(default_factory=WallPlaneConfig)
    motion: MotionConfig = field(default_factory=MotionConfig)
    time: PifTimeConfig = field(default_factory=PifTimeConfig)
    case: CaseTableConfig = field(default_factory=CaseTableConfig)
    output: PifOutputConfig = field(default_factory=PifOutputConfig)


# ---------------------------------------------------------------------- reference tables
def _pick(rows, key, run, table):
    ids = [r[key] for r in rows]
    if run not in ids:
        raise ConfigError(f"case.run = {run!r}: not a run of table {table!r}; allowed: "
                          f"{', '.join(ids)}")
    return rows[ids.index(run)]


def table_values(table, run):
    """Nested dict of case values for row ``run`` of reference table ``table``.

    Reads the rows through ``grainflow.cases.particles_in_fluid.tables`` and sets the run up with
    the rules of that module (time step and duration, constants), as the validation of the
    same name does.
    """
    if table == "settling":
        c = _pick(tables.settling_cases(), "run", run, table)
        return {"gravity": [0.0, 0.0, -tables.GRAVITY],
                "fluid": {"density": c["fluid_density"],
                          "dynamic_viscosity": c["dynamic_viscosity"], "flow": "quiescent"},
                "particle": {"diameter": c["diameter"], "density": c["particle_density"]},
                "forces": {"added_mass_coefficient": tables.ADDED_MASS},
                "time": {"dt": c["tau_e"] / tables.SETTLING_DT_PER_TAU,
                         "end_time": max(tables.SETTLING_END_TAU * c["tau_e"],
                                         tables.SETTLING_END_TAU_D * c["tau_d"])}}
    if table == "oscillating":
        r = _pick(tables.oscillating_runs(), "run", run, table)
        rho = tables.OSCILLATING_REFERENCE_DENSITY
        period = 2.0 * math.pi / r["omega"]
        return {"gravity": [0.0, 0.0, -tables.GRAVITY],
                "fluid": {"density": rho, "dynamic_viscosity": r["nu"] * rho,
                          "flow": "quiescent"},
                # the moving system's effective density S rho_f (S from the table header)
                "particle": {"diameter": r["diameter"], "density": r["density_ratio"] * rho},
                "forces": {"added_mass_coefficient": tables.ADDED_MASS},
                "motion": {"kind": "oscillating", "amplitude": r["amplitude"],
                           "angular_frequency": r["omega"]},
                "time": {"dt": period / tables.OSCILLATING_STEPS_PER_PERIOD,
                         "end_time": tables.OSCILLATING_PERIODS * period}}
    if table == "bouncing":
        c = _pick(tables.bouncing_cases(), "fig", run, table)
        d, rho_p, rho_f = c["diameter"], c["particle_density"], c["fluid_density"]
        r, ui = 0.5 * d, c["impact_velocity"]
        g_b = (1.0 - rho_f / rho_p) * tables.GRAVITY
        m_p = rho_p * math.pi * d**3 / 6.0
        t_c = linear_collision_time(tables.BOUNCING_STIFFNESS, m_p,
                                    damping_factor_from_restitution(
                                        tables.BOUNCING_DRY_RESTITUTION))
        return {"gravity": [0.0, 0.0, -tables.GRAVITY],
                "fluid": {"density": rho_f, "dynamic_viscosity": c["dynamic_viscosity"],
                          "flow": "quiescent"},
                # released from rest so that the free fall (weight + buoyancy) hits at U_i
                "particle": {"diameter": d, "density": rho_p,
                             "initial_position": [0.0, 0.0, r + ui * ui / (2.0 * g_b)],
                             "initial_velocity": [0.0, 0.0, 0.0]},
                "forces": {"added_mass_coefficient": tables.ADDED_MASS,
                           "activate_at_contact": True},
                "wall": {"enabled": True, "stiffness": tables.BOUNCING_STIFFNESS,
                         "restitution_coefficient": tables.BOUNCING_DRY_RESTITUTION,
                         "height": 0.0},
                "time": {"dt": t_c / tables.BOUNCING_STEPS_PER_CONTACT,
                         "end_time": ui / g_b + tables.BOUNCING_END_TIME * r / ui}}
    raise ConfigError(f"case.table = {table!r}: allowed {', '.join(repr(t) for t in TABLES)}")


def table_row(config):
    """The raw row (dict) of ``config.case`` from its table's loader, or None."""
    table, run = config.case.table, config.case.run
    if table == "settling":
        return _pick(tables.settling_cases(), "run", run, table)
    if table == "oscillating":
        return _pick(tables.oscillating_runs(), "run", run, table)
    if table == "bouncing":
        return _pick(tables.bouncing_cases(), "fig", run, table)
    return None


def _merge_defaults(data, defaults):
    """``defaults`` under ``data``: keys present in ``data`` win (recursively for tables)."""
    for key, value in defaults.items():
        if isinstance(value, dict) and isinstance(data.get(key), dict):
            _merge_defaults(data[key], value)
        elif key not in data:
            data[key] = copy.deepcopy(value)
    return data


# ---------------------------------------------------------------------- loading
def load_pif_config(data, overrides=()):
    """Checked ParticlesInFluidConfig from a parsed TOML dict plus ``--set`` overrides."""
    data = copy.deepcopy(data)
    for assignment in overrides:
        apply_override(data, assignment)
    case = data.get("case")
    if isinstance(case, dict) and isinstance(case.get("run"), (int, float)) \
            and not isinstance(case.get("run"), bool):
        run = case["run"]
        case["run"] = str(int(run)) if float(run).is_integer() else str(run)
    config = from_dict(ParticlesInFluidConfig, data)
    check_choice("case.table", config.case.table, TABLES)
    if config.case.table:
        if not config.case.run:
            table_values(config.case.table, "")        # raises, listing the allowed ids
        _merge_defaults(data, table_values(config.case.table, config.case.run))
        config = from_dict(ParticlesInFluidConfig, data)
    check_ranges(config)
    check_pif_consistency(config)
    whole_periods(config)
    return config


def whole_periods(config):
    """A prescribed oscillation runs whole periods: ``time.end_time`` [s] rounded up to the
    next whole number of periods 2 pi / ``motion.angular_frequency`` (kept when it is one
    already, to 1e-9 of a period), so the last cycle's figures cover a cycle; other modes
    unchanged. Returns ``config`` (changed in place)."""
    if config.motion.kind != "oscillating":
        return config
    period = 2.0 * math.pi / config.motion.angular_frequency
    periods = max(1, int(math.ceil(config.time.end_time / period - 1e-9)))
    if abs(periods * period - config.time.end_time) > 1e-9 * period:
        config.time.end_time = periods * period
    return config


def history_options(forces, steps=None):
    """(model name or None, make_history_model options) of a ``[forces]`` table."""
    if forces.set != "all":
        return None, {}
    name = forces.history_model or "reduced"
    opts = {"reduced": {"variant": forces.reduced_variant, "decay": forces.decay,
                        "history_time": forces.history_time,
                        "sampling": forces.reduced_sampling},
            "basset": {"quadrature": forces.quadrature},
            "mei-adrian": {},
            "window": {"history_time": forces.history_time, "quadrature": forces.quadrature},
            "none": {}}.get(name, {})
    if name in ("basset", "mei-adrian", "window"):
        if forces.capacity:
            opts["capacity"] = forces.capacity
        elif steps is not None:
            opts["capacity"] = steps + 2
    return name, opts


def check_pif_consistency(config):
    """Cross-field checks: names, vector shapes, mode combinations, history options."""
    if config.kind != KIND:
        raise ConfigError(f"kind = {config.kind!r}: this loader reads {KIND!r} cases")
    check_choice("fluid.flow", config.fluid.flow, FLOWS)
    check_choice("forces.set", config.forces.set, FORCE_SETS)
    check_choice("forces.lift", config.forces.lift, LIFT_MODELS)
    check_choice("motion.kind", config.motion.kind, MOTIONS)
    for key, value, unit in (("gravity", config.gravity, "m/s^2"),
                             ("fluid.velocity", config.fluid.velocity, "m/s"),
                             ("particle.initial_velocity", config.particle.initial_velocity,
                              "m/s"),
                             ("particle.initial_position", config.particle.initial_position,
                              "m"),
                             ("particle.initial_angular_velocity",
                              config.particle.initial_angular_velocity, "rad/s")):
        if len(value) != 3:
            raise ConfigError(f"{key} = {value!r} {unit}: needs 3 components")
    if len(config.fluid.velocity_gradient) != 9:
        raise ConfigError(f"fluid.velocity_gradient = {config.fluid.velocity_gradient!r} 1/s: "
                          "allowed 9 numbers (row-major du_i/dx_j)")
    if config.fluid.flow != "linear" and any(config.fluid.velocity_gradient):
        raise ConfigError(f"fluid.velocity_gradient = {config.fluid.velocity_gradient!r} 1/s: "
                          "allowed all zero unless fluid.flow = 'linear'")
    if config.forces.lift != "none" and (config.wall.enabled
                                         or config.motion.kind != "free"):
        raise ConfigError(f"forces.lift = {config.forces.lift!r}: allowed 'none' with [wall] "
                          "enabled or a prescribed [motion] (lift acts on free particles)")
    if config.fluid.flow == "oscillating" and config.fluid.angular_frequency <= 0:
        raise ConfigError(f"fluid.angular_frequency = {config.fluid.angular_frequency!r} rad/s:"
                          " allowed > 0 for fluid.flow = 'oscillating'")
    if config.forces.history_model:
        check_choice("forces.history_model", config.forces.history_model,
                tuple(HISTORY_MODELS.names()))
        if config.forces.set != "all" and config.forces.history_model != "none":
            raise ConfigError(f"forces.history_model = {config.forces.history_model!r}: "
                              "allowed only with forces.set = 'all' (or 'none')")
    name, opts = history_options(config.forces, steps=1)
    if name is not None:
        try:
            make_history_model(name, **opts)
        except (KeyError, ValueError) as exc:
            key = str(exc.args[0]).split(" ", 1)[0]
            field_name = {"variant": "reduced_variant",
                          "sampling": "reduced_sampling"}.get(key, key)
            raise ConfigError(f"forces.{field_name}: {exc.args[0]} (history model "
                              f"{name!r})") from None
    if config.motion.kind == "oscillating":
        for key in ("amplitude", "angular_frequency"):
            if getattr(config.motion, key) <= 0:
                raise ConfigError(f"motion.{key} = {getattr(config.motion, key)!r} "
                                  f"{'m' if key == 'amplitude' else 'rad/s'}: allowed > 0 for "
                                  "motion.kind = 'oscillating'")
        if config.fluid.flow != "quiescent" or config.wall.enabled:
            raise ConfigError("motion.kind = 'oscillating': needs fluid.flow = 'quiescent' and "
                              "no [wall] (the prescribed motion has no equation of motion)")
    if config.wall.enabled:
        if config.fluid.flow != "quiescent":
            raise ConfigError(f"fluid.flow = {config.fluid.flow!r}: allowed 'quiescent' with "
                              "[wall] enabled")
        if not any(config.gravity):
            raise ConfigError("gravity = [0, 0, 0] m/s^2: [wall] needs gravity (the floor's "
                              "normal is -gravity)")
    elif config.forces.activate_at_contact:
        raise ConfigError("forces.activate_at_contact = true: needs [wall] enabled = true")
    if config.time.dt is not None and config.time.dt > config.time.end_time:
        raise ConfigError(f"time.dt = {config.time.dt!r} s: allowed <= time.end_time = "
                          f"{config.time.end_time!r} s")
