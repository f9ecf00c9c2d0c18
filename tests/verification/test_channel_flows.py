"""Verification of the fluid solver with walls on the y axis (x, z periodic) on a
tanh-stretched y grid (issue 4, verification: laminar Poiseuille and Couette flow on
stretched grids, divergence after projection with walls).

Set-up: channel 0 <= y <= h = 1 m, 4 x 24 x 4 cells, ``Tanh(beta=1.5)`` clustering at both
walls (first cell 0.014 h, growth ratio <= 1.25), nu = 1 m^2/s, explicit dt = 0.9 dy_min^2 /
(2 nu) (the viscous limit of the wall cell).

* Poiseuille (body force G = mean pressure gradient): u = G/(2 nu) y (h - y), centreline
  u_c = G h^2 / (8 nu) = 1 m/s. Two checks: (1) the scheme's discrete steady state (the zero of
  the solver's own right-hand side, which is affine in u for u = u(y) e_x) is within 1 % of
  u_c of the exact parabola (measured 0.47 %; 1.86 % / 0.47 % / 0.12 % on 12 / 24 / 48
  cells: second order; the same 0.47 % was reached marching from rest to t = 1.5 h^2/nu); (2) started from the exact profile and marched
  over 0.1 h^2/nu (1136 steps) the solution stays within 1 % of u_c, the wall-normal and
  spanwise velocities stay zero, and the distance to the discrete steady state decays like the
  slowest viscous mode exp(-pi^2 nu t / h^2) (so the march converges to that steady state).
* Free-slip top (half channel of height 2h): u = G/(2 nu) y (2h - y), same checks (measured
  steady error 0.12 % of the top velocity).
* Couette (top wall moving with U, Dirichlet (U, 0, 0)): the linear profile is an exact
  discrete steady state; started from it, it is preserved to 1e-6 relative over 400 steps
  (measured ~1e-15).
* Face-flux divergence after every step with walls, from a 3-D perturbed start: below 1e-8
  (relative to max|u| / dy_min), FFT and MG-PCG pressure solves; wall-normal face velocity
  exactly zero.
"""

import numpy as np
import pytest

from grainflow.fluid import FlowSolver
from grainflow.numerics.boundaries import BoundaryConditions, Dirichlet, FreeSlip, Periodic, \
    fill_halo
from grainflow.numerics.fields import Field
from grainflow.numerics.grids import StructuredGrid, Tanh, Uniform
from grainflow.numerics.operators import face_gradient

H = 1.0
NU = 1.0
G = 8.0  # u_c = G H^2 / (8 NU) = 1 m/s
NY = 24
BETA = 1.5


def _grid():
    return StructuredGrid.stretched(Uniform(0.0, 4.0, 4), Tanh(0.0, H, NY, BETA),
                                    Uniform(0.0, 4.0, 4))


def _dt(grid):
    return 0.9 * float(np.min(grid.widths[1])) ** 2 / (2.0 * NU)


def _profile_field(grid, profile):
    """(3, nx, ny, nz) velocity with u = profile(y), v = w = 0."""
    u = np.zeros((3,) + tuple(grid.shape))
    u[0] = profile(grid.centers[1])[None, :, None]
    return u


def _discrete_steady(flow):
    """Zero of the solver's explicit right-hand side for u = u(y) e_x (affine in u there:
    advection vanishes, the pressure stays zero), by evaluating R on unit profiles."""
    grid = flow.grid
    ny = grid.shape[1]

    def rhs_x(col):
        f = Field(grid, 3, 1, "probe")
        f.set_interior(_profile_field(grid, lambda y: col))
        fill_halo(f, flow.bcs)
        r = flow._rhs(f, flow.projection.face_velocity(f))
        return r[0, 0, :, 0]

    r0 = rhs_x(np.zeros(ny))
    a = np.stack([rhs_x(np.eye(ny)[j]) - r0 for j in range(ny)], axis=1)
    return np.linalg.solve(a, -r0)


POISEUILLE_CASES = {
    "no_slip": (BoundaryConditions.from_axes(Periodic(), Dirichlet(0.0), Periodic()),
                lambda y: G / (2.0 * NU) * y * (H - y)),
    "free_slip_top": (BoundaryConditions.from_axes(Periodic(), (Dirichlet(0.0), FreeSlip()),
                                                   Periodic()),
                      lambda y: G / (2.0 * NU) * y * (2.0 * H - y)),
}


