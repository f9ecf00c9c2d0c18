"""Vertex-weighted deposition (coupling/void_fraction.py, models.md 3.3)."""

import numpy as np
import pytest

from grainflow.coupling.void_fraction import (VertexDeposition, _deposit_vertices,
                                              fluid_fraction, force_density, sphere_volumes,
                                              vertex_half_widths)
from grainflow.numerics.grids import Geometric, StructuredGrid, Tanh, Uniform

PERIODIC_CASES = [(False, False, False), (True, True, True), (True, False, True)]


def stretched_grid():
    return StructuredGrid.stretched(Geometric(0.0, 7, 1.25, upper=0.07),
                                    Tanh(-0.05, 0.05, 9, 1.5), Uniform(0.0, 0.03, 4))


def particles(grid, n, seed, spill=0.004):
    """Random centres including some outside the box (wall overlap / periodic images)."""
    rng = np.random.default_rng(seed)
    positions = rng.uniform(grid.lower - spill, grid.upper + spill, (n, 3))
    radii = rng.uniform(0.5e-3, 1.5e-3, n)
    return positions, radii


@pytest.mark.parametrize("periodic", PERIODIC_CASES)
@pytest.mark.parametrize("parallel", [False, True])
def test_volume_and_force_totals_conserved_to_round_off(periodic, parallel):
    grid = stretched_grid()
    positions, radii = particles(grid, 3000, 1)
    # particles exactly on walls, corners and the upper faces too
    positions[:8] = np.array([[grid.lower[0], 0.0, 0.01], [grid.upper[0], 0.0, 0.01],
                              grid.lower, grid.upper, [0.03, grid.upper[1], grid.upper[2]],
                              [grid.upper[0] + 0.5, 0.0, 0.0], [0.01, -7.0, 0.02],
                              [0.0351, 0.0, grid.lower[2] - 0.03]])
    dep = VertexDeposition(grid, periodic, parallel=parallel)
    volumes = sphere_volumes(radii)
    eps_s = 1.0 - fluid_fraction(dep, positions, radii)
    total = float(np.sum(eps_s * grid.cell_volumes))
    assert total == pytest.approx(volumes.sum(), rel=1e-13)
    forces = np.random.default_rng(2).normal(size=(radii.size, 3))
    density = force_density(dep, positions, forces)
    np.testing.assert_allclose(np.einsum("qijk,ijk->q", density, grid.cell_volumes),
                               forces.sum(axis=0), rtol=0, atol=1e-12 * np.abs(forces).sum())


def test_periodic_images_deposit_identically():
    grid = stretched_grid()
    positions, radii = particles(grid, 500, 3, spill=0.0)
    dep = VertexDeposition(grid, (True, True, True), parallel=False)
    shift = np.array([1.0, -2.0, 3.0]) * grid.lengths
    np.testing.assert_allclose(fluid_fraction(dep, positions + shift, radii),
                               fluid_fraction(dep, positions, radii), rtol=0, atol=1e-12)


def test_wall_axis_folds_outside_centres_onto_the_wall():
    grid = StructuredGrid.uniform((0, 0, 0), (0.04, 0.04, 0.04), (4, 4, 4))
    dep = VertexDeposition(grid, (False, False, False), parallel=False)
    inside = dep.deposit([[0.0, 0.015, 0.015]], [1.0])
    outside = dep.deposit([[-0.003, 0.015, 0.015]], [1.0])
    np.testing.assert_array_equal(outside, inside)
    # the volume stays in the wall-adjacent layer of cells: nothing in cells i >= 1
    assert np.all(inside[1:] == 0.0)
    assert float(np.sum(inside * grid.cell_volumes)) == pytest.approx(1.0, rel=1e-14)


def test_particle_at_cell_centre_of_uniform_grid_spreads_over_27_cells():
    """models.md 3.3: 1/8 of V_p per vertex of the cell; cell eps_s = mean of its vertices:
    own cell V_p/(8 V_c), face neighbours /16, edge /32, corner /64."""
    h = 0.01
    grid = StructuredGrid.uniform((0, 0, 0), (5 * h, 5 * h, 5 * h), (5, 5, 5))
    dep = VertexDeposition(grid, (False, False, False), parallel=False)
    vp, vc = 1e-7, h ** 3
    eps_s = dep.deposit([[2.5 * h, 2.5 * h, 2.5 * h]], [vp])
    expected = np.zeros((5, 5, 5))
    for i in range(1, 4):
        for j in range(1, 4):
            for k in range(1, 4):
                off_centre = abs(i - 2) + abs(j - 2) + abs(k - 2)
                expected[i, j, k] = vp / (8 * vc) / 2 ** off_centre
    np.testing.assert_allclose(eps_s, expected, rtol=1e-12, atol=1e-20)


def test_particle_on_a_vertex_fills_the_eight_cells_around_it_equally():
    h = 0.01
    grid = StructuredGrid.uniform((0, 0, 0), (4 * h, 4 * h, 4 * h), (4, 4, 4))
    dep = VertexDeposition(grid, (False, False, False), parallel=False)
    eps_s = dep.deposit([[2 * h, 2 * h, 2 * h]], [8e-7])
    # vertex volume = h^3, each of the 8 cells gets (1/8) * 8e-7 / h^3
    np.testing.assert_allclose(eps_s[1:3, 1:3, 1:3], 1e-7 / h ** 3, rtol=1e-12)
    assert np.count_nonzero(eps_s) == 8


