"""Particles in a prescribed fluid (grainflow.coupling.point_particles): analytic checks.

* Drag + submerged weight: the steady state is the root of beta(v) v = (m_p - m_f) g, to 1e-6.
* Stokes regime, no history: v / v_t = 1 - exp(-t / tau_p), tau_p = (m_p + c_m m_f)/(3 pi mu d)
  (c_m = 0 for the force set "drag", 0.5 with added mass). The backward-Euler error is at
  most about dt / (2 e tau_p) (its maximum, at t = tau_p); we assert < 0.2 dt / tau_p and an
  observed order of 1 +- 0.1 from three step sizes.
* A neutrally buoyant sphere in u(t) = U0 sin(omega t), starting with the fluid, follows the
  fluid exactly with drag + added mass + fluid stress (+ history): every relative force vanishes
  (to round-off, 1e-12 of U0); with drag alone it lags (a negative control).
* The recorded force terms satisfy m_p dv/dt = sum of forces at every step.
* Bad input raises ConfigError naming the key.
* The default step is the finite-Re drag relaxation time tau_e = (m_p + c_m m_f)/beta(v_t)
  over 100, and halving it changes the settling curve at first order.
"""

import math

import numpy as np
import pytest

from grainflow.config import ConfigError
from grainflow.coupling.point_particles import (FreeParticleStepper, ParticleInFluid,
                                                sphere_volume, terminal_velocity)
from grainflow.physics.drag import drag_force_coefficient

G = 9.81
WATER = dict(fluid_density=1000.0, dynamic_viscosity=1.0e-3)


def _stokes_time(d, rho_p, rho_f, mu, cm):
    return (rho_p + cm * rho_f) * sphere_volume(d) / (3 * math.pi * mu * d)


@pytest.mark.parametrize("d, rho_p", [(1e-4, 2500.0),     # Re_t ~ 0.6
                                      (1e-3, 2500.0),     # Re_t ~ 150
                                      (3e-3, 7800.0)])    # Re_t ~ 2000 (C_D = 0.44 branch)
@pytest.mark.parametrize("forces", ["drag", "drag+added-mass"])
def test_terminal_velocity_is_root_of_drag_balance(d, rho_p, forces):
    rho_f, mu = WATER["fluid_density"], WATER["dynamic_viscosity"]
    tau = _stokes_time(d, rho_p, rho_f, mu, 0.5)
    p = ParticleInFluid(d, rho_p, forces=forces, record_every=10**6, **WATER)
    out = p.run(40 * tau, tau / 20)
    v = out["velocity"][-1, 0]
    assert abs(v[0]) < 1e-15 and abs(v[1]) < 1e-15
    speed = -v[2]
    weight = (rho_p - rho_f) * sphere_volume(d) * G
    beta = float(drag_force_coefficient(speed, d, rho_f, mu))
    assert abs(beta * speed - weight) / weight < 1e-6
    assert speed == pytest.approx(terminal_velocity(d, rho_p, rho_f, mu, G), rel=1e-6)


def _stokes_error(forces, cm, dt_fraction):
    d, rho_p = 0.5e-6, 2500.0      # Re_t ~ 1e-7: Schiller-Naumann's correction ~ 2.4e-6
    rho_f, mu = WATER["fluid_density"], WATER["dynamic_viscosity"]
    tau = _stokes_time(d, rho_p, rho_f, mu, cm)
    vt = (rho_p - rho_f) * G * d**2 / (18 * mu)
    out = ParticleInFluid(d, rho_p, forces=forces, **WATER).run(5 * tau, tau * dt_fraction)
    t = out["t"]
    v = -out["velocity"][:, 0, 2] / vt
    return np.max(np.abs(v - (1 - np.exp(-t / tau)))), vt, d, rho_f, mu


@pytest.mark.parametrize("forces, cm", [("drag", 0.0), ("drag+added-mass", 0.5)])
def test_stokes_relaxation_first_order(forces, cm):
    fractions = [1 / 50, 1 / 100, 1 / 200]
    errors = []
    for f in fractions:
        err, vt, d, rho_f, mu = _stokes_error(forces, cm, f)
        errors.append(err)
        # model error (Schiller-Naumann vs Stokes) ~ 0.15 Re^0.687, well below dt/tau here
        reynolds = rho_f * vt * d / mu
        assert 0.15 * reynolds**0.687 < 5e-3 * f
        assert err < 0.2 * f
    orders = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    assert np.all(np.abs(orders - 1.0) < 0.1), orders


