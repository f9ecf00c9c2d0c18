"""Largest stable particle time step of soft and hard spheres in the bubbling bed (issue 7).

The default ``bubbling-bed`` case (3000 nylon beads in air, coupled CFD-DEM, inflow ramped up
over 0.4 s) is run to ``END`` = 2 s once per time step of each collision model:

* soft spheres (linear spring-dashpot, k = 800 N/m, e = 0.84; t_c = 3.556e-4 s): dt_p =
  t_c / 18 (the dissertation's 2e-5 s), t_c / 10 (the largest the case builder accepts), and
  t_c / 5, t_c / 3, t_c / 2 with the builder's t_c / 10 check lifted (``_unchecked_soft``),
  to find where the model itself fails; the fluid step stays 2e-4 s (sub-steps
  2e-4 / dt_p, at least 1);
* hard spheres (time-driven, e = 0.84): dt = dt_f = 5e-4, 1e-3 and 2e-3 s (25, 50 and 100
  times the soft step; ``time.impact_velocity`` lowered so that the builder's diameter-
  crossing check admits them; one sub-step), and 2e-4 s with the sweep bound raised to
  20,000 (``HARD_SMALL_STEP``: below the fluid's CFL bound, through the settled bed).

and the reference step once more with ``coupling.substep_drag = "frozen"`` (the drag
coefficient and the sampling positions of the fluid step's start for all its sub-steps).

A run counts as *stable* when it reaches ``END`` without an instability stop (NaN, fluid
CFL above ``coupling.cfl_limit``, 1.0 since the fluid step control (2 before), overlap above ``safety.max_overlap_fraction`` = 0.1 d, unresolved hard-sphere
sweeps). For each stable run: the dynamic bed pressure drop over the buoyant weight after
``DISCARD`` = 0.6 s (mean, rms), the time-averaged fluid-fraction profile and its largest
difference from the reference run (soft, t_c / 18), the deepest overlap and the wall time
split. The 1.4 s window holds about three slugs of this narrow bed, so the means carry a
statistical uncertainty of several per cent (``validation/hard-soft-fluidized-bed/README.md``).

Usage::

    python -m grainflow.validation.time_step_study validation/hard-soft-fluidized-bed
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import sys
import tempfile
from pathlib import Path

import numpy as np

from grainflow.cases import build_simulation, builder, load_case
from grainflow.errors import InstabilityError
from grainflow.io.timeseries import read_timeseries
from grainflow.simulation.simulation import RunStopped
from grainflow.validation.hard_soft_bed import bubbling_run_metrics, plot_bubbling_runs

END = 2.0  # s
DISCARD = 0.6  # s
FLUID_DT = 2e-4  # s (soft runs)
SOFT_COLLISION_TIME = 3.556e-4  # s, the builder's t_c for k = 800 N/m, e = 0.84 (3.5564e-4)
SOFT_FRACTIONS = (18, 10, 5, 3, 2)  # dt_p = t_c / fraction
HARD_STEPS = ((5e-4, 0.5), (1e-3, 0.3), (2e-3, 0.15))  # (dt, time.impact_velocity)
#: hard spheres below the fluid's CFL bound, with the sweep bound raised for the settled bed
HARD_SMALL_STEP = (2e-4, 0.5, 20000)  # (dt, time.impact_velocity, max_collision_sweeps)


def variants():
    """``{name: (collision model, particle dt [s], overrides)}`` of the study."""
    out = {}
    for fraction in SOFT_FRACTIONS:
        dt = SOFT_COLLISION_TIME / fraction
        substeps = max(1, int(round(FLUID_DT / dt)))
        out[f"soft t_c/{fraction}"] = ("soft", dt, [f"time.dt={dt!r}",
                                                    f"coupling.substeps={substeps}"])
    for dt, impact in HARD_STEPS:
        out[f"hard {dt:g} s"] = ("hard", dt, [  # the bound of the README's table
            "contact.collision_model=hard_sphere", f"time.dt={dt!r}", "coupling.substeps=1",
            f"time.impact_velocity={impact}", "contact.max_collision_sweeps=1000"])
    dt, impact, sweeps = HARD_SMALL_STEP
    out[f"hard {dt:g} s, {sweeps} sweeps"] = ("hard", dt, [
        "contact.collision_model=hard_sphere", f"time.dt={dt!r}", "coupling.substeps=1",
        f"time.impact_velocity={impact}", f"contact.max_collision_sweeps={sweeps}"])
    # the reference step with the drag coefficient frozen over the fluid step (the default
    # resamples the fluid at every sub-step, ``coupling.substep_drag``)
    name, (model, dt, overrides) = next(iter(out.items()))
    out[f"{name} frozen"] = (model, dt, overrides + ["coupling.substep_drag=frozen"])
    return out


@contextlib.contextmanager
def _unchecked_soft():
    """Lift the case builder's dt <= t_c / 10 check (soft spheres only; the study's purpose
    is to find where the model fails, so steps the builder refuses must be run)."""
    original = builder.choose_time_step

    def unchecked(config, particles, table):
        relaxed = dataclasses.replace(config, time=dataclasses.replace(config.time, dt=None))
        _, t_c = original(relaxed, particles, table)
        return config.time.dt, t_c

    builder.choose_time_step = unchecked
    try:
        yield
    finally:
        builder.choose_time_step = original


def _run_one(name, overrides, model, dt, run_dir, end=END, discard=DISCARD, extra=()):
    config = load_case("bubbling-bed", list(overrides) + list(extra) + [
        f"time.end_time={end}", "output.snapshot_interval=0.05", "output.plot=false"])
    guard = _unchecked_soft() if model == "soft" and dt > SOFT_COLLISION_TIME / 10 \
        else contextlib.nullcontext()
    with guard:
        sim = build_simulation(config, run_dir, progress=False)
    try:
        sim.run()
    except (InstabilityError, RunStopped) as error:
        out = {"stable": False, "particle_dt_s": dt, "model": model,
               "reason": str(error).split(";")[0].replace("run stopped: ", "")}
    else:
        out = bubbling_run_metrics(run_dir, discard)
        out.update({"stable": True, "particle_dt_s": dt, "model": model})
    out.update(fluid_step_statistics(run_dir))
    return out


def fluid_step_statistics(run_dir):
    """Largest and mean fluid CFL number of the output samples and the share of coupled
    steps split into several fluid steps (``fluid_cycles`` > 1; the fluid step control of
    ``coupling.coupled``), from the run's time series."""
    ts = read_timeseries(Path(run_dir) / "timeseries.csv")
    if "fluid_cfl" not in ts or ts["fluid_cfl"].size == 0:
        return {}
    out = {"max_fluid_cfl": float(np.nanmax(ts["fluid_cfl"])),
           "mean_fluid_cfl": float(np.nanmean(ts["fluid_cfl"]))}
    if "fluid_cycles" in ts:
        out["share_of_samples_split"] = float(np.mean(ts["fluid_cycles"] > 1))
        out["max_fluid_cycles"] = int(np.nanmax(ts["fluid_cycles"]))
    if "fluid_steps" in ts and ts["step"][-1] > 0:  # extra fluid steps per coupled step
        out["extra_fluid_steps_per_coupled_step"] = float(
            (ts["fluid_steps"][-1] - ts["step"][-1]) / ts["step"][-1])
    return out


