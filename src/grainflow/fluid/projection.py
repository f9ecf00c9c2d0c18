"""Pressure projection on the collocated grid with divergence-consistent face fluxes.

Given a provisional cell-centred velocity ``u*`` (halo filled), the projection

1. interpolates ``u*`` linearly to the faces, ``U*_f = (u*)_f . n`` (``operators.face_interpolate``);
2. solves ``div(grad phi) = div(U*_f) / dt`` with ``PoissonSolver``. Its operator is the
   integrated 7-point flux form with face coefficient ``T_f = a_f / (h_l + h_r)``, i.e.
   exactly ``sum_f a_f (phi_R - phi_L)/(x_R - x_L)``, which is ``operators.face_gradient``
   times the face area: the *same* face discretisation is used for the correction below;
3. corrects the face fluxes with the compact face gradient
   ``U_f = U*_f - dt (phi_R - phi_L)/(x_R - x_L)``, so that
   ``sum_f U_f a_f / V = div(U*_f) - dt A(phi)/V`` vanishes to the Poisson solver's
   tolerance (the discrete continuity equation);
4. corrects the cell velocity with the cell-centre (central, wide-stencil) gradient,
   ``u = u* - dt (grad phi)_c``.

The corrected face fluxes are kept as separate state (they are *not* re-interpolated from
the cell velocity): this is the collocated fractional-step method of Zang, Street & Koseff
(1994, J. Comput. Phys. 114), equivalent in effect to a Rhie-Chow momentum interpolation
(the face flux carries the compact pressure gradient, the cell velocity the wide one, and
their difference is an O(dx^2) third-derivative pressure term that suppresses checkerboard
modes). The cell velocity is divergence-free only to O(dt dx^2).

Walls: a non-periodic axis carries a wall on both of its faces, given by the velocity boundary
conditions ``velocity_bcs`` (``Dirichlet`` with zero normal component, a no-slip or moving
wall; or ``FreeSlip``). The face-normal velocity on a wall face is set to the wall's normal
velocity (zero) and never corrected; phi gets the homogeneous Neumann condition of the
PoissonSolver (ghost ``phi_g = phi_m``), so its compact face gradient at a wall is zero and the
zero-flux pressure problem is consistent (the right-hand side integrates to zero exactly).
Inflow/outflow walls (non-zero normal velocity, Neumann velocity) are not implemented.

VANS (models.md 3.2), time-constant eps
---------------------------------------
With a cell field ``eps`` (fluid volume fraction, values in (0, 1], constant in time) the
projected quantity is the *superficial* face flux ``eps_f U_f`` (``U_f`` the interstitial
face-normal velocity, ``eps_f`` the distance-weighted harmonic face mean of the
PoissonSolver, eq. (3) of ``numerics.poisson``). The discrete continuity equation is
``sum_f eps_f U_f a_f / V = 0`` (d eps/dt = 0; a time-varying eps is not implemented). The
pressure equation is ``div(k grad phi) = div(eps_f U*_f) / dt`` with the PoissonSolver
coefficient ``k`` and the correction ``eps_f U_f = eps_f U*_f - dt k_f grad_f phi`` (cell:
``eps u = eps u* - dt k (grad phi)_c``), so ``div(eps_f U_f) = 0`` to solver tolerance:

* ``pressure_model="B"`` (Gidaspow model B, default; -grad p acts on the fluid without an eps
  factor): ``k = 1``, i.e. ``U_f = U*_f - dt grad_f phi / eps_f``.
* ``pressure_model="A"`` (-eps grad p): ``k = eps``, i.e. ``div(eps grad phi) =
  div(eps_f U*_f) / dt`` and ``U_f = U*_f - dt grad_f phi``.

``eps=None`` keeps the incompressible path (identical arithmetic to the eps = 1 solver).
"""

from __future__ import annotations

import numpy as np

from grainflow.numerics.boundaries import BoundaryConditions, Dirichlet, FreeSlip, Neumann, \
    Periodic, _face_array, fill_halo
from grainflow.numerics.operators import face_gradient, face_interpolate, flux_divergence, \
    gradient
