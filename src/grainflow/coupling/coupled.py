"""CFD-DEM time loop: the flow solver and the DEM engine joined by vertex weighting
(models.md 3, the dissertation's chapters 2 and 4).

One coupled step of ``dt = substeps * dt_p`` is one fluid step, or ``m`` fluid steps of
about ``substeps / m`` particle steps each where the flow is fast (fluid step control below);
each fluid step ``dt_f`` (models.md 3.4 / 3.6):

1. the fluid fraction ``eps^{n}`` of the particles (``coupling`` mapper, vertex weighting or
   the dual grid) is given to the flow solver (``full`` mode: VANS with
   ``d eps/dt = (eps^n - eps^{n-1}) / dt_f`` in the continuity equation; the other modes keep
   a single-phase fluid), with the particles' momentum exchange (``exchange`` below);
2. the fluid advances from ``u^n`` to ``u^{n+1}`` (``fluid.FlowSolver``);
3. the particles take ``substeps`` DEM steps; at each the fluid velocity is the linear
   interpolation in time between ``u^n`` and ``u^{n+1}`` at the sub-step midpoint, trilinearly
   interpolated to the particle centres (``substep_drag = "resample"``, the default: at the
   sub-step's positions, the drag law evaluated anew; ``"frozen"``: at the positions of the
   step's start, with the drag coefficient, eps_p and the buoyancy / pressure force of the
   step's start, ``coupling.fluid_force_kernel``), and the fluid force on a particle is

       model B:  F_p = beta_p V_p (u_p - v_p) / eps_p - rho_f V_p g      (drag + buoyancy)
       model A:  F_p = beta_p V_p (u_p - v_p) - V_p grad p               (p incl. hydrostatic)

   (``physics.dense_drag``: beta_p = beta / eps_s of the chosen law, the
   Gidaspow / Huilin-Gidaspow blend by default; eq. 2.3 of the dissertation for model B).
   The DEM adds the weight ``m g`` and the contacts. Each sub-step's forces are deposited
   (vertex weighting at the positions they act at) and averaged over the sub-steps for the
   next fluid step (step 1).

Momentum exchange (``exchange``):

* ``"implicit"`` (default): the drag is linearised in the cell fluid velocity with the
  implicit sink ``K u^{n+1}`` (``K = D[c_p]``, ``D`` the deposition,
  ``FlowSolver.drag_coefficient``), and the source makes the fluid receive the particles'
  reaction: ``s = D[c_p v_p - F_other] + filter(K u^n - D[c_p u_p^n])`` (``u_p`` the fluid
  velocity interpolated to the particle),
  so that at ``u^{n+1} = u^n`` the fluid gets exactly ``-sum_p F_p^n`` in total. Stable for
  any ``dt_f K / (eps rho)`` (dense and fixed beds). The correction (the difference between
  the sink on the cell velocity and the drag on the interpolated one) is applied through
  ``numerics.operators.conservative_filter`` (1/4, 1/2, 1/4 along each axis, its integral
  kept): unfiltered, its grid-scale part cancels the sink's damping of the odd-even fluid
  modes the particles cannot see, and the gas bubbling bed grew one in the freeboard and
  stopped by the fluid CFL at 0.34 s (filtered it runs on like the cell form). Tested in a
  sheared sediment bed: the fluid's force is minus the particles' to 1.2-2.7 % per step
  (the change of u, v, c_p over the step).
* ``"implicit-cell"``: the same sink with the source ``D[c_p v_p - F_other]`` only, the
  drag linearised about the *cell* velocity (the default before 32779ea, 2026-12-14). Where u
  varies inside the deposition stencil the fluid then does not get the particles' reaction: 0.3 %
  of the bed weight in the developed SSCP-I bed (single grid, gas; measured), but in the sediment
  channel the dual grid's 1.5 mm cells at the top of the bed spread K over the fast fluid above it:
  the fluid lost up to 3 x its driving force and the flow in the bed reversed after 0.25 s (13-15 %
  per step in the sheared-bed test).
* ``"explicit"``: the fluid receives exactly ``-dt_f sum_p <F_p>`` one step after the
  particles did (a one-step lag); ``P_fluid + P_particles - dt_f sum_p <F_p>^{last}`` is then
  conserved to round-off in a closed periodic box without gravity (``total_momentum``;
  tested). Stable only for ``dt_f K / (eps rho)`` below about 1.

Coupling modes (models.md 3.5; ``MODES``):

* ``full``: eps in the fluid equations and the drag source;
* ``partial``: single-phase fluid (eps = 1 in its equations) that receives the drag only
  (its full-volume weight already carries the particles' buoyancy, so the buoyancy, pressure
  gradient and point-force reactions are not given to it), eps still in the drag law;
* ``revised-partial-interstitial``: partial, the drag sees ``u / eps_p`` [OPEN variant 1];
* ``revised-partial-flux``: partial, the drag sees ``(u - (1 - eps_p) v_p) / eps_p`` [OPEN
  variant 2];
* ``one-way``: single-phase fluid without the particles' source.

Fluid step control (``numerics.time_stability``): AB2 with central advection amplifies the
grid-scale modes by ``|g(C)| - 1`` per step, 2.7 % at a CFL number C of 0.5 and 52 % at 1.
At the start of each coupled step the CFL number of the whole step is measured; where it
exceeds ``cfl_target`` (0.5) the step is split into ``m = ceil(C / cfl_target)`` fluid steps
(at most ``substeps``: one particle step each; the particle step itself is never changed),
the particle steps shared as evenly as integers allow. The run stops with
``InstabilityError`` (the simulation writes the state beside the last good checkpoint) only
when a fluid step ends above ``cfl_limit`` (1.0). The coupled step, the output schedules and
the particle-step count do not change; in a flow that stays below the target every coupled
step is one fluid step, as before the control existed.
"""

