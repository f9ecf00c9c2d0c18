"""Sediment-transport formulas (grainflow.physics.sediment; models.md 5).

* Shields / Einstein numbers: the case table's Shields column follows from u_tau = Re_tau nu/H
  (tau* = u_tau^2 / ((s - 1) g d), d = 0.5 mm quartz, nu and H from its header) to 0.3 %; q*
  round-trips with the flux. (The table's own u_tau column agrees for cases 1-5 and 10 only;
  for 6-9 it holds the next-lower case's value, see docs/physics/sediment.md.)
* Meyer-Peter & Mueller: zero at and below the threshold, a hand value above it, both forms;
  the dissertation's form (3.97, tau*_c = 0.05) at its own Shields numbers.
* Engelund-Hansen: q* = 0.05 tau*^2.5 / C_f at a hand-computed point; grows as tau*^2.5.
* Brownlie's Shields curve: minimum 0.032 (in 0.03-0.04) near R_p ~ 56, asymptote 0.06 for
  large R_p, 0.22 R_p^-0.6 growth for fine grains.
* Dietrich (1982): exactly Stokes for tiny spheres, continuous to 5 % across its D* = 0.05
  switch; spheres within 1 % of the Schiller-Naumann terminal velocity (an independent drag law)
  at 20-50 um and 1-2 mm, 6 % slower at 0.5 mm, faster at 5 mm (C_D = 0.44 too high there);
  natural sand slower than spheres; the dissertation's w_s = 0.057 m/s for its 0.5 mm sand
  (models.md 5, "Dietrich") is what the natural-sand law gives in water at about 10 C
  (nu = 1.30e-6 m^2/s), while the sediment table's nu = 8.9e-7 (25 C) gives 0.067 m/s.
* Rough-wall log law: the depth-averaged velocity equals the quadrature of the law over the
  depth, and the equivalent roughness inverts it.
"""

import math

import numpy as np
import pytest

from grainflow.coupling.point_particles import terminal_velocity
from grainflow.physics import sediment as sed
from grainflow.validation import read_reference_csv, table_file

G, S, D = 9.81, 2.65, 0.5e-3
SPHERE = dict(corey_shape_factor=1.0, powers_roundness=6.0)


def test_shields_of_the_case_table_and_einstein_round_trip():
    _, rows = read_reference_csv(table_file("sediment_cases.csv"))
    u_tau = np.array([r["Re_tau"] for r in rows]) * 8.9e-7 / 0.04     # header: nu, H
    table = np.array([r["shields"] for r in rows])
    tau = sed.shields_parameter(u_tau, D, S, G)
    assert isinstance(tau, np.ndarray) and tau.shape == (10,)
    assert np.allclose(tau, table, rtol=3e-3)               # the table is rounded to 3 digits
    assert sed.shields_parameter(0.013, D) == pytest.approx(0.013**2 / (1.65 * 9.81 * 5e-4))
    assert np.allclose(sed.friction_velocity_from_shields(tau, D), u_tau, rtol=1e-14)
    q = sed.sediment_flux_from_einstein(0.394, D)
    assert q == pytest.approx(0.394 * math.sqrt(1.65 * 9.81 * 5e-4**3))
    assert sed.einstein_number(q, D) == pytest.approx(0.394, rel=1e-14)
    assert sed.friction_factor(0.013, 0.174) == pytest.approx((0.013 / 0.174) ** 2)


