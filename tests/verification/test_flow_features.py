"""Verification of the flow solver's semi-implicit scheme and the coupling-facing features
(issue 4): Crank-Nicolson wall-normal diffusion beyond the explicit limit, inflow/outflow
faces, a time-varying void fraction in the continuity equation, the implicit drag sink,
bulk-velocity driving and checkpoint/restart.
"""

import numpy as np
import pytest

from grainflow.fluid import FlowSolver
from grainflow.numerics.boundaries import BoundaryConditions, Dirichlet, Inflow, Outflow, \
    Periodic
from grainflow.numerics.grids import StructuredGrid, Tanh, Uniform

H = 1.0
NU = 1.0
G = 8.0  # Poiseuille centreline velocity G H^2 / (8 NU) = 1 m/s


def _channel(ny=24, **kw):
    grid = StructuredGrid.stretched(Uniform(0.0, 4.0, 4), Tanh(0.0, H, ny, 1.5),
                                    Uniform(0.0, 4.0, 4))
    bcs = BoundaryConditions.from_axes(Periodic(), Dirichlet(0.0), Periodic())
    return FlowSolver(grid, kinematic_viscosity=NU, boundary_conditions=bcs, **kw)


def _explicit_dt(grid):
    return 0.5 * float(np.min(grid.widths[1])) ** 2 / (2.0 * NU)


def test_crank_nicolson_poiseuille_far_beyond_explicit_limit():
    # dt = 200x the explicit viscous limit of the 0.014 h wall cell; from rest to the steady
    # parabola (t = 2 h^2/nu, 20 e-folds of the slowest mode). Measured: 0.47 % of u_c (the
    # spatial error of this grid, the same as the explicit scheme's)
    flow = _channel(body_force=(G, 0.0, 0.0))
    assert flow.implicit_axis == 1
    dt = 200.0 * _explicit_dt(flow.grid)
    steps = int(np.ceil(2.0 / dt))
    for _ in range(steps):
        flow.step(dt)
    y = flow.grid.centers[1]
    exact = G / (2.0 * NU) * y * (H - y)
    err = float(np.max(np.abs(flow.velocity.interior[0, 0, :, 0] - exact)))
    assert err < 1e-2, f"steady error {err:.3e} of u_c after {steps} steps of dt={dt:.3e}"
    assert np.all(np.isfinite(flow.velocity.interior))


def test_ab2cn_second_order_in_time_on_decaying_channel_mode():
    # u = sin(pi y) e_x decays as exp(-pi^2 nu t) (no forcing); the discrete solution at
    # t = 0.05 with dt, dt/2, dt/4 against a dt/16 reference: fitted order 2 within 0.2
    def run(dt, t_end=0.05):
        flow = _channel(ny=32)
        y = flow.grid.centers[1]
        u = np.zeros((3,) + flow.grid.shape)
        u[0] = np.sin(np.pi * y)[None, :, None]
        flow.set_velocity(u)
        for _ in range(int(round(t_end / dt))):
            flow.step(dt)
        return flow.velocity.interior[0, 0, :, 0].copy()

    ref = run(0.05 / 128)
    dts = np.array([0.05 / 8, 0.05 / 16, 0.05 / 32])
    errs = np.array([np.max(np.abs(run(dt) - ref)) for dt in dts])
    order = np.polyfit(np.log(dts), np.log(errs), 1)[0]
    assert abs(order - 2.0) < 0.2, f"measured time order {order:.2f}, errors {errs}"


def _bed(eps, inflow=0.5, n=(4, 24, 4)):
    grid = StructuredGrid.uniform((0.0, 0.0, 0.0), (0.2, 1.0, 0.2), n)
    bcs = BoundaryConditions.from_axes(Periodic(), (Inflow((0.0, inflow, 0.0)), Outflow()),
                                       Periodic())
    return FlowSolver(grid, kinematic_viscosity=1e-3, fluid_fraction=eps, boundary_conditions=bcs,
                      pressure_tolerance=1e-12)


def test_inflow_outflow_plug_flow_through_variable_eps():
    # eps = 0.4 in the lower half, 1 above (smooth); superficial flow U_s = 0.5 m/s stays
    # uniform: eps u_y = U_s everywhere, outflow flux = inflow flux, divergence zero
    grid_y = (np.arange(24) + 0.5) / 24
    eps = np.broadcast_to((0.7 - 0.3 * np.tanh((0.5 - grid_y) / 0.1))[None, :, None],
                          (4, 24, 4)).copy()
    flow = _bed(eps)
    u = np.zeros((3, 4, 24, 4))
    u[1] = 0.5 / eps
    flow.set_velocity(u)
    for _ in range(50):
        flow.step(2e-3)
    fy = flow.face_velocity[1] * flow.projection.eps_face[1]
    assert np.allclose(fy[:, 0, :], 0.5, rtol=1e-12)
    assert np.allclose(fy[:, -1, :], 0.5, rtol=1e-10), "outflow superficial flux != inflow"
    assert flow.max_divergence() < 1e-9
    err = np.max(np.abs(eps * flow.velocity.interior[1] - 0.5))
    assert err < 1e-3 * 0.5, f"superficial velocity deviates by {err:.2e} m/s"


