"""Pointwise drag, added-mass, fluid-stress and lift laws against their equations."""

import math

import pytest

from grainflow.physics import added_mass, drag, lift
from grainflow.physics.drag import DRAG_LAWS

D, RHO, MU = 1e-3, 1000.0, 1e-3


@pytest.mark.parametrize("name", DRAG_LAWS.names())
def test_every_drag_law_reaches_the_stokes_limit(name):
    law = DRAG_LAWS.get(name)
    for re in (1e-8, 1e-10):
        assert law.drag_coefficient(re) * re / 24.0 == pytest.approx(1.0, abs=1e-5)
        assert law.correction(re) == pytest.approx(1.0, abs=1e-5)
    # beta is finite at zero slip and equals Stokes' 3 pi mu d
    assert law.force_coefficient(0.0, D, RHO, MU) == pytest.approx(3 * math.pi * MU * D,
                                                                   rel=1e-14)
    assert math.isfinite(law.drag_coefficient(0.0)) and law.drag_coefficient(0.0) > 1e20


def test_schiller_naumann_formula_both_sides_of_re_1000():
    for re in (0.1, 1.0, 10.0, 500.0, 1000.0):
        assert drag.schiller_naumann_drag_coefficient(re) == pytest.approx(
            24 / re * (1 + 0.15 * re**0.687), rel=1e-14)
    for re in (1000.0001, 2000.0, 1e5):
        assert drag.schiller_naumann_drag_coefficient(re) == 0.44
    # the published law jumps at Re = 1000: 0.43829 below, 0.44 above (+0.00171, 0.39 %)
    below = drag.schiller_naumann_drag_coefficient(1000.0)
    above = drag.schiller_naumann_drag_coefficient(1000.0 * (1 + 1e-12))
    assert below == pytest.approx(0.438288, abs=1e-6)
    assert above - below == pytest.approx(0.001712, abs=1e-6)


def test_drag_force_coefficient_equals_quadratic_form():
    # beta U = (pi/8) rho d^2 C_D |U| U, on both branches
    for speed in (1e-3, 0.3, 5.0):
        re = drag.particle_reynolds_number(speed, D, RHO, MU)
        cd = drag.schiller_naumann_drag_coefficient(re)
        assert drag.drag_force_coefficient(speed, D, RHO, MU) == pytest.approx(
            math.pi / 8 * RHO * D * D * cd * speed, rel=1e-12)
    assert drag.stokes_drag_force_coefficient(2.0, D, RHO, MU) == 3 * math.pi * MU * D


@pytest.mark.parametrize("fn, args", [
    (drag.schiller_naumann_drag_coefficient, (37.0,)),
    (drag.schiller_naumann_drag_coefficient, (3000.0,)),
    (drag.schiller_naumann_correction, (37.0,)),
    (drag.stokes_drag_coefficient, (0.2,)),
    (drag.drag_force_coefficient, (0.1, D, RHO, MU)),
    (drag.stokes_drag_force_coefficient, (0.1, D, RHO, MU)),
    (added_mass.effective_mass, (1e-6, 4e-7, 0.5)),
    (added_mass.added_mass_explicit_force, (4e-7, 3.0, 0.5)),
    (added_mass.added_mass_force, (4e-7, 3.0, 1.0, 0.5)),
    (added_mass.fluid_stress_force, (4e-7, 3.0)),
    (lift.saffman_mei_correction, (5.0, 0.5)),
    (lift.saffman_mei_correction, (80.0, 8.0)),
    (lift.saffman_mei_lift, (0.1, 0.02, 0.0, 1.0, -2.0, 30.0, D, RHO, MU)),
    (lift.rubinow_keller_lift, (0.1, 0.02, 0.0, 1.0, -2.0, 30.0, D, RHO)),
])
def test_jit_equals_python(fn, args):
    assert fn(*args) == pytest.approx(fn.py_func(*args), rel=1e-14)


def test_added_mass_and_fluid_stress():
    mf = added_mass.displaced_fluid_mass(D, RHO)
    assert mf == pytest.approx(RHO * math.pi * D**3 / 6)
    assert added_mass.ADDED_MASS_COEFFICIENT == 0.5
    assert added_mass.effective_mass(2.5 * mf, mf) == pytest.approx(3.0 * mf)
    # implicit split: full force = explicit part - c_m m_f dv/dt (the left-side mass)
    du, dv = 4.0, 1.5
    full = added_mass.added_mass_force(mf, du, dv)
    assert full == pytest.approx(added_mass.added_mass_explicit_force(mf, du) - 0.5 * mf * dv)
    assert added_mass.fluid_stress_force(mf, du) == pytest.approx(mf * du)


def test_saffman_mei_formula_and_direction():
    # particle lagging a shear flow u_x(y), du_x/dy = 10 1/s: w_z = -10, U along +x
    ux, wz = 0.01, -10.0
    fx, fy, fz = lift.saffman_mei_lift(ux, 0.0, 0.0, 0.0, 0.0, wz, D, RHO, MU)
    re = RHO * ux * D / MU
    re_s = RHO * 10.0 * D * D / MU
    beta = re_s / (2 * re)
    f = (1 - 0.3314 * beta**0.5) * math.exp(-re / 10) + 0.3314 * beta**0.5
    expected = 1.61 * D * D * math.sqrt(MU * RHO) / math.sqrt(10.0) * f * ux * 10.0
    assert fx == 0.0 and fz == 0.0
    assert fy == pytest.approx(expected, rel=1e-12) and fy > 0  # toward the faster fluid
    assert lift.saffman_mei_correction(0.0, 1.0) == 1.0  # Saffman's limit
    assert lift.saffman_mei_correction(100.0, 20.0) == pytest.approx(0.0524 * math.sqrt(10.0))
    assert lift.saffman_mei_lift(0.1, 0, 0, 0, 0, 0, D, RHO, MU) == (0.0, 0.0, 0.0)


def test_rubinow_keller_formula_and_direction():
    # sphere moving +x through still fluid (U = -x) spinning about +z is lifted to +y
    v, spin = 0.2, 50.0
    fx, fy, fz = lift.rubinow_keller_lift(-v, 0.0, 0.0, 0.0, 0.0, spin, D, RHO)
    assert fy == pytest.approx(math.pi / 8 * RHO * D**3 * v * spin, rel=1e-14)
    assert fx == 0.0 and fz == 0.0
