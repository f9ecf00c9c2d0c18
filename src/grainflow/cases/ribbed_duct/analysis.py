"""Ribbed-duct runs: mean flow, reattachment, particle regions, concentration and clusters.

Geometry (``cases/ribbed_duct.toml``): periodic along x over one rib pitch P, ribs of height e
on the walls y = 0 and y = D_h spanning z, between x = x_a and x = x_b. Everything here reads
a finished run folder (``fluid.h5``, ``particles.h5``, ``config.toml``) and is pure
post-processing.

Regions of a particle centre (x, y), with the distance to the nearer ribbed wall
``w = min(y, D_h - y)`` and the streamwise distance to the rib taken periodically:

* ``upstream corner``: ``w < e`` and ``x_a - e <= x < x_a`` (the wall-rib junction in front of
  the rib);
* ``downstream corner``: ``w < e`` and ``x_b < x <= x_b + e`` (behind it);
* ``rib top``: ``e <= w < 2 e`` and ``x_a <= x <= x_b``;
* ``core``: everything else.

Each region's *concentration* is its particle count over its fluid volume, divided by the
count over the fluid volume of the whole duct (1: as uniform; > 1: the particles collect
there).

Agglomeration measure: particles whose surfaces are closer than ``gap`` (default 0.25 of the
smaller diameter) are linked; clusters are the connected groups of two or more (periodic
along x); a cluster is counted in the region of its first member's centre. A cluster here is
a *near* group, a proxy for agglomerates: the particles carry no cohesion.

Reattachment length: behind the rib, the mean wall shear of the lower wall (the second-order
estimate ``numerics.operators.wall_gradient`` from the two first cell rows), averaged over
the middle half of the span, rises through zero after its minimum in the first half of the
gap (``numerics.operators.reattachment_distance``); the distance from the rib's downstream
face, in rib heights.
"""

from __future__ import annotations

import dataclasses
import json
import tomllib
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import scipy.sparse
import scipy.sparse.csgraph
from scipy.spatial import cKDTree

from grainflow.io.fields import field_snapshot_times, read_field_grid, read_field_snapshot
from grainflow.io.snapshots import read_snapshot, snapshot_times
from grainflow.numerics.operators import reattachment_distance, wall_gradient

REGIONS = ("upstream corner", "downstream corner", "rib top", "core")


@dataclass(frozen=True)
class DuctGeometry:
    """Pitch, height, rib height and rib streamwise extent [m] of a ribbed-duct run."""

    pitch: float
    height: float
    rib: float
    rib_start: float
    rib_end: float
    span: float

    @classmethod
    def from_config(cls, config):
        """From the run's ``config.toml`` dict: the first solid on the lower wall."""
        lower, upper = config["domain"]["lower"], config["domain"]["upper"]
        solids = [s for s in config["fluid"]["solids"] if s["lower"][1] == lower[1]]
        if not solids:
            raise ValueError("no [[fluid.solids]] box on the lower wall y = domain.lower[1]")
        rib = solids[0]
        return cls(pitch=upper[0] - lower[0], height=upper[1] - lower[1],
                   rib=rib["upper"][1] - rib["lower"][1], rib_start=rib["lower"][0],
                   rib_end=rib["upper"][0], span=upper[2] - lower[2])


def region_of(x, y, g):
    """Region index (into ``REGIONS``) of centres ``x``, ``y`` [m] (arrays)."""
    w = np.minimum(y, g.height - y)
    before = (g.rib_start - x) % g.pitch  # distance upstream of the rib's front face
    after = (x - g.rib_end) % g.pitch  # distance downstream of its back face
    on_rib = (x >= g.rib_start) & (x <= g.rib_end)
    out = np.full(np.shape(x), 3)
    out[(w < g.rib) & (before > 0) & (before <= g.rib)] = 0
    out[(w < g.rib) & (after > 0) & (after <= g.rib)] = 1
    out[(w >= g.rib) & (w < 2 * g.rib) & on_rib] = 2
    return out


