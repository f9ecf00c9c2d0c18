"""Measured order of the integrators; box walls; per-pair parameters; rolling resistance."""

import math

import numpy as np
import pytest

from conftest import make_model
from grainflow.dem.insertion import random_fill, sample_radii
from grainflow.dem.interactions import Material, PairParameters, pair_table
from grainflow.dem.model import DEMModel
from grainflow.dem.particles import Particles
from grainflow.dem.walls import BoxWall, PlaneWall
from grainflow.numerics.compile import PARALLEL_FROM

R = 1e-3
G = 9.81


def _oscillator_error(integrator, dt):
    """A sphere resting on a floor, released from half its equilibrium overlap.

    Stays in contact: y(t) = y_eq + (delta_eq/2) cos(w t), w = sqrt(k/m), delta_eq = m g / k.
    """
    k = 1e4
    probe = Particles.from_spheres([[0, 0, 0]], R, 2500.0)
    m = probe.mass[0]
    delta_eq = m * G / k
    y0 = R - 0.5 * delta_eq
    model = make_model([[0, y0, 0]], R, stiffness=k, restitution=1.0, friction=0.0,
                       walls=[PlaneWall((0, 0, 0), (0, 1, 0))], gravity=(0, -G, 0), dt=dt,
                       integrator=integrator)
    period = 2 * math.pi * math.sqrt(m / k)
    steps = int(round(1.3 * period / dt))
    model.run(steps)
    t = steps * dt
    exact = R - delta_eq + 0.5 * delta_eq * math.cos(math.sqrt(k / m) * t)
    return abs(model.particles.position[0, 1] - exact) / delta_eq


@pytest.mark.parametrize("integrator, order", [("euler", 1), ("velocity_verlet", 2)])
def test_measured_order_of_accuracy(integrator, order):
    base = 2e-6
    errors = [_oscillator_error(integrator, base / 2**k) for k in range(3)]
    measured = [math.log2(errors[k] / errors[k + 1]) for k in range(2)]
    assert all(abs(p - order) < 0.2 for p in measured), (errors, measured)


def test_outside_box_wall_face_and_edge():
    rib = BoxWall((-2e-3, -2e-3, -2e-3), (2e-3, 0.0, 2e-3), side="outside")
    # onto the top face: rebound along +y with the restitution coefficient
    m = make_model([[0, R + 1e-7, 0]], R, velocity=[[0, -0.2, 0]], restitution=0.7,
                   friction=0.0, walls=[rib], dt_fraction=1000)
    m.run(4000)
    # measured 2.7e-5 off (NUMBA_NUM_THREADS=1 and 2); asserted 2e-4, 7.5 x
    assert m.particles.velocity[0, 1] / 0.2 == pytest.approx(0.7, rel=2e-4)
    assert abs(m.particles.velocity[0, 0]) < 1e-12
    # onto the edge at x = 2 mm, y = 0 along the diagonal: rebound along the diagonal
    s = (R + 1e-7) / math.sqrt(2)
    m = make_model([[2e-3 + s, s, 0]], R, velocity=[[-0.2, -0.2, 0]], restitution=1.0,
                   friction=0.0, walls=[rib], dt_fraction=1000)
    m.run(4000)
    v = m.particles.velocity[0]
    # measured 9.6e-8 off (NUMBA_NUM_THREADS=1 and 2); asserted 1e-6, 10 x
    assert v[0] == pytest.approx(0.2, rel=1e-6) and v[1] == pytest.approx(0.2, rel=1e-6)


