"""Representative particles (coarse graining, models.md 3.7; ``coupling.parcel_factor``):
a parcel of l = 2 settling alone in a quiescent coupled fluid reaches the terminal velocity of
one original particle, its deposited volume is that of the n_p = 8 particles it stands for,
and the builder scales counts, diameters and stiffness (same collision time)."""

import numpy as np
import pytest

from grainflow.coupling.coupled import CoupledModel
from grainflow.cases.sediment_channel import channel as sediment
from grainflow.config import ConfigError
from grainflow.dem.model import minimum_collision_time
from grainflow.cases.builder import build_pair_table, build_particles
from grainflow.fluid import FlowSolver
from grainflow.numerics.boundaries import BoundaryConditions, Dirichlet, Periodic
from grainflow.numerics.grids import StructuredGrid
from grainflow.coupling.point_particles import terminal_velocity

from conftest import make_model
from sediment_helpers import sand_box

RHO, MU = 1000.0, 1.0e-3
D = 0.5e-3  # original particle


def _settle(lam, steps=100):
    """One parcel (diameter lam d, 2500 kg/m^3) settling in water, fluid cells of 8 d (4 parcel
    diameters at l = 2: the parcel's own eps stays ~0.99 in its cell), walls at y = 0 and H,
    full two-way coupling, Wen-Yu drag, model B."""
    h = 8 * D
    n = (4, 16, 4)
    upper = (n[0] * h, n[1] * h, n[2] * h)
    grid = StructuredGrid.uniform((0.0, 0.0, 0.0), upper, n)
    g = np.array([0.0, -9.81, 0.0])
    dem = make_model([[2 * h, 13 * h, 2 * h]], radius=0.5 * lam * D, density=2500.0,
                     lower=(0.0, 0.0, 0.0), upper=upper, periodic=(True, False, True),
                     gravity=g, dt=2e-4)
    bcs = BoundaryConditions.from_axes(Periodic(), Dirichlet(0.0), Periodic())
    flow = FlowSolver(grid, kinematic_viscosity=MU / RHO, density=RHO, fluid_fraction=1.0,
                      boundary_conditions=bcs, gravity=g)
    model = CoupledModel(flow, dem, RHO, MU, substeps=5, mode="full", drag_law="wen-yu",
                         parcel_factor=lam)
    model.run(steps)  # 0.1 s, ~20 relaxation times
    return model, -float(dem.particles.velocity[0, 1])


def test_parcel_settles_at_the_original_particles_terminal_velocity():
    v_t = terminal_velocity(D, 2500.0, RHO, MU)
    _, v1 = _settle(1.0)
    model, v2 = _settle(2.0)
    # without the parcel model a 1 mm sphere falls at about 2.2 x this speed
    v_big = terminal_velocity(2 * D, 2500.0, RHO, MU)
    assert v_big > 1.8 * v_t
    # measured 3.3e-3 off the particle's and 2.9e-3 off the l = 1 run (NUMBA_NUM_THREADS=1 and
    # 2); asserted 1.5 %, 4.5 x and 5 x
    assert v2 == pytest.approx(v_t, rel=0.015), f"parcel {v2:.5g} m/s vs particle {v_t:.5g}"
    assert v2 == pytest.approx(v1, rel=0.015), f"parcel {v2:.5g} m/s vs l = 1 run {v1:.5g}"
    # deposited volume: the parcel's volume = 8 original particle volumes
    solid = np.sum((1.0 - model.fluid_fraction) * model.flow.grid.cell_volumes)
    assert solid == pytest.approx(8 * np.pi / 6 * D ** 3, rel=1e-10)


def test_parcel_factor_one_is_the_plain_model():
    m1, v1 = _settle(1.0, steps=20)
    h = 8 * D
    dem = make_model([[2 * h, 13 * h, 2 * h]], radius=0.5 * D, density=2500.0,
                     lower=(0.0, 0.0, 0.0), upper=(4 * h, 16 * h, 4 * h),
                     periodic=(True, False, True), gravity=(0.0, -9.81, 0.0), dt=2e-4)
    flow = FlowSolver(StructuredGrid.uniform((0.0, 0.0, 0.0), (4 * h, 16 * h, 4 * h),
                                             (4, 16, 4)),
                      kinematic_viscosity=MU / RHO, density=RHO, fluid_fraction=1.0,
                      gravity=(0.0, -9.81, 0.0),
                      boundary_conditions=BoundaryConditions.from_axes(
                          Periodic(), Dirichlet(0.0), Periodic()))
    m0 = CoupledModel(flow, dem, RHO, MU, substeps=5, mode="full", drag_law="wen-yu")
    m0.run(20)
    assert np.array_equal(m0.dem.particles.velocity, m1.dem.particles.velocity)


def _config(lam, count=800):
    return sand_box(count, D, parcel_factor=lam)


def test_builder_scales_count_diameter_and_stiffness_keeping_the_collision_time():
    base, parcels = (sediment.resolve_config(_config(lam)) for lam in (1.0, 2.0))
    assert parcels.particles.insert[0].count == 100
    assert parcels.particles.insert[0].diameter == pytest.approx(2 * D)
    assert parcels.contact.normal_stiffness == pytest.approx(800.0)
    rng = np.random.default_rng(0)
    p1, p2 = build_particles(base, rng), build_particles(parcels, rng)
    # the deposited (solid) volume is conserved: 100 parcels = 800 particles
    assert np.sum(p2.radius ** 3) == pytest.approx(np.sum(p1.radius ** 3), rel=1e-12)
    t1 = minimum_collision_time(p1, build_pair_table(base), "linear")
    t2 = minimum_collision_time(p2, build_pair_table(parcels), "linear")
    assert t2 == pytest.approx(t1, rel=1e-12)
    # the user's config is left alone (rerunnable resolved TOML)
    assert _config(2.0).particles.insert[0].count == 800


def test_parcel_factor_checked():
    with pytest.raises(ConfigError, match="coupling.parcel_factor = 0.5"):
        _config(0.5)
