"""Dense drag laws (physics/dense_drag.py): limits, published equations, registry."""

import math

import numpy as np
import pytest

from grainflow.physics import dense_drag as dd
from grainflow.physics.drag import drag_force_coefficient

RHO, MU, D = 1.205, 1.8e-5, 3.256e-3  # air and the SSCP-I nylon beads
LAWS = dd.DENSE_DRAG_LAWS.names()


def volume(d):
    return math.pi * d ** 3 / 6.0


def single_sphere_force(slip, d, cd):
    """(pi/8) rho d^2 C_D |U| U (magnitude)."""
    return math.pi / 8.0 * RHO * d * d * cd * slip * slip


def dallavalle_cd(re):
    return (0.63 + 4.8 / math.sqrt(re)) ** 2


def schiller_naumann_cd(re):
    return 24.0 / re * (1.0 + 0.15 * re ** 0.687) if re <= 1000.0 else 0.44


@pytest.mark.parametrize("re", [0.1, 1.0, 20.0, 300.0, 5000.0])
def test_wen_yu_becomes_schiller_naumann_single_sphere_as_eps_to_one(re):
    slip = re * MU / (RHO * D)
    expected = single_sphere_force(slip, D, schiller_naumann_cd(re))
    # independent check through the single-particle module: F = beta_single |U|
    assert drag_force_coefficient(slip, D, RHO, MU) * slip == pytest.approx(expected, rel=1e-12)
    for name in ("wen-yu", "gidaspow"):
        beta_p = dd.dense_drag_law(name).pointwise(1.0, slip, D, RHO, MU)
        assert beta_p * volume(D) * slip == pytest.approx(expected, rel=1e-9), name
    # the Huilin-Gidaspow blend keeps a weight 1 - psi(1) = 0.006 of Ergun at eps = 1
    # (psi = arctan(262.5 * 0.2) / pi + 1/2): not exactly Wen-Yu, by the published formula
    psi = math.atan(262.5 * 0.2) / math.pi + 0.5
    ergun = 1.75 * RHO * slip / D * volume(D) * slip
    blend = dd.dense_drag_law("gidaspow-blend").pointwise(1.0, slip, D, RHO, MU)
    assert blend * volume(D) * slip == pytest.approx((1 - psi) * ergun + psi * expected,
                                                      rel=1e-9)
    assert blend * volume(D) * slip == pytest.approx(expected, rel=0.03)


@pytest.mark.parametrize("re", [0.5, 10.0, 200.0, 2000.0])
def test_di_felice_and_syamlal_obrien_become_dallavalle_single_sphere(re):
    slip = re * MU / (RHO * D)
    expected = single_sphere_force(slip, D, dallavalle_cd(re))
    for name in ("di-felice", "syamlal-obrien"):
        beta_p = dd.dense_drag_law(name).pointwise(1.0, slip, D, RHO, MU)
        assert beta_p * volume(D) * slip == pytest.approx(expected, rel=1e-9), name


@pytest.mark.parametrize("name", ["wen-yu", "gidaspow-blend", "di-felice", "beetstra",
                                  "syamlal-obrien"])
def test_dilute_creeping_flow_reaches_stokes_drag(name):
    slip = 1e-9  # Re ~ 2e-7
    force = dd.dense_drag_law(name).pointwise(1.0, slip, D, RHO, MU) * volume(D) * slip
    stokes = 3.0 * math.pi * MU * D * slip
    # Dallavalle's C_D tends to 23.04/Re (4 % under Stokes); the others to 24/Re
    tolerance = 0.05 if name in ("di-felice", "syamlal-obrien") else 1e-3
    assert force == pytest.approx(stokes, rel=tolerance)


@pytest.mark.parametrize("eps", [0.38, 0.45, 0.6])
@pytest.mark.parametrize("superficial", [0.05, 0.5, 2.0])
def test_ergun_coefficient_reproduces_ergun_pressure_drop(eps, superficial):
    """Fixed bed, model A: 0 = -eps dp/dx + beta U, U = U_s / eps interstitial slip."""
    slip = superficial / eps
    beta = dd.exchange_coefficient("ergun", eps, slip, D, RHO, MU)
    dpdx = beta * slip / eps
    ergun = (150.0 * MU * (1 - eps) ** 2 * superficial / (eps ** 3 * D ** 2)
             + 1.75 * RHO * (1 - eps) * superficial ** 2 / (eps ** 3 * D))
    assert dpdx == pytest.approx(ergun, rel=1e-12)
    # model B: the same pressure drop from 0 = -dp/dx + n F_B with F_B = beta_p V_p U / eps
    force = dd.particle_drag_force("ergun", eps, [[slip, 0.0, 0.0]], D, RHO, MU, "B")[0, 0]
    assert force * (1 - eps) / volume(D) == pytest.approx(ergun, rel=1e-12)


