"""Shields diagram with the dissertation's ten open-channel cases (its fig. 4.3).

Draws Brownlie's (1981) fit of the Shields curve, tau*_c(R_p), with the suspension criteria of
Bagnold (1966, u_tau = w_s) and van Rijn (1984) in the same coordinates (w_s from Dietrich
1982, natural sand), and places the ten cases of
``sediment_cases.csv`` (dissertation tables 4.1 / 5.1; package data ``grainflow/data/tables``). Abscissa:
the explicit particle Reynolds number R_p = sqrt((s - 1) g d) d / nu (dissertation 4.2);
ordinate: the Shields parameter tau* (models.md 5). Formulas: ``grainflow.physics.sediment``.

The grain (d, rho_p) and the fluid (nu) are parsed from the table's header at run time, water
density 1000 kg/m^3 (the header's own Shields definition uses 2650/1000). The cases are placed
at the table's ``shields`` column, which agrees with its ``Re_tau`` and ``u_tau_over_ws``
columns (see docs/physics/sediment.md for the ``u_tau`` column of cases 6-9).

Command::

    python -m grainflow.validation.shields_diagram [OUTPUT.png]

(default ``validation/sediment_channel/shields_diagram.png``).
"""

from __future__ import annotations

import io
import re
import sys
from pathlib import Path

import numpy as np

from grainflow.physics import sediment as sed
from grainflow.validation import read_reference_csv, table_file

TABLE = "sediment_cases.csv"
DEFAULT_OUTPUT = Path("validation") / "sediment_channel" / "shields_diagram.png"
WATER_DENSITY = 1000.0
GRAVITY = 9.81


def _number(pattern, header, what):
    match = re.search(pattern, header)
    if not match:
        raise ValueError(f"{TABLE}: the header does not state {what} (pattern {pattern!r})")
    return float(match.group(1))


def load_cases(path=None):
    """(set-up dict, list of case dicts) of the sediment table.

    The set-up holds ``diameter`` [m], ``particle_density`` [kg/m^3], ``kinematic_viscosity``
    [m^2/s], ``specific_gravity`` and ``particle_reynolds`` R_p, read from the header.
    """
    path = Path(path) if path else table_file(TABLE)
    header, rows = read_reference_csv(path)
    d = _number(r"d\s*=\s*([0-9.eE+-]+)\s*mm", header, "the grain diameter") * 1e-3
    rho_p = _number(r"rho_p\s*=\s*([0-9.eE+-]+)", header, "the particle density")
    nu = _number(r"nu\s*=\s*([0-9.eE+-]+)\s*m2/s", header, "the kinematic viscosity")
    s = rho_p / WATER_DENSITY
    setup = {"diameter": d, "particle_density": rho_p, "kinematic_viscosity": nu,
             "specific_gravity": s, "table_file": str(path),
             "particle_reynolds": sed.explicit_particle_reynolds_number(d, nu, s, GRAVITY)}
    return setup, rows


def draw(output=DEFAULT_OUTPUT, dpi=110):
    """Draw the diagram to ``output`` (PNG); returns a dict of the plotted quantities."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    setup, rows = load_cases()
    d, nu, s = setup["diameter"], setup["kinematic_viscosity"], setup["specific_gravity"]
    rp_case = setup["particle_reynolds"]
    rp = np.logspace(-1, 5, 400)
    curve = sed.brownlie_critical_shields(rp)
    bagnold = sed.bagnold_suspension_shields(rp)
    van_rijn = sed.van_rijn_suspension_shields(rp)
    tau_c = sed.brownlie_critical_shields(rp_case)
    ws = sed.dietrich_settling_velocity(d, nu, s, GRAVITY)

    figure = Figure(figsize=(6.4, 4.8), layout="constrained")
    FigureCanvasAgg(figure)
    ax = figure.subplots()
    ax.loglog(rp, curve, "k-", lw=1.6, label="Shields curve (Brownlie 1981)")
    ax.loglog(rp, bagnold, "b--", lw=1.2, label="suspension, Bagnold (1966): $u_\\tau = w_s$")
    ax.loglog(rp, van_rijn, "g-.", lw=1.2, label="suspension, van Rijn (1984)")
    marks = {"bedload": ("o", "tab:orange"), "suspended": ("^", "tab:red")}
    shown = set()
    placed = []
    for row in rows:
        regime = str(row["regime"])
        marker, colour = marks.get(regime, ("s", "grey"))
        ax.plot([rp_case], [row["shields"]], marker=marker, color=colour, ls="none", ms=7,
                mec="k", label=f"cases ({regime})" if regime not in shown else None)
        shown.add(regime)
        ax.annotate(f"{int(row['case'])}", (rp_case, row["shields"]), xytext=(7, -3),
                    textcoords="offset points", fontsize=8)
        placed.append({"case": int(row["case"]), "regime": regime, "shields": row["shields"],
                       "excess_over_critical": row["shields"] / tau_c,
                       "above_bagnold": bool(row["shields"] >
                                             sed.bagnold_suspension_shields(rp_case))})
    ax.set_xlim(rp[0], rp[-1])
    ax.set_ylim(0.003, 5.0)
    ax.set_xlabel(r"$R_p = \sqrt{(s-1) g d}\, d / \nu$")
    ax.set_ylabel(r"$\tau^* = u_\tau^2 / ((s-1) g d)$")
    ax.set_title(f"Shields diagram: d = {d * 1e3:g} mm, s = {s:g}, nu = {nu:.2g} m$^2$/s "
                 f"(R_p = {rp_case:.1f})", fontsize=9)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8, loc="lower right")
    buffer = io.BytesIO()
    figure.savefig(buffer, format="png", dpi=dpi)
    output = Path(output)
    output.parent.mkdir(parents=True, exist_ok=True)
    output.write_bytes(buffer.getvalue())
    return {"output": str(output), "particle_reynolds": rp_case, "critical_shields": tau_c,
            "settling_velocity_dietrich": ws,
            "bagnold_shields": sed.bagnold_suspension_shields(rp_case),
            "van_rijn_shields": sed.van_rijn_suspension_shields(rp_case), "cases": placed,
            **{k: v for k, v in setup.items() if k != "particle_reynolds"}}


def main(argv=None):
    argv = sys.argv[1:] if argv is None else argv
    result = draw(argv[0] if argv else DEFAULT_OUTPUT)
    print(f"R_p = {result['particle_reynolds']:.2f}, tau*_c (Brownlie) = "
          f"{result['critical_shields']:.4f}, w_s (Dietrich) = "
          f"{result['settling_velocity_dietrich']:.4f} m/s, Bagnold tau* = "
          f"{result['bagnold_shields']:.3f}, van Rijn tau* = {result['van_rijn_shields']:.3f}")
    for c in result["cases"]:
        print(f"  case {c['case']:2d} {c['regime']:9s} tau* = {c['shields']:.4g} "
              f"({c['excess_over_critical']:.2f} tau*_c), above Bagnold: {c['above_bagnold']}")
    print(f"-> {result['output']}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
