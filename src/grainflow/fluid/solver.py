"""Incompressible fractional-step flow solver on the collocated grid (first piece).

Equations (eps = 1; the VANS form of models.md 3.2 comes later)::

    du/dt + div(u u) = -grad p / rho + nu lap u + (beta + s) / rho,   div u = 0

with ``beta`` a constant body force per unit volume [N/m^3] (mean pressure gradient
``-dP/dx`` of a Patankar-decomposed periodic channel) and ``s`` a momentum source field
[N/m^3] (for particle coupling).

Time integration: Heun's method (explicit two-stage second-order Runge-Kutta, SSP-RK2) with
an incremental-pressure projection after each stage (p kinematic pressure, G_c cell gradient)::

    u(1)    = P[ u^n + dt (R(u^n, U^n) - G_c p^n) ],           p(1) = p^n + phi(1)
    u^{n+1} = P[ (u^n + u(1) + dt (R(u(1), U(1)) - G_c p(1))) / 2 ],  p^{n+1} = p(1) + phi(2)/2

(the second projection is solved with dt/2). Only the pressure *increment* phi goes through
the approximate collocated projection, so the non-solenoidal residue it leaves in the cell
velocity is O(dt^2 dx^2) rather than O(dt dx^2) (a pressure-free projection measured first
order in time on a fixed grid).

``R`` = -conv + nu lap u + (beta + s)/rho, all explicit. Advection is the central,
conservative flux form ``conv_i = (1/V) sum_f F_f u_f`` with ``F_f = U_f a_f`` the
*projected, divergence-free* face fluxes of the stage and ``u_f`` the linear interpolation of
the cell velocity. Viscous term: flux-form Laplacian (``operators.laplacian``, the same
compact two-point face gradient as the pressure operator). P is ``projection.Projection``
(face fluxes divergence-free to solver tolerance; cell velocity corrected with the cell
gradient). Explicit stability: advective CFL ``dt sum_a |u_a| / dx_a`` below about 1 and
viscous ``nu dt sum_a 2 / dx_a^2`` below about 1 (``dx_a`` the smallest width; on a
stretched wall-normal axis the first cell at the wall sets the limit).

VANS (models.md 3.2, Gidaspow model B by default), eps a *time-constant* cell field in (0, 1]
(``eps`` not None selects this path; eps = None is the incompressible solver above, unchanged).
Momentum is advanced in the conservative form for the superficial velocity ``m = eps u``
(kinematic, divided by the constant rho)::

    dm/dt + div(eps u u) = -k grad p + nu lap u + (beta + s) / rho,   div(eps u) = 0

with ``k = 1`` (model B: the pressure gradient acts on the fluid without an eps factor) or
``k = eps`` (``pressure_model="A"``). The convective flux is ``F_f u_f`` with ``F_f =
eps_f U_f a_f`` the projected superficial face flux (divergence-free to solver tolerance) and
``u_f`` the linearly interpolated interstitial velocity; the cell state stays the interstitial
velocity ``u = m / eps``. The same Heun stages are applied to m, and the projection
(``projection.Projection``, VANS section) corrects ``eps u`` by ``-dt k grad phi``.
Simplifications (not verified, stated): the viscous term is ``nu lap u``, the div(tau) of
3.2 as written there (no eps in front of tau), with the ``grad u^T`` part omitted (it vanishes
only where div u = 0, i.e. for eps uniform); body
force and source act per unit mixture volume without an eps factor (the beta_x e_x and -f_p
terms of 3.2; an ``eps rho g`` gravity term is not included), and d eps/dt = 0 (a
time-varying eps is not implemented: eps is fixed at construction).

Walls: a non-periodic axis has a wall on both faces, set by ``boundary_conditions`` (velocity,
``boundaries.BoundaryConditions``): ``Dirichlet(value)`` is a no-slip wall moving with
``value`` (tangential components only, e.g. ``(U, 0, 0)``; the normal one must be 0) and
``FreeSlip()`` a free-slip wall. The velocity halo is filled with ``boundaries.fill_halo``
(Dirichlet ghost ``2 u_wall - u_m``, so the linear face interpolation and the compact face
gradient used by the flux-form advection and the stretched-grid Laplacian see the wall value
and the wall shear); the pressure and phi use the homogeneous Neumann ghost, matching the
zero-flux Poisson problem. The face-normal velocity on a wall is the wall's normal velocity
(zero) and is never corrected (``projection.Projection``). Inlets/outlets are not implemented.
"""

from __future__ import annotations

import time

import numpy as np

from grainflow.fluid.projection import Projection, pressure_conditions, velocity_conditions
from grainflow.numerics.boundaries import fill_halo
from grainflow.numerics.fields import Field
from grainflow.numerics.operators import face_interpolate, gradient, laplacian


