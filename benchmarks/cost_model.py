"""A cost model of the coupled model on MPI ranks, calibrated on the measured figures.

Per fluid step and rank, for a case of ``N_c`` fluid cells, ``N_p`` particles and ``s``
particle sub-steps split into ``P`` blocks (the wall-normal axis y kept whole, blocks of at
least two cells; the bed then spreads over every block alike, so the work is balanced):

    T(P) = (w_f N_c + w_p s N_p) / P                      compute (this machine's core rate)
         + I [ w_mg (sum_l n_l + n_G) + 11 sum_l t_fill(l) + t_fill(0) + t_gather(N_G)
               + 4 t_red ]                                          pressure MG-PCG
         + s t_ghosts + t_fields(A) + 27 t_red + t_dual             the rest of the traffic

* ``w_f`` (fluid momentum + LES per cell-step), ``w_p`` (DEM + coupling per particle-step)
  and the serial pressure time: the serial benchmarks on this machine
  (``benchmarks/sediment_l1_frozen_bench.json``, ``benchmarks/sscp1_bench_developed_late_
  df44938.json``: 2 threads, counted as 2 core-seconds per second).
* The pressure, the distributed MG-PCG of ``parallel.pressure`` (``parallel.multigrid``):
  its levels are planned here as the code plans them (``multigrid.plan_levels``) for the
  blocks of each rank count: ``n_l`` the largest block's cells on block level ``l``,
  ``N_G`` the gathered level's cells and ``n_G`` the cells of its serial cycle (that level
  and the coarser ones, run on every rank). ``w_mg`` (core-seconds per cell of a cycle)
  from the sediment grid on 2 ranks (``benchmarks/fluid_ranks_multigrid/results.json``:
  rank 0's pressure time per iteration over the planned cells). ``I`` the serial
  iterations (the cycle is the serial one with even splits): 4.0 measured in that
  benchmark for the sediment grid; 7 for SSCP-I x 100, the serial MG-PCG on its grid with a
  random fluid fraction in 0.4-1 to 1e-6, also with lines along y as the ranks run it.
* Messages: a halo fill sends one message per split axis and side of ``8 A_l`` bytes
  (``A_l`` the block's face cells on level ``l``), 11 fills per block level and cycle (4
  per smoothing, twice, the residual, the restriction and the coarse correction's), one for
  the operator per iteration; the gathered level's ``allgather`` brings ``8 N_G`` bytes to
  every rank; 4 reductions of one number per iteration. Per step one ghost exchange per
  sub-step (80 bytes per ghost particle: the block's particles within a cut-off of its
  faces), 16 field exchanges of 1.42 kB per face cell per step and neighbour (the
  coupling's two-layer halos), 27 more reductions (the weak-scaling series' counts,
  ``benchmarks/rank_scaling``). The dual grid adds reductions of its whole particle grid,
  17 numbers per particle cell per fluid step (deposits and restrictions).
* The network (assumed, not measured here): latency alpha = 2 us, bandwidth beta = 10 GB/s
  per rank; a reduction of n bytes costs 2 alpha log2 P + 2 n / beta, a message
  alpha + n / beta, an allgather of n bytes in all alpha log2 P + n / beta.

The parallel efficiency is ``E(P) = T_serial / (P T(P))``, ``T_serial`` the serial core
time per step with the serial pressure solve. Usage::

    python benchmarks/cost_model.py --output benchmarks/cost_model

writes ``<output>/results.json`` and prints the table.
"""

import argparse
import json
import math
from pathlib import Path

import numpy as np

from grainflow.numerics.grids import StructuredGrid, Uniform, WallRefined, axis_faces
from grainflow.coupling.coupled import PARTICLE_SUBSTEP_CELLS
from grainflow.fluid.solver import automatic_blocks
from grainflow.parallel.blocks import GridBlock
from grainflow.parallel.decomposition import BlockDecomposition, DecompositionError
from grainflow.parallel.fft_pressure import slab_axes
from grainflow.parallel.multigrid import GATHER_CELLS, DistributedMultigrid, plan_levels, \
    serial_cycle_cells

