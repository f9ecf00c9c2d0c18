"""Channel-flow driver (grainflow.validation.channel_flow) at tiny sizes: exact restart from
its checkpoint (also after a wall limit, the stop file, and from a checkpoint of the driver's
own format), the clipped last step, the laminar Poiseuille steady state."""

import json

import numpy as np
import pytest

from grainflow.validation.channel_flow import (CHECKPOINT, SERIES_NAMES, STOP_FILE,
                                               ChannelConfig, ChannelRun, wall_shear,
                                               write_outputs)


def _tiny(**kw):
    base = dict(nx=8, ny=12, nz=8, stats_start=0.0, stats_window=0.01, stats_every=2,
                series_every=1, progress_every=10 ** 9, checkpoint_seconds=1e9,
                end_time=1e9)
    base.update(kw)
    return ChannelConfig(**base)


def test_checkpoint_restart_continues_bit_for_bit(tmp_path):
    steps = 8
    straight = ChannelRun(tmp_path / "straight", _tiny(), progress=False)
    assert straight.advance(steps=steps) == "steps"
    split = ChannelRun(tmp_path / "split", _tiny(), progress=False)
    split.advance(steps=steps // 2)
    assert (tmp_path / "split" / CHECKPOINT).exists()
    resumed = ChannelRun(tmp_path / "split", progress=False)  # a new process would do this
    assert resumed.resumed and resumed.solver.steps == steps // 2
    resumed.advance(steps=steps - steps // 2)
    a, b = straight.solver, resumed.solver
    assert b.steps == a.steps == steps
    assert b.time == a.time
    np.testing.assert_array_equal(b.velocity.data, a.velocity.data)
    np.testing.assert_array_equal(b.pressure, a.pressure)
    for fa, fb in zip(a.face_velocity, b.face_velocity):
        np.testing.assert_array_equal(fb, fa)
    np.testing.assert_array_equal(resumed.stats, straight.stats)
    # the last series column is wall time
    np.testing.assert_array_equal(np.array(resumed.series)[:, :-1],
                                  np.array(straight.series)[:, :-1])
    assert np.all(np.isfinite(a.velocity.data))


def test_laminar_poiseuille_steady_state(tmp_path):
    # nu = 1 (re_tau = 1), body force G = 1, h = 1: u = G y (2h - y) / (2 nu),
    # u_max = G h^2 / (2 nu) = 1.5 U_b, wall shear nu du/dy = G h at each wall
    # dt: with dt = 0.05 the stiffest wall-normal modes (diffusion number nu dt / dy^2 ~ 250)
    # ring under Crank-Nicolson (amplification ~ -1) and the wall shear alternates by
    # +-0.3 % from step to step at t = 8; dt = 0.01 damps them to 1e-9
    cfg = _tiny(nx=4, ny=31, nz=4, re_tau=1.0, les=None, initial="rest", dt_max=0.01,
                end_time=8.0, stats_every=10 ** 9, series_every=10 ** 9)
    run = ChannelRun(tmp_path / "laminar", cfg, progress=False)
    assert run.advance() == "end_time"
    s = run.solver
    u = s.velocity.interior[0]
    assert np.max(np.abs(u - u[:1, :, :1])) < 1e-10  # uniform in x and z
    u_max = float(u[0, cfg.ny // 2, 0])  # odd ny, symmetric tanh: a centre at y = h
    # second-order error of the stretched grid: 1.6 % at ny = 15, 0.38 % at ny = 31
    assert abs(u_max - 0.5) < 0.01 * 0.5
    ub = s.bulk_velocity(0)
    assert abs(u_max / ub - 1.5) < 0.01 * 1.5
    lower, upper = wall_shear(s)
    assert abs(lower - 1.0) < 1e-3 and abs(upper - 1.0) < 1e-3  # steady: force balance
    np.testing.assert_allclose(s.velocity.interior[1:], 0.0, atol=1e-10)


def test_outputs_from_a_short_run(tmp_path):
    run = ChannelRun(tmp_path / "run", _tiny(), progress=False)
    run.advance(steps=6)
    metrics = write_outputs(run, tmp_path / "out", "test")
    saved = json.loads((tmp_path / "out" / "metrics.json").read_text())
    assert saved["samples"] == metrics["samples"] == 3
    assert saved["statistically_converged"] is False
    for name in ("uplus_yplus.png", "rms_profiles.png", "README.md", "profiles.csv"):
        assert (tmp_path / "out" / name).exists()
    assert np.isfinite(saved["bulk_velocity"]) and saved["bulk_velocity"] > 0


def _wall_force(grid, nu_e, u):
    """x-force of the two walls on the fluid per unit density, ``-sum_faces a nu_e,f u_1 /
    y_1`` for the streamwise velocity ``u``, with the face viscosity of the implicit
    wall-normal solve: ``nu_e = nu + nu_t`` of the wall cell (its zero-gradient ghost copies
    it)."""
    area = np.outer(grid.widths[0], grid.widths[2])
    y = grid.centers[1]
    lower = nu_e[:, 0, :] * u[:, 0, :] / (y[0] - grid.faces[1][0])
    upper = nu_e[:, -1, :] * u[:, -1, :] / (grid.faces[1][-1] - y[-1])
    return -float(np.sum((lower + upper) * area))


@pytest.mark.parametrize("les, tolerance", [(None, 5e-12), ("dynamic-smagorinsky", 2e-4)])
def test_turbulent_channel_momentum_budget_per_step(tmp_path, les, tolerance):
    # x-momentum of a turbulent start on a 16 x 24 x 16 channel over 300 steps: per step
    # sum V du = dt (beta V + wall force), the wall force Crank-Nicolson averaged with the
    # eddy viscosity of the step (computed from its start). Convection and pressure are
    # conservative (zero wall flux, periodic x and z), so without a model the budget closes to
    # round-off; with the dynamic model the explicit transpose stress d/dy(nu_t dv/dx) of
    # central cell gradients does not telescope on the stretched y grid.
    # Measured (worst step, relative to the step's body-force impulse): 5.0e-13 (no model),
    # 2.6e-5 (dynamic); bounds 10 x and 8 x these.
    cfg = _tiny(nx=16, ny=24, nz=16, les=les, series_every=10 ** 9)
    run = ChannelRun(tmp_path / "budget", cfg, progress=False)
    s = run.solver
    vol = s.grid.cell_volumes
    worst = 0.0
    for _ in range(300):
        u0 = s.velocity.interior[0].copy()
        dt = run.dt()
        s.step(dt)
        nu_e = s.nu + (s.eddy_viscosity if les else np.zeros(s.grid.shape))
        before = _wall_force(s.grid, nu_e, u0)
        after = _wall_force(s.grid, nu_e, s.velocity.interior[0])
        impulse = dt * cfg.body_force * float(np.sum(vol))
        residual = float(np.sum((s.velocity.interior[0] - u0) * vol)) \
            - (impulse + 0.5 * dt * (before + after))
        worst = max(worst, abs(residual) / impulse)
    assert np.isfinite(worst) and worst < tolerance, f"momentum budget residual {worst:.2e}"



def test_stored_record_gives_the_run_statistics_and_the_study(tmp_path):
    from grainflow.validation.channel_flow import StoredRun, dns_profiles, write_study

    run = ChannelRun(tmp_path / "run", _tiny(), progress=False)
    run.advance(steps=10)
    path = run.export_record(tmp_path / "records" / "tiny.npz", series_stride=1)
    stored = StoredRun(path)
    a, pa = run.statistics()
    b, pb = stored.statistics()
    assert a == b
    for key in pa:
        np.testing.assert_array_equal(pa[key], pb[key])
    result = write_study([path], tmp_path / "study")
    assert (tmp_path / "study" / "study.md").exists()
    m = result["records"]["tiny"]
    dns = dns_profiles()
    # the comparison is against the packaged DNS file: U_b+ = 15.68, C_f = 2 / U_b+^2
    assert abs(dns["bulk_velocity"] - 15.68) < 0.01
    assert dns["cf"] == 2.0 / dns["bulk_velocity"] ** 2
    assert m["cf_error_dns"] == m["cf_nominal"] / dns["cf"] - 1.0


def _same_run(a, b):
    """The states, statistics and series (but the wall seconds) of two runs are equal."""
    sa, sb = a.solver, b.solver
    assert sb.steps == sa.steps and sb.time == sa.time
    np.testing.assert_array_equal(sb.velocity.data, sa.velocity.data)
    np.testing.assert_array_equal(sb.pressure, sa.pressure)
    for fa, fb in zip(sa.face_velocity, sb.face_velocity):
        np.testing.assert_array_equal(fb, fa)
    np.testing.assert_array_equal(b.stats, a.stats)
    np.testing.assert_array_equal(b.samples, a.samples)
    np.testing.assert_array_equal(np.array(b.series)[:, :-1], np.array(a.series)[:, :-1])


def _csv_without_wall(path):
    return [line.rsplit(",", 1)[0] for line in path.read_text().splitlines()]


def test_restart_after_a_wall_limit_and_the_stop_file_is_the_straight_run(tmp_path):
    # the end time is no multiple of the CFL steps: the last step is clipped onto it
    cfg = _tiny(end_time=0.1789)
    straight = ChannelRun(tmp_path / "straight", cfg, progress=False)
    assert straight.advance() == "end_time"
    assert abs(straight.time - cfg.end_time) < 1e-12
    dts = np.array(straight.series)[:, 2]
    assert straight.steps > 10 and dts[:-1].min() < dts[:-1].max()  # a varying CFL step
    assert dts[-1] < dts[:-1].min()  # and the last one clipped
    split = ChannelRun(tmp_path / "split", _tiny(end_time=0.1789), progress=False)
    assert split.advance(wall_limit=0.0) == "wall_limit" and split.steps == 1
    split = ChannelRun(tmp_path / "split", progress=False)  # a new process would do this
    assert split.resumed and split.steps == 1
    assert split.advance(steps=4) == "steps" and split.steps == 5
    (tmp_path / "split" / STOP_FILE).touch()  # the stop file: no step taken
    split = ChannelRun(tmp_path / "split", progress=False)
    assert split.advance() == "stop requested" and split.steps == 5
    (tmp_path / "split" / STOP_FILE).unlink()
    split = ChannelRun(tmp_path / "split", progress=False)
    assert split.advance() == "end_time"
    _same_run(straight, split)
    # timeseries.csv holds the series: the same rows as the straight run's
    rows = _csv_without_wall(tmp_path / "split" / "timeseries.csv")
    assert rows == _csv_without_wall(tmp_path / "straight" / "timeseries.csv")
    assert rows[0] == ",".join(SERIES_NAMES[:-1]) and len(rows) == 1 + len(straight.series)
    summary = json.loads((tmp_path / "split" / "summary.json").read_text())
    assert summary["completed"] and summary["step"] == straight.steps


def test_a_checkpoint_of_the_own_format_resumes(tmp_path):
    # a run folder of a checkpoint without the run loop's entries (config_toml, fingerprint),
    # as the channel driver wrote before it ran through Simulation, continues bit for bit
    straight = ChannelRun(tmp_path / "straight", _tiny(), progress=False)
    straight.advance(steps=6)
    split = ChannelRun(tmp_path / "split", _tiny(), progress=False)
    split.advance(steps=3)
    path = tmp_path / "split" / CHECKPOINT
    with np.load(path) as data:
        own = {k: data[k] for k in data.files if k not in ("config_toml", "fingerprint")}
    np.savez(path, **own)
    for name in ("config.toml", "versions.json", "summary.json"):
        (tmp_path / "split" / name).unlink()
    resumed = ChannelRun(tmp_path / "split", progress=False)
    assert resumed.resumed and resumed.steps == 3
    assert not (tmp_path / "split" / "config.toml").exists()  # reading writes nothing
    resumed.advance(steps=3)
    _same_run(straight, resumed)
    assert (tmp_path / "split" / "config.toml").exists()
