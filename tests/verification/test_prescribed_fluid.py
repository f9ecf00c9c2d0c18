"""DEM particles in a prescribed flow through the coupled scheme (``fluid.prescribed`` of a
``kind = "cfd-dem"`` case: ``fluid.prescribed.PrescribedGridFlow`` under ``coupling.coupled``).

* The prescribed quiescent fluid is the solved one-way fluid at rest: a 0.5 mm glass sphere
  settling in water takes the same steps to the bit with either; after 0.1 s its speed is
  the root of the Wen-Yu drag balance (model B) at the fluid fraction of its own cell, within
  3.7e-5 (the start-up still decaying; bound 3e-4, 8 x).
* A neutrally buoyant sphere released with the fluid velocity at its centre in the
  prescribed simple shear u = (G y, 0, 0) keeps it: the trilinear interpolation of a linear
  field is exact, so the drag vanishes (measured 0, bound 1e-15 m/s); released at rest it is
  dragged towards the local fluid velocity (0.994 of it after 0.02 s; the negative control
  asks for 0.05 .. 1).
* A stopped run in a prescribed oscillating flow continues bit for bit from its checkpoint
  (the flow is sampled at the restored time).
* Bad prescribed-fluid keys end the load with one line naming the key.
"""

import copy
import math
import tomllib

import numpy as np
import pytest
from scipy.optimize import brentq

from grainflow.cases import build
from grainflow.cases.coupled_config import load_coupled_config
from grainflow.cli import main
from grainflow.config import ConfigError
from grainflow.fluid.prescribed import PrescribedGridFlow
from grainflow.physics.dense_drag import particle_drag_force
from grainflow.simulation.checkpoint import load_checkpoint

CASE = """
kind = "cfd-dem"
name = "sphere-in-a-prescribed-flow"
seed = 1
gravity = [0.0, -9.81, 0.0]
[domain]
lower = [0.0, 0.0, 0.0]
upper = [0.002, 0.048, 0.002]
periodic = [true, false, true]
[[materials]]
name = "glass"
density = 2500.0
[contact]
normal_stiffness = 0.1
[[particles.insert]]
method = "random"
count = 1
diameter = 0.5e-3
region_lower = [0.0, 0.039, 0.0]
region_upper = [0.002, 0.041, 0.002]
[time]
end_time = 0.1
dt = 2e-4
[fluid]
cells = [1, 24, 1]
density = 1000.0
dynamic_viscosity = 1.0e-3
x_lower = "periodic"
x_upper = "periodic"
z_lower = "periodic"
z_upper = "periodic"
prescribed = "quiescent"
[coupling]
mode = "one-way"
drag_law = "wen-yu"
substeps = 5
[output]
snapshot_interval = 0
plot = false
"""
D, RHO_P, RHO, MU = 0.5e-3, 2500.0, 1000.0, 1.0e-3


def _data(**fluid):
    data = tomllib.loads(CASE)
    data["fluid"].update(fluid)
    return data


def _model(data):
    model, _ = build(load_coupled_config(data))
    return model


def test_quiescent_prescribed_fluid_is_the_solved_fluid_at_rest():
    prescribed = _model(_data())
    solved_data = _data()
    del solved_data["fluid"]["prescribed"]
    solved = _model(solved_data)
    assert isinstance(prescribed.flow, PrescribedGridFlow)
    assert not isinstance(solved.flow, PrescribedGridFlow)
    for _ in range(100):  # 0.1 s
        prescribed.step()
        solved.step()
    a, b = prescribed.dem.particles, solved.dem.particles
    assert np.array_equal(a.position, b.position) and np.array_equal(a.velocity, b.velocity)
    eps = float(prescribed.mapper.interpolate(prescribed.fluid_fraction,
                                              a.position).reshape(-1)[0])
    weight = (RHO_P - RHO) * math.pi / 6.0 * D ** 3 * 9.81

    def balance(v):
        return particle_drag_force("wen-yu", [eps], [[0.0, v, 0.0]], D, RHO, MU, "B")[0, 1] \
            - weight

    v_balance = brentq(balance, 1e-6, 1.0)
    assert -a.velocity[0, 1] == pytest.approx(v_balance, rel=3e-4)


