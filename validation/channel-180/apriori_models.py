"""A priori test of the subgrid-model variants on a developed channel field (Re_tau = 180).

Reads the velocity of a developed no-model run on 32 x 48 x 32 (``developed_nomodel_32.npz``
here, written from the run's checkpoint at t = 79.6 h/u_tau by ``--save-field``), evaluates each
model variant on it and prints the share of the subgrid dissipation in the total (molecular +
subgrid) dissipation and the plane-averaged nu_t / nu at six wall distances. The field is fixed:
this measures how much each variant would dissipate, not how the flow would respond.

    python validation/channel-180/apriori_models.py            # the table (apriori_models.txt)
    python validation/channel-180/apriori_models.py --budget 400   # energy_budget.json
    python validation/channel-180/apriori_models.py --save-field runs/ch_nomodel_32/checkpoint.npz

``--budget STEPS``: the kinetic-energy budget (``channel_flow.energy_budget``) of STEPS no-model
steps from the same field (projected), with the mean and with the linear interpolation.
"""

import argparse
import json
from pathlib import Path

import numpy as np

from grainflow.fluid import les
from grainflow.validation.channel_flow import ChannelConfig, energy_budget, make_solver

HERE = Path(__file__).parent
FIELD = HERE / "developed_nomodel_32.npz"
VARIANTS = [
    ("dynamic, 3-D test filter, plane-averaged (the default)", "dynamic-smagorinsky",
     dict(average_axes=(0, 2))),
    ("dynamic, local (no averaging), clip [0, 0.04]", "dynamic-smagorinsky", dict()),
    ("dynamic, test filter in x and z only", "dynamic-smagorinsky",
     dict(average_axes=(0, 2), filter_axes=(0, 2))),
    ("dynamic, test-filter ratio sqrt(6)", "dynamic-smagorinsky",
     dict(average_axes=(0, 2), test_filter_ratio=6 ** 0.5)),
    ("dynamic, no clipping", "dynamic-smagorinsky", dict(average_axes=(0, 2), clip=None)),
    ("dynamic, clip [0, 0.01]", "dynamic-smagorinsky",
     dict(average_axes=(0, 2), clip=(0.0, 0.01))),
    ("static C_s = 0.1, no wall damping", "smagorinsky", dict(coefficient=0.1)),
    ("static C_s = 0.1, van Driest A+ = 26", "smagorinsky",
     dict(coefficient=0.1, van_driest_a_plus=26.0)),
    ("static C_s = 0.065, van Driest A+ = 26", "smagorinsky",
     dict(coefficient=0.065, van_driest_a_plus=26.0)),
    ("Vreman, C_s = 0.1 (c = 0.025)", "vreman", dict(coefficient=0.1)),
    ("Vreman, C_s = 0.17 (c = 0.07)", "vreman", dict(coefficient=0.17)),
]
PICK = [2, 5, 8, 11, 16, 23]  # cell rows from the lower wall


def solver_with(field, model=None, options=None):
    s = make_solver(ChannelConfig(les=None))
    if model is not None:
        s.les = les.make_les_model(model, **options)
        if hasattr(s.les, "bind_walls"):
            s.les.bind_walls([(1, 0), (1, 1)], s.nu)
        s.viscous_transpose = True
    s.set_velocity(field)
    return s


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--save-field", metavar="CHECKPOINT",
                   help="write the interior velocity of a 32 x 48 x 32 channel checkpoint")
    p.add_argument("--budget", type=int, metavar="STEPS",
                   help="write energy_budget.json: the budget of STEPS no-model steps")
    args = p.parse_args(argv)
    if args.save_field:
        with np.load(args.save_field) as data:
            u = np.array(data["solver_velocity"])[:, 1:-1, 1:-1, 1:-1]
            np.savez_compressed(FIELD, velocity=u.astype(np.float32),
                                time=np.array(data["solver_scalars"][0]))
        print(f"wrote {FIELD}")
        return 0
    with np.load(FIELD) as data:
        field, t = np.array(data["velocity"], dtype=np.float64), float(data["time"])
    if args.budget:
        out = {}
        for interpolation in ("mean", "linear"):
            cfg = ChannelConfig(les=None, interpolation=interpolation)
            s = make_solver(cfg)
            s.set_velocity(field)
            out[interpolation] = energy_budget(s, cfg, args.budget)
        text = json.dumps(out, indent=1)
        (HERE / "energy_budget.json").write_text(text + "\n")
        print(text)
        return 0
    base = solver_with(field)
    molecular = base.energy_rates()["diffusion"]
    yplus = base.grid.centers[1] * 180.0
    print(f"field: no-model 32 x 48 x 32 at t = {t:.1f} h/u_tau; molecular dissipation "
          f"{-molecular / np.sum(base.grid.cell_volumes):.3f} u_tau^3/h")
    print("y+ of the nu_t columns: " + ", ".join(f"{y:.1f}" for y in yplus[PICK]))
    print(f"{'variant':56s} {'SGS share':>9s}  nu_t/nu")
    for name, model, options in VARIANTS:
        s = solver_with(field, model, options)
        total = s.energy_rates()["diffusion"]
        nut = s.plane_average(s.eddy_viscosity) / s.nu
        print(f"{name:56s} {(total - molecular) / total:9.1%}  "
              + " ".join(f"{v:6.3f}" for v in nut[PICK]))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
