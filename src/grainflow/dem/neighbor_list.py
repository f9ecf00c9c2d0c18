"""The DEM's Verlet neighbour list: the pair candidates, their packed contact state, the
skins and the test of whether the list is still valid.

Pairs are kept in half neighbour lists (one row per pair, owned by the particle in the
earlier search cell, see ``numerics.neighbors``). The builder writes fixed-width rows
(``neighbors``, ``neighbor_count``); the pairs with their springs and skipped-test
thresholds are kept packed (``numerics.neighbors.PackedRows``), and at every build the state
of each pair that stays in the list moves to its new place (``PackedRows.transferred``).

The list is stale when some particle has moved more than half its skin since the last build
(one skin for every particle, or with ``skin_lookahead`` each particle's own, from its speed:
``dem.model`` module docstring). Every ``sort_every`` builds the caller reorders the
particles by cell for memory locality (:meth:`NeighborList.cell_order`,
:meth:`NeighborList.permute`).
"""

import math

import numpy as np
from numba import prange

from grainflow.dem import integrators as integ
from grainflow.numerics import neighbors as nb
from grainflow.numerics.compile import parallel_and_serial

#: per-pair contact state components (the tangential spring [m])
STATE_DEPTH = 3
#: width of the builder's first fixed-width rows [entries]
INITIAL_WIDTH = 32


def _max_displacement_py(position, position_at_build, lower, upper, period, inv_period,
                         margin, allowed2):
    """``(excess, first_bad)``: the largest squared displacement since the last build less
    the particle's ``allowed2`` (its squared half skin; the list is stale when > 0) and the
    lowest index of a particle that is non-finite or outside the domain on a non-periodic
    axis by more than ``margin`` (``N`` when none; :func:`_bad_kind` says which). The
    scan of the drift (``integrators._kick_drift``) alone, for positions moved otherwise
    (hard-sphere relocation)."""
    n = position.shape[0]
    worst = -math.inf
    first_bad = n
    for i in prange(n):
        d2 = 0.0
        for d in range(3):
            fault, dx2 = integ.coordinate_check(position[i, d], position_at_build[i, d],
                                                lower[d], upper[d], period[d],
                                                inv_period[d], margin)
            if fault:
                first_bad = min(first_bad, i)
            d2 += dx2
        worst = max(worst, d2 - allowed2[i])
    return worst, first_bad


def _bad_kind(x, lower, upper, period, margin):
    """1 for a non-finite position ``x`` (3,), 2 for one outside the domain on a
    non-periodic axis by more than ``margin`` (the first axis that fails decides)."""
    for d in range(3):
        fault = integ.coordinate_fault(x[d], lower[d], upper[d], period[d], margin)
        if fault:
            return fault
    return 0


_max_displacement, _max_displacement_serial = parallel_and_serial(_max_displacement_py,
                                                                  cache=True)


