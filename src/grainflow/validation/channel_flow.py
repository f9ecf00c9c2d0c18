"""Turbulent channel flow at Re_tau = 180 (LES): mean velocity, skin friction, rms profiles.

Set-up (wall units = outer units: h = 1, u_tau = 1, rho = 1)
--------------------------------------------------------------
* Walls (no-slip, ``Dirichlet(0)``) at y = 0 and y = 2h, periodic x and z; domain
  ``2 pi h x 2 h x pi h``; default grid 32 x 48 x 32, uniform in x and z, two-sided ``Tanh``
  clustering in y (``beta`` = 1.8: first cell height y+ = 1.6, centre spacing at most
  dy+ = 14; dx+ = 35, dz+ = 18).
* ``nu = 1 / Re_tau``; driven by a uniform mean pressure gradient (``body_force`` = 1 along x)
  so that in the statistically steady state the wall shear stress tau_w = rho u_tau^2 = 1
  balances it (force balance over the channel: 2 tau_w = 2 h beta).
* LES: dynamic Smagorinsky (Germano-Lilly), numerator and denominator averaged over the
  homogeneous axes (0, 2), C clipped to [0, 0.04].
* Initial condition: Reichardt's turbulent mean profile (u_tau = 1) plus streamwise vortices
  (a divergence-free stream function in the y-z plane modulated in x), streamwise streaks and
  random noise; projected to zero divergence.
* dt from the advective CFL number (``cfl`` = 0.35, recomputed each step from the state, so a
  restarted run reproduces the straight one bit for bit), capped by ``dt_max``.

Running (resumable): ``ChannelFlowModel`` is the channel as a model of the run loop
``simulation.Simulation``; ``ChannelRun(run_dir, config).advance(...)`` runs it there, which
writes an atomic checkpoint every ``checkpoint_seconds`` of wall time, on SIGTERM / SIGINT, on
the stop file ``run_dir/STOP`` and at the end, and a row of ``timeseries.csv`` every
``series_every`` steps. ``python -m grainflow.validation.channel_flow --run-dir
runs/channel_180 --end-time 40 --wall-limit 3600`` starts or resumes; ``--postprocess
validation/channel_180`` writes figures and metrics from whatever the run holds.

Statistics (after ``stats_start`` [h/u_tau]): every ``stats_every`` steps, plane averages over
x and z of u, v, w, u^2, v^2, w^2, uv, nu_t; averaged in time (equal weights per sample) and
folded over the two halves. Reported: u+(y+) (u_tau = 1 nominal and u_tau measured from the
mean wall shear), the rms deviation of u+ from the log law u+ = ln(y+)/0.41 + 5.2 over
30 < y+ < 150, u+ at the centre, U_b, Re_b = 2 h U_b / nu, C_f = 2 u_tau^2 / U_b^2 against
Dean's C_f = 0.073 Re_b^-0.25, and u', v', w' rms profiles (resolved part only).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import os
import sys
import time
from pathlib import Path

import numpy as np

from grainflow.errors import InstabilityError
from grainflow.fluid.projection import INTERPOLATIONS
from grainflow.fluid.solver import FlowSolver
from grainflow.numerics.boundaries import BoundaryConditions, Dirichlet, Periodic
from grainflow.numerics.grids import StructuredGrid, Tanh, Uniform, axis_faces
from grainflow.simulation.checkpoint import META_KEYS
from grainflow.simulation.simulation import RunOutput, RunSettings, RunStopped, RunTime, \
    Simulation
from grainflow.validation import experiment_file, read_reference_csv, write_json

KAPPA = 0.41
B_LOG = 5.2
CHECKPOINT = "checkpoint.npz"
STOP_FILE = "STOP"
STAT_NAMES = ("u", "v", "w", "uu", "vv", "ww", "uv", "nut")
SERIES_NAMES = ("step", "time", "dt", "cfl", "bulk_velocity", "u_tau_lower", "u_tau_upper",
                "v_rms_centre", "wall_seconds")


@dataclasses.dataclass
class ChannelConfig:
    """Channel parameters (outer units: h = 1, u_tau = 1 nominal)."""

    nx: int = 32
    ny: int = 48
    nz: int = 32
    lx: float = 2.0 * math.pi
    lz: float = math.pi
    re_tau: float = 180.0
    beta: float = 1.8
    body_force: float = 1.0
    les: str | None = "dynamic-smagorinsky"
    interpolation: str = "mean"  # FlowSolver interpolation ("linear": the scheme before 0.2)
    les_options: dict | None = None  # options of the LES model beyond average_axes
    average_axes: tuple | None = (0, 2)
    cfl: float = 0.35
    dt_max: float = 0.01
    end_time: float = 40.0
    stats_start: float = 10.0
    stats_window: float = 1.0
    stats_every: int = 10
    series_every: int = 10
    progress_every: int = 100  # unused: kept in the stored configurations (progress lines
    # come every PROGRESS_SECONDS of wall time)
    checkpoint_seconds: float = 300.0
    pressure_tolerance: float = 1e-8
    seed: int = 12345
    initial: str = "turbulent"  # "turbulent" (Reichardt + perturbations), "rest", or the
    # path of another channel run's checkpoint.npz (its velocity interpolated to this grid)
    vortex_amplitude: float = 2.0
    noise_amplitude: float = 2.0

    @property
    def nu(self):
        return 1.0 / self.re_tau

    def to_json(self):
        d = dataclasses.asdict(self)
        d["average_axes"] = None if self.average_axes is None else list(self.average_axes)
        return json.dumps(d, sort_keys=True)

    @classmethod
    def from_json(cls, text):
        d = json.loads(text)
        d.setdefault("interpolation", "linear")  # checkpoints without it predate the option
        if d.get("average_axes") is not None:
            d["average_axes"] = tuple(d["average_axes"])
        if d.get("les_options"):
            d["les_options"] = {k: tuple(v) if isinstance(v, list) else v
                                for k, v in d["les_options"].items()}
        return cls(**{k: v for k, v in d.items() if k in {f.name for f in
                                                          dataclasses.fields(cls)}})


def make_grid(cfg):
    return StructuredGrid(axis_faces(Uniform(0.0, cfg.lx, cfg.nx)),
                          axis_faces(Tanh(0.0, 2.0, cfg.ny, cfg.beta)),
                          axis_faces(Uniform(0.0, cfg.lz, cfg.nz)))


def make_solver(cfg, grid=None):
    grid = make_grid(cfg) if grid is None else grid
    bcs = BoundaryConditions.from_axes(Periodic(), Dirichlet(0.0), Periodic())
    les_options = {"average_axes": cfg.average_axes} if cfg.les == "dynamic-smagorinsky" \
        else {}
    les_options.update(cfg.les_options or {})
    return FlowSolver(grid, kinematic_viscosity=cfg.nu, density=1.0,
                      body_force=(cfg.body_force, 0.0, 0.0), boundary_conditions=bcs,
                      les=cfg.les, les_options=les_options, interpolation=cfg.interpolation,
                      pressure_tolerance=cfg.pressure_tolerance)


def reichardt(yplus):
    """Reichardt (1951) mean-velocity profile u+(y+), kappa = 0.41."""
    return (np.log(1.0 + KAPPA * yplus) / KAPPA
            + 7.8 * (1.0 - np.exp(-yplus / 11.0) - yplus / 11.0 * np.exp(-yplus / 3.0)))


def _lowpass_noise(rng, grid, kx_max, kz_max, passes=3):
    """Random field (3, nx, ny, nz), Fourier modes |k_x| <= kx_max, |k_z| <= kz_max in the
    periodic directions, smoothed ``passes`` times by (1, 2, 1)/4 in y; unit rms."""
    nx, ny, nz = grid.shape
    n = rng.standard_normal((3, nx, ny, nz))
    f = np.fft.fft(np.fft.fft(n, axis=1), axis=3)
    kx = np.abs(np.fft.fftfreq(nx, 1.0 / nx))
    kz = np.abs(np.fft.fftfreq(nz, 1.0 / nz))
    mask = (kx[:, None] <= kx_max) & (kz[None, :] <= kz_max)
    f *= mask[None, :, None, :]
    n = np.real(np.fft.ifft(np.fft.ifft(f, axis=3), axis=1))
    for _ in range(passes):
        p = np.concatenate([n[:, :, :1], n, n[:, :, -1:]], axis=2)
        n = 0.25 * p[:, :, :-2] + 0.5 * p[:, :, 1:-1] + 0.25 * p[:, :, 2:]
    rms = np.sqrt(np.mean(n ** 2, axis=(1, 2, 3), keepdims=True))
    return n / np.where(rms > 0, rms, 1.0)


def initial_velocity(cfg, grid):
    """Reichardt mean + near-wall streamwise vortices and streaks + low-pass random noise,
    shape (3, nx, ny, nz) (the solver projects it to zero divergence)."""
    x, y, z = np.meshgrid(*grid.centers, indexing="ij")
    u = np.zeros((3,) + tuple(grid.shape))
    if cfg.initial == "rest":
        return u
    if cfg.initial != "turbulent":
        return interpolated_velocity(cfg.initial, grid)
    eta = np.minimum(y, 2.0 - y)  # distance to the nearest wall [h]
    side = np.where(y < 1.0, 1.0, -1.0)  # +1 lower half, -1 upper (normal into the flow)
    u[0] = reichardt(eta * cfg.re_tau)
    rng = np.random.default_rng(cfg.seed)
    a = cfg.vortex_amplitude
    # streamwise vortices centred at y+ ~ 20-30 with spanwise wavelength pi h / 4
    # (lambda_z+ ~ 140), modulated in x: psi = a d g(eta) sin(beta z) (1 + 0.5 sin(alpha x)),
    # g = (eta/d)^2 exp(-(eta/d)^2 / 2)... written with q = eta/d, d = 0.15 h
    alpha, beta = 2.0 * 2.0 * math.pi / cfg.lx, 4.0 * 2.0 * math.pi / cfg.lz
    d = 0.15
    q = eta / d
    g = q * q * np.exp(-0.5 * q * q)
    dg = (2.0 * q - q ** 3) * np.exp(-0.5 * q * q) / d * side  # d g / d y
    mod = 1.0 + 0.5 * np.sin(alpha * x + side * 1.0)
    u[1] += a * g * np.cos(beta * z) * mod  # v = dpsi/dz / beta-normalised
    u[2] += -a * dg * np.sin(beta * z) * mod / beta  # w = -dpsi/dy, same normalisation
    u[0] += 2.0 * a * g * np.sin(beta * z) * np.cos(alpha * x)  # streaks
    envelope = np.tanh(eta / 0.1)  # noise vanishing at the walls
    u += cfg.noise_amplitude * envelope[None] * _lowpass_noise(rng, grid, 4, 8)
    return u


def interpolated_velocity(checkpoint, grid):
    """The velocity of another channel run's checkpoint, trilinearly interpolated to the cell
    centres of ``grid`` (periodic in x and z, zero at the walls), shape (3, nx, ny, nz); the
    solver projects it to zero divergence. A developed field on a coarser grid shortens the
    transient of a finer run."""
    from scipy.interpolate import RegularGridInterpolator

    with np.load(checkpoint) as data:
        source_cfg = ChannelConfig.from_json(str(data["config"]))
        velocity = np.array(data["solver_velocity"])[:, 1:-1, 1:-1, 1:-1]
    src = make_grid(source_cfg)
    xs, ys, zs = (np.asarray(c) for c in src.centers)
    # periodic copies in x and z, the wall values (zero) in y
    xs = np.concatenate([[xs[-1] - source_cfg.lx], xs, [xs[0] + source_cfg.lx]])
    zs = np.concatenate([[zs[-1] - source_cfg.lz], zs, [zs[0] + source_cfg.lz]])
    ys = np.concatenate([[src.faces[1][0]], ys, [src.faces[1][-1]]])
    v = np.concatenate([velocity[:, -1:], velocity, velocity[:, :1]], axis=1)
    v = np.concatenate([v[:, :, :, -1:], v, v[:, :, :, :1]], axis=3)
    v = np.pad(v, ((0, 0), (0, 0), (1, 1), (0, 0)))
    points = np.stack(np.meshgrid(*grid.centers, indexing="ij"), axis=-1)
    return np.stack([RegularGridInterpolator((xs, ys, zs), v[c])(points) for c in range(3)])


def wall_shear(solver):
    """(tau_lower, tau_upper): nu d<u>/dy at the walls from the first cell centres
    (the finite-volume wall flux of the solver: ghost = -u_1)."""
    grid = solver.grid
    ubar = solver.plane_average(solver.velocity.interior[0], axis=1)
    yc = grid.centers[1]
    return solver.nu * ubar[0] / (yc[0] - grid.faces[1][0]), \
        solver.nu * ubar[-1] / (grid.faces[1][-1] - yc[-1])


class ChannelFlowModel:
    """The channel as a model of the run loop (``simulation.Simulation``): the FlowSolver, the
    statistics windows and the time series.

    One ``step`` is one solver step of ``dt`` (the CFL step, ``ChannelConfig.cfl`` and
    ``dt_max``; the last step of a run clipped to its end), then every ``stats_every`` steps a
    sample of the plane averages into the window ``floor(t / stats_window)`` and every
    ``series_every`` steps a row of the time series (``SERIES_NAMES``). ``state_dict``
    carries the solver state and all of these, so a restart continues bit for bit.

    Parameters
    ----------
    cfg : ChannelConfig
    initial : bool
        Set the initial velocity (``initial_velocity``); False for a model whose state comes
        from a checkpoint (``load_state_dict``).

    Attributes
    ----------
    solver : grainflow.fluid.solver.FlowSolver
    stats : ndarray, shape (windows, len(STAT_NAMES), ny)
        Sums of the samples' plane averages per statistics window (outer units).
    samples : ndarray of int64, shape (windows,)
        Samples per window.
    series : list of lists
        The time-series rows (``SERIES_NAMES``), wall seconds last.
    wall_total : float
        Wall time spent in ``step`` over the whole run [s].
    solver_timings : dict
        Solver seconds of the earlier processes of the run ('momentum', 'les', 'pressure').
    """

    COLUMNS = SERIES_NAMES
    variable_dt = True

    def __init__(self, cfg, initial=True):
        self.cfg = cfg
        self.solver = make_solver(cfg)
        self.stats = np.zeros((0, len(STAT_NAMES), cfg.ny))
        self.samples = np.zeros((0,), dtype=np.int64)
        self.series = []
        self.wall_total = 0.0
        self.solver_timings = {"momentum": 0.0, "les": 0.0, "pressure": 0.0}
        self.last_dt = None  # the step taken last [h/u_tau]
        self._row = None  # the series row of the last series step
        if initial:
            self.solver.set_velocity(initial_velocity(cfg, self.solver.grid))

    # ------------------------------------------------------------------ the run loop's face
    @property
    def flow(self):
        """The FlowSolver (the run folder's fingerprint holds its grid)."""
        return self.solver

    @property
    def time(self):
        """Simulated time [h/u_tau]."""
        return self.solver.time

    @property
    def step_count(self):
        return self.solver.steps

    @property
    def dt(self):
        """The next step [h/u_tau]: ``cfl`` over the advective CFL rate of the present
        velocity, at most ``dt_max``."""
        rate = self.solver.cfl(1.0)
        return min(self.cfg.dt_max, self.cfg.cfl / rate) if rate > 0 else self.cfg.dt_max

    def step(self, until=None):
        """One step of ``dt``, clipped so as not to pass ``until`` [h/u_tau] (unless less
        than 1e-9 is left), then the statistics sample and the series row when due.

        Raises
        ------
        InstabilityError
            When the bulk velocity is no longer finite.
        """
        cfg, s = self.cfg, self.solver
        start = time.perf_counter()
        dt = min(self.dt, until - s.time) if until is not None and until - s.time > 1e-9 \
            else self.dt
        s.step(dt)
        if not np.isfinite(s.bulk_velocity(0)):
            raise InstabilityError(f"channel diverged at step {s.steps} (t = {s.time:.6g} "
                                   f"h/u_tau): the bulk velocity is not finite",
                                   reason="diverged")
        self.last_dt = dt
        now = time.perf_counter()
        self.wall_total += now - start
        if s.steps % cfg.stats_every == 0:
            self._sample()
        if s.steps % cfg.series_every == 0:
            self._row = self._series_row(dt, self.wall_total)
            self.series.append(self._row)
        self.wall_total += time.perf_counter() - now

    def diagnostics(self):
        """The time-series row (``SERIES_NAMES``) of the present state: that of the last
        series step when the model is at it."""
        row = self._row
        if row is None or row[0] != self.solver.steps:
            row = self._series_row(self.dt if self.last_dt is None else self.last_dt,
                                   self.wall_total)
        return dict(zip(SERIES_NAMES, row))

    def state_dict(self):
        """The checkpoint's arrays: ``solver_*`` (the solver state), ``stats``,
        ``samples``, ``series``, ``wall_total``, ``timings`` (solver seconds of the whole
        run) and ``config`` (``ChannelConfig.to_json``)."""
        timings = np.array([self.timings[k] for k in ("momentum", "les", "pressure")])
        data = {f"solver_{k}": v for k, v in self.solver.state().items()}
        data.update(stats=self.stats, samples=np.array(self.samples),
                    series=np.array(self.series, dtype=np.float64).reshape(-1,
                                                                           len(SERIES_NAMES)),
                    wall_total=np.array(self.wall_total), timings=timings,
                    config=np.array(self.cfg.to_json()))
        return data

    def load_state_dict(self, state):
        """Restore a ``state_dict`` (of a model of the same configuration)."""
        self.solver.load_state({k[len("solver_"):]: np.array(v) for k, v in state.items()
                                if k.startswith("solver_")})
        self.stats = np.array(state["stats"])
        self.samples = np.array(state["samples"])
        self.series = [list(r) for r in np.array(state["series"])]
        self.wall_total = float(state["wall_total"])
        self.solver_timings = dict(zip(("momentum", "les", "pressure"),
                                       np.array(state["timings"]).tolist()))
        self.last_dt = self._row = None

    def work_per_step(self):
        """``(cells, "cell-steps")``: the progress rate in cell-steps per second."""
        return int(np.prod(self.solver.grid.shape)), "cell-steps"

    @property
    def timings(self):
        """Solver seconds in 'momentum', 'les', 'pressure' over the whole run."""
        return {k: self.solver_timings[k] + self.solver.timings[k]
                for k in ("momentum", "les", "pressure")}

    timers = timings

    def progress_text(self):
        """The channel's figures for a progress line."""
        r = self.diagnostics()
        return (f"dt {r['dt']:.3e} cfl {r['cfl']:.3f} U_b {r['bulk_velocity']:8.4f} u_tau "
                f"{r['u_tau_lower']:.4f}/{r['u_tau_upper']:.4f} v'c {r['v_rms_centre']:.4f} "
                f"samples {int(self.samples.sum())} wall {self.wall_total:8.1f} s")

    def summary_figures(self):
        """summary.json's channel entry: the statistics samples."""
        return {"samples": int(self.samples.sum())}

    def summary_line(self, summary, output):
        """The line at the end of a run."""
        state = "finished" if summary["completed"] else "stopped"
        return (f"channel: {state} at step {summary['step']}, t = {summary['time']:.4f} "
                f"h/u_tau: {summary['wall_time']:.1f} s wall, "
                f"{summary['cell_steps_per_second']:.3g} cell-steps/s, U_b = "
                f"{summary['bulk_velocity']:.4g}, {summary['samples']} samples; output in "
                f"{output}")

    # ------------------------------------------------------------------ statistics
    def _sample(self):
        s = self.solver
        u = s.velocity.interior
        avg = s.plane_average
        rows = [avg(u[0]), avg(u[1]), avg(u[2]), avg(u[0] * u[0]), avg(u[1] * u[1]),
                avg(u[2] * u[2]), avg(u[0] * u[1]), avg(s.eddy_viscosity)]
        k = int(math.floor(s.time / self.cfg.stats_window))
        if k >= self.samples.size:
            extra = k + 1 - self.samples.size
            self.stats = np.concatenate([self.stats, np.zeros((extra,) + self.stats.shape[1:])])
            self.samples = np.concatenate([self.samples, np.zeros(extra, dtype=np.int64)])
        self.stats[k] += np.array(rows)
        self.samples[k] += 1

    def _series_row(self, dt, wall):
        s = self.solver
        lo, hi = wall_shear(s)
        v = s.velocity.interior[1]
        jc = self.cfg.ny // 2
        vc = float(np.sqrt(np.mean(v[:, jc - 1:jc + 1, :] ** 2)))
        return [s.steps, s.time, dt, s.cfl(dt), s.bulk_velocity(0),
                math.sqrt(max(lo, 0.0)), math.sqrt(max(hi, 0.0)), vc, wall]


#: the settings a resumed run takes from the configuration it is given (the rest, the physics,
#: from its checkpoint)
RUN_TIME_SETTINGS = ("end_time", "checkpoint_seconds", "progress_every", "stats_start")
#: wall seconds between progress lines
PROGRESS_SECONDS = 10.0
#: ``Simulation.stop_reason`` -> the reason ``ChannelRun.advance`` returns
_REASONS = {"end_time": "end_time", "stop_time": "end_time", "steps": "steps",
            "wall_limit": "wall_limit", "stop_file": "stop requested"}


def run_settings(cfg):
    """The ``simulation.RunSettings`` of a channel run: a time-series row every
    ``series_every`` steps (no extra rows at the ends: timeseries.csv holds the rows of
    ``series``), a checkpoint every ``checkpoint_seconds`` of wall time, the stop file."""
    return RunSettings(
        name="channel", kind="channel-les", time=RunTime(cfg.end_time),
        output=RunOutput(timeseries_steps=cfg.series_every, timeseries_at_ends=False,
                         checkpoint_first_wall=cfg.checkpoint_seconds,
                         checkpoint_wall_interval=cfg.checkpoint_seconds,
                         progress_interval=PROGRESS_SECONDS, stop_file=STOP_FILE),
        model=cfg)


def read_checkpoint(path):
    """``(config, state)`` of a channel run's checkpoint (``ChannelFlowModel.state_dict``,
    also one written before the run went through ``Simulation``)."""
    with np.load(path) as data:
        cfg = ChannelConfig.from_json(str(data["config"]))
        state = {k: np.array(data[k]) for k in data.files if k not in META_KEYS}
    return cfg, state


class ChannelRun:
    """A resumable channel run in ``run_dir``: a ``ChannelFlowModel`` stepped by
    ``simulation.Simulation`` (checkpoint.npz, timeseries.csv, config.toml, summary.json).

    With a checkpoint in ``run_dir`` the run continues from it: the configuration is the
    checkpoint's, with the run-time settings (``RUN_TIME_SETTINGS``) of ``config`` if given.
    Only reading it (statistics, ``export_record``, postprocessing) leaves the folder as it
    is, also while another process runs in it: the Simulation, which writes there, is made at
    the first ``advance`` or ``checkpoint``.

    Parameters
    ----------
    run_dir : str or Path
    config : ChannelConfig, optional
        The configuration of a new run (default ``ChannelConfig()``).
    progress : bool
        Print progress lines to stdout.
    """

    def __init__(self, run_dir, config=None, progress=True):
        self.run_dir = Path(run_dir)
        self.run_dir.mkdir(parents=True, exist_ok=True)
        self.progress = progress
        path = self.run_dir / CHECKPOINT
        self.resumed = path.exists()
        if self.resumed:
            cfg, state = read_checkpoint(path)
            if config is not None:  # run-time settings may change, the physics not
                for key in RUN_TIME_SETTINGS:
                    setattr(cfg, key, getattr(config, key))
            self.model = ChannelFlowModel(cfg, initial=False)
            self.model.load_state_dict(state)
        else:
            self.model = ChannelFlowModel(config or ChannelConfig())
        self._simulation = None

    @property
    def simulation(self):
        """The ``simulation.Simulation`` of the run (made on first use: it prepares the run
        folder, and on a resumed run loads the checkpoint again, the state read here)."""
        if self._simulation is None:
            self._simulation = Simulation(run_settings(self.cfg), self.run_dir, self.model,
                                          restart=self.resumed, progress=self.progress,
                                          stream=sys.stdout)
        return self._simulation

    # ------------------------------------------------------------------ the model's state
    cfg = property(lambda self: self.model.cfg)
    solver = property(lambda self: self.model.solver)
    stats = property(lambda self: self.model.stats)
    samples = property(lambda self: self.model.samples)
    series = property(lambda self: self.model.series)
    wall_total = property(lambda self: self.model.wall_total)
    timings = property(lambda self: self.model.timings,
                       doc="Solver seconds in 'momentum', 'les', 'pressure' over the whole run.")

    @property
    def grid(self):
        return self.solver.grid

    @property
    def time(self):
        return self.solver.time

    @property
    def steps(self):
        return self.solver.steps

    def dt(self):
        """The next step [h/u_tau] (``ChannelFlowModel.dt``)."""
        return self.model.dt

    def checkpoint(self):
        """Write the checkpoint (atomic); returns its path."""
        return self.simulation.write_checkpoint()

    def _log(self, text):
        if self.progress:
            print(text, flush=True)

    # ------------------------------------------------------------------ stepping
    def advance(self, steps=None, end_time=None, wall_limit=None, handle_signals=False):
        """Step until ``steps`` more steps, ``end_time`` [h/u_tau] (default and at most
        config.end_time), the wall limit [s], the stop file ``run_dir/STOP`` or SIGINT /
        SIGTERM; checkpoint every ``checkpoint_seconds`` of wall time and at the end.

        Returns
        -------
        str
            The reason for stopping: "end_time", "steps", "wall_limit" or "stop requested"
            (the stop file, or a signal when ``handle_signals``; without it a signal raises
            ``simulation.RunStopped`` after the checkpoint).
        """
        cfg, s = self.cfg, self.solver
        target = cfg.end_time if end_time is None else min(end_time, cfg.end_time)
        self._log(f"channel: {cfg.nx}x{cfg.ny}x{cfg.nz}, Re_tau {cfg.re_tau:g}, les "
                  f"{cfg.les}, {'resumed at' if self.resumed else 'starting at'} step "
                  f"{s.steps}, t = {s.time:.4f}, target t = {target:g} -> {self.run_dir}")
        try:
            self.simulation.run(stop_time=end_time, wall_limit=wall_limit, steps=steps)
            reason = _REASONS[self.simulation.stop_reason]
        except RunStopped as exc:
            if exc.exit_code != 130 or not handle_signals:
                raise
            reason = "stop requested"
        self._log(f"stopped ({reason}) at step {s.steps}, t = {s.time:.4f}; checkpoint "
                  f"written")
        return reason

    # ------------------------------------------------------------------ statistics
    def statistics(self, stats_start=None):
        """Folded, time-averaged profiles and the headline metrics (dict), from the
        statistics windows starting at or after ``stats_start`` (default config)."""
        return _window_statistics(self, stats_start)

    def export_record(self, path, series_stride=10):
        """Write the reduced record of the run (``StoredRun``): the statistics windows, the
        time series thinned to every ``series_stride``-th row, the configuration, the
        simulated and wall time; a compressed ``.npz`` of a few hundred kB."""
        series = np.asarray(self.series, dtype=np.float64).reshape(-1, len(SERIES_NAMES))
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(path.name + ".tmp.npz")
        np.savez_compressed(tmp, stats=self.stats, samples=np.asarray(self.samples),
                            series=series[::series_stride], config=np.array(self.cfg.to_json()),
                            clock=np.array([self.time, self.steps, self.wall_total]),
                            timings=np.array([self.timings[k] for k in
                                              ("momentum", "les", "pressure")]))
        os.replace(tmp, path)
        return path


class StoredRun:
    """A channel run read back from its reduced record (``ChannelRun.export_record``): the
    same statistics and outputs as the run itself, without its checkpoint."""

    def __init__(self, path):
        self.path = Path(path)
        with np.load(self.path) as data:
            self.cfg = ChannelConfig.from_json(str(data["config"]))
            self.stats = np.array(data["stats"])
            self.samples = np.array(data["samples"])
            self.series = np.array(data["series"])
            t, n, wall = np.array(data["clock"]).tolist()
            self.timings = dict(zip(("momentum", "les", "pressure"),
                                    np.array(data["timings"]).tolist()))
        self.time, self.steps, self.wall_total = float(t), int(n), float(wall)
        self.grid = make_grid(self.cfg)

    def statistics(self, stats_start=None):
        """As ``ChannelRun.statistics``."""
        return _window_statistics(self, stats_start)


def batch_uncertainty(run, batches=5, stats_start=None):
    """Statistical uncertainty of U_b+ and of the peak u'_rms+: the averaging window split
    into ``batches`` consecutive batches of whole statistics windows; returns the standard
    error of the mean of the batch values (std / sqrt(batches - 1)) for each."""
    cfg = run.cfg
    first = _first_window(cfg, stats_start)
    edges = np.linspace(first, run.stats.shape[0], batches + 1).astype(int)
    ub, peak = [], []
    for lo, hi in zip(edges[:-1], edges[1:]):
        if hi <= lo or int(run.samples[lo:hi].sum()) == 0:
            continue
        m, _ = channel_statistics(run.grid, cfg, run.stats[lo:hi].sum(axis=0),
                                  int(run.samples[lo:hi].sum()), run.series, run.time,
                                  run.wall_total, run.steps, lo * cfg.stats_window)
        ub.append(m["bulk_velocity"])
        peak.append(m["max_urms_plus"])
    if len(ub) < 2:
        return {"bulk_velocity_standard_error": float("nan"),
                "max_urms_standard_error": float("nan")}
    return {"bulk_velocity_standard_error": float(np.std(ub) / math.sqrt(len(ub) - 1)),
            "max_urms_standard_error": float(np.std(peak) / math.sqrt(len(peak) - 1)),
            "batches": len(ub)}


def _peak_position(x, f):
    """Position of the maximum of ``f(x)``: the vertex of the parabola through the largest
    sample and its two neighbours (the sample itself at an end of the range)."""
    k = int(np.argmax(f))
    if k == 0 or k == f.size - 1:
        return float(x[k])
    coeff = np.polyfit(x[k - 1:k + 2], f[k - 1:k + 2], 2)
    return float(-coeff[1] / (2.0 * coeff[0])) if coeff[0] < 0.0 else float(x[k])


def _first_window(cfg, stats_start=None):
    """Index of the first statistics window at or after ``stats_start`` (default config)."""
    t0 = cfg.stats_start if stats_start is None else float(stats_start)
    return int(math.ceil(t0 / cfg.stats_window - 1e-9))


def _window_statistics(run, stats_start=None):
    cfg = run.cfg
    first = _first_window(cfg, stats_start)
    stats = run.stats[first:].sum(axis=0) if run.stats.shape[0] > first else None
    samples = int(run.samples[first:].sum()) if run.samples.size > first else 0
    return channel_statistics(run.grid, cfg, stats, samples, run.series, run.time,
                              run.wall_total, run.steps, first * cfg.stats_window)


def channel_statistics(grid, cfg, stats, samples, series, sim_time, wall_total, steps,
                       t_first):
    yc = np.asarray(grid.centers[1])
    ny = yc.size
    half = ny // 2
    out = {"samples": int(samples)}
    series = np.asarray(series, dtype=np.float64).reshape(-1, len(SERIES_NAMES))
    if samples == 0:
        out["converged"] = False
        return out, None
    m = stats / samples
    u, v, w, uu, vv, ww, uv, nut = m
    fold = (lambda q, sign=1.0: 0.5 * (q[:half] + sign * q[::-1][:half]))
    eta = yc[:half]
    U = fold(u)
    urms = np.sqrt(np.maximum(fold(uu - u * u), 0.0))
    vrms = np.sqrt(np.maximum(fold(vv - v * v), 0.0))
    wrms = np.sqrt(np.maximum(fold(ww - w * w), 0.0))
    uvp = fold(uv - u * v, -1.0)
    nu = cfg.nu
    tau_meas = nu * U[0] / eta[0]
    u_tau_meas = math.sqrt(max(tau_meas, 0.0))
    widths = np.asarray(grid.widths[1])
    ub = float(np.sum(u * widths) / np.sum(widths))
    re_b = 2.0 * ub / nu
    cf_dean = 0.073 * re_b ** -0.25
    ub_dean = 15.0  # Dean's U_b at the nominal u_tau = 1: 2 / U_b^2 = 0.073 (2 U_b / nu)^-1/4
    for _ in range(100):
        ub_dean = math.sqrt(2.0 / (0.073 * (2.0 * ub_dean / nu) ** -0.25))
    asym = float(np.max(np.abs(u[:half] - u[::-1][:half])) / max(abs(U).max(), 1e-300))
    cf_nominal = 2.0 * 1.0 / ub ** 2
    cf_meas = 2.0 * tau_meas / ub ** 2
    yplus = eta / nu  # u_tau = 1
    uplus = U
    loglaw = np.log(yplus) / KAPPA + B_LOG
    band = (yplus > 30.0) & (yplus < 150.0)
    rms_dev = float(np.sqrt(np.mean((uplus[band] - loglaw[band]) ** 2))) if band.any() \
        else float("nan")
    yplus_m = eta * u_tau_meas / nu
    uplus_m = U / u_tau_meas if u_tau_meas > 0 else U * np.nan
    band_m = (yplus_m > 30.0) & (yplus_m < 150.0)
    rms_dev_m = float(np.sqrt(np.mean((uplus_m[band_m] - np.log(yplus_m[band_m]) / KAPPA
                                       - B_LOG) ** 2))) if band_m.any() else float("nan")
    # centre: mean of the two cells adjacent to y = h (even ny) or the middle cell
    uc = float(0.5 * (u[half - 1] + u[ny - half])) if ny % 2 == 0 else float(u[half])
    t_window = float(sim_time - t_first)
    out.update({
        "averaging_window": [float(t_first), float(sim_time)],
        "averaging_duration": t_window,
        "bulk_velocity": ub, "bulk_velocity_dean": ub_dean, "re_b": re_b,
        "half_asymmetry": asym,
        "u_tau_nominal": 1.0, "u_tau_measured": u_tau_meas,
        "cf_nominal": cf_nominal, "cf_measured": cf_meas, "cf_dean": cf_dean,
        "cf_error_nominal": cf_nominal / cf_dean - 1.0,
        "cf_error_measured": cf_meas / cf_dean - 1.0,
        "uplus_centre": uc, "uplus_centre_loglaw": math.log(cfg.re_tau) / KAPPA + B_LOG,
        "loglaw_rms_deviation_30_150": rms_dev,
        "loglaw_rms_deviation_30_150_measured_utau": rms_dev_m,
        "first_cell_yplus": float(grid.widths[1][0] / nu),
        "max_urms_plus": float(urms.max()), "yplus_max_urms": _peak_position(yplus, urms),
        "max_vrms_plus": float(vrms.max()), "max_wrms_plus": float(wrms.max()),
        "simulated_time": float(sim_time), "steps": int(steps), "wall_seconds": wall_total,
    })
    profiles = dict(y=eta, yplus=yplus, uplus=uplus, urms=urms, vrms=vrms, wrms=wrms,
                    uv=uvp, nut_over_nu=fold(nut) / nu, yplus_m=yplus_m, uplus_m=uplus_m)
    return out, profiles


# ---------------------------------------------------------------------- energy budget
def energy_budget(source, cfg, steps=400):
    """Kinetic-energy budget of ``steps`` steps from the state of the solver ``source``
    built for ``cfg`` (``source`` is not advanced: a copy of it is stepped). Returns the mean
    rates per unit volume over the window [u_tau^3 / h]: ``sources`` (body force work),
    ``diffusion`` (molecular + eddy viscosity), ``convection``, ``pressure`` (the cell
    pressure gradient in the predictor plus the projection's own change of the energy),
    ``time_stepping`` (the rest: dE/dt minus the sum) and ``dE_dt``; each rate is integrated
    over the steps with the state at the start of each step (``FlowSolver.energy_rates``)."""
    solver = make_solver(cfg)
    solver.load_state(source.state())
    volume = float(np.sum(solver.grid.cell_volumes))
    totals = {"sources": 0.0, "diffusion": 0.0, "convection": 0.0, "pressure": 0.0}
    project = solver._project

    def measured_projection(u, dt, deps_dt=None):
        before = 0.5 * float(np.sum(np.sum(u.interior ** 2, axis=0) * solver.grid.cell_volumes))
        faces = project(u, dt, deps_dt)
        after = 0.5 * float(np.sum(np.sum(u.interior ** 2, axis=0) * solver.grid.cell_volumes))
        totals["pressure"] += after - before
        return faces

    solver._project = measured_projection
    e0, t0 = solver.kinetic_energy(), solver.time
    for _ in range(int(steps)):
        rates = solver.energy_rates()
        rate = solver.cfl(1.0)
        dt = min(cfg.dt_max, cfg.cfl / rate) if rate > 0 else cfg.dt_max
        for key in totals:
            totals[key] += rates[key] * dt
        solver.step(dt)
    window = solver.time - t0
    out = {k: v / window / volume for k, v in totals.items()}
    out["dE_dt"] = (solver.kinetic_energy() - e0) / window / volume
    out["time_stepping"] = out["dE_dt"] - sum(out[k] for k in totals)
    out.update(window=window, steps=int(steps), interpolation=cfg.interpolation, les=cfg.les)
    return out


# ---------------------------------------------------------------------- DNS reference
DNS_FILE = "mkm1999_channel_re180.csv"


def dns_profiles():
    """Moser, Kim & Mansour (1999) channel DNS at Re_tau = 178.12 (packaged copy of the
    reference file): dict of arrays ``yplus, uplus, urms, vrms, wrms, uv`` (wall to centre,
    u_tau units) and the derived ``bulk_velocity`` (trapezoidal mean of U+ over y/h in
    [0, 1]), ``cf = 2 / U_b+^2``, ``max_urms`` and ``yplus_max_urms``."""
    _, rows = read_reference_csv(experiment_file(DNS_FILE))
    col = {k: np.array([r[k] for r in rows]) for k in rows[0]}
    eta = col["y_over_h"]
    out = {"yplus": col["y_plus"], "uplus": col["U_plus"],
           "urms": np.sqrt(col["uu_plus"]), "vrms": np.sqrt(col["vv_plus"]),
           "wrms": np.sqrt(col["ww_plus"]), "uv": col["uv_plus"]}
    out["bulk_velocity"] = float(np.trapezoid(col["U_plus"], eta) / (eta[-1] - eta[0]))
    out["cf"] = 2.0 / out["bulk_velocity"] ** 2
    out["max_urms"] = float(np.max(out["urms"]))
    out["yplus_max_urms"] = _peak_position(out["yplus"], out["urms"])
    return out


def has_dns(cfg):
    """Whether the packaged DNS (Moser, Kim & Mansour 1999, Re_tau = 178) is the reference of
    a channel at ``cfg.re_tau``; other Re_tau are compared with Dean's correlation and the
    log law only."""
    return abs(cfg.re_tau - 180.0) <= 5.0


def dns_comparison(metrics, profiles):
    """Errors of a run against the DNS (``dns_profiles``): U_b+, C_f, the peak u_rms+ and its
    y+, and the rms differences of U+, u', v', w', -u'v' over the DNS points inside the
    run's first and last cell centres (the run's profile linearly interpolated in y+)."""
    dns = dns_profiles()
    out = {"dns_bulk_velocity": dns["bulk_velocity"], "dns_cf": dns["cf"],
           "dns_max_urms_plus": dns["max_urms"], "dns_yplus_max_urms": dns["yplus_max_urms"],
           "bulk_velocity_error_dns": metrics["bulk_velocity"] / dns["bulk_velocity"] - 1.0,
           "cf_error_dns": metrics["cf_nominal"] / dns["cf"] - 1.0,
           "max_urms_error_dns": metrics["max_urms_plus"] / dns["max_urms"] - 1.0}
    yp = profiles["yplus"]
    inside = (dns["yplus"] >= yp[0]) & (dns["yplus"] <= yp[-1])
    for name, sign in (("uplus", 1.0), ("urms", 1.0), ("vrms", 1.0), ("wrms", 1.0),
                       ("uv", 1.0)):
        les = np.interp(dns["yplus"][inside], yp, profiles[name])
        out[f"rms_difference_{name}_dns"] = float(np.sqrt(np.mean(
            (les - sign * dns[name][inside]) ** 2)))
    return out


# ---------------------------------------------------------------------- output
def write_outputs(run, output_dir, command="", note=""):
    """Figures, profiles.csv, metrics.json and README.md of a (finished or stopped) run."""
    from matplotlib.figure import Figure

    out = Path(output_dir)
    out.mkdir(parents=True, exist_ok=True)
    cfg = run.cfg
    metrics, prof = run.statistics()
    series = np.asarray(run.series, dtype=np.float64).reshape(-1, len(SERIES_NAMES))
    timings = run.timings
    dts = series[:, 2] if series.size else None
    metrics.update(config=json.loads(cfg.to_json()),
                   dt_min=None if dts is None else float(dts.min()),
                   dt_max=None if dts is None else float(dts.max()),
                   dt_mean=None if dts is None else float(dts.mean()),
                   solver_seconds=timings)
    # transition diagnostics from the time series
    if series.size:
        late = series[series[:, 1] >= max(cfg.stats_start, 0.0)]
        if late.size:
            metrics["series_window_mean"] = {
                "bulk_velocity": float(late[:, 4].mean()),
                "u_tau_lower": float(late[:, 5].mean()),
                "u_tau_upper": float(late[:, 6].mean()),
                "v_rms_centre": float(late[:, 7].mean())}
    converged = bool(prof is not None and metrics.get("averaging_duration", 0.0) >= 20.0
                     and abs(metrics.get("u_tau_measured", 0.0) - 1.0) < 0.05)
    # statistically converged: a long window, the mean wall shear balancing the body force
    # (stationary U_b). This says nothing about the accuracy of the LES itself.
    metrics["statistically_converged"] = converged
    if prof is not None and has_dns(cfg):
        metrics.update(dns_comparison(metrics, prof))
    metrics["summary"] = {k: metrics.get(k) for k in
                          ("bulk_velocity", "bulk_velocity_dean", "cf_error_nominal",
                           "uplus_centre", "loglaw_rms_deviation_30_150", "u_tau_measured",
                           "averaging_duration", "statistically_converged")}

    fig = Figure(figsize=(10, 4))
    ax1, ax2 = fig.subplots(1, 2)
    if series.size:
        ax1.plot(series[:, 1], series[:, 4], label="U_b")
        ax1.set_xlabel("t u_tau / h")
        ax1.set_ylabel("U_b / u_tau")
        axb = ax1.twinx()
        axb.plot(series[:, 1], series[:, 5], "r-", lw=0.8, label="u_tau lower")
        axb.plot(series[:, 1], series[:, 6], "m-", lw=0.8, label="u_tau upper")
        axb.plot(series[:, 1], series[:, 7], "g-", lw=0.8, label="v' centre")
        axb.set_ylabel("u_tau (wall shear), v'_rms centre")
        axb.legend(loc="lower right", fontsize=7)
        ax1.axvline(cfg.stats_start, color="k", ls=":", lw=0.8)
        ax1.set_title("history (dotted: start of averaging)")
    if prof is not None:
        yp = np.logspace(-0.5, math.log10(cfg.re_tau), 100)
        ax2.semilogx(prof["yplus"], prof["uplus"], "o-", ms=3, label="LES (u_tau = 1)")
        ax2.semilogx(prof["yplus_m"], prof["uplus_m"], "s", ms=2, mfc="none",
                     label=f"LES (measured u_tau = {metrics['u_tau_measured']:.3f})")
        ax2.semilogx(yp[yp < 15], yp[yp < 15], "k--", lw=0.8, label="u+ = y+")
        ax2.semilogx(yp[yp > 5], np.log(yp[yp > 5]) / KAPPA + B_LOG, "k-", lw=0.8,
                     label="log law 0.41, 5.2")
        if has_dns(cfg):
            dns = dns_profiles()
            ax2.semilogx(dns["yplus"][1:], dns["uplus"][1:], "r-", lw=1.2,
                         label="DNS, Moser, Kim & Mansour 1999")
        ax2.set_xlabel("y+")
        ax2.set_ylabel("u+")
        ax2.legend(fontsize=7)
        ax2.set_title(f"mean velocity, averaged t = {metrics['averaging_window'][0]:g}.."
                      f"{run.time:.1f}")
    fig.tight_layout()
    fig.savefig(out / "uplus_yplus.png", dpi=120)

    if prof is not None:
        fig = Figure(figsize=(10, 7))
        axes = fig.subplots(2, 2).ravel()
        dns = dns_profiles() if has_dns(cfg) else None
        for ax, key, sign, label in zip(axes, ("urms", "vrms", "wrms", "uv"),
                                        (1.0, 1.0, 1.0, -1.0),
                                        ("u'_rms+", "v'_rms+", "w'_rms+", "-<u'v'>+")):
            ax.plot(prof["yplus"], sign * prof[key], "o-", ms=3, label="grainflow (resolved)")
            if dns is not None:
                ax.plot(dns["yplus"], sign * dns[key], "r-", lw=1.2, label="DNS (MKM 1999)")
            ax.set_xlabel("y+")
            ax.set_ylabel(label)
            ax.set_xlim(0.0, cfg.re_tau)
            ax.legend(fontsize=7)
        fig.suptitle(f"{cfg.nx} x {cfg.ny} x {cfg.nz}, {cfg.les or 'no model'}, Re_tau "
                     f"{cfg.re_tau:g}: resolved stresses"
                     + (" against the DNS" if dns is not None else "") + " (u_tau = 1)")
        fig.tight_layout()
        fig.savefig(out / "rms_profiles.png", dpi=120)
        with open(out / "profiles.csv", "w") as handle:
            keys = ("y", "yplus", "uplus", "urms", "vrms", "wrms", "uv", "nut_over_nu")
            handle.write(",".join(keys) + "\n")
            for i in range(prof["y"].size):
                handle.write(",".join(f"{prof[k][i]:.8g}" for k in keys) + "\n")
    write_json(out / "metrics.json", _jsonable(metrics))
    (out / "README.md").write_text(_readme(run, metrics, command, note))
    return metrics


def _jsonable(obj):
    if isinstance(obj, dict):
        return {k: _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, (np.floating, float)):
        return None if not np.isfinite(obj) else float(obj)
    if isinstance(obj, np.integer):
        return int(obj)
    return obj


def _fmt(x, spec=".4g"):
    return "n/a" if x is None or (isinstance(x, float) and not np.isfinite(x)) \
        else format(x, spec)


def _readme(run, m, command, note):
    cfg = run.cfg
    g = run.grid
    dy = np.asarray(g.widths[1])
    lines = [
        f"# Turbulent channel, Re_tau = {cfg.re_tau:g}: {cfg.nx} x {cfg.ny} x {cfg.nz}, "
        f"{cfg.les or 'no model'}, {cfg.interpolation} interpolation",
        "",
        "Generated by `grainflow.validation.channel_flow` (`grainflow validate channel-180`).",
        "",
        "## What was run",
        "",
        f"- Command: `{command}`" if command else "- Command: (see below)",
        f"- Domain {cfg.lx:.4f} x 2 x {cfg.lz:.4f} (2 pi h x 2 h x pi h), h = 1, "
        f"nu = 1/{cfg.re_tau:g}, body force (mean pressure gradient) {cfg.body_force:g}, rho = 1",
        f"- Grid {cfg.nx} x {cfg.ny} x {cfg.nz} = {cfg.nx * cfg.ny * cfg.nz} cells; uniform x, z "
        f"(dx+ = {cfg.lx / cfg.nx * cfg.re_tau:.1f}, dz+ = {cfg.lz / cfg.nz * cfg.re_tau:.1f}); "
        f"y: Tanh(beta = {cfg.beta:g}) both walls, first cell y+ = {dy[0] * cfg.re_tau:.2f}, "
        f"largest dy+ = {dy.max() * cfg.re_tau:.1f}",
        f"- LES: {cfg.les or 'none'}"
        + (f", average_axes = {cfg.average_axes}, clip [0, 0.04]"
           if cfg.les == "dynamic-smagorinsky" else "")
        + (f", options {cfg.les_options}" if cfg.les_options else "")
        + f"; FlowSolver interpolation {cfg.interpolation!r}",
        f"- Time step: CFL {cfg.cfl:g} (dt max {cfg.dt_max:g}); dt used "
        f"{_fmt(m.get('dt_min'))} .. {_fmt(m.get('dt_max'))} (mean {_fmt(m.get('dt_mean'))})",
        f"- Simulated time {run.time:.3f} h/u_tau in {run.steps} steps; "
        f"wall time {run.wall_total:.0f} s (2 shared cores); solver split momentum / les / "
        f"pressure = " + " / ".join(f"{v:.0f} s" for v in m["solver_seconds"].values()),
        f"- Initial condition: {cfg.initial} (Reichardt mean + vortices amplitude "
        f"{cfg.vortex_amplitude:g} + noise {cfg.noise_amplitude:g}), seed {cfg.seed}",
        f"- Averaging: from t = {(m.get('averaging_window') or [cfg.stats_start])[0]:g} to "
        f"t = {run.time:.3f} ({_fmt(m.get('averaging_duration'), '.2f')} h/u_tau), "
        f"every {cfg.stats_every} steps, {m.get('samples', 0)} samples, over x and z and "
        f"both halves (folded)",
        "",
        "## Results",
        "",
        "| quantity | value | reference |",
        "|---|---|---|",
    ]
    dns_rows = [
        f"| U_b / u_tau | {_fmt(m.get('bulk_velocity'))} | DNS {_fmt(m.get('dns_bulk_velocity'))}"
        f" (error {_fmt(m.get('bulk_velocity_error_dns'), '+.1%')}) |",
        f"| C_f = 2 u_tau^2/U_b^2 (u_tau = 1) | {_fmt(m.get('cf_nominal'))} | DNS "
        f"{_fmt(m.get('dns_cf'))} (error {_fmt(m.get('cf_error_dns'), '+.1%')}) |",
        f"| max u'+ (at y+) | {_fmt(m.get('max_urms_plus'))} "
        f"({_fmt(m.get('yplus_max_urms'), '.1f')}) | DNS {_fmt(m.get('dns_max_urms_plus'))} "
        f"({_fmt(m.get('dns_yplus_max_urms'), '.1f')}), error "
        f"{_fmt(m.get('max_urms_error_dns'), '+.1%')} |",
        "| rms difference to the DNS: U+, u', v', w', u'v' | "
        + ", ".join(_fmt(m.get(f'rms_difference_{k}_dns'), '.3f')
                    for k in ("uplus", "urms", "vrms", "wrms", "uv")) + " | 0 |",
    ]
    lines += dns_rows if has_dns(cfg) else []
    lines += [
        f"| U_b / u_tau | {_fmt(m.get('bulk_velocity'))} | Dean at u_tau = 1: "
        f"{_fmt(m.get('bulk_velocity_dean'))} |",
        f"| Re_b = 2 h U_b / nu | {_fmt(m.get('re_b'), '.0f')} | |",
        f"| C_f = 2 u_tau^2/U_b^2 (u_tau = 1) | {_fmt(m.get('cf_nominal'))} | Dean "
        f"{_fmt(m.get('cf_dean'))} (error {_fmt(m.get('cf_error_nominal'), '+.1%')}) |",
        f"| C_f with measured wall shear | {_fmt(m.get('cf_measured'))} | error "
        f"{_fmt(m.get('cf_error_measured'), '+.1%')} |",
        f"| u_tau from mean wall shear | {_fmt(m.get('u_tau_measured'))} | 1 (force balance) |",
        f"| u+ at centre | {_fmt(m.get('uplus_centre'))} | log law at y+ = {cfg.re_tau:g}: "
        f"{_fmt(m.get('uplus_centre_loglaw'))} |",
        f"| rms(u+ - log law), 30 < y+ < 150 | {_fmt(m.get('loglaw_rms_deviation_30_150'))} | "
        f"0 |",
        f"| same with measured u_tau | "
        f"{_fmt(m.get('loglaw_rms_deviation_30_150_measured_utau'))} | 0 |",
        f"| max u'+ (at y+) | {_fmt(m.get('max_urms_plus'))} "
        f"({_fmt(m.get('yplus_max_urms'), '.1f')}) | |",
        f"| max v'+, w'+ | {_fmt(m.get('max_vrms_plus'))}, {_fmt(m.get('max_wrms_plus'))} | |",
        f"| max difference of the two halves' mean u / max u | "
        f"{_fmt(m.get('half_asymmetry'))} | 0 (symmetry; statistical error) |",
        "",
        f"Statistically converged (averaging >= 20 h/u_tau and measured u_tau within 5% of 1): "
        f"**{m.get('statistically_converged')}** (this is about the averaging, not about the "
        f"accuracy of the LES against the references).",
        "",
        "Figures: `uplus_yplus.png` (history of U_b, wall u_tau and centre v'; u+ vs y+ with "
        + ("the DNS, " if has_dns(cfg) else "") + "the log law and u+ = y+), "
        "`rms_profiles.png` (resolved u', v', w', -u'v'"
        + (" against the DNS of Moser, Kim & Mansour 1999" if has_dns(cfg) else "")
        + "). Data: `profiles.csv`, `metrics.json`.",
        "",
    ]
    if note:
        lines += ["## Notes", "", note, ""]
    return "\n".join(lines)


# ---------------------------------------------------------------------- registry entry
RECORDS = "records"


def run(output_dir, quick=False):
    """``grainflow validate channel-180``: the figures, metrics and the study table of every
    committed run record ``output_dir/records/*.npz`` (``ChannelRun.export_record``; the
    runs themselves take 15-90 min each, see the README there), re-derived from the
    records alone. ``quick``: a tiny short run in ``output_dir/run`` (for tests)."""
    out = Path(output_dir)
    if quick:
        cfg = ChannelConfig(nx=8, ny=16, nz=8, end_time=0.05, stats_start=0.0, stats_every=2,
                            progress_every=10 ** 9)
        r = ChannelRun(out / "run", cfg, progress=False)
        r.advance()
        return write_outputs(r, out, "grainflow validate channel-180 --quick",
                             "Quick mode: a smoke run only, no physics to compare.")
    records = sorted((out / RECORDS).glob("*.npz"))
    if not records:
        raise FileNotFoundError(
            f"{out / RECORDS}: no channel run records (*.npz); make one with `python -m "
            f"grainflow.validation.channel_flow --run-dir RUN ... --export "
            f"{out / RECORDS}/NAME.npz`")
    return write_study(records, out)


def write_study(records, output_dir):
    """One output folder per record (``write_outputs``), the table ``study.md`` and the
    figure ``study.png`` (u+ and u'_rms+ of every record with the DNS); returns
    ``{"records": {name: metrics}, "summary": {name: errors against the DNS}}``."""
    from matplotlib.figure import Figure

    out = Path(output_dir)
    results, rows, other_rows = {}, [], []
    fig = Figure(figsize=(11, 4.5))
    ax_u, ax_r = fig.subplots(1, 2)
    fig_other = Figure(figsize=(6, 4.5))
    ax_other = fig_other.subplots(1, 1)
    for path in records:
        path = Path(path)
        stored = StoredRun(path)
        m = write_outputs(stored, out / path.stem,
                          f"grainflow validate channel-180 (record {RECORDS}/{path.name})")
        cfg = stored.cfg
        prof = stored.statistics()[1]
        if prof is not None and not has_dns(cfg):  # against Dean and the log law
            m.update(batch_uncertainty(stored))
            results[path.stem] = m
            ax_other.semilogx(prof["yplus"], prof["uplus"], ".-", ms=3, lw=0.8,
                              label=f"{path.stem} (Re_tau = {cfg.re_tau:g})")
            other_rows.append(
                f"| {path.stem} | {cfg.re_tau:g} | {cfg.nx} x {cfg.ny} x {cfg.nz} | "
                f"{cfg.les or 'none'} | {m['averaging_window'][0]:g}-"
                f"{m['averaging_window'][1]:.0f} | {m['bulk_velocity']:.2f} +- "
                f"{2 * m['bulk_velocity_standard_error']:.2f} (Dean {m['bulk_velocity_dean']:.2f}, "
                f"{m['bulk_velocity'] / m['bulk_velocity_dean'] - 1:+.1%}) | "
                f"{m['cf_nominal']:.5f} (Dean {m['cf_dean']:.5f}, {m['cf_error_nominal']:+.1%}) | "
                f"{m['uplus_centre']:.2f} (log law {m['uplus_centre_loglaw']:.2f}) | "
                f"{m['loglaw_rms_deviation_30_150']:.2f} | {m['max_urms_plus']:.2f} at "
                f"{m['yplus_max_urms']:.1f} |")
            continue
        if prof is None:  # no statistics window after stats_start yet
            rows.append(f"| {path.stem} | {cfg.nx} x {cfg.ny} x {cfg.nz} | "
                        f"{cfg.les or 'none'} | {cfg.interpolation} | none after "
                        f"t = {cfg.stats_start:g} (run to t = {stored.time:.1f}) | | | | |")
            continue
        m.update(batch_uncertainty(stored))
        results[path.stem] = m
        ax_u.semilogx(prof["yplus"], prof["uplus"], ".-", ms=3, lw=0.8, label=path.stem)
        ax_r.plot(prof["yplus"], prof["urms"], ".-", ms=3, lw=0.8, label=path.stem)
        rows.append(
            f"| {path.stem} | {cfg.nx} x {cfg.ny} x {cfg.nz} | {cfg.les or 'none'}"
            f"{' ' + str(cfg.les_options) if cfg.les_options else ''} | {cfg.interpolation} | "
            f"{m['averaging_window'][0]:g}-{m['averaging_window'][1]:.0f} | "
            f"{m['bulk_velocity']:.2f} +- {2 * m['bulk_velocity_standard_error']:.2f} "
            f"({m['bulk_velocity_error_dns']:+.1%}) | "
            f"{m['cf_nominal']:.5f} ({m['cf_error_dns']:+.1%}) | "
            f"{m['max_urms_plus']:.2f} +- {2 * m['max_urms_standard_error']:.2f} at "
            f"{m['yplus_max_urms']:.1f} "
            f"({m['max_urms_error_dns']:+.1%}) | {m['rms_difference_vrms_dns']:.3f}, "
            f"{m['rms_difference_wrms_dns']:.3f}, {m['rms_difference_uv_dns']:.3f} |")
    dns = dns_profiles()
    ax_u.semilogx(dns["yplus"][1:], dns["uplus"][1:], "k-", lw=1.5, label="DNS (MKM 1999)")
    ax_r.plot(dns["yplus"], dns["urms"], "k-", lw=1.5, label="DNS (MKM 1999)")
    ax_u.set_xlabel("y+")
    ax_u.set_ylabel("U+")
    ax_r.set_xlabel("y+")
    ax_r.set_ylabel("u'_rms+ (resolved)")
    ax_r.set_xlim(0.0, 180.0)
    ax_u.legend(fontsize=6)
    ax_r.legend(fontsize=6)
    fig.tight_layout()
    fig.savefig(out / "study.png", dpi=120)
    if other_rows:
        yp = np.logspace(0.0, np.log10(600.0), 200)
        ax_other.semilogx(yp[yp > 20], np.log(yp[yp > 20]) / KAPPA + B_LOG, "k--", lw=1.0,
                          label=f"log law (kappa = {KAPPA}, B = {B_LOG})")
        ax_other.semilogx(yp[yp < 12], yp[yp < 12], "k:", lw=1.0, label="u+ = y+")
        ax_other.set_xlabel("y+")
        ax_other.set_ylabel("U+")
        ax_other.legend(fontsize=7)
        fig_other.tight_layout()
        fig_other.savefig(out / "study_other_re_tau.png", dpi=120)
    lines = [
        "# Channel Re_tau = 180: every run against the DNS",
        "",
        f"Generated by `grainflow validate channel-180` from `{RECORDS}/*.npz`. Against the DNS "
        f"of Moser, Kim & Mansour (1999), Re_tau = 178.12: U_b+ = {dns['bulk_velocity']:.2f}, "
        f"C_f = {dns['cf']:.5f}, peak u'_rms+ = {dns['max_urms']:.2f} at y+ = "
        f"{dns['yplus_max_urms']:.1f}. Errors in brackets; the last column is the rms "
        f"difference of the v', w' and u'v' profiles from the DNS (u_tau units); +- is twice "
        f"the standard error from 5 consecutive batches of the averaging window.",
        "",
        "| record | grid | model | interpolation | averaging [h/u_tau] | U_b+ | C_f | "
        "peak u'+ at y+ | rms diff. v', w', u'v' |",
        "|---|---|---|---|---|---|---|---|---|",
        *rows, ""]
    if other_rows:
        lines += [
            "## Other Reynolds numbers: against Dean's correlation and the log law", "",
            "Dean (1978): C_f = 0.073 Re_b^-1/4 (Re_b = 2 h U_b / nu), its U_b+ at u_tau = 1 "
            f"from 2 / U_b+^2 = C_f; log law U+ = ln(y+) / {KAPPA} + {B_LOG}; u+ at the "
            "centre against the log law at y+ = Re_tau; rms(U+ - log law) over 30 < y+ < 150 "
            "(`study_other_re_tau.png`). No DNS profiles are packaged at these Re_tau.", "",
            "| record | Re_tau | grid | model | averaging [h/u_tau] | U_b+ | C_f | U_c+ | "
            "rms(U+ - log law) | peak u'+ at y+ |",
            "|---|---|---|---|---|---|---|---|---|---|",
            *other_rows, ""]
    (out / "study.md").write_text("\n".join(lines))
    summary = {name: {k: round(m[k], 4) for k in ("bulk_velocity_error_dns", "cf_error_dns",
                                                  "max_urms_error_dns", "cf_error_nominal")
                      if k in m}
               for name, m in results.items()}
    return {"records": results, "summary": summary}


def _les_options(items):
    """{key: JSON value} from ``KEY=VALUE`` words (lists become tuples)."""
    out = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep:
            raise SystemExit(f"--les-option {item!r}: expected KEY=VALUE")
        v = json.loads(value)
        out[key.strip()] = tuple(v) if isinstance(v, list) else v
    return out or None


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--run-dir", default="runs/channel_180")
    p.add_argument("--end-time", type=float, default=None, help="simulated time [h/u_tau]")
    p.add_argument("--wall-limit", type=float, default=None, help="stop after [s] of wall time")
    p.add_argument("--steps", type=int, default=None)
    p.add_argument("--nx", type=int, default=32)
    p.add_argument("--ny", type=int, default=48)
    p.add_argument("--nz", type=int, default=32)
    p.add_argument("--re-tau", type=float, default=180.0,
                   help="friction Reynolds number u_tau h / nu (the DNS comparison is at 180)")
    p.add_argument("--beta", type=float, default=1.8,
                   help="wall-normal stretching of the Tanh grid (first cell y+ grows with "
                        "Re_tau at a fixed beta)")
    p.add_argument("--stats-start", type=float, default=10.0,
                   help="start of the averaging window [h/u_tau] (statistics are kept in "
                        "windows of stats_window from t = 0, so this may change later)")
    p.add_argument("--checkpoint-seconds", type=float, default=300.0)
    p.add_argument("--initial", default="turbulent",
                   help="turbulent, rest, or another run's checkpoint.npz to interpolate")
    p.add_argument("--les", default="dynamic-smagorinsky",
                   help="subgrid model: none, smagorinsky, dynamic-smagorinsky")
    p.add_argument("--les-option", action="append", default=[], metavar="KEY=VALUE",
                   help="an LES model option, VALUE as JSON (e.g. van_driest_a_plus=26, "
                        "filter_axes=[0,2])")
    p.add_argument("--interpolation", default="mean", choices=INTERPOLATIONS,
                   help="FlowSolver interpolation (linear: the scheme before 0.2)")
    p.add_argument("--postprocess", metavar="DIR", help="only write outputs into DIR")
    p.add_argument("--note", default="")
    p.add_argument("--budget", type=int, metavar="STEPS", help="only print the kinetic-energy "
                   "budget of STEPS steps from the run's checkpoint (JSON; energy_budget)")
    p.add_argument("--export", metavar="NPZ", help="only write the run's reduced record "
                   "(statistics windows, thinned time series, configuration) to NPZ")
    args = p.parse_args(argv)
    if not (args.re_tau > 0.0 and math.isfinite(args.re_tau)):
        p.error(f"--re-tau = {args.re_tau!r}: allowed a finite value > 0")
    if not (args.beta > 0.0 and math.isfinite(args.beta)):
        p.error(f"--beta = {args.beta!r}: allowed a finite stretching > 0")
    cfg = ChannelConfig(nx=args.nx, ny=args.ny, nz=args.nz, stats_start=args.stats_start,
                        re_tau=args.re_tau, beta=args.beta,
                        les=None if args.les == "none" else args.les,
                        interpolation=args.interpolation, initial=args.initial,
                        les_options=_les_options(args.les_option),
                        checkpoint_seconds=args.checkpoint_seconds,
                        end_time=args.end_time if args.end_time is not None else 40.0)
    r = ChannelRun(args.run_dir, cfg)
    if args.export:
        print(r.export_record(args.export))
        return 0
    if args.budget:
        print(json.dumps(energy_budget(r.solver, r.cfg, args.budget)))
        return 0
    if args.postprocess:
        words = list(sys.argv[1:] if argv is None else argv)
        if "--note" in words:  # the note goes into the README's notes, not the command
            i = words.index("--note")
            words = words[:i] + words[i + 2:]
        m = write_outputs(r, args.postprocess, "python -m grainflow.validation.channel_flow "
                          + " ".join(words) + (" --note ..." if args.note else ""), args.note)
        print(json.dumps(m["summary"]))
        return 0
    try:
        r.advance(steps=args.steps, wall_limit=args.wall_limit, handle_signals=True)
    except RunStopped as exc:  # an instability or a failed write, after its checkpoint
        print(f"channel: {exc}", file=sys.stderr, flush=True)
        return exc.exit_code
    return 0


if __name__ == "__main__":
    sys.exit(main())
