"""A coupled case on one process (threads) against the same case on MPI ranks, alternated.

Each round runs ``grainflow bench sscp1 --case CASE`` twice, in an order rotated from
round to round: with NUMBA_NUM_THREADS = ``--threads`` on one process, and under
``mpiexec -n R`` with ``--threads / R`` threads per rank (``--steps`` timed fluid steps
after ``--warmup``, from the case's start). Reports per round the wall time per simulated
second of each, their ratio (threads / ranks: above 1 the ranks are faster), the pressure
iterations and, for the ranks, the messages, bytes and the share of the wall time inside
MPI per fluid step and rank. Usage::

    python benchmarks/coupled_ranks.py --case sscp1 --rounds 5 --ranks 2 --threads 2 \
        --output benchmarks/coupled_ranks

writes ``<output>/<case>.json``. Run it on an otherwise idle machine. With ``--baseline
SRC`` (the source folder of another version, e.g. ``git worktree add /tmp/base <commit>``
and ``/tmp/base/src``) each round runs the case on the ranks with the installed package and
with that one instead of the threads, and reports the rate of the installed one over the
baseline's. With ``--decompositions 1,1,2 2,1,1`` each round runs the threads and the ranks
on each of those blocks, in an order rotated from round to round, and reports each ranks
variant's rate over the threads'.
"""

import argparse
import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path


def bench(case, ranks, threads, steps, warmup, overrides, source=None, decomposition=None,
          from_run=None):
    mpiexec = shutil.which("mpiexec", path=str(Path(sys.executable).parent)) or "mpiexec"
    with tempfile.TemporaryDirectory() as scratch:
        out = Path(scratch) / "bench.json"
        command = [sys.executable, "-m", "grainflow.cli", "bench", "sscp1", "--case", case,
                   "--steps", str(steps), "--warmup", str(warmup), "--json", str(out)]
        for item in overrides:
            command += ["--set", item]
        if from_run:
            command += ["--from-run", str(Path(from_run).resolve())]
        if ranks > 1:
            command = [mpiexec, "-n", str(ranks), *command]
            if decomposition:
                command += ["--decomposition", decomposition]
        env = dict(os.environ, NUMBA_NUM_THREADS=str(max(1, threads // ranks)))
        if source is not None:  # the package in this source folder, not the installed one
            env["PYTHONPATH"] = str(Path(source).resolve())
        done = subprocess.run(command, env=env, capture_output=True, text=True)
        if done.returncode != 0:
            raise SystemExit(f"{ranks} ranks: exit {done.returncode}: {done.stderr[-2000:]}")
        r = json.loads(out.read_text())
    entry = {"ranks": ranks, "threads_per_rank": max(1, threads // ranks),
             "minutes_per_simulated_second": r["minutes_per_simulated_second"],
             "split_seconds_per_simulated_second": r["split_seconds_per_simulated_second"],
             "fluid_split": r["fluid_split"],
             "pressure_iterations": r["pressure_iterations_mean"],
             "particle_steps_per_second": r["particle_steps_per_second"],
             "peak_rss_mb": r["peak_rss_mb"], "load_average": r["machine"]["load_average"]}
    if "traffic" in r:
        per = r["traffic"]["per_fluid_step"]
        entry.update(decomposition=r["decomposition"],
                     messages_per_step=per["messages"], bytes_per_step=per["bytes"],
                     mpi_share=r["traffic"]["mpi_share"])
        if "splits" in r:  # the blocks' split positions and their moves
            entry.update(splits=r["splits"], rebalances=r["rebalances"])
    return entry


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--case", default="sscp1")
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--ranks", type=int, default=2)
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--steps", type=int, default=10)
    parser.add_argument("--warmup", type=int, default=3)
    parser.add_argument("--set", action="append", default=[], dest="overrides")
    parser.add_argument("--output", default="benchmarks/coupled_ranks")
    parser.add_argument("--baseline", metavar="SRC", default=None,
                        help="alternate the ranks with the package in this source folder "
                             "(holding grainflow/) on the ranks, instead of the threads")
    parser.add_argument("--from-run", metavar="DIR", default=None,
                        help="time the developed state of this run directory (its "
                             "config.toml and checkpoint.npz) instead of the case's start")
    parser.add_argument("--decompositions", nargs="+", metavar="PX,PY,PZ", default=None,
                        help="run the ranks on each of these blocks (one variant each, "
                             "alternated with the threads); default the automatic ones")
    args = parser.parse_args()
    if args.baseline and not (Path(args.baseline) / "grainflow").is_dir():
        parser.error(f"--baseline {args.baseline}: no grainflow/ package folder in it")
    if args.baseline and args.decompositions:
        parser.error("--baseline and --decompositions: choose one")
    other = "baseline" if args.baseline else "threads"
    if args.decompositions:
        variants = {other: None, **{f"ranks {d}": d for d in args.decompositions}}
    else:
        variants = {other: None, "ranks": None}
    names = list(variants)
    rounds = []
    for k in range(args.rounds):
        shift = k % len(names)
        order = names[shift:] + names[:shift]
        entry = {"round": k + 1, "order": order}
        for kind in order:
            overrides = list(args.overrides)
            entry[kind] = bench(args.case, 1 if kind == "threads" else args.ranks,
                                args.threads, args.steps, args.warmup, overrides,
                                args.baseline if kind == "baseline" else None,
                                variants[kind], args.from_run)
        line = [f"{other} {entry[other]['minutes_per_simulated_second']:.3g} min"]
        for kind in names[1:]:
            ratio = (entry[other]["minutes_per_simulated_second"]
                     / entry[kind]["minutes_per_simulated_second"])
            entry[f"{other}_over_{kind.replace(' ', '_')}"] = ratio
            line.append(f"{kind} {entry[kind]['minutes_per_simulated_second']:.3g} min "
                        f"({ratio:.2f} x the {other} rate)")
        rounds.append(entry)
        print(f"round {k + 1} (min per simulated s): " + ", ".join(line), flush=True)

    def spread(values):
        return {"median": statistics.median(values), "min": min(values), "max": max(values)}

    summary = {"case": args.case, "ranks": args.ranks, "threads": args.threads,
               "steps": args.steps, "warmup": args.warmup, "overrides": args.overrides,
               "baseline_source": args.baseline, "decompositions": args.decompositions,
               "from_run": args.from_run,
               f"{other}_minutes": spread([r[other]["minutes_per_simulated_second"]
                                           for r in rounds])}
    for kind in names[1:]:
        key = kind.replace(" ", "_")
        summary[f"{key}_minutes"] = spread([r[kind]["minutes_per_simulated_second"]
                                            for r in rounds])
        summary[f"{key}_rate_over_{other}"] = spread([r[f"{other}_over_{key}"]
                                                      for r in rounds])
    out = Path(args.output)
    out.mkdir(parents=True, exist_ok=True)
    (out / f"{args.case}.json").write_text(json.dumps({"summary": summary, "rounds": rounds},
                                                      indent=2))
    print(json.dumps(summary, indent=2))


if __name__ == "__main__":
    main()
