"""The soft-sphere DEM model: particles, walls, neighbour lists, forces, time stepping.

One step (forces are valid at the end of every step, which a checkpoint stores)::

    euler            v += a dt;   x += v dt;   [rebuild];  forces(x, v)
    velocity_verlet  v += a dt/2; x += v dt;   [rebuild];  forces(x, v);  v += a dt/2

Pairs are kept in half neighbour lists (one row per pair, owned by the particle in the
earlier search cell, see ``numerics.neighbors``; the builder's fixed-width rows are
``neighbors``, the pairs with their springs and test thresholds are stored packed,
``numerics.neighbors.PackedRows``) and their forces accumulated per thread chunk
(``soft_sphere``, chunks balanced by work); results are bit-for-bit reproducible for a
given thread count. The
neighbour list is rebuilt when some particle has moved more than half its skin since the last
build (one skin for every particle, or with ``skin_lookahead`` each particle's own, from its
speed: below); every ``sort_every`` rebuilds the particles are reordered by cell for memory
locality (``particles.ident`` keeps their permanent ids). Pairs and walls known to be apart
are not tested again until the particles' path lengths say they could touch
(``soft_sphere``, skipped tests; exact).

Per-particle skins (``skin_lookahead`` tau > 0): at each build particle i gets the skin
``s_i = clip(2 |v_i| tau, skin_min, skin)`` and the list holds every pair closer than
``r_i + r_j + (s_i + s_j) / 2``; it is rebuilt when some particle has moved more than its
own ``s_i / 2``. A pair left out was at least ``(s_i + s_j) / 2`` apart at the build, and
neither has moved its half since, so it cannot touch: the list is exact as with one skin.
Slow beads in a dense bed get short rows, fast ones (which set when a uniform list goes
stale) a skin that lasts about tau. With ``skin_min = skin`` it is the uniform list.
"""

import math
import time as _time

import numba
import numpy as np
from numba import njit, prange

from grainflow.dem import integrators as integ
from grainflow.dem import soft_sphere as ss
from grainflow.dem.hard_sphere import HardSphereCollisions
from grainflow.dem.interactions import with_rigid_walls
from grainflow.dem.walls import expand_walls, expanded_rigidity
from grainflow.errors import InstabilityError
from grainflow.numerics import neighbors as nb
from grainflow.numerics.compile import parallel_and_serial, runs_parallel
from grainflow.physics.contact import CONSTANT_STIFFNESS_MODELS, NORMAL_LAWS, ROLLING_LAWS, \
    TANGENTIAL_LAWS, TANGENTIAL_STATE_PARITY
from grainflow.physics.contact.normal import CLIPPED_LAWS
from grainflow.physics.contact.parameters import (damping_ratio_for_clipped_restitution,
                                                  linear_collision_time)
from grainflow.registry import choices



#: cost of one contact in the pair kernel [in neighbour-row entries] for the balance of the
#: thread chunks (``balanced_chunk_bounds``): the force arithmetic of a touching pair against
#: the skipped or distance-only test of a row entry. Measured on the SSCP-I bed at 5.8 s
#: (2026-12-21 at 427fe17, 2 threads, ``benchmarks/chunk_balance.py``): a contact costs
#: about 170 ns, an entry 13 ns; the pair kernel's time, median of 6 rounds of the best of 8,
#: was 4.97 ms with equal particle counts and 4.68 / 4.66 / 4.65 / 4.75 ms with 6 / 10 / 14 /
#: 20.
CONTACT_WORK = 10.0

#: ``collision_model`` values: force-based soft spheres or impulse-based hard spheres
COLLISION_MODELS = choices("collision_model", {
    "soft_sphere": "force-based soft spheres (spring-dashpot contacts, sub-stepped)",
    "hard_sphere": "impulse-based time-driven hard spheres (dissertation chapter 3)"})


def balanced_chunk_bounds(neighbor_count, contact_count, chunks):
    """Particle-index bounds ``(chunks + 1,)`` of the pair kernel's thread chunks, splitting
    the work ``w_i = 1 + n_i + CONTACT_WORK c_i`` evenly (``n_i`` the entries of particle
    i's half row, ``c_i`` its contacts at the last force evaluation): in a bubbling bed the
    dense half of the domain holds 1.5 x the contacts of the other, and equal particle
    counts leave one thread idle for a tenth of the pass. Any bounds give correct forces;
    the sums' order, and so the last bits, depend on them (``soft_sphere``)."""
    n = neighbor_count.shape[0]
    if n == 0 or chunks <= 1:
        return np.linspace(0, n, chunks + 1).astype(np.int64)
    work = np.cumsum(1.0 + neighbor_count + CONTACT_WORK * contact_count)
    # chunk c ends after the first particle whose running work reaches c / chunks of it
    inner = np.searchsorted(work, work[-1] * np.arange(1, chunks) / chunks) + 1
    return np.concatenate(([0], inner, [n])).astype(np.int64)


