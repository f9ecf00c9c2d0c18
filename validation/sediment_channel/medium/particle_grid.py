"""The particle grid of parcel runs: l = 2 on 1.5 mm cells against 3 mm and l = 1.

Case 5 (tau* = 0.288) on the medium channel (full depth, a quarter of the bed), the case's bed,
grains from rest. The l = 2 runs of 2026-12-20 had the dual grid's former default cell of
three *parcel* diameters (3 mm); the dissertation kept the grid of the original grains for its
parcels (three grain diameters, 1.5 mm, section 4.5), the default since b0df6a7. This script
averages the new run over the windows of the earlier runs (``windows.py``) and draws q* and u_b
per window (and one more window from the last of those to the run's end) beside the rows of
the earlier runs in ``../windows.csv`` (l = 2 on 3 mm cells
and l = 1, run on 2026-12-20) and the dissertation's l = 1 values after 10 s (table 5.4).
Writes ``windows.csv``, ``windows.json`` (those windows and the headline window 8-13.25 s)
and ``particle_grid.png`` into ``--output``.

Usage (from the repository root)::

    python validation/sediment_channel/medium/particle_grid.py RUN_DIR \
        [--output validation/sediment_channel/medium/particle_grid]
"""

import argparse
import csv
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

from windows import load_series, window_rows, write_rows  # noqa: E402

#: rows of ../windows.csv drawn for comparison: label there -> legend label
EARLIER = {"l2-case-bed": "l = 2, 3 mm particle grid (default before b0df6a7)",
           "l1-case-bed": "l = 1 (1.5 mm particle grid)"}
NEW = "l = 2, 1.5 mm particle grid (default since b0df6a7)"
#: the headline window (the README's row): from 8 s, when u_b has levelled, to 13.25 s
HEADLINE = (8.0, 13.25)
#: dissertation, full size, l = 1, after 10 s (table 5.4): q*, u_b [m/s]
DISSERTATION = (0.3944, 0.505)


def earlier_rows(path=HERE / "windows.csv"):
    with open(path, newline="") as handle:
        return [dict(r, label=EARLIER[r["run"]]) for r in csv.DictReader(handle)
                if r["run"] in EARLIER]


def windows_of(rows):
    """The distinct (start, end) windows of ``rows``, sorted, without the overlapping
    variants that only extend a window's end (3.0-4.05 beside 3.0-3.98, 4-6.5, 6-9)."""
    spans = sorted({(float(r["window_start"]), float(r["window_end"])) for r in rows})
    keep = []
    for a, b in spans:
        if keep and a == keep[-1][0]:
            continue
        keep.append((a, b))
    return keep


def plot(rows, output):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 1, figsize=(7.5, 6.0), sharex=True)
    for k, label in enumerate(list(EARLIER.values()) + [NEW]):
        sel = [r for r in rows if r["label"] == label]
        if not sel:
            continue
        for ax, q in zip(axes, ("q_star", "u_b")):
            x = [0.5 * (float(r["window_start"]) + float(r["window_end"])) for r in sel]
            xerr = [0.5 * (float(r["window_end"]) - float(r["window_start"])) for r in sel]
            y = [float(r[f"{q}_mean"]) for r in sel]
            e = [float(r[f"{q}_standard_error"]) for r in sel]
            ax.errorbar(x, y, yerr=e, xerr=xerr, fmt="os^"[k], ls="none", capsize=2,
                        color=f"C{k}", label=label)
    for ax, value, name in zip(axes, DISSERTATION, ("q*", "u_b")):
        ax.axhline(value, color="k", ls="--", lw=1,
                   label=f"dissertation (full size, l = 1, after 10 s): {name} = {value:g}")
        ax.legend(fontsize=7)
    axes[0].set_ylabel("q* [-]")
    axes[1].set_ylabel("u_b [m/s]")
    axes[1].set_xlabel("window [s] (bars: its extent)")
    axes[0].set_title("case 5, medium channel, the case's bed, grains from rest", fontsize=9)
    fig.tight_layout()
    fig.savefig(output / "particle_grid.png", dpi=120)
    plt.close(fig)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run", help="the new l = 2 run directory, or its reduced series "
                                    "(*.csv.gz, les_rerun/reduce_series.py)")
    parser.add_argument("--output", default=str(HERE / "particle_grid"))
    args = parser.parse_args(argv)
    earlier = earlier_rows()
    spans = windows_of(earlier)
    earlier = [r for r in earlier
               if (float(r["window_start"]), float(r["window_end"])) in spans]
    end = float(load_series(args.run)["time"][-1])
    beyond = [(spans[-1][1], round(end, 2))] if end > spans[-1][1] + 1.0 else []
    new = [dict(r, label=NEW) for r in window_rows([("l2-case-bed-grid1.5", args.run)],
                                                  spans + beyond)]
    out = write_rows(new + [dict(r, label=NEW) for r in window_rows(
        [("l2-case-bed-grid1.5", args.run)], [HEADLINE])], args.output)
    plot(earlier + new, out)
    for r in new:
        print(f"{r['window_start']:.2f}-{r['window_end']:.2f} s: q* = {r['q_star_mean']:.3f} "
              f"+- {r['q_star_standard_error']:.3f}, u_b = {r['u_b_mean']:.4f} m/s, "
              f"C_f = {r['C_f_mean']:.5f}")


if __name__ == "__main__":
    main()
