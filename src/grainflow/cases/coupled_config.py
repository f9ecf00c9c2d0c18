"""Case configuration of coupled CFD-DEM runs (``kind = "cfd-dem"``).

A coupled case file is a DEM case file (``grainflow.config.CaseConfig``: domain, materials,
contact, walls, particles, time, output ...) plus three tables:

``[fluid]``
    grid cells, fluid properties and the boundary condition of each face; the fluid domain
    is the DEM domain (``domain.lower`` .. ``domain.upper``).
``[coupling]``
    mode, drag law, sub-steps, void-fraction mapper, momentum exchange.
``[[probes]]``
    pressure probes recorded in ``timeseries.csv`` (columns ``p_<name>`` [Pa]).
``[[fluid.solids]]``
    solid obstacles (ribs, baffles) as boxes ``lower`` .. ``upper`` [m]: the fluid cells they
    cover are blocked (no-slip faces, no flux: ``fluid.solver``, "Solid obstacles"), each
    corner snapped to the nearest grid line (a warning names the moved ones), and the DEM
    gets the snapped box as an ``outside`` box wall of ``material`` (unset: the wall
    material).

``time.dt`` is the particle step dt_p; the coupled step is ``coupling.substeps * dt_p``, one
fluid step, or several (up to ``substeps``) where its CFL number would exceed
``coupling.cfl_target`` (``coupling.coupled``, fluid step control).

Example (the SSCP-I bed, ``grainflow show-config sscp1``)::

    kind = "cfd-dem"
    [fluid]
    cells = [40, 100, 6]
    density = 1.205
    dynamic_viscosity = 1.8e-5
    y_lower = "inflow"
    y_upper = "outflow"
    inflow_velocity = [0.0, 2.19, 0.0]
    les = "dynamic-smagorinsky"
    [coupling]
    mode = "full"
    substeps = 10
"""

from __future__ import annotations

import copy
import typing
from dataclasses import dataclass, field

from grainflow.cases.sediment_channel.channel import check_sediment_config
from grainflow.config import CaseConfig, ConfigError, apply_override, check_choice, \
    check_consistency, check_ranges, from_dict, spec
from grainflow.coupling.coupled import EXCHANGES, MODES, SUBSTEP_DRAG
from grainflow.coupling.point_forces import HISTORY_MODELS, LIFT_MODELS
from grainflow.fluid.les import LES_MODELS
from grainflow.fluid.prescribed import FLOWS, PrescribedFlow
from grainflow.fluid.projection import INTERPOLATIONS
from grainflow.numerics.grids import GridError, WallRefined, check_faces
from grainflow.physics.dense_drag import DENSE_DRAG_LAWS
from grainflow.registry import choices

FACE_KINDS = choices("fluid_face", {
    "wall": "no slip, no flux", "free-slip": "zero shear stress, no flux",
    "periodic": "both faces of the axis wrap",
    "inflow": "prescribed superficial velocity", "outflow": "zero normal gradient"})
LES_NAMES = tuple(LES_MODELS.names())


@dataclass
class SolidConfig:
    """A solid obstacle of the fluid grid (``[[fluid.solids]]``), also a DEM box wall."""

    lower: list[float] = spec([0.0, 0.0, 0.0], "m", note="lower corner (snapped to grid lines)")
    upper: list[float] = spec([0.0, 0.0, 0.0], "m", note="upper corner (snapped to grid lines)")
    material: str = spec("", note="DEM wall material; unset = domain.wall_material")
    rigid: bool = spec(False, note="infinite stiffness of the DEM box wall")


