"""Neighbour lists against brute force; contact state across rebuilds and reordering."""

import numpy as np
import pytest

from conftest import make_model
from grainflow.numerics.neighbors import PackedRows, build_neighbor_list


def _brute_force(pos, radius, skin, period):
    d = pos[None, :, :] - pos[:, None, :]
    safe = np.where(period > 0, period, 1.0)
    d = np.where(period > 0, d - period * np.round(d / safe), d)
    reach = radius[:, None] + radius[None, :] + skin
    close = np.einsum("ijk,ijk->ij", d, d) < reach**2
    np.fill_diagonal(close, False)
    return {(int(i), int(j)) for i, j in zip(*np.nonzero(close))}


@pytest.mark.parametrize("periodic", [(False, False, False), (True, False, True), (True, True, True)])
@pytest.mark.parametrize("parallel", [True, False])
@pytest.mark.parametrize("depth", [0.012, 0.0046, 0.0039, 0.0035, 0.0012])
def test_neighbor_list_equals_brute_force(periodic, parallel, depth):
    """Full and half lists against all pairs; ``depth`` gives 16, 6, 5, 4 or 1 search cells
    along z (cells of half the cutoff, 1.5 mm; a particle scans two cells either side, and
    the row builder scans z as runs of consecutive cells, which wrap on a periodic axis
    longer than five cells and visit every cell once on a shorter one)."""
    rng = np.random.default_rng(7)
    lower, upper = np.zeros(3), np.array([0.02, 0.015, depth])
    pos = rng.uniform(lower, upper, (400, 3))
    for axis in np.flatnonzero(~np.asarray(periodic)):  # a few just outside closed faces,
        pos[:6, axis] = lower[axis] - rng.uniform(0, 1e-3, 6)  # as escaping particles are
        pos[6:12, axis] = upper[axis] + rng.uniform(0, 1e-3, 6)  # before the run stops
    radius = rng.uniform(0.4e-3, 0.6e-3, 400)
    period = np.where(periodic, upper - lower, 0.0)
    inv = np.where(periodic, 1.0 / (upper - lower), 0.0)
    nbr = np.zeros((400, 64), np.int32)
    cnt = np.zeros(400, np.int32)
    needed, _ = build_neighbor_list(pos, radius, 0.3e-3, lower, upper, period, inv, nbr, cnt,
                                    parallel=parallel)
    got = {(i, int(nbr[i, k])) for i in range(400) for k in range(cnt[i])}
    assert needed <= 64
    assert got == _brute_force(pos, radius, 0.3e-3, period)
    ident = rng.permutation(400).astype(np.int64)
    build_neighbor_list(pos, radius, 0.3e-3, lower, upper, period, inv, nbr, cnt,
                        parallel=parallel, ident=ident)
    half = [(i, int(nbr[i, k])) for i in range(400) for k in range(cnt[i])]
    assert len(half) == len(set(half)) == len(got) // 2  # each pair once,
    assert {(min(i, j), max(i, j)) for i, j in half} == {p for p in got if p[0] < p[1]}


def test_row_overflow_is_reported():
    pos = np.random.default_rng(1).uniform(0, 0.003, (60, 3))
    nbr = np.zeros((60, 4), np.int32)
    cnt = np.zeros(60, np.int32)
    needed, _ = build_neighbor_list(pos, np.full(60, 1e-3), 1e-4, np.zeros(3), np.full(3, 0.003),
                                    np.zeros(3), np.zeros(3), nbr, cnt)
    assert needed > 4 and cnt.max() == needed


