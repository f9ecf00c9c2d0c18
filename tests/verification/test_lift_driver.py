"""Lift as a switchable force term of the particles-in-fluid driver (models.md 1).

* A sphere lagging a simple shear flow u = (G y, 0, 0) feels the Saffman-Mei lift towards the
  faster fluid (+y); leading the flow, towards the slower fluid (-y). The applied force equals
  the pure law, F_y = 1.61 d^2 sqrt(mu rho G) f(Re, Re_s) U_x with Mei's f computed here by
  hand, to round-off; in the Saffman limit (Re << Re_s^1/2 << 1) it is Saffman's
  6.46 mu a^2 U sqrt(G / nu) to 1 %.
* The lift changes the motion as applied: m_p dv/dt = sum of the recorded forces (lift
  included) to 1e-10, the particle drifts to +y with lift and stays on its streamline without.
* Magnus: a sphere spinning about +z and moving along +x through still fluid is pushed to +y
  with (pi/8) rho d^3 |U x Omega|; its spin decays as exp(-t / tau_r), tau_r = rho_p d^2/(60 mu)
  (Stokes rotational drag), to first order in dt.
* Off by default; switched off, the driver reproduces the results it gave before lift existed
  (golden values recorded from that code) and the TOML case rejects bad lift settings naming
  the key, the value and the allowed values.
"""

import math
import tomllib

import numpy as np
import pytest

from grainflow.config import ConfigError
from grainflow.io.timeseries import read_timeseries
from grainflow.coupling.point_particles import ParticleInFluid, sphere_volume
from grainflow.cases.particles_in_fluid.config import load_pif_config
from grainflow.cases.particles_in_fluid.runner import run_case
from grainflow.physics.lift import saffman_mei_lift

RHO, MU = 1000.0, 1.0e-3
WATER = dict(fluid_density=RHO, dynamic_viscosity=MU)


def _shear(G):
    return ((0.0, G, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))     # u_x = G y


def _mei_f(re, re_s):
    """Mei (1992) correction written out independently of grainflow.physics.lift."""
    beta = re_s / (2.0 * re)
    if re <= 40.0:
        return (1.0 - 0.3314 * beta**0.5) * math.exp(-re / 10.0) + 0.3314 * beta**0.5
    return 0.0524 * (beta * re) ** 0.5


def _shear_run(lift, d=0.5e-3, G=10.0, y0=2e-3, v0=(0.0, 0.0, 0.0), steps=400, **kw):
    p = ParticleInFluid(d, 2500.0, gravity=(0.0, 0.0, 0.0), flow="linear",
                        velocity_gradient=_shear(G), initial_position=(0.0, y0, 0.0),
                        initial_velocity=v0, lift=lift, **WATER, **kw)
    return p.run(steps * 1e-4, 1e-4)


@pytest.mark.parametrize("v0, sign", [((0.0, 0.0, 0.0), 1.0),      # lagging: to faster fluid
                                      ((0.04, 0.0, 0.0), -1.0)])   # leading: to slower fluid
def test_saffman_mei_lift_in_shear_direction_and_magnitude(v0, sign):
    d, G, y0 = 0.5e-3, 10.0, 2e-3
    out = _shear_run("saffman-mei", d=d, G=G, y0=y0, v0=v0)
    ux = G * y0 - v0[0]                       # slip at t = 0: 0.02 m/s either way
    re, re_s = RHO * abs(ux) * d / MU, RHO * G * d * d / MU
    assert re == pytest.approx(10.0) and 0.005 < re_s / (2 * re) < 0.4   # Mei's fitted range
    f_hand = 1.61 * d * d * math.sqrt(MU * RHO * G) * _mei_f(re, re_s) * ux
    lift0 = out["force_lift"][1, 0]           # applied over the first step, from U(t = 0)
    assert np.sign(lift0[1]) == sign
    assert lift0[1] == pytest.approx(f_hand, rel=1e-12)
    assert abs(lift0[0]) < 1e-15 and lift0[2] == 0.0
    # at every step the applied lift is the pure law at the slip of the step's start
    for k in range(1, len(out["t"])):
        s = out["slip"][k - 1, 0]
        law = saffman_mei_lift(s[0], s[1], s[2], 0.0, 0.0, -G, d, RHO, MU)
        assert np.allclose(out["force_lift"][k, 0], law, rtol=1e-12, atol=0.0)
    # and the particle drifts across the streamlines in that direction
    assert sign * (out["position"][-1, 0, 1] - y0) > 1e-7


