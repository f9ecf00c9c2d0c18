"""Run under ``mpiexec -n N``: the halo exchange and its reverse on every decomposition of N
ranks of a small grid, against the serial answer computed on every rank.

Checks (each rank, every case): ``fill`` gives exactly the ghost values of the whole grid
padded by wrapping on periodic axes (ghosts at non-periodic boundaries untouched);
``reverse_add`` of deposits placed by their owning rank (stencils reaching up to the halo
width into the neighbours) gives the serial deposition to round-off, and the deposited total
is conserved; ``alltoall_rows`` delivers every rank's rows exactly; ``LineTranspose`` hands
each rank exactly the whole lines of its share (cell values, face values, the first and the
last block's end values) along every axis, and returns every segment exactly;
``gather_blocks`` joins every rank's block into the whole array exactly. Prints "ok <cases>" on
rank 0 and exits 0, or raises.
"""

import itertools

import numpy as np

from grainflow.parallel.communicator import MPICommunicator, gather_blocks, global_sum
from grainflow.parallel.decomposition import BlockDecomposition, all_dims
from grainflow.parallel.halo import HaloExchange
from grainflow.parallel.lines import LineTranspose

from _guard import run_checked  # tests/mpi/_guard.py

SHAPE = (7, 6, 5)
#: summation order differs between ranks (a cell may get contributions from up to 8 blocks);
#: the measured difference is ~1e-16 on values of order 1: this bound is ~20 x that
ROUND_OFF = 2e-15


def reference_fill(g, h, periodic):
    out = np.full((g.shape[0],) + tuple(n + 2 * h for n in g.shape[1:]), np.nan)
    padded = np.pad(g, ((0, 0),) + ((h, h),) * 3, mode="wrap")
    keep = np.ones(padded.shape, bool)
    for a in range(3):
        if not periodic[a]:
            index = [slice(None)] * 4
            index[1 + a] = slice(0, h)
            keep[tuple(index)] = False
            index[1 + a] = slice(-h, None)
            keep[tuple(index)] = False
    out[keep] = padded[keep]
    return out, keep


def deposits(rng, count, h):
    cells = np.stack([rng.integers(0, n, count) for n in SHAPE], axis=1)
    offsets = rng.integers(-h, h + 1, (count, 3))
    return cells, offsets, rng.random((count, 2))


def main():
    comm = MPICommunicator()
    cases = 0
    for dims, periodic, h in itertools.product(all_dims(comm.size),
                                               itertools.product((False, True), repeat=3),
                                               (1, 2)):
        if any(SHAPE[a] < dims[a] * h for a in range(3)):
            continue
        decomposition = BlockDecomposition(SHAPE, dims, periodic)
        halo = HaloExchange(decomposition, comm, h)
        rng = np.random.default_rng(cases)
        g = rng.random((2,) + SHAPE)
        data = halo.scatter(g)  # scatter = place the block, then fill
        ref, keep = reference_fill(g, h, periodic)
        (x0, x1), (y0, y1), (z0, z1) = halo.block
        window = ref[:, x0:x1 + 2 * h, y0:y1 + 2 * h, z0:z1 + 2 * h]
        known = keep[:, x0:x1 + 2 * h, y0:y1 + 2 * h, z0:z1 + 2 * h]
        whole_g = gather_blocks(comm, decomposition, np.ascontiguousarray(
            g[1, x0:x1, y0:y1, z0:z1]))  # one field of the blocks (halo.block is the block)
        if not np.array_equal(whole_g, g[1]):
            raise AssertionError(f"gather_blocks differs: dims {dims} rank {comm.rank}")
        if not np.array_equal(data[known], window[known]):
            raise AssertionError(f"fill differs: dims {dims} periodic {periodic} h {h} "
                                 f"rank {comm.rank}")
        # reverse: each deposit made by the rank owning its cell, into cell + offset
        cells, offsets, values = deposits(rng, 400, h)
        owners = decomposition.owner_of_cells(cells)
        local = np.zeros(halo.local_shape(2))
        serial = np.zeros((2,) + SHAPE)
        inside_total = np.zeros(2)
        for cell, offset, value, owner in zip(cells, offsets, values, owners):
            target = cell + offset
            wrapped = [target[a] % SHAPE[a] if periodic[a] else target[a] for a in range(3)]
            if all(0 <= wrapped[a] < SHAPE[a] for a in range(3)):
                serial[:, wrapped[0], wrapped[1], wrapped[2]] += value
                inside_total += value
            if owner == comm.rank:
                lo = np.array([x0, y0, z0])
                i, j, k = target - lo + h
                local[:, i, j, k] += value
        before = global_sum(comm, local.sum(axis=(1, 2, 3)))
        halo.reverse_add(local)
        after = global_sum(comm, local.sum(axis=(1, 2, 3)))
        if not np.allclose(after, before, rtol=ROUND_OFF, atol=0.0):
            raise AssertionError(f"reverse_add does not conserve: {before} -> {after}")
        whole = halo.gather(local)
        if comm.rank == 0:
            error = np.abs(whole - serial).max()
            if error > ROUND_OFF * max(1.0, np.abs(serial).max()):
                raise AssertionError(f"reverse_add differs by {error:.3g}: dims {dims} "
                                     f"periodic {periodic} h {h}")
            if not np.allclose(whole.sum(axis=(1, 2, 3)), inside_total, rtol=ROUND_OFF):
                raise AssertionError("deposits inside the domain not conserved")
        cases += 1
    check_rows_exchange(comm)
    cases += check_line_transpose(comm)
    if comm.rank == 0:
        print(f"ok {cases}")
    return 0