@dataclass
class FluidConfig:
    """Continuous phase: grid, properties, boundaries (faces: wall | free-slip | periodic |
    inflow | outflow), LES, pressure solve."""

    cells: list[int] = spec([10, 10, 10], "-", 1, None)
    density: float = spec(1.205, "kg/m^3", 0.0, None, low_open=True)
    dynamic_viscosity: float = spec(1.8e-5, "Pa s", 0.0, None, low_open=True)
    x_lower: str = "wall"
    x_upper: str = "wall"
    y_lower: str = "wall"
    y_upper: str = "wall"
    z_lower: str = "wall"
    z_upper: str = "wall"
    inflow_velocity: list[float] = spec([0.0, 0.0, 0.0], "m/s",
                                        note="superficial velocity through inflow faces")
    inflow_ramp_time: float = spec(
        0.0, "s", 0.0, None, note="inflow velocity raised linearly from 0 over this time "
                                  "(0: full from the start); the fluid then starts at rest")
    body_force: list[float] = spec([0.0, 0.0, 0.0], "N/m^3",
                                   note="mean pressure gradient -dP/dx of a periodic channel")
    bulk_velocity: typing.Optional[float] = spec(
        None, "m/s", note="hold the box-mean superficial velocity along bulk_velocity_axis "
                          "(periodic) by a uniform body force found each step; unset: none")
    bulk_velocity_axis: int = spec(0, "-", 0, 2, note="axis of bulk_velocity")
    les: str = spec("none", note="none | smagorinsky | vreman | dynamic-smagorinsky")
    smagorinsky_constant: float = spec(0.1, "-", 0.0, 0.5,
                                       note="C_s of smagorinsky and vreman (c = 2.5 C_s^2)")
    van_driest_a_plus: float = spec(0.0, "-", 0.0, None,
                                    note="smagorinsky: van Driest damping constant A+ "
                                         "(usual 26; 0: no damping)")
    interpolation: str = spec("mean", note="mean (energy-conserving on stretched grids) | "
                                           "linear (the scheme before 0.2)")
    pressure_model: str = spec("B", note="Gidaspow model B (default) or A")
    pressure_tolerance: float = spec(1e-6, "-", 0.0, 1.0, low_open=True, high_open=True)
    time_scheme: str = spec("ab2cn", note="ab2cn | heun")
    initial_velocity: typing.Optional[list[float]] = spec(
        None, "m/s", note="unset: the superficial inflow velocity / eps (uniform)")
    initial_perturbation: float = spec(
        0.0, "-", 0.0, None, note="relative amplitude of seeded random perturbations added to "
                                  "the initial velocity (x |initial velocity|); the first "
                                  "projection removes their divergence")
    x_first_width: typing.Optional[float] = spec(
        None, "m", 0.0, None, low_open=True,
        note="wall-refined x axis: x_uniform_cells cells of this width at the lower face, "
             "then geometric growth (numerics.grids.WallRefined); unset = uniform")
    x_uniform_cells: int = spec(0, "-", 0, None, note="see x_first_width")
    y_first_width: typing.Optional[float] = spec(
        None, "m", 0.0, None, low_open=True,
        note="wall-refined y axis (lower wall), e.g. 2e-4 with y_uniform_cells = 20 for the "
             "sediment channel; unset = uniform")
    y_uniform_cells: int = spec(0, "-", 0, None, note="see y_first_width")
    z_first_width: typing.Optional[float] = spec(
        None, "m", 0.0, None, low_open=True, note="wall-refined z axis; unset = uniform")
    z_uniform_cells: int = spec(0, "-", 0, None, note="see z_first_width")
    x_faces: typing.Optional[list[float]] = spec(
        None, "m", note="explicit x face coordinates: cells[0] + 1 numbers rising strictly "
                        "from domain.lower[0] to domain.upper[0] (any clustering, e.g. at both "
                        "walls and at a rib's faces); unset = uniform or x_first_width")
    y_faces: typing.Optional[list[float]] = spec(None, "m", note="see x_faces")
    z_faces: typing.Optional[list[float]] = spec(None, "m", note="see x_faces")
    snapshot_fields: bool = True
    solids: list[SolidConfig] = field(default_factory=list)
    prescribed: str = spec(
        "none", note="none (the fluid is solved) | quiescent | uniform | oscillating | "
                     "linear: the fluid velocity given in closed form (fluid.prescribed), "
                     "for coupling.mode = 'one-way'")
    prescribed_velocity: list[float] = spec(
        [0.0, 0.0, 0.0], "m/s", note="prescribed flow: U0, the uniform velocity, the "
                                     "oscillation amplitude or the linear flow's u at x = 0")
    prescribed_angular_frequency: float = spec(
        0.0, "rad/s", 0.0, None, note="prescribed oscillating flow: u = U0 sin(omega t)")
    prescribed_velocity_gradient: list[float] = spec(
        [0.0] * 9, "1/s", note="prescribed linear flow: u = U0 + A x, A_ij = du_i/dx_j as 9 "
                               "numbers, row by row (simple shear u = G y: A_xy = G)")