def test_saffman_limit_constant():
    """Re << Re_s^1/2 << 1: Saffman (1965) F = 6.46 mu a^2 U sqrt(G / nu)."""
    d, G, y0 = 50e-6, 100.0, 2e-6
    out = _shear_run("saffman-mei", d=d, G=G, y0=y0, steps=2)
    u = G * y0
    re, re_s = RHO * u * d / MU, RHO * G * d * d / MU
    assert re < 0.05 * re_s**0.5 and re_s < 0.3
    saffman = 6.46 * MU * (d / 2) ** 2 * u * math.sqrt(G * RHO / MU)
    assert out["force_lift"][1, 0, 1] == pytest.approx(saffman, rel=1e-2)


def test_lift_is_applied_to_the_motion():
    d, rho_p = 0.5e-3, 2500.0
    on = _shear_run("saffman-mei", d=d, forces="drag+added-mass")
    off = _shear_run("none", d=d, forces="drag+added-mass")
    m_p = rho_p * sphere_volume(d)
    lhs = m_p * np.diff(on["velocity"], axis=0) / on["dt"]
    total = sum(on["force_" + k] for k in ("weight", "drag", "added_mass", "fluid_stress",
                                           "history", "lift"))[1:]
    scale = np.max(np.abs(on["force_lift"]))
    assert scale > 0
    assert np.max(np.abs(lhs - total)) < 1e-10 * np.max(np.abs(on["force_drag"]))
    # without lift nothing pushes it across the streamline; the shear flow is still felt
    assert np.all(off["force_lift"] == 0.0)
    assert np.all(off["velocity"][:, 0, 1] == 0.0) and np.all(off["position"][:, 0, 1] == 2e-3)
    assert off["velocity"][-1, 0, 0] > 0.5 * 10.0 * 2e-3
    assert on["velocity"][-1, 0, 1] > 0.0


def test_magnus_lift_and_spin_down():
    d, rho_p, w0, v = 1e-3, 2500.0, 100.0, 0.01
    tau_r = rho_p * d * d / (60.0 * MU)
    dt = tau_r / 200
    p = ParticleInFluid(d, rho_p, gravity=(0.0, 0.0, 0.0), initial_velocity=(v, 0.0, 0.0),
                        initial_angular_velocity=(0.0, 0.0, w0), lift="magnus", **WATER)
    out = p.run(3 * tau_r, dt)
    lift0 = out["force_lift"][1, 0]
    assert lift0[1] == pytest.approx(math.pi / 8 * RHO * d**3 * v * w0, rel=1e-12)
    assert lift0[1] > 0 and lift0[0] == 0.0 and lift0[2] == 0.0
    err = np.max(np.abs(out["angular_velocity"][:, 0, 2] / w0 - np.exp(-out["t"] / tau_r)))
    assert err < 0.5 * dt / tau_r
    # Saffman-Mei alone in still fluid: no vorticity, no lift
    p2 = ParticleInFluid(d, rho_p, gravity=(0.0, 0.0, 0.0), initial_velocity=(v, 0.0, 0.0),
                         initial_angular_velocity=(0.0, 0.0, w0), lift="saffman-mei", **WATER)
    assert np.all(p2.run(3 * tau_r, dt)["force_lift"] == 0.0)


# golden values from the driver before lift was added (oscillating flow, 1000 steps); the
# reduced history model as it was then: its dissertation sampling (the default since 7bde7fc is
# the first-order "integral" sampling)
GOLDEN = {("drag", None): ([0.0013455377308358748, 0.0006261706892620666, -0.08768477423621399],
                           [-0.006332459570211653, 5.443164582468744e-07, -0.15789277418489422]),
          ("drag+added-mass", None): ([0.003356581247688405, 0.0006991466544203234,
                                       -0.07332915931245303],
                                      [-0.004534538316546726, 2.049835633518765e-06,
                                       -0.15495586437902173]),
          ("all", "reduced"): ([0.003774111712060188, 0.0003754233490240965,
                                -0.05837825197217916],
                               [-0.004079509703756947, 4.718547586227953e-06,
                                -0.1542621617419952]),
          ("all", "basset"): ([0.0038470925568003566, 0.0004980798828278542,
                               -0.05547008799689843],
                              [-0.004012099743963975, 2.0875104280040355e-05,
                               -0.14181208311771507])}


