"""Verification of the incompressible fractional-step solver (grainflow.fluid) with the 2-D
Taylor-Green vortex u = sin x cos y e^{-2 nu t}, v = -cos x sin y e^{-2 nu t}, w = 0, in a
periodic box [0, 2 pi]^2 extruded over 4 cells in z (issue 4, verification)."""

import numpy as np
import pytest

from grainflow.fluid import FlowSolver
from grainflow.numerics.grids import StructuredGrid

NU = 0.1
L = 2.0 * np.pi


def _run(n, dt, t_end, nz=4):
    grid = StructuredGrid.uniform((0.0, 0.0, 0.0), (L, L, L * nz / n), (n, n, nz))
    flow = FlowSolver(grid, (True, True, True), kinematic_viscosity=NU)
    X, Y, _ = np.meshgrid(*grid.centers, indexing="ij")
    flow.set_velocity(np.stack([np.sin(X) * np.cos(Y), -np.cos(X) * np.sin(Y), 0.0 * X]))
    e0 = flow.kinetic_energy()
    div = []
    for _ in range(int(round(t_end / dt))):
        flow.step(dt)
        div.append(flow.max_divergence(relative=True))
    decay = np.exp(-2.0 * NU * flow.time)
    exact = np.stack([np.sin(X) * np.cos(Y) * decay, -np.cos(X) * np.sin(Y) * decay, 0.0 * X])
    err = float(np.sqrt(np.mean((flow.velocity.interior - exact) ** 2)))
    ke_err = abs(flow.kinetic_energy() / e0 / np.exp(-4.0 * NU * flow.time) - 1.0)
    return flow, err, ke_err, max(div)


@pytest.fixture(scope="module")
def spatial():
    # dt = 0.01: CFL <= 0.2 on the finest grid; temporal error ~1e-7, far below spatial
    return {n: _run(n, 0.01, 0.5) for n in (16, 32, 64)}


def test_face_flux_divergence_free_every_step(spatial):
    for n, (_, _, _, div) in spatial.items():
        assert div < 1e-8, f"n={n}: max relative face-flux divergence {div:.2e}"


def test_kinetic_energy_decay(spatial):
    # measured: 2.6e-3 (16), 6.4e-4 (32), 1.6e-4 (64) at t = 0.5
    tol = {16: 4e-3, 32: 1e-3, 64: 3e-4}
    for n, (_, _, ke_err, _) in spatial.items():
        assert ke_err < tol[n], f"n={n}: KE relative error {ke_err:.2e} vs e^(-4 nu t)"


def test_spatial_order_is_two(spatial):
    ns = np.array(sorted(spatial))
    errs = np.array([spatial[n][1] for n in ns])
    slope = -np.polyfit(np.log(ns), np.log(errs), 1)[0]
    assert abs(slope - 2.0) < 0.2, f"spatial order {slope:.3f}, errors {errs}"


def test_temporal_order_is_two():
    # fixed 32 x 32 x 4 grid; error against a dt = 0.0125 solution on the same grid
    ref = _run(32, 0.0125, 1.0)[0].velocity.interior
    dts = np.array([0.2, 0.1, 0.05])
    errs = []
    for dt in dts:
        flow, _, _, div = _run(32, dt, 1.0)
        assert div < 1e-8
        errs.append(float(np.sqrt(np.mean((flow.velocity.interior - ref) ** 2))))
    slope = np.polyfit(np.log(dts), np.log(errs), 1)[0]
    assert abs(slope - 2.0) < 0.2, f"temporal order {slope:.3f}, errors {errs}"
