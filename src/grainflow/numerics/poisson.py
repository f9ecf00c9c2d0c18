"""Variable-coefficient Poisson solver on structured, stretched, cell-centred grids.

Solves

    div(eps grad phi) = rhs                                                          (1)

on a box of ``n_x * n_y * n_z`` cells described only by per-axis face coordinates
``faces = (xf, yf, zf)`` (1-D, length ``n + 1``, strictly increasing, possibly stretched), with
per-axis boundary types: periodic, or homogeneous Neumann (zero flux ``eps dphi/dn = 0``) on
both faces of a non-periodic axis. This is the pressure (projection) equation of the
volume-averaged Navier-Stokes solver (models.md 3.2; eps is the fluid volume fraction).

Discretisation (collocated finite volume, integrated form)
-----------------------------------------------------------
Unknowns live at cell centres ``x_c = (x_f[i] + x_f[i+1]) / 2``. Integrating (1) over cell c
and approximating each face flux by a two-point difference gives the 7-point operator

    (A phi)_c = sum_faces T_f (phi_nb - phi_c) = rhs_c V_c                           (2)
    T_f       = eps_f a_f / (h_l + h_r)

with ``a_f`` the face area, ``h_l, h_r`` the distances from the two adjacent centres to the
face (across a periodic boundary, the wrapped distances). The face coefficient is the
distance-weighted **harmonic** mean (two resistances in series, exact for a coefficient that
jumps at the face):

    eps_f = (h_l + h_r) / (h_l / eps_l + h_r / eps_r)                                 (3)

A is symmetric and negative semi-definite; its null space is the constants (every axis is
periodic or Neumann), so (2) is solvable iff ``sum_c rhs_c V_c = 0``. The solver projects the
right-hand side onto that subspace (removes its volume-weighted mean, reported in
``info["removed_mean"]``) and returns the solution with zero volume-weighted mean. ``apply``
returns ``(A phi)_c / V_c``, the discrete div(eps grad phi). The scheme is second order on
uniform grids and on smoothly stretched grids (cell sizes given by a smooth mapping of a
uniform grid); on such grids the local truncation error is first order at faces that are not
midway between centres, but the global error is second order (supraconvergence of
cell-centred schemes; Manteuffel & White 1986, SIAM J. Numer. Anal. 23, 1986).

Solvers
-------
``"mgpcg"``: conjugate gradients (on the range of A) preconditioned by one symmetric geometric
multigrid V-cycle per iteration (matrix-free). Coarsening: cell-centred, pairs of cells merged
per axis while the axis has more than two cells (an odd count leaves one single cell at the
end), so the coarse face coordinates are a subset of the fine ones and the coarse operator is
rediscretised with (2) on the coarse geometry. Coarse face coefficients are the area-weighted
averages of the fine face coefficients (3) on the fine faces making up the coarse face.
Transfers: prolongation P is tensor-product linear interpolation in the cell-centre
coordinates (constant extrapolation next to Neumann walls, wrap-around on periodic axes);
restriction is P^T (the residual is an integrated quantity). Smoother: red-black Gauss-Seidel
(``nu`` red-black pre-sweeps, the same number black-red post-sweeps, so the V-cycle is a
symmetric operator); on a level where a periodic axis has an odd cell count the red-black
colouring is not consistent, and damped Jacobi (omega = 0.8) is used there instead. Coarsest
level (at most ``coarse_cells`` cells): a direct solve for the zero-mean solution, the
Cholesky factor of ``-A + (s/n) 1 1^T`` (SPD: the rank-one term fills the constant null
space; s the mean diagonal), applied to the zero-sum part of the right-hand side, which equals
the pseudo-inverse's answer (and is used where the factorisation fails). The matrix is
assembled from the transmissibilities and factored once per coefficient (every fluid step of
a coupled run): on the SSCP-I grid the eigendecomposition of the pseudo-inverse had cost
15-37 ms of every step (320 coarse cells), the factorisation costs under 2 ms.
Anisotropic grids (coupling strengths 1 / w_a^2 of some cell differing by more than a factor
2 between two axes, e.g. the tanh-stretched channel, strong in y at the wall and weak in the
core): zebra line Gauss-Seidel along a non-periodic axis (the one whose two cross axes are
most alike; exact Thomas solve per line, colour 0 then 1 before, 1 then 0 after the coarse
correction, so the cycle stays symmetric; damped line Jacobi where the cross-plane colouring
is inconsistent) with semi-coarsening of the two cross axes only (the line axis is coarsened
once they are exhausted). Robust for either sign of the anisotropy along the lines: 7 CG
iterations on 32^3 and 64^3 tanh-stretched channels, as on the uniform grids (24 and 28 with
the point smoother and full coarsening).

``"fft"``: eps constant. All three axes periodic and uniform: exact diagonalisation of (2) by a
real 3-D FFT (eigenvalues ``T_x (2 cos(2 pi k / n_x) - 2) + ...``). Two axes periodic and
uniform, the third Neumann and possibly stretched (the sediment channel): FFT in the periodic
axes and one tridiagonal (Thomas) solve per wavenumber pair in the third. Both are direct
solves of the same discrete system (2), so they agree with ``"mgpcg"`` to solver tolerance.

``"eigen"``: eps constant, any grid (stretched, every mix of periodic and Neumann axes): fast
diagonalisation (Lynch, Rice & Thomas 1964, Numer. Math. 6). With eps constant, A of (2) is
the Kronecker sum ``eps (L_x (x) W_y (x) W_z + W_x (x) L_y (x) W_z + W_x (x) W_y (x) L_z)`` of
the 1-D flux operators ``L_a`` (symmetric tridiagonal, plus the wrap entries on a periodic
axis; off-diagonal ``1 / (h_l + h_r)``) and the diagonal cell-width matrices ``W_a``. The
generalised eigenproblems ``L_a Q_a = W_a Q_a Lambda_a`` with ``Q_a^T W_a Q_a = I`` give
``S^T A S = eps (Lambda_x (+) Lambda_y (+) Lambda_z)`` for ``S = Q_x (x) Q_y (x) Q_z``, so

    phi = S D^-1 S^T b / eps,   D_ijk = lambda_x,i + lambda_y,j + lambda_z,k          (4)

with the one zero entry of D (the constants, every axis having a zero eigenvalue) mapped to a
zero coefficient (the zero-mean solution). Each application of ``S`` or ``S^T`` is three dense
matrix products along the axes (BLAS), ``2 n_cells (n_x + n_y + n_z)`` flops, so the solve is
exact to round-off at the cost of a few multigrid sweeps on grids of up to a few hundred
cells per axis (the SSCP-I grid, 40 x 100 x 6: 1.5 ms with the residual check against 29 ms
for MG-PCG at 1e-6, ``grainflow bench poisson``).

``"auto"``: ``"fft"`` when the grid allows it and eps is constant, otherwise ``"eigen"`` when eps
is constant and ``n_x + n_y + n_z <= EIGEN_AXIS_SUM_MAX``, otherwise ``"mgpcg"``.

Blocked cells (solid obstacles)
-------------------------------
A cell with coefficient ``eps = 0`` is *blocked*: by (3) every face that touches it gets
``eps_f = 0``, so ``T_f = 0`` and no flux crosses it; the fluid cells around it see a
homogeneous Neumann face, exactly as at a box wall. A blocked cell's row of (2) is empty: the
solver keeps its right-hand side and solution at zero, removes the mean of the right-hand side
over the open cells only, returns phi with zero mean over the open volume and zero in the
blocked cells. Only ``"mgpcg"`` takes blocked cells (the direct solvers need a constant eps):
CG runs on the open cells (the preconditioned residual is masked), the smoothers skip empty
rows, and on the coarsest level a cell whose fine cells are all blocked gets an identity row
(zero right-hand side and solution) so that the factorisation stays definite. The open cells
must form one connected region (the null space is then the constants over it).

Kernel locals use short math names: ``tx, ty, tz`` face transmissibilities [m] of the lower
face of each cell (index 0 on a non-periodic axis is zero; on a periodic axis it couples the
last and first cells), ``b`` integrated right-hand side, ``im, ip`` neighbour indices.
"""

