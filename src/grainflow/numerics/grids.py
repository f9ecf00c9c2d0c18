"""Structured, per-axis stretched (tensor-product) grids for cell-centred finite volumes.

A grid is three 1-D arrays of *face* coordinates ``x_faces, y_faces, z_faces`` [m], strictly
increasing. Cell ``(i, j, k)`` spans ``[x_faces[i], x_faces[i+1]] x ...``; its centre is the
midpoint ``x_i = (x_{i-1/2} + x_{i+1/2}) / 2`` and its width ``dx_i = x_{i+1/2} - x_{i-1/2}``.

Periodicity is *not* a property of the grid: it belongs to the boundary conditions of a field
(``grainflow.numerics.boundaries``). Ghost-cell geometry (used by halos and operators) is
provided here for both cases by ``extended_centers`` / ``extended_widths``:

* non-periodic side: ghost cells mirror the interior cells about the boundary face,
  ``dx_{-k} = dx_{k-1}`` and ``x_{-k} = 2 x_{face} - x_{k-1}`` (k = 1..halo), so the boundary
  face lies exactly midway between the first interior centre and the first ghost centre;
* periodic axis: ghost cells are copies of the wrapped cells shifted by the box length.

Per-axis stretching laws (each a small frozen dataclass with ``faces()``):

* ``Uniform(lower, upper, cells)``
* ``Geometric(lower, cells, ratio, first_width=... | upper=...)``:
  ``dx_i = dx_0 r^i``, ``L = dx_0 (r^n - 1)/(r - 1)``
* ``Tanh(lower, upper, cells, beta, side)``: two-sided wall clustering
  ``x(s) = x_lo + L/2 (1 + tanh(beta (2 s - 1)) / tanh(beta))``, ``s = i / n``
  (one-sided variants ``side="lower"|"upper"``)
* ``WallRefined(lower, upper, cells, first_width, uniform_cells, wall)``: the sediment-channel
  grid, ``uniform_cells`` cells of width ``first_width`` next to the wall, then geometric growth
  ``dx = h0 r^k`` (k = 1, 2, ...) with ``r`` solved so the cells fill the axis exactly
* ``Nodes(faces)``: explicit face coordinates.

Short names in the code: ``n`` cells on an axis, ``h0`` first width [m], ``r`` growth ratio [-].
"""

from __future__ import annotations

import dataclasses
import functools
import math

import numpy as np

#: Allowed range of a geometric growth ratio ``r`` (adjacent-width ratio). Beyond about 1.3 the
#: truncation error of central schemes on stretched grids stops being second order in practice.
MIN_GROWTH_RATIO = 1.0 / 1.3
MAX_GROWTH_RATIO = 1.3
#: Allowed range of the tanh clustering parameter ``beta`` [-].
MAX_TANH_BETA = 10.0

AXES = ("x", "y", "z")


class GridError(ValueError):
    """A grid specification is invalid; the message names key, value, unit and allowed range."""


def _error(key, value, unit, allowed):
    return GridError(f"{key} = {value!r} {unit}: {allowed}".replace("  ", " "))


def _check_cells(key, n):
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
        raise _error(key, n, "", "allowed an integer >= 1")
    return int(n)


def _check_finite(key, value, unit="m"):
    if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)) \
            or not math.isfinite(value):
        raise _error(key, value, unit, "expected a finite number")
    return float(value)


def _check_ratio(key, r):
    r = _check_finite(key, r, "")
    if not MIN_GROWTH_RATIO <= r <= MAX_GROWTH_RATIO:
        raise _error(key, r, "(growth ratio)",
                     f"allowed {MIN_GROWTH_RATIO:.4f} <= ratio <= {MAX_GROWTH_RATIO}")
    return r


