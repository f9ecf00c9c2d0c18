"""The decomposed DEM of two grainflow versions, alternated in one run.

``mpiexec -n R grainflow bench dem --size 100k`` (the bed of ``dem_vs_lammps.py``: 100,000
SSCP-I beads, 500 warm-up and 2000 timed steps) for the installed package and for the
package in a baseline source folder (``git worktree add /tmp/base <commit>``, ``--baseline
/tmp/base/src``), in an order that alternates from round to round, so that a drift of the
machine falls on both. Reported: particle-steps/s of each (the bench's own timer over the
timed steps), median, min and max over the rounds, and the ratio new / baseline per round
with its median.

Usage::

    python benchmarks/dem_ranks_ab.py --baseline /tmp/base/src --rounds 5 --ranks 2 \\
        --threads 2 --output benchmarks/dem_ranks_ab
"""

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))
from dem_vs_lammps import launcher, run_grainflow_ranks, spread  # noqa: E402


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--baseline", required=True, metavar="SRC",
                        help="the source folder of the other version (holding grainflow/)")
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--ranks", type=int, default=2)
    parser.add_argument("--threads", type=int, default=2,
                        help="threads in all (threads / ranks per rank)")
    parser.add_argument("--output", default="runs/dem_ranks_ab")
    args = parser.parse_args(argv)
    if launcher() is None:
        parser.error("no mpiexec found (pip install 'grainflow[mpi]')")
    if not (Path(args.baseline) / "grainflow").is_dir():
        parser.error(f"--baseline = {args.baseline!r}: allowed a source folder holding the "
                     f"grainflow package (e.g. /tmp/base/src)")
    if args.rounds < 1:
        parser.error(f"--rounds = {args.rounds}: allowed an integer >= 1")
    rounds = []
    with tempfile.TemporaryDirectory() as workdir:
        for index in range(args.rounds):
            order = ["new", "baseline"] if index % 2 == 0 else ["baseline", "new"]
            row = {"round": index + 1, "order": order,
                   "started": time.strftime("%Y-%m-%d %H:%M:%S")}
            for code in order:
                result = run_grainflow_ranks(args.ranks, args.threads, workdir,
                                             args.baseline if code == "baseline" else None)
                row[code] = result["particle_steps_per_second"]
                row[f"{code}_run"] = result
            row["ratio"] = row["new"] / row["baseline"]
            print(f"round {index + 1}: new {row['new']:.3e}, baseline {row['baseline']:.3e} "
                  f"particle-steps/s, new / baseline {row['ratio']:.3f}", flush=True)
            rounds.append(row)
    summary = {key: spread([r[key] for r in rounds]) for key in ("new", "baseline", "ratio")}
    summary.update(ranks=args.ranks, threads=args.threads, baseline_source=args.baseline)
    folder = Path(args.output)
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "results.json").write_text(json.dumps({"summary": summary, "rounds": rounds},
                                                    indent=2) + "\n")
    line = ", ".join(f"{key} {summary[key]['median']:.4g} ({summary[key]['min']:.4g}-"
                     f"{summary[key]['max']:.4g})" for key in ("new", "baseline", "ratio"))
    print(f"median (min-max) over {args.rounds} rounds: {line}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
