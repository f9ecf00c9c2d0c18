"""Single/dual-grid mappers (coupling/dual_grid.py, models.md 3.4) and the coupling guidance
(coupling/guidance.py). The coupling modes are tested through the coupled model
(tests/verification/test_cfd_dem.py) and its force kernel (tests/unit/test_fluid_force_kernel.py)."""


import numpy as np
import pytest

from grainflow.coupling import check_coupling, format_advice, make_void_fraction_mapper
from grainflow.coupling.dual_grid import overlap_matrix, particle_grid_for
from grainflow.coupling.void_fraction import sphere_volumes
from grainflow.numerics.fields import Field
from grainflow.numerics.grids import Geometric, StructuredGrid, Uniform, WallRefined

D = 1e-3


def fluid_grid():
    return StructuredGrid.stretched(Uniform(0.0, 0.024, 12),
                                    WallRefined(0.0, 0.03, 14, 1e-3, 4),
                                    Geometric(0.0, 5, 1.2, upper=0.012))


def cloud(grid, n, seed):
    rng = np.random.default_rng(seed)
    positions = rng.uniform(grid.lower - 0.5 * D, grid.upper + 0.5 * D, (n, 3))
    return positions, np.full(n, 0.5 * D), rng.normal(size=(n, 3))


@pytest.mark.parametrize("periodic", [(False, False, False), (True, False, True)])
@pytest.mark.parametrize("kind", ["single", "dual"])
def test_volume_and_force_totals_conserved_on_the_fluid_grid(kind, periodic):
    grid = fluid_grid()
    positions, radii, forces = cloud(grid, 2000, 1)
    mapper = make_void_fraction_mapper(kind, grid, periodic, particle_cell_size=3 * D)
    eps = mapper.fluid_fraction(positions, radii)
    assert eps.shape == grid.shape
    assert float(np.sum((1 - eps) * grid.cell_volumes)) == pytest.approx(
        sphere_volumes(radii).sum(), rel=1e-12)
    density = mapper.deposit_force(positions, forces)
    np.testing.assert_allclose(np.einsum("qijk,ijk->q", density, grid.cell_volumes),
                               forces.sum(axis=0), atol=1e-12 * np.abs(forces).sum())
    eps2, density2 = mapper.deposit(positions, radii, forces)
    np.testing.assert_allclose(eps2, eps, atol=1e-14)
    np.testing.assert_allclose(density2, density, rtol=1e-12, atol=1e-9)


def test_particle_grid_size_and_overlap_weights():
    grid = fluid_grid()
    pg = particle_grid_for(grid, 3 * D)
    assert pg.shape == (8, 10, 4)
    assert np.all(np.abs(np.concatenate(pg.widths) / (3 * D) - 1) < 0.26)
    o = overlap_matrix(grid.y_faces, pg.y_faces)
    # each fluid cell is covered exactly once, each particle cell exactly once
    np.testing.assert_allclose(o.sum(axis=1), grid.widths[1], rtol=1e-13)
    np.testing.assert_allclose(o.sum(axis=0), pg.widths[1], rtol=1e-13)


def test_dual_grid_maps_a_uniform_suspension_to_a_uniform_fluid_field():
    grid = fluid_grid()
    mapper = make_void_fraction_mapper("dual", grid, (True, True, True), 3 * D)
    phi = np.full(mapper.particle_grid.shape, 0.37)
    np.testing.assert_allclose(mapper.to_fluid_grid(phi), 0.37, rtol=1e-13)


def test_dual_grid_with_particle_grid_equal_to_fluid_grid_is_the_single_grid_method():
    grid = StructuredGrid.uniform((0, 0, 0), (0.03, 0.03, 0.012), (10, 10, 4))
    positions, radii, forces = cloud(grid, 800, 2)
    single = make_void_fraction_mapper("single", grid, (True, False, False))
    dual = make_void_fraction_mapper("dual", grid, (True, False, False), particle_cell_size=3e-3)
    assert dual.particle_grid.shape == grid.shape
    np.testing.assert_allclose(dual.fluid_fraction(positions, radii),
                               single.fluid_fraction(positions, radii), atol=1e-13)
    np.testing.assert_allclose(dual.deposit_force(positions, forces),
                               single.deposit_force(positions, forces), rtol=1e-12, atol=1e-9)


