"""Ribbed duct with particles: hard against soft spheres, one-way against two-way coupling.

Kind of evidence: **model against model** (no measurement of particles in a ribbed duct is
compared; the duct's fluid is a coarse no-model LES, validation/ribbed-duct/README.md).

Records (``validation/ribbed-duct/records/<label>.npz``): the reduced records
(``cases.ribbed_duct.analysis.reduce_run``) of runs of the registered ``ribbed-duct`` case from
t = 0, every one with the same fluid step and seed, differing in the particles' collision
model, particle time step or coupling mode (stored in each record's ``settings``). Per record
and particle size:

* the region concentrations (``analysis.concentration_series``): their mean over the
  snapshots and its standard error by batch means (``statistics.batch_means_error``,
  ``BATCHES`` consecutive batches: the snapshots 2 ms apart are correlated; with 4 batches the
  error estimate is itself uncertain by about 40 %);
* against the reference record (``REFERENCE``, soft spheres at the smallest particle step):
  the difference of every region's concentration and its ratio to the combined standard
  error ``z = (c - c_ref) / sqrt(se^2 + se_ref^2)``; the records start from the same
  particles in flows of the same statistics, so their differences may be smaller than
  independent runs' would be, and |z| < 2 in every region is read as "the same measures
  within their uncertainty";
* the near-group counts and clustered fraction (``analysis.particle_statistics``) and the
  reattachment length of the time-mean flow.

The fluid of every record against the reference's: the rms over the cells of the difference
of the time-mean streamwise velocity, and the largest difference of its profile across the
duct (averaged over x and z). One-way records do not hold the same fluid to the bit: the
fluid step control splits a coupled step into fluid steps of whole particle steps
(``coupling.coupled``), so the fluid steps differ with the particle step and the turbulent
flow decorrelates; their differences measure the window's statistical noise, against
which a two-way record's shows the particles' feedback.

``benchmarks/ribbed_duct_hard_soft/results.json`` (``benchmarks/ribbed_duct_hard_soft.py``),
when present, adds each variant's measured wall time per simulated second.

The first, longer run (``validation/ribbed-duct/reduced.npz``, one-way hard spheres, window
0.1-0.2 s) is reported as ``first_run`` with its concentration map ``ribbed_duct.png``.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from grainflow.cases.ribbed_duct.analysis import REGIONS, DuctGeometry, concentration_series, \
    particle_statistics, reattachment_length, report
from grainflow.validation import write_json
from grainflow.validation.statistics import batch_means_error

FOLDER = Path("validation/ribbed-duct")
RECORDS = FOLDER / "records"
TIMINGS = Path("benchmarks/ribbed_duct_hard_soft/results.json")
REFERENCE = "oneway_soft_dt1e-7"
BATCHES = 4


def load_record(path):
    """A reduced record as a dict of arrays, with ``geometry`` a ``DuctGeometry`` and
    ``settings`` a dict."""
    with np.load(path) as data:
        rec = {k: data[k] for k in data.files}
    rec["geometry"] = DuctGeometry(**json.loads(str(rec["geometry"])))
    rec["settings"] = json.loads(str(rec["settings"])) if "settings" in rec else {}
    return rec


def concentrations(rec):
    """Per particle size [um]: ``{region: (mean, standard error by batch means)}``."""
    out = {}
    for d, series in concentration_series(rec["geometry"], rec["positions"],
                                           rec["radii"]).items():
        out[f"{d:g} um"] = {region: (float(series[:, k].mean()),
                                     batch_means_error(series[:, k], BATCHES))
                            for k, region in enumerate(REGIONS)}
    return out


def against(conc, ref):
    """``{size: {region: {"difference", "z"}}}`` of ``conc`` against ``ref`` (both from
    :func:`concentrations`)."""
    out = {}
    for size, regions in conc.items():
        out[size] = {}
        for region, (mean, error) in regions.items():
            ref_mean, ref_error = ref[size][region]
            combined = math.hypot(error, ref_error)
            out[size][region] = {"difference": mean - ref_mean,
                                 "z": (mean - ref_mean) / combined if combined > 0 else
                                 math.nan}
    return out


def record_metrics(rec):
    """Settings, window, concentrations with errors, clusters and reattachment of a record."""
    g = rec["geometry"]
    faces = (rec["x_faces"], rec["y_faces"], rec["z_faces"])
    stats = particle_statistics(g, rec["positions"], rec["radii"])
    return {"settings": rec["settings"],
            "window_s": [float(rec["times"][0]), float(rec["times"][-1])],
            "snapshots": int(len(rec["times"])),
            "reattachment_over_e": reattachment_length(faces, rec["mean_u"].astype(float), g),
            "concentration_mean_and_error": concentrations(rec),
            "clusters": {f"{k:g} um": {"per_region": v["clusters"],
                                       "clustered_fraction": v["clustered_fraction"]}
                         for k, v in stats.items()}}


def fluid_difference(rec, ref):
    """The time-mean streamwise velocity of ``rec`` against ``ref`` [m/s]: rms over the cells
    and the largest difference of the profile across the duct (x- and z-averaged)."""
    u, u_ref = rec["mean_u"][0].astype(float), ref["mean_u"][0].astype(float)
    profile = u.mean(axis=(0, 2)) - u_ref.mean(axis=(0, 2))
    return {"fluid_mean_u_rms_difference_m_s": float(np.sqrt(np.mean((u - u_ref) ** 2))),
            "fluid_profile_max_difference_m_s": float(np.abs(profile).max())}


def timings():
    """The benchmark's variants by run folder name (``duct_h50`` ...), or {} without it."""
    if not TIMINGS.is_file():
        return {}
    data = json.loads(TIMINGS.read_text())
    return {Path(v["run"]).name: {"label": label, **v} for label, v in data["variants"].items()}