def check_faces(faces, key="faces"):
    """Validate 1-D face coordinates [m]: at least 2, finite, strictly increasing.

    Returns a read-only contiguous float64 copy.
    """
    arr = np.array(faces, dtype=np.float64, copy=True).reshape(-1) if np.ndim(faces) <= 1 \
        else None
    if arr is None:
        raise _error(key, f"array of shape {np.shape(faces)}", "m", "expected a 1-D array")
    if arr.size < 2:
        raise _error(key, arr.tolist(), "m", "need at least 2 faces (1 cell)")
    bad = np.flatnonzero(~np.isfinite(arr))
    if bad.size:
        raise _error(f"{key}[{bad[0]}]", float(arr[bad[0]]), "m", "expected a finite number")
    widths = np.diff(arr)
    bad = np.flatnonzero(widths <= 0.0)
    if bad.size:
        i = bad[0]
        raise _error(f"{key}[{i + 1}]", float(arr[i + 1]), "m",
                     f"faces must increase strictly (previous face {key}[{i}] = "
                     f"{float(arr[i])!r} m, cell width {float(widths[i])!r} m must be > 0)")
    arr.setflags(write=False)
    return arr


# --------------------------------------------------------------------------- axis laws


@dataclasses.dataclass(frozen=True)
class Uniform:
    """Uniform spacing ``dx = (upper - lower) / cells`` [m]."""

    lower: float
    upper: float
    cells: int

    def faces(self, key="axis"):
        lo = _check_finite(f"{key}.lower", self.lower)
        hi = _check_finite(f"{key}.upper", self.upper)
        n = _check_cells(f"{key}.cells", self.cells)
        if hi <= lo:
            raise _error(f"{key}.upper", hi, "m", f"must be > lower = {lo!r} m")
        f = lo + (hi - lo) * np.arange(n + 1) / n
        f[-1] = hi
        return f


@dataclasses.dataclass(frozen=True)
class Geometric:
    """Geometric stretching ``dx_i = h0 r^i`` (i = 0..n-1) from ``lower``.

    Give exactly one of ``first_width`` ``h0`` [m] (then ``upper = lower + h0 (r^n-1)/(r-1)``)
    or ``upper`` [m] (then ``h0 = L (r-1)/(r^n-1)``, ``h0 = L/n`` for ``r = 1``).
    ``ratio`` r [-] in [1/1.3, 1.3]; r < 1 clusters cells at ``upper``.
    """

    lower: float
    cells: int
    ratio: float
    first_width: float | None = None
    upper: float | None = None

    def faces(self, key="axis"):
        lo = _check_finite(f"{key}.lower", self.lower)
        n = _check_cells(f"{key}.cells", self.cells)
        r = _check_ratio(f"{key}.ratio", self.ratio)
        if (self.first_width is None) == (self.upper is None):
            raise GridError(f"{key}: give exactly one of first_width [m] or upper [m] "
                            f"(got first_width = {self.first_width!r}, upper = {self.upper!r})")
        powers = r ** np.arange(n)
        if self.first_width is not None:
            h0 = _check_finite(f"{key}.first_width", self.first_width)
            if h0 <= 0.0:
                raise _error(f"{key}.first_width", h0, "m", "allowed > 0")
        else:
            hi = _check_finite(f"{key}.upper", self.upper)
            if hi <= lo:
                raise _error(f"{key}.upper", hi, "m", f"must be > lower = {lo!r} m")
            h0 = (hi - lo) / powers.sum()
        f = np.empty(n + 1)
        f[0] = lo
        f[1:] = lo + h0 * np.cumsum(powers)
        if self.upper is not None:
            f[-1] = float(self.upper)
        return f


