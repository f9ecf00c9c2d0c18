"""Particle volume and force deposition by vertex weighting (models.md 3.3).

Method (MFiX, credited to Tafti's group), on a structured, per-axis stretched grid::

    particle p in cell (i, j, k), local coordinates t_a = (x_a - x_{a,i-1/2}) / dx_{a,i} in [0, 1]
    weight of vertex (i + a, j + b, k + c), a, b, c in {0, 1}:
        w = (a t_x + (1-a)(1-t_x)) (b t_y + (1-b)(1-t_y)) (c t_z + (1-c)(1-t_z)),  sum w = 1
    vertex value   Q_v = sum_p w_pv q_p                 (q = particle volume [m^3] or force [N])
    vertex volume  V_v = sum over the cells c touching v of V_c / 8
    vertex density phi_v = Q_v / V_v
    cell value     phi_c = (1/8) sum of the 8 vertex densities of c
    eps_s = phi_c (q = volume),  eps_f = 1 - eps_s;  f_c = phi_c (q = force) [N/m^3]

Conservation: ``sum_c phi_c V_c = sum_v phi_v sum_{c at v} V_c / 8 = sum_v Q_v = sum_p q_p``,
exact up to round-off for any particle distribution because (i) every weight lands on a vertex
of the domain and (ii) a vertex volume is the sum of the cell eighths that later read it:

* **walls** (non-periodic axes): a centre outside the box (soft-sphere overlap with a wall) is
  clamped onto the wall before weighting, so its whole volume is folded back into the domain;
  boundary vertices have the halved (quartered, eighth-ed at corners) volume of the cells that
  exist, so the volume put on them is not diluted into ghost cells;
* **periodic** axes: positions are wrapped into ``[lower, upper)``; vertex ``n`` is vertex
  ``0``, whose volume includes the eighths of the cells on both sides.

A particle exactly at the centre of an interior cell of a uniform grid puts 1/8 of its volume
on each vertex of that cell; the cell gets ``eps_s = V_p / (8 V_c)``, its 6 face neighbours
``V_p / (16 V_c)``, its 12 edge neighbours ``V_p / (32 V_c)`` and its 8 corner neighbours
``V_p / (64 V_c)`` (sum 1): the method smooths over 3 x 3 x 3 cells, which is what lets
particles be as large as a fluid cell.

Kernels: the particles are cut into one chunk per thread, each chunk deposits into its own
vertex buffer, the buffers are summed (no thread writes where another writes; the sum order
depends on the thread count only). Small systems use the serial build (``numerics.compile``).

Kernel-local names: ``t`` local coordinate [-], ``nv`` vertices on an axis, ``per`` periodic
flag, ``inv`` inverse vertex volume [1/m^3].
"""

from __future__ import annotations

import math

import numba
import numpy as np
from numba import njit, prange

from grainflow.coupling._search import find_interval, interval_table
from grainflow.numerics.compile import parallel_and_serial, runs_parallel
from grainflow.numerics.grids import StructuredGrid


def as_rows(values):
    """Per-particle ``values`` as rows ``(n, m)``: ``(n,)`` -> ``(n, 1)``, ``(n, a, b, ...)``
    -> ``(n, a b ...)``, also for n = 0 (a rank that owns no particle)."""
    values = np.asarray(values)
    width = int(np.prod(values.shape[1:])) if values.ndim > 1 else 1
    return values.reshape(values.shape[0], width)


@njit(cache=True, inline="always")
def locate_in_faces(x, faces, lookup, periodic):
    """Cell index ``i`` and local coordinate ``t`` in [0, 1] of coordinate ``x`` [m] on one
    axis with face coordinates ``faces``; wraps (periodic) or clamps (walls) ``x`` first.

    ``lookup`` is the axis's bin table (``face_lookup``, see ``coupling._search``).
    """
    n = faces.size - 1
    lo = faces[0]
    hi = faces[n]
    if periodic and not lo <= x < hi:  # rarely taken: the DEM keeps centres wrapped
        length = hi - lo
        x -= length * math.floor((x - lo) / length)  # can round up to hi: clamped below
    x = min(max(x, lo), hi)  # walls: fold a centre outside the box onto the wall
    a = find_interval(x, faces, lookup, lo, hi)
    t = (x - faces[a]) / (faces[a + 1] - faces[a])
    return a, min(max(t, 0.0), 1.0)