from __future__ import annotations

import time

import numpy as np

from grainflow.coupling.blocks import BlockDualGridMapper, BlockGridMapper, \
    block_conservative_filter
from grainflow.coupling.dual_grid import make_void_fraction_mapper
from grainflow.coupling.fluid_force_kernel import FluidForceKernel
from grainflow.coupling.point_forces import HISTORY_MODELS, LIFT_MODELS, PointForces, \
    any_point_force
from grainflow.dem.columns import DEM_COLUMNS
from grainflow.errors import InstabilityError
from grainflow.numerics.boundaries import BoundaryConditions, Inflow
from grainflow.numerics.grids import cell_plane_mean
from grainflow.numerics.operators import conservative_filter
from grainflow.numerics.time_stability import CFL_LIMIT, CFL_TARGET, fluid_cycles, \
    split_substeps
from grainflow.parallel.blocks import RanksOfBlock
from grainflow.physics.dense_drag import dense_drag_law, law_number
from grainflow.registry import choices

#: cost of one particle sub-step in fluid cell steps, for the blocks' split positions on
#: ranks (``CoupledModel.line_weights``): the developed SSCP-I bed on 2 threads spends 53 s per
#: simulated second on its 24,000 fluid cells and 474 s on the particles and the coupling
#: of its 92,948 beads at 10 sub-steps per fluid step (``benchmarks/coupled_ranks_cell_order``
#: developed_vs_threads), 474 / 929,480 over 53 / 24,000 = 0.23
PARTICLE_SUBSTEP_CELLS = 0.23
#: the share of a particle's cost that follows its listed pairs (``line_weights``): the
#: contact forces' 294 of the 524 s per simulated second of the particles and the coupling
#: in the same measurement (0.56), rounded down for the forces of the walls and the fluid
PAIR_SHARE = 0.5
#: coupled steps between two balance checks on ranks (``CoupledModel.rebalance_every``)
REBALANCE_EVERY = 100
#: load imbalance past which the blocks move (``CoupledModel.rebalance_above``) [-]
REBALANCE_ABOVE = 0.05
#: the least the moved splits must lower the imbalance by for a rebalance [-]
REBALANCE_GAIN = 0.02


def fluid_state(state):
    """The flow solver's part (``FlowSolver.state``) of a coupled ``state_dict``: its
    ``fluid.*`` entries without the prefix."""
    return {k[len("fluid."):]: v for k, v in state.items() if k.startswith("fluid.")}


FLUID_COLUMNS = ("fluid_kinetic_energy", "max_fluid_speed", "min_fluid_fraction",
                 "max_continuity_residual", "fluid_cfl", "fluid_cycles", "fluid_steps",
                 "pressure_iterations",
                 "fluid_force_x", "fluid_force_y", "fluid_force_z")
MODES = choices("coupling_mode", {
    "full": "eps in the fluid equations and the drag source (VANS)",
    "partial": "single-phase fluid that receives the drag only",
    "revised-partial-interstitial": "partial, the drag sees u / eps_p [OPEN variant 1]",
    "revised-partial-flux": "partial, the drag sees (u - (1 - eps_p) v_p) / eps_p [OPEN "
                            "variant 2]",
    "one-way": "single-phase fluid without the particles' source"})
PRESSURE_MODELS = choices("pressure_model", {
    "A": "fluid pressure gradient on the particles, k = eps in the fluid momentum",
    "B": "buoyancy on the particles, k = 1 (Gidaspow model B, the dissertation's)"})
EXCHANGES = choices("momentum_exchange", {
    "implicit": "drag sink K u^{n+1} with the reaction-correcting source (default)",
    "implicit-cell": "the sink about the cell velocity only",
    "explicit": "the particles' mean force one fluid step later, exactly conservative"})
SUBSTEP_DRAG = choices("substep_drag", {
    "resample": "the drag law at every sub-step's positions",
    "frozen": "drag coefficient and sampling positions of the fluid step's start"})


def default_particle_cell_size(radius, parcel_factor=1.0):
    """Default dual-grid cell size [m]: ``3 d / l``, three mean diameters of the original
    particles (``d = 2 mean(radius)`` of the particles or parcels, ``l`` the parcel factor).

    The dissertation's representative-particle runs kept the particle grid of the original
    particles (section 4.5: "the particle grid is mapped to three times the unscaled particle
    diameter"); 3 parcel diameters would smear the bed top of a sediment bed over twice the
    height at l = 2 (measured on 2026-12-21, b0df6a7: a porous lid of solids fraction 0.2 over a
    fixed bed and a backflow of 9-20 % of the clear flow inside it, docs/cfd-dem.md).
    """
    return 3.0 * 2.0 * float(np.mean(radius)) / float(parcel_factor)


