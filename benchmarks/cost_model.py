"""A cost model of the coupled model on MPI ranks, calibrated on the measured figures.

Per fluid step and rank, for a case of ``N_c`` fluid cells, ``N_p`` particles and ``s``
particle sub-steps split into ``P`` blocks (the wall-normal axis y kept whole, blocks of at
least two cells; the bed then spreads over every block alike, so the work is balanced):

    T(P) = (w_f N_c + w_p s N_p) / P                      compute (this machine's core rate)
         + t_factor + I(P) [ w_i N_c / P + t_halo(A) + 3 t_red + 2 t_red(coarse)
                             + 2 t_solve ]                          pressure CG
         + s t_ghosts + t_fields(A) + 27 t_red + t_dual             the rest of the traffic

* ``w_f`` (fluid momentum + LES per cell-step), ``w_p`` (DEM + coupling per particle-step)
  and the serial pressure time: the serial benchmarks on this machine
  (``benchmarks/sediment_l1_frozen_bench.json``, ``benchmarks/sscp1_bench_developed_late_
  df44938.json``: 2 threads, counted as 2 core-seconds per second); ``w_i`` (one CG
  iteration per cell) from ``benchmarks/fluid_ranks/results.json`` (the sediment grid on 2
  ranks: the pressure time over its iterations).
* ``I(P)``, the distributed CG's iterations: ``a P^b`` fitted to the weak-scaling series
  (``benchmarks/rank_scaling/results.json``, 2-8 ranks), scaled to the case by its 2-rank
  count where one was measured (the sediment grid: 26.9).
* Messages and bytes per iteration and per step: the weak-scaling series' counts per kind
  (rank 0, one neighbour): 3 point-to-point messages per neighbour and iteration of 6.2
  doubles per face cell, 3 reductions of one number and 2 of the coarse grid's sums; the
  coarse grid (``parallel.pressure``: pieces of about 8 cells) factorised once per step
  and solved twice per iteration on every rank, both timed here on a 7-point operator of
  its shape; per step one ghost exchange per sub-step (80 bytes per ghost particle: the
  block's particles within a cut-off of its faces), 16 field exchanges of 1.42 kB per face
  cell per step and neighbour (the coupling's two-layer halos), 27 more reductions. The
  dual grid adds reductions of its whole particle grid, 17 numbers per particle cell per
  fluid step (deposits and restrictions).
* The network (assumed, not measured here): latency alpha = 2 us, bandwidth beta = 10 GB/s
  per rank; a reduction of n bytes costs 2 alpha log2 P + 2 n / beta, a message
  alpha + n / beta.

The parallel efficiency is ``E(P) = T_serial / (P T(P))``, ``T_serial`` the serial core
time per step with the serial pressure solve. Usage::

    python benchmarks/cost_model.py --output benchmarks/cost_model

writes ``<output>/results.json`` and prints the table.
"""

import argparse
import json
import math
import time
from pathlib import Path

import numpy as np
from scipy import sparse
from scipy.sparse import linalg as sparse_linalg

from grainflow.parallel.decomposition import even_splits
from grainflow.parallel.pressure import coarse_lines

BENCH = Path(__file__).resolve().parent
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


def iteration_fit():
    """``(a, b)`` of ``I(P) = a P^b`` fitted to the weak-scaling iterations (P >= 2)."""
    rows = json.loads((BENCH / "rank_scaling" / "results.json").read_text())["rows"]
    p = np.array([r["ranks"] for r in rows if r["ranks"] >= 2], float)
    it = np.array([r["pressure_iterations"] for r in rows if r["ranks"] >= 2], float)
    b, log_a = np.polyfit(np.log(p), np.log(it), 1)
    return float(np.exp(log_a)), float(b)


def cg_iteration_cost():
    """Core-seconds per cell and CG iteration on the ranks (the sediment grid, 2 ranks)."""
    r = json.loads((BENCH / "fluid_ranks" / "results.json").read_text())
    costs = []
    for entry in r["rounds"]:
        ranks = entry["ranks"]
        cells = int(np.prod(r["summary"]["shape"])) / ranks["ranks"]
        costs.append(ranks["split_seconds_per_step_rank0"]["pressure"]
                     / ranks["pressure_iterations_mean"] / cells)
    return float(np.median(costs)), float(np.median(
        [e["ranks"]["pressure_iterations_mean"] for e in r["rounds"]]))


