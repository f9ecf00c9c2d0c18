"""The parts of the DEM model (``dem.neighbor_list``, ``dem.contact_state``, ``dem.forces``,
``dem.collisions``): the neighbour list holds every pair within reach (against a brute-force
search), its staleness test, the two collision strategies' common interface, and the model's
old names reading and writing the parts that own the arrays."""

import ast
import pathlib

import numpy as np
import pytest

from grainflow.dem import collisions, hard_sphere, model as model_module
from grainflow.dem.collisions import COLLISION_MODELS, HardSphereCollisions, \
    SoftSphereCollisions
from grainflow.dem.neighbor_list import NeighborList
from grainflow.dem.particles import Particles
from grainflow.errors import InstabilityError
from conftest import make_model

LOWER, UPPER = np.zeros(3), np.array([0.02, 0.015, 0.01])
PERIODIC = np.array([True, False, True])
PERIOD = np.where(PERIODIC, UPPER - LOWER, 0.0)
INV_PERIOD = np.where(PERIODIC, 1.0 / (UPPER - LOWER), 0.0)


def random_particles(count=600, seed=1, speed=0.0):
    """``count`` spheres of radii 0.2-0.4 mm at random in the box (overlaps allowed)."""
    rng = np.random.default_rng(seed)
    position = LOWER + rng.uniform(0.0, 1.0, (count, 3)) * (UPPER - LOWER)
    radius = rng.uniform(0.2e-3, 0.4e-3, count)
    velocity = speed * rng.standard_normal((count, 3))
    return Particles.from_spheres(position, radius, 2500.0, velocity=velocity)


def brute_force_pairs(particles, reach):
    """Every pair ``(i, j)``, i < j, whose minimum-image distance [m] is below
    ``reach(i, j)``."""
    x = particles.position
    pairs = set()
    for i in range(particles.count):
        d = x - x[i]
        d -= PERIOD * np.round(d * INV_PERIOD)
        distance = np.sqrt((d * d).sum(axis=1))
        for j in range(i + 1, particles.count):
            if distance[j] < reach(i, j):
                pairs.add((i, j))
    return pairs


def listed_pairs(lists):
    """The pairs of the list's fixed-width rows, each as ``(min, max)``; asserts none is
    listed twice."""
    pairs = []
    for i in range(lists.neighbor_count.shape[0]):
        for k in range(lists.neighbor_count[i]):
            j = int(lists.neighbors[i, k])
            pairs.append((min(i, j), max(i, j)))
    assert len(pairs) == len(set(pairs))
    return set(pairs)


def built_list(particles, skin=0.2e-3, skin_min=None, skin_lookahead=0.0):
    lists = NeighborList(particles.count, LOWER, UPPER, PERIOD, INV_PERIOD, skin,
                         skin if skin_min is None else skin_min, skin_lookahead, 0,
                         np.array([-1.0, -1.0, -1.0]), parallel=False)
    lists.build(particles)
    return lists


def test_neighbor_list_holds_every_pair_within_the_cutoff():
    """Every pair closer than ``r_i + r_j + skin`` (minimum image on the periodic axes) is
    listed, exactly once; the rows hold only pairs within the search cells' reach."""
    p = random_particles()
    skin = 0.2e-3
    lists = built_list(p, skin)
    near = brute_force_pairs(p, lambda i, j: p.radius[i] + p.radius[j] + skin)
    listed = listed_pairs(lists)
    assert len(near) > 50
    assert near <= listed
    far = brute_force_pairs(p, lambda i, j: 2.0 * p.radius.max() + skin + 1e-12)
    assert listed <= far
    assert lists.rebuild_count == 1
    np.testing.assert_array_equal(lists.position_at_build, p.position)


def test_per_particle_skins_hold_every_pair_within_their_own_reach():
    """With ``skin_lookahead`` the list holds every pair closer than
    ``r_i + r_j + (s_i + s_j) / 2``, ``s_i = clip(2 |v_i| tau, skin_min, skin)``, and each
    particle's allowance is its squared half skin."""
    p = random_particles(speed=0.05)
    skin, skin_min, tau = 0.4e-3, 0.05e-3, 2e-3
    lists = built_list(p, skin, skin_min, tau)
    s = np.clip(2.0 * tau * np.linalg.norm(p.velocity, axis=1), skin_min, skin)
    assert s.min() < s.max()
    np.testing.assert_allclose(lists.half_skin2, (0.5 * s) ** 2, rtol=1e-15)
    near = brute_force_pairs(p, lambda i, j: p.radius[i] + p.radius[j] + 0.5 * (s[i] + s[j]))
    assert near <= listed_pairs(lists)