@dataclass
class CouplingConfig:
    """Fluid-particle coupling (models.md 3)."""

    mode: str = spec("full", note="full | partial | revised-partial-interstitial | "
                                  "revised-partial-flux | one-way")
    drag_law: str = spec("gidaspow-blend", note="grainflow list dense_drag_law")
    substeps: int = spec(10, "-", 1, None,
                         note="particle steps per coupled step (dt = substeps time.dt); the "
                              "fluid takes one step per coupled step, or several where the "
                              "flow is fast (cfl_target)")
    cfl_target: float = spec(
        0.5, "-", 0.0, None, low_open=True,
        note="fluid CFL number kept by splitting the coupled step into up to substeps fluid "
             "steps; AB2 with central advection grows grid-scale modes by 2.7 % per step "
             "at 0.5 (numerics.time_stability)")
    cfl_limit: float = spec(
        1.0, "-", 0.0, None, low_open=True,
        note="the run stops (with a checkpoint) when a fluid step ends above this CFL "
             "number; AB2 grows grid-scale modes by 52 % per step at 1")
    mapper: str = spec("single", note="single (vertex weighting) | dual (particle grid)")
    particle_cell_size: typing.Optional[float] = spec(
        None, "m", 0.0, None, low_open=True,
        note="dual grid cell; unset = 3 mean diameters of the original particles (with "
             "parcels 3 d, not 3 l d: the dissertation's l = 2 runs)")
    exchange: str = spec("implicit", note="implicit (sink in u, source so that the fluid gets "
                                          "the particles' reaction) | implicit-cell (sink "
                                          "about the cell velocity only: loses momentum where "
                                          "u varies inside the deposition stencil) | explicit "
                                          "(exactly conservative, lagged)")
    substep_drag: str = spec(
        "resample", note="resample (interpolate at each sub-step's positions and evaluate "
                         "the drag law anew) | frozen (drag coefficient, eps_p, buoyancy and "
                         "the fluid velocity at the positions of the fluid step's start, "
                         "linear in time; only the particle velocity changes per sub-step: "
                         "faster, an O(dt_f) change of the coefficient)")
    min_fluid_fraction: float = spec(0.2, "-", 0.0, 1.0, low_open=True, high_open=True)
    fixed_particles: bool = False
    parcel_factor: float = spec(
        1.0, "-", 1.0, None,
        note="representative particles (models.md 3.7): the [[particles.insert]] tables give "
             "the original particles; parcels of diameter l d hold n_p = l^3 of them "
             "(count / l^3 parcels), stiffness and damping x n_p, drag = n_p x the drag of "
             "one original particle")
    added_mass: bool = spec(False, note="added mass c_m rho_f V (Du/Dt - dv/dt), c_m = 0.5 "
                                        "(coupling.point_forces)")
    fluid_stress: bool = spec(False, note="undisturbed-flow force rho_f V Du/Dt (model B only)")
    lift: str = spec("none", note="none | saffman-mei | magnus | saffman-mei+magnus")
    history_model: str = spec("none", note="none | basset | mei-adrian | window | reduced")
    history_capacity: int = spec(10000, "-", 1, None,
                                 note="stored increments of basset / mei-adrian (>= the run's "
                                      "DEM steps) and the window's ring buffer")


