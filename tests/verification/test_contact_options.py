"""Contact options against closed-form theory: rigid walls, tangential damping, the clipped
normal force (docs/physics/contact.md)."""

import math

import numpy as np
import pytest

from conftest import make_model
from grainflow.cases import case_data, load_case
from grainflow.cases.builder import build_model
from grainflow.config import ConfigError
from grainflow.cases import load_config
from grainflow.dem import soft_sphere as ss
from grainflow.dem.interactions import Material
from grainflow.dem.walls import BoxWall, PlaneWall
from grainflow.physics.contact.parameters import (clipped_restitution,
                                                  damping_factor_from_restitution,
                                                  damping_ratio_for_clipped_restitution)

R = 1e-3
RHO = 2500.0
E_SPHERE, NU_SPHERE = 70e9, 0.25


def _impact_record(model, axis=1, max_steps=200000):
    """Step a sphere (particle 0) through one wall contact; ``(overlaps, wall forces)`` at
    the steps from the one before the contact to the first one after it (no gravity: the
    force is the wall's)."""
    overlaps, forces = [], []
    r = model.particles.radius[0]
    touching = False
    for _ in range(max_steps):
        overlaps.append(r - model.particles.position[0, axis])
        forces.append(float(model.force[0, axis]))
        model.step()
        if model.max_overlap[0] > 0.0:
            touching = True
        elif touching:
            overlaps.append(r - model.particles.position[0, axis])
            forces.append(float(model.force[0, axis]))
            return np.array(overlaps), np.array(forces)
    raise AssertionError("the contact did not end")


def _contact_duration(overlaps, dt):
    """Time between the two zero crossings of the overlap, interpolated linearly [s]."""
    inside = np.nonzero(overlaps > 0.0)[0]
    first, last = inside[0], inside[-1]
    t_in = (first - 1) + overlaps[first - 1] / (overlaps[first - 1] - overlaps[first])
    t_out = last + overlaps[last] / (overlaps[last] - overlaps[last + 1])
    return (t_out - t_in) * dt


def _hertz_half_space(mass, radius, speed, e_star):
    """Elastic sphere on a half-space (Johnson 1985, 11.1): ``(t_c, F_max, delta_max)`` with
    ``delta_max = (15 m v^2 / (16 E* sqrt(R)))^(2/5)``, ``F_max = (4/3) E* sqrt(R)
    delta_max^(3/2)``, ``t_c = 2 (delta_max / v) int_0^1 dx / sqrt(1 - x^(5/2))
    = (4/5) B(2/5, 1/2) delta_max / v`` (= 2.943 delta_max / v)."""
    delta_max = (15.0 * mass * speed**2 / (16.0 * e_star * math.sqrt(radius))) ** 0.4
    force = 4.0 / 3.0 * e_star * math.sqrt(radius) * delta_max**1.5
    beta = math.gamma(0.4) * math.gamma(0.5) / math.gamma(0.9)
    return 0.8 * beta * delta_max / speed, force, delta_max


@pytest.mark.parametrize("wall", ["plane", "box"])
def test_hertz_impact_on_a_rigid_wall_is_that_on_a_rigid_half_space(wall):
    # the wall's material is soft (1 GPa): a rigid wall ignores its moduli, E* = E/(1 - nu^2)
    # of the sphere alone
    mats = [Material("glass", RHO, E_SPHERE, NU_SPHERE), Material("rubber", RHO, 1e9, 0.45)]
    speed = 1.0
    wall = (PlaneWall((0, 0, 0), (0, 1, 0), material=1, rigid=True) if wall == "plane" else
            BoxWall((-5e-3, -5e-3, -5e-3), (5e-3, 0.0, 5e-3), "outside", material=1,
                    rigid=True))
    mass = RHO * 4.0 / 3.0 * math.pi * R**3
    t_c, f_max, delta_max = _hertz_half_space(mass, R, speed, E_SPHERE / (1 - NU_SPHERE**2))
    dt = t_c / 2000
    model = make_model([[0, R + 0.5 * speed * dt, 0]], R, RHO, velocity=[[0, -speed, 0]],
                       restitution=1.0, friction=0.0, normal="hertz", walls=[wall], dt=dt,
                       materials=mats)
    overlaps, forces = _impact_record(model)
    # measured relative errors at dt = t_c/2000 (plane and box the same; second order in dt,
    # 16 x larger at t_c/500): contact time 1.3e-7 (crossings interpolated), peak force
    # 3.4e-7, peak overlap 2.3e-7 (sampled at the steps), rebound speed 2.3e-12
    assert _contact_duration(overlaps, dt) == pytest.approx(t_c, rel=1e-6)
    assert forces.max() == pytest.approx(f_max, rel=2e-6)
    assert overlaps.max() == pytest.approx(delta_max, rel=1e-6)
    assert model.particles.velocity[0, 1] == pytest.approx(speed, rel=2e-11)