BENCH = Path(__file__).resolve().parent
#: MG-PCG iterations where the blocks split the serial line-relaxation axis, over those
#: with it whole, per case: the sediment grid (random eps in 0.5-1, to 1e-6) on 2 ranks, 13
#: on blocks 1,2,1 against 5 on 2,1,1 (``mpiexec -n 2 python benchmarks/pressure_ranks.py
#: 120,65,60 1,2,1``); SSCP-I x 100: 7 with lines along x (its serial axis) and along y
LINE_LOST_ITERATIONS = {"sediment-l1": 13 / 5, "sscp1-x100": 1.0}
ALPHA, BETA = 2e-6, 1e10  # assumed interconnect: latency [s], bandwidth [B/s]


def serial_costs(path, dt_particle):
    """``(w_f, w_p, pressure core-s per cell-step)`` from a serial coupled bench."""
    r = json.loads(Path(path).read_text())
    threads = r["machine"]["numba_threads"]
    dt_f, cells, particles = r["fluid_dt"], r["fluid_cells"], r["particles"]
    split, fluid = r["split_seconds_per_simulated_second"], r["fluid_split"]
    w_f = threads * (fluid["momentum"] + fluid["les"]) * dt_f / cells
    w_p = threads * (split["dem"] + split["coupling"]) * dt_particle / particles
    w_pressure = threads * fluid["pressure"] * dt_f / cells
    return w_f, w_p, w_pressure


#: halo fills per block level and cycle (module docstring)
FILLS_PER_LEVEL = 11


def pressure_plan(case, dims):
    """``(cells per cycle on the largest block, seconds of halo messages per cycle, gathered
    cells N_G, line-relaxation axis)`` of the distributed multigrid on ``dims`` blocks."""
    decomposition = BlockDecomposition(case["shape"], dims, case["periodic"])
    line = DistributedMultigrid.line_axis_of(case["faces"], case["periodic"], decomposition)
    levels, (faces_g, _) = plan_levels(case["faces"], decomposition.splits, line,
                                       GATHER_CELLS, 512)
    cells, halo = 0, 0.0
    for index, (_, splits, _) in enumerate(levels):
        block = [max(np.diff(v)) for v in splits]
        cells += int(math.prod(block))
        for a in range(3):
            if dims[a] > 1:
                area = math.prod(block[b] for b in range(3) if b != a)
                fills = FILLS_PER_LEVEL + (1 if index == 0 else 0)  # and the operator's
                halo += fills * 2 * (ALPHA + 8 * area / BETA)
    n_g = int(math.prod(f.size - 1 for f in faces_g))
    cells += serial_cycle_cells(faces_g, DistributedMultigrid.line_axis_of(
        case["faces"], case["periodic"]), 512)
    return cells, halo, n_g, line


def multigrid_cost(sediment_case):
    """Core-seconds per cell of a cycle on the ranks (module docstring: the sediment grid
    on 2 ranks, rank 0's pressure time per iteration less its modelled messages, over the
    planned cells)."""
    r = json.loads((BENCH / "fluid_ranks_multigrid" / "results.json").read_text())
    cells, halo, n_g, _ = pressure_plan(sediment_case, (2, 1, 1))
    costs = []
    for entry in r["rounds"]:
        ranks = entry["ranks"]
        per_iteration = (ranks["split_seconds_per_step_rank0"]["pressure"]
                         / ranks["pressure_iterations_mean"])
        costs.append((per_iteration - halo - allgather(8 * n_g, 2)
                      - 4 * reduction(8, 2)) / cells)
    return float(np.median(costs)), float(np.median(
        [e["ranks"]["pressure_iterations_mean"] for e in r["rounds"]]))


def blocks(case, ranks):
    """The blocks ``(px, py, pz)`` the code takes by default on ``ranks``
    (``fluid.solver.automatic_blocks`` of the case's implicit axis, the vertical y preferred
    whole), or None where none of at least two cells fit."""
    try:
        return automatic_blocks(case["shape"], ranks, case["implicit_axis"], (1,))
    except DecompositionError:
        return None


def slab_blocks(case, ranks):
    """``(ranks, 1, 1)``, the slab blocks on which the code solves the pressure by the slab FFT
    (``parallel.fft_pressure.slab_axes``) for a constant coefficient, or None where that
    solve does not apply (a fluid fraction that varies, or too many ranks)."""
    if not case.get("constant_coefficient") or case["shape"][0] < 2 * ranks:
        return None
    decomposition = BlockDecomposition(case["shape"], (ranks, 1, 1), case["periodic"])
    if slab_axes(case["faces"], case["periodic"], decomposition, ranks) is None:
        return None
    return ranks, 1, 1


