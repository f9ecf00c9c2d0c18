"""Restitution laws (grainflow.physics.restitution): constant and Thornton (1997)."""

import math

import pytest

from grainflow.physics import restitution as rs

E_STAR = 1.0e9      # Pa
YIELD = 1.0e7       # Pa
RADIUS = 1.0e-3     # m
DENSITY = 2500.0    # kg/m^3
MASS = 4.0 / 3.0 * math.pi * RADIUS**3 * DENSITY


def thornton_energy_balance(v_impact):
    """e from Thornton's contact law by quasi-static work, independent of the closed form.

    Elastic Hertz loading to alpha_y, then F = F_y + pi p_y R (alpha - alpha_y) until the
    work equals the impact energy; elastic unloading with the enlarged radius
    R_p = 4 E* a_p^3 / (3 F_p) returns W = (2/5) F_p a_p^2 / R_p = (3/10) F_p^2 / (E* a_p).
    Sphere on a rigid wall: R* = R, m* = m.
    """
    a_y = math.pi * RADIUS * YIELD / (2.0 * E_STAR)
    alpha_y = a_y**2 / RADIUS
    f_y = 4.0 / 3.0 * E_STAR * math.sqrt(RADIUS) * alpha_y**1.5
    w_y = 8.0 / 15.0 * E_STAR * math.sqrt(RADIUS) * alpha_y**2.5
    w = 0.5 * MASS * v_impact**2
    if w <= w_y:
        return 1.0, math.sqrt(2.0 * w_y / MASS)
    k = math.pi * YIELD * RADIUS
    extra = (-f_y + math.sqrt(f_y**2 + 2.0 * k * (w - w_y))) / k
    f_p = f_y + k * extra
    a_p = math.sqrt(RADIUS * (alpha_y + extra))
    w_unload = 0.3 * f_p**2 / (E_STAR * a_p)
    return math.sqrt(w_unload / w), math.sqrt(2.0 * w_y / MASS)


def test_constant_law_returns_its_coefficient_at_every_speed():
    for v in (0.0, 1e-3, 10.0):
        assert rs.constant_restitution(v, 0.37) == 0.37


def test_yield_velocity_is_the_speed_that_just_reaches_yield_and_matches_thornton_form():
    v_y = rs.thornton_yield_velocity(E_STAR, YIELD, RADIUS, MASS)
    _, v_y_work = thornton_energy_balance(1.0)
    assert v_y == pytest.approx(v_y_work, rel=1e-12)
    # Thornton's printed form 1.56 sqrt(p_y^5 / (E*^4 rho)) (rounded coefficient)
    assert v_y == pytest.approx(1.56 * math.sqrt(YIELD**5 / (E_STAR**4 * DENSITY)), rel=1e-3)


@pytest.mark.parametrize("fraction", [0.0, 0.1, 0.5, 0.999, 1.0])
def test_elastic_below_the_yield_velocity(fraction):
    v_y = rs.thornton_yield_velocity(E_STAR, YIELD, RADIUS, MASS)
    assert rs.thornton_restitution(fraction * v_y, v_y) == 1.0
    assert rs.thornton_restitution_coefficient(fraction * v_y, E_STAR, YIELD, RADIUS,
                                               MASS) == 1.0


@pytest.mark.parametrize("ratio", [1.0001, 1.5, 3.0, 10.0, 100.0, 1000.0])
def test_matches_the_energy_balance_of_the_elastic_plastic_contact_above_yield(ratio):
    v_y = rs.thornton_yield_velocity(E_STAR, YIELD, RADIUS, MASS)
    expected, _ = thornton_energy_balance(ratio * v_y)
    got = rs.thornton_restitution_coefficient(ratio * v_y, E_STAR, YIELD, RADIUS, MASS)
    assert got == pytest.approx(expected, rel=1e-9)
    assert got < 1.0


def test_continuous_at_yield_decreasing_and_quarter_power_decay():
    v_y = 0.01
    assert rs.thornton_restitution(v_y * (1 + 1e-9), v_y) == pytest.approx(1.0, abs=1e-8)
    values = [rs.thornton_restitution(v_y * r, v_y) for r in (1.01, 2, 5, 20, 100, 1e3, 1e4)]
    assert all(a > b for a, b in zip(values, values[1:]))
    # V_i >> V_y: e -> (6 sqrt(3)/5)^(1/2) (x / (2 sqrt(6/5)))^(1/4), x = V_y/V_i
    x = 1e-6
    limit = math.sqrt(1.2 * math.sqrt(3.0)) * (x / (2.0 * math.sqrt(1.2)))**0.25
    assert rs.thornton_restitution(v_y / x, v_y) == pytest.approx(limit, rel=1e-6)


def test_pair_of_identical_spheres_yields_at_half_the_speed_of_one_on_a_like_wall():
    # same E* (a wall of the same material); R* and m* halve, V_y^2 ~ R*^3/m* drops by 4
    e_star = 2e9 / (2.0 * (1.0 - 0.09))
    v_wall = rs.thornton_yield_velocity(e_star, YIELD, RADIUS, MASS)
    v_pair = rs.thornton_yield_velocity(e_star, YIELD, RADIUS / 2, MASS / 2)
    assert v_pair == pytest.approx(0.5 * v_wall, rel=1e-12)
    # the convenience form uses those effective properties (pair) and a rigid wall (wall=True)
    assert rs.sphere_restitution(3.0 * v_pair, 2e9, 0.3, YIELD, DENSITY, RADIUS) == \
        pytest.approx(rs.thornton_restitution(3.0 * v_pair, v_pair), rel=1e-14)
    v_rigid = rs.thornton_yield_velocity(2.0 * e_star, YIELD, RADIUS, MASS)
    assert rs.sphere_restitution(3.0 * v_rigid, 2e9, 0.3, YIELD, DENSITY, RADIUS, wall=True) == \
        pytest.approx(rs.thornton_restitution(3.0 * v_rigid, v_rigid), rel=1e-14)


def test_jitted_laws_agree_with_their_python_source():
    v_y = rs.thornton_yield_velocity(E_STAR, YIELD, RADIUS, MASS)
    assert v_y == pytest.approx(rs.thornton_yield_velocity.py_func(E_STAR, YIELD, RADIUS, MASS),
                                rel=1e-14)
    for v in (0.5 * v_y, 3.0 * v_y, 50.0 * v_y):
        assert rs.thornton_restitution(v, v_y) == pytest.approx(
            rs.thornton_restitution.py_func(v, v_y), rel=1e-14)
