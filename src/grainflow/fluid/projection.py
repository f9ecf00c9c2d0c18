"""Pressure projection on the collocated grid with divergence-consistent face fluxes.

Given a provisional cell-centred velocity ``u*`` (halo filled), the projection

1. interpolates ``u*`` to the faces, ``U*_f = (u*)_f . n``: the mean ``(u_L + u_R)/2``
   (``interpolation="mean"``, default) or the linear interpolation
   (``operators.face_interpolate``, "linear");
2. solves ``div(grad phi) = div(U*_f) / dt`` with ``PoissonSolver``. Its operator is the
   integrated 7-point flux form with face coefficient ``T_f = a_f / (h_l + h_r)``, i.e.
   exactly ``sum_f a_f (phi_R - phi_L)/(x_R - x_L)``, which is ``operators.face_gradient``
   times the face area: the *same* face discretisation is used for the correction below;
3. corrects the face fluxes with the compact face gradient
   ``U_f = U*_f - dt (phi_R - phi_L)/(x_R - x_L)``, so that
   ``sum_f U_f a_f / V = div(U*_f) - dt A(phi)/V`` vanishes to the Poisson solver's
   tolerance (the discrete continuity equation);
4. corrects the cell velocity with the cell-centre (central, wide-stencil) gradient,
   ``u = u* - dt (grad phi)_c`` (``cell_gradient``: with the mean interpolation its adjoint,
   ``(phi_{i+1} - phi_{i-1}) / (2 dx_i)``, so that the pressure does no work on the face
   fluxes; with the linear one the three-point Lagrange derivative).

The corrected face fluxes are kept as separate state (they are *not* re-interpolated from
the cell velocity): this is the collocated fractional-step method of Zang, Street & Koseff
(1994, J. Comput. Phys. 114), equivalent in effect to a Rhie-Chow momentum interpolation
(the face flux carries the compact pressure gradient, the cell velocity the wide one, and
their difference is an O(dx^2) third-derivative pressure term that suppresses checkerboard
modes). The cell velocity is divergence-free only to O(dt dx^2).

Boundary faces: every non-periodic face carries a *prescribed* normal flux that the correction
never changes, and phi gets the homogeneous Neumann condition of the PoissonSolver (ghost
``phi_g = phi_m``, zero compact face gradient), so the pressure problem is a pure Neumann one:

* walls (``Dirichlet`` with zero normal component, no-slip or moving tangentially;
  ``FreeSlip``): zero normal flux;
* ``Inflow(u_s)``: the superficial flux ``eps_f U_f = u_s . n_in`` (a distributor);
* ``Outflow()``: the zero-gradient value ``U_f = u*_n`` of the adjacent cell where it points
  out of the domain and zero where it points in (no backflow through an outlet, as OpenFOAM's
  ``inletOutlet`` with a zero inflow value: with the flux taken from the predictor, an inward
  face carried the interior's momentum back in, and a downward jet at the top of the bubbling
  bed fed itself to 56 m/s), then corrected so that the net outflow equals the inflow minus
  the growth of the fluid volume, ``sum_out eps_f U_f a_f = sum_in u_s a_f - sum_c V_c d
  eps/dt``: a missing outflow is added as one uniform superficial velocity over all outflow
  faces, an excess removed by scaling the outgoing fluxes (so that blocked faces stay
  closed; uniform again in the rare case that fluid must enter through the outlet).
  The Poisson right-hand side then integrates to zero (solvability) and the pressure is
  defined up to a constant (the solver reports it with zero volume mean).

A Dirichlet *pressure* outlet (fixed p on a face) is not implemented: it is replaced by this
flux-corrected outflow, which gives the same velocity field for incompressible flow and leaves
pressure differences (what probes measure) unchanged.

VANS (models.md 3.2), eps varying in space and time
---------------------------------------------------
With a cell field ``eps`` (fluid volume fraction, values in (0, 1], constant in time) the
projected quantity is the *superficial* face flux ``eps_f U_f`` (``U_f`` the interstitial
face-normal velocity, ``eps_f`` the distance-weighted harmonic face mean of the
PoissonSolver, eq. (3) of ``numerics.poisson``). The discrete continuity equation is
``sum_f eps_f U_f a_f / V + d eps/dt = 0`` with ``d eps/dt`` given per cell (``deps_dt``
argument; ``set_eps`` changes eps between steps, e.g. ``(eps^{n+1} - eps^n) / dt``). The
pressure equation is ``div(k grad phi) = (div(eps_f U*_f) + d eps/dt) / dt`` with the PoissonSolver
coefficient ``k`` and the correction ``eps_f U_f = eps_f U*_f - dt k_f grad_f phi`` (cell:
``eps u = eps u* - dt k (grad phi)_c``), so ``div(eps_f U_f) = 0`` to solver tolerance:

* ``pressure_model="B"`` (Gidaspow model B, default; -grad p acts on the fluid without an eps
  factor): ``k = 1``, i.e. ``U_f = U*_f - dt grad_f phi / eps_f``.
* ``pressure_model="A"`` (-eps grad p): ``k = eps``, i.e. ``div(eps grad phi) =
  div(eps_f U*_f) / dt`` and ``U_f = U*_f - dt grad_f phi``.

``eps=None`` keeps the incompressible path (identical arithmetic to the eps = 1 solver).

Blocked cells (solid obstacles, ``blocked``; ``numerics.blocked``)
------------------------------------------------------------------
Every face touching a blocked cell is a wall: its normal flux is set to zero before the solve
and never corrected (the Poisson coefficient is zero in blocked cells, so its ``T_f`` is zero
and phi sees a Neumann face). The cell gradient drops the term of each closed face, i.e. uses
the zero-gradient value ``phi_nb = phi_c`` there as at a box wall:
``(G phi)_i = (o_{i+1/2} (phi_{i+1} - phi_i) + o_{i-1/2} (phi_i - phi_{i-1})) / (2 dx_i)``
with ``o`` 1 on open and 0 on closed faces (the mean interpolation only). The velocity of a
blocked cell is zero after every projection.
"""