#: the kick's "no external force" argument
_NO_FORCE = np.zeros((0, 3))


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


class DEMModel:
    """Soft-sphere DEM system.

    Parameters
    ----------
    particles : grainflow.dem.particles.Particles
    pair_table : ndarray (M, M, N_PAIR_PARAMETERS)
        From ``grainflow.dem.interactions.pair_table``; ``self.table`` has the columns of
        the rigid walls' contacts added (``interactions.with_rigid_walls``).
    walls : sequence of PlaneWall / BoxWall (``rigid`` ones: infinite stiffness)
    lower, upper : (3,) float  domain bounds [m]
    periodic : (3,) bool
    gravity : (3,) float  [m/s^2]
    dt : float  time step [s]
    normal_model, tangential_model, rolling_model : str  registered law names
    integrator : {"euler", "velocity_verlet"}
    skin : float  Verlet skin [m] (default 0.15 x the smallest diameter); with
        ``skin_lookahead`` the largest per-particle skin
    skin_min : float, optional
        Smallest per-particle skin [m] (default ``skin``: one skin for all).
    skin_lookahead : float
        tau [s] of the per-particle skins ``clip(2 |v| tau, skin_min, skin)`` (module
        docstring); 0 (default): every particle has ``skin``.
    sort_every : int  reorder particles by cell every this many rebuilds (0: never)
    max_overlap_fraction : float  stop when an overlap exceeds this fraction of the diameter
    fastmath : bool  build the force kernels with LLVM fast-math (see build_force_kernels)
    collision_model : {"soft_sphere", "hard_sphere"}
        "hard_sphere": time-driven binary impulses (``grainflow.dem.hard_sphere``); the
        normal/tangential/rolling laws and the integrator are then not used.
    hard_sphere : grainflow.dem.hard_sphere.HardSphereParameters, optional
    skip_contact_tests : bool
        Skip the tests of pairs and walls that cannot touch yet (``soft_sphere``; the
        forces are identical either way); False tests all of them at every step.
    clip_normal_force : bool
        Clip the normal force (spring and dashpot) at zero, before the friction bound and the
        rolling torque take it, with the normal damping recalibrated so that the clipped
        contact gives the restitution coefficient (``set_clipped_damping``; the tangential
        dashpot and the time-step checks keep alpha(e)). False (default): the law's force as
        it is, slightly tensile at the end of a damped contact, which alpha(e) is
        calibrated for.
    """

    def __init__(self, particles, pair_table, walls, lower, upper, periodic, gravity, dt,
                 normal_model="linear", tangential_model="A-limited", rolling_model="none",
                 integrator="velocity_verlet", skin=None, sort_every=20,
                 max_overlap_fraction=0.1, fastmath=False, collision_model="soft_sphere",
                 hard_sphere=None, skip_contact_tests=True, skin_min=None,
                 skin_lookahead=0.0, clip_normal_force=False):
        self.particles = particles
        self.walls = list(walls)
        self.wall_type, self.wall_geometry, wall_material = expand_walls(self.walls)
        # rigid walls contact through columns of their own (interactions.with_rigid_walls)
        table, self.wall_material = with_rigid_walls(pair_table, wall_material,
                                                     expanded_rigidity(self.walls))
        self.table = np.ascontiguousarray(table, np.float64)
        self.lower = np.asarray(lower, np.float64)
        self.upper = np.asarray(upper, np.float64)
        self.periodic = np.asarray(periodic, bool)
        lengths = self.upper - self.lower
        self.period = np.where(self.periodic, lengths, 0.0)
        self.inv_period = np.where(self.periodic, 1.0 / lengths, 0.0)
        self.gravity = np.asarray(gravity, np.float64)
        self.dt = float(dt)
        if integrator not in integ.INTEGRATORS:
            raise ValueError(f"integrator = {integrator!r}: allowed {integ.INTEGRATORS}")
        self.integrator = integrator
        self.model_names = (normal_model, tangential_model, rolling_model)
        n = particles.count
        self.parallel = runs_parallel("dem", n)
        if collision_model not in COLLISION_MODELS:
            raise ValueError(f"collision_model = {collision_model!r}: allowed {COLLISION_MODELS}")
        self.collision_model = collision_model
        self._hard = None
        if collision_model == "soft_sphere":
            normal_law = NORMAL_LAWS.get(normal_model, "contact.normal_model")
            if clip_normal_force:
                normal_law = CLIPPED_LAWS.get(normal_law, normal_law)
                self.table = set_clipped_damping(self.table.copy())
            kernels = ss.build_force_kernels(
                normal_law,
                TANGENTIAL_LAWS.get(tangential_model, "contact.tangential_model"),
                ROLLING_LAWS.get(rolling_model, "contact.rolling_model"), fastmath,
                bool(clip_normal_force))
            self._pair_kernel, self._wall_kernel = kernels["parallel" if self.parallel
                                                           else "serial"]
            self.contact_function = kernels["contact"]
            if normal_model == "hertz" and tangential_model in CONSTANT_STIFFNESS_MODELS:
                kt = float(self.table[..., ss.P_TANGENTIAL_STIFFNESS].min())
                if not kt > 0.0:
                    raise ValueError(
                        f"contact.tangential_stiffness = {kt:g} N/m: must be > 0 for "
                        f"contact.tangential_model = {tangential_model!r} with "
                        f"contact.normal_model = 'hertz' (or use 'B' or 'mindlin-incremental', "
                        f"k_t = 8 G* sqrt(R* delta), or 'D')")
        # the pair state's signs when a pair changes owner (hard spheres store none)
        self._state_parity = np.array(TANGENTIAL_STATE_PARITY.get(tangential_model,
                                                                  (-1.0, -1.0, -1.0)))
        if collision_model == "soft_sphere" and tangential_model not in \
                TANGENTIAL_STATE_PARITY:
            raise ValueError(f"contact.tangential_model = {tangential_model!r}: no state "
                             f"parity known (physics.contact.TANGENTIAL_STATE_PARITY); "
                             f"allowed {sorted(TANGENTIAL_STATE_PARITY)}")
        self._kick_kernel = integ.kick if self.parallel else integ.kick_serial
        self._kick_drift_kernel = integ.kick_drift if self.parallel else integ.kick_drift_serial
        rmin = float(particles.radius.min()) if n else 1.0
        self.skin = float(skin) if skin is not None else 0.3 * rmin  # 0.15 x diameter
        self.skin_min = self.skin if skin_min is None else float(skin_min)
        self.skin_lookahead = float(skin_lookahead)
        if not 0.0 < self.skin_min <= self.skin:
            raise ValueError(f"neighbors.skin_min = {self.skin_min!r} m: must be > 0 and <= "
                             f"neighbors.skin = {self.skin!r} m")
        if not self.skin_lookahead >= 0.0:
            raise ValueError(f"neighbors.skin_lookahead = {self.skin_lookahead!r} s: must be "
                             f">= 0 (0: one skin for every particle)")
        #: each particle's squared half skin [m^2] at the last build (the drift's allowance)
        self.half_skin2 = np.full(n, (0.5 * self.skin) ** 2)
        self.sort_every = int(sort_every)
        self.max_overlap_fraction = float(max_overlap_fraction)
        self.escape_margin = 2.0 * (float(particles.radius.max()) if n else 0.0)
        self.time = 0.0
        self.step_count = 0
        #: (time [s], step) the clock counts from: time = t0 + (step - s0) dt; (0, 0) unless
        #: a checkpoint written at another dt was loaded (its time is kept exactly)
        self.time_origin = (0.0, 0)
        self.rebuild_count = 0
        self.chunks = numba.get_num_threads() if self.parallel else 1
        # sums for other chunks' particles (zero between force passes) and the rows written
        self._spill = np.zeros((self.chunks, n if self.chunks > 1 else 0, ss.BUFFER_COLUMNS))
        self._band = np.zeros((self.chunks, 2), np.int64)
        self._add_spill = ss.add_spill if self.parallel else ss.add_spill_serial
        self.force = np.zeros((n, 3))
        self.torque = np.zeros((n, 3))
        self.contact_count = np.zeros(n, np.int32)
        #: optional (n, 3) per-particle force [N] added in every kick (fluid forces of a
        #: coupled run); None: none
        self.external_force = None
        #: optional observer of single contacts (``dem.contact_trace.ContactTrace``), called
        #: before and after every force evaluation; None: none
        self.contact_probe = None
        # per-particle arrays of other layers (first axis N), permuted with the particles
        # when they are re-sorted (e.g. the coupling's frozen fluid state)
        self.carried = {}
        self.max_overlap = np.zeros(n)
        self.wall_history = np.zeros((n, len(self.wall_type), 3))
        #: path lengths [m] and the thresholds of the skipped contact tests (soft_sphere;
        #: infinite path lengths never skip), and the round-off bound of one position
        #: update [m] that the drift adds to them
        self.skip_contact_tests = bool(skip_contact_tests)
        self.path_length = np.full(n, 0.0 if self.skip_contact_tests else math.inf)
        self.wall_retest = np.zeros(n)
        self.position_rounding = 4.0 * np.finfo(float).eps * float(
            max(np.abs(self.lower).max(), np.abs(self.upper).max()))
        self.position_at_build = particles.position.copy()
        self.timers = {"neighbors": 0.0, "forces": 0.0, "integration": 0.0}
        self._work = None
        # the pairs and their state (springs, test thresholds), packed (nb.PackedRows; the
        # builder's fixed-width rows are ``neighbors``), and the target of the next transfer
        self._rows = nb.PackedRows(n, 3)
        self._spare_rows = nb.PackedRows(n, 3)
        self._allocate_rows(32)
        self._rebuild(sort=False, fit_width=True)
        if collision_model == "hard_sphere":
            self._hard = HardSphereCollisions(self, hard_sphere)
            self._hard.summarise(self)
        else:
            self._compute_forces()

    # ------------------------------------------------------------------ neighbour lists
    @property
    def history(self):
        """Per-pair contact state (N, width, 3) in the layout of ``neighbors`` (tangential
        springs; zero past a row's ``neighbor_count``): a read-only copy of the packed
        state (``nb.PackedRows``)."""
        history, _ = self._rows.unpacked(self.neighbors.shape[1], self.parallel)
        history.flags.writeable = False
        return history

    @property
    def retest(self):
        """Skipped-test thresholds (N, width) [m] in the layout of ``neighbors``
        (``soft_sphere``): a read-only copy, as ``history``."""
        _, retest = self._rows.unpacked(self.neighbors.shape[1], self.parallel)
        retest.flags.writeable = False
        return retest

    def _allocate_rows(self, width):
        """Empty fixed-width rows of ``width`` for the builder (``neighbors``, its spare and
        their counts). The current pairs live in ``_rows`` (packed), which the transfer
        reads, so widening needs no copy of the old fixed-width rows."""
        n = self.particles.count
        self.neighbors = np.zeros((n, width), np.int32)
        self._spare_neighbors = np.zeros((n, width), np.int32)
        self.neighbor_count = np.zeros(n, np.int32)
        self._spare_count = np.zeros(n, np.int32)

    def _sort_by_cell(self):
        """Reorder particles (and all per-particle state) by cell index."""
        p = self.particles
        cutoff = 2.0 * float(p.radius.max()) + self.skin
        shape = nb.cell_grid_shape(self.lower, self.upper, cutoff)
        cell_size = (self.upper - self.lower) / shape
        idx = np.clip(np.floor((p.position - self.lower) / cell_size).astype(np.int64), 0, shape - 1)
        cell = (idx[:, 0] * shape[1] + idx[:, 1]) * shape[2] + idx[:, 2]
        order = np.argsort(cell, kind="stable")
        inverse = np.empty_like(order)
        inverse[order] = np.arange(order.size)
        p.permute(order)
        # the pairs (the transfer's old lists) follow; the builder's fixed-width rows are
        # stale until the build that follows every re-sort (``_rebuild``)
        self._rows, self._spare_rows = (
            self._rows.permuted(order, inverse, self._spare_rows, self.parallel), self._rows)
        for name in ("force", "torque", "max_overlap", "contact_count", "wall_history",
                     "wall_retest", "path_length", "neighbor_count", "position_at_build",
                     "half_skin2"):
            setattr(self, name, np.ascontiguousarray(getattr(self, name)[order]))
        if self.external_force is not None:
            self.external_force = np.ascontiguousarray(self.external_force[order])
        for key, values in self.carried.items():
            self.carried[key] = np.ascontiguousarray(values[order])

    def _search_radii(self):
        """``(radius, skin)`` for the list build: the particle radii and the skin, or with
        per-particle skins ``s_i`` (module docstring) the radii ``r_i + s_i / 2`` and 0
        (pairs closer than ``r_i + r_j + (s_i + s_j) / 2``); sets ``half_skin2``."""
        p = self.particles
        if self.skin_lookahead == 0.0:
            self.half_skin2[:] = (0.5 * self.skin) ** 2
            return p.radius, self.skin
        speed = np.sqrt(np.einsum("ij,ij->i", p.velocity, p.velocity))
        half = 0.5 * np.clip(2.0 * self.skin_lookahead * speed, self.skin_min, self.skin)
        np.multiply(half, half, out=self.half_skin2)
        return p.radius + half, 0.0

    def _rebuild(self, sort=True, fit_width=False):
        start = _time.perf_counter()
        if sort and self.sort_every > 0 and self.rebuild_count % self.sort_every == 0:
            self._sort_by_cell()
        p = self.particles
        search_radius, skin = self._search_radii()
        while True:
            needed, self._work = nb.build_neighbor_list(
                p.position, search_radius, skin, self.lower, self.upper, self.period,
                self.inv_period, self._spare_neighbors, self._spare_count, self._work,
                parallel=True, ident=p.ident)  # the threaded build at every size: its
            # compiled loop is 4-5 x faster than the serial build's even on one thread
            # (500 / 3000 / 20,000 random beads: 0.11 / 0.58 / 5.1 ms against 0.54 / 3.5 /
            # 27 ms, idle machine, 2026-12-21 at 58138c6)
            width = self.neighbors.shape[1]
            if needed <= width and not (fit_width and width > needed + 8):
                break
            self._allocate_rows(max(needed + 6, 8))
            fit_width = False
        self._rows, self._spare_rows = (
            self._rows.transferred(self._spare_neighbors, self._spare_count,
                                   self._state_parity, self._spare_rows, self.parallel),
            self._rows)
        self.neighbors, self._spare_neighbors = self._spare_neighbors, self.neighbors
        self.neighbor_count, self._spare_count = self._spare_count, self.neighbor_count
        self.position_at_build[:] = p.position
        self._chunk_bounds = balanced_chunk_bounds(self.neighbor_count, self.contact_count,
                                                   self.chunks)
        self.rebuild_count += 1
        self.timers["neighbors"] += _time.perf_counter() - start

    # ------------------------------------------------------------------ forces and steps
    def _compute_forces(self):
        start = _time.perf_counter()
        p = self.particles
        rows = self._rows
        if self.contact_probe is not None:  # reads the contact state the kernels start from
            self.contact_probe.before_forces(self)
        self._pair_kernel(p.position, p.velocity, p.angular_velocity, p.radius, p.mass,
                          p.material, rows.neighbors, rows.row_start, rows.history,
                          rows.retest, self.path_length, self.table, self.period,
                          self.inv_period, self.dt, self.force, self.torque,
                          self.contact_count, self.max_overlap, self._spill, self._band,
                          self._chunk_bounds)
        if self.chunks > 1:
            self._add_spill(self._spill, self._band, self.force, self.torque,
                            self.max_overlap, self.contact_count)
        if self.wall_type.size:
            self._wall_kernel(p.position, p.velocity, p.angular_velocity, p.radius, p.mass,
                              p.material, self.wall_type, self.wall_geometry,
                              self.wall_material, self.wall_history, self.wall_retest,
                              self.path_length, self.table, self.dt, self.force, self.torque,
                              self.max_overlap)
        if self.contact_probe is not None:
            self.contact_probe.after_forces(self)
        self.timers["forces"] += _time.perf_counter() - start

    def _kick(self, dt):
        p = self.particles
        external = _NO_FORCE if self.external_force is None else self.external_force
        self._kick_kernel(p.velocity, p.angular_velocity, self.force, external, self.torque,
                          p.mass, p.inertia, self.gravity, dt)

    def step(self):
        """Advance one time step; raises InstabilityError when the state goes bad."""
        if self._hard is not None:
            self._hard.step(self)
            self.step_count += 1
            self.time = self._clock()
            self._check_overlap()
            return
        verlet = self.integrator == "velocity_verlet"
        self.kick_and_drift(0.5 * self.dt if verlet else self.dt)
        self._compute_forces()
        if verlet:
            start = _time.perf_counter()
            self._kick(0.5 * self.dt)
            self.timers["integration"] += _time.perf_counter() - start
        self.step_count += 1
        self.time = self._clock()
        self._check_overlap()

    def _clock(self):
        t0, s0 = self.time_origin
        return t0 + (self.step_count - s0) * self.dt

    def kick_and_drift(self, dt_kick):
        """The kick ``v += a dt_kick`` (the forces of the last evaluation) and the drift
        ``x += v dt`` (periodic axes wrapped, path lengths advanced) in one pass; then stop
        on an escaped or non-finite particle (InstabilityError) and rebuild the neighbour
        lists when a particle moved more than half its skin since the last build. Returns
        True when it rebuilt."""
        p = self.particles
        start = _time.perf_counter()
        external = _NO_FORCE if self.external_force is None else self.external_force
        excess, bad = self._kick_drift_kernel(
            p.velocity, p.angular_velocity, self.force, external, self.torque, p.mass,
            p.inertia, self.gravity, dt_kick, p.position, self.lower, self.upper,
            self.period, self.inv_period, self.dt, self.path_length, self.position_rounding,
            self.position_at_build, self.escape_margin, self.half_skin2)
        self.timers["integration"] += _time.perf_counter() - start
        return self._rebuild_on(excess, bad)

    def _rebuild_on(self, excess, bad):
        """Stop on particle ``bad`` (< N) or rebuild when ``excess`` > 0 (some particle moved
        more than half its skin); True when it rebuilt."""
        p = self.particles
        if bad < p.count:
            self._raise_bad(bad, _bad_kind(p.position[bad], self.lower, self.upper,
                                           self.period, self.escape_margin))
        if excess > 0.0:
            self._rebuild()
            return True
        return False

    def rebuild_if_moved(self):
        """Stop on an escaped or non-finite particle (InstabilityError) and rebuild the
        neighbour lists when a particle moved more than half its skin since the last build.
        Returns True when it rebuilt."""
        p = self.particles
        scan = _max_displacement if self.parallel else _max_displacement_serial
        excess, bad = scan(p.position, self.position_at_build, self.lower, self.upper,
                           self.period, self.inv_period, self.escape_margin, self.half_skin2)
        return self._rebuild_on(excess, bad)

    def run(self, steps):
        for _ in range(int(steps)):
            self.step()

    def _raise_bad(self, index, kind):
        ident = int(self.particles.ident[index])
        x = self.particles.position[index]
        if kind == 1:
            raise InstabilityError(
                f"particle {ident} has a non-finite position {x.tolist()} at t = {self.time:.6g} s "
                f"(step {self.step_count}); reduce time.dt or check the contact parameters",
                ident, "nan")
        raise InstabilityError(
            f"particle {ident} left the domain at t = {self.time:.6g} s (step {self.step_count}): "
            f"position {x.tolist()} m outside [{self.lower.tolist()}, {self.upper.tolist()}] m",
            ident, "escaped")

    def _check_overlap(self):
        p = self.particles
        if p.count == 0:
            return
        if self.max_overlap.max() <= self.max_overlap_fraction * 2.0 * p.radius.min():
            return
        ratio = self.max_overlap / (2.0 * p.radius)
        index = int(np.argmax(ratio))
        if ratio[index] > self.max_overlap_fraction:
            raise InstabilityError(
                f"particle {int(p.ident[index])} overlaps by {ratio[index]:.3g} of its diameter at "
                f"t = {self.time:.6g} s (step {self.step_count}), beyond the bound "
                f"safety.max_overlap_fraction = {self.max_overlap_fraction}; reduce time.dt or "
                f"raise the stiffness", int(p.ident[index]), "overlap")

    # ------------------------------------------------------------------ diagnostics
    def diagnostics(self):
        """Scalar summary of the current state (SI units)."""
        p = self.particles
        translational, rotational = p.kinetic_energy()
        n = max(p.count, 1)
        momentum = (p.mass[:, None] * p.velocity).sum(axis=0)
        return {
            "time": self.time,
            "step": self.step_count,
            "kinetic_energy": translational + rotational,
            "translational_energy": translational,
            "rotational_energy": rotational,
            "max_overlap_fraction": float((self.max_overlap / (2.0 * p.radius)).max()) if p.count else 0.0,
            "contact_count": int(self.contact_count.sum()) // 2,
            "coordination_number": float(self.contact_count.sum()) / n,
            "max_speed": float(np.sqrt((p.velocity**2).sum(axis=1)).max()) if p.count else 0.0,
            "momentum_x": float(momentum[0]),
            "momentum_y": float(momentum[1]),
            "momentum_z": float(momentum[2]),
            "neighbor_rebuilds": self.rebuild_count,
            **dict(zip(("contact_force_x", "contact_force_y", "contact_force_z"),
                       (float(f) for f in self.force.sum(axis=0)))),
        }

    # ------------------------------------------------------------------ checkpoints
    STATE_ARRAYS = ("force", "torque", "max_overlap", "contact_count", "wall_history",
                    "history", "neighbors", "neighbor_count", "position_at_build")

    def state_dict(self):
        """Every array and counter needed to continue the run exactly."""
        state = {f"particles.{k}": v for k, v in self.particles.arrays().items()}
        state.update({name: getattr(self, name) for name in self.STATE_ARRAYS})
        state["half_skin2"] = self.half_skin2
        state["chunk_bounds"] = self._chunk_bounds
        state["counters"] = np.array([self.step_count, self.rebuild_count], np.int64)
        state["time"] = np.array([self.time])
        state["clock"] = np.array([self.dt, self.time_origin[0], self.time_origin[1]])
        return state

    def load_state_dict(self, state):
        for name in self.particles.FIELDS:
            setattr(self.particles, name, np.ascontiguousarray(state[f"particles.{name}"]))
        for name in self.STATE_ARRAYS:
            if name != "history":
                setattr(self, name, np.ascontiguousarray(state[name]))
        self._rows = nb.PackedRows(self.particles.count, 3)
        self._spare_rows = nb.PackedRows(self.particles.count, 3)
        self._rows.load(self.neighbors, self.neighbor_count,
                        np.ascontiguousarray(state["history"]), self.parallel)
        # the skins the stored list was built with; a checkpoint written before they were
        # stored does not say, so its list is rebuilt as soon as a particle moves
        self.half_skin2 = np.array(state["half_skin2"]) if "half_skin2" in state else \
            np.zeros(self.particles.count)
        width = self.neighbors.shape[1]
        self._spare_neighbors = np.zeros_like(self.neighbors)
        self._spare_count = np.zeros_like(self.neighbor_count)
        assert state["history"].shape[1] == width
        # the thread chunks the stored forces were summed in; a checkpoint of another thread
        # count, or one written before the bounds were stored, gets them anew
        bounds = state["chunk_bounds"] if "chunk_bounds" in state else None
        if bounds is not None and len(bounds) == self.chunks + 1 and \
                int(bounds[-1]) == self.particles.count:
            self._chunk_bounds = np.array(bounds, np.int64)
        else:
            self._chunk_bounds = balanced_chunk_bounds(self.neighbor_count,
                                                       self.contact_count, self.chunks)
        self.step_count, self.rebuild_count = (int(v) for v in state["counters"])
        self.time = float(state["time"][0])
        # the clock: kept when the step is the checkpoint's (the same bits as a run without
        # the stop), else counted on from the checkpoint's own time
        clock = state.get("clock")
        if clock is not None and float(clock[0]) == self.dt:
            self.time_origin = (float(clock[1]), int(clock[2]))
        elif clock is None and self.time == self.step_count * self.dt:
            self.time_origin = (0.0, 0)
        else:
            self.time_origin = (self.time, self.step_count)
        self._work = None
        self.invalidate_skipped_tests()

    def invalidate_skipped_tests(self):
        """Test every pair and wall at the next force evaluation (call after moving
        particles other than by :meth:`step`; ``soft_sphere``, skipped tests)."""
        self.path_length = np.full(self.particles.count,
                                   0.0 if self.skip_contact_tests else math.inf)
        self._rows.retest[:] = 0.0
        self.wall_retest = np.zeros(self.particles.count)


