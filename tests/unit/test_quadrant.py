"""Quadrant analysis (cases.sediment_channel.quadrant; issue 6, table 4.4) on synthetic signals
with known
quadrant fractions, and the probe on the small CI channel."""

import math

import numpy as np
import pytest

from grainflow.cases.sediment_channel import quadrant as qa


def test_circle_gives_equal_quarters_and_flux_follows_the_events():
    n = 4000
    theta = 2 * np.pi * (np.arange(n) + 0.5) / n
    u, v = 1.0 + np.cos(theta), np.sin(theta)  # mean 1 removed by reference="time"
    flux = np.where((np.cos(theta) < 0) & (np.sin(theta) > 0), 3.0, 0.0)  # only ejections
    r = qa.quadrant_analysis(u, v, flux)
    for name in qa.QUADRANTS:
        assert r["quadrants"][name]["time_fraction"] == pytest.approx(0.25, abs=1e-12)
    assert r["quadrants"]["ejection"]["flux_fraction"] == pytest.approx(1.0)
    assert r["quadrants"]["ejection"]["flux_per_time"] == pytest.approx(4.0)
    assert r["quadrants"]["sweep"]["flux_fraction"] == 0.0
    assert r["hole"]["time_fraction"] == 0.0
    assert r["u_rms"] == pytest.approx(math.sqrt(0.5), rel=1e-9)


def test_exact_counts_and_weights():
    # 1 sample Q1, 2 Q2, 3 Q3, 4 Q4 (fluctuations given: reference="none")
    up = np.array([1, -1, -1, -1, -1, -1, 1, 1, 1, 1], float)
    vp = np.array([1, 1, 1, -1, -1, -1, -1, -1, -1, -1], float)
    flux = np.arange(1.0, 11.0)
    r = qa.quadrant_analysis(up, vp, flux, reference="none")
    t = [r["quadrants"][k]["time_fraction"] for k in qa.QUADRANTS]
    f = [r["quadrants"][k]["flux_fraction"] for k in qa.QUADRANTS]
    assert t == pytest.approx([0.1, 0.2, 0.3, 0.4])
    assert f == pytest.approx([1 / 55, 5 / 55, 15 / 55, 34 / 55])
    w = np.ones(10)
    w[0] = 11.0  # the Q1 sample lasts 11 intervals: 11 / 20 of the time
    r = qa.quadrant_analysis(up, vp, flux, reference="none", weights=w)
    assert r["quadrants"]["outward_interaction"]["time_fraction"] == pytest.approx(11 / 20)
    assert r["quadrants"]["outward_interaction"]["flux_fraction"] == pytest.approx(11 / 65)


def test_correlated_gaussian_matches_the_arcsine_law():
    # P(Q1) = P(Q3) = 1/4 + asin(rho)/(2 pi), P(Q2) = P(Q4) = 1/4 - asin(rho)/(2 pi)
    rho = -0.45  # wall turbulence: u'v' < 0, Q2 and Q4 dominate
    rng = np.random.default_rng(4)
    n = 400_000
    a, b = rng.standard_normal((2, n))
    u = 0.3 + 0.1 * a
    v = 0.05 * (rho * a + math.sqrt(1 - rho ** 2) * b)
    r = qa.quadrant_analysis(u, v, np.ones(n))
    odd = 0.25 + math.asin(rho) / (2 * math.pi)
    even = 0.25 - math.asin(rho) / (2 * math.pi)
    expect = {"outward_interaction": odd, "ejection": even, "inward_interaction": odd,
              "sweep": even}
    for name, p in expect.items():
        q = r["quadrants"][name]
        assert q["time_fraction"] == pytest.approx(p, abs=4e-3), name
        assert q["flux_fraction"] == pytest.approx(q["time_fraction"])  # uniform flux
    assert r["uv"] == pytest.approx(rho * 0.1 * 0.05, rel=0.02)


def test_hole_excludes_weak_events():
    up = np.array([2.0, -0.1, -2.0, 0.1])
    vp = np.array([2.0, 0.1, -2.0, -0.1])
    # u_rms v_rms = mean(up^2) = (4+0.01+4+0.01)/4 = 2.005; products 4, 0.01, 4, 0.01
    r = qa.quadrant_analysis(up, vp, np.ones(4), hole=1.0, reference="none")
    assert r["quadrants"]["outward_interaction"]["time_fraction"] == 0.25
    assert r["quadrants"]["inward_interaction"]["time_fraction"] == 0.25
    assert r["quadrants"]["ejection"]["time_fraction"] == 0.0
    assert r["hole"]["time_fraction"] == 0.5
    assert qa.classify(up, vp, hole=2.1).tolist() == [0, 0, 0, 0]


def test_running_and_plane_references():
    u = np.array([1.0, 3.0, 2.0])
    up, _ = qa.fluctuations(u, u, "running")
    assert up.tolist() == [0.0, 1.0, 0.0]
    up, vp = qa.fluctuations(u, u, "plane", u_mean=[1, 1, 1], v_mean=[2, 2, 2])
    assert up.tolist() == [0.0, 2.0, 1.0] and vp.tolist() == [-1.0, 1.0, 0.0]
    with pytest.raises(ValueError, match="plane"):
        qa.fluctuations(u, u, "plane")


