"""Numba kernels of the LES subgrid models (``fluid/les.py``), fused per cell.

Same discrete definitions as the NumPy reference in ``les.py`` (module notes there):

* velocity gradient: 3-point Lagrange central derivative on the extended-centre geometry
  (``operators.gradient``), coefficients ``cm, c0, cp`` per cell and axis;
* test filter: 3-point box filter ``(w-, 1/2, w+)`` per filtered axis (``(0, 1, 0)`` on an
  axis outside ``filter_axes``), applied x, then y, then z
  (tensor product), reading the velocity halo (corners included);
* derived cell quantities (``Delta^2 |S| S_ij`` and ``<u>``) get ghost values as ``les._pad``:
  periodic wrap, or linear extrapolation to the mirrored ghost centres on walls (edge copy for
  a single cell), padding axis x, then y, then z (so edges and corners are extrapolated
  from the already padded values).

Passes of the dynamic model (two over the cells, no full-size halo arrays):

1. ``dynamic_terms_kernel``: each chunk of x sweeps its planes, keeping a ring of 3 x-planes
   of the 9 halo-1 fields ``Delta^2 |S| S_ij`` (6) and ``<u>`` (3) (per plane: gradient of u,
   ``S_ij``, ``|S|``; test filter of u with x-filtered rows in a 3-row ring, then y, then z;
   y and z ghosts; x ghost planes recomputed when periodic or extrapolated on walls). For
   each plane it then filters the 6 products ``u_i u_j`` (formed on the fly from the
   velocity halo) and the 6 terms, forms ``L_ij``, the gradient of ``<u>``, ``S_hat``,
   ``|S_hat|``, ``M_ij`` and the contractions ``L^d:M^d``, ``M^d:M^d``. The planes next to a
   chunk are recomputed by that chunk (2 extra planes per chunk).
2. ``dynamic_finish``: safe denominator, clip, ``nu_t = C Delta^2 |S|`` (the optional
   volume-weighted homogeneous average of numerator and denominator is NumPy, in between).

Ghost values on a wall x-plane are extrapolated from the already y/z-padded planes (the
reference pads x first); the two orders are equal up to round-off (linear operators on
different axes commute).

Parallel kernels split the x range into ``chunks`` contiguous blocks (one per thread), each
with its own scratch (allocated once per grid in ``geometry(...).work``, none inside the
``prange``). The scratch arrays make the drivers non-re-entrant per grid (one solver thread).
"""

from __future__ import annotations

import weakref

import numpy as np
from numba import get_num_threads, njit, prange

from grainflow.numerics.compile import parallel_and_serial, runs_parallel

__all__ = ["geometry", "smagorinsky", "dynamic", "dynamic_terms", "dynamic_from_terms",
           "denominator_floor"]


# --------------------------------------------------------------------------- geometry
class _Geometry:
    """Per-axis stencil coefficients of one grid and periodicity (read-only arrays)."""

    def __init__(self, grid, periodic, filter_axes=(0, 1, 2)):
        self.shape = tuple(int(n) for n in grid.shape)
        self.periodic = tuple(bool(p) for p in periodic)
        self.deriv, self.filt, self.modes = [], [], np.zeros(3, np.int64)
        self.extrap = np.zeros((3, 4))
        for a in range(3):
            n, per = self.shape[a], self.periodic[a]
            xe = grid.extended_centers(a, 1, per)
            hm = xe[1:n + 1] - xe[0:n]
            hp = xe[2:n + 2] - xe[1:n + 1]
            d = np.empty((n, 3))
            d[:, 0] = -hp / (hm * (hm + hp))
            d[:, 1] = (hp - hm) / (hm * hp)
            d[:, 2] = hm / (hp * (hm + hp))
            w = np.zeros((n, 3))  # (w-, w+, centre); (0, 0, 1) on an unfiltered axis
            if a in filter_axes:
                w[:, 0] = hp / (2.0 * (hm + hp))
                w[:, 1] = hm / (2.0 * (hm + hp))
                w[:, 2] = 0.5
            else:
                w[:, 2] = 1.0
            self.deriv.append(d)
            self.filt.append(w)
            c = grid.centers[a]
            if per:
                self.modes[a] = 0
            elif n >= 2:
                self.modes[a] = 1
                self.extrap[a] = (xe[0] - c[0], c[1] - c[0],
                                  xe[n + 1] - c[n - 1], c[n - 2] - c[n - 1])
            else:
                self.modes[a] = 2
        self.delta = np.ascontiguousarray(np.cbrt(grid.cell_volumes))
        self.volumes = grid.cell_volumes
        self.cells = int(np.prod(self.shape))
        self._work = {}

    def work(self, name, shape):
        """Reusable scratch array ``name`` (no fresh pages per call; not re-entrant)."""
        a = self._work.get(name)
        if a is None or a.shape != shape:
            a = self._work[name] = np.empty(shape)
        return a


