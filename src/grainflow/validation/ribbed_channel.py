"""Turbulent ribbed channel (Casarsa & Arts 2005): LES with blocked-cell ribs against PIV.

Kind of evidence: *against experiment* (PIV of Casarsa & Arts 2005, J. Turbomach. 127,
packaged as ``data/experiments/casarsa2005_ribbed_channel.csv`` with its provenance).

Set-up (the FDS verification case's layout of the experiment): one rib of height and width h
on the floor of a square channel of side D = 3 h, periodic along x over the pitch P = 10 h,
the rib spanning the channel (-0.5 < x/h < 0.5), no-slip walls on the floor, roof and both
sides, Re = U_b D / nu = 40,000 with the bulk velocity U_b held by a uniform body force
(``target_bulk_velocity``). h = 0.1 m, U_b = 1 m/s, nu = 7.5e-6 m^2/s. Uniform grid of
``cells_per_rib`` cells per h on every axis (8: 80 x 24 x 24; 12: 120 x 36 x 36), or with
``wall_cell`` the same cell counts clustered at the floor, the rib top's plane, the roof and
the side walls (``wall_refined_faces``); the LES
model as chosen (``les``; Vreman by default: it needs no wall distance and vanishes in pure
shear), no wall model (the first cell centre at y+ of order 10-30 here: a wall-unresolved
LES whose separated shear layers carry the flow). Started from U_b plus seeded random
perturbations of 30 %, time step held at an advective CFL of ``CFL`` (AB2 / CN).

Statistics (time means over ``stats_start`` .. end, every step) on the mid-span plane (the
mean of the two central z layers): U, V and u_rms. Compared with the PIV:

* the mean streamwise velocity along a line close to the floor between the ribs, at
  ``LINE_HEIGHT`` = 0.0625 h (the data do not state the line's height; the FDS cases use
  0.0625 h and 0.094 h): rms difference in U/U_b, and the reattachment point (U from negative
  to positive behind the rib) against the PIV's x/h = 4.17 (3.67 h behind the rib);
* U/U_b above the rib centre from y = h to 2.78 h: rms difference;
* u_rms/U_b along the line: rms difference.

Long runs: ``python -m grainflow.validation.ribbed_channel --run-dir runs/rc8
--cells-per-rib 8 --end-time 60 --stats-start 15`` (``RibbedChannelModel`` run by the run loop
``simulation.Simulation``: checkpoints every 5 min of wall time, restart by running the same
command; SIGTERM / SIGINT write a checkpoint and stop); then
``--export validation/ribbed-channel/records/rc8.npz``; ``grainflow validate ribbed-channel``
re-derives every figure and number from the committed records.

On ranks: ``mpiexec -bind-to core -n N python -m grainflow.validation.ribbed_channel ...``
(the ``[mpi]`` extra) splits the grid into N blocks (along x on 2-4 ranks: the span axis z
is held whole for the statistics, the solver's implicit axis for its line solves); each
rank runs cores / N threads, on the cores the launcher binds it to (``_ranks``). The
checkpoint is the whole domain's, so a run continues on any rank count or on one process
(``tests/mpi/check_ribbed_channel.py``).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from dataclasses import asdict, dataclass
from pathlib import Path

import numba
import numpy as np

from grainflow.data import reference_path, read_reference_csv
from grainflow.errors import InstabilityError
from grainflow.fluid.solver import FlowSolver
from grainflow.io.timeseries import read_timeseries
from grainflow.numerics.blocked import box_mask
from grainflow.numerics.boundaries import BoundaryConditions, Dirichlet, Periodic
from grainflow.numerics.grids import StructuredGrid, Tanh, Uniform
from grainflow.numerics.operators import reattachment_distance
from grainflow.parallel.blocks import RanksOfBlock
from grainflow.parallel.communicator import world
from grainflow.parallel.launcher import launched_size, threads_per_rank
from grainflow.simulation.simulation import RunOutput, RunSettings, RunStopped, RunTime, \
    Simulation
from grainflow.validation import write_json

RIB = 0.1  # h [m]
BULK = 1.0  # U_b [m/s]
REYNOLDS = 40000.0  # U_b D / nu, D = 3 h
X_RANGE = (-4.0 * RIB, 6.0 * RIB)  # one pitch P = 10 h, rib centred on x = 0
HEIGHT = 3.0 * RIB
SPAN = 3.0 * RIB
CFL = 0.4
LINE_HEIGHT = 0.0625  # y / h of the near-floor line
PIV_REATTACHMENT = 4.17  # x/h where the PIV line velocity turns positive (data, interpolated)
DATA_FILE = "casarsa2005_ribbed_channel.csv"
RECORDS = Path("validation/ribbed-channel/records")


@dataclass
class RibbedChannelConfig:
    """Parameters of one run (module docstring)."""

    cells_per_rib: int = 8
    les: str = "vreman"
    end_time: float = 60.0  # s (P / U_b = 1 s: flow-throughs)
    stats_start: float = 15.0  # s
    seed: int = 2005
    pressure_tolerance: float = 1e-6
    #: first cell width / h at the floor, the rib top's plane, the roof and the side walls
    #: (``wall_refined_faces``); None: the uniform grid
    wall_cell: float | None = None

    @property
    def viscosity(self):
        return BULK * HEIGHT / REYNOLDS


def make_flow(cfg, comm=None):
    """The FlowSolver with the rib as blocked cells; with ``comm`` of more than one rank,
    this rank's block of it (``FlowSolver.on_ranks``, the span axis z held whole: the
    mid-span statistics square the mean of its two central layers)."""
    n = cfg.cells_per_rib
    lower = (X_RANGE[0], 0.0, 0.0)
    upper = (X_RANGE[1], HEIGHT, SPAN)
    if cfg.wall_cell is None:
        grid = StructuredGrid.uniform(lower, upper, (10 * n, 3 * n, 3 * n))
    else:
        grid = StructuredGrid.stretched(Uniform(X_RANGE[0], X_RANGE[1], 10 * n),
                                        *wall_refined_faces(n, cfg.wall_cell))
    mask, _, moved = box_mask(grid, [((-0.5 * RIB, 0.0, 0.0), (0.5 * RIB, RIB, SPAN))])
    if moved:
        raise ValueError(f"cells_per_rib = {n}: the rib is not on grid lines ({moved[0]})")
    bc = BoundaryConditions.from_axes(Periodic(), Dirichlet(0.0), Dirichlet(0.0))
    options = dict(boundary_conditions=bc, kinematic_viscosity=cfg.viscosity,
                   les=None if cfg.les == "none" else cfg.les, target_bulk_velocity=BULK,
                   blocked=mask, pressure_tolerance=cfg.pressure_tolerance)
    if comm is None or comm.size == 1:
        return FlowSolver(grid, **options)
    flow = FlowSolver.on_ranks(grid, comm, prefer_whole=(2,), **options)
    if flow.block.decomposition.dims[2] != 1:
        raise ValueError(f"{comm.size} ranks: the blocks "
                         f"{flow.block.decomposition.describe()} split the span axis z; "
                         f"the mid-span statistics need it whole (fewer ranks)")
    return flow


def wall_refined_faces(cells_per_rib, wall_cell):
    """The y and z faces [m] of the wall-refined grid, with as many cells as the uniform
    one (``3 cells_per_rib`` per axis): y in two pieces, 0 .. h (``cells_per_rib`` cells)
    and h .. 3 h (twice as many), each clustered at both ends by the tanh law
    (``numerics.grids.Tanh.with_first_width``) to a first cell of ``wall_cell`` h at the
    floor, on either side of the rib top's plane and at the roof; z clustered at both side
    walls alike. x stays uniform: a finer x at the rib's faces would shorten the step where
    the flow is fastest (over the rib)."""
    n, width = int(cells_per_rib), float(wall_cell) * RIB
    below = Tanh.with_first_width(0.0, RIB, n, width).faces()
    above = Tanh.with_first_width(RIB, HEIGHT, 2 * n, width).faces()
    y = np.concatenate([below, above[1:]])
    z = Tanh.with_first_width(0.0, SPAN, 3 * n, width).faces()
    return y, z


class RibbedChannelModel(RanksOfBlock):
    """The ribbed channel as a model of the run loop (``simulation.Simulation``): the
    FlowSolver and the mid-span statistics.

    One ``step`` is one solver step of ``dt`` (the last step of a run clipped to its end);
    after ``stats_start`` the mid-span velocity is summed with the weight of the step; every
    20 steps ``dt`` is adapted towards the advective CFL number ``CFL`` (by a factor 0.8 to
    1.2). ``state_dict`` carries the solver state, the sums and ``dt``, so a restart
    continues bit for bit.

    On ranks (``comm`` of more than one rank, ``mpiexec -n N python -m
    grainflow.validation.ribbed_channel ...``) every rank steps its block of the grid and
    sums its part of the mid-span plane; ``state_dict`` gathers the whole domain's state on
    the root rank (None elsewhere), and ``load_state_dict`` takes it on every rank, so a
    checkpoint of any rank count (or of one process) continues on any other.

    Parameters
    ----------
    cfg : RibbedChannelConfig
    initial : bool
        Set the initial velocity (U_b plus seeded perturbations of 30 %, drawn for the whole
        grid on every rank) and step; False for a model whose state comes from a checkpoint
        (``load_state_dict``).
    comm : communicator, optional
        The ranks (``parallel.communicator.world()``); None or one rank: one process.

    Attributes
    ----------
    flow : grainflow.fluid.solver.FlowSolver
    block : grainflow.parallel.blocks.GridBlock or None
        This rank's block (None on one process).
    sums : dict
        ``"u"``: the time integral of the mid-span velocity, shape (3, nx, ny) [m];
        ``"uu"``: that of its streamwise square [m^2/s]; on ranks, this block's cells of
        those.
    stats_time : float
        The time the sums cover [s].
    dt : float
        The next step (before clipping) [s].
    """

    COLUMNS = ("step", "time", "dt", "bulk_velocity", "driving_force", "cfl")
    variable_dt = True

    def __init__(self, cfg, initial=True, comm=None):
        self.cfg = cfg
        self.flow = make_flow(cfg, comm)
        self.block = self.flow.block
        nx, ny, nz = self.flow.grid.shape  # this block's cells (z whole)
        self.mid = slice(nz // 2 - 1, nz // 2 + 1)
        self.sums = {"u": np.zeros((3, nx, ny)), "uu": np.zeros((nx, ny))}
        self.stats_time = 0.0
        self.dt = None
        self._last_row = None  # the last diagnostics (for the progress line)
        if initial:
            rng = np.random.default_rng(cfg.seed)
            u0 = np.zeros((3,) + tuple(self.flow.whole_grid.shape))
            u0[0] = BULK
            u0 += 0.3 * BULK * rng.uniform(-1.0, 1.0, u0.shape)
            self.flow.set_velocity(u0 if self.block is None else self.block.cells(u0))
            self.dt = CFL * float(np.min(self.flow.grid.widths[0])) / (3.0 * BULK)

    @property
    def time(self):
        """Simulated time [s]."""
        return self.flow.time

    @property
    def step_count(self):
        return self.flow.steps

    def step(self, until=None):
        """One step of ``dt``, clipped so as not to pass ``until`` [s]; the statistics and
        the adaptation of ``dt`` (module docstring).

        Raises
        ------
        InstabilityError
            When the CFL number is no longer finite (tested with the adaptation).
        """
        flow = self.flow
        dt = self.dt if until is None else min(self.dt, until - flow.time)
        flow.step(dt)
        if flow.time > self.cfg.stats_start:
            self._accumulate(dt)
        if flow.steps % 20 == 0:
            cfl = flow.cfl(self.dt)
            if not math.isfinite(cfl):
                raise InstabilityError(f"unstable at t = {flow.time:.4g} s (CFL not finite)",
                                       reason="cfl")
            self.dt *= min(1.2, max(0.8, CFL / cfl))

    def _accumulate(self, dt):
        u = self.flow.velocity.interior[:, :, :, self.mid].mean(axis=3)
        self.sums["u"] += dt * u
        self.sums["uu"] += dt * u[0] ** 2
        self.stats_time += dt

    def diagnostics(self):
        """A row of timeseries.csv: step, time [s], dt [s], U_b [m/s], the driving force
        -dp/dx [m/s^2] and the CFL number of ``dt``."""
        flow = self.flow
        self._last_row = {"step": flow.steps, "time": flow.time, "dt": self.dt,
                          "bulk_velocity": flow.bulk_velocity(0),
                          "driving_force": float(flow.driving_force[0]),
                          "cfl": flow.cfl(self.dt)}
        return dict(self._last_row)

    def state_dict(self):
        """The checkpoint's arrays: ``config`` (JSON), ``sum_u``, ``sum_uu``,
        ``stats_time``, ``dt`` and ``fluid_*`` (the solver state); on ranks the whole
        domain's, on the root rank (None elsewhere; collective)."""
        fluid = self.flow.state()
        sums = self.whole_sums()
        if fluid is None:
            return None
        state = {f"fluid_{k}": v for k, v in fluid.items()}
        state.update(config=np.array(json.dumps(asdict(self.cfg))), sum_u=sums["u"],
                     sum_uu=sums["uu"], stats_time=np.array(self.stats_time),
                     dt=np.array(self.dt))
        return state

    def whole_sums(self):
        """A copy of ``sums`` of the whole mid-span plane (on ranks gathered on the root
        rank, None elsewhere; collective)."""
        if self.block is None:
            return {k: v.copy() for k, v in self.sums.items()}
        pieces = self.block.comm.gather((self.block.block, self.sums), root=0)
        if pieces is None:
            return None
        nx, ny, _ = self.flow.whole_grid.shape
        whole = {"u": np.zeros((3, nx, ny)), "uu": np.zeros((nx, ny))}
        for ((x0, x1), (y0, y1), _), sums in pieces:
            whole["u"][:, x0:x1, y0:y1] = sums["u"]
            whole["uu"][x0:x1, y0:y1] = sums["uu"]
        return whole

    def load_state_dict(self, state):
        """Restore a ``state_dict`` (of a model of the same configuration, written on any
        rank count); on ranks every rank takes its block's part."""
        self.flow.load_state({k[6:]: state[k] for k in state if k.startswith("fluid_")})
        sums = {"u": np.array(state["sum_u"]), "uu": np.array(state["sum_uu"])}
        if self.block is not None:
            (x0, x1), (y0, y1), _ = self.block.block
            sums = {"u": sums["u"][:, x0:x1, y0:y1].copy(),
                    "uu": sums["uu"][x0:x1, y0:y1].copy()}
        self.sums = sums
        self.stats_time, self.dt = float(state["stats_time"]), float(state["dt"])

    def work_per_step(self):
        """``(cells, "cell-steps")``: the progress rate in cell-steps per second."""
        return int(np.prod(self.flow.whole_grid.shape)), "cell-steps"

    @property
    def timers(self):
        """Solver seconds in 'momentum', 'les', 'pressure' of this process."""
        return dict(self.flow.timings)

    def progress_text(self):
        """The figures for a progress line: ``dt`` and those of the last time-series row
        (on ranks the root rank alone prints, so nothing here may be collective)."""
        row = self._last_row
        if row is None:
            return f"dt {self.dt:.3e} s"
        return (f"dt {self.dt:.3e} s  U_b {row['bulk_velocity']:.4f} m/s  "
                f"-dp/dx {row['driving_force']:.4f} m/s^2")

    def summary_line(self, summary, output):
        """The line at the end of a run."""
        state = "finished" if summary["completed"] else "stopped"
        return (f"ribbed channel: {state} at t = {summary['time']:.4g} s, step "
                f"{summary['step']}: {summary['wall_time']:.1f} s wall, "
                f"{summary['cell_steps_per_second']:.3g} cell-steps/s, U_b = "
                f"{summary['bulk_velocity']:.4f} m/s; output in {output}")