def bed_lines(case):
    """The particles per grid line of y of the bed taken as uniform from y = 0 up to
    ``bed_height`` [m]."""
    y = np.asarray(case["faces"][1])
    h = case["bed_height"]
    return case["particles"] * np.clip(np.minimum(y[1:], h) - y[:-1], 0.0, None) / h


def y_slabs(case, dims, moving):
    """``(cells, particles)`` of each block along y on ``dims`` blocks, each over ``px pz``
    (the blocks of one y range share it alike): the even splits of the y cells, or with
    ``moving`` the splits the coupled model moves its blocks to
    (``CoupledModel.line_weights``: each y line's cells plus ``PARTICLE_SUBSTEP_CELLS`` s
    per particle, the bed's particles all alike; ``parallel.blocks.GridBlock``)."""
    shape, across = case["shape"], dims[0] * dims[2]
    particles = bed_lines(case)
    cells = np.full(shape[1], shape[0] * shape[2], float)
    line_weights = [np.ones(shape[0]), cells + PARTICLE_SUBSTEP_CELLS * case["substeps"]
                    * particles, np.ones(shape[2])]
    if moving:
        splits = GridBlock.decomposition_of(shape, case["periodic"], math.prod(dims), dims,
                                            line_weights).splits[1]
    else:
        splits = BlockDecomposition(shape, dims, case["periodic"]).splits[1]
    bounds = list(zip(splits[:-1], splits[1:]))
    return (np.array([cells[lo:hi].sum() for lo, hi in bounds]) / across,
            np.array([particles[lo:hi].sum() for lo, hi in bounds]) / across)


def alltoall(nbytes, ranks):
    """An all-to-all in which every rank sends ``nbytes`` in all, in ``ranks - 1`` messages."""
    return (ranks - 1) * ALPHA + nbytes / BETA


