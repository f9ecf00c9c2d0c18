"""The full sediment channel through the command line on MPI ranks against one process.

``grainflow run sediment-channel`` (case 1, l = 1: 115,728 grains, 120 x 65 x 60 cells, the
dynamic Smagorinsky model, the dual grid) runs ``--steps`` coupled steps once on one process
and once under ``mpiexec -n R``, from the same start, with the pressure solved to a relative
residual of 1e-10 (the case's 1e-6 would set the differences). Their time series and last
snapshots (every grain by ident, the fluid fields of the whole grid) are compared, as
maxima of the differences relative to each quantity's largest value. ``--set`` adds case
overrides to both runs (``contact.restitution_coefficient=1.0``: contacts without a
dashpot, whose force begins at zero, so that a contact beginning one step apart in the two
runs does not jump the velocities). Usage::

    python benchmarks/sediment_ranks.py --steps 100 --ranks 2 \
        --output benchmarks/sediment_ranks [--set KEY=VALUE ...] [--label NAME]

writes ``<output>/<label>.json`` (the differences, the wall times, the commands) and keeps
the two run folders under ``runs/sediment_ranks/<label>``.
"""

import argparse
import csv
import json
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

#: the case's coupled step [s]: 33 particle steps of 8.0303e-6 s
COUPLED_DT = 33 * 8.03030303030303e-6
#: solver columns (set by each solver's path below its tolerance) and the rebuild count
SKIPPED = ("pressure_iterations", "max_continuity_residual", "neighbor_rebuilds", "step",
           "time")


def grainflow(ranks, args):
    """The command line of ``grainflow`` (under ``mpiexec -n ranks`` when ranks > 1)."""
    command = [sys.executable, "-m", "grainflow.cli", *args]
    if ranks > 1:
        mpiexec = shutil.which("mpiexec", path=str(Path(sys.executable).parent)) or "mpiexec"
        command = [mpiexec, "-n", str(ranks), *command]
    return command


def run(ranks, folder, steps, overrides, threads):
    """Run the case for ``steps`` coupled steps into ``folder``; returns the wall time [s]."""
    end = steps * COUPLED_DT  # the last step's snapshot on the snapshot schedule
    args = ["run", "sediment-channel", "--output", str(folder), "--overwrite", "--quiet",
            "--stop-time", f"{end:.12g}", "--set", "fluid.pressure_tolerance=1e-10",
            "--set", f"output.timeseries_interval={10 * COUPLED_DT:.12g}",
            "--set", f"output.snapshot_interval={end:.12g}", "--set", "output.plot=false"]
    for item in overrides:
        args += ["--set", item]
    env = dict(os.environ, NUMBA_NUM_THREADS=str(max(1, threads // ranks)))
    start = time.perf_counter()
    done = subprocess.run(grainflow(ranks, args), env=env, capture_output=True, text=True)
    if done.returncode != 0:
        raise SystemExit(f"{ranks} rank(s): exit {done.returncode}: {done.stderr[-2000:]}")
    return time.perf_counter() - start, " ".join(args)


def rows(path):
    with open(path) as handle:
        table = list(csv.DictReader(handle))
    return {key: np.array([float(r[key]) for r in table]) for key in table[0]}


def last_snapshot(path):
    import h5py

    with h5py.File(path, "r") as handle:
        group = handle["snapshots"]
        last = group[sorted(group)[-1]]
        return float(last.attrs["time"]), {k: last[k][()] for k in last}


def compare(serial, ranks, periodic_lengths):
    """Largest differences relative to each quantity's largest value."""
    a, b = rows(serial / "timeseries.csv"), rows(ranks / "timeseries.csv")
    if not np.array_equal(a["step"], b["step"]):
        raise SystemExit("the time series have different steps")
    series = {}
    for key in a:
        if key in SKIPPED:
            continue
        group = [k for k in a if k[:-1] == key[:-1]] if key[-2:] in ("_x", "_y", "_z") \
            else [key]
        scale = max(float(np.abs(a[k]).max()) for k in group) or 1.0
        series[key] = float(np.abs(a[key] - b[key]).max() / scale)
    snapshots = {}
    for name, keys in (("particles.h5", ("position", "velocity", "angular_velocity")),
                       ("fluid.h5", ("velocity", "pressure", "fluid_fraction"))):
        (t_a, x), (t_b, y) = last_snapshot(serial / name), last_snapshot(ranks / name)
        if abs(t_a - t_b) > 1e-12:
            raise SystemExit(f"{name}: last snapshots at {t_a} and {t_b} s")
        for key in keys:
            d = y[key] - x[key]
            if key == "position":
                for axis, length in periodic_lengths.items():
                    d[:, axis] -= length * np.round(d[:, axis] / length)
            snapshots[f"{name}:{key}"] = float(np.abs(d).max() / np.abs(x[key]).max())
    return series, snapshots, len(a["step"])


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=100)
    parser.add_argument("--ranks", type=int, default=2)
    parser.add_argument("--threads", type=int, default=2, help="cores in all")
    parser.add_argument("--set", action="append", default=[], dest="overrides")
    parser.add_argument("--label", default="case")
    parser.add_argument("--output", default="benchmarks/sediment_ranks")
    args = parser.parse_args()
    base = Path("runs/sediment_ranks") / args.label
    walls, commands = {}, {}
    for ranks in (1, args.ranks):
        walls[ranks], commands[ranks] = run(ranks, base / f"ranks{ranks}", args.steps,
                                            args.overrides, args.threads)
        print(f"{ranks} rank(s): {walls[ranks]:.0f} s", flush=True)
    series, snapshots, count = compare(base / "ranks1", base / f"ranks{args.ranks}",
                                       {0: 0.12, 2: 0.06})
    result = {"case": "sediment-channel (case 1, l = 1)", "coupled_steps": args.steps,
              "ranks": args.ranks, "overrides": args.overrides, "rows": count,
              "wall_seconds": {str(k): v for k, v in walls.items()},
              "commands": {str(k): v for k, v in commands.items()},
              "largest_series_difference": max(series.values()),
              "series_differences": series, "snapshot_differences": snapshots}
    out = Path(args.output)
    out.mkdir(parents=True, exist_ok=True)
    (out / f"{args.label}.json").write_text(json.dumps(result, indent=2))
    for key, value in {**snapshots, "series (largest)": result["largest_series_difference"]
                       }.items():
        print(f"{key:36s} {value:.3g}")


if __name__ == "__main__":
    main()