def test_gidaspow_blend_is_continuous_at_0_8_and_plain_gidaspow_jumps():
    slip = 1.0
    below, above = 0.8 - 1e-9, 0.8 + 1e-9
    blend = dd.gidaspow_blend_exchange_coefficient(np.array([below, above]), slip, D, RHO, MU)
    plain = dd.gidaspow_exchange_coefficient(np.array([below, above]), slip, D, RHO, MU)
    assert abs(blend[1] - blend[0]) < 1e-5 * blend[0]
    assert abs(plain[1] - plain[0]) > 0.2 * plain[0]  # Ergun is ~2x Wen-Yu at 0.8
    # at 0.8 the blend is the average of the two laws (psi = 1/2)
    ergun = dd.ergun_exchange_coefficient(0.8, slip, D, RHO, MU)
    wen_yu = dd.wen_yu_exchange_coefficient(0.8, slip, D, RHO, MU)
    mid = dd.gidaspow_blend_exchange_coefficient(0.8, slip, D, RHO, MU)
    assert mid == pytest.approx(0.5 * (ergun + wen_yu), rel=1e-12)
    # far from 0.8 it is the respective law (psi -> 0 / 1 like 1/(pi 262.5 |eps - 0.8|))
    assert dd.gidaspow_blend_exchange_coefficient(0.4, slip, D, RHO, MU) == pytest.approx(
        dd.ergun_exchange_coefficient(0.4, slip, D, RHO, MU), rel=1e-2)
    assert dd.gidaspow_blend_exchange_coefficient(0.99, slip, D, RHO, MU) == pytest.approx(
        dd.wen_yu_exchange_coefficient(0.99, slip, D, RHO, MU), rel=2e-2)
    # and it is smooth: no step larger than the local slope allows on a fine sweep
    eps = np.linspace(0.7, 0.9, 20001)
    beta = dd.gidaspow_blend_exchange_coefficient(eps, slip, D, RHO, MU)
    assert np.max(np.abs(np.diff(beta))) < 1e-3 * beta.max()


def test_beetstra_stokes_limit_against_carman_kozeny_and_dilute_stokes():
    """BVK (2007) in creeping flow: dilute F -> 1; dense F ~ Carman-Kozeny 10 phi/(1-phi)^2
    in the F = F_d/(3 pi mu d U_s) normalisation (180/18 = 10): the BVK Stokes term adds
    eps^2 (1 + 1.5 phi^1/2), 6 % at phi = 0.4, under 3 % from phi = 0.5."""
    assert dd.beetstra_correction(1.0, 1e-12) == pytest.approx(1.0, abs=1e-6)
    for phi, tolerance in ((0.4, 0.07), (0.5, 0.03), (0.6, 0.03)):
        carman = 10.0 * phi / (1.0 - phi) ** 2
        assert dd.beetstra_correction(1.0 - phi, 1e-8) == pytest.approx(carman, rel=tolerance)


def test_beetstra_against_the_published_equation():
    """Beetstra et al. (2007) eq. for F(phi, Re), written out here from the paper."""
    for phi, re in ((0.1, 10.0), (0.3, 100.0), (0.5, 500.0)):
        eps = 1.0 - phi
        f = (10 * phi / eps ** 2 + eps ** 2 * (1 + 1.5 * phi ** 0.5)
             + 0.413 * re / (24 * eps ** 2) * (1 / eps + 3 * eps * phi + 8.4 * re ** -0.343)
             / (1 + 10 ** (3 * phi) * re ** (-(1 + 4 * phi) / 2)))
        slip = re * MU / (eps * RHO * D)
        beta = dd.exchange_coefficient("bvk", eps, slip, D, RHO, MU)
        # drag on one particle F_d = 3 pi mu d U_s F, U_s = eps |U|
        force = beta / phi * volume(D) * slip
        assert force == pytest.approx(3 * math.pi * MU * D * eps * slip * f, rel=1e-12)


