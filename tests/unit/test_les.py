"""LES subgrid models: strain rate, Smagorinsky, test filter, dynamic Germano-Lilly model."""

import numpy as np
import pytest

from grainflow.fluid.les import (LES_MODELS, DynamicSmagorinsky, NoModel, Smagorinsky,
                                 dynamic_smagorinsky_coefficient, dynamic_smagorinsky_viscosity,
                                 filter_width, germano_terms, make_les_model,
                                 smagorinsky_viscosity, strain_rate_magnitude, test_filter)
from grainflow.numerics.boundaries import BoundaryConditions, fill_halo
from grainflow.numerics.fields import Field
from grainflow.numerics.grids import Geometric, StructuredGrid, Tanh, Uniform
from grainflow.numerics.operators import gradient

NP = (False, False, False)
PER = (True, True, True)


def uniform_grid(n=8):
    return StructuredGrid.uniform((0, 0, 0), (1.0, 1.0, 1.0), (n, n, n))


def stretched_grid(n=8):
    return StructuredGrid.stretched(Tanh(0.0, 1.0, n, 1.5),
                                    Geometric(0.0, n, 1.1, upper=1.0),
                                    Uniform(0.0, 0.5, n))


GRIDS = [uniform_grid, stretched_grid]


def sampled(grid, fn, periodic=NP):
    return Field.from_function(grid, fn, 3, 1, "u", periodic=periodic, include_halo=True)


def random_periodic(grid, seed=0):
    rng = np.random.default_rng(seed)
    f = Field(grid, 3, 1, "u")
    f.set_interior(rng.standard_normal(f.shape))
    fill_halo(f, BoundaryConditions.all_periodic())
    return f


# --------------------------------------------------------------------------- kinematics
@pytest.mark.parametrize("G", [3.0, -2.5])
@pytest.mark.parametrize("make", GRIDS)
def test_pure_shear_strain_magnitude_is_abs_G(make, G):
    grid = make()
    u = sampled(grid, lambda x, y, z: np.stack([G * y, 0 * x, 0 * x]))
    s = strain_rate_magnitude(gradient(u, NP))
    np.testing.assert_allclose(s, abs(G), rtol=1e-12)


def test_strain_magnitude_analytic_tensor():
    g = np.zeros((3, 3, 2))
    g[0, 1] = 4.0
    g[1, 0] = 4.0           # S_12 = 4 -> |S| = sqrt(2 * 2 * 16) = 8
    g[2, 2] = 1.0           # adds 2 * 1
    np.testing.assert_allclose(strain_rate_magnitude(g), np.sqrt(64.0 + 2.0))


@pytest.mark.parametrize("make", GRIDS)
def test_filter_width_is_cube_root_of_volume(make):
    grid = make()
    w = grid.widths
    expected = np.cbrt(w[0][:, None, None] * w[1][None, :, None] * w[2][None, None, :])
    np.testing.assert_allclose(filter_width(grid), expected, rtol=1e-14)


# --------------------------------------------------------------------------- Smagorinsky
@pytest.mark.parametrize("make", GRIDS)
def test_smagorinsky_pure_shear(make):
    grid, G, cs = make(), 2.0, 0.17
    u = sampled(grid, lambda x, y, z: np.stack([G * y, 0 * x, 0 * x]))
    nu = smagorinsky_viscosity(u, grid, NP, coefficient=cs)
    np.testing.assert_allclose(nu, (cs * filter_width(grid)) ** 2 * abs(G), rtol=1e-12)
    assert nu.shape == grid.shape


@pytest.mark.parametrize("make", GRIDS)
@pytest.mark.parametrize("kind", ["rotation", "uniform"])
def test_no_strain_gives_zero_viscosity(make, kind):
    grid, om = make(), 1.7
    if kind == "rotation":   # solid-body rotation about z: u = omega x r
        fn = lambda x, y, z: np.stack([-om * (y - 0.5), om * (x - 0.5), 0 * x])  # noqa: E731
    else:
        fn = lambda x, y, z: np.stack([1.0 + 0 * x, -2.0 + 0 * x, 0.5 + 0 * x])  # noqa: E731
    u = sampled(grid, fn)
    scale = om * 1.0
    assert np.max(np.abs(smagorinsky_viscosity(u, grid, NP))) <= 1e-13 * scale
    assert np.max(np.abs(dynamic_smagorinsky_viscosity(u, grid, NP))) <= 1e-13 * scale