def test_hertz_rigid_wall_differs_from_a_wall_of_the_sphere_material():
    # the same impact on a wall of the sphere's own material (not rigid): E* halves
    mats = [Material("glass", RHO, E_SPHERE, NU_SPHERE)]
    mass = RHO * 4.0 / 3.0 * math.pi * R**3
    times = {}
    for rigid in (False, True):
        e_star = E_SPHERE / (1 - NU_SPHERE**2) / (1.0 if rigid else 2.0)
        t_c, _, _ = _hertz_half_space(mass, R, 1.0, e_star)
        dt = t_c / 2000
        model = make_model([[0, R + 0.5 * dt, 0]], R, RHO, velocity=[[0, -1.0, 0]],
                           restitution=1.0, friction=0.0, normal="hertz", dt=dt,
                           walls=[PlaneWall((0, 0, 0), (0, 1, 0), rigid=rigid)],
                           materials=mats)
        times[rigid] = _contact_duration(_impact_record(model)[0], dt)
        assert times[rigid] == pytest.approx(t_c, rel=1e-6)  # measured 1.3e-7 (above)
    assert times[False] / times[True] == pytest.approx(2.0**0.4, rel=1e-6)


def test_linear_rigid_wall_doubles_the_pair_stiffness():
    # linear law: the rigid wall takes the particle's own spring, 2 k_n (two equal springs in
    # series make the pair's k_n): t_c = pi sqrt(m / (2 k_n)) undamped
    k = 1e4
    mass = RHO * 4.0 / 3.0 * math.pi * R**3
    t_c = math.pi * math.sqrt(mass / (2.0 * k))
    dt = t_c / 2000
    model = make_model([[0, R + 0.1 * dt, 0]], R, RHO, velocity=[[0, -0.2, 0]], stiffness=k,
                       restitution=1.0, friction=0.0, dt=dt,
                       walls=[PlaneWall((0, 0, 0), (0, 1, 0), rigid=True)])
    overlaps, forces = _impact_record(model)
    # measured at dt = t_c/2000: relative error 1.0e-7 in the contact time, 3.1e-7 in the
    # peak overlap
    assert _contact_duration(overlaps, dt) == pytest.approx(t_c, rel=5e-7)
    assert overlaps.max() == pytest.approx(0.2 * math.sqrt(mass / (2.0 * k)), rel=1.5e-6)
    assert model.table.shape[:2] == (1, 2)  # one column added for the rigid wall


def test_rigid_walls_in_a_case_file():
    config = load_case("settle-box", ["domain.rigid_walls=true"])
    model, info = build_model(config)
    assert model.table.shape[1] == model.table.shape[0] + 1
    assert all(model.wall_material == model.table.shape[0])
    # linear law: the rigid wall's contact (2 k_n, m* = m) lasts as long as a pair's
    # (k_n, m* = m/2); with Hertz it is the shortest contact and sets the time step
    plain, plain_info = build_model(load_case("settle-box"))
    assert info["collision_time"] == pytest.approx(plain_info["collision_time"], rel=1e-12)
    hertz = ["contact.normal_model=\"hertz\"", "materials.0.youngs_modulus=1e7",
             "time.dt=1e-6", "particles.insert.0.count=200"]
    rigid, rigid_info = build_model(load_case("settle-box", hertz + ["domain.rigid_walls=true"]))
    plain, plain_info = build_model(load_case("settle-box", hertz))
    assert rigid_info["collision_time"] / plain_info["collision_time"] == pytest.approx(
        0.5**0.2, rel=1e-12)  # t_c ~ (m*^2 / (R* E*^2))^(1/5): pair (m/2, r/2, E*), rigid
    # wall (m, r, 2 E*)
    with pytest.raises(ConfigError) as err:
        load_case("settle-box", ["domain.rigid_walls=\"yes\""])
    assert str(err.value) == "domain.rigid_walls = 'yes': expected true or false"
    data = case_data("settle-box")
    data["walls"] = [{"kind": "plane", "rigid": 1}]
    with pytest.raises(ConfigError) as err:
        load_config(data)
    assert str(err.value) == "walls[0].rigid = 1: expected true or false"
    data["walls"] = [{"kind": "box", "lower": [0.0, 0.0, 0.0], "upper": [0.01, 0.01, 0.01],
                      "rigid": True}]
    model, _ = build_model(load_config(data))
    assert list(model.wall_material) == [0] * 6 + [1]  # the six faces, then the rigid box