#: wall seconds between progress lines
PROGRESS_SECONDS = 60.0


def run_settings(cfg, checkpoint_seconds=300.0):
    """The ``simulation.RunSettings`` of a run: a time-series row every 20 steps (and at the
    ends), a checkpoint every ``checkpoint_seconds`` of wall time, a progress line every
    ``PROGRESS_SECONDS``."""
    return RunSettings(
        name="ribbed-channel", kind="ribbed-channel-les", time=RunTime(cfg.end_time),
        output=RunOutput(timeseries_steps=20, checkpoint_first_wall=checkpoint_seconds,
                         checkpoint_wall_interval=checkpoint_seconds,
                         progress_interval=PROGRESS_SECONDS),
        model=cfg)


class RibbedChannelRun:
    """A resumable run in ``run_dir``: a ``RibbedChannelModel`` stepped by
    ``simulation.Simulation`` (checkpoint.npz, timeseries.csv, config.toml, summary.json).

    With a checkpoint in ``run_dir`` the run continues from it; its configuration must be
    ``cfg`` but for the end time (else SystemExit). Only reading it (``export``) leaves the
    folder as it is: the Simulation, which writes there, is made at the first ``run`` or
    ``save``. With ``comm`` of more than one rank the model runs on the ranks
    (``RibbedChannelModel``); the root rank writes the folder.
    """

    def __init__(self, run_dir, cfg, comm=None):
        self.run_dir = Path(run_dir)
        self.run_dir.mkdir(parents=True, exist_ok=True)
        self.cfg = cfg
        self.resumed = self.checkpoint.exists()
        self.model = RibbedChannelModel(cfg, initial=not self.resumed, comm=comm)
        if self.resumed:
            with np.load(self.checkpoint) as data:
                # a key the checkpoint predates takes its default
                saved = {**asdict(RibbedChannelConfig()), **json.loads(str(data["config"]))}
                same = {k: v for k, v in asdict(cfg).items() if k != "end_time"}
                if {k: v for k, v in saved.items() if k != "end_time"} != same:
                    raise SystemExit(f"{self.checkpoint}: written with {saved}, not "
                                     f"{asdict(cfg)}; use another --run-dir")
                self.model.load_state_dict({k: data[k] for k in data.files})
        self._simulation = None

    @property
    def simulation(self):
        """The ``simulation.Simulation`` of the run (made on first use: it prepares the run
        folder, and on a resumed run loads the checkpoint again, the state read here)."""
        if self._simulation is None:
            self._simulation = Simulation(run_settings(self.cfg), self.run_dir, self.model,
                                          restart=self.resumed, stream=sys.stdout)
        return self._simulation

    flow = property(lambda self: self.model.flow)
    sums = property(lambda self: self.model.sums)
    stats_time = property(lambda self: self.model.stats_time)
    dt = property(lambda self: self.model.dt)

    @property
    def checkpoint(self):
        return self.run_dir / "checkpoint.npz"

    def save(self):
        """Write the checkpoint atomically (temporary file, then rename)."""
        self.simulation.write_checkpoint()

    def run(self, wall_limit=None, checkpoint_seconds=300.0, stream=sys.stdout, steps=None):
        """Step to ``cfg.end_time`` (or ``steps`` more steps, or ``wall_limit`` seconds, or
        SIGTERM / SIGINT); progress every minute to ``stream``, a checkpoint every
        ``checkpoint_seconds`` and at the end; returns True when the end time is reached."""
        out = self.simulation.config.output
        out.checkpoint_first_wall = out.checkpoint_wall_interval = checkpoint_seconds
        self.simulation.stream = stream
        try:
            summary = self.simulation.run(wall_limit=wall_limit, steps=steps)
        except RunStopped as exc:
            if exc.exit_code != 130:
                raise
            return False  # a signal: the checkpoint is written
        return summary["completed"]

    def export(self, path):
        """The reduced record (mid-span means, grid centres, window) as a compressed npz
        (on ranks collective, written by the root rank)."""
        if self.stats_time <= 0.0:
            raise SystemExit("no statistics yet (t < stats_start)")
        sums = self.model.whole_sums()
        if sums is None:
            return
        mean = sums["u"] / self.stats_time
        rms = np.sqrt(np.maximum(sums["uu"] / self.stats_time - mean[0] ** 2, 0.0))
        g = self.flow.whole_grid
        window = np.array([self.flow.time - self.stats_time, self.flow.time])
        series = read_timeseries(self.run_dir / "timeseries.csv")
        Path(path).parent.mkdir(parents=True, exist_ok=True)
        np.savez_compressed(path, x=g.centers[0], y=g.centers[1], U=mean[0], V=mean[1],
                            urms=rms, config=json.dumps(asdict(self.cfg)), window=window,
                            steps=self.flow.steps,
                            driving_force=float(self.flow.driving_force[0]),
                            driving_force_mean=window_mean(series["time"],
                                                           series["driving_force"], window))