@dataclasses.dataclass(frozen=True)
class Tanh:
    """Hyperbolic-tangent clustering with parameter ``beta`` [-] in (0, 10].

    ``side="both"``: ``x(s) = lo + L/2 (1 + tanh(beta (2s-1)) / tanh(beta))`` (both walls);
    ``side="lower"``: ``x(s) = lo + L (1 + tanh(beta (s-1)) / tanh(beta))``;
    ``side="upper"``: ``x(s) = lo + L tanh(beta s) / tanh(beta)``; ``s = i / n``.
    Larger ``beta`` clusters more strongly. Reference: Vinokur (1983), J. Comput. Phys. 50.
    """

    lower: float
    upper: float
    cells: int
    beta: float
    side: str = "both"

    def faces(self, key="axis"):
        lo = _check_finite(f"{key}.lower", self.lower)
        hi = _check_finite(f"{key}.upper", self.upper)
        n = _check_cells(f"{key}.cells", self.cells)
        b = _check_finite(f"{key}.beta", self.beta, "")
        if hi <= lo:
            raise _error(f"{key}.upper", hi, "m", f"must be > lower = {lo!r} m")
        if not 0.0 < b <= MAX_TANH_BETA:
            raise _error(f"{key}.beta", b, "", f"allowed 0 < beta <= {MAX_TANH_BETA}")
        s = np.arange(n + 1) / n
        length = hi - lo
        if self.side == "both":
            f = lo + 0.5 * length * (1.0 + np.tanh(b * (2.0 * s - 1.0)) / math.tanh(b))
        elif self.side == "lower":
            f = lo + length * (1.0 + np.tanh(b * (s - 1.0)) / math.tanh(b))
        elif self.side == "upper":
            f = lo + length * np.tanh(b * s) / math.tanh(b)
        else:
            raise _error(f"{key}.side", self.side, "", "allowed 'both', 'lower', 'upper'")
        f[0], f[-1] = lo, hi
        return f

    @classmethod
    def with_first_width(cls, lower, upper, cells, first_width, side="both"):
        """The law whose first cell at the clustered wall(s) is ``first_width`` [m]: beta
        solved by bisection on ``(0, MAX_TANH_BETA]`` (the first width falls monotonically
        with beta from ``L / cells`` at beta -> 0).

        Raises
        ------
        GridError
            When ``first_width`` is not in ``[w(MAX_TANH_BETA), L / cells)``.
        """
        length = float(upper) - float(lower)

        def first(beta):
            f = cls(lower, upper, cells, beta, side).faces()
            return f[1] - f[0] if side != "upper" else f[-1] - f[-2]

        widest, narrowest = length / cells, first(MAX_TANH_BETA)
        if not narrowest <= first_width < widest:
            raise _error("first_width", first_width, "m",
                         f"allowed {float(narrowest):.4g} <= first_width < L / cells = "
                         f"{widest:.4g} m for {cells} cells clustered at {side!r}")
        lo, hi = 1e-6, MAX_TANH_BETA
        for _ in range(200):
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if first(mid) > first_width else (lo, mid)
            if hi - lo < 1e-13:
                break
        return cls(lower, upper, cells, 0.5 * (lo + hi), side)


def solve_growth_ratio(length, first_width, cells):
    """Ratio r [-] with ``first_width * sum_{k=1..cells} r^k = length`` (bisection).

    Raises GridError when no r in [1, 1.3] fits (the cells would have to shrink, or grow faster).
    """
    h0, m = first_width, cells

    def total(r):
        return h0 * m if r == 1.0 else h0 * r * (r ** m - 1.0) / (r - 1.0)

    if total(1.0) > length * (1.0 + 1e-12):
        raise GridError(
            f"growing part length = {length!r} m: needs >= {m} * first_width = {h0 * m!r} m "
            f"(growth ratio would be < 1; use fewer cells or a smaller first_width)")
    if total(MAX_GROWTH_RATIO) < length:
        raise GridError(
            f"growing part length = {length!r} m: {m} cells growing from first_width = {h0!r} m "
            f"reach only {total(MAX_GROWTH_RATIO)!r} m at the maximum growth ratio "
            f"{MAX_GROWTH_RATIO} (use more cells or a larger first_width)")
    lo, hi = 1.0, MAX_GROWTH_RATIO
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if total(mid) < length:
            lo = mid
        else:
            hi = mid
        if hi - lo < 1e-15:
            break
    return 0.5 * (lo + hi)


