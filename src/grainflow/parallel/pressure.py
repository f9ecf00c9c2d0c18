"""The pressure equation div(eps grad phi) = rhs solved across ranks.

The operator is that of ``numerics.poisson`` (eqs. (1)-(3) there: the 7-point finite-volume
operator ``(A phi)_c = sum_f T_f (phi_nb - phi_c)``, ``T_f = eps_f a_f / (h_l + h_r)``, the
harmonic face mean eps_f), assembled on each rank's block from the whole grid's face
coordinates and the fluid fraction of its block plus one halo layer, so a block face carries
exactly the coefficient the undivided grid has there.

Solver: conjugate gradients with a two-level additive Schwarz preconditioner,

    M^-1 r = sum_p R_p^T V_p(R_p r) + Z A_0^+ Z^T r,      A_0 = Z^T A Z,

``V_p`` one symmetric multigrid V-cycle of ``numerics.poisson`` on block p alone (zero flux
at its cut faces, periodic where the block spans a periodic axis), ``Z`` the indicator of the
blocks' open cells (one coarse unknown per rank: the block means, which the block cycles
cannot change) and ``A_0^+`` the pseudo-inverse of the rank-by-rank coarse operator. Both
terms are symmetric, so CG applies; on one rank the coarse term is the constants' correction
and the iteration is the serial MG-PCG's up to the order of sums. Dot products and the means
go through ``parallel.communicator.global_sum``; the operator needs one halo fill per
iteration.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from grainflow.numerics.poisson import PoissonSolver
from grainflow.parallel.communicator import SerialCommunicator, global_sum
from grainflow.parallel.halo import HaloExchange


@njit(cache=True)
def _apply_with_halo(phi, tx, ty, tz, out):
    """``out = A phi`` on the block: ``phi`` (nx+2, ny+2, nz+2) with its halo filled,
    ``tx`` (nx+1, ny, nz), ``ty`` (nx, ny+1, nz), ``tz`` (nx, ny, nz+1) the face
    transmissibilities [m] (face i between cells i-1 and i)."""
    nx, ny, nz = out.shape
    for i in range(nx):
        for j in range(ny):
            for k in range(nz):
                c = phi[i + 1, j + 1, k + 1]
                out[i, j, k] = (tx[i, j, k] * (phi[i, j + 1, k + 1] - c)
                                + tx[i + 1, j, k] * (phi[i + 2, j + 1, k + 1] - c)
                                + ty[i, j, k] * (phi[i + 1, j, k + 1] - c)
                                + ty[i, j + 1, k] * (phi[i + 1, j + 2, k + 1] - c)
                                + tz[i, j, k] * (phi[i + 1, j + 1, k] - c)
                                + tz[i, j, k + 1] * (phi[i + 1, j + 1, k + 2] - c))


def block_axis_geometry(faces, periodic, lo, hi):
    """``(conductance, widths)`` of the block's faces ``lo..hi`` along one axis:
    ``1 / (h_l + h_r)`` of each face [1/m] (zero on a non-periodic boundary face and on the
    single face of a one-cell periodic axis) and the widths of the cells on either side
    ``(h_l, h_r)`` [m], from the whole axis's face coordinates (wrapped when periodic)."""
    f = np.asarray(faces, np.float64)
    n = f.size - 1
    centre = 0.5 * (f[:-1] + f[1:])
    hl = np.ones(hi - lo + 1)
    hr = np.ones(hi - lo + 1)
    conductance = np.zeros(hi - lo + 1)
    for local, g in enumerate(range(lo, hi + 1)):
        if 0 < g < n:
            hl[local], hr[local] = f[g] - centre[g - 1], centre[g] - f[g]
        elif periodic and n > 1:  # the wrapped face (g = 0 or g = n)
            hl[local], hr[local] = f[n] - centre[n - 1], centre[0] - f[0]
        else:
            continue
        conductance[local] = 1.0 / (hl[local] + hr[local])
    return conductance, hl, hr


