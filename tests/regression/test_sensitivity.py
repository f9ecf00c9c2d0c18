"""Sensitivity driver (cases.sediment_channel.sensitivity; issue 6, chapter 5) on the small CI
channel of test_sediment_channel: restart from a reference checkpoint with one contact parameter
changed.

* the restarted reference (parameter unchanged) reproduces the reference run's own
  continuation (``Simulation`` restart) bit for bit: every state array and q*;
* a changed friction / restitution coefficient is in the rebuilt model's DEM pair table, the
  state is the reference's at the restart, and the run diverges from the reference;
* a 10x stiffer contact raises the sub-steps so dt_p <= t_c / steps_per_collision with the same
  fluid step;
* the table has finite means and standard deviations; the CLI writes table, series, figure.
"""

import math
import shutil

import numpy as np
import pytest

from grainflow.cases.sediment_channel import sensitivity as sens
from grainflow.dem import soft_sphere as ss
from grainflow.io.timeseries import read_timeseries
from grainflow.cases import build_simulation
from sediment_helpers import small_channel

T1 = 0.0064  # reference checkpoint after 40 fluid steps of 1.6e-4 s
WINDOW = 0.0032  # 20 fluid steps


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    path = tmp_path_factory.mktemp("sens_ref")
    build_simulation(small_channel(end_time=T1 + WINDOW), path, progress=False).run(stop_time=T1)
    keep = tmp_path_factory.mktemp("sens_ckpt") / "checkpoint.npz"
    shutil.copy(path / "checkpoint.npz", keep)  # the continuation below overwrites it
    return path, keep


def test_unchanged_parameter_reproduces_the_reference_continuation(reference):
    path, ckpt = reference
    model, _, config = sens.restart_model(path, "friction", 0.6, checkpoint=ckpt)
    assert model.steps == 40
    series = sens.run_window(model, 20, every=1)
    cont = build_simulation(small_channel(end_time=T1 + WINDOW), path, restart=True,
                            progress=False)
    cont.run()
    assert cont.model.steps == model.steps == 60
    a, b = model.state_dict(), cont.model.state_dict()
    assert set(a) == set(b)
    for k in a:
        assert np.array_equal(a[k], b[k]), k
    end = cont.model.extra_diagnostics(cont.model)
    assert series["q_star"][-1] == end["q_star"] and series["u_b"][-1] == end["u_b"]
    ts = read_timeseries(path / "timeseries.csv")  # every 10 steps, printed to 9 digits
    for step in (50, 60):
        i = int(np.flatnonzero(ts["step"] == step)[0])
        j = int(np.flatnonzero(series["step"] == step)[0])
        assert series["q_star"][j] == pytest.approx(ts["q_star"][i], rel=1e-8, abs=0)
        assert series["u_b"][j] == pytest.approx(ts["u_b"][i], rel=1e-8, abs=0)


def test_changed_parameters_are_in_the_pair_table(reference):
    path, ckpt = reference
    state, _ = sens.reference_state(path, ckpt)
    ref, ref_info, _ = sens.restart_model(path, "friction", 0.6, checkpoint=ckpt)
    spc = ref_info["collision_time"] / ref.dem.dt
    for parameter, value in (("friction", 0.25), ("restitution", 0.6)):
        model, info, config = sens.restart_model(path, parameter, value, checkpoint=ckpt)
        assert model.dem.table[0, 0, sens.PARAMETERS[parameter][1]] == value
        assert np.array_equal(model.dem.particles.position, state["particles.position"])
        assert model.dem.dt <= info["collision_time"] / spc * (1 + 1e-12)
        assert model.dt == pytest.approx(ref.dt, rel=1e-12)
    # friction leaves t_c alone; less damping (e 0.01 -> 0.6) shortens the damped t_c
    # (pi / sqrt(k/m* (1 - alpha^2/4))): more sub-steps
    assert model.substeps > 10
    assert sens.restart_model(path, "friction", 0.25, checkpoint=ckpt)[0].substeps == 10
    assert ref.dem.table[0, 0, ss.P_FRICTION] == 0.6
    # damping follows the restitution: a different damping factor
    assert model.dem.table[0, 0, ss.P_DAMPING_FACTOR] != ref.dem.table[0, 0, ss.P_DAMPING_FACTOR]


def test_stiffer_contacts_raise_the_substeps(reference):
    path, ckpt = reference
    ref, ref_info, _ = sens.restart_model(path, "stiffness", 100.0, checkpoint=ckpt)
    model, info, config = sens.restart_model(path, "stiffness", 1000.0, checkpoint=ckpt)
    assert model.dem.table[0, 0, ss.P_NORMAL_STIFFNESS] == 1000.0
    assert model.dem.table[0, 0, ss.P_TANGENTIAL_STIFFNESS] == 1000.0  # follows k_n
    spc = ref_info["collision_time"] / ref.dem.dt  # the reference's resolution, 10.25
    assert info["collision_time"] == pytest.approx(ref_info["collision_time"] / math.sqrt(10),
                                                   rel=0.02)
    assert model.dem.dt <= info["collision_time"] / spc * (1 + 1e-12)
    assert model.substeps == math.ceil(ref.dt * spc / info["collision_time"] - 1e-9) > 10
    assert model.dt == pytest.approx(ref.dt, rel=1e-12)
    soft, _, _ = sens.restart_model(path, "stiffness", 10.0, checkpoint=ckpt)
    assert soft.substeps == 10 and soft.dem.dt == ref.dem.dt


