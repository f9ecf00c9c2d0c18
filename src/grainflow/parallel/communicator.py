"""The communicator of a run: MPI through mpi4py when it is installed, else one rank.

Every global reduction of the code goes through :func:`global_sum`, :func:`global_max` and
:func:`global_min`, so the serial and the MPI paths share one place where sums across ranks
are formed. The point-to-point exchange the halo needs is ``sendrecv(send, dest, recv,
source)``: ``dest`` / ``source`` are ranks or ``None`` (no partner on that side).
"""

from __future__ import annotations

import math
import os
import sys
import time

import numpy as np

from grainflow.parallel.launcher import launched_by_mpi, launched_size

try:  # optional dependency: the [mpi] extra
    from mpi4py import MPI
except ImportError:  # pragma: no cover - exercised where mpi4py is absent
    MPI = None


def mpi_available():
    """Whether mpi4py can be imported (the ``[mpi]`` extra is installed)."""
    return MPI is not None


class SerialCommunicator:
    """One rank: the communicator of a run without MPI.

    ``sendrecv`` to itself copies (a periodic axis that is not split exchanges with its own
    other side); reductions return their argument.
    """

    rank = 0
    size = 1
    library = "none (one process)"
    traffic = None  # nothing is sent

    def sendrecv(self, send, dest, recv, source, tag=0):
        if dest is None and source is None:
            return
        if dest != 0 or source != 0:
            raise ValueError(f"SerialCommunicator: rank {dest} / {source} does not exist "
                             f"(one rank)")
        recv[...] = send

    def allreduce(self, value, op="sum"):
        return value

    def barrier(self):
        pass

    def bcast(self, value, root=0):
        return value

    def gather(self, value, root=0):
        return [value]

    def allgather(self, value):
        return [value]

    def alltoall(self, values):
        return list(values)

    def alltoall_rows(self, send, send_counts, recv_counts):
        check_rows(send, send_counts, recv_counts, 1)
        return send.copy()

    def allgather_rows(self, send, counts):
        check_rows(send, counts, counts, 1)
        return send.copy()


def check_rows(send, send_counts, recv_counts, size):
    """ValueError unless ``send`` is a C-contiguous 2-D float64 array of
    ``sum(send_counts)`` rows and both count lists have ``size`` entries."""
    if len(send_counts) != size or len(recv_counts) != size:
        raise ValueError(f"alltoall_rows: {len(send_counts)} send and {len(recv_counts)} "
                         f"receive counts for {size} ranks")
    if send.ndim != 2 or send.dtype != np.float64 or not send.flags.c_contiguous or \
            send.shape[0] != sum(send_counts):
        raise ValueError(f"alltoall_rows: send must be C-contiguous float64 rows, "
                         f"{sum(send_counts)} of them; got {send.dtype} {send.shape}")


def payload_bytes(value):
    """Bytes of the arrays and numbers in ``value`` (nested tuples, lists and dicts), the
    size of what a message carries (pickling overhead not counted)."""
    if isinstance(value, np.ndarray):
        return int(value.nbytes)
    if isinstance(value, (list, tuple)):
        return sum(payload_bytes(v) for v in value)
    if isinstance(value, dict):
        return sum(payload_bytes(v) for v in value.values())
    if isinstance(value, (int, float, np.generic)):
        return 8
    return 0


class Traffic:
    """What one rank sent, by kind of call: ``calls``, ``messages`` (point-to-point
    messages; a collective counts as one per call), ``bytes`` sent (``payload_bytes``) and
    ``seconds`` spent inside the MPI calls (waiting for the partners included).

    ``totals()`` sums the kinds; ``reset()`` starts the count anew (a benchmark's timed
    part)."""

    KINDS = ("sendrecv", "allreduce", "bcast", "gather", "allgather", "alltoall", "barrier")

    def __init__(self):
        self.reset()

    def reset(self):
        self.by_kind = {k: {"calls": 0, "messages": 0, "bytes": 0, "seconds": 0.0}
                        for k in self.KINDS}

    def add(self, kind, messages, nbytes, seconds):
        entry = self.by_kind[kind]
        entry["calls"] += 1
        entry["messages"] += int(messages)
        entry["bytes"] += int(nbytes)
        entry["seconds"] += float(seconds)

    def totals(self):
        return {key: sum(entry[key] for entry in self.by_kind.values())
                for key in ("calls", "messages", "bytes", "seconds")}