def blocks(shape, ranks):
    """The most even ``(px, pz)`` with ``px pz = ranks``, ``px <= n_x / 2``, ``pz <= n_z / 2``
    (y whole), or None."""
    best = None
    for px in range(1, ranks + 1):
        if ranks % px:
            continue
        pz = ranks // px
        if shape[0] < 2 * px or shape[2] < 2 * pz:
            continue
        score = abs(math.log((shape[0] / px) / (shape[2] / pz)))
        if best is None or score < best[0]:
            best = (score, px, pz)
    return None if best is None else best[1:]


def coarse_shape(shape, ranks, split):
    """The pressure preconditioner's coarse grid (``parallel.pressure._aggregates``) for
    ``split = (px, pz)`` blocks of ``shape`` (y whole)."""
    splits = [even_splits(n, parts) for n, parts in zip(shape, (split[0], 1, split[1]))]
    return tuple(len(lines) - 1 for lines in coarse_lines(splits, ranks))


_COARSE_TIMES = {}


def coarse_times(shape):
    """``(factor, solve)`` seconds of the sparse LU of a 7-point operator on ``shape``,
    timed here (the coarse operator is factorised on every rank at each change of the
    fluid fraction, and solved twice per iteration)."""
    if shape not in _COARSE_TIMES:
        def second_difference(m):
            return sparse.diags([np.ones(m - 1), -2.0 * np.ones(m), np.ones(m - 1)],
                                [-1, 0, 1])
        eye = [sparse.identity(m) for m in shape]
        a = (sparse.kron(sparse.kron(second_difference(shape[0]), eye[1]), eye[2])
             + sparse.kron(sparse.kron(eye[0], second_difference(shape[1])), eye[2])
             + sparse.kron(sparse.kron(eye[0], eye[1]), second_difference(shape[2]))).tocsc()
        start = time.perf_counter()
        lu = sparse_linalg.splu(a)
        factor = time.perf_counter() - start
        start = time.perf_counter()
        for _ in range(5):
            lu.solve(np.ones(a.shape[0]))
        _COARSE_TIMES[shape] = (factor, (time.perf_counter() - start) / 5)
    return _COARSE_TIMES[shape]


def reduction(nbytes, ranks):
    return 2 * ALPHA * math.log2(max(ranks, 2)) + 2 * nbytes / BETA


