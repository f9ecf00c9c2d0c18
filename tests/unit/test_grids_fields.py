"""Grids, halo filling and finite-volume operators on stretched collocated grids."""

import numpy as np
import pytest

from grainflow.numerics.boundaries import (BoundaryConditions, BoundaryError, Dirichlet,
                                           FreeSlip, Neumann, Periodic, fill_halo)
from grainflow.numerics.fields import Field
from grainflow.numerics.grids import (Geometric, GridError, Nodes, StructuredGrid, Tanh, Uniform,
                                      WallRefined, cell_plane_mean)
from grainflow.numerics.operators import (divergence, face_flux, face_gradient,
                                          face_interpolate, gradient, laplacian)

L = (1.0, 1.0, 0.5)


def stretched_grid(n):
    """Smoothly stretched grid family (same mapping at every n) on [0, L]."""
    return StructuredGrid.stretched(
        Tanh(0.0, L[0], n, 1.5),
        Geometric(0.0, n, 1.06 ** (16 / n), upper=L[1]),
        Tanh(0.0, L[2], n, 1.2, side="lower"))


def slope(ns, errors):
    return -np.polyfit(np.log(ns), np.log(errors), 1)[0]


# --------------------------------------------------------------------------- grids


def test_volumes_areas_and_spacing():
    grids = [StructuredGrid.uniform((0, -1, 2), (1, 1, 3), (4, 5, 6)), stretched_grid(8),
             StructuredGrid.stretched(WallRefined(0.0, 0.06, 40, 2e-4, 20), Uniform(0, 1, 3),
                                      Nodes([0.0, 0.1, 0.15, 0.4]))]
    for g in grids:
        assert g.cell_volumes.shape == g.shape
        assert np.isclose(g.cell_volumes.sum(), g.total_volume, rtol=1e-13)
        assert np.isclose(g.total_volume, np.prod(g.upper - g.lower))
        for a in range(3):
            assert np.allclose(g.center_spacing[a], np.diff(g.centers[a]))
            area = g.face_area(a)
            assert area.shape[a] == g.shape[a] + 1
            other = np.prod([g.lengths[b] for b in range(3) if b != a])
            assert np.isclose(area.take(0, axis=a).sum(), other, rtol=1e-13)
            assert np.allclose(g.widths[a], np.diff(g.faces[a]))
    assert grids[0].shape == (4, 5, 6)


def test_stretching_laws_reproduce_first_width_and_ratio():
    f = Geometric(0.0, 10, 1.1, first_width=1e-3).faces()
    w = np.diff(f)
    assert np.isclose(w[0], 1e-3, rtol=1e-14) and np.allclose(w[1:] / w[:-1], 1.1)
    assert np.isclose(f[-1], 1e-3 * (1.1 ** 10 - 1) / 0.1)
    f = Geometric(1.0, 12, 1.05, upper=3.0).faces()
    w = np.diff(f)
    assert f[-1] == 3.0 and np.allclose(w[1:] / w[:-1], 1.05)
    assert np.isclose(w[0], 2.0 * 0.05 / (1.05 ** 12 - 1))
    law = WallRefined(0.0, 0.06, 65, 2e-4, 20)
    w = np.diff(law.faces())
    r = law.growth_ratio()
    assert np.allclose(w[:20], 2e-4) and np.allclose(w[20:] / w[19:-1], r, rtol=1e-12)
    assert 1.0 < r < 1.3 and np.isclose(w.sum(), 0.06, rtol=1e-14)
    wu = np.diff(WallRefined(0.0, 0.06, 65, 2e-4, 20, wall="upper").faces())
    assert np.allclose(wu, w[::-1])
    wt = np.diff(Tanh(0.0, 1.0, 16, 2.0).faces())
    assert np.allclose(wt, wt[::-1]) and wt[0] == wt.min() and wt[0] < 0.5 / 16
    for side, first in (("both", 0), ("lower", 0), ("upper", -1)):
        law = Tanh.with_first_width(0.2, 0.5, 24, 1e-3, side)
        w = np.diff(law.faces())
        assert w[first] == pytest.approx(1e-3, rel=1e-10) and w.min() > (1 - 1e-12) * w[first]
        assert 0.0 < law.beta <= 10.0 and np.isclose(w.sum(), 0.3, rtol=1e-14)
    with pytest.raises(GridError, match=r"first_width = 0.02 m: allowed .*< L / cells = 0.0125 m"):
        Tanh.with_first_width(0.0, 0.3, 24, 0.02)


