"""Solid obstacles as blocked cells: pressure solve, no-slip faces, mass conservation, DEM walls.

Facts asserted:
* a blocked slab turns the Poisson problem into the smaller box's problem (same discrete
  equations, round-off agreement), and a rib leaves every open row solved to tolerance;
* a channel whose lower part is blocked evolves exactly as the channel with a box wall at the
  solid face (same no-slip closure; implicit Crank-Nicolson axis and explicit axes);
* with a rib in a periodic channel every face touching the rib carries exactly zero flux, the
  flow rate through every cross-section is the same to solver tolerance and the rib cells
  stay at rest;
* the DEM sees the same box: a particle thrown at a rib face rebounds with the prescribed
  restitution coefficient.
"""

import tomllib

import numpy as np
import pytest

from grainflow.cases.coupled_builder import build_coupled
from grainflow.cases.coupled_config import load_coupled_config
from grainflow.config import ConfigError
from grainflow.fluid.solver import FlowSolver
from grainflow.numerics.blocked import BlockedCells, box_mask
from grainflow.numerics.boundaries import BoundaryConditions, Dirichlet, Periodic
from grainflow.numerics.grids import StructuredGrid
from grainflow.numerics.poisson import PoissonSolver

X_FACES = np.linspace(0.0, 0.4, 5)
Z_FACES = np.linspace(0.0, 0.2, 3)
# two solid rows below y = 0.1, then a stretched fluid layer up to the wall at y = 1
Y_FACES = np.concatenate([[0.0, 0.05], 0.1 + np.linspace(0.0, 1.0, 17) ** 1.3 * 0.9])


@pytest.mark.parametrize("periodic", [(False, False, True), (True, False, False)])
def test_blocked_slab_is_the_smaller_box_in_the_pressure_solve(periodic):
    xf, yf, zf = np.linspace(0, 1, 17), np.linspace(0, 1, 17) ** 1.2, np.linspace(0, 0.5, 9)
    rhs = np.random.default_rng(1).standard_normal((16, 16, 8))
    blocked = PoissonSolver((xf, yf, zf), periodic, method="mgpcg")
    eps = np.ones(blocked.shape)
    eps[:, 12:, :] = 0.0
    blocked.set_coefficient(eps)
    phi, info = blocked.solve(rhs, tolerance=1e-12)
    small = PoissonSolver((xf, yf[:13], zf), periodic, method="mgpcg")
    ref, _ = small.solve(rhs[:, :12, :], tolerance=1e-12)
    # measured 5e-18 (phi of order 0.01); asserted 1e-12
    np.testing.assert_allclose(phi[:, :12], ref, rtol=0, atol=1e-12)
    assert np.all(phi[:, 12:] == 0.0)


def test_rib_rows_are_solved_and_direct_solvers_refuse_blocked_cells():
    f = (np.linspace(0, 1, 17), np.linspace(0, 1, 17), np.linspace(0, 0.5, 9))
    s = PoissonSolver(f, (True, False, True), method="mgpcg")
    eps = np.ones(s.shape)
    eps[6:9, :4, :] = 0.0
    eps[3, 10, 2] = 0.0  # a single blocked cell in the open flow
    s.set_coefficient(eps)
    rhs = np.random.default_rng(2).standard_normal(s.shape)
    phi, info = s.solve(rhs, tolerance=1e-12)
    open_ = eps > 0
    residual = s.apply(phi) - (rhs - info["removed_mean"])
    # measured 1.4e-12 (rhs of order 1, 9 iterations); asserted 1e-10
    assert np.abs(residual[open_]).max() < 1e-10
    assert np.all(phi[~open_] == 0.0)
    assert info["iterations"] < 30  # measured 9
    for method in ("fft", "eigen"):
        with pytest.raises(ValueError, match="constant eps without blocked cells"):
            PoissonSolver(f, (True, False, True), method=method).set_coefficient(eps)


def _channel(blocked_rows, implicit_axis):
    grid = StructuredGrid(X_FACES, Y_FACES if blocked_rows else Y_FACES[2:], Z_FACES)
    mask = None
    if blocked_rows:
        mask = np.zeros(grid.shape, bool)
        mask[:, :2, :] = True
    bc = BoundaryConditions.from_axes(Periodic(), Dirichlet(0.0), Periodic())
    return FlowSolver(grid, boundary_conditions=bc, kinematic_viscosity=0.01,
                      body_force=(1.0, 0.0, 0.0), implicit_axis=implicit_axis, blocked=mask,
                      pressure_tolerance=1e-12)


