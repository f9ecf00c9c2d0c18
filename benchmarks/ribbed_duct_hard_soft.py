"""Wall time per simulated second of the ribbed duct with hard and with soft spheres.

The runs of validation/ribbed-duct (the registered ``ribbed-duct`` case from t = 0 to
0.06 s: one-way hard spheres at dt_p = 6e-7 s, the hard-sphere model's largest step here
(t_c / 10 with t_c = d_min / impact velocity), and at 3e-7 s; one-way soft spheres at 1e-7
s; two-way hard spheres at 6e-7 s; all with the fluid step dt_f = 3e-5 s) leave their
checkpoints in their run folders. This script builds each variant from its folder
(``config.toml`` + ``checkpoint.npz``, the developed state at 0.06 s), takes ``warmup``
fluid steps, keeps that state, and then, round after round, times ``steps`` fluid steps of
every variant in turn, each from its kept state (the same work in every round), so the
variants see the same drift of the machine. Reported per variant: the median, fastest and
slowest wall time per simulated second over the rounds, the split into fluid, coupling and
DEM (summed over the rounds), particle-steps per second and the peak resident memory of
the process (all variants together); and the ratio of each variant's median to the first
variant's, with the range of the per-round ratios.

Usage (on an otherwise idle machine, after the runs of validation/ribbed-duct/README.md)::

    NUMBA_NUM_THREADS=1 python benchmarks/ribbed_duct_hard_soft.py --rounds 5 --steps 20 \\
        --output benchmarks/ribbed_duct_hard_soft
"""

import argparse
import json
import os
import platform
import resource
import subprocess
import time
from pathlib import Path

import numba
import numpy as np

from grainflow.bench.coupled import warmed_up_model

#: the overlap bound of the timed steps: the soft-sphere run's fine grains overlap by 15 % of
#: their diameter at t = 0.0606 s, inside the timed steps; the bound stops a run, it does not
#: change the work of a step
TIMING_OVERLAP_BOUND = 0.5

VARIANTS = {  # label: run folder
    "one-way soft, dt_p 1e-7 s": "runs/duct_s300",
    "one-way hard, dt_p 6e-7 s": "runs/duct_h50",
    "one-way hard, dt_p 3e-7 s": "runs/duct_h100",
    "two-way hard, dt_p 6e-7 s": "runs/duct_h50_2way",
}


def build(run_dir, warmup):
    """The model of ``run_dir`` at its checkpoint, ``warmup`` fluid steps on, its timers
    zeroed; returns (model, kept state)."""
    model, _, _ = warmed_up_model(run_dir, warmup, [f"safety.max_overlap_fraction="
                                                   f"{TIMING_OVERLAP_BOUND}"], from_run=run_dir)
    kept = {k: np.array(v, copy=True) for k, v in model.state_dict().items()}
    return model, kept


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--steps", type=int, default=20, help="timed fluid steps per round")
    parser.add_argument("--warmup", type=int, default=2)
    parser.add_argument("--output", default="benchmarks/ribbed_duct_hard_soft")
    args = parser.parse_args(argv)
    models = {label: build(folder, args.warmup) for label, folder in VARIANTS.items()
              if (Path(folder) / "checkpoint.npz").is_file()}
    walls = {label: [] for label in models}
    for _ in range(args.rounds):
        for label, (model, kept) in models.items():
            model.load_state_dict({k: v.copy() for k, v in kept.items()})
            start = time.perf_counter()
            for _ in range(args.steps):
                model.step()
            walls[label].append(time.perf_counter() - start)
    first = next(iter(models))
    minutes = {label: np.array(walls[label]) / (args.steps * model.dt) / 60.0
               for label, (model, _) in models.items()}  # min per simulated second
    results = {}
    for label, (model, _) in models.items():
        per, total = minutes[label], args.steps * model.dt * args.rounds
        results[label] = {
            "run": VARIANTS[label], "particle_dt_s": model.dt / model.substeps,
            "fluid_dt_s": model.dt, "substeps": model.substeps,
            "minutes_per_simulated_second": {"median": float(np.median(per)),
                                             "min": float(per.min()), "max": float(per.max()),
                                             "rounds": per.tolist()},
            "split_seconds_per_simulated_second": {k: v / total
                                                   for k, v in model.timings.items()},
            "dem_split_seconds_per_simulated_second": {k: v / total
                                                       for k, v in model.dem.timers.items()},
            "particle_steps_per_second": float(model.particle_count * model.substeps
                                               * args.steps / np.median(walls[label])),
            "ratio_to_first": {"median": float(np.median(per) / np.median(minutes[first])),
                               "per_round": (per / minutes[first]).tolist()}}
    commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True,
                            text=True).stdout.strip()
    out = {"rounds": args.rounds, "timed_fluid_steps": args.steps, "warmup": args.warmup,
           "commit": commit, "date": time.strftime("%Y-%m-%d"),
           "machine": {"cores": os.cpu_count(), "numba_threads": numba.get_num_threads(),
                       "platform": platform.platform(), "load_average": os.getloadavg()},
           "peak_rss_mb_all_variants": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
           / 1024.0, "variants": results}
    folder = Path(args.output)
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "results.json").write_text(json.dumps(out, indent=2) + "\n")
    for label, r in results.items():
        m = r["minutes_per_simulated_second"]
        print(f"{label}: {m['median']:.4g} min per simulated s (median of {args.rounds}; "
              f"{m['min']:.4g}-{m['max']:.4g}), x{r['ratio_to_first']['median']:.3g} of "
              f"{first} (rounds {min(r['ratio_to_first']['per_round']):.3g}-"
              f"{max(r['ratio_to_first']['per_round']):.3g}), "
              f"{r['particle_steps_per_second']:.3g} particle-steps/s")


if __name__ == "__main__":
    main()