@pytest.mark.parametrize("released_with_fluid", [True, False])
def test_sphere_in_a_prescribed_shear(released_with_fluid):
    shear = 50.0  # G [1/s]: u = (G y, 0, 0), 1.95 m/s at the sphere
    data = _data(prescribed="linear", prescribed_velocity_gradient=[0, shear, 0, 0, 0, 0,
                                                                    0, 0, 0])
    data["gravity"] = [0.0, 0.0, 0.0]
    data["materials"][0]["density"] = RHO
    data["contact"]["normal_stiffness"] = 0.04  # the lighter sphere's collision time
    model = _model(data)
    p = model.dem.particles
    y0 = float(p.position[0, 1])
    if released_with_fluid:
        p.velocity[0] = (shear * y0, 0.0, 0.0)
    for _ in range(20):
        model.step()
    local = np.array([shear * float(p.position[0, 1]), 0.0, 0.0])
    if released_with_fluid:
        assert float(p.position[0, 1]) == y0
        assert np.max(np.abs(p.velocity[0] - local)) <= 1e-15
    else:  # dragged from rest towards the local fluid velocity, not yet there
        assert 0.05 * local[0] < p.velocity[0, 0] < local[0]


def test_prescribed_oscillating_flow_restart_is_bit_for_bit(tmp_path):
    case = tmp_path / "case.toml"
    text = CASE.replace('prescribed = "quiescent"', 'prescribed = "oscillating"\n'
                        'prescribed_velocity = [0.01, 0.0, 0.0]\n'
                        'prescribed_angular_frequency = 60.0')
    case.write_text(text.replace("end_time = 0.1", "end_time = 0.04"))
    straight, split = tmp_path / "straight", tmp_path / "split"
    assert main(["run", str(case), "--quiet", "--output", str(straight)]) == 0
    assert main(["run", str(case), "--quiet", "--stop-time", "0.017",
                 "--output", str(split)]) == 0
    assert main(["run", str(case), "--quiet", "--restart", "--output", str(split)]) == 0
    a, _ = load_checkpoint(straight / "checkpoint.npz")
    b, _ = load_checkpoint(split / "checkpoint.npz")
    assert a["coupling.time"][0] == pytest.approx(0.04)
    for key in ("particles.position", "particles.velocity", "fluid.velocity"):
        assert np.array_equal(a[key], b[key]), key
    assert np.max(np.abs(a["particles.velocity"][:, 0])) > 1e-3  # the flow moved it


@pytest.mark.parametrize("change, key", [
    ({"coupling": {"mode": "full"}}, "coupling.mode"),
    ({"fluid": {"prescribed": "uniformm"}}, "fluid.prescribed"),
    ({"fluid": {"prescribed": "oscillating"}}, "fluid.prescribed_angular_frequency"),
    ({"fluid": {"prescribed_velocity_gradient": [0, 1, 0, 0, 0, 0, 0, 0, 0]}},
     "fluid.prescribed_velocity_gradient"),
    ({"fluid": {"prescribed": "none", "prescribed_velocity": [1.0, 0.0, 0.0]}},
     "fluid.prescribed_velocity"),
    ({"fluid": {"les": "vreman"}}, "fluid.les"),
    ({"fluid": {"y_lower": "inflow"}}, "fluid.y_lower"),
])
def test_bad_prescribed_fluid_keys_name_the_key(change, key):
    data = copy.deepcopy(_data())
    for table, values in change.items():
        data[table].update(values)
    with pytest.raises(ConfigError, match=key.replace(".", r"\.")):
        load_coupled_config(data)
