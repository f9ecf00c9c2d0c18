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
               gravity=(0.0, 0.0, 0.0), integrator="velocity_verlet", materials=None, **kw):
    p = Particles.from_spheres(np.asarray(position, float), radius, density,
                               velocity=velocity, angular_velocity=angular_velocity)
    materials = materials or [Material("m", density, 70e9, 0.25)]
    table = pair_table(materials, lambda i, j: PairParameters(
        stiffness, stiffness, restitution, friction, rolling_friction))
    if dt is None:
        dt = minimum_collision_time(p, table, normal) / dt_fraction
    return DEMModel(p, table, list(walls), lower, upper, periodic, gravity, dt,
                    normal_model=normal, tangential_model=tangential, rolling_model=rolling,
                    integrator=integrator, **kw)


@pytest.fixture
def model_factory():
    return make_model


TANGENTIAL_MODELS = ["A", "A-limited", "B", "C", "D"]