import math

import numpy as np
import scipy.fft
import scipy.linalg
import scipy.sparse
from numba import prange

from grainflow.numerics.compile import parallel_and_serial, runs_parallel

_ANISOTROPY = 2.0  # max coupling-strength ratio between axes still smoothed point-wise
EIGEN_AXIS_SUM_MAX = 1024  # "auto": fast diagonalisation up to this n_x + n_y + n_z (measured:
# 128^3 walls 0.10 s against 1.1 s for MG-PCG at 1e-6; the cost grows as n_cells * sum n_a)


# --------------------------------------------------------------------------------------
# loop kernels
# --------------------------------------------------------------------------------------

def _residual_py(phi, b, tx, ty, tz, r):
    """r = b - A phi with A of eq. (2) (integrated form, periodic wrap through index 0)."""
    nx, ny, nz = phi.shape
    for i in prange(nx):
        im = i - 1 if i > 0 else nx - 1
        ip = i + 1 if i < nx - 1 else 0
        for j in range(ny):
            jm = j - 1 if j > 0 else ny - 1
            jp = j + 1 if j < ny - 1 else 0
            for k in range(nz):
                km = k - 1 if k > 0 else nz - 1
                kp = k + 1 if k < nz - 1 else 0
                c = phi[i, j, k]
                a = (tx[i, j, k] * (phi[im, j, k] - c) + tx[ip, j, k] * (phi[ip, j, k] - c)
                     + ty[i, j, k] * (phi[i, jm, k] - c) + ty[i, jp, k] * (phi[i, jp, k] - c)
                     + tz[i, j, k] * (phi[i, j, km] - c) + tz[i, j, kp] * (phi[i, j, kp] - c))
                r[i, j, k] = b[i, j, k] - a


def _rbgs_py(phi, b, tx, ty, tz, color):
    """One Gauss-Seidel half sweep on the cells with (i + j + k) % 2 == color:
    phi_c = (sum_f T_f phi_nb - b_c) / sum_f T_f."""
    nx, ny, nz = phi.shape
    for i in prange(nx):
        im = i - 1 if i > 0 else nx - 1
        ip = i + 1 if i < nx - 1 else 0
        for j in range(ny):
            jm = j - 1 if j > 0 else ny - 1
            jp = j + 1 if j < ny - 1 else 0
            for k in range((i + j + color) % 2, nz, 2):
                km = k - 1 if k > 0 else nz - 1
                kp = k + 1 if k < nz - 1 else 0
                d = (tx[i, j, k] + tx[ip, j, k] + ty[i, j, k] + ty[i, jp, k]
                     + tz[i, j, k] + tz[i, j, kp])
                if d > 0.0:
                    s = (tx[i, j, k] * phi[im, j, k] + tx[ip, j, k] * phi[ip, j, k]
                         + ty[i, j, k] * phi[i, jm, k] + ty[i, jp, k] * phi[i, jp, k]
                         + tz[i, j, k] * phi[i, j, km] + tz[i, j, kp] * phi[i, j, kp])
                    phi[i, j, k] = (s - b[i, j, k]) / d


def _jacobi_py(phi, b, tx, ty, tz, omega, out):
    """Damped Jacobi: out = phi + omega ((sum T phi_nb - b) / sum T - phi)."""
    nx, ny, nz = phi.shape
    for i in prange(nx):
        im = i - 1 if i > 0 else nx - 1
        ip = i + 1 if i < nx - 1 else 0
        for j in range(ny):
            jm = j - 1 if j > 0 else ny - 1
            jp = j + 1 if j < ny - 1 else 0
            for k in range(nz):
                km = k - 1 if k > 0 else nz - 1
                kp = k + 1 if k < nz - 1 else 0
                d = (tx[i, j, k] + tx[ip, j, k] + ty[i, j, k] + ty[i, jp, k]
                     + tz[i, j, k] + tz[i, j, kp])
                c = phi[i, j, k]
                if d > 0.0:
                    s = (tx[i, j, k] * phi[im, j, k] + tx[ip, j, k] * phi[ip, j, k]
                         + ty[i, j, k] * phi[i, jm, k] + ty[i, jp, k] * phi[i, jp, k]
                         + tz[i, j, k] * phi[i, j, km] + tz[i, j, kp] * phi[i, j, kp])
                    out[i, j, k] = c + omega * ((s - b[i, j, k]) / d - c)
                else:
                    out[i, j, k] = c


