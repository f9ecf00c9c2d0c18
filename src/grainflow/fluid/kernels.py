"""Numba loop kernels of the flow solver (thin: the equations are documented in ``solver``).

Conventions shared by the kernels
---------------------------------
* Cell arrays carry a halo of one cell per side (``u`` shape ``(3, nx+2, ny+2, nz+2)``, ``nu``
  shape ``(nx+2, ny+2, nz+2)``), filled beforehand (``boundaries.fill_halo``).
* Face arrays of axis ``a`` have ``n_a + 1`` faces on that axis and the interior cells on the
  other two (``fx`` shape ``(nx+1, ny, nz)``); face ``f`` lies between extended cells ``f`` and
  ``f + 1`` (extended index 0 is the lower ghost), i.e. interior cell ``i`` has faces ``i``
  (lower) and ``i + 1`` (upper).
* Per-axis 1-D geometry (``geometry`` in ``solver``): ``w`` (n+1) linear-interpolation weight of
  the right cell at each face, ``w = (x_f - x_L) / (x_R - x_L)``; ``inv_d`` (n+1)
  ``1 / (x_R - x_L)``; ``inv_w`` (n) ``1 / dx_i``. On a uniform box these make the face area
  over the cell volume ``1 / dx_i``, so every flux divergence is ``(G_up - G_lo) / dx_i`` with
  ``G`` a flux per unit face area.

Every face value is computed by both adjacent cells (twice), which keeps the cell loop free of
write conflicts under ``prange``.
"""

import numpy as np
from numba import prange

from grainflow.numerics.compile import parallel_and_serial, runs_parallel


def _momentum_terms_py(u, fx, fy, fz, nu, wx, wy, wz, dx_inv, dy_inv, dz_inv,
                       rx, ry, rz, diffuse, implicit_axis, advect, out_h, out_d):
    """Advection and diffusion of the three velocity components, per unit volume.

    ``out_h = -div(F u_f) + sum_{a != implicit_axis} diffuse * d/dx_a(nu_f du/dx_a)``,
    ``out_d = d/dx_m(nu_f du/dx_m)`` along ``m = implicit_axis`` (zeros if it is -1).
    ``F`` (fx, fy, fz) is the superficial face velocity ``eps_f U_f`` [m/s]; ``u_f`` the linear
    interpolation; ``nu_f`` the arithmetic face mean of ``nu``; ``advect`` 0 or 1.
    """
    nx = u.shape[1] - 2
    ny = u.shape[2] - 2
    nz = u.shape[3] - 2
    for i in prange(nx):
        ii = i + 1
        for j in range(ny):
            jj = j + 1
            for k in range(nz):
                kk = k + 1
                nuc = nu[ii, jj, kk]
                nxl = 0.5 * (nu[ii - 1, jj, kk] + nuc) * dx_inv[i]
                nxu = 0.5 * (nu[ii + 1, jj, kk] + nuc) * dx_inv[i + 1]
                nyl = 0.5 * (nu[ii, jj - 1, kk] + nuc) * dy_inv[j]
                nyu = 0.5 * (nu[ii, jj + 1, kk] + nuc) * dy_inv[j + 1]
                nzl = 0.5 * (nu[ii, jj, kk - 1] + nuc) * dz_inv[k]
                nzu = 0.5 * (nu[ii, jj, kk + 1] + nuc) * dz_inv[k + 1]
                fxl = fx[i, j, k] * advect
                fxu = fx[i + 1, j, k] * advect
                fyl = fy[i, j, k] * advect
                fyu = fy[i, j + 1, k] * advect
                fzl = fz[i, j, k] * advect
                fzu = fz[i, j, k + 1] * advect
                for c in range(3):
                    uc = u[c, ii, jj, kk]
                    um = u[c, ii - 1, jj, kk]
                    up = u[c, ii + 1, jj, kk]
                    conv_x = (fxu * (uc + wx[i + 1] * (up - uc))
                              - fxl * (um + wx[i] * (uc - um))) * rx[i]
                    diff_x = (nxu * (up - uc) - nxl * (uc - um)) * rx[i]
                    um = u[c, ii, jj - 1, kk]
                    up = u[c, ii, jj + 1, kk]
                    conv_y = (fyu * (uc + wy[j + 1] * (up - uc))
                              - fyl * (um + wy[j] * (uc - um))) * ry[j]
                    diff_y = (nyu * (up - uc) - nyl * (uc - um)) * ry[j]
                    um = u[c, ii, jj, kk - 1]
                    up = u[c, ii, jj, kk + 1]
                    conv_z = (fzu * (uc + wz[k + 1] * (up - uc))
                              - fzl * (um + wz[k] * (uc - um))) * rz[k]
                    diff_z = (nzu * (up - uc) - nzl * (uc - um)) * rz[k]
                    h = -(conv_x + conv_y + conv_z)
                    d = 0.0
                    if implicit_axis == 0:
                        d = diff_x
                        h += diffuse * (diff_y + diff_z)
                    elif implicit_axis == 1:
                        d = diff_y
                        h += diffuse * (diff_x + diff_z)
                    elif implicit_axis == 2:
                        d = diff_z
                        h += diffuse * (diff_x + diff_y)
                    else:
                        h += diffuse * (diff_x + diff_y + diff_z)
                    out_h[c, i, j, k] = h
                    out_d[c, i, j, k] = d


