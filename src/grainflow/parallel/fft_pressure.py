"""The serial FFT direct pressure solve across the blocks of a slab decomposition.

The serial solver (``numerics.poisson.PoissonSolver``, method ``"fft"``) solves
div(eps grad phi) = rhs for a constant eps on a grid with two periodic uniform axes and one
bounded (zero-flux) axis t: a real FFT along one periodic axis, a complex FFT along the
other, and for every pair of wavenumbers (k_s, k_r) the tridiagonal system along t,

    T_t,j+1 (phi_j+1 - phi_j) - T_t,j (phi_j - phi_j-1) + lambda_j(k_s, k_r) phi_j = b_j,
    lambda_j = T_s,j (2 cos(2 pi k_s / n_s) - 2) + T_r,j (2 cos(2 pi k_r / n_r) - 2),

with the transmissibilities T of eq. (2) of ``numerics.poisson`` (constant along the
periodic axes) and b the integrated right-hand side; the mode (0, 0) is pinned.

On ranks whose blocks split one periodic axis s only (the other periodic axis r and t whole
in every block: the sediment channel's grid on blocks N,1,1), :class:`SlabFFTPoisson` does
the same in slabs:

1. each rank takes the real FFT of its block along r (whole there);
2. one all-to-all hands every rank all of s for its share of the r wavenumbers;
3. the complex FFT along s, the tridiagonal solves along t (``numerics.poisson._thomas``),
   the inverse FFT along s;
4. a second all-to-all returns every rank its block, and the inverse real FFT along r.

Each rank transforms and solves 1/N of the grid, and sends (N - 1)/N of its block twice per
solve. The transforms are the serial ones in another order (r first instead of s), so the
solution agrees with the serial solver's to round-off, not bit for bit
(``tests/mpi/check_pressure.py``).
"""

from __future__ import annotations

import numba
import numpy as np
import scipy.fft

from grainflow.numerics.compile import runs_parallel
from grainflow.numerics.poisson import _face_eps, _thomas_par, _thomas_ser, \
    _transmissibilities, fft_layout, wavenumber_systems


def slab_axes(faces, periodic, decomposition, ranks):
    """``(s, t, r)`` of a slab solve (module docstring) for the grid of ``faces`` on the
    blocks of ``decomposition`` over ``ranks`` ranks, or None where it does not apply.

    It applies where the serial FFT solve does (one bounded axis t, two periodic uniform
    axes; ``numerics.poisson.fft_layout``), t is held whole, at most one periodic axis is
    split (s; the first periodic axis where none is), the ranks' blocks follow one another
    along s in rank order, and the real FFT along r has at least one wavenumber per rank.
    """
    t = fft_layout(faces, periodic)
    dims = decomposition.dims
    if t is None or t < 0 or dims[t] != 1:
        return None
    cyclic = [a for a in range(3) if a != t]
    split = [a for a in cyclic if dims[a] > 1]
    if len(split) > 1:
        return None
    s = split[0] if split else cyclic[0]
    r = cyclic[1] if s == cyclic[0] else cyclic[0]
    s_bounds = [decomposition.block(q)[s] for q in range(ranks)]
    if [lo for lo, _ in s_bounds[1:]] != [hi for _, hi in s_bounds[:-1]]:
        return None
    if decomposition.shape[r] // 2 + 1 < ranks:
        return None
    return s, t, r