def test_per_pair_restitution():
    mats = [Material("a", 2500.0), Material("b", 2500.0)]
    e = {(0, 0): 0.9, (1, 1): 0.9, (0, 1): 0.3, (1, 0): 0.3}
    table = pair_table(mats, lambda i, j: PairParameters(1e4, 1e4, e[(i, j)], 0.0))
    p = Particles.from_spheres([[0, 0, 0], [2 * R + 1e-7, 0, 0]], R, 2500.0, material=[0, 1],
                               velocity=[[0.5, 0, 0], [-0.5, 0, 0]])
    model = DEMModel(p, table, [], (-0.01,) * 3, (0.01,) * 3, (False,) * 3, (0, 0, 0), 7e-8)
    model.run(3000)
    # measured 1.6e-4 off (NUMBA_NUM_THREADS=1 and 2); asserted 1e-3, 6 x
    assert p.velocity[1, 0] - p.velocity[0, 0] == pytest.approx(0.3, rel=1e-3)


def test_rolling_resistance_decelerates_at_five_sevenths_mu_r_g():
    # rolling sphere, constant rolling torque mu_r R |F_n|: a = -(5/7) mu_r g
    mu_r = 0.05
    k = 1e4
    m0 = Particles.from_spheres([[0, 0, 0]], R, 2500.0).mass[0]
    y = R - m0 * G / k
    v0 = 0.05
    m = make_model([[0, y, 0]], R, velocity=[[v0, 0, 0]], angular_velocity=[[0, 0, -v0 / R]],
                   stiffness=k, restitution=0.5, friction=0.5, rolling="constant_torque",
                   rolling_friction=mu_r, walls=[PlaneWall((0, 0, 0), (0, 1, 0))],
                   gravity=(0, -G, 0), dt_fraction=50, lower=(-0.1,) * 3, upper=(0.1,) * 3)
    t_run = 0.5 * v0 / (5 / 7 * mu_r * G)
    steps = int(t_run / m.dt)
    m.run(steps)
    expected = v0 - 5 / 7 * mu_r * G * steps * m.dt
    # measured 1.0e-5 off (NUMBA_NUM_THREADS=1 and 2); asserted 5e-5, 5 x
    assert m.particles.velocity[0, 0] == pytest.approx(expected, rel=5e-5)


def test_random_fill_has_no_overlap_and_respects_the_box():
    rng = np.random.default_rng(0)
    radii = sample_radii(300, 1e-3, 2e-3, rng)
    lower, upper = np.zeros(3), np.array([0.03, 0.03, 0.02])
    pos, kept = random_fill(lower, upper, radii, rng)
    assert len(kept) == 300 and kept.min() >= 0.5e-3 and kept.max() <= 1e-3
    assert np.all(pos - kept[:, None] >= lower) and np.all(pos + kept[:, None] <= upper)
    d = np.linalg.norm(pos[:, None] - pos[None], axis=2) - kept[:, None] - kept[None]
    np.fill_diagonal(d, 1.0)
    assert d.min() >= 0.0


def _bouncing_on_floor(**kw):
    """A sphere thrown obliquely onto a frictional floor under strong gravity (it slides,
    rebounds and lands again 0.5 ms later): a wall contact that ends and later ones."""
    return make_model([[-0.015, R + 2e-5, 0]], R, velocity=[[0.5, -0.3, 0]], restitution=0.8,
                      friction=0.3, walls=[PlaneWall((0, 0, 0), (0, 1, 0))],
                      gravity=(0, -100 * G, 0), dt_fraction=100, **kw)


def _touching(model):
    return model.particles.position[0, 1] < R  # the floor contact of the last force pass