def _thomas_py(lower, diag, upper, rhs, pin_first):
    """Solve, for every column (p, q), the tridiagonal system along axis 1 of ``rhs``
    (complex, shape (m, n, l)) in place; coefficients are (m, n, l) real arrays with
    ``lower[:, 0] = upper[:, -1] = 0``. ``pin_first[p, q]`` replaces the first equation by
    phi_0 = 0 (the singular zero mode)."""
    m, n, l = rhs.shape
    for p in prange(m):
        cp = np.empty(n, dtype=np.float64)
        dp = np.empty(n, dtype=rhs.dtype)
        for q in range(l):
            if pin_first[p, q]:
                cp[0] = 0.0
                dp[0] = 0.0
            else:
                cp[0] = upper[p, 0, q] / diag[p, 0, q]
                dp[0] = rhs[p, 0, q] / diag[p, 0, q]
            for j in range(1, n):
                den = diag[p, j, q] - lower[p, j, q] * cp[j - 1]
                cp[j] = upper[p, j, q] / den
                dp[j] = (rhs[p, j, q] - lower[p, j, q] * dp[j - 1]) / den
            rhs[p, n - 1, q] = dp[n - 1]
            for j in range(n - 2, -1, -1):
                rhs[p, j, q] = dp[j] - cp[j] * rhs[p, j + 1, q]


def _line_factor_py(tx, ty, tz, cp, inv_den):
    """Thomas factors of the line systems of :func:`_line_gs_py` (they depend on the
    coefficients only, so they are computed once per level and coefficient): for every line
    (i, :, k), ``cp[i, j, k] = -T_up / den_j`` and ``inv_den[i, j, k] = 1 / den_j`` with
    ``den_j = d_j + T_lo cp_{j-1}`` (``d`` the sum of the cell's six T)."""
    nx, ny, nz = tx.shape
    for i in prange(nx):
        ip = i + 1 if i < nx - 1 else 0
        for j in range(ny):
            jp = j + 1 if j < ny - 1 else 0
            for k in range(nz):
                kp = k + 1 if k < nz - 1 else 0
                lo = ty[i, j, k]
                up = ty[i, jp, k] if j < ny - 1 else 0.0
                d = (tx[i, j, k] + tx[ip, j, k] + lo + up + tz[i, j, k] + tz[i, j, kp])
                den = d + lo * cp[i, j - 1, k] if j > 0 else d
                if den > 0.0:
                    inv_den[i, j, k] = 1.0 / den
                    cp[i, j, k] = -up / den
                else:  # a blocked cell (every T zero): it keeps phi = 0
                    inv_den[i, j, k] = 0.0
                    cp[i, j, k] = 0.0


def _line_gs_py(src, dst, b, tx, ty, tz, cp, inv_den, color):
    """Line relaxation along axis 1 (non-periodic; ``ty[:, 0]`` and the wrapped upper face of
    the last cell are zero): for every line (i, :, k) with (i + k) % 2 == color (all lines
    when color < 0) solve the tridiagonal system of eq. (2) along the line exactly, with the
    off-line neighbours taken from ``src``, and write the line to ``dst`` (``src is dst``:
    zebra Gauss-Seidel; otherwise line Jacobi). Thomas algorithm with the factors ``cp``,
    ``inv_den`` of :func:`_line_factor_py`, vectorised over k; ``dst`` holds the forward
    sweep until the back substitution overwrites it (each line's own cells only)."""
    nx, ny, nz = src.shape
    step = 1 if color < 0 else 2
    for i in prange(nx):
        im = i - 1 if i > 0 else nx - 1
        ip = i + 1 if i < nx - 1 else 0
        k0 = 0 if color < 0 else (i + color) % 2
        for j in range(ny):
            for k in range(k0, nz, step):
                km = k - 1 if k > 0 else nz - 1
                kp = k + 1 if k < nz - 1 else 0
                s = (tx[i, j, k] * src[im, j, k] + tx[ip, j, k] * src[ip, j, k]
                     + tz[i, j, k] * src[i, j, km] + tz[i, j, kp] * src[i, j, kp]
                     - b[i, j, k])
                if j > 0:
                    s += ty[i, j, k] * dst[i, j - 1, k]
                dst[i, j, k] = s * inv_den[i, j, k]
        for j in range(ny - 2, -1, -1):
            for k in range(k0, nz, step):
                dst[i, j, k] -= cp[i, j, k] * dst[i, j + 1, k]


_residual_par, _residual_ser = parallel_and_serial(_residual_py, cache=True)
_rbgs_par, _rbgs_ser = parallel_and_serial(_rbgs_py, cache=True)
_jacobi_par, _jacobi_ser = parallel_and_serial(_jacobi_py, cache=True)
_thomas_par, _thomas_ser = parallel_and_serial(_thomas_py, cache=True)
_line_gs_par, _line_gs_ser = parallel_and_serial(_line_gs_py, cache=True)
_line_factor_par, _line_factor_ser = parallel_and_serial(_line_factor_py, cache=True)


# --------------------------------------------------------------------------------------
# geometry and coefficients
# --------------------------------------------------------------------------------------

def _check_faces(faces):
    if len(faces) != 3:
        raise ValueError(f"faces must be three 1-D arrays (xf, yf, zf), got {len(faces)}")
    out = []
    for ax, f in enumerate(faces):
        f = np.ascontiguousarray(f, dtype=np.float64)
        if f.ndim != 1 or f.size < 2:
            raise ValueError(f"faces[{ax}] must be 1-D with at least 2 entries, got shape "
                             f"{f.shape}")
        if not np.all(np.isfinite(f)) or np.any(np.diff(f) <= 0.0):
            raise ValueError(f"faces[{ax}] must be finite and strictly increasing")
        out.append(f)
    return tuple(out)


def _half_distances(f, periodic):
    """(h_l, h_r) per lower face i of cell i: distance from the centre of cell i-1 (wrapped
    on a periodic axis) and of cell i to face i. Face 0 of a non-periodic axis: (1, 1), unused."""
    c = 0.5 * (f[:-1] + f[1:])
    hl = np.empty(c.size)
    hr = np.empty(c.size)
    hl[1:] = f[1:-1] - c[:-1]
    hr[1:] = c[1:] - f[1:-1]
    if periodic:
        hl[0] = f[-1] - c[-1]
        hr[0] = c[0] - f[0]
    else:
        hl[0] = hr[0] = 1.0
    return hl, hr