# ---------------------------------------------------------------- tangential damping
G = 9.81


def _tangential_oscillation(ratio, steps_per_period=200, periods=20, tangential="A-limited"):
    """A sphere resting on a floor (linear law, k_n = k_t = 1e4 N/m, at its equilibrium
    overlap) kicked along the floor at 1e-4 m/s, too slowly to slip (f = 0.5): the contact
    point oscillates at omega = sqrt(k_t / (2 m / 7)) on top of a rolling motion that keeps
    5/7 of the energy. Returns the largest deviation of the tangential energy
    ``m v^2/2 + I w^2/2 + k_t delta_t^2/2`` from its initial value and its final value, both
    over the initial value."""
    k = 1e4
    mass = RHO * 4.0 / 3.0 * math.pi * R**3
    omega = math.sqrt(k / (2.0 * mass / 7.0))
    dt = 2.0 * math.pi / omega / steps_per_period
    model = make_model([[0, R - mass * G / k, 0]], R, RHO, velocity=[[1e-4, 0, 0]],
                       stiffness=k, restitution=0.5, friction=0.5, tangential=tangential,
                       walls=[PlaneWall((0, 0, 0), (0, 1, 0))], gravity=(0, -G, 0), dt=dt,
                       tangential_damping_ratio=ratio)
    p = model.particles

    def energy():
        spring = model.wall_history[0, 0]
        return 0.5 * (p.mass[0] * p.velocity[0, 0] ** 2
                      + p.inertia[0] * p.angular_velocity[0, 2] ** 2
                      + k * float(spring @ spring))

    e0 = energy()
    deviation = 0.0
    for _ in range(steps_per_period * periods):
        model.step()
        assert model.max_overlap[0] > 0.0
        deviation = max(deviation, abs(energy() / e0 - 1.0))
    return deviation, energy() / e0


@pytest.mark.parametrize("tangential", ["A", "A-limited"])
def test_zero_tangential_damping_keeps_the_elastic_recoil(tangential):
    # measured over 20 periods at dt = T/200: the energy deviates by at most 7.0e-5 (second
    # order in dt: 2.8e-4 at T/100, 1.8e-5 at T/400)
    deviation, _ = _tangential_oscillation(0.0, tangential=tangential)
    assert deviation < 3e-4
    # the default dashpot (eta_t = alpha sqrt(m* k_t), e = 0.5) damps the recoil away and
    # leaves the rolling motion's 5/7 (measured 0.71408 after 20 periods)
    _, final = _tangential_oscillation(None, tangential=tangential)
    assert final == pytest.approx(5.0 / 7.0, abs=1e-3)


#: the stick-regime impact below at the commit before tangential_damping_ratio existed:
#: (v_x, v_y, omega_z) after the contact, bit for bit
TODAY = {"A-limited": (0.028762166648155785, 0.1001615055697529, -28.042291626892137),
         "B": (0.02856379795658865, 0.1001615055697529, -28.56582199981009),
         "C": (0.028561590010321346, 0.1001615055697529, -28.568885456310397)}


@pytest.mark.parametrize("tangential", sorted(TODAY))
def test_default_tangential_damping_is_unchanged(tangential):
    alpha = damping_factor_from_restitution(0.5)
    for ratio in (None, 0.5 * alpha):  # unset, and zeta_t = alpha/2 set explicitly
        # oblique impact in the stick regime (tan theta = 0.2 < 3.5 f (1 + e))
        m = make_model([[0, R + 1e-7, 0]], R, velocity=[[0.04, -0.2, 0]], restitution=0.5,
                       friction=0.4, tangential=tangential, dt_fraction=200,
                       walls=[PlaneWall((0, 0, 0), (0, 1, 0))],
                       tangential_damping_ratio=ratio)
        m.run(1000)
        assert m.max_overlap[0] == 0.0
        out = (m.particles.velocity[0, 0], m.particles.velocity[0, 1],
               m.particles.angular_velocity[0, 2])
        assert out == TODAY[tangential]
    assert m.table[0, 0, ss.P_TANGENTIAL_DAMPING] == m.table[0, 0, ss.P_DAMPING_FACTOR]


