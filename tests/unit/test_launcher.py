"""What ``parallel.launcher`` reads from the launcher's environment, and the core pinning of
a rank (``pin_rank``), with the system calls replaced so that the test process itself is
not pinned."""

import os

import pytest

from grainflow.parallel import launcher


@pytest.fixture
def machine(monkeypatch):
    """A 4-core machine whose process may run on every core; records the pinning."""
    for key in launcher.LAUNCHER_KEYS + launcher.LOCAL_RANK_KEYS + launcher.LOCAL_SIZE_KEYS \
            + launcher.RANK_KEYS + launcher.SIZE_KEYS + ("NUMBA_NUM_THREADS", "GRAINFLOW_PIN"):
        monkeypatch.delenv(key, raising=False)
    pinned = []
    state = {"allowed": {0, 1, 2, 3}}
    monkeypatch.setattr(os, "cpu_count", lambda: 4)
    monkeypatch.setattr(os, "sched_getaffinity", lambda pid: set(state["allowed"]))
    monkeypatch.setattr(os, "sched_setaffinity", lambda pid, cores: pinned.append(list(cores)))
    return monkeypatch, pinned, state


def _launch(monkeypatch, local_rank, local_size, size=None):
    """The variables MPICH's Hydra sets in each rank it starts."""
    monkeypatch.setenv("PMI_RANK", str(local_rank))
    monkeypatch.setenv("PMI_SIZE", str(size or local_size))
    monkeypatch.setenv("MPI_LOCALRANKID", str(local_rank))
    monkeypatch.setenv("MPI_LOCALNRANKS", str(local_size))


def test_each_local_rank_takes_its_own_cores(machine):
    monkeypatch, pinned, _ = machine
    _launch(monkeypatch, 1, 2)
    assert launcher.threads_per_rank() == 2          # 4 cores over 2 ranks
    assert launcher.pin_rank() == [2, 3] and pinned == [[2, 3]]
    monkeypatch.setenv("NUMBA_NUM_THREADS", "1")
    assert launcher.pin_rank() == [1]


def test_open_mpi_variables_are_read_too(machine):
    monkeypatch, pinned, _ = machine
    monkeypatch.setenv("OMPI_COMM_WORLD_SIZE", "4")
    monkeypatch.setenv("OMPI_COMM_WORLD_LOCAL_RANK", "3")
    monkeypatch.setenv("OMPI_COMM_WORLD_LOCAL_SIZE", "4")
    assert launcher.launched_by_mpi() and launcher.launched_size() == 4
    assert launcher.pin_rank() == [3]


@pytest.mark.parametrize("case", ["no launcher", "switched off", "bound by the launcher",
                                  "more threads than cores"])
def test_nothing_is_pinned_where_it_should_not_be(machine, case):
    monkeypatch, pinned, state = machine
    if case != "no launcher":
        _launch(monkeypatch, 0, 2)
    if case == "switched off":
        monkeypatch.setenv("GRAINFLOW_PIN", "0")
    if case == "bound by the launcher":
        state["allowed"] = {0}
    if case == "more threads than cores":
        monkeypatch.setenv("NUMBA_NUM_THREADS", "3")  # 2 ranks x 3 threads > 4 cores
    assert launcher.pin_rank() is None and pinned == []