class MPICommunicator:
    """An mpi4py communicator behind the same small interface as ``SerialCommunicator``;
    every call is counted in ``traffic`` (``Traffic``: messages, bytes sent and the seconds
    spent in MPI, for the scaling benchmarks).

    Parameters
    ----------
    comm : mpi4py.MPI.Comm, optional
        Default ``MPI.COMM_WORLD``.
    """

    _OPS = {"sum": "SUM", "max": "MAX", "min": "MIN"}

    def __init__(self, comm=None):
        if MPI is None:
            raise RuntimeError("MPI needs the mpi extra: pip install 'grainflow[mpi]'")
        self.comm = comm if comm is not None else MPI.COMM_WORLD
        self.rank = self.comm.Get_rank()
        self.size = self.comm.Get_size()
        self.library = MPI.Get_library_version().splitlines()[0].strip()
        self.traffic = Traffic()

    def sendrecv(self, send, dest, recv, source, tag=0):
        """Send the contiguous array ``send`` to ``dest`` while receiving ``recv`` from
        ``source`` (``None``: no partner on that side). To and from this rank itself (a
        periodic axis held whole) it is a plain copy, without an MPI call, and not counted
        in ``traffic`` (nothing leaves the rank)."""
        if dest == self.rank and source == self.rank:
            recv[...] = send
            return
        null = MPI.PROC_NULL
        start = time.perf_counter()
        self.comm.Sendrecv(send, dest=null if dest is None else dest, sendtag=tag,
                           recvbuf=recv, source=null if source is None else source,
                           recvtag=tag)
        sent = dest is not None
        self.traffic.add("sendrecv", sent, send.nbytes if sent else 0,
                         time.perf_counter() - start)

    def allreduce(self, value, op="sum"):
        mpi_op = getattr(MPI, self._OPS[op])
        start = time.perf_counter()
        if isinstance(value, np.ndarray):
            out = np.empty_like(value)
            self.comm.Allreduce(np.ascontiguousarray(value), out, op=mpi_op)
        else:
            out = self.comm.allreduce(value, op=mpi_op)
        self.traffic.add("allreduce", 1, payload_bytes(value), time.perf_counter() - start)
        return out

    def barrier(self):
        start = time.perf_counter()
        self.comm.Barrier()
        self.traffic.add("barrier", 1, 0, time.perf_counter() - start)

    def bcast(self, value, root=0):
        start = time.perf_counter()
        out = self.comm.bcast(value, root=root)
        self.traffic.add("bcast", 1, payload_bytes(value) if self.rank == root else 0,
                         time.perf_counter() - start)
        return out

    def gather(self, value, root=0):
        start = time.perf_counter()
        out = self.comm.gather(value, root=root)
        self.traffic.add("gather", 1, payload_bytes(value), time.perf_counter() - start)
        return out

    def allgather(self, value):
        start = time.perf_counter()
        out = self.comm.allgather(value)
        self.traffic.add("allgather", 1, payload_bytes(value), time.perf_counter() - start)
        return out

    def alltoall(self, values):
        """``values[q]`` (any picklable object, None for nothing) to rank q; returns what
        every rank sent to this one, by rank."""
        values = list(values)
        start = time.perf_counter()
        out = self.comm.alltoall(values)
        self.traffic.add("alltoall", sum(v is not None for q, v in enumerate(values)
                                         if q != self.rank),
                         sum(payload_bytes(v) for q, v in enumerate(values) if q != self.rank),
                         time.perf_counter() - start)
        return out

    def alltoall_rows(self, send, send_counts, recv_counts):
        """Rows of float64 numbers to every rank in one call, without pickling: ``send``
        holds ``send_counts[q]`` rows for rank q, in rank order; returns the rows every
        rank sent to this one, ``recv_counts[q]`` from rank q, in rank order (the counts
        agreed beforehand, e.g. at the ghosts' choice)."""
        check_rows(send, send_counts, recv_counts, self.size)
        width = send.shape[1]
        recv = np.empty((sum(recv_counts), width), np.float64)
        counts = [np.asarray(c, np.int64) * width for c in (send_counts, recv_counts)]
        displs = [np.concatenate([[0], np.cumsum(c)[:-1]]) for c in counts]
        start = time.perf_counter()
        self.comm.Alltoallv([send, (counts[0], displs[0]), MPI.DOUBLE],
                            [recv, (counts[1], displs[1]), MPI.DOUBLE])
        others = [q for q in range(self.size) if q != self.rank and send_counts[q]]
        self.traffic.add("alltoall", len(others),
                         sum(int(send_counts[q]) * width * 8 for q in others),
                         time.perf_counter() - start)
        return recv

    def allgather_rows(self, send, counts):
        """Every rank's rows of float64 numbers, in rank order, on every rank, without
        pickling: ``send`` holds this rank's ``counts[rank]`` rows (``counts`` agreed
        beforehand, e.g. from the blocks' shapes)."""
        if len(counts) != self.size or send.ndim != 2 or send.dtype != np.float64 or \
                not send.flags.c_contiguous or send.shape[0] != counts[self.rank]:
            mine = counts[self.rank] if len(counts) == self.size else "?"
            raise ValueError(f"allgather_rows: send must be C-contiguous float64 rows, "
                             f"{mine} of them, with {self.size} counts; got {send.dtype} "
                             f"{send.shape} and {len(counts)} counts")
        width = send.shape[1]
        recv = np.empty((sum(counts), width), np.float64)
        sizes = np.asarray(counts, np.int64) * width
        displs = np.concatenate([[0], np.cumsum(sizes)[:-1]])
        start = time.perf_counter()
        self.comm.Allgatherv(send, [recv, (sizes, displs), MPI.DOUBLE])
        self.traffic.add("allgather", 1, int(send.nbytes), time.perf_counter() - start)
        return recv


