"""Added mass, fluid stress, lift and history forces in coupled CFD-DEM runs (models.md 1-2;
``docs/cfd-dem.md``, "Point forces in coupled runs").

The coupled loop (``coupling.coupled``) gives each particle the drag and the buoyancy (model B)
or the pressure-gradient force (model A), ``F_base``. With this module switched on, every DEM
sub-step adds (``PointForces.forces``)::

    F_extra = F_am + F_fs + F_L + F_H
    F_am = c_m m_f (Du/Dt - a)                    added mass (``added_mass``)
    F_fs = m_f Du/Dt                              fluid stress (``fluid_stress``, model B only)
    F_L  = Saffman-Mei and / or Magnus            lift (``lift``), explicit, physics.lift
    F_H  = E + I (U^{n+1} - U_h)                  history (``history_model``), physics.history

with m_f = rho_f V_p, U = u - v the slip the drag sees, and the fluid acceleration at the
particle interpolated from the cell field

    Du/Dt = (u^{n+1} - u^n) / dt_f + (u_s . grad) u_s,

u_s the sub-step's fluid velocity (u^n + frac (u^{n+1} - u^n)), ``grad`` the cell-centre
gradient of ``numerics.operators.gradient`` on a halo filled with the fluid's boundary
conditions; the vorticity for the lift is curl(u_s) from the same gradient.

Implicit added mass and history in an explicit DEM. The DEM integrates ``m dv/dt = F_ext +
m g + F_contact`` and the contact force of the coming step is unknown when ``F_ext`` is
set. The particle's acceleration over the step is therefore predicted from the
single-particle equation with the added mass and the newest history increment on the left
side (as in ``coupling.point_particles``),

    (m_p + c_m m_f + I dt) a = F_base + m_p g + F_c' + F_fs + F_L + c_m m_f Du/Dt
                               + E + I (U^n - U_h),

with ``F_c' = m_p (v^n - v^{n-1}) / dt - F_ext^{n-1} - m_p g`` the contact force of the
previous step (measured from the DEM's own velocity change), and F_am, F_H are evaluated with
this ``a`` (U^{n+1} = U^n - a dt). Then ``F_base + F_extra + m_p g + F_c' = m_p a``: a
particle without contacts moves exactly as with the implicit effective mass m_p + c_m m_f
(stable for any rho_p/rho_f); only the contact force reaches the added mass one step late
(``F_contact - F_c'`` is felt with m_p instead of m_p + c_m m_f for one step).

History bookkeeping: one ``split``/``commit`` per DEM step at the constant step ``dem.dt``;
each call first commits the increment of the step just taken with the measured slip
``U^n - U_h`` (so the stored increments telescope to the true slip change), then splits for
the coming step. The first increment is the initial slip (``history_initial_slip`` of the
driver). Per-particle state (history sums, v^{n-1}, F_ext^{n-1}, U_h, the exchange sums) is
kept in the DEM's current particle order and re-ordered by the permanent ``particles.ident``
whenever the DEM sorts, inserts or removes particles (``_sync``), so ``sort_every`` may stay
on. On MPI ranks (``dem.distributed.DistributedDEM``) the state, the history model's stored
increments included, lives in the DEM's ``carried`` rows, which follow the particles through
the migrations (``_load_carried`` / ``_store_carried``).

Representative particles (``parcel_factor`` l): lift and history are l^3 times those of one
original particle of diameter d / l (like the drag); added mass and fluid stress scale with
the parcel volume.

Reaction on the fluid: ``-F_extra``, deposited with the particle force (explicit exchange)
or, for the implicit exchange, the mean F_extra of the previous fluid step's sub-steps
(``exchange_force``) in the explicit source, like the buoyancy.

Not carried: no fluid torque on the particles (the spin w_p of the Magnus lift is the DEM's,
from contacts only); the history and the lagged state are not in checkpoints (a restarted run
starts the history afresh).
"""

from __future__ import annotations

import numpy as np