@pytest.mark.parametrize("build, match", [
    (lambda: StructuredGrid([0, 1, 0.5, 2], [0, 1], [0, 1]), r"x_faces\[2\].*increase strictly"),
    (lambda: StructuredGrid([0, 1], [0, np.nan], [0, 1]), r"y_faces\[1\].*finite"),
    (lambda: StructuredGrid([0], [0, 1], [0, 1]), "at least 2 faces"),
    (lambda: StructuredGrid.uniform((0, 0, 0), (1, 1, 1), (4, 0, 4)), r"y.cells = 0"),
    (lambda: StructuredGrid.uniform((0, 0, 0), (1, -1, 1), (4, 4, 4)), r"y.upper = -1"),
    (lambda: Geometric(0, 8, 1.5, first_width=1e-3).faces("y"), r"y.ratio = 1.5 .*<= 1.3"),
    (lambda: Geometric(0, 8, 1.1).faces("y"), "exactly one of first_width"),
    (lambda: Geometric(0, 8, 1.1, first_width=-1.0).faces("y"), r"first_width = -1.0 m"),
    (lambda: Tanh(0, 1, 8, 0.0).faces("z"), r"z.beta = 0.0 .*0 < beta"),
    (lambda: WallRefined(0, 0.06, 30, 1e-2, 20).faces("y"), r"y.first_width = 0.01 m"),
    (lambda: WallRefined(0, 0.06, 22, 2e-4, 20).faces("y"), "maximum growth ratio"),
    (lambda: WallRefined(0, 0.06, 400, 2e-4, 20).faces("y"), "growth ratio would be < 1"),
])
def test_bad_grids_raise_clear_errors(build, match):
    with pytest.raises(GridError, match=match):
        build()


def test_ghost_geometry_mirrored_or_wrapped():
    g = stretched_grid(8)
    xe = g.extended_centers(0, 2)
    c, f = g.centers[0], g.faces[0]
    assert np.allclose(xe[:2], [2 * f[0] - c[1], 2 * f[0] - c[0]])
    assert np.allclose(xe[-2:], [2 * f[-1] - c[-1], 2 * f[-1] - c[-2]])
    xp = g.extended_centers(0, 2, periodic=True)
    assert np.allclose(xp[:2], c[-2:] - L[0]) and np.allclose(xp[-2:], c[:2] + L[0])
    assert np.allclose(np.diff(xe), 0.5 * (g.extended_widths(0, 2)[1:]
                                           + g.extended_widths(0, 2)[:-1]))


def test_cell_plane_mean_weights_by_face_area_and_picks_the_containing_layer():
    g = stretched_grid(8)
    rng = np.random.default_rng(3)
    values = rng.standard_normal(g.shape)
    for axis in range(3):
        others = [b for b in range(3) if b != axis]
        area = np.multiply.outer(g.widths[others[0]], g.widths[others[1]])
        f = g.faces[axis]

        def layer_mean(j):
            return np.sum(np.take(values, j, axis=axis) * area) / np.sum(area)

        # inside a layer, on an inner face (the layer below), and clamped at the ends
        assert cell_plane_mean(values, g, axis, 0.5 * (f[2] + f[3])) == \
            pytest.approx(layer_mean(2), rel=1e-14)
        assert cell_plane_mean(values, g, axis, f[3]) == pytest.approx(layer_mean(2), rel=1e-14)
        assert cell_plane_mean(values, g, axis, f[0] - 1.0) == \
            pytest.approx(layer_mean(0), rel=1e-14)
        assert cell_plane_mean(values, g, axis, f[0]) == pytest.approx(layer_mean(0), rel=1e-14)
        assert cell_plane_mean(values, g, axis, f[-1] + 1.0) == \
            pytest.approx(layer_mean(g.shape[axis] - 1), rel=1e-14)
    # a field linear in the plane's coordinates: the area-weighted mean is its value at the
    # plane's area centroid, whatever the stretching
    x, y, z = np.meshgrid(*g.centers, indexing="ij")
    assert cell_plane_mean(2.0 * x + 3.0 * z, g, 1, 0.3) == \
        pytest.approx(2.0 * 0.5 * L[0] + 3.0 * 0.5 * L[2], rel=1e-12)


# --------------------------------------------------------------------------- halos


