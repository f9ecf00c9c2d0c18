"""Time-driven hard-sphere model (grainflow.dem.hard_sphere): collisions, stacks, beds."""

import math

import numpy as np
import pytest

from grainflow.config import ConfigError
from grainflow.dem.hard_sphere import HardSphereParameters
from grainflow.dem.interactions import Material, PairParameters, pair_table
from grainflow.dem.model import DEMModel, InstabilityError
from grainflow.dem.particles import Particles
from grainflow.dem.walls import PlaneWall
from grainflow.physics.restitution import thornton_restitution

DENSITY = 2500.0


def hard_model(position, radius=1e-3, velocity=None, angular_velocity=None, walls=(),
               restitution=0.5, friction=0.3, beta0=0.0, dt=1e-4, gravity=(0.0, 0.0, 0.0),
               lower=(-0.02,) * 3, upper=(0.02,) * 3, periodic=(False,) * 3, youngs=0.0,
               **options):
    p = Particles.from_spheres(np.asarray(position, float), radius, DENSITY,
                               velocity=velocity, angular_velocity=angular_velocity)
    table = pair_table([Material("m", DENSITY, youngs, 0.3)], lambda i, j: PairParameters(
        1.0, 1.0, restitution, friction, 0.0, beta0))
    return DEMModel(p, table, list(walls), lower, upper, periodic, gravity, dt,
                    collision_model="hard_sphere", hard_sphere=HardSphereParameters(**options))


def momenta(p):
    linear = (p.mass[:, None] * p.velocity).sum(axis=0)
    angular = (p.mass[:, None] * np.cross(p.position, p.velocity)).sum(axis=0) + (
        p.inertia[:, None] * p.angular_velocity).sum(axis=0)
    return linear, angular, sum(p.kinetic_energy())


def assert_round_off(after, before, scale):
    """Equal to a few ulps of the problem's momentum scale."""
    assert np.all(np.abs(np.asarray(after) - np.asarray(before)) <= 1e-14 * scale)


@pytest.mark.parametrize("e", [0.0, 0.5, 1.0])
def test_head_on_collision_of_unequal_spheres(e):
    """Momentum exact, g_n' = -e g_n, energy loss (1 - e^2)/2 m* g_n^2, event-driven position."""
    r_i, r_j, dt = 1.0e-3, 1.5e-3, 1e-4
    g_n = 1.5
    t_contact = 0.3 * dt
    gap = g_n * t_contact
    m = hard_model([[0, 0, 0], [r_i + r_j + gap, 0, 0]], radius=np.array([r_i, r_j]),
                   velocity=[[1.0, 0, 0], [-0.5, 0, 0]], restitution=e, dt=dt)
    p = m.particles
    lin0, ang0, ke0 = momenta(p)
    m.step()
    lin1, ang1, ke1 = momenta(p)
    mi, mj = p.mass
    m_eff = mi * mj / (mi + mj)
    assert_round_off(lin1, lin0, mj * 1.5)
    assert_round_off(ang1, ang0, mj * 1.5 * r_j)
    assert p.velocity[1, 0] - p.velocity[0, 0] == pytest.approx(e * g_n, rel=1e-12, abs=1e-12)
    assert ke0 - ke1 == pytest.approx(0.5 * (1 - e**2) * m_eff * g_n**2, rel=1e-12)
    # relocation = event-driven trajectory: separation sigma + e g_n (dt - t_contact)
    separation = p.position[1, 0] - p.position[0, 0]
    assert separation == pytest.approx(r_i + r_j + e * g_n * (dt - t_contact), rel=1e-12)