from grainflow.coupling.particle_forces import lift_forces
from grainflow.dem.distributed import DistributedDEM
from grainflow.numerics.fields import Field
from grainflow.numerics.operators import gradient
from grainflow.physics.added_mass import ADDED_MASS_COEFFICIENT
from grainflow.physics.history import FULL_HISTORY_MODELS, HISTORY_MODELS, make_history_model
from grainflow.physics.lift import LIFT_MODELS


def check_point_force_options(added_mass, fluid_stress, lift, history_model, history_capacity,
                              pressure_model="B", added_mass_coefficient=ADDED_MASS_COEFFICIENT):
    """Raise ValueError (key, value, allowed) for bad point-force options."""
    if lift not in LIFT_MODELS:
        raise ValueError(f"coupling.lift = {lift!r}: allowed {LIFT_MODELS}")
    if history_model not in HISTORY_MODELS:
        raise ValueError(f"coupling.history_model = {history_model!r}: allowed "
                         f"{HISTORY_MODELS}")
    if int(history_capacity) < 1:
        raise ValueError(f"coupling.history_capacity = {history_capacity!r}: must be an "
                         f"integer >= 1 (stored increments = DEM steps)")
    if not added_mass_coefficient >= 0.0:
        raise ValueError(f"coupling.added_mass_coefficient = {added_mass_coefficient!r} [-]: "
                         f"allowed >= 0")
    if fluid_stress and pressure_model == "A":
        raise ValueError("coupling.fluid_stress = True: needs pressure_model 'B' (model A's "
                         "-V_p grad p already is the pressure part of the fluid stress)")


def any_point_force(added_mass, fluid_stress, lift, history_model):
    return bool(added_mass) or bool(fluid_stress) or lift != "none" or history_model != "none"