def set_clipped_damping(table):
    """Fill ``P_CLIPPED_DAMPING`` in place: alpha = 2 zeta with which the normal force clipped
    at zero gives each pair's restitution coefficient (linear and Hertz alike; physics/
    contact/parameters.py ``clipped_restitution``)."""
    flat = table.reshape(-1, table.shape[-1])
    cache = {}
    for row in flat:
        e = float(row[ss.P_RESTITUTION])
        if e not in cache:
            cache[e] = 2.0 * damping_ratio_for_clipped_restitution(e)
        row[ss.P_CLIPPED_DAMPING] = cache[e]
    return table


def _lightest_pairs(particles, table):
    """``(m, r, row, wall_only)`` for the lightest particle of every material present [kg, m]
    with each of its pair-table rows (the pairs with the shortest contact time and the
    fastest dashpot); ``wall_only`` for the columns of rigid walls' contacts
    (``interactions.with_rigid_walls``), which no particle pair uses."""
    for mat in np.unique(particles.material):
        sel = particles.material == mat
        lightest = int(np.argmin(particles.mass[sel]))
        m = float(particles.mass[sel][lightest])
        r = float(particles.radius[sel][lightest])
        for other in range(table.shape[1]):
            yield m, r, table[mat, other], other >= table.shape[0]


