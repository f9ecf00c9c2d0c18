"""Oblique impact of a sphere on a plane: Kharaz, Gorham & Salman (2001), MFiX DEM05.

An Al2O3 sphere (d = 5 mm, rho = 4000 kg/m^3) hits a flat wall at a fixed speed U = 3.9 m/s
and impact angle theta from the wall normal (0 = head-on), without initial spin:
``v_n = U cos(theta)`` towards the wall, ``v_t = U sin(theta)`` along it. After the contact
ends we measure, from the centre velocity (models.md 4.2, chapter 7 of the dissertation)::

    rebound angle           alpha = atan(|v_t'| / |v_n'|)            [deg]
    tangential restitution  v_t' / v_t                               [-]
    spin                    omega' (positive in the forward-rolling sense)  [rad/s]

for every tangential model with the linear normal law (A, A-limited, B, C, D) and for the
Hertz normal law with the Mindlin model B ("hertz-mindlin"). The rigid-body limit
(Maw, Barber & Fawcett 1976; models.md 4.2), with f the friction coefficient, e the normal
restitution and a the radius::

    gross sliding if tan(theta) > (7/2) f (1 + e):
        v_t' = v_t - f (1 + e) v_n,   omega' = (5/2) f (1 + e) v_n / a
    otherwise rolling at separation:
        v_t' = (5/7) v_t,             omega' = v_t' / a

Set-up parameters (radius, density, speed, friction, k_n, k_t, moduli) are parsed from the
provenance header of ``reference/experiments/mfix_DEM05_kharaz2001_oblique.csv``; the normal
restitution is models.md's e = 0.98 (MFiX's DEM05 input used e = 1). The experimental points
are the "Kharaz2001_experiment" rows of that file; the CSV gives no error bars, so the
agreement band is an assumption (``BANDS``).

Axes: y is the wall normal (wall y = 0, particle above), x the tangential direction, the spin
is about z (forward rolling is omega_z < 0, reported as -omega_z).
"""

import math
import re
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from grainflow.dem.interactions import Material, PairParameters, pair_table
from grainflow.dem.model import DEMModel
from grainflow.dem.particles import Particles
from grainflow.dem.walls import PlaneWall
from grainflow.physics.contact.parameters import (damping_factor_from_restitution,
                                                  effective_youngs_modulus,
                                                  linear_collision_time)
from grainflow.validation import experiment_file, read_reference_csv, write_csv, write_json

DATA_FILE = "mfix_DEM05_kharaz2001_oblique.csv"

#: normal restitution of the Al2O3 sphere on the wall (models.md 4.2); MFiX DEM05 used 1
RESTITUTION = 0.98

#: time step = sphere-wall collision time / DT_FRACTION (t_c at the full impact speed)
DT_FRACTION = 100

#: (label, normal law, tangential law) of every configuration simulated
MODELS = (
    ("A", "linear", "A"),
    ("A-limited", "linear", "A-limited"),
    ("B", "linear", "B"),
    ("C", "linear", "C"),
    ("D", "linear", "D"),
    ("hertz-mindlin", "hertz", "B"),
)

QUANTITIES = ("rebound_angle_deg", "tangential_restitution", "angular_velocity_rad_s")

#: ASSUMED experimental scatter bands (the CSV has no error bars): absolute for the angle
#: [deg] and the restitution [-], relative for the spin
BANDS = {
    "rebound_angle_deg": ("absolute", 2.0),
    "tangential_restitution": ("absolute", 0.05),
    "angular_velocity_rad_s": ("relative", 0.10),
}

FULL_ANGLES = np.concatenate([[0.25, 0.5, 1.0, 1.5, 2.0, 2.5], np.arange(3.0, 85.5, 1.0)])
QUICK_ANGLES = np.array([0.25, 1.0, 2.0, 4.0, 6.0, 10.0, 15.0, 20.0, 25.0, 30.0, 40.0, 50.0,
                         60.0, 70.0, 85.0])

_NUMBER = r"([-+]?\d*\.?\d+(?:[eE][-+]?\d+)?)"


