"""Run under ``mpiexec -n N``: the vertex deposition of each rank's particles on its block
and the trilinear interpolation of a block's field to them (``coupling.blocks``) against the
serial deposition and interpolation on the whole grid, for every decomposition of N ranks
and two boundary sets (periodic x and z with walls in y; walls everywhere).

4000 particles are spread over a stretched grid, some centres past a wall (folded onto it);
each is owned by the block that contains its centre shifted by up to 0.9 of the axis's
narrowest cell along each axis, so that owned particles lie on both sides of the block faces
(up to almost a cell beyond them) as between two neighbour-list rebuilds; across a split
periodic axis the owner sees the centre continued past its face. Compared: the gathered
solids fraction and a 3-component force density with the serial ones, relative to their
largest values, and the sum over the ranks of ``sum_c phi_c V_c`` with ``sum_p q_p``; and
a velocity field (random cells, no-slip ghosts at the walls, filled by ``GridBlock.fill``)
interpolated to each rank's particles against the serial interpolation of the whole field;
and the coupled run's fused fluid-force pass (``FluidForceKernel``, drag and buoyancy from
the stacked bare fields u and eps) through the block mapper (``BlockGridMapper``) against
the serial single-grid mapper; and the implicit exchange's conservative filter of a random
source (``block_conservative_filter``) against the serial one (within the field bound).
Prints "ok <cases> max difference <e>, total <e>, interpolation <e>, fused force <e>".
"""

import numpy as np

from grainflow.coupling.blocks import BlockDeposition, BlockGridMapper, BlockInterpolation, \
    block_conservative_filter
from grainflow.coupling.dual_grid import SingleGridMapper
from grainflow.coupling.fluid_force_kernel import FluidForceKernel
from grainflow.coupling.interpolation import Interpolator
from grainflow.physics.dense_drag import law_number
from grainflow.coupling.void_fraction import VertexDeposition
from grainflow.numerics.boundaries import fill_halo
from grainflow.numerics.fields import Field
from grainflow.numerics.operators import conservative_filter
from grainflow.fluid.projection import velocity_conditions
from grainflow.numerics.grids import Geometric, StructuredGrid, Tanh, Uniform
from grainflow.parallel.blocks import GridBlock
from grainflow.parallel.communicator import MPICommunicator
from grainflow.parallel.decomposition import all_dims

from _guard import run_checked  # tests/mpi/_guard.py

#: measured at most 6.2e-16 (fields, relative to their largest value) and 1.1e-15 (totals,
#: relative to sum |q|) on 1-4 ranks: round-off of the reordered sums; bounds 10 x
FIELD_BOUND = 6.2e-15
TOTAL_BOUND = 1.1e-14
#: fluid forces of the fused kernel (drag + buoyancy) on the block mapper against the serial
#: mapper's, relative to the largest: measured at most 1.9e-15 on 1-4 ranks; bound 10 x
FORCE_BOUND = 1.9e-14
#: interpolated velocity (a Field, and the bare stacked fields) against the serial, relative
#: to the largest: measured at most 1.2e-15 on 1-4 ranks; bound 10 x
INTERPOLATION_BOUND = 1.2e-14


def grid():
    return StructuredGrid.stretched(Geometric(0.0, 10, 1.08, upper=0.1),
                                    Tanh(0.0, 0.08, 9, 1.5), Uniform(0.0, 0.05, 7))


def particles(g, count=4000):
    rng = np.random.default_rng(11)
    lower, upper = g.lower, g.upper
    x = lower + (upper - lower) * rng.random((count, 3))
    x[:40, 1] = lower[1] - 1e-4 * rng.random(40)        # centres past the y walls
    x[40:80, 1] = upper[1] + 1e-4 * rng.random(40)
    values = np.column_stack([1e-7 * (1.0 + rng.random(count)),
                              rng.standard_normal((count, 3))])
    return x, values


def cell_of(faces, x):
    return np.clip(np.searchsorted(faces, x, side="right") - 1, 0, faces.size - 2)


def owned(g, block, x):
    """This rank's particles: the block holding the centre shifted by up to 0.9 of its
    cell, the centre continued across a split periodic axis to lie near that block."""
    rng = np.random.default_rng(7)
    shifted = x.copy()
    for a in range(3):
        width = g.widths[a].min()  # less than the cell beyond any block face
        shifted[:, a] = x[:, a] + 0.9 * width * rng.uniform(-1.0, 1.0, x.shape[0])
    mine = np.ones(x.shape[0], bool)
    position = x.copy()
    for a in range(3):
        lo, hi = block.block[a]
        faces = g.faces[a]
        length = faces[-1] - faces[0]
        s = shifted[:, a]
        if block.periodic[a]:
            s = faces[0] + np.mod(s - faces[0], length)
            if block.decomposition.dims[a] > 1:  # the image nearest the block's centre
                centre = 0.5 * (faces[lo] + faces[hi])
                images = position[:, a, None] + length * np.array([-1.0, 0.0, 1.0])
                nearest = np.argmin(np.abs(images - centre), axis=1)
                position[:, a] = images[np.arange(x.shape[0]), nearest]
        c = cell_of(faces, np.clip(s, faces[0], faces[-1]))
        mine &= (c >= lo) & (c < hi)
    return position[mine], mine


def force_kernel(mapper):
    """The coupled run's fused fluid-force pass (Gidaspow blend, water, model B, full
    coupling) on ``mapper``."""
    return FluidForceKernel(mapper, law_number("gidaspow-blend"), 1000.0, 1e-3, 1.0, "B", 0.2,
                            "full", np.array([0.0, -9.81, 0.0]))


