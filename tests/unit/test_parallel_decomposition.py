"""The block decomposition on one process: the rank layout, the automatic split, the
particle-weighted split positions, and the halo exchange of one rank against numpy's
wrapped padding."""

import numpy as np
import pytest

from grainflow.parallel.decomposition import (BlockDecomposition, DecompositionError,
                                              automatic_dims, even_splits, imbalance,
                                              parse_dims, weighted_splits)
from grainflow.numerics.poisson import PoissonSolver
from grainflow.parallel.halo import HaloExchange
from grainflow.parallel.multigrid import DistributedMultigrid
from grainflow.parallel.pressure import DistributedPoissonSolver


def test_rank_order_is_row_major_and_blocks_tile_the_grid():
    d = BlockDecomposition((10, 7, 5), (2, 3, 1), (True, False, False))
    owned = np.zeros(d.shape, int)
    for rank in range(d.size):
        assert d.rank_of(d.coordinates(rank)) == rank
        (x0, x1), (y0, y1), (z0, z1) = d.block(rank)
        owned[x0:x1, y0:y1, z0:z1] += 1
        cells = np.argwhere(np.ones((x1 - x0, y1 - y0, z1 - z0))) + [x0, y0, z0]
        assert np.all(d.owner_of_cells(cells) == rank)
    assert np.all(owned == 1)
    assert d.coordinates(4) == (0, 1, 1) or d.dims[2] == 1
    # periodic x wraps, y does not
    assert d.neighbour(0, 0, -1) == d.rank_of((1, 0, 0))
    assert d.neighbour(0, 1, -1) is None
    assert d.neighbour(0, 2, +1) is None


def test_automatic_dims_cut_the_fewest_faces():
    # a long channel: split along its length first
    assert automatic_dims(4, (64, 16, 16)) == (4, 1, 1)
    assert automatic_dims(4, (32, 32, 8)) == (2, 2, 1)
    assert automatic_dims(1, (3, 3, 3)) == (1, 1, 1)
    with pytest.raises(DecompositionError, match="allowed at most"):
        automatic_dims(5, (2, 2, 1), min_cells=1)


def test_even_and_weighted_splits():
    assert even_splits(10, 3) == (0, 4, 7, 10)
    # a bed in the lower half: weights 10 per line below 20, 0 above, 4 parts
    w = np.r_[np.full(20, 10.0), np.zeros(20)]
    s = weighted_splits(w, 4)
    assert s == (0, 5, 10, 15, 40)
    loads = np.add.reduceat(w, s[:-1])
    assert imbalance(loads) == 0.0
    # the minimum width moves a cut only as far as needed
    s = weighted_splits(np.r_[100.0, np.zeros(9)], 3, min_cells=2)
    assert s == (0, 2, 4, 10)
    # a random profile: every part within one grid line's weight of the ideal
    rng = np.random.default_rng(3)
    w = rng.random(200)
    for parts in (2, 3, 7):
        s = weighted_splits(w, parts)
        loads = np.add.reduceat(w, s[:-1])
        assert np.max(np.abs(loads - w.sum() / parts)) <= w.max()


def test_weighted_decomposition_balances_a_bed():
    counts = np.zeros((16, 8, 8))
    counts[:, :, :3] = 1.0  # particles fill the lowest 3 of 8 layers
    even = BlockDecomposition.automatic(2, counts.shape, dims=(1, 1, 2))
    weighted = BlockDecomposition.automatic(2, counts.shape, dims=(1, 1, 2), weights=counts)
    assert imbalance(even.loads(counts)) == 1.0
    assert imbalance(weighted.loads(counts)) <= 1.0 / 3.0 + 1e-12