def slab_exchanges(case, ranks):
    """Seconds of the slab FFT solve's two all-to-alls per solve: the real FFT of the block
    along r, complex (16 bytes) for n_r / 2 + 1 wavenumbers, (P - 1) / P of it sent."""
    n_r = case["shape"][2]
    block_bytes = 16 * case["cells"] / ranks * (n_r // 2 + 1) / n_r
    return 2 * alltoall(block_bytes * (ranks - 1) / ranks, ranks)


def slab_cost(case):
    """Core-seconds per cell-step of the slab FFT solve on the ranks: the median over the
    alternated rounds of the 2-rank sediment benchmark (``benchmarks/coupled_ranks_dual``)
    of rank 0's pressure time over that of the 2 threads, times the serial pressure time,
    less the modelled exchanges. Returns it and the median ratio."""
    r = json.loads((BENCH / "coupled_ranks_dual" / "sediment-channel.json").read_text())
    ratio = float(np.median([e["ranks"]["fluid_split"]["pressure"]
                             / e["threads"]["fluid_split"]["pressure"] for e in r["rounds"]]))
    per_step = ratio * case["w_pressure"] * case["cells"] / 2 - slab_exchanges(case, 2)
    return per_step / (case["cells"] / 2), ratio


def reduction(nbytes, ranks):
    return 2 * ALPHA * math.log2(max(ranks, 2)) + 2 * nbytes / BETA


def allgather(nbytes, ranks):
    """An allgather that brings ``nbytes`` in all to every rank."""
    return ALPHA * math.log2(max(ranks, 2)) + nbytes / BETA


def step_time(case, ranks, w_mg, w_slab, slab=False, moving=True):
    """Seconds per fluid step and rank on ``ranks`` (None where no blocks fit): on the
    default blocks, the pressure by the slab FFT where it applies to them, else the
    multigrid; ``slab``: on the slab blocks (None where the slab solve does not apply).
    Where the blocks split y: the busiest block along y, its y range where the coupled
    model moves its blocks after the load (``moving``, ``y_slabs``) or of the even splits,
    its pressure time in proportion to its cells."""
    shape, n_c, n_p, s = case["shape"], case["cells"], case["particles"], case["substeps"]
    if ranks == 1:
        return (case["w_f"] * n_c + case["w_p"] * s * n_p + case["w_pressure"] * n_c), {}
    slab_dims = slab_blocks(case, ranks)
    dims = slab_dims if slab else blocks(case, ranks)
    if dims is None:
        return None, {}
    block = [shape[a] / dims[a] for a in range(3)]
    # face cells per neighbour of each split axis
    faces = [(dims[a] > 1, math.prod(block[b] for b in range(3) if b != a)) for a in range(3)]
    neighbours = [(2, area) for split_axis, area in faces if split_axis]
    lines = 0.0
    m = case["implicit_axis"]
    if dims[m] > 1:  # the line transposition: 5 numbers per cell there, 3 back
        share = (n_c / ranks) * (dims[m] - 1) / dims[m]
        lines = alltoall(8 * 5 * share, dims[m]) + alltoall(8 * 3 * share, dims[m])
    if slab_dims == dims:
        cells, n_g, iterations = None, None, 1
        pressure = w_slab * n_c / ranks + slab_exchanges(case, ranks)
    else:
        cells, halo, n_g, line = pressure_plan(case, dims)
        serial_line = DistributedMultigrid.line_axis_of(case["faces"], case["periodic"])
        iterations = case["iterations"] * (case["line_lost_iterations"]
                                           if line != serial_line else 1.0)
        pressure = iterations * (w_mg * cells + halo + allgather(8 * n_g, ranks)
                                 + 4 * reduction(8, ranks))
    # the busiest rank: the bed (uniform below bed_height) spreads over every block alike
    # unless the blocks split the vertical y, where the blocks along y differ
    share = 1.0 / ranks
    compute = case["w_f"] * n_c / ranks + case["w_p"] * s * n_p / ranks
    if dims[1] > 1:
        y_cells, y_particles = y_slabs(case, dims, moving)
        per_slab = case["w_f"] * y_cells + case["w_p"] * s * y_particles \
            + pressure * y_cells / (n_c / ranks)
        busiest = int(np.argmax(per_slab))
        share = y_particles[busiest] / n_p
        compute = per_slab[busiest] - pressure * y_cells[busiest] / (n_c / ranks)
        pressure = pressure * y_cells[busiest] / (n_c / ranks)
    # the particles within a cut-off of a face: the block's share times cut-off / length
    lengths = [case["lengths"][a] / dims[a] for a in range(3)]
    ghosts = sum(2 * (n_p * share) * case["cutoff"] / length
                 for (split_axis, _), length in zip(faces, lengths) if split_axis)
    ghost_time = s * (sum(n * ALPHA for n, _ in neighbours) + 80 * ghosts / BETA)
    fields = sum(n * (8 * ALPHA + 1.42e3 * area / BETA) for n, area in neighbours)
    dual = reduction(17 * 8 * case["particle_grid"], ranks) * 4 if case["particle_grid"] else 0
    other = ghost_time + fields + 27 * reduction(8, ranks) + dual + lines
    total = compute + pressure + other
    return total, {"blocks": ",".join(str(d) for d in dims), "iterations": iterations,
                   "busiest_particle_share_over_mean": share * ranks,
                   "pressure_solve": "slab FFT" if cells is None else "multigrid",
                   "pressure_cells_per_cycle": cells, "gathered_cells": n_g,
                   "compute": compute, "pressure": pressure, "traffic_other": other,
                   "dual_grid_reductions": dual, "line_transposition": lines}


def sediment_faces():
    """The sediment channel's grid at l = 1 (``grainflow bench fluid``'s)."""
    grid = StructuredGrid(axis_faces(Uniform(0.0, 0.12, 120)),
                          axis_faces(WallRefined(0.0, 0.04, 65, 2.0e-4, 20)),
                          axis_faces(Uniform(0.0, 0.06, 60)))
    return grid.faces


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--output", default="benchmarks/cost_model")
    args = parser.parse_args()
    sediment = serial_costs(BENCH / "sediment_l1_frozen_bench.json", 0.00053 / 33)
    sscp1 = serial_costs(BENCH / "sscp1_bench_developed_late_df44938.json", 0.0002 / 10)
    x100 = (186, 464, 28)
    cases = {
        # the full sediment channel, l = 1 (the case's 33 sub-steps)
        "sediment-l1": {"shape": (120, 65, 60), "cells": 468000, "particles": 115728,
                        "substeps": 33, "lengths": (0.12, 0.04, 0.06),
                        "faces": sediment_faces(), "periodic": (True, False, True),
                        "cutoff": 2 * 5e-4 + 1e-4, "particle_grid": 80 * 27 * 40,
                        "constant_coefficient": True, "implicit_axis": 1,
                        "bed_height": 0.008,  # the case's insertion region
                        "w_f": sediment[0], "w_p": sediment[1], "w_pressure": sediment[2]},
        # SSCP-I x 100 (4.64 x per axis: 186 x 464 x 28 cells, 9.3 M beads, single grid)
        "sscp1-x100": {"shape": x100, "cells": math.prod(x100),
                       "particles": 9294800, "substeps": 10,
                       "lengths": (0.23 * 4.64, 1.22 * 4.64, 0.076 * 4.64),
                       "faces": tuple(np.linspace(0.0, length * 4.64, n + 1) for length, n
                                      in zip((0.23, 1.22, 0.076), x100)),
                       "periodic": (False, False, False), "iterations": 7.0,
                       "implicit_axis": 0,
                       # a bubbling bed of 0.3 m (assumed; 0.16 m packed) x 4.64
                       "bed_height": 0.3 * 4.64,
                       "cutoff": 2 * 1.628e-3 + 5e-4, "particle_grid": 0,
                       "w_f": sscp1[0], "w_p": sscp1[1], "w_pressure": sscp1[2]},
    }
    for name, case in cases.items():
        case["line_lost_iterations"] = LINE_LOST_ITERATIONS[name]
    w_mg, two_rank_iterations = multigrid_cost(cases["sediment-l1"])
    w_slab, slab_ratio = slab_cost(cases["sediment-l1"])
    cases["sediment-l1"]["iterations"] = two_rank_iterations
    out = {"assumptions": {"alpha_s": ALPHA, "beta_bytes_per_s": BETA,
                           "multigrid_core_seconds_per_cell_cycle": w_mg,
                           "slab_fft_core_seconds_per_cell_step": w_slab,
                           "slab_fft_over_threads_2_ranks": slab_ratio,
                           "iterations": {k: c["iterations"] for k, c in cases.items()},
                           "iterations_factor_line_axis_split": LINE_LOST_ITERATIONS,
                           "bed_height_m": {k: c["bed_height"] for k, c in cases.items()}},
           "cases": {}}
    for name, case in cases.items():
        serial, _ = step_time(case, 1, w_mg, w_slab)
        rows = []
        for ranks in (2, 8, 16, 64, 512, 1024):
            for slab in (False, True):
                t, parts = step_time(case, ranks, w_mg, w_slab, slab)
                if slab and (t is None or parts["blocks"] == rows[-1].get("blocks")):
                    continue
                even, even_parts = step_time(case, ranks, w_mg, w_slab, slab, moving=False)
                rows.append({"ranks": ranks, "seconds_per_step": t,
                             "efficiency": None if t is None else serial / (ranks * t),
                             "efficiency_even_blocks": None if even is None
                             else serial / (ranks * even),
                             "busiest_particle_share_even_blocks": even_parts.get(
                                 "busiest_particle_share_over_mean"), **parts})
        out["cases"][name] = {"serial_core_seconds_per_step": serial, "rows": rows}
        print(f"{name}: serial {serial:.3g} core-s per fluid step")
        for r in rows:
            if r["seconds_per_step"] is None:
                print(f"  {r['ranks']:5d} ranks: no blocks of >= 2 cells")
                continue
            if r["pressure_solve"] == "slab FFT":
                solve = "slab FFT"
            else:
                solve = (f"multigrid, {r['iterations']:.0f} iterations, "
                         f"{r['pressure_cells_per_cycle']} cells per cycle, gathered "
                         f"{r['gathered_cells']}")
            print(f"  {r['ranks']:5d} ranks ({r['blocks']}): {r['seconds_per_step']:.3g} s per "
                  f"step, efficiency {r['efficiency']:.2f}; compute {r['compute']:.3g}, "
                  f"pressure {r['pressure']:.3g} ({solve}), other traffic "
                  f"{r['traffic_other']:.3g} (dual grid {r['dual_grid_reductions']:.3g}, "
                  f"lines {r['line_transposition']:.3g}); busiest rank's particles "
                  f"{r['busiest_particle_share_over_mean']:.2f} x the mean (on even blocks "
                  f"{r['busiest_particle_share_even_blocks']:.2f} x, efficiency "
                  f"{r['efficiency_even_blocks']:.2f})")
    path = Path(args.output)
    path.mkdir(parents=True, exist_ok=True)
    (path / "results.json").write_text(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