def test_transfer_history_follows_pairs():
    """State follows its pair to its new slot, and to the partner's row (sign by parity)
    when the pair changes owner; new pairs start at zero (packed rows, ``PackedRows``);
    a re-sort moves rows whole and renumbers the partners."""
    old = np.array([[3, 1, 2, 0], [4, 2, 0, 0], [0, 0, 0, 0], [0, 0, 0, 0],
                    [0, 0, 0, 0]], np.int32)
    old_count = np.array([3, 2, 0, 0, 0], np.int32)
    history = np.zeros((5, 4, 2))
    history[0, :3, 0] = [30.0, 10.0, 20.0]
    history[0, :3, 1] = [3.0, 1.0, 2.0]
    history[1, :2, 0] = [140.0, 120.0]
    rows = PackedRows(5, 2)
    rows.load(old, old_count, history, parallel=False)
    assert rows.entries == 5 and rows.counts.tolist() == old_count.tolist()
    rows.retest[:5] = [0.3, 0.1, 0.2, 0.0, 0.0]
    new = np.array([[2, 4, 3, 0], [2, 0, 0, 0], [0, 0, 0, 0], [0, 0, 0, 0],
                    [1, 0, 0, 0]], np.int32)
    new_count = np.array([3, 2, 0, 0, 1], np.int32)
    # pair (0, 1) now owned by 1; pair (1, 4) by 4; (1, 2) stays in row 1
    moved = rows.transferred(new, new_count, (-1.0, 1.0), PackedRows(5, 2), parallel=False)
    history, retest = moved.unpacked(4, parallel=False)
    assert history[0, :3, 0].tolist() == [20.0, 0.0, 30.0]
    assert retest[0, :3].tolist() == [0.2, 0.0, 0.3]
    assert history[1, :2, 0].tolist() == [120.0, -10.0] and history[1, 1, 1] == 1.0
    assert retest[1, 1] == 0.1
    assert history[4, 0, 0] == -140.0 and history[4, 0, 1] == 0.0
    order = np.array([4, 1, 2, 3, 0])  # swap particles 0 and 4
    inverse = np.argsort(order)
    swapped = moved.permuted(order, inverse, PackedRows(5, 2), parallel=False)
    assert swapped.counts.tolist() == [1, 2, 0, 0, 3]
    s0, s1 = swapped.row_start[0], swapped.row_start[4]
    assert swapped.neighbors[s0] == 1 and swapped.neighbors[s1:s1 + 3].tolist() == [2, 0, 3]
    h2, r2 = swapped.unpacked(4, parallel=False)
    np.testing.assert_array_equal(h2[4], history[0])
    np.testing.assert_array_equal(r2[1], retest[1])


def test_tangential_springs_survive_rebuilds_and_sorting():
    """A sheared pile gives the same forces with no rebuilds as with rebuilds + reordering."""
    rng = np.random.default_rng(5)
    grid = np.stack(np.meshgrid(*[np.arange(4)] * 3, indexing="ij"), -1).reshape(-1, 3)
    pos = grid * 1.998e-3 + rng.uniform(-2e-6, 2e-6, grid.shape)
    vel = rng.normal(0, 0.02, pos.shape)
    common = dict(velocity=vel, tangential="A", friction=0.8, dt_fraction=40,
                  lower=(-0.01,) * 3, upper=(0.02,) * 3)
    big_skin = make_model(pos, 1e-3, skin=3e-3, sort_every=0, **common)
    small_skin = make_model(pos, 1e-3, skin=5e-6, sort_every=1, **common)
    built = big_skin.rebuild_count
    loaded_rebuilds = 0  # rebuilds (each with a re-sort) while springs were loaded
    for _ in range(600):
        before = small_skin.rebuild_count
        big_skin.step()
        small_skin.step()
        m = small_skin
        rows = np.arange(m.history.shape[1]) < m.neighbor_count[:, None]
        loaded = np.abs(m.history).max(axis=2) > 0.0
        loaded_rebuilds += m.rebuild_count > before and bool(np.any(loaded & rows))
    assert small_skin.rebuild_count > 10 and big_skin.rebuild_count == built
    assert loaded_rebuilds >= 2
    order = np.argsort(small_skin.particles.ident)
    np.testing.assert_allclose(small_skin.particles.position[order], big_skin.particles.position,
                               rtol=0, atol=1e-12)
    np.testing.assert_allclose(small_skin.force[order], big_skin.force, rtol=1e-6,
                               atol=1e-9 * np.abs(big_skin.force).max())