def test_meyer_peter_mueller_threshold_and_hand_values():
    tau = np.array([0.0, 0.021, 0.047, 0.0495, 0.1, 0.288])
    mpm = sed.meyer_peter_mueller(tau)
    wp = sed.wong_parker(tau)
    # no transport at or below the threshold
    assert np.all(mpm[:3] == 0.0) and np.all(wp[:4] == 0.0)
    assert np.all(np.diff(mpm[2:]) > 0) and np.all(np.diff(wp[3:]) > 0)
    # tau* = 0.1: 8 (0.053)^1.5 = 8 * 0.053 * 0.2302173 = 0.0976121;
    #             3.97 (0.0505)^1.5 = 3.97 * 0.0505 * 0.2247221 = 0.0450534
    assert mpm[4] == pytest.approx(8 * 0.053 * math.sqrt(0.053), rel=1e-12)
    assert mpm[4] == pytest.approx(0.0976121, rel=1e-6)
    assert wp[4] == pytest.approx(0.0450534, rel=1e-5)
    # the dissertation's form (3.97, tau*_c = 0.05) at its table-5.4 Shields numbers
    diss = sed.wong_parker([0.021, 0.288, 1.56], critical_shields=0.05)
    assert diss[0] == 0.0
    assert diss[1] == pytest.approx(3.97 * 0.238**1.5, rel=1e-12)      # 0.461
    assert diss[2] == pytest.approx(3.97 * 1.51**1.5, rel=1e-12)       # 7.37
    # the correction roughly halves MPM well above threshold (Wong & Parker's point)
    assert 0.45 < wp[5] / mpm[5] < 0.52
    assert isinstance(sed.meyer_peter_mueller(0.2), float)


def test_engelund_hansen_hand_value():
    # tau* = 1.58, C_f = (0.113 / 2.0)^2 = 0.00319225; 1.58^2.5 = 2.4964 * 1.256981 = 3.137925
    # -> q* = 0.05 * 3.137925 / 0.00319225 = 49.149
    cf = sed.friction_factor(0.113, 2.0)
    q = sed.engelund_hansen(1.58, cf)
    assert cf == pytest.approx(0.00319225, rel=1e-12)
    assert q == pytest.approx(49.149, rel=1e-4)
    # tau*^2.5 scaling, 1/C_f scaling, no threshold
    assert sed.engelund_hansen(2 * 1.58, cf) / q == pytest.approx(2**2.5, rel=1e-12)
    assert sed.engelund_hansen(1.58, 2 * cf) == pytest.approx(q / 2, rel=1e-12)
    assert sed.engelund_hansen(0.01, cf) > 0


def test_brownlie_shields_curve_minimum_and_limits():
    rp = np.logspace(-1, 7, 4001)
    tc = sed.brownlie_critical_shields(rp)
    i = int(np.argmin(tc))
    assert 0.03 <= tc[i] <= 0.04
    assert tc[i] == pytest.approx(0.0320, abs=2e-4) and 40 < rp[i] < 80
    # the curve falls to the minimum and rises to the 0.06 asymptote (fully rough)
    assert np.all(np.diff(tc[:i]) < 0) and np.all(np.diff(tc[i + 1:]) > 0)
    assert sed.brownlie_critical_shields(1e7) == pytest.approx(0.06, rel=2e-3)
    assert sed.brownlie_critical_shields(1e7) < 0.06
    # fine grains: 0.22 R_p^-0.6 dominates (viscous sublayer regime)
    assert sed.brownlie_critical_shields(0.1) == pytest.approx(0.22 * 0.1**-0.6, rel=1e-3)
    # the dissertation's sand: R_p ~ 50 (nu = 8.9e-7), tau*_c ~ 0.032, below its 0.05
    rp_sand = sed.explicit_particle_reynolds_number(D, 8.9e-7)
    assert rp_sand == pytest.approx(math.sqrt(1.65 * 9.81 * D) * D / 8.9e-7)
    assert 0.031 < sed.brownlie_critical_shields_for_grain(D, 8.9e-7) < 0.034


def test_dietrich_stokes_limit_for_tiny_grains():
    nu = 1.0e-6
    d = np.array([1e-6, 3e-6, 10e-6])                     # D* = 1.6e-5 ... 0.016 < 0.05
    w = sed.dietrich_settling_velocity(d, nu, **SPHERE)
    assert np.allclose(w, 1.65 * 9.81 * d**2 / (18 * nu), rtol=1e-12)
    assert np.allclose(w, sed.stokes_settling_velocity(d, nu), rtol=1e-12)
    # Dietrich's fit just above the switch stays within 5 % of Stokes
    d_switch = (0.05 * nu**2 / (1.65 * 9.81)) ** (1 / 3)
    below = sed.dietrich_settling_velocity(0.999 * d_switch, nu, **SPHERE)
    above = sed.dietrich_settling_velocity(1.001 * d_switch, nu, **SPHERE)
    assert abs(above / below - 1) < 0.05
    # tiny natural grains settle slower than spheres of the same nominal size
    assert sed.dietrich_settling_velocity(3e-6, nu) < w[1]