#: run folder of each record (benchmarks/ribbed_duct_hard_soft.py VARIANTS)
RUN_OF = {"oneway_soft_dt1e-7": "duct_s300", "oneway_hard_dt6e-7": "duct_h50",
          "oneway_hard_dt3e-7": "duct_h100", "twoway_hard_dt6e-7": "duct_h50_2way"}


def run(output_dir, quick=False):
    """Re-derive the comparison from the committed records (module docstring)."""
    output_dir = Path(output_dir)
    output_dir.mkdir(parents=True, exist_ok=True)
    files = sorted(RECORDS.glob("*.npz"))
    if not any(f.stem == REFERENCE for f in files):
        raise FileNotFoundError(f"no reference record {RECORDS / (REFERENCE + '.npz')}: run "
                                f"the study first (validation/ribbed-duct/README.md)")
    records = {f.stem: load_record(f) for f in files}
    ref = records[REFERENCE]
    ref_conc = concentrations(ref)
    timed = timings()
    metrics = {"kind": "model against model (no measurement compared)",
               "reference": REFERENCE, "batches": BATCHES, "records": {}}
    for label, rec in records.items():
        entry = record_metrics(rec)
        entry["against_reference"] = against(entry["concentration_mean_and_error"], ref_conc)
        entry["largest_abs_z"] = max(abs(v["z"]) for regions in
                                     entry["against_reference"].values()
                                     for v in regions.values())
        entry.update(fluid_difference(rec, ref))
        if RUN_OF.get(label) in timed:
            t = timed[RUN_OF[label]]
            entry["minutes_per_simulated_second"] = t["minutes_per_simulated_second"]
            entry["wall_time_ratio_to_soft"] = t["ratio_to_first"]
        metrics["records"][label] = entry
    metrics["first_run"] = report(FOLDER / "reduced.npz", output_dir)
    metrics["summary"] = {label: {"largest_abs_z": e["largest_abs_z"],
                                  "min_per_simulated_s": e.get(
                                      "minutes_per_simulated_second", {}).get("median")}
                          for label, e in metrics["records"].items()}
    write_json(output_dir / "metrics.json", metrics)
    _plot(output_dir / "hard_soft.png", metrics)
    return metrics


def _plot(path, metrics):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    sizes = list(metrics["records"][REFERENCE]["concentration_mean_and_error"])
    fig, axes = plt.subplots(1, len(sizes), figsize=(6 * len(sizes), 4), squeeze=False)
    labels = list(metrics["records"])
    width = 0.8 / len(labels)
    for ax, size in zip(axes[0], sizes):
        for k, label in enumerate(labels):
            values = metrics["records"][label]["concentration_mean_and_error"][size]
            mean = [values[r][0] for r in REGIONS]
            error = [values[r][1] for r in REGIONS]
            ax.bar(np.arange(len(REGIONS)) + (k - (len(labels) - 1) / 2) * width, mean, width,
                   yerr=error, capsize=2, label=label)
        ax.axhline(1.0, color="k", lw=0.6)
        ax.set_xticks(range(len(REGIONS)), [r.replace(" ", "\n") for r in REGIONS])
        ax.set(title=f"{size} particles", ylabel="concentration / mean (+- 1 standard error)")
    axes[0][0].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
