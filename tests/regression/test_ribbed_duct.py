"""The ribbed-duct case (coarsened): ribs block the fluid and the particles, the drive holds
the bulk velocity, and both particle sizes are carried."""

import numpy as np
import pytest

from grainflow.cases import load_case
from grainflow.cases.coupled_builder import build_coupled

SMALL = ["fluid.cells=[40, 20, 20]", "particles.insert.0.count=40",
         "particles.insert.1.count=40"]


def test_ribbed_duct_smoke():
    config = load_case("ribbed-duct", SMALL)
    model, info = build_coupled(config)
    flow, dem = model.flow, model.dem
    assert not any("snapped" in w for w in info["warnings"])  # ribs on grid lines
    ribs = [w for w in dem.walls if getattr(w, "side", "") == "outside"]
    assert [(r.lower, r.upper) for r in ribs] == [
        ((0.0075, 0.0, 0.0), (0.0095, 0.002, 0.02)),
        ((0.0075, 0.018, 0.0), (0.0095, 0.02, 0.02))]
    for _ in range(10):
        model.step()
    blocked = flow.blocked
    assert blocked.mask.sum() == 2 * 4 * 2 * 20  # two ribs of 4 x 2 x 20 cells
    for a in range(3):
        assert np.all(flow.face_velocity[a][blocked.open_faces[a] == 0.0] == 0.0)
    # the drive holds the box-mean velocity (relative shift by the projection: 3e-7 in the
    # laminar rib test; asserted 1e-4 here, with the seeded 30 % perturbations)
    assert flow.bulk_velocity(0) == pytest.approx(7.5, rel=1e-4)
    x, r = dem.particles.position, dem.particles.radius
    for rib in ribs:  # no particle overlaps a rib
        gap = np.linalg.norm(np.maximum(np.maximum(np.subtract(rib.lower, x),
                                                   x - np.asarray(rib.upper)), 0.0), axis=1)
        assert np.all(gap >= r * (1.0 - 0.01))
    sizes = np.unique(np.round(2.0 * r, 9))
    assert sizes.tolist() == [5.0e-5, 2.5e-4]
    assert np.all(dem.particles.velocity[:, 0] > 0.0)  # carried downstream


def test_bulk_velocity_needs_a_periodic_axis():
    from grainflow.config import ConfigError

    with pytest.raises(ConfigError, match=r"fluid.bulk_velocity = 7.5 m/s: needs a periodic "
                                          r"axis fluid.bulk_velocity_axis = 1"):
        load_case("ribbed-duct", SMALL + ["fluid.bulk_velocity_axis=1"])


def _rib_clustered_faces(cells=(4, 12, 4), first=4.0e-4):
    """y faces of the duct in three tanh pieces (0 .. e, e .. D - e, D - e .. D), each
    clustered at both ends to a first cell of ``first`` [m]: the rib tops on grid lines (the
    first cell 1.6 diameters of the coarse grains: the coupling refuses cells below 1.5)."""
    from grainflow.numerics.grids import Tanh

    bounds = (0.0, 0.002, 0.018, 0.02)
    pieces = [Tanh.with_first_width(lo, hi, n, first).faces()
              for lo, hi, n in zip(bounds[:-1], bounds[1:], cells)]
    return np.concatenate([pieces[0]] + [p[1:] for p in pieces[1:]])


def test_explicit_faces_put_the_rib_tops_on_grid_lines():
    faces = _rib_clustered_faces()
    config = load_case("ribbed-duct", SMALL + [f"fluid.y_faces={faces.tolist()}"])
    model, info = build_coupled(config)
    grid = model.flow.grid
    np.testing.assert_array_equal(grid.faces[1], faces)
    assert grid.faces[1][1] == pytest.approx(4.0e-4, rel=1e-9)
    assert not any("snapped" in w for w in info["warnings"])
    # the ribs: 4 x-cells (0.5 mm) by the 4 y-cells of the piece below / above e, all z
    assert model.flow.blocked.mask.sum() == 2 * 4 * 4 * 20


@pytest.mark.parametrize("change, match", [
    (lambda f: f[:-1], r"fluid.y_faces = \[...\] \(20 faces\): needs fluid.cells\[1\] \+ 1 = "
                       r"21 face coordinates \[m\]"),
    (lambda f: [f[0], f[2], f[1]] + f[3:], r"fluid.y_faces\[2\] = .* m: faces must increase "
                                           r"strictly"),
    (lambda f: f[:-1] + [0.021], r"fluid.y_faces\[20\] = 0.021 m: must be domain.upper\[1\] = "
                                 r"0.02 m"),
])
def test_bad_explicit_faces_are_named(change, match):
    from grainflow.config import ConfigError

    faces = change(_rib_clustered_faces().tolist())
    with pytest.raises(ConfigError, match=match):
        load_case("ribbed-duct", SMALL + [f"fluid.y_faces={faces}"])
    with pytest.raises(ConfigError, match="a periodic axis must be uniform"):
        load_case("ribbed-duct", SMALL + [f"fluid.x_faces={np.linspace(0, 0.02, 41).tolist()}"])
