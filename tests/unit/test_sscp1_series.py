"""The SSCP-I series re-derivation on a constructed series with a known budget."""

import csv
import gzip
import json

import numpy as np
import pytest

from grainflow.validation.sscp1_series import FRAME_COLUMNS, SERIES_COLUMNS, analyse_series, \
    bed_properties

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
