"""Verification of the CFD-DEM coupling (issue 5): Ergun pressure drop through a fixed bed,
a particle settling in a coupled fluid at the single-particle terminal velocity, and exact
momentum conservation of fluid plus particles in a closed periodic box.
"""

import numpy as np
import pytest

from grainflow.coupling.coupled import CoupledModel
from grainflow.fluid import FlowSolver
from grainflow.numerics.boundaries import BoundaryConditions, Dirichlet, Inflow, Outflow, \
    Periodic
from grainflow.numerics.grids import StructuredGrid
from grainflow.coupling.point_particles import terminal_velocity

from conftest import make_model, periodic_particle_box

RHO, MU = 1000.0, 1.0e-3  # water


def _fixed_bed(superficial, drag_law="ergun", mode="full"):
    """Simple cubic lattice of 1 mm spheres, spacing s = 1.05 d, one per fluid cell, filling
    y in [6 s, 18 s) of a 4 x 24 x 4 cell column (x, z periodic), upflow through it."""
    d, s = 1.0e-3, 1.05e-3
    grid = StructuredGrid.uniform((0.0, 0.0, 0.0), (4 * s, 24 * s, 4 * s), (4, 24, 4))
    i, j, k = np.meshgrid(np.arange(4), np.arange(6, 18), np.arange(4), indexing="ij")
    pos = (np.stack([i, j, k], axis=-1).reshape(-1, 3) + 0.5) * s
    dem = make_model(pos, radius=0.5 * d, density=2500.0, lower=(0.0, 0.0, 0.0),
                     upper=(4 * s, 24 * s, 4 * s), periodic=(True, False, True))
    bcs = BoundaryConditions.from_axes(Periodic(), (Inflow((0.0, superficial, 0.0)),
                                                    Outflow()), Periodic())
    flow = FlowSolver(grid, kinematic_viscosity=MU / RHO, density=RHO,
                      fluid_fraction=1.0 if mode == "full" else None, boundary_conditions=bcs,
                      pressure_tolerance=1e-10)
    model = CoupledModel(flow, dem, RHO, MU, mode=mode, drag_law=drag_law,
                         fixed_particles=True)
    flow.set_velocity(np.zeros((3,) + grid.shape) + np.array([0, superficial, 0])[:, None,
                                                                                None, None])
    return model, d, s


def _ergun(superficial, eps, d):
    """The bed's -dp/dy [Pa/m] with the Ergun law at superficial velocity U: Ergun (1952),
    150 phi^2 mu U/(eps^3 d^2) + 1.75 phi rho U^2/(eps^3 d)."""
    phi = 1.0 - eps
    return (150.0 * phi ** 2 * MU * superficial / (eps ** 3 * d ** 2)
            + 1.75 * phi * RHO * superficial ** 2 / (eps ** 3 * d))


def _wen_yu(superficial, eps, d):
    """The bed's -dp/dy [Pa/m] with the Wen & Yu (1966) law: the drag per bed volume
    beta U / eps^2 with beta = 0.75 C_D phi eps rho |w| eps^-2.65 / d at the interstitial
    slip w = U / eps, C_D = 24/Re (1 + 0.15 Re^0.687) of Re = eps rho d w / mu = rho d U / mu,
    i.e. 0.75 C_D phi rho U^2 eps^-4.65 / d."""
    phi = 1.0 - eps
    re = RHO * d * superficial / MU
    c_d = 24.0 / re * (1.0 + 0.15 * re ** 0.687)
    return 0.75 * c_d * phi * RHO * superficial ** 2 * eps ** -4.65 / d


def _partial_ergun_ratio(superficial, eps, d):
    """Plain partial coupling's -dp/dy over Ergun's: its drag sees the superficial U instead
    of U / eps, so the bed carries beta(U) U / eps instead of beta(U / eps) U / eps^2
    (beta = 150 phi^2 mu/(eps d^2) + 1.75 phi rho |w| / d): eps beta(U) / beta(U / eps)."""
    phi = 1.0 - eps

    def beta(w):
        return 150.0 * phi ** 2 * MU / (eps * d ** 2) + 1.75 * phi * RHO * w / d

    return eps * beta(superficial) / beta(superficial / eps)