def test_line_weights_give_the_marginals_splits_and_their_imbalance():
    """The splits from the marginals (``line_weights``) are those from the cell array, and
    ``slab_imbalance`` of a single split axis is the blocks' own load imbalance; with two
    split axes it is the larger of the two axes' slab imbalances."""
    rng = np.random.default_rng(5)
    counts = rng.random((12, 9, 4)) * (np.arange(12) ** 2)[:, None, None]
    marginals = [counts.sum(axis=tuple(b for b in range(3) if b != a)) for a in range(3)]
    for dims in ((3, 1, 1), (2, 2, 1), (1, 3, 1)):
        cells = BlockDecomposition.automatic(int(np.prod(dims)), counts.shape, dims=dims,
                                             weights=counts)
        lines = BlockDecomposition.automatic(int(np.prod(dims)), counts.shape, dims=dims,
                                             line_weights=marginals)
        assert cells.splits == lines.splits
    one = BlockDecomposition.automatic(3, counts.shape, dims=(3, 1, 1), line_weights=marginals)
    assert one.slab_imbalance(marginals) == pytest.approx(imbalance(one.loads(counts)),
                                                          rel=1e-12)
    even = BlockDecomposition((12, 9, 4), (2, 2, 1))
    x = np.add.reduceat(marginals[0], [0, 6])
    y = np.add.reduceat(marginals[1], [0, 5])
    assert even.slab_imbalance(marginals) == pytest.approx(max(imbalance(x), imbalance(y)),
                                                           rel=1e-12)
    assert BlockDecomposition((12, 9, 4), (1, 1, 1)).slab_imbalance(marginals) == 0.0


def test_parse_dims_errors_name_the_value_and_what_is_allowed():
    assert parse_dims("2,1,1", 2) == (2, 1, 1)
    assert parse_dims("auto", 2) is None
    with pytest.raises(DecompositionError, match="makes 4 blocks for 2 ranks"):
        parse_dims("2,2,1", 2)
    with pytest.raises(DecompositionError, match="three integers"):
        parse_dims("2x1", 2)
    with pytest.raises(DecompositionError, match=r"^parallel.decomposition = '1,1': allowed"):
        parse_dims("1,1", 1, key="parallel.decomposition =")


@pytest.mark.parametrize("periodic", [(True, True, True), (True, False, True),
                                      (False, False, False)])
@pytest.mark.parametrize("h", [1, 2])
def test_one_rank_halo_is_wrapped_padding(periodic, h):
    g = np.random.default_rng(0).random((3, 5, 4, 3))
    halo = HaloExchange(BlockDecomposition((5, 4, 3), (1, 1, 1), periodic), halo=h)
    data = halo.scatter(g)
    ref = np.pad(g, ((0, 0),) + ((h, h),) * 3, mode="wrap")
    keep = np.ones(ref.shape, bool)
    for a in range(3):
        if not periodic[a]:
            index = [slice(None)] * 4
            index[1 + a] = np.r_[0:h, ref.shape[1 + a] - h:ref.shape[1 + a]]
            keep[tuple(index)] = False
    assert np.array_equal(data[keep], ref[keep])
    assert np.array_equal(halo.gather(data), g)


@pytest.mark.parametrize("method", ["mgpcg", "schwarz-pcg"])
def test_one_rank_pressure_solve_is_the_serial_mgpcg(method):
    """On one rank the distributed multigrid (every level a block level: gathered from 8
    cells on) is the serial V-cycle, the same bits (measured: identical solutions); the
    balanced Schwarz preconditioner is the serial V-cycle plus the constants' correction
    (zero on a zero-mean residual): same iterations, same solution to round-off."""
    rng = np.random.default_rng(1)
    faces = (np.linspace(0, 1, 13), np.cumsum(np.r_[0, rng.uniform(0.5, 1.5, 10)]),
             np.linspace(0, 2, 9))
    periodic = (True, False, True)
    shape = tuple(f.size - 1 for f in faces)
    eps, rhs = rng.uniform(0.4, 1.0, shape), rng.standard_normal(shape)
    serial = PoissonSolver(faces, periodic, method="mgpcg")
    serial.set_coefficient(eps)
    reference, info = serial.solve(rhs, tolerance=1e-11)
    solver = DistributedPoissonSolver(faces, periodic, BlockDecomposition(shape, (1, 1, 1),
                                                                          periodic),
                                      method=method, gather_cells=8)
    solver.set_coefficient(eps)
    assert solver.method == method
    phi = rng.standard_normal(shape)
    assert np.abs(solver.apply_integrated(phi) - serial.apply(phi) * serial.volume).max() \
        < 1e-13
    x, dinfo = solver.solve(rhs, tolerance=1e-11)
    assert dinfo["iterations"] == info["iterations"]
    if method == "mgpcg":
        assert len(solver.multigrid.levels) >= 1 and solver.multigrid.serial_hierarchy
        assert np.array_equal(x, reference)
    else:
        assert np.abs(x - reference).max() <= 1e-12 * np.abs(reference).max()


