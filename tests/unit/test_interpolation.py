"""Trilinear interpolation of cell-centred fields (coupling/interpolation.py)."""

import numpy as np
import pytest

from grainflow.coupling.interpolation import Interpolator, _interpolate, bracket, interpolate
from grainflow.numerics.fields import Field
from grainflow.numerics.grids import Geometric, StructuredGrid, Tanh, Uniform


def stretched_grid():
    return StructuredGrid.stretched(Geometric(0.0, 8, 1.2, upper=0.08),
                                    Tanh(0.0, 0.1, 10, 2.0), Uniform(-0.02, 0.02, 5))


def linear(x, y, z):
    return np.stack([1.0 + 2.0 * x - 3.0 * y + 0.5 * z,
                     -0.5 + 4.0 * y,
                     7.0 * x * y * z + x * y - 2.0 * z])  # multilinear: also exact


def random_positions(grid, n, seed, spill=0.0):
    rng = np.random.default_rng(seed)
    return rng.uniform(grid.lower - spill, grid.upper + spill, (n, 3))


@pytest.mark.parametrize("parallel", [False, True])
def test_exact_for_linear_and_multilinear_fields_on_stretched_grid_up_to_walls(parallel):
    grid = stretched_grid()
    field = Field.from_function(grid, linear, components=3)
    positions = random_positions(grid, 3000, 1)
    # include the walls and corners themselves (extrapolated half cells)
    positions[:4] = [grid.lower, grid.upper, [grid.lower[0], 0.05, 0.0],
                     [0.04, grid.upper[1], grid.lower[2]]]
    values = Interpolator(grid, parallel=parallel)(field.interior, positions)
    np.testing.assert_allclose(values, linear(*positions.T).T, rtol=0, atol=1e-12)


def test_clamp_mode_is_constant_between_wall_and_first_centre():
    grid = stretched_grid()
    field = Field.from_function(grid, linear, components=3)
    x0 = grid.centers[0][0]
    inside = np.array([[x0, 0.05, 0.0]])
    near_wall = np.array([[0.5 * x0, 0.05, 0.0]])
    clamp = Interpolator(grid, wall="clamp")
    np.testing.assert_allclose(clamp(field.interior, near_wall), clamp(field.interior, inside),
                               rtol=1e-14)
    # interior points are unaffected by the wall mode
    mid = random_positions(grid, 50, 2) * 0.5 + 0.5 * np.array([0.04, 0.05, 0.0])
    inner = (mid[:, 0] > x0) & (mid[:, 1] > grid.centers[1][0]) & (
        mid[:, 1] < grid.centers[1][-1]) & (np.abs(mid[:, 2]) < grid.centers[2][-1])
    np.testing.assert_allclose(clamp(field.interior, mid[inner]),
                               linear(*mid[inner].T).T, atol=1e-12)


def test_halo_ghosts_give_the_dirichlet_wall_value():
    """A no-slip ghost u_g = -u_0 (Dirichlet 0) makes u = 0 exactly on the wall face."""
    grid = stretched_grid()
    u = Field.from_function(grid, lambda x, y, z: 1.0 + x + y ** 2, components=1, halo=1)
    d = u.data[0]
    d[0, :, :] = -d[1, :, :]      # wall at x = lower: u_w = 0
    d[-1, :, :] = 2.0 * 5.0 - d[-2, :, :]   # wall at x = upper: u_w = 5
    for a in (1, 2):
        lo, hi = [slice(None)] * 3, [slice(None)] * 3
        lo[a], hi[a] = 0, -1
        src_lo, src_hi = [slice(None)] * 3, [slice(None)] * 3
        src_lo[a], src_hi[a] = 1, -2
        d[tuple(lo)] = d[tuple(src_lo)]   # zero-gradient on y and z
        d[tuple(hi)] = d[tuple(src_hi)]
    itp = Interpolator(grid)
    ys = np.linspace(0.02, 0.08, 7)
    on_lower = np.column_stack([np.zeros(7), ys, np.zeros(7)])
    on_upper = np.column_stack([np.full(7, grid.upper[0]), ys, np.zeros(7)])
    np.testing.assert_allclose(itp(u, on_lower), 0.0, atol=1e-13)
    np.testing.assert_allclose(itp(u, on_upper), 5.0, rtol=1e-13)
    assert itp(u, on_lower).shape == (7,)


