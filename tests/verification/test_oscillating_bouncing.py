"""Analytic checks behind the oscillating-sphere and bouncing-sphere validations.

* Harmonic Basset force. For a slip U(t) = U0 sin(w t) the Basset integral
  F = K_B int_-inf^t U'(tau) / sqrt(t - tau) dtau, K_B = 1.5 d^2 sqrt(pi rho_f mu_f), is
  K_B U0 w Im[e^{iwt} int_0^inf e^{-iws} s^-1/2 ds] = K_B sqrt(pi w) U0 sin(w t + pi/4):
  amplitude K_B sqrt(pi w) U0, phase lead pi/4. The "basset" model fed the prescribed slip
  increments (split/commit, as cases.particles_in_fluid.tables.oscillating_forces does) from
  rest at t = 0 (U(0) = 0, so the start transient decays like (w t)^-3/2) is fitted over its
  10th period: amplitude within 1 %, phase within 0.01 rad. The model is linear in U, so this is the Stokes /
  low-St limit at any Re. The same check on cases.particles_in_fluid.tables.oscillating_forces.
* Bouncing sphere without fluid (rho_f = 1e-6 kg/m^3, all fluid forces off, gravity on):
  rebound velocity / impact velocity = dry restitution within 1 %.
"""

import math

import numpy as np

from grainflow.physics.history import basset_constant, make_history_model
from grainflow.validation.bouncing_sphere import DRY_RESTITUTION, simulate_bounce
from grainflow.cases.particles_in_fluid.tables import oscillating_forces as cycle_forces

PERIODS = 10
STEPS = 200


def _fit(t, f, w):
    """Amplitude and phase phi of f ~ A sin(w t + phi) by least squares."""
    basis = np.column_stack([np.sin(w * t), np.cos(w * t)])
    (a, b), *_ = np.linalg.lstsq(basis, f, rcond=None)
    return math.hypot(a, b), math.atan2(b, a)


def test_basset_harmonic_amplitude_and_phase():
    d, rho, mu, u0, w = 0.01, 1000.0, 1e-3, 0.02, 3.0
    dt = 2 * math.pi / w / STEPS
    n = STEPS * PERIODS
    t = dt * np.arange(n + 1)
    slip = u0 * np.sin(w * t)
    model = make_history_model("basset", capacity=n + 2)
    state = model.init_state(1, dt)
    force = np.zeros(n + 1)
    du = np.zeros((1, 3))
    for k in range(1, n + 1):
        explicit, implicit = model.split(state, d, rho, mu, dt)
        du[0, 0] = slip[k] - slip[k - 1]
        force[k] = explicit[0, 0] + implicit[0] * du[0, 0]
        model.commit(state, du, np.array([abs(slip[k])]), d, rho, mu, dt)
    last = slice(n - STEPS, n + 1)
    amp, phase = _fit(t[last], force[last], w)
    expected = basset_constant(d, rho, mu) * math.sqrt(math.pi * w) * u0
    assert abs(amp / expected - 1) < 0.01, (amp, expected)
    assert abs(phase - math.pi / 4) < 0.01, phase


def test_oscillating_cycle_forces_basset_and_added_mass():
    run = {"diameter": 0.0635, "omega": 5.0, "amplitude": 0.0254, "nu": 8.9e-4,
           "density_ratio": 1.07}
    res = cycle_forces(run, STEPS, PERIODS, fluid_density=1000.0, models=("basset",))
    w, a0 = run["omega"], run["amplitude"]
    last = slice(len(res["t"]) - STEPS - 1, len(res["t"]))
    t = res["t"][last]
    # slip U = -v = A0 w sin(w t)
    amp, phase = _fit(t, res["history"]["basset"][last], w)
    expected = basset_constant(run["diameter"], 1000.0, run["nu"] * 1000.0) \
        * math.sqrt(math.pi * w) * a0 * w
    assert abs(amp / expected - 1) < 0.01
    assert abs(phase - math.pi / 4) < 0.01
    # added mass -c_m m_f a = 0.5 m_f A0 w^2 cos(w t)
    m_f = 1000.0 * math.pi * run["diameter"] ** 3 / 6
    amp, phase = _fit(t, res["added_mass"][last], w)
    assert abs(amp / (0.5 * m_f * a0 * w * w) - 1) < 1e-9
    assert abs(phase - math.pi / 2) < 1e-9


def test_bounce_without_fluid_gives_dry_restitution():
    u_i = 0.8
    res = simulate_bounce(0.005, 7800.0, 1e-6, 1e-9, u_i, drag=False, added_mass=False,
                          history=None)
    assert res["left_wall"]
    assert abs(res["rebound_velocity"] / u_i / DRY_RESTITUTION - 1) < 0.01