def _face_eps(eps, faces, periodic):
    """Face coefficients (3) on the lower face of every cell, per axis."""
    out = []
    for ax in range(3):
        hl, hr = _half_distances(faces[ax], periodic[ax])
        shape = [1, 1, 1]
        shape[ax] = -1
        hl = hl.reshape(shape)
        hr = hr.reshape(shape)
        lo = np.roll(eps, 1, axis=ax)
        with np.errstate(divide="ignore"):  # a blocked cell (eps = 0): eps_f = 0
            out.append((hl + hr) / (hl / lo + hr / eps))
    return out


def _face_conductance(f, periodic):
    """``1 / (h_l + h_r)`` [1/m] of the lower face of every cell of one axis (eq. 2 without
    eps and area); zero on a non-periodic boundary face and on the single face of a one-cell
    periodic axis."""
    hl, hr = _half_distances(f, periodic)
    geo = 1.0 / (hl + hr)
    if not periodic or f.size == 2:
        geo[0] = 0.0
    return geo


def _transmissibilities(face_eps, faces, periodic):
    """T_f = eps_f a_f / (h_l + h_r) of eq. (2); zero on non-periodic boundary faces."""
    widths = [np.diff(f) for f in faces]
    out = []
    for ax in range(3):
        geo = _face_conductance(faces[ax], periodic[ax])
        a, b = [d for d in range(3) if d != ax]
        shape = [1, 1, 1]
        shape[ax] = -1
        g = geo.reshape(shape)
        sa = [1, 1, 1]
        sa[a] = -1
        sb = [1, 1, 1]
        sb[b] = -1
        area = widths[a].reshape(sa) * widths[b].reshape(sb)
        out.append(np.ascontiguousarray(face_eps[ax] * g * area))
    return out


def _block_starts(n, coarsen):
    return np.arange(0, n, 2) if coarsen else np.arange(n)


def _block_mean(values, weights, starts, axis):
    """Weighted mean of ``values`` over blocks starting at ``starts`` along ``axis``."""
    shape = [1, 1, 1]
    shape[axis] = -1
    w = weights.reshape(shape)
    return (np.add.reduceat(values * w, starts, axis=axis)
            / np.add.reduceat(w, starts, axis=axis))


def _coarsen_face_eps(face_eps, faces, starts):
    """Coarse face coefficients: area-weighted mean of the fine face coefficients over the
    fine faces that make up each coarse face."""
    widths = [np.diff(f) for f in faces]
    out = []
    for ax in range(3):
        e = np.take(face_eps[ax], starts[ax], axis=ax)
        for other in range(3):
            if other != ax:
                e = _block_mean(e, widths[other], starts[other], other)
        out.append(e)
    return out


def _interpolation_1d(fine, coarse, periodic):
    """Linear interpolation (n_fine x n_coarse, CSR) from coarse to fine cell centres."""
    xf = 0.5 * (fine[:-1] + fine[1:])
    xc = 0.5 * (coarse[:-1] + coarse[1:])
    nf, nc = xf.size, xc.size
    if nf == nc:
        return scipy.sparse.identity(nf, format="csr")
    if periodic:
        length = fine[-1] - fine[0]
        ext = np.concatenate(([xc[-1] - length], xc, [xc[0] + length]))
        idx = np.concatenate(([nc - 1], np.arange(nc), [0]))
    else:
        ext = np.concatenate(([xc[0] - 1.0], xc, [xc[-1] + 1.0]))
        idx = np.concatenate(([0], np.arange(nc), [nc - 1]))
    hi = np.clip(np.searchsorted(ext, xf, side="right"), 1, ext.size - 1)
    lo = hi - 1
    w_hi = (xf - ext[lo]) / (ext[hi] - ext[lo])
    if not periodic:  # constant extrapolation next to a wall
        w_hi = np.where(lo == 0, 1.0, w_hi)
        w_hi = np.where(hi == ext.size - 1, 0.0, w_hi)
    rows = np.concatenate((np.arange(nf), np.arange(nf)))
    cols = np.concatenate((idx[lo], idx[hi]))
    vals = np.concatenate((1.0 - w_hi, w_hi))
    return scipy.sparse.csr_matrix((vals, (rows, cols)), shape=(nf, nc))


def _apply_along(mats, u):
    """Apply one sparse matrix along each axis of the 3-D array ``u`` (tensor product)."""
    for ax in range(3):
        m = mats[ax]
        if m is None:
            continue
        v = np.moveaxis(u, ax, 0)
        shp = v.shape
        w = m @ v.reshape(shp[0], -1)
        u = np.moveaxis(w.reshape((m.shape[0],) + shp[1:]), 0, ax)
    return np.ascontiguousarray(u)


def _axis_operator(f, periodic):
    """1-D flux operator ``L_a`` of eq. (4) (dense, n x n, symmetric, negative semi-definite):
    ``(L phi)_i = sum over the faces of cell i of (phi_nb - phi_i) / (h_l + h_r)`` [1/m]."""
    n = f.size - 1
    geo = _face_conductance(f, periodic)
    op = np.zeros((n, n))
    for i in range(n):  # face i joins cell i to cell i - 1 (cell n - 1 across a periodic face)
        j = (i - 1) % n
        op[i, j] += geo[i]
        op[j, i] += geo[i]
        op[i, i] -= geo[i]
        op[j, j] -= geo[i]
    return op


def _axis_eigenbasis(f, periodic):
    """Generalised eigenpairs ``L Q = W Q Lambda``, ``Q^T W Q = I`` of one axis (eq. 4).
    The largest eigenvalue (the constant mode, zero up to round-off) is set to exactly 0."""
    lam, q = scipy.linalg.eigh(_axis_operator(f, periodic), np.diag(np.diff(f)))
    lam[np.argmax(lam)] = 0.0
    return lam, np.ascontiguousarray(q)


def _dense_along(mats, u):
    """Apply one dense matrix along each axis of the 3-D array ``u`` (BLAS products)."""
    n0, n1, n2 = u.shape
    u = (mats[0] @ u.reshape(n0, n1 * n2)).reshape(mats[0].shape[0], n1, n2)
    u = mats[1] @ u
    return np.ascontiguousarray(u @ mats[2].T)


