"""Run under ``mpiexec -n N``: the decomposed soft-sphere DEM against the serial model on a
periodic box (the fcc-bed case with the lattice opened to 1.15 diameters, particles given
random velocities of 0.3 m/s and spins of 30 rad/s: they collide, slide, build up springs and
cross between blocks), for every decomposition of N ranks, on the DEM's own blocks and on
the blocks of a stretched fluid grid over the box (``blocks=``, a rank owning the particles
of its fluid block), and on fluid blocks stacked up the box so that the upper ranks hold no
particle, with a checkpoint half way (``state_dict``, the serial model's format) from which
a model built anew continues. Half way, every ghost's path length (the skipped contact
tests' measure) must equal its owner's, and every owned particle must hold the row of
``DistributedDEM.carried`` tagged with its ident at the start (rows that follow the
particles through the migrations).

After STEPS steps every particle's position and velocity is compared with the serial run's
(by ident); the two differ only by the order of the force sums, amplified by the bed's
dynamics. Prints "ok <cases> max position error <e> m, velocity <e> m/s, rebuilds <r>,
migrations seen" on rank 0.
"""


import numpy as np

from grainflow.cases import build, load_case
from grainflow.dem.distributed import DistributedDEM
from grainflow.numerics.grids import Geometric, StructuredGrid, Uniform
from grainflow.parallel.blocks import GridBlock
from grainflow.parallel.communicator import MPICommunicator
from grainflow.parallel.decomposition import all_dims

from _guard import run_checked  # tests/mpi/_guard.py

STEPS = 300
#: position [m] and velocity [m/s] bounds: measured at most 2.5e-16 m and 3.5e-13 m/s on
#: 1-4 ranks (round-off of the reordered force sums grown over 300 steps); the bounds are
#: 10 x those
POSITION_BOUND = 2.5e-15
VELOCITY_BOUND = 3.5e-12


def perturbed_model():
    model, _ = build(load_case("fcc-bed", ["particles.insert.0.spacing=1.15",
                                           "particles.insert.0.region_upper.1=0.06"]))
    rng = np.random.default_rng(5)
    p = model.particles
    p.velocity = rng.normal(0.0, 0.3, (p.count, 3))
    p.angular_velocity = rng.normal(0.0, 30.0, (p.count, 3))
    return model


def check_ghost_paths(dem, comm):
    """Every ghost carries its owner's path length (the skipped tests' measure), bit for
    bit, and the ranks skip tests as the serial model does."""
    m = dem.local
    if not m.skip_contact_tests:
        raise AssertionError("the decomposed model does not skip contact tests")
    n = dem.owned_count
    path, ident = m.contacts.path_length, m.particles.ident
    pieces = comm.gather(((ident[:n], path[:n]), (ident[n:], path[n:])), root=0)
    if comm.rank != 0:
        return
    owner = {}
    for (ids, paths), _ in pieces:
        owner.update(zip(ids.tolist(), paths.tolist()))
    for _, (ids, paths) in pieces:
        for i, value in zip(ids.tolist(), paths.tolist()):
            if value != owner[i]:
                raise AssertionError(f"ghost {i}: path length {value!r} m, its owner's "
                                     f"{owner[i]!r} m")


def tag_rows(dem):
    """Give every owned particle a row of ``DistributedDEM.carried`` made from its ident."""
    ident = dem.particles.ident.astype(np.float64)
    dem.carried["tag"] = np.stack([ident, -2.0 * ident], axis=1)


def check_tags(dem, label):
    """After the migrations every owned particle still holds the row made from its ident
    (``carried`` follows the particles; the coupling's frozen sub-step state rides on it)."""
    tag, ident = dem.carried["tag"], dem.particles.ident.astype(np.float64)
    if tag.shape != (dem.owned_count, 2) or not np.array_equal(tag[:, 0], ident) or \
            not np.array_equal(tag[:, 1], -2.0 * ident):
        raise AssertionError(f"{label}: the carried rows do not follow their particles")


def fluid_grid(model):
    """A stretched fluid grid over the particles' box (the cells the coupling would use)."""
    lo, hi = model.lower, model.upper
    # cells growing upwards from the floor: the splits along y fall inside the bed
    return StructuredGrid.stretched(Geometric(lo[0], 7, 1.1, upper=hi[0]),
                                    Geometric(lo[1], 9, 1.3, upper=hi[1]),
                                    Uniform(lo[2], hi[2], 6))


