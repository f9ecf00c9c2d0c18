"""One fused pass for the fluid force on every particle of a coupled step (numerics layer).

Per particle p at position x_p with velocity v_p and radius r_p, in one loop (models.md 3.1,
3.3, 3.5; the module docstring of ``coupling.coupled``):

1. trilinear interpolation (``coupling.interpolation.bracket``) of the sampled fields:
   the fluid velocity u (components 0-2), the fluid fraction eps (component 3) and, for
   model A, the kinematic pressure gradient G (components 4-6);
   ``eps_p = clip(eps(x_p), eps_min, 1)``;
2. the velocity the drag sees, ``u_d = a u + b v_p`` with (a, b) of the coupling mode
   (``DRAG_VELOCITY_MODES``): (1, 0); (1/eps_p, 0) interstitial; (1/eps_p, -(1-eps_p)/eps_p)
   flux;
3. ``c_p = beta_p(eps_p, |u_d - v_p|, d, rho_f, mu_f) (pi/6) d^3 l^3 [/ eps_p for model B]``
   with d = 2 r_p / l (representative particles of factor l, models.md 3.7) and beta_p of the
   dense drag law (``physics.dense_drag.pointwise_by_number``);
4. ``F_p = c_p (u_d - v_p) + F_other`` with ``F_other = -rho_f V_p g`` (model B, buoyancy) or
   ``-rho_f V_p G(x_p)`` (model A, G with its hydrostatic part), ``V_p = 4/3 pi r_p^3``.

It replaces a chain of NumPy array operations (interpolation, slip, coefficient, buoyancy:
about 22 ms per sub-step for the 92,948 SSCP-I beads, measured) by one Numba loop; the
composable NumPy forms (``coupling.Interpolator`` and ``physics.dense_drag``) remain the
reference it is tested against (``tests/unit/test_fluid_force_kernel.py``).

Frozen-coefficient sub-steps (``coupling.substep_drag = "frozen"``; ``FluidForceKernel``'s
``frozen_start``, ``frozen_end`` and ``substep``): the pass above runs once per fluid step at
the particles' positions x^n and velocities v^n of the step's start with u^n, and u^{n+1}
(model A: G^{n+1}) is interpolated at the same points (no drag law); each sub-step applies

    F_p(t) = c_p (a_p u_p(t) + (b_p - 1) v_p(t)) + F_other,p,
    u_p(t) = u^n(x^n_p) + f (u^{n+1}(x^n_p) - u^n(x^n_p)),  f = (s + 1/2) / N_sub,

with c_p, eps_p (so a_p, b_p) of the pass (the coefficient the fluid's implicit sink
uses) and F_other at the step's end (model A: G^{n+1}). Only the particle velocity changes
inside the fluid step; the interpolation point is x^n instead of the sub-step's position
(an O(|v| dt_f / dx) change; SSCP-I: 0.2 mm of a 5.75 mm cell) and the drag law is not
re-evaluated for the changing slip (Re^0.687 and the Ergun inertial term).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from grainflow.coupling.interpolation import bracket
from grainflow.numerics.compile import parallel_and_serial, runs_parallel
from grainflow.physics.dense_drag import pointwise_by_number

#: index of each coupling mode's drag-velocity weights (step 2 above)
DRAG_VELOCITY_MODES = {"full": 0, "partial": 0, "one-way": 0,
                       "revised-partial-interstitial": 1, "revised-partial-flux": 2}


@njit(cache=True, inline="always")
def _mode_weights(eps, drag_mode):
    """(a, b) of the drag velocity ``u_d = a u + b v`` for ``DRAG_VELOCITY_MODES`` (step 2)."""
    if drag_mode == 1:
        return 1.0 / eps, 0.0
    if drag_mode == 2:
        return 1.0 / eps, -(1.0 - eps) / eps
    return 1.0, 0.0



@njit(cache=True, inline="always")
def _trilinear(values, q, i, i1, j, j1, k, k1, tx, ty, tz):
    """Trilinear value of component ``q`` between the bracketing samples (weights 1-t, t)."""
    sx, sy, sz = 1.0 - tx, 1.0 - ty, 1.0 - tz
    return (sz * (sy * (sx * values[q, i, j, k] + tx * values[q, i1, j, k])
                  + ty * (sx * values[q, i, j1, k] + tx * values[q, i1, j1, k]))
            + tz * (sy * (sx * values[q, i, j, k1] + tx * values[q, i1, j, k1])
                    + ty * (sx * values[q, i, j1, k1] + tx * values[q, i1, j1, k1])))


@njit(cache=True, inline="always")
def _other_force(values, model_b, gravity, rho, r, i, i1, j, j1, k, k1, tx, ty, tz):
    """``F_other`` [N] of step 4: ``-rho_f V_p g`` (model B) or ``-rho_f V_p G(x_p)`` with G
    the trilinear value of components 4-6 of ``values`` (model A; zero when ``values`` has
    no gradient), ``V_p = 4/3 pi r^3``."""
    weight = -rho * (4.0 / 3.0) * math.pi * r ** 3
    if model_b:
        return weight * gravity[0], weight * gravity[1], weight * gravity[2]
    if values.shape[0] >= 7:
        return (weight * _trilinear(values, 4, i, i1, j, j1, k, k1, tx, ty, tz),
                weight * _trilinear(values, 5, i, i1, j, j1, k, k1, tx, ty, tz),
                weight * _trilinear(values, 6, i, i1, j, j1, k, k1, tx, ty, tz))
    return 0.0, 0.0, 0.0


def _fluid_forces(positions, velocity, radius, values, cx, cy, cz, tx_, ty_, tz_, modes,
                  lower, upper, law, rho, mu, parcel, model_b, min_eps, drag_mode, gravity,
                  force, drag, slip_out, coefficient, fluid_velocity, fluid_fraction):
    """Fill ``force``, ``drag``, ``slip_out``, ``fluid_velocity`` (N, 3) [N, N, m/s, m/s],
    ``coefficient`` (N,) [kg/s] and ``fluid_fraction`` (N,) [-] (module docstring; the
    fluid velocity is the interpolated u, before the mode weights; the fraction is the
    clipped eps_p); ``values`` (4 or 7, ...) sampled on ``cx x cy x cz``."""
    shape = math.pi / 6.0 * parcel ** 3
    for p in prange(positions.shape[0]):
        i, i1, tx = bracket(positions[p, 0], cx, tx_, modes[0], lower[0], upper[0])
        j, j1, ty = bracket(positions[p, 1], cy, ty_, modes[1], lower[1], upper[1])
        k, k1, tz = bracket(positions[p, 2], cz, tz_, modes[2], lower[2], upper[2])
        eps = _trilinear(values, 3, i, i1, j, j1, k, k1, tx, ty, tz)
        eps = min(max(eps, min_eps), 1.0)
        a, b = _mode_weights(eps, drag_mode)
        u0 = _trilinear(values, 0, i, i1, j, j1, k, k1, tx, ty, tz)
        u1 = _trilinear(values, 1, i, i1, j, j1, k, k1, tx, ty, tz)
        u2 = _trilinear(values, 2, i, i1, j, j1, k, k1, tx, ty, tz)
        fluid_velocity[p, 0], fluid_velocity[p, 1], fluid_velocity[p, 2] = u0, u1, u2
        fluid_fraction[p] = eps
        s0 = a * u0 + (b - 1.0) * velocity[p, 0]
        s1 = a * u1 + (b - 1.0) * velocity[p, 1]
        s2 = a * u2 + (b - 1.0) * velocity[p, 2]
        d = 2.0 * radius[p] / parcel
        c = pointwise_by_number(law, eps, math.sqrt(s0 * s0 + s1 * s1 + s2 * s2), d, rho,
                                mu) * shape * d * d * d
        if model_b:
            c /= eps
        coefficient[p] = c
        slip_out[p, 0], slip_out[p, 1], slip_out[p, 2] = s0, s1, s2
        drag[p, 0], drag[p, 1], drag[p, 2] = c * s0, c * s1, c * s2
        f0, f1, f2 = _other_force(values, model_b, gravity, rho, radius[p], i, i1, j, j1, k,
                                  k1, tx, ty, tz)
        force[p, 0] = c * s0 + f0
        force[p, 1] = c * s1 + f1
        force[p, 2] = c * s2 + f2


_fluid_forces_parallel, _fluid_forces_serial = parallel_and_serial(_fluid_forces, cache=True)

#: columns of the frozen per-particle state (:meth:`FluidForceKernel.frozen_state`)
FROZEN_COLUMNS = 11


def _frozen_forces(velocity, state, fraction, drag_mode, force, drag, slip_out, with_drag):
    """Sub-step force of the frozen-coefficient scheme (module docstring): ``state`` rows
    ``[c_p, eps_p, u_start (3), u_end (3), F_other (3)]``; fills ``force`` and, with
    ``with_drag``, ``drag`` and ``slip_out`` (N, 3) [N, N, m/s] for the particle
    ``velocity`` [m/s] at the time fraction ``fraction`` of the fluid step."""
    for p in prange(velocity.shape[0]):
        c = state[p, 0]
        a, b = _mode_weights(state[p, 1], drag_mode)
        for d in range(3):
            u = state[p, 2 + d] + fraction * (state[p, 5 + d] - state[p, 2 + d])
            slip = a * u + (b - 1.0) * velocity[p, d]
            if with_drag:
                slip_out[p, d] = slip
                drag[p, d] = c * slip
            force[p, d] = c * slip + state[p, 8 + d]


_frozen_parallel, _frozen_serial = parallel_and_serial(_frozen_forces, cache=True)


def _frozen_end_state(positions, radius, values, cx, cy, cz, tx_, ty_, tz_, modes, lower,
                      upper, rho, model_b, gravity, state):
    """Fill ``u_end`` (columns 5-7) and ``F_other`` (8-10) of the frozen ``state`` from the
    samples of (u^{n+1}, eps[, G^{n+1}]) at ``positions`` (step 4 of the module docstring
    without the drag law: ``F_other = -rho_f V_p g`` (model B) or ``-rho_f V_p G(x_p)``)."""
    for p in prange(positions.shape[0]):
        i, i1, tx = bracket(positions[p, 0], cx, tx_, modes[0], lower[0], upper[0])
        j, j1, ty = bracket(positions[p, 1], cy, ty_, modes[1], lower[1], upper[1])
        k, k1, tz = bracket(positions[p, 2], cz, tz_, modes[2], lower[2], upper[2])
        for d in range(3):
            state[p, 5 + d] = _trilinear(values, d, i, i1, j, j1, k, k1, tx, ty, tz)
        state[p, 8], state[p, 9], state[p, 10] = _other_force(
            values, model_b, gravity, rho, radius[p], i, i1, j, j1, k, k1, tx, ty, tz)


_end_state_parallel, _end_state_serial = parallel_and_serial(_frozen_end_state, cache=True)


def _exchange_values(coefficient, fluid_fraction, velocity, force, drag, fluid_velocity,
                     drag_mode, full, corrected, out):
    """Per-particle columns of the implicit exchange (``CoupledModel._implicit_exchange``):
    ``[c a, c (1 - b) v - F_other (3)]`` and, with ``corrected``, ``c a u_p (3)``, with
    ``(a, b)`` of the coupling mode at the particle's ``fluid_fraction`` and
    ``F_other = force - drag`` for full coupling (zero for the partial modes)."""
    for p in prange(velocity.shape[0]):
        c = coefficient[p]
        a, b = _mode_weights(fluid_fraction[p], drag_mode)
        sink = c * a
        out[p, 0] = sink
        for d in range(3):
            other = force[p, d] - drag[p, d] if full else 0.0
            out[p, 1 + d] = c * (1.0 - b) * velocity[p, d] - other
            if corrected:
                out[p, 4 + d] = sink * fluid_velocity[p, d]


_exchange_parallel, _exchange_serial = parallel_and_serial(_exchange_values, cache=True)


def _frozen_start_state(coefficient, fluid_fraction, fluid_velocity, state):
    """Columns 0-4 of the frozen state: ``c_p, eps_p, u_start (3)``."""
    for p in prange(coefficient.shape[0]):
        state[p, 0] = coefficient[p]
        state[p, 1] = fluid_fraction[p]
        for d in range(3):
            state[p, 2 + d] = fluid_velocity[p, d]


_start_state_parallel, _start_state_serial = parallel_and_serial(_frozen_start_state,
                                                                 cache=True)


class FluidForceKernel:
    """Preallocated outputs and the call of the fused kernel for one particle set.

    Parameters
    ----------
    mapper : coupling mapper
        Its ``interpolation_samples(fields)`` gives the sampled values, coordinates, bin
        tables and axis modes (single grid: the fluid grid; dual grid: the particle grid).
    law : int
        ``physics.dense_drag.law_number`` of the drag law.
    rho, mu : float
        Fluid density [kg/m^3] and dynamic viscosity [Pa s].
    parcel : float
        Representative-particle factor l [-].
    pressure_model : "A" or "B"
    min_fluid_fraction : float
        eps_min [-].
    mode : str
        Coupling mode (``DRAG_VELOCITY_MODES``).
    gravity : array (3,)
        [m/s^2].

    After :meth:`__call__`, ``force``, ``drag``, ``slip``, ``fluid_velocity`` (N, 3),
    ``coefficient`` and ``fluid_fraction`` (N,) hold the results (overwritten by the next
    call; :meth:`substep` overwrites ``force``, ``drag`` and ``slip``).
    """

    def __init__(self, mapper, law, rho, mu, parcel, pressure_model, min_fluid_fraction, mode,
                 gravity):
        self.mapper = mapper
        self.args = (int(law), float(rho), float(mu), float(parcel), pressure_model == "B",
                     float(min_fluid_fraction), DRAG_VELOCITY_MODES[mode],
                     np.ascontiguousarray(gravity, dtype=np.float64))
        self.drag_mode = DRAG_VELOCITY_MODES[mode]
        self.force = self.drag = self.slip = self.coefficient = None
        self.fluid_velocity = self.fluid_fraction = None

    def _outputs(self, n):
        if self.force is None or self.force.shape[0] != n:
            self.force, self.drag, self.slip, self.fluid_velocity = (
                np.empty((n, 3)) for _ in range(4))
            self.coefficient, self.fluid_fraction = np.empty(n), np.empty(n)

    @staticmethod
    def _parallel(n):
        return runs_parallel("fluid-force", n)

    def samples(self, fields):
        """The interpolation samples of ``fields`` = (u (3), eps (1)[, G (3)]) stacked, shape
        (4 or 7, nx, ny, nz) on the fluid grid: ``(values, coordinates, bin tables, axis
        modes, lower, upper)`` of the mapper (a copy of the values: the dual grid's
        restriction, the periodic padding). Linear in ``fields``, so the samples of a time
        interpolation ``a + f (b - a)`` are ``S(a) + f (S(b) - S(a))`` (:meth:`blend`)."""
        values, coords, tables, modes, lower, upper = self.mapper.interpolation_samples(fields)
        return np.array(values), coords, tables, modes, lower, upper

    @staticmethod
    def blend(old, new, fraction, out=None):
        """Samples of ``old + fraction (new - old)`` from two :meth:`samples` results (values
        written into ``out`` when given)."""
        values = np.subtract(new[0], old[0], out=out)
        values *= fraction
        values += old[0]
        return (values,) + tuple(old[1:])

    def evaluate(self, positions, velocity, radius, samples):
        """Evaluate at the particles for prepared ``samples``; returns ``force`` (N, 3) [N]."""
        positions = np.ascontiguousarray(positions, dtype=np.float64)
        n = positions.shape[0]
        self._outputs(n)
        values, coords, tables, modes, lower, upper = samples
        kernel = _fluid_forces_parallel if self._parallel(n) else _fluid_forces_serial
        kernel(positions, np.ascontiguousarray(velocity, dtype=np.float64),
               np.ascontiguousarray(radius, dtype=np.float64), values, *coords, *tables,
               modes, lower, upper, *self.args, self.force, self.drag, self.slip,
               self.coefficient, self.fluid_velocity, self.fluid_fraction)
        return self.force

    def __call__(self, positions, velocity, radius, fields):
        """Evaluate for ``fields`` = (u (3), eps (1)[, G (3)]) stacked, shape (4 or 7, nx, ny,
        nz) on the fluid grid; returns ``force`` (N, 3) [N]."""
        samples = self.mapper.interpolation_samples(fields)
        return self.evaluate(positions, velocity, radius, samples)

    def frozen_start(self):
        """Per-particle state of the frozen-coefficient sub-steps (module docstring), shape
        (N, ``FROZEN_COLUMNS``) = ``[c_p, eps_p, u_start (3), u_end (3), F_other (3)]``, with
        the first five columns from the outputs of the last call (the pass with u^n at the
        step's start); :meth:`frozen_end` fills the rest."""
        n = self.coefficient.shape[0]
        state = np.empty((n, FROZEN_COLUMNS))
        kernel = _start_state_parallel if self._parallel(n) else _start_state_serial
        kernel(self.coefficient, self.fluid_fraction, self.fluid_velocity, state)
        return state

    def exchange_values(self, velocity, full, corrected):
        """Per-particle columns of the implicit exchange from the outputs of the last call
        (``_exchange_values``): shape (N, 7 if ``corrected`` else 4)."""
        velocity = np.ascontiguousarray(velocity, dtype=np.float64)
        n = velocity.shape[0]
        out = np.empty((n, 7 if corrected else 4))
        kernel = _exchange_parallel if self._parallel(n) else _exchange_serial
        kernel(self.coefficient, self.fluid_fraction, velocity, self.force, self.drag,
               self.fluid_velocity, self.drag_mode, bool(full), bool(corrected), out)
        return out

    def frozen_end(self, state, positions, radius, end_fields):
        """Fill ``u_end`` and ``F_other`` of ``state`` from ``end_fields`` (u^{n+1}, eps[,
        G^{n+1}]) interpolated at the step's start ``positions`` (no drag law: the frozen
        sub-steps keep the coefficient of the start); returns ``state``. The kernel's
        outputs are not touched."""
        positions = np.ascontiguousarray(positions, dtype=np.float64)
        values, coords, tables, modes, lower, upper = self.mapper.interpolation_samples(
            end_fields)
        _, rho, _, _, model_b, _, _, gravity = self.args
        kernel = _end_state_parallel if self._parallel(positions.shape[0]) \
            else _end_state_serial
        kernel(positions, np.ascontiguousarray(radius, dtype=np.float64), values, *coords,
               *tables, modes, lower, upper, rho, model_b, gravity, state)
        return state

    def substep(self, velocity, state, fraction, with_drag=True):
        """Fluid force [N] (N, 3) of the frozen-coefficient scheme at the time ``fraction``
        of the fluid step for the particle ``velocity`` [m/s]; with ``with_drag``, ``drag``
        and ``slip`` are filled alongside (else they keep the step's start, as
        ``coefficient``, ``fluid_velocity`` and ``fluid_fraction`` do: the implicit
        exchange needs only the force, and writing them cost a third of the pass)."""
        velocity = np.ascontiguousarray(velocity, dtype=np.float64)
        n = velocity.shape[0]
        self._outputs(n)
        kernel = _frozen_parallel if self._parallel(n) else _frozen_serial
        kernel(velocity, state, float(fraction), self.drag_mode, self.force, self.drag,
               self.slip, bool(with_drag))
        return self.force