def test_dual_grid_is_smoother_than_single_grid_on_fine_cells():
    """The point of the dual grid: with fluid cells of ~1 d the single-grid eps_f scatters
    strongly; the 3 d particle grid brings the scatter down (random packing, eps ~ 0.6)."""
    grid = StructuredGrid.uniform((0, 0, 0), (0.024, 0.024, 0.024), (24, 24, 24))
    n = int(0.4 * 0.024 ** 3 / sphere_volumes(0.5 * D))
    positions = np.random.default_rng(3).uniform(0.0, 0.024, (n, 3))
    radii = np.full(n, 0.5 * D)
    spread = {}
    for kind in ("single", "dual"):
        m = make_void_fraction_mapper(kind, grid, (True, True, True), particle_cell_size=3 * D)
        spread[kind] = float(np.std(m.fluid_fraction(positions, radii)))
    assert spread["dual"] < 0.5 * spread["single"]


def linear3(x, y, z):
    return np.stack([1 + 3 * x - y, 2 * z + 0.5, -x + y + z])


def test_single_grid_interpolation_of_a_linear_field_is_exact():
    grid = fluid_grid()
    field = Field.from_function(grid, linear3, components=3)
    mapper = make_void_fraction_mapper("single", grid)
    positions = np.random.default_rng(4).uniform(grid.lower, grid.upper, (300, 3))
    np.testing.assert_allclose(mapper.interpolate(field.interior, positions),
                               linear3(*positions.T).T, atol=1e-12)


def test_dual_grid_interpolation_exact_when_nested_second_order_otherwise():
    """Restriction averages the fluid cell values over each particle cell: exact for a linear
    field when the particle cells are unions of fluid cells; otherwise the piecewise-constant
    cell values are split at the particle-cell faces, an error below |grad| h_fluid / 2."""
    positions = np.random.default_rng(4).uniform(0.0, 1.0, (300, 3)) * np.array(
        [0.024, 0.03, 0.012])
    nested = StructuredGrid.uniform((0, 0, 0), (0.024, 0.03, 0.012), (12, 15, 6))
    mapper = make_void_fraction_mapper("dual", nested, particle_cell_size=(6e-3, 6e-3, 4e-3))
    assert mapper.particle_grid.shape == (4, 5, 3)
    field = Field.from_function(nested, linear3, components=3)
    np.testing.assert_allclose(mapper.interpolate(field.interior, positions),
                               linear3(*positions.T).T, atol=1e-12)
    grid = fluid_grid()
    mapper = make_void_fraction_mapper("dual", grid, particle_cell_size=3 * D)
    field = Field.from_function(grid, linear3, components=3)
    error = np.abs(mapper.interpolate(field.interior, positions) - linear3(*positions.T).T)
    h = max(w.max() for w in grid.widths)
    assert 0.0 < error.max() < 0.5 * 3.0 * h


def test_restriction_conserves_the_fluid_integral():
    grid = fluid_grid()
    mapper = make_void_fraction_mapper("dual", grid, particle_cell_size=3 * D)
    u = np.random.default_rng(5).normal(size=grid.shape)
    coarse = mapper.to_particle_grid(u)
    assert float(np.sum(coarse * mapper.particle_grid.cell_volumes)) == pytest.approx(
        float(np.sum(u * grid.cell_volumes)), rel=1e-12)


def test_mapper_factory_errors():
    grid = fluid_grid()
    with pytest.raises(KeyError, match="did you mean 'dual'"):
        make_void_fraction_mapper("duall", grid)
    with pytest.raises(ValueError, match="particle_cell_size"):
        make_void_fraction_mapper("dual", grid)