def test_outflow_admits_no_backflow():
    """A downward jet in the top cells of a plug flow (0.5 m/s up, the jet -2 m/s in one
    column): the outlet's face flux never points into the domain (zero-gradient where the
    fluid leaves, zero where it would enter), the outflow still carries the inflow, and the
    jet decays instead of feeding itself through the outlet."""
    flow = _bed(np.ones((4, 24, 4)))
    u = np.zeros((3, 4, 24, 4))
    u[1] = 0.5
    u[1, 1, -4:, 1] = -2.0
    flow.set_velocity(u)
    area = 0.05 * 0.05
    for _ in range(40):
        flow.step(2e-3)
        top = flow.face_velocity[1][:, -1, :]
        assert np.all(top >= -1e-12), f"backflow through the outlet: {top.min():.3g} m/s"
        assert np.sum(top) * area == pytest.approx(0.5 * 0.2 * 0.2, rel=1e-9)
    assert flow.velocity.interior[1].min() > -1.0, "the jet at the outlet did not decay"


def test_time_varying_eps_satisfies_discrete_continuity():
    # eps changes between steps (a 'bed' expanding); after each step
    # sum_f eps_f U_f a_f / V + (eps^{n+1} - eps^n) / dt = 0 to solver tolerance, and the
    # outflow carries the inflow minus the growth of the fluid volume
    y = (np.arange(24) + 0.5) / 24
    flow = _bed(np.full((4, 24, 4), 0.6))
    flow.set_velocity(np.zeros((3, 4, 24, 4)))
    dt = 1e-3
    vol = flow.grid.cell_volumes
    for n in range(10):
        eps_old = flow.fluid_fraction.copy()
        eps_new = np.broadcast_to((0.6 + 0.02 * (n + 1) * np.exp(-((y - 0.3) / 0.1) ** 2))
                                  [None, :, None], (4, 24, 4)).copy()
        flow.set_fluid_fraction(eps_new)
        flow.step(dt)
        residual = flow.divergence() + (eps_new - eps_old) / dt
        assert np.max(np.abs(residual)) < 1e-8, f"step {n}: continuity residual"
        area = flow.grid.face_area(1)[:, -1, :]
        q_out = float(np.sum(flow.face_velocity[1][:, -1, :] * flow.projection.eps_face[1][
            :, -1, :] * area))
        q_in = 0.5 * float(np.sum(area))
        growth = float(np.sum((eps_new - eps_old) / dt * vol))
        assert q_out == pytest.approx(q_in - growth, rel=1e-9, abs=1e-12)


def test_implicit_drag_relaxes_to_particle_velocity():
    # uniform fluid at rest, sink K (u - v): u^{n+1} = (u^n + dt K/rho v) / (1 + dt K/rho)
    # (backward Euler of du/dt = -K/rho (u - v)), stable for dt K / rho = 50
    grid = StructuredGrid.uniform((0.0, 0.0, 0.0), (1.0, 1.0, 1.0), (4, 4, 4))
    flow = FlowSolver(grid, kinematic_viscosity=0.0, density=2.0, fluid_fraction=0.5)
    v = np.array([0.3, -0.1, 0.2])
    k = 1000.0
    dt = 0.1
    flow.drag_coefficient[...] = k
    flow.momentum_source[...] = k * v[:, None, None, None]
    flow.set_velocity(np.zeros((3, 4, 4, 4)))
    u = np.zeros(3)
    for _ in range(3):
        flow.step(dt)
        u = (0.5 * u + dt * k / 2.0 * v) / (0.5 + dt * k / 2.0)  # eps (u^{n+1} - u^n)
        assert np.allclose(flow.velocity.interior, u[:, None, None, None], rtol=1e-12,
                           atol=1e-14)