def test_field_layout():
    g = StructuredGrid.uniform((0, 0, 0), (1, 1, 1), (3, 4, 5))
    u = Field(g, 3, halo=2)
    assert u.data.shape == (3, 7, 8, 9) and u.data.flags.c_contiguous
    u.interior[1, 0, 0, 0] = 7.0
    assert u.data[1, 2, 2, 2] == 7.0
    with pytest.raises(GridError, match="halo = 4 cells"):
        Field(g, 1, halo=4)


def test_periodic_copy_exact():
    g = stretched_grid(6)
    f = Field(g, 2, halo=2)
    f.interior[...] = np.random.default_rng(0).random(f.shape)
    fill_halo(f, BoundaryConditions.all_periodic())
    d, h, n = f.data, 2, 6
    assert np.array_equal(d[:, :h, h:-h, h:-h], d[:, n:n + h, h:-h, h:-h])
    assert np.array_equal(d[:, -h:, h:-h, h:-h], d[:, h:2 * h, h:-h, h:-h])
    assert np.array_equal(d[:, h:-h, h:-h, :h], d[:, h:-h, h:-h, n:n + h])
    # corners are the doubly wrapped cells
    assert np.array_equal(d[:, 0, 0, 0], d[:, n, n, n])
    with pytest.raises(BoundaryError, match="pairs"):
        BoundaryConditions.from_axes((Periodic(), Dirichlet()), Periodic(), Periodic())


def _linear(x, y, z):
    return 1.0 + 2.0 * x - 3.0 * y + 0.5 * z


def _face_data(grid, fun, dfun=None):
    """Exact face values (or outward-normal derivatives) of ``fun`` on the six faces."""
    out = {}
    c = grid.centers
    for a, name in enumerate("xyz"):
        others = [b for b in range(3) if b != a]
        for s, side in enumerate(("lower", "upper")):
            coords = [None] * 3
            coords[a] = np.array([grid.faces[a][0 if s == 0 else -1]])
            for b in others:
                coords[b] = c[b]
            x, y, z = np.meshgrid(*coords, indexing="ij")
            if dfun is None:
                v = fun(x, y, z)
            else:
                v = dfun(x, y, z)[a] * (-1.0 if s == 0 else 1.0)
            out[f"{name}_{side}"] = np.squeeze(v, axis=a)
    return out


def test_dirichlet_and_neumann_exact_for_linear_fields():
    g = stretched_grid(6)
    exact = Field.from_function(g, _linear, halo=2, include_halo=True)
    grad = lambda x, y, z: (2.0 + 0 * x, -3.0 + 0 * x, 0.5 + 0 * x)  # noqa: E731
    values, slopes = _face_data(g, _linear), _face_data(g, _linear, grad)
    for kind, data in ((Dirichlet, values), (Neumann, slopes)):
        f = Field.from_function(g, _linear, halo=2)
        fill_halo(f, BoundaryConditions(**{k: kind(v) for k, v in data.items()}))
        for a in range(3):  # every ghost layer reproduces the linear field (away from corners)
            sl = [slice(None)] + [slice(2, -2)] * 3
            sl[a + 1] = slice(None)
            assert np.allclose(f.data[tuple(sl)], exact.data[tuple(sl)], rtol=0, atol=1e-12)
            fv = face_interpolate(f, a)
            fg = face_gradient(f, a)
            for s, idx in ((0, 0), (1, -1)):
                name = f"{'xyz'[a]}_{('lower', 'upper')[s]}"
                assert np.allclose(fv.take(idx, axis=a + 1)[0], values[name], atol=1e-12)
                sign = -1.0 if s == 0 else 1.0
                assert np.allclose(sign * fg.take(idx, axis=a + 1)[0], slopes[name], atol=1e-12)


def _fun(x, y, z):
    return np.sin(2.0 * x + 0.3) * np.cos(1.5 * y) * np.exp(0.8 * z)


def _dfun(x, y, z):
    return (2.0 * np.cos(2.0 * x + 0.3) * np.cos(1.5 * y) * np.exp(0.8 * z),
            -1.5 * np.sin(2.0 * x + 0.3) * np.sin(1.5 * y) * np.exp(0.8 * z),
            0.8 * _fun(x, y, z))