def test_wall_contact_state_is_forgotten_between_contacts():
    """The tangential spring of a wall contact is reset when the contact ends: the next
    landings of a bouncing sphere are the same as those of a fresh model started in flight
    with no stored state."""
    m = _bouncing_on_floor()
    while not _touching(m):
        m.step()
    m.step()
    assert np.any(m.wall_history[0, 0] != 0.0)  # sliding: the spring is loaded
    while _touching(m):
        m.step()
    assert np.all(m.wall_history[0, 0] == 0.0)
    fresh = _bouncing_on_floor()
    fresh.particles.position[:] = m.particles.position
    fresh.particles.velocity[:] = m.particles.velocity
    fresh.particles.angular_velocity[:] = m.particles.angular_velocity
    fresh.force[:], fresh.torque[:] = m.force, m.torque
    fresh.invalidate_skipped_tests()  # moved by hand, not by step()
    landings = 0
    for model in (m, fresh):  # through the next landings
        for _ in range(4000):
            before = _touching(model)
            model.step()
            landings += model is m and not before and _touching(model)
    assert landings >= 2
    np.testing.assert_allclose(m.particles.velocity, fresh.particles.velocity, rtol=0,
                               atol=1e-12)
    np.testing.assert_allclose(m.particles.angular_velocity, fresh.particles.angular_velocity,
                               rtol=0, atol=1e-9)


def test_restart_in_the_middle_of_a_sliding_wall_contact():
    """A run restarted from its state dictionary in the middle of a sliding wall contact
    (tangential state stored) continues exactly."""
    m = _bouncing_on_floor()
    while not _touching(m):
        m.step()
    m.step()
    state = {k: np.array(v) for k, v in m.state_dict().items()}
    restarted = _bouncing_on_floor()
    restarted.load_state_dict(state)
    for model in (m, restarted):
        for _ in range(3000):
            model.step()
    np.testing.assert_array_equal(m.particles.position, restarted.particles.position)
    np.testing.assert_array_equal(m.particles.angular_velocity,
                                  restarted.particles.angular_velocity)


LATTICE_RADIUS = 0.45e-3
LATTICE_LOWER, LATTICE_UPPER = np.zeros(3), np.array([7.5e-3, 0.03, 7.5e-3])


def _shaken_lattice(seed, speed):
    """1200 grains (r = 0.45 mm) of a loose FCC lattice in a 7.5 x 30 x 7.5 mm box with
    seeded random velocities of standard deviation ``speed`` [m/s]: (positions, velocities)."""
    from grainflow.dem.insertion import fcc_lattice
    pos = fcc_lattice((5, 12, 5), 2.05 * LATTICE_RADIUS, origin=(0.5e-3, 0.5e-3, 0.5e-3))
    return pos, np.random.default_rng(seed).normal(0.0, speed, pos.shape)


def test_threaded_kernels_match_the_serial_ones(monkeypatch):
    """The threaded force kernels (per-thread particle ranges with spill bands) give the
    serial kernels' motion to round-off: 1200 grains of a loose lattice, shaken
    with random velocities in a walled box, colliding for 300 steps."""
    r, lower, upper = LATTICE_RADIUS, LATTICE_LOWER, LATTICE_UPPER
    pos, vel = _shaken_lattice(8, 0.2)
    walls = [PlaneWall(lower, (0, 1, 0)), PlaneWall(lower, (1, 0, 0)),
             PlaneWall(upper, (-1, 0, 0)), PlaneWall(lower, (0, 0, 1)),
             PlaneWall(upper, (0, 0, -1))]
    runs = {}
    for threshold in (10**9, 0):
        monkeypatch.setitem(PARALLEL_FROM, "dem", threshold)
        m = make_model(pos, r, velocity=vel, walls=walls, gravity=(0, -G, 0), lower=lower,
                       upper=upper, dt_fraction=30)
        m.run(300)
        runs[m.parallel] = m
    serial, threaded = runs[False], runs[True]
    assert serial.chunks == 1
    assert np.sum(serial.contact_count) > 100  # the grains do collide
    np.testing.assert_array_equal(serial.contact_count, threaded.contact_count)
    np.testing.assert_allclose(threaded.particles.position, serial.particles.position,
                               rtol=0, atol=1e-12)
    np.testing.assert_allclose(threaded.particles.velocity, serial.particles.velocity,
                               rtol=0, atol=1e-9)