@pytest.mark.parametrize("case, t_end", [("no_slip", 0.1), ("free_slip_top", 0.03)])
def test_poiseuille_stretched(case, t_end):
    bcs, exact = POISEUILLE_CASES[case]
    grid = _grid()
    flow = FlowSolver(grid, kinematic_viscosity=NU, body_force=(G, 0.0, 0.0),
                              boundary_conditions=bcs)
    ex = exact(grid.centers[1])
    uref = float(np.max(ex))
    # (1) steady state of the discretisation against the exact parabola
    steady = _discrete_steady(flow)
    steady_err = float(np.max(np.abs(steady - ex))) / uref
    assert steady_err < 1e-2, f"{case}: discrete steady error {steady_err:.3e} of u_ref"
    # (2) march from the exact profile
    flow.set_velocity(_profile_field(grid, exact))
    d0 = float(np.max(np.abs(ex - steady)))
    dt = _dt(grid)
    steps = int(np.ceil(t_end / dt))
    worst = 0.0
    for n in range(steps):
        flow.step(dt)
        if n % 50 == 0 or n == steps - 1:
            u = flow.velocity.interior
            worst = max(worst, float(np.max(np.abs(u[0] - ex[None, :, None]))) / uref)
            assert np.max(np.abs(u[1:])) < 1e-12 * uref, f"{case}: v, w not zero"
    assert worst < 1e-2, f"{case}: max error {worst:.3e} of u_ref over {steps} steps"
    u = flow.velocity.interior[0]
    assert np.ptp(u, axis=(0, 2)).max() < 1e-12 * uref, f"{case}: profile not uniform in x, z"
    d1 = float(np.max(np.abs(u[0, :, 0] - steady)))
    # slowest viscous mode: no-slip both walls, lambda = pi^2 nu / h^2; free-slip top of a
    # 2h half channel: lambda = (pi / 2)^2 nu / h^2 (the height is h here)
    lam = (np.pi if case == "no_slip" else 0.5 * np.pi) ** 2 * NU / H ** 2
    assert d1 < 1.2 * np.exp(-lam * flow.time) * d0, \
        f"{case}: distance to the steady state {d1:.3e} vs {d0:.3e} e^(-lambda t)"
    assert flow.max_divergence(relative=True) < 1e-8


def test_couette_stretched_preserved():
    U = 1.0
    grid = _grid()
    bcs = BoundaryConditions.from_axes(Periodic(), (Dirichlet(0.0), Dirichlet((U, 0.0, 0.0))),
                                       Periodic())
    flow = FlowSolver(grid, kinematic_viscosity=NU, boundary_conditions=bcs)
    ex = U * grid.centers[1] / H
    flow.set_velocity(_profile_field(grid, lambda y: U * y / H))
    dt = _dt(grid)
    for _ in range(400):
        flow.step(dt)
    u = flow.velocity.interior
    err = float(np.max(np.abs(u[0] - ex[None, :, None]))) / U
    assert err < 1e-6, f"Couette: relative profile error {err:.3e}"
    assert np.max(np.abs(u[1:])) < 1e-12 * U
    # wall shear nu U / h from the ghost-cell face gradient at both walls
    tau = NU * face_gradient(flow.velocity, 1, flow.periodic)[0]
    assert np.allclose(tau[:, [0, -1]], NU * U / H, rtol=1e-10)


@pytest.mark.parametrize("method", ["fft", "mgpcg"])
def test_face_flux_divergence_with_walls(method):
    grid = _grid()
    bcs = BoundaryConditions.from_axes(Periodic(), (Dirichlet(0.0), Dirichlet((0.5, 0.0, 0.2))),
                                       Periodic())
    flow = FlowSolver(grid, kinematic_viscosity=0.05, body_force=(G, 0.0, 0.0),
                              boundary_conditions=bcs, pressure_method=method,
                              pressure_tolerance=1e-12)
    x, y, z = np.meshgrid(*grid.centers, indexing="ij")
    kx, kz = 2.0 * np.pi / 4.0, 2.0 * np.pi / 4.0
    u0 = np.stack([y * (H - y) + 0.3 * np.sin(kx * x) * np.sin(np.pi * y),
                   0.4 * np.cos(kx * x) * np.cos(kz * z) * np.sin(np.pi * y) ** 2,
                   0.2 * np.sin(kz * z + 0.3) * y])
    flow.set_velocity(u0)
    assert flow.max_divergence(relative=True) < 1e-8
    dt = 0.5 * _dt(grid)
    for _ in range(20):
        flow.step(dt)
        assert flow.max_divergence(relative=True) < 1e-8, \
            f"{method}: relative face-flux divergence {flow.max_divergence(relative=True):.2e}"
        fy = flow.face_velocity[1]
        assert np.all(fy[:, 0, :] == 0.0) and np.all(fy[:, -1, :] == 0.0)
    assert flow.projection.last_info["method"] == method
    assert np.all(np.isfinite(flow.velocity.interior))


def test_inflow_wall_is_rejected():
    grid = _grid()
    bcs = BoundaryConditions.from_axes(Periodic(), (Dirichlet((0.0, 0.1, 0.0)), Dirichlet(0.0)),
                                       Periodic())
    with pytest.raises(NotImplementedError):
        FlowSolver(grid, boundary_conditions=bcs)