def test_list_goes_stale_when_a_particle_moves_half_its_skin():
    """``excess_and_first_bad``: below half the skin the list is valid (excess <= 0), beyond
    it stale (> 0); a non-finite particle is named by its index."""
    p = random_particles(50)
    skin = 0.2e-3
    lists = built_list(p, skin)
    margin = 2.0 * float(p.radius.max())
    excess, bad = lists.excess_and_first_bad(p, margin)
    assert excess < 0.0 and bad == p.count
    p.position[7, 0] += 0.49 * skin
    excess, _ = lists.excess_and_first_bad(p, margin)
    assert excess <= 0.0
    p.position[7, 0] += 0.02 * skin
    excess, _ = lists.excess_and_first_bad(p, margin)
    assert excess > 0.0
    p.position[11, 2] = np.nan
    _, bad = lists.excess_and_first_bad(p, margin)
    assert bad == 11


def test_both_strategies_have_the_same_interface():
    """Soft and hard spheres expose ``name``, ``evaluate(model)`` and ``step(model)``; the
    model keeps the one of its ``collision_model`` and reports its name."""
    for strategy in (SoftSphereCollisions, HardSphereCollisions):
        assert strategy.name in COLLISION_MODELS
        for method in ("evaluate", "step"):
            assert callable(getattr(strategy, method))
    pos = [[0.0, 0.0, 0.0], [2.1e-3, 0.0, 0.0]]
    for name, strategy in (("soft_sphere", SoftSphereCollisions),
                           ("hard_sphere", HardSphereCollisions)):
        m = make_model(pos, velocity=[[0.1, 0.0, 0.0], [-0.1, 0.0, 0.0]], dt=1e-6,
                       collision_model=name)
        assert isinstance(m.collisions, strategy) and m.collision_model == name
        assert (m._hard is m.collisions) == (name == "hard_sphere")
        m.run(5)
        assert m.step_count == 5
    with pytest.raises(ValueError, match="collision_model"):
        make_model(pos, collision_model="no_such_model")


def test_hard_sphere_module_does_not_import_the_model():
    """``dem.hard_sphere`` imports neither ``dem.model`` nor ``dem.collisions`` (at module
    level or inside functions): the model and the collision strategies import it."""
    tree = ast.parse(pathlib.Path(hard_sphere.__file__).read_text())
    imported = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            imported.add(node.module)
            imported.update(f"{node.module}.{alias.name}" for alias in node.names)
        elif isinstance(node, ast.Import):
            imported.update(alias.name for alias in node.names)
    assert not imported & {"grainflow.dem.model", "grainflow.dem.collisions"}
    assert collisions.HardSphereCollisions is hard_sphere.HardSphereCollisions
    assert model_module.HardSphereCollisions is hard_sphere.HardSphereCollisions


def lattice(count, spacing, seed):
    """``count`` points of a cubic lattice of ``spacing`` [m] about the origin, jittered by
    a hundredth of it, in random order."""
    rng = np.random.default_rng(seed)
    side = int(np.ceil(count ** (1.0 / 3.0)))
    i = np.arange(side) - 0.5 * (side - 1)
    grid = np.stack(np.meshgrid(i, i, i, indexing="ij"), -1).reshape(-1, 3)[:count]
    return rng.permutation(grid * spacing + rng.uniform(-0.01, 0.01, grid.shape) * spacing)