# ---------------------------------------------------------------- comparison
def piv_data():
    """The packaged PIV series: dict of (abscissa, values) arrays per series."""
    _, rows = read_reference_csv(reference_path("experiments", DATA_FILE))
    out = {}
    for name, xkey, ykey in (("U_line", "x_over_h_U_line", "U_line"),
                             ("urms_line", "x_over_h_urms_line", "urms_line"),
                             ("U_rib", "y_over_h_U_rib", "U_rib")):
        pts = [(r[xkey], r[ykey]) for r in rows if r[xkey] not in ("", None)]
        a = np.array(pts, dtype=float)
        out[name] = (a[:, 0], a[:, 1])
    return out


def line_values(record, field, height=LINE_HEIGHT):
    """Mid-span values of ``field`` at y = height x h, linear in y between cell centres,
    against the distance x/h from the rib centre downstream (0.5 .. 9.5, periodic; sorted,
    rib cells excluded)."""
    y = record["y"] / RIB
    values = np.array([np.interp(height, y, record[field][i]) for i in range(len(record["x"]))])
    x = record["x"] / RIB
    keep = np.abs(x) > 0.5
    x = np.where(x < -0.5, x + (X_RANGE[1] - X_RANGE[0]) / RIB, x)  # behind the rib: 0.5 .. 9.5
    order = np.argsort(x[keep])
    return x[keep][order], values[keep][order]


