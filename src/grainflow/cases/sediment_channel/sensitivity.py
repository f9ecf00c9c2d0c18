"""Sensitivity of a sediment channel to one contact parameter (issue 6; dissertation chapter 5).

Restart from the checkpoint of a coupled run directory (``RUN_DIR/checkpoint.npz`` and the
configuration stored in it), change one parameter, run for a window and average q*, u_b and
C_f over it (mean and standard deviation of the samples; the samples are correlated, so the
standard deviation is not a standard error). Parameters (``PARAMETERS``):

* ``friction``: ``contact.friction_coefficient`` (dissertation 0.6 -> 0.25 / 0.01);
* ``restitution``: ``contact.restitution_coefficient`` (0.01 -> 0.1 / 0.6 / 1.0);
* ``stiffness``: ``contact.normal_stiffness`` [N/m] (100 -> 10 / 1000); an explicit
  ``contact.tangential_stiffness`` is scaled by the same ratio (unset, it follows k_n).

A value is applied to the base ``[contact]`` table and to every ``[[contact.pairs]]`` entry
that sets that parameter itself. The model is rebuilt from the modified configuration
(``build_coupled``: the DEM pair table is built from it, stiffness in original-particle units,
scaled by l^3 for parcels) and the reference state is loaded into it
(``CoupledModel.load_state_dict``). The fluid step dt_f stays the reference's; when the new
collision time t_c (``dem.model.minimum_collision_time`` of the new pair table) makes
``dt_p > t_c / steps_per_collision``, the sub-steps are raised to
``ceil(dt_f steps_per_collision / t_c)`` with ``dt_p = dt_f / substeps``
(``steps_per_collision`` defaults to the reference's own ``t_c / dt_p``, at least 10, the
builder's limit). With an unchanged parameter the configuration is not touched, so the
restarted reference reproduces the reference run's continuation bit for bit (tested).

Outputs (``run_sensitivity``; ``output``): ``sensitivity_<parameter>.csv`` (rows: parameter,
value, sub-steps, dt_p, samples, mean / std of q*, u_b, C_f, the change of the means against
the reference value in %), ``series_<parameter>_<value>.csv`` (time, step, q_star, u_b, C_f),
``sensitivity_<parameter>.png`` (q* and u_b against time per value, like figs. 5.3-5.5) and
``sensitivity_<parameter>.json``.

Resumable mode (``run_dirs=True``, ``--run-dirs``; for windows of simulated seconds at full
size): each value runs as an ordinary run directory ``DIR/<parameter>_<value>/``, the
reference value as ``DIR/reference/``, shared by the studies of every parameter written to the
same ``DIR`` so that it runs once (``prepare_value_directory``: its ``config.toml`` is the
modified configuration with ``time.end_time`` = restart time + window, its ``checkpoint.npz``
the reference state), through the run loop (``Simulation``): progress lines, wall-clock
checkpoints, signal and instability stops. Running the same command again continues every
unfinished value from its own checkpoint and skips the finished ones; the samples are then
the ``timeseries.csv`` rows of the window after the restart time (every
``output.timeseries_interval``; ``--every`` is not used).

Usage::

    python -m grainflow.cases.sediment_channel.sensitivity RUN_DIR --parameter friction \
        --values 0.25,0.01 \
        --window 0.5 --output DIR [--checkpoint PATH] [--every 1] [--steps-per-collision X] \
        [--no-reference] [--run-dirs]
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import sys
import tomllib
from pathlib import Path

import numpy as np

from grainflow.cases import build_simulation, load_config
from grainflow.cases.builder import build_pair_table
from grainflow.cases.coupled_builder import build_coupled
from grainflow.cases.sediment_channel import channel as sediment
from grainflow.config import ConfigError, to_toml
from grainflow.dem import soft_sphere as ss
from grainflow.dem.model import minimum_collision_time
from grainflow.io.rundir import atomic_write_text
from grainflow.io.timeseries import read_timeseries
from grainflow.simulation.checkpoint import load_checkpoint, save_checkpoint
from grainflow.simulation.simulation import RunStopped

#: parameter name -> (contact key, pair-table column)
PARAMETERS = {"friction": ("friction_coefficient", ss.P_FRICTION),
              "restitution": ("restitution_coefficient", ss.P_RESTITUTION),
              "stiffness": ("normal_stiffness", ss.P_NORMAL_STIFFNESS)}
QUANTITIES = ("q_star", "u_b", "C_f")


def _key(parameter):
    if parameter not in PARAMETERS:
        raise ValueError(f"parameter = {parameter!r}: allowed {tuple(PARAMETERS)}")
    return PARAMETERS[parameter][0]


def reference_state(run_dir, checkpoint=None):
    """``(state, config_toml)`` of a run directory's checkpoint (default
    ``RUN_DIR/checkpoint.npz``)."""
    path = Path(checkpoint) if checkpoint is not None else Path(run_dir) / "checkpoint.npz"
    if not path.exists():
        raise FileNotFoundError(f"no checkpoint at {path}")
    return load_checkpoint(path)


def reference_value(config, parameter):
    return float(getattr(config.contact, _key(parameter)))


def _collision_time(config, particles):
    resolved = sediment.resolve_config(config)
    return minimum_collision_time(particles, build_pair_table(resolved),
                                  resolved.contact.normal_model, resolved.time.impact_velocity)


def modified_config(config_toml, parameter, value, particles=None, steps_per_collision=None):
    """``(config, substeps, dt_p)``: the reference configuration (TOML text) with
    ``parameter`` set to ``value`` and the sub-steps raised where the contacts got stiffer
    (module docstring). ``particles`` (those of the reference model) give the collision
    times; without them the reference model is built."""
    key = _key(parameter)
    data = tomllib.loads(config_toml)
    ref = load_config(data)
    value = float(value)
    if value == reference_value(ref, parameter):
        return ref, ref.coupling.substeps, None
    contact = data.setdefault("contact", {})
    old = float(contact.get(key, getattr(ref.contact, key)))
    contact[key] = value
    for pair in contact.get("pairs", []):
        if pair.get(key) is not None:
            pair[key] = value
    if parameter == "stiffness":
        ratio = value / old
        if contact.get("tangential_stiffness") is not None:
            contact["tangential_stiffness"] *= ratio
        for pair in contact.get("pairs", []):
            if pair.get("tangential_stiffness") is not None:
                pair["tangential_stiffness"] *= ratio
    new = load_config(data)
    if particles is None:
        particles = build_coupled(ref, prepare_bed=False)[0].dem.particles
    t_ref = _collision_time(ref, particles)
    t_new = _collision_time(new, particles)
    dt_p = ref.time.dt if ref.time.dt is not None else t_ref / ref.time.steps_per_collision
    substeps = ref.coupling.substeps
    dt_f = substeps * dt_p
    spc = steps_per_collision if steps_per_collision is not None else max(10.0, t_ref / dt_p)
    if dt_p > t_new / spc * (1.0 + 1e-12):
        substeps = int(math.ceil(dt_f * spc / t_new - 1e-9))
        dt_p = dt_f / substeps
    data.setdefault("time", {})["dt"] = dt_p
    data.setdefault("coupling", {})["substeps"] = substeps
    return load_config(data), substeps, dt_p


def restart_model(run_dir, parameter, value, checkpoint=None, steps_per_collision=None,
                  _cache=None):
    """``(model, info, config)``: the model rebuilt from the modified configuration with the
    reference state loaded (``value=None``: the reference configuration unchanged)."""
    state, toml = _cache if _cache is not None else reference_state(run_dir, checkpoint)
    if value is None:
        config = load_config(tomllib.loads(toml))
    else:
        config = modified_config(toml, parameter, value, None, steps_per_collision)[0]
    model, info = build_coupled(config, prepare_bed=False)
    model.load_state_dict(state)
    return model, info, config


def run_window(model, steps, every=1):
    """Step ``model`` ``steps`` fluid steps; q*, u_b, C_f (the model's channel diagnostics)
    after every ``every``-th step. Returns a dict of arrays (time, step, q_star, u_b, C_f)."""
    if model.extra_diagnostics is None:
        raise ConfigError("sensitivity: the run has no [sediment] table (no q*, u_b, C_f)")
    rows = {k: [] for k in ("time", "step") + QUANTITIES}
    for i in range(int(steps)):
        model.step()
        if (i + 1) % every == 0 or i + 1 == steps:
            d = model.extra_diagnostics(model)
            rows["time"].append(model.time)
            rows["step"].append(model.steps)
            for k in QUANTITIES:
                rows[k].append(float(d[k]))
    return {k: np.asarray(v) for k, v in rows.items()}


def window_statistics(series):
    out = {}
    for k in QUANTITIES:
        v = np.asarray(series[k], float)
        out[k] = {"mean": float(np.mean(v)), "std": float(np.std(v))}
    out["samples"] = int(len(series["time"]))
    return out


def _row(parameter, value, ref_value, model, info, start_time, steps, series):
    """One table row: the value, what the rebuilt model uses, and the window statistics."""
    stats = window_statistics(series)
    return {"parameter": parameter, "value": value, "reference": value == ref_value,
            "pair_table_value": float(model.dem.table[0, 0, PARAMETERS[parameter][1]]),
            "substeps": model.substeps, "dt_p": model.dem.dt, "dt_f": model.dt,
            "collision_time": info["collision_time"], "start_time": start_time,
            "window": steps * model.dt, "samples": stats["samples"],
            **{f"mean_{k}": stats[k]["mean"] for k in QUANTITIES},
            **{f"std_{k}": stats[k]["std"] for k in QUANTITIES}}


def value_directory(output, parameter, value):
    """``output/<parameter>_<value>``: the run directory of one value (resumable mode)."""
    return Path(output) / f"{parameter}_{float(value):g}"


def reference_directory(output):
    """``output/reference``: the run directory of the unchanged reference configuration in the
    resumable mode, shared by the studies of all parameters written to ``output`` (the
    reference is run once, not once per parameter)."""
    return Path(output) / "reference"


def prepare_value_directory(directory, config, state, end_time):
    """Write a run directory that continues the reference ``state`` with ``config`` up to
    ``end_time`` [s]: ``config.toml`` (``time.end_time`` set) and ``checkpoint.npz`` (the
    state, with that configuration). A directory that holds a checkpoint already is left
    alone, so a rerun continues from where it stopped. Returns the configuration."""
    directory = Path(directory)
    config.time.end_time = float(end_time)
    if (directory / "checkpoint.npz").exists():
        return config
    directory.mkdir(parents=True, exist_ok=True)
    toml = to_toml(config)
    atomic_write_text(directory / "config.toml", toml)
    save_checkpoint(directory / "checkpoint.npz", state, toml)
    return config


def _series_from_timeseries(path, start_time, end_time):
    """The q*, u_b, C_f rows of a run's ``timeseries.csv`` in ``(start_time, end_time]`` (a
    shared reference directory may have been run further by a longer window)."""
    ts = read_timeseries(path)
    keep = (ts["time"] > start_time + 1e-12) & (ts["time"] <= end_time + 1e-12)
    return {k: ts[k][keep] for k in ("time", "step") + QUANTITIES}


def run_value_directory(directory, config, progress=True):
    """Run (or continue) one value's directory to its end; returns ``(model, info)``.
    A finished directory (its checkpoint at the end time) is loaded, not run again."""
    sim = build_simulation(config, directory, restart=True, progress=progress)
    if sim.model.step_count < sim.end_step:
        if progress:
            print(f"sensitivity: {directory} from t = {sim.model.time:.4g} s to "
                  f"{config.time.end_time:.4g} s", file=sim.stream, flush=True)
        sim.run()
    return sim.model, sim.info


def run_sensitivity(run_dir, parameter, values, window, output=None, checkpoint=None,
                    every=1, steps_per_collision=None, include_reference=True,
                    run_dirs=False, progress=False):
    """Run the reference value (unless ``include_reference`` is false or it is in
    ``values``) and every value of ``values`` for ``window`` seconds of simulated time from
    the reference checkpoint; returns ``{"rows": [...], "series": {value: arrays}}`` and
    writes the outputs (module docstring) when ``output`` is given. ``run_dirs``: the
    resumable mode (module docstring; needs ``output``), the table rewritten after every
    value so finished values survive an interruption; ``progress``: its progress lines."""
    if run_dirs and output is None:
        raise ValueError("run_dirs=True needs an output directory")
    cache = reference_state(run_dir, checkpoint)
    ref_config = load_config(tomllib.loads(cache[1]))
    ref_value = reference_value(ref_config, parameter)
    values = [float(v) for v in values]
    if include_reference and ref_value not in values:
        values = [ref_value] + values
    ref_model, _ = build_coupled(ref_config, prepare_bed=False)
    dt_f = ref_model.dt
    steps = max(1, int(round(window / dt_f)))
    start_time = float(cache[0]["coupling.time"][0])
    result = {"run": str(run_dir), "parameter": parameter, "reference_value": ref_value,
              "window": window, "steps": steps, "rows": [], "series": {}}
    for value in values:
        config = modified_config(cache[1], parameter, value, ref_model.dem.particles,
                                 steps_per_collision)[0]
        if run_dirs:
            directory = (reference_directory(output) if value == ref_value
                         else value_directory(output, parameter, value))
            end_time = start_time + steps * dt_f
            config = prepare_value_directory(directory, config, cache[0], end_time)
            model, info = run_value_directory(directory, config, progress)
            s = _series_from_timeseries(directory / "timeseries.csv", start_time, end_time)
        else:
            model, info = build_coupled(config, prepare_bed=False)
            model.load_state_dict(cache[0])
            s = run_window(model, steps, every)
        result["rows"].append(_row(parameter, value, ref_value, model, info, start_time,
                                   steps, s))
        result["series"][value] = s
        _changes(result["rows"], ref_value)
        if run_dirs:
            write_outputs(result, output)
    if output is not None and not run_dirs:
        write_outputs(result, output)
    return result


def _changes(rows, ref_value):
    """Add the change of each mean against the reference row's in % (nan without one)."""
    ref_row = next((r for r in rows if r["value"] == ref_value), None)
    for r in rows:
        for k in QUANTITIES:
            m0 = ref_row[f"mean_{k}"] if ref_row is not None else float("nan")
            r[f"change_{k}_pct"] = 100.0 * (r[f"mean_{k}"] - m0) / abs(m0) if m0 else \
                float("nan")


