"""Volume-averaged incompressible flow solver (fractional step, collocated finite volumes).

Equations (models.md 3.2, Gidaspow model B; kinematic: divided by the constant rho)::

    d eps/dt + div(eps u) = 0
    d(eps u)/dt + div(eps u u) = -k grad p + div(nu_e (grad u + grad u^T)) + eps g
                                 + (beta + s - K u) / rho

with ``eps`` the fluid volume fraction (``fluid_fraction=None``: the incompressible equations, eps
= 1), ``p`` the kinematic pressure, ``k = 1`` (model B) or ``k = eps`` (model A), ``nu_e = nu +
nu_t`` (``nu_t`` from the LES model, ``les``), ``g`` gravity [m/s^2], ``beta`` a uniform body force
per unit volume [N/m^3] (the mean pressure gradient ``-dP/dx`` of a Patankar-decomposed periodic
channel, or the one found each step to hold a target bulk velocity), ``s`` an explicit momentum
source field [N/m^3] and ``K u`` an implicitly treated drag sink with coefficient field ``K``
[kg/(m^3 s)] (the particle coupling sets ``s - K u = -f_p``, ``f_p = sum_p beta_p V_p (u - v_p) /
V``). Body force, sources and the viscous stress act per unit mixture volume (no eps factor), as
written in 3.2.

Time integration (``time_scheme``)
----------------------------------
``"ab2cn"`` (default), semi-implicit: advection and the diffusion along the
axes other than the implicit one by second-order Adams-Bashforth (variable dt:
``(1 + r/2) H^n - (r/2) H^{n-1}``, ``r = dt_n / dt_{n-1}``; the first step is Euler); diffusion
along the ``implicit_axis`` (default: the non-periodic axis with the smallest cell, the
wall-normal axis of a stretched channel, whose first cell would otherwise limit dt) by
Crank-Nicolson, one tridiagonal (Thomas) solve per grid line; the drag sink implicitly; the
sources S (body force, momentum source, eps g) as given for the step (not extrapolated, so
that a coupling source exchanges exactly ``dt S V`` of momentum)::

    (eps^{n+1} + dt K / rho) u* - dt/2 L_m(u*) = eps^n u^n + dt [AB2(H) + L_m(u^n)/2
                                                + S - k grad p^n]

followed by one incremental-pressure projection (``projection.Projection``):
``div(k_f grad phi) = (div(eps_f U*_f) + (eps^{n+1} - eps^n) / dt) / dt``,
``eps_f U_f = eps_f U*_f - dt k_f grad_f phi``, ``eps u = eps u* - dt k grad_c phi``,
``p^{n+1} = p^n + phi``. Second order in time (measured, tests). Explicit limits: advective
CFL ``dt sum_a |u_a| / dx_a`` below about 0.5 (AB2 with central advection grows the
grid-scale modes by 2.7 % per step there and by 52 % at 1: ``numerics.time_stability``) and
``nu_e dt sum_{a != m} 4 / dx_a^2`` below about 1 on the explicit axes.

``"heun"``: the explicit two-stage SSP-RK2 with a projection per stage of the first version
(``(u^n + u(1) + dt R(u(1))) / 2``), all diffusion explicit, kept as a reference scheme.

Space (both schemes): advection is the conservative central flux form ``sum_f F_f u_f / V`` with
``F_f = eps_f U_f a_f`` the projected superficial face flux (divergence-consistent to solver
tolerance) and ``u_f`` the mean ``(u_L + u_R) / 2`` (``interpolation="mean"``, default; or the
distance-weighted linear interpolation, "linear"); diffusion the flux form with the compact
two-point face gradient and ``nu_e`` interpolated arithmetically to the faces
(``kernels._momentum_terms_py``). The ``grad u^T`` part of the stress (``viscous_transpose``;
it vanishes for uniform nu_e and div u = 0) is added explicitly from central cell gradients,
with zero-gradient ghosts of ``nu_e grad u`` on non-periodic faces (an O(dx) approximation at
walls, where it is small).

Kinetic energy (``interpolation="mean"``; ``energy_rates``; tests in
``tests/verification/test_energy_conservation.py``): with divergence-free face fluxes the
convection is skew-adjoint, ``sum_c V u . div(F u_f) = 1/2 sum_c |u|^2 sum_f F_f = 0``, on any
stretched grid, and the cell pressure gradient ``(p_{i+1} - p_{i-1}) / (2 dx_i)`` is the
negative adjoint of the mean face interpolation, so the pressure does no work on the face
fluxes. What remains is the collocated scheme's own grid-scale dissipation (cell velocity
corrected with the cell gradient, face flux with the compact one): it does not vanish with dt
but falls with dx at about fourth order (measured: 1.5 % of the energy per eddy time on 16^3,
0.09 % on 32^3 for modes |k| <= 2), and in the channel at Re_tau = 180 on 32 x 48 x 32 it is
0.04 % of the total dissipation (``validation/channel-180``). The linear interpolation
("linear", the scheme before 0.2) is exact for linear fields but on a stretched grid its
convection changes the energy at the rate ``-sum_f F_f (w - 1/2) |u_R - u_L|^2`` and, with the
three-point Lagrange gradient, the pressure does work too: an inviscid flow between free-slip
walls gained 0.4 % of its energy per eddy time on a Tanh(1.8) 32^3 grid.

Gravity: ``eps g = g - (1 - eps) g``; the gradient part ``g = grad(g . x)`` is balanced
analytically by the hydrostatic pressure ``g . (x - x_0)`` (``hydrostatic_pressure``,
reported in ``total_pressure``), and only ``-(1 - eps) g`` enters the momentum equation (zero
for a pure fluid). On the collocated grid this keeps a fluid at rest exactly at rest; solving
for the full hydrostatic pressure would leave a spurious velocity in the wall cells, whose
zero-gradient pressure ghost cannot carry ``dp/dn = g_n``.

Solid obstacles (``blocked``, ``numerics.blocked``): blocked cells hold zero velocity; every
face touching one is a wall for the projection (zero flux, ``fluid.projection``) and a no-slip
face for the viscous stress: the flux through it is ``nu_e,c (0 - u_c) / h_w`` with ``h_w``
the distance from the fluid centre to the face (the same wall gradient as a box wall), put in
place of the compact face flux of the kernel by one correction per wall link (explicit axes)
and, on the implicit axis, by closing the face in the line system and adding
``theta dt nu_e,c / (h_w dx_c)`` to the fluid cell's diagonal. Advection through a closed face
vanishes with its flux. The eddy viscosity is zero in blocked cells; the LES models see the
blocked cells' zero velocity (van Driest damping, which needs a wall distance, is refused with
blocked cells); the transpose stress uses their zero velocity in its central gradients (an
O(dx) approximation next to a solid face, as at box walls). With ``target_bulk_velocity`` the
bulk velocity is the mean over the whole box volume (blocked cells contributing zero), i.e.
the flow rate over the unobstructed cross-section, and the driving force acts on the fluid
cells; it is held on the predicted cell velocities, and the projection then shifts the mean by
the phi drop across the obstacles (3e-7 relative in the rib-channel test, the face flow rate
differing from the target by 5e-5 there).

Boundaries (``boundary_conditions``, ``numerics.boundaries``): periodic; ``Dirichlet(value)``
no-slip (moving tangentially) wall; ``FreeSlip()``; ``Inflow(superficial_velocity)`` (velocity
inlet / distributor: interstitial ghost value ``u_s / eps``); ``Outflow()`` (zero-gradient,
flux-corrected outlet; also the "permeable top"). The velocity halo uses the ghost relations of
``boundaries.fill_halo``; the implicit solve imposes the same relations on u*.

On ranks (``block``, ``parallel.blocks``; :meth:`FlowSolver.on_ranks`): each rank steps the
cells of its block of the whole grid. Its halos across the faces it shares with other blocks
are filled by the halo exchange after the boundary conditions of its box faces, with the
whole grid's ghost geometry there, so every stencil is the undivided grid's. Where the
blocks split the implicit axis, its lines are handed whole to the ranks of each line group
for a share of them, solved by the serial kernel and handed back (``parallel.lines``: the
serial solve's bits, two all-to-all exchanges per step); the automatic blocks keep the
implicit axis whole unless a split of it cuts enough fewer faces to pay for the
transposition (:meth:`block_of`). The pressure equation is
solved across the ranks (``parallel.pressure``: the serial MG-PCG's cycle run on the blocks
where its line-relaxation axis is whole, the same iterations and the solution to round-off
with even splits; a small grid with a constant coefficient solved directly on every rank); the
bulk-velocity force, the outflow correction
and the diagnostics (CFL, energy, divergence, plane averages) are global sums and maxima.
The face fluid fraction across an interface is the harmonic mean with the neighbour's cell
(``GridBlock.face_means``). Cell arrays in and out (``set_velocity``,
``set_fluid_fraction``, ``velocity``, ``pressure``) are the block's; ``state()`` is the
whole domain's, in the serial solver's format on the root rank, and ``load_state`` takes it
on every rank, so a checkpoint continues on any rank count or on one process. The decomposed
solver runs the incompressible and the VANS equations (models A and B) with no-model,
Smagorinsky (with or without van Driest damping: the wall cells' friction velocity summed
along the wall-normal lines over the ranks, ``les.van_driest_damping``), Vreman or dynamic
Smagorinsky subgrid viscosity (the dynamic model on the block grown by a cell,
``les.BlockDynamicSmagorinsky``); solid obstacles take the whole grid's solid cells across
each block face (``_blocked_cells``); what the decomposed solver does not run is refused
with one line (``_check_block_options``). Tests: ``tests/mpi/check_flow.py`` (a channel, a
channel with solid obstacles, a duct and a VANS duct on 1-4 ranks against the serial solver,
the checkpoint continued on another rank count).

References: Zang, Street & Koseff (1994) J. Comput. Phys. 114 (collocated fractional step);
Kim & Moin (1985) J. Comput. Phys. 59 (AB2/CN with incremental pressure); models.md 3.2.
"""

