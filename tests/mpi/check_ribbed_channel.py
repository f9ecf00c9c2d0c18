"""Run under ``mpiexec -n N``: the ribbed-channel LES (``validation.ribbed_channel``) on N
ranks against one process.

The channel of 4 cells per rib height (40 x 12 x 12, the rib as blocked cells, Vreman,
AB2/CN, the bulk velocity held), from the same seeded start on every rank: a serial model
steps STEPS steps, on every rank alone; the run on the ranks (``RibbedChannelRun`` with the
world communicator, through the run loop, its checkpoint written by rank 0) steps STEPS / 2
steps, then a new run continues it from that checkpoint for the rest, and so does a serial
run (a checkpoint of N ranks continued on one process). The mid-span sums, the velocity and
the time step of each are compared with the serial model's, relative to their largest
value. Prints "ok <runs> max relative difference <e>" on rank 0.
"""

import tempfile
from pathlib import Path

import numpy as np

from grainflow.parallel.communicator import MPICommunicator
from grainflow.validation.ribbed_channel import RibbedChannelConfig, RibbedChannelModel, \
    RibbedChannelRun

from _guard import run_checked  # tests/mpi/_guard.py

STEPS = 40
#: relative bound: measured 3.9e-15 on 2 and 4 ranks (split along x only, the blocks pair
#: the serial cells) and 5.2e-8 on 3 (the pressure solve's tolerance of 1e-6 reached by
#: other iterations); bound 10 x the largest. A checkpoint whose sums were a live view of
#: the model's (the serial state_dict before its copy) differed by 0.58 here.
BOUND = 5e-7


def relative(a, b):
    scale = float(np.max(np.abs(b)))
    return float(np.max(np.abs(np.asarray(a) - b))) / (scale if scale > 0 else 1.0)


def differences(state, serial):
    """The largest relative difference of the compared arrays of two state dicts."""
    return max(relative(state[k], serial[k]) for k in ("fluid_velocity", "sum_u", "sum_uu",
                                                       "stats_time", "dt"))


def main():
    comm = MPICommunicator()
    cfg = RibbedChannelConfig(cells_per_rib=4, end_time=10.0, stats_start=0.0)
    serial = RibbedChannelModel(cfg)
    for n in range(STEPS):
        if n == STEPS // 2:
            half = serial.state_dict()
        serial.step()
    reference = serial.state_dict()
    folder = Path(comm.bcast(tempfile.mkdtemp() if comm.rank == 0 else None))
    ranked, single = folder / "ranks", folder / "one"
    RibbedChannelRun(ranked, cfg, comm=comm).run(steps=STEPS // 2, checkpoint_seconds=1e9)
    worst = []
    if comm.rank == 0:  # the half-way checkpoint, kept for the run on one process
        with np.load(ranked / "checkpoint.npz") as data:
            worst.append(differences(data, half))
            single.mkdir()
            np.savez(single / "checkpoint.npz", **{k: data[k] for k in data.files})
    continued = RibbedChannelRun(ranked, cfg, comm=comm)
    assert continued.flow.steps == STEPS // 2
    continued.run(steps=STEPS - STEPS // 2, checkpoint_seconds=1e9)
    state = continued.model.state_dict()
    if comm.rank == 0:
        worst.append(differences(state, reference))
        alone = RibbedChannelRun(single, cfg)  # N ranks' checkpoint, one process
        alone.run(steps=STEPS - STEPS // 2, checkpoint_seconds=1e9)
        worst.append(differences(alone.model.state_dict(), reference))
        print(f"ok {len(worst)} max relative difference {max(worst):.2e} "
              f"({', '.join(f'{w:.1e}' for w in worst)})")
    worst = comm.bcast(max(worst) if worst else 0.0)
    return 0 if worst < BOUND else 1


if __name__ == "__main__":
    run_checked(main)
