"""The point-particle scheme: independent spheres driven by a sampled fluid (models.md 1-2).

The coupling scheme of the particles-in-fluid cases, between a particle set
(:class:`ParticleInFluid`) and a fluid engine seen only through its sampling face: density,
dynamic viscosity, the velocity at the particles, the material acceleration over a step and
the vorticity (``FreeParticleStepper``'s ``fluid``). The fluid of those cases is the
prescribed flow of ``grainflow.fluid.prescribed`` (no coupling back to the fluid). The
coupled CFD-DEM runs use the same laws (``coupling.particle_forces``, ``physics.history``,
``physics.lift``) through ``coupling.point_forces``, inside the DEM's explicit step.

Equation of motion of each particle (dissertation eq. 3.1; models.md section 1)::

    (m_p + c_m m_f) dv/dt = (m_p - m_f) g                 submerged weight
                          + beta(|U|) (u - v)              Schiller-Naumann drag
                          + (1 + c_m) m_f Du/Dt            added mass (fluid part) + fluid stress
                          + F_H                            history force (models.md 2)
                          + F_L                            lift (optional, ``lift``)

with m_f = rho_f pi d^3 / 6 the displaced fluid mass, U = u - v the slip, and
``beta = drag_force_coefficient(|U|, d, rho_f, mu_f)`` [kg/s] (F_drag = beta U). The
added-mass force F_am = c_m m_f (Du/Dt - dv/dt) is treated implicitly: its dv/dt part sits
in the effective mass on the left. The fluid stress (undisturbed-flow) force is m_f Du/Dt.
Lift (``lift``, off by default): ``"saffman-mei"`` (shear lift, Saffman 1965 with Mei's 1992
correction), ``"magnus"`` (Rubinow & Keller 1961, on the relative rotation
Omega = w_p - curl(u)/2) or ``"saffman-mei+magnus"``; the pointwise laws of
``grainflow.physics.lift``. Both vanish in the spatially uniform flows; the Saffman lift
needs vorticity, i.e. ``flow = "linear"``. The lift is explicit: evaluated with the slip,
vorticity and relative rotation at the start of the step (like the drag coefficient).

Particle spin w_p is integrated in every run (it enters only the Magnus lift): Stokes
rotational drag, torque T = pi mu d^3 (curl(u)/2 - w_p), I = m_p d^2 / 10, backward Euler
(a torque-free sphere relaxes to the local fluid rotation curl(u)/2).

Force sets (``forces``), as compared in the dissertation's chapter 3:

=====================  ======================================================
``"drag"``             submerged weight + drag (effective mass m_p)
``"drag+added-mass"``  + added mass and fluid stress (effective mass m_p + c_m m_f)
``"all"``              + history force with ``history_model`` (default "reduced")
=====================  ======================================================

Flows (``flow``): ``"quiescent"`` (u = 0), ``"uniform"`` (u = ``fluid_velocity``,
constant), ``"oscillating"`` (u(t) = ``fluid_velocity`` sin(omega t), omega =
``angular_frequency``; ``fluid_velocity`` is the amplitude vector, so its direction is the
axis), and ``"linear"``: the steady linear flow u(x) = ``fluid_velocity`` + A x with the
constant velocity gradient A_ij = du_i/dx_j (``velocity_gradient``), e.g. a simple shear
u = (G y, 0, 0). The first three are uniform in space, so Du/Dt = du/dt, known analytically;
in the linear flow the fluid velocity is taken at the particle position at the start of the
step, x^n (positions are integrated as x^{n+1} = x^n + dt v^{n+1}), its vorticity is the
constant curl(u) = (A_zy - A_yz, A_xz - A_zx, A_yx - A_xy), and Du/Dt = A u(x^n) (steady).

Time stepping (first order, semi-implicit; backward Euler for the linear terms)::

    (M/dt + beta^n + I^{n+1}) v^{n+1} = M v^n / dt + (m_p - m_f) g + beta^n u^{n+1}
                                        + (1 + c_m) m_f <Du/Dt>^{n+1}
                                        + E^{n+1} + I^{n+1} (u^{n+1} - U^n) + F_L^n

* M = m_p + c_m m_f (m_p without added mass); beta^n = beta(|U^n|) lagged one step, so drag
  is implicit in the velocity but the drag coefficient is explicit;
* the history force F_H^{n+1} = E + I (U^{n+1} - U^n) comes from the history model's
  ``split``: E (explicit) from the stored increments, I >= 0 the weight of the newest
  increment, which is taken implicitly; afterwards ``commit`` stores U^{n+1} - U^n;
* <Du/Dt>^{n+1} = (u(t^{n+1}) - u(t^n)) / dt, the exact mean of the analytic Du/Dt over the
  step. With it a neutrally buoyant particle that starts with the fluid velocity follows the
  fluid to round-off (all relative forces vanish discretely as well).

The scheme is first order in dt (checked in tests/verification/test_particles_in_fluid.py);
its fixed point is the exact terminal velocity beta(v_t) v_t = (m_p - m_f) g. A non-zero
initial slip U^0 enters the history as part of the first increment (U^1 - 0) when
``history_initial_slip`` is true (models.md 2.1: the initial jump contributes
K_B U(0) / sqrt(t)); otherwise the history starts from U^0.

Kernel-local names: m_p, m_f masses [kg], M effective mass [kg], U slip [m/s], beta drag
coefficient [kg/s], E [N], I [kg/s].
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Optional

import numpy as np

from grainflow.coupling.particle_forces import drag_coefficients, lift_forces
from grainflow.errors import (ConfigError, InstabilityError, check_choice, checked_positive,
                              checked_vector, is_number_like, value_error)
from grainflow.fluid.prescribed import PrescribedFlow
from grainflow.physics.drag import drag_force_coefficient
from grainflow.physics.history import FULL_HISTORY_MODELS, HISTORY_MODELS, make_history_model
from grainflow.physics.lift import LIFT_MODELS
from grainflow.registry import choices

FORCE_SETS = choices("force_set", {
    "drag": "drag (and weight, buoyancy) only",
    "drag+added-mass": "drag and added mass",
    "all": "drag, added mass, fluid stress and the history force"})
FORCE_TERMS = ("weight", "drag", "added_mass", "fluid_stress", "history", "lift")
# FULL_HISTORY_MODELS (physics.history): ``run`` sizes their ``capacity`` to the whole run
# unless ``history_options`` sets it

#: history model used by ``forces="all"`` when none is named
DEFAULT_HISTORY_MODEL = "reduced"

#: default time step: the finite-Re drag relaxation time tau_e / this
#: (``ParticleInFluid.default_time_step``); the settling tables use the same number
STEPS_PER_RELAXATION_TIME = 100


def sphere_volume(diameter):
    return math.pi / 6.0 * np.asarray(diameter, float) ** 3


def terminal_velocity(diameter, particle_density, fluid_density, dynamic_viscosity,
                      gravity=9.81):
    """Terminal settling speed [m/s]: root of beta(v) v = (m_p - m_f) |g|.

    beta from ``grainflow.physics.drag.drag_force_coefficient`` (Schiller-Naumann). Scalars
    only; the sign is dropped (a light particle rises at the returned speed).
    """
    from scipy.optimize import brentq

    weight = abs((particle_density - fluid_density) * float(sphere_volume(diameter)) * gravity)
    if weight == 0.0:
        return 0.0

    def residual(v):
        return float(drag_force_coefficient(v, diameter, fluid_density, dynamic_viscosity)) * v \
            - weight

    # Stokes speed bounds the root from above (beta >= 3 pi mu d)
    high = weight / (3.0 * math.pi * dynamic_viscosity * diameter)
    return brentq(residual, 0.0, high * (1.0 + 1e-9), xtol=1e-15, rtol=4 * np.finfo(float).eps,
                  maxiter=500)


@dataclass
class ParticleInFluid:
    """Independent spheres in a prescribed uniform flow; see the module docstring.

    Parameters (SI units)
    ---------------------
    diameter : float or (n,) array [m], > 0
    particle_density : float or (n,) array [kg/m^3], > 0
    fluid_density : float [kg/m^3], > 0
    dynamic_viscosity : float [Pa s], > 0
    gravity : 3-vector [m/s^2], default (0, 0, -9.81)
    forces : "drag" | "drag+added-mass" | "all"
    history_model : name from ``grainflow.physics.history.HISTORY_MODELS``; only with
        ``forces="all"`` (default there: "reduced")
    history_options : keyword options of ``make_history_model`` (e.g. variant, decay, capacity;
        the full models' capacity defaults to the number of steps of the run)
    history_initial_slip : bool, the initial slip enters the first history increment
    added_mass_coefficient : c_m [-], >= 0, default 0.5
    lift : "none" (default) | "saffman-mei" | "magnus" | "saffman-mei+magnus"
    flow : "quiescent" | "uniform" | "oscillating" | "linear"
    fluid_velocity : 3-vector [m/s]: the uniform velocity, the oscillation amplitude, or the
        linear flow's velocity at x = 0
    angular_frequency : omega [rad/s] of the oscillating flow, > 0 there
    velocity_gradient : (3, 3) or 9 numbers (row-major) [1/s], A_ij = du_i/dx_j of the
        linear flow; zero (default) unless flow = "linear"
    initial_velocity : 3-vector or (n, 3) [m/s], default 0
    initial_position : 3-vector or (n, 3) [m], default 0 (matters only in the linear flow)
    initial_angular_velocity : 3-vector or (n, 3) [rad/s], default 0
    n_particles : int or None (None: from the array lengths, else 1)
    record_every : int >= 1, keep every k-th step in the output (plus t = 0)
    """

    diameter: Any
    particle_density: Any
    fluid_density: float
    dynamic_viscosity: float
    gravity: Any = (0.0, 0.0, -9.81)
    forces: str = "drag"
    history_model: Optional[str] = None
    history_options: dict = field(default_factory=dict)
    history_initial_slip: bool = True
    added_mass_coefficient: float = 0.5
    lift: str = "none"
    flow: str = "quiescent"
    fluid_velocity: Any = (0.0, 0.0, 0.0)
    angular_frequency: float = 0.0
    initial_velocity: Any = (0.0, 0.0, 0.0)
    velocity_gradient: Any = ((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    initial_position: Any = (0.0, 0.0, 0.0)
    initial_angular_velocity: Any = (0.0, 0.0, 0.0)
    n_particles: Optional[int] = None
    record_every: int = 1

    def __post_init__(self):
        self.check()

    # ------------------------------------------------------------------ checks
    def check(self):
        """Validate every field; raises ConfigError naming key, value, unit and allowed."""
        d = checked_positive("diameter", self.diameter, "m")
        rho_p = checked_positive("particle_density", self.particle_density, "kg/m^3")
        self.fluid = PrescribedFlow(
            self.fluid_density, self.dynamic_viscosity, kind=self.flow,
            velocity=self.fluid_velocity, angular_frequency=self.angular_frequency,
            velocity_gradient=self.velocity_gradient)
        checked_positive("added_mass_coefficient", self.added_mass_coefficient, "-",
                         allow_zero=True)
        if np.ndim(self.added_mass_coefficient) != 0:
            raise value_error("added_mass_coefficient", self.added_mass_coefficient, "-",
                              "a scalar >= 0")
        check_choice("forces", self.forces, FORCE_SETS)
        check_choice("lift", self.lift, LIFT_MODELS)
        sizes = {np.size(d), np.size(rho_p)} - {1}
        if len(sizes) > 1:
            raise value_error("particle_density", self.particle_density, "kg/m^3",
                              f"a scalar or an array of the diameter's length {np.size(d)}")
        n = sizes.pop() if sizes else 1
        if self.n_particles is not None:
            if not isinstance(self.n_particles, (int, np.integer)) or self.n_particles < 1 \
                    or (n > 1 and self.n_particles != n):
                raise value_error("n_particles", self.n_particles, "-",
                                  f"an integer >= 1"
                                  f"{f' equal to the array length {n}' if n > 1 else ''}")
            n = int(self.n_particles)
        self._n = n
        checked_vector("gravity", self.gravity, "m/s^2")
        checked_vector("initial_velocity", self.initial_velocity, "m/s", n)
        checked_vector("initial_position", self.initial_position, "m", n)
        checked_vector("initial_angular_velocity", self.initial_angular_velocity, "rad/s", n)
        if not isinstance(self.record_every, (int, np.integer)) or self.record_every < 1:
            raise value_error("record_every", self.record_every, "-", "an integer >= 1")
        if self.history_model is not None:
            names = HISTORY_MODELS.names() if hasattr(HISTORY_MODELS, "names") \
                else list(HISTORY_MODELS)
            check_choice("history_model", self.history_model, tuple(names))
            if self.forces != "all" and self.history_model != "none":
                raise value_error("history_model", self.history_model, "",
                             "'none' unless forces='all' (the history force is part of the "
                             "'all' force set)")
        if not isinstance(self.history_options, dict):
            raise value_error("history_options", self.history_options, "",
                         "a dict of make_history_model keyword options")
        if self.history_options and self.forces != "all":
            raise value_error("history_options", self.history_options, "",
                         "empty unless forces='all'")

    # -------------------------------------------------------------- properties
    @property
    def size(self):
        """Number of particles."""
        return self._n

    def _arrays(self):
        n = self._n
        d = np.broadcast_to(np.asarray(self.diameter, float), (n,)).copy()
        rho_p = np.broadcast_to(np.asarray(self.particle_density, float), (n,)).copy()
        return d, rho_p

    @property
    def resolved_history_model(self):
        """Name of the history model in use ("none" unless forces = "all")."""
        if self.forces != "all":
            return "none"
        return self.history_model or DEFAULT_HISTORY_MODEL

    def response_time(self):
        """Stokes response time (m_p + c_m m_f)/(3 pi mu d) [s] per particle (c_m = 0 for
        ``forces="drag"``)."""
        d, rho_p = self._arrays()
        vol = sphere_volume(d)
        cm = 0.0 if self.forces == "drag" else float(self.added_mass_coefficient)
        return (rho_p + cm * self.fluid_density) * vol / (3 * math.pi * self.dynamic_viscosity * d)

    def slip_scale(self):
        """Slip speed [m/s] per particle that sets the default step, shape (n,).

        ``U* = max(v_t, |u(0, x_0) - v_0|, |u_0|)``: v_t the Schiller-Naumann terminal speed
        under ``gravity`` (:func:`terminal_velocity`, 0 for a neutrally buoyant sphere), the
        initial slip, and (``flow = "oscillating"`` only) the fluid velocity amplitude, which
        bounds the slip of a particle that lags the flow. beta grows with |U|, so the
        relaxation time at U* is the shortest of the run's expected ones.
        """
        d, rho_p = self._arrays()
        g = float(np.linalg.norm(np.asarray(self.gravity, float)))
        pairs = {}
        vt = np.empty(self._n)
        for i in range(self._n):
            key = (float(d[i]), float(rho_p[i]))
            if key not in pairs:
                pairs[key] = terminal_velocity(key[0], key[1], float(self.fluid_density),
                                               float(self.dynamic_viscosity), g) if g else 0.0
            vt[i] = pairs[key]
        x0 = np.broadcast_to(np.asarray(self.initial_position, float), (self._n, 3))
        v0 = np.broadcast_to(np.asarray(self.initial_velocity, float), (self._n, 3))
        u0 = self.fluid.velocity_at(0.0, x0)
        slip0 = np.linalg.norm(np.broadcast_to(u0, (self._n, 3)) - v0, axis=1)
        amplitude = float(np.linalg.norm(np.asarray(self.fluid_velocity, float))) \
            if self.flow == "oscillating" else 0.0
        return np.maximum(np.maximum(vt, slip0), amplitude)

    def drag_relaxation_time(self, slip_speed=None):
        """Finite-Re drag relaxation time ``tau_e = (m_p + c_m m_f) / beta(|U|)`` [s], (n,).

        beta = ``grainflow.physics.drag.drag_force_coefficient`` (Schiller-Naumann, [kg/s]) at
        ``slip_speed`` [m/s] (scalar or (n,); default :meth:`slip_scale`), c_m = 0 for
        ``forces="drag"``. At |U| = 0 it is the Stokes :meth:`response_time`; at the terminal
        speed it is the particle time scale of the settling tables (dissertation 3.5.1: dt <
        0.01 of it). Reference: Clift, Grace & Weber (1978), ch. 5 (Schiller-Naumann drag).
        """
        d, rho_p = self._arrays()
        vol = sphere_volume(d)
        cm = 0.0 if self.forces == "drag" else float(self.added_mass_coefficient)
        speed = self.slip_scale() if slip_speed is None else \
            np.broadcast_to(np.asarray(slip_speed, float), (self._n,))
        beta = drag_coefficients(np.ascontiguousarray(speed, dtype=float), d,
                                 float(self.fluid_density), float(self.dynamic_viscosity))
        return (rho_p + cm * self.fluid_density) * vol / beta

    def default_time_step(self, steps_per_relaxation_time=STEPS_PER_RELAXATION_TIME):
        """Default step [s]: ``min_i tau_e,i / steps_per_relaxation_time`` (tau_e of
        :meth:`drag_relaxation_time` at :meth:`slip_scale`; default 100 steps per tau_e).

        The Stokes time m_e/(3 pi mu d) exceeds tau_e by the drag correction 1 + 0.15 Re^0.687
        (6.3 at Re = 179, 7.6 at Re = 246); tau_e keeps the number of steps per response time
        fixed whatever the Reynolds number.
        """
        if not (isinstance(steps_per_relaxation_time, (int, float, np.integer, np.floating))
                and math.isfinite(steps_per_relaxation_time)
                and steps_per_relaxation_time > 0):
            raise value_error("steps_per_relaxation_time", steps_per_relaxation_time, "-",
                         "a finite number > 0")
        return float(np.min(self.drag_relaxation_time())) / float(steps_per_relaxation_time)

    # --------------------------------------------------------------------- run
    def stepper(self, dt, steps):
        """A :class:`FreeParticleStepper` of these particles: the scheme of :meth:`run` one
        step at a time, with step ``dt`` [s]; ``steps`` (the steps the run is meant to take)
        sizes the buffers of the full history models (``capacity``)."""
        self.check()
        return FreeParticleStepper(self, dt, steps)

    def run(self, end_time, dt=None):
        """Integrate from t = 0 to ``end_time`` with step ``dt`` (both in s).

        ``dt=None``: :meth:`default_time_step` (the finite-Re drag relaxation time / 100),
        capped at ``end_time``.

        Returns a dict of arrays: ``t`` (r,), ``velocity``, ``slip`` (r, n, 3) [m/s],
        ``fluid_velocity`` (r, 3) (in the linear flow: at particle 0),
        ``fluid_velocity_at_particles`` (r, n, 3), ``position`` (r, n, 3) [m],
        ``angular_velocity`` (r, n, 3) [rad/s], ``reynolds`` (r, n), ``force_<term>``
        (r, n, 3) [N] for term in weight, drag, added_mass, fluid_stress, history, lift (zero
        when switched off), plus the scalars ``dt``, ``steps`` and the strings ``forces``,
        ``history_model``, ``lift``.
        r = steps // record_every + 1 (t = 0 is always kept, and the last step).
        """
        self.check()
        if dt is None and is_number_like(end_time) and not np.ndim(end_time):
            dt = min(self.default_time_step(), float(end_time))
        for key, value in (("end_time", end_time), ("dt", dt)):
            if not is_number_like(value) or np.ndim(value) or not math.isfinite(float(value)) \
                    or float(value) <= 0:
                raise value_error(key, value, "s", "> 0 (finite)")
        end_time, dt = float(end_time), float(dt)
        if dt > end_time:
            raise value_error("dt", dt, "s", f"<= end_time = {end_time!r} s")
        steps = int(round(end_time / dt))
        if abs(steps * dt - end_time) > 1e-9 * end_time:
            steps = int(math.ceil(end_time / dt - 1e-9))

        stepper = FreeParticleStepper(self, dt, steps)
        n = self._n
        every = int(self.record_every)
        rec_idx = list(range(0, steps + 1, every))
        if rec_idx[-1] != steps:
            rec_idx.append(steps)
        r = len(rec_idx)
        out = {"t": np.empty(r), "velocity": np.empty((r, n, 3)), "slip": np.empty((r, n, 3)),
               "fluid_velocity": np.empty((r, 3)), "reynolds": np.empty((r, n)),
               "fluid_velocity_at_particles": np.empty((r, n, 3)),
               "position": np.empty((r, n, 3)), "angular_velocity": np.empty((r, n, 3))}
        for term in FORCE_TERMS:
            out["force_" + term] = np.zeros((r, n, 3))
        _store(out, 0, stepper.record())
        k = 1
        for step in range(1, steps + 1):
            stepper.step()
            if k < r and rec_idx[k] == step:
                _store(out, k, stepper.record())
                k += 1
        out.update({"dt": dt, "steps": steps, "forces": self.forces,
                    "history_model": stepper.history_name, "lift": self.lift})
        return out


def _store(out, k, record):
    """Row ``k`` of the arrays of :meth:`ParticleInFluid.run` from a
    :meth:`FreeParticleStepper.record`."""
    for key, value in record.items():
        out[key][k] = value


class NonFiniteVelocity(InstabilityError, FloatingPointError):
    """A particle velocity is no longer finite (the time step is too large for the forces)."""


class FreeParticleStepper:
    """The scheme of :meth:`ParticleInFluid.run` (module docstring) one step at a time.

    ``step()`` advances the particles by ``dt``; ``record()`` gives the present state and
    the forces of the last step (at t = 0 those of the instantaneous equation of motion,
    without history); ``state_dict()`` / ``load_state_dict()`` hold everything the next
    step needs, so a run continued from them takes the same steps to the bit.

    Parameters
    ----------
    particles : ParticleInFluid
        The particles, force set and initial state (checked).
    dt : float
        Time step [s], > 0.
    steps : int
        Steps the run is meant to take: the full history models (``FULL_HISTORY_MODELS``)
        store ``steps + 1`` increments unless ``history_options`` sets ``capacity``.
    fluid : fluid face, optional
        What the scheme samples of the fluid (default ``particles.fluid``, the
        ``fluid.prescribed.PrescribedFlow`` of the particles' flow keys): ``density``
        [kg/m^3], ``dynamic_viscosity`` [Pa s], ``uniform_in_space``, ``vorticity`` (3,)
        [1/s], ``velocity_at(t, positions)``, ``acceleration_at(t, velocity)`` and
        ``step_acceleration(start_velocity, end_velocity, inverse_dt)`` (module docstring of
        ``fluid.prescribed``).

    Attributes
    ----------
    step_count : int
        Steps taken.
    time : float
        ``step_count * dt`` [s].
    history_name : str
        The history model in use ("none" unless forces = "all").
    """

    #: the state arrays besides the history model's (``state_dict``)
    STATE_KEYS = ("velocity", "position", "angular_velocity", "fluid_velocity", "slip",
                  "slip_history", "previous_velocity", "beta", "fluid_acceleration",
                  "force_history", "force_lift")

    def __init__(self, particles, dt, steps, fluid=None):
        p = particles
        self.particles = p
        fluid = self.fluid = p.fluid if fluid is None else fluid
        self.dt = float(dt)
        self.step_count = 0
        n = self.n = p._n
        d, rho_p = p._arrays()
        self.d = d
        rho_f, mu = self.rho_f, self.mu = float(fluid.density), float(fluid.dynamic_viscosity)
        vol = sphere_volume(d)
        m_p, m_f = rho_p * vol, rho_f * vol
        self.m_f = m_f
        g = np.asarray(p.gravity, float)
        self.added = p.forces in ("drag+added-mass", "all")
        cm = self.cm = float(p.added_mass_coefficient) if self.added else 0.0
        self.mass = m_p + cm * m_f
        self.weight = ((m_p - m_f)[:, None]) * g[None, :]
        self.d_arg = float(d[0]) if np.all(d == d[0]) else d

        name = self.history_name = p.resolved_history_model
        self.history = None
        self.history_state = None
        if name != "none":
            options = dict(p.history_options)
            if name in FULL_HISTORY_MODELS and "capacity" not in options:
                options["capacity"] = steps + 1     # every increment of the run fits
            try:
                self.history = make_history_model(name, **options)
            except (TypeError, KeyError, ValueError) as exc:
                raise ConfigError(f"history_options = {p.history_options!r}: not accepted "
                                  f"by history model {name!r} ({exc})") from exc
            self.history_state = self.history.init_state(n, self.dt)

        self.v = np.broadcast_to(np.asarray(p.initial_velocity, float), (n, 3)).copy()
        self.x = np.broadcast_to(np.asarray(p.initial_position, float), (n, 3)).copy()
        self.w_p = np.broadcast_to(np.asarray(p.initial_angular_velocity, float),
                                   (n, 3)).copy()
        self.uniform = fluid.uniform_in_space
        self.vort = fluid.vorticity
        self.saffman = p.lift in ("saffman-mei", "saffman-mei+magnus")
        self.magnus = p.lift in ("magnus", "saffman-mei+magnus")
        # Stokes rotational drag pi mu d^3 and moment of inertia m_p d^2 / 10 (spin, implicit)
        self.c_rot = math.pi * mu * d**3
        self.inertia = m_p * d**2 / 10.0
        self.zeros = np.zeros((n, 3))

        self.u = self._fluid_at(0.0, self.x)
        self.slip = _rows(self.u) - self.v
        self.slip_hist = np.zeros((n, 3)) if p.history_initial_slip else self.slip.copy()
        # the forces of the last step (record); at t = 0 those of the instantaneous equation
        self.v_prev = self.v.copy()
        self.beta = drag_coefficients(_speed_of(self.slip), d, rho_f, mu)
        self.a_f = fluid.acceleration_at(0.0, _rows(self.u))
        self.f_hist = np.zeros((n, 3))
        self.f_lift = self._lift_of(self.slip, self.w_p)

    @property
    def time(self):
        """Simulated time [s]: ``step_count * dt``."""
        return self.step_count * self.dt

    def _fluid_at(self, t, pos):
        """u at the particles (n, 3) (or (3,) when uniform in space)."""
        return self.fluid.velocity_at(t) if self.uniform else self.fluid.velocity_at(t, pos)

    def _lift_of(self, slip_now, spin):
        if not (self.saffman or self.magnus):
            return self.zeros
        return lift_forces(slip_now, self.vort, spin - 0.5 * self.vort[None, :], self.d,
                           self.rho_f, self.mu, self.saffman, self.magnus)

    def step(self):
        """Advance every particle by ``dt``; raises NonFiniteVelocity (an InstabilityError)
        when a velocity is no longer finite."""
        dt, d, rho_f, mu = self.dt, self.d, self.rho_f, self.mu
        n, mass, weight, history = self.n, self.mass, self.weight, self.history
        v, x, u, slip = self.v, self.x, self.u, self.slip
        inv_dt = 1.0 / dt
        step = self.step_count + 1
        t1 = step * dt
        u1 = self._fluid_at(t1, x)               # varying in space: at x^n
        a_f = self.fluid.step_acceleration(u, u1, inv_dt)
        beta = drag_coefficients(_speed_of(slip), d, rho_f, mu)
        f_lift = self._lift_of(slip, self.w_p)   # explicit: slip and spin at t^n
        rhs = (mass * inv_dt)[:, None] * v + weight + beta[:, None] * _rows(u1)
        diag = mass * inv_dt + beta
        if self.added:
            rhs += ((1 + self.cm) * self.m_f)[:, None] * _rows(a_f)
        if self.saffman or self.magnus:
            rhs += f_lift
        if history is not None:
            explicit, implicit = history.split(self.history_state, self.d_arg, rho_f, mu, dt)
            implicit = np.broadcast_to(np.asarray(implicit, float), (n,))
            rhs += explicit + implicit[:, None] * (_rows(u1) - self.slip_hist)
            diag = diag + implicit
        v_new = rhs / diag[:, None]
        slip_new = _rows(u1) - v_new
        self.x = x + dt * v_new
        self.w_p = ((self.inertia * inv_dt)[:, None] * self.w_p
                    + self.c_rot[:, None] * 0.5 * self.vort[None, :]) \
            / (self.inertia * inv_dt + self.c_rot)[:, None]
        if history is not None:
            increment = slip_new - self.slip_hist
            f_hist = explicit + implicit[:, None] * increment
            history.commit(self.history_state, increment, _speed_of(slip_new), self.d_arg,
                           rho_f, mu, dt)
            self.slip_hist = slip_new
        else:
            f_hist = self.zeros
        self.v_prev, self.beta, self.a_f, self.f_hist, self.f_lift = v, beta, a_f, f_hist, f_lift
        self.v, self.u, self.slip = v_new, u1, slip_new
        self.step_count = step
        if not np.all(np.isfinite(v_new)):
            raise NonFiniteVelocity(f"particle velocity not finite at t = {t1:g} s "
                                    f"(step {step}, dt = {dt:g} s)", reason="non-finite")

    def record(self):
        """The present state and the forces of the last step, as arrays per particle: ``t``
        [s], ``velocity``, ``slip`` (n, 3) [m/s], ``fluid_velocity`` (3,) (in the linear
        flow: at particle 0, taken at the positions before the step),
        ``fluid_velocity_at_particles`` (n, 3), ``position`` [m], ``angular_velocity``
        [rad/s], ``reynolds`` (n,), ``force_<term>`` (n, 3) [N] (``FORCE_TERMS``)."""
        v, u, slip, m_f, cm = self.v, self.u, self.slip, self.m_f, self.cm
        a_f = _rows(self.a_f)
        if self.step_count == 0:      # the instantaneous equation of motion (no history yet)
            drag = self.beta[:, None] * slip
            stress = (m_f[:, None] * a_f) if self.added else np.zeros((self.n, 3))
            accel = (self.weight + drag + ((1 + cm) * m_f)[:, None] * a_f * self.added
                     + self.f_lift) / self.mass[:, None]
            f_am = (cm * m_f)[:, None] * (a_f - accel)
        else:
            accel = (v - self.v_prev) * (1.0 / self.dt)
            drag = self.beta[:, None] * slip
            if self.added:
                stress = m_f[:, None] * a_f
                f_am = (cm * m_f)[:, None] * (a_f - accel)
            else:
                stress = f_am = self.zeros
        return {"t": self.time, "velocity": v, "fluid_velocity": u if u.ndim == 1 else u[0],
                "fluid_velocity_at_particles": u, "position": self.x,
                "angular_velocity": self.w_p, "slip": slip,
                "reynolds": self.rho_f * np.sqrt(np.einsum("ij,ij->i", slip, slip)) * self.d
                / self.mu,
                "force_weight": self.weight, "force_drag": drag, "force_added_mass": f_am,
                "force_fluid_stress": stress, "force_history": self.f_hist,
                "force_lift": self.f_lift}

    # ------------------------------------------------------------------ checkpoint
    def _arrays_by_key(self):
        return {"velocity": self.v, "position": self.x, "angular_velocity": self.w_p,
                "fluid_velocity": self.u, "slip": self.slip, "slip_history": self.slip_hist,
                "previous_velocity": self.v_prev, "beta": self.beta,
                "fluid_acceleration": self.a_f, "force_history": self.f_hist,
                "force_lift": self.f_lift}

    def state_dict(self, prefix=""):
        """The state as ``{prefix + name: array}``: the arrays of ``STATE_KEYS``, the step
        count (``step``), the time step (``dt`` [s]) and the history model's state
        (``history.<key>``)."""
        state = {prefix + k: np.array(a, copy=True) for k, a in self._arrays_by_key().items()}
        state[prefix + "step"] = np.array([self.step_count], dtype=np.int64)
        state[prefix + "dt"] = np.array([self.dt])
        if self.history_state is not None:
            state.update({f"{prefix}history.{k}": np.array(a, copy=True)
                          for k, a in self.history_state.items()})
        return state

    def load_state_dict(self, state, prefix=""):
        """Continue from a :meth:`state_dict` of the same particles and step; ValueError
        (KeyError for a missing array) when it does not fit."""
        saved_dt = float(np.asarray(state[prefix + "dt"])[0])
        if saved_dt != self.dt:
            raise ValueError(f"time step {self.dt!r} s differs from the checkpoint's "
                             f"{saved_dt!r} s (the history state holds one step; a "
                             f"particles-in-fluid restart keeps time.dt)")
        arrays = {}
        for key, current in self._arrays_by_key().items():
            arrays[key] = _fitting(state[prefix + key], current, prefix + key)
        if self.history_state is not None:
            self.history_state = load_history_state(self.history, self.history_state, state,
                                                    prefix + "history.")
        elif any(k.startswith(prefix + "history.") for k in state):
            raise ValueError("the checkpoint holds a history force state, the case has none")
        self.v, self.x, self.w_p = arrays["velocity"], arrays["position"], \
            arrays["angular_velocity"]
        self.u, self.slip, self.slip_hist = arrays["fluid_velocity"], arrays["slip"], \
            arrays["slip_history"]
        self.v_prev, self.beta, self.a_f = arrays["previous_velocity"], arrays["beta"], \
            arrays["fluid_acceleration"]
        self.f_hist, self.f_lift = arrays["force_history"], arrays["force_lift"]
        self.step_count = int(np.asarray(state[prefix + "step"])[0])


def _fitting(saved, current, key):
    """``saved`` as an array of ``current``'s shape and dtype; ValueError when it differs."""
    saved = np.asarray(saved)
    current = np.asarray(current)
    if saved.shape != current.shape or saved.dtype != current.dtype:
        raise ValueError(f"{key}: the checkpoint holds {saved.dtype}{list(saved.shape)}, the "
                         f"case needs {current.dtype}{list(current.shape)}")
    return saved.copy()


def load_history_state(model, fresh, state, prefix):
    """The history state of ``model`` from the checkpoint arrays ``state[prefix + key]``,
    checked against ``fresh`` (``model.init_state`` of the case).

    The stored-increment buffer of a full model (``increments``) may differ in capacity: a
    restart whose run is longer than the checkpoint's sizes its buffer to the longer run. A
    smaller saved buffer that has never wrapped (every count below its capacity) is padded
    with zeros (the same as the larger buffer from the start); otherwise the saved buffer is
    kept as it is, which is what the run would have gone on with.
    """
    out = {}
    for key, current in fresh.items():
        saved = np.asarray(state[prefix + key])
        if key == "increments" and saved.ndim == 3 and saved.shape[0] == current.shape[0] \
                and saved.shape[2] == 3 and saved.dtype == current.dtype:
            count = np.asarray(state[prefix + "count"])
            if saved.shape[1] < current.shape[1] and np.all(count < saved.shape[1]):
                grown = np.zeros_like(current)
                grown[:, :saved.shape[1]] = saved
                saved = grown
            out[key] = saved.copy()
            continue
        if key == "dt":
            if float(saved[0]) != float(current[0]):
                raise ValueError(f"{prefix}dt: the checkpoint's history state has dt = "
                                 f"{float(saved[0])!r} s, the case {float(current[0])!r} s")
        out[key] = _fitting(saved, current, prefix + key)
    extra = sorted(k[len(prefix):] for k in state if k.startswith(prefix)
                   and k[len(prefix):] not in fresh)
    if extra:
        raise ValueError(f"the checkpoint's history state has {', '.join(extra)}, which the "
                         f"case's history model {model.name!r} does not")
    return out


def _rows(a):
    """(3,) -> (1, 3); (n, 3) as it is."""
    return a if a.ndim == 2 else a[None, :]


def _speed_of(s):
    return np.sqrt(np.einsum("ij,ij->i", s, s))