#: largest ``dt eta_n / m*`` at which a settled, densely packed bed stays at rest
#: (``maximum_damping_rate``; measured, see its docstring)
DENSE_DAMPING_NUMBER_MAX = 0.5
#: largest ``dt eta_n / m*`` at which a bed sheared by a flow below its threshold of motion
#: does not creep (measured in the sediment channel, see ``maximum_damping_rate``)
SHEARED_BED_DAMPING_NUMBER_MAX = 0.25


def maximum_damping_rate(particles, table, normal_model):
    """Largest normal dashpot rate ``eta_n / m* = alpha sqrt(k / m*)`` [1/s] of a particle
    pair (smallest particles, m* = m/2) of the linear law; NaN for Hertz (its dashpot
    depends on the overlap).

    The explicit update of a dashpot is stable for one contact up to about
    ``dt eta_n / m* = 2``, but a particle in a packed bed has Z ~ 6 contacts whose dashpots
    act together, so the bound falls by about Z/2. Measured on a settled periodic bed of 1400
    sand grains (d = 0.5 mm, k = 100 N/m, e = 0.01, f = 0.6, five layers on a wall;
    ``validation/sediment_channel/small/bed_jitter.py``): at ``dt eta_n / m* = 0.9``
    (dt = 1.6e-5 s) the bed never comes to rest (kinetic energy 1e-10 - 1e-8 J, grains at
    0.03-0.15 m/s, spin about the vertical); at 0.6 it jitters at 1e-12 J, at 0.45 and 0.22
    it decays to the same 2e-13 J (``DENSE_DAMPING_NUMBER_MAX = 0.5``).

    A bed that a flow shears below its threshold of motion needs about half that: in the
    sediment channel's case 1 (tau* = 0.021, full depth, parcels of l = 2, a poured bed of
    3.5 parcel diameters; ``validation/sediment_channel/medium/README.md``, 2026-12-21) the
    bed's top crept downstream at ``dt eta_n / m* = 0.45`` (q* = 1.46e-4 +- 0.14e-4 over
    1.5 s) and stood still at 0.225 (q* = 1.4e-6 +- 1.1e-6, the same state and window;
    ``SHEARED_BED_DAMPING_NUMBER_MAX = 0.25``): the transport near the threshold is then
    numerical, not entrainment.
    """
    if normal_model != "linear" or particles.count == 0:
        return math.nan
    return max(row[ss.P_DAMPING_FACTOR] * math.sqrt(row[ss.P_NORMAL_STIFFNESS]
                                                    / (m if wall_only else 0.5 * m))
               for m, _, row, wall_only in _lightest_pairs(particles, table))


