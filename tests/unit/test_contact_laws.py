"""Pointwise contact laws against their equations, jitted against ``.py_func``."""

import math

import numpy as np
import pytest

from grainflow.physics.contact import NORMAL_LAWS, ROLLING_LAWS, TANGENTIAL_LAWS, normal, tangential
from grainflow.physics.contact.parameters import (damping_factor_from_restitution,
                                                  effective_shear_modulus,
                                                  effective_youngs_modulus,
                                                  linear_collision_time)


def test_damping_factor_limits_and_formula():
    assert damping_factor_from_restitution(1.0) == 0.0
    assert damping_factor_from_restitution(0.0) == 2.0
    e = 0.84
    alpha = damping_factor_from_restitution(e)
    # restitution of the damped linear oscillator: e = exp(-zeta pi / sqrt(1 - zeta^2)), zeta = alpha/2
    zeta = alpha / 2
    assert math.exp(-zeta * math.pi / math.sqrt(1 - zeta**2)) == pytest.approx(e, rel=1e-12)


def test_sscp_collision_time_matches_models_md():
    # models.md 4.1: k = 800 N/m, m* = m/2, e = 0.84 gives a damped t_c of 3.55e-4 s
    m = 1131.0 * math.pi / 6 * 3.256e-3**3
    t_c = linear_collision_time(800.0, m / 2, damping_factor_from_restitution(0.84))
    assert t_c == pytest.approx(3.55e-4, rel=0.005)


def test_effective_moduli():
    e_star = effective_youngs_modulus(70e9, 0.25, 70e9, 0.25)
    assert e_star == pytest.approx(70e9 / (2 * (1 - 0.25**2)))
    g_star = effective_shear_modulus(70e9, 0.25, 70e9, 0.25)
    assert g_star == pytest.approx(1 / (4 * (2 - 0.25) * 1.25 / 70e9))
    assert effective_youngs_modulus(0.0, 0.3, 1e9, 0.3) == 0.0


@pytest.mark.parametrize("name", NORMAL_LAWS.names())
def test_normal_laws_jit_equals_python(name):
    law = NORMAL_LAWS.get(name)
    args = (1e-5, 0.3, 1e-5, 5e-4, 1e4, 0.4, 1e9, 0.7)
    assert law(*args) == pytest.approx(law.py_func(*args), rel=1e-14)


def test_linear_normal_force_equation():
    fn, k = normal.linear_spring_dashpot(2e-5, 0.1, 1e-4, 1e-3, 1e4, 0.5, 0.0, 0.8)
    assert k == 1e4
    assert fn == pytest.approx(1e4 * 2e-5 + 0.5 * math.sqrt(1e-4 * 1e4) * 0.1)


def test_hertz_elastic_force_equation():
    fn, k = normal.hertz(1e-6, 0.0, 1e-4, 1e-3, 0.0, 0.0, 1e9, 1.0)
    assert fn == pytest.approx(4.0 / 3.0 * 1e9 * math.sqrt(1e-3) * 1e-6**1.5)
    assert k == pytest.approx(2e9 * math.sqrt(1e-3 * 1e-6))


def _tangential_args(s=(0.0, 0.0, 0.0), vt=(0.2, 0.0, 0.0), fn=1.0, dt=1e-5):
    # normal along y; tangential velocity along x
    return (*s, *vt, 0.0, 1.0, 0.0, fn, 0.5, 1e-5, 1e-4, 1e-3, 1e4, 1e4, 0.3, 0.3, 0.4, 1e9,
            0.8, 0.0, dt)


@pytest.mark.parametrize("name", TANGENTIAL_LAWS.names())
def test_tangential_jit_equals_python(name):
    law = TANGENTIAL_LAWS.get(name)
    args = _tangential_args(s=(1e-6, 2e-7, -3e-7))
    assert np.allclose(law(*args), law.py_func(*args), rtol=1e-14, atol=0)


