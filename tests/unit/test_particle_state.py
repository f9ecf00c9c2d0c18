"""The resizable particle state (``dem.particles.Particles``): storage that grows
geometrically and keeps its values, owned rows as C-contiguous views (Numba layout 'C'),
append / remove / permute / ghosts against plain numpy references, assignment of a whole
field, pickling and checkpoints of the owned rows, and a model on grown storage stepping as
one on exact arrays."""

import copy
import pickle

import numba
import numpy as np
import pytest

from grainflow.dem.interactions import Material, PairParameters, pair_table
from grainflow.dem.model import DEMModel
from grainflow.dem.particles import Particles

FIELDS = Particles.FIELDS


def spheres(count, seed=0, first_ident=0):
    """``count`` random spheres with every field set to distinct values."""
    rng = np.random.default_rng(seed)
    p = Particles.from_spheres(rng.uniform(-1e-2, 1e-2, (count, 3)),
                               rng.uniform(1e-4, 3e-4, count), 2500.0,
                               material=rng.integers(0, 3, count),
                               velocity=rng.normal(0.0, 0.1, (count, 3)),
                               angular_velocity=rng.normal(0.0, 10.0, (count, 3)))
    p.ident[:] = np.arange(first_ident, first_ident + count)
    return p


def plain(p):
    """Copies of the owned rows, ``{name: array}``."""
    return {name: np.array(v) for name, v in p.arrays().items()}


def assert_rows(p, reference):
    for name in FIELDS:
        np.testing.assert_array_equal(getattr(p, name), reference[name], err_msg=name)


def test_owned_views_are_c_contiguous_slices_of_the_storage():
    p = spheres(10)
    p.append(**spheres(3, seed=1, first_ident=10).arrays())
    assert p.capacity > p.count == 13
    for name in FIELDS:
        view = getattr(p, name)
        assert view.flags.c_contiguous and view.flags.writeable
        assert view.shape[0] == 13
        assert numba.typeof(view).layout == "C"
        assert np.shares_memory(view, p.with_ghosts(name))
    assert numba.typeof(p.position) == numba.typeof(np.zeros((3, 3)))
    assert numba.typeof(p.material) == numba.typeof(np.zeros(3, np.int32))
    assert p.position.dtype == np.float64 and p.ident.dtype == np.int64


def test_growth_keeps_values_and_is_amortised():
    """10^4 single appends: every value kept, capacity >= count, O(log n) reallocations."""
    p = spheres(0)
    source = spheres(10_000, seed=2)
    rows = plain(source)
    capacities = []
    for k in range(10_000):
        p.append(**{name: rows[name][k] for name in FIELDS})
        assert p.capacity >= p.count == k + 1
        capacities.append(p.capacity)
    assert_rows(p, rows)
    grown = int(np.count_nonzero(np.diff(capacities))) + 1
    assert grown == p.reallocations
    assert p.reallocations <= np.log(10_000) / np.log(1.5) + 2
    assert p.capacity < 1.5 * 10_000 + 8  # no more than one step of headroom


def test_append_matches_concatenation_and_keeps_ghosts():
    a, b, g = spheres(7, seed=3), spheres(4, seed=4, first_ident=7), spheres(3, seed=5,
                                                                              first_ident=100)
    p = copy.deepcopy(a)
    p.set_ghosts(g.arrays())
    p.append(**b.arrays())
    ref = {name: np.concatenate([getattr(a, name), getattr(b, name)]) for name in FIELDS}
    assert (p.count, p.ghost_count, p.total) == (11, 3, 14)
    assert_rows(p, ref)
    for name in FIELDS:  # the ghosts moved behind the new owned rows, unchanged
        np.testing.assert_array_equal(p.ghost_rows(name), getattr(g, name))
        np.testing.assert_array_equal(p.with_ghosts(name),
                                      np.concatenate([ref[name], getattr(g, name)]))


