"""Added mass, fluid stress, lift and history forces in coupled CFD-DEM runs
(``coupling.point_forces``; docs/cfd-dem.md "Point forces in coupled runs")."""

import numpy as np
import pytest

from grainflow.coupling.coupled import CoupledModel
from grainflow.fluid import FlowSolver
from grainflow.numerics.boundaries import BoundaryConditions, Dirichlet, Periodic
from grainflow.numerics.grids import StructuredGrid
from grainflow.coupling import point_particles as pif
from grainflow.physics.lift import saffman_mei_lift

from conftest import make_model, periodic_particle_box
from sediment_helpers import sand_box

RHO, MU = 1000.0, 1.0e-3  # water
D = 0.5e-3
H = 4 * D
N = (4, 24, 4)
SIZE = (N[0] * H, N[1] * H, N[2] * H)
G = np.array([0.0, -9.81, 0.0])


def _column(positions, density=2500.0, mode="one-way", dt=2e-4, substeps=5, sort_every=20,
            exchange="implicit", **forces):
    """Spheres of 0.5 mm in a water column (x, z periodic, walls at y = 0 and H), Wen-Yu
    drag (Schiller-Naumann at eps -> 1), model B."""
    dem = make_model(positions, radius=0.5 * D, density=density, lower=(0.0, 0.0, 0.0),
                     upper=SIZE, periodic=(True, False, True), gravity=G, dt=dt,
                     sort_every=sort_every)
    grid = StructuredGrid.uniform((0.0, 0.0, 0.0), SIZE, N)
    bcs = BoundaryConditions.from_axes(Periodic(), Dirichlet(0.0), Periodic())
    flow = FlowSolver(grid, kinematic_viscosity=MU / RHO, density=RHO, boundary_conditions=bcs,
                      gravity=G, fluid_fraction=1.0 if mode == "full" else None)
    return CoupledModel(flow, dem, RHO, MU, substeps=substeps, mode=mode, drag_law="wen-yu",
                        exchange=exchange, **forces)


def _state(model):
    p = model.dem.particles
    return [p.position.copy(), p.velocity.copy(), model.flow.velocity.interior.copy(),
            model.flow.total_pressure.copy()]


@pytest.mark.parametrize("exchange", ["implicit", "explicit"])
def test_everything_off_is_bit_for_bit_the_plain_coupling(exchange):
    # two-way (full) coupling of three settling spheres: the keys absent and the keys at their
    # defaults give identical bits; switched on, the same run differs
    pos = [[2 * H, 20 * H, 2 * H], [1.2 * H, 18 * H, 2.7 * H], [2.7 * H, 16 * H, 1.3 * H]]
    runs = [_column(pos, mode="full", exchange=exchange),
            _column(pos, mode="full", exchange=exchange, added_mass=False, fluid_stress=False,
                    lift="none", history_model="none")]
    for m in runs:
        m.run(20)
    assert runs[1].point_forces is None
    for a, b in zip(_state(runs[0]), _state(runs[1])):
        assert np.array_equal(a, b)
    on = _column(pos, mode="full", exchange=exchange, added_mass=True, fluid_stress=True,
                 lift="saffman-mei+magnus", history_model="reduced").run(20)
    assert not np.array_equal(_state(on)[1], _state(runs[0])[1])
    assert np.all(np.isfinite(_state(on)[2]))


def _reference(forces, history_model=None, end=0.1, dt=2e-5):
    """Single-particle driver, quiescent water, converged time step."""
    model = pif.ParticleInFluid(D, 2500.0, RHO, MU, gravity=tuple(G), forces=forces,
                                history_model=history_model, record_every=20)
    out = model.run(end, dt)
    return out["t"], -out["velocity"][:, 0, 1]


@pytest.mark.parametrize("history_model", ["none", "basset", "mei-adrian", "window",
                                           "reduced"])
def test_settling_sphere_follows_single_particle_driver(history_model):
    # 0.5 mm glass in water (rho_p/rho_f = 2.5, tau_p = 35 ms, v_t = 73.4 mm/s), one-way, dt_p
    # = 0.2 ms, 5 sub-steps, 0.1 s, drag + added mass + fluid stress (+ history); coupled v(t)
    # at every fluid step against the single-particle driver with the same force set.
    # Measured max |v - v_ref| / v_t against the driver at dt = 20 us (converged): none
    # 0.22 %, basset 0.14 %, mei-adrian 0.21 %, window 0.21 % (mostly the particle's own
    # volume in the Wen-Yu drag, eps = 0.992 in its cell), reduced 0.21 % (its default
    # "integral" sampling converges at first order in dt; with the dissertation's sampling,
    # error ~ sqrt(dt), the reference had to run at the DEM step, 1.16 % off). Asserted
    # 0.5 %, 2.3 x the largest. The force set without the tested term is 7-24 % away.
    forces = "drag+added-mass" if history_model == "none" else "all"
    model = _column([[2 * H, 20 * H, 2 * H]], added_mass=True, fluid_stress=True,
                    history_model=history_model)
    t, v = [0.0], [0.0]
    for _ in range(100):
        model.step()
        t.append(model.time)
        v.append(-float(model.dem.particles.velocity[0, 1]))
    t_ref, v_ref = _reference(forces, None if history_model == "none" else history_model,
                              dt=2e-5)
    v_t = pif.terminal_velocity(D, 2500.0, RHO, MU)
    error = np.max(np.abs(np.interp(t, t_ref, v_ref) - np.asarray(v))) / v_t
    tolerance = 0.005
    assert error < tolerance, f"{history_model}: max |v - v_ref| = {100 * error:.3g} % of v_t"
    # the same comparison against the force set without the term would fail
    t_other, v_other = _reference("drag") if history_model == "none" else \
        _reference("drag+added-mass")
    other = np.max(np.abs(np.interp(t, t_other, v_other) - np.asarray(v))) / v_t
    assert other > 2 * tolerance, (error, other)


