"""grainflow's DEM against LAMMPS on the same bed, the two codes alternating in one run.

The bed is that of ``grainflow bench dem --size 100k``: 100,000 SSCP-I beads (d = 3.256 mm,
1131 kg/m^3) on an FCC lattice, linear spring-dashpot with tangential history, e = 0.84,
f = 0.35, dt = 2e-5 s, skin 0.5 mm, 500 warm-up and 2000 timed steps. LAMMPS runs the same
bed from ``benchmarks/peer/lammps-dem-bed.in`` (GRANULAR package, gran/hooke/history).

Each round runs every code once, in an order rotated from round to round (grainflow first
in the first round, LAMMPS in the second, ...), so a drift of the machine within the run
falls on all. ``--baseline SRC`` adds a second grainflow, the package in the source folder
SRC (a checkout of an earlier commit: ``git worktree add /tmp/base <commit>`` and
``--baseline /tmp/base/src``), run through ``PYTHONPATH``. ``--grainflow-ranks R`` adds
grainflow decomposed over R MPI ranks (``mpiexec -n R grainflow bench dem``, the ``[mpi]``
extra's launcher, threads / R threads per rank) to the rotation. Reported: particle-steps/s of each
code (grainflow: its own timer over the timed steps; LAMMPS: atoms x steps / "Loop time" of
its timed run), median, min and max over the rounds, and the ratios grainflow / LAMMPS and
grainflow / baseline per round with their medians.

Usage (needs ``lmp`` and ``mpirun``: Debian packages ``lammps`` and ``openmpi-bin``)::

    python benchmarks/dem_vs_lammps.py --rounds 5 --ranks 2 --threads 2 \
        --output benchmarks/dem_vs_lammps

Run it on an otherwise idle machine: both codes use every core given to them.
"""

import argparse
import json
import os
import platform
import re
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
LAMMPS_INPUT = HERE / "peer" / "lammps-dem-bed.in"
LOOP_LINE = re.compile(r"Loop time of ([0-9.eE+-]+) on (\d+) procs for (\d+) steps with "
                       r"(\d+) atoms")


def lammps_loop_rate(screen_text):
    """Particle-steps/s of the last "Loop time of T on P procs for N steps with A atoms"
    line of a LAMMPS screen output: A N / T."""
    matches = LOOP_LINE.findall(screen_text)
    if not matches:
        raise RuntimeError("no 'Loop time' line in the LAMMPS output")
    seconds, _, steps, atoms = matches[-1]
    return int(atoms) * int(steps) / float(seconds), int(atoms), int(steps)


def run_lammps(ranks, workdir):
    screen = Path(workdir) / "lmp.out"
    # LAMMPS's own MPI (Debian's Open MPI): the mpich wheel of the [mpi] extra may come
    # first on PATH under the same name
    command = [shutil.which("mpirun.openmpi") or "mpirun", "-np", str(ranks)]
    if hasattr(os, "geteuid") and os.geteuid() == 0:
        command.append("--allow-run-as-root")
    command += ["lmp", "-in", str(LAMMPS_INPUT), "-log", "none", "-screen", str(screen)]
    env = dict(os.environ, OMP_NUM_THREADS="1")
    subprocess.run(command, check=True, cwd=workdir, env=env, stdout=subprocess.DEVNULL)
    rate, atoms, steps = lammps_loop_rate(screen.read_text())
    return {"code": "lammps", "particle_steps_per_second": rate, "particles": atoms,
            "steps": steps, "ranks": ranks}


def run_grainflow(threads, workdir, source=None):
    """``grainflow bench dem --size 100k`` at ``threads``; ``source``: run the package in
    this source folder instead of the installed one."""
    out = Path(workdir) / "grainflow.json"
    env = dict(os.environ, NUMBA_NUM_THREADS=str(threads))
    if source is not None:
        env["PYTHONPATH"] = str(Path(source).resolve())
    subprocess.run(["grainflow", "bench", "dem", "--size", "100k", "--json", str(out)],
                   check=True, env=env, stdout=subprocess.DEVNULL)
    result = json.loads(out.read_text())[0]
    return {"code": "grainflow", "particle_steps_per_second":
            result["particle_steps_per_second"], "particles": result["particles"],
            "steps": result["steps"], "threads": threads,
            "state_bytes_per_particle": result.get("state_bytes_per_particle")}


def launcher():
    """The ``mpiexec`` beside this Python (the mpich wheel of the ``[mpi]`` extra), else the
    one on PATH."""
    beside = Path(sys.executable).parent / "mpiexec"
    return str(beside) if beside.is_file() else shutil.which("mpiexec")