def region_volumes(g):
    """Fluid volume [m^3] of each region and of the duct (ribs excluded)."""
    corner = g.rib * g.rib * g.span * 2  # two ribbed walls
    top = g.rib * (g.rib_end - g.rib_start) * g.span * 2
    duct = g.pitch * g.height * g.span - 2 * g.rib * (g.rib_end - g.rib_start) * g.span
    return np.array([corner, corner, top, duct - 2 * corner - top]), duct


def clusters(position, radius, period, gap=0.25):
    """Connected groups (arrays of indices, two or more members) of particles whose surfaces
    are closer than ``gap`` x the smaller diameter. ``period`` (3,) [m]: the period of each
    periodic axis (minimum-image distances there), 0 on the others."""
    if len(position) < 2:
        return []
    period = np.asarray(period, dtype=np.float64)
    periodic = period > 0.0
    reach = 2.0 * float(radius.max()) * (1.0 + gap)
    shifted = position - position.min(axis=0)
    extent = shifted.max(axis=0)
    shifted[:, periodic] = np.mod(position[:, periodic], period[periodic])
    box = np.where(periodic, period, extent + 2.0 * reach + 1.0)  # no wrap where open
    pairs = cKDTree(shifted, boxsize=box).query_pairs(reach, output_type="ndarray")
    if len(pairs) == 0:
        return []
    d = shifted[pairs[:, 0]] - shifted[pairs[:, 1]]
    d[:, periodic] -= period[periodic] * np.round(d[:, periodic] / period[periodic])
    ri, rj = radius[pairs[:, 0]], radius[pairs[:, 1]]
    near = np.linalg.norm(d, axis=1) - ri - rj < gap * 2.0 * np.minimum(ri, rj)
    pairs = pairs[near]
    n = len(position)
    graph = scipy.sparse.coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])),
                                    shape=(n, n))
    count, label = scipy.sparse.csgraph.connected_components(graph, directed=False)
    sizes = np.bincount(label, minlength=count)
    return [np.flatnonzero(label == k) for k in np.flatnonzero(sizes >= 2)]


def _sizes(radius):
    """Particle diameters [um] (rounded to the nm) of every particle."""
    return np.round(2e6 * np.asarray(radius, dtype=np.float64), 3)


def concentration_series(g, positions, radii):
    """Region concentrations (module docstring) of every snapshot, per particle size:
    ``{diameter_um: (S, 4) array}`` over the snapshots ``positions`` (S, N, 3) [m] with
    radii (S, N) [m], columns in the order of ``REGIONS``."""
    volumes, duct = region_volumes(g)
    out = {}
    for x, r in zip(np.asarray(positions, np.float64), np.asarray(radii, np.float64)):
        sizes = _sizes(r)
        for d in np.unique(sizes):
            sel = sizes == d
            counts = np.bincount(region_of(x[sel, 0], x[sel, 1], g), minlength=4)
            out.setdefault(float(d), []).append((counts / volumes) / (sel.sum() / duct))
    return {d: np.array(rows) for d, rows in out.items()}


def particle_statistics(g, positions, radii, gap=0.25):
    """Per particle size: time-mean region concentrations and cluster counts per region over
    the snapshots ``positions`` (S, N, 3) [m] with radii (S, N) [m]. Returns
    ``{diameter_um: {...}}``."""
    out = {}
    period = np.array([g.pitch, 0.0, 0.0])
    for x, r in zip(np.asarray(positions, np.float64), np.asarray(radii, np.float64)):
        sizes = _sizes(r)
        for d in np.unique(sizes):
            sel = sizes == d
            entry = out.setdefault(float(d), {"count": int(sel.sum()), "concentration": {},
                                              "clusters": np.zeros(4), "clustered": 0.0,
                                              "samples": 0})
            reg = region_of(x[sel, 0], x[sel, 1], g)
            groups = clusters(x[sel], r[sel], period, gap)
            for members in groups:
                entry["clusters"][reg[members[0]]] += 1
            entry["clustered"] += sum(len(m) for m in groups) / sel.sum()
            entry["samples"] += 1
    for d, series in concentration_series(g, positions, radii).items():
        entry = out[d]
        n = entry.pop("samples")
        entry["concentration"] = dict(zip(REGIONS, series.mean(axis=0).tolist()))
        entry["clusters"] = dict(zip(REGIONS, (entry["clusters"] / n).tolist()))
        entry["clustered_fraction"] = entry.pop("clustered") / n
        entry["snapshots"] = n
    return out