class IncompressibleFlow:
    """Fractional-step incompressible solver (periodic axes and walls, explicit Heun +
    projection).

    Parameters
    ----------
    grid : StructuredGrid
    periodic : None or tuple of 3 bool
        Periodic axes (default: all, or those of ``boundary_conditions``); a non-periodic axis
        has walls on both faces.
    viscosity : float
        Kinematic viscosity nu [m^2/s].
    density : float
        rho [kg/m^3] (divides body force and source).
    body_force : 3 floats
        Constant body force per unit volume beta [N/m^3] (mean pressure gradient).
    eps : None, float or ndarray (nx, ny, nz)
        Fluid volume fraction, constant in time, in (0, 1]; None: incompressible path. Any
        other value (even all ones) selects the VANS path (module docstring).
    pressure_model : "B" (default) or "A"
        VANS pressure model (ignored for eps = None).
    pressure_method, pressure_tolerance : passed to the PoissonSolver.
    boundary_conditions : None or BoundaryConditions
        Velocity conditions; None: no-slip ``Dirichlet(0)`` walls on the non-periodic axes.
        Allowed on wall faces: ``Dirichlet`` with zero normal component, ``FreeSlip``.

    Attributes
    ----------
    velocity : Field (3 components, halo 1) [m/s]
    face_velocity : list of 3 arrays, normal velocity on the faces of each axis [m/s]
    momentum_source : ndarray (3, nx, ny, nz) [N/m^3], zero by default (set it freely)
    pressure : ndarray (nx, ny, nz), kinematic pressure p/rho [m^2/s^2] of the last step
    time, steps, timings (seconds spent in 'momentum' and 'pressure')
    """

    def __init__(self, grid, periodic=None, viscosity=1.0e-3, density=1.0,
                 body_force=(0.0, 0.0, 0.0), eps=None, pressure_method="auto",
                 pressure_tolerance=1e-10, boundary_conditions=None, pressure_model="B"):
        self.grid = grid
        if boundary_conditions is None:
            periodic = (True, True, True) if periodic is None else periodic
            self.periodic = tuple(bool(p) for p in periodic)
            boundary_conditions = velocity_conditions(self.periodic)
        else:
            self.periodic = tuple(boundary_conditions.periodic)
            if periodic is not None and tuple(bool(p) for p in periodic) != self.periodic:
                raise ValueError(f"periodic = {tuple(periodic)} differs from the periodic "
                                 f"faces of boundary_conditions, {self.periodic}")
        self.nu = float(viscosity)
        self.rho = float(density)
        if not (self.nu >= 0.0 and self.rho > 0.0):
            raise ValueError(f"viscosity = {viscosity!r} m^2/s must be >= 0, density = "
                             f"{density!r} kg/m^3 must be > 0")
        self.body_force = np.asarray(body_force, dtype=np.float64).reshape(3)
        self.projection = Projection(grid, self.periodic, eps, pressure_method,
                                     pressure_tolerance, boundary_conditions,
                                     pressure_model)
        self.eps = self.projection.eps  # None or the cell field
        self.bcs = boundary_conditions
        self.pressure_bcs = pressure_conditions(self.periodic)
        self.velocity = Field(grid, 3, 1, "velocity")
        self._phi = Field(grid, 1, 1, "phi")
        self.momentum_source = np.zeros((3,) + tuple(grid.shape))
        self.face_velocity = None
        self._p = Field(grid, 1, 1, "pressure")
        self.time = 0.0
        self.steps = 0
        self.timings = {"momentum": 0.0, "pressure": 0.0}
        self._areas = [grid.face_area(a) for a in range(3)]

    # ------------------------------------------------------------------ set-up
    def set_velocity(self, values, project=True):
        """Set the interior velocity (broadcastable to (3, nx, ny, nz)) and, with
        ``project``, make the face fluxes divergence-free (dt = 1 projection)."""
        self.velocity.set_interior(values)
        fill_halo(self.velocity, self.bcs)
        if project:
            self.face_velocity = self.projection(self.velocity, 1.0, self._phi)
            fill_halo(self.velocity, self.bcs)
        else:
            self.face_velocity = self.projection.face_velocity(self.velocity)

    # ------------------------------------------------------------------ terms
    @property
    def pressure(self):
        """Kinematic pressure p/rho [m^2/s^2] at the last step (zero volume mean), a copy."""
        return self._p.interior[0].copy()

    def _grad_p(self):
        fill_halo(self._p, self.pressure_bcs)
        return gradient(self._p, self.periodic)[0]

    def _rhs(self, u, uf, face_weight=None):
        """Explicit right-hand side R(u, U_f) on the interior, shape (3, nx, ny, nz).

        ``face_weight`` (eps_f per axis) makes the advecting flux the superficial one.
        """
        total = np.zeros(self.velocity.shape)
        for a in range(3):
            if face_weight is None:
                flux = uf[a] * self._areas[a]  # (nx.., n_a + 1, ..)
            else:  # superficial flux eps_f U_f a_f (VANS)
                flux = face_weight[a] * uf[a] * self._areas[a]
            ufa = face_interpolate(u, a, self.periodic)  # (3, ...)
            total -= np.diff(flux[None] * ufa, axis=a + 1)
        total /= self.grid.cell_volumes[None]
        if self.nu > 0.0:
            total += self.nu * laplacian(u, self.periodic)
        total += (self.body_force[:, None, None, None] + self.momentum_source) / self.rho
        return total

    def _rhs_vans(self, u, uf):
        """Explicit right-hand side of the superficial momentum m = eps u (no pressure)."""
        return self._rhs(u, uf, face_weight=self.projection.eps_face)

    def _grad_p_vans(self):
        g = self._grad_p()
        return g if self.projection.pressure_model == "B" else self.eps[None] * g

    def _step_vans(self, dt):
        eps = self.eps[None]
        u0 = self.velocity
        t0 = time.perf_counter()
        u1 = u0.copy("u1")
        u1.interior[...] = (eps * u0.interior
                            + dt * (self._rhs_vans(u0, self.face_velocity)
                                    - self._grad_p_vans())) / eps
        fill_halo(u1, self.bcs)
        self.timings["momentum"] += time.perf_counter() - t0
        uf1 = self._project(u1, dt)
        self._p.interior[0] += self._phi.interior[0]
        t0 = time.perf_counter()
        r1 = self._rhs_vans(u1, uf1) - self._grad_p_vans()
        u2 = u0.copy("velocity")
        u2.interior[...] = 0.5 * (eps * u0.interior + eps * u1.interior + dt * r1) / eps
        fill_halo(u2, self.bcs)
        self.timings["momentum"] += time.perf_counter() - t0
        self.face_velocity = self._project(u2, 0.5 * dt)
        self._p.interior[0] += 0.5 * self._phi.interior[0]
        self.velocity = u2
        self.time += dt
        self.steps += 1
        return self

    def _project(self, u, dt):
        t0 = time.perf_counter()
        uf = self.projection(u, dt, self._phi)
        fill_halo(u, self.bcs)
        self.timings["pressure"] += time.perf_counter() - t0
        return uf

    # ------------------------------------------------------------------ stepping
    def step(self, dt):
        """Advance one step of ``dt`` [s] (Heun / SSP-RK2 with a projection per stage)."""
        if self.face_velocity is None:
            self.set_velocity(self.velocity.interior.copy())
        dt = float(dt)
        if self.eps is not None:
            return self._step_vans(dt)
        u0 = self.velocity
        t0 = time.perf_counter()
        u1 = u0.copy("u1")
        u1.interior[...] += dt * (self._rhs(u0, self.face_velocity) - self._grad_p())
        fill_halo(u1, self.bcs)
        self.timings["momentum"] += time.perf_counter() - t0
        uf1 = self._project(u1, dt)
        self._p.interior[0] += self._phi.interior[0]  # p(1) = p^n + phi(1)
        t0 = time.perf_counter()
        r1 = self._rhs(u1, uf1) - self._grad_p()
        u2 = u0.copy("velocity")
        u2.interior[...] = 0.5 * (u0.interior + u1.interior + dt * r1)
        fill_halo(u2, self.bcs)
        self.timings["momentum"] += time.perf_counter() - t0
        self.face_velocity = self._project(u2, 0.5 * dt)
        self._p.interior[0] += 0.5 * self._phi.interior[0]  # p^{n+1} = p(1) + phi(2)/2
        self.velocity = u2
        self.time += dt
        self.steps += 1
        return self

    # ------------------------------------------------------------------ diagnostics
    def divergence(self):
        """Face-flux divergence ``sum_f U_f a_f / V`` [1/s], shape (nx, ny, nz); on the VANS
        path that of the superficial flux, ``sum_f eps_f U_f a_f / V``."""
        return self.projection.divergence(self.face_velocity)

    def max_divergence(self, relative=False):
        """max |div U_f| [1/s]; with ``relative``, scaled by min(dx) / max|u| (dimensionless)."""
        d = float(np.max(np.abs(self.divergence())))
        if relative:
            umax = float(np.max(np.abs(self.velocity.interior)))
            hmin = min(float(np.min(w)) for w in self.grid.widths)
            d = d * hmin / umax if umax > 0.0 else d
        return d

    def kinetic_energy(self):
        """Volume-integrated kinetic energy per unit density 0.5 sum |u|^2 V [m^5/s^2]."""
        u = self.velocity.interior
        return 0.5 * float(np.sum(np.sum(u * u, axis=0) * self.grid.cell_volumes))

    def cfl(self, dt):
        """Advective CFL number max_cells dt sum_a |u_a| / dx_a [-]."""
        u = self.velocity.interior
        c = np.zeros(self.grid.shape)
        for a in range(3):
            shape = [1, 1, 1]
            shape[a] = -1
            c += np.abs(u[a]) / self.grid.widths[a].reshape(shape)
        return float(dt * np.max(c))
