"""The bed's flow resistance read as an equivalent sand roughness.

For each run, the window mean of u_b (the whole channel's mean, bed included) becomes the mean
over the flow depth h = H - bed thickness, U = u_b H / h, and the fully rough log law gives
the roughness k_s that carries U at the case's u_tau (``physics.sediment.equivalent_roughness``:
kappa = 0.41, B_r = 8.5). The bed thickness is its solid depth (grain volume per bed area)
over a packing of 0.6. The dissertation's u_b (table 5.4) is read the same way with the bed of
its particle count (115,728 grains for cases 1-5, 330,028 for 6-10, 0.12 x 0.06 m). The law
holds for fully rough flow, k_s+ = u_tau k_s / nu above about 70; below (case 1) the k_s is
only an index of the resistance.

Usage (from the repository root)::

    python validation/sediment_channel/medium/roughness.py CASE=RUN_DIR:START,END [...] \
        [--output DIR]

Writes ``roughness.csv`` into ``--output`` (default: next to this script) and prints it.
"""

import argparse
import csv
from pathlib import Path

import numpy as np

from grainflow.cases import load_case
from grainflow.io.timeseries import read_timeseries
from grainflow.physics.sediment import equivalent_roughness
from grainflow.validation import read_reference_csv, table_file

HEIGHT = 0.04  # channel height [m]
VISCOSITY = 8.9e-7  # kinematic viscosity of the cases' water [m^2/s] (sediment_cases.csv)
DIAMETER = 5e-4  # grain diameter [m]
PACKING = 0.6  # solids fraction of the bed
DISSERTATION_GRAINS = {"bedload": 115_728, "suspended": 330_028}
DISSERTATION_AREA = 0.12 * 0.06  # [m^2]


def bed_thickness(grains, area, diameter=DIAMETER):
    """Bed thickness [m] of ``grains`` spheres over ``area`` at ``PACKING``."""
    return grains * np.pi / 6.0 * diameter ** 3 / area / PACKING


def roughness_row(case, cases, run, window, u_b, thickness):
    """The row of ``roughness.csv``: ``u_b`` [m/s] (whole-channel mean) over a bed of
    ``thickness`` [m] read as k_s / d and k_s+ at the case's u_tau."""
    ref = cases[case]
    u_tau = float(ref["u_tau"])
    depth = HEIGHT - thickness
    k_s = equivalent_roughness(u_tau, u_b * HEIGHT / depth, depth)
    return {"case": case, "shields": float(ref["shields"]), "u_tau": u_tau, "run": run,
            "window": window, "u_b": u_b, "bed_thickness_mm": 1e3 * thickness,
            "k_s_over_d": k_s / DIAMETER, "k_s_plus": u_tau * k_s / VISCOSITY}


def run_row(case, run, start, end, cases):
    config = load_case(str(Path(run) / "config.toml"), [])
    lower, upper = np.asarray(config.domain.lower), np.asarray(config.domain.upper)
    area = (upper[0] - lower[0]) * (upper[2] - lower[2])
    ts = read_timeseries(Path(run) / "timeseries.csv")
    sel = (ts["time"] >= start) & (ts["time"] <= end + 1e-9)
    return roughness_row(case, cases, str(run), f"{start:g}-{end:g}",
                         float(np.mean(ts["u_b"][sel])),
                         bed_thickness(config.sediment.bed_particles, area))


def dissertation_row(case, u_b, cases):
    grains = DISSERTATION_GRAINS[cases[case]["regime"]]
    return roughness_row(case, cases, "dissertation table 5.4", "15-25", u_b,
                         bed_thickness(grains, DISSERTATION_AREA))


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", nargs="+", metavar="CASE=RUN_DIR:START,END")
    parser.add_argument("--output", default=str(Path(__file__).parent))
    args = parser.parse_args(argv)
    cases = {int(r["case"]): r for r in read_reference_csv(table_file("sediment_cases.csv"))[1]}
    table = {r["shields"]: r
             for r in read_reference_csv(table_file("sediment_sensitivity_base.csv"))[1]
             if r["quantity"] == "u_b"}
    dissertation_case = {0.021: 1, 0.288: 5, 1.56: 10}
    rows = []
    for item in args.runs:
        case, rest = item.split("=", 1)
        run, window = rest.rsplit(":", 1)
        start, end = (float(v) for v in window.split(","))
        rows.append(run_row(int(case), run, start, end, cases))
    for shields, case in dissertation_case.items():
        rows.append(dissertation_row(case, float(table[shields]["mean"]), cases))
    out = Path(args.output)
    out.mkdir(parents=True, exist_ok=True)
    with open(out / "roughness.csv", "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    for r in rows:
        print(f"case {r['case']:2d} tau* {r['shields']:.3g}  {r['run']:28s} {r['window']:>10s} s  "
              f"u_b {r['u_b']:.4f} m/s  bed {r['bed_thickness_mm']:.2f} mm  "
              f"k_s = {r['k_s_over_d']:.2f} d (k_s+ = {r['k_s_plus']:.0f})")
    print(f"-> {out / 'roughness.csv'}")


if __name__ == "__main__":
    main()
