"""Post-processing of sediment runs (``validation.sediment_channel``) on synthetic run
directories: window means and their standard errors, one series per configuration."""

import json

import numpy as np
import pytest
from sediment_helpers import small_channel

from grainflow.config import to_toml
from grainflow.validation.sediment_channel import analyse, series_groups, window_statistics


def _ar1(n, rho, sigma, rng):
    """AR(1) samples with lag-1 correlation ``rho`` and standard deviation ``sigma``."""
    x = np.empty(n)
    x[0] = rng.standard_normal() * sigma
    for k in range(1, n):
        x[k] = rho * x[k - 1] + sigma * np.sqrt(1 - rho ** 2) * rng.standard_normal()
    return x


def test_window_standard_error_follows_the_correlation():
    """For AR(1) with rho = 0.9 the integral time scale is dt (1 + rho) / (2 (1 - rho)) =
    9.5 dt, so the standard error is sigma sqrt(19 / N); the estimate is within 25 %."""
    rng = np.random.default_rng(4)
    n, sigma = 20000, 0.3
    stats = window_statistics(2.0 + _ar1(n, 0.9, sigma, rng), 0.01)
    assert stats["mean"] == pytest.approx(2.0, abs=5 * sigma * np.sqrt(19 / n))
    assert stats["standard_error"] == pytest.approx(sigma * np.sqrt(19 / n), rel=0.25)
    assert stats["std_over_mean"] == pytest.approx(sigma / 2.0, rel=0.05)


def test_series_groups_keep_first_seen_order():
    assert series_groups(["b", "a", "b", "c", "a"]) == {"b": [0, 2], "a": [1, 4], "c": [3]}


def _synthetic_runs(tmp_path, rng):
    """Two runs of one configuration (u_tau 0.03 and 0.05 m/s): q* = 5 up to t = 2 s, then
    1 and 2 (+ 5 % noise), 4 s at 0.004 s, u_b = 0.7 m/s."""
    runs = []
    for k, u_tau in enumerate((0.03, 0.05)):
        run = tmp_path / f"run{k}"
        run.mkdir()
        config = small_channel(1.0, overrides=[f"sediment.friction_velocity={u_tau}"])
        (run / "config.toml").write_text(to_toml(config))
        t = np.arange(1000) * 0.004
        q = np.where(t < 2.0, 5.0, 1.0 + k) + 0.05 * rng.standard_normal(t.size)
        with open(run / "timeseries.csv", "w") as f:
            f.write("time,q_star,u_b,C_f\n")
            for row in zip(t, q, np.full(t.size, 0.7), np.full(t.size, (u_tau / 0.7) ** 2)):
                f.write(",".join(f"{v:.9g}" for v in row) + "\n")
        runs.append(run)
    return runs


def test_analyse_two_synthetic_runs(tmp_path):
    """Two runs of one configuration (different u_tau): one joined series, the window
    holds the last half, and the metrics carry tau* and u_tau / w_s of each run."""
    runs = _synthetic_runs(tmp_path, np.random.default_rng(5))
    metrics = analyse(runs, tmp_path / "out", discard=0.5)
    first, second = metrics["runs"]
    assert first["window"][0] == pytest.approx(1.998, abs=0.003)
    assert first["q_star"]["mean"] == pytest.approx(1.0, abs=0.01)
    assert second["q_star"]["mean"] == pytest.approx(2.0, abs=0.01)
    assert first["q_star"]["standard_error"] < 0.01
    assert first["shields"] == pytest.approx(0.03 ** 2 / (1.65 * 9.81 * 5e-4), rel=1e-3)
    assert second["u_tau_over_ws"] == pytest.approx(0.05 / 0.057)
    for name in ("q_star_shields.png", "friction_coefficient.png", "q_star_time.png"):
        assert (tmp_path / "out" / name).stat().st_size > 0
    assert json.loads((tmp_path / "out" / "metrics.json").read_text())["runs"][1]["C_f"][
        "mean"] == pytest.approx((0.05 / 0.7) ** 2)


def test_explicit_windows_labels_and_comparison(tmp_path):
    """Per-run windows replace the discarded fraction (a window inside the q* = 5 start
    gives 5, one past the end is cut to the last sample), labels are kept, and an earlier
    metrics.json is drawn beside the runs; a window beyond a run is refused."""
    runs = _synthetic_runs(tmp_path, np.random.default_rng(6))
    analyse(runs, tmp_path / "before", discard=0.5)
    metrics = analyse(runs, tmp_path / "out", windows=[(0.5, 1.5), (3.0, 99.0)],
                      labels=["full depth", "full depth"],
                      compare=[("before", tmp_path / "before" / "metrics.json")])
    first, second = metrics["runs"]
    assert first["q_star"]["mean"] == pytest.approx(5.0, abs=0.01)
    assert first["window"] == [0.5, 1.5] and first["samples"] == 251
    assert second["q_star"]["mean"] == pytest.approx(2.0, abs=0.01)
    assert second["window"][1] == pytest.approx(3.996)
    assert [m["label"] for m in metrics["runs"]] == ["full depth"] * 2
    assert metrics["discard_fraction"] is None
    assert metrics["compared_with"][0]["label"] == "before"
    with pytest.raises(ValueError, match="beyond its last sample"):
        analyse(runs, tmp_path / "bad", windows=[(5.0, 6.0), (1.0, 2.0)])
    with pytest.raises(ValueError, match="one per run"):
        analyse(runs, tmp_path / "bad", windows=[(1.0, 2.0)])


def test_a_reduced_run_gives_the_runs_window_statistics(tmp_path):
    """A reduced run (config.toml and the gzip series, ``series_file``) gives the same window
    statistics as the run it was reduced from, to the last bit."""
    import gzip
    import shutil

    run = _synthetic_runs(tmp_path, np.random.default_rng(7))[1]
    reduced = tmp_path / "reduced"
    reduced.mkdir()
    shutil.copy(run / "config.toml", reduced / "config.toml")
    with open(run / "timeseries.csv", "rb") as src, \
            gzip.open(reduced / "timeseries.csv.gz", "wb") as dst:
        dst.write(src.read())
    from_run, from_reduced = analyse([run, reduced], tmp_path / "out", discard=0.5)["runs"]
    for key in ("q_star", "u_b", "C_f", "window", "samples", "shields"):
        assert from_reduced[key] == from_run[key]
