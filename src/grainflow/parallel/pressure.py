"""The pressure equation div(eps grad phi) = rhs solved across ranks.

The operator is that of ``numerics.poisson`` (eqs. (1)-(3) there: the 7-point finite-volume
operator ``(A phi)_c = sum_f T_f (phi_nb - phi_c)``, ``T_f = eps_f a_f / (h_l + h_r)``, the
harmonic face mean eps_f), assembled on each rank's block from the whole grid's face
coordinates and the fluid fraction of its block plus one halo layer, so a block face carries
exactly the coefficient the undivided grid has there.

Solver: conjugate gradients with one of two preconditioners, chosen by ``method``:

- ``"mgpcg"``: the serial solver's multigrid V-cycle run across the blocks
  (``parallel.multigrid``), the constants over the open cells removed as in the serial
  MG-PCG. Where the blocks hold the serial line-relaxation axis whole (the wall-normal axis
  of a wall-refined channel: every registered case) and the splits are even it is the
  serial iteration up to the order of sums: the same iteration counts and solutions within
  1e-15 of the serial ones (``tests/mpi/check_pressure.py``); elsewhere a cycle of the same
  kind on the axes the blocks hold whole.
- ``"schwarz-pcg"``: a two-level additive Schwarz preconditioner,

    M^-1 r = sum_p R_p^T V_p(R_p r) + Z A_0^+ Z^T r,      A_0 = Z^T A Z,

  ``V_p`` one symmetric multigrid V-cycle of ``numerics.poisson`` on block p alone (zero
  flux at its cut faces, periodic where the block spans a periodic axis), ``Z`` the
  indicators of the open cells of the coarse cells (each block cut into pieces of about
  ``COARSE_WIDTH`` = 8 cells per axis, at least two, at most ``COARSE_MAX`` over the whole
  grid: the smooth error across the cut faces, which the block cycles cannot reduce, is
  corrected on them) and ``A_0^+`` a generalised inverse of the coarse operator (sparse LU
  on every rank, one coarse cell of each connected part pinned). Both terms are symmetric,
  so CG applies. The older path, kept for comparison: it needs 2-5 x the multigrid's
  iterations (the sediment grid on 2 ranks at 1e-6: 17.9 against 4.0,
  ``benchmarks/fluid_ranks.py``; with one coarse cell per block 40 to a relative residual
  of 1e-8, with pieces of 8 cells 25; ``benchmarks/pressure_ranks.py 120,65,60 2,1,1``,
  random eps in 0.5-1).
- ``"auto"`` (default): ``"mgpcg"``; but for a constant coefficient without blocked cells
  on a grid of at most ``DIRECT_CELLS`` cells, the serial solver's direct method (FFT or fast
  diagonalisation, ``numerics.poisson``) on the whole right-hand side, gathered on every
  rank by one ``allgather`` and solved there redundantly: the serial bits, at the cost of
  the serial solve on every rank (the SSCP-I grid of 24,000 cells: 1.5 ms) and of sending
  the block to every other rank, which limits it to small grids and few ranks. On a larger
  grid with two periodic uniform axes and one bounded axis held whole (the sediment
  channel), where the blocks split one periodic axis alone: the slab FFT solve
  (``parallel.fft_pressure``), the serial FFT solve with two all-to-all transposes, each
  rank transforming and solving its share. Elsewhere the multigrid.

Dot products and the means go through ``parallel.communicator.global_sum``; the operator
needs one halo fill per iteration.
"""

from __future__ import annotations

import math

import numpy as np

from scipy import sparse
from scipy.sparse import csgraph, linalg as sparse_linalg

from grainflow.numerics.poisson import PoissonSolver
from grainflow.parallel.block_geometry import block_axis_geometry, block_transmissibilities, \
    face_harmonic_means
from grainflow.parallel.communicator import SerialCommunicator, gather_blocks, global_max, \
    global_min, global_sum
from grainflow.parallel.fft_pressure import SlabFFTPoisson, slab_axes
from grainflow.parallel.halo import HaloExchange
from grainflow.parallel.multigrid import GATHER_CELLS, DistributedMultigrid, \
    residual_with_ghosts


#: the coarse cells of the preconditioner (module docstring): about this many fine cells
#: per axis (and at least two), at most COARSE_MAX of them over the whole grid (their
#: operator is factorised on every rank at each change of the coefficient: 15 ms for 900
#: coarse cells, 350 ms for 7200, measured)
COARSE_WIDTH = 8
COARSE_MAX = 4096
#: the preconditioners (module docstring); "auto": the multigrid cycle (or the gathered
#: direct solve)
METHODS = ("auto", "mgpcg", "schwarz-pcg")
#: "auto" with a constant coefficient on a grid of at most this many cells: the serial direct
#: solve of the gathered right-hand side on every rank (module docstring)
DIRECT_CELLS = 65536