def face_harmonic_means(halo_values, geometry):
    """The distance-weighted harmonic mean ``(h_l + h_r) / (h_l / e_l + h_r / e_r)`` of a
    cell field on every face of a block (eq. (3) of ``numerics.poisson``), per axis
    ``n_a + 1`` faces (face i between cells i - 1 and i); zero where either side is <= 0 (a
    blocked cell, or an unfilled ghost at a box face).

    ``halo_values``: the block's field with one halo layer ``(n_x + 2, n_y + 2, n_z + 2)``,
    ghosts filled; ``geometry``: per axis ``(conductance, h_l, h_r)`` of
    :func:`block_axis_geometry`."""
    out = []
    shape = tuple(n - 2 for n in halo_values.shape)
    for a in range(3):
        _, hl, hr = geometry[a]
        n = shape[a]
        index_l = [slice(1, -1)] * 3
        index_r = [slice(1, -1)] * 3
        index_l[a] = slice(0, n + 1)      # cell on the lower side of face i: i - 1
        index_r[a] = slice(1, n + 2)      # cell on the upper side of face i: i
        lo, hi = halo_values[tuple(index_l)], halo_values[tuple(index_r)]
        along = [1, 1, 1]
        along[a] = -1
        hl_, hr_ = hl.reshape(along), hr.reshape(along)
        with np.errstate(divide="ignore", invalid="ignore"):
            face = (hl_ + hr_) / (hl_ / lo + hr_ / hi)
        out.append(np.where((lo > 0) & (hi > 0), face, 0.0))
    return out