def face_lookup(faces):
    """Bin table of one axis for :func:`locate_in_faces` (``_search.interval_table``)."""
    return interval_table(faces, faces[0], faces[-1])


@njit(cache=True, inline="always")
def upper_vertex(i, nv, periodic):
    """Index of the upper vertex of cell ``i`` (vertex ``n`` is vertex 0 on a periodic axis)."""
    j = i + 1
    if periodic and j >= nv:
        j = 0
    return j


def _deposit_vertices(positions, values, xf, yf, zf, lx, ly, lz, px, py, pz, buffers):
    """Add ``w_pv values[p, :]`` to ``buffers[chunk, v, :]`` (one chunk per thread; flat
    vertex index v = (i nvy + j) nvz + k, components last so the 4 numbers of volume + force
    of a vertex share a cache line; the unrolled corners measured 15-20 % faster than loops)."""
    chunks = buffers.shape[0]
    count = positions.shape[0]
    m = values.shape[1]
    nvx = xf.size if not px else xf.size - 1
    nvy = yf.size if not py else yf.size - 1
    nvz = zf.size if not pz else zf.size - 1
    sx = nvy * nvz
    for c in prange(chunks):
        buf = buffers[c]
        buf[...] = 0.0
        for p in range(c * count // chunks, (c + 1) * count // chunks):
            i, tx = locate_in_faces(positions[p, 0], xf, lx, px)
            j, ty = locate_in_faces(positions[p, 1], yf, ly, py)
            k, tz = locate_in_faces(positions[p, 2], zf, lz, pz)
            i1 = upper_vertex(i, nvx, px)
            j1 = upper_vertex(j, nvy, py)
            k1 = upper_vertex(k, nvz, pz)
            v00 = i * sx + j * nvz
            v10 = i1 * sx + j * nvz
            v01 = i * sx + j1 * nvz
            v11 = i1 * sx + j1 * nvz
            w00 = (1.0 - tx) * (1.0 - ty)
            w10 = tx * (1.0 - ty)
            w01 = (1.0 - tx) * ty
            w11 = tx * ty
            for q in range(m):
                value = values[p, q]
                lo = (1.0 - tz) * value
                hi = tz * value
                buf[v00 + k, q] += w00 * lo
                buf[v00 + k1, q] += w00 * hi
                buf[v10 + k, q] += w10 * lo
                buf[v10 + k1, q] += w10 * hi
                buf[v01 + k, q] += w01 * lo
                buf[v01 + k1, q] += w01 * hi
                buf[v11 + k, q] += w11 * lo
                buf[v11 + k1, q] += w11 * hi


def _vertices_to_cells(buffers, inv_vertex_volume, px, py, pz, out):
    """``out[q, cell] = (1/8) sum_{vertices v of cell} inv_vertex_volume[v] sum_chunks buf``
    (first the vertex densities, chunk sums times the inverse volume, then the cell means,
    so each vertex is summed once instead of once per cell it touches)."""
    chunks = buffers.shape[0]
    m = out.shape[0]
    nx, ny, nz = out.shape[1], out.shape[2], out.shape[3]
    nvx, nvy, nvz = inv_vertex_volume.shape
    inv = inv_vertex_volume.reshape(nvx * nvy * nvz)
    density = np.empty((nvx * nvy * nvz, m))
    for v in prange(nvx * nvy * nvz):
        for q in range(m):
            total = 0.0
            for c in range(chunks):
                total += buffers[c, v, q]
            density[v, q] = total * inv[v]
    for i in prange(nx):
        i1 = upper_vertex(i, nvx, px)
        for j in range(ny):
            j1 = upper_vertex(j, nvy, py)
            for k in range(nz):
                k1 = upper_vertex(k, nvz, pz)
                for q in range(m):
                    s = 0.0
                    for a in range(2):
                        ia = i + a * (i1 - i)
                        for b in range(2):
                            jb = j + b * (j1 - j)
                            for e in range(2):
                                s += density[(ia * nvy + jb) * nvz + k + e * (k1 - k), q]
                    out[q, i, j, k] = 0.125 * s


_deposit_parallel, _deposit_serial = parallel_and_serial(_deposit_vertices, cache=True)
_cells_parallel, _cells_serial = parallel_and_serial(_vertices_to_cells, cache=True)


def vertex_half_widths(faces, periodic):
    """Per-axis vertex extent [m]: half the widths of the cells touching each vertex
    (``n + 1`` vertices, or ``n`` on a periodic axis where vertex n is vertex 0)."""
    w = np.diff(np.asarray(faces, dtype=np.float64))
    if periodic:
        return 0.5 * (w + np.roll(w, 1))
    h = np.zeros(w.size + 1)
    h[:-1] += 0.5 * w
    h[1:] += 0.5 * w
    return h


def _as_periodic(periodic):
    p = tuple(bool(v) for v in np.broadcast_to(np.asarray(periodic, dtype=bool), (3,)))
    return p


class VertexDeposition:
    """Vertex-weighted deposition of per-particle quantities onto the cells of a grid.

    Parameters
    ----------
    grid : StructuredGrid
        Uniform or stretched grid [m].
    periodic : sequence of 3 bool
        Periodic axes (wrap); the others are walls (clamp onto the wall).
    parallel : bool or None
        Force the parallel (True) or serial (False) kernels; None picks by particle count
        (``runs_parallel("deposition", count)``).

    Notes
    -----
    ``deposit(positions, values)`` returns ``sum_p w q_p / V`` per cell: with ``values`` the
    particle volumes [m^3] this is the solids fraction eps_s [-]; with forces [N] it is a force
    density [N/m^3]. The totals ``sum_c result_c V_c`` equal ``sum_p q_p`` to round-off.
    """

    def __init__(self, grid, periodic=(False, False, False), parallel=None):
        if not isinstance(grid, StructuredGrid):
            raise TypeError(f"grid must be a StructuredGrid, got {type(grid).__name__}")
        self.grid = grid
        self.periodic = _as_periodic(periodic)
        self.parallel = parallel
        h = [vertex_half_widths(grid.faces[a], self.periodic[a]) for a in range(3)]
        self.vertex_volumes = np.multiply.outer(np.multiply.outer(h[0], h[1]), h[2])
        self.inverse_vertex_volumes = np.ascontiguousarray(1.0 / self.vertex_volumes)
        self.vertex_shape = self.vertex_volumes.shape
        self.lookups = tuple(face_lookup(f) for f in grid.faces)
        self._buffers = {}

    def _use_parallel(self, count):
        if self.parallel is None:
            return runs_parallel("deposition", count)
        return bool(self.parallel)

    def _buffer(self, chunks, components):
        key = (chunks, components)
        if key not in self._buffers:
            self._buffers[key] = np.zeros((chunks, self.vertex_volumes.size, components))
        return self._buffers[key]

    def vertex_values(self, positions, values):
        """Vertex sums ``Q_v = sum_p w_pv q_p`` (not divided by volume), shape
        ``(components,) + vertex_shape``; summed over the per-thread buffers."""
        positions, values, parallel = self._inputs(positions, values)
        buf = self._run_deposit(positions, values, parallel)
        return np.moveaxis(buf.sum(axis=0).reshape(self.vertex_shape + (-1,)), -1, 0)

    def deposit(self, positions, values, out=None):
        """Cell densities ``(1/8) sum_v Q_v / V_v`` of per-particle ``values``.

        Parameters
        ----------
        positions : (N, 3) array_like
            Particle centres [m] (wrapped on periodic axes, clamped onto walls).
        values : (N,) or (N, m) array_like
            Per-particle quantity q (volume [m^3], force [N], ...).
        out : ndarray, optional
            ``(m, nx, ny, nz)`` float64 C-contiguous array to fill.

        Returns
        -------
        ndarray
            ``(nx, ny, nz)`` for 1-D ``values``, else ``(m, nx, ny, nz)`` [q / m^3].
        """
        scalar = np.ndim(values) == 1
        positions, values, parallel = self._inputs(positions, values)
        m = values.shape[1]
        shape = (m,) + self.grid.shape
        if out is None:
            out = np.empty(shape)
        elif out.shape != shape or out.dtype != np.float64 or not out.flags.c_contiguous:
            raise ValueError(f"out: expected a C-contiguous float64 array of shape {shape}, "
                             f"got {out.dtype} {out.shape}")
        buf = self._run_deposit(positions, values, parallel)
        cells = _cells_parallel if parallel else _cells_serial
        cells(buf, self.inverse_vertex_volumes, *self.periodic, out)
        return out[0] if scalar else out

    def _run_deposit(self, positions, values, parallel):
        chunks = numba.get_num_threads() if parallel else 1
        buf = self._buffer(chunks, values.shape[1])
        kernel = _deposit_parallel if parallel else _deposit_serial
        kernel(positions, values, *self.grid.faces, *self.lookups, *self.periodic, buf)
        return buf

    def _inputs(self, positions, values):
        positions = np.ascontiguousarray(positions, dtype=np.float64).reshape(-1, 3)
        values = np.asarray(values, dtype=np.float64)
        values = np.ascontiguousarray(as_rows(values) if values.ndim
                                      else np.full((positions.shape[0], 1), float(values)))
        if values.shape[0] != positions.shape[0]:
            raise ValueError(f"values: {values.shape[0]} rows for {positions.shape[0]} "
                             f"particle positions")
        if not np.all(np.isfinite(positions)):
            bad = int(np.flatnonzero(~np.isfinite(positions).all(axis=1))[0])
            raise ValueError(f"positions[{bad}] = {positions[bad].tolist()} m is not finite")
        return positions, values, self._use_parallel(positions.shape[0])


def sphere_volumes(radii):
    """Sphere volumes ``4/3 pi r^3`` [m^3] of radii [m]."""
    r = np.asarray(radii, dtype=np.float64)
    return (4.0 / 3.0 * np.pi) * (r * r * r)  # (r ** 3 calls pow: 14 x slower)


def solids_fraction(deposition, positions, radii):
    """Cell solids fraction eps_s [-] of spheres of ``radii`` [m] at ``positions`` [m]."""
    positions = np.asarray(positions, dtype=np.float64).reshape(-1, 3)
    volumes = np.broadcast_to(sphere_volumes(radii), positions.shape[:1])
    return deposition.deposit(positions, volumes)


def fluid_fraction(deposition, positions, radii, minimum=None):
    """Cell fluid fraction ``eps_f = 1 - eps_s`` [-], shape ``(nx, ny, nz)``.

    ``minimum`` (e.g. 0.3) clips eps_f from below, which breaks exact volume conservation;
    the default ``None`` returns the conservative, unclipped value (it can drop below the
    packing limit, even below 0, when cells are smaller than about 1.5 particle diameters:
    see ``coupling.guidance``).
    """
    eps = 1.0 - solids_fraction(deposition, positions, radii)
    if minimum is not None:
        np.maximum(eps, float(minimum), out=eps)
    return eps


def force_density(deposition, positions, forces):
    """Cell force density [N/m^3], shape ``(3, nx, ny, nz)``, of per-particle ``forces`` [N].

    The fluid momentum source of the drag is *minus* this when ``forces`` are the drag forces
    on the particles (``f_p = (1/V) sum F_drag``, models.md 3.2 enters as ``-f_p``).
    """
    forces = np.asarray(forces, dtype=np.float64).reshape(-1, 3)
    return deposition.deposit(positions, forces)
