"""Particle insertion: lattices, random non-overlapping fill, size distributions.

Pour-and-settle is a run: insert loosely with ``random_fill`` and let gravity settle the bed
(the ``settle-box`` case); ``packing_fraction`` then measures the settled bed.
"""

import math

import numpy as np


def fcc_lattice(cells, spacing, origin=(0.0, 0.0, 0.0)):
    """Face-centred cubic lattice points.

    Parameters
    ----------
    cells : (3,) int  number of cubic unit cells per axis (4 points each)
    spacing : float  nearest-neighbour distance [m]; the cube edge is ``spacing * sqrt(2)``
    origin : (3,) float  position of the first point [m]
    """
    a = spacing * math.sqrt(2.0)
    basis = np.array([[0, 0, 0], [0.5, 0.5, 0], [0.5, 0, 0.5], [0, 0.5, 0.5]])
    grid = np.stack(np.meshgrid(*[np.arange(c) for c in cells], indexing="ij"), -1).reshape(-1, 3)
    points = (grid[:, None, :] + basis[None, :, :]).reshape(-1, 3) * a
    return points + np.asarray(origin, float)


def cubic_lattice(lower, upper, spacing):
    """Simple cubic lattice filling the box ``[lower, upper]`` with the given spacing [m]."""
    lower = np.asarray(lower, float)
    upper = np.asarray(upper, float)
    counts = np.floor((upper - lower) / spacing + 1e-9).astype(int)
    axes = [lower[d] + spacing * (0.5 + np.arange(max(counts[d], 0))) for d in range(3)]
    return np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, 3)


def sample_radii(count, diameter, diameter_max=None, rng=None):
    """Radii [m]: monodisperse, or uniform in diameter on ``[diameter, diameter_max]``."""
    if diameter_max is None or diameter_max == diameter:
        return np.full(count, 0.5 * diameter)
    rng = np.random.default_rng() if rng is None else rng
    return 0.5 * rng.uniform(diameter, diameter_max, count)


def random_fill(lower, upper, radii, rng, max_attempts=200, gap=0.0, periodic=(False,) * 3):
    """Random sequential placement of spheres without overlap inside a box.

    Each sphere is kept fully inside ``[lower, upper]`` (on periodic axes its centre may lie
    anywhere), placed largest first with up to ``max_attempts`` tries each; a grid hash keeps
    the overlap test O(1).

    Returns
    -------
    positions : (K, 3) float, radii : (K,) float
        ``K < len(radii)`` when the region is too full; the caller reports it.
    """
    lower = np.asarray(lower, float)
    upper = np.asarray(upper, float)
    radii = np.sort(np.asarray(radii, float))[::-1]
    if radii.size == 0:
        return np.zeros((0, 3)), np.zeros(0)
    rmax = radii[0]
    cell = 2.0 * rmax + gap
    shape = np.maximum(1, np.floor((upper - lower) / cell).astype(int))
    cell_size = (upper - lower) / shape
    length = upper - lower
    buckets = {}
    placed, kept = [], []
    failures = 0
    for r in radii:
        if failures >= 20:  # region saturated: stop early (the caller reports the shortfall)
            break
        lo = np.where(periodic, lower, lower + r)
        hi = np.where(periodic, upper, upper - r)
        if np.any(hi < lo):
            continue
        for _ in range(max_attempts):
            x = lo + rng.random(3) * (hi - lo)
            key = np.floor((x - lower) / cell_size).astype(int)
            ok = True
            for off in np.ndindex(3, 3, 3):
                k = key + np.array(off) - 1
                k = np.where(periodic, k % shape, k)
                for j in buckets.get(tuple(k), ()):
                    d = placed[j] - x
                    d = np.where(periodic, d - length * np.round(d / length), d)
                    if d @ d < (kept[j] + r + gap) ** 2:
                        ok = False
                        break
                if not ok:
                    break
            if ok:
                buckets.setdefault(tuple(np.where(periodic, key % shape, key)), []).append(len(placed))
                placed.append(x)
                kept.append(r)
                failures = 0
                break
        else:
            failures += 1
    return np.array(placed).reshape(-1, 3), np.array(kept)


def vertical_axis(gravity):
    """Index of the axis along gravity ``(3,)`` [m/s^2] (the largest component; 1, i.e. y,
    without gravity)."""
    g = np.asarray(gravity, float)
    return int(np.argmax(np.abs(g))) if np.any(g != 0) else 1


def packing_fraction(position, radius, lower, upper, vertical_axis=1, margin=None):
    """Solid volume fraction of a settled bed [-].

    Measured in the slab between ``lower + margin`` and ``(bed top) - margin`` along the
    vertical axis and the full cross-section, where the bed top is the height below which
    lie 98 % of the particle centres, and margin defaults to two mean diameters (to stay clear
    of wall and free-surface layers). Particle volume is counted by centres (a sphere counts
    fully inside if its centre is).
    """
    if position.shape[0] == 0:
        return 0.0
    d_mean = 2.0 * float(np.mean(radius))
    margin = 2.0 * d_mean if margin is None else margin
    heights = position[:, vertical_axis]
    top = float(np.quantile(heights, 0.98)) - margin
    bottom = float(lower[vertical_axis]) + margin
    if top <= bottom:
        raise ValueError("bed too shallow to measure a packing fraction away from its boundaries")
    sel = (heights > bottom) & (heights < top)
    volume = float(np.sum(4.0 / 3.0 * np.pi * radius[sel] ** 3))
    area = 1.0
    for d in range(3):
        if d != vertical_axis:
            area *= float(upper[d] - lower[d])
    return volume / (area * (top - bottom))