def coarse_lines(splits, ranks, width=COARSE_WIDTH, maximum=COARSE_MAX):
    """The preconditioner's coarse grid lines per axis (module docstring): each block of
    ``splits`` (per axis the split positions ``(0, ..., n_a)``) cut into pieces of about
    ``width`` cells (at least two; one piece per block on one rank), the width doubled until
    the whole grid has at most ``maximum`` coarse cells. Returns three arrays of lines."""
    while True:
        lines = []
        for axis_splits in splits:
            axis = [0]
            for lo, hi in zip(axis_splits[:-1], axis_splits[1:]):
                m = 1 if ranks == 1 else max(1, min((hi - lo) // 2, int(round((hi - lo)
                                                                             / width))))
                axis += [lo + int(round(k * (hi - lo) / m)) for k in range(1, m + 1)]
            lines.append(np.array(axis))
        if np.prod([len(v) - 1 for v in lines]) <= maximum:
            return lines
        width *= 2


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

    def __init__(self, faces, periodic, decomposition, comm=None, coarse_width=COARSE_WIDTH,
                 coarse_max=COARSE_MAX, method="auto", gather_cells=GATHER_CELLS,
                 direct_cells=DIRECT_CELLS):
        if method not in METHODS:
            raise ValueError(f"method = {method!r}: allowed {', '.join(METHODS)}")
        self.comm = comm if comm is not None else SerialCommunicator()
        self.coarse_width, self.coarse_max = int(coarse_width), int(coarse_max)
        self.faces = tuple(np.asarray(f, np.float64) for f in faces)
        self.periodic = tuple(bool(p) for p in periodic)
        self.decomposition = decomposition
        self.direct_cells = int(direct_cells) if method == "auto" else 0
        self._direct = None  # the serial solver of the whole grid (gathered direct solve)
        self.direct = False
        #: "auto" only: the slab FFT solve (``parallel.fft_pressure``) of a constant
        #: coefficient on a grid too large to gather, or None
        self.slab_fft = None
        self._slab_axes = slab_axes(self.faces, self.periodic, decomposition,
                                    self.comm.size) if method == "auto" and direct_cells > 0 \
            else None
        self.halo = HaloExchange(decomposition, self.comm, 1)
        self.block = self.halo.block
        self.shape = self.halo.block_shape
        self.whole_cells = int(np.prod(decomposition.shape))
        local_faces = [f[lo:hi + 1] for f, (lo, hi) in zip(self.faces, self.block)]
        widths = [np.diff(f) for f in local_faces]
        self.volume = (widths[0][:, None, None] * widths[1][None, :, None]
                       * widths[2][None, None, :])
        self._geometry = [block_axis_geometry(self.faces[a], self.periodic[a], *self.block[a])
                          for a in range(3)]
        self.method = "schwarz-pcg" if method == "schwarz-pcg" else "mgpcg"
        if self.method == "mgpcg":
            self.multigrid = DistributedMultigrid(self.faces, self.periodic, decomposition,
                                                  self.comm, gather_cells=gather_cells)
        else:
            # the block alone: periodic only where it spans a periodic axis
            spans = [self.periodic[a] and decomposition.dims[a] == 1 for a in range(3)]
            self.local = PoissonSolver(local_faces, periodic=spans, method="mgpcg")
            self._aggregates()
        self.set_coefficient(np.ones(self.shape))

    # ---------------------------------------------------------------- coefficient
    def set_coefficient(self, eps):
        """The cell coefficient eps of this rank's block (shape ``(n_x, n_y, n_z)`` of the
        block, >= 0, 0 in a blocked cell); rebuilds the face transmissibilities (with the
        neighbours' cells through one halo fill) and the preconditioner: the multigrid
        hierarchy, or the block cycle and the coarse operator."""
        eps = np.ascontiguousarray(eps, np.float64)
        if eps.shape != self.shape:
            raise ValueError(f"eps has shape {eps.shape}, this rank's block has {self.shape}")
        self.eps = eps
        self.open = eps > 0.0
        halo = np.zeros(self.halo.local_shape(1))
        halo[0, 1:-1, 1:-1, 1:-1] = eps
        self.halo.fill(halo)
        faces = face_harmonic_means(halo[0], self._geometry)
        self.t = block_transmissibilities(faces, self.faces, self.periodic, self.block)
        self.open_volume = float(global_sum(self.comm, float(self.volume[self.open].sum())))
        self.open_cells = int(round(float(global_sum(self.comm, float(self.open.sum())))))
        constant = self._constant_coefficient(eps)
        self.direct = self._direct_solve_for(constant)
        if self.direct:
            return
        self.slab_fft = self._slab_solve_for(constant)
        if self.slab_fft is not None:
            return
        if self.method == "mgpcg":
            self.multigrid.set_face_eps(faces)
            return
        self.local.set_coefficient(eps if np.any(self.open) else np.ones(self.shape))
        self._coarse_operator()

    def _constant_coefficient(self, eps):
        """The coefficient's value where it is one constant over the whole grid without a
        blocked cell, else None (collective)."""
        if self.open_cells < self.whole_cells:
            return None
        low = float(global_min(self.comm, float(eps.min())))
        return low if low == float(global_max(self.comm, float(eps.max()))) else None

    def _direct_solve_for(self, constant):
        """Whether the gathered direct solve takes the coefficient (module docstring): a
        ``constant``, at most ``direct_cells`` cells, and the serial solver has a direct
        method for it; sets that solver up."""
        if constant is None or self.whole_cells > self.direct_cells:
            return False
        if self._direct is None:
            self._direct = PoissonSolver(self.faces, self.periodic, method="auto")
        self._direct.set_coefficient(constant)
        return self._direct._auto_method() in ("fft", "eigen")

    def _slab_solve_for(self, constant):
        """The slab FFT solve (``parallel.fft_pressure``) of a ``constant`` coefficient
        where :func:`~grainflow.parallel.fft_pressure.slab_axes` applies, else None."""
        if constant is None or self._slab_axes is None:
            return None
        return SlabFFTPoisson(self.faces, self.periodic, self.decomposition, self.comm,
                              constant)

    def _aggregates(self):
        """The coarse cells: the lines of ``coarse_lines`` (every block cut into pieces of
        about ``coarse_width`` cells), their tensor product numbered over the whole grid;
        ``self.aggregate`` the coarse cell of each cell of the block, ``self.coarse_lines``
        the lines per axis."""
        self.coarse_lines = coarse_lines(self.decomposition.splits, self.comm.size,
                                         self.coarse_width, self.coarse_max)
        self.coarse_shape = tuple(len(lines) - 1 for lines in self.coarse_lines)
        index = [self._coarse_index(a, np.arange(lo, hi)) for a, (lo, hi)
                 in enumerate(self.block)]
        self.aggregate = np.ascontiguousarray(
            (index[0][:, None, None] * self.coarse_shape[1] + index[1][None, :, None])
            * self.coarse_shape[2] + index[2][None, None, :])

    def _coarse_index(self, axis, cells):
        """The coarse cell along ``axis`` of whole-grid cell indices ``cells``."""
        return np.searchsorted(self.coarse_lines[axis], cells, side="right") - 1

    def _coarse_operator(self):
        """``A_0 = Z^T A Z`` on the coarse cells (``_aggregates``): for every face between
        two coarse cells its transmissibility off the diagonal, the row sums (negated) on
        it, each rank adding the faces of its cells (a face it shares with the rank below
        counted by this rank alone), summed over the ranks; factorised on every rank with
        one coarse cell of each connected part pinned (a generalised inverse ``B`` with
        ``B A_0 B = B``, as the balancing correction needs)."""
        n_coarse = int(np.prod(self.coarse_shape))
        rows, cols, vals = [], [], []
        n = self.shape
        for a in range(3):
            t = self.t[a]
            lo, hi = self.block[a]
            whole = self.faces[a].size - 1
            # faces 1..n-1 inside the block, and face 0 (with the cell below: the
            # neighbour's, or the wrap of a periodic axis held whole)
            inner = [slice(None)] * 3
            inner[a] = slice(1, n[a])
            below, above = [slice(None)] * 3, [slice(None)] * 3
            below[a], above[a] = slice(0, n[a] - 1), slice(1, n[a])
            pairs = [(self.aggregate[tuple(below)], self.aggregate[tuple(above)],
                      t[tuple(inner)])]
            if lo > 0 or self.periodic[a]:
                first = [slice(None)] * 3
                first[a] = slice(0, 1)
                mine = self.aggregate[tuple(first)]
                other_cell = (lo - 1) % whole
                shift = (self._coarse_index(a, np.array([other_cell]))[0]
                         - self._coarse_index(a, np.array([lo]))[0])
                stride = int(np.prod(self.coarse_shape[a + 1:]))
                pairs.append((mine + shift * stride, mine, t[tuple(first)]))
            for c1, c2, tf in pairs:
                cross = (c1 != c2) & (tf != 0.0)
                if np.any(cross):
                    rows.append(c1[cross])
                    cols.append(c2[cross])
                    vals.append(tf[cross])
        local = (np.concatenate(rows) if rows else np.zeros(0, np.int64),
                 np.concatenate(cols) if cols else np.zeros(0, np.int64),
                 np.concatenate(vals) if vals else np.zeros(0))
        pieces = self.comm.allgather(local)
        r = np.concatenate([p[0] for p in pieces]).astype(np.int64)
        c = np.concatenate([p[1] for p in pieces]).astype(np.int64)
        v = np.concatenate([p[2] for p in pieces])
        off = sparse.coo_matrix((np.concatenate([v, v]), (np.concatenate([r, c]),
                                                          np.concatenate([c, r]))),
                                shape=(n_coarse, n_coarse)).tocsr()
        a0 = (off - sparse.diags(np.asarray(off.sum(axis=1)).ravel())).tocsc()
        counts = global_sum(self.comm, np.bincount(self.aggregate[self.open].ravel(),
                                                   minlength=n_coarse).astype(np.float64))
        used = counts > 0
        _, part = csgraph.connected_components(off, directed=False)
        pinned = np.zeros(n_coarse, bool)
        for label in np.unique(part[used]):
            pinned[np.flatnonzero(used & (part == label))[0]] = True
        self.coarse_free = used & ~pinned
        free = np.flatnonzero(self.coarse_free)
        self.coarse_solve = sparse_linalg.splu(a0[free][:, free].tocsc()) if free.size \
            else None

    # ---------------------------------------------------------------- operator
    def apply_integrated(self, phi):
        """``(A phi)_c`` of this rank's cells (integrated form), one halo fill."""
        halo = np.zeros(self.halo.local_shape(1))
        halo[0, 1:-1, 1:-1, 1:-1] = phi
        self.halo.fill(halo)
        residual = np.empty(self.shape)
        residual_with_ghosts(halo[0], np.zeros(self.shape), *self.t, residual)
        return -residual

    def _dot(self, a, b):
        return float(global_sum(self.comm, float(np.vdot(a, b))))

    def _coarse(self, v):
        """``Q v = Z B Z^T v``: the correction constant on each coarse cell (the sums over
        the coarse cells in one reduction, the coarse solve on every rank)."""
        n_coarse = self.coarse_free.size
        sums = global_sum(self.comm, np.bincount(self.aggregate.ravel(),
                                                 weights=(v * self.open).ravel(),
                                                 minlength=n_coarse))
        y = np.zeros(n_coarse)
        if self.coarse_solve is not None:
            y[self.coarse_free] = self.coarse_solve.solve(sums[self.coarse_free])
        return y[self.aggregate] * self.open

    def _blocks(self, v):
        """``M_N v``: the V-cycle of each block alone."""
        if not np.any(self.open):
            return np.zeros(self.shape)
        return self.local.precondition(v * self.open) * self.open

    def _precondition(self, r):
        """The multigrid cycle with the constants over the open cells removed (as the serial
        MG-PCG), or ``z = Q r + (I - Q A) M_N (I - A Q) r``: the block cycles balanced by the
        coarse correction (symmetric; two operator products per application)."""
        if self.method == "mgpcg":
            z = self.multigrid.cycle(r)
            if self.open_cells < self.whole_cells:
                mean = float(global_sum(self.comm, float(z[self.open].sum()))) / self.open_cells
                return (z - mean) * self.open
            return z - float(global_sum(self.comm, float(z.sum()))) / self.whole_cells
        q = self._coarse(r)
        w = self._blocks(r - self.apply_integrated(q))
        return q + w - self._coarse(self.apply_integrated(w))

    def _gathered_solve(self, rhs, tolerance, max_iterations):
        """The serial direct solve of the whole right-hand side, gathered on every rank (one
        ``allgather``); returns this block's part of the solution."""
        whole = gather_blocks(self.comm, self.decomposition, rhs)
        phi, info = self._direct.solve(whole, tolerance, max_iterations)
        (x0, x1), (y0, y1), (z0, z1) = self.block
        info.update(method=f"gathered-{info['method']}", ranks=self.comm.size)
        return np.ascontiguousarray(phi[x0:x1, y0:y1, z0:z1]), info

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
        if self.direct:
            return self._gathered_solve(rhs, tolerance, max_iterations)
        removed = float(global_sum(self.comm, float((rhs * self.volume)[self.open].sum()))) \
            / self.open_volume
        b = (rhs - removed) * self.volume * self.open
        bnorm = math.sqrt(self._dot(b, b))
        info = {"iterations": 0, "relative_residual": 0.0, "removed_mean": removed,
                "method": "slab-fft" if self.slab_fft is not None else self.method,
                "ranks": self.comm.size}
        x = np.zeros(self.shape)
        if bnorm == 0.0:
            return x, info
        if self.slab_fft is not None:
            phi = self.slab_fft.solve(b)
            r = b - self.apply_integrated(phi)
            info.update(iterations=1, relative_residual=math.sqrt(self._dot(r, r)) / bnorm)
            return self._remove_mean(phi), info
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