def test_tangential_damping_ratio_in_a_case_file():
    model, _ = build_model(load_case("settle-box", ["contact.tangential_damping_ratio=0.25",
                                                    "particles.insert.0.count=10"]))
    assert model.table[0, 0, ss.P_TANGENTIAL_DAMPING] == 0.5
    assert model.table[0, 0, ss.P_DAMPING_FACTOR] == damping_factor_from_restitution(0.84)
    with pytest.raises(ConfigError) as err:
        load_case("settle-box", ["contact.tangential_damping_ratio=-0.1"])
    assert str(err.value).startswith("contact.tangential_damping_ratio = -0.1 -: allowed >= 0.0")


# ---------------------------------------------------------------- the clipped normal force
def _gross_sliding(clip, normal="linear", tangential="A-limited", theta=60.0):
    """Oblique impact of the Kharaz et al. alumina sphere at e = 0.5 in gross sliding
    (tan 60 deg > 3.5 f (1 + e)): ``(tangential impulse / (f (1 + e') m V_n), e')`` with e'
    the measured normal restitution."""
    import grainflow.validation.oblique_impact as oblique

    setup = oblique.ImpactSetup(radius=2.5e-3, density=4000.0, speed=3.9, friction=0.092,
                                restitution=0.5, normal_stiffness=1.72e7,
                                tangential_stiffness=1.48e7, sphere_youngs=380e9,
                                sphere_poisson=0.23, wall_youngs=70e9, wall_poisson=0.25)
    assert math.tan(math.radians(theta)) > 3.5 * setup.friction * (1 + setup.restitution)
    build = oblique.DEMModel
    try:
        oblique.DEMModel = lambda *a, **k: build(*a, clip_normal_force=clip, **k)
        out = oblique.simulate_impact(setup, theta, normal, tangential)
    finally:
        oblique.DEMModel = build
    vn = setup.speed * math.cos(math.radians(theta))
    vt = setup.speed * math.sin(math.radians(theta))
    e = out["normal_restitution"]
    impulse = vt * (1.0 - out["tangential_restitution"])  # per unit mass
    return impulse / (setup.friction * (1.0 + e) * vn), e


@pytest.mark.parametrize("normal, tangential", [("linear", "A-limited"), ("linear", "B"),
                                                ("linear", "D"), ("hertz", "B")])
def test_gross_sliding_impulse_is_friction_times_the_normal_impulse(normal, tangential):
    # clipped normal force (clip_normal_force): J_t = f (1 + e) m V_n, e the measured
    # restitution; measured 3e-14 (round-off) for every model here
    ratio, e = _gross_sliding(True, normal, tangential)
    assert ratio == pytest.approx(1.0, abs=2e-13)
    # the recalibrated damping gives the requested 0.5 with the clip (measured 0.5029 for the
    # linear law at this case's dt, 0.50017 for Hertz)
    assert e == pytest.approx(0.5, rel=2e-2)
    # the tensile force kept (the default): friction also acts while it pulls,
    # J_t = 1.066 f (1 + e) m V_n (1.0686 f (1 + 0.5) m V_n, the defect of issue 30)
    ratio, e = _gross_sliding(False, normal, tangential)
    assert ratio > 1.05


def _hertz_restitution(beta, clipped):
    """Restitution of the dimensionless Hertz-Tsuji impact X'' = -X^(3/2) - sqrt(5) beta
    X^(1/4) X', X(0) = 0, X'(0) = 1 (delta in (m* v^2 / K)^(2/5), K = (4/3) E* sqrt(R*)),
    integrated to 1e-12: the contact ends where the force vanishes (clipped) or the overlap
    does."""
    from scipy.integrate import solve_ivp

    gamma = math.sqrt(5.0) * beta

    def rate(t, y):
        x = max(y[0], 0.0)
        return [y[1], -x**1.5 - gamma * x**0.25 * y[1]]

    def end(t, y):  # force / X^(1/4), or the overlap
        return max(y[0], 0.0)**1.25 + gamma * y[1] if clipped else y[0]
    end.terminal, end.direction = True, -1
    out = solve_ivp(rate, (0.0, 100.0), [0.0, 1.0], method="DOP853", rtol=1e-12, atol=1e-14,
                    events=end, first_step=1e-6)
    return -out.y_events[0][0][1]