_CACHE = {}


def geometry(grid, periodic, filter_axes=(0, 1, 2)):
    """Cached ``_Geometry`` of ``grid`` (by identity; grids are immutable), ``periodic`` and
    the test-filtered axes ``filter_axes``."""
    filter_axes = tuple(sorted(int(a) for a in filter_axes))
    key = (id(grid), tuple(bool(p) for p in periodic), filter_axes)
    hit = _CACHE.get(key)
    if hit is not None and hit[0]() is grid:
        return hit[1]
    if len(_CACHE) > 16:
        _CACHE.clear()
    geo = _Geometry(grid, periodic, filter_axes)
    _CACHE[key] = (weakref.ref(grid), geo)
    return geo


# --------------------------------------------------------------------------- cell helpers
@njit(cache=True, inline="always")
def _xrow_u(u, i, jr, h, wm, wc, wp, s):
    """s[q, kk] = x-filtered u_q at x index i (array), y index jr (array), z kk + h - 1."""
    nz2 = s.shape[1]
    k0 = h - 1
    for q in range(3):
        am = u[q, i - 1, jr, k0:k0 + nz2]
        a0 = u[q, i, jr, k0:k0 + nz2]
        ap = u[q, i + 1, jr, k0:k0 + nz2]
        sq = s[q]
        for kk in range(nz2):
            sq[kk] = wm * am[kk] + wc * a0[kk] + wp * ap[kk]


@njit(cache=True, inline="always")
def _xrow_dyn(u, pm, p0, pp, i, r, h, wm, wc, wp, s):
    """x-filtered row r (extended y index) of the 6 products u_i u_j (s[0:6]) and of the
    6 terms (s[6:12]) of the x-planes pm, p0, pp; i: x array index in u."""
    nz2 = s.shape[1]
    jr = r + h - 1
    k0 = h - 1
    for p in range(3):
        for q in range(p, 3):
            m = p if p == q else 2 + p + q      # 00, 11, 22 -> 0, 1, 2; 01, 02, 12 -> 3, 4, 5
            apm = u[p, i - 1, jr, k0:k0 + nz2]
            ap0 = u[p, i, jr, k0:k0 + nz2]
            app = u[p, i + 1, jr, k0:k0 + nz2]
            aqm = u[q, i - 1, jr, k0:k0 + nz2]
            aq0 = u[q, i, jr, k0:k0 + nz2]
            aqp = u[q, i + 1, jr, k0:k0 + nz2]
            sm = s[m]
            for kk in range(nz2):
                sm[kk] = (wm * (apm[kk] * aqm[kk]) + wc * (ap0[kk] * aq0[kk])
                          + wp * (app[kk] * aqp[kk]))
    for q in range(6):
        tm = pm[q, r]
        t0 = p0[q, r]
        tp = pp[q, r]
        sq = s[6 + q]
        for kk in range(nz2):
            sq[kk] = wm * tm[kk] + wc * t0[kk] + wp * tp[kk]