from __future__ import annotations

import numpy as np

from grainflow.numerics.boundaries import BoundaryConditions, Dirichlet, FreeSlip, Inflow, \
    Interface, Neumann, Outflow, Periodic, _face_array, fill_halo
from grainflow.numerics.fields import Field
from grainflow.numerics.operators import face_gradient, face_interpolate, flux_divergence, \
    gradient
from grainflow.numerics.poisson import PoissonSolver, _face_eps
from grainflow.parallel.pressure import DistributedPoissonSolver
from grainflow.registry import choices

#: cell-to-face interpolations of ``Projection`` and ``FlowSolver`` (module docstring)
INTERPOLATIONS = choices("interpolation", {
    "mean": "face mean (u_L + u_R) / 2 and its adjoint gradient: energy-conserving (default)",
    "linear": "distance-weighted linear face interpolation (the scheme before 0.2)"})


class Projection:
    """Projection operator for one grid and set of boundary conditions.

    Parameters
    ----------
    grid : StructuredGrid
    periodic : tuple of 3 bool
        Periodic axes (must match ``velocity_bcs``).
    eps : None, float or ndarray (nx, ny, nz)
        Fluid volume fraction, values in (0, 1]; None: incompressible (eps = 1) path. A float
        or array (even all ones) selects the VANS path; ``set_eps`` changes it later.
    method : str
        PoissonSolver method ("auto": FFT on uniform periodic grids when eps is constant
        in model A, always for model B).
    tolerance : float
        Relative residual of the pressure solve (MG-PCG path).
    velocity_bcs : None or BoundaryConditions
        Velocity conditions; None: no-slip ``Dirichlet(0)`` walls on the non-periodic axes.
        Allowed on non-periodic faces: ``Dirichlet`` (zero normal component), ``FreeSlip``,
        ``Inflow``, ``Outflow``.
    pressure_model : "B" or "A"
        VANS pressure model (module docstring); ignored for eps = None.
    blocked : None or BlockedCells
        Solid cells (module docstring, "Blocked cells"); needs ``interpolation="mean"`` and a
        pressure method that takes them ("auto" or "mgpcg").
    block : None or parallel.blocks.GridBlock
        This rank's block (``grid`` is then ``block.grid``, ``velocity_bcs`` its local
        conditions): halos filled by the block, the pressure equation solved across the
        ranks (``parallel.pressure.DistributedPoissonSolver``), the outflow balance summed
        over the whole domain.
    """

    def __init__(self, grid, periodic=(True, True, True), eps=None, method="auto",
                 tolerance=1e-10, velocity_bcs=None, pressure_model="B",
                 interpolation="mean", blocked=None, block=None):
        self.grid = grid
        self.block = block
        self._fill_halo = fill_halo if block is None else block.fill
        if interpolation not in INTERPOLATIONS:
            raise ValueError(f"interpolation = {interpolation!r}: allowed {INTERPOLATIONS}")
        self.interpolation = interpolation
        self.blocked = blocked
        if blocked is not None and interpolation != "mean":
            raise ValueError(f"interpolation = {interpolation!r} with solid obstacles: "
                             f"allowed 'mean' (blocked cells use its zero-gradient wall "
                             f"closure)")
        if blocked is not None and method not in ("auto", "mgpcg"):
            raise ValueError(f"pressure method = {method!r} with solid obstacles: allowed "
                             f"'auto' or 'mgpcg' (the direct solvers need a constant "
                             f"coefficient)")
        # 1 / (2 dx_i) per axis (cell_gradient with interpolation "mean")
        self._half_inv_width = [(0.5 / grid.widths[a]).reshape([-1 if b == a else 1
                                                                 for b in range(3)])
                                for a in range(3)]
        self.periodic = tuple(bool(p) for p in periodic)
        if velocity_bcs is None:
            velocity_bcs = velocity_conditions(self.periodic)
        if tuple(velocity_bcs.periodic) != self.periodic:
            raise ValueError(f"Projection: velocity_bcs periodic flags {velocity_bcs.periodic} "
                             f"differ from periodic = {self.periodic}")
        self.velocity_bcs = velocity_bcs
        self.boundary_faces = _boundary_faces(grid, velocity_bcs)
        if pressure_model not in ("A", "B"):
            raise ValueError(f"pressure_model = {pressure_model!r}: use 'A' or 'B'")
        self.pressure_model = pressure_model
        self.tolerance = float(tolerance)
        if block is None:
            self.solver = PoissonSolver(grid.faces, self.periodic, method)
        else:  # across the ranks (the FlowSolver refused the other methods)
            # "mgpcg": iterative (no gathered direct solve), as the serial method's name says
            self.solver = DistributedPoissonSolver(
                block.whole.faces, block.periodic, block.decomposition, block.comm,
                **({"direct_cells": 0} if method == "mgpcg" else {}))
        if blocked is not None:
            self._check_blocked_inflow()
            self.solver.set_coefficient(blocked.open.astype(np.float64))
        self.eps = None
        self.eps_face = None
        if eps is not None:
            self.set_eps(eps)
        self.bcs = pressure_conditions(self.periodic) if block is None \
            else block.local_conditions(pressure_conditions(block.periodic))
        self.areas = [grid.face_area(a) for a in range(3)]
        self.last_info = None

    def set_velocity_bcs(self, velocity_bcs):
        """Replace the velocity conditions (same periodic axes): e.g. a ramped inflow."""
        if tuple(velocity_bcs.periodic) != self.periodic:
            raise ValueError(f"Projection: velocity_bcs periodic flags {velocity_bcs.periodic} "
                             f"differ from periodic = {self.periodic}")
        self.velocity_bcs = velocity_bcs
        self.boundary_faces = _boundary_faces(self.grid, velocity_bcs)
        if self.blocked is not None:
            self._check_blocked_inflow()

    def set_eps(self, eps):
        """Set the cell fluid fraction eps (float or (nx, ny, nz), values in (0, 1]); updates
        the face eps_f (harmonic, as the PoissonSolver), the Poisson coefficient k (model B:
        1, model A: eps) and the correction factors k / eps."""
        shape = tuple(self.grid.shape)
        eps = np.asarray(eps, dtype=np.float64)
        eps = np.full(shape, float(eps)) if eps.ndim == 0 else eps
        if eps.shape != shape:
            raise ValueError(f"eps has shape {eps.shape}, the grid has {shape} cells")
        if not np.all(np.isfinite(eps)) or np.any(eps <= 0.0) or np.any(eps > 1.0):
            bad = float(np.nanmin(eps)) if np.any(eps <= 0.0) else float(np.nanmax(eps))
            raise ValueError(f"eps (fluid volume fraction) = {bad!r} [-]: must be finite and "
                             f"lie in (0, 1]")
        self.eps = np.ascontiguousarray(eps)
        if self.block is not None:  # across the interfaces: the neighbours' cells
            self.eps_face = self.block.face_means(self.eps)
        else:
            self.eps_face = self._face_eps()
        if self.pressure_model == "A":
            self.solver.set_coefficient(self.eps if self.blocked is None
                                        else self.eps * self.blocked.open)
            self.k_over_eps_face = [np.ones_like(f) for f in self.eps_face]
            self.k_over_eps_cell = np.ones(shape)
        else:
            self.k_over_eps_face = [1.0 / f for f in self.eps_face]
            self.k_over_eps_cell = 1.0 / self.eps

    def _face_eps(self):
        """eps_f on every face, per axis ``n_a + 1`` (harmonic, as the PoissonSolver); a
        non-periodic boundary face takes its adjacent cell's eps (its flux is prescribed)."""
        lower = _face_eps(self.eps, self.solver.faces, self.periodic)
        faces = []
        for a in range(3):
            idx = [slice(None)] * 3
            idx[a] = slice(0, 1)
            last = lower[a][tuple(idx)] if self.periodic[a] else \
                np.take(self.eps, [-1], axis=a)
            f = np.concatenate([lower[a], last], axis=a)
            if not self.periodic[a]:  # boundary faces (flux prescribed): the adjacent cell's
                idx[a] = 0
                f[tuple(idx)] = np.take(self.eps, 0, axis=a)
            faces.append(f)
        return faces

    def face_velocity(self, u, deps_dt=None):
        """Face-normal velocities (3 arrays, n_a + 1 faces on axis a) interpolated from the
        cell field ``u`` (halo filled; the mean or the linear interpolation,
        ``interpolation``), with the prescribed boundary fluxes set."""
        if self.interpolation == "mean":
            faces = [_face_mean(u, a) for a in range(3)]
        else:
            faces = [face_interpolate(u, a, self.periodic)[a] for a in range(3)]
        if self.blocked is not None:  # solid faces: walls
            faces = [f * o for f, o in zip(faces, self.blocked.open_faces)]
        return self._set_boundary(faces, deps_dt)

    def cell_gradient(self, field):
        """Cell-centre gradient (components, 3, nx, ny, nz) of a field with filled halo, the
        one that corrects the cell velocity.

        ``interpolation="mean"``: ``(phi_{i+1} - phi_{i-1}) / (2 dx_i)``, the negative adjoint
        of ``face_velocity`` (mean interpolation) under the inner products ``sum_c V u v``
        and ``sum_f a_f (x_R - x_L) U W``: with it the pressure does no work on a
        divergence-free face flux, ``sum_c V u . G phi = sum_f a_f d_f U_f G_f phi``, so the
        projection cannot create kinetic energy on any grid. Consistent to
        ``O(dx_{i-1} - 2 dx_i + dx_{i+1})`` on a smoothly stretched grid (exact on a uniform
        one). ``"linear"``: the three-point Lagrange derivative (``operators.gradient``),
        exact for quadratics but not the adjoint of the linear interpolation on a stretched
        grid, where the projection then produces or destroys energy.
        """
        if self.interpolation != "mean":
            return gradient(field, self.periodic)
        d = field.data
        h = field.halo
        out = np.empty((field.components, 3) + tuple(self.grid.shape))
        inner = (slice(None),) + tuple(slice(h, -h) for _ in range(3))
        centre = d[inner]
        for a in range(3):
            hi = list(inner)
            lo = list(inner)
            hi[a + 1] = slice(h + 1, -h + 1 if h > 1 else None)
            lo[a + 1] = slice(h - 1, -h - 1)
            if self.blocked is None:
                out[:, a] = (d[tuple(hi)] - d[tuple(lo)]) * self._half_inv_width[a]
                continue
            o = self.blocked.open_faces[a]  # closed faces: zero-gradient value
            n = o.shape[a]
            o_lo = np.take(o, np.arange(n - 1), axis=a)
            o_hi = np.take(o, np.arange(1, n), axis=a)
            out[:, a] = (o_hi * (d[tuple(hi)] - centre) + o_lo * (centre - d[tuple(lo)])) \
                * self._half_inv_width[a]
        return out

    def _check_blocked_inflow(self):
        """An inflow face may not open onto a blocked cell (its flux would enter a solid)."""
        for (a, s), (kind, value) in self.boundary_faces.items():
            if kind != "inflow":
                continue
            layer = np.take(self.blocked.mask, 0 if s == 0 else -1, axis=a)
            if np.any(layer & (np.broadcast_to(value, layer.shape) != 0.0)):
                raise ValueError(f"{'xyz'[a]}_{('lower', 'upper')[s]} inflow opens onto "
                                 f"solid cells (fluid.solids): move the solid off the inlet "
                                 f"face or make the inlet velocity zero there")

    def _eps_on_face(self, axis, side):
        """eps_f on the boundary face ``side`` of ``axis`` (1 on the incompressible path)."""
        if self.eps_face is None:
            return 1.0
        idx = [slice(None)] * 3
        idx[axis] = 0 if side == 0 else -1
        return self.eps_face[axis][tuple(idx)]

    def _set_boundary(self, uf, deps_dt=None):
        """Set the prescribed normal velocity on every boundary face (module docstring):
        walls 0, inflow ``u_s . n / eps_f``, outflow zero-gradient plus the uniform global
        continuity correction."""
        outflow, net_in = [], 0.0
        if deps_dt is not None:
            net_in -= float(np.sum(deps_dt * self.grid.cell_volumes))
        for (a, s), (kind, value) in self.boundary_faces.items():
            idx = [slice(None)] * 3
            idx[a] = 0 if s == 0 else -1
            idx = tuple(idx)
            eps_f = self._eps_on_face(a, s)
            area = self.areas[a][idx]
            if self.blocked is not None:  # no flux through the face of a blocked cell
                area = area * self.blocked.open_faces[a][idx]
            sign = 1.0 if s == 0 else -1.0  # inward normal . e_a
            if kind == "wall":
                uf[a][idx] = 0.0
            elif kind == "inflow":
                uf[a][idx] = value / eps_f
                net_in += sign * float(np.sum(value * area))
            else:  # outflow: the interpolated (zero-gradient) value without backflow,
                # corrected below (zero on the faces of blocked cells: area zero there)
                face = uf[a][idx] if self.blocked is None \
                    else uf[a][idx] * self.blocked.open_faces[a][idx]
                uf[a][idx] = np.minimum(face, 0.0) if s == 0 else np.maximum(face, 0.0)
                net_in += sign * float(np.sum(eps_f * uf[a][idx] * area))
                outflow.append((a, s, idx, eps_f, area))
        out = sum(-(1.0 if s == 0 else -1.0) * float(np.sum(eps_f * uf[a][idx] * area))
                  for a, s, idx, eps_f, area in outflow)
        total = sum(float(np.sum(area)) for *_, area in outflow)
        faces = len(outflow)
        if self.block is not None:  # the whole domain's balance, on every rank
            net_in, out, total, faces = self.block.sum(np.array([net_in, out, total, faces]))
        if faces:  # correct the outflow so that the net inflow is zero
            if net_in < 0.0 and out + net_in >= 0.0:  # too much leaves: scale the outgoing
                # fluxes down (keeps the no-backflow faces at zero)
                for a, s, idx, _, _ in outflow:
                    uf[a][idx] *= (out + net_in) / out
            else:  # too little leaves (or fluid must enter): uniform outward superficial
                q = net_in / total
                for a, s, idx, eps_f, area in outflow:
                    sign = 1.0 if s == 0 else -1.0
                    open_face = 1.0 if self.blocked is None else area > 0.0
                    uf[a][idx] += sign * (-q) / eps_f * open_face
        return uf

    def divergence(self, uf):
        """Finite-volume divergence ``sum_f U_f a_f / V`` [1/s] of face velocities; on the
        VANS path that of the superficial flux, ``sum_f eps_f U_f a_f / V``."""
        if self.eps is not None:
            return flux_divergence([self.eps_face[a] * uf[a] * self.areas[a]
                                    for a in range(3)], self.grid)
        return flux_divergence([uf[a] * self.areas[a] for a in range(3)], self.grid)

    def __call__(self, u, dt, phi_field, deps_dt=None):
        """Project in place: ``u`` (cell Field, halo filled, interior overwritten) and return
        the corrected face velocities. ``phi_field`` is a scratch scalar Field (halo 1) that
        receives phi (kinematic pressure increment [m^2/s^2]). ``deps_dt`` (cell array [1/s]
        or None) is the rate of change of eps in the continuity equation."""
        uf = self.face_velocity(u, deps_dt)
        rhs = self.divergence(uf)
        if deps_dt is not None:
            rhs = rhs + deps_dt
        phi, info = self.solver.solve(rhs / dt, tolerance=self.tolerance)
        self.last_info = info
        phi_field.interior[0] = phi
        self._fill_halo(phi_field, self.bcs)
        face_factor = self.k_over_eps_face if self.eps is not None else [1.0, 1.0, 1.0]
        if self.blocked is not None:  # closed faces keep their zero flux
            face_factor = [f * o for f, o in zip(face_factor, self.blocked.open_faces)]
        for a in range(3):
            uf[a] = uf[a] - dt * face_factor[a] * face_gradient(phi_field, a, self.periodic)[0]
        # boundary faces keep their prescribed flux: the Neumann ghost of phi makes the
        # compact face gradient there exactly zero
        g = self.cell_gradient(phi_field)[0]  # (3, nx, ny, nz)
        if self.eps is not None:
            g = self.k_over_eps_cell[None] * g
        u.interior[...] -= dt * g
        if self.blocked is not None:
            u.interior[:, self.blocked.mask] = 0.0
        return uf


