"""Tangential contact models against rigid-body analytic limits (models.md 4.2).

* Sphere sliding on a floor (MFiX DEM04 set-up): slip ends at t* = 2 v0 / (7 f g), then the
  sphere rolls at v = omega a = 5/7 v0.
* Oblique sphere-wall impact (Kharaz et al. 2001 set-up): in gross sliding
  (tan theta > 7/2 f (1 + e)) the rebound tangential velocity is v_t - f (1 + e) v_n.
* The friction cone |F_t| <= f |F_n| at every step of an impact.

The set-up values are the physical parameters of those cases (not the measured data, which
the validation runs read from the package data, grainflow.data). Each kernel combination compiles once
(a few seconds each); the runs themselves take well under a second.
"""

import functools
import math

import numpy as np
import pytest

from grainflow.validation import VALIDATIONS
from grainflow.validation.oblique_impact import ImpactSetup, rigid_body, simulate_impact
from grainflow.validation.sliding_sphere import (SLIP_THRESHOLD, SlidingSetup, analyse,
                                                 simulate_sliding)

MODELS = ["A", "A-limited", "B", "C", "D"]

SLIDING = SlidingSetup(radius=0.5e-3, density=1e4, speed=0.1, normal_stiffness=1e4,
                       restitution=1.0, gravity=9.81)
FRICTION = 0.4

IMPACT = ImpactSetup(radius=2.5e-3, density=4000.0, speed=3.9, friction=0.092,
                     restitution=0.98, normal_stiffness=1.72e7, tangential_stiffness=1.48e7,
                     sphere_youngs=380e9, sphere_poisson=0.23, wall_youngs=70e9,
                     wall_poisson=0.25)


@functools.lru_cache(maxsize=None)
def _sliding(model):
    """Slide for 3.5 t* (past the [2.75, 3.25] t* averaging window)."""
    return analyse(SLIDING, simulate_sliding(SLIDING, FRICTION, model, end_factor=3.5))


def test_validations_registered():
    assert {"oblique-impact", "sliding-sphere"} <= set(VALIDATIONS.names())


def test_sliding_a_limited_slip_end_and_rolling_speed():
    r = _sliding("A-limited")
    v0, g = SLIDING.speed, SLIDING.gravity
    t_star = 2.0 * v0 / (7.0 * FRICTION * g)
    assert r["t_star_s"] == pytest.approx(t_star, rel=0.01)
    # the threshold reads slip end early by SLIP_THRESHOLD t* and no more
    assert r["t_star_s"] == pytest.approx(t_star * (1 - SLIP_THRESHOLD), rel=2e-4)
    # measured 7.1e-6 and 2.8e-5 off (NUMBA_NUM_THREADS=1 and 2); asserted 5e-5 and 1.5e-4,
    # 7 x and 5.4 x
    assert r["v_over_u0_3tstar"] == pytest.approx(5.0 / 7.0, rel=5e-5)
    assert r["omegaR_over_u0_3tstar"] == pytest.approx(5.0 / 7.0, rel=1.5e-4)
    assert r["max_abs_vy_over_u0"] < 1e-3  # started at its resting overlap: no bounce


@pytest.mark.parametrize("model", MODELS)
def test_sliding_slip_end_time_every_model(model):
    r = _sliding(model)
    assert r["mu_g_t_over_u0"] == pytest.approx(2.0 / 7.0, rel=0.01)


@pytest.mark.parametrize("model", [
    pytest.param("A", marks=pytest.mark.xfail(
        strict=True, reason="model A: the untruncated spring stores the slip and gives it back; "
                            "v oscillates between about 0.43 and 1.0 v0 (period 4 t*)")),
    "A-limited", "B", "C", "D",
])
def test_sliding_rolling_is_held(model):
    r = _sliding(model)
    # max |v/v0 - 5/7| and |omega a/v0 - 5/7| over [1.5, 3.5] t*
    assert r["max_dev_v_over_u0"] <= 0.01 * 5.0 / 7.0
    assert r["max_dev_omegaR_over_u0"] <= 0.01 * 5.0 / 7.0


@pytest.mark.parametrize("model", MODELS)
def test_oblique_gross_sliding_matches_rigid_body(model):
    theta = 60.0
    assert math.tan(math.radians(theta)) > 3.5 * IMPACT.friction * (1 + IMPACT.restitution)
    out = simulate_impact(IMPACT, theta, "linear", model)
    vn = IMPACT.speed * math.cos(math.radians(theta))
    vt = IMPACT.speed * math.sin(math.radians(theta))
    vt_rigid = vt - IMPACT.friction * (1 + IMPACT.restitution) * vn
    # measured at most 2.4e-5 off over the five models (NUMBA_NUM_THREADS=1 and 2); asserted
    # 1.5e-4, 6.4 x; the spin below: 2.2e-3 off, asserted 2 %, 9 x
    assert out["tangential_restitution"] * vt == pytest.approx(vt_rigid, rel=1.5e-4)
    rigid = rigid_body(theta, IMPACT)
    assert out["tangential_restitution"] == pytest.approx(float(rigid["tangential_restitution"]),
                                                          rel=1.5e-4)
    assert out["angular_velocity_rad_s"] == pytest.approx(
        2.5 * IMPACT.friction * (1 + IMPACT.restitution) * vn / IMPACT.radius, rel=0.02)


@pytest.mark.parametrize("model", MODELS)
def test_friction_cone_during_oblique_impact(model):
    # one particle, no gravity: model.force is exactly the wall force; wall normal is +y
    f = IMPACT.friction
    normal = np.array([0.0, 1.0, 0.0])
    ratios = []

    def record(m):
        force = m.force[0]
        fn = abs(force @ normal)
        ft = np.linalg.norm(force - (force @ normal) * normal)
        if fn > 0.0 or ft > 0.0:
            assert ft <= f * fn * (1 + 1e-9) + 1e-300, (ft, fn)
            ratios.append(ft / (f * fn))

    for theta in (20.0, 60.0):
        simulate_impact(IMPACT, theta, "linear", model, on_step=record)
    assert len(ratios) > 50
    assert max(ratios) > 0.999  # the slider was active, so the check was not vacuous
