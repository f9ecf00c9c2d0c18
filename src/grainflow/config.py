"""Case configuration: dataclasses, TOML loading, ``--set`` overrides and checks.

The TOML case file is a serialisation of these dataclasses: table keys are the field names.
Unknown keys are errors with a 'did you mean' suggestion, and values are checked for physical
sense; every message names the key, the value, the unit and the allowed range.

Units are SI throughout (m, s, kg, N, Pa).
"""

from __future__ import annotations

import dataclasses
import difflib
import math
import tomllib
import typing
from dataclasses import dataclass, field

from grainflow.dem.integrators import INTEGRATORS
from grainflow.errors import ConfigError, check_choice
from grainflow.io.case_text import to_toml  # noqa: F401 (part of the case-file API)
from grainflow.physics.contact import (NEEDS_ELASTIC_MODULI, NORMAL_LAWS, ROLLING_LAWS,
                                      TANGENTIAL_LAWS)


def _q(unit="-", low=None, high=None, low_open=False, high_open=False, note=""):
    """Field metadata: unit and allowed range (inclusive unless *_open)."""
    return {"unit": unit, "low": low, "high": high, "low_open": low_open,
            "high_open": high_open, "note": note}


def spec(default, unit="-", low=None, high=None, low_open=False, high_open=False, note=""):
    meta = _q(unit, low, high, low_open, high_open, note)
    if isinstance(default, list):
        return field(default_factory=lambda: list(default), metadata=meta)
    return field(default=default, metadata=meta)


@dataclass
class MaterialConfig:
    """A solid material (``[[materials]]``)."""

    name: str = "particle"
    density: float = spec(2500.0, "kg/m^3", 0.0, None, low_open=True)
    youngs_modulus: float = spec(0.0, "Pa", 0.0, None,
                                 note="0 = unset; needed by hertz and model B")
    poisson_ratio: float = spec(0.3, "-", -1.0, 0.5, low_open=True, high_open=True)


@dataclass
class PairConfig:
    """Contact parameters overriding ``[contact]`` for one material pair (``[[contact.pairs]]``)."""

    materials: list[str] = field(default_factory=list)
    normal_stiffness: typing.Optional[float] = spec(None, "N/m", 0.0, None, low_open=True)
    tangential_stiffness: typing.Optional[float] = spec(None, "N/m", 0.0, None)
    restitution_coefficient: typing.Optional[float] = spec(None, "-", 0.0, 1.0)
    friction_coefficient: typing.Optional[float] = spec(None, "-", 0.0, None)
    rolling_friction_coefficient: typing.Optional[float] = spec(None, "-", 0.0, None)
    tangential_restitution: typing.Optional[float] = spec(None, "-", -1.0, 1.0)
    tangential_damping_ratio: typing.Optional[float] = spec(None, "-", 0.0, None)


@dataclass
class ContactConfig:
    """Contact laws and their default parameters (``[contact]``)."""

    normal_model: str = "linear"
    tangential_model: str = "A-limited"
    rolling_model: str = "none"
    normal_stiffness: float = spec(800.0, "N/m", 0.0, None, low_open=True)
    tangential_stiffness: typing.Optional[float] = spec(
        None, "N/m", 0.0, None, note="unset = normal_stiffness (the dissertation's choice)")
    restitution_coefficient: float = spec(0.84, "-", 0.0, 1.0)
    friction_coefficient: float = spec(0.35, "-", 0.0, None)
    rolling_friction_coefficient: float = spec(0.0, "-", 0.0, None)
    tangential_restitution: float = spec(0.0, "-", -1.0, 1.0,
                                         note="beta_0 of model D and of hard spheres")
    tangential_damping_ratio: typing.Optional[float] = spec(
        None, "-", 0.0, None, note="zeta_t of the tangential dashpot eta_t = 2 zeta_t "
                                   "sqrt(m* k_t); unset = alpha sqrt(m* k_t) with the normal "
                                   "damping factor alpha of the restitution")
    clip_normal_force: bool = spec(
        False, note="clip the normal force (spring + dashpot) at zero, so that a damped "
                    "contact never pulls, with the damping recalibrated for the clip; default "
                    "false: the law's force, tensile at the end of a damped contact")
    collision_model: str = spec("soft_sphere", note="soft_sphere | hard_sphere")
    restitution_model: str = spec("constant", note="hard_sphere: constant | thornton")
    yield_pressure: float = spec(0.0, "Pa", 0.0, None,
                                 note="limiting contact pressure p_y of restitution_model = "
                                      "'thornton'")
    max_collision_sweeps: int = spec(20000, "-", 1, None,
                                     note="hard_sphere: bound on collision sweeps per step "
                                          "(settled beds of ~20 layers need thousands)")
    collision_overlap_tolerance: float = spec(
        1e-3, "-", 0.0, 0.1, low_open=True,
        note="hard_sphere: overlaps below this x (r_i + r_j) are not collisions")
    pairs: list[PairConfig] = field(default_factory=list)