def rib_profile(record):
    """U above the rib centre (mean of the two central columns) against y/h, from the rib
    top (U = 0 at y = h) up."""
    centre = np.argsort(np.abs(record["x"]))[:2]
    y = record["y"] / RIB
    above = y > 1.0
    u = record["U"][centre].mean(axis=0)[above]
    return np.concatenate([[1.0], y[above]]), np.concatenate([[0.0], u])


def reattachment(x, u):
    """x/h of the reattachment behind the rib: ``numerics.operators.reattachment_distance``
    (the first rise through zero after the deepest reversed flow) over the gap between the
    ribs (x/h from 0.5 to 9.5), measured from the rib centre. (The window was the first half
    of the gap, x/h < 5, until the 12-cells-per-h record crossed at x/h = 5.1: that limit
    came from the laminar study and is not needed where the main recirculation holds the
    deepest reversed flow, as in the PIV and every record.)"""
    near = (x > 0.5) & (x < 9.5)
    return 0.5 + reattachment_distance(x[near] - 0.5, u[near])


def window_mean(time, values, window):
    """Time mean over ``window = (t0, t1)`` [s] of a series sampled at ``time`` (the
    trapezoidal rule over the samples inside the window)."""
    inside = (time >= window[0] - 1e-9) & (time <= window[1] + 1e-9)
    t, v = time[inside], values[inside]
    if t.size < 2:
        raise ValueError(f"fewer than two samples in the window {list(window)} s")
    return float(np.trapezoid(v, t) / (t[-1] - t[0]))