from grainflow.numerics.poisson import PoissonSolver, _face_eps


class Projection:
    """Projection operator for one grid and set of periodic flags.

    Parameters
    ----------
    grid : StructuredGrid
    periodic : tuple of 3 bool
        Periodic axes; each non-periodic axis has a wall on both faces.
    eps : None, float or ndarray (nx, ny, nz)
        Fluid volume fraction, constant in time, values in (0, 1]; None: incompressible
        (eps = 1) path. A float or array (even all ones) selects the VANS path.
    pressure_model : "B" or "A"
        VANS pressure model (module docstring); ignored for eps = None.
    method : str
        PoissonSolver method ("auto": FFT on uniform periodic grids).
    tolerance : float
        Relative residual of the pressure solve (MG-PCG path).
    velocity_bcs : None or BoundaryConditions
        Velocity conditions (their periodic flags must equal ``periodic``); None: no-slip
        ``Dirichlet(0)`` walls on the non-periodic axes. Walls must have zero normal velocity.
    """

    def __init__(self, grid, periodic=(True, True, True), eps=None, method="auto",
                 tolerance=1e-10, velocity_bcs=None, pressure_model="B"):
        self.grid = grid
        self.periodic = tuple(bool(p) for p in periodic)
        if velocity_bcs is None:
            velocity_bcs = velocity_conditions(self.periodic)
        if tuple(velocity_bcs.periodic) != self.periodic:
            raise ValueError(f"Projection: velocity_bcs periodic flags {velocity_bcs.periodic} "
                             f"differ from periodic = {self.periodic}")
        self.velocity_bcs = velocity_bcs
        self.wall_velocity = _wall_normal_velocities(grid, velocity_bcs)
        if pressure_model not in ("A", "B"):
            raise ValueError(f"pressure_model = {pressure_model!r}: use 'A' or 'B'")
        self.pressure_model = pressure_model
        self.tolerance = float(tolerance)
        self.solver = PoissonSolver(grid.faces, self.periodic, method)
        self.eps = None
        if eps is not None:
            self._set_eps(eps)
        self.bcs = pressure_conditions(self.periodic)
        self.areas = [grid.face_area(a) for a in range(3)]
        self.last_info = None

    def _set_eps(self, eps):
        """VANS set-up: cell eps, face eps_f (harmonic, as the PoissonSolver), Poisson
        coefficient k (model B: 1, model A: eps) and the correction factors k / eps."""
        shape = tuple(self.grid.shape)
        eps = np.asarray(eps, dtype=np.float64)
        eps = np.full(shape, float(eps)) if eps.ndim == 0 else eps
        if eps.shape != shape:
            raise ValueError(f"eps has shape {eps.shape}, the grid has {shape} cells")
        if not np.all(np.isfinite(eps)) or np.any(eps <= 0.0) or np.any(eps > 1.0):
            raise ValueError("eps must lie in (0, 1]")
        self.eps = np.ascontiguousarray(eps)
        lower = _face_eps(self.eps, self.solver.faces, self.periodic)
        self.eps_face = []
        for a in range(3):
            idx = [slice(None)] * 3
            idx[a] = slice(0, 1)
            last = lower[a][tuple(idx)] if self.periodic[a] else \
                np.take(self.eps, [-1], axis=a)
            f = np.concatenate([lower[a], last], axis=a)
            if not self.periodic[a]:  # wall faces (flux prescribed): the adjacent cell's eps
                idx[a] = 0
                f[tuple(idx)] = np.take(self.eps, 0, axis=a)
            self.eps_face.append(f)
        if self.pressure_model == "A":
            self.solver.set_coefficient(self.eps)
            self.k_over_eps_face = [np.ones_like(f) for f in self.eps_face]
            self.k_over_eps_cell = np.ones(shape)
        else:
            self.k_over_eps_face = [1.0 / f for f in self.eps_face]
            self.k_over_eps_cell = 1.0 / self.eps

    def face_velocity(self, u):
        """Face-normal velocities (3 arrays, n_a + 1 faces on axis a) interpolated from the
        cell field ``u`` (halo filled)."""
        return self._set_walls([face_interpolate(u, a, self.periodic)[a] for a in range(3)])

    def _set_walls(self, uf):
        """Set the face-normal velocity on wall faces to the wall's normal velocity."""
        for a, sides in self.wall_velocity.items():
            idx = [slice(None)] * 3
            for s, value in zip((0, -1), sides):
                idx[a] = s
                uf[a][tuple(idx)] = value
        return uf

    def divergence(self, uf):
        """Finite-volume divergence ``sum_f U_f a_f / V`` [1/s] of face velocities; on the
        VANS path that of the superficial flux, ``sum_f eps_f U_f a_f / V``."""
        if self.eps is not None:
            return flux_divergence([self.eps_face[a] * uf[a] * self.areas[a]
                                    for a in range(3)], self.grid)
        return flux_divergence([uf[a] * self.areas[a] for a in range(3)], self.grid)

    def __call__(self, u, dt, phi_field):
        """Project in place: ``u`` (cell Field, halo filled, interior overwritten) and return
        the corrected face velocities. ``phi_field`` is a scratch scalar Field (halo 1) that
        receives phi (units m^2/s; the kinematic pressure increment is phi / dt * dt = phi)."""
        uf = self.face_velocity(u)
        rhs = self.divergence(uf) / dt
        phi, info = self.solver.solve(rhs, tolerance=self.tolerance)
        self.last_info = info
        phi_field.interior[0] = phi
        fill_halo(phi_field, self.bcs)
        if self.eps is not None:
            for a in range(3):
                uf[a] = uf[a] - dt * self.k_over_eps_face[a] \
                    * face_gradient(phi_field, a, self.periodic)[0]
            self._set_walls(uf)
            g = gradient(phi_field, self.periodic)[0]
            u.interior[...] -= dt * self.k_over_eps_cell[None] * g
            return uf
        for a in range(3):
            uf[a] = uf[a] - dt * face_gradient(phi_field, a, self.periodic)[0]
        self._set_walls(uf)  # wall-normal fluxes are prescribed, never corrected
        g = gradient(phi_field, self.periodic)[0]  # (3, nx, ny, nz)
        u.interior[...] -= dt * g
        return uf



