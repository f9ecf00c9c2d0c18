"""The run loop: schedules, outputs, progress, checkpoints, signals and instabilities.

Schedules are in steps (``round(interval / dt)``), so a run restarted from a checkpoint
writes exactly the rows and snapshots the uninterrupted run would. The end (``time.end_time``,
``stop_time``) is counted in steps from the checkpoint's time, so a restart may change the step
(``--restart --set time.dt=...`` after a CFL stop): it then ends at the same simulated
time, the steps after the checkpoint numbered on from the checkpoint's step.

A model whose step varies (``variable_dt = True``: a CFL-adapted fluid step) has its
schedules given in its own steps (``output.timeseries_steps``, ``snapshot_steps``,
``checkpoint_steps``) and its end tested by time: it steps with ``step(until)``, which clips
the last step so that the run ends at the end time (:class:`RunSettings` is the
configuration of such a model that is not a case).

Run directory layout::

    config.toml        resolved configuration (rerun with ``grainflow run config.toml``)
    versions.json      package versions, platform, git revision
    timeseries.csv     scalar diagnostics every output.timeseries_interval
    contact_trace.csv  force of the output.contact_trace contacts while they touch
    particles.h5/.xdmf particle snapshots (open the .xdmf in ParaView)
    checkpoint.npz     latest checkpoint (atomic); ``grainflow run ... --restart`` continues
    summary.png        time-series plot;  summary.json  final figures
"""

import dataclasses
import json
import math
import signal
import sys
import time as _time
import tomllib
from pathlib import Path

import numpy as np

from grainflow.dem.columns import DEM_COLUMNS
from grainflow.dem.contact_trace import COLUMNS as TRACE_COLUMNS, ContactTrace
from grainflow.dem.insertion import packing_fraction, vertical_axis
from grainflow.errors import ConfigError, InstabilityError
from grainflow.io.case_text import to_toml
from grainflow.io.fields import FieldWriter
from grainflow.io.plots import coupled_panels, summary_plot, void_fraction_frames
from grainflow.io.rundir import atomic_write_text, clear_run, collect_versions, \
    existing_run_files, prepare_run_directory
from grainflow.io.snapshots import SnapshotWriter
from grainflow.io.timeseries import TimeSeriesWriter
from grainflow.simulation.checkpoint import CheckpointError, case_fingerprint, \
    fingerprint_differences, fingerprint_from_checkpoint, load_checkpoint, save_checkpoint

COLUMNS = DEM_COLUMNS

#: a variable-dt model has reached a time once its own time is within this of it [s]
END_TOLERANCE = 1e-12


@dataclasses.dataclass
class RunTime:
    """The ``time`` table of :class:`RunSettings`: the end time of the run [s]."""

    end_time: float


@dataclasses.dataclass
class RunOutput:
    """The ``output`` table of :class:`RunSettings`; schedules in the model's steps.

    Parameters
    ----------
    timeseries_steps : int
        A row of ``timeseries.csv`` every this many steps.
    timeseries_at_ends : bool
        Also a row at step 0 and at the end of the run (off: the schedule's rows only).
    checkpoint_steps : int
        A checkpoint every this many steps (0: none on a step schedule).
    checkpoint_first_wall, checkpoint_wall_interval : float
        The first checkpoint after this much wall time spent stepping, then one every
        ``checkpoint_wall_interval`` [s].
    progress_interval : float
        A progress line every this much wall time [s].
    stop_file : str or None
        The run stops with a checkpoint (``completed`` false) before the next step once a
        file of this name is in the run folder.
    plot : bool
        The model's ``plot`` at the end.
    """

    timeseries_steps: int = 1
    timeseries_at_ends: bool = True
    checkpoint_steps: int = 0
    checkpoint_first_wall: float = 300.0
    checkpoint_wall_interval: float = 300.0
    progress_interval: float = 10.0
    stop_file: str | None = None
    plot: bool = False