class NeighborList:
    """Half Verlet neighbour list of one particle set, with its packed pair state.

    Parameters
    ----------
    count : int
        Number of particles (rows).
    lower, upper : (3,) float
        Domain bounds [m].
    period, inv_period : (3,) float
        Period [m] and its inverse [1/m] of each axis (0 on non-periodic axes).
    skin : float
        Verlet skin [m]; with ``skin_lookahead`` the largest per-particle skin.
    skin_min : float
        Smallest per-particle skin [m] (``skin``: one skin for all).
    skin_lookahead : float
        tau [s] of the per-particle skins ``clip(2 |v| tau, skin_min, skin)``; 0: every
        particle has ``skin``.
    sort_every : int
        The caller reorders particles by cell every this many builds (0: never).
    state_parity : (3,) float
        Signs of the per-pair state when a pair changes owner
        (``physics.contact.TANGENTIAL_STATE_PARITY``).
    parallel : bool
        Threaded transfer and unpacking of the pair state.
    width : int
        The builder's first row width [entries] (default ``INITIAL_WIDTH``); a build that
        needs more, or (``fit_width``) more than 8 fewer, builds again at the width needed.

    Attributes
    ----------
    neighbors : (N, width) int32
        The builder's fixed-width rows of the last build (partners of each particle).
    neighbor_count : (N,) int32
        Valid entries of each row.
    rows : grainflow.numerics.neighbors.PackedRows
        The same pairs packed, with their contact state and skipped-test thresholds.
    position_at_build : (N, 3) float
        Positions at the last build [m].
    half_skin2 : (N,) float
        Each particle's squared half skin at the last build [m^2].
    rebuild_count : int
        Builds so far.
    work : dict or None
        The builder's scratch arrays (``numerics.neighbors.build_neighbor_list``).
    """

    def __init__(self, count, lower, upper, period, inv_period, skin, skin_min,
                 skin_lookahead, sort_every, state_parity, parallel, width=INITIAL_WIDTH):
        self.skin = float(skin)
        self.skin_min = float(skin_min)
        self.skin_lookahead = float(skin_lookahead)
        if not 0.0 < self.skin_min <= self.skin:
            raise ValueError(f"neighbors.skin_min = {self.skin_min!r} m: must be > 0 and <= "
                             f"neighbors.skin = {self.skin!r} m")
        if not self.skin_lookahead >= 0.0:
            raise ValueError(f"neighbors.skin_lookahead = {self.skin_lookahead!r} s: must be "
                             f">= 0 (0: one skin for every particle)")
        self.lower, self.upper = lower, upper
        self.period, self.inv_period = period, inv_period
        self.sort_every = int(sort_every)
        self.state_parity = state_parity
        self.parallel = bool(parallel)
        self.half_skin2 = np.full(count, (0.5 * self.skin) ** 2)
        self.position_at_build = np.zeros((count, 3))
        self.rebuild_count = 0
        self.work = None
        self.rows = nb.PackedRows(count, STATE_DEPTH)
        self._spare_rows = nb.PackedRows(count, STATE_DEPTH)
        self._allocate_rows(count, int(width))

    # ------------------------------------------------------------------ pair state
    @property
    def history(self):
        """Per-pair contact state (N, width, 3) in the layout of ``neighbors`` (tangential
        springs [m]; zero past a row's ``neighbor_count``): a read-only copy of the packed
        state."""
        history, _ = self.rows.unpacked(self.neighbors.shape[1], self.parallel)
        history.flags.writeable = False
        return history

    @property
    def retest(self):
        """Skipped-test thresholds (N, width) [m] in the layout of ``neighbors``
        (``soft_sphere``): a read-only copy, as ``history``."""
        _, retest = self.rows.unpacked(self.neighbors.shape[1], self.parallel)
        retest.flags.writeable = False
        return retest

    def test_every_pair(self):
        """Zero every skipped-test threshold: each pair is tested at the next force pass."""
        self.rows.retest[:] = 0.0

    # ------------------------------------------------------------------ validity
    def excess_and_first_bad(self, particles, escape_margin):
        """``(excess, first_bad)`` of the current positions (:func:`_max_displacement_py`):
        the list is stale when ``excess`` > 0 [m^2]; ``first_bad`` < N is the first
        non-finite or escaped particle (``escape_margin`` [m] outside a closed side)."""
        scan = _max_displacement if self.parallel else _max_displacement_serial
        return scan(particles.position, self.position_at_build, self.lower, self.upper,
                    self.period, self.inv_period, escape_margin, self.half_skin2)

    # ------------------------------------------------------------------ sorting
    def sort_due(self):
        """True when the next build is to follow a re-sort by cell (every ``sort_every``)."""
        return self.sort_every > 0 and self.rebuild_count % self.sort_every == 0

    def cell_order(self, particles):
        """Particle order (N,) by search cell index (stable), for :meth:`permute`."""
        cutoff = 2.0 * float(particles.radius.max()) + self.skin
        shape = nb.cell_grid_shape(self.lower, self.upper, cutoff)
        cell_size = (self.upper - self.lower) / shape
        idx = np.clip(np.floor((particles.position - self.lower) / cell_size).astype(np.int64),
                      0, shape - 1)
        cell = (idx[:, 0] * shape[1] + idx[:, 1]) * shape[2] + idx[:, 2]
        return np.argsort(cell, kind="stable")

    def permute(self, order, inverse):
        """Reorder the pairs and per-particle arrays (new row k = old row ``order[k]``;
        ``inverse`` the inverse permutation). The fixed-width rows are stale until the next
        :meth:`build`, which follows every re-sort."""
        self.rows, self._spare_rows = (
            self.rows.permuted(order, inverse, self._spare_rows, self.parallel), self.rows)
        for name in ("neighbor_count", "position_at_build", "half_skin2"):
            setattr(self, name, np.ascontiguousarray(getattr(self, name)[order]))

    # ------------------------------------------------------------------ building
    def build(self, particles, fit_width=False):
        """List every pair within reach of the current positions, carry the state of the
        pairs kept over and record the positions (one build; ``rebuild_count`` + 1).
        ``fit_width``: narrow the fixed-width rows when they are more than 8 entries wider
        than needed."""
        search_radius, skin = self._search_radii(particles)
        while True:
            needed, self.work = nb.build_neighbor_list(
                particles.position, search_radius, skin, self.lower, self.upper, self.period,
                self.inv_period, self._spare_neighbors, self._spare_count, self.work,
                parallel=True, ident=particles.ident)  # the threaded build at every size:
            # its compiled loop is 4-5 x faster than the serial build's even on one thread
            # (500 / 3000 / 20,000 random beads: 0.11 / 0.58 / 5.1 ms against 0.54 / 3.5 /
            # 27 ms, idle machine, 2026-12-21 at 58138c6)
            width = self.neighbors.shape[1]
            if needed <= width and not (fit_width and width > needed + 8):
                break
            self._allocate_rows(particles.count, max(needed + 6, 8))
            fit_width = False
        self.rows, self._spare_rows = (
            self.rows.transferred(self._spare_neighbors, self._spare_count,
                                  self.state_parity, self._spare_rows, self.parallel),
            self.rows)
        self.neighbors, self._spare_neighbors = self._spare_neighbors, self.neighbors
        self.neighbor_count, self._spare_count = self._spare_count, self.neighbor_count
        self.position_at_build[:] = particles.position
        self.rebuild_count += 1

    def _search_radii(self, particles):
        """``(radius, skin)`` for the build: the particle radii [m] and the skin [m], or with
        per-particle skins ``s_i`` the radii ``r_i + s_i / 2`` and 0 (pairs closer than
        ``r_i + r_j + (s_i + s_j) / 2``); sets ``half_skin2``."""
        if self.skin_lookahead == 0.0:
            self.half_skin2[:] = (0.5 * self.skin) ** 2
            return particles.radius, self.skin
        v = particles.velocity
        speed = np.sqrt(np.einsum("ij,ij->i", v, v))
        half = 0.5 * np.clip(2.0 * self.skin_lookahead * speed, self.skin_min, self.skin)
        np.multiply(half, half, out=self.half_skin2)
        return particles.radius + half, 0.0

    def _allocate_rows(self, count, width):
        """Empty fixed-width rows of ``width`` for the builder (``neighbors``, its spare and
        their counts). The current pairs live in ``rows`` (packed), which the transfer
        reads, so widening needs no copy of the old fixed-width rows."""
        self.neighbors = np.zeros((count, width), np.int32)
        self._spare_neighbors = np.zeros((count, width), np.int32)
        self.neighbor_count = np.zeros(count, np.int32)
        self._spare_count = np.zeros(count, np.int32)

    # ------------------------------------------------------------------ checkpoints
    def load(self, state, count):
        """The list of a checkpoint ``state`` (``DEMModel.state_dict``) of ``count``
        particles; its pairs keep their stored state."""
        self.neighbors = np.ascontiguousarray(state["neighbors"])
        self.neighbor_count = np.ascontiguousarray(state["neighbor_count"])
        self.position_at_build = np.ascontiguousarray(state["position_at_build"])
        self.rows = nb.PackedRows(count, STATE_DEPTH)
        self._spare_rows = nb.PackedRows(count, STATE_DEPTH)
        self.rows.load(self.neighbors, self.neighbor_count,
                       np.ascontiguousarray(state["history"]), self.parallel)
        # the skins the stored list was built with; a checkpoint written before they were
        # stored does not say, so its list is rebuilt as soon as a particle moves
        self.half_skin2 = np.array(state["half_skin2"]) if "half_skin2" in state else \
            np.zeros(count)
        self._spare_neighbors = np.zeros_like(self.neighbors)
        self._spare_count = np.zeros_like(self.neighbor_count)
        assert state["history"].shape[1] == self.neighbors.shape[1]
        self.work = None

    @property
    def nbytes(self):
        """Bytes held by the rows, the packed pairs and the builder's scratch arrays."""
        arrays = (self.neighbors, self._spare_neighbors, self.neighbor_count,
                  self._spare_count, self.position_at_build, self.half_skin2)
        total = sum(a.nbytes for a in arrays) + self.rows.nbytes + self._spare_rows.nbytes
        return total + (sum(v.nbytes for v in self.work.values()) if self.work else 0)