@dataclass(frozen=True)
class ImpactSetup:
    """Sphere-wall impact parameters (SI units).

    radius [m], density [kg/m^3], speed [m/s] (impact speed), friction [-], restitution [-],
    normal_stiffness, tangential_stiffness [N/m] (linear law), sphere/wall Young's modulus
    [Pa] and Poisson ratio [-] (Hertz law and model B).
    """

    radius: float
    density: float
    speed: float
    friction: float
    restitution: float
    normal_stiffness: float
    tangential_stiffness: float
    sphere_youngs: float
    sphere_poisson: float
    wall_youngs: float
    wall_poisson: float

    @property
    def mass(self):
        return self.density * 4.0 / 3.0 * math.pi * self.radius**3


def _find(pattern, header, what):
    match = re.search(pattern, header)
    if not match:
        raise ValueError(f"{DATA_FILE}: cannot read {what} from the header")
    return [float(g) for g in match.groups()]


def setup_from_header(header, restitution=RESTITUTION):
    """ImpactSetup from the provenance header of the DEM05 CSV."""
    (radius,) = _find(r"\(R=" + _NUMBER, header, "the radius R")
    (density,) = _find(r"rho=" + _NUMBER, header, "the density rho")
    (speed,) = _find(r"impact speed " + _NUMBER + r"\s*m/s", header, "the impact speed")
    (friction,) = _find(r"mu=" + _NUMBER, header, "the friction mu")
    es, nus, ew, nuw = _find(r"Hertz: E=" + _NUMBER + r"\s*GPa nu=" + _NUMBER
                             + r", wall E=" + _NUMBER + r"\s*GPa nu=" + _NUMBER,
                             header, "the Hertz moduli")
    kn, kt = _find(r"kn=" + _NUMBER + r", kt=" + _NUMBER, header, "the LSD stiffnesses")
    return ImpactSetup(radius, density, speed, friction, restitution, kn, kt,
                       es * 1e9, nus, ew * 1e9, nuw)


def load_reference():
    """``(setup, data)``; data[source][quantity] = (angles, values) sorted by angle."""
    header, rows = read_reference_csv(experiment_file(DATA_FILE))
    data = {}
    for row in rows:
        data.setdefault(row["source"], {}).setdefault(row["quantity"], []).append(
            (row["impact_angle_deg"], row["value"]))
    for source in data.values():
        for quantity, points in source.items():
            points.sort()
            source[quantity] = (np.array([p[0] for p in points]), np.array([p[1] for p in points]))
    return setup_from_header(header), data


def rigid_body(theta_deg, setup):
    """Rigid-body (impulse) limit: dict of rebound angle, tangential restitution, spin."""
    theta = np.radians(np.asarray(theta_deg, float))
    f, e, a = setup.friction, setup.restitution, setup.radius
    vn = setup.speed * np.cos(theta)
    vt = setup.speed * np.sin(theta)
    sliding = np.tan(theta) > 3.5 * f * (1.0 + e)
    vt_after = np.where(sliding, vt - f * (1.0 + e) * vn, 5.0 / 7.0 * vt)
    spin = np.where(sliding, 2.5 * f * (1.0 + e) * vn / a, vt_after / a)
    with np.errstate(invalid="ignore", divide="ignore"):
        ratio = np.where(vt > 0, vt_after / np.where(vt > 0, vt, 1.0), np.nan)
    return {"rebound_angle_deg": np.degrees(np.arctan2(np.abs(vt_after), e * vn)),
            "tangential_restitution": ratio, "angular_velocity_rad_s": spin,
            "sliding": sliding}


def critical_angle_deg(setup):
    """Impact angle [deg] above which the rigid sphere slides throughout the contact."""
    return math.degrees(math.atan(3.5 * setup.friction * (1.0 + setup.restitution)))


def collision_time(setup, normal_model):
    """Sphere-wall contact duration at the full impact speed [s] (m* = m, R* = R)."""
    m = setup.mass
    if normal_model == "hertz":
        e_star = effective_youngs_modulus(setup.sphere_youngs, setup.sphere_poisson,
                                          setup.wall_youngs, setup.wall_poisson)
        return 2.87 * (m**2 / (setup.radius * e_star**2 * setup.speed)) ** 0.2
    return linear_collision_time(setup.normal_stiffness, m,
                                 damping_factor_from_restitution(setup.restitution))