@dataclass
class DomainConfig:
    """Simulation box (``[domain]``)."""

    lower: list[float] = spec([0.0, 0.0, 0.0], "m")
    upper: list[float] = spec([0.1, 0.1, 0.1], "m")
    periodic: list[bool] = field(default_factory=lambda: [False, False, False])
    walls: typing.Optional[list[str]] = spec(
        None, note="faces with plane walls, from x-, x+, y-, y+, z-, z+; unset = every "
                   "non-periodic face")
    wall_material: str = spec("", note="unset = the first material")
    rigid_walls: bool = spec(False, note="the face walls have infinite stiffness: their "
                                         "contacts use the particle's moduli / stiffness alone")


@dataclass
class WallConfig:
    """An extra wall (``[[walls]]``): ``kind = "plane"`` or ``"box"``."""

    kind: str = "plane"
    point: list[float] = spec([0.0, 0.0, 0.0], "m")
    normal: list[float] = spec([0.0, 1.0, 0.0], "-")
    lower: list[float] = spec([0.0, 0.0, 0.0], "m")
    upper: list[float] = spec([0.0, 0.0, 0.0], "m")
    side: str = spec("outside", note="box: particles 'inside' or 'outside'")
    material: str = ""
    rigid: bool = spec(False, note="infinite stiffness: the contacts use the particle's "
                                   "moduli / stiffness alone (hertz and linear laws)")


@dataclass
class InsertConfig:
    """One insertion (``[[particles.insert]]``)."""

    method: str = spec("random", note="random | cubic | fcc | file")
    count: int = spec(100, "-", 0, None, note="lattice and file: 0 = all points / rows")
    diameter: float = spec(3.256e-3, "m", 0.0, None, low_open=True)
    diameter_max: typing.Optional[float] = spec(None, "m", 0.0, None, low_open=True,
                                                note="uniform size distribution up to this")
    material: str = ""
    region_lower: typing.Optional[list[float]] = spec(None, "m", note="unset = domain")
    region_upper: typing.Optional[list[float]] = spec(None, "m", note="unset = domain")
    spacing: float = spec(1.0, "-", 0.5, None, note="lattice spacing / diameter")
    velocity: list[float] = spec([0.0, 0.0, 0.0], "m/s")
    angular_velocity: list[float] = spec([0.0, 0.0, 0.0], "rad/s")
    file: str = spec("", note="method = 'file': a CSV (header x, y, z[, diameter | radius, vx, "
                              "vy, vz, wx, wy, wz, material]) or HDF5 file of positions, e.g. "
                              "another run's particles.h5 (its last snapshot); columns it "
                              "lacks take this table's values")


@dataclass
class ParticlesConfig:
    """Initial particles (``[particles]``)."""

    insert: list[InsertConfig] = field(default_factory=list)
    initial_overlap_limit: float = spec(0.02, "-", 0.0, 0.5,
                                        note="largest overlap at start, fraction of diameter")


@dataclass
class TimeConfig:
    """Time stepping (``[time]``)."""

    end_time: float = spec(0.5, "s", 0.0, None, low_open=True)
    dt: typing.Optional[float] = spec(None, "s", 0.0, None, low_open=True,
                                      note="unset = collision_time / steps_per_collision")
    steps_per_collision: float = spec(15.0, "-", 10.0, None,
                                      note="dt must resolve the collision time by >= 10 steps")
    integrator: str = spec("velocity_verlet", note="euler | velocity_verlet")
    impact_velocity: float = spec(1.0, "m/s", 0.0, None, low_open=True,
                                  note="velocity scale for the Hertz collision time")