# measured dp/dy over its closed form (U = 1e-2, 150 steps; NUMBA_NUM_THREADS=1 and 2 give
# the same digits): revised variants 0.999958 (-4.2e-5, the start-up still decaying), plain
# partial 0.496896 against eps beta(U)/beta(U/eps) = 0.496900 (-8.6e-6); tolerances about
# 5 x those errors
@pytest.mark.parametrize("mode, rel", [("revised-partial-interstitial", 2e-4),
                                       ("revised-partial-flux", 2e-4),
                                       ("partial", 5e-5)])
def test_partial_coupling_variants_through_a_fixed_bed(mode, rel):
    # partial coupling: a single-phase fluid (its velocity is the superficial U) with the
    # drag sources. The revised variants give the drag the interstitial velocity U / eps
    # (fixed particles: both variants coincide), so the bed's pressure gradient is Ergun's
    # again; plain partial coupling feeds the drag U and underestimates it (-50 % at
    # eps = 0.548, Re_p = 10), by the closed-form factor eps beta(U) / beta(U / eps)
    superficial = 1e-2
    model, d, s = _fixed_bed(superficial, mode=mode)
    eps_bed = 1.0 - np.pi / 6.0 / 1.05 ** 3
    dt = 0.2 * s / (superficial / eps_bed)
    model.dem.dt = model.dt_fluid = dt
    model.run(150)
    p = model.pressure()[0, :, 0]
    y = model.flow.grid.centers[1]
    ratio = -(p[15] - p[9]) / (y[15] - y[9]) / _ergun(superficial, eps_bed, d)
    expected = _partial_ergun_ratio(superficial, eps_bed, d) if mode == "partial" else 1.0
    assert ratio == pytest.approx(expected, rel=rel), f"{mode}: ratio {ratio:.6f}"


# measured -dp/dy over the law's closed form after 150 steps (NUMBA_NUM_THREADS=1 and 2 give
# the same digits), Ergun / Wen-Yu: U = 2e-3: 0.998946 / 0.998936; 1e-2: 0.999458 /
# 0.999451; 4e-2: 0.999906 / 0.999901. The deficit is the start-up still decaying (at
# U = 4e-2: -6.2e-4 after 50 steps, -6.7e-6 after 300, -3.5e-8 after 600); the tolerances
# are 3.6-5 x the larger of the two errors at each U
@pytest.mark.parametrize("drag_law, closed_form", [("ergun", _ergun), ("wen-yu", _wen_yu)])
@pytest.mark.parametrize("superficial, rel", [(2e-3, 4e-3), (1e-2, 2e-3), (4e-2, 5e-4)])
def test_fixed_bed_momentum_balance_against_the_drag_laws(drag_law, closed_form,
                                                          superficial, rel):
    # the measured pressure gradient inside the bed (planes 9 and 15) carries the drag on
    # the fixed particles: the drag law's closed form with the bed's deposited
    # eps (0.548 = 1 - (pi/6)/1.05^3) and Re_p = 2, 10, 40
    model, d, s = _fixed_bed(superficial, drag_law=drag_law)
    eps_bed = float(model.fluid_fraction[0, 12, 0])
    assert eps_bed == pytest.approx(1.0 - np.pi / 6.0 / 1.05 ** 3, rel=1e-12)
    dt = 0.2 * s / (superficial / eps_bed)
    model.dem.dt = dt  # particles fixed: only the fluid step matters
    model.dt_fluid = dt
    for _ in range(150):
        model.step()
    p = model.pressure()[0, :, 0]
    y = model.flow.grid.centers[1]
    gradient = -(p[15] - p[9]) / (y[15] - y[9])
    expected = closed_form(superficial, eps_bed, d)
    assert gradient == pytest.approx(expected, rel=rel), \
        f"{drag_law}, U = {superficial}: -dp/dy = {gradient:.6g} Pa/m, closed form " \
        f"{expected:.6g}"