def test_halo_ghosts_filled_linearly_reproduce_linear_field_everywhere():
    grid = stretched_grid()
    field = Field.from_function(grid, linear, components=3, halo=1, include_halo=True)
    positions = random_positions(grid, 500, 4)
    np.testing.assert_allclose(Interpolator(grid)(field, positions), linear(*positions.T).T,
                               atol=1e-12)


def test_periodic_wrap():
    grid = stretched_grid()
    periodic = (True, False, True)
    rng = np.random.default_rng(5)
    values = rng.normal(size=grid.shape)
    itp = Interpolator(grid, periodic)
    positions = random_positions(grid, 200, 6)
    shifted = positions + np.array([2.0, 0.0, -3.0]) * grid.lengths
    np.testing.assert_allclose(itp(values, shifted), itp(values, positions), atol=1e-12)
    # at cell centres the samples come back; across the periodic face the interpolant is
    # the linear blend of the last and the first cell, weighted by centre distances
    c = [np.asarray(cc) for cc in grid.centers]
    at_centre = np.array([[c[0][i], c[1][3], c[2][2]] for i in range(grid.shape[0])])
    np.testing.assert_allclose(itp(values, at_centre), values[:, 3, 2], rtol=1e-13)
    w_last, w_first = grid.widths[0][-1], grid.widths[0][0]
    x = grid.upper[0]  # = lower: the periodic face
    t = (0.5 * w_last) / (0.5 * w_last + 0.5 * w_first)
    expected = (1 - t) * values[-1, 3, 2] + t * values[0, 3, 2]
    assert itp(values, [[x, c[1][3], c[2][2]]])[0] == pytest.approx(expected, rel=1e-13)


def test_outside_wall_positions_are_clamped_onto_the_wall():
    grid = stretched_grid()
    field = Field.from_function(grid, linear, components=3)
    itp = Interpolator(grid)
    outside = np.array([[-0.01, 0.05, 0.0], [0.04, 0.2, 0.0]])
    on_wall = np.array([[0.0, 0.05, 0.0], [0.04, 0.1, 0.0]])
    np.testing.assert_allclose(itp(field.interior, outside), itp(field.interior, on_wall))


def test_kernel_matches_python_and_shapes():
    grid = StructuredGrid.uniform((0, 0, 0), (1, 1, 1), (4, 3, 1))  # single-cell axis
    field = Field.from_function(grid, lambda x, y, z: np.stack([x + y, 2 * y]), components=2)
    positions = random_positions(grid, 5, 7)
    itp = Interpolator(grid)
    values, coords, tables, modes, scalar = itp.samples(field.interior)
    out = np.empty((5, 2))
    # the kernel's Python source (prange runs as range) against the jitted build
    _interpolate(positions, *coords, *tables, modes, itp.lower, itp.upper, values, out)
    np.testing.assert_allclose(itp(field.interior, positions), out, rtol=1e-14)
    np.testing.assert_allclose(out[:, 1], 2 * positions[:, 1], atol=1e-13)
    assert interpolate(grid, field.interior[0], positions).shape == (5,)
    i, i1, t = bracket(0.3, np.array([0.0, 0.5, 1.0]), np.array([0, 0, 1, 1], np.int64), 0,
                       0.0, 1.0)
    assert (i, i1) == (0, 1) and t == pytest.approx(0.6)
    with pytest.raises(ValueError, match="field shape"):
        itp(np.zeros((3, 3, 3)), positions)