def minimum_collision_time(particles, table, normal_model, velocity_scale=1.0, walls=True):
    """Shortest contact duration among the particle sizes and material pairs [s].

    Linear law: ``t_c = pi / sqrt(k/m* (1 - alpha^2/4))`` with the smallest particle pair
    (m* = m/2) and, with walls, m* = m. Hertz: ``t_c = 2.87 (m*^2 / (R* E*^2 v))^(1/5)``
    at the impact speed ``velocity_scale`` [m/s] (Johnson 1985, undamped). The columns of
    rigid walls' contacts (``interactions.with_rigid_walls``) count with m* = m only.
    """
    if particles.count == 0:
        return math.inf
    best = math.inf
    for m, r, row, wall_only in _lightest_pairs(particles, table):
        for m_eff, r_eff in ((m, r),) if wall_only else ((0.5 * m, 0.5 * r), (m, r)):
            if normal_model == "hertz":
                e_star = row[ss.P_EFFECTIVE_YOUNGS]
                if e_star <= 0:
                    continue
                t = 2.87 * (m_eff**2 / (r_eff * e_star**2 * velocity_scale)) ** 0.2
            else:
                t = linear_collision_time(row[ss.P_NORMAL_STIFFNESS], m_eff,
                                          row[ss.P_DAMPING_FACTOR])
            best = min(best, t)
    return best