class PointForces:
    """Per-particle extra forces of the coupled loop (module docstring)."""

    def __init__(self, added_mass=False, fluid_stress=False, lift="none", history_model="none",
                 history_capacity=10000, added_mass_coefficient=ADDED_MASS_COEFFICIENT,
                 pressure_model="B"):
        check_point_force_options(added_mass, fluid_stress, lift, history_model,
                                  history_capacity, pressure_model, added_mass_coefficient)
        self.added_mass = bool(added_mass)
        self.fluid_stress = bool(fluid_stress)
        self.lift = lift
        self.saffman = lift in ("saffman-mei", "saffman-mei+magnus")
        self.magnus = lift in ("magnus", "saffman-mei+magnus")
        self.history_model = history_model
        self.cm = float(added_mass_coefficient) if self.added_mass else 0.0
        self.history = None
        if history_model != "none":
            options = {"capacity": int(history_capacity)} \
                if history_model in FULL_HISTORY_MODELS else {}
            self.history = make_history_model(history_model, **options)
        self.needs_acceleration = self.added_mass or self.fluid_stress
        self.needs_gradient = self.needs_acceleration or lift != "none"
        self.state = None          # history state (current particle order)
        self._ident = None
        self._flow_steps = None
        self._dudt = None
        self._count = 0            # sub-steps summed in _extra_sum since the new fluid level
        self._calls = 0
        #: last sub-step's terms [N] (N, 3), in the particle order of that call (diagnostics)
        self.last = {}

    # ------------------------------------------------------------------ state by ident
    _ARRAYS = ("_v_prev", "_f_prev", "_slip_hist", "_extra_sum", "_started")
    #: the key of the state in a decomposed DEM's ``carried`` rows: v^{n-1}, F_ext^{n-1},
    #: U_h, the exchange sums (3 columns each) and the started flag (1)
    CARRIED = "coupling.point_forces"

    def _bind(self, dem, dt):
        """Bring the per-particle state into the DEM's current owned rows: by ident
        (``_sync``) on one process, from the ``carried`` rows on ranks."""
        if isinstance(dem, DistributedDEM):
            self._load_carried(dem)
        else:
            self._sync(dem.particles, dt)

    def _load_carried(self, dem):
        """The state of the owned particles from ``dem.carried`` (fresh at the first
        sub-step; every rank stores it at every sub-step, so the rows exist on all ranks
        before the first migration)."""
        rows = dem.carried.get(self.CARRIED)
        n = dem.particles.count
        self._ident = dem.particles.ident.copy()
        if rows is None:  # the first sub-step
            self._fresh(n)
            if self.history is not None:
                self.state = self.history.init_state(n, float(dem.dt))
            return
        self._v_prev = np.ascontiguousarray(rows[:, 0:3])
        self._f_prev = np.ascontiguousarray(rows[:, 3:6])
        self._slip_hist = np.ascontiguousarray(rows[:, 6:9])
        self._extra_sum = np.ascontiguousarray(rows[:, 9:12])
        self._started = rows[:, 12] != 0.0
        if self.history is not None:
            for key in self.history.per_particle_keys:
                self.state[key] = dem.carried[f"{self.CARRIED}.{key}"]
            self.state["n_particles"][0] = n

    def _store_carried(self, dem):
        """Put the state into ``dem.carried`` (on ranks; the history arrays as they are)."""
        if isinstance(dem, DistributedDEM):
            dem.carried[self.CARRIED] = np.concatenate(
                [self._v_prev, self._f_prev, self._slip_hist, self._extra_sum,
                 self._started[:, None].astype(np.float64)], axis=1)
            if self.history is not None:
                for key in self.history.per_particle_keys:
                    dem.carried[f"{self.CARRIED}.{key}"] = self.state[key]

    def _fresh(self, n):
        self._v_prev = np.zeros((n, 3))
        self._f_prev = np.zeros((n, 3))
        self._slip_hist = np.zeros((n, 3))
        self._extra_sum = np.zeros((n, 3))
        self._started = np.zeros(n, dtype=bool)

    def _sync(self, p, dt):
        """Bring the per-particle state into the DEM's current order (by ``ident``)."""
        ident = p.ident
        if self._ident is None:
            self._fresh(p.count)
            if self.history is not None:
                self.state = self.history.init_state(p.count, dt)
            self._ident = ident.copy()
            return
        if ident.shape == self._ident.shape and np.array_equal(ident, self._ident):
            return
        old = self._ident
        sorter = np.argsort(old, kind="stable")
        pos = np.clip(np.searchsorted(old, ident, sorter=sorter), 0, max(old.size - 1, 0))
        rows = sorter[pos] if old.size else np.zeros(ident.size, dtype=np.int64)
        found = old[rows] == ident if old.size else np.zeros(ident.size, dtype=bool)
        for name in self._ARRAYS:
            a = getattr(self, name)[rows]
            a[~found] = 0
            setattr(self, name, np.ascontiguousarray(a))
        if self.history is not None:
            for key in self.history.per_particle_keys:
                self.state[key] = np.ascontiguousarray(self.state[key][rows])
            self.state["n_particles"][0] = ident.size
            self.history.reset(self.state, ~found)
        self._ident = ident.copy()

    # ------------------------------------------------------------------ fluid fields
    def _fluid_terms(self, model, u_field):
        """Du/Dt [m/s^2] and curl(u) [1/s] at the particles, each (N, 3)."""
        flow, p = model.flow, model.dem.particles
        field = Field(flow.grid, 3, 1, "sub-step velocity")
        field.set_interior(u_field)
        flow.fill_halo(field)  # on ranks also the neighbours' cells
        g = gradient(field, flow.periodic)  # g[i, j] = du_i / dx_j
        vort = np.stack([g[2, 1] - g[1, 2], g[0, 2] - g[2, 0], g[1, 0] - g[0, 1]])
        if self.needs_acceleration:
            acc = self._dudt + np.einsum("ij...,j...->i...", g, u_field)
            both = model.mapper.interpolate(np.concatenate([acc, vort]), p.position)
            return both[:, :3], both[:, 3:]
        return None, model.mapper.interpolate(vort, p.position)

    # ------------------------------------------------------------------ forces
    def forces(self, model, u_field, slip, base_force):
        """``F_extra`` [N] (N, 3) for the sub-step with cell velocity ``u_field`` (3, nx, ny,
        nz), the slip the drag sees ``slip`` (N, 3) and the base fluid force (drag + buoyancy /
        pressure gradient) ``base_force`` (N, 3)."""
        flow, dem = model.flow, model.dem
        p = dem.particles
        dt = float(dem.dt)
        self._bind(dem, dt)
        n = p.count
        if flow.steps != self._flow_steps:  # first sub-step after a new fluid level
            self._flow_steps = flow.steps
            self._count = 0
            self._extra_sum[...] = 0.0
            if self.needs_acceleration:
                # the first sub-step sees u^n + f (u^{n+1} - u^n), f = 1/(2 substeps), so
                # (u^{n+1} - u^n)/dt_f = (u^{n+1} - u_field) / ((1 - f) dt_f)
                f = 0.5 / model.cycle_substeps
                self._dudt = (flow.velocity.interior - u_field) / ((1.0 - f) * model.cycle_dt) \
                    if flow.steps > 0 else np.zeros_like(u_field)
        lam = model.parcel_factor
        volume = (4.0 / 3.0) * np.pi * p.radius ** 3
        m_f = model.rho * volume
        m_p = p.mass
        m_a = self.cm * m_f
        extra = np.zeros((n, 3))
        acc = vort = None
        if self.needs_gradient:
            acc, vort = self._fluid_terms(model, u_field)
        d = 2.0 * p.radius / lam  # original particles of the parcels
        if self.lift != "none":
            f_lift = lift_forces(slip, vort, p.angular_velocity - 0.5 * vort, d, model.rho,
                                 model.mu, self.saffman, self.magnus) * lam ** 3
            extra += f_lift
            self.last["lift"] = f_lift
        if self.fluid_stress:
            f_fs = m_f[:, None] * acc
            extra += f_fs
            self.last["fluid_stress"] = f_fs
        implicit_parts = self.added_mass or self.history is not None
        if implicit_parts:
            weight = m_p[:, None] * dem.gravity[None, :]
            contact = np.where(self._started[:, None],
                               m_p[:, None] * (p.velocity - self._v_prev) / dt - self._f_prev
                               - weight, 0.0)
            rhs = base_force + weight + contact + extra
            inertia = m_p + m_a
            if self.added_mass:
                rhs += m_a[:, None] * acc
            speed = np.sqrt(np.einsum("ij,ij->i", slip, slip))
            if self.history is not None:
                if self._calls > 0:  # the increment of the step just taken (measured)
                    self.history.commit(self.state, slip - self._slip_hist, speed, d, model.rho,
                                        model.mu, dt)
                    self._slip_hist = slip.copy()
                e, i = self.history.split(self.state, d, model.rho, model.mu, dt)
                e = e * lam ** 3
                i = np.broadcast_to(np.asarray(i, float), (n,)) * lam ** 3
                rhs += e + i[:, None] * (slip - self._slip_hist)
                inertia = inertia + i * dt
            a = rhs / inertia[:, None]
            if self.added_mass:
                f_am = m_a[:, None] * (acc - a)
                extra += f_am
                self.last["added_mass"] = f_am
            if self.history is not None:
                f_h = e + i[:, None] * (slip - dt * a - self._slip_hist)
                extra += f_h
                self.last["history"] = f_h
            self._v_prev = p.velocity.copy()
            self._f_prev = base_force + extra
            self._started[:] = True
        self._extra_sum += extra
        self._count += 1
        self._calls += 1
        self._store_carried(dem)
        return extra

    def exchange_force(self, dem):
        """Mean ``F_extra`` [N] (N, 3) of the last fluid step's sub-steps, in the DEM's
        current particle order (zero before the first step): the fluid gets ``-`` this."""
        if self._ident is None or self._count == 0:
            return np.zeros((dem.particles.count, 3))
        self._bind(dem, float(dem.dt))
        return self._extra_sum / self._count