def _table(setup):
    materials = [Material("alumina", setup.density, setup.sphere_youngs, setup.sphere_poisson),
                 Material("wall", setup.density, setup.wall_youngs, setup.wall_poisson)]
    params = PairParameters(setup.normal_stiffness, setup.tangential_stiffness,
                            setup.restitution, setup.friction)
    return pair_table(materials, lambda i, j: params)


def build_impact(setup, theta_deg, normal_model, tangential_model, dt):
    """DEMModel of the sphere about 3 steps above the wall, moving towards it."""
    theta = math.radians(theta_deg)
    vn = setup.speed * math.cos(theta)
    vt = setup.speed * math.sin(theta)
    r = setup.radius
    particles = Particles.from_spheres([[0.0, r + 3.0 * vn * dt, 0.0]], r, setup.density,
                                       material=0, velocity=[[vt, -vn, 0.0]])
    reach = 20.0 * r
    return DEMModel(particles, _table(setup), [PlaneWall((0.0, 0.0, 0.0), (0.0, 1.0, 0.0), 1)],
                    (-reach, -reach, -reach), (reach, reach, reach), [False] * 3,
                    gravity=(0.0, 0.0, 0.0), dt=dt, normal_model=normal_model,
                    tangential_model=tangential_model, integrator="velocity_verlet")


def simulate_impact(setup, theta_deg, normal_model="linear", tangential_model="A-limited",
                    dt=None, on_step=None):
    """One impact; returns the rebound quantities after the contact has ended.

    ``dt`` defaults to ``collision_time / DT_FRACTION``. ``on_step(model)`` is called after
    every step (e.g. to record ``model.force``). The contact is over when the wall no longer
    overlaps the sphere (``model.max_overlap`` back to zero) after having touched it.
    """
    if dt is None:
        dt = collision_time(setup, normal_model) / DT_FRACTION
    theta = math.radians(theta_deg)
    vn = setup.speed * math.cos(theta)
    vt = setup.speed * math.sin(theta)
    model = build_impact(setup, theta_deg, normal_model, tangential_model, dt)
    limit = int(50 * DT_FRACTION / max(math.cos(theta), 0.05)) + 100
    touched, contact_steps = False, 0
    for _ in range(limit):
        model.step()
        if on_step is not None:
            on_step(model)
        if model.max_overlap[0] > 0.0:
            touched = True
            contact_steps += 1
        elif touched:
            break
    else:
        raise RuntimeError(f"impact at {theta_deg} deg did not end in {limit} steps")
    v = model.particles.velocity[0]
    w = model.particles.angular_velocity[0]
    return {
        "rebound_angle_deg": math.degrees(math.atan2(abs(v[0]), abs(v[1]))),
        "tangential_restitution": v[0] / vt if vt > 0 else math.nan,
        "angular_velocity_rad_s": -w[2],
        "normal_restitution": v[1] / vn,
        "contact_steps": contact_steps,
        "dt": dt,
    }


def sweep(setup, angles, normal_model, tangential_model, dt=None):
    """Rebound quantities over impact angles: dict of arrays (plus 'impact_angle_deg')."""
    results = [simulate_impact(setup, a, normal_model, tangential_model, dt) for a in angles]
    out = {"impact_angle_deg": np.asarray(angles, float)}
    for key in QUANTITIES + ("normal_restitution", "contact_steps"):
        out[key] = np.array([r[key] for r in results])
    out["dt"] = results[0]["dt"]
    return out


def _errors(label, quantity, predicted, measured):
    kind, width = BANDS[quantity]
    err = predicted - measured
    limit = width * np.abs(measured) if kind == "relative" else np.full_like(measured, width)
    inside = np.abs(err) <= limit
    row = {"model": label, "quantity": quantity,
           "rms": float(np.sqrt(np.mean(err**2))), "max": float(np.max(np.abs(err))),
           "within_band": bool(inside.all()), "points_within_band": int(inside.sum()),
           "points": int(err.size),
           "band": f"+-{width:g}{'' if kind == 'absolute' else ' (relative)'}"}
    # relative errors only where the measured values stay away from zero (the rebound angle
    # starts at 0.1 deg, where a relative error means nothing)
    row["rms_relative_percent"] = ("" if quantity == "rebound_angle_deg" else
                                   float(100 * np.sqrt(np.mean((err / measured) ** 2))))
    return row