@dataclass
class NeighborConfig:
    """Neighbour search (``[neighbors]``)."""

    skin: typing.Optional[float] = spec(None, "m", 0.0, None, low_open=True,
                                        note="unset = 0.15 x smallest diameter")
    sort_every: int = spec(20, "-", 0, None, note="reorder by cell every N rebuilds (0: never)")
    #: skip the tests of pairs and walls that cannot touch yet (exact: same forces)
    skip_tests: bool = True
    skin_min: typing.Optional[float] = spec(None, "m", 0.0, None, low_open=True,
                                            note="smallest per-particle skin (unset = skin)")
    skin_lookahead: float = spec(0.0, "s", 0.0, None,
                                 note="per-particle skins clip(2 |v| tau, skin_min, skin); "
                                      "0 = one skin for all")


@dataclass
class KernelConfig:
    """Compilation options of the force kernels (``[kernels]``)."""

    fastmath: bool = False


@dataclass
class RunScheduleConfig:
    """The checkpoint, progress and plot schedules that every ``[output]`` table shares."""

    checkpoint_interval: float = spec(0.0, "s", 0.0, None, note="0 = only on wall-clock schedule")
    checkpoint_wall_interval: float = spec(600.0, "s (wall)", 0.0, None, low_open=True,
                                           note="wall time between checkpoints after the first")
    checkpoint_first_wall: float = spec(60.0, "s (wall)", 0.0, None,
                                        note="the first checkpoint after this much wall time "
                                             "of stepping; 0 = after checkpoint_wall_interval")
    progress_interval: float = spec(5.0, "s (wall)", 0.0, None, low_open=True)
    plot: bool = True


@dataclass
class OutputConfig(RunScheduleConfig):
    """Output schedules (``[output]``); intervals in simulated seconds unless noted."""

    snapshot_interval: float = spec(0.05, "s", 0.0, None, note="0 = first and last only")
    timeseries_interval: float = spec(0.005, "s", 0.0, None, low_open=True)
    contact_trace: list[list[typing.Any]] = spec(
        [], note="contacts whose force is written at every step they touch to "
                 "contact_trace.csv: [i, j] a particle pair, [i, \"y-\"] particle i and the "
                 "wall on that domain face (particle ids as in the snapshots)")


@dataclass
class SafetyConfig:
    """Instability bounds (``[safety]``)."""

    max_overlap_fraction: float = spec(0.1, "-", 0.0, 1.0, low_open=True,
                                       note="stop when an overlap exceeds this x diameter")


@dataclass
class ParallelConfig:
    """The domain decomposition of a run under ``mpiexec -n N`` (``[parallel]``,
    docs/parallel.md); a run on one process ignores it."""

    decomposition: list[int] = spec(
        [], "-", 1, None, note="blocks per axis [PX, PY, PZ] with PX PY PZ = N ranks; [] = "
                               "automatic; grainflow run --decomposition overrides it")
    rebalance_every: int = spec(
        100, "coupled steps", 0, None,
        note="coupled runs: steps between two checks of the blocks' load balance (and one "
             "at the first step); 0 = the blocks stay where they start")
    rebalance_above: float = spec(
        0.05, "-", 0.0, None,
        note="coupled runs: the fluid blocks' split positions move after the cells and "
             "particles when the load imbalance max/mean - 1 exceeds this (DEM runs move "
             "theirs at neighbour rebuilds past 0.25)")


@dataclass
class CaseConfig:
    """A whole case."""

    name: str = "case"
    description: str = ""
    seed: int = 12345
    gravity: list[float] = spec([0.0, -9.81, 0.0], "m/s^2")
    domain: DomainConfig = field(default_factory=DomainConfig)
    materials: list[MaterialConfig] = field(default_factory=lambda: [MaterialConfig()])
    contact: ContactConfig = field(default_factory=ContactConfig)
    walls: list[WallConfig] = field(default_factory=list)
    particles: ParticlesConfig = field(default_factory=ParticlesConfig)
    time: TimeConfig = field(default_factory=TimeConfig)
    neighbors: NeighborConfig = field(default_factory=NeighborConfig)
    kernels: KernelConfig = field(default_factory=KernelConfig)
    output: OutputConfig = field(default_factory=OutputConfig)
    safety: SafetyConfig = field(default_factory=SafetyConfig)
    parallel: ParallelConfig = field(default_factory=ParallelConfig)