@pytest.mark.parametrize("spin, sticking", [(500.0, True), (3000.0, False)])
def test_oblique_pair_collision_sticking_and_sliding(spin, sticking):
    """Tangential slip from spin: analytic impulses (m_t = 2/7 m*) and energy loss."""
    r, e, f, beta0, dt = 1e-3, 0.5, 0.3, 0.2, 1e-4
    g_n = 1.0
    m = hard_model([[0, 0, 0], [2 * r + 0.5 * g_n * dt, 0, 0]], radius=r,
                   velocity=[[0.5, 0, 0], [-0.5, 0, 0]],
                   angular_velocity=[[0, 0, spin], [0, 0, 0]], restitution=e, friction=f,
                   beta0=beta0, dt=dt)
    p = m.particles
    mass, inertia = p.mass[0], 0.4 * p.mass[0] * r**2
    v_t = r * spin  # contact-point slip along +y: (w_i x n) r with n = +x
    lin0, ang0, ke0 = momenta(p)
    m.step()
    lin1, ang1, ke1 = momenta(p)
    m_eff, m_t = 0.5 * mass, mass / 7.0
    assert ((1 + beta0) * v_t <= 3.5 * f * (1 + e) * g_n) == sticking
    j_t = (1 + beta0) * m_t * v_t if sticking else f * (1 + e) * m_eff * g_n
    v_t_after = -beta0 * v_t if sticking else v_t - j_t / m_t
    assert_round_off(lin1, lin0, mass * 1.0)
    assert_round_off(ang1, ang0, mass * r * 1.0 + inertia * spin)
    w = p.angular_velocity
    slip = p.velocity[0, 1] - p.velocity[1, 1] + r * (w[0, 2] + w[1, 2])
    assert slip == pytest.approx(v_t_after, rel=1e-10, abs=1e-12)
    assert p.velocity[0, 1] == pytest.approx(-j_t / mass, rel=1e-10)
    assert w[1, 2] == pytest.approx(-r * j_t / inertia, rel=1e-10)
    loss_n = 0.5 * (1 - e**2) * m_eff * g_n**2
    loss_t = j_t * (v_t - 0.5 * j_t / m_t)
    assert ke0 - ke1 == pytest.approx(loss_n + loss_t, rel=1e-10)


def test_random_oblique_collisions_conserve_linear_and_angular_momentum():
    rng = np.random.default_rng(7)
    for _ in range(10):
        r = rng.uniform(0.5e-3, 1.5e-3, 2)
        direction = rng.normal(size=3)
        direction /= np.linalg.norm(direction)
        v = rng.normal(size=(2, 3))
        v[0] += 2.0 * direction
        v[1] -= 2.0 * direction
        start = np.array([[0.001, -0.002, 0.003], [0.0, 0.0, 0.0]])
        start[1] = start[0] + direction * (r.sum() + 1e-6)
        m = hard_model(start, radius=r, velocity=v, angular_velocity=rng.normal(size=(2, 3)) * 300,
                       restitution=rng.uniform(0, 1), friction=rng.uniform(0, 0.6),
                       beta0=rng.uniform(-0.5, 0.5), dt=1e-4)
        p = m.particles
        lin0, ang0, ke0 = momenta(p)
        m.step()
        lin1, ang1, ke1 = momenta(p)
        assert m._hard.stats["collisions"] >= 1
        scale = float(p.mass.max()) * float(np.abs(v).max())
        assert_round_off(lin1, lin0, scale)
        assert_round_off(ang1, ang0, scale * 0.01 + float(np.abs(
            p.inertia[:, None] * p.angular_velocity).max()))
        assert ke1 <= ke0 * (1 + 1e-12)


@pytest.mark.parametrize("angle_deg, sliding", [(20.0, False), (75.0, True)])
def test_oblique_wall_impact_rolling_and_sliding_limits(angle_deg, sliding):
    """models.md 4.2 rigid-body limits: slide if tan(theta) > (7/2) f (1 + e)."""
    a, e, f, speed, dt = 1e-3, 0.8, 0.1, 1.0, 1e-4
    theta = math.radians(angle_deg)
    v_t, v_n = speed * math.sin(theta), speed * math.cos(theta)
    m = hard_model([[0, a + 0.4 * v_n * dt, 0]], radius=a, velocity=[[v_t, -v_n, 0]],
                   walls=[PlaneWall((0, 0, 0), (0, 1, 0))], restitution=e, friction=f, dt=dt)
    assert (math.tan(theta) > 3.5 * f * (1 + e)) == sliding
    m.step()
    v, w = m.particles.velocity[0], m.particles.angular_velocity[0]
    assert v[1] == pytest.approx(e * v_n, rel=1e-12)
    if sliding:
        assert v[0] == pytest.approx(v_t - f * (1 + e) * v_n, rel=1e-12)
        assert w[2] == pytest.approx(-2.5 * f * (1 + e) * v_n / a, rel=1e-12)
    else:
        assert v[0] == pytest.approx(5.0 / 7.0 * v_t, rel=1e-12)
        assert w[2] == pytest.approx(-5.0 / 7.0 * v_t / a, rel=1e-12)
    # rebound: above the wall by e v_n (dt - t_contact)
    assert m.particles.position[0, 1] == pytest.approx(a + e * v_n * 0.6 * dt, rel=1e-12)