# ------------------------------------------------------------------ guidance


def test_guidance_flags_what_users_get_wrong_and_passes_good_setups():
    grid = StructuredGrid.uniform((0, 0, 0), (0.23, 1.22, 0.076), (40, 100, 6))  # SSCP-I
    d = 3.256e-3
    tc = 3.55e-4
    good = check_coupling(grid, d, "single", particle_time_step=2e-5, collision_time=tc,
                          fluid_time_step=2e-5)
    assert good == [] and format_advice(good) == "coupling parameters OK"
    fine = StructuredGrid.uniform((0, 0, 0), (0.23, 1.22, 0.076), (160, 400, 24))
    bad = check_coupling(fine, d, "single", particle_time_step=1e-4, collision_time=tc,
                         fluid_time_step=2.5e-4)
    text = format_advice(bad)
    assert {a.quantity for a in bad} == {"smallest fluid cell / particle diameter",
                                         "particle time step / collision time",
                                         "sub-steps fluid dt / particle dt"}
    assert "coupling.mapper = 'dual'" in text and "use 3 sub-steps" in text
    dual = check_coupling(grid, d, "dual", particle_cell_size=1.0 * d)
    assert {a.quantity for a in dual} == {"particle-grid cell / particle diameter",
                                          "particle-grid cell / smallest fluid cell"}
    # parcels (l = 2, d_RP = 2 d): the particle grid is judged against the original d, the
    # dissertation's choice (3 d, section 4.5), so 3 d passes and 3 d_RP = 6 d is flagged
    assert check_coupling(fine, 2 * d, "dual", particle_cell_size=3 * d, parcel_factor=2) == []
    (wide,) = check_coupling(fine, 2 * d, "dual", particle_cell_size=6 * d + 1e-9,
                             parcel_factor=2)
    assert wide.quantity.startswith("particle-grid cell / original particle diameter")
    assert f"{3 * d:.4g} m (3 d)" in wide.message
    # a stretched channel grid (0.2 mm at the bed, 2 mm at the top): a 1.5 mm particle grid
    # is coarser than the cells where the particles are, so the dual grid is not flagged
    channel = StructuredGrid.stretched(Uniform(0.0, 0.12, 120),
                                       WallRefined(0.0, 0.04, 65, 2e-4, 20),
                                       Uniform(0.0, 0.06, 60))
    assert max(channel.widths[1]) > 1.5e-3
    assert check_coupling(channel, 1e-3, "dual", particle_cell_size=1.5e-3,
                          parcel_factor=2) == []
    # explicit drag relaxation: 100 um glass in water at dt = 1e-4 s is too stiff
    stiff = check_coupling(StructuredGrid.uniform((0, 0, 0), (0.01,) * 3, (20, 20, 20)),
                           1e-4, particle_time_step=1e-4, particle_density=2500.0,
                           fluid_density=1000.0, dynamic_viscosity=1e-3)
    assert [a.quantity for a in stiff] == ["particle time step / drag relaxation time"]


def test_threaded_transfer_equals_the_serial_one():
    """The dual grid's tensor map gives the same prolongation and restriction threaded
    (``runs_parallel("grid-map", ...)``) as serial, bit for bit (each
    output is one independent sum)."""
    from grainflow.coupling import dual_grid

    grid = fluid_grid()
    mapper = make_void_fraction_mapper("dual", grid, (True, False, True), 3 * D)
    rng = np.random.default_rng(4)
    fine = rng.normal(size=(4,) + tuple(grid.shape))
    coarse = rng.normal(size=(4,) + tuple(mapper.particle_grid.shape))
    for sparse, values in ((mapper.restriction, fine), (mapper.prolongation, coarse)):
        serial = dual_grid._apply_axes(sparse, values, parallel=False)
        threaded = dual_grid._apply_axes(sparse, values, parallel=True)
        assert np.array_equal(serial, threaded)
        assert np.array_equal(dual_grid._apply_axes(sparse, values), serial)
