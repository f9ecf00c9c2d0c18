"""Companion of ``benchmarks/same_bits.py`` for what that script does not cover: the
particles-in-fluid cases when only one commit writes a ``checkpoint.npz`` (same_bits.py
stops there with FileNotFoundError), the registered cases it does not list, and the
validations (``grainflow validate NAME --quick``).

    NUMBA_NUM_THREADS=1 python benchmarks/same_bits/compare_more.py BASE HEAD --threads 1 \
        [--cases a,b] [--validations a,b] [--output FILE.md]

Each run directory pair is compared file by file:

* ``timeseries.csv`` and every other ``*.csv``: column by column by header name (columns
  present at one commit only are listed), the row counts, and for the common columns the
  rows that differ with the largest absolute / relative difference;
* ``summary.json``, ``metrics.json`` and every other ``*.json``: key by key (flattened),
  keys at one commit only listed, differing values with the largest difference; keys that
  are wall times (``wall``, ``elapsed``, ``seconds``, ``per_s``, ``rate``) are reported
  apart as expected to differ;
* ``checkpoint.npz``: array by array when both commits wrote one (``same_bits.compare``),
  else "only at HEAD".

Uses ``same_bits.run_case`` / ``git`` / worktrees as same_bits.py does; source unchanged.
"""

import argparse
import csv
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
import same_bits  # noqa: E402

CASES = {
    "settling-sphere": ["--set", "time.end_time=0.05"],
    "bouncing-sphere": [],
    "oscillating-sphere": [],
    "fcc-bed": ["--smoke"],
    "ribbed-duct": ["--smoke"],
}
TIMING_WORDS = ("wall", "elapsed", "seconds", "per_s", "rate", "time_s", "runtime",
                "versions", "date", "host", "timers")


def number(text):
    try:
        return float(text)
    except (TypeError, ValueError):
        return None


def compare_csv(a, b):
    ra, rb = list(csv.reader(open(a))), list(csv.reader(open(b)))
    if not ra or not rb:
        return "same" if ra == rb else "one empty"
    ha, hb = ra[0], rb[0]
    notes = []
    only_a = [c for c in ha if c not in hb]
    only_b = [c for c in hb if c not in ha]
    if only_a:
        notes.append(f"columns only at base: {only_a}")
    if only_b:
        notes.append(f"columns only at head: {only_b}")
    if len(ra) != len(rb):
        notes.append(f"rows {len(ra) - 1} vs {len(rb) - 1}")
    n = min(len(ra), len(rb)) - 1
    differing = []
    for col in [c for c in ha if c in hb]:
        ia, ib = ha.index(col), hb.index(col)
        bad, worst_abs, worst_rel = 0, 0.0, 0.0
        for i in range(1, n + 1):
            x, y = ra[i][ia], rb[i][ib]
            if x != y:
                bad += 1
                fx, fy = number(x), number(y)
                if fx is not None and fy is not None:
                    worst_abs = max(worst_abs, abs(fx - fy))
                    worst_rel = max(worst_rel, abs(fx - fy) / max(abs(fx), abs(fy), 1e-300))
        if bad:
            differing.append(f"{col}: {bad}/{n} rows, max |d| {worst_abs:.3g}, "
                             f"rel {worst_rel:.3g}")
    if differing:
        notes.append("differing values in common columns (first "
                     f"{n} rows): " + "; ".join(differing))
    else:
        notes.append(f"common columns identical over the {n} common rows")
    return "; ".join(notes)


def flatten(data, prefix=""):
    out = {}
    if isinstance(data, dict):
        for key, value in data.items():
            out.update(flatten(value, f"{prefix}{key}."))
    elif isinstance(data, list) and data and all(isinstance(v, (dict, list)) for v in data):
        for i, value in enumerate(data):
            out.update(flatten(value, f"{prefix}{i}."))
    else:
        out[prefix[:-1]] = data
    return out


def compare_json(a, b):
    fa, fb = flatten(json.load(open(a))), flatten(json.load(open(b)))
    notes = []
    only_a = sorted(set(fa) - set(fb))
    only_b = sorted(set(fb) - set(fa))
    if only_a:
        notes.append(f"keys only at base: {only_a}")
    if only_b:
        notes.append(f"keys only at head: {only_b}")
    timing, differing = [], []
    for key in sorted(set(fa) & set(fb)):
        if fa[key] == fb[key] or (fa[key] != fa[key] and fb[key] != fb[key]):
            continue
        if any(w in key.lower() for w in TIMING_WORDS):
            timing.append(key)
            continue
        x, y = fa[key], fb[key]
        if isinstance(x, (int, float)) and isinstance(y, (int, float)):
            differing.append(f"{key}: {x!r} vs {y!r}")
        elif isinstance(x, list) and isinstance(y, list):
            xa, ya = np.asarray(x, dtype=object), np.asarray(y, dtype=object)
            try:
                d = np.max(np.abs(np.asarray(x, float) - np.asarray(y, float)))
                differing.append(f"{key}: lists differ, max |d| {d:.3g}")
            except (ValueError, TypeError):
                differing.append(f"{key}: lists differ ({len(xa)} vs {len(ya)})")
        else:
            differing.append(f"{key}: {str(x)[:60]!r} vs {str(y)[:60]!r}")
    if timing:
        notes.append(f"timing keys differ (expected): {timing}")
    notes.append("differing values: " + "; ".join(differing) if differing
                 else f"all {len(set(fa) & set(fb))} common non-timing keys equal")
    return "; ".join(notes)