def wavenumber_systems(lower_faces, eig):
    """The tridiagonal systems along axis 1 of the FFT solve, one per wavenumber pair
    (axes 0 and 2): ``(lower, upper, diagonal)`` of shape ``eig.shape``, from the lower
    faces' transmissibilities along axis 1 (broadcastable to it; the first face is a wall,
    zero) and the periodic axes' eigenvalues ``eig`` (``T_s (2 cos(2 pi k / n) - 2) + ...``
    per cell): ``T_j+1 (phi_j+1 - phi_j) - T_j (phi_j - phi_j-1) + eig_j phi_j``."""
    low = np.broadcast_to(lower_faces, eig.shape).copy()
    low[:, 0] = 0.0
    upp = np.zeros(eig.shape)
    upp[:, :-1] = low[:, 1:]
    return low, upp, np.ascontiguousarray(eig - low - upp)


def parity_colouring(shape, periodic, axes=(0, 1, 2)):
    """Whether colouring the cells by the parity of their index sum along ``axes`` gives
    neighbours of another colour across every face: it fails only across the wrap of a
    periodic axis of odd count (other than 1), whose first and last cells share a colour.
    Then the Gauss-Seidel colours are not independent, and the smoothers fall back on damped
    Jacobi sweeps."""
    return all(not periodic[a] or shape[a] % 2 == 0 or shape[a] == 1 for a in axes)


class _Level:
    """One multigrid level: geometry, transmissibilities, transfers to the next coarser."""

    def __init__(self, faces, periodic, face_eps, line_axis=None):
        self.faces = faces
        self.periodic = periodic
        self.shape = tuple(f.size - 1 for f in faces)
        self.ncell = int(np.prod(self.shape))
        self.face_eps = face_eps
        self.t = _transmissibilities(face_eps, faces, periodic)
        serial = not runs_parallel("pressure", self.ncell)
        self.residual_kernel = _residual_ser if serial else _residual_par
        self.rbgs_kernel = _rbgs_ser if serial else _rbgs_par
        self.jacobi_kernel = _jacobi_ser if serial else _jacobi_par
        self.red_black = parity_colouring(self.shape, periodic)
        self.prolong = None
        self.restrict = None
        self.pinv = None
        self.coarse_factor = None
        # line relaxation along the (non-periodic) line axis: kernels see the line axis as
        # axis 1 (transposed views for line axis 0 or 2)
        self.line_axis = line_axis
        if line_axis is not None:
            perm = {0: (1, 0, 2), 1: (0, 1, 2), 2: (0, 2, 1)}[line_axis]
            self.line_perm = perm
            plane = [a for a in range(3) if a != line_axis]
            self.line_t = (self.t[plane[0]].transpose(perm), self.t[line_axis].transpose(perm),
                           self.t[plane[1]].transpose(perm))
            self.line_kernel = _line_gs_ser if serial else _line_gs_par
            shape = tuple(self.shape[a] for a in perm)
            self.line_cp, self.line_inv_den = np.empty(shape), np.empty(shape)
            (_line_factor_ser if serial else _line_factor_par)(*self.line_t, self.line_cp,
                                                               self.line_inv_den)
            self.line_zebra = parity_colouring(self.shape, periodic, plane)

    def residual(self, phi, b):
        r = np.empty_like(phi)
        self.residual_kernel(phi, b, self.t[0], self.t[1], self.t[2], r)
        return r

    def smooth(self, phi, b, sweeps, reverse):
        if self.line_axis is not None:
            return self._line_smooth(phi, b, sweeps, reverse)
        tx, ty, tz = self.t
        if self.red_black:
            order = (1, 0) if reverse else (0, 1)
            for _ in range(sweeps):
                for color in order:
                    self.rbgs_kernel(phi, b, tx, ty, tz, color)
            return phi
        tmp = np.empty_like(phi)
        for _ in range(sweeps):
            self.jacobi_kernel(phi, b, tx, ty, tz, 0.8, tmp)
            phi, tmp = tmp, phi
        return phi

    def _line_smooth(self, phi, b, sweeps, reverse):
        """Zebra line Gauss-Seidel along ``line_axis`` (colour 0 then 1; reversed order for
        the post-smoother, so the V-cycle stays symmetric); damped line Jacobi (omega = 0.8)
        where the zebra colouring of the cross-plane is inconsistent (odd periodic count)."""
        perm = self.line_perm
        tx, ty, tz = self.line_t
        bp = b.transpose(perm)
        if self.line_zebra:
            pp = phi.transpose(perm)
            order = (1, 0) if reverse else (0, 1)
            for _ in range(sweeps):
                for color in order:
                    self.line_kernel(pp, pp, bp, tx, ty, tz, self.line_cp,
                                     self.line_inv_den, color)
            return phi
        tmp = np.empty_like(phi)
        for _ in range(sweeps):
            self.line_kernel(phi.transpose(perm), tmp.transpose(perm), bp, tx, ty, tz,
                             self.line_cp, self.line_inv_den, -1)
            tmp -= phi
            tmp *= 0.8
            phi += tmp
        return phi

    def dense_matrix(self):
        """A of eq. (2) as a dense (n, n) array, cells in C order: per axis, each cell's
        lower face (the wrapped neighbour on a periodic axis; zero T on a wall) joins it to
        its lower neighbour with weight T_f."""
        n = self.ncell
        a = np.zeros((n, n))
        index = np.arange(n).reshape(self.shape)
        cell = index.ravel()
        for ax in range(3):
            weight = self.t[ax].ravel()
            below = np.roll(index, 1, axis=ax).ravel()
            np.add.at(a, (cell, cell), -weight)
            np.add.at(a, (below, below), -weight)
            np.add.at(a, (cell, below), weight)
            np.add.at(a, (below, cell), weight)
        return a

    def factor_coarse(self):
        """Prepare :meth:`coarse_solve` (module docstring, coarsest level)."""
        negative = -self.dense_matrix()  # -A: positive semi-definite
        diagonal = np.diag(negative)
        self.isolated = diagonal == 0.0  # blocked cells only: identity rows (docstring)
        connected = (~self.isolated).astype(np.float64)
        shift = float(np.mean(diagonal[~self.isolated])) if np.any(connected) else 1.0
        negative[np.diag_indices_from(negative)] += np.where(self.isolated, shift, 0.0)
        self.connected = connected
        try:
            self.coarse_factor = scipy.linalg.cho_factor(
                negative + shift / connected.sum() * np.outer(connected, connected),
                lower=False)
            self.pinv = None
        except np.linalg.LinAlgError:  # not connected: the pseudo-inverse
            self.coarse_factor = None
            self.pinv = np.linalg.pinv(-negative, hermitian=True)

    def coarse_solve(self, rhs):
        """Zero-mean solution of A x = rhs (the pseudo-inverse's), shape of the level."""
        flat = rhs.ravel()
        if self.coarse_factor is None:
            return (self.pinv @ flat).reshape(self.shape)
        c = self.connected
        x = scipy.linalg.cho_solve(self.coarse_factor,
                                   (flat - float(flat @ c) / c.sum()) * c)
        return (-x * c).reshape(self.shape)