def friction_factor(force):
    """Darcy friction factor ``f = G D_h / (U_b^2 / 2)`` of the mean pressure gradient G: the
    driving force per unit fluid mass ``force`` [m/s^2] acts on the fluid cells, so G is it
    times the fluid share of the box volume (the rib excluded); D_h = D for the square
    channel."""
    fluid_share = 1.0 - RIB * RIB / (HEIGHT * (X_RANGE[1] - X_RANGE[0]))
    return force * fluid_share * HEIGHT / (0.5 * BULK ** 2)


def driving(record):
    """The driving force [m/s^2] and friction factor of a record: from the window's time
    mean of the driving force where the record holds it, else (records exported before
    it was kept) from its last value, marked so."""
    if "driving_force_mean" in record:
        force, source = float(record["driving_force_mean"]), "window mean"
    else:
        force, source = float(record["driving_force"]), \
            "last value (the record keeps no window mean)"
    return {"driving_force_m_s2": force, "driving_force_from": source,
            "driving_force_last_m_s2": float(record["driving_force"]),
            "friction_factor": friction_factor(force)}


def compare(record):
    """Metrics of one record against the PIV (module docstring)."""
    piv = piv_data()
    x, u = line_values(record, "U")
    _, urms = line_values(record, "urms")
    px, pu = piv["U_line"]
    between = (px > 0.5) & (px < 9.5)
    u_at = np.interp(px[between], x, u)
    rx, ru = piv["urms_line"]
    urms_at = np.interp(rx, x, urms)
    qy, qu = piv["U_rib"]
    yr, ur = rib_profile(record)
    prof_at = np.interp(qy, yr, ur)
    xr = reattachment(x, u)
    return {"reattachment_x_over_h": xr, "piv_reattachment_x_over_h": PIV_REATTACHMENT,
            "reattachment_error_h": xr - PIV_REATTACHMENT,
            "line_U_rms_error": float(np.sqrt(np.mean((u_at - pu[between]) ** 2))),
            "line_urms_rms_error": float(np.sqrt(np.mean((urms_at - ru) ** 2))),
            "rib_profile_U_rms_error": float(np.sqrt(np.mean((prof_at - qu) ** 2))),
            **driving(record),
            "window_s": [float(t) for t in record["window"]], "steps": int(record["steps"])}


