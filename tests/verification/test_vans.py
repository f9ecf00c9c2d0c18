"""Verification of the VANS path of grainflow.fluid.FlowSolver (models.md 3.2,
Gidaspow model B, time-constant eps field): eps = 1 reproduces the incompressible solver,
constant eps reproduces its velocity (inviscid), a uniform superficial velocity through a
non-uniform eps stays uniform, and the superficial face flux eps_f U_f is divergence-free to
solver tolerance after every step."""

import numpy as np
import pytest

from grainflow.fluid import FlowSolver
from grainflow.numerics.boundaries import BoundaryConditions, FreeSlip, Periodic
from grainflow.numerics.grids import StructuredGrid

L = 2.0 * np.pi


def _taylor_green(eps, nu=0.1, n=16, steps=10, dt=0.05, scheme="ab2cn"):
    # the grad u^T stress (on by default on the VANS path) is off so that both paths solve
    # the same discrete equations
    grid = StructuredGrid.uniform((0.0, 0.0, 0.0), (L, L, L * 4 / n), (n, n, 4))
    flow = FlowSolver(grid, (True, True, True), kinematic_viscosity=nu, fluid_fraction=eps,
                              viscous_transpose=False, time_scheme=scheme)
    X, Y, _ = np.meshgrid(*grid.centers, indexing="ij")
    flow.set_velocity(np.stack([np.sin(X) * np.cos(Y), -np.cos(X) * np.sin(Y), 0.0 * X]))
    for _ in range(steps):
        flow.step(dt)
    return flow


@pytest.mark.parametrize("scheme", ["ab2cn", "heun"])
def test_eps_one_reproduces_incompressible_taylor_green(scheme):
    # measured: identical to the last bit (0.0) for u, U_f and p
    ref = _taylor_green(None, scheme=scheme)
    vans = _taylor_green(np.ones((16, 16, 4)), scheme=scheme)
    assert vans.fluid_fraction is not None and ref.fluid_fraction is None
    assert np.max(np.abs(vans.velocity.interior - ref.velocity.interior)) <= 1e-12
    assert np.max(np.abs(vans.pressure - ref.pressure)) <= 1e-12
    for a in range(3):
        assert np.max(np.abs(vans.face_velocity[a] - ref.face_velocity[a])) <= 1e-12


def test_constant_eps_inviscid_same_velocity():
    # nu = 0: m = eps u with constant eps gives the incompressible u, pressure scaled by eps
    ref = _taylor_green(None, nu=0.0)
    vans = _taylor_green(0.5, nu=0.0)
    assert np.max(np.abs(vans.velocity.interior - ref.velocity.interior)) <= 1e-12
    assert np.max(np.abs(vans.pressure - 0.5 * ref.pressure)) <= 1e-12


def _superficial_run(n, eps_axis, steps, bcs=None):
    """eps = 0.7 + 0.3 sin(2 pi s / L) along ``eps_axis`` (0.4 .. 1.0), superficial velocity
    (1, 0, 0) m/s, i.e. u = 1 / eps, no viscosity or forcing, CFL 0.2 on u_max = 2.5."""
    lengths = [L / 4, L / 4, L / 4]
    shape = [4, 4, 4]
    lengths[eps_axis], shape[eps_axis] = L, n
    grid = StructuredGrid.uniform((0.0, 0.0, 0.0), tuple(lengths), tuple(shape))
    s = np.meshgrid(*grid.centers, indexing="ij")[eps_axis]
    eps = 0.7 + 0.3 * np.sin(2.0 * np.pi * s / L)
    flow = FlowSolver(grid, kinematic_viscosity=0.0, fluid_fraction=eps, boundary_conditions=bcs)
    us = np.array([1.0, 0.0, 0.0])[:, None, None, None]
    flow.set_velocity(us / eps[None])
    dt = 0.2 * (L / n) / 2.5
    div, err = [], []
    for _ in range(steps):
        flow.step(dt)
        div.append(float(np.max(np.abs(flow.divergence()))))
        err.append(float(np.max(np.abs(eps[None] * flow.velocity.interior - us))))
    return flow, eps, np.array(div), np.array(err)