@dataclasses.dataclass
class RunSettings:
    """What :class:`Simulation` reads of a configuration, for a model that is no case
    (``grainflow.cases``): the name and kind (in the checkpoint's fingerprint), the end, the
    output schedules, and the model's own parameters (a dataclass; written to config.toml).

    Parameters
    ----------
    name : str
        The run's name (summary.json's ``case``).
    kind : str
        The kind of model.
    time : RunTime
    output : RunOutput
    model : dataclass instance
        The model's own configuration, for config.toml only.
    """

    name: str
    kind: str
    time: RunTime
    output: RunOutput
    model: object = None


class RunDirectoryError(ConfigError):
    """The run folder cannot take this run (a file, or an earlier run without overwrite)."""


def check_run_directory(output, restart=False, overwrite=True, restartable=True):
    """Raise RunDirectoryError (or CheckpointError) before any work when ``output`` cannot
    take the run: a file; an earlier run's folder unless ``overwrite`` or ``restart``; a
    restart without a checkpoint."""
    output = Path(output)
    if output.exists() and not output.is_dir():
        raise RunDirectoryError(f"run folder {output} exists and is a file, not a folder; "
                                f"choose another --output")
    if restart:
        if not (output / "checkpoint.npz").exists():
            raise CheckpointError(f"--restart: no checkpoint at {output / 'checkpoint.npz'}"
                                  f" (run without --restart to start the case)")
        return
    found = existing_run_files(output)
    if found and not overwrite:
        raise RunDirectoryError(
            f"run folder {output} already holds a run ({', '.join(found[:4])}"
            f"{', ...' if len(found) > 4 else ''}); "
            + ("continue it with --restart, replace it" if restartable else "replace it")
            + " with --overwrite, or choose another --output")


def check_run_directory_once(output, restart=False, overwrite=True, comm=None):
    """``check_run_directory`` on the root rank of ``comm`` alone, its refusal raised on
    every rank (the root writes the folder: a later rank would find the root's own files);
    without ``comm`` (one process) the plain check."""
    if comm is None or comm.size == 1:
        check_run_directory(output, restart, overwrite)
        return
    refusal = None
    if comm.rank == 0:
        try:
            check_run_directory(output, restart, overwrite)
        except ConfigError as exc:
            refusal = exc
    refusal = comm.bcast(refusal, root=0)
    if refusal is not None:
        raise refusal


class RunStopped(RuntimeError):
    """A run ended early (signal or instability) after writing a checkpoint."""

    def __init__(self, message, exit_code):
        super().__init__(message)
        self.exit_code = exit_code


def _format_duration(seconds):
    if not math.isfinite(seconds):
        return "?"
    seconds = int(seconds)
    if seconds >= 3600:
        return f"{seconds // 3600}h{seconds % 3600 // 60:02d}m"
    if seconds >= 60:
        return f"{seconds // 60}m{seconds % 60:02d}s"
    return f"{seconds}s"