@dataclass
class ProbeConfig:
    """A pressure probe: the trilinear pressure at ``point`` [m], timeseries column
    ``p_<name>`` [Pa] (with the hydrostatic part)."""

    name: str = "probe"
    point: list[float] = spec([0.0, 0.0, 0.0], "m")


@dataclass
class SedimentConfig:
    """Open-channel sediment transport (``[sediment]``, ``cases.sediment_channel.channel``): with
    ``case`` = 1..10 (``sediment_cases.csv``) or a ``friction_velocity`` the builder drives the
    channel with the mean pressure gradient ``rho u_tau^2 / height`` along x, starts the fluid at
    ``initial_velocity_factor u_tau`` and sets the bed's particle count; the run records ``u_b``,
    ``q_star`` and ``C_f`` in ``timeseries.csv``. None of these derived values is
    written back into the configuration."""

    case: int = spec(0, "-", 0, 10, note="1..10 = the dissertation's cases; 0 = none")
    friction_velocity: typing.Optional[float] = spec(
        None, "m/s", 0.0, None, low_open=True, note="unset = the case's Re_tau nu / H")
    height: typing.Optional[float] = spec(None, "m", 0.0, None, low_open=True,
                                          note="channel depth H; unset = the domain's y extent")
    bed_particles: typing.Optional[int] = spec(
        None, "-", 1, None, note="count of particles.insert[0] (original particles); unset "
                                 "= 115,728 (bedload cases 1-5) / 330,028 (suspended 6-10), "
                                 "or the insert table's count when case = 0")
    initial_velocity_factor: float = spec(
        16.0, "-", 0.0, None, note="initial fluid velocity = this x u_tau along x; 0 = leave "
                                   "fluid.initial_velocity")
    particles_start: str = spec(
        "fluid", note="fluid (every particle starts at the fluid velocity interpolated to its "
                      "centre, as the dissertation did) | rest")
    bed: str = spec(
        "lattice", note="lattice (particles.insert[0] as given; the registered cases: an FCC "
                        "lattice from the floor up) | poured (the same particles placed at "
                        "random in a loose layer over the insert region's footprint and "
                        "settled under buoyant gravity for pour_time before the flow starts, "
                        "as the dissertation prepared its bed)")
    pour_time: float = spec(0.15, "s", 0.0, None, low_open=True,
                            note="settling time of a poured bed (DEM alone, no fluid)")
    probe_points: list[list[float]] = spec(
        [], "m", note="quadrant probes above the bed, each [x, y, z]: probe<i>_u, _v, "
                      "_u_plane, _v_plane, _flux [m/s] and _particles [-] in timeseries.csv "
                      "(cases.sediment_channel.quadrant; table 4.4)")
    probe_flux_box: list[float] = spec(
        [0.01, 0.0015, 0.01], "m", note="edges of the particle-flux box centred on each "
                                        "probe (default: 1 x 1 cm^2, 1.5 mm high)")


@dataclass
class CoupledCaseConfig(CaseConfig):
    """A coupled CFD-DEM case: the DEM case plus ``fluid``, ``coupling`` and ``probes``."""

    fluid: FluidConfig = field(default_factory=FluidConfig)
    coupling: CouplingConfig = field(default_factory=CouplingConfig)
    probes: list[ProbeConfig] = field(default_factory=list)
    sediment: typing.Optional[SedimentConfig] = None
    kind: str = "cfd-dem"


