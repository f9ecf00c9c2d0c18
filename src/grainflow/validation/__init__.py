"""Validation cases: full runs against experimental or analytic data (figures + metrics).

Every entry of ``VALIDATIONS`` is a callable ``run(output_dir: Path, quick: bool) -> dict``
that writes its figures, ``errors.csv`` and ``metrics.json`` into ``output_dir`` and returns
the metrics; ``metrics["summary"]`` holds a few headline numbers (the CLI prints them).
``grainflow validate NAME`` writes into ``validation/NAME/``.

Reference data are read at run time from the package data (``grainflow.data``: copies of the
project's reference tables and digitised experiments, provenance headers included), never typed
into the code.
"""

import csv
import json
from pathlib import Path

# the validations' loaders of the packaged reference data
from grainflow.data import experiment_file, read_reference_csv, table_file  # noqa: F401
from grainflow.registry import family

VALIDATIONS = family("validation")


def write_json(path, data):
    Path(path).write_text(json.dumps(data, indent=2, sort_keys=False) + "\n")


def write_csv(path, fieldnames, rows):
    with open(path, "w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=fieldnames)
        writer.writeheader()
        for row in rows:
            writer.writerow(row)


def _lazy_run(module):
    """``run(output_dir, quick)`` of ``grainflow.validation.<module>``, imported on call (the
    validation modules pull in matplotlib and the models)."""
    def run(output_dir, quick=False):
        import importlib

        return importlib.import_module(f"grainflow.validation.{module}").run(output_dir,
                                                                             quick=quick)
    run.__name__ = f"run_{module}"
    return run


#: (name, module, description), in the order ``grainflow validate all`` runs them
_REGISTERED = (
    ("coupling-modes", "coupling_modes",
     "fluidized column with full, partial and the two revised-partial couplings: "
     "pressure drop / weight, bed fluid fraction and height"),
    ("hard-soft-fluidized-bed", "hard_soft_bed",
     "coupled fluidized column with hard spheres (10x, 40x, 100x dt) vs soft spheres: "
     "pressure drop / weight, bed fluid fraction, wall time"),
    ("channel-180", "channel_flow",
     "turbulent channel Re_tau = 180, grids and subgrid models against the DNS of Moser, "
     "Kim & Mansour (1999): U_b+, C_f, u+(y+), rms and shear-stress profiles"),
    ("ribbed-channel", "ribbed_channel",
     "turbulent ribbed channel (Casarsa & Arts 2005 PIV) with a blocked-cell rib: near-floor "
     "velocity and reattachment, profile above the rib, re-derived from committed records"),
    ("ribbed-duct", "ribbed_duct",
     "particles in the ribbed duct: hard vs soft spheres and one-way vs two-way coupling "
     "(region concentrations with batch-mean errors, wall time; model against model)"),
    ("rib-channel", "rib_channel",
     "laminar channel with a square rib (blocked cells): grid convergence of the pressure "
     "drop and the reattachment length (numerics against a fine-grid reference)"),
    ("sscp1", "sscp1_series",
     "SSCP-I bubbling bed against the experiment: port pressure drop, whole-bed drop and the "
     "particles' momentum budget, re-derived from the committed reduced series"),
    ("oblique-impact", "oblique_impact",
     "Kharaz et al. 2001 oblique sphere-wall impact: rebound angle, tangential "
     "restitution, spin vs impact angle, every tangential model"),
    ("sliding-sphere", "sliding_sphere",
     "MFiX DEM04 sphere sliding on a floor: slip-to-roll time 2/7, rolling at 5/7 u0, "
     "rolling drift, every tangential model"),
    ("settling-sphere", "settling_sphere",
     "sphere settling from rest (Moorman, Mordant & Pinton, ten Cate): velocity history "
     "and terminal Re for each force set and history model"),
    ("oscillating-sphere", "oscillating_sphere",
     "Odar & Hamilton oscillating sphere: drag, added mass and history forces over one "
     "cycle for each history model (model-vs-model)"),
    ("bouncing-sphere", "bouncing_sphere",
     "Gondret et al. bouncing spheres: rebound height and rebound Re for each force set"),
)
for _name, _module, _text in _REGISTERED:
    if _name not in VALIDATIONS:
        VALIDATIONS.register(_name, _lazy_run(_module), _text)
del _name, _module, _text
