"""The soft-sphere DEM on several ranks: domain decomposition with ghost particles.

The domain is cut into the blocks of a ``parallel.decomposition.BlockDecomposition`` of a
grid of weighting cells, ``WEIGHT_CELLS`` of them to two cut-offs (``cutoff = 2 r_max +
skin``; blocks at least two cut-offs wide), the split positions weighted by the particles
per cell and moved after them at a rebuild when the owned counts drift out of balance
(``rebalance_above``). A rank *owns* the particles whose centres lie in its block and
holds, as *ghosts*, copies of the particles of other blocks (and periodic images across a
split periodic axis) within one cut-off of its block: every partner an owned particle can
have until the next neighbour rebuild.

Each rank steps one ``DEMModel`` over its owned rows followed by its ghost rows:

1. kick and drift the owned rows (``DEMModel.kick_drift_scan``);
2. if some owned particle on some rank moved more than half its skin since the last build
   (the serial criterion, decided together in the same reduction as the fault check),
   *rebuild*: particles that left their block
   migrate to the rank that owns them now, with their wall springs and the springs of their
   pair contacts; the ghost layers are chosen anew; each rank's model is built anew on its
   owned and ghost rows, and each listed pair gets its spring from the rank that owned one
   of its particles (a rank integrates a pair's spring exactly when it owns one of the two
   particles, so that copy is valid; across ranks the two copies agree to round-off);
   otherwise *refresh* the ghosts: their positions, velocities, angular velocities and
   path lengths are overwritten by the owners' (positions shifted by the period across a
   split periodic axis);
3. evaluate the forces and (velocity Verlet) kick the second half.

Forces on ghost rows are computed but never used: an owned particle's force is complete,
since all its partners are present. Skipped contact tests (``skip_contact_tests``) work
as in the serial model: a ghost carries its owner's path length, so a pair is skipped on a
rank only when it cannot touch, and the forces are those of testing every pair. A periodic
axis held by one block stays periodic in that rank's model. Results agree with the serial
model to round-off (the order of the sums differs), which the tests measure.

Limits of this version: soft spheres only (hard spheres raise ``ValueError`` naming the
limit); every rank keeps the whole case's model it started from (``template``, ``O(N)``
memory per rank) and a checkpoint gathers the whole particle set on rank 0; migration and
ghost lists are exchanged with an all-to-all over the ranks (fine for tens of ranks, not for
thousands; the per-step ghost refresh as float64 rows, ``alltoall_rows``, without
pickling); each rebuild builds the rank's model anew (one neighbour-list build at its
predecessor's row width, no force evaluation of its own: the step evaluates next; the
springs of the pairs with a stored state matched by ident, ``set_pair_springs``).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from grainflow.dem.model import DEMModel
from grainflow.dem.particles import Particles
from grainflow.errors import InstabilityError
from grainflow.parallel.communicator import SerialCommunicator, agreed_flags, global_max, \
    global_sum, run_environment
from grainflow.parallel.decomposition import BlockDecomposition, automatic_dims, imbalance

FIELDS = Particles.FIELDS
#: the key of the coupling's force among the rows that follow their particles (``rebuild``)
_EXTERNAL = "dem.distributed.external_force"


class OwnedRows:
    """The owned rows of a rank's particles: ``count`` and the fields of ``Particles.FIELDS``
    as views of the first ``count`` rows (C-contiguous, writable)."""

    def __init__(self, particles, count):
        self.count = int(count)
        for name in FIELDS:
            setattr(self, name, getattr(particles, name)[:self.count])


#: weighting cells per two cut-offs: the resolution of the split positions (finer cells
#: balance a layered bed better; at 1, a split could only fall every two cut-offs and the
#: 100k bench bed's FCC layers left one block 7.5 % above the mean)
WEIGHT_CELLS = 4


@njit(cache=True)
def _pack_ghost_rows(rows, shifts, position, velocity, angular_velocity, path, send):
    """Fill ``send`` (one row of 10 per entry of ``rows``): the position plus its periodic
    shift [m], the velocity [m/s], the angular velocity [rad/s] and the path length [m] of
    particle ``rows[k]``."""
    for k in range(rows.size):
        i = rows[k]
        for a in range(3):
            send[k, a] = position[i, a] + shifts[k, a]
            send[k, 3 + a] = velocity[i, a]
            send[k, 6 + a] = angular_velocity[i, a]
        send[k, 9] = path[i]


@njit(cache=True)
def _unpack_ghost_rows(received, first, position, velocity, angular_velocity, path):
    """Write the rows of ``received`` (``_pack_ghost_rows``' layout) into the particle rows
    ``first, first + 1, ...``."""
    for k in range(received.shape[0]):
        i = first + k
        for a in range(3):
            position[i, a] = received[k, a]
            velocity[i, a] = received[k, 3 + a]
            angular_velocity[i, a] = received[k, 6 + a]
        path[i] = received[k, 9]


def _rows(index):
    """Row numbers of ``index`` (a boolean mask or row numbers), as int64."""
    index = np.asarray(index)
    return np.flatnonzero(index) if index.dtype == bool else index.astype(np.int64, copy=False)


def _take_rows(values, index):
    """The rows ``index`` (mask or row numbers) of ``values``, a new C-contiguous array
    (``numpy.take`` along the first axis: about 3 x faster than fancy indexing on the
    (N, 3) fields of a 50,000-row block)."""
    return np.take(values, _rows(index), axis=0)


def _take(arrays, index):
    """The rows ``index`` of every array of the dict ``arrays``."""
    rows = _rows(index)
    return {k: np.take(v, rows, axis=0) for k, v in arrays.items()}


def _concatenate(pieces, template):
    pieces = [p for p in pieces if p is not None and len(p["ident"])]
    if not pieces:
        return {k: v[:0].copy() for k, v in template.items()}
    return {k: np.ascontiguousarray(np.concatenate([p[k] for p in pieces])) for k in template}


@njit(cache=True)
def _pair_records(row_start, neighbors, history, ident, owned_count, keys, springs):
    """Fill ``keys`` / ``springs`` with the packed pairs (``numerics.neighbors.PackedRows``)
    that have a particle among the first ``owned_count`` rows and a stored state other than
    zero, row after row; returns their count (with ``keys`` of size 0: only the count)."""
    found = 0
    fill = keys.shape[0] > 0
    depth = history.shape[1]
    for i in range(row_start.size - 1):
        for k in range(row_start[i], row_start[i + 1]):
            j = neighbors[k]
            if i >= owned_count and j >= owned_count:
                continue
            stored = False
            for d in range(depth):
                if history[k, d] != 0.0:
                    stored = True
            if not stored:
                continue
            if fill:
                keys[found, 0], keys[found, 1] = ident[i], ident[j]
                for d in range(depth):
                    springs[found, d] = history[k, d]
            found += 1
    return found


def pair_records(model, owned_count):
    """``(keys, springs)`` of the listed pairs of ``model`` with a particle among its first
    ``owned_count`` rows and a contact state other than zero: ``keys`` (M, 2) the two
    idents, the first that of the row the pair is listed in, ``springs`` (M, 3) its contact
    state [m] as listed. A pair left out is one whose state is zero, which is what
    ``set_pair_springs`` gives a pair it does not find."""
    rows = model.neighbor_list.rows
    ident = np.ascontiguousarray(model.particles.ident, np.int64)
    args = (rows.row_start, rows.neighbors, rows.history, ident, int(owned_count))
    count = _pair_records(*args, np.zeros((0, 2), np.int64), np.zeros((0, 3)))
    keys, springs = np.zeros((count, 2), np.int64), np.zeros((count, 3))
    _pair_records(*args, keys, springs)
    return keys, springs


@njit(cache=True)
def _match_springs(first_start, second, values, ident, row_start, neighbors, parity, history):
    """``history[k]``: the spring of the packed pair k (in row i, ``row_start[i] <= k <
    row_start[i + 1]``, partner ``neighbors[k]``) found among the records as ``(ident[i],
    partner)``, else, or where that spring is all zero, as ``(partner, ident[i])`` times
    ``parity``; left as it is (zero) where neither is found. The records are grouped by
    their first ident (``_group_by_first``): those whose first ident is ``a`` are the rows
    ``first_start[a]:first_start[a + 1]`` of ``second`` (their partners' idents) and
    ``values``, in their order; of equal pairs the first is taken."""
    depth = values.shape[1]
    for i in range(row_start.size - 1):
        a = ident[i]
        for e in range(row_start[i], row_start[i + 1]):
            b = ident[neighbors[e]]
            empty = True
            for k in range(first_start[a], first_start[a + 1]):
                if second[k] == b:
                    for d in range(depth):
                        history[e, d] = values[k, d]
                        if values[k, d] != 0.0:
                            empty = False
                    break
            if empty:
                for k in range(first_start[b], first_start[b + 1]):
                    if second[k] == a:
                        for d in range(depth):
                            history[e, d] = values[k, d] * parity[d]
                        break


@njit(cache=True)
def _group_by_first(first, base):
    """The rows of ``first`` (idents in ``[0, base)``) grouped by their value, in their
    order within each group (a stable counting sort): ``(order, first_start)``, the rows
    of value ``a`` being ``order[first_start[a]:first_start[a + 1]]``."""
    start = np.zeros(base + 1, np.int64)
    for k in range(first.size):
        start[first[k] + 1] += 1
    for a in range(base):
        start[a + 1] += start[a]
    fill = start[:-1].copy()
    order = np.empty(first.size, np.int64)
    for k in range(first.size):
        a = first[k]
        order[fill[a]] = k
        fill[a] += 1
    return order, start


@njit(cache=True)
def _order_by_cell_then_ident(cell, cells, ident, lowest, span):
    """The rows ordered by ``cell`` (in ``[0, cells)``), ties by ``ident`` (distinct, in
    ``[lowest, lowest + span)``): the rows by ident (one placement each), then those
    grouped by cell in that order (``_group_by_first``, a stable counting sort)."""
    slot = np.full(span, -1, np.int64)
    for i in range(cell.size):
        slot[ident[i] - lowest] = i
    by_ident = slot[slot >= 0]
    order, _ = _group_by_first(cell[by_ident], cells)
    return by_ident[order]


def set_pair_springs(model, records, parity):
    """Give every listed pair of ``model`` its spring from ``records`` (``pair_records``;
    a pair listed the other way round gets the spring times the state ``parity``); pairs
    not found start at zero (new contacts, or pairs of two ghosts, whose forces are
    unused). The matching by the two idents is ``_match_springs``, into the packed rows
    (``numerics.neighbors.PackedRows``) of the model's list; the skipped-test thresholds
    are zeroed (every pair tested at the next evaluation)."""
    keys, springs = records
    rows = model.neighbor_list.rows
    entries = rows.entries
    rows.history[:entries] = 0.0
    rows.retest[:entries] = 0.0
    if keys.shape[0] and model.particles.count:  # (a rank may hold no particle at all)
        ident = np.ascontiguousarray(model.particles.ident, np.int64)
        base = int(max(keys.max(), ident.max())) + 1
        order, first_start = _group_by_first(np.ascontiguousarray(keys[:, 0], np.int64), base)
        _match_springs(first_start, np.ascontiguousarray(keys[order, 1], np.int64),
                       np.ascontiguousarray(springs[order], np.float64), ident,
                       rows.row_start, rows.neighbors, np.asarray(parity, np.float64),
                       rows.history)


class DistributedDEM:
    """A soft-sphere DEM model stepped on the ranks of ``comm`` (module docstring).

    Parameters
    ----------
    model : DEMModel
        The whole case's model as built on every rank (the same particles everywhere); its
        physics (``build_options``), box and state at the start are taken from it.
    comm : communicator (``parallel.communicator``), optional
        Default one rank.
    dims : tuple of int, optional
        Blocks per axis (product = ranks); default ``automatic_dims`` of the search-cell
        grid.
    rebalance_above : float
        At a rebuild, when the owned counts' imbalance ``max / mean - 1`` exceeds this, the
        split positions move after the particles (``_rebalance``).
    blocks : parallel.blocks.GridBlock, optional
        The fluid's blocks: a rank owns the particles whose centres lie in its fluid block
        (the coupling's deposition and interpolation, ``coupling.blocks``, need that); the
        blocks then never move (no rebalancing).

    Attributes
    ----------
    local : DEMModel
        This rank's model: its owned rows (``owned_count`` of them) then its ghosts.
    decomposition : BlockDecomposition
    """

    def __init__(self, model, comm=None, dims=None, rebalance_above=0.25, blocks=None):
        #: the fluid's blocks (``parallel.blocks.GridBlock``) the particles follow, or None
        self.fluid_blocks = blocks
        if blocks is not None:
            comm = blocks.comm if comm is None else comm
            if dims is not None and tuple(dims) != blocks.decomposition.dims:
                raise ValueError(f"dims {tuple(dims)} differ from the fluid blocks "
                                 f"{blocks.decomposition.describe()}")
            if not (np.allclose(blocks.whole.lower, model.lower, rtol=0, atol=1e-12)
                    and np.allclose(blocks.whole.upper, model.upper, rtol=0, atol=1e-12)):
                raise ValueError(f"the fluid grid's box {blocks.whole.lower.tolist()} - "
                                 f"{blocks.whole.upper.tolist()} m differs from the particles' "
                                 f"{model.lower.tolist()} - {model.upper.tolist()} m")
            rebalance_above = math.inf  # the fluid's blocks stay where they are
        self.comm = comm if comm is not None else SerialCommunicator()
        self.is_root = self.comm.rank == 0
        #: the whole case's model: the physics, and the serial state at the start or a
        #: restart (``load_state_dict``), from which the ranks take their blocks
        self.template = model
        self.requested_dims = None if dims is None else tuple(dims)
        self.rebalance_above = float(rebalance_above)
        options = dict(model.build_options)
        if options["collision_model"] != "soft_sphere":
            raise ValueError(f"contact.collision_model = {options['collision_model']!r} on "
                             f"{self.comm.size} ranks: the decomposed DEM runs soft spheres "
                             f"only; run hard spheres on one rank")
        self.options = options
        self.lower, self.upper = model.lower.copy(), model.upper.copy()
        self.periodic = model.periodic.copy()
        self.length = self.upper - self.lower
        self.skin = model.neighbor_list.skin
        self.cutoff = 2.0 * float(model.particles.radius.max()) + self.skin
        self.parity = model.neighbor_list.state_parity.copy()
        self.particle_count = model.particles.count
        #: the coupling's force on the owned particles (``external_force``), or None
        self._external = None
        #: per-particle arrays of the owned rows that follow their particles through the
        #: migrations (``DEMModel.carried``: the coupling's frozen sub-step state)
        self.carried = {}
        self._start_from(model)

    def _start_from(self, model):
        """Decompose the serial ``model`` (the same on every rank): the blocks, weighted by
        its particles, and each rank's model on its share, with the serial springs, wall
        springs, last forces and counters."""
        p = model.particles
        # blocks of at least two cut-offs: WEIGHT_CELLS cells where every axis has room
        # for two cut-offs, else cells of two cut-offs (or the whole axis)
        self.min_cells = WEIGHT_CELLS if np.all(self.length >= 2.0 * self.cutoff) else 1
        self.cell_shape = tuple(max(1, int(self.length[a] * self.min_cells
                                           // (2.0 * self.cutoff))) for a in range(3))
        if self.fluid_blocks is not None:
            dims = self.fluid_blocks.decomposition.dims
        else:
            dims = self.requested_dims or automatic_dims(self.comm.size, self.cell_shape,
                                                         self.min_cells)
        self.rank = self.comm.rank
        self._set_blocks(dims, self._cell_counts(p.position, self.cell_shape))
        self.local_periodic = self.periodic & ~self.split
        self.rebalances = 0
        self.rebuild_count = 0
        #: particles this rank handed to another one so far
        self.migrations = 0
        arrays = p.arrays()
        mine = self.owner_of(arrays["position"]) == self.rank
        owned = _take(arrays, mine)
        # the whole model's state as the serial run has it: its springs, and the forces of
        # its last evaluation (the first kick takes them)
        self.local = None
        self._build(owned, model.contacts.wall_history[mine],
                    pair_records(model, p.count),
                    (model.contacts.force[mine], model.contacts.torque[mine]))
        self.local.step_count, self.local.time = model.step_count, model.time
        self.local.time_origin = model.time_origin
        self.rebuild_count = model.rebuild_count

    def _set_blocks(self, dims, counts):
        """The blocks of ``dims`` with split positions weighted by ``counts`` (particles per
        weighting cell), or the fluid's blocks (``blocks``), and this rank's box and model
        bounds."""
        if self.fluid_blocks is not None:  # a rank's particles are those of its fluid block
            self.decomposition = self.fluid_blocks.decomposition
            faces = self.fluid_blocks.whole.faces
            self.block_faces = [np.asarray(faces[a])[list(self.decomposition.splits[a])]
                                for a in range(3)]
        else:
            self.decomposition = BlockDecomposition.automatic(
                self.comm.size, self.cell_shape, tuple(self.periodic), dims, self.min_cells,
                weights=counts)
            width = self.length / np.array(self.cell_shape)
            self.block_faces = [self.lower[a] + width[a]
                                * np.array(self.decomposition.splits[a]) for a in range(3)]
        self.split = np.array([d > 1 for d in self.decomposition.dims])
        self.block_box = self._box_of(self.rank)
        margin = self.cutoff + self.skin
        self.local_lower = np.where(self.split, self.block_box[0] - margin, self.lower)
        self.local_upper = np.where(self.split, self.block_box[1] + margin, self.upper)

    def _rebalance(self, position):
        """Move the split positions after the particles when the owned counts are out of
        balance by more than ``rebalance_above`` and the new blocks balance them better
        (collective; the migration that follows hands the particles over)."""
        loads = np.array(self.comm.allgather(self.owned_count), np.float64)
        if imbalance(loads) <= self.rebalance_above:
            return
        counts = global_sum(self.comm, self._cell_counts(self.wrapped(position),
                                                         self.cell_shape))
        candidate = BlockDecomposition.automatic(self.comm.size, self.cell_shape,
                                                 tuple(self.periodic),
                                                 self.decomposition.dims, self.min_cells,
                                                 weights=counts)
        if imbalance(candidate.loads(counts)) < imbalance(loads) - 0.05:
            self._set_blocks(self.decomposition.dims, counts)
            self.rebalances += 1

    # ------------------------------------------------------------------ geometry
    def _cell_counts(self, position, shape):
        index = np.floor((position - self.lower) / self.length * np.array(shape)).astype(int)
        index = np.clip(index, 0, np.array(shape) - 1)
        counts = np.zeros(shape)
        np.add.at(counts, tuple(index.T), 1.0)
        return counts

    def _box_of(self, rank):
        block = self.decomposition.coordinates(rank)
        lo = np.array([self.block_faces[a][block[a]] for a in range(3)])
        hi = np.array([self.block_faces[a][block[a] + 1] for a in range(3)])
        return lo, hi

    def wrapped(self, position):
        """Positions wrapped into the domain on the periodic axes [m]."""
        x = np.array(position, np.float64, copy=True)
        for a in np.nonzero(self.periodic)[0]:
            x[:, a] = self.lower[a] + np.mod(x[:, a] - self.lower[a], self.length[a])
        return x

    def owner_of(self, position):
        """The rank owning each position (wrapped on periodic axes; clipped to the domain on
        the others)."""
        x = self.wrapped(position)
        coord = []
        for a in range(3):
            c = np.searchsorted(self.block_faces[a], x[:, a], side="right") - 1
            coord.append(np.clip(c, 0, self.decomposition.dims[a] - 1))
        dims = self.decomposition.dims
        return (coord[0] * dims[1] + coord[1]) * dims[2] + coord[2]

    def _images(self):
        """Shifts [m] of the periodic images across the split periodic axes (zero first)."""
        options = [(0.0, -self.length[a], self.length[a]) if self.split[a] and self.periodic[a]
                   else (0.0,) for a in range(3)]
        grid = np.array(np.meshgrid(*options, indexing="ij")).reshape(3, -1).T
        return [np.array(shift) for shift in grid]

    # ------------------------------------------------------------------ rebuild
    def _ghost_sends(self, position):
        """For every other rank: (rows of ``position``, shifts) of the owned particles (or
        their images) within one cut-off of that rank's block."""
        sends = {}
        images = self._images()
        for q in range(self.comm.size):
            lo, hi = self._box_of(q)
            lo = np.where(self.split, lo - self.cutoff, -np.inf)
            hi = np.where(self.split, hi + self.cutoff, np.inf)
            rows, shifts = [], []
            for shift in images:
                if q == self.rank and not np.any(shift):
                    continue
                x = position + shift
                inside = np.all((x >= lo) & (x < hi), axis=1)
                index = np.nonzero(inside)[0]
                if index.size:
                    rows.append(index)
                    shifts.append(np.broadcast_to(shift, (index.size, 3)))
            if rows:
                sends[q] = (np.concatenate(rows), np.concatenate(shifts))
        return sends

    def _build(self, owned, wall_history, records, forces=None):
        """This rank's model on ``owned`` (field arrays) plus the ghosts chosen now, its
        owned rows' wall springs ``wall_history``, the pair springs from ``records``
        (``pair_records``) and, when given, ``forces = (force, torque)`` of the owned rows
        as the last evaluation's results (the next kick takes them)."""
        comm = self.comm
        self.owned_count = int(owned["ident"].size)
        sends = self._ghost_sends(owned["position"])
        outgoing = [None] * comm.size
        for q, (rows, shifts) in sends.items():
            piece = _take(owned, rows)
            piece["position"] = piece["position"] + shifts
            outgoing[q] = piece
        incoming = comm.alltoall(outgoing)
        self._send_counts = [sends[q][0].size if q in sends else 0 for q in range(comm.size)]
        # every step's ghost rows for all ranks in rank order (``refresh_ghosts``)
        order = [sends[q] for q in sorted(sends)]
        self._send_index = np.concatenate([np.zeros(0, np.int64)]
                                          + [rows.astype(np.int64) for rows, _ in order])
        self._send_shift = np.ascontiguousarray(np.concatenate(
            [np.zeros((0, 3))] + [shifts for _, shifts in order]), dtype=np.float64)
        self._send_buffer = np.empty((self._send_index.size, 10), np.float64)
        self._receive_counts = [0 if piece is None else int(piece["ident"].size)
                                for piece in incoming]
        ghosts = _concatenate(incoming, owned)
        rows = _concatenate([owned, ghosts], owned)
        particles = Particles(**{k: rows[k] for k in FIELDS})
        previous = self.local
        # the step evaluates the forces next, and the predecessor's row width fits the bed
        # (one list build; the same list and bits)
        self.local = DEMModel(particles, lower=self.local_lower, upper=self.local_upper,
                              periodic=self.local_periodic, **self.options,
                              row_width=None if previous is None
                              else previous.neighbors.shape[1],
                              evaluate=previous is None)
        if previous is not None:
            self.local.step_count, self.local.time = previous.step_count, previous.time
            self.local.time_origin = previous.time_origin
            for key, value in previous.timers.items():
                self.local.timers[key] += value
        n = self.owned_count
        self.local.contacts.wall_history[:n] = wall_history
        if forces is not None:
            self.local.contacts.force[:n], self.local.contacts.torque[:n] = forces
        set_pair_springs(self.local, records, self.parity)
        self.rebuild_count += 1

    def rebuild(self):
        """Migrate, choose the ghosts anew and rebuild every rank's model (collective). The
        owned positions must be finite and inside the box: :meth:`step` calls it after its
        scan (``DEMModel.kick_drift_scan``, agreed over the ranks) has found them so."""
        comm = self.comm
        m = self.local
        n = self.owned_count
        arrays = {k: v[:n] for k, v in m.particles.arrays().items()}
        walls = m.contacts.wall_history[:n]
        keys, springs = pair_records(m, n)
        # the rows that follow their particles: the carried ones and the coupling's force
        following = dict(self.carried)
        if self._external is not None:
            following[_EXTERNAL] = self._external
        x = arrays["position"]
        arrays["position"] = self.wrapped(x)
        self._rebalance(x)
        owner = self.owner_of(x)
        outgoing = [None] * comm.size
        owned_ids = arrays["ident"]
        leavers = np.nonzero(owner != self.rank)[0]
        if leavers.size:  # the records of the pairs of a leaving particle go with it
            leaving_ident = np.zeros(int(max(owned_ids.max(), keys.max(initial=0))) + 1, bool)
        for q in np.unique(owner[leavers]):
            leaving = np.flatnonzero(owner == q)
            leaving_ident[:] = False
            leaving_ident[owned_ids[leaving]] = True
            involved = np.flatnonzero(leaving_ident[keys[:, 0]] | leaving_ident[keys[:, 1]])
            outgoing[q] = (_take(arrays, leaving), _take_rows(walls, leaving),
                           (_take_rows(keys, involved), _take_rows(springs, involved)),
                           {key: _take_rows(values, leaving)
                            for key, values in following.items()})
        incoming = comm.alltoall(outgoing)
        self.migrations += int(leavers.size)
        arriving = [piece for piece in incoming if piece is not None]
        stay = np.flatnonzero(owner == self.rank)
        if arriving:  # the staying rows and the arrivals, by search cell (``_cell_order``)
            order = self._cell_order(
                np.concatenate([arrays["position"][stay]]
                               + [piece[0]["position"] for piece in arriving]),
                np.concatenate([owned_ids[stay]] + [piece[0]["ident"] for piece in arriving]))

            def merged(values, extra):
                return np.take(np.concatenate([np.take(values, stay, axis=0)] + extra), order,
                               axis=0)
        else:
            def merged(values, extra):
                return np.take(values, stay, axis=0)
        owned = {k: merged(v, [piece[0][k] for piece in arriving]) for k, v in arrays.items()}
        wall_history = merged(walls, [piece[1] for piece in arriving])
        for key, values in following.items():
            following[key] = merged(values, [piece[3][key] for piece in arriving])
        record_keys = [keys] + [piece[2][0] for piece in arriving]
        record_springs = [springs] + [piece[2][1] for piece in arriving]
        self._external = following.pop(_EXTERNAL, None)
        self.carried.update(following)
        self._build(owned, wall_history, (np.concatenate(record_keys),
                                          np.concatenate(record_springs)))
        self._apply_external()

    def _cell_order(self, position, ident):
        """Row order of the owned particles at a rebuild: by search cell of one cut-off
        (C order of the cell indices from the lowest position), ties by ident; two counting
        passes (``_order_by_cell_then_ident``; one sort of a combined key where the cells or
        idents are sparse). Particles near in space then lie near in memory, as
        the serial model's sort by cell keeps them (``DEMModel.sort_every``): in ident order
        a mixed bed's pair kernel reads its neighbours from all over the arrays (measured on
        the developed SSCP-I bed on 2 ranks: 23.6 against 20.3 ns per listed pair on a
        static state, and the coupled step 1.13 x faster, 1.08-1.19 over 6 alternated
        rounds, ``benchmarks/coupled_ranks_cell_order``)."""
        if position.shape[0] == 0:
            return np.zeros(0, np.int64)
        index = np.floor((position - position.min(axis=0)) / self.cutoff).astype(np.int64)
        shape = index.max(axis=0) + 1
        cell = (index[:, 0] * shape[1] + index[:, 1]) * shape[2] + index[:, 2]
        ident = np.ascontiguousarray(ident, np.int64)
        lowest, span = int(ident.min()), int(ident.max() - ident.min()) + 1
        cells = int(np.prod(shape))
        if max(cells, span) > 8 * ident.size + 4096:  # sparse: one sort, no count arrays
            return np.argsort(cell * (int(ident.max()) + 1) + ident, kind="stable")
        return _order_by_cell_then_ident(cell, cells, ident, lowest, span)

    # ------------------------------------------------------------------ stepping
    def refresh_ghosts(self):
        """Overwrite the ghosts' positions, velocities, angular velocities and path lengths
        with their owners' (collective; one Numba pass packs the rows for every rank in rank
        order, one unpacks the received ones). The path length (distance travelled since
        the build, ``ContactState.path_length``) makes a skipped pair test on this rank the
        owner's decision: a pair is tested again once the two particles' paths could have
        closed its gap, so an owned-ghost pair is skipped only when it cannot touch."""
        p = self.local.particles
        path = self.local.contacts.path_length
        send = self._send_buffer
        _pack_ghost_rows(self._send_index, self._send_shift, p.position, p.velocity,
                         p.angular_velocity, path, send)
        ghosts = self.comm.alltoall_rows(send, self._send_counts, self._receive_counts)
        _unpack_ghost_rows(ghosts, self.owned_count, p.position, p.velocity,
                           p.angular_velocity, path)

    def step(self):
        """One time step on every rank (collective); raises InstabilityError on all ranks
        when the state goes bad on one."""
        m = self.local
        verlet = m.integrator == "velocity_verlet"
        excess, bad = m.kick_drift_scan(0.5 * m.dt if verlet else m.dt, self.owned_count)
        bad_ident = int(m.particles.ident[bad]) if bad < self.owned_count else -1
        excess, bad_ident = global_max(self.comm, np.array([excess, bad_ident]))
        if bad_ident >= 0:
            self._raise_bad(bad if bad < self.owned_count else None)
        if excess > 0.0:
            self.rebuild()  # the scan found every owned particle in the box
            m = self.local
        else:
            self.refresh_ghosts()
        m._compute_forces()
        if verlet:
            m.kick(0.5 * m.dt)
        m.step_count += 1
        m.time = m._clock()
        self._check_overlap()

    def _raise_bad(self, index):
        """InstabilityError on every rank for the non-finite or escaped owned particle at
        row ``index`` of the rank holding one (None on the others; the lowest ident of
        those found is named; collective)."""
        m = self.local
        item = None if index is None else (int(m.particles.ident[index]),
                                          m.particles.position[index].tolist())
        found = [i for i in self.comm.allgather(item) if i is not None]
        ident, x = min(found)
        if all(math.isfinite(v) for v in x):
            raise InstabilityError(
                f"particle {ident} left the domain at t = {m.time:.6g} s (step "
                f"{m.step_count}): position {x} m outside [{self.lower.tolist()}, "
                f"{self.upper.tolist()}] m", ident, "escaped")
        raise InstabilityError(
            f"particle {ident} has a non-finite position {x} at t = {m.time:.6g} s (step "
            f"{m.step_count}); reduce time.dt or check the contact parameters", ident, "nan")

    def _check_overlap(self):
        m = self.local
        n = self.owned_count
        p = m.particles
        ratio = m.max_overlap[:n] / (2.0 * p.radius[:n]) if n else np.zeros(1)
        worst = global_max(self.comm, float(ratio.max()))
        if worst > m.max_overlap_fraction:
            mine = float(ratio.max()) == worst
            ident = int(p.ident[int(np.argmax(ratio))]) if mine and n else -1
            ident = global_max(self.comm, ident)
            raise InstabilityError(
                f"particle {ident} overlaps by {worst:.3g} of its diameter at t = "
                f"{m.time:.6g} s (step {m.step_count}), beyond the bound "
                f"safety.max_overlap_fraction = {m.max_overlap_fraction}; reduce time.dt or "
                f"raise the stiffness", ident, "overlap")

    # ------------------------------------------------------------------ the coupling's face
    @property
    def particles(self):
        """The owned particles (``OwnedRows``: views of the first ``owned_count`` rows of
        this rank's model), what the coupling deposits, interpolates to and pushes; take it
        anew after every step, since a rebuild replaces the rows."""
        return OwnedRows(self.local.particles, self.owned_count)

    @property
    def gravity(self):
        return self.local.gravity

    @property
    def external_force(self):
        """Extra force on each owned particle [N], ``(owned_count, 3)``, or None: the
        coupling's fluid force, held for the coming steps; a particle that migrates at a
        rebuild takes its force along, and the ghosts get none."""
        return self._external

    @external_force.setter
    def external_force(self, force):
        self._external = None if force is None else np.ascontiguousarray(force, np.float64)
        if self._external is not None and self._external.shape != (self.owned_count, 3):
            raise ValueError(f"external_force of shape {self._external.shape}: this rank owns "
                             f"{self.owned_count} particles")
        self._apply_external()

    def _apply_external(self):
        """Give this rank's model the owned rows' external force, zero on the ghosts."""
        m = self.local
        if self._external is None:
            m.external_force = None
            return
        force = np.zeros((m.particles.count, 3))
        force[:self.owned_count] = self._external
        m.external_force = force

    # ------------------------------------------------------------------ the model's face
    @property
    def dt(self):
        return self.local.dt

    @property
    def time(self):
        return self.local.time

    @property
    def step_count(self):
        return self.local.step_count

    @property
    def timers(self):
        return self.local.timers

    def work_per_step(self):
        """``(particles of all ranks, "particle-steps")`` for the progress rate."""
        return self.particle_count, "particle-steps"

    def run_environment(self):
        """What versions.json records of the decomposed run
        (``parallel.communicator.run_environment``)."""
        return run_environment(self.comm, self.decomposition)

    def agree(self, flags):
        """``flags`` (ints) as every rank takes them (``parallel.communicator
        .agreed_flags``)."""
        return agreed_flags(self.comm, flags)

    def snapshot_arrays(self):
        """Every particle's fields by ident on the root rank, None elsewhere
        (collective)."""
        return self.gathered()

    def state_dict(self):
        """The serial model's checkpoint of the whole particle set, on the root rank (None
        elsewhere; collective): the ranks' particles, wall springs, last forces and pair
        springs gathered and put into a serial DEMModel, so that the file is that of a
        serial run (a restart on any rank count, or on one without MPI, starts from it)."""
        m = self.local
        n = self.owned_count
        mine = (self.owned_arrays(), m.contacts.wall_history[:n].copy(),
                m.contacts.force[:n].copy(), m.contacts.torque[:n].copy(),
                pair_records(m, n))
        pieces = self.comm.gather(mine, root=0)
        if pieces is None:
            return None
        arrays = _concatenate([piece[0] for piece in pieces], pieces[0][0])
        order = np.argsort(arrays["ident"], kind="stable")
        arrays = _take(arrays, order)
        arrays["position"] = self.wrapped(arrays["position"])
        walls, force, torque = (np.concatenate([piece[k] for piece in pieces])[order]
                                for k in (1, 2, 3))
        keys = np.concatenate([piece[4][0] for piece in pieces])
        springs = np.concatenate([piece[4][1] for piece in pieces])
        t = self.template
        serial = DEMModel(Particles(**arrays), lower=t.lower, upper=t.upper,
                          periodic=t.periodic, **t.build_options)
        set_pair_springs(serial, (keys, springs), self.parity)
        serial.contacts.wall_history[:] = walls
        serial.contacts.force[:], serial.contacts.torque[:] = force, torque
        serial.step_count, serial.time = m.step_count, m.time
        serial.time_origin = m.time_origin
        serial.neighbor_list.rebuild_count = self.rebuild_count
        return serial.state_dict()

    def load_state_dict(self, state):
        """Continue from a serial checkpoint ``state`` (``state_dict``, or a serial run's):
        every rank loads it into the whole case's model and takes its block anew."""
        self.template.load_state_dict(state)
        self._start_from(self.template)

    def listed_pairs(self):
        """The listed pairs of each owned particle (an array of ``owned_count``): the
        neighbour-list entries it is one of the two particles of, in its own row or in its
        partner's (a pair with a ghost counts for the owned particle alone)."""
        rows = self.local.neighbor_list.rows
        count = self.local.particles.count
        listed = np.diff(rows.row_start)[:count] + np.bincount(rows.neighbors[:rows.entries],
                                                               minlength=count)[:count]
        return listed[:self.owned_count]

    def on_blocks(self, blocks, state):
        """The particles of this case on the fluid blocks ``blocks`` (another
        ``parallel.blocks.GridBlock`` of the same grid and ranks), continuing from ``state``
        (``state_dict``, given on every rank), with this model's timers and migration count
        (collective)."""
        self.template.load_state_dict(state)
        other = DistributedDEM(self.template, self.comm, blocks=blocks)
        other.local.timers.update(self.timers)
        other.migrations = self.migrations
        return other

    def owned_arrays(self):
        """This rank's owned particles: field arrays (copies)."""
        n = self.owned_count
        return {k: v[:n].copy() for k, v in self.local.particles.arrays().items()}

    def gathered(self, root=0):
        """Every particle's fields ordered by ident, on ``root`` (None elsewhere)."""
        pieces = self.comm.gather(self.owned_arrays(), root=root)
        if pieces is None:
            return None
        whole = _concatenate(pieces, pieces[0])
        return _take(whole, np.argsort(whole["ident"], kind="stable"))

    def diagnostics(self):
        """The serial model's diagnostics, summed over the ranks' owned particles
        (collective)."""
        m = self.local
        n = self.owned_count
        p = m.particles
        v, w = p.velocity[:n], p.angular_velocity[:n]
        sums = np.array([0.5 * float(np.dot(p.mass[:n], np.einsum("ij,ij->i", v, v))),
                         0.5 * float(np.dot(p.inertia[:n], np.einsum("ij,ij->i", w, w))),
                         float(m.contact_count[:n].sum()),
                         *(p.mass[:n, None] * v).sum(axis=0),
                         *m.force[:n].sum(axis=0), float(n)])
        sums = global_sum(self.comm, sums)
        peaks = global_max(self.comm, np.array([
            float((m.max_overlap[:n] / (2.0 * p.radius[:n])).max()) if n else 0.0,
            float(np.sqrt((v ** 2).sum(axis=1)).max()) if n else 0.0]))
        total = max(int(sums[9]), 1)
        return {"time": m.time, "step": m.step_count,
                "kinetic_energy": sums[0] + sums[1], "translational_energy": sums[0],
                "rotational_energy": sums[1], "max_overlap_fraction": float(peaks[0]),
                "contact_count": int(sums[2]) // 2, "coordination_number": sums[2] / total,
                "max_speed": float(peaks[1]), "momentum_x": sums[3], "momentum_y": sums[4],
                "momentum_z": sums[5], "neighbor_rebuilds": self.rebuild_count,
                "contact_force_x": sums[6], "contact_force_y": sums[7],
                "contact_force_z": sums[8]}