@pytest.mark.parametrize("name", TANGENTIAL_LAWS.names())
@pytest.mark.parametrize("speed", [1e-4, 1e-2, 1.0, 100.0])
def test_friction_cone_every_model(name, speed):
    law = TANGENTIAL_LAWS.get(name)
    state = (0.0, 0.0, 0.0)
    fn = 2.0
    for step in range(200):  # enduring sliding contact
        out = law(*_tangential_args(s=state, vt=(speed, 0.0, 0.3 * speed), fn=fn))
        ft = math.sqrt(out[0] ** 2 + out[1] ** 2 + out[2] ** 2)
        assert ft <= 0.4 * fn * (1 + 1e-12)
        state = out[3:]


def test_model_a_spring_grows_but_a_limited_is_truncated():
    a, lim = TANGENTIAL_LAWS.get("A"), TANGENTIAL_LAWS.get("A-limited")
    sa = sl = (0.0, 0.0, 0.0)
    for _ in range(1000):
        sa = a(*_tangential_args(s=sa, vt=(1.0, 0, 0)))[3:]
        sl = lim(*_tangential_args(s=sl, vt=(1.0, 0, 0)))[3:]
    assert sa[0] == pytest.approx(1000 * 1e-5)          # delta_t = integral of v_t
    assert 1e4 * abs(sl[0]) <= 0.4 * 1.0 * (1 + 1e-12)  # k_t |delta_t| <= f |F_n|


def test_spring_rotates_onto_tangent_plane_keeping_length():
    law = TANGENTIAL_LAWS.get("A")
    s = (1e-6, 1e-7, 0.0)  # has a component along the normal (y)
    out = law(*_tangential_args(s=s, vt=(0.0, 0.0, 0.0)))
    assert out[4] == pytest.approx(0.0, abs=1e-20)
    assert math.hypot(out[3], out[5]) == pytest.approx(math.hypot(*s[:2]), rel=1e-12)


def test_model_c_is_viscous_below_the_cap():
    fx, fy, fz, *_ = tangential.model_c(*_tangential_args(vt=(1e-4, 0, 0)))
    omega2 = 1e4 / 1e-4 * (1 - 0.25 * 0.3**2)
    t_c = math.pi / math.sqrt(omega2)
    coefficient = 1e4 * t_c + 0.3 * math.sqrt(1e-4 * 1e4)
    assert fx == pytest.approx(-coefficient * 1e-4)
    assert fy == fz == 0.0


def test_model_d_impulse_ratio():
    # sticking impact: ratio = (2/7)(1 + beta0)/(1 + e) |vt0|/|vn0| (beta0 = 0, e = 0.8)
    out = tangential.model_d(*_tangential_args(vt=(0.01, 0, 0)))
    ratio = 2 / 7 / 1.8 * 0.01 / 0.5
    assert out[3] == pytest.approx(ratio) and out[4] == 1.0
    assert out[0] == pytest.approx(-ratio * 1.0)
    # the ratio stays fixed for the rest of the contact
    later = tangential.model_d(*_tangential_args(s=out[3:], vt=(0.02, 0, 0.02)))
    assert later[3] == out[3]
    assert later[0] == pytest.approx(later[2]) == pytest.approx(-ratio / math.sqrt(2))
    # fast sliding: ratio capped at f
    out = tangential.model_d(*_tangential_args(vt=(10.0, 0, 0)))
    assert out[3] == pytest.approx(0.4)
    # slip nearly stopped: the force only stops it, (2/7) m* v_t / dt
    tiny = tangential.model_d(*_tangential_args(s=(0.4, 1.0, 0.0), vt=(1e-6, 0, 0)))
    assert tiny[0] == pytest.approx(-2 / 7 * 1e-4 * 1e-6 / 1e-5)


@pytest.mark.parametrize("name", ROLLING_LAWS.names())
def test_rolling_laws_oppose_rotation(name):
    law = ROLLING_LAWS.get(name)
    m = law(1.0, -2.0, 0.5, 3.0, 1e-3, 0.1)
    assert np.allclose(m, law.py_func(1.0, -2.0, 0.5, 3.0, 1e-3, 0.1))
    assert np.dot(m, (1.0, -2.0, 0.5)) <= 0.0
    if name == "constant_torque":
        assert np.linalg.norm(m) == pytest.approx(0.1 * 1e-3 * 3.0)