@pytest.mark.parametrize("substep_drag", ["frozen", "resample"])
def test_particle_settles_at_single_particle_terminal_velocity(substep_drag):
    # one 0.5 mm glass sphere (2500 kg/m^3) in water, fluid cells of 4 d, walls at y = 0 and
    # H, Wen-Yu drag (Schiller-Naumann at eps -> 1), model B, full two-way coupling; the
    # particle's own momentum source disturbs the fluid in its cell; measured 0.07351 m/s,
    # +0.10 % of the single-particle solver's 0.07344 m/s (one-way: 0.07327, -0.22 %, the
    # hindrance of the particle's own volume in the Wen-Yu law)
    d = 0.5e-3
    h = 4 * d
    n = (4, 24, 4)
    grid = StructuredGrid.uniform((0.0, 0.0, 0.0), (n[0] * h, n[1] * h, n[2] * h), n)
    g = np.array([0.0, -9.81, 0.0])
    dem = make_model([[2 * h, 20 * h, 2 * h]], radius=0.5 * d, density=2500.0,
                     lower=(0.0, 0.0, 0.0), upper=(n[0] * h, n[1] * h, n[2] * h),
                     periodic=(True, False, True), gravity=g, dt=2e-4)
    bcs = BoundaryConditions.from_axes(Periodic(), Dirichlet(0.0), Periodic())
    flow = FlowSolver(grid, kinematic_viscosity=MU / RHO, density=RHO, fluid_fraction=1.0,
                      boundary_conditions=bcs, gravity=g)
    model = CoupledModel(flow, dem, RHO, MU, substeps=5, mode="full", drag_law="wen-yu",
                         substep_drag=substep_drag)
    v_t = terminal_velocity(d, 2500.0, RHO, MU)
    for _ in range(100):  # 0.1 s
        model.step()
    v = -float(dem.particles.velocity[0, 1])
    # measured +0.10 % (frozen, resample; NUMBA_NUM_THREADS=1 and 2); asserted 0.5 %, 5 x
    assert v == pytest.approx(v_t, rel=5e-3), f"settling {v:.5g} m/s vs {v_t:.5g} m/s"
    # one-way coupling: the undisturbed fluid gives the single-particle value closely
    dem2 = make_model([[2 * h, 20 * h, 2 * h]], radius=0.5 * d, density=2500.0,
                      lower=(0.0, 0.0, 0.0), upper=(n[0] * h, n[1] * h, n[2] * h),
                      periodic=(True, False, True), gravity=g, dt=2e-4)
    flow2 = FlowSolver(grid, kinematic_viscosity=MU / RHO, density=RHO, boundary_conditions=bcs,
                       gravity=g)
    one_way = CoupledModel(flow2, dem2, RHO, MU, substeps=5, mode="one-way",
                           drag_law="wen-yu")
    one_way.run(100)
    v1 = -float(dem2.particles.velocity[0, 1])
    # the particle's own volume (eps = 0.999 in its cell) raises the Wen-Yu drag by ~0.4 %
    assert v1 == pytest.approx(v_t, rel=5e-3)


def test_momentum_conserved_in_closed_periodic_box():
    # 27 particles with random velocities in a fully periodic fluid box, no gravity:
    # fluid + particle momentum (with the one-step exchange in transit) is conserved to
    # round-off while the particles lose most of their momentum to the fluid
    model, vel = periodic_particle_box(RHO, MU)
    dem = model.dem
    p0 = model.total_momentum()
    particles0 = np.sum(dem.particles.mass[:, None] * dem.particles.velocity, axis=0)
    scale = float(np.sum(dem.particles.mass * np.linalg.norm(vel, axis=1)))
    for _ in range(300):
        model.step()
        assert np.allclose(model.total_momentum(), p0, rtol=0.0, atol=1e-12 * scale)
    particles = np.sum(dem.particles.mass[:, None] * dem.particles.velocity, axis=0)
    assert np.linalg.norm(particles) < 0.5 * np.linalg.norm(particles0)