def test_light_sphere_rises_stably_with_added_mass():
    # rho_p/rho_f = 0.3: an explicit added mass c_m m_f dv/dt would amplify its lag by
    # c_m rho_f / rho_p = 1.7 per step; the predicted implicit acceleration keeps the free
    # particle on the driver's curve (measured max |v - v_ref| = 0.71 % of v_t = 42.8 mm/s)
    model = _column([[2 * H, 4 * H, 2 * H]], density=300.0, added_mass=True,
                    fluid_stress=True)
    t, v = [0.0], [0.0]
    for _ in range(100):
        model.step()
        t.append(model.time)
        v.append(float(model.dem.particles.velocity[0, 1]))
    out = pif.ParticleInFluid(D, 300.0, RHO, MU, gravity=tuple(G), forces="drag+added-mass",
                              record_every=10).run(0.1, 2e-5)
    v_t = pif.terminal_velocity(D, 300.0, RHO, MU)
    error = np.max(np.abs(np.interp(t, out["t"], out["velocity"][:, 0, 1]) - v)) / v_t
    assert error < 0.015, f"{100 * error:.3g} % of v_t"


def test_history_state_follows_particles_when_the_dem_reorders():
    # a heavy sphere overtakes a light one in the same cell column, so the DEM's cell sort
    # (sort_every = 1) swaps their rows mid-run; with the Basset history kept by ident the run
    # equals the unsorted one (one-way: the particles are independent)
    pos = [[1.5 * H, 19 * H, 1.0 * H], [1.5 * H, 18 * H, 3.0 * H]]
    rho = np.array([2500.0, 1300.0])
    runs = []
    for sort_every in (1, 0):
        m = _column(pos, density=rho, sort_every=sort_every, added_mass=True,
                    history_model="basset")
        swapped = False
        for _ in range(100):
            m.step()
            swapped |= not np.array_equal(m.dem.particles.ident, [0, 1])
        runs.append((m, swapped))
    (sorted_run, swapped), (plain, never) = runs
    assert swapped and not never
    p, q = sorted_run.dem.particles, plain.dem.particles
    order = np.argsort(p.ident)
    assert np.allclose(p.velocity[order], q.velocity, rtol=1e-10, atol=1e-13)
    assert np.allclose(p.position[order], q.position, rtol=1e-12, atol=1e-15)


def test_saffman_mei_lift_in_coupled_couette_flow():
    # plane Couette flow (walls at y = 0, Y moving at -U and +U, x and z periodic): u = G (y -
    # Y/2), w_z = -G; two fixed spheres at y = Y/2 +- 2 mm see the slip +-2 mm G along x and get
    # the pure law's Saffman-Mei lift towards the faster fluid (+y above, -y below):
    # measured relative error 3e-16 (a linear field is interpolated and differentiated exactly)
    d, U = 0.5e-3, 0.05
    size = (4e-3, 8e-3, 4e-3)
    grid = StructuredGrid.uniform((0.0, 0.0, 0.0), size, (4, 16, 4))
    bcs = BoundaryConditions.from_axes(Periodic(), (Dirichlet((-U, 0.0, 0.0)),
                                                    Dirichlet((U, 0.0, 0.0))), Periodic())
    flow = FlowSolver(grid, kinematic_viscosity=MU / RHO, density=RHO, boundary_conditions=bcs)
    shear = 2 * U / size[1]
    y = grid.centers[1]
    u0 = np.zeros((3,) + grid.shape)
    u0[0] = shear * (y - 0.5 * size[1])[None, :, None]
    flow.set_velocity(u0)
    pos = [[1.7e-3, 6e-3, 2.1e-3], [2.3e-3, 2e-3, 1.6e-3]]
    dem = make_model(pos, radius=0.5 * d, density=2500.0, lower=(0.0, 0.0, 0.0), upper=size,
                     periodic=(True, False, True), dt=1e-4)
    model = CoupledModel(flow, dem, RHO, MU, substeps=2, mode="one-way", drag_law="wen-yu",
                         fixed_particles=True, lift="saffman-mei")
    model.run(5)
    force = model.fluid_force
    for k, yp in enumerate((6e-3, 2e-3)):
        slip = shear * (yp - 0.5 * size[1])
        expected = saffman_mei_lift(slip, 0.0, 0.0, 0.0, 0.0, -shear, d, RHO, MU)
        assert np.sign(force[k, 1]) == np.sign(yp - 0.5 * size[1])
        assert force[k, 1] == pytest.approx(expected[1], rel=1e-6)
        assert force[k, 2] == pytest.approx(0.0, abs=1e-9 * abs(expected[1]))
    assert np.allclose(model.point_forces.last["lift"][:, 1], force[:, 1], rtol=1e-12)