def test_bulk_velocity_driving_reaches_poiseuille():
    # target U_b = 2/3 (u_c = 1): the steady driving force equals the wall shear 12 nu U_b/h^2
    # per unit volume (rho = 1); measured -0.56 % (force and u_c: the spatial error of the grid)
    flow = _channel(target_bulk_velocity=2.0 / 3.0)
    dt = 100.0 * _explicit_dt(flow.grid)
    for _ in range(int(np.ceil(2.0 / dt))):
        flow.step(dt)
    assert flow.bulk_velocity(0) == pytest.approx(2.0 / 3.0, rel=1e-12)
    assert flow.driving_force[0] == pytest.approx(G, rel=1e-2)
    assert float(np.max(flow.velocity.interior[0])) == pytest.approx(1.0, rel=1e-2)


@pytest.mark.parametrize("scheme", ["ab2cn", "heun"])
def test_restart_from_state_is_bit_for_bit(scheme):
    def make():
        grid = StructuredGrid.stretched(Uniform(0.0, 2.0, 6), Tanh(0.0, 1.0, 8, 1.2),
                                        Uniform(0.0, 1.0, 4))
        bcs = BoundaryConditions.from_axes(Periodic(), Dirichlet(0.0), Periodic())
        f = FlowSolver(grid, kinematic_viscosity=0.01, boundary_conditions=bcs, time_scheme=scheme,
                       les="smagorinsky", body_force=(1.0, 0.0, 0.0))
        x, y, z = np.meshgrid(*grid.centers, indexing="ij")
        f.set_velocity(np.stack([y * (1 - y) + 0.1 * np.sin(np.pi * x) * np.sin(2 * np.pi * z),
                                 0.05 * np.sin(np.pi * y) * np.cos(np.pi * x), 0.0 * x]))
        return f

    straight = make()
    for _ in range(10):
        straight.step(0.01)
    first = make()
    for _ in range(5):
        first.step(0.01)
    saved = {k: v.copy() for k, v in first.state().items()}
    second = make()
    second.load_state(saved)
    for _ in range(5):
        second.step(0.01)
    assert np.array_equal(second.velocity.data, straight.velocity.data)
    assert np.array_equal(second.pressure, straight.pressure)
    assert second.time == straight.time and second.steps == straight.steps


def test_rejects_bad_inputs():
    flow = _channel()
    with pytest.raises(ValueError, match="dt"):
        flow.step(-1.0)
    with pytest.raises(ValueError, match="incompressible"):
        flow.set_fluid_fraction(0.5)
    with pytest.raises(ValueError, match="time_scheme"):
        _channel(time_scheme="rk4")
    with pytest.raises(ValueError, match="implicit_axis"):
        _channel(implicit_axis=0)
    grid = StructuredGrid.uniform((0.0, 0.0, 0.0), (1.0, 1.0, 1.0), (4, 4, 4))
    bcs = BoundaryConditions.from_axes(Periodic(), (Inflow((0.0, -1.0, 0.0)), Outflow()),
                                       Periodic())
    with pytest.raises(ValueError, match="into"):
        FlowSolver(grid, boundary_conditions=bcs)
    flow = FlowSolver(grid, fluid_fraction=0.5)
    with pytest.raises(ValueError, match=r"\(0, 1\]"):
        flow.set_fluid_fraction(np.full((4, 4, 4), 1.5))


def test_transpose_stress_exact_for_linear_fields():
    # u = (b x, 0, 0), nu = 1 + 0.5 x: div(nu grad u^T)_x = d/dx(nu b) = 0.5 b exactly (the
    # central derivative is exact for linear data) away from the walls' ghost closure
    grid = StructuredGrid.stretched(Tanh(0.0, 2.0, 10, 1.2), Uniform(0.0, 1.0, 4),
                                    Uniform(0.0, 1.0, 4))
    bcs = BoundaryConditions.from_axes(Dirichlet(0.0), Periodic(), Periodic())
    flow = FlowSolver(grid, boundary_conditions=bcs, viscous_transpose=True)
    x = np.meshgrid(*grid.centers, indexing="ij")[0]
    b = 0.7
    flow.set_velocity(np.stack([b * x, 0 * x, 0 * x]), project=False)
    flow.velocity.data[0, 0] = b * (2 * 0.0 - grid.centers[0][0])  # linear ghost values
    flow.velocity.data[0, -1] = b * (2 * 2.0 - grid.centers[0][-1])
    nu = flow._nu_field
    nu.interior[0] = 1.0 + 0.5 * x
    nu.data[0, 0] = 1.0 + 0.5 * (-grid.centers[0][0])
    nu.data[0, -1] = 1.0 + 0.5 * (4.0 - grid.centers[0][-1])
    t = flow._transpose_stress(flow.velocity, nu)
    assert np.allclose(t[0, 2:-2], 0.5 * b, rtol=1e-10)
    assert np.allclose(t[1:], 0.0, atol=1e-12)
