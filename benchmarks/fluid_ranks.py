"""The flow solver on one process (threads) against the same solver on MPI ranks, alternated.

The case is the sediment-channel grid of ``grainflow bench fluid`` (120 x 65 x 60 cells,
periodic x and z, no-slip bed, free-slip top, water, a held bulk velocity of 0.3 m/s) with
the subgrid model and the pressure method the decomposed solver runs: Vreman and MG-PCG
(serial) against the distributed MG-PCG (``parallel.pressure``, the cycle of
``parallel.multigrid``) on the ranks, both at a relative residual of 1e-6; the ranks pinned
to their cores as ``grainflow run`` pins them (``parallel.launcher.pin_rank``). Each round
runs both, in an order rotated from round to round:

* ``threads``: ``python benchmarks/fluid_ranks.py --child`` with NUMBA_NUM_THREADS=threads;
* ``ranks``: ``mpiexec -n R python benchmarks/fluid_ranks.py --child`` with
  NUMBA_NUM_THREADS=threads / R.

Each times ``--steps`` steps after ``--warmup`` (a fixed dt from an advective CFL of 0.3) and
reports seconds per step, cell-steps per second, the pressure iterations and the split
(momentum, les, pressure). Usage::

    python benchmarks/fluid_ranks.py --rounds 5 --ranks 2 --threads 2 \
        --output benchmarks/fluid_ranks

Run it on an otherwise idle machine.
"""

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

SHAPE = (120, 65, 60)


def solver_on(comm, shape=SHAPE):
    from grainflow.fluid.solver import FlowSolver
    from grainflow.numerics.boundaries import BoundaryConditions, Dirichlet, FreeSlip, Periodic
    from grainflow.numerics.grids import StructuredGrid, Uniform, WallRefined, axis_faces

    nx, ny, nz = shape
    grid = StructuredGrid(axis_faces(Uniform(0.0, 0.12, nx)),
                          axis_faces(WallRefined(0.0, 0.04, ny, 2.0e-4, 20)),
                          axis_faces(Uniform(0.0, 0.06, nz)))
    bcs = BoundaryConditions.from_axes(Periodic(), (Dirichlet(0.0), FreeSlip()), Periodic())
    options = dict(kinematic_viscosity=1.0e-6, density=1000.0, boundary_conditions=bcs,
                   les="vreman", pressure_tolerance=1e-6, pressure_method="mgpcg",
                   target_bulk_velocity=0.3, drive_axis=0)
    rng = np.random.default_rng(1)
    u = np.zeros((3,) + tuple(shape))
    u[0] = 0.3
    u += 0.05 * 0.3 * rng.standard_normal(u.shape)
    if comm is None:
        solver = FlowSolver(grid, **options)
        solver.set_velocity(u)
    else:
        solver = FlowSolver.on_ranks(grid, comm, **options)
        solver.set_velocity(solver.block.cells(u))
    return solver


def child(steps, warmup, out, shape):
    import numba

    from grainflow.parallel.launcher import pin_rank

    pin_rank()  # under mpiexec, as ``grainflow run`` does (before MPI starts)
    from grainflow.parallel.communicator import world

    comm = world()
    solver = solver_on(comm if comm.size > 1 else None, shape)
    dt = 0.3 / solver.cfl(1.0)
    for _ in range(warmup):
        solver.step(dt)
    before = dict(solver.timings)
    if comm.size > 1:
        comm.barrier()
    start = time.perf_counter()
    iterations = []
    for _ in range(steps):
        solver.step(dt)
        iterations.append(int(solver.pressure_solve_info["iterations"]))
    if comm.size > 1:
        comm.barrier()
    per_step = (time.perf_counter() - start) / steps
    if comm.rank == 0:
        split = {k: (solver.timings[k] - before[k]) / steps
                 for k in ("momentum", "les", "pressure")}
        Path(out).write_text(json.dumps({
            "ranks": comm.size, "threads": numba.get_num_threads(),
            "seconds_per_step": per_step, "cell_steps_per_second": int(np.prod(shape)) / per_step,
            "pressure_iterations_mean": float(np.mean(iterations)),
            "split_seconds_per_step_rank0": split,
            "decomposition": None if solver.block is None
            else solver.block.decomposition.describe()}))


def launcher():
    beside = Path(sys.executable).parent / "mpiexec"
    return str(beside) if beside.is_file() else "mpiexec"


def run(code, ranks, threads, steps, warmup, workdir, shape):
    out = Path(workdir) / f"{code}.json"
    command = [sys.executable, __file__, "--child", "--steps", str(steps), "--warmup",
               str(warmup), "--result", str(out), "--shape", ",".join(map(str, shape))]
    per = threads if code == "threads" else max(1, threads // ranks)
    if code == "ranks":
        command = [launcher(), "-n", str(ranks)] + command
    env = dict(os.environ, NUMBA_NUM_THREADS=str(per), OMP_NUM_THREADS="1")
    subprocess.run(command, check=True, env=env, stdout=subprocess.DEVNULL)
    return json.loads(out.read_text())


def spread(values):
    return {"median": statistics.median(values), "min": min(values), "max": max(values)}


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--ranks", type=int, default=2)
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--steps", type=int, default=20)
    parser.add_argument("--warmup", type=int, default=5)
    parser.add_argument("--output", default="runs/fluid_ranks")
    parser.add_argument("--shape", default=",".join(map(str, SHAPE)),
                        help="cells NX,NY,NZ (default the sediment grid)")
    parser.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    parser.add_argument("--result", help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    shape = tuple(int(v) for v in args.shape.split(","))
    if args.child:
        child(args.steps, args.warmup, args.result, shape)
        return 0
    codes = ["threads", "ranks"]
    rounds = []
    with tempfile.TemporaryDirectory() as workdir:
        for index in range(args.rounds):
            order = codes[index % 2:] + codes[:index % 2]
            row = {"round": index + 1, "order": order}
            for code in order:
                row[code] = run(code, args.ranks, args.threads, args.steps, args.warmup,
                                workdir, shape)
            row["ranks_over_threads"] = (row["ranks"]["cell_steps_per_second"]
                                         / row["threads"]["cell_steps_per_second"])
            print(f"round {index + 1}: threads {row['threads']['cell_steps_per_second']:.3e}, "
                  f"ranks {row['ranks']['cell_steps_per_second']:.3e} cell-steps/s "
                  f"(ratio {row['ranks_over_threads']:.3f}; pressure iterations "
                  f"{row['threads']['pressure_iterations_mean']:.1f} / "
                  f"{row['ranks']['pressure_iterations_mean']:.1f})", flush=True)
            rounds.append(row)
    summary = {code: spread([r[code]["cell_steps_per_second"] for r in rounds])
               for code in codes}
    summary["ranks_over_threads"] = spread([r["ranks_over_threads"] for r in rounds])
    summary.update(ranks_count=args.ranks, threads_count=args.threads, shape=shape,
                   steps=args.steps)
    folder = Path(args.output)
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "results.json").write_text(json.dumps({"summary": summary, "rounds": rounds},
                                                    indent=2) + "\n")
    print(json.dumps(summary, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