@njit(cache=True, inline="always")
def _grad_rows(f, c0, i, j, k0, dx, dy, dzm, dz0, dzp, ii, jj, gr):
    """gr[3 q + a, kk] = d f[c0 + q] / dx_a at array index (i, j, k0 + kk), cell (ii, jj, kk),
    for q, a in 0..2 (the layout g[i, j] = du_i/dx_j of ``operators.gradient``)."""
    nz = gr.shape[1]
    cx0, cx1, cx2 = dx[ii, 0], dx[ii, 1], dx[ii, 2]
    cy0, cy1, cy2 = dy[jj, 0], dy[jj, 1], dy[jj, 2]
    for q in range(3):
        a0 = f[c0 + q, i - 1, j, k0:k0 + nz]
        a1 = f[c0 + q, i, j, k0:k0 + nz]
        a2 = f[c0 + q, i + 1, j, k0:k0 + nz]
        b0 = f[c0 + q, i, j - 1, k0:k0 + nz]
        b2 = f[c0 + q, i, j + 1, k0:k0 + nz]
        zm = f[c0 + q, i, j, k0 - 1:k0 - 1 + nz]
        zp = f[c0 + q, i, j, k0 + 1:k0 + 1 + nz]
        g0 = gr[3 * q]
        g1 = gr[3 * q + 1]
        g2 = gr[3 * q + 2]
        for kk in range(nz):
            g0[kk] = cx0 * a0[kk] + cx1 * a1[kk] + cx2 * a2[kk]
        for kk in range(nz):
            g1[kk] = cy0 * b0[kk] + cy1 * a1[kk] + cy2 * b2[kk]
        for kk in range(nz):
            g2[kk] = dzm[kk] * zm[kk] + dz0[kk] * a1[kk] + dzp[kk] * zp[kk]


@njit(cache=True, inline="always")
def _strain_rows(gr, sr):
    """sr[0:6, kk] = S (00, 11, 22, 01, 02, 12), sr[6, kk] = |S| from gradient rows gr."""
    nz = gr.shape[1]
    for kk in range(nz):
        g00, g01, g02 = gr[0, kk], gr[1, kk], gr[2, kk]
        g10, g11, g12 = gr[3, kk], gr[4, kk], gr[5, kk]
        g20, g21, g22 = gr[6, kk], gr[7, kk], gr[8, kk]
        s00 = 0.5 * (g00 + g00)
        s11 = 0.5 * (g11 + g11)
        s22 = 0.5 * (g22 + g22)
        s01 = 0.5 * (g01 + g10)
        s02 = 0.5 * (g02 + g20)
        s12 = 0.5 * (g12 + g21)
        sr[0, kk] = s00
        sr[1, kk] = s11
        sr[2, kk] = s22
        sr[3, kk] = s01
        sr[4, kk] = s02
        sr[5, kk] = s12
        sr[6, kk] = np.sqrt(2.0 * (s00 * s00 + s11 * s11 + s22 * s22
                                   + 2.0 * (s01 * s01 + s02 * s02 + s12 * s12)))


@njit(cache=True)
def _blocks(n, chunks):
    """Start indices of ``chunks`` contiguous blocks of range(n), length chunks + 1."""
    b = np.empty(chunks + 1, np.int64)
    for c in range(chunks + 1):
        b[c] = (n * c) // chunks
    return b


# --------------------------------------------------------------------------- static model
def _smagorinsky_py(u, h, dx, dy, dz, delta, cs, out, grow, srow, chunks):
    """out = (cs Delta)^2 |S|; grow (chunks, 9, nz), srow (chunks, 7, nz): scratch."""
    nx, ny, nz = out.shape
    b = _blocks(nx, chunks)
    dzm = np.ascontiguousarray(dz[:, 0])
    dz0 = np.ascontiguousarray(dz[:, 1])
    dzp = np.ascontiguousarray(dz[:, 2])
    for c in prange(chunks):
        gr = grow[c]
        sr = srow[c]
        for ii in range(b[c], b[c + 1]):
            for jj in range(ny):
                _grad_rows(u, 0, ii + h, jj + h, h, dx, dy, dzm, dz0, dzp, ii, jj, gr)
                _strain_rows(gr, sr)
                drow = delta[ii, jj]
                orow = out[ii, jj]
                for kk in range(nz):
                    cd = cs * drow[kk]
                    orow[kk] = (cd * cd) * sr[6, kk]