def test_model_names_read_and_write_the_parts():
    """The model's old names are the parts' arrays (no copies), also after a re-sort by
    cell replaced them, and writing them writes the part."""
    rng = np.random.default_rng(2)
    pos = lattice(60, 0.85e-3, 2)
    m = make_model(pos, radius=0.4e-3, velocity=rng.normal(0.0, 0.5, (60, 3)), dt=1e-6,
                   skin=2e-5, sort_every=1)
    built = m.rebuild_count
    m.run(40)
    assert m.rebuild_count > built  # rebuilt, and re-sorted at every rebuild
    lists, contacts = m.neighbor_list, m.contacts
    for name in ("neighbors", "neighbor_count", "position_at_build", "half_skin2"):
        assert getattr(m, name) is getattr(lists, name)
    for name in contacts.FIELDS:
        assert getattr(m, name) is getattr(contacts, name)
    assert m._rows is lists.rows and m._chunk_bounds is m.chunk_bounds
    m.skin = 3e-5
    m.sort_every = 0
    assert lists.skin == 3e-5 and lists.sort_every == 0
    assert len(m.chunk_bounds) == m.chunks + 1 and m.chunk_bounds[-1] == 60


def test_checkpoint_state_round_trips_through_the_parts():
    """``load_state_dict`` of a model's ``state_dict`` into a fresh model gives the same
    state, key for key and bit for bit, and the two continue identically."""
    rng = np.random.default_rng(4)
    pos = lattice(40, 0.85e-3, 4)
    vel = rng.normal(0.0, 0.5, (40, 3))
    options = dict(radius=0.4e-3, velocity=vel, dt=1e-6, skin=2e-5, sort_every=2,
                   tangential="A")
    m = make_model(pos, **options)
    m.run(30)
    assert m.rebuild_count > 2
    state = {k: np.array(v, copy=True) for k, v in m.state_dict().items()}
    twin = make_model(pos, **options)
    twin.load_state_dict(state)
    again = twin.state_dict()
    assert list(again) == list(state)
    for key, value in state.items():
        np.testing.assert_array_equal(again[key], value, err_msg=key)
    m.invalidate_skipped_tests()  # the loaded twin tests every pair at its next pass
    m.run(30)
    twin.run(30)
    for key, value in m.state_dict().items():
        np.testing.assert_array_equal(twin.state_dict()[key], value, err_msg=key)


def test_escaped_particle_stops_the_run():
    """A particle that leaves a closed side by more than the margin raises, as before."""
    m = make_model([[0.0, 0.0, 0.0]], velocity=[[0.0, 0.0, 50.0]], dt=1e-4,
                   lower=(-0.002,) * 3, upper=(0.002,) * 3)
    with pytest.raises(InstabilityError, match="left the domain"):
        m.run(10)


def test_model_without_first_evaluation_and_with_a_row_width_hint():
    """``DEMModel(evaluate=False)`` leaves the forces zero and the list as it is; after its
    own evaluation the forces and pair states are those of the default model, bit for bit.
    A first row width too narrow (4) or wide (64) for the bed builds the same packed pairs
    as the default width (the builder builds again at the width needed)."""
    rng = np.random.default_rng(6)
    pos = lattice(216, 0.78e-3, 6)
    options = dict(radius=0.4e-3, velocity=rng.normal(0.0, 0.5, (216, 3)), dt=1e-6,
                   skin=5e-5, tangential="A")
    reference = make_model(pos, **options)
    assert np.any(reference.contacts.force != 0.0)
    for width in (4, 64):
        m = make_model(pos, evaluate=False, row_width=width, **options)
        assert not np.any(m.contacts.force)
        np.testing.assert_array_equal(m._rows.row_start, reference._rows.row_start)
        entries = reference._rows.entries
        np.testing.assert_array_equal(m._rows.neighbors[:entries],
                                      reference._rows.neighbors[:entries])
        m._compute_forces()
        np.testing.assert_array_equal(m.contacts.force, reference.contacts.force)
        np.testing.assert_array_equal(m.contacts.torque, reference.contacts.torque)
        np.testing.assert_array_equal(m._rows.history[:entries],
                                      reference._rows.history[:entries])