def rows_between(sender, receiver, width=4):
    """The rows ``sender`` sends ``receiver`` in the check below: ``(sender + 2 receiver) %
    3`` of them (none for some pairs, itself included), each naming both ranks and its
    index."""
    count = (sender + 2 * receiver) % 3
    return np.array([[sender, receiver, i, 0.5 * i][:width] for i in range(count)],
                    np.float64).reshape(count, width)


def check_rows_exchange(comm):
    """``alltoall_rows`` delivers every rank's rows for this one, in rank order, exactly."""
    send = np.concatenate([rows_between(comm.rank, q) for q in range(comm.size)])
    counts = [len(rows_between(comm.rank, q)) for q in range(comm.size)]
    expected = np.concatenate([rows_between(q, comm.rank) for q in range(comm.size)])
    got = comm.alltoall_rows(send, counts, [len(rows_between(q, comm.rank))
                                            for q in range(comm.size)])
    if not np.array_equal(got, expected):
        raise AssertionError(f"alltoall_rows on rank {comm.rank}: {got} != {expected}")



def check_line_transpose(comm):
    """``LineTranspose`` on every decomposition and axis of SHAPE (and of a grid with fewer
    lines than ranks): the whole lines of this rank's share equal the whole arrays' lines,
    the ends come from the first and last block, and ``to_blocks`` returns the segments
    exactly. Returns the cases checked."""
    cases = 0
    for shape in (SHAPE, (comm.size + 1, 1, 1)):
        for dims in all_dims(comm.size):
            if any(shape[a] < dims[a] for a in range(3)):
                continue
            decomposition = BlockDecomposition(shape, dims)
            (x0, x1), (y0, y1), (z0, z1) = decomposition.block(comm.rank)
            for m in range(3):
                rng = np.random.default_rng(7 + m)
                cells = rng.random((4,) + shape)  # the same on every rank
                faces = rng.random(tuple(n + (a == m) for a, n in enumerate(shape)))
                ends = rng.random((2, 3) + tuple(n for a, n in enumerate(shape) if a != m))
                local = cells[:, x0:x1, y0:y1, z0:z1]
                cut = [slice(x0, x1), slice(y0, y1), slice(z0, z1)]
                cut[m] = slice(cut[m].start, cut[m].stop + 1)
                local_faces = faces[tuple(cut)]
                t = LineTranspose(decomposition, comm, m)
                as_lines = np.moveaxis(local, m + 1, -1)
                count, n = t.lines, as_lines.shape[-1]
                others = [cut[a] for a in range(3) if a != m]
                # every rank gives its own (wrong) ends: only the first and last block's count
                own_ends = [np.full((count, 3), float(comm.rank + 10 * s)) for s in (0, 1)]
                inner = ends[:, :, others[0], others[1]].reshape(2, 3, count)
                if t.group[0] == comm.rank:
                    own_ends[0] = inner[0].T.copy()
                if t.group[-1] == comm.rank:
                    own_ends[1] = inner[1].T.copy()
                whole, whole_faces, lower, upper = t.to_lines(
                    as_lines.reshape(4, count, n),
                    np.moveaxis(local_faces, m, -1).reshape(count, n + 1), *own_ends)
                a, b = t.share
                full = [slice(None)] * 3
                for axis, piece in zip([q for q in range(3) if q != m], others):
                    full[axis] = piece
                expected = np.moveaxis(cells[(slice(None),) + tuple(full)], m + 1, -1)
                expected_faces = np.moveaxis(faces[tuple(full)], m, -1)
                if not (np.array_equal(whole, expected.reshape(4, count, -1)[:, a:b])
                        and np.array_equal(whole_faces,
                                           expected_faces.reshape(count, -1)[a:b])
                        and np.array_equal(lower, inner[0].T[a:b])
                        and np.array_equal(upper, inner[1].T[a:b])):
                    raise AssertionError(f"to_lines: dims {dims} axis {m} rank {comm.rank}")
                back = t.to_blocks(np.ascontiguousarray(whole[:3]))
                if not np.array_equal(back, as_lines.reshape(4, count, n)[:3]):
                    raise AssertionError(f"to_blocks: dims {dims} axis {m} rank {comm.rank}")
                cases += 1
    return cases


if __name__ == "__main__":
    run_checked(main)