# --------------------------------------------------------------------------- dynamic model
@njit(cache=True, inline="always")
def _grad_rows_planes(pm, p0, pp, c0, j, dx, dy, dzm, dz0, dzp, ii, jj, gr):
    """``_grad_rows`` of a halo-1 field held as three x-planes (i-1, i, i+1)."""
    nz = gr.shape[1]
    cx0, cx1, cx2 = dx[ii, 0], dx[ii, 1], dx[ii, 2]
    cy0, cy1, cy2 = dy[jj, 0], dy[jj, 1], dy[jj, 2]
    for q in range(3):
        a0 = pm[c0 + q, j, 1:1 + nz]
        a1 = p0[c0 + q, j, 1:1 + nz]
        a2 = pp[c0 + q, j, 1:1 + nz]
        b0 = p0[c0 + q, j - 1, 1:1 + nz]
        b2 = p0[c0 + q, j + 1, 1:1 + nz]
        zm = p0[c0 + q, j, 0:nz]
        zp = p0[c0 + q, j, 2:2 + nz]
        g0 = gr[3 * q]
        g1 = gr[3 * q + 1]
        g2 = gr[3 * q + 2]
        for kk in range(nz):
            g0[kk] = cx0 * a0[kk] + cx1 * a1[kk] + cx2 * a2[kk]
        for kk in range(nz):
            g1[kk] = cy0 * b0[kk] + cy1 * a1[kk] + cy2 * b2[kk]
        for kk in range(nz):
            g2[kk] = dzm[kk] * zm[kk] + dz0[kk] * a1[kk] + dzp[kk] * zp[kk]


@njit(cache=True)
def _ghost(lo_in, lo_in2, hi_in, hi_in2, mode, e0, e1, e2, e3):
    """(lower ghost, upper ghost) from the first two / last two interior values."""
    if mode == 0:
        return hi_in, lo_in
    if mode == 1:
        return (lo_in + (lo_in2 - lo_in) * e0 / e1, hi_in + (hi_in2 - hi_in) * e2 / e3)
    return lo_in, hi_in


@njit(cache=True)
def _plane_ghosts(pl, modes, ex):
    """y then z ghosts of one x-plane pl (m, ny+2, nz+2) as ``les._pad`` (y on interior z,
    then z on extended y)."""
    m, ey0, ez0 = pl.shape
    ny, nz = ey0 - 2, ez0 - 2
    for q in range(m):
        for k in range(1, nz + 1):
            lo, hi = _ghost(pl[q, 1, k], pl[q, 2 if ny > 1 else 1, k], pl[q, ny, k],
                            pl[q, ny - 1 if ny > 1 else ny, k], modes[1],
                            ex[1, 0], ex[1, 1], ex[1, 2], ex[1, 3])
            pl[q, 0, k] = lo
            pl[q, ny + 1, k] = hi
        for j in range(ny + 2):
            lo, hi = _ghost(pl[q, j, 1], pl[q, j, 2 if nz > 1 else 1], pl[q, j, nz],
                            pl[q, j, nz - 1 if nz > 1 else nz], modes[2],
                            ex[2, 0], ex[2, 1], ex[2, 2], ex[2, 3])
            pl[q, j, 0] = lo
            pl[q, j, nz + 1] = hi


@njit(cache=True)
def _plane_extrapolate(out, f0, f1, a, b):
    """Ghost x-plane ``out = f0 + (f1 - f0) a / b`` (``les._pad`` on a wall)."""
    m, n1, n2 = out.shape
    for q in range(m):
        for j in range(n1):
            for k in range(n2):
                out[q, j, k] = f0[q, j, k] + (f1[q, j, k] - f0[q, j, k]) * a / b