# ---------------------------------------------------------------------- dict <-> dataclass
def _convert(tp, value, key):
    if tp is typing.Any:  # checked by the consumer (output.contact_trace)
        return value
    origin = typing.get_origin(tp)
    if origin is typing.Union:
        args = [a for a in typing.get_args(tp) if a is not type(None)]
        if value is None:
            return None
        return _convert(args[0], value, key)
    if dataclasses.is_dataclass(tp):
        if not isinstance(value, dict):
            raise ConfigError(f"{key}: expected a table, got {value!r}")
        return from_dict(tp, value, key)
    if origin is list:
        (inner,) = typing.get_args(tp)
        if not isinstance(value, list):
            raise ConfigError(f"{key} = {value!r}: expected a list")
        return [_convert(inner, v, f"{key}[{k}]") for k, v in enumerate(value)]
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(f"{key} = {value!r}: expected a number")
        return float(value)
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            if isinstance(value, float) and value.is_integer():
                return int(value)
            raise ConfigError(f"{key} = {value!r}: expected an integer")
        return value
    if tp is bool:
        if not isinstance(value, bool):
            raise ConfigError(f"{key} = {value!r}: expected true or false")
        return value
    if tp is str:
        if not isinstance(value, str):
            raise ConfigError(f"{key} = {value!r}: expected a string")
        return value
    raise TypeError(f"unsupported config type {tp} at {key}")


def from_dict(cls, data, prefix=""):
    """Build dataclass ``cls`` from a nested dict; unknown keys raise ConfigError."""
    hints = typing.get_type_hints(cls)
    names = [f.name for f in dataclasses.fields(cls)]
    kwargs = {}
    for key, value in data.items():
        full = f"{prefix}.{key}" if prefix else key
        if key not in hints:
            close = difflib.get_close_matches(key, names, n=1)
            hint = f"; did you mean {close[0]!r}?" if close else ""
            raise ConfigError(f"unknown key {full!r}{hint} (allowed: {', '.join(names)})")
        kwargs[key] = _convert(hints[key], value, full)
    return cls(**kwargs)


def parse_value(text):
    """Parse a ``--set`` value as a TOML literal; bare words are strings."""
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text


def _list_index(assignment, path, node, part, last):
    """The index ``part`` into the list ``node`` at ``path``; one past the end appends an
    item (not for the last part of the key, a list of values)."""
    value = assignment.split("=", 1)[1].strip()
    try:
        index = int(part)
    except ValueError:
        tables = any(isinstance(item, dict) for item in node)
        example = f"{path}.0.{part}={value}" if tables else f"{path}.0={value}"
        raise ConfigError(f"--set {assignment!r}: {path} is a list "
                          f"({'of tables' if tables else 'of values'}); address an item by "
                          f"its index, e.g. --set {example}") from None
    top = len(node) - 1 if last else len(node)
    if not 0 <= index <= top:
        allowed = f"0..{top}" if top >= 0 else "none"
        extra = f"; {len(node)} adds an item" if not last else ""
        raise ConfigError(f"--set {assignment!r}: {path} has {len(node)} item(s), index "
                          f"{index} is out of range (allowed {allowed}{extra})")
    return index


def apply_override(data, assignment):
    """Apply ``section.key=value`` (list items by index: ``materials.0.density=2600``;
    the index one past the end adds an item, ``particles.insert.1.count=10``)."""
    if "=" not in assignment:
        raise ConfigError(f"--set {assignment!r}: expected section.key=value")
    path, text = assignment.split("=", 1)
    parts = path.strip().split(".")
    if not all(parts):
        raise ConfigError(f"--set {assignment!r}: empty key in {path.strip()!r}; expected "
                          f"section.key=value")
    node = data
    for depth, part in enumerate(parts[:-1]):
        here = ".".join(parts[:depth]) or "the case"
        if isinstance(node, list):
            index = _list_index(assignment, here, node, part, last=False)
            if index == len(node):
                node.append({})
            node = node[index]
            if not isinstance(node, dict):
                raise ConfigError(f"--set {assignment!r}: {here}.{index} is a value, not a "
                                  f"table; set it as {here}.{index}=...")
        elif isinstance(node, dict):
            node = node.setdefault(part, {})
        else:
            raise ConfigError(f"--set {assignment!r}: {here} is a value, not a table; set it "
                              f"as {here}=...")
    if isinstance(node, list):
        index = _list_index(assignment, ".".join(parts[:-1]), node, parts[-1], last=True)
        node[index] = parse_value(text.strip())
    elif isinstance(node, dict):
        node[parts[-1]] = parse_value(text.strip())
    else:
        here = ".".join(parts[:-1])
        raise ConfigError(f"--set {assignment!r}: {here} is a value, not a table; set it as "
                          f"{here}=...")
    return data