@pytest.mark.parametrize("implicit_axis, dt", [("auto", 0.05), (None, 2e-3)])
def test_blocked_rows_give_the_box_wall_channel(implicit_axis, dt):
    with_solid, with_wall = _channel(True, implicit_axis), _channel(False, implicit_axis)
    for _ in range(300):
        with_solid.step(dt)
        with_wall.step(dt)
    u_solid = with_solid.velocity.interior
    u_wall = with_wall.velocity.interior
    # measured 1.1e-16 (implicit y) and 1.4e-17 (explicit) against u of 9.2 and 0.8 m/s
    np.testing.assert_allclose(u_solid[:, :, 2:], u_wall, rtol=0, atol=1e-12)
    assert np.all(u_solid[:, :, :2] == 0.0)


def test_solid_walls_across_the_periodic_axis_give_the_box_walls():
    """Solid slabs at both ends of a periodic x axis against box walls on x (explicit
    diffusion in both, flow driven along y)."""
    xf = np.linspace(0.0, 1.0, 11)
    grid = StructuredGrid(xf, np.linspace(0, 0.4, 5), np.linspace(0, 0.2, 3))
    mask = np.zeros(grid.shape, bool)
    mask[0] = mask[-1] = True
    solid = FlowSolver(grid, periodic=(True, True, True), kinematic_viscosity=0.01,
                       body_force=(0.0, 1.0, 0.0), blocked=mask, pressure_tolerance=1e-12)
    walls = FlowSolver(StructuredGrid(xf[1:-1], grid.faces[1], grid.faces[2]),
                       boundary_conditions=BoundaryConditions.from_axes(
                           Dirichlet(0.0), Periodic(), Periodic()),
                       kinematic_viscosity=0.01, body_force=(0.0, 1.0, 0.0),
                       implicit_axis=None, pressure_tolerance=1e-12)
    for _ in range(400):
        solid.step(0.01)
        walls.step(0.01)
    np.testing.assert_allclose(solid.velocity.interior[:, 1:-1], walls.velocity.interior,
                               rtol=0, atol=1e-12)  # measured 0 to 1e-17


def _rib_channel(n=8):
    grid = StructuredGrid.uniform((0, 0, 0), (1.0, 0.5, 1.0 / (2 * n)), (2 * n, n, 1))
    mask, _, moved = box_mask(grid, [((0.5, 0, 0), (0.625, 0.125, 1.0 / (2 * n)))])
    assert not moved
    bc = BoundaryConditions.from_axes(Periodic(), Dirichlet(0.0), Periodic())
    flow = FlowSolver(grid, boundary_conditions=bc, kinematic_viscosity=0.01,
                      target_bulk_velocity=0.4, blocked=mask, pressure_tolerance=1e-10)
    return flow, mask


def test_rib_channel_conserves_mass_and_keeps_the_rib_at_rest():
    flow, mask = _rib_channel()
    for _ in range(200):
        flow.step(0.02)
    blocked = BlockedCells(flow.grid, mask, flow.periodic)
    for a in range(3):  # exactly zero flux through every face touching the rib
        assert np.all(flow.face_velocity[a][blocked.open_faces[a] == 0.0] == 0.0)
    assert np.all(flow.velocity.interior[:, mask] == 0.0)
    # flow rate through every x face column: the same (incompressible, periodic)
    area = flow.grid.face_area(0)
    rate = np.sum(flow.face_velocity[0] * area, axis=(1, 2))
    # measured spread 3e-15 against a rate of 0.16 m^3/s per unit depth; asserted 1e-9
    assert np.ptp(rate) < 1e-9
    # the bulk driving sets the box-mean cell velocity before the projection, which (unlike
    # in a channel without obstacles) shifts it by the phi drop across the rib: measured
    # 3.0e-7 relative, asserted 3e-6 (10 x); the face flow rate over the unobstructed
    # cross-section, a different discrete measure, differs from the target by 4.7e-5,
    # asserted 3e-4 (6 x)
    assert flow.bulk_velocity() == pytest.approx(0.4, rel=3e-6)
    assert rate[0] / (0.5 * flow.grid.lengths[2]) == pytest.approx(0.4, rel=3e-4)
    assert flow.max_divergence() < 1e-10 * 0.4 * 16