def write_outputs(result, output):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    output = Path(output)
    output.mkdir(parents=True, exist_ok=True)
    name = result["parameter"]
    rows = result["rows"]
    with open(output / f"sensitivity_{name}.csv", "w", newline="") as handle:
        w = csv.DictWriter(handle, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    for value, s in result["series"].items():
        with open(output / f"series_{name}_{value:g}.csv", "w", newline="") as handle:
            w = csv.writer(handle)
            w.writerow(("time", "step") + QUANTITIES)
            for i in range(len(s["time"])):
                w.writerow([repr(float(s["time"][i])), int(s["step"][i])]
                           + [repr(float(s[k][i])) for k in QUANTITIES])
    meta = {k: v for k, v in result.items() if k != "series"}
    meta["note"] = ("means and std over the samples of the window after the restart; the "
                    "samples are correlated (std is not a standard error)")
    (output / f"sensitivity_{name}.json").write_text(json.dumps(meta, indent=2))
    fig, axes = plt.subplots(2, 1, figsize=(7, 6), sharex=True)
    for value, s in result["series"].items():
        lab = f"{name} = {value:g}" + (" (reference)" if value == result["reference_value"]
                                       else "")
        axes[0].plot(s["time"], s["q_star"], label=lab)
        axes[1].plot(s["time"], s["u_b"], label=lab)
    axes[0].set_ylabel("q* [-]")
    axes[1].set_ylabel("u_b [m/s]")
    axes[1].set_xlabel("t [s]")
    axes[0].legend(fontsize=7)
    axes[0].set_title(f"sensitivity to {name} from {result['run']}", fontsize=9)
    fig.tight_layout()
    fig.savefig(output / f"sensitivity_{name}.png", dpi=120)
    plt.close(fig)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run_dir")
    parser.add_argument("--parameter", required=True, choices=tuple(PARAMETERS))
    parser.add_argument("--values", required=True, help="comma-separated values")
    parser.add_argument("--window", type=float, required=True, help="simulated seconds")
    parser.add_argument("--output", default=None, help="default RUN_DIR/sensitivity")
    parser.add_argument("--checkpoint", default=None)
    parser.add_argument("--every", type=int, default=1, help="sample every N fluid steps")
    parser.add_argument("--steps-per-collision", type=float, default=None)
    parser.add_argument("--no-reference", action="store_true")
    parser.add_argument("--run-dirs", action="store_true",
                        help="one resumable run directory per value under OUTPUT "
                             "(progress, checkpoints; rerun to continue)")
    args = parser.parse_args(argv)
    values = [float(v) for v in args.values.split(",") if v.strip()]
    output = args.output or str(Path(args.run_dir) / "sensitivity")

    try:
        result = run_sensitivity(args.run_dir, args.parameter, values, args.window, output,
                                 args.checkpoint, args.every, args.steps_per_collision,
                                 not args.no_reference, run_dirs=args.run_dirs,
                                 progress=args.run_dirs)
    except RunStopped as exc:  # a value's run went unstable or was interrupted
        print(f"{exc}\nthe values finished so far are in {output}; run the same command "
              f"again to continue" if args.run_dirs else str(exc), file=sys.stderr)
        raise SystemExit(exc.exit_code) from None
    for r in result["rows"]:
        print(f"{r['parameter']} = {r['value']:g} (substeps {r['substeps']}): q* = "
              f"{r['mean_q_star']:.4g} +- {r['std_q_star']:.3g} "
              f"({r['change_q_star_pct']:+.1f} %), u_b = {r['mean_u_b']:.4g} m/s")
    print(f"output in {output}")


if __name__ == "__main__":
    main()