def test_append_checks_fields():
    p = spheres(3)
    rows = plain(spheres(2, seed=6))
    with pytest.raises(KeyError):
        p.append(**{k: v for k, v in rows.items() if k != "mass"})
    with pytest.raises(ValueError):
        p.append(**dict(rows, radius=rows["radius"][:1]))
    with pytest.raises(ValueError):
        p.append(**dict(rows, position=rows["position"][:, :2]))
    assert p.count == 3


def test_remove_compacts_in_order():
    p = spheres(20, seed=7)
    ref = plain(p)
    mask = np.zeros(20, bool)
    mask[[0, 3, 4, 11, 19]] = True
    g = spheres(2, seed=8, first_ident=50)
    p.set_ghosts(g.arrays())
    kept = p.remove(mask)
    np.testing.assert_array_equal(kept, np.flatnonzero(~mask))
    assert (p.count, p.ghost_count) == (15, 2)
    assert_rows(p, {name: v[~mask] for name, v in ref.items()})
    for name in FIELDS:
        np.testing.assert_array_equal(p.ghost_rows(name), getattr(g, name))
    ref = plain(p)
    kept = p.remove([2, 2, 14])  # indices, a repeat allowed
    np.testing.assert_array_equal(kept, np.delete(np.arange(15), [2, 14]))
    assert_rows(p, {name: np.delete(v, [2, 14], axis=0) for name, v in ref.items()})
    p.remove([])
    assert p.count == 13
    with pytest.raises(ValueError):
        p.remove(np.zeros(5, bool))
    with pytest.raises(TypeError):
        p.remove([1.0])
    p.remove(np.ones(13, bool))
    assert p.count == 0 and p.position.shape == (0, 3) and p.ghost_count == 2


def test_permute_matches_fancy_indexing_and_leaves_ghosts():
    p = spheres(30, seed=9)
    p.append(**spheres(5, seed=10, first_ident=30).arrays())  # grown storage
    g = spheres(4, seed=11, first_ident=99)
    p.set_ghosts(g.arrays())
    ref = plain(p)
    held = p.position
    order = np.random.default_rng(12).permutation(35)
    p.permute(order)
    assert_rows(p, {name: v[order] for name, v in ref.items()})
    assert held is p.position  # written into the storage: the view stays valid
    for name in FIELDS:
        np.testing.assert_array_equal(p.ghost_rows(name), getattr(g, name))
    with pytest.raises(ValueError):
        p.permute(order[:10])


def test_ghosts_set_replace_and_clear():
    p = spheres(6, seed=13)
    owned = plain(p)
    g = spheres(40, seed=14, first_ident=1000)  # beyond the capacity: a reallocation
    p.set_ghosts(g.arrays())
    assert (p.count, p.ghost_count, p.total) == (6, 40, 46) and p.capacity >= 46
    assert_rows(p, owned)
    for name in FIELDS:
        np.testing.assert_array_equal(p.with_ghosts(name),
                                      np.concatenate([owned[name], getattr(g, name)]))
        assert p.with_ghosts(name).flags.c_contiguous
        assert numba.typeof(p.with_ghosts(name)).layout == "C"
    h = spheres(3, seed=15, first_ident=2000)
    p.set_ghosts(h.arrays())  # replaces
    assert p.ghost_count == 3
    for name in FIELDS:
        np.testing.assert_array_equal(p.ghost_rows(name), getattr(h, name))
    p.clear_ghosts()
    assert (p.ghost_count, p.total) == (0, 6)
    assert p.ghost_rows("position").shape == (0, 3)
    assert_rows(p, owned)
    with pytest.raises(KeyError):
        p.set_ghosts({"position": np.zeros((1, 3))})


