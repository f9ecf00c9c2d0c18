"""The communicator of a run: MPI through mpi4py when it is installed, else one rank.

Every global reduction of the code goes through :func:`global_sum`, :func:`global_max` and
:func:`global_min`, so the serial and the MPI paths share one place where sums across ranks
are formed. The point-to-point exchange the halo needs is ``sendrecv(send, dest, recv,
source)``: ``dest`` / ``source`` are ranks or ``None`` (no partner on that side).
"""

from __future__ import annotations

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
        ``source`` (``None``: no partner on that side)."""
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


def global_sum(comm, value):
    """Sum of ``value`` (a number or an array, element by element) over all ranks."""
    return comm.allreduce(value, "sum")


def global_max(comm, value):
    """Largest ``value`` over all ranks (element by element for arrays)."""
    return comm.allreduce(value, "max")


def global_min(comm, value):
    """Smallest ``value`` over all ranks (element by element for arrays)."""
    return comm.allreduce(value, "min")
