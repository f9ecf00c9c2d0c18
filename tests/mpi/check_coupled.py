"""Run under ``mpiexec -n N``: the coupled CFD-DEM model on ranks (``build_coupled(config,
comm=...)``: the fluid on its blocks, the particles of each block, the coupling through
``coupling.blocks``) against the serial model, for every decomposition of N ranks (the
fluid's implicit axis split too, ``parallel.lines``).

The case is the default bubbling bed (3000 beads in air, full coupling, implicit exchange,
10 particle sub-steps per fluid step, the inflow ramped up, pressure probes) in three
variants (``VARIANTS``: no subgrid model and the drag law at every sub-step; the case's
dynamic Smagorinsky model and the frozen sub-step drag; the dual grid), its beads on a
touching FCC lattice (so that contacts act from the first step, 4.4 per bead) and the inflow
raised to 4 m/s so that the bed moves within the few steps run, the pressure solved to a
relative residual of 1e-10 (the case's 1e-6 would set the differences); STEPS coupled steps
from that start. Compared with the serial run: every particle's position and velocity (by
ident), the fluid velocity and pressure, and the diagnostics (particle and fluid kinetic
energy, probe pressures, fluid force). They differ by the pressure solve (the decomposed CG
reaches the same tolerance by other iterations) and the order of the sums. A scaled-down
sediment channel with three quadrant probes, in grains and in parcels, is checked the same
way, and the probe's box mean on its own; so are the channel's grains in a prescribed linear
flow (one-way coupling, ``fluid.prescribed``), the channel with added mass, fluid stress,
lift and the history force, and the channel with a solid rib. Prints "ok <cases> max
position <e> m, velocity <e> m/s, fluid <e>, diagnostics <e>"."""

import sys
from pathlib import Path

import numpy as np

from grainflow.cases import load_case
from grainflow.cases.coupled_builder import build_coupled
from grainflow.cases.sediment_channel.quadrant import QuadrantProbe
from grainflow.parallel.communicator import MPICommunicator
from grainflow.parallel.decomposition import all_dims

from _guard import run_checked  # tests/mpi/_guard.py

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # tests/: the shared helpers
from sediment_helpers import small_channel  # noqa: E402

STEPS = 20
OVERRIDES = ["fluid.inflow_velocity=[0.0, 4.0, 0.0]",
             "fluid.inflow_ramp_time=0.002", "particles.insert.0.method=fcc",
             "particles.insert.0.spacing=1.0", "fluid.pressure_tolerance=1e-10"]


def bubbling_bed(*overrides):
    return load_case("bubbling-bed", OVERRIDES + list(overrides))


#: three quadrant probes (trilinear u, v, plane means, the flux box's particle flux and
#: count), one on each side of the middle x and z faces that a 2- or 3-rank split cuts
PROBES = ["sediment.probe_points=[[0.003, 0.0035, 0.002], [0.009, 0.004, 0.006], "
          "[0.0061, 0.0038, 0.0039]]", "sediment.probe_flux_box=[0.006, 0.003, 0.004]"]


def sediment_channel(parcel_factor=1.0, point_forces=False, solids=False):
    """The scaled-down sediment channel of the sediment tests (``tests/sediment_helpers``:
    800 grains, x and z periodic, wall below, dual grid) with the dynamic model and elastic
    contacts: its randomly placed grains touch anew at every step, and with the case's
    dashpot (e = 0.01) a contact that begins one step apart on the ranks and in the serial
    run (a round-off difference of its gap) jumps the velocities by the dashpot's impulse
    (measured: 1.3e-7 m/s after 10 steps, from 1e-12); without a dashpot the force begins
    at zero and the runs stay within round-off (time.dt halved for the undamped t_c / 10).
    ``point_forces``: with added mass, fluid stress, Saffman-Mei + Magnus lift and the Basset
    history force (200 stored increments: their lagged per-grain state and the increments
    migrating with the grains, ``PointForces.CARRIED``). ``solids``: with a solid rib on
    the floor (x 4-6 mm, y 0-2 mm, every z; its downstream face on the 2-rank split at x
    = 6 mm), a wall to the grains and the fluid, the grains inserted above it (y 2-5
    mm) falling at 0.5 m/s, so that the lowest reach its top within the steps run."""
    extra = ["coupling.added_mass=true", "coupling.fluid_stress=true",
             "coupling.lift=saffman-mei+magnus", "coupling.history_model=basset",
             "coupling.history_capacity=200"] if point_forces else []
    if solids:
        extra += ["fluid.solids=[{lower = [0.004, 0.0, 0.0], upper = [0.006, 0.002, "
                  "0.008]}]", "particles.insert.0.region_lower=[0.0, 0.002, 0.0]",
                  "particles.insert.0.region_upper=[0.012, 0.005, 0.008]",
                  "particles.insert.0.velocity=[0.0, -0.5, 0.0]",
                  "sediment.particles_start=rest"]
    return small_channel(parcel_factor, overrides=PROBES + extra + [
        "fluid.les=dynamic-smagorinsky", "fluid.pressure_tolerance=1e-10",
        "contact.restitution_coefficient=1.0", "time.dt=8e-6"])