def test_table_and_cli(reference, tmp_path):
    path, ckpt = reference
    out = tmp_path / "sens"
    sens.main([str(path), "--parameter", "friction", "--values", "0.25,0.01", "--window",
               "0.0016", "--output", str(out), "--checkpoint", str(ckpt)])
    import csv

    with open(out / "sensitivity_friction.csv") as handle:
        rows = list(csv.DictReader(handle))
    assert [float(r["value"]) for r in rows] == [0.6, 0.25, 0.01]
    for r in rows:
        assert float(r["pair_table_value"]) == float(r["value"])
        assert int(r["samples"]) == 10
        for k in ("q_star", "u_b", "C_f"):
            assert math.isfinite(float(r[f"mean_{k}"])) and math.isfinite(float(r[f"std_{k}"]))
            assert float(r[f"std_{k}"]) >= 0.0
    assert float(rows[0]["change_q_star_pct"]) == 0.0
    assert float(rows[1]["mean_q_star"]) != float(rows[0]["mean_q_star"])
    assert (out / "sensitivity_friction.png").exists()
    assert (out / "series_friction_0.25.csv").exists()


def test_run_directories_resume_and_reproduce_the_continuations(reference, tmp_path):
    """Resumable mode: the reference value's run directory reproduces the reference run's
    own continuation row for row; a value interrupted half-way and continued by running the
    study again ends in the state of an uninterrupted in-process run, bit for bit; a third
    call runs nothing and gives the same table."""
    path, ckpt = reference
    state, toml = sens.reference_state(path, ckpt)
    cont = tmp_path / "continuation"
    cont.mkdir()
    shutil.copy(ckpt, cont / "checkpoint.npz")
    build_simulation(small_channel(end_time=T1 + WINDOW), cont, restart=True, progress=False).run()
    out = tmp_path / "dirs"
    half = sens.value_directory(out, "friction", 0.25)
    config = sens.prepare_value_directory(half, sens.modified_config(toml, "friction", 0.25)[0],
                                          state, T1 + WINDOW)
    build_simulation(config, half, restart=True, progress=False).run(stop_time=T1 + WINDOW / 2)
    assert read_timeseries(half / "timeseries.csv")["step"].tolist() == [50]

    first = sens.run_sensitivity(path, "friction", [0.25], WINDOW, out, checkpoint=ckpt,
                                 run_dirs=True)
    ref_ts = read_timeseries(sens.reference_directory(out) / "timeseries.csv")
    cont_ts = read_timeseries(cont / "timeseries.csv")
    assert ref_ts["step"].tolist() == [50, 60]
    for k in ("q_star", "u_b", "C_f"):
        keep = np.isin(cont_ts["step"], ref_ts["step"])
        assert np.array_equal(ref_ts[k], cont_ts[k][keep]), k
    model, _, _ = sens.restart_model(path, "friction", 0.25, checkpoint=ckpt)
    sens.run_window(model, 20)
    resumed, _ = sens.reference_state(half)
    final = model.state_dict()
    valid = np.arange(final["neighbors"].shape[1]) < final["neighbor_count"][:, None]
    for k, v in final.items():  # neighbour-list slots past each particle's count (and
        # their springs) are scratch
        rows = k in ("neighbors", "history")
        assert np.array_equal(resumed[k][valid] if rows else resumed[k],
                              v[valid] if rows else v), k
    rows = {r["value"]: r for r in first["rows"]}
    assert rows[0.6]["mean_q_star"] == pytest.approx(np.mean(ref_ts["q_star"]), rel=1e-12)
    assert rows[0.25]["pair_table_value"] == 0.25 and rows[0.25]["samples"] == 2
    assert (out / "sensitivity_friction.csv").exists()

    again = sens.run_sensitivity(path, "friction", [0.25], WINDOW, out, checkpoint=ckpt,
                                 run_dirs=True)
    assert [r["mean_q_star"] for r in again["rows"]] == [r["mean_q_star"] for r in first["rows"]]
    assert read_timeseries(half / "timeseries.csv")["step"].tolist() == [50, 60]
    # another parameter's study in the same directory finds the reference run finished
    other = sens.run_sensitivity(path, "restitution", [], WINDOW, out, checkpoint=ckpt,
                                 run_dirs=True)
    assert [r["reference"] for r in other["rows"]] == [True]
    assert other["rows"][0]["mean_q_star"] == rows[0.6]["mean_q_star"]
    assert not sens.value_directory(out, "restitution", 0.01).exists()
    assert read_timeseries(sens.reference_directory(out) / "timeseries.csv")["step"].tolist() \
        == [50, 60]