def test_boundary_closures_second_order_on_stretched_grids():
    ns = np.array([16, 32, 64])
    ghost_err, face_err = [], []
    for n in ns:
        g = stretched_grid(n)
        exact = Field.from_function(g, _fun, include_halo=True)
        values, slopes = _face_data(g, _fun), _face_data(g, _fun, _dfun)
        f = Field.from_function(g, _fun)
        fill_halo(f, BoundaryConditions(**{k: Dirichlet(v) for k, v in values.items()}))
        fn = Field.from_function(g, _fun)
        fill_halo(fn, BoundaryConditions(**{k: Neumann(v) for k, v in slopes.items()}))
        eg, ef = 0.0, 0.0
        for a in range(3):
            sl = [0] + [slice(1, -1)] * 3
            for idx in (0, -1):
                sl[a + 1] = idx
                eg = max(eg, np.abs(f.data[tuple(sl)] - exact.data[tuple(sl)]).max())
                name = f"{'xyz'[a]}_{'lower' if idx == 0 else 'upper'}"
                fv = face_interpolate(fn, a).take(idx, axis=a + 1)[0]
                ef = max(ef, np.abs(fv - values[name]).max())
        ghost_err.append(eg)
        face_err.append(ef)
    assert abs(slope(ns, ghost_err) - 2.0) < 0.2, ghost_err
    assert abs(slope(ns, face_err) - 2.0) < 0.2, face_err


def test_free_slip_and_uniform_inlet():
    g = stretched_grid(4)
    u = Field(g, 3, name="velocity")
    u.interior[...] = np.random.default_rng(1).random(u.shape)
    bcs = BoundaryConditions.from_axes(Periodic(), (Dirichlet((0.0, 0.2, 0.0)), Neumann()),
                                       FreeSlip())
    fill_halo(u, bcs)
    fz = face_interpolate(u, 2, bcs.periodic)
    gz = face_gradient(u, 2, bcs.periodic)
    assert np.allclose(fz[2, :, :, [0, -1]], 0.0, atol=1e-15)
    assert np.allclose(gz[:2, :, :, [0, -1]], 0.0, atol=1e-15)
    fy = face_interpolate(u, 1, bcs.periodic)
    assert np.allclose(fy[:, :, 0], np.array([0.0, 0.2, 0.0])[:, None, None])
    assert np.allclose(face_gradient(u, 1, bcs.periodic)[:, :, -1], 0.0, atol=1e-14)
    with pytest.raises(BoundaryError, match="FreeSlip.*3-component"):
        fill_halo(Field(g, 1, name="pressure"),
                  BoundaryConditions.from_axes(Periodic(), Periodic(), FreeSlip()))
    with pytest.raises(BoundaryError, match="length 2, expected 3"):
        fill_halo(u, BoundaryConditions.from_axes(Dirichlet((1.0, 2.0)), Periodic(), Periodic()))


# --------------------------------------------------------------------------- operators


def _linear_vector(x, y, z):
    return np.stack([1.0 + 2.0 * x - y, 0.5 * x + 3.0 * y + z, -x + y - 4.0 * z + 2.0])


def test_operators_exact_for_linear_fields():
    g = stretched_grid(6)
    p = Field.from_function(g, _linear)
    fill_halo(p, BoundaryConditions(**{k: Dirichlet(v) for k, v in _face_data(g, _linear).items()}))
    for scheme in ("central", "green_gauss"):
        gp = gradient(p, scheme=scheme)
        for a, c in enumerate((2.0, -3.0, 0.5)):
            assert np.allclose(gp[0, a], c, rtol=0, atol=1e-11)
    assert np.allclose(laplacian(p), 0.0, atol=1e-9)
    u = Field.from_function(g, _linear_vector, components=3, include_halo=True)
    assert np.allclose(divergence(u), 2.0 + 3.0 - 4.0, atol=1e-11)
    q = Field.from_function(g, lambda x, y, z: x ** 2 - x * y + 3 * z ** 2, include_halo=True)
    x, y, z = np.meshgrid(*g.centers, indexing="ij")
    gq = gradient(q)
    assert np.allclose(gq[0, 0], 2 * x - y) and np.allclose(gq[0, 1], -x)
    assert np.allclose(gq[0, 2], 6 * z)