def load_dem_config(data):
    """The checked CaseConfig of a DEM case from a dict (a parsed TOML file, overrides
    applied, without its ``kind``; not modified, but its lists may be shared with the result:
    ``grainflow.cases.load_config`` passes its own copy); ``load_config`` dispatches on the
    kind."""
    config = from_dict(CaseConfig, data)
    check_ranges(config)
    check_consistency(config)
    return config


# ---------------------------------------------------------------------- checks
def _describe_range(meta):
    low, high = meta["low"], meta["high"]
    lo = "" if low is None else (f"> {low}" if meta["low_open"] else f">= {low}")
    hi = "" if high is None else (f"< {high}" if meta["high_open"] else f"<= {high}")
    return " and ".join(s for s in (lo, hi) if s)


def _in_range(value, meta):
    low, high = meta["low"], meta["high"]
    if not math.isfinite(value):
        return False
    if low is not None and (value < low or (meta["low_open"] and value == low)):
        return False
    if high is not None and (value > high or (meta["high_open"] and value == high)):
        return False
    return True


def check_ranges(obj, prefix=""):
    """Check every numeric field against its declared range (recursively)."""
    for f in dataclasses.fields(obj):
        value = getattr(obj, f.name)
        key = f"{prefix}.{f.name}" if prefix else f.name
        meta = f.metadata
        if dataclasses.is_dataclass(value):
            check_ranges(value, key)
        elif isinstance(value, list) and value and dataclasses.is_dataclass(value[0]):
            for k, item in enumerate(value):
                check_ranges(item, f"{key}[{k}]")
        elif meta and (meta.get("low") is not None or meta.get("high") is not None):
            values = value if isinstance(value, list) else [value]
            for v in values:
                if v is not None and not _in_range(v, meta):
                    raise ConfigError(
                        f"{key} = {value!r} {meta['unit']}: allowed {_describe_range(meta)}"
                        + (f" ({meta['note']})" if meta["note"] else ""))


def check_trace_entry(key, entry, faces):
    """One ``output.contact_trace`` item: ``[i, j]`` (particle ids, i != j) or ``[i, face]``."""
    def particle(v):
        return isinstance(v, int) and not isinstance(v, bool) and v >= 0
    if not (isinstance(entry, list) and len(entry) == 2 and particle(entry[0])
            and (particle(entry[1]) and entry[1] != entry[0] or entry[1] in faces)):
        raise ConfigError(f"{key} = {entry!r}: expected [i, j] (two different particle ids "
                          f">= 0) or [i, face] with a face {', '.join(faces)}")