def prescribed_shear():
    """The scaled-down channel's 800 grains (elastic, one-way coupled) settling through a
    prescribed linear flow u = (G y, 0, K x), G = 40 1/s, K = 20 1/s (``fluid.prescribed =
    "linear"``: ``PrescribedGridFlow`` sampled at each block's cells and ghost cells; w
    varies along the split x axis)."""
    return small_channel(overrides=[
        "fluid.prescribed=linear", "coupling.mode=one-way",
        "fluid.prescribed_velocity_gradient=[0, 40, 0, 0, 0, 0, 20, 0, 0]",
        "fluid.initial_perturbation=0.0", "contact.restitution_coefficient=1.0",
        "time.dt=8e-6"])


#: the variants: no subgrid model with the drag law at every sub-step; the case's dynamic
#: Smagorinsky model with the frozen sub-step drag (its per-particle state migrating with the
#: particles, ``DistributedDEM.carried``); the dual grid (``BlockDualGridMapper``); the
#: sediment channel (dual grid, periodic axes split, its q* and u_b summed over the ranks);
#: the same channel in parcels of l = 2 (100 parcels for its 800 grains)
def uneven_bed():
    """The bubbling bed with its beads in the left 5/8 of the box and the blocks' balance
    checked every 10 steps from the first with no imbalance allowed
    (``CoupledModel.rebalance``): the first step moves the split positions after the beads
    (on every decomposition), and ``ramped_blocks`` moves them once more midway."""
    return bubbling_bed("fluid.les=none", "particles.insert.0.count=1800",
                        "particles.insert.0.region_upper=[0.05, 0.2, 0.0163]",
                        "parallel.rebalance_every=10", "parallel.rebalance_above=0.0")


def ramped_blocks(model):
    """Move the blocks of ``model`` (on ranks) to cut line weights rising along each axis
    (``1 + i`` for grid line ``i``): the splits move towards the upper faces, away from
    those of the particle load."""
    if model.flow.block is not None:
        model.rebalance([1.0 + np.arange(n, dtype=float) for n in model.flow.whole_grid.shape])


VARIANTS = {"resample": lambda: bubbling_bed("fluid.les=none"),
            "frozen-dynamic": lambda: bubbling_bed("coupling.substep_drag=frozen"),
            "dual-grid": lambda: bubbling_bed("fluid.les=none", "coupling.mapper=dual"),
            "sediment": sediment_channel,
            "parcels": lambda: sediment_channel(parcel_factor=2.0),
            "prescribed": prescribed_shear,
            "point-forces": lambda: sediment_channel(point_forces=True),
            "solids": lambda: sediment_channel(solids=True),
            "rebalance": uneven_bed}