BOUNCE = """
kind = "cfd-dem"
name = "rib-bounce"
gravity = [0.0, 0.0, 0.0]
[domain]
lower = [0.0, 0.0, 0.0]
upper = [0.04, 0.02, 0.01]
periodic = [true, false, true]
walls = ["y-", "y+"]
[[materials]]
name = "glass"
density = 2500.0
[contact]
normal_stiffness = 1000.0
restitution_coefficient = 0.7
friction_coefficient = 0.0
[[particles.insert]]
method = "random"
count = 1
diameter = 2e-3
region_lower = [0.0, 0.008, 0.0]
region_upper = [0.01, 0.018, 0.01]
[time]
end_time = 0.1
dt = 1e-6
[fluid]
cells = [16, 8, 4]
x_lower = "periodic"
x_upper = "periodic"
z_lower = "periodic"
z_upper = "periodic"
[[fluid.solids]]
lower = [0.02, 0.0, 0.0]
upper = [0.025, 0.005, 0.01]
[coupling]
mode = "one-way"
substeps = 10
"""


def test_particle_rebounds_off_rib_faces_with_the_prescribed_restitution():
    model, info = build_coupled(load_coupled_config(tomllib.loads(BOUNCE)))
    dem, p = model.dem, model.dem.particles
    throws = [([0.0185, 0.0035, 0.005], [0.5, 0, 0], 0),   # upstream face
              ([0.0225, 0.0065, 0.005], [0, -0.5, 0], 1),  # top face
              ([0.0265, 0.0035, 0.005], [-0.5, 0, 0], 0)]  # downstream face
    for start, velocity, axis in throws:
        p.position[0], p.velocity[0], p.angular_velocity[0] = start, velocity, 0.0
        dem.rebuild_if_moved()
        dem.invalidate_skipped_tests()
        for _ in range(1000):
            model.step()
            if p.velocity[0, axis] * velocity[axis] < 0 and dem.max_overlap[0] == 0:
                break
        # measured 0.70034 on every face (dt = t_c / 229, air drag included); asserted
        # 3e-3 (6 x)
        assert -p.velocity[0, axis] / velocity[axis] == pytest.approx(0.7, abs=3e-3)


def test_solid_box_errors_name_the_key():
    data = tomllib.loads(BOUNCE)
    data["fluid"]["solids"][0]["upper"] = [0.015, 0.005, 0.01]
    with pytest.raises(ConfigError, match=r"fluid.solids\[0\]: lower .* must lie below"):
        load_coupled_config(data)
    data = tomllib.loads(BOUNCE)
    data["fluid"]["solids"][0]["upper"] = [0.05, 0.005, 0.01]
    with pytest.raises(ConfigError, match=r"fluid.solids\[0\].upper .* in the domain"):
        load_coupled_config(data)
    data = tomllib.loads(BOUNCE)
    data["particles"]["insert"][0]["region_lower"] = [0.02, 0.0, 0.0]
    data["particles"]["insert"][0]["region_upper"] = [0.025, 0.005, 0.01]
    with pytest.raises(ConfigError, match=r"particles.insert\[0\]: particle 0 .* overlaps "
                                          r"the solid box"):
        build_coupled(load_coupled_config(data))
    data = tomllib.loads(BOUNCE)
    data["fluid"]["les"] = "smagorinsky"
    data["fluid"]["van_driest_a_plus"] = 26.0
    with pytest.raises(ConfigError, match="fluid.van_driest_a_plus = 26.0 with fluid.solids"):
        load_coupled_config(data)


def test_corners_off_the_grid_lines_are_snapped_with_a_warning():
    data = tomllib.loads(BOUNCE)
    data["fluid"]["solids"][0]["upper"] = [0.0260, 0.005, 0.01]  # dx = 2.5 mm: 0.025
    model, info = build_coupled(load_coupled_config(data))
    assert any("fluid.solids[0].upper[0] = 0.026 m snapped to the grid line 0.025 m" in w
               for w in info["warnings"])
    box = model.dem.walls[-1]
    assert box.upper == pytest.approx((0.025, 0.005, 0.01))  # the DEM sees the snapped box


def test_bad_solid_masks_are_refused_in_one_line():
    """A mask of another shape, and a whole grid's mask with every cell solid, are refused
    before any work; a block's cells may all be solid (its neighbours' cells are fluid)."""
    grid = StructuredGrid(X_FACES, Y_FACES, Z_FACES)
    periodic = (True, False, True)
    with pytest.raises(ValueError, match="mask has shape"):
        BlockedCells(grid, np.zeros((2, 2, 2), bool), periodic)
    solid = np.ones(grid.shape, bool)
    with pytest.raises(ValueError, match="every cell of the grid is blocked"):
        BlockedCells(grid, solid, periodic)
    layer = np.zeros((1,) + tuple(grid.shape[1:]), bool)
    assert BlockedCells(grid, solid, periodic, neighbours={(0, 0): layer}).fluid_volume == 0.0