# --------------------------------------------------------------------------- test filter
@pytest.mark.parametrize("make", GRIDS)
def test_filter_preserves_constants_and_linears_extended(make):
    grid = make()
    fn = lambda x, y, z: np.stack([3.0 + 0 * x, 1 + 2 * x - 3 * y + 0.5 * z,  # noqa: E731
                                   x + y + z])
    f = sampled(grid, fn)
    exact = Field.from_function(grid, fn, 3, 1).interior
    np.testing.assert_allclose(test_filter(f, NP), exact, rtol=0, atol=1e-13)


def test_filter_preserves_constants_periodic_and_conserves_mean():
    grid = stretched_grid()
    f = Field(grid, 1, 1)
    f.set_interior(4.25)
    fill_halo(f, BoundaryConditions.all_periodic())
    np.testing.assert_allclose(test_filter(f, PER), 4.25, rtol=1e-14)
    # uniform periodic: (1/4, 1/2, 1/4) weights, so the plain mean is conserved
    g = random_periodic(uniform_grid())
    np.testing.assert_allclose(test_filter(g, PER).mean(axis=(1, 2, 3)),
                               g.interior.mean(axis=(1, 2, 3)), atol=1e-14)


def test_filter_weights_uniform_periodic():
    grid = StructuredGrid.uniform((0, 0, 0), (1, 1, 1), (6, 4, 4))
    f = Field(grid, 1, 1)
    f.interior[0, 2, :, :] = 1.0        # a plane x = x_2
    fill_halo(f, BoundaryConditions.all_periodic())
    out = test_filter(f, PER)[0, :, 0, 0]
    np.testing.assert_allclose(out, [0, 0.25, 0.5, 0.25, 0, 0], atol=1e-15)


@pytest.mark.parametrize("make", GRIDS)
def test_filter_second_moment(make):
    """<y^2> - y^2 = h- h+ / 2 (the filter is linear-exact, not quadratic-exact)."""
    grid = make()
    f = Field.from_function(grid, lambda x, y, z: y ** 2, 1, 1, include_halo=True)
    ye = grid.extended_centers(1, 1, False)
    hm, hp = np.diff(ye)[:-1], np.diff(ye)[1:]
    expected = (grid.centers[1] ** 2 + 0.5 * hm * hp)[None, None, :, None]
    np.testing.assert_allclose(test_filter(f, NP), np.broadcast_to(expected, f.shape),
                               rtol=1e-12)


# --------------------------------------------------------------------------- dynamic model
@pytest.mark.parametrize("make", GRIDS)
def test_dynamic_coefficient_random_field_in_clip_range(make):
    grid = make()
    u = random_periodic(grid, seed=3)
    c = dynamic_smagorinsky_coefficient(u, grid, PER)
    assert c.shape == grid.shape and np.all(np.isfinite(c))
    assert c.min() >= 0.0 and c.max() <= 0.04
    raw = dynamic_smagorinsky_coefficient(u, grid, PER, clip=None)
    assert raw.min() < 0.0 or raw.max() > 0.04          # the clip is actually active
    np.testing.assert_array_equal(c, np.clip(raw, 0.0, 0.04))
    nu = dynamic_smagorinsky_viscosity(u, grid, PER)
    assert nu.min() >= 0.0


@pytest.mark.parametrize("make", GRIDS)
def test_dynamic_pure_shear_coefficient_zero(make):
    """Linear field: L is diagonal (L_11 = G^2 h- h+/2 != 0) and M is 12/21 only, so
    L:M = 0 and C = 0 (it is NOT that L vanishes)."""
    grid, G = make(), 2.0
    u = sampled(grid, lambda x, y, z: np.stack([G * y, 0 * x, 0 * x]))
    lij, mij = germano_terms(u, grid, NP)
    ye = grid.extended_centers(1, 1, False)
    hm, hp = np.diff(ye)[:-1], np.diff(ye)[1:]
    np.testing.assert_allclose(lij[0, 0], np.broadcast_to(
        (G ** 2 * 0.5 * hm * hp)[None, :, None], grid.shape), rtol=1e-10)
    off = np.ones((3, 3), bool)
    off[0, 0] = False
    assert np.max(np.abs(lij[off])) <= 1e-12 * G ** 2
    assert np.max(np.abs(mij[[0, 1, 2], [0, 1, 2]])) <= 1e-12 * np.max(np.abs(mij))
    assert np.max(np.abs(mij[0, 1])) > 0.0
    c = dynamic_smagorinsky_coefficient(u, grid, NP, clip=None)
    assert np.max(np.abs(c)) <= 1e-10
    assert np.max(dynamic_smagorinsky_viscosity(u, grid, NP)) <= 1e-10 * G