#: variants with something done to the decomposed model midway (after STEPS // 2 steps),
#: and the least count of ``rebalances`` it must have by the end on ranks: the uneven bed's
#: first-step move and the ramped one
MIDWAY = {"rebalance": (ramped_blocks, 2)}
#: bounds (position [m], velocity [m/s], fluid velocity and pressure relative to their
#: largest value, diagnostics relative to their largest value (a vector's components: the
#: largest of them)), with the pressure solved to 1e-10: the bubbling-bed variants measured
#: at most 4.1e-15 m, 6.3e-12 m/s, 1.0e-11 and 6.8e-12 on 2-4 ranks with the one-unknown-
#: per-rank coarse space of the pressure solve, the bounds 10 x those; with the coarse cells
#: of 8 (the solve's other path to the same tolerance) 4.4e-15 m, 1.1e-11 m/s, 4.0e-12 and
#: 1.0e-11 (margins 9, 5.6, 25 and 6.5)
BED_BOUNDS = (4.1e-14, 6.3e-11, 1.0e-10, 6.8e-11)
#: the sediment channel measured at most 2.9e-15 m, 7.9e-12 m/s, 1.2e-10 (the dynamic
#: model's fluid) and 5.6e-10 (the largest overlap: 7e-4 of a diameter, so a round-off
#: difference of a position is a larger part of it) on 2-3 ranks, the bounds 10 x those;
#: with the coarse cells of 8, 4.1e-15 m, 1.9e-11 m/s, 1.4e-10 and 1.3e-9 (margins 7, 4.1,
#: 8.7 and 4.2)
SEDIMENT_BOUNDS = (2.9e-14, 7.9e-11, 1.2e-9, 5.6e-9)
#: in parcels of l = 2 on 2-3 ranks: 3.7e-15 m, 5.1e-12 m/s, 6.8e-11 and 1.5e-9, within the
#: grains' bounds (margins 7.8, 15, 18 and 3.8)
#: with the point forces on 2-3 ranks (about 100 migrations per rank in the 20 steps):
#: 3.7e-15 m, 4.1e-12 m/s, 1.5e-10 and 8.3e-11, the bounds 10 x those
#: the rib (solids) on 2-3 ranks: 1.05e-15 m, 4.6e-12 m/s, 3.8e-11 and 2.1e-11, the bounds
#: 10 x those
#: the prescribed flow on 2-3 ranks: 9.1e-18 m, 6.1e-15 m/s, the fluid the same bits (the
#: closed form at the same points, no exchange), diagnostics 8.5e-14; the bounds 10 x those,
#: the fluid's zero
BOUNDS = {"sediment": SEDIMENT_BOUNDS, "parcels": SEDIMENT_BOUNDS,
          "prescribed": (9.1e-17, 6.1e-14, 0.0, 8.5e-13),
          "point-forces": (3.7e-14, 4.1e-11, 1.5e-9, 8.3e-10),
          "solids": (1.05e-14, 4.6e-11, 3.8e-10, 2.1e-10)}
#: the box probe, relative to the serial |u|: measured 2.6e-12 (2 ranks) and 5.4e-13 (3),
#: the bound 10 x the larger
BOX_BOUND = 2.6e-11
#: diagnostics set by how far each pressure solver went below its tolerance, not compared
SOLVER_COLUMNS = ("pressure_iterations", "max_continuity_residual")
#: per variant, diagnostics without information, not compared: in the prescribed flow no
#: grain reaches a wall within the steps run, so the contact force summed over the grains
#: is the cancellation of equal and opposite pair forces (4e-22 N of round-off)
UNCOMPARED = {"prescribed": ("contact_force_x", "contact_force_y", "contact_force_z")}


def main():
    comm = MPICommunicator()
    quick = "--quick" in sys.argv
    cases, worst = 0, [0.0, 0.0, 0.0, 0.0]
    for name, config in VARIANTS.items():
        count, errors = check(comm, config(), quick, BOUNDS.get(name, BED_BOUNDS),
                              UNCOMPARED.get(name, ()), MIDWAY.get(name))
        cases += count
        if comm.rank == 0:
            print(f"{name}: {count} decompositions, position {errors[0]:.3g} m, velocity "
                  f"{errors[1]:.3g} m/s, fluid {errors[2]:.3g}, diagnostics {errors[3]:.3g}")
            worst = [max(w, e) for w, e in zip(worst, errors)]
    box = check_box_probe(comm)
    if comm.rank == 0:
        print(f"box probe: {box:.3g}")
        print(f"ok {cases} max position {worst[0]:.3g} m, velocity {worst[1]:.3g} m/s, "
              f"fluid {worst[2]:.3g}, diagnostics {worst[3]:.3g}")
    return 0


def check_box_probe(comm, steps=3):
    """The quadrant probe's box mean (``QuadrantProbe(box=...)``: the volume mean of the
    cells whose centres lie in a box, summed over the blocks that hold them) on every
    allowed decomposition against the serial model, after ``steps`` coupled steps of the
    sediment variant: the largest difference of u and v relative to the serial |u|. The
    box spans the middle x and z faces; a box narrower than a cell takes the nearest one."""
    config = VARIANTS["sediment"]()
    probes = [QuadrantProbe([0.006, 0.004, 0.004], [0.004, 0.002, 0.003], box=[0.005, 0.002,
                                                                                0.004]),
              QuadrantProbe([0.0061, 0.0045, 0.0039], [0.004, 0.002, 0.003],
                            box=[1e-5, 1e-5, 1e-5])]
    serial, _ = build_coupled(config)
    serial.run(steps)
    ref = [np.array(q.sample(serial)[:2]) for q in probes]
    worst = 0.0
    for dims in all_dims(comm.size):
        model, _ = build_coupled(config, comm=comm, dims=dims)
        model.run(steps)
        for q, r in zip(probes, ref):
            e = float(np.abs(np.array(q.sample(model)[:2]) - r).max() / abs(r[0]))
            if e > BOX_BOUND:
                raise AssertionError(f"dims {dims}: box probe {q.box} {e:.3g}")
            worst = max(worst, e)
    return worst