def test_thornton_restitution_sets_the_rebound_of_a_wall_impact():
    a, youngs, nu, p_y = 1e-3, 1e8, 0.3, 2e6
    e_star = 1.0 / (2 * (1 - nu**2) / youngs)     # wall of the same material
    v_y = math.pi**2 / math.sqrt(40.0) * math.sqrt(p_y**5 / (e_star**4 * DENSITY))
    for ratio in (0.5, 4.0, 40.0):
        v_n = ratio * v_y
        dt = 1e-4
        m = hard_model([[0, a + 0.5 * v_n * dt, 0]], radius=a, velocity=[[0, -v_n, 0]],
                       walls=[PlaneWall((0, 0, 0), (0, 1, 0))], youngs=youngs, dt=dt,
                       restitution_model="thornton", yield_pressure=p_y,
                       overlap_tolerance=1e-5)  # the slow impact overlaps by only 7e-4 d
        m.step()
        expected = 1.0 if ratio < 1 else thornton_restitution(v_n, v_y)
        assert m.particles.velocity[0, 1] / v_n == pytest.approx(expected, rel=1e-9)
    assert expected < 0.7


@pytest.mark.parametrize("e", [0.0, 0.5, 0.98])
def test_one_dimensional_stack_on_a_wall_stays_stable(e):
    """10 touching spheres on the floor under gravity for 0.4 s at dt = 2e-4 s."""
    d, n, dt, g = 2e-3, 10, 2e-4, 9.81
    position = np.zeros((n, 3))
    position[:, 1] = d / 2 + d * np.arange(n)
    m = hard_model(position, radius=d / 2, walls=[PlaneWall((0, 0, 0), (0, 1, 0))],
                   restitution=e, friction=0.3, dt=dt, gravity=(0, -g, 0),
                   lower=(-0.01, 0, -0.01), upper=(0.01, 0.05, 0.01), overlap_tolerance=1e-4)
    p = m.particles
    deepest, fastest, lowest, highest = 0.0, 0.0, np.inf, -np.inf
    for _ in range(2000):
        m.step()
        deepest = max(deepest, float(m.max_overlap.max()))
        fastest = max(fastest, float(np.abs(p.velocity).max()))
        top = float(p.position[:, 1].max())
        lowest, highest = min(lowest, top), max(highest, top)
    assert deepest <= 1.0001e-4 * d          # the overlap tolerance, not growing
    assert fastest < 10 * g * dt              # micro-bouncing only: a few g dt
    top_rest = (n - 0.5) * d
    assert top_rest - lowest < n * 1.0001e-4 * d + 1e-12   # each contact <= tolerance
    assert highest - top_rest < 0.01 * d
    assert np.all(p.position[:, [0, 2]] == 0.0)         # stays one-dimensional
    assert np.all(np.diff(p.position[:, 1]) > 0.99 * d)  # order kept


def test_small_bed_settles_with_overlaps_below_one_percent():
    """300 spheres dropped into a periodic box settle; max overlap < 1 % of d."""
    d, n, dt = 2e-3, 300, 2e-4
    rng = np.random.default_rng(3)
    width = 6 * d
    lattice = np.stack(np.meshgrid(np.arange(4), np.arange(19), np.arange(4), indexing="ij"),
                       axis=-1).reshape(-1, 3)[:n]
    position = (lattice + 0.5) * np.array([width / 4, 1.3 * d, width / 4])
    position[:, 1] += d
    position += rng.uniform(-0.1, 0.1, position.shape) * d
    velocity = rng.normal(scale=0.1, size=(n, 3))
    m = hard_model(position, radius=d / 2, velocity=velocity,
                   walls=[PlaneWall((0, 0, 0), (0, 1, 0))], restitution=0.5, friction=0.3,
                   dt=dt, gravity=(0, -9.81, 0), lower=(0, 0, 0), upper=(width, 0.08, width),
                   periodic=(True, False, True), overlap_tolerance=1e-3)
    p = m.particles
    mom0 = p.mass.sum() * 9.81 * d
    deepest = 0.0
    for _ in range(1500):
        m.step()
        deepest = max(deepest, float((m.max_overlap / d).max()))
    assert deepest < 0.01
    translational, rotational = p.kinetic_energy()
    assert translational + rotational < 1e-2 * mom0     # at rest: rms speed < 0.15 sqrt(g d)
    assert p.position[:, 1].min() > 0.5 * d * (1 - 0.01)       # nobody through the floor
    assert m.diagnostics()["coordination_number"] > 4.0         # a contact network formed
    y = p.position[:, 1]
    low, high = 1.5 * d, float(np.quantile(y, 0.8))          # away from floor and surface
    inside = np.count_nonzero((y > low) & (y < high))
    solid = inside * math.pi / 6 * d**3 / (width**2 * (high - low))
    print("solid fraction", solid, "height", y.max() / d)
    assert 0.5 < solid < 0.66   # random loose to random close packing