@njit(cache=True)
def _plane_prepare(u, h, ii, dx, dy, dzm, dz0, dzp, wx, wy, wzm, wzc, wzp, delta, pl, mrow_out,
                   write_smag, xr, yr, gr, sr):
    """x-plane ii of the 9 halo-1 fields: pl[0:6] = Delta^2 |S| S_ij (00, 11, 22, 01, 02, 12),
    pl[6:9] = <u> (interior y, z); |S| into mrow_out[ii] if write_smag."""
    ny, nz = delta.shape[1], delta.shape[2]
    i = ii + h
    wm, wc, wp = wx[ii, 0], wx[ii, 2], wx[ii, 1]
    # x-filtered velocity rows (extended y index r) in ring slot r % 3
    for r in range(2):
        _xrow_u(u, i, r + h - 1, h, wm, wc, wp, xr[r % 3])
    for jj in range(ny):
        j = jj + h
        _xrow_u(u, i, jj + 1 + h, h, wm, wc, wp, xr[(jj + 2) % 3])
        a0, a1, a2 = xr[jj % 3], xr[(jj + 1) % 3], xr[(jj + 2) % 3]
        vm, vc, vp = wy[jj, 0], wy[jj, 2], wy[jj, 1]
        for q in range(3):
            for kk in range(nz + 2):
                yr[q, kk] = vm * a0[q, kk] + vc * a1[q, kk] + vp * a2[q, kk]
        for q in range(3):
            prow = pl[6 + q, jj + 1]
            for kk in range(nz):
                prow[kk + 1] = (wzm[kk] * yr[q, kk] + wzc[kk] * yr[q, kk + 1]
                                + wzp[kk] * yr[q, kk + 2])
        _grad_rows(u, 0, i, j, h, dx, dy, dzm, dz0, dzp, ii, jj, gr)
        _strain_rows(gr, sr)
        drow = delta[ii, jj]
        for kk in range(nz):
            d = drow[kk]
            t = (d * d) * sr[6, kk]
            for q in range(6):
                pl[q, jj + 1, kk + 1] = t * sr[q, kk]
        if write_smag:
            mrow = mrow_out[ii, jj]
            for kk in range(nz):
                mrow[kk] = sr[6, kk]


@njit(cache=True)
def _ensure_plane(p, planes, u, h, dx, dy, dzm, dz0, dzp, wx, wy, wzm, wzc, wzp, delta, modes, ex,
                  smag, lo, hi, xr3, yr3, gr, sr):
    """Plane p (-1..nx) of the 9 halo-1 fields into ring slot (p + 3) % 3: computed for
    0 <= p < nx or periodic x (wrapped), else extrapolated from the ring (planes 0, 1 or
    nx-1, nx-2 must be there)."""
    nx = delta.shape[0]
    pl = planes[(p + 3) % 3]
    if 0 <= p < nx or modes[0] == 0:
        q = p % nx
        _plane_prepare(u, h, q, dx, dy, dzm, dz0, dzp, wx, wy, wzm, wzc, wzp, delta, pl, smag,
                       lo <= p < hi, xr3, yr3, gr, sr)
        _plane_ghosts(pl, modes, ex)
    elif modes[0] == 1:
        if p < 0:
            _plane_extrapolate(pl, planes[0 % 3], planes[1 % 3], ex[0, 0], ex[0, 1])
        else:
            _plane_extrapolate(pl, planes[(nx - 1 + 3) % 3], planes[(nx - 2 + 3) % 3],
                               ex[0, 2], ex[0, 3])
    else:       # a single non-periodic cell: edge copy
        pl[:] = planes[0]