def world():
    """The communicator of this process: all MPI ranks when started by ``mpiexec`` with
    mpi4py installed, else one rank. A process started by ``mpiexec`` without mpi4py gets a
    RuntimeError naming the extra (it would otherwise run N copies of the serial case)."""
    if MPI is not None:
        comm = MPICommunicator()
        if comm.size > 1 or launched_by_mpi():
            return comm
        return SerialCommunicator()
    if launched_by_mpi() and launched_size() > 1:
        raise RuntimeError("started by mpiexec, but mpi4py is not installed: pip install "
                           "'grainflow[mpi]'")
    return SerialCommunicator()


def gather_blocks(comm, decomposition, values):
    """The whole grid's cell array on every rank from each rank's block ``values`` (float64,
    the block's shape; ``decomposition.block`` of each rank), in one ``allgather_rows``
    without pickling (collective)."""
    counts = [math.prod(decomposition.block_shape(q)) for q in range(comm.size)]
    rows = comm.allgather_rows(np.ascontiguousarray(values, np.float64).reshape(-1, 1),
                               counts)
    whole = np.empty(decomposition.shape)
    start = 0
    for q, count in enumerate(counts):
        (x0, x1), (y0, y1), (z0, z1) = decomposition.block(q)
        whole[x0:x1, y0:y1, z0:z1] = rows[start:start + count, 0].reshape(
            x1 - x0, y1 - y0, z1 - z0)
        start += count
    return whole


def global_sum(comm, value):
    """Sum of ``value`` (a number or an array, element by element) over all ranks."""
    return comm.allreduce(value, "sum")


def global_max(comm, value):
    """Largest ``value`` over all ranks (element by element for arrays)."""
    return comm.allreduce(value, "max")


def global_min(comm, value):
    """Smallest ``value`` over all ranks (element by element for arrays)."""
    return comm.allreduce(value, "min")


def agreed_flags(comm, flags):
    """The element-wise largest of ``flags`` (ints) over the ranks: a run loop's decisions
    (a checkpoint by the wall clock, a signal, a wall limit) taken together, so that every
    rank makes the same collective calls."""
    return tuple(int(v) for v in global_max(comm, np.asarray(flags, np.int64)))


def run_environment(comm, decomposition):
    """What versions.json records of a run on the ranks of ``comm``: ``ranks``,
    ``mpi_library``, ``threads_per_rank``, ``decomposition`` (blocks per axis, a
    ``parallel.decomposition.BlockDecomposition``) and ``cores_of_rank_0`` (the cores rank
    0 may run on: its own when pinned, ``parallel.launcher.pin_rank``)."""
    import numba

    cores = sorted(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else None
    return {"ranks": comm.size, "mpi_library": comm.library,
            "threads_per_rank": numba.get_num_threads(),
            "decomposition": decomposition.describe(), "cores_of_rank_0": cores}


class RankExit:
    """How the ranks of one command end together.

    Every rank calls :meth:`end` with its command's exit code. The ranks exchange their
    codes in a non-blocking all-gather on a communicator of their own (duplicated from
    ``COMM_WORLD`` by :meth:`begin` before the command runs, so it never meets the run's
    collective calls). When every rank gets there they end together, each with its own
    code; a rank > 0 writes the lines it held back (an error that rank 0 reports when all
    ranks fail alike) if rank 0 ended otherwise. A rank whose command failed while another
    is still inside the run (waiting for it in a collective call: an error raised on that
    rank alone) waits ``grace_s`` seconds, then writes its held lines and ends every rank
    with MPI's Abort. Exit code 1 (the file system, an internal error) ends every rank at
    once.
    """

    #: seconds a failed rank waits for the others before it ends them
    grace_s = 20.0

    def __init__(self, comm):
        self.comm = comm

    @classmethod
    def begin(cls):
        """The exit agreement of this process's ranks (collective over ``COMM_WORLD``);
        None without mpi4py."""
        if MPI is None:
            return None
        return cls(MPI.COMM_WORLD.Dup())

    def end(self, code, held=(), stream=None):
        """Wait for the other ranks as described above; ``held``: lines to write to
        ``stream`` (default stderr) if this rank has to end the others."""
        stream = sys.stderr if stream is None else stream
        if code == 1:
            self._abort(code, (), stream)
        codes = np.zeros(self.comm.Get_size(), np.int64)
        request = self.comm.Iallgather(np.array([code], np.int64), codes)
        deadline = time.monotonic() + self.grace_s
        while not request.Test():
            if code != 0 and time.monotonic() > deadline:
                self._abort(code, held, stream)
            time.sleep(0.005)
        self.comm.Free()
        if codes[0] != code:  # rank 0 did not end the same way: it did not report this
            for line in held:
                print(line, file=stream)

    @staticmethod
    def _abort(code, held, stream):
        for line in held:
            print(line, file=stream)
        stream.flush()
        MPI.COMM_WORLD.Abort(code)