# --------------------------------------------------------------------------------------
# public solver
# --------------------------------------------------------------------------------------

def line_axis_choice(widths, shape, periodic, allowed=(0, 1, 2)):
    """Line-relaxation axis of a grid with cell ``widths`` per axis, or None (point
    smoother, full coarsening); only the axes in ``allowed`` are candidates (the
    distributed cycle takes those its blocks hold whole).

    The geometric coupling strength of a cell along axis a is ~ 1 / w_a^2. When some
    cell has strengths differing by more than ``_ANISOTROPY`` between two axes, relax
    lines along the non-periodic axis whose two cross axes are the most alike (largest
    cross-plane strength ratio smallest; ties prefer axis 1), and coarsen only the
    cross axes (semi-coarsening), which makes the cycle robust to either strong or weak
    coupling along the line axis (the wall-normal axis of the stretched channel)."""
    w = widths

    def ratio(a, b):
        r = w[a][:, None] / w[b][None, :]
        return float(max(r.max(), 1.0 / r.min()) ** 2)

    pairs = {(a, b): ratio(a, b) for a in range(3) for b in range(a + 1, 3)
             if shape[a] > 1 and shape[b] > 1}
    if not pairs or max(pairs.values()) <= _ANISOTROPY:
        return None
    best = None
    for ax in (1, 0, 2):
        plane = [a for a in range(3) if a != ax]
        if ax not in allowed or periodic[ax] or shape[ax] < 3 \
                or max(shape[a] for a in plane) < 2:
            continue
        score = pairs.get(tuple(plane), 1.0)
        if best is None or score < best[0]:
            best = (score, ax)
    return None if best is None else best[1]


def coarsened_axes(shape, line_axis):
    """Which axes the next coarser level merges in pairs: those with more than two cells,
    except the line axis while another axis still coarsens (semi-coarsening)."""
    coarsen = [n > 2 for n in shape]
    if line_axis is not None and any(c for a, c in enumerate(coarsen) if a != line_axis):
        coarsen[line_axis] = False
    return coarsen


def coarse_faces(faces, coarsen):
    """The next level's face coordinates: every other fine face (and the last) along a
    coarsened axis, all of them along the others."""
    starts = [_block_starts(f.size - 1, c) for f, c in zip(faces, coarsen)]
    return tuple(np.concatenate((f[s], f[-1:])) for f, s in zip(faces, starts)), starts


def coarsen_levels(fine, periodic, line_axis, coarse_cells):
    """The multigrid hierarchy below the ``_Level`` ``fine`` (module docstring,
    "Solvers"): pairs merged per ``coarsened_axes`` until a level has at most
    ``coarse_cells`` cells or no axis coarsens; the coarsest level factorised."""
    levels = [fine]
    while True:
        lev = levels[-1]
        coarsen = coarsened_axes(lev.shape, line_axis)
        if lev.ncell <= coarse_cells or not any(coarsen):
            break
        faces, starts = coarse_faces(lev.faces, coarsen)
        coarse = _Level(faces, periodic, _coarsen_face_eps(lev.face_eps, lev.faces, starts),
                        line_axis)
        lev.prolong = [None if not c else _interpolation_1d(ff, fc, p)
                       for ff, fc, p, c in zip(lev.faces, faces, periodic, coarsen)]
        lev.restrict = [None if m is None else m.T.tocsr() for m in lev.prolong]
        levels.append(coarse)
    last = levels[-1]
    if last.ncell > 4 * coarse_cells:
        raise ValueError(f"grid {fine.shape} cannot be coarsened below {last.shape}")
    last.factor_coarse()
    return levels


def vcycle(levels, index, b, sweeps):
    """One symmetric V-cycle from level ``index`` of ``levels`` on the integrated
    right-hand side ``b`` (zero initial guess, ``sweeps`` smoothing sweeps each way)."""
    lev = levels[index]
    if index == len(levels) - 1:
        return lev.coarse_solve(b)
    x = lev.smooth(np.zeros(lev.shape), b, sweeps, reverse=False)
    r = lev.residual(x, b)
    xc = vcycle(levels, index + 1, _apply_along(lev.restrict, r), sweeps)
    x += _apply_along(lev.prolong, xc)
    return lev.smooth(x, b, sweeps, reverse=True)


def uniform_axes(faces):
    """Per axis, whether the cells of the face coordinates ``faces`` have one width (to a
    relative 1e-10)."""
    widths = [np.diff(np.asarray(f, np.float64)) for f in faces]
    return tuple(bool(np.allclose(w, w[0], rtol=1e-10, atol=0.0)) for w in widths)


def fft_layout(faces, periodic):
    """Where the FFT solve applies to the grid of ``faces``: -1 where every axis is periodic
    and uniform, the non-periodic (tridiagonal) axis 0/1/2 where the two others are
    periodic and uniform, else None."""
    ok = [bool(p) and u for p, u in zip(periodic, uniform_axes(faces))]
    if all(ok):
        return -1
    if sum(ok) == 2:
        axis = ok.index(False)
        if not periodic[axis]:
            return axis
    return None


