"""What the MPI launcher (``mpiexec`` / ``mpirun``) tells a process through its environment:
whether it was started by one, its rank, the rank count and its place among the ranks of
its machine. Read without importing mpi4py (which starts MPI), so the command line can
decide how to report before any MPI call.

Core pinning (:func:`pin_rank`): a launcher that does not bind its ranks leaves each on
every core, and the operating system then moves them about; ranks that wait for each other
in every halo exchange lose whole scheduler slices when two share a core for a while.
Measured on the 2-core development machine (MPICH 4.3 Hydra, 2 ranks x 1 thread, the
sediment grid's pressure solve, 5 MG-PCG iterations): 0.63-1.0 s per solve unbound,
0.19-0.33 s bound (``mpiexec -bind-to core``) in alternated runs. So each rank left on
every core pins itself to its own cores, unless the launcher bound it already or
``GRAINFLOW_PIN=0``. The pinning must come before MPI starts (before mpi4py's ``MPI`` is
imported): pinned afterwards, the same runs stayed at 0.94-1.0 s (the unbound process
ran one thread more than a bound one, most likely MPI's own, started before the pinning
and left on every core)."""

from __future__ import annotations

import os

#: variables holding the rank, and the rank count, across MPICH, Open MPI and PMIx launchers
RANK_KEYS = ("PMI_RANK", "OMPI_COMM_WORLD_RANK", "PMIX_RANK")
SIZE_KEYS = ("PMI_SIZE", "OMPI_COMM_WORLD_SIZE")
#: the rank among those of its machine, and their count (MPICH Hydra, Open MPI, PMIx)
LOCAL_RANK_KEYS = ("MPI_LOCALRANKID", "OMPI_COMM_WORLD_LOCAL_RANK", "PMIX_LOCAL_RANK")
LOCAL_SIZE_KEYS = ("MPI_LOCALNRANKS", "OMPI_COMM_WORLD_LOCAL_SIZE", "PMIX_LOCAL_SIZE")
#: any of these set: the process was started by a launcher
LAUNCHER_KEYS = ("PMI_RANK", "PMI_SIZE", "OMPI_COMM_WORLD_SIZE", "PMIX_RANK", "MPI_LOCALNRANKS")


def _first_int(keys, default):
    """The first of ``keys`` set in the environment, as an int (``default`` if none is set
    or it is not an integer)."""
    for key in keys:
        if key in os.environ:
            try:
                return int(os.environ[key])
            except ValueError:
                return default
    return default


def launched_by_mpi():
    """Whether this process was started by ``mpiexec`` / ``mpirun`` (any MPI library sets one
    of ``LAUNCHER_KEYS`` in every rank it starts)."""
    return any(key in os.environ for key in LAUNCHER_KEYS)


def launched_rank():
    """This process's rank as the launcher set it, else 0."""
    return _first_int(RANK_KEYS, 0)


def launched_size():
    """The rank count as the launcher set it, else 1."""
    return _first_int(SIZE_KEYS, 1)


def threads_per_rank():
    """The Numba threads a rank runs: NUMBA_NUM_THREADS when set, else the machine's cores
    shared among the launcher's ranks (``cores // ranks``, at least one)."""
    given = _first_int(("NUMBA_NUM_THREADS",), 0)
    return given if given > 0 else max(1, (os.cpu_count() or 1) // launched_size())


def pin_rank(threads=None):
    """Pin this rank to ``threads`` cores of its own (default :func:`threads_per_rank`;
    module docstring), before MPI starts: the local rank r of n on the machine takes the
    cores ``r * threads ... (r + 1) * threads - 1`` of those it may run on. Nothing is
    changed when the process is not under a launcher, when the launcher bound it (it may
    run on fewer than all the machine's cores), when the ranks need more cores than there
    are, where the system cannot pin, or with ``GRAINFLOW_PIN=0``. Returns the cores
    pinned to (sorted), or None."""
    if not launched_by_mpi() or os.environ.get("GRAINFLOW_PIN", "1") == "0" \
            or not hasattr(os, "sched_setaffinity"):
        return None
    local_rank, local_size = _first_int(LOCAL_RANK_KEYS, -1), _first_int(LOCAL_SIZE_KEYS, -1)
    allowed = sorted(os.sched_getaffinity(0))
    threads = threads_per_rank() if threads is None else max(1, int(threads))
    if local_rank < 0 or local_size < 1 or len(allowed) < (os.cpu_count() or 0) \
            or local_size * threads > len(allowed):
        return None
    cores = allowed[local_rank * threads:(local_rank + 1) * threads]
    try:
        os.sched_setaffinity(0, cores)
    except OSError:
        return None
    return cores