def _implicit_lines_py(rhs, diag, nu_face, d_inv, r_inv, theta_dt, alpha, beta, out):
    """Solve ``diag_j u_j - theta_dt * (1/dx_j)[nu_f (u_{j+1}-u_j)/d - nu_f (u_j-u_{j-1})/d]
    = rhs_j`` along the last axis of every line (Thomas algorithm, no pivoting: the matrix is
    diagonally dominant for ``diag > 0``, ``alpha`` in [-1, 1]).

    Shapes: ``rhs``, ``out`` (3, nb, nc, n); ``diag`` (nb, nc, n); ``nu_face`` (nb, nc, n+1);
    ``d_inv`` (n+1); ``r_inv`` (n). Boundary ghosts ``u_ghost = alpha[c, s] u_mirror +
    beta[c, s, b, c']`` (s = 0 lower, 1 upper).
    """
    ncomp, nb, nc, n = rhs.shape
    for line in prange(nb * nc):
        b = line // nc
        q = line - b * nc
        cp = np.empty(n)
        dp = np.empty(n)
        for c in range(ncomp):
            for j in range(n):
                lo = theta_dt * nu_face[b, q, j] * d_inv[j] * r_inv[j]
                hi = theta_dt * nu_face[b, q, j + 1] * d_inv[j + 1] * r_inv[j]
                bj = diag[b, q, j] + lo + hi
                aj = -lo
                cj = -hi
                rj = rhs[c, b, q, j]
                if j == 0:
                    bj += aj * alpha[c, 0]
                    rj -= aj * beta[c, 0, b, q]
                    aj = 0.0
                if j == n - 1:
                    bj += cj * alpha[c, 1]
                    rj -= cj * beta[c, 1, b, q]
                    cj = 0.0
                if j == 0:
                    cp[j] = cj / bj
                    dp[j] = rj / bj
                else:
                    m = bj - aj * cp[j - 1]
                    cp[j] = cj / m
                    dp[j] = (rj - aj * dp[j - 1]) / m
            out[c, b, q, n - 1] = dp[n - 1]
            for j in range(n - 2, -1, -1):
                out[c, b, q, j] = dp[j] - cp[j] * out[c, b, q, j + 1]


momentum_terms_parallel, momentum_terms_serial = parallel_and_serial(
    _momentum_terms_py, cache=True, fastmath=False)
implicit_lines_parallel, implicit_lines_serial = parallel_and_serial(
    _implicit_lines_py, cache=True)