def test_frozen_substep_state_follows_the_particles_through_resorting():
    """The frozen-coefficient state is per particle and the DEM re-sorts its arrays on
    neighbour rebuilds: a run that sorts at every rebuild must give the trajectory of one
    that never sorts (particles matched by permanent id; round-off only). A state left in
    the old order would give other particles' drag."""
    runs = []
    for sort_every in (0, 1):
        model, _ = periodic_particle_box(RHO, MU)
        model.dem.sort_every = sort_every
        model.dem.skin = 2e-5  # rebuild (and sort) often
        for _ in range(200):
            model.step()
        p = model.dem.particles
        order = np.argsort(p.ident)
        runs.append((p.position[order].copy(), p.velocity[order].copy(),
                     model.dem.rebuild_count, not np.array_equal(p.ident, np.sort(p.ident))))
    (x0, v0, _, _), (x1, v1, rebuilds, shuffled) = runs
    assert rebuilds > 20 and shuffled  # the sorted run did re-sort the particles
    assert np.max(np.abs(v1 - v0)) <= 1e-9 * np.max(np.abs(v0))
    assert np.max(np.abs(x1 - x0)) <= 1e-12


def test_coupled_input_errors():
    model, _, _ = _fixed_bed(1e-2)
    with pytest.raises(ValueError, match="coupling.mode"):
        CoupledModel(model.flow, model.dem, RHO, MU, mode="two-way")
    with pytest.raises(ValueError, match="eps=None"):
        CoupledModel(model.flow, model.dem, RHO, MU, mode="partial")
    with pytest.raises(KeyError):
        CoupledModel(model.flow, model.dem, RHO, MU, drag_law="gidaspw")
    with pytest.raises(ValueError, match="substeps"):
        CoupledModel(model.flow, model.dem, RHO, MU, substeps=0)
    with pytest.raises(ValueError, match="coupling.substep_drag"):
        CoupledModel(model.flow, model.dem, RHO, MU, substep_drag="frozen-ish")


def test_fluidized_bed_pressure_drop_equals_buoyant_weight():
    # 360 glass spheres (1 mm, 2500 kg/m^3) in water, 8 x 80 x 8 mm column (x, z periodic,
    # fluid cells of 2 d), inflow 0.03 m/s (above minimum fluidization: the loose start
    # sinks to a fluidized bed), soft spheres k = 100 N/m, 10 sub-steps, model B, full coupling.
    # The dynamic pressure drop from inlet to outlet, (p_in - p_out - rho g H) A, carries the
    # solids' buoyant weight; measured 0.970-0.982 of it over t = 0.15-0.2 s (the bed still
    # settling slowly; particles resting on the floor carry the rest)
    from grainflow.dem.walls import PlaneWall

    d, h, n = 1.0e-3, 2.0e-3, (4, 40, 4)
    size = (n[0] * h, n[1] * h, n[2] * h)
    s = size[0] / 6
    i, j, k = np.meshgrid(np.arange(6), np.arange(10), np.arange(6), indexing="ij")
    pos = np.stack([(i + 0.5) * s, (j + 0.5) * s + 0.2e-3, (k + 0.5) * s], -1).reshape(-1, 3)
    pos += 0.1e-3 * np.random.default_rng(0).uniform(-1.0, 1.0, pos.shape)
    g = np.array([0.0, -9.81, 0.0])
    walls = [PlaneWall((0, 0, 0), (0, 1, 0)), PlaneWall((0, size[1], 0), (0, -1, 0))]
    dem = make_model(pos, radius=0.5 * d, density=2500.0, lower=(0, 0, 0), upper=size,
                     periodic=(True, False, True), gravity=g, walls=walls, stiffness=100.0,
                     restitution=0.5, friction=0.3, dt=2.5e-5)
    grid = StructuredGrid.uniform((0, 0, 0), size, n)
    bcs = BoundaryConditions.from_axes(Periodic(), (Inflow((0, 0.03, 0)), Outflow()),
                                       Periodic())
    flow = FlowSolver(grid, kinematic_viscosity=MU / RHO, density=RHO, fluid_fraction=1.0,
                      boundary_conditions=bcs, gravity=g, pressure_tolerance=1e-8)
    model = CoupledModel(flow, dem, RHO, MU, substeps=10, mode="full")
    flow.set_velocity(np.zeros((3,) + grid.shape) + np.array([0, 0.03, 0])[:, None, None, None])
    weight = float(np.sum(dem.particles.mass)) * (1.0 - RHO / 2500.0) * 9.81 / (size[0] * size[2])
    ratios = []
    for step in range(800):
        model.step()
        if step >= 600 and step % 20 == 0:
            dp = model.plane_pressure(1, 0.5 * h) - model.plane_pressure(1, size[1] - 0.5 * h) \
                - RHO * 9.81 * (size[1] - h)
            ratios.append(dp / weight)
    assert np.mean(ratios) == pytest.approx(1.0, abs=0.05), f"dp / W = {ratios}"
    assert float(dem.particles.position[:, 1].min()) > 0.0