def even_bounds(count, parts):
    """``parts + 1`` bounds splitting ``count`` items into near-equal consecutive parts."""
    return [(q * count) // parts for q in range(parts + 1)]


class SlabFFTPoisson:
    """The FFT direct solve of a constant coefficient on slab blocks (module docstring).

    Parameters
    ----------
    faces : tuple of three 1-D arrays
        The whole grid's face coordinates [m].
    periodic : tuple of bool
    decomposition : grainflow.parallel.decomposition.BlockDecomposition
        Blocks on which :func:`slab_axes` applies (else a ValueError).
    comm : communicator
    eps : float
        The constant coefficient (dimensionless, > 0).
    """

    def __init__(self, faces, periodic, decomposition, comm, eps):
        self.faces = tuple(np.asarray(f, np.float64) for f in faces)
        self.periodic = tuple(bool(p) for p in periodic)
        axes = slab_axes(self.faces, self.periodic, decomposition, comm.size)
        if axes is None:
            raise ValueError(f"no slab FFT solve on blocks {decomposition.describe()} of "
                             f"this grid (periodic {self.periodic})")
        self.s, self.t, self.r = axes
        self.comm = comm
        self.shape = decomposition.shape
        self.perm = (self.s, self.t, self.r)  # the block's axes in the solve's order
        self.inverse_perm = tuple(int(a) for a in np.argsort(self.perm))
        n_s, n_t, n_r = (self.shape[a] for a in self.perm)
        self.modes_r = n_r // 2 + 1
        self.mode_bounds = even_bounds(self.modes_r, comm.size)
        self.s_bounds = [decomposition.block(q)[self.s] for q in range(comm.size)]
        lo, hi = self.mode_bounds[comm.rank], self.mode_bounds[comm.rank + 1]
        # float64 numbers (two per complex value) of the two all-to-alls, by rank: forward
        # this block's s rows for rank q's wavenumbers, backward rank q's s rows for mine
        own = self.s_bounds[comm.rank][1] - self.s_bounds[comm.rank][0]
        modes = [self.mode_bounds[q + 1] - self.mode_bounds[q] for q in range(comm.size)]
        rows = [b - a for a, b in self.s_bounds]
        self._forward_counts = ([2 * own * n_t * m for m in modes],
                                [2 * n * n_t * (hi - lo) for n in rows])
        self._backward_counts = (self._forward_counts[1], self._forward_counts[0])
        self.low, self.diag, self.upp, self.pin = self._tridiagonal(float(eps), lo, hi)
        self.workers = max(1, numba.get_num_threads())
        self._thomas = _thomas_par if runs_parallel("pressure", n_s * n_t * max(hi - lo, 1)) \
            else _thomas_ser

    def _tridiagonal(self, eps, lo, hi):
        """The systems along t of this rank's wavenumbers: (lower, diagonal, upper) of
        shape (n_s, n_t, hi - lo) and the pinned zero mode (n_s, hi - lo). The
        transmissibilities are the serial solver's, on a grid of two cells along each
        periodic axis (uniform there, so the same values)."""
        reduced = []
        for a in range(3):
            f = self.faces[a]
            reduced.append(f if a == self.t else f[0] + (f[1] - f[0]) * np.arange(3.0))
        shape = tuple(g.size - 1 for g in reduced)
        t = _transmissibilities(_face_eps(np.full(shape, eps), reduced, self.periodic),
                                reduced, self.periodic)
        column = [np.ascontiguousarray(np.moveaxis(t[a], (self.s, self.t, self.r),
                                                   (0, 1, 2))[0, :, 0]) for a in self.perm]
        n_s, n_t, n_r = (self.shape[a] for a in self.perm)
        k_s = np.arange(n_s)
        k_r = np.arange(lo, hi)
        eig = (column[0][None, :, None]
               * (2.0 * np.cos(2.0 * np.pi * k_s / n_s) - 2.0)[:, None, None]
               + column[2][None, :, None]
               * (2.0 * np.cos(2.0 * np.pi * k_r / n_r) - 2.0)[None, None, :])
        low, upp, diag = wavenumber_systems(column[1][None, :, None], eig)
        pin = np.zeros((n_s, hi - lo), dtype=np.bool_)
        if lo == 0 and hi > 0:
            pin[0, 0] = True
        return low, diag, upp, pin

    def solve(self, b):
        """phi of this rank's block for the integrated right-hand side ``b`` of the block
        (its sum over the grid zero; collective). phi is determined up to a constant (the
        pinned mode); the caller removes its mean."""
        comm = self.comm
        bc = np.ascontiguousarray(np.transpose(b, self.perm))
        bh = scipy.fft.rfft(bc, axis=2, workers=self.workers)
        bounds = self.mode_bounds
        send = np.concatenate([bh[:, :, bounds[q]:bounds[q + 1]].reshape(-1)
                               for q in range(comm.size)]).view(np.float64).reshape(-1, 1)
        received = comm.alltoall_rows(send, *self._forward_counts).reshape(-1)
        # the blocks along s in rank order: all of s for this rank's wavenumbers
        n_s, n_t = self.shape[self.s], self.shape[self.t]
        ph = received.view(np.complex128).reshape(n_s, n_t, -1)
        ph = scipy.fft.fft(ph, axis=0, workers=self.workers)
        ph = np.ascontiguousarray(ph)
        self._thomas(self.low, self.diag, self.upp, ph, self.pin)
        ph = scipy.fft.ifft(ph, axis=0, workers=self.workers)
        # the rows for rank q are its s range, in rank order: the array as it lies
        back = comm.alltoall_rows(np.ascontiguousarray(ph).view(np.float64).reshape(-1, 1),
                                  *self._backward_counts).reshape(-1)
        mine = self.s_bounds[comm.rank]
        n_mine = mine[1] - mine[0]
        chunks, start = [], 0
        for q in range(comm.size):
            size = n_mine * n_t * (bounds[q + 1] - bounds[q])
            chunks.append(back[2 * start:2 * (start + size)].view(np.complex128)
                          .reshape(n_mine, n_t, -1))
            start += size
        whole_r = np.concatenate(chunks, axis=2)
        n_r = self.shape[self.r]
        phi = scipy.fft.irfft(whole_r, n=n_r, axis=2, workers=self.workers)
        return np.ascontiguousarray(np.transpose(phi, self.inverse_perm))