def test_dietrich_spheres_against_schiller_naumann():
    """Dietrich's sphere curve vs Schiller-Naumann drag (measured: 1.00 at 20-50 um,
    0.94 at 0.5 mm, 1.00 at 1-2 mm, 1.05 at 5 mm where C_D = 0.44 overestimates the drag)."""
    nu = 1.0e-6
    for d, low, high in ((20e-6, 0.99, 1.01), (50e-6, 0.99, 1.01), (0.5e-3, 0.93, 0.96),
                         (1e-3, 0.99, 1.01), (2e-3, 0.99, 1.01), (5e-3, 1.0, 1.08)):
        w = sed.dietrich_settling_velocity(d, nu, **SPHERE)
        vt = terminal_velocity(d, 2650.0, 1000.0, 1e-3, 9.81)
        assert low < w / vt < high, (d, w, vt)


def test_dietrich_half_millimetre_quartz_sand():
    w20 = sed.dietrich_settling_velocity(D, 1.0e-6)                # natural sand, 20 C
    sphere = sed.dietrich_settling_velocity(D, 1.0e-6, **SPHERE)
    assert 0.060 < w20 < 0.068                                       # 6.4 cm/s
    assert w20 < sphere < 0.080                                      # shape slows it (7.4 cm/s)
    # the dissertation's 0.057 m/s (Schmeeckle 2014 via Dietrich) at water of about 10 C
    assert sed.dietrich_settling_velocity(D, 1.30e-6) == pytest.approx(0.057, rel=0.01)
    # the sediment table's viscosity (25 C) gives a faster grain
    assert sed.dietrich_settling_velocity(D, 8.9e-7) == pytest.approx(0.0669, rel=0.01)
    with pytest.raises(ValueError, match="corey_shape_factor"):
        sed.dietrich_settling_velocity(D, 1e-6, corey_shape_factor=1.5)


def test_reynolds_helpers_and_suspension_criteria():
    nu = 8.9e-7
    rp = sed.explicit_particle_reynolds_number(D, nu)
    u = 0.05
    assert sed.shear_particle_reynolds_number(u, D, nu) == pytest.approx(
        rp * math.sqrt(sed.shields_parameter(u, D)), rel=1e-12)
    assert sed.dimensionless_grain_size(D, nu) == pytest.approx(rp ** (2 / 3), rel=1e-12)
    # Bagnold: u_tau = w_s, as a Shields number
    ws = sed.dietrich_settling_velocity(D, nu)
    assert sed.bagnold_suspension_shields(rp) == pytest.approx(sed.shields_parameter(ws, D),
                                                               rel=1e-10)
    # van Rijn: u_tau/w_s = 0.4 for D_gr > 10 (here 13.7)
    assert sed.van_rijn_suspension_shields(rp) == pytest.approx(
        0.16 * sed.bagnold_suspension_shields(rp), rel=1e-12)