def test_pair_records_carry_every_stored_spring_to_a_new_model():
    """``dem.distributed.pair_records`` of a running bed and ``set_pair_springs`` into a
    model built anew of the same particles mirrored through the origin and in reversed
    order (so that many pairs are listed the other way round) give every pair its spring:
    the state times the parity where the pair turned, zero where none was stored."""
    from grainflow.dem.distributed import pair_records, set_pair_springs

    rng = np.random.default_rng(7)
    pos = lattice(216, 0.78e-3, 7)
    m = make_model(pos, radius=0.4e-3, velocity=rng.normal(0.0, 0.5, (216, 3)), dt=1e-6,
                   skin=5e-5, tangential="A", sort_every=0)
    m.run(20)  # some contacts ended: pairs with and without a stored state
    keys, springs = pair_records(m, m.particles.count)
    assert len(keys) > 100 and np.all(np.any(springs != 0.0, axis=1))
    assert len(keys) < m._rows.entries
    stored = {(int(a), int(b)): s for (a, b), s in zip(keys, springs)}
    p = m.particles
    order = np.arange(p.count)[::-1]
    twin_particles = Particles(**{k: np.ascontiguousarray(v[order])
                                  for k, v in p.arrays().items()})
    twin_particles.position *= -1.0  # the cells' order reversed
    twin = model_module.DEMModel(twin_particles, **{**m.build_options, "walls": m.walls},
                                 lower=m.lower, upper=m.upper, periodic=m.periodic)
    parity = m.neighbor_list.state_parity
    set_pair_springs(twin, (keys, springs), parity)
    rows = twin._rows
    ident = twin.particles.ident
    turned = zero = 0
    for i in range(twin.particles.count):
        for e in range(rows.row_start[i], rows.row_start[i + 1]):
            a, b = int(ident[i]), int(ident[rows.neighbors[e]])
            if (a, b) in stored:
                expected = stored[(a, b)]
            elif (b, a) in stored:
                expected, turned = stored[(b, a)] * parity, turned + 1
            else:
                expected = np.zeros(3)
            np.testing.assert_array_equal(rows.history[e], expected)
            zero += not np.any(expected)
    assert turned > 10 and zero > 10


def test_decomposed_rebuild_orders_rows_by_search_cell_then_ident():
    """``DistributedDEM._cell_order``: rows grouped by search cell of one cut-off in C
    order of the cell indices (from the lowest position), ties by ident, every row once."""
    from types import SimpleNamespace

    from grainflow.dem.distributed import DistributedDEM

    rng = np.random.default_rng(4)
    position = rng.uniform(0.0, 1.0, (500, 3))
    ident = rng.permutation(500) + 7
    order = DistributedDEM._cell_order(SimpleNamespace(cutoff=0.25), position, ident)
    assert np.array_equal(np.sort(order), np.arange(500))
    cells = np.floor((position - position.min(axis=0)) / 0.25).astype(int)
    shape = cells.max(axis=0) + 1
    key = (cells[:, 0] * shape[1] + cells[:, 1]) * shape[2] + cells[:, 2]
    pairs = list(zip(key[order], ident[order]))
    assert pairs == sorted(pairs)  # by cell, then by ident
    empty = DistributedDEM._cell_order(SimpleNamespace(cutoff=0.25), np.zeros((0, 3)),
                                       np.zeros(0, np.int64))
    assert empty.size == 0
    # the counting passes and the one sort of sparse cells or idents give the same order
    sparse = DistributedDEM._cell_order(SimpleNamespace(cutoff=1e-3), position, ident)
    cells = np.floor((position - position.min(axis=0)) / 1e-3).astype(np.int64)
    shape = cells.max(axis=0) + 1
    key = (cells[:, 0] * shape[1] + cells[:, 1]) * shape[2] + cells[:, 2]
    assert np.array_equal(sparse, np.lexsort((ident, key)))
    spread = DistributedDEM._cell_order(SimpleNamespace(cutoff=0.25), position, ident * 10**6)
    assert np.array_equal(spread, order)


def test_spring_records_grouped_by_first_ident_in_their_order():
    """``_group_by_first``: the stable counting sort the spring matching takes its records
    in (each first ident's records in their given order), against numpy's stable sort."""
    from grainflow.dem.distributed import _group_by_first

    rng = np.random.default_rng(8)
    first = rng.integers(0, 40, 300)
    order, start = _group_by_first(first, 45)
    assert np.array_equal(order, np.argsort(first, kind="stable"))
    assert np.array_equal(start, np.searchsorted(first[order], np.arange(46)))
    order, start = _group_by_first(np.zeros(0, np.int64), 3)
    assert order.size == 0 and np.array_equal(start, np.zeros(4))