# (fluid density, viscosity, particle diameter, density, the two superficial velocities that
# bracket U_mf, Wen-Yu tolerance): 1 mm glass in water (Ar = 1.5e4, viscous-inertial) and the
# SSCP-I nylon beads in air (Ar = 1.4e6, inertial)
MINIMUM_FLUIDIZATION_CASES = {
    "glass-water": (RHO, MU, 1.0e-3, 2500.0, 6e-3, 1.1e-2, 0.15),
    "nylon-air": (1.205, 1.8e-5, 3.256e-3, 1131.0, 0.8, 1.2, 0.10),
}


@pytest.mark.parametrize("case", list(MINIMUM_FLUIDIZATION_CASES))
def test_minimum_fluidization_velocity_against_wen_yu(case):
    # fixed body-centred-cubic bed, cube edge 1.2039 d (eps = 0.400, uniform under vertex
    # weighting with one fluid cell per cube); U_mf is where the measured pressure gradient
    # carries the bed's buoyant weight (1 - eps)(rho_p - rho) g, found by interpolating two
    # runs; Wen & Yu (1966): Re_mf = sqrt(33.7^2 + 0.0408 Ar) - 33.7, i.e. Ergun with the
    # constants 1650 Re + 24.5 Re^2 = Ar, where Ergun at eps = 0.400 has 1406 and 27.3.
    # Measured, glass in water: U_mf = 8.86e-3 m/s, Ergun 8.90e-3 (-0.4 %), Wen-Yu 7.97e-3
    # (+11 %: in this viscous-inertial regime the correlation's larger viscous constant, an
    # eps_mf of 0.383, puts it 11 % below Ergun at 0.400 -- the 10 % is not met here);
    # nylon beads in air (the SSCP-I particles, inertial regime, where the two constants'
    # differences nearly cancel): U_mf = 0.923 m/s, Ergun -1.2 %, Wen-Yu 0.962 m/s (-4.0 %;
    # the SSCP-I table's U_mf ~ 1.05 m/s is 14 % above the measured value).
    # Asserted: Ergun within 2 %, Wen-Yu within 15 % (water) / 10 % (air)
    rho, mu, d, rho_p, u1, u2, tolerance = MINIMUM_FLUIDIZATION_CASES[case]
    a = 1.2039 * d
    grid = StructuredGrid.uniform((0.0, 0.0, 0.0), (4 * a, 24 * a, 4 * a), (4, 24, 4))
    i, j, k = np.meshgrid(np.arange(4), np.arange(6, 18), np.arange(4), indexing="ij")
    corners = np.stack([i, j, k], axis=-1).reshape(-1, 3) * a  # on the cell vertices
    centres = (np.stack([i, j, k], axis=-1).reshape(-1, 3) + 0.5) * a
    pos = np.concatenate([corners, centres])
    eps_bed = 1.0 - 2 * (np.pi / 6) * d ** 3 / a ** 3
    weight_gradient = (1.0 - eps_bed) * (rho_p - rho) * 9.81

    def gradient_at(superficial):
        dem = make_model(pos, radius=0.5 * d, density=rho_p, lower=(0.0, 0.0, 0.0),
                         upper=(4 * a, 24 * a, 4 * a), periodic=(True, False, True))
        bcs = BoundaryConditions.from_axes(Periodic(), (Inflow((0.0, superficial, 0.0)),
                                                        Outflow()), Periodic())
        flow = FlowSolver(grid, kinematic_viscosity=mu / rho, density=rho, fluid_fraction=1.0,
                          boundary_conditions=bcs, pressure_tolerance=1e-10)
        model = CoupledModel(flow, dem, rho, mu, mode="full", fixed_particles=True)
        flow.set_velocity(np.zeros((3,) + grid.shape)
                          + np.array([0, superficial, 0])[:, None, None, None])
        assert float(model.fluid_fraction[0, 12, 0]) == pytest.approx(eps_bed, rel=1e-9)
        model.dt_fluid = model.dem.dt = 0.2 * a / (superficial / eps_bed)
        model.run(150)
        p = model.pressure()[0, :, 0]
        y = grid.centers[1]
        return -(p[15] - p[9]) / (y[15] - y[9])

    g1, g2 = gradient_at(u1), gradient_at(u2)
    u_mf = u1 + (weight_gradient - g1) * (u2 - u1) / (g2 - g1)
    ar = d ** 3 * rho * (rho_p - rho) * 9.81 / mu ** 2
    u_wen_yu = (np.sqrt(33.7 ** 2 + 0.0408 * ar) - 33.7) * mu / (rho * d)
    ergun = [(150 * (1 - eps_bed) ** 2 * mu / (eps_bed ** 3 * d ** 2)),
             1.75 * (1 - eps_bed) * rho / (eps_bed ** 3 * d)]
    u_ergun = (-ergun[0] + np.sqrt(ergun[0] ** 2 + 4 * ergun[1] * weight_gradient)) \
        / (2 * ergun[1])
    print(f"{case}: U_mf {u_mf:.4g}, Ergun {u_ergun:.4g} ({u_mf / u_ergun - 1:+.2%}), "
          f"Wen-Yu {u_wen_yu:.4g} ({u_mf / u_wen_yu - 1:+.2%})")
    assert u_mf == pytest.approx(u_ergun, rel=0.02), f"U_mf {u_mf:.4g} vs Ergun {u_ergun:.4g}"
    assert u_mf == pytest.approx(u_wen_yu, rel=tolerance), \
        f"U_mf {u_mf:.4g} vs Wen-Yu {u_wen_yu:.4g}"


