"""The multigrid V-cycle of ``numerics.poisson`` across the blocks of a decomposition.

The serial preconditioner of the MG-PCG solve (``numerics.poisson``, "Solvers": cell pairs
merged per axis, semi-coarsening across the line axis of an anisotropic grid, red-black or
zebra-line Gauss-Seidel, linear prolongation P and restriction P^T, a direct solve on the
coarsest level) is run on the ranks' blocks level by level:

- **Block levels.** Along a coarsened axis each block pairs its own cells from its first
  one (an odd block keeps a single cell at its end), so every merged pair lies in one block
  and the coarsening is local. The axes coarsened are the serial rule's among those some
  block can still pair along: once the blocks are one cell thick across the split axes, the
  line axis (whole in every block) coarsens, where the serial code would go on merging
  across the blocks. Where every split position is even these are the serial
  hierarchy's pairs and the cycle is the serial one; an odd split gives another hierarchy
  of the same kind (the serial code also leaves a single cell at the end of an odd axis).
  Each block level keeps its face transmissibilities on the ``n_a + 1`` faces of its block
  (a block face carries the whole grid's coefficient there), and every operation that reads
  a neighbour cell fills one ghost layer first (``parallel.halo``): the residual, each colour
  of a Gauss-Seidel sweep (the colours are those of the whole grid's cell indices, so the
  sweep is the serial one), each Jacobi sweep, the restriction (it reads the fine residual
  one cell beyond the block) and the prolongation (it reads the coarse correction one cell
  beyond). The transfers are the serial 1-D interpolation matrices of the whole axis,
  restricted to the block's rows and to its columns with one ghost on either side.
- **The gathered level.** The first level that is small (at most ``GATHER_CELLS`` cells over
  the whole grid), or that no block can coarsen further, is gathered on every rank (one
  ``allgather`` of the restricted residual per cycle) and its V-cycle is the serial one
  (``numerics.poisson.vcycle``, with the serial solver's line axis), run redundantly; each
  rank takes its block of the answer (with the ghosts the prolongation reads).

Each line of the line smoother is solved whole by the Thomas algorithm, so the line axis is
the serial solver's choice among the axes the blocks hold whole
(``DistributedMultigrid.line_axis_of``): where the decomposition splits the serial line
axis, another axis or the point smoother with full coarsening takes its place (a different
cycle, more iterations on a strongly anisotropic grid). Where the line axis is the serial
one and every split is even, the cycle is the serial cycle's operator up to the order of
sums (the transfer products may sum a row's entries in another column order); the
Gauss-Seidel updates are the serial expressions.

Kernel locals as in ``numerics.poisson``: ``phi`` a block field with one ghost layer
``(n_x + 2, n_y + 2, n_z + 2)``, ``b`` the integrated right-hand side of the block's cells,
``tx, ty, tz`` the transmissibilities of the block's faces ``(n_x + 1, n_y, n_z)``, ...
(face i between cells i - 1 and i), ``parity`` the parity of the block's first cell in the
whole grid.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange
from scipy import sparse

from grainflow.numerics.compile import parallel_and_serial, runs_parallel
from grainflow.numerics.poisson import _Level, _apply_along, _block_mean, _interpolation_1d, \
    coarse_faces, coarsen_levels, coarsened_axes, line_axis_choice, parity_colouring, vcycle
from grainflow.parallel.block_geometry import block_transmissibilities
from grainflow.parallel.communicator import gather_blocks
from grainflow.parallel.decomposition import BlockDecomposition
from grainflow.parallel.halo import HaloExchange

#: the whole-grid size from which a level is gathered and its cycle run on every rank
#: (module docstring): below it the halo fills of a block level cost more than the
#: redundant work saves
GATHER_CELLS = 4096


# --------------------------------------------------------------------------------------
# kernels on a block with one ghost layer
# --------------------------------------------------------------------------------------

@njit(inline="always", cache=True)
def _neighbour_sums(phi, tx, ty, tz, i, j, k):
    """``(sum_f T_f, sum_f T_f phi_nb)`` of the block's cell (i, j, k), the neighbours read
    from ``phi`` with its ghosts (the order of the serial kernels' sums)."""
    d = (tx[i, j, k] + tx[i + 1, j, k] + ty[i, j, k] + ty[i, j + 1, k]
         + tz[i, j, k] + tz[i, j, k + 1])
    s = (tx[i, j, k] * phi[i, j + 1, k + 1]
         + tx[i + 1, j, k] * phi[i + 2, j + 1, k + 1]
         + ty[i, j, k] * phi[i + 1, j, k + 1]
         + ty[i, j + 1, k] * phi[i + 1, j + 2, k + 1]
         + tz[i, j, k] * phi[i + 1, j + 1, k]
         + tz[i, j, k + 1] * phi[i + 1, j + 1, k + 2])
    return d, s


def _rbgs_halo_py(phi, b, tx, ty, tz, color, parity):
    """One Gauss-Seidel half sweep on the block's cells whose whole-grid index sum has the
    parity ``color``: phi_c = (sum_f T_f phi_nb - b_c) / sum_f T_f (``numerics.poisson``,
    ``_rbgs_py``); the ghosts hold the neighbours' current values."""
    nx, ny, nz = b.shape
    for i in prange(nx):
        for j in range(ny):
            for k in range((i + j + parity + color) % 2, nz, 2):
                d, s = _neighbour_sums(phi, tx, ty, tz, i, j, k)
                if d > 0.0:
                    phi[i + 1, j + 1, k + 1] = (s - b[i, j, k]) / d


def _jacobi_halo_py(phi, b, tx, ty, tz, omega, out):
    """Damped Jacobi on the block: out = phi + omega ((sum T phi_nb - b) / sum T - phi)
    (interior of ``out``; ``numerics.poisson._jacobi_py``)."""
    nx, ny, nz = b.shape
    for i in prange(nx):
        for j in range(ny):
            for k in range(nz):
                d, s = _neighbour_sums(phi, tx, ty, tz, i, j, k)
                c = phi[i + 1, j + 1, k + 1]
                if d > 0.0:
                    out[i + 1, j + 1, k + 1] = c + omega * ((s - b[i, j, k]) / d - c)
                else:
                    out[i + 1, j + 1, k + 1] = c


def _line_factor_halo_py(tx, ty, tz, cp, inv_den):
    """Thomas factors of the lines along axis 1 of the block (the axis held whole, its end
    faces walls: ``ty[:, 0] = ty[:, n_y] = 0``), as ``numerics.poisson._line_factor_py``:
    ``cp = -T_up / den_j``, ``inv_den = 1 / den_j``, ``den_j = d_j + T_lo cp_{j-1}``."""
    nx, ny, nz = cp.shape
    for i in prange(nx):
        for j in range(ny):
            for k in range(nz):
                lo = ty[i, j, k]
                up = ty[i, j + 1, k] if j < ny - 1 else 0.0
                d = (tx[i, j, k] + tx[i + 1, j, k] + lo + up + tz[i, j, k] + tz[i, j, k + 1])
                den = d + lo * cp[i, j - 1, k] if j > 0 else d
                if den > 0.0:
                    inv_den[i, j, k] = 1.0 / den
                    cp[i, j, k] = -up / den
                else:  # a blocked cell: it keeps phi = 0
                    inv_den[i, j, k] = 0.0
                    cp[i, j, k] = 0.0


def _line_gs_halo_py(src, dst, b, tx, ty, tz, cp, inv_den, color, parity):
    """Line relaxation along axis 1 on the block (``numerics.poisson._line_gs_py``): every
    line (i, :, k) whose whole-grid ``i + k`` has the parity ``color`` (all lines when
    color < 0) solved exactly with its off-line neighbours from ``src`` (ghosts filled),
    written to ``dst`` (``src is dst``: zebra Gauss-Seidel)."""
    nx, ny, nz = b.shape
    step = 1 if color < 0 else 2
    for i in prange(nx):
        k0 = 0 if color < 0 else (i + parity + color) % 2
        for j in range(ny):
            for k in range(k0, nz, step):
                s = (tx[i, j, k] * src[i, j + 1, k + 1]
                     + tx[i + 1, j, k] * src[i + 2, j + 1, k + 1]
                     + tz[i, j, k] * src[i + 1, j + 1, k]
                     + tz[i, j, k + 1] * src[i + 1, j + 1, k + 2]
                     - b[i, j, k])
                if j > 0:
                    s += ty[i, j, k] * dst[i + 1, j, k + 1]
                dst[i + 1, j + 1, k + 1] = s * inv_den[i, j, k]
        for j in range(ny - 2, -1, -1):
            for k in range(k0, nz, step):
                dst[i + 1, j + 1, k + 1] -= cp[i, j, k] * dst[i + 1, j + 2, k + 1]


def _residual_halo_py(phi, b, tx, ty, tz, r):
    """r = b - A phi on the block's cells (eq. (2) of ``numerics.poisson``)."""
    nx, ny, nz = b.shape
    for i in prange(nx):
        for j in range(ny):
            for k in range(nz):
                c = phi[i + 1, j + 1, k + 1]
                a = (tx[i, j, k] * (phi[i, j + 1, k + 1] - c)
                     + tx[i + 1, j, k] * (phi[i + 2, j + 1, k + 1] - c)
                     + ty[i, j, k] * (phi[i + 1, j, k + 1] - c)
                     + ty[i, j + 1, k] * (phi[i + 1, j + 2, k + 1] - c)
                     + tz[i, j, k] * (phi[i + 1, j + 1, k] - c)
                     + tz[i, j, k + 1] * (phi[i + 1, j + 1, k + 2] - c))
                r[i, j, k] = b[i, j, k] - a


_rbgs_par, _rbgs_ser = parallel_and_serial(_rbgs_halo_py, cache=True)
_jacobi_par, _jacobi_ser = parallel_and_serial(_jacobi_halo_py, cache=True)
_line_factor_par, _line_factor_ser = parallel_and_serial(_line_factor_halo_py, cache=True)
_line_gs_par, _line_gs_ser = parallel_and_serial(_line_gs_halo_py, cache=True)
_residual_par, _residual_ser = parallel_and_serial(_residual_halo_py, cache=True)
#: ``r = b - A phi`` on a block with one ghost layer (serial build; ``_residual_halo_py``)
residual_with_ghosts = _residual_ser


# --------------------------------------------------------------------------------------
# geometry of a block level
# --------------------------------------------------------------------------------------

def coarsen_block_face_eps(face_eps, widths, coarsen):
    """The next level's face coefficients on the coarse block's faces: along a coarsened
    axis every other face (and the block's last), each the width-weighted mean over the
    fine faces that make it up across the other axes (``numerics.poisson``,
    ``_coarsen_face_eps``, on ``n_a + 1`` faces)."""
    starts = [np.arange(0, w.size, 2) if c else np.arange(w.size)
              for w, c in zip(widths, coarsen)]
    out = []
    for ax in range(3):
        e = np.take(face_eps[ax], np.append(starts[ax], widths[ax].size), axis=ax)
        for other in range(3):
            if other != ax:
                e = _block_mean(e, widths[other], starts[other], other)
        out.append(np.ascontiguousarray(e))
    return out


def block_coarse_faces(faces, splits, coarsen):
    """The next block level's whole face coordinates and split positions: along a coarsened
    axis the cells of each block paired from the block's first cell (an odd block keeps a
    single cell at its end), so that every merged pair lies in one block; where every split
    is even, these are the serial hierarchy's pairs (``numerics.poisson.coarse_faces``)."""
    faces_c, splits_c = [], []
    for f, s, c in zip(faces, splits, coarsen):
        if not c:
            faces_c.append(f)
            splits_c.append(tuple(s))
            continue
        starts = np.concatenate([np.arange(lo, hi, 2) for lo, hi in zip(s[:-1], s[1:])])
        faces_c.append(np.concatenate((f[starts], f[-1:])))
        counts = [(hi - lo + 1) // 2 for lo, hi in zip(s[:-1], s[1:])]
        splits_c.append(tuple(int(v) for v in np.concatenate(([0], np.cumsum(counts)))))
    return tuple(faces_c), tuple(splits_c)


def plan_levels(faces, splits, line_axis, gather_cells, coarse_cells):
    """The hierarchy of the distributed cycle (module docstring): per block level its whole
    face coordinates, split positions and coarsened axes, ending at the first level of at
    most ``max(gather_cells, coarse_cells)`` cells or that no block can coarsen; returns
    ``(levels, (faces, splits) of the gathered level)``."""
    levels = []
    faces, splits = tuple(faces), tuple(tuple(s) for s in splits)
    while True:
        shape = tuple(f.size - 1 for f in faces)
        # the serial rule on the axes some block can still pair along (a block of one cell
        # cannot): the line axis coarsens once no other such axis is left
        coarsen = [n > 2 and max(np.diff(s)) > 1 for n, s in zip(shape, splits)]
        if line_axis is not None and any(c for a, c in enumerate(coarsen) if a != line_axis):
            coarsen[line_axis] = False
        if math.prod(shape) <= max(gather_cells, coarse_cells) or not any(coarsen):
            return levels, (faces, splits)
        levels.append((faces, splits, coarsen))
        faces, splits = block_coarse_faces(faces, splits, coarsen)


def serial_cycle_cells(faces, line_axis, coarse_cells):
    """Cells of every level of the serial hierarchy from a level of ``faces`` down (the
    gathered level's cycle, run on every rank), as ``numerics.poisson.coarsen_levels``
    coarsens."""
    total = 0
    while True:
        shape = tuple(f.size - 1 for f in faces)
        total += math.prod(shape)
        coarsen = coarsened_axes(shape, line_axis)
        if math.prod(shape) <= coarse_cells or not any(coarsen):
            return total
        faces, _ = coarse_faces(faces, coarsen)


def ghost_columns(block, n, periodic):
    """Whole-axis cell index of each entry of a block's axis with one ghost per side
    (``lo - 1, lo, ..., hi``): wrapped on a periodic axis, clipped at a box face (the
    transfers give such a ghost zero weight)."""
    lo, hi = block
    index = np.arange(lo - 1, hi + 1)
    return index % n if periodic else np.clip(index, 0, n - 1)


def block_transfer(matrix, rows, columns, n_columns, periodic):
    """The block's part of a whole-axis transfer ``matrix`` (CSR): its ``rows`` (a range of
    the block's cells) against the block's columns with one ghost per side (``columns``,
    ``(lo, hi)`` of the column axis, ``n_columns`` its whole length). Returns a CSR matrix
    ``(len(rows), hi - lo + 2)``; raises if a row reaches beyond the ghosts."""
    lo, hi = columns
    sub = matrix[rows[0]:rows[1]].tocoo()
    local = np.full(sub.col.size, -1)
    inside = (sub.col >= lo) & (sub.col < hi)
    local[inside] = sub.col[inside] - lo + 1
    below, above = (lo - 1) % n_columns if periodic else lo - 1, \
        hi % n_columns if periodic else hi
    local[~inside & (sub.col == below)] = 0
    local[~inside & (sub.col == above)] = hi - lo + 1
    if np.any(local < 0):
        raise ValueError("a transfer reaches more than one cell beyond the block")
    return sparse.csr_matrix((sub.data, (sub.row, local)),
                             shape=(rows[1] - rows[0], hi - lo + 2))


class BlockLevel:
    """One distributed multigrid level: this rank's block of a level's grid (module
    docstring, "Block levels").

    Parameters
    ----------
    faces : tuple of three 1-D arrays
        The whole level's face coordinates [m].
    periodic : tuple of bool
    decomposition : BlockDecomposition
        The level's blocks.
    comm : communicator
    face_eps : list of three arrays
        The face coefficients of the block's ``n_a + 1`` faces per axis.
    line_axis : int or None
        The line-relaxation axis (held whole by every block), or None.
    """

    def __init__(self, faces, periodic, decomposition, comm, face_eps, line_axis):
        self.faces, self.periodic, self.line_axis = faces, periodic, line_axis
        self.whole_shape = tuple(f.size - 1 for f in faces)
        self.halo = HaloExchange(decomposition, comm, 1)
        self.block, self.shape = self.halo.block, self.halo.block_shape
        self.widths = [np.diff(f[lo:hi + 1]) for f, (lo, hi) in zip(faces, self.block)]
        self.t = block_transmissibilities(face_eps, faces, periodic, self.block)
        self.parity = sum(lo for lo, _ in self.block) % 2
        parallel = runs_parallel("pressure", int(np.prod(self.shape)))
        self._rbgs = _rbgs_par if parallel else _rbgs_ser
        self._jacobi = _jacobi_par if parallel else _jacobi_ser
        self._line_gs = _line_gs_par if parallel else _line_gs_ser
        self._residual = _residual_par if parallel else _residual_ser
        self.red_black = parity_colouring(self.whole_shape, periodic)
        self.prolong = self.restrict = None
        if line_axis is not None:
            perm = {0: (1, 0, 2), 1: (0, 1, 2), 2: (0, 2, 1)}[line_axis]
            plane = [a for a in range(3) if a != line_axis]
            self.line_perm = perm
            self.line_t = tuple(self.t[a].transpose(perm) for a in (plane[0], line_axis,
                                                                     plane[1]))
            shape = tuple(self.shape[a] for a in perm)
            self.line_cp, self.line_inv_den = np.zeros(shape), np.zeros(shape)
            (_line_factor_par if parallel else _line_factor_ser)(
                *self.line_t, self.line_cp, self.line_inv_den)
            self.line_parity = (self.block[plane[0]][0] + self.block[plane[1]][0]) % 2
            self.line_zebra = parity_colouring(self.whole_shape, periodic, plane)

    # ------------------------------------------------------------------ fields
    def padded(self):
        """A zero field of the block with one ghost layer."""
        return np.zeros(tuple(n + 2 for n in self.shape))

    def interior(self, phi):
        return phi[1:-1, 1:-1, 1:-1]

    def fill(self, phi):
        """Fill the ghost layer of ``phi`` from the neighbours (in place)."""
        self.halo.fill(phi[None])
        return phi

    def residual(self, phi, b):
        """``b - A phi`` on the block's cells (the ghosts of ``phi`` filled first)."""
        self.fill(phi)
        r = np.empty(self.shape)
        self._residual(phi, b, *self.t, r)
        return r

    def set_transfers(self, coarse, coarsen):
        """Prolongation and restriction between this level and the ``coarse`` level
        given as its block ``(lo, hi)`` per axis and its whole face coordinates), per axis
        from the padded axis (one ghost per side) to the cells; along an axis that is not
        coarsened both are the interior's slice."""
        coarse_block, coarse_faces_ = coarse
        self.prolong, self.restrict = [], []
        for a in range(3):
            if not coarsen[a]:
                n = self.shape[a]
                self.prolong.append(sparse.eye(n, n + 2, k=1, format="csr"))
                self.restrict.append(self.prolong[-1])
                continue
            p = _interpolation_1d(self.faces[a], coarse_faces_[a], self.periodic[a]).tocsr()
            n_fine, n_coarse = self.whole_shape[a], coarse_faces_[a].size - 1
            self.prolong.append(block_transfer(p, self.block[a], coarse_block[a], n_coarse,
                                               self.periodic[a]))
            self.restrict.append(block_transfer(p.T.tocsr(), coarse_block[a], self.block[a],
                                                n_fine, self.periodic[a]))

    def restrict_residual(self, r):
        """``P^T r`` on the coarse block: the fine residual read one cell beyond the block."""
        padded = self.padded()
        self.interior(padded)[...] = r
        self.fill(padded)
        return _apply_along(self.restrict, padded)

    def prolong_correction(self, coarse_padded):
        """``P x_c`` on this block from the coarse correction with its ghosts filled."""
        return _apply_along(self.prolong, coarse_padded)

    # ------------------------------------------------------------------ smoothing
    def smooth(self, phi, b, sweeps, reverse, zero=False):
        """``sweeps`` Gauss-Seidel sweeps (or damped Jacobi, as ``numerics.poisson._Level``)
        on ``phi`` (with ghosts), the colours in reverse order when ``reverse``. ``zero``:
        ``phi`` is zero, ghosts included (``padded()``), so its first halo fill is left out;
        the sweeps are the same."""
        fills = iter([not zero])
        if self.line_axis is not None:
            return self._line_smooth(phi, b, sweeps, reverse, fills)
        if self.red_black:
            order = (1, 0) if reverse else (0, 1)
            for _ in range(sweeps):
                for color in order:
                    self._fill_unless_skipped(phi, fills)
                    self._rbgs(phi, b, *self.t, color, self.parity)
            return phi
        out = self.padded()
        for _ in range(sweeps):
            self._fill_unless_skipped(phi, fills)
            self._jacobi(phi, b, *self.t, 0.8, out)
            phi, out = out, phi
        return phi

    def _fill_unless_skipped(self, phi, fills):
        """Fill the ghosts of ``phi`` unless the next of ``fills`` (then True) says no."""
        if next(fills, True):
            self.fill(phi)

    def _line_smooth(self, phi, b, sweeps, reverse, fills):
        perm = self.line_perm
        bp = b.transpose(perm)
        args = (*self.line_t, self.line_cp, self.line_inv_den)
        if self.line_zebra:
            order = (1, 0) if reverse else (0, 1)
            for _ in range(sweeps):
                for color in order:
                    self._fill_unless_skipped(phi, fills)
                    pp = phi.transpose(perm)
                    self._line_gs(pp, pp, bp, *args, color, self.line_parity)
            return phi
        out = self.padded()
        for _ in range(sweeps):
            self._fill_unless_skipped(phi, fills)
            self._line_gs(phi.transpose(perm), out.transpose(perm), bp, *args, -1,
                          self.line_parity)
            inner, new = self.interior(phi), self.interior(out)
            new -= inner
            new *= 0.8
            inner += new
        return phi


class DistributedMultigrid:
    """The V-cycle of ``numerics.poisson`` on the blocks of a decomposition (module
    docstring).

    Parameters
    ----------
    faces : tuple of three 1-D arrays
        The whole grid's face coordinates [m].
    periodic : tuple of bool
    decomposition : BlockDecomposition
    comm : communicator
    smoothing_sweeps, coarse_cells : int
        As ``numerics.poisson.PoissonSolver``.
    gather_cells : int
        Levels of at most this many cells (whole grid) are gathered (module docstring).
    """

    def __init__(self, faces, periodic, decomposition, comm, smoothing_sweeps=2,
                 coarse_cells=512, gather_cells=GATHER_CELLS):
        self.faces = tuple(np.asarray(f, np.float64) for f in faces)
        self.periodic = tuple(bool(p) for p in periodic)
        self.decomposition, self.comm = decomposition, comm
        self.sweeps, self.coarse_cells = int(smoothing_sweeps), int(coarse_cells)
        self.gather_cells = int(gather_cells)
        self.line_axis = self.line_axis_of(self.faces, self.periodic, decomposition)
        self.serial_line_axis = self.line_axis_of(self.faces, self.periodic)
        self.levels = []
        self.serial_hierarchy = True

    @staticmethod
    def line_axis_of(faces, periodic, decomposition=None):
        """The line-relaxation axis (or None): the serial solver's choice for the whole grid
        among the axes the blocks of ``decomposition`` hold whole (all axes without one)."""
        widths = [np.diff(f) for f in faces]
        whole = tuple(range(3)) if decomposition is None else \
            tuple(a for a in range(3) if decomposition.dims[a] == 1)
        return line_axis_choice(widths, tuple(w.size for w in widths), tuple(periodic),
                                whole)

    # ------------------------------------------------------------------ hierarchy
    def set_face_eps(self, face_eps):
        """Build the hierarchy from the fine block's face coefficients (``n_a + 1`` faces per
        axis, the harmonic means of ``parallel.block_geometry.face_harmonic_means``)."""
        levels, (faces_g, splits_g) = plan_levels(self.faces, self.decomposition.splits,
                                                  self.line_axis, self.gather_cells,
                                                  self.coarse_cells)
        dims, rank, eps = self.decomposition.dims, self.comm.rank, face_eps
        blocks = [BlockDecomposition(tuple(f.size - 1 for f in faces), dims, self.periodic,
                                     splits) for faces, splits, _ in levels]
        gathered = BlockDecomposition(tuple(f.size - 1 for f in faces_g), dims, self.periodic,
                                      splits_g)
        self.levels = []
        # the serial line axis on the block levels, every merged pair one of the serial
        # hierarchy's
        self.serial_hierarchy = self.line_axis == self.serial_line_axis
        for index, ((faces, splits, coarsen), decomposition) in enumerate(zip(levels, blocks)):
            level = BlockLevel(faces, self.periodic, decomposition, self.comm, eps,
                               self.line_axis)
            coarse = blocks[index + 1] if index + 1 < len(blocks) else gathered
            coarse_faces_ = levels[index + 1][0] if index + 1 < len(levels) else faces_g
            level.set_transfers((coarse.block(rank), coarse_faces_), coarsen)
            self.serial_hierarchy &= coarsen == coarsened_axes(decomposition.shape,
                                                               self.line_axis) \
                and all(s % 2 == 0 for a in range(3) if coarsen[a] for s in splits[a][1:-1])
            eps = coarsen_block_face_eps(eps, level.widths, coarsen)
            self.levels.append(level)
        self._gather_level(faces_g, gathered, eps)

    def _gather_level(self, faces, decomposition, face_eps):
        """The serial hierarchy of the gathered level (module docstring) from the blocks'
        face coefficients: each block's lower faces placed in the whole level's arrays (face
        0 of a non-periodic axis has zero conductance, whatever its coefficient)."""
        block = decomposition.block(self.comm.rank)
        lower = [np.take(e, np.arange(e.shape[a] - 1), axis=a) for a, e in enumerate(face_eps)]
        pieces = self.comm.allgather((block, lower))
        shape = tuple(f.size - 1 for f in faces)
        whole = [np.empty(shape) for _ in range(3)]
        for (x, y, z), values in pieces:
            for a in range(3):
                whole[a][x[0]:x[1], y[0]:y[1], z[0]:z[1]] = values[a]
        fine = _Level(faces, self.periodic, whole, self.serial_line_axis)
        self.serial_levels = coarsen_levels(fine, self.periodic, self.serial_line_axis,
                                            self.coarse_cells)
        self.gathered_block = block
        self.gathered_decomposition = decomposition
        self.gathered_columns = [ghost_columns(block[a], shape[a], self.periodic[a])
                                 for a in range(3)]

    # ------------------------------------------------------------------ cycle
    def cycle(self, b):
        """One V-cycle on the fine block's integrated residual ``b``: this block's part of
        the correction (an approximation of ``A^+ b``; the constants not removed)."""
        if not self.levels:
            whole = self._gather_whole(b)
            (x0, x1), (y0, y1), (z0, z1) = self.gathered_block
            return np.ascontiguousarray(whole[x0:x1, y0:y1, z0:z1])
        return self.levels[0].interior(self._cycle(0, b)).copy()

    def _gather_whole(self, b):
        """The serial cycle of the gathered level on the whole level's residual."""
        whole = gather_blocks(self.comm, self.gathered_decomposition, b)
        return vcycle(self.serial_levels, 0, whole, self.sweeps)

    def _cycle(self, index, b):
        """The cycle from block level ``index``: returns the level's field with ghosts."""
        level = self.levels[index]
        phi = level.smooth(level.padded(), b, self.sweeps, reverse=False, zero=True)
        coarse_b = level.restrict_residual(level.residual(phi, b))
        if index + 1 < len(self.levels):
            coarse = self.levels[index + 1].fill(self._cycle(index + 1, coarse_b))
        else:
            coarse = self._gather_whole(coarse_b)[np.ix_(*self.gathered_columns)]
        level.interior(phi)[...] += level.prolong_correction(coarse)
        return level.smooth(phi, b, self.sweeps, reverse=True)