def test_unconverged_sweeps_raise_a_clear_error():
    d = 2e-3
    position = np.zeros((10, 3))
    position[:, 1] = d / 2 + d * np.arange(10)
    m = hard_model(position, radius=d / 2, walls=[PlaneWall((0, 0, 0), (0, 1, 0))],
                   restitution=0.0, dt=2e-4, gravity=(0, -9.81, 0), max_sweeps=1,
                   lower=(-0.01, 0, -0.01), upper=(0.01, 0.05, 0.01))
    with pytest.raises(InstabilityError, match=r"did not converge in contact\.max_collision"
                       r"_sweeps = 1 sweeps.*particle \d+ and (particle \d+|wall 0)"):
        m.run(5)


def test_case_file_runs_hard_spheres_and_config_errors_name_the_key(tmp_path):
    from grainflow.cases import load_case
    from grainflow.cases.builder import build_model

    config = load_case("hard-sphere-bed", ["particles.insert.0.count=60"])
    model, info = build_model(config)
    assert model.collision_model == "hard_sphere"
    assert info["dt"] == pytest.approx(2e-4)
    momentum_y = []
    for _ in range(30):
        model.step()
        momentum_y.append(model.diagnostics()["momentum_y"])
    # free fall before the first floor contact: dp/dt = M g
    assert (momentum_y[-1] - momentum_y[0]) / (29 * 2e-4) == pytest.approx(
        -9.81 * model.particles.mass.sum(), rel=1e-9)
    with pytest.raises(ConfigError, match=r"contact\.collision_model = 'hard_spheres'.*"
                       r"did you mean 'hard_sphere'"):
        load_case("hard-sphere-bed", ["contact.collision_model=hard_spheres"])
    with pytest.raises(ConfigError, match=r"contact\.yield_pressure = 0\.0 Pa: must be > 0"):
        load_case("hard-sphere-bed", ["contact.restitution_model=thornton",
                                      "materials.0.youngs_modulus=1e9"])
    with pytest.raises(ConfigError, match=r"time\.dt = 0\.001 s: must be <= t_c/10.*hard "
                       r"spheres"):
        build_model(load_case("hard-sphere-bed", ["time.dt=1e-3"]))


def test_active_set_sweeps_are_complete_and_independent_of_the_thread_count():
    """A dense, overlapping 2197-sphere block (periodic in x, on a floor) takes the parallel
    paths (above PARALLEL_MINIMUM) in the first sweeps and the active-set sweeps after them.
    The parallel build with 1 and 2 threads equals the serial build bit for bit, and after a
    converged resolve a full scan finds no pair (or wall contact) left to collide."""
    import numba

    from grainflow.dem import hard_sphere_kernels as hk

    d, k, spacing = 2e-3, 13, 0.98
    g = np.arange(k)
    lattice = np.stack(np.meshgrid(g, g, g, indexing="ij"), axis=-1).reshape(-1, 3)
    rng = np.random.default_rng(11)
    position = lattice * spacing * d + rng.uniform(-0.01, 0.01, lattice.shape) * d
    velocity = rng.normal(scale=0.05, size=position.shape)
    period = k * spacing * d
    lower = (-0.5 * spacing * d, -0.01, -0.01)
    upper = (lower[0] + period, 0.04, 0.04)
    builds = [("serial", 1), ("parallel", 1), ("parallel", min(2, numba.config.NUMBA_NUM_THREADS))]
    threads_before = numba.get_num_threads()
    states = []
    try:
        for build, threads in builds:
            numba.set_num_threads(threads)
            m = hard_model(position, radius=d / 2, velocity=velocity, dt=2e-4, lower=lower,
                           upper=upper, periodic=(True, False, False),
                           walls=[PlaneWall((0, -0.49 * d, 0), (0, 1, 0))], restitution=0.3)
            hard = m._hard
            hard._resolve = hk.resolve_serial if build == "serial" else hk.resolve
            hard.resolve(m)
            first = dict(hard.stats)
            hard.resolve(m)         # full first sweep: nothing left
            assert hard.stats["sweeps"] == first["sweeps"]
            assert hard.stats["collisions"] == first["collisions"]
            p = m.particles
            states.append((first, p.position.copy(), p.velocity.copy(),
                           p.angular_velocity.copy()))
    finally:
        numba.set_num_threads(threads_before)
    first, position0, velocity0, spin0 = states[0]
    assert first["collisions"] > 2 * hk.PARALLEL_MINIMUM and first["sweeps"] > 3
    for stats, position1, velocity1, spin1 in states[1:]:
        assert stats == first
        assert np.array_equal(position1, position0)
        assert np.array_equal(velocity1, velocity0)
        assert np.array_equal(spin1, spin0)