def _plot(path, setup, curves, experiment, mfix, quick):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(16, 5), layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(1, 3)
    fine = np.linspace(0.05, 85.0, 800)
    rigid = rigid_body(fine, setup)
    labels = {"rebound_angle_deg": "rebound angle [deg]",
              "tangential_restitution": "tangential restitution $v_t'/v_t$ [-]",
              "angular_velocity_rad_s": "spin $\\omega'$ [rad/s]"}
    styles = {"A": ("tab:blue", "-"), "A-limited": ("tab:orange", "--"), "B": ("tab:green", "-"),
              "C": ("tab:red", "-."), "D": ("tab:purple", "-"),
              "hertz-mindlin": ("tab:brown", ":")}
    for ax, quantity in zip(axes, QUANTITIES):
        for label, curve in curves.items():
            color, style = styles[label]
            ax.plot(curve["impact_angle_deg"], curve[quantity], style, color=color, lw=1.6,
                    label=f"{label}" + (" (Hertz + B)" if label == "hertz-mindlin" else ""))
        ax.plot(fine, rigid[quantity], "k--", lw=1.0, label="rigid body (analytic)")
        for source, marker in (("MFIX_LSD_partwall", "x"), ("MFIX_Hertz_partwall", "+")):
            if quantity in mfix.get(source, {}):
                x, y = mfix[source][quantity]
                ax.plot(x, y, marker, color="0.55", ms=4, label=source.replace("_partwall", ""))
        x, y = experiment[quantity]
        ax.plot(x, y, "o", mfc="none", mec="k", ms=7, mew=1.5, label="Kharaz et al. 2001")
        ax.axvline(critical_angle_deg(setup), color="0.7", lw=0.8)
        ax.set_xlabel("impact angle $\\theta$ from the normal [deg]")
        ax.set_ylabel(labels[quantity])
        ax.grid(True, alpha=0.3)
    axes[0].legend(fontsize="small", loc="upper left")
    axes[1].set_ylim(0.4, 1.05)
    fig.suptitle(f"Oblique impact, Al2O3 sphere d = {2e3 * setup.radius:g} mm, "
                 f"U = {setup.speed:g} m/s, f = {setup.friction:g}, e = {setup.restitution:g}"
                 + (" (quick)" if quick else "") + "; grey line: rigid-body sliding threshold")
    fig.savefig(path, dpi=110)


