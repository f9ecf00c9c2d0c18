"""Run under ``mpiexec -n N``: the decomposed flow solver (``FlowSolver.on_ranks``) against
the serial solver, for every decomposition of N ranks that the case allows.

Cases (each from one perturbed start, the same on every rank):

* ``channel``: a plane channel, periodic in x and z, no-slip walls in y on a wall-refined
  grid, held at a bulk velocity, Vreman subgrid viscosity, AB2/CN with the implicit axis y
  (split as any other: its lines are solved whole on the ranks of a line group,
  ``parallel.lines``);
* ``dynamic`` and ``dynamic-planes``: the channel with the dynamic Smagorinsky model, its
  coefficient local or averaged over the x-z planes (the model's two-cell stencil across
  block faces, ``les.BlockDynamicSmagorinsky``; the plane sums over the ranks);
* ``box``: the same channel with the explicit Heun scheme and no subgrid model, so every
  axis may be split (walls between blocks, a stretched axis cut);
* ``damped-box``: the box with the Smagorinsky model and van Driest damping (A+ = 26): a
  block away from a wall takes the wall cells' friction velocity of its wall-normal lines
  from the block at the wall (``les.wall_friction_velocity``);
* ``rib`` and ``rib-box``: the channel (AB2/CN, Vreman) and the box (Heun, every axis
  split) with a solid rib on the lower wall and a block in the upper half, cut by the block
  faces (``fluid.solids``: the neighbours' solid cells across a block face,
  ``FlowSolver._blocked_cells``);
* ``duct``: an inflow at x = 0 ramped up step by step (``set_boundary_conditions`` with the
  whole domain's conditions), an outflow at x = L (the global outflow balance), walls in y,
  periodic z, AB2/CN;
* ``vans-b`` and ``vans-a``: the duct with a fluid fraction (pressure models B and A) whose
  dip of 0.35 travels through the duct, set anew every step (the face means across block
  faces, the continuity source d eps/dt in the pressure equation and the outflow balance).

Half way each decomposed run writes its checkpoint (``FlowSolver.state()``: the whole
domain's state on rank 0), which is compared with the serial solver's, array by array, and
continued by a solver of the next allowed decomposition (``load_state``) and, for the first
decomposition, by a serial solver. After STEPS steps
the gathered velocity and pressure are compared with the serial run's, relative to the
largest velocity and pressure. They differ by the pressure solve: the
decomposed CG reaches the same tolerance by other iterations. Prints "ok <cases> max
velocity difference <e>, pressure <e>" on rank 0.
"""

import sys

import numpy as np

from grainflow.fluid.solver import FlowSolver
from grainflow.numerics.boundaries import BoundaryConditions, Dirichlet, Inflow, Outflow, \
    Periodic
from grainflow.numerics.grids import Geometric, StructuredGrid, Tanh, Uniform
from grainflow.parallel.communicator import MPICommunicator
from grainflow.parallel.decomposition import all_dims

from _guard import run_checked  # tests/mpi/_guard.py

STEPS = 12
#: relative bounds: measured at most 3.5e-11 (velocity) and 2.4e-10 (pressure) on 1-4
#: ranks, set by the pressure tolerance 1e-10 of both solves; bounds 10 x those
VELOCITY_BOUND = 3.3e-10
PRESSURE_BOUND = 2.4e-9


def grid():
    # stretched along x and y, 13 cells in y: no block face is a mirror plane of the grid,
    # so the ghost geometry across a block face is the whole grid's only if taken from it
    return StructuredGrid.stretched(Geometric(0.0, 12, 1.05, upper=2.0),
                                    Tanh(0.0, 1.0, 13, 2.0),
                                    Uniform(0.0, 1.0, 8))


def start(g):
    rng = np.random.default_rng(3)
    y = g.centers[1][None, :, None]
    u = np.zeros((3,) + g.shape)
    u[0] = 1.5 * 4.0 * y * (1.0 - y)
    u += 0.2 * rng.standard_normal(u.shape) * (y * (1.0 - y))
    return u