def test_parallel_displacement_scan_matches_the_serial_scan():
    """The per-step scan (parallel max / min reductions) gives the serial build's largest
    squared displacement (minimum image on the periodic axis) less each particle's allowance
    (its squared half skin) and the lowest index of a bad particle (outside a wall-bounded
    axis beyond the margin, or non-finite; ``N`` when none), whose kind ``_bad_kind``
    names."""
    from grainflow.dem.model import _bad_kind, _max_displacement, _max_displacement_serial

    rng = np.random.default_rng(1)
    x = rng.uniform(0.0, 1.0, (50000, 3))
    x0 = x + rng.normal(0.0, 1e-3, x.shape)
    x0[:, 0] = np.mod(x0[:, 0], 1.0)  # the periodic axis wrapped
    allowed2 = rng.uniform(0.0, 4e-6, x.shape[0])
    args = (np.zeros(3), np.ones(3), np.array([1.0, 0.0, 0.0]), np.array([1.0, 0.0, 0.0]), 0.01,
            allowed2)
    d = x - x0
    d[:, 0] -= np.floor(d[:, 0] + 0.5)
    disp2 = np.sum(d * d, axis=1)
    expected = float(np.max(disp2 - allowed2))
    assert np.argmax(disp2 - allowed2) != np.argmax(disp2)  # the allowance matters
    for scan in (_max_displacement, _max_displacement_serial):
        worst, bad = scan(x, x0, *args)
        assert worst == expected and bad == x.shape[0]
    assert np.max(disp2) < 1e-4  # the wrap at x = 0 / 1 is not a jump of one box length
    x[5000, 2] = np.nan
    x[777, 1] = 1.5
    for scan in (_max_displacement, _max_displacement_serial):
        assert scan(x, x0, *args)[1] == 777
    lower, upper, period, _, margin, _ = args
    assert _bad_kind(x[777], lower, upper, period, margin) == 2
    assert _bad_kind(x[5000], lower, upper, period, margin) == 1


def test_spring_changes_owner_with_the_cell_order():
    """Sphere 1 rides on sphere 0, both sliding along a floor under strong gravity and
    across a face of the search cells, 1 slightly behind 0 and a little faster (a loaded
    spring): when 0 crosses the face first the pair moves to 1's row (half lists: the owner
    is the particle in the lower x cell; module docstring of numerics.neighbors), its spring
    negated, and back when 1 follows. The motion equals that of a list built once."""
    from grainflow.dem.walls import PlaneWall
    r = 1.0e-3
    # two spheres resting on the floor at the ends fix the search grid (the particles'
    # bounding box, 18 mm in x: 17 cells of half the 2.01 mm cutoff)
    face = -9.0e-3 + 9 * 18.0e-3 / 17
    y0 = r - 4e-6
    pos = [[face - 0.1e-3, y0, 0.0],
           [face - 0.2e-3, y0 + np.sqrt((2 * r - 2e-6) ** 2 - 0.1e-3 ** 2), 0.0],
           [-9.0e-3, y0, 0.0], [9.0e-3, y0, 0.0]]
    vel = [[0.4, 0.0, 0.0], [0.45, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]]
    common = dict(velocity=vel, tangential="A-limited", friction=0.5, dt_fraction=60,
                  lower=(-0.01, 0.0, -0.01), upper=(0.01, 0.02, 0.01), stiffness=1e3,
                  gravity=(0.0, -981.0, 0.0), walls=[PlaneWall((0, 0, 0), (0, 1, 0))])
    once = make_model(pos, r, skin=9e-3, sort_every=0, **common)
    rebuilt = make_model(pos, r, skin=1e-5, sort_every=1, **common)
    owners = []
    for _ in range(300):
        once.step()
        rebuilt.step()
        m = rebuilt
        for i in range(4):
            for k in range(m.neighbor_count[i]):
                j = m.neighbors[i, k]
                if {int(m.particles.ident[i]), int(m.particles.ident[j])} == {0, 1} \
                        and np.any(m.history[i, k] != 0.0):
                    owners.append(int(m.particles.ident[i]))
    assert once.rebuild_count == 1 and rebuilt.rebuild_count > 20
    assert len(owners) == 300 and set(owners) == {0, 1}  # the loaded spring changed rows
    order = np.argsort(rebuilt.particles.ident)
    np.testing.assert_allclose(rebuilt.particles.position[order], once.particles.position,
                               rtol=0, atol=1e-13)
    np.testing.assert_allclose(rebuilt.particles.velocity[order], once.particles.velocity,
                               rtol=0, atol=1e-9)