def _check_explicit_faces(config, axis, name):
    """``fluid.<name>_faces``: cells + 1 finite faces rising strictly from the domain's lower
    to its upper bound, on a walled (not periodic) axis without ``<name>_first_width``."""
    f, d = config.fluid, config.domain
    key = f"fluid.{name}_faces"
    faces = getattr(f, f"{name}_faces")
    if getattr(f, f"{name}_first_width") is not None:
        raise ConfigError(f"{key} and fluid.{name}_first_width are both set: give one")
    if d.periodic[axis]:
        raise ConfigError(f"{key} = [...] ({len(faces)} faces): a periodic axis must be "
                          f"uniform (unset {key})")
    if len(faces) != f.cells[axis] + 1:
        raise ConfigError(f"{key} = [...] ({len(faces)} faces): needs fluid.cells[{axis}] "
                          f"+ 1 = {f.cells[axis] + 1} face coordinates [m]")
    try:
        check_faces(faces, key)
    except GridError as exc:
        raise ConfigError(str(exc)) from None
    length = d.upper[axis] - d.lower[axis]
    for index, bound, label in ((0, d.lower[axis], "lower"), (-1, d.upper[axis], "upper")):
        if abs(float(faces[index]) - bound) > 1e-12 * length:
            raise ConfigError(f"{key}[{index if index == 0 else len(faces) - 1}] = "
                              f"{faces[index]!r} m: must be domain.{label}[{axis}] = "
                              f"{bound!r} m")


