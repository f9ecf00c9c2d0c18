"""Run a particles-in-fluid case through the run loop (``simulation.Simulation``).

``run_case(config, output_dir)`` builds the case's stepping model
(``cases.particles_in_fluid.model.build_particles_in_fluid``: free particles, a sphere
bouncing on a wall, or a prescribed oscillation) and runs it with :class:`ParticlesInFluidSimulation`,
the run loop of every case: schedules in steps, checkpoints (``--restart`` continues to the
bit), signals and instabilities end the run with a checkpoint, progress lines.

Run directory: ``config.toml`` (resolved config), ``versions.json``, ``timeseries.csv``
(particle 0: time, step, velocity components, the force terms [N], Re = |U| d / nu),
``checkpoint.npz``, ``summary.png`` and ``summary.json``.
"""

from __future__ import annotations

import json
import sys
import time as _time
from pathlib import Path

from grainflow.cases.particles_in_fluid.model import (MOTION_STEPS_PER_PERIOD,
                                                      STEPS_PER_RESPONSE_TIME, RunFinished,
                                                      build_particles_in_fluid, mode,
                                                      resolve_dt, summary_line)
from grainflow.errors import ConfigError
from grainflow.io.rundir import atomic_write_text
from grainflow.simulation.simulation import RunStopped, Simulation, check_run_directory


class ParticlesInFluidSimulation(Simulation):
    """``Simulation`` that also ends where the model reaches its own end (``finished``: the
    second wall contact of a bouncing sphere with ``wall.stop_at_second_contact``).

    The run then ends as at its end time: the last row of the time series (when the step is
    not on its schedule), the checkpoint, summary.json (``completed`` true) and the plot.
    Parameters as :class:`grainflow.simulation.simulation.Simulation`; a restart of a run
    that had reached its own end is refused (ConfigError). ``stop_reason`` is then
    ``"finished"``.
    """

    def __init__(self, config, output_dir, model, info=None, restart=False, progress=True,
                 stream=None, overwrite=True):
        super().__init__(config, output_dir, model, info, restart=restart, progress=progress,
                         stream=stream, overwrite=overwrite)
        if restart and getattr(model, "finished", False):
            raise ConfigError(f"--restart: the run in {self.output} reached its own end at "
                              f"t = {model.time:.6g} s (step {model.step_count}: the second "
                              f"wall contact) already; nothing to continue")

    def run(self, stop_time=None, wall_limit=None, steps=None):
        """Step to ``time.end_time`` (or ``stop_time``, ``wall_limit``, ``steps``: see
        ``Simulation.run``, or the model's own end); returns the summary dict."""
        model = self.model
        start_wall, start_step = _time.perf_counter(), model.step_count
        try:
            return super().run(stop_time=stop_time, wall_limit=wall_limit, steps=steps)
        except RunFinished:
            pass
        # the model's own end: close the run there, as at its end time
        self.end_step = model.step_count
        summary = super().run()
        self.stop_reason = "finished"
        wall = _time.perf_counter() - start_wall
        steps = model.step_count - start_step
        work, unit = self.work_per_step()
        summary.update({"wall_time": wall, "steps_this_run": steps,
                        f"{unit.replace('-', '_')}_per_second":
                            work * steps / wall if wall > 0 else 0.0})
        try:
            atomic_write_text(self.output / "summary.json", json.dumps(summary, indent=2))
        except OSError as exc:
            raise RunStopped(f"run stopped at t = {model.time:.6g} s (step "
                             f"{model.step_count}): cannot write the summary "
                             f"{exc.filename or self.output / 'summary.json'}: "
                             f"{exc.strerror or exc}; the checkpoint {self.checkpoint_path} "
                             f"holds the end of the run", 1) from None
        return summary


def build_simulation(config, output_dir, restart=False, progress=True, stream=None,
                     overwrite=True):
    """The run of a particles-in-fluid case: its model (``build_particles_in_fluid``) in a
    :class:`ParticlesInFluidSimulation`; the run folder is checked before the model is
    built. Arguments as :class:`grainflow.simulation.simulation.Simulation`."""
    check_run_directory(Path(output_dir), restart, overwrite)
    model, info = build_particles_in_fluid(config)
    return ParticlesInFluidSimulation(config, output_dir, model, info, restart=restart,
                                      progress=progress, stream=stream, overwrite=overwrite)


def run_case(config, output_dir, stop_time=None, progress=False, stream=None, restart=False,
             overwrite=True):
    """Run ``config`` (a ParticlesInFluidConfig) into ``output_dir``; returns the summary.

    Parameters
    ----------
    config : grainflow.cases.particles_in_fluid.config.ParticlesInFluidConfig
    output_dir : str or Path
    stop_time : float, optional
        Simulated time [s] to stop at (with a checkpoint) before ``time.end_time``.
    progress : bool
        A first line and the run loop's progress lines on ``stream`` (default stderr).
    restart : bool
        Continue from ``output_dir/checkpoint.npz``.
    overwrite : bool
        Replace an earlier run in ``output_dir`` (else RunDirectoryError).
    """
    sim = build_simulation(config, output_dir, restart=restart, progress=progress,
                           stream=stream, overwrite=overwrite)
    if progress:
        model = sim.model
        print(f"grainflow: {config.name} ({model.mode}), dt = {model.dt:.3g} s, end time "
              f"{config.time.end_time:g} s -> {sim.output}", file=stream or sys.stderr,
              flush=True)
    return sim.run(stop_time=stop_time)


__all__ = ["MOTION_STEPS_PER_PERIOD", "STEPS_PER_RESPONSE_TIME", "ParticlesInFluidSimulation",
           "build_simulation", "mode", "resolve_dt", "run_case", "summary_line"]