@pytest.fixture(scope="module")
def streamwise():
    return {n: _superficial_run(n, 0, 400) for n in (16, 32)}


def test_superficial_velocity_stays_uniform_eps_along_flow(streamwise):
    # measured with ab2cn (400 steps, t = 12.6 s (n=16) and 6.3 s (n=32)): max over all
    # steps 3.0e-3 (n=16), 4.6e-4 (n=32), a start-up transient of the collocated cell
    # correction (the pressure starts at 0) that shrinks with dx; after 400 steps 2.0e-8 and
    # 6.2e-11 (the Heun scheme of the first version: 6.8e-4, 4.0e-5; 7e-12, 3e-12)
    tol = {16: 4e-3, 32: 7e-4}
    final = {16: 1e-7, 32: 1e-9}
    for n, (_, _, _, err) in streamwise.items():
        assert err.max() < tol[n], f"n={n}: max |eps u - U_s| = {err.max():.2e}"
        assert err[-1] < final[n], f"n={n}: final |eps u - U_s| = {err[-1]:.2e}"


def test_model_b_steady_pressure(streamwise):
    # steady model B balance d/dx(U_s^2 / eps) = -dp/dx: p = -U_s^2 / eps + const;
    # measured deviation (peak to peak, ab2cn, the start-up transient still decaying)
    # 3.5e-7 (16) of a 1.46 range (Heun: 1.6e-10)
    for n, (flow, eps, _, _) in streamwise.items():
        dev = np.ptp(flow.pressure + 1.0 / eps)
        assert dev < 1e-6, f"n={n}: pressure deviates from -U_s^2/eps by {dev:.2e}"


def test_superficial_flux_divergence_free_every_step(streamwise):
    # measured max |div(eps_f U_f)| ~3e-15 1/s (FFT pressure solve)
    for n, (_, _, div, _) in streamwise.items():
        assert div.max() < 1e-10, f"n={n}: max |div(eps_f U_f)| = {div.max():.2e}"


def test_eps_across_flow_with_walls():
    # eps varying in y between free-slip walls, flow along x: steady state u = U_s / eps(y);
    # measured 0.0 for both (nothing varies along the flow)
    bcs = BoundaryConditions.from_axes(Periodic(), FreeSlip(), Periodic())
    flow, eps, div, err = _superficial_run(16, 1, 100, bcs)
    assert div.max() < 1e-10, f"max |div(eps_f U_f)| = {div.max():.2e}"
    assert err.max() < 1e-10, f"max |eps u - U_s| = {err.max():.2e}"


def test_model_a_divergence_free_mgpcg():
    # model A: div(eps grad phi) = div(eps_f U*_f)/dt with the variable-coefficient MG-PCG;
    # measured max |div(eps_f U_f)| 1.3e-15 1/s
    grid = StructuredGrid.uniform((0.0, 0.0, 0.0), (L, L / 4, L / 4), (16, 4, 4))
    x = grid.centers[0][:, None, None] + 0.0 * np.zeros((16, 4, 4))
    eps = 0.7 + 0.3 * np.sin(x)
    flow = FlowSolver(grid, kinematic_viscosity=0.0, fluid_fraction=eps, pressure_model="A")
    flow.set_velocity(np.array([1.0, 0.0, 0.0])[:, None, None, None] / eps[None])
    for _ in range(20):
        flow.step(0.02)
        assert flow.projection.last_info["method"] == "mgpcg"
        assert flow.max_divergence() < 1e-8


def test_eps_validation():
    grid = StructuredGrid.uniform((0.0, 0.0, 0.0), (1.0, 1.0, 1.0), (4, 4, 4))
    for bad in (0.0, 1.5, -np.ones((4, 4, 4))):
        with pytest.raises(ValueError):
            FlowSolver(grid, fluid_fraction=bad)
    with pytest.raises(ValueError):
        FlowSolver(grid, fluid_fraction=0.5, pressure_model="C")
