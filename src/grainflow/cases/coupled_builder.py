"""Build a CoupledModel from a checked ``CoupledCaseConfig``."""

from __future__ import annotations

import contextlib
import copy

import numpy as np

from grainflow.cases.builder import build_model
from grainflow.cases.coupled_config import prescribed_flow
from grainflow.cases.sediment_channel import channel as sediment
from grainflow.config import ConfigError, WallConfig
from grainflow.coupling.coupled import CoupledModel
from grainflow.coupling.guidance import check_coupling
from grainflow.dem.distributed import DistributedDEM
from grainflow.fluid import FlowSolver
from grainflow.fluid.prescribed import PrescribedGridFlow
from grainflow.numerics.boundaries import BoundaryConditions, Dirichlet, FreeSlip, Inflow, \
    Outflow, Periodic
from grainflow.numerics.blocked import box_mask
from grainflow.numerics.grids import Nodes, StructuredGrid, Uniform, WallRefined


def _face(kind, inflow):
    return {"wall": Dirichlet(0.0), "free-slip": FreeSlip(), "periodic": Periodic(),
            "inflow": Inflow(tuple(inflow)), "outflow": Outflow()}[kind]


def fluid_grid(config):
    """The fluid grid: uniform, or wall-refined on the axes with ``fluid.<a>_first_width``
    (``numerics.grids.WallRefined`` at the lower face: ``<a>_uniform_cells`` cells of that
    width, then geometric growth), or the faces ``fluid.<a>_faces`` as given."""
    f, d = config.fluid, config.domain
    laws = []
    for axis, name in enumerate("xyz"):
        first = getattr(f, f"{name}_first_width")
        if getattr(f, f"{name}_faces") is not None:
            faces = [float(v) for v in getattr(f, f"{name}_faces")]
            faces[0], faces[-1] = d.lower[axis], d.upper[axis]  # exact bounds
            laws.append(Nodes(faces))
        elif first is None:
            laws.append(Uniform(d.lower[axis], d.upper[axis], f.cells[axis]))
        else:
            laws.append(WallRefined(d.lower[axis], d.upper[axis], f.cells[axis], first,
                                    getattr(f, f"{name}_uniform_cells")))
    if all(isinstance(law, Uniform) for law in laws):
        return StructuredGrid.uniform(tuple(d.lower), tuple(d.upper), tuple(f.cells))
    return StructuredGrid.stretched(*laws)


def _perturbation(config, grid, u0):
    """Seeded random perturbations of relative amplitude ``fluid.initial_perturbation`` x
    |u0| (uniform in [-a, a] per component; the first projection removes the divergence)."""
    a = config.fluid.initial_perturbation * float(np.linalg.norm(u0))
    if a == 0.0:
        return 0.0
    rng = np.random.default_rng([int(config.seed), 6])
    return a * rng.uniform(-1.0, 1.0, (3,) + tuple(grid.shape))


def solid_boxes(config, grid):
    """The ``[[fluid.solids]]`` boxes snapped to the grid lines: ``(mask, boxes, moved)`` with
    the blocked-cell mask, the snapped ``(lower, upper)`` corners [m] and one warning line per
    moved corner (``numerics.blocked.box_mask``)."""
    boxes = [(s.lower, s.upper) for s in config.fluid.solids]
    try:
        return box_mask(grid, boxes)
    except ValueError as exc:
        raise ConfigError(str(exc)) from None


def with_solid_walls(config, snapped):
    """A copy of ``config`` whose DEM walls include every fluid solid as an ``outside`` box
    wall at its snapped corners (the particles see the obstacle the fluid sees)."""
    if not snapped:
        return config
    config = copy.deepcopy(config)
    for solid, (lower, upper) in zip(config.fluid.solids, snapped):
        config.walls.append(WallConfig(kind="box", lower=list(lower), upper=list(upper),
                                       side="outside", material=solid.material,
                                       rigid=solid.rigid))
    return config


