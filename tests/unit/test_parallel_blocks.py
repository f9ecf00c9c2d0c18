"""A rank's block of the fluid grid (``parallel.blocks``), on one process: the block's ghost
geometry is the whole grid's across its interfaces, the whole domain's conditions become
``Interface()`` there, and what the decomposed solver refuses is refused with one line.
The decomposed solver itself runs against the serial one in ``test_parallel_mpi.py``."""

import numpy as np
import pytest

from grainflow.fluid.solver import FlowSolver, automatic_blocks
from grainflow.numerics.boundaries import BoundaryConditions, Dirichlet, Interface, Periodic
from grainflow.numerics.grids import Geometric, StructuredGrid, Tanh, Uniform
from grainflow.parallel.blocks import BlockGrid, GridBlock
from grainflow.parallel.decomposition import BlockDecomposition, DecompositionError, \
    automatic_dims, cut_faces


def whole_grid():
    return StructuredGrid.stretched(Geometric(0.0, 9, 1.1, upper=2.0), Tanh(0.0, 1.0, 10, 2.0),
                                    Uniform(0.0, 1.0, 6))


@pytest.mark.parametrize("periodic", [(True, False, True), (False, True, False)])
def test_block_ghost_geometry_is_the_whole_grids(periodic):
    g = whole_grid()
    d = BlockDecomposition(g.shape, (3, 2, 2), periodic)
    for rank in range(d.size):
        block = d.block(rank)
        interfaces = {(a, s) for a in range(3) for s, side in ((0, -1), (1, 1))
                      if d.neighbour(rank, a, side) is not None}
        local = BlockGrid.of(g, block, interfaces, periodic)
        for a in range(3):
            lo, hi = block[a]
            whole = g.extended_centers(a, 1, periodic[a])
            ext = local.extended_centers(a, 1, False)
            # interior and interface ghosts: exactly the whole grid's entries
            np.testing.assert_array_equal(ext[1:-1], whole[1 + lo:1 + hi])
            if (a, 0) in interfaces:
                assert ext[0] == whole[lo]
            else:  # a box face: mirrored, as the whole grid has it there
                assert lo == 0 and ext[0] == whole[0]
            if (a, 1) in interfaces:
                assert ext[-1] == whole[hi + 1]
            else:
                assert hi == g.shape[a] and ext[-1] == whole[-1]
            widths = local.extended_widths(a, 1, False)
            np.testing.assert_array_equal(widths[1:-1], g.widths[a][lo:hi])


def test_local_conditions_put_interfaces_on_shared_faces():
    g = whole_grid()
    block = GridBlock(g, (True, False, True), dims=(1, 1, 1))
    assert block.interfaces == frozenset()  # one block: its own periodic wrap
    assert block.local_periodic == (True, False, True)
    bcs = BoundaryConditions.from_axes(Periodic(), Dirichlet(0.0), Periodic())
    assert block.local_conditions(bcs) is bcs
    shared = bcs.with_interfaces([(0, 0), (0, 1), (1, 1)])
    assert isinstance(shared.x_lower, Interface) and isinstance(shared.y_upper, Interface)
    assert isinstance(shared.y_lower, Dirichlet) and shared.periodic == (False, False, True)


def test_automatic_blocks_keep_the_implicit_axis_whole():
    # a tall grid would be cut along y; with y kept whole the cut goes elsewhere
    assert automatic_dims(4, (8, 64, 8)) == (1, 4, 1)
    assert automatic_dims(4, (8, 64, 8), keep_whole=(1,)) == (2, 1, 2)
    with pytest.raises(DecompositionError, match="unsplit"):
        automatic_dims(4, (1, 64, 1), keep_whole=(1,))


def test_a_split_implicit_axis_counts_its_line_transposition():
    # 2 blocks of the SSCP-I grid (40 x 100 x 6): x cut = 600 faces plus 0.1 x 12,000
    # moved cells; z cut = 4,000 faces
    assert cut_faces((40, 100, 6), (2, 1, 1)) == 600
    assert cut_faces((40, 100, 6), (2, 1, 1), line_axis=0) == pytest.approx(1800.0)
    assert cut_faces((40, 100, 6), (1, 1, 2), line_axis=0) == 4000
    assert automatic_dims(2, (40, 100, 6), 2, (1,), line_axis=0) == (2, 1, 1)


def test_automatic_blocks_split_the_implicit_axis_only_where_it_halves_the_cut():
    # SSCP-I (implicit x, vertical y whole): 1,800 against 4,000 faces -> x split
    assert automatic_blocks((40, 100, 6), 2, 0, (1,)) == (2, 1, 1)
    # the sediment channel (implicit and vertical y): y whole while blocks of two cells fit
    # with it whole; 1024 ranks do not fit, and y is split
    for ranks, dims in ((2, (2, 1, 1)), (8, (4, 1, 2)), (512, (32, 1, 16))):
        assert automatic_blocks((120, 65, 60), ranks, 1, (1,)) == dims
    assert automatic_blocks((120, 65, 60), 1024, 1, (1,))[1] > 1
    # a marginal gain (the 64-rank channel without a vertical preference: 81,300 against
    # 81,900 faces) keeps the implicit axis whole
    assert automatic_blocks((120, 65, 60), 64, 1)[1] == 1


@pytest.mark.parametrize("options, match", [
    ({"les": "dynamic-smagorinsky", "les_options": {"backend": "numpy"}}, "backend"),
    ({"pressure_method": "fft"}, "pressure_method"),
])
def test_decomposed_solver_refuses_what_it_does_not_run(options, match):
    g = whole_grid()
    with pytest.raises(ValueError, match=match):
        FlowSolver.on_ranks(g, periodic=(True, False, True), **options)


def test_slab_fft_applies_exactly_where_its_rules_hold():
    """``slab_axes``: the serial FFT layout (two periodic uniform axes, one bounded axis),
    the bounded axis whole, one periodic axis split at most, and a wavenumber along r for
    every rank; None for each broken rule."""
    from grainflow.numerics.poisson import PoissonSolver
    from grainflow.parallel.fft_pressure import slab_axes

    x = np.linspace(0.0, 1.0, 11)
    y = np.concatenate([[0.0], np.cumsum(1.2 ** np.arange(6))])  # stretched, bounded
    z = np.linspace(0.0, 0.6, 7)
    faces, periodic = (x, y, z), (True, False, True)
    shape = (10, 6, 6)
    assert PoissonSolver(faces, periodic).fft_axis == 1

    def axes(dims, ranks=None, grid=faces):
        decomposition = BlockDecomposition(shape, dims, periodic)
        return slab_axes(grid, periodic, decomposition, ranks or int(np.prod(dims)))

    assert axes((1, 1, 1)) == (0, 1, 2)
    assert axes((2, 1, 1)) == (0, 1, 2)
    assert axes((1, 1, 2)) == (2, 1, 0)
    assert axes((4, 1, 1)) == (0, 1, 2)  # 6 cells along z: 4 wavenumbers, 4 ranks
    assert axes((5, 1, 1)) is None  # 5 ranks, 4 wavenumbers
    assert axes((1, 2, 1)) is None  # the bounded axis split
    assert axes((2, 1, 2)) is None  # both periodic axes split
    stretched_x = (np.concatenate([[0.0], np.cumsum(1.1 ** np.arange(10))]), y, z)
    assert axes((2, 1, 1), grid=stretched_x) is None