def check(comm, config, quick, bounds, uncompared=(), midway=None):
    """Every allowed decomposition of the ranks against the serial model of ``config``
    within ``bounds`` (position, velocity, fluid, diagnostics; the diagnostics of
    ``uncompared`` and ``SOLVER_COLUMNS`` left out): ``(decompositions run,
    [position, velocity, fluid, diagnostics] differences)``. ``midway``: called with the
    decomposed model after half the steps (``MIDWAY``)."""
    position_bound, velocity_bound, fluid_bound, diagnostics_bound = bounds
    serial, _ = build_coupled(config)
    serial.run(STEPS)
    p = serial.particles
    order = np.argsort(p.ident)
    ref_x, ref_v = p.position[order], p.velocity[order]
    ref_u, ref_p = serial.flow.velocity.interior, serial.flow.pressure
    ref_diag = serial.diagnostics()
    worst = [0.0, 0.0, 0.0, 0.0]
    cases = 0
    shape = serial.flow.grid.shape
    for dims in all_dims(comm.size):
        if any(shape[a] < 2 * dims[a] for a in range(3) if dims[a] > 1):
            continue  # blocks of >= 2 cells
        model, _ = build_coupled(config, comm=comm, dims=dims)
        if midway is None:
            model.run(STEPS)
        else:
            model.run(STEPS // 2)
            midway[0](model)
            model.run(STEPS - STEPS // 2)
            least = midway[1]
            if model.flow.block is not None and model.rebalances < least:
                raise AssertionError(f"dims {dims}: {model.rebalances} rebalances, at least "
                                     f"{least} expected")
        if model.flow.block is None:  # one rank: the serial model itself
            p = model.particles
            order = np.argsort(p.ident)
            whole = {"position": p.position[order], "velocity": p.velocity[order]}
            u, pressure = model.flow.velocity.interior, model.flow.pressure
        else:
            whole = model.dem.gathered()
            u = model.flow.block.gather(model.flow.velocity.interior)
            pressure = model.flow.block.gather(model.flow.pressure)
        diag = model.diagnostics()
        if comm.rank == 0:
            dx = whole["position"] - ref_x
            for a in np.nonzero(config.domain.periodic)[0]:  # the same particle's images
                length = config.domain.upper[a] - config.domain.lower[a]
                dx[:, a] -= length * np.round(dx[:, a] / length)
            ex = float(np.abs(dx).max())
            ev = float(np.abs(whole["velocity"] - ref_v).max())
            eu = max(float(np.abs(u - ref_u).max() / np.abs(ref_u).max()),
                     float(np.abs(pressure - ref_p).max()
                           / max(np.abs(ref_p).max(), 1e-300)))  # zero: a prescribed flow
            if not (ex <= position_bound and ev <= velocity_bound and eu <= fluid_bound):
                raise AssertionError(f"dims {dims}: position {ex:.3g} m, velocity {ev:.3g} "
                                     f"m/s, fluid {eu:.3g} (relative)")
            worst_diag = 0.0
            for key, ref in ref_diag.items():
                if key in SOLVER_COLUMNS + tuple(uncompared) or \
                        not isinstance(ref, (int, float)):
                    continue
                group = [k for k in ref_diag if k[:-1] == key[:-1]] \
                    if key[-2:] in ("_x", "_y", "_z") else [key]
                scale = max(max(abs(ref_diag[k]) for k in group), 1e-30)
                e = abs(diag[key] - ref) / scale
                if e > diagnostics_bound:
                    raise AssertionError(f"dims {dims}: {key} {diag[key]!r} against {ref!r}")
                worst_diag = max(worst_diag, e)
            worst.append(worst_diag)
            worst = [max(w, e) for w, e in zip(worst, (ex, ev, eu, worst.pop()))]
        cases += 1
        if quick:
            break
    return cases, worst


if __name__ == "__main__":
    run_checked(main)