class DistributedPoissonSolver:
    """div(eps grad phi) = rhs on the blocks of a decomposition (module docstring).

    Parameters
    ----------
    faces : tuple of three 1-D arrays
        The whole grid's face coordinates [m] (every rank holds them).
    periodic : tuple of bool
        Periodic axes; the others have zero-flux faces.
    decomposition : grainflow.parallel.decomposition.BlockDecomposition
    comm : communicator, optional
        Default one rank.
    """

    def __init__(self, faces, periodic, decomposition, comm=None):
        self.comm = comm if comm is not None else SerialCommunicator()
        self.faces = tuple(np.asarray(f, np.float64) for f in faces)
        self.periodic = tuple(bool(p) for p in periodic)
        self.decomposition = decomposition
        self.halo = HaloExchange(decomposition, self.comm, 1)
        self.block = self.halo.block
        self.shape = self.halo.block_shape
        local_faces = [f[lo:hi + 1] for f, (lo, hi) in zip(self.faces, self.block)]
        widths = [np.diff(f) for f in local_faces]
        self.volume = (widths[0][:, None, None] * widths[1][None, :, None]
                       * widths[2][None, None, :])
        # the block alone: periodic only where it spans a periodic axis
        spans = [self.periodic[a] and decomposition.dims[a] == 1 for a in range(3)]
        self.local = PoissonSolver(local_faces, periodic=spans, method="mgpcg")
        self._geometry = [block_axis_geometry(self.faces[a], self.periodic[a], *self.block[a])
                          for a in range(3)]
        self._widths = widths
        self.set_coefficient(np.ones(self.shape))

    # ---------------------------------------------------------------- coefficient
    def set_coefficient(self, eps):
        """The cell coefficient eps of this rank's block (shape ``(n_x, n_y, n_z)`` of the
        block, >= 0, 0 in a blocked cell); rebuilds the face transmissibilities (with the
        neighbours' cells through one halo fill), the block cycle and the coarse operator."""
        eps = np.ascontiguousarray(eps, np.float64)
        if eps.shape != self.shape:
            raise ValueError(f"eps has shape {eps.shape}, this rank's block has {self.shape}")
        self.eps = eps
        self.open = eps > 0.0
        halo = np.zeros(self.halo.local_shape(1))
        halo[0, 1:-1, 1:-1, 1:-1] = eps
        self.halo.fill(halo)
        faces = face_harmonic_means(halo[0], self._geometry)
        self.t = []
        for a in range(3):
            conductance = self._geometry[a][0]
            b, c = [d for d in range(3) if d != a]
            face = faces[a]
            shape = [1, 1, 1]
            shape[a] = -1
            sb, sc = [1, 1, 1], [1, 1, 1]
            sb[b], sc[c] = -1, -1
            area = self._widths[b].reshape(sb) * self._widths[c].reshape(sc)
            self.t.append(np.ascontiguousarray(face * conductance.reshape(shape) * area))
        self.local.set_coefficient(eps if np.any(self.open) else np.ones(self.shape))
        self.open_volume = float(global_sum(self.comm, float(self.volume[self.open].sum())))
        self._coarse_operator()

    def _coarse_operator(self):
        """``A_0 = Z^T A Z`` (ranks x ranks): minus the transmissibility summed over the
        faces between two blocks off the diagonal, their row sums on it; its
        pseudo-inverse."""
        ranks = self.comm.size
        row = np.zeros(ranks)
        for a in range(3):
            for side, face in ((-1, 0), (+1, self.shape[a])):
                other = self.halo.neighbours[a][0 if side < 0 else 1]
                if other is None or other == self.comm.rank:
                    continue
                index = [slice(None)] * 3
                index[a] = face
                row[other] += float(self.t[a][tuple(index)].sum())
        rows = np.array(self.comm.allgather(row))
        a0 = rows.copy()
        np.fill_diagonal(a0, 0.0)
        a0 = 0.5 * (a0 + a0.T)               # the two sides' sums: equal up to round-off
        a0 -= np.diag(a0.sum(axis=1))         # A_0 = Z^T A Z (negative semi-definite)
        has_open = np.array(self.comm.allgather(bool(np.any(self.open))))
        self.coarse_inverse = np.zeros((ranks, ranks))
        keep = np.nonzero(has_open)[0]
        if keep.size:
            self.coarse_inverse[np.ix_(keep, keep)] = np.linalg.pinv(a0[np.ix_(keep, keep)])

    # ---------------------------------------------------------------- operator
    def apply_integrated(self, phi):
        """``(A phi)_c`` of this rank's cells (integrated form), one halo fill."""
        halo = np.zeros(self.halo.local_shape(1))
        halo[0, 1:-1, 1:-1, 1:-1] = phi
        self.halo.fill(halo)
        out = np.empty(self.shape)
        _apply_with_halo(halo[0], self.t[0], self.t[1], self.t[2], out)
        return out

    def _dot(self, a, b):
        return float(global_sum(self.comm, float(np.vdot(a, b))))

    def _coarse(self, v):
        """``Q v = Z A_0^+ Z^T v``: the block-constant correction (one allgather)."""
        sums = np.array(self.comm.allgather(float(v[self.open].sum())))
        return float(self.coarse_inverse[self.comm.rank] @ sums) * self.open

    def _blocks(self, v):
        """``M_N v``: the V-cycle of each block alone."""
        if not np.any(self.open):
            return np.zeros(self.shape)
        return self.local.precondition(v * self.open) * self.open

    def _precondition(self, r):
        """``z = Q r + (I - Q A) M_N (I - A Q) r``: the block cycles balanced by the coarse
        correction (symmetric; two operator products per application)."""
        q = self._coarse(r)
        w = self._blocks(r - self.apply_integrated(q))
        return q + w - self._coarse(self.apply_integrated(w))

    def _remove_mean(self, phi):
        mean = float(global_sum(self.comm, float((phi * self.volume)[self.open].sum()))) \
            / self.open_volume
        return (phi - mean) * self.open

    # ---------------------------------------------------------------- solve
    def solve(self, rhs, tolerance=1e-8, max_iterations=200):
        """Solve div(eps grad phi) = rhs on the whole grid; ``rhs`` and the result are this
        rank's block. As ``numerics.poisson.PoissonSolver.solve``: the volume-weighted mean
        of rhs over the open cells is removed first, the solution has zero mean, the
        tolerance is on ``||b - A phi||_2 / ||b||_2`` of the integrated system over all
        ranks. Returns ``(phi, info)`` with ``iterations``, ``relative_residual``,
        ``removed_mean``."""
        rhs = np.ascontiguousarray(rhs, np.float64)
        if rhs.shape != self.shape:
            raise ValueError(f"rhs has shape {rhs.shape}, this rank's block has {self.shape}")
        removed = float(global_sum(self.comm, float((rhs * self.volume)[self.open].sum()))) \
            / self.open_volume
        b = (rhs - removed) * self.volume * self.open
        bnorm = math.sqrt(self._dot(b, b))
        info = {"iterations": 0, "relative_residual": 0.0, "removed_mean": removed,
                "method": "schwarz-pcg", "ranks": self.comm.size}
        x = np.zeros(self.shape)
        if bnorm == 0.0:
            return x, info
        r = b.copy()
        z = self._precondition(r)
        p = z.copy()
        rz = self._dot(r, z)
        res = 1.0
        for it in range(1, max_iterations + 1):
            ap = self.apply_integrated(p)
            alpha = rz / self._dot(p, ap)
            x += alpha * p
            r -= alpha * ap
            res = math.sqrt(self._dot(r, r)) / bnorm
            if res <= tolerance:
                info.update(iterations=it, relative_residual=res)
                return self._remove_mean(x), info
            z = self._precondition(r)
            rz_new = self._dot(r, z)
            p *= rz_new / rz
            p += z
            rz = rz_new
        raise ValueError(f"distributed PCG did not converge: relative residual {res:.3e} "
                         f"after {max_iterations} iterations (tolerance {tolerance:.1e}) on "
                         f"{self.comm.size} ranks")
