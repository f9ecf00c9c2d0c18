"""What the MPI launcher (``mpiexec`` / ``mpirun``) tells a process through its environment:
whether it was started by one, its rank and the rank count. Read without importing mpi4py
(which starts MPI), so the command line can decide how to report before any MPI call."""

from __future__ import annotations

import os

#: variables holding the rank, and the rank count, across MPICH, Open MPI and PMIx launchers
RANK_KEYS = ("PMI_RANK", "OMPI_COMM_WORLD_RANK", "PMIX_RANK")
SIZE_KEYS = ("PMI_SIZE", "OMPI_COMM_WORLD_SIZE")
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