def test_dynamic_axis_permutation_invariance():
    n = 8
    grid = StructuredGrid.uniform((0, 0, 0), (1, 1, 1), (n, n, n))
    u = random_periodic(grid, seed=11)
    c0 = dynamic_smagorinsky_coefficient(u, grid, PER, clip=None)
    nu0 = dynamic_smagorinsky_viscosity(u, grid, PER)
    for perm in [(1, 2, 0), (2, 0, 1), (1, 0, 2)]:
        v = Field(grid, 3, 1, "v")
        # v_a(x_perm) : component a of the new field is component perm[a] of the old one
        v.data[...] = np.transpose(u.data[list(perm)], (0,) + tuple(p + 1 for p in perm))
        c1 = dynamic_smagorinsky_coefficient(v, grid, PER, clip=None)
        nu1 = dynamic_smagorinsky_viscosity(v, grid, PER)
        np.testing.assert_allclose(c1, np.transpose(c0, perm), rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(nu1, np.transpose(nu0, perm), rtol=1e-9, atol=1e-14)


def test_dynamic_homogeneous_average():
    grid = uniform_grid()
    u = random_periodic(grid, seed=5)
    c = dynamic_smagorinsky_coefficient(u, grid, PER, clip=None, average_axes=(0, 2))
    np.testing.assert_allclose(c, c[:1, :, :1] * np.ones_like(c), rtol=1e-12)
    assert np.ptp(c[0, :, 0]) > 0.0


# --------------------------------------------------------------------------- registry
def test_registry_models():
    assert LES_MODELS.names() == ["none", "smagorinsky", "vreman", "dynamic-smagorinsky"]
    grid = stretched_grid()
    u = sampled(grid, lambda x, y, z: np.stack([2 * y, 0 * x, 0 * x]))
    assert isinstance(make_les_model("none"), NoModel)
    np.testing.assert_array_equal(make_les_model("none").viscosity(u, grid, NP), 0.0)
    m = make_les_model("smagorinsky", coefficient=0.2)
    assert isinstance(m, Smagorinsky)
    np.testing.assert_allclose(m.viscosity(u, grid, NP), smagorinsky_viscosity(u, grid, NP, 0.2))
    assert isinstance(make_les_model("dynamic-smagorinsky"), DynamicSmagorinsky)
    with pytest.raises(KeyError, match="did you mean"):
        make_les_model("smagorinski")


# --------------------------------------------------------------------------- Numba kernels
def mixed_grid_field(shape, halo, seed):
    """Random velocity (halo included) on a grid stretched on all three axes."""
    nx, ny, nz = shape
    grid = StructuredGrid.stretched(Tanh(0.0, 1.0, nx, 1.5), Geometric(0.0, ny, 1.1, upper=1.0),
                                    Geometric(0.0, nz, 0.9, upper=0.5))
    u = Field(grid, 3, halo, "u")
    u.data[...] = np.random.default_rng(seed).standard_normal(u.data.shape)
    return grid, u


def assert_close_rel(a, b, rtol=1e-12):
    assert a.shape == b.shape
    np.testing.assert_allclose(a, b, rtol=rtol, atol=rtol * np.max(np.abs(b)))


# serial builds (< 8192 cells) and parallel builds (>= 8192 cells); x, z periodic / y walls
# and the other mixes; halo 2 reads only the first ghost layer
NUMBA_CASES = [((7, 9, 6), (True, False, True), 1), ((7, 9, 6), (False, True, False), 2),
               ((24, 20, 18), (True, False, True), 1), ((24, 20, 18), (False, False, True), 1)]


@pytest.mark.parametrize("shape, periodic, halo", NUMBA_CASES)
def test_numba_smagorinsky_equals_numpy(shape, periodic, halo):
    grid, u = mixed_grid_field(shape, halo, seed=21)
    a = smagorinsky_viscosity(u, grid, periodic, 0.13, backend="numba")
    b = smagorinsky_viscosity(u, grid, periodic, 0.13, backend="numpy")
    assert_close_rel(a, b)


@pytest.mark.parametrize("average_axes", [None, (0, 2), 1])
@pytest.mark.parametrize("shape, periodic, halo", NUMBA_CASES)
def test_numba_dynamic_equals_numpy(shape, periodic, halo, average_axes):
    grid, u = mixed_grid_field(shape, halo, seed=22)
    for clip in [None, (0.0, 0.04)]:
        kw = dict(clip=clip, average_axes=average_axes)
        assert_close_rel(dynamic_smagorinsky_coefficient(u, grid, periodic, backend="numba", **kw),
                         dynamic_smagorinsky_coefficient(u, grid, periodic, backend="numpy", **kw))
        assert_close_rel(dynamic_smagorinsky_viscosity(u, grid, periodic, backend="numba", **kw),
                         dynamic_smagorinsky_viscosity(u, grid, periodic, backend="numpy", **kw))
    # non-default test-filter ratio
    assert_close_rel(dynamic_smagorinsky_viscosity(u, grid, periodic, test_filter_ratio=1.7,
                                                   average_axes=average_axes, backend="numba"),
                     dynamic_smagorinsky_viscosity(u, grid, periodic, test_filter_ratio=1.7,
                                                   average_axes=average_axes, backend="numpy"))


def test_numba_models_and_repeated_calls():
    grid, u = mixed_grid_field((24, 20, 18), 1, seed=23)
    per = (True, False, True)
    for cls, kw in [(Smagorinsky, {"coefficient": 0.15}),
                    (DynamicSmagorinsky, {"average_axes": (0, 2)}), (DynamicSmagorinsky, {})]:
        fast, ref = cls(**kw), cls(backend="numpy", **kw)
        first = fast.viscosity(u, grid, per)
        assert_close_rel(first, ref.viscosity(u, grid, per))
        # the reused scratch arrays do not leak into returned results
        u2 = Field(grid, 3, 1, "u2", 0.5 * u.data)
        second = fast.viscosity(u2, grid, per)
        assert_close_rel(first, fast.viscosity(u, grid, per), rtol=0.0)
        assert_close_rel(second, ref.viscosity(u2, grid, per))
    with pytest.raises(ValueError, match="backend"):
        Smagorinsky(backend="fortran")
    with pytest.raises(ValueError, match="clip"):
        dynamic_smagorinsky_coefficient(u, grid, per, clip=(0.1, 0.0))


# ----------------------------------------------------------------- filter axes, van Driest
def test_filter_axes_leave_the_other_axis_unfiltered():
    grid = stretched_grid()
    field = sampled(grid, lambda x, y, z: np.stack([np.sin(7 * y), y ** 3, np.cos(5 * y)]))
    # a field of y alone is unchanged by a filter in x and z (exactly), not by the 3-D one
    np.testing.assert_allclose(test_filter(field, NP, (0, 2)), field.interior, rtol=0,
                               atol=1e-14)
    assert np.max(np.abs(test_filter(field, NP) - field.interior)) > 1e-3


def test_effective_ratio_of_a_two_axis_test_filter():
    from grainflow.fluid.les import effective_ratio
    assert effective_ratio(2, (0, 1, 2)) == 2.0
    assert effective_ratio(2, (0, 2)) == pytest.approx(4.0 ** (1.0 / 3.0), rel=1e-15)
    with pytest.raises(ValueError, match="filter_axes"):
        effective_ratio(2, ())


@pytest.mark.parametrize("filter_axes", [(0, 2), (1,)])
@pytest.mark.parametrize("shape, periodic, halo", NUMBA_CASES)
def test_numba_dynamic_with_filter_axes_equals_numpy(shape, periodic, halo, filter_axes):
    grid, u = mixed_grid_field(shape, halo, seed=23)
    kw = dict(average_axes=(0, 2), filter_axes=filter_axes)
    assert_close_rel(dynamic_smagorinsky_viscosity(u, grid, periodic, backend="numba", **kw),
                     dynamic_smagorinsky_viscosity(u, grid, periodic, backend="numpy", **kw))


def test_van_driest_damping_of_a_linear_wall_profile():
    # u = G y between walls at y = 0 and 1 (lower wall only moving fluid: u_1 / y_1 = G
    # exactly), so u_tau = sqrt(nu G) and D = 1 - exp(-y u_tau / (nu A+)) with y the distance
    # to the nearer wall (the upper wall's u_1 / y_1 is G (1 - dy/2) / (dy/2))
    from grainflow.fluid.les import van_driest_damping
    grid = StructuredGrid.stretched(Uniform(0.0, 1.0, 4), Tanh(0.0, 1.0, 16, 1.5),
                                    Uniform(0.0, 1.0, 4))
    nu, g = 1e-3, 2.0
    field = sampled(grid, lambda x, y, z: np.stack([g * y, 0 * y, 0 * y]))
    d = van_driest_damping(field, grid, [(1, 0)], nu, 26.0)
    y = grid.centers[1]
    expected = 1.0 - np.exp(-y * np.sqrt(nu * g) / nu / 26.0)
    np.testing.assert_allclose(d[0, :, 0], expected, rtol=1e-12)
    model = Smagorinsky(0.1, van_driest_a_plus=26.0)
    model.bind_walls([(1, 0)], nu)
    damped = model.viscosity(field, grid, NP)
    undamped = Smagorinsky(0.1).viscosity(field, grid, NP)
    np.testing.assert_allclose(damped, undamped * d ** 2, rtol=1e-12)
    with pytest.raises(ValueError, match="van_driest_a_plus"):
        Smagorinsky(0.1, van_driest_a_plus=0.0)


def test_vreman_vanishes_in_pure_shear_and_matches_a_two_gradient_field():
    from grainflow.fluid.les import vreman_viscosity
    grid = stretched_grid()
    shear = sampled(grid, lambda x, y, z: np.stack([2.0 * y, 0 * y, 0 * y]))
    np.testing.assert_array_equal(vreman_viscosity(shear, grid, NP, 0.1), 0.0)
    # u = (G y, 0, H x): a_10 = G, a_02 = H, B_beta = dx^2 dy^2 G^2 H^2, a:a = G^2 + H^2,
    # nu_t = 2.5 C_s^2 dx dy G H / sqrt(G^2 + H^2) (linear fields: the gradient is exact)
    g, h = 2.0, 3.0
    field = sampled(grid, lambda x, y, z: np.stack([g * y, 0 * y, h * x]))
    dx = np.asarray(grid.widths[0])[:, None, None]
    dy = np.asarray(grid.widths[1])[None, :, None]
    expected = np.broadcast_to(2.5 * 0.1 ** 2 * dx * dy * g * h / np.hypot(g, h), grid.shape)
    np.testing.assert_allclose(vreman_viscosity(field, grid, NP, 0.1), expected, rtol=1e-12)
    assert isinstance(make_les_model("vreman", coefficient=0.2), LES_MODELS.get("vreman"))


def test_case_files_reach_every_registered_model_and_its_options():
    from grainflow.cases import load_case
    from grainflow.cases.coupled_builder import build_flow
    from grainflow.cases.coupled_config import LES_NAMES

    assert sorted(LES_NAMES) == sorted(LES_MODELS.names())
    config = load_case("fluidized-column", ["fluid.les=smagorinsky",
                                            "fluid.smagorinsky_constant=0.12",
                                            "fluid.van_driest_a_plus=26",
                                            "fluid.interpolation=linear"])
    flow = build_flow(config)
    assert isinstance(flow.les, Smagorinsky)
    assert (flow.les.coefficient, flow.les.a_plus) == (0.12, 26.0)
    assert flow.interpolation == "linear" and flow.projection.interpolation == "linear"
    vreman = build_flow(load_case("fluidized-column", ["fluid.les=vreman"]))
    assert vreman.les.coefficient == 0.1 and vreman.interpolation == "mean"
