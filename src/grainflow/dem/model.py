"""The DEM model: particles, walls, neighbour lists, contacts, time stepping.

``DEMModel`` holds the parts and runs the step; each part owns its own arrays:

* ``particles`` (``dem.particles.Particles``): positions, velocities, radii, masses, ids;
* ``neighbor_list`` (``dem.neighbor_list.NeighborList``): the half Verlet lists with their
  packed pair state, the skins, the positions at the last build and the staleness test;
* ``contacts`` (``dem.contact_state.ContactState``): the per-particle contact results
  (forces, torques, counts, overlaps) and the wall springs and path lengths;
* ``collisions`` (``dem.collisions``): the collision strategy, soft spheres (which launch
  the force kernels through ``dem.forces.SoftSphereForces``) or hard spheres
  (``dem.hard_sphere.HardSphereCollisions``), picked once at construction.

One step (forces are valid at the end of every step, which a checkpoint stores)::

    euler            v += a dt;   x += v dt;   [rebuild];  forces(x, v)
    velocity_verlet  v += a dt/2; x += v dt;   [rebuild];  forces(x, v);  v += a dt/2

(hard spheres: ``dem.hard_sphere``). Pairs are kept in half neighbour lists (one row per
pair, owned by the particle in the earlier search cell, see ``numerics.neighbors``; the
builder's fixed-width rows are ``neighbors``, the pairs with their springs and test
thresholds are stored packed, ``numerics.neighbors.PackedRows``) and their forces
accumulated per thread chunk (``soft_sphere``, chunks balanced by work); results are
bit-for-bit reproducible for a given thread count. The neighbour list is rebuilt when some
particle has moved more than half its skin since the last build (one skin for every
particle, or with ``skin_lookahead`` each particle's own, from its speed: below); every
``sort_every`` rebuilds the particles are reordered by cell for memory locality
(``particles.ident`` keeps their permanent ids). Pairs and walls known to be apart are not
tested again until the particles' path lengths say they could touch (``soft_sphere``,
skipped tests; exact).

Per-particle skins (``skin_lookahead`` tau > 0): at each build particle i gets the skin
``s_i = clip(2 |v_i| tau, skin_min, skin)`` and the list holds every pair closer than
``r_i + r_j + (s_i + s_j) / 2``; it is rebuilt when some particle has moved more than its
own ``s_i / 2``. A pair left out was at least ``(s_i + s_j) / 2`` apart at the build, and
neither has moved its half since, so it cannot touch: the list is exact as with one skin.
Slow beads in a dense bed get short rows, fast ones (which set when a uniform list goes
stale) a skin that lasts about tau. With ``skin_min = skin`` it is the uniform list.

The particle count is fixed for the life of a model: the neighbour lists, the contact state
and the thread chunks are sized to it at construction. ``Particles`` itself is resizable
(``append``, ``remove``) and keeps room for ghost rows behind the owned ones
(``set_ghosts``, ``with_ghosts``); the model integrates and pairs the owned rows only
(``particles.position`` etc., views of exactly the particle count), and a checkpoint
stores those.
"""

import math
import time as _time

import numba
import numpy as np

from grainflow.dem import integrators as integ
from grainflow.dem import soft_sphere as ss
from grainflow.dem.collisions import COLLISION_MODELS, HardSphereCollisions, make_collisions, \
    set_clipped_damping
from grainflow.dem.contact_state import ContactState
from grainflow.dem.forces import CONTACT_WORK, balanced_chunk_bounds
from grainflow.dem.interactions import with_rigid_walls
from grainflow.dem.neighbor_list import INITIAL_WIDTH, NeighborList, _bad_kind, \
    _max_displacement, _max_displacement_serial
from grainflow.dem.walls import expand_walls, expanded_rigidity
from grainflow.errors import InstabilityError
from grainflow.numerics.compile import runs_parallel
from grainflow.physics.contact import TANGENTIAL_STATE_PARITY
from grainflow.physics.contact.parameters import linear_collision_time

__all__ = ["COLLISION_MODELS", "CONTACT_WORK", "DENSE_DAMPING_NUMBER_MAX", "DEMModel",
           "InstabilityError", "SHEARED_BED_DAMPING_NUMBER_MAX", "balanced_chunk_bounds",
           "maximum_damping_rate", "minimum_collision_time", "set_clipped_damping",
           "_bad_kind", "_max_displacement", "_max_displacement_serial"]