from __future__ import annotations

import time

import numpy as np

from grainflow.fluid import kernels
from grainflow.fluid.les import BlockDynamicSmagorinsky, DynamicSmagorinsky, NoModel, \
    Smagorinsky, Vreman, make_les_model
from grainflow.fluid.projection import Projection, pressure_conditions, velocity_conditions
from grainflow.numerics.blocked import BlockedCells, check_solid_mask
from grainflow.numerics.boundaries import BoundaryConditions, Dirichlet, FreeSlip, Inflow, \
    Neumann, Outflow, Periodic, _face_array, fill_halo
from grainflow.numerics.fields import Field
from grainflow.numerics.operators import gradient
from grainflow.parallel.blocks import GridBlock
from grainflow.parallel.decomposition import DecompositionError, automatic_dims, \
    cut_faces
from grainflow.parallel.lines import LineTranspose
from grainflow.registry import choices

TIME_SCHEMES = choices("time_scheme", {
    "ab2cn": "Adams-Bashforth 2 advection, Crank-Nicolson wall-normal diffusion (default)",
    "heun": "explicit two-stage SSP-RK2, projection per stage (reference scheme)"})
STATE_KEYS = ("velocity", "face_x", "face_y", "face_z", "pressure", "h_previous", "eps",
              "scalars")


def axis_geometry(grid, a, periodic):
    """``(w, 1/(x_R - x_L), 1/dx)`` of axis ``a`` of ``grid`` (``kernels`` conventions): the
    interpolation weight of each face between the centres left and right of it, the inverse
    centre distance across it [1/m] (ghost centres mirrored at a box face, wrapped when
    ``periodic``) and the inverse cell widths [1/m]."""
    xe = grid.extended_centers(a, 1, periodic)
    xl, xr = xe[:-1], xe[1:]
    w = (grid.faces[a] - xl) / (xr - xl)
    return (np.ascontiguousarray(w), np.ascontiguousarray(1.0 / (xr - xl)),
            np.ascontiguousarray(1.0 / grid.widths[a]))


def automatic_blocks(shape, ranks, implicit_axis, prefer_whole=()):
    """The default blocks per axis of a grid of ``shape`` cells on ``ranks`` ranks.

    The fewest cut faces (``automatic_dims``) with the ``prefer_whole`` axes (a bed's
    vertical) and the implicit axis whole and blocks of at least two cells, where the grid
    allows it; the implicit axis is split instead where that, counted with the cost of its
    line transposition (``parallel.decomposition.LINE_CELL_FACES``), cuts at most half as
    many faces (the SSCP-I grid on 2 ranks: 2,1,1 at 1,800 against 1,1,2 at 4,000). The
    margin stands for what the face count leaves out: on a wall-refined grid the implicit
    axis is also the pressure multigrid's line-relaxation axis, which a split takes away
    (``parallel.multigrid``). Where no blocks keep those axes whole, any split.
    """
    keep = () if implicit_axis is None else (int(implicit_axis),)
    whole = tuple(sorted(set(keep) | set(prefer_whole)))
    candidates = []
    for kept, line_axis in ((whole, None), (tuple(prefer_whole), implicit_axis)):
        try:
            dims = automatic_dims(ranks, shape, 2, kept, line_axis)
        except DecompositionError:
            continue
        candidates.append((dims, cut_faces(shape, dims, line_axis)))
    if len(candidates) == 2 and candidates[1][1] <= 0.5 * candidates[0][1]:
        return candidates[1][0]
    if candidates:
        return candidates[0][0]
    return automatic_dims(ranks, shape, 1, (), implicit_axis)


def built_on_block(make, block):
    """``make(block)``, a solver on ``block``, that can be built again on other blocks
    (``FlowSolver.on_weighted_blocks``) by ``make``."""
    solver = make(block)
    solver._on_block = lambda other: built_on_block(make, other)
    return solver


def choose_implicit_axis(grid, periodic, time_scheme, choice):
    """The Crank-Nicolson axis of ``implicit_axis = choice``: None for the heun scheme or
    ``choice`` None; "auto": the non-periodic axis of ``grid`` with the smallest cell (None
    when every axis is periodic); else ``choice``, which must be a non-periodic axis."""
    if time_scheme != "ab2cn" or choice is None:
        return None
    open_axes = [a for a in range(3) if not periodic[a]]
    if choice == "auto":
        if not open_axes:
            return None
        return min(open_axes, key=lambda a: float(np.min(grid.widths[a])))
    if choice not in (0, 1, 2) or periodic[choice]:
        raise ValueError(f"implicit_axis = {choice!r}: allowed 'auto', None or a "
                         f"non-periodic axis among {open_axes}")
    return choice


#: subgrid models a decomposed solver runs (the first three need only the velocity halo;
#: the dynamic model runs on the grown block, ``les.BlockDynamicSmagorinsky``)
BLOCK_LES_MODELS = ("none", "smagorinsky", "vreman", "dynamic-smagorinsky")


def _check_block_options(block, grid, les, les_options, pressure_method):
    """Refuse, with one line each, what the decomposed solver does not run yet."""
    if grid is not block.whole and grid is not block.grid:
        raise ValueError("FlowSolver(grid, block=...): grid must be the block's whole grid "
                         "(block.whole)")
    if les is None or isinstance(les, str):
        name = les or "none"
    else:
        name = {NoModel: "none", Smagorinsky: "smagorinsky", Vreman: "vreman",
                DynamicSmagorinsky: "dynamic-smagorinsky"}.get(type(les), type(les).__name__)
    if name not in BLOCK_LES_MODELS:
        raise ValueError(f"les = {name!r} on {block.size} ranks: allowed {BLOCK_LES_MODELS}")
    if pressure_method not in ("auto", "mgpcg"):
        raise ValueError(f"pressure_method = {pressure_method!r} on {block.size} ranks: "
                         f"allowed 'auto' or 'mgpcg' (the ranks solve by distributed "
                         f"preconditioned CG, parallel.pressure)")