def fluid_fraction(g, step):
    """The travelling dip of the VANS cases at ``step`` (whole grid)."""
    x, y, z = np.meshgrid(*g.centers, indexing="ij")
    centre = 0.5 + 0.05 * step
    return 1.0 - 0.35 * np.exp(-((x - centre) ** 2 + (y - 0.5) ** 2 + (z - 0.4) ** 2) / 0.08)


def duct_conditions(inflow=1.0):
    """The duct's whole-domain conditions with the inflow ``inflow`` [m/s]."""
    return BoundaryConditions.from_axes((Inflow((inflow, 0.0, 0.0)), Outflow()),
                                        Dirichlet((0.0, 0.0, 0.0)), Periodic())


def case_options(name):
    if name in ("duct", "vans-b", "vans-a"):
        options = {"boundary_conditions": duct_conditions(), "kinematic_viscosity": 2e-3}
        if name != "duct":
            options.update(fluid_fraction=1.0, pressure_model=name[-1].upper())
        return options
    options = {"periodic": (True, False, True), "kinematic_viscosity": 1e-3,
               "target_bulk_velocity": 1.0}
    if name == "channel":
        options.update(les="vreman")
    elif name == "dynamic":
        options.update(les="dynamic-smagorinsky")
    elif name == "dynamic-planes":
        options.update(les="dynamic-smagorinsky", les_options={"average_axes": (0, 2)})
    elif name in ("rib", "rib-box"):
        options.update(blocked=solids(grid()))
        options.update(les="vreman") if name == "rib" else options.update(time_scheme="heun")
    elif name == "damped-box":
        options.update(time_scheme="heun", les="smagorinsky",
                       les_options={"van_driest_a_plus": 26.0})
    else:
        options.update(time_scheme="heun")
    return options


def solids(g):
    """The rib cases' solid cells: a rib on the lower wall (x cells 2-5, y 0-3, every z), a
    block in the upper half (x 8-10, y 7-8, z 4-5) and one against the periodic x and z
    faces (x 0-1, y 10-11, z 0). Their faces lie on the block faces of the 2-4 rank
    splits of the grid (x at 6 and 8, y at 4, 7 and 9, z at 4 and 6) and across the
    periodic wraps, where a block sees the solid face only through its neighbour's cells."""
    mask = np.zeros(g.shape, bool)
    mask[2:6, 0:4, :] = True
    mask[8:11, 7:9, 4:6] = True
    mask[0:2, 10:12, 0:1] = True
    return mask


def allowed(name, dims):
    return True  # every case runs on every decomposition (the implicit axis split too)


def start_solver(solver, name, u0, cells=lambda values: values):
    if name.startswith("vans"):
        solver.set_fluid_fraction(cells(fluid_fraction(grid(), 0)), initial=True)
    solver.set_velocity(cells(u0))


def run(solver, name, cells=lambda values: values, steps=range(STEPS), dt=2e-3):
    for step in steps:
        if name == "duct":  # the inflow ramped up, as the coupled run's inflow_ramp_time
            solver.set_boundary_conditions(duct_conditions(min(1.0, 0.5 + 0.1 * step)))
        if name.startswith("vans"):
            solver.set_fluid_fraction(cells(fluid_fraction(grid(), step + 1)))
        solver.step(dt)