def build_flow(config, blocked=None, comm=None, dims=None):
    """The FlowSolver of ``config.fluid`` on the DEM domain; ``blocked``: the solids' cell
    mask when the caller has it (:func:`solid_boxes`), else derived here; ``comm`` (more
    than one rank): this rank's block of it (``FlowSolver.on_ranks``, ``dims`` blocks per
    axis, default automatic)."""
    f = config.fluid
    grid = fluid_grid(config)
    faces = {f"{a}_{s}": _face(getattr(f, f"{a}_{s}"), f.inflow_velocity)
             for a in "xyz" for s in ("lower", "upper")}
    bcs = BoundaryConditions(**faces)
    on_ranks = comm is not None and comm.size > 1
    # the bed's vertical axis whole where it can be
    vertical = int(np.argmax(np.abs(config.gravity))) if np.any(config.gravity) else None
    prefer_whole = () if vertical is None else (vertical,)
    if f.prescribed != "none":  # given, not solved
        options = dict(boundary_conditions=bcs, gravity=tuple(config.gravity),
                       pressure_model=f.pressure_model)
        if on_ranks:
            return PrescribedGridFlow.on_ranks(prescribed_flow(config), grid, comm, dims,
                                               prefer_whole, **options)
        return PrescribedGridFlow(prescribed_flow(config), grid, **options)
    if blocked is None and f.solids:
        blocked = solid_boxes(config, grid)[0]
    les_options = {"coefficient": f.smagorinsky_constant} \
        if f.les in ("smagorinsky", "vreman") else {}
    if f.les == "smagorinsky" and f.van_driest_a_plus > 0.0:
        les_options["van_driest_a_plus"] = f.van_driest_a_plus
    eps = 1.0 if config.coupling.mode == "full" else None
    options = dict(kinematic_viscosity=f.dynamic_viscosity / f.density, density=f.density,
                   body_force=tuple(f.body_force), fluid_fraction=eps, boundary_conditions=bcs,
                   pressure_model=f.pressure_model, pressure_tolerance=f.pressure_tolerance,
                   time_scheme=f.time_scheme, les=f.les, les_options=les_options,
                   gravity=tuple(config.gravity), interpolation=f.interpolation,
                   blocked=blocked, target_bulk_velocity=f.bulk_velocity,
                   drive_axis=f.bulk_velocity_axis)
    if on_ranks:
        return FlowSolver.on_ranks(grid, comm, dims, prefer_whole=prefer_whole, **options)
    return FlowSolver(grid, **options)