@dataclasses.dataclass(frozen=True)
class WallRefined:
    """Sediment-channel grid: ``uniform_cells`` cells of ``first_width`` h0 [m] at the wall,
    then geometric growth ``dx = h0 r^k`` (k = 1..cells-uniform_cells) to the far side.

    ``r`` is solved from ``N h0 + h0 sum_{k=1..m} r^k = L`` and must lie in [1, 1.3].
    ``wall="lower"`` (default) refines next to ``lower``, ``"upper"`` next to ``upper``.
    Example (dissertation sediment channel): first 20 cells of 0.2 mm above the bed.
    """

    lower: float
    upper: float
    cells: int
    first_width: float
    uniform_cells: int
    wall: str = "lower"

    def growth_ratio(self, key="axis"):
        lo = _check_finite(f"{key}.lower", self.lower)
        hi = _check_finite(f"{key}.upper", self.upper)
        n = _check_cells(f"{key}.cells", self.cells)
        h0 = _check_finite(f"{key}.first_width", self.first_width)
        nu = self.uniform_cells
        if isinstance(nu, bool) or not isinstance(nu, (int, np.integer)) or not 0 <= nu <= n:
            raise _error(f"{key}.uniform_cells", nu, "", f"allowed an integer 0..cells = {n}")
        if hi <= lo:
            raise _error(f"{key}.upper", hi, "m", f"must be > lower = {lo!r} m")
        if h0 <= 0.0:
            raise _error(f"{key}.first_width", h0, "m", "allowed > 0")
        if self.wall not in ("lower", "upper"):
            raise _error(f"{key}.wall", self.wall, "", "allowed 'lower', 'upper'")
        rest = (hi - lo) - nu * h0
        m = n - nu
        if m == 0:
            if abs(rest) > 1e-9 * (hi - lo):
                raise _error(f"{key}.first_width", h0, "m",
                             f"with uniform_cells = cells = {n} must equal L/cells = "
                             f"{(hi - lo) / n!r} m")
            return 1.0
        if rest <= 0.0:
            raise _error(f"{key}.first_width", h0, "m",
                         f"uniform_cells * first_width = {nu * h0!r} m must be < "
                         f"L = {hi - lo!r} m")
        try:
            return solve_growth_ratio(rest, h0, m)
        except GridError as exc:
            raise GridError(f"{key}: {exc}") from None

    def faces(self, key="axis"):
        r = self.growth_ratio(key)
        lo, hi, h0 = float(self.lower), float(self.upper), float(self.first_width)
        nu, m = int(self.uniform_cells), int(self.cells) - int(self.uniform_cells)
        widths = np.concatenate([np.full(nu, h0), h0 * r ** np.arange(1, m + 1)])
        if self.wall == "upper":
            widths = widths[::-1]
        f = np.empty(widths.size + 1)
        f[0] = lo
        f[1:] = lo + np.cumsum(widths)
        f[-1] = hi
        return f


@dataclasses.dataclass(frozen=True, eq=False)
class Nodes:
    """Explicit face (node) coordinates [m], strictly increasing."""

    coordinates: object

    def faces(self, key="axis"):
        return np.asarray(self.coordinates, dtype=np.float64)


def axis_faces(spec, key="axis"):
    """Face coordinates [m] of one axis from a law object or an explicit 1-D array."""
    if hasattr(spec, "faces"):
        return check_faces(spec.faces(key), key)
    return check_faces(spec, key)


# --------------------------------------------------------------------------- the grid