def check_coupled_consistency(config):
    """Cross-field checks of the fluid and coupling tables (names, faces, probes)."""
    f, c = config.fluid, config.coupling
    if len(f.cells) != 3:
        raise ConfigError(f"fluid.cells = {f.cells!r}: give three cell counts [nx, ny, nz]")
    for axis, name in enumerate("xyz"):
        lo, hi = getattr(f, f"{name}_lower"), getattr(f, f"{name}_upper")
        check_choice(f"fluid.{name}_lower", lo, FACE_KINDS)
        check_choice(f"fluid.{name}_upper", hi, FACE_KINDS)
        periodic = config.domain.periodic[axis]
        if (lo == "periodic") != periodic or (hi == "periodic") != periodic:
            raise ConfigError(f"fluid.{name}_lower = {lo!r}, fluid.{name}_upper = {hi!r}: "
                              f"must both be 'periodic' exactly when domain.periodic[{axis}] "
                              f"is true (it is {periodic})")
    check_choice("fluid.les", f.les, LES_NAMES)
    check_choice("fluid.interpolation", f.interpolation, INTERPOLATIONS)
    check_choice("fluid.pressure_model", f.pressure_model, ("A", "B"))
    check_choice("fluid.time_scheme", f.time_scheme, ("ab2cn", "heun"))
    check_choice("coupling.mode", c.mode, MODES)
    check_choice("coupling.exchange", c.exchange, EXCHANGES)
    check_choice("coupling.substep_drag", c.substep_drag, SUBSTEP_DRAG)
    if config.sediment is not None:
        check_choice("sediment.particles_start", config.sediment.particles_start,
                     ("fluid", "rest"))
        check_choice("sediment.bed", config.sediment.bed, ("lattice", "poured"))
    check_choice("coupling.mapper", c.mapper, ("single", "dual"))
    check_choice("coupling.drag_law", c.drag_law, tuple(DENSE_DRAG_LAWS.names()))
    check_choice("coupling.lift", c.lift, LIFT_MODELS)
    check_choice("coupling.history_model", c.history_model, HISTORY_MODELS)
    if c.cfl_target > c.cfl_limit:
        raise ConfigError(f"coupling.cfl_target = {c.cfl_target!r} [-] is above "
                          f"coupling.cfl_limit = {c.cfl_limit!r} [-]: the target must not "
                          f"exceed the limit")
    if c.fluid_stress and f.pressure_model == "A":
        raise ConfigError("coupling.fluid_stress = True: needs fluid.pressure_model = 'B' "
                          "(model A's -V_p grad p already holds the fluid stress)")
    for axis, name in enumerate("xyz"):
        first = getattr(f, f"{name}_first_width")
        uniform = getattr(f, f"{name}_uniform_cells")
        key = f"fluid.{name}_first_width"
        if getattr(f, f"{name}_faces") is not None:
            _check_explicit_faces(config, axis, name)
        if first is None:
            if uniform:
                raise ConfigError(f"fluid.{name}_uniform_cells = {uniform!r}: needs "
                                  f"{key} [m] (unset: a uniform {name} axis)")
            continue
        if config.domain.periodic[axis]:
            raise ConfigError(f"{key} = {first!r} m: a periodic axis must be uniform "
                              f"(unset {key})")
        try:
            WallRefined(config.domain.lower[axis], config.domain.upper[axis],
                        f.cells[axis], first, uniform).growth_ratio(f"fluid.{name}")
        except GridError as exc:
            message = str(exc).replace(f"fluid.{name}.", f"fluid.{name}_")
            raise ConfigError(f"{message} (fluid.{name}_uniform_cells = {uniform}, "
                              f"fluid.cells[{axis}] = {f.cells[axis]})") from None
    if c.parcel_factor != 1.0 and (config.contact.normal_model != "linear"
                                   or config.contact.collision_model != "soft_sphere"):
        raise ConfigError(f"coupling.parcel_factor = {c.parcel_factor!r}: representative "
                          f"particles need contact.normal_model = 'linear' and "
                          f"contact.collision_model = 'soft_sphere' (stiffness x l^3)")
    files = [k for k, ins in enumerate(config.particles.insert) if ins.method == "file"]
    if files and c.parcel_factor != 1.0:
        raise ConfigError(f"coupling.parcel_factor = {c.parcel_factor!r}: not with "
                          f"particles.insert[{files[0]}].method = 'file' (a file gives the "
                          f"particles themselves; write the parcels into the file)")
    if config.sediment is not None:
        check_sediment_config(config)
    if f.bulk_velocity is not None and not config.domain.periodic[f.bulk_velocity_axis]:
        raise ConfigError(f"fluid.bulk_velocity = {f.bulk_velocity!r} m/s: needs a periodic "
                          f"axis fluid.bulk_velocity_axis = {f.bulk_velocity_axis} (domain."
                          f"periodic = {config.domain.periodic})")
    for k, solid in enumerate(f.solids):
        key = f"fluid.solids[{k}]"
        for side in ("lower", "upper"):
            corner = getattr(solid, side)
            if len(corner) != 3 or any(not lo <= x <= hi for x, lo, hi in
                                       zip(corner, config.domain.lower, config.domain.upper)):
                raise ConfigError(f"{key}.{side} = {corner} m: three coordinates in the "
                                  f"domain {config.domain.lower} .. {config.domain.upper}")
        if any(lo >= hi for lo, hi in zip(solid.lower, solid.upper)):
            raise ConfigError(f"{key}: lower = {solid.lower} m must lie below upper = "
                              f"{solid.upper} m on every axis")
    if f.solids:
        if f.interpolation != "mean":
            raise ConfigError(f"fluid.interpolation = {f.interpolation!r} with fluid.solids: "
                              f"allowed 'mean'")
        if f.les == "smagorinsky" and f.van_driest_a_plus > 0.0:
            raise ConfigError(f"fluid.van_driest_a_plus = {f.van_driest_a_plus!r} with "
                              f"fluid.solids: van Driest damping needs the distance to every "
                              f"wall and is not implemented for solids; allowed 0 (or les = "
                              f"'vreman' / 'dynamic-smagorinsky')")
    if f.prescribed != "none":
        check_prescribed_fluid(config)
    else:
        for key, default in (("prescribed_velocity", [0.0, 0.0, 0.0]),
                             ("prescribed_angular_frequency", 0.0),
                             ("prescribed_velocity_gradient", [0.0] * 9)):
            if getattr(f, key) != default:
                raise ConfigError(f"fluid.{key} = {getattr(f, key)!r}: needs fluid.prescribed "
                                  f"(a flow of {', '.join(FLOWS)}); allowed {default!r} "
                                  f"(unset) with fluid.prescribed = 'none'")
    names = [p.name for p in config.probes]
    if len(set(names)) != len(names):
        raise ConfigError(f"probes: names must be unique, got {names}")
    for k, p in enumerate(config.probes):
        if len(p.point) != 3 or any(not lo <= x <= hi for x, lo, hi in
                                    zip(p.point, config.domain.lower, config.domain.upper)):
            raise ConfigError(f"probes[{k}].point = {p.point} m: must lie in the domain "
                              f"{config.domain.lower} .. {config.domain.upper}")


