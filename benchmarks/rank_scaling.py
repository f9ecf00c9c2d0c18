"""Weak scaling of the coupled model on MPI ranks: messages, bytes and pressure iterations.

The bubbling bed (``grainflow run bubbling-bed``: 3000 beads, 12 x 61 x 2 cells, dynamic
Smagorinsky) is repeated N times along x (N x 0.08 m wide, 12 N x 61 x 2 cells, 3000 N
beads on an FCC lattice from the floor up, the full inflow of 2.2 m/s from the start, so
that the pressure solve has work from the first step) and run on N ranks of N x 1 x 1
blocks, each
rank holding one copy's worth of cells and beads:
``mpiexec -n N grainflow bench sscp1 --case bubbling-bed --decomposition N,1,1 ...``.
For N = 1 .. ``--max-ranks`` it records, per fluid step and rank, the messages sent, the
bytes sent and the seconds inside MPI (``parallel.communicator.Traffic``), the pressure
iterations per solve, and the wall time. On a machine with fewer cores than ranks the
ranks are oversubscribed: the wall times and MPI seconds then measure the sharing of the
cores, not the code; the message counts, volumes and iterations do not depend on it. Usage::

    python benchmarks/rank_scaling.py --max-ranks 8 --output benchmarks/rank_scaling
    python benchmarks/rank_scaling.py --max-ranks 8 --set fluid.pressure_method=mgpcg \
        --output benchmarks/rank_scaling/mgpcg

writes ``<output>/results.json`` and a table ``<output>/results.md``.
"""

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

WIDTH, CELLS_X, BEADS = 0.08, 12, 3000


def overrides(copies):
    """The ``--set`` values of the bed repeated ``copies`` times along x."""
    width = WIDTH * copies
    return [f"domain.upper=[{width:.6g}, 0.4, 0.0163]",
            f"fluid.cells=[{CELLS_X * copies}, 61, 2]",
            f"particles.insert.0.count={BEADS * copies}", "particles.insert.0.method=fcc",
            "particles.insert.0.spacing=1.02", "fluid.inflow_ramp_time=0.0",
            f"particles.insert.0.region_upper=[{width:.6g}, 0.2, 0.0163]"]


def bench(ranks, steps, warmup, extra=()):
    mpiexec = shutil.which("mpiexec", path=str(Path(sys.executable).parent)) or "mpiexec"
    with tempfile.TemporaryDirectory() as scratch:
        out = Path(scratch) / "bench.json"
        command = [sys.executable, "-m", "grainflow.cli", "bench", "sscp1", "--case",
                   "bubbling-bed", "--steps", str(steps), "--warmup", str(warmup),
                   "--json", str(out)]
        for item in [*overrides(ranks), *extra]:
            command += ["--set", item]
        if ranks > 1:
            command = [mpiexec, "-n", str(ranks), *command, "--decomposition", f"{ranks},1,1"]
        env = dict(os.environ, NUMBA_NUM_THREADS="1")
        done = subprocess.run(command, env=env, capture_output=True, text=True)
        if done.returncode != 0:
            raise SystemExit(f"{ranks} ranks: exit {done.returncode}: {done.stderr[-2000:]}")
        return json.loads(out.read_text()), " ".join(command[command.index("bench") - 1:])


def row(ranks, result):
    traffic = result.get("traffic")
    per = traffic["per_fluid_step"] if traffic else {"messages": [0], "bytes": [0]}
    seconds_per_step = result["wall_seconds_per_simulated_second"] * result["fluid_dt"]
    return {"ranks": ranks, "particles": result["particles"],
            "fluid_cells": result["fluid_cells"],
            "messages_per_step_rank_max": float(max(per["messages"])),
            "messages_per_step_rank_mean": float(np.mean(per["messages"])),
            "kbytes_per_step_rank_max": float(max(per["bytes"])) / 1e3,
            "kbytes_per_step_rank_mean": float(np.mean(per["bytes"])) / 1e3,
            "pressure_iterations": result["pressure_iterations_mean"],
            "wall_seconds_per_step": seconds_per_step,
            "mpi_share_max": float(max(traffic["mpi_share"])) if traffic else 0.0,
            "by_kind_rank0": traffic["by_kind_rank0"] if traffic else {}}


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--max-ranks", type=int, default=8)
    parser.add_argument("--steps", type=int, default=5)
    parser.add_argument("--warmup", type=int, default=2)
    parser.add_argument("--output", default="benchmarks/rank_scaling")
    parser.add_argument("--set", action="append", default=[], metavar="SECTION.KEY=VALUE",
                        help="more case settings, e.g. fluid.pressure_model=A (a variable "
                             "coefficient: the MG-PCG instead of the gathered direct solve)")
    args = parser.parse_args()
    rows, commands = [], {}
    for ranks in range(1, args.max_ranks + 1):
        result, commands[ranks] = bench(ranks, args.steps, args.warmup, args.set)
        rows.append(row(ranks, result))
        r = rows[-1]
        print(f"{ranks} ranks: {r['messages_per_step_rank_max']:.0f} messages, "
              f"{r['kbytes_per_step_rank_max']:.1f} kB per step and rank (largest), "
              f"{r['pressure_iterations']:.1f} pressure iterations, "
              f"{r['wall_seconds_per_step']:.3f} s per step", flush=True)
    out = Path(args.output)
    out.mkdir(parents=True, exist_ok=True)
    cores = os.cpu_count()
    (out / "results.json").write_text(json.dumps(
        {"case": "bubbling bed repeated N times along x on N ranks (N x 1 x 1 blocks)",
         "cores": cores, "steps": args.steps, "warmup": args.warmup, "rows": rows,
         "commands": commands}, indent=2))
    lines = ["| ranks | beads | cells | messages / step / rank (max, mean) | kB sent / step / "
             "rank (max, mean) | pressure iterations | wall s / step |",
             "|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['ranks']} | {r['particles']} | {r['fluid_cells']} | "
                     f"{r['messages_per_step_rank_max']:.0f}, "
                     f"{r['messages_per_step_rank_mean']:.0f} | "
                     f"{r['kbytes_per_step_rank_max']:.1f}, "
                     f"{r['kbytes_per_step_rank_mean']:.1f} | {r['pressure_iterations']:.1f} "
                     f"| {r['wall_seconds_per_step']:.3f}"
                     + (" (oversubscribed)" if r["ranks"] > cores else "") + " |")
    (out / "results.md").write_text("\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