def test_uniform_random_packing_gives_the_expected_mean_and_a_flat_field():
    grid = StructuredGrid.uniform((0, 0, 0), (0.04, 0.04, 0.04), (4, 4, 4))
    n, radius = 64 * 400, 0.6e-3
    rng = np.random.default_rng(7)
    positions = rng.uniform(0.0, 0.04, (n, 3))
    dep = VertexDeposition(grid, (True, True, True))
    eps = fluid_fraction(dep, positions, np.full(n, radius))
    expected_mean = 1.0 - n * sphere_volumes(radius) / 0.04 ** 3
    assert float(eps.mean()) == pytest.approx(expected_mean, rel=1e-12)
    # each cell averages over ~8 cells' worth of particles (27-cell stencil): its solids
    # fraction scatters by less than the Poisson 1/sqrt(400) = 5 %; allow 5 sigma
    eps_s = 1.0 - eps
    assert np.max(np.abs(eps_s / eps_s.mean() - 1.0)) < 0.25


def test_field_is_continuous_when_a_particle_crosses_a_face():
    grid = stretched_grid()
    dep = VertexDeposition(grid, (False, False, False), parallel=False)
    face = grid.x_faces[3]
    a = dep.deposit([[face - 1e-10, 0.0, 0.01]], [1.0])
    b = dep.deposit([[face + 1e-10, 0.0, 0.01]], [1.0])
    assert np.max(np.abs(a - b)) < 1e-6 * np.max(np.abs(a))


def test_serial_and_parallel_kernels_agree_and_match_python():
    grid = stretched_grid()
    positions, radii = particles(grid, 2500, 5)
    values = np.column_stack([sphere_volumes(radii), radii])
    serial = VertexDeposition(grid, (True, False, False), parallel=False).deposit(positions, values)
    parallel = VertexDeposition(grid, (True, False, False), parallel=True).deposit(positions,
                                                                                   values)
    np.testing.assert_allclose(parallel, serial, rtol=1e-12, atol=1e-18)
    # the jitted kernel against its Python source on a few particles
    dep = VertexDeposition(grid, (True, False, True), parallel=False)
    few, vals = positions[:6], np.ascontiguousarray(values[:6])
    jit = np.moveaxis(dep.vertex_values(few, vals), 0, -1).reshape(-1, 2)
    buf = np.zeros((1, jit.shape[0], 2))
    _deposit_vertices(few, vals, *grid.faces, *dep.lookups, *dep.periodic, buf)
    np.testing.assert_allclose(jit, buf[0], rtol=1e-14)
    assert np.count_nonzero(buf[0, :, 0]) <= 6 * 8


@pytest.mark.parametrize("periodic", [False, True])
def test_vertex_volumes_partition_the_box(periodic):
    faces = Geometric(0.0, 6, 1.2, upper=1.0).faces()
    h = vertex_half_widths(faces, periodic)
    assert h.size == (6 if periodic else 7)
    assert h.sum() == pytest.approx(1.0, rel=1e-14)


def test_inputs_are_checked():
    grid = stretched_grid()
    dep = VertexDeposition(grid)
    with pytest.raises(ValueError, match="not finite"):
        dep.deposit([[np.nan, 0.0, 0.0]], [1.0])
    with pytest.raises(ValueError, match="rows"):
        dep.deposit(np.zeros((3, 3)), np.ones(2))


@pytest.mark.parametrize("faces", [Tanh(0.0, 1.0, 40, 3.0).faces(),
                                   Geometric(-1.0, 30, 1.25, upper=2.0).faces(),
                                   Uniform(0.0, 0.23, 40).faces()])
def test_cell_search_agrees_with_bisection_on_stretched_axes(faces):
    from grainflow.coupling.void_fraction import face_lookup, locate_in_faces
    rng = np.random.default_rng(11)
    x = np.concatenate([rng.uniform(faces[0], faces[-1], 4000), faces[:-1],
                        np.nextafter(faces[1:-1], -np.inf)])
    table = face_lookup(faces)
    found = np.array([locate_in_faces(v, faces, table, False) for v in x])
    expected = np.searchsorted(faces, x, side="right") - 1
    np.testing.assert_array_equal(found[:, 0].astype(int), expected)
    assert np.all((found[:, 1] >= 0.0) & (found[:, 1] <= 1.0))


def test_no_particles_deposit_nothing():
    """A rank that owns no particle deposits zero densities of the right shape (one or
    several values per particle), on the single and the dual grid."""
    from grainflow.coupling.dual_grid import make_void_fraction_mapper

    g = StructuredGrid.uniform((0, 0, 0), (1, 1, 1), (4, 4, 4))
    none = np.zeros((0, 3))
    dep = VertexDeposition(g, (False, False, False))
    assert np.array_equal(dep.deposit(none, np.zeros(0)), np.zeros((4, 4, 4)))
    for kind in ("single", "dual"):
        mapper = make_void_fraction_mapper(kind, g, particle_cell_size=0.5)
        assert np.array_equal(mapper.fluid_fraction(none, np.zeros(0)), np.ones((4, 4, 4)))
        assert mapper.deposit_density(none, np.zeros((0, 5))).shape == (5, 4, 4, 4)