def _mindlin(state, vt, vn, overlap, fn=1.0, g_star=1e9, r_eff=1e-3, friction=0.3,
             tangential_damping=0.0, dt=1e-6):
    return tangential.mindlin_incremental(*state, *vt, 0.0, 1.0, 0.0, fn, vn, overlap, 1e-4,
                                          r_eff, 0.0, 0.0, 0.0, tangential_damping, friction,
                                          g_star, 1.0, 0.0, dt)


def test_mindlin_incremental_increment_and_history():
    kt = 8.0 * 1e9 * math.sqrt(1e-3 * 1e-6)  # 8 G* sqrt(R* delta) = 252.98 N/m
    out = _mindlin((0.0, 0.0, 0.0), (0.2, 0.0, 0.0), 0.0, 1e-6)
    assert out[0] == pytest.approx(-kt * 0.2 * 1e-6, rel=1e-14)
    assert out[3:] == out[:3]  # no dashpot: the force is the elastic state
    # loading (v_n > 0) at a larger overlap and no tangential motion: the force is kept
    # (model B's total form would raise it with k_t)
    state = (-3e-5, 0.0, 1e-5)
    loaded = _mindlin(state, (0.0, 0.0, 0.0), 0.5, 4e-6)
    assert loaded[3:] == state
    # unloading: scaled with the contact radius, sqrt(delta / (delta - v_n dt))
    unloaded = _mindlin(state, (0.0, 0.0, 0.0), -0.5, 4e-6)
    assert unloaded[3] == pytest.approx(state[0] * math.sqrt(4e-6 / (4e-6 + 0.5e-6)),
                                        rel=1e-14)
    # an increment adds to the stored force with the current stiffness
    out = _mindlin(state, (0.0, 0.0, -0.1), 0.0, 4e-6)
    assert out[5] == pytest.approx(1e-5 + 8e9 * math.sqrt(4e-9) * 0.1e-6, rel=1e-14)


def test_mindlin_incremental_slides_at_the_coulomb_bound():
    state = (0.0, 0.0, 0.0)
    for _ in range(2000):
        state = _mindlin(state[3:] if len(state) == 6 else state, (1.0, 0.0, 0.0), 0.0,
                         1e-6, fn=2.0)
    assert state[0] == pytest.approx(-0.3 * 2.0, rel=1e-14)  # -f F_n against the slip
    assert state[3] == state[0]  # the stored force is truncated too (no stored slip)


def test_hertz_with_constant_stiffness_models_needs_a_tangential_stiffness():
    from grainflow.dem.interactions import Material, PairParameters, pair_table
    from grainflow.dem.model import DEMModel
    from grainflow.dem.particles import Particles

    p = Particles.from_spheres([[0.0, 0.0, 0.0]], 1e-3, 2500.0)
    table = pair_table([Material("m", 2500.0, 70e9, 0.25)],
                       lambda i, j: PairParameters(1e4, 0.0, 0.5, 0.3))
    with pytest.raises(ValueError) as err:
        DEMModel(p, table, [], (-0.01,) * 3, (0.01,) * 3, [False] * 3, (0, 0, 0), 1e-7,
                 normal_model="hertz", tangential_model="A-limited")
    assert str(err.value) == (
        "contact.tangential_stiffness = 0 N/m: must be > 0 for contact.tangential_model = "
        "'A-limited' with contact.normal_model = 'hertz' (or use 'B' or "
        "'mindlin-incremental', k_t = 8 G* sqrt(R* delta), or 'D')")
    for name in ("B", "D", "mindlin-incremental"):  # no constant k_t: allowed
        DEMModel(p, table, [], (-0.01,) * 3, (0.01,) * 3, [False] * 3, (0, 0, 0), 1e-7,
                 normal_model="hertz", tangential_model=name)