def build_coupled(config, prepare_bed=True, stream=None, comm=None, dims=None):
    """Return ``(model, info)`` like ``cases.builder.build_model``.

    ``[sediment]`` and ``coupling.parcel_factor`` values are derived on a copy
    (``cases.sediment_channel.channel.resolve_config``): drive, initial velocity, bed count,
    parcels. A poured sediment bed (``sediment.bed = 'poured'``) is settled here
    (``sediment.pour_bed``; ``info['pour']``) unless ``prepare_bed`` is false (a model that
    is about to load a checkpoint); its progress lines go to ``stream`` (None: none).
    ``comm`` (more than one rank): the model of this rank's block (the fluid on its block,
    ``FlowSolver.on_ranks``; the particles of that block, ``DistributedDEM(blocks=...)``;
    what the coupled model does not run on ranks is refused with one line)."""
    original = config
    config = sediment.resolve_config(config)
    mask, snapped, moved = solid_boxes(config, fluid_grid(config)) if config.fluid.solids \
        else (None, [], [])
    # the fluid first: on ranks a decomposition that the grid cannot take ends the build
    # here, before the particles are made
    with _on_ranks_as_config_error(comm):
        flow = build_flow(config, mask, comm, dims)
    dem, info = build_model(with_solid_walls(config, snapped))
    info["warnings"] = info.get("warnings", []) + list(moved)
    if prepare_bed and config.sediment is not None and config.sediment.bed == "poured":
        info["pour"] = sediment.pour_bed(dem, config.sediment.pour_time, config.fluid.density,
                                         stream)
    c = config.coupling
    extra = sediment.channel_diagnostics(original) if original.sediment is not None else None
    serial_dem = dem  # the whole particle set on every rank: the advice below reads it
    with _on_ranks_as_config_error(comm):
        if flow.block is not None:
            dem = DistributedDEM(dem, flow.block.comm, blocks=flow.block)
        model = _coupled_model(config, flow, dem, extra)
    if config.fluid.initial_velocity is not None:
        u0 = np.asarray(config.fluid.initial_velocity, float)
    elif config.fluid.inflow_ramp_time > 0.0:
        u0 = np.zeros(3)
    else:
        u0 = np.asarray(config.fluid.inflow_velocity, float)
    e = flow.fluid_fraction if flow.fluid_fraction is not None else 1.0
    if config.fluid.prescribed == "none":
        perturbation = _perturbation(config, flow.whole_grid, u0)
        if flow.block is not None and np.ndim(perturbation):
            perturbation = flow.block.cells(perturbation)
        flow.set_velocity(u0[:, None, None, None] / e + perturbation)
    p = dem.particles
    if config.sediment is not None and config.sediment.particles_start == "fluid":
        # the dissertation's start: each particle at the fluid velocity at its centre
        p.velocity[...] = model.mapper.interpolate(flow.velocity.interior, p.position)
    whole = serial_dem.particles
    advice = check_coupling(flow.whole_grid, 2.0 * whole.radius, c.mapper,
                            model.mapper_cell_size, dem.dt, info["collision_time"], model.dt,
                            float(np.mean(whole.mass
                                          / ((4.0 / 3.0) * np.pi * whole.radius ** 3))),
                            config.fluid.density, config.fluid.dynamic_viscosity,
                            parcel_factor=c.parcel_factor)
    severe = [a for a in advice if a.level == "severe"]
    if severe:
        raise ConfigError("coupling parameters: " + "; ".join(str(a) for a in severe))
    info["warnings"] = info.get("warnings", []) + [str(a) for a in advice]
    if original.sediment is not None:
        info["warnings"] += sediment.bed_depth_advice(original)
    info.update({"fluid_dt": model.dt, "fluid_cells": flow.whole_grid.num_cells,
                 "parcel_factor": c.parcel_factor, "body_force": list(flow.body_force)})
    return model, info


@contextlib.contextmanager
def _on_ranks_as_config_error(comm):
    """On more than one rank, a ValueError of the decomposed engines (a decomposition the
    grid or the particles cannot take, a setting not run on ranks) becomes a one-line
    ConfigError naming the rank count; on one process it passes unchanged."""
    try:
        yield
    except ValueError as exc:
        if comm is None or comm.size == 1:
            raise
        raise ConfigError(f"on {comm.size} MPI ranks: {exc}") from None


def _coupled_model(config, flow, dem, extra):
    """The CoupledModel of ``config`` on the built engines (``extra``: the case's extra
    diagnostics or None)."""
    c = config.coupling
    return CoupledModel(flow, dem, config.fluid.density, config.fluid.dynamic_viscosity,
                        substeps=c.substeps, mode=c.mode, drag_law=c.drag_law,
                        pressure_model=config.fluid.pressure_model, mapper=c.mapper,
                        particle_cell_size=c.particle_cell_size,
                        min_fluid_fraction=c.min_fluid_fraction,
                        fixed_particles=c.fixed_particles, exchange=c.exchange,
                        substep_drag=c.substep_drag,
                        probes={p.name: p.point for p in config.probes},
                        parcel_factor=c.parcel_factor, extra_diagnostics=extra,
                        added_mass=c.added_mass, fluid_stress=c.fluid_stress, lift=c.lift,
                        history_model=c.history_model, history_capacity=c.history_capacity,
                        inflow_ramp_time=config.fluid.inflow_ramp_time,
                        cfl_target=c.cfl_target, cfl_limit=c.cfl_limit,
                        rebalance_every=config.parallel.rebalance_every,
                        rebalance_above=config.parallel.rebalance_above)
