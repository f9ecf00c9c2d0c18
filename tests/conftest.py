"""Shared builders for small DEM systems."""

import numpy as np
import pytest

from grainflow.dem.interactions import Material, PairParameters, pair_table
from grainflow.dem.model import DEMModel, minimum_collision_time
from grainflow.dem.particles import Particles


def make_model(position, radius=1e-3, density=2500.0, velocity=None, angular_velocity=None,
               walls=(), stiffness=1e4, restitution=0.5, friction=0.3, tangential="A-limited",
               normal="linear", rolling="none", rolling_friction=0.0, dt=None, dt_fraction=50,
               lower=(-0.02,) * 3, upper=(0.02,) * 3, periodic=(False,) * 3,
               gravity=(0.0, 0.0, 0.0), integrator="velocity_verlet", materials=None,
               tangential_damping_ratio=None, **kw):
    p = Particles.from_spheres(np.asarray(position, float), radius, density,
                               velocity=velocity, angular_velocity=angular_velocity)
    materials = materials or [Material("m", density, 70e9, 0.25)]
    table = pair_table(materials, lambda i, j: PairParameters(
        stiffness, stiffness, restitution, friction, rolling_friction,
        tangential_damping_ratio=tangential_damping_ratio))
    if dt is None:
        dt = minimum_collision_time(p, table, normal) / dt_fraction
    return DEMModel(p, table, list(walls), lower, upper, periodic, gravity, dt,
                    normal_model=normal, tangential_model=tangential, rolling_model=rolling,
                    integrator=integrator, **kw)


@pytest.fixture
def model_factory():
    return make_model


TANGENTIAL_MODELS = ["A", "A-limited", "B", "C", "D"]


def periodic_particle_box(rho=1000.0, mu=1.0e-3, **coupled_options):
    """27 glass spheres (1 mm) with seeded random velocities in a fully periodic 8 mm fluid
    box (4^3 cells), no gravity, explicitly exchanged full coupling with 4 sub-steps: the
    closed system of the momentum-conservation tests. Returns ``(model, initial velocities)``;
    ``coupled_options`` go to ``CoupledModel`` (e.g. point forces)."""
    from grainflow.coupling.coupled import CoupledModel
    from grainflow.fluid import FlowSolver
    from grainflow.numerics.grids import StructuredGrid

    rng = np.random.default_rng(3)
    d, length = 1.0e-3, 8e-3
    grid = StructuredGrid.uniform((0.0, 0.0, 0.0), (length,) * 3, (4, 4, 4))
    i = np.arange(3)
    pos = (np.stack(np.meshgrid(i, i, i, indexing="ij"), -1).reshape(-1, 3) + 0.5) * length / 3
    pos += 0.1e-3 * rng.standard_normal(pos.shape)
    vel = 0.05 * rng.standard_normal(pos.shape)
    dem = make_model(pos, radius=0.5 * d, density=2500.0, velocity=vel, lower=(0.0,) * 3,
                     upper=(length,) * 3, periodic=(True,) * 3, dt=2e-5)
    flow = FlowSolver(grid, kinematic_viscosity=mu / rho, density=rho, fluid_fraction=1.0,
                      periodic=(True, True, True))
    model = CoupledModel(flow, dem, rho, mu, substeps=4, mode="full", exchange="explicit",
                         **coupled_options)
    return model, vel