def test_operators_second_order_on_stretched_grids():
    """Exact ghost values (mirrored geometry). Max norm over cells not touching a wall, and the
    volume-weighted L1 norm over all cells (the wall cells' divergence/Laplacian carry an O(dx)
    local error from the mirror kink in the cell-size sequence, see operators docstring)."""
    ns = np.array([16, 32, 64])
    keys = ("central", "green_gauss", "div", "lap", "lap_k")
    inner = {k: [] for k in keys}
    l1 = {k: [] for k in keys}
    for n in ns:
        g = stretched_grid(n)
        x, y, z = np.meshgrid(*g.centers, indexing="ij")
        f = Field.from_function(g, _fun, include_halo=True)
        exact_grad = np.stack(_dfun(x, y, z))
        u = Field.from_function(g, lambda x, y, z: np.stack(_dfun(x, y, z)), 3,
                                include_halo=True)
        lap_exact = (-4.0 - 2.25 + 0.64) * _fun(x, y, z)
        k = Field.from_function(g, lambda x, y, z: 1.0 + 0.5 * x, include_halo=True)
        lap_k = (1.0 + 0.5 * x) * lap_exact + 0.5 * exact_grad[0]
        errors = {"central": np.abs(gradient(f)[0] - exact_grad).max(axis=0),
                  "green_gauss": np.abs(gradient(f, scheme="green_gauss")[0]
                                        - exact_grad).max(axis=0),
                  "div": np.abs(divergence(u) - lap_exact),
                  "lap": np.abs(laplacian(f)[0] - lap_exact),
                  "lap_k": np.abs(laplacian(f, coefficient=k)[0] - lap_k)}
        for key, e in errors.items():
            inner[key].append(e[1:-1, 1:-1, 1:-1].max())
            l1[key].append((e * g.cell_volumes).sum() / g.total_volume)
    for key in keys:
        assert abs(slope(ns, inner[key]) - 2.0) < 0.2, (key, inner[key])
        assert abs(slope(ns, l1[key]) - 2.0) < 0.2, (key, l1[key])


def test_gradient_second_order_in_max_norm_including_wall_cells():
    ns = np.array([16, 32, 64])
    errs = {"central": [], "green_gauss": []}
    for n in ns:
        g = stretched_grid(n)
        x, y, z = np.meshgrid(*g.centers, indexing="ij")
        f = Field.from_function(g, _fun, include_halo=True)
        for scheme in errs:
            errs[scheme].append(np.abs(gradient(f, scheme=scheme)[0]
                                       - np.stack(_dfun(x, y, z))).max())
    for key, e in errs.items():
        assert abs(slope(ns, e) - 2.0) < 0.2, (key, e)


def test_divergence_theorem_to_round_off():
    g = stretched_grid(7)
    u = Field(g, 3, name="velocity")
    rng = np.random.default_rng(2)
    u.interior[...] = rng.standard_normal(u.shape)
    bcs = BoundaryConditions.from_axes(
        (Dirichlet(rng.standard_normal((3, 7, 7))), Neumann(0.3)), Periodic(), FreeSlip())
    fill_halo(u, bcs)
    div = divergence(u, bcs.periodic)
    fx, fy, fz = face_flux(u, bcs.periodic)
    boundary = (fx[-1].sum() - fx[0].sum() + fy[:, -1].sum() - fy[:, 0].sum()
                + fz[:, :, -1].sum() - fz[:, :, 0].sum())
    total = (div * g.cell_volumes).sum()
    scale = np.abs(fx).sum() + np.abs(fy).sum() + np.abs(fz).sum()
    assert abs(total - boundary) < 1e-13 * scale
    assert np.allclose(fy[:, 0], fy[:, -1])  # periodic faces carry the same flux
    assert np.allclose(fz[:, :, [0, -1]], 0.0, atol=1e-15)  # free slip: no flux through wall


def test_conservative_filter_keeps_the_integral_and_removes_the_odd_even_mode():
    """``conservative_filter``: the volume integral of every component is unchanged (walls
    and periodic axes, a stretched grid), and the odd-even mode of a uniform axis is removed
    exactly while a linear field away from the walls is kept."""
    from grainflow.numerics.operators import conservative_filter

    rng = np.random.default_rng(0)
    volumes = rng.uniform(0.5, 2.0, (6, 5, 3))
    density = rng.normal(size=(3, 6, 5, 3))
    for periodic in ((False, False, False), (True, False, True)):
        out = conservative_filter(density, volumes, periodic)
        np.testing.assert_allclose((out * volumes).sum(axis=(1, 2, 3)),
                                   (density * volumes).sum(axis=(1, 2, 3)), rtol=1e-13)
    odd_even = np.ones((1, 8, 4, 2))
    odd_even[0, ::2] = -1.0
    assert np.abs(conservative_filter(odd_even, np.ones((8, 4, 2)), (True, True, True))).max() \
        < 1e-15
    linear = np.broadcast_to(np.arange(8.0)[:, None, None], (8, 4, 2))[None]
    out = conservative_filter(linear, np.ones((8, 4, 2)))
    np.testing.assert_allclose(out[0, 1:-1], linear[0, 1:-1], rtol=1e-14)