@dataclasses.dataclass(frozen=True, eq=False)
class StructuredGrid:
    """Tensor-product grid of hexahedral cells from per-axis face coordinates [m].

    Parameters
    ----------
    x_faces, y_faces, z_faces : array_like
        Strictly increasing face coordinates [m], ``n_a + 1`` per axis.

    Notes
    -----
    Cell ``(i, j, k)`` has volume ``V = dx_i dy_j dz_k`` [m^3]; face areas are
    ``A_x = dy_j dz_k`` etc. [m^2]. All arrays are read-only float64.
    """

    x_faces: np.ndarray
    y_faces: np.ndarray
    z_faces: np.ndarray

    def __post_init__(self):
        for name in ("x_faces", "y_faces", "z_faces"):
            object.__setattr__(self, name, check_faces(getattr(self, name), name))

    # -- constructors
    @classmethod
    def uniform(cls, lower, upper, shape):
        """Uniform grid of ``shape = (nx, ny, nz)`` cells on the box ``[lower, upper]`` [m]."""
        lower, upper, shape = _triple(lower, "lower"), _triple(upper, "upper"), \
            _triple(shape, "shape")
        return cls(*(Uniform(lower[a], upper[a], shape[a]).faces(f"{AXES[a]}")
                     for a in range(3)))

    @classmethod
    def stretched(cls, x, y, z):
        """Grid from one law per axis (``Uniform``, ``Geometric``, ``Tanh``, ``WallRefined``,
        ``Nodes``) or explicit 1-D face arrays [m]."""
        return cls(axis_faces(x, "x"), axis_faces(y, "y"), axis_faces(z, "z"))

    # -- basic geometry
    @property
    def faces(self):
        """Face coordinates per axis [m]: ``(x_faces, y_faces, z_faces)``."""
        return (self.x_faces, self.y_faces, self.z_faces)

    @property
    def shape(self):
        """Number of cells ``(nx, ny, nz)``."""
        return tuple(f.size - 1 for f in self.faces)

    @property
    def num_cells(self):
        return int(np.prod(self.shape))

    @property
    def lower(self):
        return np.array([f[0] for f in self.faces])

    @property
    def upper(self):
        return np.array([f[-1] for f in self.faces])

    @property
    def lengths(self):
        """Box edge lengths [m]."""
        return self.upper - self.lower

    @functools.cached_property
    def centers(self):
        """Cell-centre coordinates per axis [m], ``x_i = (x_{i-1/2} + x_{i+1/2}) / 2``."""
        return tuple(_ro(0.5 * (f[1:] + f[:-1])) for f in self.faces)

    @functools.cached_property
    def widths(self):
        """Cell widths per axis [m], ``dx_i = x_{i+1/2} - x_{i-1/2}``."""
        return tuple(_ro(np.diff(f)) for f in self.faces)

    @functools.cached_property
    def center_spacing(self):
        """Distances between neighbouring centres per axis [m], ``x_{i+1} - x_i`` (n-1 each)."""
        return tuple(_ro(np.diff(c)) for c in self.centers)

    def face_area(self, axis):
        """Areas [m^2] of the faces normal to ``axis``, shape ``n`` with ``n[axis] + 1``
        (a read-only broadcast view)."""
        w = self.widths
        a = [w[b] for b in range(3) if b != axis]
        area2d = np.multiply.outer(a[0], a[1])
        area = np.expand_dims(area2d, axis)
        shape = list(self.shape)
        shape[axis] += 1
        return np.broadcast_to(area, tuple(shape))

    @property
    def face_areas(self):
        """``(A_x, A_y, A_z)`` [m^2], see ``face_area``."""
        return tuple(self.face_area(a) for a in range(3))

    @functools.cached_property
    def cell_volumes(self):
        """Cell volumes ``dx_i dy_j dz_k`` [m^3], shape ``(nx, ny, nz)``."""
        w = self.widths
        return _ro(np.multiply.outer(np.multiply.outer(w[0], w[1]), w[2]))

    @property
    def total_volume(self):
        """Box volume [m^3] (= sum of cell volumes to round-off)."""
        return float(np.prod(self.lengths))

    def growth_ratios(self, axis):
        """Adjacent-width ratios ``dx_{i+1} / dx_i`` [-] along ``axis``."""
        w = self.widths[axis]
        return w[1:] / w[:-1]

    # -- ghost geometry
    def extended_widths(self, axis, halo, periodic=False):
        """Widths [m] including ``halo`` ghost cells per side (mirrored, or wrapped if periodic)."""
        w = self.widths[axis]
        _check_halo_fits(w.size, halo, periodic)
        if halo == 0:
            return w.copy()
        if periodic:
            lo, hi = w[-halo:], w[:halo]
        else:
            lo, hi = w[:halo][::-1], w[-halo:][::-1]
        return np.concatenate([lo, w, hi])

    def extended_centers(self, axis, halo, periodic=False):
        """Centre coordinates [m] including ``halo`` ghost cells per side.

        Non-periodic: ``x_{-k} = 2 x_{lo} - x_{k-1}`` (mirror about the boundary face);
        periodic: ``x_{-k} = x_{n-k} - L``.
        """
        c = self.centers[axis]
        f = self.faces[axis]
        _check_halo_fits(c.size, halo, periodic)
        if halo == 0:
            return c.copy()
        if periodic:
            length = f[-1] - f[0]
            lo, hi = c[-halo:] - length, c[:halo] + length
        else:
            lo = (2.0 * f[0] - c[:halo])[::-1]
            hi = (2.0 * f[-1] - c[-halo:])[::-1]
        return np.concatenate([lo, c, hi])

    def __repr__(self):
        return (f"StructuredGrid(shape={self.shape}, lower={self.lower.tolist()}, "
                f"upper={self.upper.tolist()})")