@njit(cache=True)
def _plane_contract(u, h, ii, pm, p0, pp, dx, dy, dzm, dz0, dzp, wx, wy, wzm, wzc, wzp, delta,
                    ratio2, num, den, xr, yr, fr, gr, sr):
    """num, den of x-plane ii from the three halo-1 planes (ii-1, ii, ii+1) of the 9 fields."""
    ny, nz = delta.shape[1], delta.shape[2]
    i = ii + h
    wm, wc, wp = wx[ii, 0], wx[ii, 2], wx[ii, 1]
    # x-filtered rows (extended y index r) in ring slot r % 3
    for r in range(2):
        _xrow_dyn(u, pm, p0, pp, i, r, h, wm, wc, wp, xr[r % 3])
    for jj in range(ny):
        _xrow_dyn(u, pm, p0, pp, i, jj + 2, h, wm, wc, wp, xr[(jj + 2) % 3])
        x0, x1, x2 = xr[jj % 3], xr[(jj + 1) % 3], xr[(jj + 2) % 3]
        vm, vc, vp = wy[jj, 0], wy[jj, 2], wy[jj, 1]
        for q in range(12):
            for kk in range(nz + 2):
                yr[q, kk] = vm * x0[q, kk] + vc * x1[q, kk] + vp * x2[q, kk]
        jp = jj + 1
        # z filter of the 12 rows, then the gradient of <u> (row by row, so that
        # each loop is a simple contiguous one)
        for q in range(12):
            for kk in range(nz):
                fr[q, kk] = (wzm[kk] * yr[q, kk] + wzc[kk] * yr[q, kk + 1]
                             + wzp[kk] * yr[q, kk + 2])
        _grad_rows_planes(pm, p0, pp, 6, jp, dx, dy, dzm, dz0, dzp, ii, jj, gr)
        _strain_rows(gr, sr)
        v0r, v1r, v2r = p0[6, jp], p0[7, jp], p0[8, jp]
        drow = delta[ii, jj]
        nrow = num[ii, jj]
        erow = den[ii, jj]
        for kk in range(nz):
            kp = kk + 1
            v0, v1, v2 = v0r[kp], v1r[kp], v2r[kp]
            l00 = fr[0, kk] - v0 * v0
            l11 = fr[1, kk] - v1 * v1
            l22 = fr[2, kk] - v2 * v2
            l01 = fr[3, kk] - v0 * v1
            l02 = fr[4, kk] - v0 * v2
            l12 = fr[5, kk] - v1 * v2
            h00, h11, h22 = sr[0, kk], sr[1, kk], sr[2, kk]
            h01, h02, h12, hm = sr[3, kk], sr[4, kk], sr[5, kk], sr[6, kk]
            d = drow[kk]
            e = ((ratio2 * (d * d)) * hm)
            m00 = 2.0 * (fr[6, kk] - e * h00)
            m11 = 2.0 * (fr[7, kk] - e * h11)
            m22 = 2.0 * (fr[8, kk] - e * h22)
            m01 = 2.0 * (fr[9, kk] - e * h01)
            m02 = 2.0 * (fr[10, kk] - e * h02)
            m12 = 2.0 * (fr[11, kk] - e * h12)
            trl = (l00 + l11 + l22) / 3.0
            trm = (m00 + m11 + m22) / 3.0
            l00 -= trl
            l11 -= trl
            l22 -= trl
            m00 -= trm
            m11 -= trm
            m22 -= trm
            nrow[kk] = (l00 * m00 + l11 * m11 + l22 * m22
                        + 2.0 * (l01 * m01 + l02 * m02 + l12 * m12))
            erow[kk] = (m00 * m00 + m11 * m11 + m22 * m22
                        + 2.0 * (m01 * m01 + m02 * m02 + m12 * m12))


