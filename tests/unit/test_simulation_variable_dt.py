"""The run loop (``simulation.Simulation``) with a model without particles whose step varies
(``variable_dt``): schedules in the model's steps, the last step clipped onto the end time,
the stop file, the steps limit and a restart that continues exactly."""

import math

import numpy as np

from grainflow.io.timeseries import read_timeseries
from grainflow.simulation.simulation import RunOutput, RunSettings, RunTime, Simulation


class Decay:
    """du/dt = -u with a step that grows with time (explicit Euler), no particles."""

    COLUMNS = ("step", "time", "dt", "u")
    variable_dt = True

    def __init__(self):
        self.time, self.step_count, self.u = 0.0, 0, 1.0

    @property
    def dt(self):
        return 0.01 * (1.0 + self.time)

    def step(self, until=None):
        dt = self.dt if until is None else min(self.dt, until - self.time)
        self.u -= dt * self.u
        self.time += dt
        self.step_count += 1
        self.last_dt = dt

    def diagnostics(self):
        return {"step": self.step_count, "time": self.time, "dt": self.dt, "u": self.u}

    def state_dict(self):
        return {"scalars": np.array([self.time, self.step_count, self.u])}

    def load_state_dict(self, state):
        t, n, u = state["scalars"]
        self.time, self.step_count, self.u = float(t), int(n), float(u)


def _settings(end_time=1.0, **output):
    return RunSettings(name="decay", kind="toy", time=RunTime(end_time),
                       output=RunOutput(**output))


def test_schedules_in_steps_and_the_last_step_clipped(tmp_path):
    model = Decay()
    sim = Simulation(_settings(timeseries_steps=8), tmp_path / "a", model, progress=False)
    summary = sim.run()
    assert sim.stop_reason == "end_time" and summary["completed"]
    assert abs(model.time - 1.0) < 1e-12
    assert model.last_dt < 0.01 * (2.0 - model.last_dt)  # clipped: less than the full step
    rows = read_timeseries(tmp_path / "a" / "timeseries.csv")
    steps = rows["step"].astype(int).tolist()
    assert model.step_count % 8  # the end off the schedule: a row there too
    assert steps == [0] + list(range(8, model.step_count, 8)) + [model.step_count]
    # without the rows at the ends: the schedule's only
    other = Simulation(_settings(timeseries_steps=8, timeseries_at_ends=False),
                       tmp_path / "b", Decay(), progress=False)
    other.run()
    assert read_timeseries(tmp_path / "b" / "timeseries.csv")["step"].tolist() == steps[1:-1]


def test_stopped_and_restarted_runs_end_where_the_straight_one_does(tmp_path):
    straight = Decay()
    Simulation(_settings(timeseries_steps=3), tmp_path / "s", straight, progress=False).run()
    first = Decay()
    sim = Simulation(_settings(timeseries_steps=3), tmp_path / "r", first, progress=False)
    sim.run(wall_limit=0.0)
    assert sim.stop_reason == "wall_limit" and first.step_count == 1
    sim.run(steps=10)
    assert sim.stop_reason == "steps" and first.step_count == 11
    (tmp_path / "r" / "STOP").touch()
    stopped = Simulation(_settings(timeseries_steps=3, stop_file="STOP"), tmp_path / "r",
                         Decay(), restart=True, progress=False)
    assert not stopped.run()["completed"] and stopped.stop_reason == "stop_file"
    assert stopped.model.step_count == 11  # no step after the stop file
    second = Decay()  # a new process: from the checkpoint (no particle arrays in it)
    Simulation(_settings(timeseries_steps=3), tmp_path / "r", second, restart=True,
               progress=False).run()
    assert (second.time, second.step_count, second.u) == \
        (straight.time, straight.step_count, straight.u)
    a = read_timeseries(tmp_path / "s" / "timeseries.csv")
    b = read_timeseries(tmp_path / "r" / "timeseries.csv")
    for key in a:
        np.testing.assert_array_equal(b[key], a[key])


def test_a_stop_time_before_the_end(tmp_path):
    model = Decay()
    sim = Simulation(_settings(), tmp_path, model, progress=False)
    assert not sim.run(stop_time=0.25)["completed"]
    assert sim.stop_reason == "stop_time" and math.isclose(model.time, 0.25, abs_tol=1e-12)