def run(output_dir, quick=False):
    """Run the sweep for every model, compare with the experiment, write outputs."""
    start = time.perf_counter()
    output_dir = Path(output_dir)
    output_dir.mkdir(parents=True, exist_ok=True)
    setup, data = load_reference()
    experiment = data["Kharaz2001_experiment"]
    mfix = {k: v for k, v in data.items() if k.startswith("MFIX")}
    angles = QUICK_ANGLES if quick else FULL_ANGLES
    curves = {}
    for label, normal_model, tangential_model in MODELS:
        curves[label] = sweep(setup, angles, normal_model, tangential_model)
    dt_check = {}
    if not quick:
        # time-step convergence: the same impacts at half the step
        check_angles = np.array([2.0, 5.0, 10.0, 20.0, 30.0, 60.0])
        for label, normal_model, tangential_model in (MODELS[1], MODELS[5]):
            base = sweep(setup, check_angles, normal_model, tangential_model)
            half = sweep(setup, check_angles, normal_model, tangential_model,
                         dt=base["dt"] / 2)
            dt_check[label] = {
                "angles_deg": check_angles.tolist(),
                "max_change_tangential_restitution": float(np.max(np.abs(
                    half["tangential_restitution"] - base["tangential_restitution"]))),
                "max_change_spin_rad_s": float(np.max(np.abs(
                    half["angular_velocity_rad_s"] - base["angular_velocity_rad_s"]))),
                "max_change_rebound_angle_deg": float(np.max(np.abs(
                    half["rebound_angle_deg"] - base["rebound_angle_deg"]))),
            }

    # errors against the experiment (simulation interpolated at the measured angles)
    errors = []
    for label, curve in curves.items():
        for quantity in QUANTITIES:
            x, y = experiment[quantity]
            predicted = np.interp(x, curve["impact_angle_deg"], curve[quantity])
            errors.append(_errors(label, quantity, predicted, y))
    # reference rows: the analytic rigid-body limit and MFiX's own DEM05 results
    for quantity in QUANTITIES:
        x, y = experiment[quantity]
        errors.append(_errors("rigid-body", quantity, rigid_body(x, setup)[quantity], y))
    for source in ("MFIX_LSD_partwall", "MFIX_Hertz_partwall"):
        for quantity in QUANTITIES:
            x, y = experiment[quantity]
            mx, my = mfix[source][quantity]
            errors.append(_errors(source.replace("_partwall", ""), quantity,
                                  np.interp(x, mx, my), y))
    fields = ["model", "quantity", "rms", "max", "within_band", "points_within_band", "points",
              "band", "rms_relative_percent"]
    write_csv(output_dir / "errors.csv", fields, errors)

    # gross-sliding regime: every model against the rigid-body limit
    theta_c = critical_angle_deg(setup)
    vs_rigid = {}
    for label, curve in curves.items():
        sel = curve["impact_angle_deg"] >= theta_c + 10.0
        rigid = rigid_body(curve["impact_angle_deg"][sel], setup)
        vs_rigid[label] = {
            "angles_deg": [float(curve["impact_angle_deg"][sel].min()),
                           float(curve["impact_angle_deg"][sel].max())],
            "max_rel_err_tangential_restitution_percent": float(100 * np.max(np.abs(
                curve["tangential_restitution"][sel] / rigid["tangential_restitution"] - 1))),
            "max_rel_err_spin_percent": float(100 * np.max(np.abs(
                curve["angular_velocity_rad_s"][sel] / rigid["angular_velocity_rad_s"] - 1))),
        }

    # agreement with MFiX's own part-wall curves (same set-up apart from e = 1 in MFiX)
    vs_mfix = {}
    for label, curve in curves.items():
        source = "MFIX_Hertz_partwall" if label == "hertz-mindlin" else "MFIX_LSD_partwall"
        entry = {"reference": source}
        for quantity in QUANTITIES:
            mx, my = mfix[source][quantity]
            sel = (mx >= curve["impact_angle_deg"].min()) & (mx <= curve["impact_angle_deg"].max())
            diff = np.interp(mx[sel], curve["impact_angle_deg"], curve[quantity]) - my[sel]
            entry[f"rms_diff_{quantity}"] = float(np.sqrt(np.mean(diff**2)))
        vs_mfix[label] = entry

    _plot(output_dir / "oblique_impact.png", setup, curves, experiment, mfix, quick)

    def _rms(label, quantity, key="rms"):
        for row in errors:
            if row["model"] == label and row["quantity"] == quantity:
                return round(row[key], 4)

    summary = {label: {"angle_rms_deg": _rms(label, "rebound_angle_deg"),
                       "et_rms": _rms(label, "tangential_restitution"),
                       "spin_rms_pct": _rms(label, "angular_velocity_rad_s",
                                            "rms_relative_percent")}
               for label in list(curves) + ["rigid-body"]}
    metrics = {
        "case": "oblique-impact",
        "quick": bool(quick),
        "data_file": str(experiment_file(DATA_FILE)),
        "setup": asdict(setup),
        "critical_angle_deg": theta_c,
        "bands_assumed": {k: {"kind": v[0], "width": v[1]} for k, v in BANDS.items()},
        "bands_note": "assumed; the CSV gives no error bars (the rigid-body-vs-data spread is "
                      "not a scatter estimate)",
        "dt_s": {label: curves[label]["dt"] for label in curves},
        "dt_fraction_of_collision_time": DT_FRACTION,
        "dt_check_half_step": dt_check,
        "errors": errors,
        "vs_rigid_body_gross_sliding": vs_rigid,
        "vs_mfix": vs_mfix,
        "curves": {label: {k: (v.tolist() if isinstance(v, np.ndarray) else v)
                           for k, v in curve.items()} for label, curve in curves.items()},
        "runtime_s": round(time.perf_counter() - start, 2),
        "summary": summary,
    }
    write_json(output_dir / "metrics.json", metrics)
    return metrics