def test_balanced_chunk_bounds_split_the_work_evenly():
    """``balanced_chunk_bounds`` gives every thread chunk the even share of the work
    ``1 + n_i + CONTACT_WORK c_i`` to within one particle's weight, in order and covering
    every particle; equal weights give equal particle counts."""
    from grainflow.dem.model import CONTACT_WORK, balanced_chunk_bounds
    rng = np.random.default_rng(3)
    entries = rng.integers(0, 30, 5000)
    contacts = rng.integers(0, 12, 5000)
    contacts[:1500] *= 6  # a dense bed in the first particles of the cell order
    weight = 1.0 + entries + CONTACT_WORK * contacts
    for chunks in (1, 2, 3, 8):
        bounds = balanced_chunk_bounds(entries, contacts, chunks)
        assert bounds[0] == 0 and bounds[-1] == entries.size and np.all(np.diff(bounds) >= 0)
        shares = [weight[bounds[c]:bounds[c + 1]].sum() for c in range(chunks)]
        assert np.max(np.abs(np.array(shares) - weight.sum() / chunks)) <= weight.max()
    flat = balanced_chunk_bounds(np.zeros(1000, np.int32), np.zeros(1000, np.int32), 4)
    np.testing.assert_array_equal(flat, [0, 250, 500, 750, 1000])
    assert list(balanced_chunk_bounds(np.zeros(0, np.int32), np.zeros(0, np.int32), 2)) == [0, 0, 0]


def test_threaded_pair_forces_do_not_depend_on_the_chunk_bounds(monkeypatch):
    """With a dense packing in the first half of the particle order and a loose one in the
    second, the threaded model moves the chunk bound into the dense half (even work, not
    even counts), and the forces, torques and contact counts are those of equal-count
    chunks to round-off. A checkpoint restores the bounds it was written with (the sums'
    order, for an exact restart)."""
    import numba

    from grainflow.dem.insertion import fcc_lattice
    if numba.get_num_threads() < 2:
        pytest.skip("needs two threads")
    monkeypatch.setitem(PARALLEL_FROM, "dem", 0)
    r = LATTICE_RADIUS
    dense = fcc_lattice((4, 8, 4), 1.99 * r, origin=(0.5e-3, 0.5e-3, 0.5e-3))
    loose = fcc_lattice((4, 8, 4), 2.6 * r, origin=(0.5e-3, 0.5e-3, 9.0e-3))
    pos = np.vstack([dense, loose])
    vel = np.random.default_rng(5).normal(0.0, 0.05, pos.shape)
    m = make_model(pos, r, velocity=vel, lower=(0, 0, 0), upper=(0.012, 0.024, 0.022),
                   dt_fraction=30)
    m.run(3)
    assert m.chunks >= 2
    half = pos.shape[0] // 2
    assert np.sum(m.contact_count[:half]) > 10 * max(np.sum(m.contact_count[half:]), 1)
    balanced = m._chunk_bounds.copy()
    assert balanced[1] < 0.9 * pos.shape[0] / m.chunks, balanced
    reference = [np.array(a, copy=True) for a in (m.force, m.torque, m.contact_count)]
    m._chunk_bounds = np.linspace(0, pos.shape[0], m.chunks + 1).astype(np.int64)
    state = {k: np.array(v, copy=True) for k, v in m.state_dict().items()}
    m.load_state_dict(state)  # both evaluations from the same springs
    m._compute_forces()
    equal = [np.array(a, copy=True) for a in (m.force, m.torque, m.contact_count)]
    m.load_state_dict(state)  # a checkpoint keeps the chunks its forces were summed in
    np.testing.assert_array_equal(m._chunk_bounds, state["chunk_bounds"])
    assert not np.array_equal(m._chunk_bounds, balanced)
    m._chunk_bounds = balanced
    m._compute_forces()
    scale = np.abs(reference[0]).max()
    np.testing.assert_allclose(m.force, equal[0], rtol=0, atol=1e-12 * scale)
    np.testing.assert_allclose(m.torque, equal[1], rtol=0,
                               atol=1e-12 * np.abs(equal[1]).max() + 1e-300)
    np.testing.assert_array_equal(m.contact_count, equal[2])
    np.testing.assert_array_equal(m.contact_count, reference[2])


