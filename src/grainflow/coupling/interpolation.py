"""Trilinear interpolation of cell-centred fields to particle positions (models.md 3.3).

On each axis the particle coordinate x is bracketed by two sample coordinates
``c_i <= x < c_{i+1}`` (cell centres, or ghost centres), ``t = (x - c_i) / (c_{i+1} - c_i)``,
and the value is the tensor product of the 1-D linear interpolants::

    phi(x) = sum_{a,b,c in {0,1}} w_a(t_x) w_b(t_y) w_c(t_z) phi_{i+a, j+b, k+c},
    w_0(t) = 1 - t,  w_1(t) = t.

It is exact for every field that is linear in each coordinate (a + b.x, and also xy, xyz
products) on any stretched grid, wherever the brackets are interior or extrapolated linearly.

Treatment outside the range of cell centres (between a boundary face and the first centre):

* **periodic** axis: positions are wrapped into ``[lower, upper)`` and the samples are
  extended by one wrapped cell per side (``c_{-1} = c_{n-1} - L``, ``c_n = c_0 + L``), so
  every position is bracketed;
* wall axis, ``wall="extrapolate"`` (default for bare arrays): the first (last) two centres are
  used with t < 0 (t > 1), i.e. linear extrapolation; exact for linear fields, but it does not
  know the boundary condition (a no-slip wall value is *not* reproduced);
* wall axis, ``wall="clamp"``: t is clipped to [0, 1], constant (zeroth-order) extension;
  bounded (keeps eps_f in [min, max] of the samples), first order near the wall;
* a :class:`~grainflow.numerics.fields.Field` with a halo: the ghost cells (filled by the
  caller with the field's boundary conditions, ``numerics.boundaries.fill_halo``) are used as
  samples at the mirrored ghost centres, so a Dirichlet ghost ``2 u_w - u_0`` gives exactly
  ``u_w`` on the wall face. This is the physically preferred choice for velocity.

Positions outside the box on a wall axis (soft-sphere overlap with a wall) are clamped onto the
wall face first, in every mode.

Kernel-local names: ``c`` sample coordinates [m], ``t`` local coordinate [-], ``mode`` per axis
0 = bracket and extrapolate, 1 = bracket and clamp t, 2 = periodic (wrap first).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from grainflow.coupling._search import find_interval, interval_table
from grainflow.numerics.compile import parallel_and_serial, runs_parallel
from grainflow.numerics.fields import Field
from grainflow.numerics.grids import StructuredGrid

EXTRAPOLATE, CLAMP, PERIODIC = 0, 1, 2
WALL_MODES = {"extrapolate": EXTRAPOLATE, "clamp": CLAMP}


@njit(cache=True, inline="always")
def bracket(x, c, table, mode, lower, upper):
    """Lower sample index ``i``, upper index ``i1`` and local coordinate ``t`` of ``x`` [m]
    among the increasing sample coordinates ``c`` with bin ``table`` over [lower, upper]
    (``coupling._search``; see the module docstring for ``mode``)."""
    if mode == PERIODIC:
        if not lower <= x < upper:  # rarely taken (a modulo on every call cost ~15 %)
            length = upper - lower
            x -= length * math.floor((x - lower) / length)
            if x >= upper:
                x = lower
    elif x < lower:
        x = lower
    elif x > upper:
        x = upper
    if c.size == 1:
        return 0, 0, 0.0
    a = find_interval(x, c, table, lower, upper)
    t = (x - c[a]) / (c[a + 1] - c[a])
    if mode != EXTRAPOLATE:
        t = min(max(t, 0.0), 1.0)
    return a, a + 1, t


def _interpolate(positions, cx, cy, cz, tx_, ty_, tz_, modes, lower, upper, values, out):
    """``out[p, q] = trilinear interpolant of values[q]`` (samples at ``cx x cy x cz``)."""
    m = values.shape[0]
    for p in prange(positions.shape[0]):
        i, i1, tx = bracket(positions[p, 0], cx, tx_, modes[0], lower[0], upper[0])
        j, j1, ty = bracket(positions[p, 1], cy, ty_, modes[1], lower[1], upper[1])
        k, k1, tz = bracket(positions[p, 2], cz, tz_, modes[2], lower[2], upper[2])
        for q in range(m):
            s = 0.0
            for a in range(2):
                ia = i + a * (i1 - i)
                wa = a * tx + (1 - a) * (1.0 - tx)
                for b in range(2):
                    jb = j + b * (j1 - j)
                    wab = wa * (b * ty + (1 - b) * (1.0 - ty))
                    for e in range(2):
                        ke = k + e * (k1 - k)
                        s += wab * (e * tz + (1 - e) * (1.0 - tz)) * values[q, ia, jb, ke]
            out[p, q] = s


_interpolate_parallel, _interpolate_serial = parallel_and_serial(_interpolate, cache=True)


def _periodic_triple(periodic):
    return tuple(bool(v) for v in np.broadcast_to(np.asarray(periodic, dtype=bool), (3,)))


class Interpolator:
    """Trilinear interpolation of cell-centred fields on ``grid`` to particle positions.

    Parameters
    ----------
    grid : StructuredGrid
    periodic : sequence of 3 bool
        Periodic axes.
    wall : {"extrapolate", "clamp"}
        Treatment of bare arrays between a wall and the first cell centre (module docstring);
        fields with a halo always use their ghost cells on wall axes.
    parallel : bool or None
        Force parallel/serial kernels; None picks by particle count.

    Call ``interpolator(field, positions)`` with ``field`` a :class:`Field`, an array of shape
    ``(nx, ny, nz)`` (returns ``(N,)``) or ``(m, nx, ny, nz)`` (returns ``(N, m)``), positions
    ``(N, 3)`` [m].
    """

    def __init__(self, grid, periodic=(False, False, False), wall="extrapolate", parallel=None):
        if not isinstance(grid, StructuredGrid):
            raise TypeError(f"grid must be a StructuredGrid, got {type(grid).__name__}")
        if wall not in WALL_MODES:
            raise ValueError(f"wall = {wall!r}: allowed {', '.join(WALL_MODES)}")
        self.grid = grid
        self.periodic = _periodic_triple(periodic)
        self.wall = wall
        self.parallel = parallel
        self.lower = np.ascontiguousarray(grid.lower, dtype=np.float64)
        self.upper = np.ascontiguousarray(grid.upper, dtype=np.float64)
        wall_mode = WALL_MODES[wall]
        self._bare_modes = np.array([PERIODIC if p else wall_mode for p in self.periodic],
                                    dtype=np.int64)
        self._bare_coords = tuple(np.ascontiguousarray(
            grid.extended_centers(a, 1, True) if self.periodic[a] else grid.centers[a])
            for a in range(3))
        self._halo_modes = np.array([PERIODIC if p else EXTRAPOLATE for p in self.periodic],
                                    dtype=np.int64)
        self._halo_coords = tuple(np.ascontiguousarray(
            grid.extended_centers(a, 1, self.periodic[a])) for a in range(3))
        self._bare_tables = tuple(interval_table(c, lo, hi) for c, lo, hi in zip(
            self._bare_coords, self.lower, self.upper))
        self._halo_tables = tuple(interval_table(c, lo, hi) for c, lo, hi in zip(
            self._halo_coords, self.lower, self.upper))

    def samples(self, field):
        """``(values (m, ...), coordinates, bin tables, modes, scalar)`` used for ``field``."""
        if isinstance(field, Field):
            if field.grid is not self.grid and field.grid.shape != self.grid.shape:
                raise ValueError(f"{field.name}: grid shape {field.grid.shape} differs from the "
                                 f"interpolator's {self.grid.shape}")
            if field.halo >= 1:
                h = field.halo - 1
                sl = (slice(None),) + tuple(slice(h, h + n + 2) for n in self.grid.shape)
                return (np.ascontiguousarray(field.data[sl]), self._halo_coords,
                        self._halo_tables, self._halo_modes, field.components == 1)
            field = field.interior
        values = np.asarray(field, dtype=np.float64)
        scalar = values.ndim == 3
        if scalar:
            values = values[None]
        if values.ndim != 4 or values.shape[1:] != self.grid.shape:
            raise ValueError(f"field shape {np.shape(field)}: expected {self.grid.shape} or "
                             f"(components,) + {self.grid.shape}")
        pad = [(0, 0)] + [(1, 1) if p else (0, 0) for p in self.periodic]
        if any(self.periodic):
            values = np.pad(values, pad, mode="wrap")
        return (np.ascontiguousarray(values), self._bare_coords, self._bare_tables,
                self._bare_modes, scalar)

    def __call__(self, field, positions, out=None):
        values, coords, tables, modes, scalar = self.samples(field)
        positions = np.ascontiguousarray(positions, dtype=np.float64).reshape(-1, 3)
        if not np.all(np.isfinite(positions)):
            bad = int(np.flatnonzero(~np.isfinite(positions).all(axis=1))[0])
            raise ValueError(f"positions[{bad}] = {positions[bad].tolist()} m is not finite")
        shape = (positions.shape[0], values.shape[0])
        if out is None:
            out = np.empty(shape)
        elif out.shape != shape:
            raise ValueError(f"out shape {out.shape}: expected {shape}")
        parallel = self.parallel
        if parallel is None:
            parallel = runs_parallel("interpolation", positions.shape[0])
        kernel = _interpolate_parallel if parallel else _interpolate_serial
        kernel(positions, *coords, *tables, modes, self.lower, self.upper, values, out)
        return out[:, 0] if scalar else out


def interpolate(grid, field, positions, periodic=(False, False, False), wall="extrapolate"):
    """One-off trilinear interpolation (builds an :class:`Interpolator`; reuse one in loops)."""
    return Interpolator(grid, periodic, wall)(field, positions)