def run_study(output_dir, names=None, end=END, discard=DISCARD, label="time_step_study",
              extra=()):
    """Run the variants (``names`` to select some) to ``end`` [s], average after ``discard``
    [s], write ``<label>.json`` and ``<label>.png`` into ``output_dir``; returns the
    metrics. ``extra``: ``KEY=VALUE`` overrides for every variant (e.g. the fluid step
    control of an earlier version: ``coupling.cfl_target=2``, ``coupling.cfl_limit=2``)."""
    output_dir = Path(output_dir)
    output_dir.mkdir(parents=True, exist_ok=True)
    results = {}
    with tempfile.TemporaryDirectory() as tmp:
        for name, (model, dt, overrides) in variants().items():
            if names and name not in names:
                continue
            print(f"time-step study: {name} (dt_p = {dt:.3g} s)", file=sys.stderr, flush=True)
            results[name] = _run_one(name, overrides, model, dt, Path(tmp) / name.replace(
                " ", "_").replace("/", "_"), end, discard, extra)
    reference = results.get(f"soft t_c/{SOFT_FRACTIONS[0]}")
    for name, r in results.items():
        if r["stable"] and reference and reference["stable"]:
            r["max_profile_difference_vs_reference"] = float(np.max(np.abs(
                np.array(r["fluid_fraction_profile"])
                - np.array(reference["fluid_fraction_profile"]))))
            r["wall_time_ratio_vs_reference"] = reference["wall_time_s"] / r["wall_time_s"]
    runs = list(results.values())
    for model in ("soft", "hard"):
        stable = [r["particle_dt_s"] for r in runs if r.get("model") == model and r["stable"]]
        results[f"largest stable {model} dt_s"] = max(stable) if stable else None
    plot_bubbling_runs({name: (r["time"], r["dp_over_weight"], r["profile_heights_m"],
                               r["fluid_fraction_profile"])
                        for name, r in results.items() if isinstance(r, dict) and r["stable"]},
                       discard, "bubbling-bed: soft and hard spheres across time steps",
                       output_dir / f"{label}.png")
    slim = {k: ({kk: vv for kk, vv in v.items() if kk not in ("time", "dp_over_weight")}
                if isinstance(v, dict) else v) for k, v in results.items()}
    slim.update({"end_time_s": end, "discard_s": discard, "overrides": list(extra)})
    (output_dir / f"{label}.json").write_text(json.dumps(slim, indent=2))
    return slim


def main(argv=None):
    import argparse

    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("output", help="output folder")
    parser.add_argument("--only", nargs="*", default=None, help="variant names to run")
    parser.add_argument("--end", type=float, default=END, help="simulated time [s]")
    parser.add_argument("--discard", type=float, default=DISCARD, help="start-up [s]")
    parser.add_argument("--label", default="time_step_study", help="output file stem")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                        help="override for every variant")
    args = parser.parse_args(argv)
    metrics = run_study(args.output, args.only, args.end, args.discard, args.label,
                        args.set)
    for name, r in metrics.items():
        if isinstance(r, dict) and "stable" in r:
            line = f"{name}: " + ("stable" if r["stable"] else f"UNSTABLE ({r['reason']})")
            if r["stable"]:
                line += (f", dp/W {r['mean_dp_over_weight']:.3f} +- "
                         f"{r['rms_dp_over_weight']:.3f}, max overlap "
                         f"{r['max_overlap_fraction']:.4f}, wall {r['wall_time_s']:.1f} s")
            print(line)
        else:
            print(f"{name}: {r}")


if __name__ == "__main__":
    main()