def test_neutrally_buoyant_particle_accelerates_with_the_fluid():
    # fully periodic water box driven by a uniform body force f: du/dt = f/rho = 0.5 m/s^2.
    # A 1 mm sphere of the water's density, starting at rest with the fluid: with added mass
    # and fluid stress it moves with the fluid (measured v / u = 1.0012 after 40 ms: the
    # sub-step sees the fluid at its midpoint, half a DEM step ahead); with drag alone it
    # reaches v / u = 0.48 (tau_p = 56 ms)
    d, L = 1e-3, 4e-3
    grid = StructuredGrid.uniform((0.0, 0.0, 0.0), (L, L, L), (4, 4, 4))
    results = {}
    for on in (True, False):
        flow = FlowSolver(grid, kinematic_viscosity=MU / RHO, density=RHO,
                          periodic=(True, True, True), body_force=(500.0, 0.0, 0.0))
        dem = make_model([[0.5 * L, 0.5 * L, 0.5 * L]], radius=0.5 * d, density=RHO,
                         lower=(0.0,) * 3, upper=(L,) * 3, periodic=(True,) * 3, dt=2e-4)
        model = CoupledModel(flow, dem, RHO, MU, substeps=5, mode="one-way",
                             drag_law="wen-yu", added_mass=on, fluid_stress=on)
        model.run(40)
        u = float(np.mean(flow.velocity.interior[0]))
        results[on] = float(dem.particles.velocity[0, 0]) / u
    assert u == pytest.approx(0.5 * 0.04, rel=1e-9)
    assert results[True] == pytest.approx(1.0, abs=0.01), results
    assert results[False] < 0.6, results


def test_point_force_momentum_conserved_with_explicit_exchange():
    # the closed periodic box of test_cfd_dem (27 particles, no gravity) with every point force
    # on: the fluid gets exactly the particles' force, so fluid + particle momentum (with the
    # step in transit) stays conserved to round-off
    model, vel = periodic_particle_box(
        RHO, MU, added_mass=True, fluid_stress=True, lift="saffman-mei+magnus",
        history_model="window", history_capacity=200)
    dem = model.dem
    p0 = model.total_momentum()
    scale = float(np.sum(dem.particles.mass * np.linalg.norm(vel, axis=1)))
    for _ in range(100):
        model.step()
    assert np.allclose(model.total_momentum(), p0, rtol=0.0, atol=1e-12 * scale)
    assert np.max(np.abs(model.point_forces.last["history"])) > 0.0


def test_point_force_input_errors():
    pos = [[2 * H, 20 * H, 2 * H]]
    with pytest.raises(ValueError, match="coupling.lift"):
        _column(pos, lift="safman")
    with pytest.raises(ValueError, match="coupling.history_model"):
        _column(pos, history_model="bassett")
    with pytest.raises(ValueError, match="history_capacity"):
        _column(pos, history_model="basset", history_capacity=0)
    model = _column(pos, history_model="basset", history_capacity=10)
    with pytest.raises(ValueError, match="capacity"):
        model.run(5)


def _case(**coupling):
    return sand_box(20, 0.5e-3, **coupling)


def test_case_file_keys_reach_the_coupled_model():
    from grainflow.cases.coupled_builder import build_coupled
    from grainflow.config import ConfigError

    model, _ = build_coupled(_case())
    assert model.point_forces is None  # off by default
    model, _ = build_coupled(_case(added_mass=True, fluid_stress=True, lift="magnus",
                                   history_model="window", history_capacity=50))
    pf = model.point_forces
    assert (pf.added_mass, pf.fluid_stress, pf.lift, pf.history_model) == \
        (True, True, "magnus", "window")
    assert pf.history.capacity == 50
    model.run(3)
    assert np.all(np.isfinite(model.dem.particles.velocity))
    with pytest.raises(ConfigError, match="coupling.lift = 'saffman'.*did you mean"):
        _case(lift="saffman")
    with pytest.raises(ConfigError, match="coupling.history_model = 'mei'"):
        _case(history_model="mei")
    with pytest.raises(ConfigError, match="coupling.history_capacity"):
        _case(history_capacity=0)
