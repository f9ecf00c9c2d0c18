"""The SSCP-I series re-derivation on a constructed series with a known budget."""

import csv
import gzip
import json

import numpy as np
import pytest

from grainflow.io.fields import FieldWriter
from grainflow.io.snapshots import SnapshotWriter
from grainflow.numerics.grids import StructuredGrid
from grainflow.validation.sscp1 import PORT_HEIGHTS, solids_by_height, solids_distribution
from grainflow.validation.sscp1_series import FRAME_COLUMNS, SERIES_COLUMNS, analyse_series, \
    bed_properties, frame_rows

CONFIG = """kind = "cfd-dem"
[domain]
lower = [0.0, 0.0, 0.0]
upper = [0.2, 1.0, 0.05]
[[materials]]
name = "nylon"
density = 1000.0
[[particles.insert]]
count = 1000
diameter = 0.003
[fluid]
density = 1.2
inflow_velocity = [0.0, 4.38, 0.0]
[[probes]]
name = "bottom"
point = [0.1, 0.01, 0.025]
[[probes]]
name = "top"
point = [0.1, 0.91, 0.025]
"""


def _write(path, columns, rows):
    with gzip.open(path, "wt", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(columns)
        writer.writerows(rows)


def test_budget_of_a_constructed_bed(tmp_path):
    # the walls carry 10 % of the weight, the fluid the rest, the solids gain momentum at
    # 1 % of the weight per second; the probes see the drag plus 2 % of the buoyant weight
    # (e.g. gas wall friction) over the gas column: every term must come back
    (tmp_path / "config.toml").write_text(CONFIG)
    (tmp_path / "window.json").write_text(json.dumps({"discard_s": 1.0}))
    config = __import__("tomllib").loads(CONFIG)
    weight, buoyancy, area = bed_properties(config)
    gas = 1.2 * 9.81 * 0.9
    t = np.arange(0.0, 3.0001, 0.02)
    fluid = 0.91 * weight  # drag + buoyancy: W - walls + dP/dt
    drag = fluid - buoyancy
    dp = (drag + 0.02 * (weight - buoyancy)) / area + gas  # Pa, bottom - top
    rng = np.random.default_rng(1)
    port = 800.0 + 50.0 * rng.standard_normal(t.size)
    rows = [[ti, pi, 0.0, dp, 0.0, 0.3, 1, 0.01 * weight * ti, 0.1 * weight, fluid]
            for ti, pi in zip(t, port)]
    _write(tmp_path / "timeseries.csv.gz", SERIES_COLUMNS, rows)
    tf = np.arange(0.0, 3.0001, 0.05)
    _write(tmp_path / "frames.csv.gz", FRAME_COLUMNS,
           [[ti, 0.05, 0.1, 0.8, 0.1, 0.0, 0.2, 0.5, dp, 0.0, 0.0, 0.0] for ti in tf])
    m = analyse_series(tmp_path)
    b = m["budget_kPa"]
    assert b["walls"] / b["weight"] == pytest.approx(0.1, rel=1e-9)
    assert b["inertia"] / b["weight"] == pytest.approx(0.01, rel=1e-9)
    assert b["residual"] / b["weight"] == pytest.approx(0.0, abs=1e-12)
    assert b["drag"] == pytest.approx(drag / area / 1000.0, rel=1e-9)
    assert b["probe_bed_drop"] / b["buoyant_weight"] == pytest.approx(
        drag / (weight - buoyancy) + 0.02, rel=1e-9)
    assert b["plane_bed_drop"] == pytest.approx(b["probe_bed_drop"], rel=1e-9)
    assert m["port_dp"]["mean"] == pytest.approx(np.mean(port[t >= 1.0]) / 1000.0, rel=1e-12)
    assert (tmp_path / "pressure.png").exists()
    # a window with an end: the mean over [1, 2] s only
    (tmp_path / "window.json").write_text(json.dumps({"discard_s": 1.0, "end_s": 2.0}))
    m = analyse_series(tmp_path)
    inside = (t >= 1.0) & (t <= 2.0)
    assert m["port_dp"]["mean"] == pytest.approx(np.mean(port[inside]) / 1000.0, rel=1e-12)
    assert m["window_s"] == pytest.approx([1.0, 2.0])


def test_frame_rows_of_a_constructed_run_and_the_time_averaged_split(tmp_path):
    # four particles, one in each band between the probes (0.01, 0.91 m) and the ports
    # (0.0413, 0.3461 m), and a fifth above the top probe; a pressure that depends on the
    # cell layer only
    config = __import__("tomllib").loads(CONFIG + "".join(
        f'[[probes]]\nname = "port{k + 1}"\npoint = [0.1, {h}, 0.025]\n'
        for k, h in enumerate(PORT_HEIGHTS)))
    y = np.array([0.005, 0.02, 0.2, 0.5, 0.95])
    radius = np.array([1.0, 1.0, 2.0, 1.0, 1.0]) * 1e-3
    volume = radius ** 3 / np.sum(radius ** 3)
    position = np.stack([np.full(5, 0.1), y, np.full(5, 0.025)], axis=1)
    particles = SnapshotWriter(tmp_path)
    grid = StructuredGrid.uniform((0.0, 0.0, 0.0), (0.2, 1.0, 0.05), (2, 20, 1))
    fluid = FieldWriter(tmp_path, grid)
    layer = np.arange(20.0)
    for k, t in enumerate((0.0, 0.05, 0.1)):
        particles.write(t, k, {"position": position + [0.0, 0.001 * k, 0.0], "radius": radius})
        pressure = np.broadcast_to((100.0 * (k + 1) * layer)[None, :, None], grid.shape)
        fluid.write(t, k, {"pressure": np.array(pressure)})
    rows = np.array(frame_rows(tmp_path, config))
    assert rows.shape == (3, len(FRAME_COLUMNS))
    frames = {name: rows[:, k] for k, name in enumerate(FRAME_COLUMNS)}
    np.testing.assert_allclose(frames["time"], [0.0, 0.05, 0.1])
    np.testing.assert_allclose(frames["below_bottom_probe"], volume[0])
    np.testing.assert_allclose(frames["below_port1"], volume[0] + volume[1])
    np.testing.assert_allclose(frames["between_ports"], volume[2])
    np.testing.assert_allclose(frames["above_port2"], volume[3] + volume[4])
    np.testing.assert_allclose(frames["above_top_probe"], volume[4])
    np.testing.assert_allclose(frames["mean_height_m"], np.mean(y) + [0.0, 0.001, 0.002])
    # the probes at 0.01 and 0.91 m lie in layers 0 and 18 of the 0.05 m cells
    np.testing.assert_allclose(frames["plane_p_bottom"], [0.0, 0.0, 0.0])
    np.testing.assert_allclose(frames["plane_p_top"], [1800.0, 3600.0, 5400.0])
    np.testing.assert_allclose(frames["plane_p_port2"], 100.0 * np.arange(1, 4) * 6)
    # the run's time average from 0.05 s on is the mean of the same per-frame split
    split = solids_distribution(tmp_path, 0.05)
    assert split["frames"] == 2
    for name in ("below_port1", "between_ports", "above_port2", "mean_height_m",
                 "height_99_percent_m"):
        assert split[name] == np.mean(frames[name][1:])
    one = solids_by_height({"position": position, "radius": radius})
    assert list(one) == ["below_port1", "between_ports", "above_port2", "mean_height_m",
                         "height_99_percent_m"]
    assert one["below_port1"] + one["between_ports"] + one["above_port2"] == \
        pytest.approx(1.0, rel=1e-15)