@pytest.mark.parametrize("forces, history", [("drag+added-mass", None),
                                             ("all", "basset"),
                                             ("all", "mei-adrian"),
                                             ("all", "window"),
                                             ("all", "reduced")])
def test_neutrally_buoyant_particle_follows_oscillating_fluid(forces, history):
    u0, omega = np.array([0.0, 0.05, 0.0]), 2 * math.pi * 3.0
    p = ParticleInFluid(2e-3, 1000.0, forces=forces, history_model=history, flow="oscillating",
                        fluid_velocity=u0, angular_frequency=omega, n_particles=3, **WATER)
    out = p.run(1.0, 1e-3)
    assert np.max(np.abs(out["velocity"] - out["fluid_velocity"][:, None, :])) < 1e-12 * 0.05
    assert np.max(np.abs(out["force_drag"])) < 1e-15
    assert np.max(np.abs(out["force_history"])) < 1e-15
    # the fluid-stress force is the one that accelerates it: m_f Du/Dt (step mean)
    m_f = 1000.0 * sphere_volume(2e-3)
    assert np.max(np.abs(out["force_fluid_stress"][:, 0, 1])) == pytest.approx(
        m_f * 0.05 * omega, rel=1e-4)


def test_neutrally_buoyant_particle_lags_without_added_mass():
    """Negative control: drag alone cannot make it follow (the test above is not vacuous)."""
    u0, omega = np.array([0.0, 0.05, 0.0]), 2 * math.pi * 3.0
    p = ParticleInFluid(2e-3, 1000.0, forces="drag", flow="oscillating", fluid_velocity=u0,
                        angular_frequency=omega, **WATER)
    out = p.run(1.0, 1e-3)
    assert np.max(np.abs(out["velocity"][:, 0, 1] - out["fluid_velocity"][:, 1])) > 1e-3


class GustFluid:
    """A fluid face that is not one of the prescribed flows: the spatially uniform gust
    u(t) = U0 (1 - exp(-t / T)) of water, with the face of ``fluid.prescribed.PrescribedFlow``
    that the point-particle scheme samples."""

    density, dynamic_viscosity = WATER["fluid_density"], WATER["dynamic_viscosity"]
    uniform_in_space = True
    vorticity = np.zeros(3)
    u0, rise = np.array([0.02, 0.0, -0.01]), 0.05

    def velocity_at(self, t, positions=None):
        return self.u0 * (1.0 - math.exp(-t / self.rise))

    def acceleration_at(self, t, velocity=None):
        return self.u0 * math.exp(-t / self.rise) / self.rise

    def step_acceleration(self, start_velocity, end_velocity, inverse_dt):
        return (end_velocity - start_velocity) * inverse_dt


@pytest.mark.parametrize("forces, follows", [("drag+added-mass", True), ("drag", False)])
def test_scheme_samples_only_the_fluid_face(forces, follows):
    """The point-particle scheme with a fluid of its own face (a gust that no case key
    names): a neutrally buoyant sphere starting at rest in the resting gust follows it to
    round-off with added mass and fluid stress (every relative force vanishes discretely;
    measured 5.2e-16 of U0's largest component, bound 10 x that); with drag alone it lags
    (measured 0.51 U0, bound 0.05 U0: the negative control)."""
    p = ParticleInFluid(2e-3, WATER["fluid_density"], forces=forces, gravity=(0, 0, -9.81),
                        **WATER)
    fluid = GustFluid()
    stepper = FreeParticleStepper(p, 1e-3, 200, fluid=fluid)
    lag = 0.0
    for _ in range(200):
        stepper.step()
        lag = max(lag, float(np.max(np.abs(stepper.v[0] - fluid.velocity_at(stepper.time)))))
    scale = float(np.max(np.abs(fluid.u0)))
    assert (lag < 5e-15 * scale) if follows else (lag > 0.05 * scale)


