"""Ribbed-duct post-processing: regions, region volumes, clusters (periodic), reattachment."""

import numpy as np
import pytest

from grainflow.cases.ribbed_duct.analysis import DuctGeometry, clusters, region_of, \
    region_volumes

G = DuctGeometry(pitch=0.02, height=0.02, rib=0.002, rib_start=0.0075, rib_end=0.0095,
                 span=0.02)


def test_regions_of_points_around_the_rib():
    x = np.array([0.0070, 0.0100, 0.0085, 0.0085, 0.0030, 0.0070])
    y = np.array([0.0010, 0.0010, 0.0030, 0.0190 - 0.0020, 0.0100, 0.0195])
    assert region_of(x, y, G).tolist() == [0, 1, 2, 2, 3, 0]


def test_region_volumes_fill_the_fluid():
    volumes, duct = region_volumes(G)
    rng = np.random.default_rng(3)
    pts = rng.uniform(0.0, 0.02, (400000, 2))
    rib = (pts[:, 0] >= G.rib_start) & (pts[:, 0] <= G.rib_end) & \
        ((pts[:, 1] < G.rib) | (pts[:, 1] > G.height - G.rib))
    reg = region_of(pts[~rib, 0], pts[~rib, 1], G)
    share = np.bincount(reg, minlength=4) / (~rib).sum()
    # Monte Carlo with 4e5 points: standard error below 4e-4 of the share; asserted 3e-3
    np.testing.assert_allclose(share, volumes / duct, atol=3e-3)


def test_clusters_link_near_particles_across_the_periodic_face():
    r = np.full(5, 1e-4)
    x = np.array([[0.00005, 0.01, 0.01],   # wraps to the last one
                  [0.01, 0.01, 0.01], [0.01 + 2.4e-4, 0.01, 0.01],  # surface gap 0.2 d
                  [0.01, 0.005, 0.01],                                # alone
                  [0.01981, 0.01, 0.01]])  # 0.2 d from the first across x = 0.02
    groups = sorted(sorted(g.tolist()) for g in clusters(x, r, (0.02, 0.0, 0.0), gap=0.25))
    assert groups == [[0, 4], [1, 2]]
    assert clusters(x, r, (0.0, 0.0, 0.0), gap=0.25)[0].tolist() == [1, 2]  # no wrap
    assert clusters(x, r, (0.02, 0.0, 0.0), gap=0.1) == []  # 0.2 d is beyond 0.1 d


def test_uniformly_spread_particles_read_concentration_one():
    from grainflow.cases.ribbed_duct.analysis import particle_statistics

    rng = np.random.default_rng(8)
    pts = rng.uniform(0.0, 0.02, (200000, 3))
    rib = (pts[:, 0] >= G.rib_start) & (pts[:, 0] <= G.rib_end) & \
        ((pts[:, 1] < G.rib) | (pts[:, 1] > G.height - G.rib))
    pts = pts[~rib][:100000]
    radii = np.full((1, len(pts)), 1e-8)  # points: no clusters
    stats = particle_statistics(G, pts[None], radii)
    conc = stats[0.02]["concentration"]
    # the corner regions hold 2 % of the volume: 2000 points, counting error 2.2 %; asserted
    # 8 % (3.5 standard errors)
    for region, value in conc.items():
        assert value == pytest.approx(1.0, abs=0.08), region
    assert stats[0.02]["clustered_fraction"] == 0.0


def test_concentration_series_counts_each_snapshot():
    from grainflow.cases.ribbed_duct.analysis import REGIONS, concentration_series

    volumes, duct = region_volumes(G)
    # snapshot 0: one particle in each region; snapshot 1: all four in the core
    first = np.array([[0.0070, 0.0010, 0.01], [0.0100, 0.0010, 0.01],
                      [0.0085, 0.0030, 0.01], [0.0030, 0.0100, 0.01]])
    second = np.array([[0.0030, 0.0100, 0.01]] * 4)
    series = concentration_series(G, np.stack([first, second]), np.full((2, 4), 1e-5))
    assert list(series) == [20.0] and series[20.0].shape == (2, len(REGIONS))
    # c_r = (n_r / V_r) / (N / V): exactly, from the region volumes
    np.testing.assert_allclose(series[20.0][0], (1.0 / volumes) / (4.0 / duct), rtol=1e-12)
    np.testing.assert_allclose(series[20.0][1], [0.0, 0.0, 0.0, duct / volumes[3]],
                               rtol=1e-12)