def _dynamic_terms_py(u, h, dx, dy, dz, wx, wy, wz, delta, modes, ex, ratio2, planes, smag,
                      num, den, ring3, yrow3, ring12, yrow12, frow, grow, srow, chunks):
    """num = L^d:M^d, den = M^d:M^d and smag = |S| per cell. Each chunk sweeps its x range
    keeping the 9 halo-1 fields (Delta^2 |S| S_ij, <u>) as a ring of 3 x-planes
    planes[c] (3, 9, ny+2, nz+2); the planes next to a chunk are recomputed (or
    extrapolated on a wall). Scratch per chunk: ring3 (3, 3, nz+2), yrow3 (3, nz+2),
    ring12 (3, 12, nz+2), yrow12 (12, nz+2), frow (12, nz), grow (9, nz), srow (7, nz)."""
    nx = delta.shape[0]
    b = _blocks(nx, chunks)
    dzm = np.ascontiguousarray(dz[:, 0])
    dz0 = np.ascontiguousarray(dz[:, 1])
    dzp = np.ascontiguousarray(dz[:, 2])
    wzm = np.ascontiguousarray(wz[:, 0])
    wzp = np.ascontiguousarray(wz[:, 1])
    wzc = np.ascontiguousarray(wz[:, 2])
    for c in prange(chunks):
        pl = planes[c]
        lo, hi = b[c], b[c + 1]
        if lo == hi:
            continue
        if lo == 0 and modes[0] != 0:
            _ensure_plane(0, pl, u, h, dx, dy, dzm, dz0, dzp, wx, wy, wzm, wzc, wzp, delta, modes,
                          ex, smag, lo, hi, ring3[c], yrow3[c], grow[c], srow[c])
            nxt = 1
            if nx > 1:
                _ensure_plane(1, pl, u, h, dx, dy, dzm, dz0, dzp, wx, wy, wzm, wzc, wzp, delta,
                              modes, ex, smag, lo, hi, ring3[c], yrow3[c], grow[c], srow[c])
                nxt = 2
            _ensure_plane(-1, pl, u, h, dx, dy, dzm, dz0, dzp, wx, wy, wzm, wzc, wzp, delta, modes,
                          ex, smag, lo, hi, ring3[c], yrow3[c], grow[c], srow[c])
        else:
            _ensure_plane(lo - 1, pl, u, h, dx, dy, dzm, dz0, dzp, wx, wy, wzm, wzc, wzp, delta,
                          modes, ex, smag, lo, hi, ring3[c], yrow3[c], grow[c], srow[c])
            _ensure_plane(lo, pl, u, h, dx, dy, dzm, dz0, dzp, wx, wy, wzm, wzc, wzp, delta, modes,
                          ex, smag, lo, hi, ring3[c], yrow3[c], grow[c], srow[c])
            nxt = lo + 1
        for ii in range(lo, hi):
            while nxt <= ii + 1:
                _ensure_plane(nxt, pl, u, h, dx, dy, dzm, dz0, dzp, wx, wy, wzm, wzc, wzp, delta,
                              modes, ex, smag, lo, hi, ring3[c], yrow3[c], grow[c], srow[c])
                nxt += 1
            _plane_contract(u, h, ii, pl[(ii + 2) % 3], pl[ii % 3], pl[(ii + 1) % 3], dx, dy,
                            dzm, dz0, dzp, wx, wy, wzm, wzc, wzp, delta, ratio2, num, den,
                            ring12[c], yrow12[c], frow[c], grow[c], srow[c])


def _dynamic_finish_py(num, den, floor, clip, lo, hi, delta, smag, coef, nu, chunks):
    """coef = num/den where den > floor else 0 (clipped to [lo, hi] if clip);
    nu = coef Delta^2 |S|."""
    nx, ny, nz = coef.shape
    b = _blocks(nx, chunks)
    for c in prange(chunks):
        for i in range(b[c], b[c + 1]):
            for j in range(ny):
                for k in range(nz):
                    dn = den[i, j, k]
                    v = num[i, j, k] / dn if dn > floor else 0.0
                    if clip:
                        v = min(max(v, lo), hi)
                    coef[i, j, k] = v
                    d = delta[i, j, k]
                    nu[i, j, k] = (v * (d * d)) * smag[i, j, k]


smagorinsky_kernel, smagorinsky_kernel_serial = parallel_and_serial(_smagorinsky_py, cache=True)
dynamic_terms_kernel, dynamic_terms_kernel_serial = parallel_and_serial(_dynamic_terms_py,
                                                                        cache=True)
dynamic_finish, dynamic_finish_serial = parallel_and_serial(_dynamic_finish_py, cache=True)


# --------------------------------------------------------------------------- drivers
def _chunks(geo):
    """(serial?, chunks) for a grid: serial builds unless ``runs_parallel("fluid-grid")``."""
    if not runs_parallel("fluid-grid", geo.cells):
        return True, 1
    return False, max(1, min(get_num_threads(), geo.shape[0]))


def _velocity(field):
    u = field.data
    if u.dtype != np.float64 or not u.flags.c_contiguous:
        u = np.ascontiguousarray(u, dtype=np.float64)
    return u