@pytest.mark.parametrize("parallel", [False, True])
def test_skipped_contact_tests_are_exact(monkeypatch, parallel):
    """Skipping the tests of pairs and walls that the travel bound says cannot touch yet
    (soft_sphere, skipped tests) changes no bit of the motion: 1200 shaken grains under
    gravity in a box with walls and one periodic axis, 400 steps of collisions, against the
    same run testing every pair and wall at every step; and most tests were skipped."""
    monkeypatch.setitem(PARALLEL_FROM, "dem", 0 if parallel else 10**9)
    r, lower, upper = LATTICE_RADIUS, LATTICE_LOWER, LATTICE_UPPER
    pos, vel = _shaken_lattice(9, 0.3)
    walls = [PlaneWall(lower, (0, 1, 0)), PlaneWall(lower, (0, 0, 1)),
             PlaneWall(upper, (0, 0, -1))]
    runs = {}
    skipped = []
    for skip in (True, False):
        m = make_model(pos, r, velocity=vel, walls=walls, gravity=(0, -G, 0), lower=lower,
                       upper=upper, periodic=(True, False, False), dt_fraction=30,
                       skip_contact_tests=skip)
        for step in range(400):
            m.step()
            if skip and step % 50 == 49:  # entries the next force pass will not test
                rows = np.arange(m.retest.shape[1])[None, :] < m.neighbor_count[:, None]
                path = m.path_length[:, None] + m.path_length[m.neighbors]
                skipped.append((np.sum((m.retest > path) & rows) / rows.sum(),
                                np.mean(m.wall_retest > m.path_length)))
        runs[skip] = m
    on, off = runs[True], runs[False]
    assert on.parallel == parallel and on.rebuild_count > 3
    assert np.sum(off.contact_count) > 100  # the grains do collide
    for name in ("position", "velocity", "angular_velocity"):
        np.testing.assert_array_equal(getattr(on.particles, name), getattr(off.particles, name))
    np.testing.assert_array_equal(on.contact_count, off.contact_count)
    np.testing.assert_array_equal(on.history, off.history)
    np.testing.assert_array_equal(on.wall_history, off.wall_history)
    pair_share, wall_share = np.mean(skipped, axis=0)
    assert pair_share > 0.3 and wall_share > 0.5, skipped


def _touching_pairs(position, radius, period):
    """Number of pairs closer than r_i + r_j (brute force by k-d tree, minimum image on
    the axes with ``period`` > 0)."""
    from scipy.spatial import cKDTree
    box = np.where(period > 0.0, period, 0.0)
    if np.any(box > 0.0):  # a periodic k-d tree needs a box on every axis
        box = np.where(box > 0.0, box, 1e3)
        tree = cKDTree(np.mod(position, box), boxsize=box)
    else:
        tree = cKDTree(position)
    pairs = tree.query_pairs(2.0 * radius.max(), output_type="ndarray")
    d = position[pairs[:, 1]] - position[pairs[:, 0]]
    d -= period * np.round(d / np.where(period > 0.0, period, 1.0))
    return int(np.sum(np.einsum("ij,ij->i", d, d)
                      < (radius[pairs[:, 0]] + radius[pairs[:, 1]]) ** 2))