def test_distributed_multigrid_keeps_its_lines_whole():
    """The wall-clustered channel relaxes lines along y; where the blocks split y, the cycle
    takes the best axis they hold whole (here none qualifies: the point smoother)."""
    faces = (np.linspace(0, 1, 9), 1.0 - np.cos(np.linspace(0, np.pi, 11)),
             np.linspace(0, 1, 9))
    periodic = (True, False, True)
    assert DistributedMultigrid.line_axis_of(faces, periodic) == 1
    assert DistributedMultigrid.line_axis_of(
        faces, periodic, BlockDecomposition((8, 10, 8), (2, 1, 1), periodic)) == 1
    assert DistributedMultigrid.line_axis_of(
        faces, periodic, BlockDecomposition((8, 10, 8), (1, 2, 1), periodic)) is None


def test_multigrid_plan_pairs_within_blocks():
    """``plan_levels`` on the sediment grid: with even splits each level is the serial
    hierarchy's (``numerics.poisson.coarse_faces``); every block keeps at least one cell on
    every level; the gathered level has at most 4096 cells also on thin blocks (8,1,8: 15 x
    65 x 7.5 cells each)."""
    from grainflow.numerics.grids import StructuredGrid, Uniform, WallRefined, axis_faces
    from grainflow.numerics.poisson import coarse_faces, coarsened_axes
    from grainflow.parallel.multigrid import plan_levels

    faces = StructuredGrid(axis_faces(Uniform(0.0, 0.12, 120)),
                           axis_faces(WallRefined(0.0, 0.04, 65, 2.0e-4, 20)),
                           axis_faces(Uniform(0.0, 0.06, 60))).faces
    periodic = (True, False, True)
    line = DistributedMultigrid.line_axis_of(faces, periodic)
    assert line == 1
    for dims in ((2, 1, 1), (4, 1, 2), (8, 1, 8)):
        decomposition = BlockDecomposition((120, 65, 60), dims, periodic)
        levels, (faces_g, splits_g) = plan_levels(faces, decomposition.splits, line, 4096, 512)
        serial = faces
        even = True
        for level_faces, splits, coarsen in levels:
            assert all(min(np.diff(s)) >= 1 for s in splits)
            if even:
                assert all(np.array_equal(a, b) for a, b in zip(level_faces, serial))
                even = all(s % 2 == 0 for a in range(3) if coarsen[a] for s in splits[a][1:-1])
                serial = coarse_faces(serial, coarsened_axes(
                    tuple(f.size - 1 for f in serial), line))[0]
        assert np.prod([f.size - 1 for f in faces_g]) <= 4096
        assert all(min(np.diff(s)) >= 1 for s in splits_g)


def test_one_rank_rows_exchange_copies_and_checks_its_input():
    """``alltoall_rows`` on one rank returns a copy of the rows; counts that do not match
    the rows, or rows that are not C-contiguous float64, are refused."""
    from grainflow.parallel.communicator import SerialCommunicator

    comm = SerialCommunicator()
    rows = np.arange(12.0).reshape(4, 3)
    got = comm.alltoall_rows(rows, [4], [4])
    assert np.array_equal(got, rows) and got is not rows
    with pytest.raises(ValueError, match="3 of them"):
        comm.alltoall_rows(rows, [3], [3])
    with pytest.raises(ValueError, match="1 ranks"):
        comm.alltoall_rows(rows, [2, 2], [4])
    with pytest.raises(ValueError, match="C-contiguous"):
        comm.alltoall_rows(rows.T.copy()[:, :3].T, [4], [4])


def test_one_rank_gathers_copy_the_rows_and_the_block():
    """``allgather_rows`` on one rank returns a copy of the rows and checks the count;
    ``gather_blocks`` of the one block is the block itself, exactly."""
    from grainflow.parallel.communicator import SerialCommunicator, gather_blocks

    comm = SerialCommunicator()
    rows = np.arange(12.0).reshape(4, 3)
    got = comm.allgather_rows(rows, [4])
    assert np.array_equal(got, rows) and got is not rows
    with pytest.raises(ValueError, match="3 of them"):
        comm.allgather_rows(rows, [3])
    block = np.random.default_rng(1).random((3, 4, 5))
    whole = gather_blocks(comm, BlockDecomposition((3, 4, 5), (1, 1, 1)), block)
    assert np.array_equal(whole, block)