#: fluid keys that a prescribed fluid does not take, with their solved-fluid defaults
_SOLVED_ONLY = {"les": "none", "bulk_velocity": None, "body_force": [0.0, 0.0, 0.0],
                "inflow_ramp_time": 0.0, "initial_velocity": None,
                "initial_perturbation": 0.0}


def check_prescribed_fluid(config):
    """The checks of ``fluid.prescribed`` (a flow of ``fluid.prescribed.FLOWS``): one-way
    coupling, no solids, no inflow or outflow faces, none of the solved fluid's driving or
    start keys, and a valid flow (``PrescribedFlow``'s checks, with the case keys' names)."""
    f = config.fluid
    check_choice("fluid.prescribed", f.prescribed, ("none",) + tuple(FLOWS))
    if config.coupling.mode != "one-way":
        raise ConfigError(f"fluid.prescribed = {f.prescribed!r}: needs coupling.mode = "
                          f"'one-way' (a prescribed fluid feels no particles), got "
                          f"{config.coupling.mode!r}")
    if f.solids:
        raise ConfigError(f"fluid.prescribed = {f.prescribed!r} with fluid.solids: a "
                          f"prescribed flow does not go around obstacles; allowed no solids")
    for key, default in _SOLVED_ONLY.items():
        if getattr(f, key) != default:
            raise ConfigError(f"fluid.{key} = {getattr(f, key)!r} with fluid.prescribed = "
                              f"{f.prescribed!r}: a key of the solved fluid; allowed "
                              f"{default!r} (unset)")
    for name in ("x_lower", "x_upper", "y_lower", "y_upper", "z_lower", "z_upper"):
        if getattr(f, name) in ("inflow", "outflow"):
            raise ConfigError(f"fluid.{name} = {getattr(f, name)!r} with fluid.prescribed: "
                              f"allowed 'wall', 'free-slip' or 'periodic' (the faces do not "
                              f"change a prescribed flow)")
    try:
        prescribed_flow(config)
    except ConfigError as exc:
        key = str(exc).split(" = ")[0]
        names = {"flow": "prescribed", "fluid_velocity": "prescribed_velocity",
                 "angular_frequency": "prescribed_angular_frequency",
                 "velocity_gradient": "prescribed_velocity_gradient",
                 "fluid_density": "density", "dynamic_viscosity": "dynamic_viscosity"}
        raise ConfigError(f"fluid.{names.get(key, key)}" + str(exc)[len(key):]) from None


def prescribed_flow(config):
    """The ``fluid.prescribed.PrescribedFlow`` of ``config.fluid`` (ConfigError when bad)."""
    f = config.fluid
    return PrescribedFlow(f.density, f.dynamic_viscosity, kind=f.prescribed,
                          velocity=f.prescribed_velocity,
                          angular_frequency=f.prescribed_angular_frequency,
                          velocity_gradient=f.prescribed_velocity_gradient)


def load_coupled_config(data, overrides=()):
    """Checked CoupledCaseConfig from a parsed TOML dict plus ``--set`` overrides."""
    data = copy.deepcopy(data)
    for assignment in overrides:
        apply_override(data, assignment)
    data.setdefault("kind", "cfd-dem")
    config = from_dict(CoupledCaseConfig, data)
    check_ranges(config)
    check_consistency(config)
    check_coupled_consistency(config)
    return config