def compare_states(state, serial, label):
    """Every array of the gathered checkpoint against the serial solver's: shapes equal,
    values within the bounds (relative to the largest serial value), the scalars equal."""
    inner = (slice(None),) + (slice(1, -1),) * 3  # the pressure halo is refilled before use
    for key, ref in serial.items():
        got = state[key]
        if got.shape != ref.shape:
            raise AssertionError(f"{label}: {key} shape {got.shape} != {ref.shape}")
        if key == "pressure":
            got, ref = got[inner], ref[inner]
        bound = PRESSURE_BOUND if key == "pressure" else VELOCITY_BOUND
        if key == "scalars":  # time, steps, last dt equal; the bulk-driving force [N/m^3]
            # from global sums, to round-off
            if not np.array_equal(got[:3], ref[:3], equal_nan=True) or \
                    abs(got[3] - ref[3]) > VELOCITY_BOUND * max(abs(ref[3]), 1.0):
                raise AssertionError(f"{label}: scalars {got.tolist()} != {ref.tolist()}")
        elif ref.size and np.abs(got - ref).max() > bound * max(np.abs(ref).max(), 1e-300):
            raise AssertionError(f"{label}: {key} differs by {np.abs(got - ref).max():.3g}")


def main():
    comm = MPICommunicator()
    quick = "--quick" in sys.argv
    g = grid()
    u0 = start(g)
    worst_u = worst_p = 0.0
    cases = 0
    for name in ("channel", "dynamic", "dynamic-planes", "box", "damped-box", "rib", "rib-box",
                 "duct", "vans-b", "vans-a"):
        serial = FlowSolver(g, **case_options(name))
        start_solver(serial, name, u0)
        run(serial, name)
        ref_u, ref_p = serial.velocity.interior, serial.pressure
        half = FlowSolver(g, **case_options(name))
        start_solver(half, name, u0)
        run(half, name, steps=range(STEPS // 2))
        half_state = half.state()
        splits = [dims for dims in all_dims(comm.size) if allowed(name, dims)]
        for index, dims in enumerate(splits):
            solver = FlowSolver.on_ranks(g, comm, dims, **case_options(name))
            start_solver(solver, name, u0, solver.block.cells)
            run(solver, name, solver.block.cells, range(STEPS // 2))
            # the checkpoint half way: the whole domain's state, as the serial solver's,
            # continued by a solver of the next decomposition
            state = solver.state()
            if comm.rank == 0:
                compare_states(state, half_state, f"{name} dims {dims} half way")
                if index == 0:  # the ranks' checkpoint continued on one process
                    alone = FlowSolver(g, **case_options(name))
                    alone.load_state(state)
                    run(alone, name, steps=range(STEPS // 2, STEPS))
                    compare_states(alone.state(), serial.state(), f"{name} dims {dims} on "
                                                                  f"one process after")
            state = comm.bcast(state)
            solver = FlowSolver.on_ranks(g, comm, splits[(index + 1) % len(splits)],
                                         **case_options(name))
            solver.load_state(state)
            run(solver, name, solver.block.cells, range(STEPS // 2, STEPS))
            u = solver.block.gather(solver.velocity.interior)
            p = solver.block.gather(solver.pressure)
            bulk = solver.bulk_velocity()
            if comm.rank == 0:
                eu = float(np.abs(u - ref_u).max() / np.abs(ref_u).max())
                ep = float(np.abs(p - ref_p).max() / np.abs(ref_p).max())
                if not (eu <= VELOCITY_BOUND and ep <= PRESSURE_BOUND):
                    raise AssertionError(f"{name} dims {dims}: velocity difference {eu:.3g}, "
                                         f"pressure {ep:.3g} (relative)")
                # the bulk velocity is a mean of the velocity: its bound, relative (measured
                # 2.2e-12 of 0.46 m/s for vans-a on 2 ranks)
                reference = serial.bulk_velocity()
                if abs(bulk - reference) > VELOCITY_BOUND * abs(reference):
                    raise AssertionError(f"{name} dims {dims}: bulk velocity {bulk!r} against "
                                         f"{serial.bulk_velocity()!r}")
                worst_u, worst_p = max(worst_u, eu), max(worst_p, ep)
            cases += 1
            if quick:
                break
    if comm.rank == 0:
        print(f"ok {cases} max velocity difference {worst_u:.3g}, pressure {worst_p:.3g}")
    return 0


if __name__ == "__main__":
    run_checked(main)