class CoupledModel(RanksOfBlock):
    """A coupled CFD-DEM system.

    Parameters
    ----------
    flow : fluid.FlowSolver
        Built with an ``eps`` field for ``mode="full"`` and ``eps=None`` otherwise; its
        ``gravity`` should equal the DEM's (the fluid weight ``eps rho g``).
    dem : dem.model.DEMModel
        Its ``dt`` is the particle step ``dt_p``. On ranks (``flow`` built by
        ``FlowSolver.on_ranks``): a ``dem.distributed.DistributedDEM`` on the fluid's blocks
        (``blocks=flow.block``); the model then deposits and interpolates through
        ``coupling.blocks`` and its diagnostics are sums and extremes over the ranks
        (``cases.coupled_builder.build_coupled(config, comm=...)`` builds it).
    fluid_density : float
        rho_f [kg/m^3] (the flow solver's density).
    dynamic_viscosity : float
        mu_f [Pa s] (``rho_f nu``).
    substeps : int
        DEM steps per fluid step (``dt_f = substeps dt_p``).
    mode : str
        One of ``MODES``.
    drag_law : str
        A registered dense drag law (``grainflow list dense_drag_law``).
    pressure_model : "A" or "B"
        Must match the flow solver's.
    mapper : str or mapper object
        "single" (vertex weighting on the fluid grid) or "dual" (``particle_cell_size``).
    particle_cell_size : float or sequence of 3 float, optional
        Dual-grid cell size [m] (default 3 mean diameters of the *original* particles: with
        parcels 3 d_RP / l, not 3 d_RP, as the dissertation's l = 2 runs, section 4.5: "the
        particle grid is mapped to three times the unscaled particle diameter").
    min_fluid_fraction : float
        Lower clip of eps given to the fluid equations and the drag law [-].
    fixed_particles : bool
        Particles do not move (a fixed packed bed); the fluid still feels them.
    parcel_factor : float
        Representative particles of diameter l d (models.md 3.7): the drag coefficient is
        l^3 times that of one original particle of diameter d (the builder scales counts,
        diameters and stiffness).
    inflow_ramp_time : float
        The superficial velocity of every ``Inflow`` face of the flow solver is raised
        linearly from 0 to its value over this time [s] (``u_s(t) = min(1, t / T) u_s``, at
        the end of each fluid step), so that a packed bed is fluidized gradually instead of
        lifting as a plug; 0: full inflow from the start.
    substep_drag : {"frozen", "resample"}
        How the sub-steps see the fluid (step 3 of the module docstring): "frozen" evaluates
        the fused fluid-force pass once per fluid step (u^n at the step's start; u^{n+1}
        interpolated at the same points) and applies
        ``c_p (a_p u_p(t) + (b_p - 1) v_p) + F_other`` per sub-step; "resample" interpolates
        at the current positions and evaluates the drag law at every sub-step. With point
        forces (added mass, fluid stress, lift, history) the sub-steps always resample (they
        need the fluid-grid field of the sub-step).
    cfl_target : float
        CFL number each fluid step is kept below by splitting the coupled step [-]
        (``numerics.time_stability.CFL_TARGET``; at most ``cfl_limit``: equal to it, a step
        is split only where it would otherwise stop the run).
    cfl_limit : float
        CFL number past which the run stops [-] (``CFL_LIMIT``).
    rebalance_every : int
        On ranks: coupled steps between two checks of the blocks' balance (and one at the
        first step, also after a restart); 0 never (:meth:`rebalance`).
    rebalance_above : float
        On ranks: the fluid blocks' split positions move after the load
        (:meth:`line_weights`) when its imbalance ``max / mean - 1`` over the blocks exceeds
        this [-] and the moved splits lower it by at least ``REBALANCE_GAIN``.
    extra_diagnostics : callable, optional
        ``f(model) -> dict`` of more ``diagnostics()`` columns, named by ``f.columns``
        (``cases.sediment_channel.channel.ChannelDiagnostics``: u_b, q_star, C_f).
    """

    def __init__(self, flow, dem, fluid_density, dynamic_viscosity, substeps=1, mode="full",
                 drag_law="gidaspow-blend", pressure_model="B", mapper="single",
                 particle_cell_size=None, min_fluid_fraction=0.2, fixed_particles=False,
                 exchange="implicit", probes=None, parcel_factor=1.0,
                 extra_diagnostics=None, added_mass=False, fluid_stress=False, lift="none",
                 history_model="none", history_capacity=10000, added_mass_coefficient=0.5,
                 inflow_ramp_time=0.0, substep_drag="resample", cfl_target=CFL_TARGET,
                 cfl_limit=CFL_LIMIT, rebalance_every=REBALANCE_EVERY,
                 rebalance_above=REBALANCE_ABOVE):
        #: the keywords this model was built with (``rebalance`` builds it anew with them)
        self._arguments = {k: v for k, v in locals().items()
                           if k not in ("self", "flow", "dem", "__class__")}
        if mode not in MODES:
            raise ValueError(f"coupling.mode = {mode!r}: allowed {MODES}")
        if pressure_model not in PRESSURE_MODELS:
            raise ValueError(f"coupling.pressure_model = {pressure_model!r}: allowed 'A', 'B'")
        if (mode == "full") != (flow.fluid_fraction is not None):
            raise ValueError(f"coupling.mode = {mode!r} needs a flow solver built with "
                             f"{'an eps field' if mode == 'full' else 'eps=None'}")
        if flow.fluid_fraction is not None and flow.pressure_model != pressure_model:
            raise ValueError(f"coupling.pressure_model = {pressure_model!r} differs from the "
                             f"flow solver's {flow.pressure_model!r}")
        if exchange not in EXCHANGES:
            raise ValueError(f"coupling.exchange = {exchange!r}: allowed {EXCHANGES}")
        if substep_drag not in SUBSTEP_DRAG:
            raise ValueError(f"coupling.substep_drag = {substep_drag!r}: allowed {SUBSTEP_DRAG}")
        if int(substeps) < 1:
            raise ValueError(f"coupling.substeps = {substeps!r}: must be an integer >= 1")
        if not 0.0 < cfl_target <= cfl_limit:
            raise ValueError(f"coupling.cfl_target = {cfl_target!r} [-] with coupling.cfl_limit "
                             f"= {cfl_limit!r} [-]: allowed 0 < cfl_target <= cfl_limit")
        if not 0.0 < min_fluid_fraction < 1.0:
            raise ValueError(f"coupling.min_fluid_fraction = {min_fluid_fraction!r} [-]: "
                             f"allowed (0, 1)")
        dense_drag_law(drag_law)  # raises with a did-you-mean for unknown names
        self.point_forces = None  # extra per-particle forces (coupling.point_forces), off
        if any_point_force(added_mass, fluid_stress, lift, history_model) or \
                lift not in LIFT_MODELS or history_model not in HISTORY_MODELS:
            self.point_forces = PointForces(added_mass, fluid_stress, lift, history_model,
                                            history_capacity, added_mass_coefficient,
                                            pressure_model)
        self.flow, self.dem = flow, dem
        self.rho = float(fluid_density)
        self.mu = float(dynamic_viscosity)
        self.substeps = int(substeps)
        self.mode = mode
        self.drag_law = drag_law
        self.pressure_model = pressure_model
        self.min_fluid_fraction = float(min_fluid_fraction)
        self.fixed_particles = bool(fixed_particles)
        self.exchange = exchange
        self.frozen = substep_drag == "frozen" and self.point_forces is None
        p = dem.particles
        self.mapper_cell_size = particle_cell_size
        #: the fluid's block on ranks (``parallel.blocks.GridBlock``), None on one process
        self.block = getattr(flow, "block", None)
        if self.block is not None:
            if mapper == "dual" and particle_cell_size is None:  # the mean of every rank's
                total = self.block.sum(np.array([np.sum(p.radius), p.count], float))
                particle_cell_size = default_particle_cell_size(np.array([total[0] / total[1]]),
                                                                parcel_factor)
                self.mapper_cell_size = particle_cell_size
            if mapper == "single":
                mapper = BlockGridMapper(self.block)
            elif mapper == "dual":
                mapper = BlockDualGridMapper(self.block, particle_cell_size)
        if isinstance(mapper, str):
            if mapper == "dual" and particle_cell_size is None:
                particle_cell_size = default_particle_cell_size(p.radius, parcel_factor)
            mapper = make_void_fraction_mapper(mapper, flow.grid, flow.periodic,
                                               particle_cell_size)
            self.mapper_cell_size = particle_cell_size
        self.mapper = mapper
        self._kernel = FluidForceKernel(
            mapper, law_number(drag_law), self.rho, self.mu, parcel_factor, pressure_model,
            self.min_fluid_fraction, mode, dem.gravity)
        self.dt_fluid = self.substeps * dem.dt  # the coupled step
        self.cfl_target, self.cfl_limit = float(cfl_target), float(cfl_limit)
        self.cycles = 1  # fluid steps in the last coupled step
        self.fluid_steps = 0  # fluid steps since the start of the run
        self.cycle_substeps = self.substeps  # particle steps of the current fluid step
        self.cycle_dt = self.dt_fluid  # the current fluid step [s]
        self.fluid_force = np.zeros((p.count, 3))  # fluid force of the last sub-step [N]
        # source density [N/m^3] of the last step's mean force and its total [N], given to
        # the fluid at the next step (grids do not depend on the DEM's particle order)
        self.pending_source = np.zeros((3,) + tuple(flow.grid.shape))
        self.pending_total = np.zeros(3)
        self.pending_dt = self.dt_fluid  # the fluid step the pending source was collected in
        self.fluid_fraction = None
        self.time = 0.0
        self.steps = 0
        self.timings = {"fluid": 0.0, "coupling": 0.0, "dem": 0.0}
        self.probes = {str(k): np.asarray(v, float).reshape(3) for k, v in (probes or {}).items()}
        self.parcel_factor = float(parcel_factor)
        if not inflow_ramp_time >= 0.0:
            raise ValueError(f"fluid.inflow_ramp_time = {inflow_ramp_time!r} s: allowed >= 0")
        self.inflow_ramp_time = float(inflow_ramp_time)
        self._full_bcs = flow.user_bcs  # the boundary conditions at the end of the ramp
        if int(rebalance_every) < 0 or not rebalance_above >= 0.0:
            raise ValueError(f"parallel.rebalance_every = {rebalance_every!r} (coupled steps), "
                             f"parallel.rebalance_above = {rebalance_above!r} [-]: allowed an "
                             f"integer >= 0 and a number >= 0")
        self.rebalance_every = int(rebalance_every)
        self.rebalance_above = float(rebalance_above)
        self._balance_step = None  # the step of the last balance check (None: none yet)
        self.rebalances = 0  # moves of the blocks (``rebalance``) so far
        self.rebalance_seconds = 0.0  # their wall time [s]
        self.extra_diagnostics = extra_diagnostics
        self.COLUMNS = DEM_COLUMNS + FLUID_COLUMNS + tuple(f"p_{k}" for k in self.probes) \
            + tuple(getattr(extra_diagnostics, "columns", ()))
        self._update_fluid_fraction(initial=True)

    # ------------------------------------------------------------------ coupling terms
    def _update_fluid_fraction(self, initial=False):
        p = self.dem.particles
        eps = self.mapper.fluid_fraction(p.position, p.radius)
        self.fluid_fraction = np.clip(eps, self.min_fluid_fraction, 1.0)
        if self.mode == "full":
            self.flow.set_fluid_fraction(self.fluid_fraction, initial=initial)

    def _kernel_fields(self, u_field, grad_p=None):
        """The stacked fields the force kernel samples: u (3), eps (1) and, for model A, the
        kinematic pressure gradient (3), shape (4 or 7, nx, ny, nz)."""
        parts = [u_field, self.fluid_fraction[None]]
        if self.pressure_model == "A" and grad_p is not None:
            parts.append(grad_p)
        return np.concatenate(parts)

    def particle_forces(self, u_field, grad_p=None):
        """Fluid force on every particle [N], shape (N, 3), for the cell velocity ``u_field``
        ((3, nx, ny, nz) [m/s]) and, for model A, the kinematic pressure gradient
        ``grad_p`` ((3, nx, ny, nz) [m/s^2]): drag plus buoyancy (B) or pressure-gradient
        force (A) in one fused pass (``coupling.fluid_force_kernel``), then the point forces.
        The drag part, the slip ``u_d - v`` and ``c_p`` stay in ``self._kernel``."""
        p = self.dem.particles
        force = self._kernel(p.position, p.velocity, p.radius,
                             self._kernel_fields(u_field, grad_p))
        if self.point_forces is not None:  # added mass, fluid stress, lift, history
            force = force + self.point_forces.forces(self, u_field, self._kernel.slip, force)
        return force

    def _implicit_exchange(self):
        """Fluid sink ``K u^{n+1}`` (``K = D[c_p a_p]``, ``D`` the deposition: vertex
        weighting or the dual grid) and source from the fused pass just run at the step's
        start (the kernel's ``force``, ``drag``, ``coefficient``, ``fluid_fraction``),
        deposited in one pass; ``F_p = c_p (a u + b v_p - v_p) + F_other`` (``a, b`` of the
        coupling mode, ``fluid_force_kernel._mode_weights``). ``"implicit-cell"``: source
        ``D[c_p (1 - b) v_p - F_other]``; ``"implicit"``: plus the conservatively filtered
        correction ``K u^n - D[c_p a_p u_p^n]``, the sink on the cell velocity minus the
        drag on the interpolated one (``u_p^n`` the kernel's ``fluid_velocity``; module
        docstring). Full coupling gives the fluid all of ``F_p`` (with the point forces'
        exchange force), the partial modes the drag only."""
        flow, p = self.flow, self.dem.particles
        kernel = self._kernel
        corrected = self.exchange == "implicit"
        full = self.mode == "full"
        # F_p = c a u - c (1 - b) v + F_other: sink c a, source c (1 - b) v - F_other, with
        # F_other = force - drag (buoyancy (B) or pressure-gradient force (A)) for full
        # coupling; the partial modes give the single-phase fluid the drag only
        values = kernel.exchange_values(p.velocity, full, corrected)
        if full and self.point_forces is not None:  # last step's mean extra forces, explicit
            values[:, 1:4] -= self.point_forces.exchange_force(self.dem)
        density = self.mapper.deposit_density(p.position, values)
        flow.set_momentum_exchange(density[1:4], drag_coefficient=density[0])
        if corrected:  # + filter(K u^n - D[c a u_p^n]): the fluid gets the reaction
            correction = density[0][None] * flow.velocity.interior - density[4:]
            if self.block is None:
                filtered = conservative_filter(correction, flow.grid.cell_volumes,
                                               flow.periodic)
            else:
                filtered = block_conservative_filter(self.block, correction,
                                                     flow.grid.cell_volumes)
            flow.add_momentum_source(filtered)

    def _ramp_inflow(self):
        """Scale the Inflow faces for the coming step (``inflow_ramp_time``)."""
        if self.time >= self.inflow_ramp_time:
            if self.flow.user_bcs is not self._full_bcs:
                self.flow.set_boundary_conditions(self._full_bcs)
            return
        scale = min(1.0, (self.time + self.cycle_dt) / self.inflow_ramp_time)
        faces = {}
        for name in ("x_lower", "x_upper", "y_lower", "y_upper", "z_lower", "z_upper"):
            bc = getattr(self._full_bcs, name)
            if isinstance(bc, Inflow):
                bc = Inflow(scale * np.asarray(bc.superficial_velocity, float))
            faces[name] = bc
        self.flow.set_boundary_conditions(BoundaryConditions(**faces))

    def _pressure_gradient(self):
        """Kinematic gradient of the total pressure (with its hydrostatic part g) [m/s^2]."""
        return self.flow.total_pressure_gradient()

    # ------------------------------------------------------------------ stepping
    def step(self):
        """One coupled step: ``substeps`` particle steps in ``self.cycles`` fluid steps, one
        unless the flow is too fast for a single one (module docstring, fluid step control).
        """
        self._check_balance()
        start = self.time
        self.cycles = fluid_cycles(self.flow.cfl(self.dt_fluid), self.substeps,
                                   self.cfl_target, self.cycles)
        for substeps in split_substeps(self.substeps, self.cycles):
            self._fluid_step(substeps)
        self.time = start + self.dt_fluid
        self.steps += 1
        return self

    # ------------------------------------------------------------------ balance on ranks
    def line_weights(self):
        """The cost of each grid line of each axis of the whole fluid grid, in fluid cell
        steps (collective, the same on every rank): the line's cells plus, for every
        particle whose centre lies in it, ``PARTICLE_SUBSTEP_CELLS`` x ``substeps`` x
        ``(1 - PAIR_SHARE + PAIR_SHARE n_i / mean(n))``, ``n_i`` its listed pairs
        (``DistributedDEM.listed_pairs``; the pair pass's cost follows them, so a particle
        of the dense bed weighs more than one in a bubble).

        Returns
        -------
        list of 3 arrays
            ``w[a][i]`` for grid line ``i`` of axis ``a`` [cell steps per fluid step].
        """
        whole = self.block.whole
        position = self.dem.wrapped(self.dem.particles.position)
        listed = self.dem.listed_pairs().astype(np.float64)
        mean = self.block.sum(np.array([listed.sum(), listed.size], np.float64))
        share = PAIR_SHARE * listed / (mean[0] / mean[1]) if mean[0] > 0.0 \
            else np.full(listed.size, PAIR_SHARE)
        load = PARTICLE_SUBSTEP_CELLS * self.substeps * (1.0 - PAIR_SHARE + share)
        sums = []
        for a in range(3):
            faces = np.asarray(whole.faces[a])
            line = np.clip(np.searchsorted(faces, position[:, a], side="right") - 1, 0,
                           faces.size - 2)
            sums.append(np.bincount(line, load, minlength=faces.size - 1))
        # float64 on every rank (a rank without particles gets an int64 bincount)
        total = self.block.sum(np.concatenate(sums).astype(np.float64))
        shape = whole.shape
        weights, start = [], 0
        for a in range(3):
            cells = float(np.prod([shape[b] for b in range(3) if b != a]))
            weights.append(cells + total[start:start + shape[a]])
            start += shape[a]
        return weights

    def _check_balance(self):
        """On ranks, every ``rebalance_every`` coupled steps (and at the first): move the
        split positions after the load (:meth:`rebalance`) when its imbalance exceeds
        ``rebalance_above`` and moved splits lower it by ``REBALANCE_GAIN`` or more. Not
        with point forces (their per-particle history is not part of the state)."""
        block = self.block
        if block is None or self.rebalance_every == 0 or self.point_forces is not None:
            return
        if self._balance_step is not None and \
                self.steps - self._balance_step < self.rebalance_every:
            return
        self._balance_step = self.steps
        weights = self.line_weights()
        now = block.decomposition.slab_imbalance(weights)
        if now <= self.rebalance_above:
            return
        candidate = block.decomposition_of(block.whole.shape, block.periodic, block.size,
                                           block.decomposition.dims, weights)
        if candidate.slab_imbalance(weights) <= now - REBALANCE_GAIN:
            self.rebalance(weights)

    def rebalance(self, line_weights):
        """Move the fluid blocks' split positions to cut ``line_weights`` into equal parts
        (``parallel.blocks.GridBlock``), the particles following their blocks (collective).

        As a restart on the same rank count: the whole state (``state_dict``) is handed to
        every rank, the solver and the particles are built on the new blocks and continue
        from it; the results differ from those on the old blocks by round-off (the sums run
        in another order). Timers and counters carry on."""
        start = time.perf_counter()
        block = self.block
        state = block.comm.bcast(self.state_dict())
        timings = (dict(self.timings), dict(self.flow.timings))
        rebalances, seconds = self.rebalances + 1, self.rebalance_seconds
        flow = self.flow.on_weighted_blocks(line_weights)
        dem = self.dem.on_blocks(flow.block, state)
        self.__init__(flow, dem, **self._arguments)
        flow.load_state(fluid_state(state))
        self._load_coupling_state(state)
        self.timings.update(timings[0])
        flow.timings.update(timings[1])
        self.rebalances = rebalances
        self._balance_step = self.steps
        self.rebalance_seconds = seconds + time.perf_counter() - start

    def _fluid_step(self, substeps):
        """One fluid step of ``substeps`` particle steps (steps 1-3 of the module docstring).
        """
        flow, dem = self.flow, self.dem
        p = dem.particles
        self.cycle_substeps, self.cycle_dt = substeps, substeps * dem.dt
        t0 = time.perf_counter()
        if self.inflow_ramp_time > 0.0:
            self._ramp_inflow()
        self._update_fluid_fraction()
        grad_p = self._pressure_gradient() if self.pressure_model == "A" else None
        implicit = self.mode != "one-way" and self.exchange != "explicit"
        if implicit or self.frozen:  # the fused pass at (x^n, v^n) with u^n (its outputs
            # feed the implicit exchange and the frozen state)
            self._kernel(p.position, p.velocity, p.radius,
                         self._kernel_fields(flow.velocity.interior, grad_p))
            frozen = self._kernel.frozen_start() if self.frozen else None
        if implicit:
            self._implicit_exchange()
        elif self.mode != "one-way":  # the impulse of the last fluid step's sub-steps
            flow.set_momentum_exchange(-self.pending_source * (self.pending_dt / self.cycle_dt))
        self.timings["coupling"] += time.perf_counter() - t0
        t0 = time.perf_counter()
        u_old = flow.velocity.interior.copy()
        flow.step(self.cycle_dt)
        u_new = flow.velocity.interior
        self.timings["fluid"] += time.perf_counter() - t0
        if self.pressure_model == "A":
            grad_p = self._pressure_gradient()
        self.pending_source = np.zeros_like(self.pending_source)
        self.pending_total = np.zeros(3)
        self.pending_dt = self.cycle_dt
        t0 = time.perf_counter()
        kernel = self._kernel
        if self.frozen:  # u^{n+1} and F_other (model A: G^{n+1}) at the step's start;
            # the DEM carries the state through its re-sorts of the particles
            dem.carried["coupling.frozen"] = kernel.frozen_end(
                frozen, p.position, p.radius, self._kernel_fields(u_new, grad_p))
        elif self.point_forces is None:  # sample u^n and u^{n+1} once, blend per sub-step
            s_old = kernel.samples(self._kernel_fields(u_old, grad_p))
            s_new = kernel.samples(self._kernel_fields(u_new, grad_p))
            buffer = np.empty_like(s_old[0])
        self.timings["coupling"] += time.perf_counter() - t0
        for s in range(substeps):
            t0 = time.perf_counter()
            p = dem.particles  # (on ranks a rebuild replaces the owned rows)
            frac = (s + 0.5) / substeps
            if self.frozen:
                force = kernel.substep(p.velocity, dem.carried["coupling.frozen"], frac,
                                       with_drag=self.exchange == "explicit")
            elif self.point_forces is None:
                force = kernel.evaluate(p.position, p.velocity, p.radius,
                                        kernel.blend(s_old, s_new, frac, buffer))
            else:  # the point forces need the fluid-grid field of the sub-step
                force = self.particle_forces(u_old + frac * (u_new - u_old), grad_p)
            if self.exchange == "explicit":  # deposit where the force acts (before the move)
                reaction = force if self.mode == "full" else self._kernel.drag
                self.pending_source += self.mapper.deposit_force(p.position, reaction) \
                    / substeps
                self.pending_total += np.sum(reaction, axis=0) / substeps
            self.timings["coupling"] += time.perf_counter() - t0
            t0 = time.perf_counter()
            if not self.fixed_particles:
                dem.external_force = force
                dem.step()
            self.timings["dem"] += time.perf_counter() - t0
        # the force of the last sub-step, row by row as the particles are now (the DEM
        # re-sorts, and on ranks migrates, its particles with their external force)
        self.fluid_force = np.array(force if self.fixed_particles else dem.external_force)
        self.time += self.cycle_dt
        self.fluid_steps += 1
        self._check_fluid()

    def _check_fluid(self):
        u = self.flow.velocity.interior
        if not np.all(np.isfinite(u)):
            bad = np.argwhere(~np.isfinite(u))[0]
            raise InstabilityError(
                f"fluid velocity is not finite in cell {tuple(int(i) for i in bad[1:])} at "
                f"t = {self.time:.6g} s (coupled step {self.steps}); reduce time.dt "
                f"(fluid dt = {self.cycle_dt:.3g} s)", -1, "nan")
        cfl = self.flow.cfl(self.cycle_dt)
        if cfl > self.cfl_limit:
            raise InstabilityError(
                f"fluid CFL number {cfl:.3g} > coupling.cfl_limit = {self.cfl_limit:g} at t = "
                f"{self.time:.6g} s with the coupled step split into {self.cycles} fluid "
                f"step(s) of at most coupling.substeps = {self.substeps}; reduce time.dt "
                f"(fluid dt = {self.cycle_dt:.3g} s)", -1, "cfl")

    def run(self, steps):
        for _ in range(int(steps)):
            self.step()
        return self

    # ------------------------------------------------------------------ diagnostics
    def total_momentum(self):
        """``P_fluid + P_particles - dt_f sum <F_p>`` [kg m/s] (module docstring): the fluid
        momentum ``rho sum eps u V``, the particles' ``sum m v``, and the exchange the fluid
        will receive at the next step."""
        flow = self.flow
        e = 1.0 if flow.fluid_fraction is None else flow.fluid_fraction
        vol = flow.grid.cell_volumes
        fluid = self.rho * np.sum(e * flow.velocity.interior * vol, axis=(1, 2, 3))
        p = self.dem.particles
        particles = np.sum(p.mass[:, None] * p.velocity, axis=0)
        fluid, particles = self.global_sum(fluid), self.global_sum(particles)
        pending = 0.0 if self.mode == "one-way" or self.exchange == "implicit" else \
            self.pending_dt * self.global_sum(self.pending_total)
        return fluid + particles - pending

    def global_sum(self, value):
        """The sum of ``value`` (a number or an array, element by element) over the ranks;
        the value itself on one process (collective on ranks)."""
        return value if self.block is None else self.block.sum(value)

    def global_max(self, value):
        """The largest ``value`` (element by element) over the ranks (collective)."""
        return value if self.block is None else self.block.max(value)

    def pressure(self):
        """Pressure [Pa] on the cells, with the hydrostatic part (``total_pressure``)."""
        return self.rho * self.flow.total_pressure

    def plane_pressure(self, axis, position):
        """Pressure [Pa] (``pressure``) averaged over the cell layer normal to ``axis`` that
        contains ``position`` [m], weighted by the cells' face areas
        (``numerics.grids.cell_plane_mean``)."""
        return cell_plane_mean(self.pressure(), self.flow.grid, axis, position)

    # ------------------------------------------------------------------ run-loop interface
    @property
    def particles(self):
        return self.dem.particles

    @property
    def particle_count(self):
        """Particles of the whole model (every rank's)."""
        return self.dem.particles.count if self.block is None else self.dem.particle_count

    def work_per_step(self):
        """``(particles x sub-steps, "particle-steps")``: the progress rate's unit."""
        return self.particle_count * self.substeps, "particle-steps"

    def snapshot_arrays(self):
        """Every particle's fields ordered by ident (collective on ranks: on the root
        rank, None on the others)."""
        if self.block is not None:
            return self.dem.snapshot_arrays()
        return self.dem.particles.by_ident()

    @property
    def dt(self):
        """The fluid (outer) step [s]."""
        return self.dt_fluid

    @property
    def step_count(self):
        return self.steps

    @property
    def timers(self):
        return {**self.timings, **{f"dem.{k}": v for k, v in self.dem.timers.items()},
                **{f"fluid.{k}": v for k, v in self.flow.timings.items()}}

    def summary_figures(self):
        """summary.json entries of a run on ranks (none on one process): the blocks' split
        positions at the end [cells], their moves (``rebalance``) and the moves' wall time
        [s]."""
        if self.block is None:
            return {}
        return {"splits": [list(v) for v in self.block.decomposition.splits],
                "rebalances": self.rebalances, "rebalance_seconds": self.rebalance_seconds}

    def diagnostics(self):
        """DEM diagnostics plus fluid scalars and probe pressures (``COLUMNS``)."""
        out = dict(self.dem.diagnostics())
        out["time"], out["step"] = self.time, self.steps
        flow = self.flow
        u = flow.velocity.interior
        info = flow.pressure_solve_info
        residual = float(np.max(np.abs(flow.continuity_residual()))) \
            if flow.face_velocity is not None else 0.0
        peaks = self.global_max(np.array([float(np.sqrt(np.max(np.sum(u * u, axis=0)))),
                                          -float(np.min(self.fluid_fraction)), residual]))
        out.update({
            "fluid_kinetic_energy": self.rho * flow.kinetic_energy(),
            "max_fluid_speed": float(peaks[0]),
            "min_fluid_fraction": -float(peaks[1]),
            "max_continuity_residual": float(peaks[2]),
            "fluid_cfl": flow.cfl(self.cycle_dt),
            "fluid_cycles": self.cycles,
            "fluid_steps": self.fluid_steps,
            "pressure_iterations": int(info.get("iterations", 0))})
        # the fluid's force on all particles at the last sub-step [N] (drag and buoyancy /
        # pressure-gradient force and the point forces): with contact_force_* and the weight,
        # the particles' momentum budget
        out.update(zip(("fluid_force_x", "fluid_force_y", "fluid_force_z"),
                       (float(f) for f in self.global_sum(self.fluid_force.sum(axis=0)))))
        if self.probes:
            names = list(self.probes)
            points = np.stack([self.probes[k] for k in names])
            if self.block is None:
                values = self.mapper.interpolate(self.pressure(), points).reshape(-1)
            else:  # each probe read by the rank whose block holds it, then shared
                mine = self.block.holds(points)
                values = np.zeros(len(names))
                values[mine] = self.mapper.interpolate(self.pressure(),
                                                       points[mine]).reshape(-1)
                values = self.block.sum(values)
            out.update({f"p_{k}": float(v) for k, v in zip(names, values)})
        # e.g. cases.sediment_channel.channel.ChannelDiagnostics
        if self.extra_diagnostics is not None:
            out.update(self.extra_diagnostics(self))
        return out

    def fluid_fields(self):
        """Cell fields for the fluid snapshot file: velocity [m/s], pressure [Pa], fluid
        fraction [-]. On ranks (collective): the whole grid's fields on the root rank, None
        on the others."""
        fields = {"velocity": self.flow.velocity.interior.copy(), "pressure": self.pressure(),
                  "fluid_fraction": self.fluid_fraction.copy()}
        if self.block is None:
            return fields
        whole = {k: self.block.gather(v) for k, v in fields.items()}
        return whole if self.block.is_root else None

    def state_dict(self):
        """DEM state, fluid state (``fluid.*``) and the coupling's pending exchange. On
        ranks (collective): the whole model's state as the serial model holds it (the
        particles by ident, the fields of the whole grid; ``_coupling_arrays``) on the root
        rank, None on the others, so that a checkpoint continues on any rank count."""
        particles = self.dem.state_dict()
        fluid = self.flow.state()
        coupling = self._coupling_arrays()
        if particles is None:  # not the root rank
            return None
        state = dict(particles)
        state.update({f"fluid.{k}": v for k, v in fluid.items()})
        state.update({f"coupling.{k}": v for k, v in coupling.items()})
        state.update({"coupling.counters": np.array([self.steps, self.cycles,
                                                     self.fluid_steps]),
                      "coupling.pending_dt": np.array([self.pending_dt]),
                      "coupling.time": np.array([self.time])})
        return state

    def _coupling_arrays(self):
        """The pending exchange, the fluid fraction and the last fluid force on the
        particles; on ranks (collective) the whole grid's cell arrays and every particle's
        force in the order of idents (that of ``DistributedDEM.state_dict``) on the root
        rank, the pending total summed."""
        arrays = {"pending_source": self.pending_source, "pending_total": self.pending_total,
                  "fluid_fraction": self.fluid_fraction, "fluid_force": self.fluid_force}
        if self.block is None:
            return arrays
        block = self.block
        arrays = {"pending_source": block.gather(self.pending_source),
                  "fluid_fraction": block.gather(self.fluid_fraction),
                  "pending_total": block.sum(self.pending_total)}
        pieces = block.comm.gather((np.array(self.dem.particles.ident), self.fluid_force),
                                   root=0)
        if pieces is not None:
            ident = np.concatenate([piece[0] for piece in pieces])
            force = np.concatenate([piece[1] for piece in pieces]).reshape(-1, 3)
            arrays["fluid_force"] = force[np.argsort(ident, kind="stable")]
        return arrays

    def load_state_dict(self, state):
        """Continue from ``state_dict()`` of any rank count (or of the serial model): on
        ranks every rank takes its block's cells and its particles' forces by ident."""
        self.dem.load_state_dict(state)
        self.flow.load_state(fluid_state(state))
        self._load_coupling_state(state)
        self._balance_step = None  # a restart checks the balance at its first step

    def _load_coupling_state(self, state):
        """The coupling's part of ``load_state_dict``."""
        self.pending_source = np.array(state["coupling.pending_source"])
        self.pending_total = np.array(state["coupling.pending_total"])
        self.fluid_fraction = np.array(state["coupling.fluid_fraction"])
        self.fluid_force = np.array(state["coupling.fluid_force"])
        if self.block is not None:
            block = self.block
            self.pending_source = block.cells(self.pending_source)
            self.fluid_fraction = block.cells(self.fluid_fraction)
            if not block.is_root:  # the sum over the ranks is the saved total
                self.pending_total = np.zeros_like(self.pending_total)
            ident = np.asarray(state["particles.ident"])
            order = np.argsort(ident, kind="stable")
            rows = order[np.searchsorted(ident[order], self.dem.particles.ident)]
            self.fluid_force = self.fluid_force[rows]
        counters = state["coupling.counters"]
        self.steps = int(counters[0])
        self.cycles = int(counters[1]) if len(counters) > 1 else 1  # older checkpoints
        self.fluid_steps = int(counters[2]) if len(counters) > 2 else self.steps
        self.pending_dt = float(state["coupling.pending_dt"][0]) \
            if "coupling.pending_dt" in state else self.dt_fluid
        self.time = float(state["coupling.time"][0])