def step_time(case, ranks, fit, w_i, scale_iterations, held=False):
    """Seconds per fluid step and rank on ``ranks`` (None where no blocks fit); ``held``:
    the iterations held at their 2-rank count (what a coarse space that scales would
    give)."""
    shape, n_c, n_p, s = case["shape"], case["cells"], case["particles"], case["substeps"]
    if ranks == 1:
        return (case["w_f"] * n_c + case["w_p"] * s * n_p + case["w_pressure"] * n_c), {}
    split = blocks(shape, ranks)
    if split is None:
        return None, {}
    px, pz = split
    bx, bz = shape[0] / px, shape[2] / pz
    faces = [(px > 1, shape[1] * bz), (pz > 1, shape[1] * bx)]  # face cells per neighbour
    neighbours = [(2, area) for split_axis, area in faces if split_axis]
    iterations = scale_iterations * fit[0] * (2 if held else ranks) ** fit[1]
    halo = sum(n * 3 * (ALPHA + 6.2 * 8 * area / BETA) for n, area in neighbours)
    coarse = coarse_shape(shape, ranks, split)
    factor, solve = coarse_times(coarse)
    n_coarse = int(np.prod(coarse))
    pressure = factor + iterations * (w_i * n_c / ranks + halo + 3 * reduction(8, ranks)
                                      + 2 * reduction(8 * n_coarse, ranks) + 2 * solve)
    compute = (case["w_f"] * n_c + case["w_p"] * s * n_p) / ranks
    # the particles within a cut-off of a face: the block's share times cut-off / length
    lengths = [case["lengths"][0] / px, case["lengths"][2] / pz]
    ghosts = sum(2 * (n_p / ranks) * case["cutoff"] / length
                 for (split_axis, _), length in zip(faces, lengths) if split_axis)
    ghost_time = s * (sum(n * ALPHA for n, _ in neighbours) + 80 * ghosts / BETA)
    fields = sum(n * (8 * ALPHA + 1.42e3 * area / BETA) for n, area in neighbours)
    dual = reduction(17 * 8 * case["particle_grid"], ranks) * 4 if case["particle_grid"] else 0
    other = ghost_time + fields + 27 * reduction(8, ranks) + dual
    total = compute + pressure + other
    return total, {"blocks": f"{px},1,{pz}", "iterations": iterations,
                   "coarse_cells": n_coarse, "coarse_factor_seconds": factor,
                   "compute": compute, "pressure": pressure, "traffic_other": other,
                   "dual_grid_reductions": dual}


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--output", default="benchmarks/cost_model")
    args = parser.parse_args()
    fit = iteration_fit()
    w_i, two_rank_iterations = cg_iteration_cost()
    sediment = serial_costs(BENCH / "sediment_l1_frozen_bench.json", 0.00053 / 33)
    sscp1 = serial_costs(BENCH / "sscp1_bench_developed_late_df44938.json", 0.0002 / 10)
    cases = {
        # the full sediment channel, l = 1 (the case's 33 sub-steps)
        "sediment-l1": {"shape": (120, 65, 60), "cells": 468000, "particles": 115728,
                        "substeps": 33, "lengths": (0.12, 0.04, 0.06),
                        "cutoff": 2 * 5e-4 + 1e-4, "particle_grid": 80 * 27 * 40,
                        "w_f": sediment[0], "w_p": sediment[1], "w_pressure": sediment[2],
                        "iteration_scale": two_rank_iterations / (fit[0] * 2 ** fit[1])},
        # SSCP-I x 100 (4.64 x per axis: 186 x 464 x 28 cells, 9.3 M beads, single grid)
        "sscp1-x100": {"shape": (186, 464, 28), "cells": 186 * 464 * 28,
                       "particles": 9294800, "substeps": 10,
                       "lengths": (0.23 * 4.64, 1.22 * 4.64, 0.076 * 4.64),
                       "cutoff": 2 * 1.628e-3 + 5e-4, "particle_grid": 0,
                       "w_f": sscp1[0], "w_p": sscp1[1], "w_pressure": sscp1[2],
                       "iteration_scale": 1.0},
    }
    out = {"assumptions": {"alpha_s": ALPHA, "beta_bytes_per_s": BETA,
                           "iterations_fit": {"a": fit[0], "b": fit[1]},
                           "cg_core_seconds_per_cell_iteration": w_i},
           "cases": {}}
    for name, case in cases.items():
        serial, _ = step_time(case, 1, fit, w_i, case["iteration_scale"])
        rows = []
        for ranks in (2, 8, 64, 512, 1024):
            t, parts = step_time(case, ranks, fit, w_i, case["iteration_scale"])
            held, _ = step_time(case, ranks, fit, w_i, case["iteration_scale"], held=True)
            rows.append({"ranks": ranks, "seconds_per_step": t,
                         "efficiency": None if t is None else serial / (ranks * t),
                         "efficiency_iterations_held": None if held is None
                         else serial / (ranks * held), **parts})
        out["cases"][name] = {"serial_core_seconds_per_step": serial, "rows": rows}
        print(f"{name}: serial {serial:.3g} core-s per fluid step")
        for r in rows:
            if r["seconds_per_step"] is None:
                print(f"  {r['ranks']:5d} ranks: no blocks of >= 2 cells with y whole")
                continue
            print(f"  {r['ranks']:5d} ranks ({r['blocks']}): {r['seconds_per_step']:.3g} s per "
                  f"step, efficiency {r['efficiency']:.2f} (iterations held at 2 ranks' "
                  f"{r['efficiency_iterations_held']:.2f}); compute {r['compute']:.3g}, "
                  f"pressure {r['pressure']:.3g} ({r['iterations']:.0f} iterations), other "
                  f"traffic {r['traffic_other']:.3g} (dual grid {r['dual_grid_reductions']:.3g})")
    path = Path(args.output)
    path.mkdir(parents=True, exist_ok=True)
    (path / "results.json").write_text(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