@pytest.mark.parametrize("beta", [0.02, 0.2, 0.5, 0.9, 1.0, 1.3, 3.0])
def test_clipped_restitution_formula_holds_for_hertz(beta):
    # the Schwager-Poeschel clipped restitution of the linear law with zeta = beta is the
    # clipped Hertz-Tsuji one (phase-plane map u = delta^(5/4)); measured 8e-12 with the
    # ODE solved to 1e-12, and Tsuji's beta(e) exact for the unclipped law (same map)
    assert _hertz_restitution(beta, True) == pytest.approx(clipped_restitution(beta),
                                                           rel=1e-9)
    if beta < 1.0:
        e = math.exp(-math.pi * beta / math.sqrt(1.0 - beta * beta))
        assert _hertz_restitution(beta, False) == pytest.approx(e, rel=1e-9)


def test_clipped_restitution_with_the_unclipped_damping():
    # alpha(e) of the tensile law, clipped: the harder rebound measured before the
    # recalibration (0.253 for 0.1, 0.550 for 0.5, 0.902 for 0.9, 0.173 for 0.01)
    for e, clipped in [(0.01, 0.1729), (0.1, 0.253), (0.5, 0.550), (0.9, 0.902)]:
        alpha = damping_factor_from_restitution(e)
        assert clipped_restitution(0.5 * alpha) == pytest.approx(clipped, abs=6e-4)
    for e in [0.01, 0.1, 0.3, 0.5, 0.7, 0.9, 0.99]:  # the inverse, to round-off
        zeta = damping_ratio_for_clipped_restitution(e)
        assert clipped_restitution(zeta) == pytest.approx(e, rel=1e-13)
        assert zeta > 0.5 * damping_factor_from_restitution(e)
    # near critical damping (e = exp(-2)) the underdamped formula loses ~1e-10 to cancellation
    assert clipped_restitution(damping_ratio_for_clipped_restitution(math.exp(-2.0))) == \
        pytest.approx(math.exp(-2.0), rel=1e-9)
    with pytest.raises(ValueError):
        damping_ratio_for_clipped_restitution(0.0)


# measured relative errors of the clipped restitution with the recalibrated damping at
# dt = (pair t_c of alpha(e))/1000 (first order in dt; at t_c/250: linear -2.2e-2 for 0.1,
# 1.7e-3 for 0.3, Hertz -6.9e-3 for 0.1):
#   linear  e = 0.1: -4.1e-3, 0.3: -1.5e-4, 0.5: -2.1e-4, 0.7: -1.0e-4, 0.9: -2.5e-5, 0.99: -2.5e-6
#   Hertz   e = 0.1: -1.7e-3, 0.3: -5.0e-4, 0.5: -1.8e-4, 0.7: -5.7e-5, 0.9: -8.8e-6, 0.99: -6.2e-7
# tolerances about 5x those
CLIPPED_TOLERANCE = {"linear": {0.1: 2e-2, 0.3: 1e-3, 0.5: 1e-3, 0.7: 5e-4, 0.9: 1.2e-4,
                                0.99: 1.2e-5},
                     "hertz": {0.1: 8e-3, 0.3: 2.5e-3, 0.5: 1e-3, 0.7: 3e-4, 0.9: 5e-5,
                               0.99: 3e-6}}


@pytest.mark.parametrize("normal", ["linear", "hertz"])
@pytest.mark.parametrize("e", [0.1, 0.3, 0.5, 0.7, 0.9, 0.99])
def test_clipped_restitution_is_the_requested_one(normal, e):
    m = make_model([[0, R + 1e-7, 0]], R, velocity=[[0, -0.3, 0]], restitution=e,
                   friction=0.0, walls=[PlaneWall((0, 0, 0), (0, 1, 0))], dt_fraction=1000,
                   normal=normal, clip_normal_force=True)
    forces = _impact_record(m)[1]
    assert forces.min() >= 0.0  # never pulls (the wall force on the sphere is along +y)
    measured = m.particles.velocity[0, 1] / 0.3
    assert measured == pytest.approx(e, rel=CLIPPED_TOLERANCE[normal][e])


def test_default_normal_force_turns_tensile():
    # unclipped (the default): the force pulls at the end of the contact, and e is recovered
    # (alpha(e) is that solution; test_collisions.py)
    m = make_model([[0, R + 1e-7, 0]], R, velocity=[[0, -0.3, 0]], restitution=0.5,
                   friction=0.0, walls=[PlaneWall((0, 0, 0), (0, 1, 0))], dt_fraction=1000)
    assert _impact_record(m)[1].min() < 0.0
    # measured 2.9e-4 off (NUMBA_NUM_THREADS=1 and 2); asserted 1.5e-3, 5 x
    assert m.particles.velocity[0, 1] / 0.3 == pytest.approx(0.5, rel=1.5e-3)