def run_grainflow_ranks(ranks, threads, workdir, source=None):
    """``mpiexec -n ranks grainflow bench dem --size 100k`` at ``threads // ranks`` threads per
    rank (at least one); ``source``: run the package in this source folder instead of the
    installed one."""
    out = Path(workdir) / "grainflow_ranks.json"
    per_rank = max(1, threads // ranks)
    env = dict(os.environ, NUMBA_NUM_THREADS=str(per_rank))
    if source is not None:
        env["PYTHONPATH"] = str(Path(source).resolve())
    subprocess.run([launcher(), "-n", str(ranks), "grainflow", "bench", "dem", "--size",
                    "100k", "--json", str(out)], check=True, env=env, stdout=subprocess.DEVNULL)
    result = json.loads(out.read_text())[0]
    return {"code": "grainflow_ranks", "particle_steps_per_second":
            result["particle_steps_per_second"], "particles": result["particles"],
            "steps": result["steps"], "ranks": ranks, "threads_per_rank": per_rank,
            "decomposition": result["decomposition"],
            "owned_imbalance": result["owned_imbalance"],
            "state_bytes_per_particle": result.get("state_bytes_per_particle")}


def spread(values):
    return {"median": statistics.median(values), "min": min(values), "max": max(values),
            "n": len(values)}


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--ranks", type=int, default=2, help="LAMMPS MPI ranks")
    parser.add_argument("--threads", type=int, default=2, help="grainflow threads")
    parser.add_argument("--output", default="runs/dem_vs_lammps",
                        help="folder for results.json and results.md")
    parser.add_argument("--baseline", default=None, metavar="SRC",
                        help="also run the grainflow package in this source folder")
    parser.add_argument("--grainflow-ranks", type=int, default=0, metavar="R",
                        help="also run grainflow on R MPI ranks (threads / R threads each)")
    args = parser.parse_args(argv)
    if args.grainflow_ranks and launcher() is None:
        parser.error("--grainflow-ranks: no mpiexec found (pip install 'grainflow[mpi]')")
    if args.baseline is not None and not (Path(args.baseline) / "grainflow").is_dir():
        parser.error(f"--baseline = {args.baseline!r}: allowed a source folder holding the "
                     f"grainflow package (e.g. /tmp/base/src)")
    if args.rounds < 1:
        parser.error(f"--rounds = {args.rounds}: allowed an integer >= 1")
    missing = [tool for tool in ("lmp", "mpirun", "grainflow") if shutil.which(tool) is None]
    if missing:
        print(f"dem_vs_lammps: {', '.join(missing)} not found on PATH (LAMMPS: Debian packages "
              "lammps and openmpi-bin)", file=sys.stderr)
        return 2
    codes = (["grainflow", "lammps"] + (["baseline"] if args.baseline else [])
             + (["grainflow_ranks"] if args.grainflow_ranks else []))
    rounds = []
    with tempfile.TemporaryDirectory() as workdir:
        for index in range(args.rounds):
            order = codes[index % len(codes):] + codes[:index % len(codes)]
            row = {"round": index + 1, "order": order,
                   "started": time.strftime("%Y-%m-%d %H:%M:%S")}
            for code in order:
                if code == "lammps":
                    result = run_lammps(args.ranks, workdir)
                elif code == "grainflow_ranks":
                    result = run_grainflow_ranks(args.grainflow_ranks, args.threads, workdir)
                else:
                    result = run_grainflow(args.threads, workdir,
                                           args.baseline if code == "baseline" else None)
                row[code] = result["particle_steps_per_second"]
                row[f"{code}_run"] = result
            row["ratio"] = row["grainflow"] / row["lammps"]
            line = (f"round {index + 1}: grainflow {row['grainflow']:.3e}, LAMMPS "
                    f"{row['lammps']:.3e} particle-steps/s, ratio {row['ratio']:.3f}")
            if args.baseline:
                row["ratio_to_baseline"] = row["grainflow"] / row["baseline"]
                line += (f"; baseline {row['baseline']:.3e}, grainflow / baseline "
                         f"{row['ratio_to_baseline']:.3f}")
            if args.grainflow_ranks:
                row["ranks_ratio"] = row["grainflow_ranks"] / row["lammps"]
                row["ranks_to_threads"] = row["grainflow_ranks"] / row["grainflow"]
                line += (f"; grainflow on {args.grainflow_ranks} ranks "
                         f"{row['grainflow_ranks']:.3e}, / LAMMPS {row['ranks_ratio']:.3f}, "
                         f"/ threaded {row['ranks_to_threads']:.3f}")
            print(line, flush=True)
            rounds.append(row)
    summary = {"grainflow": spread([r["grainflow"] for r in rounds]),
               "lammps": spread([r["lammps"] for r in rounds]),
               "ratio": spread([r["ratio"] for r in rounds]),
               "threads": args.threads, "ranks": args.ranks,
               "machine": {"node": platform.node(), "processor": platform.processor(),
                           "cpus": os.cpu_count(), "python": platform.python_version()},
               "lammps_version": _lammps_version()}
    if args.baseline:
        summary["baseline"] = spread([r["baseline"] for r in rounds])
        summary["ratio_to_baseline"] = spread([r["ratio_to_baseline"] for r in rounds])
        summary["baseline_source"] = str(args.baseline)
    if args.grainflow_ranks:
        for key in ("grainflow_ranks", "ranks_ratio", "ranks_to_threads"):
            summary[key] = spread([r[key] for r in rounds])
        summary["grainflow_ranks_count"] = args.grainflow_ranks
    folder = Path(args.output)
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "results.json").write_text(json.dumps({"summary": summary, "rounds": rounds},
                                                    indent=2) + "\n")
    (folder / "results.md").write_text(format_markdown(summary, rounds))
    print(format_markdown(summary, rounds), end="")
    return 0