def distributed(model, comm, dims, fluid):
    """The decomposed model on its own blocks, or (``fluid``) on the blocks of a fluid grid,
    checking then that every owned particle lies in its rank's fluid block."""
    if not fluid:
        return DistributedDEM(model, comm, dims=dims)
    grid = fluid_grid(model) if fluid is True else StructuredGrid.uniform(
        model.lower, model.upper, (4, 12, 4))
    blocks = GridBlock(grid, tuple(model.periodic), comm, dims)
    return DistributedDEM(model, comm, blocks=blocks)


def check_owned_in_fluid_block(dem, label):
    if dem.fluid_blocks is None:
        return
    x = dem.owned_arrays()["position"]
    g, block = dem.fluid_blocks.whole, dem.fluid_blocks.block
    margin = dem.skin  # owned particles drift at most half a skin between rebuilds
    for a in range(3):
        if dem.decomposition.dims[a] == 1 or not x.size:
            continue
        lo, hi = g.faces[a][block[a][0]], g.faces[a][block[a][1]]
        centre, half = 0.5 * (lo + hi), 0.5 * (hi - lo)
        d = x[:, a] - centre
        if dem.periodic[a]:  # the nearest image
            d -= dem.length[a] * np.round(d / dem.length[a])
        outside = float(np.abs(d).max() - half)
        if outside > margin:
            raise AssertionError(f"{label}: an owned particle {outside:.3g} m outside the "
                                 f"fluid block along {'xyz'[a]}")


def main():
    comm = MPICommunicator()
    serial = perturbed_model()
    for _ in range(STEPS):
        serial.step()
    order = np.argsort(serial.particles.ident)
    ref_x = serial.particles.position[order]
    ref_v = serial.particles.velocity[order]
    worst_x = worst_v = 0.0
    cases, migrations = 0, []
    runs = [(d, False) for d in all_dims(comm.size)] + [(d, True) for d in all_dims(comm.size)]
    if comm.size > 1:  # fluid blocks stacked up a uniform grid: the top ones hold no bead
        runs.append(((1, comm.size, 1), "empty"))
    for dims, fluid in runs:
        dem = distributed(perturbed_model(), comm, dims, fluid)
        if dem.decomposition.dims != tuple(dims):
            raise AssertionError(f"dims {dims} not taken")
        tag_rows(dem)
        for _ in range(STEPS // 2):
            dem.step()
        migrated = int(sum(comm.allgather(dem.migrations)))
        check_tags(dem, f"dims {dims} fluid {fluid}")
        check_ghost_paths(dem, comm)
        check_owned_in_fluid_block(dem, f"dims {dims} fluid {fluid}")
        # a checkpoint half way (the serial model's state, on the root rank), continued by
        # a model built anew from it on every rank
        state = comm.bcast(dem.state_dict())
        dem = distributed(perturbed_model(), comm, dims, fluid)
        dem.load_state_dict(state)
        for _ in range(STEPS - STEPS // 2):
            dem.step()
        migrated += int(sum(comm.allgather(dem.migrations)))
        whole = dem.gathered()
        diag = dem.diagnostics()
        if comm.rank == 0:
            dx = dem.wrapped(whole["position"]) - dem.wrapped(ref_x)
            length = dem.length
            for a in range(3):
                if dem.periodic[a]:
                    dx[:, a] -= length[a] * np.round(dx[:, a] / length[a])
            ex = float(np.abs(dx).max())
            ev = float(np.abs(whole["velocity"] - ref_v).max())
            if not (ex <= POSITION_BOUND and ev <= VELOCITY_BOUND):
                raise AssertionError(f"dims {dims}: position error {ex:.3g} m, velocity "
                                     f"error {ev:.3g} m/s")
            if comm.size > 1 and not migrated and fluid != "empty":
                raise AssertionError(f"dims {dims}: no particle changed rank")
            migrations.append(migrated)
            ref = serial.diagnostics()
            for key in ("contact_count",):
                if diag[key] != ref[key]:
                    raise AssertionError(f"dims {dims}: {key} {diag[key]} != {ref[key]}")
            worst_x, worst_v = max(worst_x, ex), max(worst_v, ev)
        cases += 1
    if comm.rank == 0:
        print(f"ok {cases} max position error {worst_x:.3g} m, velocity {worst_v:.3g} m/s, "
              f"rebuilds {serial.rebuild_count}, migrations {migrations}")
    return 0


if __name__ == "__main__":
    run_checked(main)