def test_syamlal_obrien_terminal_velocity_ratio_and_dense_value():
    """V_r solves the Richardson-Zaki-type relation of Garside & Al-Dibouni used by S-O'B;
    at eps = 0.6 and Re_s = 10, V_r from the quadratic formula of the MFiX theory guide."""
    eps, re = 0.6, 10.0
    a, b = eps ** 4.14, 0.8 * eps ** 1.28
    vr = 0.5 * (a - 0.06 * re + math.sqrt((0.06 * re) ** 2 + 0.12 * re * (2 * b - a) + a * a))
    assert 0.0 < vr < 1.0
    slip = re * MU / (RHO * D)
    expected = 0.75 * (1 - eps) * eps * RHO * slip / (vr ** 2 * D) * (
        0.63 + 4.8 * math.sqrt(vr / re)) ** 2
    assert dd.syamlal_obrien_exchange_coefficient(eps, slip, D, RHO, MU) == pytest.approx(
        expected, rel=1e-12)


@pytest.mark.parametrize("name", LAWS)
def test_every_law_positive_zero_without_solids_and_increasing_with_solids(name):
    law = dd.dense_drag_law(name)
    eps = np.linspace(0.4, 1.0, 61)
    beta = law.exchange_coefficient(eps, 0.5, D, RHO, MU)
    assert np.all(beta[:-1] > 0.0) and beta[-1] == 0.0
    # more solids -> more drag per unit volume of mixture
    assert np.all(np.diff(beta) < 0.0)
    # beta_p is finite at zero slip (the kernels divide by nothing)
    assert np.all(np.isfinite(law.particle_coefficient(eps, 0.0, D, RHO, MU)))


@pytest.mark.parametrize("name", LAWS)
def test_jitted_pointwise_equals_python_and_vectorised_forms(name):
    law = dd.dense_drag_law(name)
    rng = np.random.default_rng(3)
    eps = rng.uniform(0.36, 1.0, 20)
    slip = rng.uniform(0.0, 5.0, 20)
    vec = law.particle_coefficient(eps, slip, D, RHO, MU)
    jit = np.array([law.pointwise(e, s, D, RHO, MU) for e, s in zip(eps, slip)])
    py = np.array([law.pointwise.py_func(e, s, D, RHO, MU) for e, s in zip(eps, slip)])
    np.testing.assert_allclose(vec, jit, rtol=1e-14)
    np.testing.assert_allclose(jit, py, rtol=1e-12)
    np.testing.assert_allclose(law.exchange_coefficient(eps, slip, D, RHO, MU),
                               (1 - eps) * vec, rtol=1e-14)
    assert isinstance(law.exchange_coefficient(0.5, 1.0, D, RHO, MU), float)


def test_registry_names_aliases_and_suggestion():
    assert set(LAWS) == {"gidaspow-blend", "gidaspow", "wen-yu", "ergun", "di-felice",
                         "beetstra", "syamlal-obrien"}
    assert dd.dense_drag_law("bvk") is dd.dense_drag_law("beetstra")
    with pytest.raises(KeyError, match="did you mean 'wen-yu'"):
        dd.dense_drag_law("wen_yu")


def test_particle_drag_force_direction_and_models():
    slip = np.array([[0.0, 1.0, 0.0], [3.0, 0.0, -4.0]])
    eps = np.array([0.5, 0.9])
    fa = dd.particle_drag_force("gidaspow-blend", eps, slip, D, RHO, MU, "A")
    fb = dd.particle_drag_force("gidaspow-blend", eps, slip, D, RHO, MU, "B")
    # drag is along the slip, and model B = model A / eps_f
    np.testing.assert_allclose(np.cross(fa, slip), 0.0, atol=1e-18)
    assert np.all(np.einsum("ij,ij->i", fa, slip) > 0)
    np.testing.assert_allclose(fb, fa / eps[:, None], rtol=1e-14)
    with pytest.raises(ValueError, match="momentum_model"):
        dd.particle_drag_force("ergun", eps, slip, D, RHO, MU, "C")