def test_assignment_copies_into_the_owned_rows():
    """``p.NAME = array`` (as ``DEMModel.load_state_dict`` does) writes the owned rows: the
    views already handed out see it; another row count raises."""
    p = spheres(8, seed=16)
    p.append(**spheres(2, seed=17, first_ident=8).arrays())
    held = p.velocity
    new = np.arange(30.0).reshape(10, 3)
    p.velocity = new
    np.testing.assert_array_equal(p.velocity, new)
    assert held is p.velocity and not np.shares_memory(p.velocity, new)
    p.material = np.arange(10, dtype=np.int64)  # same-kind cast into int32
    assert p.material.dtype == np.int32
    np.testing.assert_array_equal(p.material, np.arange(10))
    p.position = p.position[::-1]  # overlapping source
    np.testing.assert_array_equal(p.position[0], spheres(2, seed=17).position[1])
    with pytest.raises(ValueError):
        p.position = np.zeros((9, 3))
    with pytest.raises(TypeError):
        p.material = np.zeros(10)  # float into int: not the same kind
    assert p.count == 10


def test_pickle_and_copies_store_the_owned_rows():
    p = spheres(12, seed=18)
    p.append(**spheres(3, seed=19, first_ident=12).arrays())
    ref = plain(p)
    state = p.__getstate__()
    assert sorted(state) == sorted(FIELDS)  # the earlier dataclass's state: owned rows only
    for name in FIELDS:
        assert state[name].shape[0] == 15
    for other in (pickle.loads(pickle.dumps(p)), copy.copy(p), copy.deepcopy(p)):
        assert_rows(other, ref)
        assert other.capacity == other.count == 15
        assert not np.shares_memory(other.position, p.position)
    g = spheres(2, seed=20, first_ident=77)
    p.set_ghosts(g.arrays())
    again = pickle.loads(pickle.dumps(p))
    assert again.ghost_count == 2
    np.testing.assert_array_equal(again.ghost_rows("ident"), g.ident)
    old = Particles.__new__(Particles)  # a pickle of the dataclass: __dict__ = the fields
    old.__setstate__({name: np.array(v) for name, v in ref.items()})
    assert_rows(old, ref)


def make(particles, **kw):
    """A DEM model of 1 mm glass-like spheres in a closed box on ``particles``."""
    table = pair_table([Material("m", 2500.0, 70e9, 0.25)],
                       lambda i, j: PairParameters(1e4, 1e4, 0.5, 0.3, 0.0))
    return DEMModel(particles, table, [], (-0.02,) * 3, (0.02,) * 3, (False,) * 3,
                    (0.0, -9.81, 0.0), 1e-6, tangential_model="A", skin=2e-5,
                    sort_every=2, **kw)


def test_model_on_grown_storage_steps_as_on_exact_arrays():
    """A model built on particles that grew by appends (spare capacity, ghost rows behind
    the owned ones) gives the same state, bit for bit, as one built on exact arrays, and
    its checkpoint holds the owned rows only."""
    rng = np.random.default_rng(4)
    side = np.arange(4) - 1.5
    grid = np.stack(np.meshgrid(side, side, side, indexing="ij"), -1).reshape(-1, 3)[:40]
    pos = rng.permutation(grid * 0.85e-3 + rng.uniform(-0.01, 0.01, grid.shape) * 0.85e-3)
    vel = rng.normal(0.0, 0.5, (40, 3))
    direct = Particles.from_spheres(pos, 0.4e-3, 2500.0, velocity=vel)
    grown = Particles.from_spheres(pos[:5], 0.4e-3, 2500.0, velocity=vel[:5])
    rows = plain(direct)
    for k in range(5, 40):
        grown.append(**{name: rows[name][k] for name in FIELDS})
    grown.set_ghosts(spheres(6, seed=21, first_ident=500).arrays())
    assert grown.capacity > grown.total and grown.reallocations > 1
    a, b = make(direct), make(grown)
    a.run(30)
    b.run(30)
    assert a.rebuild_count > 2
    sa, sb = a.state_dict(), b.state_dict()
    assert list(sa) == list(sb)
    for key in sa:
        np.testing.assert_array_equal(sb[key], sa[key], err_msg=key)
    assert sb["particles.position"].shape == (40, 3)
    np.testing.assert_array_equal(grown.ghost_rows("ident"), np.arange(500, 506))
    twin = make(Particles.from_spheres(pos, 0.4e-3, 2500.0, velocity=vel))
    twin.load_state_dict({k: np.array(v) for k, v in sb.items()})
    assert_rows(twin.particles, plain(grown))