def test_shields_diagram_places_the_ten_cases(tmp_path):
    """Fig. 4.3: the bedload cases lie below Bagnold's suspension threshold and
    the suspended ones above it; case 1 (tau* = 0.021) below the Shields curve."""
    from grainflow.validation.shields_diagram import draw

    out = draw(tmp_path / "shields.png", dpi=50)
    assert (tmp_path / "shields.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert out["particle_reynolds"] == pytest.approx(50.5, abs=0.1)      # d = 0.5 mm, nu 8.9e-7
    cases = out["cases"]
    assert [c["case"] for c in cases] == list(range(1, 11))
    for c in cases:
        assert c["above_bagnold"] == (c["regime"] == "suspended"), c
    assert cases[0]["excess_over_critical"] < 1 < cases[1]["excess_over_critical"]


def test_floor_layer_motion_tells_rolling_from_sliding():
    from grainflow.cases.sediment_channel.channel import floor_layer_motion

    r = 2.5e-4
    pos = np.array([[0.0, r, 0.0], [1e-3, r * 1.05, 0.0], [2e-3, 3 * r, 0.0]])
    vel = np.array([[0.02, 0.0, 0.0], [0.04, 0.0, 0.0], [0.5, 0.0, 0.0]])
    rad = np.full(3, r)
    # grain 0 rolls without slip (w_z = -v/r), grain 1 slides, grain 2 is off the floor
    omega = np.array([[0.0, 0.0, -0.02 / r], [0.0, 0.0, 0.0], [0.0, 0.0, 123.0]])
    m = floor_layer_motion(pos, vel, omega, rad)
    assert m["count"] == 2
    assert m["velocity"] == pytest.approx(0.03)
    assert m["slip"] == pytest.approx(0.02)  # (0 + 0.04) / 2
    assert m["rolling_fraction"] == pytest.approx(1.0 - 0.02 / 0.03)
    rolling = floor_layer_motion(pos[:1], vel[:1], omega[:1], rad[:1])
    assert rolling["rolling_fraction"] == pytest.approx(1.0) and abs(rolling["slip"]) < 1e-15
    assert floor_layer_motion(pos[2:], vel[2:], omega[2:], rad[2:])["count"] == 0


def test_bed_top_of_a_lattice_bed_under_a_sparse_bedload_layer():
    """A simple-cubic bed of six layers (solids fraction pi/6 per slab) is 6 d high; the
    threshold crossing (0.3) lies within a tenth of a diameter of it, and a sparse layer of
    moving grains (fraction ~0.03) two diameters above does not raise it."""
    from grainflow.cases.sediment_channel.channel import bed_top_height, slab_profiles

    d, width = 1e-3, 10
    grid = np.stack(np.meshgrid(np.arange(width), np.arange(6), np.arange(width),
                                indexing="ij"), -1).reshape(-1, 3)
    bed = (grid + 0.5) * d
    loose = np.array([[2.5, 8.5, 2.5], [7.5, 8.5, 7.5], [4.5, 8.5, 1.5]]) * d
    lower, upper = np.zeros(3), np.array([width, 12, width]) * d
    for position in (bed, np.vstack([bed, loose])):
        prof = slab_profiles(position, np.zeros_like(position), np.full(len(position), d / 2),
                             lower, upper, d)
        assert prof["solids_fraction"][2] == pytest.approx(math.pi / 6, rel=1e-9)
        assert abs(bed_top_height(prof["centre"], prof["solids_fraction"]) - 6 * d) < 0.1 * d


def test_rough_wall_mean_velocity_is_the_depth_average_of_the_log_law_and_inverts():
    from scipy.integrate import quad

    u_tau, h, k_s = 0.0483, 0.038, 1.2e-3

    def law(y):
        return u_tau * (np.log(y / k_s) / sed.KARMAN + sed.ROUGH_WALL_INTERCEPT)

    mean = quad(law, 0.0, h, limit=200)[0] / h  # the log singularity at y = 0 is integrable
    assert sed.rough_wall_mean_velocity(u_tau, h, k_s) == pytest.approx(mean, rel=1e-9)
    assert sed.equivalent_roughness(u_tau, mean, h) == pytest.approx(k_s, rel=1e-9)
    # rougher bed, slower flow at the same u_tau; arrays broadcast
    ks = np.array([0.5e-3, 1e-3, 4e-3])
    u = sed.rough_wall_mean_velocity(u_tau, h, ks)
    assert np.all(np.diff(u) < 0.0)
    assert np.allclose(sed.equivalent_roughness(u_tau, u, h), ks, rtol=1e-12)
