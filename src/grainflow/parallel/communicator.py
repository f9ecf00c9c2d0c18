"""The communicator of a run: MPI through mpi4py when it is installed, else one rank.

Every global reduction of the code goes through :func:`global_sum`, :func:`global_max` and
:func:`global_min`, so the serial and the MPI paths share one place where sums across ranks
are formed. The point-to-point exchange the halo needs is ``sendrecv(send, dest, recv,
source)``: ``dest`` / ``source`` are ranks or ``None`` (no partner on that side).
"""

from __future__ import annotations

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


class MPICommunicator:
    """An mpi4py communicator behind the same small interface as ``SerialCommunicator``.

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

    def sendrecv(self, send, dest, recv, source, tag=0):
        """Send the contiguous array ``send`` to ``dest`` while receiving ``recv`` from
        ``source`` (``None``: no partner on that side)."""
        null = MPI.PROC_NULL
        self.comm.Sendrecv(send, dest=null if dest is None else dest, sendtag=tag,
                           recvbuf=recv, source=null if source is None else source,
                           recvtag=tag)

    def allreduce(self, value, op="sum"):
        mpi_op = getattr(MPI, self._OPS[op])
        if isinstance(value, np.ndarray):
            out = np.empty_like(value)
            self.comm.Allreduce(np.ascontiguousarray(value), out, op=mpi_op)
            return out
        return self.comm.allreduce(value, op=mpi_op)

    def barrier(self):
        self.comm.Barrier()

    def bcast(self, value, root=0):
        return self.comm.bcast(value, root=root)

    def gather(self, value, root=0):
        return self.comm.gather(value, root=root)

    def allgather(self, value):
        return self.comm.allgather(value)

    def alltoall(self, values):
        """``values[q]`` (any picklable object, None for nothing) to rank q; returns what
        every rank sent to this one, by rank."""
        return self.comm.alltoall(list(values))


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