def compare_dirs(a, b):
    """{relative file: verdict} over the data files of two output folders."""
    result = {}
    a, b = Path(a), Path(b)
    files = sorted({p.relative_to(a) for p in a.rglob("*") if p.is_file()}
                   | {p.relative_to(b) for p in b.rglob("*") if p.is_file()})
    for rel in files:
        pa, pb = a / rel, b / rel
        if rel.suffix not in (".csv", ".json", ".npz"):
            continue
        if rel.name in ("versions.json",):
            continue
        if not pa.exists() or not pb.exists():
            result[str(rel)] = "only at " + ("head" if pb.exists() else "base")
            continue
        if rel.suffix == ".csv":
            result[str(rel)] = compare_csv(pa, pb)
        elif rel.suffix == ".json":
            result[str(rel)] = compare_json(pa, pb)
        elif rel.name == "checkpoint.npz":
            diff = same_bits.compare(pa.parent, pb.parent)
            diff = [d for d in diff if d != "timeseries"]
            result[str(rel)] = "same bits" if not diff else "differs: " + ", ".join(diff)
        else:
            za, zb = np.load(pa, allow_pickle=True), np.load(pb, allow_pickle=True)
            bad = [k for k in sorted(set(za.files) | set(zb.files))
                   if k not in za.files or k not in zb.files
                   or not np.array_equal(za[k], zb[k])]
            result[str(rel)] = "same" if not bad else f"differs: {bad}"
    return result


def run_validation(checkout, name, output, threads):
    env = dict(os.environ, NUMBA_NUM_THREADS=str(threads),
               PYTHONPATH=str(Path(checkout) / "src"), MPLBACKEND="Agg")
    command = [sys.executable, "-m", "grainflow.cli", "validate", name, "--quick",
               "--output", str(output)]
    done = subprocess.run(command, env=env, capture_output=True, text=True)
    if done.returncode != 0:
        raise RuntimeError(f"{name} at {checkout}: exit {done.returncode}: "
                           f"{done.stderr.strip().splitlines()[-3:]}")


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("base")
    parser.add_argument("head")
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--cases", default=",".join(CASES))
    parser.add_argument("--validations", default="")
    parser.add_argument("--output", default=None)
    args = parser.parse_args(argv)
    commits = [same_bits.git("rev-parse", "--short", ref) for ref in (args.base, args.head)]
    lines = [f"# More same-bits checks: {commits[0]} against {commits[1]}, "
             f"NUMBA_NUM_THREADS={args.threads}", "",
             f"`python benchmarks/same_bits/compare_more.py {args.base} {args.head} "
             f"--threads {args.threads} --cases {args.cases} --validations "
             f"{args.validations}`", ""]
    jobs = [("case", c) for c in args.cases.split(",") if c] + \
           [("validation", v) for v in args.validations.split(",") if v]
    with tempfile.TemporaryDirectory() as tmp:
        checkouts = []
        for commit in commits:
            path = Path(tmp) / f"src_{commit}"
            same_bits.git("worktree", "add", "--detach", str(path), commit)
            checkouts.append(path)
        try:
            for kind, name in jobs:
                outs = [Path(tmp) / f"{kind}_{name}_{commit}" for commit in commits]
                try:
                    for checkout, out in zip(checkouts, outs):
                        if kind == "case":
                            same_bits.run_case(checkout, name, CASES.get(name, []), out,
                                               args.threads)
                        else:
                            run_validation(checkout, name, out, args.threads)
                except RuntimeError as exc:
                    lines += [f"## {kind} {name}", "", f"run failed: {exc}", ""]
                    print(f"{kind} {name}: run failed: {exc}", flush=True)
                    continue
                verdicts = compare_dirs(*outs)
                extra = CASES.get(name, []) if kind == "case" else ["--quick"]
                cmd = (f"grainflow run {name} {' '.join(extra)}" if kind == "case"
                       else f"grainflow validate {name} --quick")
                lines += [f"## {kind} {name} (`{cmd}`)", ""]
                if kind == "case":
                    added, removed = same_bits.config_keys_added(*outs)
                    lines.append(f"* config.toml: keys added {added or 'none'}; removed "
                                 f"{removed or 'none'}")
                for rel, verdict in verdicts.items():
                    lines.append(f"* `{rel}`: {verdict}")
                lines.append("")
                print(f"{kind} {name}:", flush=True)
                for rel, verdict in verdicts.items():
                    print(f"  {rel}: {verdict}", flush=True)
        finally:
            for path in checkouts:
                same_bits.git("worktree", "remove", "--force", str(path))
    if args.output:
        Path(args.output).parent.mkdir(parents=True, exist_ok=True)
        Path(args.output).write_text("\n".join(lines) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
