"""Ribbed-channel LES driver: PIV data, comparison metrics, checkpoint and exact restart."""

import numpy as np
import pytest

from grainflow.validation.ribbed_channel import PIV_REATTACHMENT, RIB, RibbedChannelConfig, \
    RibbedChannelRun, compare, friction_factor, make_flow, piv_data, reattachment, \
    wall_refined_faces, window_mean


def test_piv_series_and_their_reattachment_point():
    piv = piv_data()
    x, u = piv["U_line"]
    assert len(x) == 135 and x.min() == pytest.approx(0.488) and x.max() == pytest.approx(9.532)
    # the packaged line crosses zero between x/h = 4.099 and 4.26: the constant's value
    assert reattachment(x, u) == pytest.approx(PIV_REATTACHMENT, abs=0.01)
    assert len(piv["U_rib"][0]) == 52


def _record_from_piv():
    """A mid-span record whose near-floor line and rib-top profile are the PIV's."""
    piv = piv_data()
    x = np.concatenate([np.linspace(-3.95, -0.55, 30), np.linspace(0.55, 5.95, 50)]) * RIB
    y = np.linspace(0.02, 2.98, 75) * RIB
    px, pu = piv["U_line"]
    line = np.interp(np.mod(x / RIB - 0.5, 10.0) + 0.5, px, pu)
    qy, qu = piv["U_rib"]
    profile = np.interp(y / RIB, np.concatenate([[0.0], qy]), np.concatenate([[0.0], qu]))
    U = np.repeat(profile[None], len(x), axis=0)
    U[:, :] = line[:, None] * np.ones_like(y)[None]  # the line's value at every height ...
    centre = np.argsort(np.abs(x))[:2]
    U[centre] = profile  # ... and the PIV profile above the rib centre columns
    return {"x": x, "y": y, "U": U, "V": 0 * U, "urms": 0 * U + 0.3, "driving_force": 1.0,
            "window": np.array([10.0, 40.0]), "steps": 1}


def test_comparison_of_a_record_equal_to_the_data():
    # what is left is the resampling of the data through the record's cells: measured
    # 1.3e-4 h, 0.0152 and 0.0099; asserted 1e-3, 0.05 and 0.03 (about 3 x and more)
    m = compare(_record_from_piv())
    assert m["reattachment_x_over_h"] == pytest.approx(PIV_REATTACHMENT, abs=1e-3)
    assert m["line_U_rms_error"] < 0.05
    assert m["rib_profile_U_rms_error"] < 0.03


def test_window_mean_and_the_friction_factor_it_gives():
    """The window's time mean on uneven samples: exact for a linear series (the trapezoidal
    rule), the period's mean of a sine to its truncation; a record with the mean takes its
    friction factor from it, one without from its last value, marked so."""
    t = np.sort(np.random.default_rng(3).uniform(0.0, 10.0, 400))
    t[[0, -1]] = 0.0, 10.0
    assert window_mean(t, 2.0 + 0.5 * t, (2.0, 10.0)) == pytest.approx(
        2.0 + 0.5 * 0.5 * (t[t >= 2.0][0] + 10.0), rel=1e-14)
    # a sine over its period: measured 9.2e-6 (the rule's truncation on these samples)
    assert abs(window_mean(t, np.sin(2.0 * np.pi * t / 10.0), (0.0, 10.0))) < 5e-5
    with pytest.raises(ValueError, match="fewer than two samples"):
        window_mean(t, t, (10.5, 11.0))
    record = _record_from_piv()
    assert compare(record)["driving_force_from"].startswith("last value")
    record["driving_force_mean"] = 0.5
    m = compare(record)
    assert m["driving_force_from"] == "window mean"
    assert m["friction_factor"] == pytest.approx(friction_factor(0.5), rel=1e-15)
    assert m["driving_force_last_m_s2"] == 1.0


def test_wall_refined_grid_keeps_the_rib_on_grid_lines_and_the_cell_count():
    y, z = wall_refined_faces(12, 1.0 / 24.0)
    wy, wz = np.diff(y) / RIB, np.diff(z) / RIB
    assert wy.size == wz.size == 36 and np.isclose(y[12], RIB, rtol=0, atol=1e-15)
    for first in (0, 11, 12, -1):  # floor, both sides of the rib top's plane, roof
        assert wy[first] == pytest.approx(1.0 / 24.0, rel=1e-10)
    assert wz[0] == pytest.approx(1.0 / 24.0, rel=1e-10) and np.allclose(wz, wz[::-1])
    flow = make_flow(RibbedChannelConfig(cells_per_rib=4, wall_cell=1.0 / 8.0))
    assert flow.grid.shape == (40, 12, 12)
    assert flow.blocked.mask.sum() == 4 * 4 * 12  # the rib: 4 x cells, 4 y cells, the span


def test_checkpoint_restart_continues_bit_for_bit(tmp_path):
    cfg = RibbedChannelConfig(cells_per_rib=2, les="vreman", end_time=10.0, stats_start=0.02)
    whole = RibbedChannelRun(tmp_path / "whole", cfg)
    whole.run(steps=40)
    RibbedChannelRun(tmp_path / "split", cfg).run(steps=25)
    resumed = RibbedChannelRun(tmp_path / "split", cfg)  # from the checkpoint
    assert resumed.flow.steps == 25
    resumed.run(steps=15)
    assert whole.flow.steps == resumed.flow.steps
    np.testing.assert_array_equal(whole.flow.velocity.data, resumed.flow.velocity.data)
    np.testing.assert_array_equal(whole.sums["u"], resumed.sums["u"])