def _lammps_version():
    try:
        text = subprocess.run(["lmp", "-h"], capture_output=True, text=True,
                              timeout=60).stdout
    except (OSError, subprocess.SubprocessError):
        return None
    match = re.search(r"Simulator - (.+)", text)
    return match.group(1).strip() if match else None


def format_markdown(summary, rounds):
    g, lmp, ratio = summary["grainflow"], summary["lammps"], summary["ratio"]
    base = summary.get("baseline")
    lines = [f"# grainflow against LAMMPS, the 100k bed ({len(rounds)} rounds, alternating)",
             "",
             f"grainflow {summary['threads']} threads, LAMMPS {summary['ranks']} MPI ranks "
             f"(LAMMPS {summary['lammps_version']}); particle-steps/s"
             + (f"; baseline: grainflow from {summary['baseline_source']}" if base else "")
             + ".", "",
             "| round | order | grainflow | LAMMPS | ratio |"
             + (" baseline | grainflow / baseline |" if base else ""),
             "|---|---|---|---|---|" + ("---|---|" if base else "")]
    for r in rounds:
        lines.append(f"| {r['round']} | {' then '.join(r['order'])} | {r['grainflow']:.3e} | "
                     f"{r['lammps']:.3e} | {r['ratio']:.3f} |"
                     + (f" {r['baseline']:.3e} | {r['ratio_to_baseline']:.3f} |" if base else ""))
    lines += ["",
              f"Median (min-max): grainflow {g['median']:.3e} ({g['min']:.3e}-{g['max']:.3e}), "
              f"LAMMPS {lmp['median']:.3e} ({lmp['min']:.3e}-{lmp['max']:.3e}), ratio "
              f"{ratio['median']:.3f} ({ratio['min']:.3f}-{ratio['max']:.3f})"
              + (f"; baseline {base['median']:.3e} ({base['min']:.3e}-{base['max']:.3e}), "
                 f"grainflow / baseline {summary['ratio_to_baseline']['median']:.3f} "
                 f"({summary['ratio_to_baseline']['min']:.3f}-"
                 f"{summary['ratio_to_baseline']['max']:.3f})" if base else "") + ".", ""]
    if "grainflow_ranks" in summary:
        count = summary["grainflow_ranks_count"]
        lines += [f"grainflow on {count} MPI ranks ({max(1, summary['threads'] // count)} "
                  f"threads per rank), in the same rotation:", "",
                  "| round | grainflow on ranks | / LAMMPS | / grainflow threaded |",
                  "|---|---|---|---|"]
        lines += [f"| {r['round']} | {r['grainflow_ranks']:.3e} | {r['ranks_ratio']:.3f} | "
                  f"{r['ranks_to_threads']:.3f} |" for r in rounds]
        lines += ["", "Median (min-max): " + ", ".join(
            f"{label} {summary[key]['median']:.3g} ({summary[key]['min']:.3g}-"
            f"{summary[key]['max']:.3g})" for key, label in
            (("grainflow_ranks", "on ranks"), ("ranks_ratio", "/ LAMMPS"),
             ("ranks_to_threads", "/ threaded"))) + ".", ""]
    return "\n".join(lines)


if __name__ == "__main__":
    sys.exit(main())
