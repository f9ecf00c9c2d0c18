"""The scaled-down sediment channel shared by the sediment tests (imported as a plain
module: tests/ is on sys.path through its conftest.py)."""

from grainflow.cases import load_config

H, LX, LZ = 0.008, 0.012, 0.008
NU = 8.9e-7
D = 5.0e-4


def small_channel(parcel_factor=1.0, factor=16.0, end_time=0.032, overrides=()):
    data = {
        "kind": "cfd-dem", "name": "sediment-channel-small", "seed": 11,
        "gravity": [0.0, -9.81, 0.0],
        "domain": {"lower": [0, 0, 0], "upper": [LX, H, LZ],
                   "periodic": [True, False, True], "walls": ["y-", "y+"]},
        "materials": [{"name": "sand", "density": 2650.0}],
        "contact": {"normal_stiffness": 100.0, "restitution_coefficient": 0.01,
                    "friction_coefficient": 0.6},
        "particles": {"insert": [{"method": "random", "count": 800, "diameter": D,
                                  "region_lower": [0, 0, 0],
                                  "region_upper": [LX, 0.003, LZ]}]},
        "time": {"dt": 1.6e-5, "end_time": end_time},
        "neighbors": {"skin": 1e-4},
        "fluid": {"cells": [12, 16, 8], "density": 1000.0, "dynamic_viscosity": 8.9e-4,
                  "x_lower": "periodic", "x_upper": "periodic", "z_lower": "periodic",
                  "z_upper": "periodic", "y_lower": "wall", "y_upper": "free-slip",
                  "y_first_width": 2.5e-4, "y_uniform_cells": 8,
                  "initial_perturbation": 0.1},
        "coupling": {"mode": "full", "substeps": 10, "mapper": "dual",
                     "parcel_factor": parcel_factor},
        "sediment": {"friction_velocity": 0.05, "initial_velocity_factor": factor},
        "output": {"snapshot_interval": 0.0, "timeseries_interval": 0.0016, "plot": False,
                   "progress_interval": 1e6},
    }
    return load_config(data, overrides)


def sand_box(count, diameter=D, **coupling):
    """A tiny box of sand grains in water for builder and input-check tests: 0.012 x 0.016
    x 0.008 m, 6 x 8 x 4 cells, x and z periodic, free-slip top, ``count`` grains inserted
    in y in [0.001, 0.009] m, 10 sub-steps plus ``coupling`` options."""
    data = {
        "kind": "cfd-dem", "seed": 3, "gravity": [0.0, -9.81, 0.0],
        "domain": {"lower": [0, 0, 0], "upper": [0.012, 0.016, 0.008],
                   "periodic": [True, False, True]},
        "materials": [{"name": "sand", "density": 2650.0}],
        "contact": {"normal_stiffness": 100.0, "restitution_coefficient": 0.01,
                    "friction_coefficient": 0.6},
        "particles": {"insert": [{"method": "random", "count": count, "diameter": diameter,
                                  "region_lower": [0, 0.001, 0],
                                  "region_upper": [0.012, 0.009, 0.008]}]},
        "time": {"dt": 1.5e-5, "end_time": 0.01},
        "fluid": {"cells": [6, 8, 4], "density": 1000.0, "dynamic_viscosity": 8.9e-4,
                  "x_lower": "periodic", "x_upper": "periodic", "z_lower": "periodic",
                  "z_upper": "periodic", "y_upper": "free-slip"},
        "coupling": {"substeps": 10, **coupling},
    }
    return load_config(data)