def velocity_conditions(periodic):
    """Default velocity conditions: periodic axes, no-slip ``Dirichlet(0)`` walls elsewhere."""
    return BoundaryConditions.from_axes(*(Periodic() if p else Dirichlet(0.0)
                                          for p in periodic))


def pressure_conditions(periodic):
    """Pressure / phi conditions: periodic axes, homogeneous Neumann (zero flux) elsewhere,
    the condition the PoissonSolver imposes on non-periodic faces."""
    return BoundaryConditions.from_axes(*(Periodic() if p else Neumann(0.0)
                                          for p in periodic))


def _wall_normal_velocities(grid, bcs):
    """{axis: (lower, upper)} wall-normal velocity [m/s] on the walls of each non-periodic
    axis (0 for every supported wall); raises NotImplementedError for through-flow walls."""
    from grainflow.numerics.fields import Field

    probe = Field(grid, 3, 1, "velocity")
    out = {}
    for a in range(3):
        if bcs.periodic[a]:
            continue
        sides = []
        for s in range(2):
            bc = bcs.face(a, s)
            name = f"{'xyz'[a]}_{('lower', 'upper')[s]}"
            if isinstance(bc, FreeSlip):
                sides.append(0.0)
            elif isinstance(bc, Dirichlet):
                v = _face_array(bc.value, probe, a, name)
                vn = v[a] if v.shape[0] == 3 else v[0]
                if np.any(vn != 0.0):
                    raise NotImplementedError(
                        f"{name} = {bc!r}: a non-zero wall-normal velocity (inlet/outlet) is "
                        f"not implemented; the pressure solve is zero-flux on walls (give the "
                        f"value per component, e.g. (U, 0, 0), with normal component 0)")
                sides.append(0.0)
            else:
                raise NotImplementedError(
                    f"{name} = {bc!r}: only Periodic, Dirichlet (zero normal velocity) and "
                    f"FreeSlip velocity conditions are implemented")
        out[a] = tuple(sides)
    return out
