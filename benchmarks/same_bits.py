"""Do two commits give the same bits? Short runs of the registered cases at both, compared
array by array.

Each case runs at both commits with the same thread count (``NUMBA_NUM_THREADS``, default 1)
from its own checkout (``git worktree``, removed afterwards), ``grainflow run CASE --smoke``
(200 steps) or the short overrides below; then every array of the two ``checkpoint.npz``
files (particles, contacts, neighbour rows, fluid fields, coupling state) and the
``timeseries.csv`` rows are compared exactly; the resolved case text is compared by its keys
(a commit may add case-file keys with their defaults). Particles-in-fluid cases, which write
no checkpoint, compare their time series.

    python benchmarks/same_bits.py BASE [HEAD] [--threads 1] [--output benchmarks/same_bits]

writes ``<output>/<base>_<head>.md`` with one row per case (equal or the first differing
arrays).
"""

import argparse
import csv
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

#: (case, extra arguments of ``grainflow run``)
CASES = (
    ("settle-box", ["--smoke"]),
    ("fluidized-column", ["--smoke"]),
    ("bubbling-bed", ["--smoke"]),
    ("sscp1", ["--set", "domain.upper=[0.046, 0.61, 0.0163]", "--set", "fluid.cells=[8, 50, 2]",
               "--set", "particles.insert.0.count=1500",
               "--set", "particles.insert.0.region_upper=[0.046, 0.2, 0.0163]",
               "--set", "probes.2.point=[0.023, 0.0061, 0.00815]",
               "--set", "probes.3.point=[0.023, 0.6039, 0.00815]",
               "--set", "probes.0.point=[0.008625, 0.0413, 0.00815]",
               "--set", "probes.1.point=[0.008625, 0.3461, 0.00815]",
               "--set", "time.end_time=0.01"]),
    ("sediment-channel", ["--smoke", "--set", "coupling.parcel_factor=2"]),
    ("hard-sphere-bed", ["--smoke"]),
    ("settling-sphere", ["--set", "time.end_time=0.05"]),
    ("bouncing-sphere", []),
)


def git(*args, cwd=None):
    return subprocess.run(["git", *args], check=True, capture_output=True, text=True,
                          cwd=cwd).stdout.strip()


def run_case(checkout, case, extra, output, threads):
    env = dict(os.environ, NUMBA_NUM_THREADS=str(threads),
               PYTHONPATH=str(Path(checkout) / "src"))
    command = [sys.executable, "-m", "grainflow.cli", "run", case, "--quiet", "--output",
               str(output), *extra]
    done = subprocess.run(command, env=env, capture_output=True, text=True)
    if done.returncode != 0:
        raise RuntimeError(f"{case} at {checkout}: exit {done.returncode}: "
                           f"{done.stderr.strip().splitlines()[-1:]}")


#: checkpoint entries that describe the run rather than its state: the resolved case text
#: (a commit may add case-file keys with defaults) and the package versions
METADATA = ("config_toml", "versions", "fingerprint")


def config_keys_added(first, second):
    """Case-file keys in the second run's config.toml that the first one lacks (new keys with
    their defaults), as 'table.key' strings."""
    import tomllib

    def flat(data, prefix=""):
        keys = set()
        for key, value in data.items():
            name = f"{prefix}{key}"
            keys |= flat(value, name + ".") if isinstance(value, dict) else {name}
        return keys
    texts = [tomllib.loads((Path(d) / "config.toml").read_text()) for d in (first, second)]
    return sorted(flat(texts[1]) - flat(texts[0])), sorted(flat(texts[0]) - flat(texts[1]))


def compare(first, second):
    """Names of the state arrays (and 'timeseries') that differ between two run folders;
    the case text and versions are left out (``METADATA``)."""
    differing = []
    a_path, b_path = Path(first) / "checkpoint.npz", Path(second) / "checkpoint.npz"
    if a_path.exists() != b_path.exists():  # a commit that writes no checkpoint for it
        differing.append(f"checkpoint (written by the {'first' if a_path.exists() else 'second'}"
                         f" commit only)")
    elif a_path.exists():
        a, b = np.load(a_path, allow_pickle=True), np.load(b_path, allow_pickle=True)
        for key in sorted(set(a.files) | set(b.files)):
            if key in METADATA:
                continue
            if key not in a.files or key not in b.files:
                differing.append(f"{key} (only in one)")
                continue
            x, y = a[key], b[key]
            if x.dtype.kind in "fc":
                same = x.shape == y.shape and np.array_equal(x, y, equal_nan=True)
            else:
                same = x.shape == y.shape and np.array_equal(x, y)
            if not same:
                differing.append(key)
    rows = [list(csv.reader(open(Path(d) / "timeseries.csv"))) for d in (first, second)]
    if rows[0] != rows[1]:
        common = [k for k in rows[0][0] if k in rows[1][0]] if rows[0] and rows[1] else []
        columns = [[[r[head.index(k)] for k in common] for r in table[1:]]
                   for table, head in ((rows[0], rows[0][0]), (rows[1], rows[1][0]))]
        added = sorted(set(rows[1][0]) ^ set(rows[0][0])) if rows[0] and rows[1] else []
        if common and columns[0] == columns[1]:  # the same values, columns added / removed
            differing.append(f"timeseries columns {', '.join(added)} (the others equal)")
        else:
            differing.append("timeseries")
    return differing


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("base")
    parser.add_argument("head", nargs="?", default="HEAD")
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--output", default="benchmarks/same_bits")
    parser.add_argument("--cases", default=",".join(c for c, _ in CASES))
    args = parser.parse_args(argv)
    chosen = [c for c in CASES if c[0] in args.cases.split(",")]
    commits = [git("rev-parse", "--short", ref) for ref in (args.base, args.head)]
    lines = [f"# Same bits: {commits[0]} against {commits[1]}", "",
             f"`python benchmarks/same_bits.py {args.base} {args.head} --threads "
             f"{args.threads}`: each case run at both commits with NUMBA_NUM_THREADS="
             f"{args.threads}; every checkpoint array and the time series compared exactly.",
             "", "| case | run | result |", "|---|---|---|"]
    with tempfile.TemporaryDirectory() as tmp:
        checkouts = []
        for commit in commits:
            path = Path(tmp) / f"src_{commit}"
            git("worktree", "add", "--detach", str(path), commit)
            checkouts.append(path)
        try:
            for case, extra in chosen:
                outs = [Path(tmp) / f"{case}_{commit}" for commit in commits]
                for checkout, out in zip(checkouts, outs):
                    run_case(checkout, case, extra, out, args.threads)
                differing = compare(*outs)
                added, removed = config_keys_added(*outs)
                result = "same bits" if not differing else "differs: " + ", ".join(differing)
                if added or removed:
                    result += (f" (case text: keys added {', '.join(added) or 'none'}; "
                               f"removed {', '.join(removed) or 'none'})")
                print(f"{case}: {result}", flush=True)
                lines.append(f"| {case} | `grainflow run {case} {' '.join(extra)}` | "
                             f"{result} |")
        finally:
            for path in checkouts:
                git("worktree", "remove", "--force", str(path))
    folder = Path(args.output)
    folder.mkdir(parents=True, exist_ok=True)
    (folder / f"{commits[0]}_{commits[1]}.md").write_text("\n".join(lines) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