class FlowSolver:
    """Fractional-step VANS / incompressible solver on a structured (stretched) grid.

    Parameters
    ----------
    grid : StructuredGrid
    periodic : None or tuple of 3 bool
        Periodic axes when ``boundary_conditions`` is None (default: all periodic).
    kinematic_viscosity : float
        nu [m^2/s], >= 0.
    density : float
        rho [kg/m^3] (divides body force, source and drag coefficient).
    body_force : 3 floats
        Uniform body force per unit volume beta [N/m^3] (mean pressure gradient).
    gravity : 3 floats
        g [m/s^2], entering as ``eps g`` (default zero: for single-phase flow it only adds a
        hydrostatic pressure).
    fluid_fraction : None, float or ndarray (nx, ny, nz)
        eps, the fluid volume fraction in (0, 1]; None: incompressible path. Change it
        between steps with ``set_fluid_fraction``.
    pressure_model : "B" (default) or "A"
    time_scheme : "ab2cn" (default) or "heun"
    implicit_axis : "auto", None or 0/1/2
        Axis of Crank-Nicolson diffusion (ab2cn only; must be non-periodic). "auto": the
        non-periodic axis with the smallest cell, None if all axes are periodic.
    les : None, str or model object
        Subgrid model: None / "none", "smagorinsky", "dynamic-smagorinsky" (``fluid.les``),
        or an object with ``viscosity(velocity_field, grid, periodic)``.
    les_options : dict
        Options of the named LES model (e.g. ``{"average_axes": (0, 2)}``).
    viscous_transpose : "auto" or bool
        Include ``div(nu_e grad u^T)``; "auto": when eps or an LES model is present.
    target_bulk_velocity : None or float
        Hold the volume-mean superficial velocity along ``drive_axis`` at this value [m/s] by
        a uniform body force found each step (reported in ``driving_force``).
    drive_axis : int
    interpolation : "mean" (default) or "linear"
        Cell-to-face interpolation of the convected velocity in ``sum_f F_f u_f`` and of
        ``u*`` in the projection, with the matching cell pressure gradient
        (``Projection.cell_gradient``). "mean": ``(u_L + u_R) / 2`` with the adjoint gradient
        ``(p_{i+1} - p_{i-1}) / (2 dx_i)``: neither convection nor pressure can create kinetic
        energy on any stretched grid (module docstring, "Kinetic energy"). "linear": the
        distance-weighted ``u_L + w (u_R - u_L)`` with the three-point Lagrange gradient
        (exact for linear / quadratic fields, the scheme before 0.2; on a stretched grid
        convection changes the energy at the rate ``-sum_f F_f (w - 1/2) |u_R - u_L|^2`` and
        the pressure does work as well). Identical on uniform grids.
    pressure_method, pressure_tolerance : passed to the PoissonSolver.
    boundary_conditions : None or BoundaryConditions (velocity)
    blocked : None or ndarray of bool (nx, ny, nz)
        Cells filled by solid obstacles (module docstring, "Solid obstacles"; build the mask
        from boxes with ``numerics.blocked.box_mask``).
    block : None or parallel.blocks.GridBlock
        Run this rank's block of ``grid`` (the whole grid) on the ranks of a domain
        decomposition (module docstring, "On ranks"); build it with :meth:`on_ranks`.

    Attributes
    ----------
    velocity : Field (3 components, halo 1), interstitial velocity [m/s]
    face_velocity : list of 3 arrays, interstitial normal velocity on the faces [m/s]
    momentum_source : ndarray (3, nx, ny, nz) [N/m^3]
    drag_coefficient : ndarray (nx, ny, nz) [kg/(m^3 s)], the implicit sink K
    eddy_viscosity : ndarray (nx, ny, nz) [m^2/s], nu_t of the last step
    driving_force : ndarray (3,), body force of the last step incl. bulk driving [N/m^3]
    time, steps, timings (seconds in 'momentum', 'les', 'pressure')
    """

    def __init__(self, grid, periodic=None, kinematic_viscosity=1.0e-3, density=1.0,
                 body_force=(0.0, 0.0, 0.0), fluid_fraction=None, pressure_method="auto",
                 pressure_tolerance=1e-10, boundary_conditions=None, pressure_model="B",
                 time_scheme="ab2cn", implicit_axis="auto", les=None, les_options=None,
                 viscous_transpose="auto", gravity=(0.0, 0.0, 0.0),
                 target_bulk_velocity=None, drive_axis=0, interpolation="mean",
                 blocked=None, block=None):
        self.block = block
        #: builds a solver like this one on another GridBlock (set by ``on_ranks``)
        self._on_block = None
        self.interpolation = interpolation  # checked by Projection (INTERPOLATIONS)
        if boundary_conditions is None:
            periodic = (True, True, True) if periodic is None else periodic
            boundary_conditions = velocity_conditions(tuple(bool(p) for p in periodic))
        elif periodic is not None and \
                tuple(bool(p) for p in periodic) != tuple(boundary_conditions.periodic):
            raise ValueError(f"periodic = {tuple(periodic)} differs from the periodic "
                             f"faces of boundary_conditions, {boundary_conditions.periodic}")
        #: the whole domain's grid and periodic axes (on ranks: not this block's)
        self.whole_grid = grid if block is None else block.whole
        self.whole_periodic = tuple(boundary_conditions.periodic)
        #: the whole domain's no-slip wall faces [(axis, side)] (on ranks: not only this
        #: block's)
        self.walls = tuple((a, side) for a in range(3) for side in range(2)
                           if isinstance(boundary_conditions.face(a, side), Dirichlet))
        if block is not None:
            _check_block_options(block, grid, les, les_options, pressure_method)
            grid = block.grid
            boundary_conditions = block.local_conditions(boundary_conditions)
        self.grid = grid
        self.periodic = tuple(boundary_conditions.periodic)
        self._fill_halo = fill_halo if block is None else block.fill
        self.nu = float(kinematic_viscosity)
        self.rho = float(density)
        if not (self.nu >= 0.0 and self.rho > 0.0):
            raise ValueError(f"kinematic_viscosity = {kinematic_viscosity!r} m^2/s must be >= 0, "
                             f"density = {density!r} kg/m^3 must be > 0")
        if time_scheme not in TIME_SCHEMES:
            raise ValueError(f"time_scheme = {time_scheme!r}: allowed {TIME_SCHEMES}")
        self.time_scheme = time_scheme
        self.body_force = np.asarray(body_force, dtype=np.float64).reshape(3)
        self.gravity = np.asarray(gravity, dtype=np.float64).reshape(3)
        self.user_bcs = boundary_conditions
        self.blocked = None if blocked is None or not np.any(blocked) \
            else self._blocked_cells(np.asarray(blocked, dtype=bool))
        self.projection = Projection(grid, self.periodic, fluid_fraction, pressure_method,
                                     pressure_tolerance, boundary_conditions, pressure_model,
                                     interpolation, self.blocked, block)
        self._fluid_fraction = self.projection.eps
        self.pressure_bcs = self._local(pressure_conditions(self.whole_periodic))
        self.implicit_axis = choose_implicit_axis(self.whole_grid, self.whole_periodic,
                                                  time_scheme, implicit_axis)
        #: whole lines of a split implicit axis (``parallel.lines``), else None
        self._line_transpose = None
        if block is not None and self.implicit_axis is not None \
                and block.decomposition.dims[self.implicit_axis] != 1:
            m = self.implicit_axis
            self._line_transpose = LineTranspose(block.decomposition, block.comm, m)
            self._whole_line_geometry = axis_geometry(self.whole_grid, m,
                                                      self.whole_periodic[m])
        if les is None or isinstance(les, str):
            self.les = None if les in (None, "none") else make_les_model(les,
                                                                         **(les_options or {}))
        else:
            self.les = les
        if block is not None and isinstance(self.les, DynamicSmagorinsky):
            self.les = BlockDynamicSmagorinsky(self.les, block)
        if self.blocked is not None and getattr(self.les, "a_plus", None) is not None:
            raise ValueError("les = smagorinsky with van Driest damping (van_driest_a_plus) "
                             "and solid obstacles (fluid.solids): the damping needs the "
                             "distance to every wall and is not implemented for solids; use "
                             "'vreman', 'dynamic-smagorinsky' or no damping")
        if hasattr(self.les, "bind_walls"):
            self.les.bind_walls(self.walls, self.nu, block=block)
        self.viscous_transpose = (self.les is not None or fluid_fraction is not None) \
            if viscous_transpose == "auto" else bool(viscous_transpose)
        self.target_bulk_velocity = None if target_bulk_velocity is None \
            else float(target_bulk_velocity)
        self.drive_axis = int(drive_axis)
        if self.target_bulk_velocity is not None and not self.whole_periodic[self.drive_axis]:
            raise ValueError(f"target_bulk_velocity needs a periodic drive_axis; axis "
                             f"{self.drive_axis} is not periodic")
        self.velocity = Field(grid, 3, 1, "velocity")
        self._phi = Field(grid, 1, 1, "phi")
        self._p = Field(grid, 1, 1, "pressure")
        self._nu_field = Field(grid, 1, 1, "effective viscosity")
        shape = tuple(grid.shape)
        self.momentum_source = np.zeros((3,) + shape)
        self.drag_coefficient = np.zeros(shape)
        self.eddy_viscosity = np.zeros(shape)
        self.driving_force = self.body_force.copy()
        self._drive_extra = 0.0  # bulk-driving force found so far [N/m^3], on drive_axis
        self.face_velocity = None
        self._h_previous = None
        self._last_deps_dt = None
        self._dt_previous = None
        self._eps_previous = None if self.fluid_fraction is None else self.fluid_fraction.copy()
        self.bcs = None
        self._refresh_bcs()
        self.time = 0.0
        self.steps = 0
        self.timings = {"momentum": 0.0, "les": 0.0, "pressure": 0.0}
        self._geometry = [self._axis_geometry(a) for a in range(3)]
        self._convective_weights = [
            np.full_like(g[0], 0.5) if interpolation == "mean" else g[0]
            for g in self._geometry]
        self._lagrange = [self._lagrange_coefficients(a) for a in range(3)]
        self._tensor_bcs = self._local(BoundaryConditions.from_axes(
            *(Periodic() if p else Neumann(0.0) for p in self.whole_periodic)))

    @classmethod
    def on_ranks(cls, grid, comm=None, dims=None, prefer_whole=(), **options):
        """The solver of this rank's block of ``grid`` on the ranks of ``comm``
        (``parallel.blocks.GridBlock``; ``dims`` blocks per axis, default automatic with the
        ``prefer_whole`` axes whole where the grid allows it (:meth:`block_of`): a
        bed's vertical axis, so that every block holds its share of the bed); ``options``
        as the constructor's, with the whole domain's
        ``boundary_conditions`` / ``periodic``. Cell arrays given to and read from the solver
        are then this block's (``solver.block.cells`` cuts them from whole-grid arrays,
        ``solver.block.gather`` joins them)."""
        return built_on_block(lambda block: cls(grid, block=block, **options),
                              cls.block_of(grid, comm, dims, prefer_whole, **options))

    def on_weighted_blocks(self, line_weights):
        """A solver built as this one (:meth:`on_ranks`, the same options and blocks per
        axis) on blocks whose split positions cut ``line_weights`` (the cost of each grid
        line of each axis) into equal parts (``parallel.blocks.GridBlock``). Collective; it
        starts from the initial state: the caller loads the present one (``load_state``)."""
        if self._on_block is None:
            raise ValueError("on_weighted_blocks: a solver built by on_ranks only")
        block = GridBlock(self.whole_grid, self.whole_periodic, self.block.comm,
                          self.block.decomposition.dims, line_weights)
        return self._on_block(block)

    @staticmethod
    def block_of(grid, comm=None, dims=None, prefer_whole=(), **options):
        """The ``parallel.blocks.GridBlock`` that :meth:`on_ranks` gives the solver of
        ``options`` (the same arguments): ``dims`` blocks per axis, any split; by default
        :func:`automatic_blocks` of the implicit axis."""
        bcs = options.get("boundary_conditions")
        if bcs is not None:
            periodic = tuple(bcs.periodic)
        else:
            periodic = tuple(bool(p) for p in (options.get("periodic") or (True,) * 3))
        axis = choose_implicit_axis(grid, periodic, options.get("time_scheme", "ab2cn"),
                                    options.get("implicit_axis", "auto"))
        if dims is None:
            dims = automatic_blocks(grid.shape, 1 if comm is None else comm.size, axis,
                                    prefer_whole)
        return GridBlock(grid, periodic, comm, dims)

    def _blocked_cells(self, mask):
        """``BlockedCells`` of the whole grid's solid mask ``mask``: the grid's own, or on
        ranks the block's cells with the whole grid's cells across each shared face (the
        wrapped ones across a split periodic axis)."""
        if self.block is None:
            return BlockedCells(self.grid, mask, self.periodic)
        check_solid_mask(mask, self.whole_grid.shape)
        neighbours = {}
        for axis, side in self.block.interfaces:
            lo, hi = self.block.block[axis]
            cut = [slice(*self.block.block[b]) for b in range(3)]
            cut[axis] = [(lo - 1) % mask.shape[axis] if side == 0 else hi % mask.shape[axis]]
            neighbours[(axis, side)] = mask[tuple(cut)]
        return BlockedCells(self.grid, self.block.cells(mask), self.periodic, neighbours)

    def fill_halo(self, field):
        """Fill the halo of ``field`` (a ``numerics.fields.Field`` on the solver's grid)
        with the fluid's boundary conditions, and on ranks with the neighbour blocks' cells
        (collective)."""
        self._fill_halo(field, self.bcs)

    def _local(self, bcs):
        """Conditions of the whole domain as this block sees them (unchanged on one
        process)."""
        return bcs if self.block is None else self.block.local_conditions(bcs)

    def _sum(self, value):
        """Sum over the ranks (the value itself on one process)."""
        return value if self.block is None else self.block.sum(value)

    def _max(self, value):
        return value if self.block is None else self.block.max(value)

    # ------------------------------------------------------------------ set-up
    @property
    def fluid_fraction(self):
        """Cell fluid fraction eps, (nx, ny, nz) [-] (None on the incompressible path): the
        solver's own state, set by :meth:`set_fluid_fraction` (the projection holds the
        coefficients derived from it)."""
        return self._fluid_fraction

    def _store_fluid_fraction(self, fluid_fraction):
        """Keep eps (a copy) and hand it to the projection (face values, coefficients)."""
        self.projection.set_eps(fluid_fraction)
        self._fluid_fraction = self.projection.eps

    def set_momentum_exchange(self, source, drag_coefficient=None):
        """The particles' momentum exchange of the next step: the explicit source
        ``source`` (3, nx, ny, nz) [N/m^3] and, when given, the implicit sink coefficient
        ``drag_coefficient`` K (nx, ny, nz) [kg/(m^3 s)] (the momentum equation gains
        ``(source - K u) / rho``)."""
        self.momentum_source[...] = source
        if drag_coefficient is not None:
            self.drag_coefficient[...] = drag_coefficient

    def add_momentum_source(self, source):
        """Add ``source`` (3, nx, ny, nz) [N/m^3] to the explicit momentum source."""
        self.momentum_source += source

    @property
    def pressure_model(self):
        """The VANS pressure model, "A" or "B" (``pressure_model`` of the constructor)."""
        return self.projection.pressure_model

    @property
    def pressure_solve_info(self):
        """The last pressure solve's report (``PoissonSolver.solve``: ``iterations``,
        ``relative_residual``, ``removed_mean``, ``method``); an empty dict before the first."""
        return dict(self.projection.last_info or {})

    def _axis_geometry(self, a):
        """(w, 1/(x_R - x_L), 1/dx) of axis ``a`` of the solver's grid (``axis_geometry``)."""
        return axis_geometry(self.grid, a, self.periodic[a])

    def _lagrange_coefficients(self, a):
        """(3, n) weights of cells i-1, i, i+1 in the central derivative on axis ``a``
        (``operators.gradient``, exact for quadratics)."""
        xe = self.grid.extended_centers(a, 1, self.periodic[a])
        hm = xe[1:-1] - xe[:-2]
        hp = xe[2:] - xe[1:-1]
        return np.ascontiguousarray(np.stack([-hp / (hm * (hm + hp)), (hp - hm) / (hm * hp),
                                              hm / (hp * (hm + hp))]))

    def _refresh_bcs(self):
        """Velocity halo conditions: Inflow -> Dirichlet(u_s / eps of the adjacent cells),
        Outflow -> Neumann(0); the others as given."""
        faces = {}
        for a in range(3):
            for s in range(2):
                bc = self.user_bcs.face(a, s)
                name = f"{'xyz'[a]}_{('lower', 'upper')[s]}"
                if isinstance(bc, Inflow):
                    value = self._face_values(bc.superficial_velocity, a, name)
                    if self.fluid_fraction is not None:
                        e = np.take(self.fluid_fraction, 0 if s == 0 else -1, axis=a)
                        value = np.broadcast_to(value, (3,) + e.shape) / e[None]
                    bc = Dirichlet(value if value.shape[1:] != (1, 1) else value[:, 0, 0])
                elif isinstance(bc, Outflow):
                    bc = Neumann(0.0)
                faces[f"{'xyz'[a]}_{('lower', 'upper')[s]}"] = bc
        self.bcs = BoundaryConditions(**faces)

    def _face_values(self, raw, axis, name):
        """Boundary values over the interior face cells, shape (3, n_b, n_c) or (3, 1, 1)."""
        v = _face_array(raw, self.velocity, axis, name)
        if v.shape[1] > 1 or v.shape[2] > 1:
            v = v[:, 1:-1, 1:-1]
        return np.broadcast_to(v, (3,) + v.shape[1:])

    def set_velocity(self, values, project=True):
        """Set the interior velocity (broadcastable to (3, nx, ny, nz)) and, with
        ``project``, make the face fluxes divergence-free (dt = 1 projection)."""
        self.velocity.set_interior(values)
        if self.blocked is not None:
            self.velocity.interior[:, self.blocked.mask] = 0.0
        self._fill_halo(self.velocity, self.bcs)
        if project:
            self.face_velocity = self.projection(self.velocity, 1.0, self._phi)
            self._fill_halo(self.velocity, self.bcs)
        else:
            self.face_velocity = self.projection.face_velocity(self.velocity)
        self._h_previous = None

    def set_boundary_conditions(self, boundary_conditions):
        """Replace the velocity boundary conditions (the same periodic axes), e.g. an inflow
        velocity that changes in time; the next step uses them. On ranks: the whole
        domain's conditions (or this block's, which are taken as they are)."""
        boundary_conditions = self._local(boundary_conditions)
        self.projection.set_velocity_bcs(boundary_conditions)
        self.user_bcs = boundary_conditions
        self._refresh_bcs()

    def set_fluid_fraction(self, fluid_fraction, initial=False):
        """Set the cell fluid fraction eps^{n+1} (nx, ny, nz) [-] for the next step (VANS
        path only); the step then solves the continuity equation with
        ``d eps/dt = (eps^{n+1} - eps^n) / dt``. ``initial``: the field before any step
        (eps^n = eps^{n+1}, no rate). Blocked cells keep eps = 1 (the particle volume that a
        deposition kernel spreads into a solid cell is not held by the fluid)."""
        if self.fluid_fraction is None:
            raise ValueError("set_fluid_fraction: this solver was built with "
                             "fluid_fraction=None (incompressible); build it with a fluid "
                             "fraction for VANS")
        if self.blocked is not None:  # a solid cell holds no particles (its eps is unused)
            fluid_fraction = np.where(self.blocked.mask, 1.0, fluid_fraction)
        if initial:
            self._store_fluid_fraction(fluid_fraction)
            self._eps_previous = self.fluid_fraction.copy()
            self._refresh_bcs()
            return
        self._eps_previous = self.fluid_fraction.copy() if self._eps_previous is None \
            else self._eps_previous
        self._store_fluid_fraction(fluid_fraction)
        if any(isinstance(self.user_bcs.face(a, s), Inflow) for a in range(3)
               for s in range(2)):
            self._refresh_bcs()

    # ------------------------------------------------------------------ terms
    @property
    def pressure(self):
        """Kinematic pressure p/rho [m^2/s^2] at the last step (zero volume mean), a copy."""
        return self._p.interior[0].copy()

    def total_pressure_gradient(self):
        """Gradient of the kinematic total pressure at the last step, grad(p) + g with the
        hydrostatic part g = grad(g . x) that the momentum equation balances separately
        [m/s^2], (3, nx, ny, nz); the central cell gradient of ``numerics.operators`` (with
        solid obstacles the projection's, which takes the zero-gradient value at their
        faces)."""
        self._fill_halo(self._p, self.pressure_bcs)
        if self.blocked is not None:  # zero-gradient values at solid faces
            return self.projection.cell_gradient(self._p)[0] + self.gravity[:, None, None, None]
        return gradient(self._p, self.periodic)[0] + self.gravity[:, None, None, None]

    def _grad_p(self):
        self._fill_halo(self._p, self.pressure_bcs)
        g = self.projection.cell_gradient(self._p)[0]
        if self.fluid_fraction is not None and self.projection.pressure_model == "A":
            g = self.fluid_fraction[None] * g
        return g

    def _effective_viscosity(self, u):
        """nu + nu_t as a 1-component Field with a zero-gradient / periodic halo."""
        t0 = time.perf_counter()
        if self.les is not None:
            self.eddy_viscosity = np.asarray(self.les.viscosity(u, self.grid, self.periodic))
            if self.blocked is not None:
                self.eddy_viscosity = np.where(self.blocked.mask, 0.0, self.eddy_viscosity)
            self._nu_field.interior[0] = self.nu + self.eddy_viscosity
        else:
            self._nu_field.interior[0] = self.nu
        self._fill_halo(self._nu_field, self.pressure_bcs)
        self.timings["les"] += time.perf_counter() - t0
        return self._nu_field

    def _superficial_faces(self, uf):
        if self.fluid_fraction is None:
            return [np.ascontiguousarray(f) for f in uf]
        return [np.ascontiguousarray(self.projection.eps_face[a] * uf[a]) for a in range(3)]

    def _terms(self, u, uf, nu_field, implicit_axis, diffuse=1.0, advect=1.0):
        """(H, D): advection + explicit diffusion, and diffusion along ``implicit_axis``
        (``kernels._momentum_terms_py``), plus the transpose stress term in H; ``diffuse`` /
        ``advect`` 0 leave out the diffusion (transpose part included) / the advection."""
        fx, fy, fz = self._superficial_faces(uf)
        g = self._geometry
        w = self._convective_weights
        shape = (3,) + tuple(self.grid.shape)
        h = np.empty(shape)
        d = np.empty(shape)
        kernels.momentum_terms(self.grid.num_cells, u.data, fx, fy, fz, nu_field.data[0],
                               w[0], w[1], w[2], g[0][1], g[1][1], g[2][1],
                               g[0][2], g[1][2], g[2][2], diffuse,
                               -1 if implicit_axis is None else implicit_axis, advect, h, d)
        if self.viscous_transpose and diffuse != 0.0:
            h += self._transpose_stress(u, nu_field)
        if self.blocked is not None and diffuse != 0.0:
            self._solid_wall_stress(u, nu_field, implicit_axis, diffuse, h, d)
        return h, d

    def _solid_wall_stress(self, u, nu_field, implicit_axis, diffuse, h, d):
        """Replace the kernel's compact viscous flux through every solid face by the no-slip
        wall flux ``nu_e,c (0 - u_c) / h_w`` (module docstring, "Solid obstacles"): adds
        ``-(nu_c / h_w - (nu_c + nu_b) / (2 (x_R - x_L))) u_c / dx_c`` to the explicit terms
        ``h`` (axes other than ``implicit_axis``, times ``diffuse``) or to ``d``."""
        nu = nu_field.data[0]
        for link in self.blocked.links:
            a = link.axis
            halo = tuple(c + 1 for c in link.cells)
            nu_c = nu[halo]
            kernel = 0.5 * (nu_c + nu[link.neighbours]) * self._geometry[a][1][link.face]
            wall = nu_c * link.inv_wall_distance
            delta = -(wall - kernel) * self._geometry[a][2][link.cells[a]] \
                * u.data[(slice(None),) + halo]
            if a == implicit_axis:
                d[(slice(None),) + link.cells] += delta
            else:
                h[(slice(None),) + link.cells] += diffuse * delta

    def _transpose_stress(self, u, nu_field):
        """``div(nu_e grad u^T)_i = d/dx_j (nu_e du_j/dx_i)``: central cell gradients
        (``kernels._scaled_gradient_py``), zero-gradient / periodic ghosts of
        ``nu_e grad u``, central divergence (``kernels._transpose_divergence_py``)."""
        cells = self.grid.num_cells
        q = Field(self.grid, 9, 1, "nu grad u^T")
        c = self._lagrange
        kernels.scaled_gradient(cells, u.data, nu_field.data[0], c[0], c[1], c[2], q.interior)
        self._fill_halo(q, self._tensor_bcs)
        out = np.empty((3,) + tuple(self.grid.shape))
        kernels.transpose_divergence(cells, q.data, c[0], c[1], c[2], out)
        return out

    def _sources(self):
        """Explicit source per unit volume (kinematic): (beta + s) / rho + eps g."""
        s = (self.driving_force[:, None, None, None] + self.momentum_source) / self.rho
        if np.any(self.gravity != 0.0) and self.fluid_fraction is not None:
            s = s + (self.fluid_fraction[None] - 1.0) * self.gravity[:, None, None, None]
        return s

    def hydrostatic_pressure(self):
        """Kinematic hydrostatic pressure ``g . (x - x_0)`` [m^2/s^2] on the cells (``x_0``
        the domain centre), the part of the pressure that balances ``g`` of a pure fluid and
        is not carried by the solved pressure (module docstring)."""
        x = np.meshgrid(*self.grid.centers, indexing="ij")
        centre = 0.5 * (self.whole_grid.lower + self.whole_grid.upper)
        return sum(self.gravity[a] * (x[a] - centre[a]) for a in range(3))

    @property
    def total_pressure(self):
        """Kinematic pressure including the hydrostatic part, ``p + g . (x - x_0)``
        [m^2/s^2] (what a pressure probe measures, divided by rho)."""
        return self.pressure + self.hydrostatic_pressure()

    def _rhs(self, u, uf):
        """Full explicit right-hand side R(u, U_f) (all diffusion explicit, no pressure),
        shape (3, nx, ny, nz); the Heun stages use it."""
        h, _ = self._terms(u, uf, self._effective_viscosity(u), None)
        return h + self._sources()

    # ------------------------------------------------------------------ stepping
    def step(self, dt):
        """Advance one step of ``dt`` [s]."""
        if self.face_velocity is None:
            self.set_velocity(self.velocity.interior.copy())
        dt = float(dt)
        if not (dt > 0.0 and np.isfinite(dt)):
            raise ValueError(f"dt = {dt!r} s: must be a positive finite number")
        if self.time_scheme == "heun":
            self._step_heun(dt)
        else:
            self._step_ab2cn(dt)
        self._eps_previous = None if self.fluid_fraction is None else self.fluid_fraction.copy()
        self._dt_previous = dt
        self.time += dt
        self.steps += 1
        return self

    def _eps_pair(self):
        """(eps^n, eps^{n+1}) broadcastable to (3, ...) (1.0 on the incompressible path)."""
        if self.fluid_fraction is None:
            return 1.0, 1.0
        return self._eps_previous[None], self.fluid_fraction[None]

    def _deps_dt(self, dt):
        if self.fluid_fraction is None:
            return None
        rate = (self.fluid_fraction - self._eps_previous) / dt
        return rate if np.any(rate != 0.0) else None

    def _step_ab2cn(self, dt):
        u0 = self.velocity
        e_old, e_new = self._eps_pair()
        nu_field = self._effective_viscosity(u0)
        t0 = time.perf_counter()
        m = self.implicit_axis
        h, d = self._terms(u0, self.face_velocity, nu_field, m)
        if self._h_previous is None:
            hab = h
        else:
            r = dt / self._dt_previous
            hab = (1.0 + 0.5 * r) * h - 0.5 * r * self._h_previous
        self._h_previous = h
        # sources are not extrapolated: they hold for the step (the coupling gives the mean
        # particle force over it), so the exchanged momentum is exactly dt S V
        rhs = e_old * u0.interior + dt * (hab + self._sources() - self._grad_p())
        diag = e_new + dt * self.drag_coefficient[None] / self.rho
        u1 = u0.copy("velocity")
        if m is None:
            u1.interior[...] = rhs / diag
        else:
            rhs += 0.5 * dt * d
            u1.interior[...] = self._implicit_solve(rhs, diag, nu_field, m, 0.5 * dt)
        if self.blocked is not None:
            u1.interior[:, self.blocked.mask] = 0.0
        self._drive_bulk(u1, dt)
        self._fill_halo(u1, self.bcs)
        self.timings["momentum"] += time.perf_counter() - t0
        self._last_deps_dt = self._deps_dt(dt)
        self.face_velocity = self._project(u1, dt, self._last_deps_dt)
        self._p.interior[0] += self._phi.interior[0]
        self.velocity = u1

    def _implicit_solve(self, rhs, diag, nu_field, m, theta_dt):
        """Crank-Nicolson lines along axis ``m`` (``kernels._implicit_lines_py``)."""
        n = self.grid.shape[m]
        lines = np.ascontiguousarray(np.moveaxis(rhs, m + 1, -1))
        diag = np.ascontiguousarray(np.moveaxis(np.broadcast_to(
            diag, (3,) + tuple(self.grid.shape))[0], m, -1))
        nuc = np.moveaxis(nu_field.data[0], m, -1)
        inner = tuple(slice(1, -1) for _ in range(2))
        nuc = nuc[inner]
        nu_face = np.ascontiguousarray(0.5 * (nuc[..., :-1] + nuc[..., 1:]))
        if self.blocked is not None:  # solid faces closed in the lines, wall on the diagonal
            nu_face *= np.moveaxis(self.blocked.open_faces[m], m, -1)
            diag = diag.copy()
            lines[:, np.moveaxis(self.blocked.mask, m, -1)] = 0.0
            r = self._geometry[m][2]
            nu_all = nu_field.data[0]
            for link in self.blocked.links:
                if link.axis != m:
                    continue
                cells = tuple(link.cells[b] for b in range(3) if b != m) + (link.cells[m],)
                nu_c = nu_all[tuple(c + 1 for c in link.cells)]
                diag[cells] += theta_dt * nu_c * link.inv_wall_distance * r[link.cells[m]]
        alpha, beta = self._line_boundary(m, lines.shape[1:3])
        assert nu_face.shape[-1] == n + 1
        if self._line_transpose is not None:
            out = self._split_lines_solve(lines, diag, nu_face, alpha, beta, theta_dt)
        else:
            _, d_inv, r_inv = self._geometry[m]
            out = np.empty_like(lines)
            kernels.implicit_lines(self.grid.num_cells, lines, diag, nu_face, d_inv, r_inv,
                                   theta_dt, alpha, beta, out)
        return np.moveaxis(out, -1, m + 1)

    def _split_lines_solve(self, lines, diag, nu_face, alpha, beta, theta_dt):
        """The line solve of ``_implicit_solve`` on an implicit axis split among ranks: whole
        lines for a share of them on every rank of a line group (``parallel.lines``), the
        serial kernel on them, the segments back (collective). The lower end's ghost
        relation comes from the group's first rank, the upper end's from its last."""
        transpose = self._line_transpose
        _, nb, nc, n = lines.shape
        count = nb * nc
        cells = np.concatenate([lines.reshape(3, count, n), diag.reshape(1, count, n)])
        ends = [np.concatenate([np.broadcast_to(alpha[:, s], (count, 3)),
                                beta[:, s].reshape(3, count).T], axis=1) for s in (0, 1)]
        whole, faces, lower, upper = transpose.to_lines(cells, nu_face.reshape(count, n + 1),
                                                        *ends)
        c, N = whole.shape[1], transpose.length
        out = np.empty((3, 1, c, N))
        if c:
            _, d_inv, r_inv = self._whole_line_geometry
            whole_alpha = np.ascontiguousarray(np.stack([lower[0, :3], upper[0, :3]], axis=1))
            whole_beta = np.ascontiguousarray(
                np.stack([lower[:, 3:].T, upper[:, 3:].T], axis=1).reshape(3, 2, 1, c))
            kernels.implicit_lines(c * N, np.ascontiguousarray(whole[:3].reshape(3, 1, c, N)),
                                   np.ascontiguousarray(whole[3].reshape(1, c, N)),
                                   np.ascontiguousarray(faces.reshape(1, c, N + 1)), d_inv,
                                   r_inv, theta_dt, whole_alpha, whole_beta, out)
        return transpose.to_blocks(out.reshape(3, c, N)).reshape(3, nb, nc, n)

    def _line_boundary(self, m, face_shape):
        """Ghost relations ``u_g = alpha u_mirror + beta`` of the two faces of axis ``m``."""
        alpha = np.ones((3, 2))
        beta = np.zeros((3, 2) + tuple(face_shape))
        for s in range(2):
            bc = self.bcs.face(m, s)
            name = f"{'xyz'[m]}_{('lower', 'upper')[s]}"
            if isinstance(bc, Dirichlet):
                alpha[:, s] = -1.0
                beta[:, s] = 2.0 * self._face_values(bc.value, m, name)
            elif isinstance(bc, FreeSlip):
                alpha[m, s] = -1.0
            elif isinstance(bc, Neumann):
                width = self.grid.widths[m][0 if s == 0 else -1]
                beta[:, s] = width * self._face_values(bc.gradient, m, name)
        return alpha, beta

    def _drive_bulk(self, u, dt):
        """Uniform body force holding the superficial bulk velocity (``target_bulk_velocity``).

        The predictor already carries the force found at the previous step
        (``driving_force``); the remaining bulk deficit ``dm = U_target - <eps u*>`` is added
        to ``eps u*`` uniformly and ``rho dm / dt`` to the force, so that at a steady state
        the correction vanishes and the force equals the wall shear exactly."""
        if self.target_bulk_velocity is None:
            return
        a = self.drive_axis
        _, e_new = self._eps_pair()
        vol = self.grid.cell_volumes
        bulk = self._sum(float(np.sum((e_new * u.interior)[a] * vol))) \
            / self._sum(float(np.sum(vol)))
        dm = self.target_bulk_velocity - bulk
        if self.blocked is not None:  # on the fluid cells, so that the box mean gains dm
            dm *= self._sum(float(np.sum(vol))) / self._sum(self.blocked.fluid_volume)
            u.interior[a] += self.blocked.open * dm \
                / (e_new[0] if self.fluid_fraction is not None else 1.0)
        else:
            u.interior[a] += dm / (e_new[0] if self.fluid_fraction is not None else 1.0)
        self._drive_extra += self.rho * dm / dt
        self.driving_force = self.body_force.copy()
        self.driving_force[a] += self._drive_extra

    def _step_heun(self, dt):
        e_old, e_new = self._eps_pair()
        u0 = self.velocity
        deps = self._last_deps_dt = self._deps_dt(dt)
        t0 = time.perf_counter()
        diag = e_new + dt * self.drag_coefficient[None] / self.rho
        u1 = u0.copy("u1")
        u1.interior[...] = (e_old * u0.interior
                            + dt * (self._rhs(u0, self.face_velocity) - self._grad_p())) / diag
        self._fill_halo(u1, self.bcs)
        self.timings["momentum"] += time.perf_counter() - t0
        uf1 = self._project(u1, dt, deps)
        self._p.interior[0] += self._phi.interior[0]
        t0 = time.perf_counter()
        r1 = self._rhs(u1, uf1) - self._grad_p()
        u2 = u0.copy("velocity")
        u2.interior[...] = 0.5 * (e_old * u0.interior + diag * u1.interior + dt * r1) / diag
        self._drive_bulk(u2, dt)
        self._fill_halo(u2, self.bcs)
        self.timings["momentum"] += time.perf_counter() - t0
        self.face_velocity = self._project(u2, 0.5 * dt, None if deps is None else deps)
        self._p.interior[0] += 0.5 * self._phi.interior[0]
        self.velocity = u2

    def _project(self, u, dt, deps_dt=None):
        t0 = time.perf_counter()
        uf = self.projection(u, dt, self._phi, deps_dt)
        self._fill_halo(u, self.bcs)
        self.timings["pressure"] += time.perf_counter() - t0
        return uf

    # ------------------------------------------------------------------ checkpoint
    def state(self):
        """The solver state as a dict of arrays (for checkpoints; ``load_state`` restores
        it so that a restarted run continues bit for bit). On ranks (collective): the whole
        domain's state, as a serial solver of the whole grid holds it, on the root rank
        (None on the others; ``_gathered_state``), so that a checkpoint restarts on any
        rank count or on one process."""
        if self.face_velocity is None:
            self.set_velocity(self.velocity.interior.copy())
        if self.block is not None:
            return self._gathered_state()
        scalars = np.array([self.time, self.steps,
                            np.nan if self._dt_previous is None else self._dt_previous,
                            self._drive_extra])
        empty = np.zeros((0,))
        return {"velocity": self.velocity.data.copy(),
                "face_x": self.face_velocity[0].copy(), "face_y": self.face_velocity[1].copy(),
                "face_z": self.face_velocity[2].copy(), "pressure": self._p.data.copy(),
                "h_previous": empty if self._h_previous is None else self._h_previous.copy(),
                "eps": empty if self.fluid_fraction is None else self.fluid_fraction.copy(),
                "scalars": scalars}

    def _gathered_state(self):
        """The whole domain's ``state()`` on the root rank from every rank's block
        (collective): cell arrays with their halos and the face fluxes joined (a face or
        ghost between two blocks is held by both, with the same value)."""
        block = self.block
        velocity = block.gather_with_halo(self.velocity.data)
        pressure = block.gather_with_halo(self._p.data)
        faces = block.gather_faces(self.face_velocity)
        h = None if self._h_previous is None else block.gather(self._h_previous)
        eps = None if self.fluid_fraction is None else block.gather(self.fluid_fraction)
        if not block.is_root:
            return None
        scalars = np.array([self.time, self.steps,
                            np.nan if self._dt_previous is None else self._dt_previous,
                            self._drive_extra])
        empty = np.zeros((0,))
        return {"velocity": velocity, "face_x": faces[0], "face_y": faces[1],
                "face_z": faces[2], "pressure": pressure,
                "h_previous": empty if h is None else h, "eps": empty if eps is None else eps,
                "scalars": scalars}

    def _block_state(self, state):
        """This block's part of the whole domain's ``state`` (arrays with halos cut with
        their ghost layers, which across an interface are the neighbours' cells)."""
        block = self.block
        (x0, x1), (y0, y1), (z0, z1) = block.block
        part = dict(state)
        for key in ("velocity", "pressure"):
            part[key] = np.ascontiguousarray(state[key][:, x0:x1 + 2, y0:y1 + 2, z0:z1 + 2])
        for a, key in enumerate(("face_x", "face_y", "face_z")):
            cut = [slice(x0, x1), slice(y0, y1), slice(z0, z1)]
            cut[a] = slice(block.block[a][0], block.block[a][1] + 1)
            part[key] = np.ascontiguousarray(state[key][tuple(cut)])
        if state["h_previous"].size:
            part["h_previous"] = block.cells(state["h_previous"])
        if state["eps"].size:
            part["eps"] = block.cells(state["eps"])
        return part

    def load_state(self, state):
        """Restore a ``state()`` dict (same grid and configuration). On ranks: the whole
        domain's state (``state()`` of any rank count, or of a serial solver), given on
        every rank; each takes its block."""
        missing = [k for k in STATE_KEYS if k not in state]
        if missing:
            raise KeyError(f"fluid state lacks {missing}")
        if self.block is not None:
            shape = (3,) + tuple(n + 2 for n in self.whole_grid.shape)
            if state["velocity"].shape != shape:
                raise ValueError(f"fluid state velocity shape {state['velocity'].shape} "
                                 f"differs from the whole grid's {shape}")
            state = self._block_state(state)
        if state["velocity"].shape != self.velocity.data.shape:
            raise ValueError(f"fluid state velocity shape {state['velocity'].shape} differs "
                             f"from the grid's {self.velocity.data.shape}")
        self.velocity.data[...] = state["velocity"]
        self.face_velocity = [np.array(state[k]) for k in ("face_x", "face_y", "face_z")]
        self._p.data[...] = state["pressure"]
        h = state["h_previous"]
        self._h_previous = None if h.size == 0 else np.array(h)
        if state["eps"].size:
            self._store_fluid_fraction(state["eps"])
            self._eps_previous = self.fluid_fraction.copy()
            self._refresh_bcs()
        t, n, dtp, extra = state["scalars"]
        self.time, self.steps = float(t), int(n)
        self._drive_extra = float(extra)
        self.driving_force = self.body_force.copy()
        if self.target_bulk_velocity is not None:
            self.driving_force[self.drive_axis] += self._drive_extra
        self._dt_previous = None if np.isnan(dtp) else float(dtp)

    # ------------------------------------------------------------------ diagnostics
    def divergence(self):
        """Face-flux divergence ``sum_f U_f a_f / V`` [1/s], shape (nx, ny, nz); on the VANS
        path that of the superficial flux, ``sum_f eps_f U_f a_f / V``."""
        return self.projection.divergence(self.face_velocity)

    def continuity_residual(self):
        """``sum_f eps_f U_f a_f / V + d eps/dt`` of the last step [1/s] (zero to solver
        tolerance), shape (nx, ny, nz)."""
        r = self.divergence()
        return r if self._last_deps_dt is None else r + self._last_deps_dt

    def max_divergence(self, relative=False):
        """max |div U_f| [1/s]; with ``relative``, scaled by min(dx) / max|u| (dimensionless)."""
        d = self._max(float(np.max(np.abs(self.divergence()))))
        if relative:
            umax = self._max(float(np.max(np.abs(self.velocity.interior))))
            hmin = min(float(np.min(w)) for w in self.whole_grid.widths)
            d = d * hmin / umax if umax > 0.0 else d
        return d

    def energy_rates(self):
        """Rates of change of the kinetic energy ``0.5 sum |u|^2 V`` by each term of the
        discrete momentum equation at the present state [m^5/s^3] (per unit density; the
        incompressible path's inner products, ``sum_c V u . term``).

        Returns a dict: ``convection`` (``-sum V u . div(F u_f)``; zero to round-off for
        ``interpolation="mean"`` with divergence-free face fluxes, on any grid),
        ``diffusion`` (molecular and eddy viscosity, transpose part included; <= 0),
        ``pressure`` (``-sum V u . G p``, the cell gradient of the projection) and
        ``sources`` (``sum V u . (beta + s) / rho``, the body force and momentum source). The
        projection's own change of the energy within a step is not included (it is
        ``O(dt)`` per step; ``validation/channel-180`` measures it over steps).
        """
        u = self.velocity
        if self.face_velocity is None:
            self.set_velocity(u.interior.copy())
        self._fill_halo(u, self.bcs)
        nu_field = self._effective_viscosity(u)
        vol = self.grid.cell_volumes

        def rate(term):
            return self._sum(float(np.sum(np.sum(u.interior * term, axis=0) * vol)))

        out = {name: rate(self._terms(u, self.face_velocity, nu_field, None, diffuse,
                                      advect)[0])
               for name, diffuse, advect in (("convection", 0.0, 1.0),
                                             ("diffusion", 1.0, 0.0))}
        out["pressure"] = -rate(self._grad_p())
        out["sources"] = rate((self.driving_force[:, None, None, None]
                               + self.momentum_source) / self.rho)
        return out

    def kinetic_energy(self):
        """Volume-integrated kinetic energy per unit density 0.5 sum |u|^2 V [m^5/s^2]."""
        u = self.velocity.interior
        return 0.5 * self._sum(float(np.sum(np.sum(u * u, axis=0) * self.grid.cell_volumes)))

    def bulk_velocity(self, axis=0):
        """Volume-mean superficial velocity ``sum eps u_a V / sum V`` [m/s]."""
        e = 1.0 if self.fluid_fraction is None else self.fluid_fraction
        vol = self.grid.cell_volumes
        return self._sum(float(np.sum(e * self.velocity.interior[axis] * vol))) \
            / self._sum(float(np.sum(vol)))

    def plane_average(self, values, axis=1):
        """Area-weighted average of a cell field (..., nx, ny, nz) over planes normal to
        ``axis``; returns (..., n_axis)."""
        vol = self.grid.cell_volumes
        others = tuple(b for b in range(3) if b != axis)
        if self.block is not None:  # the whole grid's planes, on every rank
            return self.block.plane_sum(values * vol, axis) \
                / self.block.plane_sum(vol, axis)
        nd = np.ndim(values) - 3
        axes = tuple(nd + b for b in others)
        return np.sum(values * vol, axis=axes) / np.sum(vol, axis=others)

    def probe(self, points):
        """Velocity [m/s] and kinematic pressure at ``points`` (n, 3) [m], nearest cell
        centre (cell-averaged values; use ``coupling.interpolation`` for trilinear)."""
        if self.block is not None:
            raise ValueError("probe on ranks: the nearest cell may lie in another block; "
                             "gather the fields (solver.block.gather) and probe the whole grid")
        points = np.atleast_2d(np.asarray(points, dtype=np.float64))
        idx = []
        for a in range(3):
            c = self.grid.centers[a]
            i = np.clip(np.searchsorted(self.grid.faces[a], points[:, a]) - 1, 0, c.size - 1)
            idx.append(i)
        u = self.velocity.interior[:, idx[0], idx[1], idx[2]].T
        p = self._p.interior[0][idx[0], idx[1], idx[2]]
        return u, p

    def cfl(self, dt):
        """Advective CFL number max_cells dt sum_a |u_a| / dx_a [-]."""
        u = self.velocity.interior
        c = np.zeros(self.grid.shape)
        for a in range(3):
            shape = [1, 1, 1]
            shape[a] = -1
            c += np.abs(u[a]) / self.grid.widths[a].reshape(shape)
        return self._max(float(dt * np.max(c)))

    def diffusion_number(self, dt):
        """Explicit diffusion number ``max nu_e dt sum_{a explicit} 4 / dx_a^2`` [-] (the AB2
        limit is about 1)."""
        nu = self.nu + (self.eddy_viscosity if self.les is not None else 0.0)
        c = np.zeros(self.grid.shape)
        for a in range(3):
            if a == self.implicit_axis:
                continue
            shape = [1, 1, 1]
            shape[a] = -1
            c += 4.0 / self.grid.widths[a].reshape(shape) ** 2
        return self._max(float(dt * np.max(nu * c)))

