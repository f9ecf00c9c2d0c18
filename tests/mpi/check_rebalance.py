"""Run under ``mpiexec -n N`` (N >= 2): a lattice of particles thrown at the floor of a box
split across the ranks along the vertical axis. At the start the blocks balance the lattice;
as it falls onto the floor the owned counts go out of balance, and the rebuilds move the
split positions after the particles. Checks that the blocks were moved, that the final
imbalance is below the bound (or the best the grid lines of the weighting cells allow), that no
particle is lost, and the agreement with the serial
run; prints "ok rebalances <r> imbalance <start> -> <peak seen> -> <end> error <e> m" on
rank 0.
"""


import numpy as np

from grainflow.cases import build, load_case
from grainflow.dem.distributed import DistributedDEM
from grainflow.parallel.communicator import MPICommunicator
from grainflow.parallel.decomposition import BlockDecomposition, imbalance

from _guard import run_checked  # tests/mpi/_guard.py

STEPS = 1600
BOUND = 0.25
#: measured at most 1e-16 m on 2 and 3 ranks; 10 x
POSITION_BOUND = 1e-15


def falling_lattice():
    model, _ = build(load_case("fcc-bed", [
        "domain.upper.1=0.06", "particles.insert.0.spacing=1.15",
        "particles.insert.0.region_lower.1=0.03", "particles.insert.0.region_upper.1=0.06"]))
    model.particles.velocity = np.broadcast_to([0.0, -1.0, 0.0], (model.particles.count, 3))
    return model


def main():
    comm = MPICommunicator()
    serial = falling_lattice()
    for _ in range(STEPS):
        serial.step()
    dem = DistributedDEM(falling_lattice(), comm, dims=(1, comm.size, 1),
                         rebalance_above=BOUND)
    loads = []
    for step in range(STEPS):
        dem.step()
        if step % 50 == 0:
            loads.append(imbalance(comm.allgather(dem.owned_count)))
    final = imbalance(comm.allgather(dem.owned_count))
    whole = dem.gathered()
    if comm.rank == 0:
        order = np.argsort(serial.particles.ident)
        error = float(np.abs(dem.wrapped(whole["position"])
                             - dem.wrapped(serial.particles.position[order])).max())
        if whole["ident"].size != serial.particles.count:
            raise AssertionError("particles lost")
        # the blocks follow grid lines of the weighting cells (``WEIGHT_CELLS`` to two
        # cut-offs): the best balance those lines allow for the final bed
        counts = dem._cell_counts(dem.wrapped(whole["position"]), dem.cell_shape)
        best = imbalance(BlockDecomposition.automatic(
            comm.size, dem.cell_shape, tuple(dem.periodic), dem.decomposition.dims,
            dem.min_cells, weights=counts).loads(counts))
        if dem.rebalances < 1 or final > max(BOUND, best) + 1e-12:
            raise AssertionError(f"rebalances {dem.rebalances}, final imbalance {final:.3g} "
                                 f"(best on the grid lines {best:.3g})")
        if error > POSITION_BOUND:
            raise AssertionError(f"position error {error:.3g} m")
        print(f"ok rebalances {dem.rebalances} imbalance {loads[0]:.3g} -> {max(loads):.3g} "
              f"-> {final:.3g} error {error:.3g} m")
    return 0


if __name__ == "__main__":
    run_checked(main)