def cell_plane_mean(values, grid, axis, position):
    """Area-weighted mean of a cell field over the layer of cells normal to ``axis`` that
    contains ``position``.

        f_plane = sum_{b,c} f_{j,b,c} A_{b,c} / sum_{b,c} A_{b,c},    A_{b,c} = dx_b dx_c

    with ``j`` the layer with ``faces[j] < position <= faces[j + 1]`` on ``axis`` and ``b, c``
    the cells of the other two axes (their face areas ``A`` [m^2]). The layer's cell values
    are averaged as they are, without interpolation to ``position`` between neighbouring
    layers; a position on an inner face belongs to the layer below it, one on or beyond the
    grid's first or last face to the first or last layer.

    Parameters
    ----------
    values : numpy.ndarray
        Cell field of shape ``grid.shape`` (any unit, e.g. a pressure [Pa]).
    grid : StructuredGrid
        The field's grid.
    axis : int
        Normal of the plane (0, 1, 2 for x, y, z).
    position : float
        Coordinate on ``axis`` [m].

    Returns
    -------
    float
        The plane mean, in the unit of ``values``.
    """
    faces = grid.faces[axis]
    layer = int(np.clip(np.searchsorted(faces, position) - 1, 0, faces.size - 2))
    plane = np.take(values, layer, axis=axis)
    others = [b for b in range(3) if b != axis]
    area = np.multiply.outer(grid.widths[others[0]], grid.widths[others[1]])
    return float(np.sum(plane * area) / np.sum(area))


def _check_halo_fits(n, halo, periodic):
    if isinstance(halo, bool) or not isinstance(halo, (int, np.integer)) or halo < 0:
        raise _error("halo", halo, "cells", "allowed an integer >= 0")
    if halo > n:
        raise _error("halo", halo, "cells",
                     f"allowed <= {n} (cells on the axis{', periodic' if periodic else ''})")


def _triple(value, key):
    arr = np.atleast_1d(np.asarray(value))
    if arr.shape != (3,):
        raise _error(key, value, "", "expected 3 values (x, y, z)")
    return [v.item() for v in arr]


def _ro(a):
    a = np.ascontiguousarray(a, dtype=np.float64)
    a.setflags(write=False)
    return a
