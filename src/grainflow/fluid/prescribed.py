"""A prescribed fluid: the flow is given in closed form, not solved (models.md 1).

Two faces of one flow: :class:`PrescribedFlow` samples it at points (the fluid of the
particles-in-fluid cases), :class:`PrescribedGridFlow` holds it on a structured grid with the
flow solver's face (the fluid of a one-way coupled CFD-DEM run whose flow is given).

:class:`PrescribedFlow` is the fluid engine of the particles-in-fluid cases. It has the face
that a point-particle scheme samples (``coupling.point_particles``): the fluid's density and
dynamic viscosity, its velocity at the particles, the material acceleration Du/Dt over a step
and the vorticity. Flows (``kind``, registry ``prescribed_flow``)::

    quiescent     u = 0
    uniform       u = U0                                 (constant)
    oscillating   u(t) = U0 sin(omega t)                 (U0 the amplitude vector)
    linear        u(x) = U0 + A x,  A_ij = du_i/dx_j     (steady; e.g. simple shear u = G y e_x)

The first three are uniform in space, so Du/Dt = du/dt; the linear flow is steady, so Du/Dt =
(u . grad) u = A u(x). Its vorticity is the constant curl(u) = (A_zy - A_yz, A_xz - A_zx,
A_yx - A_xy); the others have none.

Units: velocity [m/s], angular_frequency [rad/s], velocity_gradient [1/s], density [kg/m^3],
dynamic_viscosity [Pa s].
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from grainflow.errors import check_choice, checked_positive, checked_vector, is_number_like
from grainflow.errors import value_error
from grainflow.fluid.solver import FlowSolver, built_on_block
from grainflow.registry import choices

FLOWS = choices("prescribed_flow", {
    "quiescent": "fluid at rest",
    "uniform": "uniform stream",
    "oscillating": "uniform stream oscillating in time",
    "linear": "linear shear flow"})


@dataclass
class PrescribedFlow:
    """A fluid whose velocity is given in closed form (module docstring); checked on
    construction (ConfigError naming key, value, unit and what is allowed).

    Parameters
    ----------
    density : float
        rho_f [kg/m^3], > 0.
    dynamic_viscosity : float
        mu_f [Pa s], > 0.
    kind : str
        One of ``FLOWS``.
    velocity : 3-vector
        U0 [m/s]: the uniform velocity, the oscillation amplitude, or the linear flow's
        velocity at x = 0 (case key ``fluid.velocity``).
    angular_frequency : float
        omega [rad/s] of the oscillating flow, > 0 there, >= 0 otherwise.
    velocity_gradient : (3, 3) or 9 numbers (row-major)
        A_ij = du_i/dx_j [1/s] of the linear flow; zero unless ``kind = "linear"``.
    """

    density: Any
    dynamic_viscosity: Any
    kind: str = "quiescent"
    velocity: Any = (0.0, 0.0, 0.0)
    angular_frequency: Any = 0.0
    velocity_gradient: Any = ((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))

    def __post_init__(self):
        self.check()

    def check(self):
        """Validate every field (the case keys ``fluid_density``, ``dynamic_viscosity``,
        ``flow``, ``fluid_velocity``, ``velocity_gradient``, ``angular_frequency``)."""
        for key, value, unit in (("fluid_density", self.density, "kg/m^3"),
                                 ("dynamic_viscosity", self.dynamic_viscosity, "Pa s")):
            if np.ndim(checked_positive(key, value, unit)) != 0:
                raise value_error(key, value, unit, "a scalar > 0 (one fluid for all "
                                                    "particles)")
        check_choice("flow", self.kind, FLOWS)
        checked_vector("fluid_velocity", self.velocity, "m/s")
        grad = np.asarray(self.velocity_gradient, float) \
            if is_number_like(self.velocity_gradient) else None
        if grad is None or grad.size != 9 or grad.ndim not in (1, 2) or \
                (grad.ndim == 2 and grad.shape != (3, 3)) or not np.all(np.isfinite(grad)):
            raise value_error("velocity_gradient", self.velocity_gradient, "1/s",
                              "a finite (3, 3) array or 9 numbers (row-major du_i/dx_j)")
        if self.kind != "linear" and np.any(grad != 0):
            raise value_error("velocity_gradient", self.velocity_gradient, "1/s",
                              "zero unless flow='linear'")
        omega = self.angular_frequency
        if not is_number_like(omega) or np.ndim(omega) or not math.isfinite(float(omega)) \
                or float(omega) < 0 or (self.kind == "oscillating" and float(omega) <= 0):
            raise value_error("angular_frequency", omega, "rad/s",
                              "> 0 (finite) for flow='oscillating', >= 0 otherwise")

    @property
    def uniform_in_space(self):
        """True unless the flow is linear: ``velocity_at`` then gives one (3,) vector."""
        return self.kind != "linear"

    @property
    def gradient(self):
        """The velocity gradient A_ij = du_i/dx_j [1/s], shape (3, 3)."""
        return np.asarray(self.velocity_gradient, float).reshape(3, 3)

    @property
    def vorticity(self):
        """curl(u) [1/s], shape (3,): constant (zero except in the linear flow)."""
        a = self.gradient
        return np.array([a[2, 1] - a[1, 2], a[0, 2] - a[2, 0], a[1, 0] - a[0, 1]])

    def velocity_at(self, t, positions=None):
        """u [m/s] at time ``t`` [s]: shape (3,) when uniform in space; in the linear flow
        u(x) at ``positions`` (n, 3) -> (n, 3) (U0 without them)."""
        u0 = np.asarray(self.velocity, float)
        if self.kind == "quiescent":
            return np.zeros(3)
        if self.kind == "uniform":
            return u0.copy()
        if self.kind == "linear":
            if positions is None:
                return u0.copy()
            return u0[None, :] + np.asarray(positions, float) @ self.gradient.T
        return u0 * math.sin(float(self.angular_frequency) * t)

    def acceleration_at(self, t, velocity=None):
        """Du/Dt [m/s^2] at time ``t`` [s]: the analytic du/dt, (3,), when uniform in space;
        in the linear flow A u for the fluid ``velocity`` (n, 3) at the particles."""
        if self.kind == "linear":
            return np.asarray(velocity, float) @ self.gradient.T
        if self.kind != "oscillating":
            return np.zeros(3)
        omega = float(self.angular_frequency)
        return np.asarray(self.velocity, float) * omega * math.cos(omega * t)

    def step_acceleration(self, start_velocity, end_velocity, inverse_dt):
        """<Du/Dt> [m/s^2] over a step of 1 / ``inverse_dt`` [s] from the fluid velocity at
        its start to that at its end (the particles' positions at the start of the step).

        Uniform in space: (u(t + dt) - u(t)) / dt, the exact mean of the analytic du/dt
        over the step, so a neutrally buoyant particle moving with the fluid keeps its
        velocity to round-off. Linear (steady): A u(x) with the end velocity.
        """
        if self.kind == "linear":
            return end_velocity @ self.gradient.T
        return (end_velocity - start_velocity) * inverse_dt


class PrescribedGridFlow(FlowSolver):
    """A :class:`PrescribedFlow` on a structured grid, with the flow solver's face: the fluid
    of a coupled CFD-DEM run whose fluid is given instead of solved.

    ``step(dt)`` solves nothing: it advances the time and sets the cell velocity (halo cells
    included, at their geometric ghost centres) to ``flow.velocity_at(t, centres)``, and the
    face velocity to the interpolated cell values. The pressure stays zero (the total
    pressure gradient is the hydrostatic g); ``cfl`` is 0 (nothing is advected, so no step
    is split for the fluid's sake). A coupled model samples it like a solved field: the
    trilinear interpolation of ``coupling.interpolation`` reproduces every one of the four
    flows exactly at any particle position (they are linear in x), and the sub-steps blend
    the step's two levels linearly in time. The fluid feels no particles, so only
    ``coupling.mode = "one-way"`` takes it (``cases.coupled_builder``).

    Parameters
    ----------
    flow : PrescribedFlow
        The flow, its density and dynamic viscosity.
    grid : numerics.grids.StructuredGrid
        Where the coupled model samples it.
    boundary_conditions : numerics.boundaries.BoundaryConditions, optional
        Only their periodic axes matter (the interpolation wraps positions there).
    gravity : 3 floats
        g [m/s^2] (the hydrostatic pressure gradient of ``total_pressure_gradient``).
    pressure_model : "A" or "B"
        The coupled model's (model A samples ``total_pressure_gradient``).
    block : parallel.blocks.GridBlock, optional
        This rank's block of ``grid`` (``on_ranks``): the flow is sampled at the block's
        cells and their ghost cells, which are the whole grid's across a block face, so every
        rank holds the serial values of its cells, with no exchange.
    """

    def __init__(self, flow, grid, boundary_conditions=None, gravity=(0.0, 0.0, 0.0),
                 pressure_model="B", block=None):
        super().__init__(grid, kinematic_viscosity=float(flow.dynamic_viscosity)
                         / float(flow.density), density=float(flow.density),
                         boundary_conditions=boundary_conditions, gravity=gravity,
                         pressure_model=pressure_model, block=block)
        self.prescribed = flow
        #: cell centres with one ghost layer per side, (n+2, 3) rows of the halo'd field
        centres = np.meshgrid(*(self.grid.extended_centers(a, 1, self.periodic[a])
                                for a in range(3)), indexing="ij")
        self._points = np.stack([c.reshape(-1) for c in centres], axis=1)
        self._sample()

    def _sample(self):
        """Cell and face velocity of the prescribed flow at ``self.time``."""
        u = self.prescribed.velocity_at(self.time, self._points)
        shape = self.velocity.data.shape
        if np.ndim(u) == 1:
            self.velocity.data[...] = u[:, None, None, None]
        else:
            self.velocity.data[...] = u.T.reshape(shape)
        self.face_velocity = self.projection.face_velocity(self.velocity)

    @classmethod
    def on_ranks(cls, flow, grid, comm=None, dims=None, prefer_whole=(), **options):
        """This rank's block of the prescribed flow (``FlowSolver.block_of`` with
        ``options``, the constructor's keywords, for the blocks)."""
        return built_on_block(lambda block: cls(flow, grid, block=block, **options),
                              FlowSolver.block_of(grid, comm, dims, prefer_whole, **options))

    def set_velocity(self, values, project=True):
        """The velocity is the prescribed flow's: a ValueError (nothing may set it)."""
        raise ValueError("a prescribed fluid's velocity is given by fluid.prescribed; it "
                         "cannot be set")

    def step(self, dt):
        """Advance the time by ``dt`` [s] and sample the flow there."""
        dt = float(dt)
        if not (dt > 0.0 and np.isfinite(dt)):
            raise ValueError(f"dt = {dt!r} s: must be a positive finite number")
        self.time += dt
        self.steps += 1
        self._dt_previous = dt
        self._sample()
        return self

    def cfl(self, dt):
        """0: a prescribed flow has no advective stability bound."""
        return 0.0

    def load_state(self, state):
        """Restore the time and counters of a ``state()`` and sample the flow there."""
        super().load_state(state)
        self._sample()