def _face_mean(field, axis):
    """Normal velocity on the faces of ``axis`` as the mean ``(u_L + u_R) / 2`` of component
    ``axis`` of a velocity Field (halo filled); shape ``n_a + 1`` on ``axis``, the interior
    cells on the others."""
    h = field.halo
    d = field.data[axis]
    lo = [slice(h, -h)] * 3
    hi = [slice(h, -h)] * 3
    lo[axis] = slice(h - 1, -h)
    hi[axis] = slice(h, -h + 1 if h > 1 else None)
    return 0.5 * (d[tuple(lo)] + d[tuple(hi)])


def velocity_conditions(periodic):
    """Default velocity conditions: periodic axes, no-slip ``Dirichlet(0)`` walls elsewhere."""
    return BoundaryConditions.from_axes(*(Periodic() if p else Dirichlet(0.0)
                                          for p in periodic))


def pressure_conditions(periodic):
    """Pressure / phi conditions: periodic axes, homogeneous Neumann (zero flux) elsewhere,
    the condition the PoissonSolver imposes on non-periodic faces."""
    return BoundaryConditions.from_axes(*(Periodic() if p else Neumann(0.0)
                                          for p in periodic))


def _boundary_faces(grid, bcs):
    """{(axis, side): (kind, value)} for every non-periodic face: kind "wall" (value 0),
    "inflow" (value: the inward superficial normal velocity u_s . n_in [m/s] over the face,
    shape broadcastable to the face) or "outflow" (value None). Raises NotImplementedError for
    a wall with a non-zero normal velocity and for a Neumann velocity condition."""
    probe = Field(grid, 3, 1, "velocity")
    out = {}
    for a in range(3):
        if bcs.periodic[a]:
            continue
        for s in range(2):
            bc = bcs.face(a, s)
            name = f"{'xyz'[a]}_{('lower', 'upper')[s]}"
            face_shape = tuple(n for b, n in enumerate(grid.shape) if b != a)
            if isinstance(bc, Interface):  # a face between blocks: an interior face
                continue
            if isinstance(bc, FreeSlip):
                out[(a, s)] = ("wall", 0.0)
            elif isinstance(bc, Dirichlet):
                v = _face_array(bc.value, probe, a, name)
                vn = v[a] if v.shape[0] == 3 else v[0]
                if np.any(vn != 0.0):
                    raise NotImplementedError(
                        f"{name} = {bc!r}: a wall with a non-zero normal velocity; use "
                        f"Inflow(superficial_velocity) for an inlet and Outflow() for an outlet "
                        f"(give a wall's value per component, e.g. (U, 0, 0))")
                out[(a, s)] = ("wall", 0.0)
            elif isinstance(bc, Inflow):
                v = _face_array(bc.superficial_velocity, probe, a, name)
                if v.shape[0] != 3:
                    raise ValueError(f"{name} = {bc!r}: give the superficial velocity per "
                                     f"component, e.g. (0, U, 0) [m/s]")
                vn = v[a] if v.shape[1] == 1 and v.shape[2] == 1 else v[a, 1:-1, 1:-1]
                vn = np.ascontiguousarray(np.broadcast_to(vn, face_shape))
                if s == 0 and np.any(vn < 0.0) or s == 1 and np.any(vn > 0.0):
                    raise ValueError(f"{name} = {bc!r}: the normal component must point into "
                                     f"the domain (outflow through an inlet)")
                out[(a, s)] = ("inflow", vn)
            elif isinstance(bc, Outflow):
                out[(a, s)] = ("outflow", None)
            else:
                raise NotImplementedError(
                    f"{name} = {bc!r}: allowed velocity conditions on a boundary face are "
                    f"Dirichlet (zero normal velocity), FreeSlip, Inflow and Outflow")
    return out