def check_consistency(config):
    """Cross-field checks that need no particles (names, lists, shapes)."""
    for registry, key in ((NORMAL_LAWS, "contact.normal_model"),
                          (TANGENTIAL_LAWS, "contact.tangential_model"),
                          (ROLLING_LAWS, "contact.rolling_model")):
        try:
            registry.get(getattr(config.contact, key.split(".")[1]), key)
        except KeyError as exc:
            raise ConfigError(exc.args[0]) from None
    blocks = config.parallel.decomposition
    if blocks and len(blocks) != 3:
        raise ConfigError(f"parallel.decomposition = {blocks!r}: allowed three integers >= 1 "
                          f"[PX, PY, PZ], or [] (automatic)")
    c = config.contact
    check_choice("contact.collision_model", c.collision_model, ("soft_sphere", "hard_sphere"))
    check_choice("contact.restitution_model", c.restitution_model, ("constant", "thornton"))
    if c.restitution_model == "thornton":
        if c.collision_model != "hard_sphere":
            raise ConfigError(f"contact.restitution_model = 'thornton': only used with "
                              f"contact.collision_model = 'hard_sphere', got "
                              f"{c.collision_model!r}")
        if c.yield_pressure <= 0.0:
            raise ConfigError(f"contact.yield_pressure = {c.yield_pressure} Pa: must be > 0 "
                              f"for contact.restitution_model = 'thornton'")
        for k, m in enumerate(config.materials):
            if m.youngs_modulus <= 0:
                raise ConfigError(f"materials[{k}].youngs_modulus = {m.youngs_modulus} Pa: "
                                  f"must be > 0 for contact.restitution_model = 'thornton'")
    if config.time.integrator not in INTEGRATORS:
        raise ConfigError(f"time.integrator = {config.time.integrator!r}: allowed "
                          f"{', '.join(INTEGRATORS)}")
    if not config.materials:
        raise ConfigError("materials: at least one [[materials]] table is needed")
    names = [m.name for m in config.materials]
    if len(set(names)) != len(names):
        raise ConfigError(f"materials: names must be unique, got {names}")
    needs = {config.contact.normal_model, config.contact.tangential_model} & NEEDS_ELASTIC_MODULI
    if needs:
        for k, m in enumerate(config.materials):
            if m.youngs_modulus <= 0:
                raise ConfigError(
                    f"materials[{k}].youngs_modulus = {m.youngs_modulus} Pa: must be > 0 for "
                    f"{' and '.join(sorted(needs))}")
    d = config.domain
    for key in ("lower", "upper", "periodic"):
        if len(getattr(d, key)) != 3:
            raise ConfigError(f"domain.{key} = {getattr(d, key)!r}: needs 3 components")
    for axis in range(3):
        if d.upper[axis] <= d.lower[axis]:
            raise ConfigError(f"domain.upper = {d.upper} m: must exceed domain.lower = {d.lower} "
                              f"m on every axis")
    faces = ("x-", "x+", "y-", "y+", "z-", "z+")
    for face in d.walls or []:
        if face not in faces:
            raise ConfigError(f"domain.walls: {face!r} is not a face; allowed {', '.join(faces)}")
        if d.periodic[faces.index(face) // 2]:
            raise ConfigError(f"domain.walls: face {face!r} is on a periodic axis")
    for k, entry in enumerate(config.output.contact_trace):
        check_trace_entry(f"output.contact_trace[{k}]", entry, faces)
    for label, mat in [("domain.wall_material", d.wall_material)] + [
            (f"walls[{k}].material", w.material) for k, w in enumerate(config.walls)] + [
            (f"particles.insert[{k}].material", s.material)
            for k, s in enumerate(config.particles.insert)] + [
            (f"contact.pairs[{k}].materials", m) for k, p in enumerate(config.contact.pairs)
            for m in p.materials]:
        if mat and mat not in names:
            raise ConfigError(f"{label} = {mat!r}: unknown material; allowed {', '.join(names)}")
    for k, p in enumerate(config.contact.pairs):
        if len(p.materials) != 2:
            raise ConfigError(f"contact.pairs[{k}].materials = {p.materials!r}: needs two names")
    for k, w in enumerate(config.walls):
        if w.kind not in ("plane", "box"):
            raise ConfigError(f"walls[{k}].kind = {w.kind!r}: allowed plane, box")
        if w.kind == "box" and w.side not in ("inside", "outside"):
            raise ConfigError(f"walls[{k}].side = {w.side!r}: allowed inside, outside")
    for k, s in enumerate(config.particles.insert):
        if s.method not in ("random", "cubic", "fcc", "file"):
            raise ConfigError(f"particles.insert[{k}].method = {s.method!r}: allowed random, "
                              "cubic, fcc, file")
        if s.method == "file" and not s.file:
            raise ConfigError(f"particles.insert[{k}].file = '': method = 'file' needs the "
                              f"path of a CSV or HDF5 file of particle positions")
        if s.method != "file" and s.file:
            raise ConfigError(f"particles.insert[{k}].file = {s.file!r}: only read with "
                              f"method = 'file' (the method is {s.method!r})")
        if s.diameter_max is not None and s.diameter_max < s.diameter:
            raise ConfigError(f"particles.insert[{k}].diameter_max = {s.diameter_max} m: must be "
                              f">= diameter = {s.diameter} m")
    if len(config.gravity) != 3:
        raise ConfigError(f"gravity = {config.gravity!r} m/s^2: needs 3 components")