@pytest.mark.parametrize("forces, history, options", [
    ("drag+added-mass", None, {}),
    ("all", "mei-adrian", {}),
    ("all", "reduced", {"variant": "shrink"}),
])
def test_recorded_forces_balance_particle_momentum(forces, history, options):
    d, rho_p = 2e-3, 2500.0
    p = ParticleInFluid(d, rho_p, forces=forces, history_model=history, history_options=options,
                        flow="uniform", fluid_velocity=(0.01, 0.0, 0.02), **WATER)
    dt = 2e-4
    out = p.run(0.1, dt)
    m_p = rho_p * sphere_volume(d)
    lhs = m_p * np.diff(out["velocity"], axis=0) / dt
    total = sum(out["force_" + k] for k in ("weight", "drag", "added_mass", "fluid_stress",
                                            "history"))[1:]
    assert np.max(np.abs(lhs - total)) < 1e-10 * m_p * G
    if history is not None:
        assert np.max(np.abs(out["force_history"])) > 1e-3 * m_p * G


def test_record_every_keeps_first_and_last():
    p = ParticleInFluid(1e-3, 2500.0, record_every=7, **WATER)
    out = p.run(0.01, 1e-4)
    assert out["steps"] == 100
    assert out["t"][0] == 0.0 and out["t"][-1] == pytest.approx(0.01)
    assert out["velocity"].shape == (len(out["t"]), 1, 3)


GOOD = dict(diameter=1e-3, particle_density=2500.0, fluid_density=1000.0,
            dynamic_viscosity=1e-3)


@pytest.mark.parametrize("key, value, extra", [
    ("diameter", -1e-3, {}),
    ("diameter", 0.0, {}),
    ("particle_density", 0.0, {}),
    ("particle_density", [2500.0, 2600.0], {"diameter": [1e-3, 2e-3, 3e-3]}),
    ("fluid_density", float("nan"), {}),
    ("dynamic_viscosity", -1e-3, {}),
    ("added_mass_coefficient", -0.5, {}),
    ("forces", "drag+addedmass", {}),
    ("flow", "oscilating", {}),
    ("lift", "saffmann-mei", {}),
    ("angular_frequency", 0.0, {"flow": "oscillating"}),
    ("gravity", (0.0, -9.81), {}),
    ("initial_velocity", [[0.0, 0.0]], {}),
    ("history_model", "basset", {"forces": "drag"}),
    ("history_model", "bassett", {"forces": "all"}),
    ("history_options", {"variant": "shrink"}, {"forces": "drag+added-mass"}),
    ("record_every", 0, {}),
    ("n_particles", 0, {}),
])
def test_bad_input_names_the_key(key, value, extra):
    kwargs = dict(GOOD, **extra)
    kwargs[key] = value
    with pytest.raises(ConfigError) as info:
        ParticleInFluid(**kwargs)
    message = str(info.value)
    assert message.startswith(key + " = "), message
    assert "allowed" in message


def test_bad_run_arguments_and_suggestion():
    p = ParticleInFluid(**GOOD)
    with pytest.raises(ConfigError, match=r"^end_time = -1.0 s: allowed > 0"):
        p.run(-1.0, 1e-3)
    with pytest.raises(ConfigError, match=r"^dt = 0.0 s: allowed > 0"):
        p.run(1.0, 0.0)
    with pytest.raises(ConfigError, match=r"^dt = 2.0 s: allowed <= end_time"):
        p.run(1.0, 2.0)
    with pytest.raises(ConfigError, match="did you mean 'drag\\+added-mass'"):
        ParticleInFluid(**dict(GOOD, forces="drag+addedmass"))


@pytest.mark.parametrize("history", ["mei-adrian", "reduced"])
def test_vectorised_particles_match_single_runs(history):
    """Particles are independent: one run of three equals three runs of one."""
    d = np.array([0.5e-3, 1e-3, 2e-3])
    rho_p = np.array([2500.0, 7800.0, 1200.0])
    kw = dict(forces="all", history_model=history, **WATER)
    many = ParticleInFluid(d, rho_p, **kw).run(0.05, 5e-4)["velocity"]
    for i in range(3):
        one = ParticleInFluid(float(d[i]), float(rho_p[i]), **kw).run(0.05, 5e-4)["velocity"]
        assert np.max(np.abs(many[:, i] - one[:, 0])) <= 1e-12 * np.max(np.abs(one))