#: the kick's "no external force" argument
_NO_FORCE = np.zeros((0, 3))


def _delegated(part, name, writable=True):
    """A property of ``DEMModel`` that reads (and writes) attribute ``name`` of its part
    ``part`` (``neighbor_list``, ``contacts``, ...), under the name outside code uses."""
    def get(model):
        return getattr(getattr(model, part), name)

    def set_(model, value):
        setattr(getattr(model, part), name, value)
    return property(get, set_ if writable else None,
                    doc=f"``{part}.{name}`` ({'' if writable else 'read-only, '}delegated).")


class DEMModel:
    """DEM system of soft or hard spheres (module docstring: its parts).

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
    row_width : int, optional
        The neighbour-list builder's first row width [entries] (default
        ``neighbor_list.INITIAL_WIDTH``): a model built anew for the same bed (the ranks'
        blocks at each rebuild, ``dem.distributed``) passes its predecessor's
        ``neighbors.shape[1]``, so that its first build fits (one build instead of two).
    evaluate : bool
        Evaluate the contacts of the start state (the first kick's forces), default True;
        False leaves the forces zero, for a caller that sets them or evaluates before the
        first kick (``dem.distributed``; the list and the pair states are the same).
    """

    def __init__(self, particles, pair_table, walls, lower, upper, periodic, gravity, dt,
                 normal_model="linear", tangential_model="A-limited", rolling_model="none",
                 integrator="velocity_verlet", skin=None, sort_every=20,
                 max_overlap_fraction=0.1, fastmath=False, collision_model="soft_sphere",
                 hard_sphere=None, skip_contact_tests=True, skin_min=None,
                 skin_lookahead=0.0, clip_normal_force=False, *, row_width=None,
                 evaluate=True):
        #: the constructor's arguments but the particles and the box: a model of the same
        #: physics for another particle set or box is ``DEMModel(particles, lower=...,
        #: upper=..., periodic=..., **build_options)`` (the blocks of ``dem.distributed``)
        self.build_options = dict(
            pair_table=pair_table, walls=list(walls), gravity=gravity, dt=dt,
            normal_model=normal_model, tangential_model=tangential_model,
            rolling_model=rolling_model, integrator=integrator, skin=skin,
            sort_every=sort_every, max_overlap_fraction=max_overlap_fraction,
            fastmath=fastmath, collision_model=collision_model, hard_sphere=hard_sphere,
            skip_contact_tests=skip_contact_tests, skin_min=skin_min,
            skin_lookahead=skin_lookahead, clip_normal_force=clip_normal_force)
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
        #: thread chunks of the pair passes and their particle-index bounds (chunks + 1,)
        self.chunks = numba.get_num_threads() if self.parallel else 1
        self.chunk_bounds = np.zeros(self.chunks + 1, np.int64)  # set by every build
        #: the collision strategy (``dem.collisions``), picked once
        self.collisions = make_collisions(collision_model, self, normal_model,
                                          tangential_model, rolling_model, fastmath,
                                          clip_normal_force, hard_sphere)
        self._kick_kernel = integ.kick if self.parallel else integ.kick_serial
        self._kick_drift_kernel = integ.kick_drift if self.parallel else integ.kick_drift_serial
        rmin = float(particles.radius.min()) if n else 1.0
        skin = float(skin) if skin is not None else 0.3 * rmin  # 0.15 x diameter
        # the pair state's signs when a pair changes owner (hard spheres store none)
        parity = np.array(TANGENTIAL_STATE_PARITY.get(tangential_model, (-1.0, -1.0, -1.0)))
        self.neighbor_list = NeighborList(
            n, self.lower, self.upper, self.period, self.inv_period, skin,
            skin if skin_min is None else skin_min, skin_lookahead, sort_every, parity,
            self.parallel, INITIAL_WIDTH if row_width is None else row_width)
        self.max_overlap_fraction = float(max_overlap_fraction)
        self.escape_margin = 2.0 * (float(particles.radius.max()) if n else 0.0)
        self.time = 0.0
        self.step_count = 0
        #: (time [s], step) the clock counts from: time = t0 + (step - s0) dt; (0, 0) unless
        #: a checkpoint written at another dt was loaded (its time is kept exactly)
        self.time_origin = (0.0, 0)
        #: optional (n, 3) per-particle force [N] added in every kick (fluid forces of a
        #: coupled run); None: none
        self.external_force = None
        #: optional observer of single contacts (``dem.contact_trace.ContactTrace``), called
        #: before and after every force evaluation; None: none
        self.contact_probe = None
        # per-particle arrays of other layers (first axis N), permuted with the particles
        # when they are re-sorted (e.g. the coupling's frozen fluid state)
        self.carried = {}
        #: skip the tests of pairs and walls that cannot touch yet (``soft_sphere``)
        self.skip_contact_tests = bool(skip_contact_tests)
        self.contacts = ContactState.empty(n, len(self.wall_type), self.skip_contact_tests)
        #: round-off bound of one position update [m], which the drift adds to the path
        #: lengths of the skipped tests
        self.position_rounding = 4.0 * np.finfo(float).eps * float(
            max(np.abs(self.lower).max(), np.abs(self.upper).max()))
        self.timers = {"neighbors": 0.0, "forces": 0.0, "integration": 0.0}
        self._rebuild(sort=False, fit_width=True)
        if evaluate:
            self.collisions.evaluate(self)

    # ------------------------------------------------------------------ the parts' names
    # the names outside code reads on the model, delegated to the part that owns them
    neighbors = _delegated("neighbor_list", "neighbors")
    neighbor_count = _delegated("neighbor_list", "neighbor_count")
    position_at_build = _delegated("neighbor_list", "position_at_build")
    half_skin2 = _delegated("neighbor_list", "half_skin2")
    rebuild_count = _delegated("neighbor_list", "rebuild_count")
    skin = _delegated("neighbor_list", "skin")
    skin_min = _delegated("neighbor_list", "skin_min", writable=False)
    skin_lookahead = _delegated("neighbor_list", "skin_lookahead", writable=False)
    sort_every = _delegated("neighbor_list", "sort_every")
    history = _delegated("neighbor_list", "history", writable=False)
    retest = _delegated("neighbor_list", "retest", writable=False)
    _rows = _delegated("neighbor_list", "rows", writable=False)
    _work = _delegated("neighbor_list", "work", writable=False)
    force = _delegated("contacts", "force")
    torque = _delegated("contacts", "torque")
    contact_count = _delegated("contacts", "contact_count")
    max_overlap = _delegated("contacts", "max_overlap")
    wall_history = _delegated("contacts", "wall_history")
    wall_retest = _delegated("contacts", "wall_retest")
    path_length = _delegated("contacts", "path_length")
    _chunk_bounds = property(lambda self: self.chunk_bounds,
                             lambda self, value: setattr(self, "chunk_bounds", value),
                             doc="``chunk_bounds`` (its older name).")
    collision_model = _delegated("collisions", "name", writable=False)

    @property
    def _hard(self):
        """The hard-sphere strategy (its ``stats``), or None with soft spheres."""
        return self.collisions if isinstance(self.collisions, HardSphereCollisions) else None

    @property
    def _soft_forces(self):
        """The soft spheres' force launcher (``dem.forces.SoftSphereForces``)."""
        return self.collisions.forces

    contact_function = property(lambda self: self._soft_forces.contact_function,
                                doc="The soft spheres' single-contact function.")
    _pair_kernel = property(lambda self: self._soft_forces.pair_kernel,
                            doc="The soft spheres' pair force kernel in use.")
    _spill = property(lambda self: self._soft_forces.spill,
                      doc="The pair kernel's spill buffers (chunks, N, columns).")
    _band = property(lambda self: self._soft_forces.band,
                     doc="The rows each chunk's spill buffer holds (chunks, 2).")

    # ------------------------------------------------------------------ neighbour lists
    def _sort_by_cell(self):
        """Reorder particles (and all per-particle state) by cell index."""
        order = self.neighbor_list.cell_order(self.particles)
        inverse = np.empty_like(order)
        inverse[order] = np.arange(order.size)
        self.particles.permute(order)
        self.neighbor_list.permute(order, inverse)
        self.contacts.permute(order)
        if self.external_force is not None:
            self.external_force = np.ascontiguousarray(self.external_force[order])
        for key, values in self.carried.items():
            self.carried[key] = np.ascontiguousarray(values[order])

    def _rebuild(self, sort=True, fit_width=False):
        """Build the neighbour lists anew (after a re-sort by cell when one is due and
        ``sort``) and balance the thread chunks on them."""
        start = _time.perf_counter()
        if sort and self.neighbor_list.sort_due():
            self._sort_by_cell()
        self.neighbor_list.build(self.particles, fit_width)
        self.chunk_bounds = balanced_chunk_bounds(self.neighbor_list.neighbor_count,
                                                  self.contacts.contact_count, self.chunks)
        self.timers["neighbors"] += _time.perf_counter() - start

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
        excess, bad = self.neighbor_list.excess_and_first_bad(self.particles,
                                                              self.escape_margin)
        return self._rebuild_on(excess, bad)

    # ------------------------------------------------------------------ forces and steps
    def _compute_forces(self):
        """The contact results of the current state (the strategy's ``evaluate``)."""
        self.collisions.evaluate(self)

    def kick(self, dt):
        """``v += a dt``, ``w += T / I dt`` with the forces of the last evaluation [s]."""
        p = self.particles
        c = self.contacts
        external = _NO_FORCE if self.external_force is None else self.external_force
        self._kick_kernel(p.velocity, p.angular_velocity, c.force, external, c.torque,
                          p.mass, p.inertia, self.gravity, dt)

    def step(self):
        """Advance one time step; raises InstabilityError when the state goes bad."""
        self.collisions.step(self)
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
        return self._rebuild_on(*self.kick_drift_scan(dt_kick))

    def kick_drift_scan(self, dt_kick, rows=None):
        """The kick and drift of :meth:`kick_and_drift` without its consequences: returns
        ``(excess, first_bad)`` of the new positions (``NeighborList.excess_and_first_bad``:
        the lists are stale when ``excess`` > 0 [m^2]; ``first_bad`` < N is the first
        non-finite or escaped particle), for a caller that decides the rebuild itself (the
        ranks of ``dem.distributed`` decide it together). ``rows``: move only the first
        ``rows`` particles and scan only them (the owned rows of a rank, whose ghosts are
        overwritten by their owners')."""
        p = self.particles
        c = self.contacts
        lists = self.neighbor_list
        start = _time.perf_counter()
        external = _NO_FORCE if self.external_force is None else self.external_force
        n = p.count if rows is None else int(rows)
        if external.shape[0] == p.count:
            external = external[:n]
        excess, bad = self._kick_drift_kernel(
            p.velocity[:n], p.angular_velocity[:n], c.force[:n], external, c.torque[:n],
            p.mass[:n], p.inertia[:n], self.gravity, dt_kick, p.position[:n], self.lower,
            self.upper, self.period, self.inv_period, self.dt, c.path_length[:n],
            self.position_rounding, lists.position_at_build[:n], self.escape_margin,
            lists.half_skin2[:n])
        self.timers["integration"] += _time.perf_counter() - start
        return excess, bad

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
            "max_overlap_fraction": float((self.max_overlap / (2.0 * p.radius)).max())
            if p.count else 0.0,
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
        state["chunk_bounds"] = self.chunk_bounds
        state["counters"] = np.array([self.step_count, self.rebuild_count], np.int64)
        state["time"] = np.array([self.time])
        state["clock"] = np.array([self.dt, self.time_origin[0], self.time_origin[1]])
        return state

    def load_state_dict(self, state):
        for name in self.particles.FIELDS:
            setattr(self.particles, name, np.ascontiguousarray(state[f"particles.{name}"]))
        for name in ("force", "torque", "max_overlap", "contact_count", "wall_history"):
            setattr(self.contacts, name, np.ascontiguousarray(state[name]))
        self.neighbor_list.load(state, self.particles.count)
        # the thread chunks the stored forces were summed in; a checkpoint of another thread
        # count, or one written before the bounds were stored, gets them anew
        bounds = state["chunk_bounds"] if "chunk_bounds" in state else None
        if bounds is not None and len(bounds) == self.chunks + 1 and \
                int(bounds[-1]) == self.particles.count:
            self.chunk_bounds = np.array(bounds, np.int64)
        else:
            self.chunk_bounds = balanced_chunk_bounds(self.neighbor_list.neighbor_count,
                                                      self.contacts.contact_count, self.chunks)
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
        self.invalidate_skipped_tests()

    def invalidate_skipped_tests(self):
        """Test every pair and wall at the next force evaluation (call after moving
        particles other than by :meth:`step`; ``soft_sphere``, skipped tests)."""
        self.contacts.test_every_wall(self.skip_contact_tests)
        self.neighbor_list.test_every_pair()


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