@pytest.mark.parametrize("parallel", [False, True])
def test_per_particle_skins_keep_every_contact(monkeypatch, parallel):
    """Per-particle skins (``skin_lookahead``: ``s_i = clip(2 |v_i| tau, skin_min, skin)``,
    rebuilt when a particle has moved half its own skin) lose no contact: 1200 shaken
    grains of random radii at 1 m/s in a box with walls and a periodic axis, 600 steps of
    collisions; at every step the pair kernel finds exactly the touching pairs a brute-force
    search finds, while the rows are shorter than with the uniform skin and the list is
    rebuilt less often than with the smallest skin. The skins follow a checkpoint. (An
    allowance of the whole skin instead of its half misses contacts at 10 of these steps.)"""
    monkeypatch.setitem(PARALLEL_FROM, "dem", 0 if parallel else 10**9)
    lower, upper = LATTICE_LOWER, LATTICE_UPPER
    pos, vel = _shaken_lattice(11, 1.0)
    radius = np.random.default_rng(12).uniform(0.3e-3, 0.45e-3, pos.shape[0])
    walls = [PlaneWall(lower, (0, 1, 0)), PlaneWall(lower, (0, 0, 1)),
             PlaneWall(upper, (0, 0, -1))]
    common = dict(velocity=vel, walls=walls, gravity=(0, -G, 0), lower=lower, upper=upper,
                  periodic=(True, False, False), dt_fraction=30)
    skin, skin_min = 0.2e-3, 0.02e-3
    m = make_model(pos, radius, skin=skin, skin_min=skin_min, skin_lookahead=0.0,
                   **common)
    tau = 100 * m.dt  # 2 |v| tau spans skin_min..skin for the grains' speeds
    adaptive = make_model(pos, radius, skin=skin, skin_min=skin_min, skin_lookahead=tau,
                          **common)
    smallest = make_model(pos, radius, skin=skin_min, **common)
    period = adaptive.period
    rows = []
    for step in range(600):
        for model in (m, adaptive, smallest):
            model.step()
        expected = _touching_pairs(adaptive.particles.position, adaptive.particles.radius,
                                   period)
        assert np.sum(adaptive.contact_count) == 2 * expected, step
        rows.append((adaptive.neighbor_count.mean(), m.neighbor_count.mean()))
        if step == 299:  # continue a copy from the checkpoint state: the same bits
            half = np.sqrt(adaptive.half_skin2)
            state = {k: np.array(v, copy=True) for k, v in adaptive.state_dict().items()}
            twin = make_model(pos, radius, skin=skin, skin_min=skin_min,
                              skin_lookahead=tau, **common)
            twin.load_state_dict(state)
    assert np.sum(m.contact_count) > 100  # the grains do collide
    for _ in range(300):
        twin.step()
    for name in ("position", "velocity", "angular_velocity"):
        np.testing.assert_array_equal(getattr(twin.particles, name),
                                      getattr(adaptive.particles, name))
    valid = np.arange(twin.history.shape[1])[None, :] < twin.neighbor_count[:, None]
    np.testing.assert_array_equal(twin.neighbor_count, adaptive.neighbor_count)
    np.testing.assert_array_equal(twin.history[valid], adaptive.history[valid])  # springs
    # (slots past a row's count are scratch)
    assert half.min() >= 0.5 * skin_min * (1 - 1e-12) and half.max() <= 0.5 * skin * (1 + 1e-12)
    assert half.max() > 2.0 * half.min()  # the skins do differ
    shorter, uniform = np.mean(rows, axis=0)
    assert shorter < 0.9 * uniform, (shorter, uniform)
    assert adaptive.rebuild_count < smallest.rebuild_count, (adaptive.rebuild_count,
                                                            smallest.rebuild_count)


def test_per_particle_skin_bounds_are_checked():
    """A smallest skin above the skin, or a negative look-ahead, is refused by name."""
    pos, vel = _shaken_lattice(1, 0.1)
    with pytest.raises(ValueError, match="skin_min"):
        make_model(pos, LATTICE_RADIUS, skin=1e-4, skin_min=2e-4)
    with pytest.raises(ValueError, match="skin_lookahead"):
        make_model(pos, LATTICE_RADIUS, skin=1e-4, skin_lookahead=-1.0)