def test_inflow_ramp_raises_the_flux_linearly_then_holds_it():
    """fluid.inflow_ramp_time: the volume flux leaving the top of a fixed-bed column is
    min(1, t / T) of the full superficial flux at the end of every step (the outflow is
    flux-corrected, so continuity makes it equal the inflow), and after T the boundary
    conditions are the original ones; a restart continues on the ramp."""
    u_s = 0.01
    model, d, s = _fixed_bed(u_s)
    flow = model.flow
    flow.set_velocity(np.zeros((3,) + flow.grid.shape))
    model.dt_fluid = model.dem.dt = 1e-3
    model.inflow_ramp_time = 10e-3
    area = float(np.sum(flow.grid.face_area(1)[:, -1, :]))

    def top_flux(m):
        f = m.flow
        top = f.face_velocity[1][:, -1, :] * f.projection.eps_face[1][:, -1, :]
        return float(np.sum(top * f.grid.face_area(1)[:, -1, :])) / area

    fluxes, saved = [], None
    for k in range(14):
        model.step()
        fluxes.append(top_flux(model))
        if k == 4:
            saved = {key: np.array(v) for key, v in model.state_dict().items()}
    expected = [min(1.0, (k + 1) / 10.0) * u_s for k in range(14)]
    np.testing.assert_allclose(fluxes, expected, rtol=1e-9)
    assert flow.user_bcs is model._full_bcs
    again, _, _ = _fixed_bed(u_s)  # restart from step 5: the ramp follows the model time
    again.dt_fluid = again.dem.dt = 1e-3
    again.inflow_ramp_time = 10e-3
    again.load_state_dict(saved)
    for k in range(5, 14):
        again.step()
        assert top_flux(again) == pytest.approx(fluxes[k], rel=1e-12)