def test_seed_table_and_writer(tmp_path):
    seed = qa.read_seed_table()
    assert set(seed) == set(qa.QUADRANTS)
    for row in seed.values():  # integrated measure = 100 transport / time, within rounding
        lo = 100 * (row["pct_sediment_transport"] - 0.5) / (row["pct_event_time"] + 0.5)
        hi = 100 * (row["pct_sediment_transport"] + 0.5) / (row["pct_event_time"] - 0.5)
        assert lo <= row["integrated_measure"] <= hi
    n = 1000
    theta = 2 * np.pi * (np.arange(n) + 0.5) / n
    r = qa.quadrant_analysis(np.cos(theta), np.sin(theta), np.ones(n))
    rows = qa.write_quadrant_table(r, tmp_path, note="synthetic")
    assert (tmp_path / "quadrant.png").exists() and (tmp_path / "quadrant.csv").exists()
    assert rows[3]["seed_pct_event_time"] == 42.0
    assert rows[0]["pct_event_time"] == pytest.approx(25.0)


def test_probe_on_the_small_channel(tmp_path):
    from grainflow.cases.coupled_builder import build_coupled
    from sediment_helpers import small_channel

    model, _ = build_coupled(small_channel())
    probe = qa.QuadrantProbe(point=[0.006, 0.0035, 0.004], flux_box=[0.012, 0.001, 0.008])
    model.extra_diagnostics = probe.wrap(model.extra_diagnostics)
    d = model.diagnostics()  # the wrapper records and keeps the channel columns
    assert "q_star" in d and len(probe.data["time"]) == 1
    probe.run(model, 6)
    a = probe.arrays()
    assert a["step"].tolist() == list(range(7))
    for k in ("u", "v", "u_plane", "v_plane", "flux"):
        assert np.all(np.isfinite(a[k])), k
    assert a["u"][0] == pytest.approx(0.8, rel=0.3)  # 16 u_tau plus 10 % perturbations
    assert a["u_plane"][0] == pytest.approx(0.8, rel=0.05)
    # the flux box spans the channel in x and z: q_loc x box height = the slab's share of q
    p = model.dem.particles
    sel = np.abs(p.position[:, 1] - 0.0035) <= 0.0005
    vol = 4 / 3 * np.pi * p.radius[sel] ** 3
    assert a["flux"][-1] == pytest.approx(np.sum(vol * p.velocity[sel, 0]) / (0.012 * 0.001
                                                                            * 0.008))
    path = probe.save(tmp_path / "probe.csv")
    back = qa.read_probe(path)
    assert np.array_equal(back["u"], a["u"])
    r = probe.analyse()
    assert sum(q["time_fraction"] for q in r["quadrants"].values()) + \
        r["hole"]["time_fraction"] == pytest.approx(1.0)
    box = qa.QuadrantProbe(point=[0.006, 0.0035, 0.004], flux_box=[0.002] * 3,
                           box=[0.002, 0.001, 0.002])
    box.record(model)
    assert np.isfinite(box.data["u"][0])


def test_probe_cli_from_a_run_directory(tmp_path):
    from grainflow.cases import build_simulation
    from grainflow.validation.sediment_channel import quadrant_report
    from sediment_helpers import small_channel

    run = tmp_path / "run"
    build_simulation(small_channel(end_time=0.0016), run, progress=False).run()
    out = tmp_path / "quad"
    qa.main([str(run), "--point", "0.006,0.0035,0.004", "--flux-box", "0.012,0.002,0.008",
             "--window", "0.0016", "--output", str(out), "--reference", "plane"])
    back = qa.read_probe(out / "probe.csv")
    assert back["step"].tolist() == list(range(11, 21))
    assert (out / "quadrant.png").exists()
    rows = quadrant_report(out / "probe.csv", tmp_path / "again", reference="plane")
    assert len(rows) == 4 and sum(r["pct_event_time"] for r in rows) <= 100.0 + 1e-9


def test_run_records_the_probes_of_its_config(tmp_path):
    """``sediment.probe_points`` puts each probe's record into timeseries.csv: a flux box
    over the whole channel (2 H high about either probe) gives q / (2 H), i.e. the run's own
    q* times sqrt((s-1) g d^3) / (2 H);
    the recorded probe feeds the CLI's analysis of a window (``--recorded``, ``--between``)."""
    from grainflow.cases import build_simulation
    from grainflow.io.timeseries import read_timeseries
    from sediment_helpers import D, H, LX, LZ, small_channel

    points = "sediment.probe_points=[[0.006,0.0035,0.004],[0.006,0.005,0.004]]"
    whole = f"sediment.probe_flux_box=[{LX},{2 * H},{LZ}]"
    config = small_channel(end_time=0.0048, overrides=[points, whole])
    run = tmp_path / "run"
    build_simulation(config, run, progress=False).run()
    table = read_timeseries(run / "timeseries.csv")
    assert all(c in table for c in qa.recorded_columns(1))
    scale = math.sqrt((2.65 - 1.0) * 9.81 * D ** 3)
    q_star = table["q_star"]
    for probe in (0, 1):
        flux = qa.read_recorded_probe(run, probe)["flux"]
        assert flux * 2 * H / scale == pytest.approx(q_star, rel=1e-9)
    assert np.any(q_star != 0.0)
    part = qa.read_recorded_probe(run, 0, start=0.0016, end=0.0048)
    assert part["time"].size == 2 and np.all(part["time"] > 0.0016)
    qa.main([str(run), "--recorded", "0", "--between", "0.0,0.0048", "--reference", "plane",
             "--output", str(tmp_path / "quad")])
    assert (tmp_path / "quad" / "quadrant.png").exists()
    with pytest.raises(ValueError, match="no probe 2"):
        qa.read_recorded_probe(run, 2)


def test_probe_outside_the_channel_is_refused():
    from grainflow.config import ConfigError
    from sediment_helpers import small_channel

    with pytest.raises(ConfigError, match=r"sediment.probe_points\[0\].*inside the domain"):
        small_channel(overrides=["sediment.probe_points=[[0.006,0.02,0.004]]"])
    with pytest.raises(ConfigError, match="sediment.probe_flux_box"):
        small_channel(overrides=["sediment.probe_flux_box=[0.01,0.0,0.01]"])