def run(output_dir, quick=False):
    """Re-derive the comparison from the committed records (``RECORDS``)."""
    output_dir = Path(output_dir)
    output_dir.mkdir(parents=True, exist_ok=True)
    files = sorted(RECORDS.glob("*.npz"))
    if not files:
        raise FileNotFoundError(f"no records in {RECORDS}: run the study first (module "
                                f"docstring)")
    metrics = {"kind": "against experiment (PIV, Casarsa & Arts 2005)", "records": {}}
    records = {}
    for f in files:
        with np.load(f) as data:
            rec = {k: data[k] for k in data.files}
        records[f.stem] = rec
        metrics["records"][f.stem] = {"config": json.loads(str(rec["config"])),
                                      **compare(rec)}
    metrics["summary"] = {k: {m: v[m] for m in ("reattachment_x_over_h", "line_U_rms_error",
                                                 "rib_profile_U_rms_error")}
                          for k, v in metrics["records"].items()}
    write_json(output_dir / "metrics.json", metrics)
    _plot(output_dir / "ribbed_channel.png", records)
    return metrics


def _plot(path, records):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    piv = piv_data()
    fig, axes = plt.subplots(1, 3, figsize=(14, 4))
    axes[0].plot(*piv["U_line"], "ko", ms=3, label="PIV (Casarsa & Arts 2005)")
    axes[1].plot(*piv["urms_line"], "ko", ms=3, label="PIV")
    qy, qu = piv["U_rib"]
    axes[2].plot(qu, qy, "ko", ms=3, label="PIV")
    for name, rec in records.items():
        axes[0].plot(*line_values(rec, "U"), label=name)
        axes[1].plot(*line_values(rec, "urms"), label=name)
        yr, ur = rib_profile(rec)
        axes[2].plot(ur, yr, label=name)
    axes[0].axhline(0.0, color="k", lw=0.5)
    axes[0].set(xlabel="x / h", ylabel="U / U_b", xlim=(0.5, 9.5),
                title=f"near the floor (y = {LINE_HEIGHT} h), mid-span")
    axes[1].set(xlabel="x / h", ylabel="u_rms / U_b", xlim=(0.5, 9.5), title="same line")
    axes[2].set(xlabel="U / U_b", ylabel="y / h", title="above the rib centre")
    for ax in axes:
        ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--run-dir", default="runs/ribbed_channel_8")
    p.add_argument("--cells-per-rib", type=int, default=8)
    p.add_argument("--les", default="vreman")
    p.add_argument("--end-time", type=float, default=60.0)
    p.add_argument("--stats-start", type=float, default=15.0)
    p.add_argument("--wall-cell", type=float, default=None,
                   help="first cell width / h at the walls and the rib top's plane "
                        "(default: the uniform grid)")
    p.add_argument("--wall-limit", type=float, default=None)
    p.add_argument("--export", metavar="NPZ")
    args = p.parse_args(argv)
    cfg = RibbedChannelConfig(cells_per_rib=args.cells_per_rib, les=args.les,
                              end_time=args.end_time, stats_start=args.stats_start,
                              wall_cell=args.wall_cell)
    run_ = RibbedChannelRun(args.run_dir, cfg, comm=_ranks())
    if args.export:
        run_.export(args.export)
        if not run_.model.is_root:
            return 0
        with np.load(args.export) as data:
            print(json.dumps(compare({k: data[k] for k in data.files}), indent=1))
        return 0
    try:
        run_.run(wall_limit=args.wall_limit)
    except RunStopped as exc:  # an instability or a failed write, after its checkpoint
        print(f"ribbed channel: {exc}", file=sys.stderr, flush=True)
        return exc.exit_code
    return 0


def _ranks():
    """The communicator of a run under ``mpiexec -n N`` (N > 1), each rank running cores /
    N threads unless NUMBA_NUM_THREADS says otherwise (``parallel.launcher
    .threads_per_rank``); None for one process. This module's imports start MPI, so its
    ranks cannot pin themselves to cores of their own before it, as ``grainflow run``
    does (``parallel.launcher.pin_rank``): bind them with the launcher (``mpiexec
    -bind-to core``)."""
    if launched_size() <= 1:
        return None
    numba.set_num_threads(min(numba.config.NUMBA_NUM_THREADS, threads_per_rank()))
    return world()


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