def smagorinsky(velocity_field, geo, cs):
    """Static Smagorinsky ``nu_t = (C_s Delta)^2 |S|``, shape ``(nx, ny, nz)``."""
    serial, chunks = _chunks(geo)
    dx, dy, dz = geo.deriv
    out = np.empty(geo.shape)
    kern = smagorinsky_kernel_serial if serial else smagorinsky_kernel
    kern(_velocity(velocity_field), velocity_field.halo, dx, dy, dz, geo.delta, float(cs), out,
         geo.work("grow", (chunks, 9, geo.shape[2])), geo.work("srow", (chunks, 7, geo.shape[2])),
         chunks)
    return out


def dynamic_terms(velocity_field, geo, ratio):
    """``(L^d:M^d, M^d:M^d, |S|)`` per cell, each ``(nx, ny, nz)`` (scratch arrays of
    ``geo``, overwritten by the next call)."""
    serial, chunks = _chunks(geo)
    nx, ny, nz = geo.shape
    dx, dy, dz = geo.deriv
    wx, wy, wz = geo.filt
    u = _velocity(velocity_field)
    h = velocity_field.halo
    smag = geo.work("smag", geo.shape)
    num = geo.work("num", geo.shape)
    den = geo.work("den", geo.shape)
    kern = dynamic_terms_kernel_serial if serial else dynamic_terms_kernel
    kern(u, h, dx, dy, dz, wx, wy, wz, geo.delta, geo.modes, geo.extrap, float(ratio) ** 2,
         geo.work("planes", (chunks, 3, 9, ny + 2, nz + 2)), smag, num, den,
         geo.work("ring3", (chunks, 3, 3, nz + 2)), geo.work("yrow3", (chunks, 3, nz + 2)),
         geo.work("ring12", (chunks, 3, 12, nz + 2)), geo.work("yrow12", (chunks, 12, nz + 2)),
         geo.work("frow", (chunks, 12, nz)), geo.work("grow", (chunks, 9, nz)),
         geo.work("srow", (chunks, 7, nz)), chunks)
    return num, den, smag


def dynamic(velocity_field, geo, clip, ratio, axes, tiny=1e-12, want_coefficient=True):
    """``(C, nu_t)`` of the dynamic model (definitions of ``les.dynamic_smagorinsky_*``);
    with ``want_coefficient=False`` C is a scratch array of ``geo`` (overwritten by the next
    call) and only nu_t is freshly allocated."""
    num, den, smag = dynamic_terms(velocity_field, geo, ratio)
    if axes:
        w = geo.volumes
        wsum = np.sum(w, axis=axes, keepdims=True)
        num = np.ascontiguousarray(np.broadcast_to(
            np.sum(num * w, axis=axes, keepdims=True) / wsum, geo.shape))
        den = np.ascontiguousarray(np.broadcast_to(
            np.sum(den * w, axis=axes, keepdims=True) / wsum, geo.shape))
    floor = denominator_floor(float(np.max(den)) if den.size else 0.0, tiny)
    return dynamic_from_terms(num, den, smag, geo, clip, floor, want_coefficient)


def denominator_floor(largest, tiny=1e-12):
    """The safe denominator of the dynamic coefficient: ``tiny`` times the largest
    ``<M:M>_h`` of the grid (``largest``), at least the smallest positive double."""
    return max(float(tiny) * float(largest), np.finfo(np.float64).tiny)


def dynamic_from_terms(num, den, smag, geo, clip, floor, want_coefficient=True):
    """``(C, nu_t)`` from the averaged ``L^d:M^d`` (``num``) and ``M^d:M^d`` (``den``) and
    ``|S|`` (``smag``), each ``geo.shape``: ``C = num / den`` where ``den > floor`` (else
    0), clipped to ``clip``, and ``nu_t = C Delta^2 |S|`` [m^2/s]."""
    lo, hi = (0.0, 0.0) if clip is None else (float(clip[0]), float(clip[1]))
    serial, chunks = _chunks(geo)
    coef = np.empty(geo.shape) if want_coefficient else geo.work("coef", geo.shape)
    nu = np.empty(geo.shape)
    finish = dynamic_finish_serial if serial else dynamic_finish
    finish(num, den, floor, clip is not None, lo, hi, geo.delta, smag, coef, nu, chunks)
    return coef, nu
