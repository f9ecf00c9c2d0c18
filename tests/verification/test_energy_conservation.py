"""Kinetic-energy budget of the discretisation (inviscid flow, nu = 0).

An inviscid incompressible flow in a periodic box (or between free-slip walls) conserves its
kinetic energy. The discrete scheme must not produce energy, and what it dissipates must come
from known sources only:

* the convection ``-div(F u_f)`` with divergence-free face fluxes F and the mean interpolation
  ``u_f = (u_L + u_R)/2`` is skew-adjoint: its energy rate is zero to round-off on uniform and
  on stretched grids (``interpolation="mean"``, the default); with the distance-weighted linear
  interpolation (the scheme before 0.2) it is not, on a stretched grid;
* the collocated projection (cell velocity corrected with the cell gradient, face fluxes with
  the compact one) dissipates energy at the grid scale; the loss does not vanish with dt but
  converges at a high order in dx (measured below), and with the mean interpolation and its
  adjoint gradient it never turns into a production of energy on a stretched grid.

Field: a sum of 12 random Fourier modes |k| <= 2 (seeded), projected to zero divergence.
"""

import numpy as np
import pytest

from grainflow.fluid.solver import FlowSolver
from grainflow.numerics.boundaries import BoundaryConditions, FreeSlip, Periodic
from grainflow.numerics.grids import StructuredGrid, Tanh, Uniform, axis_faces

L = 2.0 * np.pi


def _grid(n, stretched):
    y = Tanh(0.0, L, n, 1.8) if stretched else Uniform(0.0, L, n)
    return StructuredGrid(axis_faces(Uniform(0.0, L, n)), axis_faces(y),
                          axis_faces(Uniform(0.0, L, n)))


def _field(grid, seed=1, kmax=2):
    rng = np.random.default_rng(seed)
    x, y, z = np.meshgrid(*grid.centers, indexing="ij")
    u = np.zeros((3,) + x.shape)
    for _ in range(12):
        k = rng.integers(-kmax, kmax + 1, 3)
        a = rng.normal(size=3)
        ph = rng.uniform(0.0, 2.0 * np.pi, 3)
        for c in range(3):
            u[c] += (a[c] * np.sin(k[0] * x + ph[0]) * np.sin(k[1] * y + ph[1] + c)
                     * np.cos(k[2] * z + ph[2]))
    return u


def _solver(n, stretched, interpolation="mean"):
    grid = _grid(n, stretched)
    if stretched:  # free-slip walls on the stretched axis
        bcs = BoundaryConditions.from_axes(Periodic(), FreeSlip(), Periodic())
        s = FlowSolver(grid, kinematic_viscosity=0.0, boundary_conditions=bcs,
                       interpolation=interpolation)
    else:
        s = FlowSolver(grid, periodic=(True, True, True), kinematic_viscosity=0.0,
                       interpolation=interpolation)
    s.set_velocity(_field(grid))
    return s


def _energy_change(n, stretched, dt, t_end=1.0, interpolation="mean"):
    s = _solver(n, stretched, interpolation)
    e0 = s.kinetic_energy()
    for _ in range(int(round(t_end / dt))):
        s.step(dt)
    return (s.kinetic_energy() - e0) / e0


def _relative_convective_rate(s):
    """Convective energy rate over E |u|_max / L (the rate of an O(1) change per eddy time)."""
    e = s.kinetic_energy()
    umax = float(np.max(np.abs(s.velocity.interior)))
    return s.energy_rates()["convection"] / (e * umax / L)


@pytest.mark.parametrize("stretched", [False, True])
def test_convection_conserves_energy_on_uniform_and_stretched_grids(stretched):
    s = _solver(16, stretched)
    rate = _relative_convective_rate(s)
    # measured ~1e-16 (round-off); bound 1e-12
    assert abs(rate) < 1e-12, f"convective energy rate {rate:.2e} E |u|/L"
    # the pressure gradient of a fresh projection is zero, the energy rate with it
    assert s.energy_rates()["pressure"] == 0.0


def test_linear_interpolation_convection_is_not_conservative_on_stretched_grid():
    # the scheme before 0.2: measured -1.9e-3 E |u|/L on this grid; so the check above can fail
    rate = _relative_convective_rate(_solver(16, True, "linear"))
    assert abs(rate) > 1e-5, f"linear interpolation: convective rate {rate:.2e} E |u|/L"


@pytest.fixture(scope="module")
def changes():
    """Relative energy change over t = 1 (about one eddy time; CFL <= 0.25)."""
    return {(n, st, dt): _energy_change(n, st, dt) for n, st, dt in
            [(16, False, 0.02), (16, False, 0.01), (32, False, 0.01), (16, True, 0.01),
             (32, True, 0.005)]}


def test_no_energy_production(changes):
    # measured over t = 1: -1.6e-2, -1.5e-2, -9.0e-4 (uniform), -2.9e-2, -3.5e-3 (stretched)
    for key, de in changes.items():
        assert de < 0.0, f"(n, stretched, dt) = {key}: the energy grew by {de:.2e}"


def test_linear_interpolation_produces_energy_on_stretched_grid():
    # the scheme before 0.2 (linear interpolation, Lagrange cell gradient) on the 32 grid:
    # measured +4.2e-3 over t = 1 (+6.6e-4 on 16): the energy grows with nu = 0
    de = _energy_change(32, True, 0.005, interpolation="linear")
    assert de > 1e-3, f"linear interpolation: energy change {de:.2e}"


def test_projection_dissipation_independent_of_dt_and_high_order_in_dx(changes):
    # measured: -1.60e-2 (dt 0.02) and -1.47e-2 (dt 0.01) on 16^3 (9 % apart), -9.0e-4 on
    # 32^3: order 4.0 in dx; bounds: 50 % for the dt change, order > 3
    d16, d16h, d32 = changes[(16, False, 0.02)], changes[(16, False, 0.01)], \
        changes[(32, False, 0.01)]
    assert abs(d16h / d16 - 1.0) < 0.5, f"dt dependence: {d16:.3e} -> {d16h:.3e}"
    order = np.log2(d16h / d32)
    assert order > 3.0, f"order of the dissipation in dx {order:.2f} ({d16h:.2e}, {d32:.2e})"


def test_stretched_grid_dissipation_converges(changes):
    # measured -2.85e-2 (16) and -3.49e-3 (32): order 3.0; bound > 2
    d16, d32 = changes[(16, True, 0.01)], changes[(32, True, 0.005)]
    order = np.log2(d16 / d32)
    assert order > 2.0, f"order of the dissipation in dx {order:.2f} ({d16:.2e}, {d32:.2e})"