@pytest.mark.parametrize("forces, history", list(GOLDEN))
def test_lift_off_by_default_reproduces_earlier_results(forces, history):
    options = {"sampling": "dissertation"} if history == "reduced" else {}
    p = ParticleInFluid(1e-3, 2500.0, forces=forces, history_model=history, flow="oscillating",
                        fluid_velocity=(0.01, 0.0, 0.02), angular_frequency=30.0,
                        initial_velocity=(0.0, 0.001, 0.0), history_options=options, **WATER)
    assert p.lift == "none"
    out = p.run(0.2, 2e-4)
    mid, end = GOLDEN[(forces, history)]
    assert np.allclose(out["velocity"][100, 0], mid, rtol=1e-13, atol=0.0)
    assert np.allclose(out["velocity"][-1, 0], end, rtol=1e-13, atol=0.0)
    assert np.all(out["force_lift"] == 0.0)
    # both lift laws vanish in this spatially uniform flow without spin: switching lift on
    # changes nothing
    on = ParticleInFluid(1e-3, 2500.0, forces=forces, history_model=history,
                         flow="oscillating", fluid_velocity=(0.01, 0.0, 0.02),
                         angular_frequency=30.0, initial_velocity=(0.0, 0.001, 0.0),
                         history_options=options, lift="saffman-mei+magnus",
                         **WATER).run(0.2, 2e-4)
    assert np.array_equal(on["velocity"], out["velocity"])


CASE = """
kind = "particles-in-fluid"
name = "shear-lift"
gravity = [0.0, 0.0, 0.0]
[fluid]
flow = "linear"
velocity_gradient = [0.0, 10.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
[particle]
diameter = 0.5e-3
density = 2500.0
initial_position = [0.0, 2e-3, 0.0]
[forces]
set = "drag+added-mass"
lift = "saffman-mei"
[time]
end_time = 0.01
dt = 1e-4
[output]
plot = false
"""


def test_toml_case_switches_lift(tmp_path):
    config = load_pif_config(tomllib.loads(CASE))
    assert config.forces.lift == "saffman-mei"
    run_case(config, tmp_path / "on")
    series = read_timeseries(tmp_path / "on" / "timeseries.csv")
    assert series["force_lift_y"][1] > 0 and series["velocity_y"][-1] > 0
    off = load_pif_config(tomllib.loads(CASE), ["forces.lift=none"])
    run_case(off, tmp_path / "off")
    series = read_timeseries(tmp_path / "off" / "timeseries.csv")
    assert np.all(series["force_lift_y"] == 0.0) and np.all(series["velocity_y"] == 0.0)
    assert load_pif_config({"kind": "particles-in-fluid"}).forces.lift == "none"


@pytest.mark.parametrize("overrides, words", [
    (["forces.lift=saffman"], ["forces.lift = 'saffman'", "allowed", "'saffman-mei'",
                               "did you mean"]),
    (["fluid.flow=uniform"], ["fluid.velocity_gradient", "allowed", "linear"]),
    (["fluid.velocity_gradient=[0.0, 1.0]"], ["fluid.velocity_gradient", "allowed 9"]),
    (["fluid.flow=quiescent", "fluid.velocity_gradient=[0,0,0,0,0,0,0,0,0]",
      "wall.enabled=true"], ["forces.lift = 'saffman-mei'", "allowed 'none'", "[wall]"]),
])
def test_bad_lift_settings_name_key_value_allowed(overrides, words):
    with pytest.raises(ConfigError) as info:
        load_pif_config(tomllib.loads(CASE), overrides)
    for w in words:
        assert w in str(info.value), (w, str(info.value))
