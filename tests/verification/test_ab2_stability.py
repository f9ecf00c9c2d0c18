"""Stability of the AB2 advection step and the coupled run's fluid step control.

The bound the coupled run keeps (``numerics.time_stability``) rests on the von Neumann
amplification of AB2 with central advection. Here the flow solver itself is shown to amplify
its most unstable resolved mode (four cells per wavelength, carried by a uniform stream) by
exactly that recurrence, and the coupled model to split a coupled step whose CFL number is
above the target into fluid steps below it, conserving momentum, restarting exactly and
stopping past the limit.
"""

import numpy as np
import pytest

from grainflow.errors import InstabilityError
from grainflow.fluid.solver import FlowSolver
from grainflow.numerics.grids import StructuredGrid
from grainflow.numerics.time_stability import CFL_LIMIT, CFL_TARGET, ab2_growth, \
    ab2_sequence, fluid_cycles, split_substeps

from conftest import periodic_particle_box

RHO, MU = 1000.0, 1.0e-3


def test_growth_follows_its_small_cfl_expansion():
    # |g| = 1 + C^4 / 4 + O(C^6): at C = 0.05 the relative difference is O(C^2) (measured
    # 0.5 %); 3 % bound
    c = 0.05
    assert ab2_growth(c) == pytest.approx(c ** 4 / 4.0, rel=0.03)
    # the figures quoted in the docstring and the configuration notes
    assert ab2_growth(0.5) == pytest.approx(0.0267, abs=5e-4)
    assert ab2_growth(1.0) == pytest.approx(0.522, abs=5e-3)


@pytest.mark.parametrize("cfl", [0.3, 0.5, 1.0])
def test_flow_solver_amplifies_its_grid_mode_as_the_ab2_recurrence(cfl):
    """v = A sin(k x) with k dx = pi / 2, carried by u = U in a periodic box, nu = 0: the
    central flux gives dv/dt = -i U / dx v for the mode, so after n steps (Euler first, as
    the solver starts) v = Im(y_n exp(i k x)) with y_n of ``ab2_sequence``. The mode is
    divergence-free and the projection leaves it alone; the solver must follow the
    recurrence to round-off (measured 1e-15 of the mode's amplitude; bound 1e-10)."""
    n, length, speed, amplitude = 16, 1.0, 1.0, 1e-6
    dx = length / n
    grid = StructuredGrid.uniform((0.0, 0.0, 0.0), (length,) * 3, (n, 4, 4))
    solver = FlowSolver(grid, periodic=(True, True, True), kinematic_viscosity=0.0)
    x = grid.centers[0][:, None, None] * np.ones(grid.shape)
    k = 2.0 * np.pi * 4 / length  # k dx = pi / 2
    u = np.zeros((3,) + grid.shape)
    u[0] = speed
    u[1] = amplitude * np.sin(k * x)
    solver.set_velocity(u)
    dt = cfl * dx / speed
    steps = 30
    for _ in range(steps):
        solver.step(dt)
    expected = np.imag(ab2_sequence(cfl, steps)[-1] * np.exp(1j * k * x)) * amplitude
    v = solver.velocity.interior[1]
    assert np.max(np.abs(v - expected)) < 1e-10 * np.max(np.abs(expected))
    # the mode's amplitude (discrete sine and cosine projections) grew as the principal root
    # predicts from the first AB2 step on (the parasitic root, |g| ~ C / 2, has died out)
    a = 2.0 * np.mean(v * np.sin(k * x))
    b = 2.0 * np.mean(v * np.cos(k * x))
    y = ab2_sequence(cfl, steps)
    assert np.hypot(a, b) == pytest.approx(abs(y[-1]) * amplitude, rel=1e-9)
    assert abs(y[-1]) / abs(y[1]) > (1.0 + 0.9 * ab2_growth(cfl)) ** (steps - 1)


def test_cycle_count_and_split():
    assert fluid_cycles(0.4, 10) == 1
    assert fluid_cycles(1.2, 10) == 3  # ceil(1.2 / 0.5)
    assert fluid_cycles(30.0, 10) == 10  # at most one particle step per fluid step
    assert fluid_cycles(0.1, 10, previous=8) == 4  # the fluid step at most doubles
    assert split_substeps(10, 3) == [4, 3, 3]
    assert sum(split_substeps(7, 7)) == 7


def _fast_box(speed, **options):
    """The closed periodic particle box (4 sub-steps, explicit exchange) with a uniform
    stream ``speed`` [m/s] along x added to the fluid."""
    model, _ = periodic_particle_box(RHO, MU, **options)
    u = np.zeros((3,) + model.flow.grid.shape)
    u[0] = speed
    model.flow.set_velocity(u)
    return model


def test_coupled_step_splits_a_fast_flow_and_conserves_momentum():
    # dt = 4 x 2e-5 s, cells 2 mm: C = 30 x 8e-5 / 2e-3 = 1.2 over the coupled step -> three
    # fluid steps of 2, 1, 1 particle steps; the explicit exchange hands each fluid step the
    # impulse of the previous one's sub-steps, so momentum stays conserved to round-off
    model = _fast_box(30.0)
    p0 = model.total_momentum()
    scale = float(np.sum(model.dem.particles.mass) * 30.0)
    for _ in range(40):
        model.step()
        assert model.cycles == 3
        assert model.flow.cfl(model.cycle_dt) <= CFL_TARGET * 1.01
        assert np.allclose(model.total_momentum(), p0, rtol=0.0, atol=1e-12 * scale)
    assert model.time == pytest.approx(40 * model.dt, rel=1e-12)
    assert model.dem.step_count == 40 * model.substeps
    assert model.diagnostics()["fluid_cycles"] == 3
    assert model.diagnostics()["fluid_steps"] == 40 * 3


def test_split_coupled_run_restarts_exactly():
    a = _fast_box(30.0)
    for _ in range(10):
        a.step()
    b = _fast_box(30.0)
    b.load_state_dict({k: np.array(v) for k, v in a.state_dict().items()})
    for _ in range(5):
        a.step()
        b.step()
    assert np.array_equal(a.flow.velocity.interior, b.flow.velocity.interior)
    assert np.array_equal(a.dem.particles.velocity, b.dem.particles.velocity)


def test_coupled_run_stops_past_the_cfl_limit():
    # C = 120 x 8e-5 / 2e-3 = 4.8: even four fluid steps of one particle step each leave 1.2
    model = _fast_box(120.0)
    with pytest.raises(InstabilityError, match="cfl_limit"):
        model.step()
    assert model.cycles == 4
    # the same flow with the limit raised above 1.2 runs on
    model = _fast_box(120.0, cfl_limit=1.5)
    model.step()
    assert 1.0 < model.flow.cfl(model.cycle_dt) < 1.5
    assert CFL_LIMIT == 1.0