def mean_flow(run_dir, t_start):
    """Time mean of the fluid velocity over the snapshots at ``t >= t_start``:
    ``(grid, mean velocity (3, nx, ny, nz) [m/s], snapshot count)``."""
    path = Path(run_dir) / "fluid.h5"
    times = field_snapshot_times(path)
    picks = [i for i, t in enumerate(times) if t >= t_start]
    if not picks:
        raise ValueError(f"no fluid snapshot at t >= {t_start} s in {run_dir}")
    total = None
    for index in picks:
        _, _, fields = read_field_snapshot(path, index)
        u = fields["velocity"]
        total = u.copy() if total is None else total + u
    return read_field_grid(path), total / len(picks), len(picks)


def reattachment_length(faces, mean_u, g):
    """Reattachment distance behind the lower rib in rib heights (module docstring); nan when
    the wall shear does not rise through zero in the first half of the gap. ``faces``: the
    grid's (x, y, z) face coordinates [m]."""
    nz = mean_u.shape[3]
    mid = slice(nz // 4, nz - nz // 4)
    x = 0.5 * (np.asarray(faces[0])[:-1] + np.asarray(faces[0])[1:])
    rows = mean_u[0, :, :2, mid].mean(axis=2)  # the two first cell rows above the lower wall
    u = wall_gradient(rows[:, 0], rows[:, 1], float(faces[1][1] - faces[1][0]))
    after = (x - g.rib_end) % g.pitch
    order = np.argsort(after)
    near = after[order] < 0.5 * (g.pitch - (g.rib_end - g.rib_start))  # main recirculation
    return reattachment_distance(after[order][near], u[order][near]) / g.rib


def concentration_map(g, positions, radii, bins=(40, 40)):
    """Time-mean particle concentration over the (x, y) plane (span folded), per particle
    diameter [um]: the count per bin over the mean count per bin of the duct's volume
    (``{diameter_um: (edges_x, edges_y, map)}``); bins inside a rib read zero."""
    _, duct = region_volumes(g)
    edges = (np.linspace(0.0, g.pitch, bins[0] + 1), np.linspace(0.0, g.height, bins[1] + 1))
    bin_volume = g.pitch * g.height * g.span / (bins[0] * bins[1])
    maps = {}
    for x, r in zip(np.asarray(positions, np.float64), np.asarray(radii, np.float64)):
        sizes = _sizes(r)
        for d in np.unique(sizes):
            sel = sizes == d
            h, _, _ = np.histogram2d(x[sel, 0], x[sel, 1], bins=edges)
            maps[float(d)] = maps.get(float(d), 0.0) + h / (sel.sum() * bin_volume / duct)
    return {k: (edges[0], edges[1], v / len(positions)) for k, v in maps.items()}


def reduce_run(run_dir, path, t_start):
    """The reduced record of a run from ``t_start`` on (a few MB, committed beside the
    figures): the geometry, the run's contact, time-step and coupling settings, the
    particle snapshots (positions and radii, float32) and the
    time-mean fluid velocity (float32) with the grid faces."""
    run_dir = Path(run_dir)
    config = tomllib.loads((run_dir / "config.toml").read_text())
    g = DuctGeometry.from_config(config)
    times = snapshot_times(run_dir / "particles.h5")
    picks = [i for i, t in enumerate(times) if t >= t_start]
    if not picks:
        raise ValueError(f"no particle snapshot at t >= {t_start} s in {run_dir}")
    snaps = [read_snapshot(run_dir / "particles.h5", i)[2] for i in picks]
    grid, mean_u, count = mean_flow(run_dir, t_start)
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    settings = {"collision_model": config["contact"]["collision_model"],
                "particle_dt_s": config["time"]["dt"],
                "substeps": config["coupling"]["substeps"],
                "coupling_mode": config["coupling"]["mode"],
                "fluid_cells": config["fluid"]["cells"], "les": config["fluid"]["les"]}
    np.savez_compressed(
        path, geometry=json.dumps(dataclasses.asdict(g)), settings=json.dumps(settings),
        t_start=t_start,
        times=np.asarray([times[i] for i in picks]),
        positions=np.stack([s["position"] for s in snaps]).astype(np.float32),
        radii=np.stack([s["radius"] for s in snaps]).astype(np.float32),
        mean_u=mean_u.astype(np.float32), fluid_snapshots=count,
        x_faces=grid.faces[0], y_faces=grid.faces[1], z_faces=grid.faces[2])


def report(reduced, output_dir):
    """metrics.json and ribbed_duct.png from a reduced record (:func:`reduce_run`): mean flow
    reattachment, region concentrations and clusters per size, concentration maps."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    output_dir = Path(output_dir)
    output_dir.mkdir(parents=True, exist_ok=True)
    with np.load(reduced) as data:
        rec = {k: data[k] for k in data.files}
    g = DuctGeometry(**json.loads(str(rec["geometry"])))
    faces = (rec["x_faces"], rec["y_faces"], rec["z_faces"])
    mean_u = rec["mean_u"].astype(np.float64)
    stats = particle_statistics(g, rec["positions"], rec["radii"])
    metrics = {"kind": "model result (no measurement compared)",
               "window_s": [float(rec["times"][0]), float(rec["times"][-1])],
               "particle_snapshots": int(len(rec["times"])),
               "fluid_snapshots": int(rec["fluid_snapshots"]),
               "reattachment_over_e": reattachment_length(faces, mean_u, g),
               "particles": {f"{k:g} um": v for k, v in stats.items()}}
    (output_dir / "metrics.json").write_text(json.dumps(metrics, indent=2) + "\n")
    maps = concentration_map(g, rec["positions"], rec["radii"])
    fig, axes = plt.subplots(1, len(maps) + 1, figsize=(5 * (len(maps) + 1), 4))
    nz = mean_u.shape[3]
    mid = mean_u[0, :, :, nz // 4: nz - nz // 4].mean(axis=2)
    im = axes[0].pcolormesh(faces[0] / g.rib, faces[1] / g.rib, mid.T, cmap="RdBu_r")
    fig.colorbar(im, ax=axes[0], label="mean u [m/s] (middle half of the span)")
    axes[0].set(title="mean streamwise velocity", xlabel="x / e", ylabel="y / e")
    for ax, (d, (ex, ey, m)) in zip(axes[1:], sorted(maps.items())):
        im = ax.pcolormesh(ex / g.rib, ey / g.rib, m.T, cmap="viridis")
        fig.colorbar(im, ax=ax, label="concentration / mean")
        ax.set(title=f"{d:g} um particles", xlabel="x / e", ylabel="y / e")
    for ax in axes:
        ax.set_aspect("equal")
    fig.tight_layout()
    fig.savefig(output_dir / "ribbed_duct.png", dpi=110)
    plt.close(fig)
    return metrics


if __name__ == "__main__":  # pragma: no cover
    import sys

    if sys.argv[1:2] == ["reduce"]:  # reduce RUN_DIR OUT.npz T_START
        reduce_run(sys.argv[2], sys.argv[3], float(sys.argv[4]))
    else:  # report REDUCED.npz OUTPUT_DIR
        out = report(sys.argv[2], sys.argv[3])
        print({k: v for k, v in out.items() if k != "particles"})