class Simulation:
    """A run of a built model with its output directory: the run loop of every DEM and coupled
    case.

    ``grainflow.cases.build_simulation(config, output_dir, ...)`` builds the model of a case
    configuration and returns its Simulation; this class itself knows the model only through
    its public face:

    required
        ``step()`` (one step; raises ``InstabilityError`` when the run goes unstable),
        ``dt`` [s], ``time`` [s], ``step_count``, ``diagnostics()`` (a dict, one row of
        ``timeseries.csv``), ``state_dict()`` / ``load_state_dict(state)`` (the checkpoint's
        arrays).
    optional
        ``COLUMNS`` (the time-series columns; default the DEM ones), ``particles`` (a
        ``dem.particles.Particles``: snapshots to particles.h5, the packing fraction in the
        summary), ``flow`` and ``fluid_fields()`` (fields to fluid.h5), ``substeps``,
        ``timers``, ``work_per_step()`` (``(count, unit)`` of the progress rate; default the
        particles times the sub-steps, "particle-steps"), ``summary_figures()`` (a dict added
        to summary.json), ``summary_line(summary, output)`` (the line printed at the end),
        ``plot(output_dir, title)`` (the summary plot, instead of the default time-series
        panels), ``progress_text()`` (appended to each progress line).
    on ranks
        ``comm`` (the ranks' communicator), ``is_root`` (the rank that writes the run folder
        and prints), ``particle_count`` (every rank's particles), ``agree(flags)`` (the
        run loop's decisions as every rank takes them), ``run_environment()`` (versions.json
        entries), ``snapshot_arrays()`` (every particle by ident on the root); the
        diagnostics, ``fluid_fields()`` and ``state_dict()`` are then collective, the whole
        domain's on the root rank (``dem.distributed.DistributedDEM``,
        ``coupling.coupled.CoupledModel`` on ranks).
    variable dt
        ``variable_dt = True``: the step varies (``dt`` is the next one); the model steps
        with ``step(until)``, ``until`` [s] the time the step may not pass (the last step of
        the run clipped to end on it); the schedules are in the model's steps
        (``output.timeseries_steps``, ``snapshot_steps``, ``checkpoint_steps``) and the run
        has reached a time ``t`` once ``time >= t - END_TOLERANCE``.

    A model without particles writes and reads its checkpoint without particle arrays; one
    written by the model's own code before it ran here (no ``config_toml``, no fingerprint)
    is continued without the fingerprint check.

    Parameters
    ----------
    config : CaseConfig, CoupledCaseConfig or RunSettings
        The case (``grainflow.config``, ``grainflow.cases.coupled_config``) or the settings
        of another model: its ``time`` and ``output`` tables give the end and the schedules.
    output_dir : str or Path
    model : DEMModel, CoupledModel or a model with the face above
        The built model (``grainflow.cases.build``).
    info : dict, optional
        The builder's notes: ``warnings`` (printed with the progress), ``pour`` (the poured
        bed's settling figures).
    restart : bool
        Continue from ``output_dir/checkpoint.npz``.
    progress : bool
        Print progress lines to ``stream`` (default stderr).

    Attributes
    ----------
    stop_reason : str or None
        Why the last ``run`` returned: ``"end_time"``, ``"stop_time"``, ``"steps"``,
        ``"wall_limit"`` or ``"stop_file"``.
    """

    def __init__(self, config, output_dir, model, info=None, restart=False, progress=True,
                 stream=None, overwrite=True):
        self.config = config
        self.output = Path(output_dir)
        #: the rank that writes the run folder and prints (every rank of a decomposed model
        #: steps, and takes part in every collective call of the model: diagnostics,
        #: snapshots, checkpoints)
        self.root = bool(getattr(model, "is_root", True))
        self.progress = progress and self.root
        progress = self.progress
        self.stream = stream or sys.stderr
        # before any work: a run folder that cannot take the run ends it here
        check_run_directory_once(self.output, restart, overwrite, getattr(model, "comm", None))
        self.model, self.info = model, dict(info or {})
        if progress:
            for warning in self.info.get("warnings", []):
                print(f"warning: {warning}", file=self.stream, flush=True)
            pour = self.info.get("pour")
            if pour is not None:
                print(f"poured bed: settled for {pour['steps']} DEM steps; before it was put "
                      f"at rest its fastest particle moved at {pour['max_speed']:.3g} m/s, "
                      f"kinetic energy {pour['kinetic_energy']:.3g} J; bed top at "
                      f"{pour['bed_top']:.4g} m", file=self.stream, flush=True)
        self.resolved_toml = to_toml(config)
        flow = getattr(self.model, "flow", None)
        particles = getattr(self.model, "particles", None)
        self.has_particles = particles is not None or hasattr(self.model, "snapshot_arrays")
        #: the whole domain's fluid grid (on ranks the solver steps a block of it)
        self.fluid_grid = None if flow is None else getattr(flow, "whole_grid", flow.grid)
        self.fingerprint = case_fingerprint(tomllib.loads(self.resolved_toml),
                                            self._particle_count(), self.fluid_grid)
        self.checkpoint_path = self.output / "checkpoint.npz"
        self.checkpoint_time = None  # simulated time of the last good checkpoint
        if restart:
            self._load_checkpoint()
        elif self.root:
            if existing_run_files(self.output):
                clear_run(self.output)  # overwrite: the old run's files, nothing else
            prepare_run_directory(self.output, self.resolved_toml)
        environment = self.model.run_environment() \
            if hasattr(self.model, "run_environment") else {}
        if self.root and environment:
            self._record_environment(environment)
        out = config.output
        self.variable_dt = bool(getattr(self.model, "variable_dt", False))
        self.rows_at_ends = bool(getattr(out, "timeseries_at_ends", True))
        self.stop_reason = None
        if self.variable_dt:  # schedules in the model's steps, the end by time
            self.every_timeseries = max(1, int(getattr(out, "timeseries_steps", 1)))
            self.every_snapshot = max(0, int(getattr(out, "snapshot_steps", 0)))
            self.every_checkpoint = max(0, int(getattr(out, "checkpoint_steps", 0)))
            self.end_time = float(config.time.end_time)
            self.end_step = None
        else:
            dt = self.model.dt
            snapshot_interval = getattr(out, "snapshot_interval", 0.0)
            checkpoint_interval = getattr(out, "checkpoint_interval", 0.0)
            self.every_timeseries = max(1, round(out.timeseries_interval / dt))
            self.every_snapshot = max(1, round(snapshot_interval / dt)) if snapshot_interval \
                else 0
            self.every_checkpoint = max(1, round(checkpoint_interval / dt)) \
                if checkpoint_interval else 0
            self.end_step = self._step_at(config.time.end_time)
            self.end_time = None
        metadata = {"config_toml": self.resolved_toml, "versions": json.dumps(collect_versions())}
        self.snapshots = None
        if not self.has_particles:
            self.every_snapshot = 0
        elif self.root:
            self.snapshots = SnapshotWriter(self.output, metadata=metadata)
        #: fluid snapshots: every rank of a decomposed model takes part (the fields are
        #: gathered), the root writes them (``fields``)
        self.snapshot_fields = hasattr(self.model, "fluid_fields") and \
            bool(config.fluid.snapshot_fields)
        self.fields = None
        if self.snapshot_fields and self.root:
            self.fields = FieldWriter(self.output, self.fluid_grid, metadata=metadata)
        self.timeseries = None
        if self.root:
            self.timeseries = TimeSeriesWriter(self.output / "timeseries.csv",
                                               getattr(self.model, "COLUMNS", COLUMNS))
        self.contact_trace = None
        if getattr(out, "contact_trace", None):
            self._trace_contacts(out.contact_trace, restart)
        if restart and self.root:
            if self.snapshots is not None:
                self.snapshots.truncate_after_time(self.model.time + 0.5 * self.model.dt)
            if self.fields is not None:
                self.fields.truncate_after_time(self.model.time + 0.5 * self.model.dt)
            self.timeseries.truncate_after("step", self.model.step_count)
        self._interrupted = None

    def _record_environment(self, entries):
        """Add ``entries`` (the model's ``run_environment()``: ranks, MPI library, threads
        per rank, decomposition) to versions.json."""
        path = self.output / "versions.json"
        try:
            versions = json.loads(path.read_text()) if path.exists() else {}
        except (OSError, ValueError):
            versions = {}
        versions.update(entries)
        self._guarded("versions", atomic_write_text, path, json.dumps(versions, indent=2))

    def _trace_contacts(self, entries, restart):
        """``output.contact_trace``: the force of each listed contact at every step it
        touches, to contact_trace.csv (``dem.contact_trace``)."""
        writer = TimeSeriesWriter(self.output / "contact_trace.csv", TRACE_COLUMNS)
        if restart:
            writer.truncate_after("step", self.model.step_count)
        try:
            self.contact_trace = ContactTrace(self.model, entries, writer)
        except ValueError as exc:
            raise ConfigError(str(exc)) from None
        self.model.contact_probe = self.contact_trace

    def _load_checkpoint(self):
        """Continue from ``checkpoint.npz``: refused (CheckpointError, listing the
        differences) when the case's fingerprint differs from the checkpoint's; the time
        step, sub-steps, end time and schedules may change (the simulated time is the
        checkpoint's own)."""
        path = self.checkpoint_path
        if self.has_particles:
            state, saved_toml, saved = load_checkpoint(path, with_fingerprint=True)
            if saved is None:  # written before checkpoints held a fingerprint
                saved = fingerprint_from_checkpoint(state, saved_toml)
        else:
            state, saved_toml, saved = load_checkpoint(path, with_fingerprint=True,
                                                       particles=False)
            if saved is None:  # the model's own file from before it ran here: its state
                saved = self.fingerprint  # is checked by load_state_dict alone
        differences = fingerprint_differences(saved, self.fingerprint)
        if differences:
            raise CheckpointError(
                f"--restart: {path} does not fit the case given, it differs in "
                f"{'; '.join(differences)} (checkpoint -> case); a restart may change "
                f"the time step, sub-steps, end time, output schedules and contact / fluid "
                f"parameters, not the case, domain, grid, particle count or materials: run "
                f"the changed case into a new --output")
        try:
            self.model.load_state_dict(state)
        except (KeyError, ValueError, IndexError, AssertionError, TypeError) as exc:
            raise CheckpointError(
                f"--restart: {path} does not fit this case ({type(exc).__name__}: {exc}); "
                f"it may come from another grainflow version; run the case into a new "
                f"--output") from None
        self.checkpoint_time = self.model.time
        if saved_toml != self.resolved_toml and self.root:  # a restart with changed
            # settings: config.toml then holds what the run goes on with
            atomic_write_text(self.output / "config.toml", self.resolved_toml)

    def _at_end(self):
        """Whether the model has reached ``time.end_time``."""
        if self.variable_dt:
            return self.model.time >= self.end_time - END_TOLERANCE
        return self.model.step_count >= self.end_step

    def _step_at(self, time):
        """The step count at which the model reaches ``time`` [s] (at least its present
        count): counted from the model's present time and step, ``ceil(t / dt)`` from the
        start, also when a restart changed dt."""
        model = self.model
        ahead = int(math.ceil((time - model.time) / model.dt - 1e-9))
        return model.step_count + max(0, ahead)

    # ------------------------------------------------------------------ outputs
    def _particle_count(self):
        """Particles of the model (all ranks' for a decomposed one)."""
        if hasattr(self.model, "particle_count"):
            return int(self.model.particle_count)
        particles = getattr(self.model, "particles", None)
        return particles.count if particles is not None else 0

    def _particle_arrays(self):
        """Every particle's fields ordered by ident (the model's ``snapshot_arrays()``,
        collective, on the root rank; None elsewhere), or None without particles."""
        if hasattr(self.model, "snapshot_arrays"):
            return self.model.snapshot_arrays()
        p = getattr(self.model, "particles", None)
        return None if p is None else p.by_ident()

    def _record(self):
        row = self.model.diagnostics()  # collective for a decomposed model
        if self.timeseries is not None:
            self.timeseries.append(row)

    def _snapshot(self):
        if self.has_particles:
            arrays = self._particle_arrays()
            if self.snapshots is not None:
                self.snapshots.write(self.model.time, self.model.step_count,
                                     {k: arrays[k] for k in ("position", "velocity",
                                                             "angular_velocity", "radius",
                                                             "material", "ident")})
        if self.snapshot_fields:
            fields = self.model.fluid_fields()  # collective for a decomposed model
            if self.fields is not None:
                self.fields.write(self.model.time, self.model.step_count, fields)

    def write_checkpoint(self, path=None):
        state = self.model.state_dict()  # collective for a decomposed model
        written = path or self.checkpoint_path
        if self.root:
            written = save_checkpoint(written, state, self.resolved_toml, self.fingerprint)
        if path is None or Path(path) == self.checkpoint_path:
            self.checkpoint_time = self.model.time
        return written

    def _write_failed(self, exc, what):
        """RunStopped (exit 1) for an OSError while writing ``what``: the run ends here, the
        last complete checkpoint stays (checkpoints are replaced atomically)."""
        model = self.model
        files = {"checkpoint": self.checkpoint_path, "time series": "timeseries.csv",
                 "snapshot": "particles.h5 / fluid.h5", "summary": "summary.json",
                 "plot": "summary.png / void_fraction.png"}
        where = exc.filename or (self.output / files[what] if what in files and
                                 "/" not in str(files[what]) else
                                 f"{self.output}/{files.get(what, '')}")
        if self.checkpoint_time is not None and self.checkpoint_path.exists():
            kept = (f"the last good checkpoint {self.checkpoint_path} (t = "
                    f"{self.checkpoint_time:.6g} s) is kept; free space or fix the permissions, "
                    f"then continue with --restart")
        else:
            kept = ("no checkpoint was written yet; free space or fix the permissions, then "
                    "run again with --overwrite")
        return RunStopped(f"run stopped at t = {model.time:.6g} s (step {model.step_count}): "
                          f"cannot write the {what} {where}: {exc.strerror or exc}; {kept}", 1)

    def _on_signal(self, signum, frame):
        self._interrupted = signum

    # ------------------------------------------------------------------ loop
    def _guarded(self, what, write, *args):
        """``write(*args)``; an OSError (disk full, permission) ends the run (RunStopped)."""
        try:
            return write(*args)
        except OSError as exc:
            raise self._write_failed(exc, what) from None

    def _unstable(self, exc):
        """RunStopped (exit 3) for an instability: its state is written beside the last good
        checkpoint, which stays."""
        failed = self._guarded("checkpoint", self.write_checkpoint,
                               self.output / "checkpoint_unstable.npz")
        self._guarded("time series", self._record)
        self._guarded("snapshot", self._snapshot)
        hint = ""
        if getattr(exc, "reason", "") == "escaped":
            hint = (" (the domain is domain.lower .. domain.upper; a particle leaves it "
                    "through a face without a wall (domain.walls, domain.periodic) or when "
                    "time.dt is too large for its speed)")
        last = (f"last good checkpoint {self.checkpoint_path} (t = {self.checkpoint_time:.6g} "
                f"s; continue with --restart; --set time.dt=... or coupling.substeps=... there "
                f"changes the step and keeps the end time and the simulated time)"
                if self.checkpoint_time is not None and self.checkpoint_path.exists() else
                "no checkpoint was written before (rerun with --overwrite)")
        return RunStopped(f"run stopped: {exc}{hint}; state at failure written to {failed}; "
                          f"{last}", 3)

    # ------------------------------------------------------------------ loop
    def work_per_step(self):
        """``(count, unit)`` of the progress rate: the model's own ``work_per_step()``, else
        its particles times its sub-steps in particle-steps."""
        if hasattr(self.model, "work_per_step"):
            return self.model.work_per_step()
        particles = getattr(self.model, "particles", None)
        count = particles.count if particles is not None else 0
        return count * getattr(self.model, "substeps", 1), "particle-steps"

    def run(self, stop_time=None, wall_limit=None, steps=None):
        """Step to ``time.end_time`` (or ``stop_time``); returns the summary dict.

        Checkpoints: every ``output.checkpoint_interval`` of simulated time (if set), the
        first after ``output.checkpoint_first_wall`` seconds of wall time spent stepping and
        then every ``output.checkpoint_wall_interval``, at the end and on SIGINT/SIGTERM. An
        OSError while writing a checkpoint or an output stops the run (RunStopped, exit 1)
        with the last good checkpoint in place. ``wall_limit`` [s]: stop (with a checkpoint,
        ``completed`` false) after that much wall time spent stepping; ``steps``: after that
        many more steps. ``stop_reason`` tells which ended the run."""
        model = self.model
        out = self.config.output
        first_wall = getattr(out, "checkpoint_first_wall", 0.0)
        wall_interval = getattr(out, "checkpoint_wall_interval", math.inf)
        progress_interval = getattr(out, "progress_interval", 10.0)
        stop_file = getattr(out, "stop_file", None)
        stop_file = self.output / stop_file if stop_file else None
        last_step = None if steps is None else model.step_count + int(steps)
        if self.variable_dt:  # the end by time, the model clipping its last step
            until = self.end_time if stop_time is None else min(self.end_time, stop_time)
            stop_step = math.inf if last_step is None else last_step

            def going():
                return model.step_count < stop_step and model.time < until - END_TOLERANCE

            def advance():
                model.step(until)
        else:
            until = None
            stop_step = self.end_step
            if stop_time is not None:
                stop_step = min(stop_step, self._step_at(stop_time))
            if last_step is not None:
                stop_step = min(stop_step, last_step)

            def going():
                return model.step_count < stop_step

            advance = model.step
        self.stop_reason = None
        if model.step_count == 0:
            if self.rows_at_ends:
                self._guarded("time series", self._record)
            self._guarded("snapshot", self._snapshot)
        handlers = {s: signal.signal(s, self._on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
        start_wall = last_progress = _time.perf_counter()
        start_step = model.step_count
        rate_wall = rate_step = rate_time = None  # from the end of the first step
        next_checkpoint = math.inf
        work, unit = self.work_per_step()
        if self.progress and going():
            print("compiling kernels (the first step; cached for later runs) ...",
                  file=self.stream, flush=True)
        try:
            while going():
                if stop_file is not None and self._agreed(stop_file.exists())[0]:
                    self.stop_reason = "stop_file"
                    break
                try:
                    advance()
                except InstabilityError as exc:
                    raise self._unstable(exc) from exc
                s = model.step_count
                now = _time.perf_counter()
                if rate_wall is None:
                    rate_wall = last_progress = now
                    rate_step, rate_time = s, model.time
                    next_checkpoint = now + (first_wall if first_wall > 0 else wall_interval)
                    if self.progress and now - start_wall > 1.0:
                        print(f"first step done after {now - start_wall:.0f} s (kernel "
                              f"compilation)", file=self.stream, flush=True)
                if s % self.every_timeseries == 0:
                    self._guarded("time series", self._record)
                if self.every_snapshot and s % self.every_snapshot == 0:
                    self._guarded("snapshot", self._snapshot)
                due, interrupted, timed_out = self._agreed(
                    now >= next_checkpoint, self._interrupted is not None,
                    wall_limit is not None and now - start_wall >= wall_limit)
                if (self.every_checkpoint and s % self.every_checkpoint == 0) or due:
                    self._guarded("checkpoint", self.write_checkpoint)
                    next_checkpoint = now + wall_interval
                if interrupted:
                    self._guarded("checkpoint", self.write_checkpoint)
                    raise RunStopped(
                        f"run interrupted by signal {self._interrupted or 'on another rank'} at "
                        f"t = {model.time:.6g} s "
                        f"(step {s}); checkpoint {self.checkpoint_path}; continue with --restart",
                        130)
                if timed_out:
                    self.stop_reason = "wall_limit"
                    break
                if self.progress and now - last_progress > progress_interval:
                    last_progress = now
                    self._progress_line(now, s, stop_step, until, rate_wall, rate_step,
                                        rate_time, work, unit)
        finally:
            for s, h in handlers.items():
                signal.signal(s, h)
        wall = _time.perf_counter() - start_wall
        if self._at_end():  # a stop before the end leaves the schedules alone
            if self.rows_at_ends and model.step_count % self.every_timeseries:
                self._guarded("time series", self._record)
            if not self.every_snapshot or model.step_count % self.every_snapshot:
                self._guarded("snapshot", self._snapshot)
        if self.stop_reason is None:
            self.stop_reason = "end_time" if self._at_end() else "steps" \
                if last_step is not None and model.step_count >= last_step else "stop_time"
        self._guarded("checkpoint", self.write_checkpoint)
        return self._finish(wall, model.step_count - start_step)

    def _agreed(self, *flags):
        """``flags`` as every rank of a decomposed model takes them (any rank's True counts,
        the model's ``agree``), so that all ranks checkpoint and stop at the same step."""
        if hasattr(self.model, "agree"):
            return tuple(bool(v) for v in self.model.agree([int(bool(f)) for f in flags]))
        return tuple(bool(f) for f in flags)

    def _progress_line(self, now, s, stop_step, until, rate_wall, rate_step, rate_time, work,
                       unit):
        """Print one progress line: the time, the step, the rate after the first step
        (compilation) and the ETA, and the model's ``progress_text()``."""
        model = self.model
        done = s - rate_step
        rate = done / (now - rate_wall) if done > 0 and now > rate_wall else 0.0
        if self.variable_dt:
            end = until
            left = math.inf
            if rate > 0 and model.time > rate_time:  # simulated time per wall second
                left = (until - model.time) * (now - rate_wall) / (model.time - rate_time)
            if rate > 0 and math.isfinite(stop_step):
                left = min(left, (stop_step - s) / rate)
        else:
            end = model.time + (stop_step - s) * model.dt
            left = (stop_step - s) / rate if rate > 0 else math.inf
        line = f"t = {model.time:.4g}/{end:.4g} s  step {s}"
        if rate > 0:  # the ETA from the steps after the first (compilation)
            line += f"  {rate * work:.3g} {unit}/s  ETA {_format_duration(left)}"
        if hasattr(model, "progress_text"):
            line += "  " + model.progress_text()
        print(line, file=self.stream, flush=True)

    def _finish(self, wall, steps):
        model = self.model
        arrays = self._particle_arrays() if self.has_particles else None
        work, unit = self.work_per_step()
        summary = dict(model.diagnostics())
        summary.update({"case": self.config.name, "dt": model.dt, "wall_time": wall,
                        "steps_this_run": steps,
                        f"{unit.replace('-', '_')}_per_second": work * steps / wall
                        if wall > 0 else 0.0,
                        "completed": self._at_end(),
                        "timers": dict(getattr(model, "timers", {}))})
        if self.has_particles:
            summary["particles"] = self._particle_count()
        if "collision_time" in self.info:
            summary["collision_time"] = self.info["collision_time"]
        g = np.asarray(getattr(self.config, "gravity", (0.0, 0.0, 0.0)), float)
        if np.any(g != 0) and arrays is not None and len(arrays["ident"]):
            try:
                summary["packing_fraction"] = packing_fraction(
                    arrays["position"], arrays["radius"], self.config.domain.lower,
                    self.config.domain.upper, vertical_axis=vertical_axis(g))
            except ValueError:
                pass
        if hasattr(model, "summary_figures"):
            summary.update(model.summary_figures())
        if not self.root:
            return summary
        self._guarded("summary", atomic_write_text, self.output / "summary.json",
                      json.dumps(summary, indent=2))
        if self.config.output.plot and hasattr(model, "plot"):
            self._guarded("plot", model.plot, self.output, self.config.name)
        elif self.config.output.plot:
            extra = []
            if hasattr(self.model, "flow"):  # coupled: pressure drop and bed height
                probes = [(q.name, q.point) for q in getattr(self.config, "probes", [])]
                extra = self._guarded("plot", coupled_panels, self.output, probes,
                                      vertical_axis(g))
            self._guarded("plot", summary_plot, self.output / "timeseries.csv",
                          self.output / "summary.png", self.config.name, extra)
            if self.fields is not None:
                self._guarded("plot", lambda: void_fraction_frames(
                    self.output / "fluid.h5", self.output / "void_fraction.png",
                    vertical_axis=vertical_axis(g), title=self.config.name))
        return summary

    def summary_line(self, summary):
        """The line printed at the end of the run: the model's own ``summary_line``, else
        the DEM / CFD-DEM line (``summary_line``)."""
        if hasattr(self.model, "summary_line"):
            return self.model.summary_line(summary, self.output)
        return summary_line(summary, self.output)


def summary_line(summary, output):
    """One line for the end of a DEM or CFD-DEM run."""
    packing = summary.get("packing_fraction")
    state = "finished" if summary["completed"] else "stopped"
    return (f"grainflow: {summary['case']} {state} at t = {summary['time']:.4g} s: "
            f"{summary['particles']} particles, {summary['step']} steps, "
            f"{summary['wall_time']:.1f} s wall, "
            f"{summary['particle_steps_per_second']:.3g} particle-steps/s, "
            f"KE = {summary['kinetic_energy']:.3g} J, max overlap "
            f"{summary['max_overlap_fraction']:.2%} of d"
            + (f", packing fraction {packing:.3f}" if packing is not None else "")
            + f"; output in {output}")