def main():
    comm = MPICommunicator()
    g = grid()
    x, values = particles(g)
    worst_field = worst_total = worst_interpolation = worst_force = 0.0
    cases = 0
    rng = np.random.default_rng(2)
    for periodic in ((True, False, True), (False, False, False)):
        serial = VertexDeposition(g, periodic, parallel=False)
        ref = serial.deposit(x, values)
        bcs = velocity_conditions(periodic)
        velocity = Field(g, 3, 1, "velocity")
        velocity.interior[...] = rng.standard_normal(velocity.interior.shape)
        fill_halo(velocity, bcs)
        ref_u = Interpolator(g, periodic, parallel=False)(velocity, x)
        # the fused fluid-force pass (drag + buoyancy, model B) through the mappers: u, eps
        fields = np.concatenate([velocity.interior, 0.45 + 0.5 * rng.random((1,) + g.shape)])
        particle_velocity = 0.1 * rng.standard_normal(x.shape)
        radius = np.full(x.shape[0], 1.5e-3)
        ref_f = np.array(force_kernel(SingleGridMapper(g, periodic, parallel=False))(
            x, particle_velocity, radius, fields))
        ref_bare = Interpolator(g, periodic, parallel=False)(fields, x)
        source = rng.standard_normal((3,) + g.shape)
        ref_filtered = conservative_filter(source, g.cell_volumes, periodic)
        for dims in all_dims(comm.size):
            block = GridBlock(g, periodic, comm, dims)
            split = [a for a in range(3) if dims[a] > 1]
            if split and min(np.diff(block.decomposition.splits[a]).min() for a in split) < 2:
                try:  # blocks of one cell along a split axis: refused on every rank
                    BlockDeposition(block)
                except ValueError as exc:
                    assert "at least 2 cells" in str(exc)
                    continue
                raise AssertionError(f"dims {dims}: blocks of one cell not refused")
            position, mine = owned(g, block, x)
            if int(sum(comm.allgather(int(mine.sum())))) != x.shape[0]:
                raise AssertionError(f"{periodic} {dims}: the ranks own "
                                     f"{sum(comm.allgather(int(mine.sum())))} particles")
            mine_values = values[mine]
            local = BlockDeposition(block, parallel=False).deposit(position, mine_values)
            volumes = block.grid.cell_volumes
            totals = block.sum(np.einsum("qijk,ijk->q", local, volumes))
            whole = block.gather(local)
            mine_u = Field(block.grid, 3, 1, "velocity")
            mine_u.interior[...] = block.cells(velocity.interior)
            block.fill(mine_u, block.local_conditions(bcs))
            u = BlockInterpolation(block, parallel=False)(mine_u, position)
            mapper = BlockGridMapper(block, parallel=False)
            f = force_kernel(mapper)(position, particle_velocity[mine], radius[mine],
                                     block.cells(fields))
            bare = mapper.interpolate(block.cells(fields), position)
            gathered_u = comm.gather((np.flatnonzero(mine), u), root=0)
            gathered_f = comm.gather((np.flatnonzero(mine), np.array(f), bare), root=0)
            filtered = block.gather(block_conservative_filter(block, block.cells(source),
                                                              block.grid.cell_volumes))
            if comm.rank == 0:
                interpolated = np.empty_like(ref_u)
                for index, piece in gathered_u:
                    interpolated[index] = piece
                eu = float(np.abs(interpolated - ref_u).max() / np.abs(ref_u).max())
                if not eu <= INTERPOLATION_BOUND:
                    raise AssertionError(f"periodic {periodic} dims {dims}: interpolation "
                                         f"difference {eu:.3g} (relative)")
                worst_interpolation = max(worst_interpolation, eu)
                forces, bare_all = np.empty_like(ref_f), np.empty_like(ref_bare)
                for index, piece, sampled in gathered_f:
                    forces[index], bare_all[index] = piece, sampled
                ef = float(np.abs(forces - ref_f).max() / np.abs(ref_f).max())
                eb = float(np.abs(bare_all - ref_bare).max() / np.abs(ref_bare).max())
                if not (ef <= FORCE_BOUND and eb <= INTERPOLATION_BOUND):
                    raise AssertionError(f"periodic {periodic} dims {dims}: fused force "
                                         f"difference {ef:.3g}, bare interpolation {eb:.3g}")
                worst_force = max(worst_force, ef)
                efl = float(np.abs(filtered - ref_filtered).max()
                            / np.abs(ref_filtered).max())
                if not efl <= FIELD_BOUND:
                    raise AssertionError(f"periodic {periodic} dims {dims}: filtered source "
                                         f"difference {efl:.3g}")
                worst_field = max(worst_field, efl)
                worst_interpolation = max(worst_interpolation, eb)
                scale = np.abs(ref).reshape(ref.shape[0], -1).max(axis=1)
                diff = float((np.abs(whole - ref).reshape(ref.shape[0], -1).max(axis=1)
                              / scale).max())
                expected = values.sum(axis=0)
                total = float((np.abs(totals - expected) / np.abs(values).sum(axis=0)).max())
                if not (diff <= FIELD_BOUND and total <= TOTAL_BOUND):
                    raise AssertionError(f"periodic {periodic} dims {dims}: field difference "
                                         f"{diff:.3g}, total {total:.3g} (relative)")
                worst_field, worst_total = max(worst_field, diff), max(worst_total, total)
            cases += 1
    if comm.rank == 0:
        print(f"ok {cases} max difference {worst_field:.3g}, total {worst_total:.3g}, "
              f"interpolation {worst_interpolation:.3g}, fused force {worst_force:.3g}")
    return 0


if __name__ == "__main__":
    run_checked(main)