def test_default_step_is_finite_re_relaxation_time_and_converges():
    """Default dt = tau_e/100, tau_e = (m_p + m_f/2)/beta(v_t) (issue 30, item 7): 1 mm glass
    in water, Re_t = 146, where the Stokes time is 5.6 tau_e. Settling from rest with forces
    "all" (reduced history) at dt_0, dt_0/2, dt_0/4: measured max |v(dt) - v(dt/2)| / v_t =
    4.7e-4, 2.4e-4 (order 0.97); error of the dt_0 run against dt_0/4 7.1e-4 v_t, of the old
    default (Stokes time/100) 4.4e-3 (6.2 x). Tolerances: order >= 0.9, change below 2e-3 v_t
    (4.2 x the measured), old default at least 3 x worse."""
    d, rho_p = 1e-3, 2500.0
    rho_f, mu = WATER["fluid_density"], WATER["dynamic_viscosity"]
    p = ParticleInFluid(d, rho_p, forces="all", **WATER)
    vt = terminal_velocity(d, rho_p, rho_f, mu, G)
    vol = sphere_volume(d)
    tau_e = (rho_p + 0.5 * rho_f) * vol / float(drag_force_coefficient(vt, d, rho_f, mu))
    assert p.slip_scale()[0] == pytest.approx(vt, rel=1e-12)
    assert p.default_time_step() == pytest.approx(tau_e / 100, rel=1e-12)
    assert p.response_time()[0] / tau_e == pytest.approx(5.60, abs=0.01)
    end = 8 * tau_e                                # t95 = 3.0 tau_e
    base = p.run(end)                              # dt = None: the default step
    assert base["dt"] == pytest.approx(tau_e / 100, rel=1e-12)
    runs = [(base["t"], -base["velocity"][:, 0, 2] / vt)]
    for k in (2, 4):
        out = p.run(end, base["dt"] / k)
        runs.append((out["t"], -out["velocity"][:, 0, 2] / vt))
    changes = [np.max(np.abs(b[1][::2] - a[1])) for a, b in zip(runs[:-1], runs[1:])]
    assert math.log2(changes[0] / changes[1]) >= 0.9, changes
    assert changes[0] < 2e-3
    fine_t, fine_v = runs[-1]
    error = np.max(np.abs(np.interp(runs[0][0], fine_t, fine_v) - runs[0][1]))
    stokes = p.run(end, p.response_time()[0] / 100)
    stokes_error = np.max(np.abs(np.interp(stokes["t"], fine_t, fine_v)
                                 + stokes["velocity"][:, 0, 2] / vt))
    assert stokes_error > 3 * error, (stokes_error, error)


def test_default_step_slip_scale_and_runner():
    """The slip scale is the largest of v_t, the initial slip and an oscillation amplitude;
    the runner's automatic dt of free particles is the driver's default step."""
    from grainflow.cases.particles_in_fluid.config import load_pif_config
    from grainflow.cases.particles_in_fluid.runner import resolve_dt

    d, rho_p = 1e-3, 2500.0
    vt = terminal_velocity(d, rho_p, WATER["fluid_density"], WATER["dynamic_viscosity"], G)
    fast = ParticleInFluid(d, rho_p, forces="drag", flow="uniform",
                           fluid_velocity=(3 * vt, 0.0, 0.0), **WATER)
    assert fast.slip_scale()[0] == pytest.approx(3 * vt)
    assert fast.default_time_step() < ParticleInFluid(d, rho_p, **WATER).default_time_step()
    osc = ParticleInFluid(d, rho_p, flow="oscillating", fluid_velocity=(0.0, 2 * vt, 0.0),
                          angular_frequency=10.0, **WATER)
    assert osc.slip_scale()[0] == pytest.approx(2 * vt)
    still = ParticleInFluid(d, WATER["fluid_density"], gravity=(0.0, 0.0, 0.0), **WATER)
    assert still.slip_scale()[0] == 0.0      # no slip expected: the Stokes time
    assert still.drag_relaxation_time()[0] == pytest.approx(still.response_time()[0])
    with pytest.raises(ConfigError, match="^steps_per_relaxation_time = 0 -: allowed"):
        still.default_time_step(0)
    config = load_pif_config({"kind": "particles-in-fluid", "name": "free",
                              "particle": {"diameter": d, "density": rho_p},
                              "forces": {"set": "all"}, "time": {"end_time": 0.1}})
    p = ParticleInFluid(d, rho_p, forces="all", **WATER)
    assert resolve_dt(config) == pytest.approx(p.default_time_step(), rel=1e-12)