def momentum_terms(cells, *args):
    """Dispatch ``_momentum_terms_py`` (``runs_parallel("fluid-grid", cells)``)."""
    kernel = momentum_terms_parallel if runs_parallel("fluid-grid", cells) \
        else momentum_terms_serial
    kernel(*args)


def implicit_lines(cells, *args):
    """Dispatch ``_implicit_lines_py`` (``runs_parallel("fluid-grid", cells)``)."""
    kernel = implicit_lines_parallel if runs_parallel("fluid-grid", cells) \
        else implicit_lines_serial
    kernel(*args)


def _scaled_gradient_py(u, nu, cx, cy, cz, out):
    """``out[3 a + b] = nu du_b/dx_a`` on the interior (3-point Lagrange central derivative,
    coefficient triples ``c*`` (3, n) for the cells i-1, i, i+1; ``u`` with halo 1)."""
    nx = u.shape[1] - 2
    ny = u.shape[2] - 2
    nz = u.shape[3] - 2
    for i in prange(nx):
        ii = i + 1
        for j in range(ny):
            jj = j + 1
            for k in range(nz):
                kk = k + 1
                n = nu[ii, jj, kk]
                for b in range(3):
                    out[b, i, j, k] = n * (cx[0, i] * u[b, ii - 1, jj, kk]
                                           + cx[1, i] * u[b, ii, jj, kk]
                                           + cx[2, i] * u[b, ii + 1, jj, kk])
                    out[3 + b, i, j, k] = n * (cy[0, j] * u[b, ii, jj - 1, kk]
                                               + cy[1, j] * u[b, ii, jj, kk]
                                               + cy[2, j] * u[b, ii, jj + 1, kk])
                    out[6 + b, i, j, k] = n * (cz[0, k] * u[b, ii, jj, kk - 1]
                                               + cz[1, k] * u[b, ii, jj, kk]
                                               + cz[2, k] * u[b, ii, jj, kk + 1])


def _transpose_divergence_py(q, cx, cy, cz, out):
    """``out[a] = sum_b d/dx_b q[3 a + b]`` (central, ``q`` with halo 1): with
    ``q[3a+b] = nu du_b/dx_a`` this is ``div(nu grad u^T)_a``."""
    nx = q.shape[1] - 2
    ny = q.shape[2] - 2
    nz = q.shape[3] - 2
    for i in prange(nx):
        ii = i + 1
        for j in range(ny):
            jj = j + 1
            for k in range(nz):
                kk = k + 1
                for a in range(3):
                    out[a, i, j, k] = (
                        cx[0, i] * q[3 * a, ii - 1, jj, kk] + cx[1, i] * q[3 * a, ii, jj, kk]
                        + cx[2, i] * q[3 * a, ii + 1, jj, kk]
                        + cy[0, j] * q[3 * a + 1, ii, jj - 1, kk]
                        + cy[1, j] * q[3 * a + 1, ii, jj, kk]
                        + cy[2, j] * q[3 * a + 1, ii, jj + 1, kk]
                        + cz[0, k] * q[3 * a + 2, ii, jj, kk - 1]
                        + cz[1, k] * q[3 * a + 2, ii, jj, kk]
                        + cz[2, k] * q[3 * a + 2, ii, jj, kk + 1])


scaled_gradient_parallel, scaled_gradient_serial = parallel_and_serial(
    _scaled_gradient_py, cache=True)
transpose_divergence_parallel, transpose_divergence_serial = parallel_and_serial(
    _transpose_divergence_py, cache=True)


def scaled_gradient(cells, *args):
    """Dispatch ``_scaled_gradient_py`` (``runs_parallel("fluid-grid", cells)``)."""
    (scaled_gradient_parallel if runs_parallel("fluid-grid", cells)
     else scaled_gradient_serial)(*args)


def transpose_divergence(cells, *args):
    """Dispatch ``_transpose_divergence_py`` (``runs_parallel("fluid-grid", cells)``)."""
    (transpose_divergence_parallel if runs_parallel("fluid-grid", cells)
     else transpose_divergence_serial)(
        *args)