class PoissonSolver:
    """Solver for div(eps grad phi) = rhs on a stretched cell-centred grid (module docstring).

    Parameters
    ----------
    faces : tuple of three 1-D arrays
        Face coordinates ``(xf, yf, zf)`` [m], each strictly increasing, length ``n + 1``.
    periodic : tuple of three bool
        Periodic axes; the others have homogeneous Neumann (zero-flux) faces.
    method : {"mgpcg", "fft", "eigen", "auto"}
        Multigrid-preconditioned CG (any eps > 0, any grid); FFT direct solve (eps constant,
        all axes periodic and uniform, or two periodic uniform axes and one Neumann axis);
        fast-diagonalisation direct solve (eps constant, any grid; eq. 4); ``"auto"`` picks
        ``"fft"`` where it applies, else ``"eigen"`` for a constant eps on grids with
        ``n_x + n_y + n_z <= EIGEN_AXIS_SUM_MAX``, else ``"mgpcg"``.
    smoothing_sweeps : int
        Red-black Gauss-Seidel sweeps before and after the coarse correction.
    coarse_cells : int
        Coarsening stops at or below this many cells (dense pseudo-inverse there).

    Notes
    -----
    Equations (1)-(3) of the module docstring. eps defaults to 1; set it with
    :meth:`set_coefficient` (dimensionless, >= 0, shape ``(n_x, n_y, n_z)``; 0 marks a
    blocked cell, module docstring "Blocked cells").
    """

    def __init__(self, faces, periodic=(True, True, True), method="auto",
                 smoothing_sweeps=2, coarse_cells=512):
        self.faces = _check_faces(faces)
        if len(periodic) != 3:
            raise ValueError(f"periodic must have three entries, got {len(periodic)}")
        self.periodic = tuple(bool(p) for p in periodic)
        if method not in ("mgpcg", "fft", "eigen", "auto"):
            raise ValueError(f"method must be 'mgpcg', 'fft', 'eigen' or 'auto', got "
                             f"{method!r}")
        self.method = method
        self.shape = tuple(f.size - 1 for f in self.faces)
        self.widths = [np.diff(f) for f in self.faces]
        self.volume = (self.widths[0][:, None, None] * self.widths[1][None, :, None]
                       * self.widths[2][None, None, :])
        self.total_volume = float(self.volume.sum())
        self.smoothing_sweeps = int(smoothing_sweeps)
        self.coarse_cells = int(coarse_cells)
        self.fft_axis = fft_layout(self.faces, self.periodic)
        self.line_axis = self._line_axis_choice()
        if method == "fft" and self.fft_axis is None:
            raise ValueError("method='fft' needs every axis periodic and uniform, or two "
                             "periodic uniform axes and one non-periodic axis; got periodic="
                             f"{self.periodic}, uniform={uniform_axes(self.faces)}")
        self.eps_constant = 1.0
        self._levels = None
        self._fft_data = None
        self._eigen_data = None
        self.set_coefficient(np.ones(self.shape))

    # ---------------------------------------------------------------- setup
    def set_coefficient(self, eps):
        """Set the cell coefficient eps (dimensionless, >= 0, shape ``(n_x, n_y, n_z)``; 0
        marks a blocked cell) and rebuild the multigrid hierarchy (face values by eq. (3))."""
        eps = np.asarray(eps, dtype=np.float64)
        if eps.ndim == 0:
            eps = np.full(self.shape, float(eps))
        if eps.shape != self.shape:
            raise ValueError(f"eps has shape {eps.shape}, the grid has {self.shape} cells")
        if not np.all(np.isfinite(eps)) or np.any(eps < 0.0) or not np.any(eps > 0.0):
            raise ValueError(f"eps must be finite and >= 0 (0: a blocked cell) with at least "
                             f"one open cell; min(eps) = {np.nanmin(eps):.6g}")
        self.eps = np.ascontiguousarray(eps)
        self.open = self.eps > 0.0
        self.blocked = not bool(np.all(self.open))
        self.open_volume = float(self.volume[self.open].sum())
        e0 = self.eps.flat[0]
        self.eps_constant = float(e0) if np.all(self.eps == e0) else None
        if self.method in ("fft", "eigen") and self.eps_constant is None:
            raise ValueError(f"method={self.method!r} needs a constant eps without blocked "
                             f"cells; use 'mgpcg' or 'auto'")
        self._levels = None  # built lazily (the FFT path does not need it)
        self._fft_data = None
        self._fine = _Level(self.faces, self.periodic,
                            _face_eps(self.eps, self.faces, self.periodic), self.line_axis)

    def _line_axis_choice(self):
        return line_axis_choice(self.widths, self.shape, self.periodic)

    def _build_levels(self):
        self._levels = coarsen_levels(self._fine, self.periodic, self.line_axis,
                                      self.coarse_cells)

    # ---------------------------------------------------------------- operator
    def apply(self, phi):
        """Discrete div(eps grad phi) [phi units / m^2]: (A phi)_c / V_c of eq. (2)."""
        phi = self._check_field(phi, "phi")
        return -self._fine.residual(phi, np.zeros(self.shape)) / self.volume

    def _check_field(self, a, name):
        a = np.asarray(a, dtype=np.float64)
        if a.shape != self.shape:
            raise ValueError(f"{name} has shape {a.shape}, the grid has {self.shape} cells")
        if not np.all(np.isfinite(a)):
            raise ValueError(f"{name} contains non-finite values")
        return np.ascontiguousarray(a)

    def _remove_mean(self, phi):
        if self.blocked:  # zero mean over the open volume, zero in the blocked cells
            return (phi - float((phi * self.volume)[self.open].sum()) / self.open_volume) \
                * self.open
        return phi - float((phi * self.volume).sum()) / self.total_volume

    # ---------------------------------------------------------------- multigrid
    def _vcycle(self, index, b):
        return vcycle(self._levels, index, b, self.smoothing_sweeps)

    def precondition(self, residual):
        """One symmetric multigrid V-cycle on the integrated residual ``residual`` (shape
        ``(n_x, n_y, n_z)``, [phi units m]): an approximation of ``A^+ residual`` of eq. (2)
        with zero mean over the open cells, the preconditioner of the MG-PCG iteration (and
        the block solve of ``parallel.pressure``)."""
        if self._levels is None:
            self._build_levels()
        return self._precondition(np.ascontiguousarray(residual, np.float64))

    def _precondition(self, r):
        z = self._vcycle(0, r)
        if self.blocked:  # the constants over the open cells; blocked cells stay zero
            return (z - float(z[self.open].mean())) * self.open
        return z - z.mean()  # stay orthogonal to the null space (constants)

    def _mgpcg(self, b, x, tolerance, max_iterations):
        if self._levels is None:
            self._build_levels()
        fine = self._fine
        bnorm = math.sqrt(float(np.vdot(b, b)))
        r = fine.residual(x, b)
        res = math.sqrt(float(np.vdot(r, r))) / bnorm
        if res <= tolerance:
            return x, 0, res
        z = self._precondition(r)
        p = z.copy()
        rz = float(np.vdot(r, z))
        zero = np.zeros(self.shape)
        for it in range(1, max_iterations + 1):
            ap = -fine.residual(p, zero)
            alpha = rz / float(np.vdot(p, ap))
            x += alpha * p
            r -= alpha * ap
            res = math.sqrt(float(np.vdot(r, r))) / bnorm
            if res <= tolerance:
                return x, it, res
            z = self._precondition(r)
            rz_new = float(np.vdot(r, z))
            p *= rz_new / rz
            p += z
            rz = rz_new
        raise ValueError(f"MG-PCG did not converge: relative residual {res:.3e} after "
                         f"{max_iterations} iterations (tolerance {tolerance:.1e})")

    # ---------------------------------------------------------------- FFT
    def _fft_setup(self):
        axis = self.fft_axis
        t = self._fine.t
        per = [a for a in range(3) if a != axis] if axis >= 0 else [0, 1, 2]
        shape_hat = list(self.shape)
        shape_hat[per[-1]] = self.shape[per[-1]] // 2 + 1

        def reduced(arr):  # constant along the uniform periodic axes: keep index 0 there
            for a in per:
                arr = np.take(arr, [0], axis=a)
            return arr

        eig = np.zeros(shape_hat)
        for a in per:
            k = np.arange(shape_hat[a])
            s = [1, 1, 1]
            s[a] = -1
            eig = eig + reduced(t[a]) * (2.0 * np.cos(2.0 * np.pi * k / self.shape[a])
                                         - 2.0).reshape(s)
        if axis < 0:
            eig.flat[0] = 1.0  # zero mode, set to zero after the division
            self._fft_data = (per, eig)
            return
        tn = np.moveaxis(reduced(t[axis]), axis, 1)  # (1, n, 1): lower-face T along the axis
        eig_n = np.moveaxis(eig, axis, 1)
        m, n, l = eig_n.shape
        low, upp, diag = wavenumber_systems(tn, eig_n)
        pin = np.zeros((m, l), dtype=np.bool_)
        pin[0, 0] = True
        self._fft_data = (per, eig, low, upp, diag, pin)

    def _fft(self, b):
        if self._fft_data is None:
            self._fft_setup()
        data = self._fft_data
        per = data[0]
        bh = scipy.fft.rfftn(b, axes=per, workers=-1)
        if self.fft_axis < 0:
            ph = bh / data[1]
            ph.flat[0] = 0.0
        else:
            _, _, low, upp, diag, pin = data
            axis = self.fft_axis
            ph = np.ascontiguousarray(np.moveaxis(bh, axis, 1))
            kernel = _thomas_par if runs_parallel("pressure", b.size) else _thomas_ser
            kernel(low, diag, upp, ph, pin)
            ph = np.moveaxis(ph, 1, axis)
        phi = scipy.fft.irfftn(ph, s=[self.shape[a] for a in per], axes=per, workers=-1)
        return np.ascontiguousarray(phi)  # T already carries eps

    # ---------------------------------------------------------------- eigen
    def _eigen(self, b):
        """Fast diagonalisation, eq. (4); eps constant (``eps_constant``)."""
        if self._eigen_data is None:
            pairs = [_axis_eigenbasis(f, p) for f, p in zip(self.faces, self.periodic)]
            lam = (pairs[0][0][:, None, None] + pairs[1][0][None, :, None]
                   + pairs[2][0][None, None, :])
            zero = lam == 0.0
            inv = np.where(zero, 0.0, 1.0 / np.where(zero, 1.0, lam))
            basis = [q for _, q in pairs]
            self._eigen_data = (basis, [q.T.copy() for q in basis], inv)
        basis, basis_t, inv = self._eigen_data
        coeff = _dense_along(basis_t, b)
        coeff *= inv
        return _dense_along(basis, coeff) / self.eps_constant

    def _auto_method(self):
        if self.eps_constant is None:
            return "mgpcg"
        if self.fft_axis is not None:
            return "fft"
        return "eigen" if sum(self.shape) <= EIGEN_AXIS_SUM_MAX else "mgpcg"

    # ---------------------------------------------------------------- solve
    def solve(self, rhs, tolerance=1e-8, max_iterations=200, x0=None):
        """Solve div(eps grad phi) = rhs (eq. 1) with zero-flux/periodic boundaries.

        Parameters
        ----------
        rhs : ndarray (n_x, n_y, n_z)
            Right-hand side [phi units / m^2]; its volume-weighted mean (over the open cells)
            is removed first (solvability), and reported; ignored in blocked cells.
        tolerance : float
            Relative residual ||b - A phi||_2 / ||b||_2 of the integrated system (2).
        max_iterations : int
            MG-PCG iteration limit (ValueError when reached).
        x0 : ndarray, optional
            Initial guess (MG-PCG only).

        Returns
        -------
        phi : ndarray
            Solution with zero volume-weighted mean.
        info : dict
            ``iterations``, ``relative_residual``, ``removed_mean`` (the volume-weighted mean
            of rhs that was projected out), ``method``.
        """
        rhs = self._check_field(rhs, "rhs")
        if self.blocked:  # solvability over the open cells; blocked rows stay empty
            removed = float((rhs * self.volume)[self.open].sum()) / self.open_volume
            b = (rhs - removed) * self.volume * self.open
        else:
            removed = float((rhs * self.volume).sum()) / self.total_volume
            b = (rhs - removed) * self.volume
        bnorm = math.sqrt(float(np.vdot(b, b)))
        method = self._auto_method() if self.method == "auto" else self.method
        info = dict(iterations=0, relative_residual=0.0, removed_mean=removed, method=method)
        if bnorm == 0.0:
            return np.zeros(self.shape), info
        if method in ("fft", "eigen"):
            phi = self._fft(b) if method == "fft" else self._eigen(b)
            r = self._fine.residual(phi, b)
            info["iterations"] = 1
            info["relative_residual"] = math.sqrt(float(np.vdot(r, r))) / bnorm
        else:
            x = np.zeros(self.shape) if x0 is None else self._check_field(x0, "x0").copy()
            if self.blocked:
                x *= self.open
            phi, its, res = self._mgpcg(b, x, tolerance, max_iterations)
            info["iterations"] = its
            info["relative_residual"] = res
        return self._remove_mean(phi), info
