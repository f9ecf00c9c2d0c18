"""Quadrant analysis above the bed of a sediment channel (issue 6; dissertation table 4.4).

A probe at a point (or a small box) above the bed records, at every fluid step or every
``interval`` steps of a ``CoupledModel``:

* the fluid velocity u, v (x streamwise, y vertical) at the probe: trilinear interpolation of
  the cell velocities of the *fluid* grid (``coupling.interpolation.Interpolator``; not the
  coarse dual grid), or the volume mean of the cells whose centres lie in the box;
* the plane means <u>(y), <v>(y) at the probe height (``FlowSolver.plane_average`` over the
  cell layers, linear in y between the layer centres), so u' can be taken about the plane
  mean of the same instant;
* the local particle flux ``q_loc = sum_p V_p u_p,x / V_box`` [m/s]: the streamwise volume
  flux of the particles whose centres lie in a box around the probe (wrapped on periodic axes;
  a parcel's volume stands for its l^3 original particles).

``quadrant_analysis`` is a pure function on such time series. The fluctuations are taken
about the record's time mean (``reference="time"``), the running (cumulative, causal) mean
(``"running"``), the recorded plane mean (``"plane"``) or none (``"none"``: the inputs are
fluctuations already). Each sample is classified into

    Q1 outward interaction  u' > 0, v' > 0
    Q2 ejection             u' < 0, v' > 0
    Q3 inward interaction   u' < 0, v' < 0
    Q4 sweep                u' > 0, v' < 0

and, with a hole size ``H > 0``, only samples with ``|u'v'| > H u'_rms v'_rms`` count as events
(the rest is the "hole"; samples with u' = 0 or v' = 0 also fall into the hole). Per quadrant it
returns the fraction of time (sample weights = time intervals, uniform by default) and the
fraction of the particle flux carried during that quadrant, ``sum_q q_loc dt / sum_all q_loc dt``
(all samples, hole included, in the denominator), and their ratio.

The seed table (``sediment_quadrant.csv``, package data ``grainflow/data/tables``, tau* = 0.021)
has the columns ``pct_sediment_transport``, ``pct_event_time`` and ``integrated_measure``; the
last is, within the rounding of the two percentages, ``100 pct_sediment_transport /
pct_event_time`` (19/16 -> 116 within [114, 126]; 29/27 -> 109; 14/15 -> 93.3; 38/42 -> 90.6), so
it is compared with ``100 flux_fraction / time_fraction`` here (our reading of the table, not
stated in the seed). ``write_quadrant_table`` writes the table and a bar figure next to the seed
values.
"""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np

from grainflow.coupling.blocks import BlockInterpolation
from grainflow.coupling.interpolation import Interpolator
from grainflow.data import reference_path
from grainflow.io.timeseries import read_timeseries
from grainflow.registry import choices

QUADRANTS = ("outward_interaction", "ejection", "inward_interaction", "sweep")
REFERENCES = choices("quadrant_reference", {
    "time": "fluctuations about the mean of the whole series",
    "running": "about the running mean up to each sample",
    "plane": "about the plane mean at each sample", "none": "the velocities themselves"})
SEED_TABLE = None  # default: the packaged table, seed_table_path()


def seed_table_path():
    """Table 4.4 (``sediment_quadrant.csv``) in the package data (``grainflow.data``; a
    copy of the project's reference table, provenance header included)."""
    return reference_path("tables", "sediment_quadrant.csv")


# ---------------------------------------------------------------------- pure analysis
def fluctuations(u, v, reference="time", u_mean=None, v_mean=None):
    """``(u', v')`` of the series ``u, v`` about ``reference`` (module docstring); ``u_mean``,
    ``v_mean`` are the plane means for ``reference="plane"``."""
    u, v = np.asarray(u, float), np.asarray(v, float)
    if reference == "time":
        return u - np.mean(u), v - np.mean(v)
    if reference == "running":
        n = np.arange(1, u.size + 1)
        return u - np.cumsum(u) / n, v - np.cumsum(v) / n
    if reference == "plane":
        if u_mean is None or v_mean is None:
            raise ValueError("reference='plane' needs u_mean and v_mean (the plane means)")
        return u - np.asarray(u_mean, float), v - np.asarray(v_mean, float)
    if reference == "none":
        return u, v
    raise ValueError(f"reference = {reference!r}: allowed {', '.join(map(repr, REFERENCES))}")


def classify(u_prime, v_prime, hole=0.0):
    """Quadrant number 1..4 per sample (0 = in the hole ``|u'v'| <= H u'_rms v'_rms`` or on an
    axis)."""
    up, vp = np.asarray(u_prime, float), np.asarray(v_prime, float)
    q = np.zeros(up.shape, int)
    q[(up > 0) & (vp > 0)] = 1
    q[(up < 0) & (vp > 0)] = 2
    q[(up < 0) & (vp < 0)] = 3
    q[(up > 0) & (vp < 0)] = 4
    if hole > 0.0:
        threshold = hole * np.sqrt(np.mean(up ** 2)) * np.sqrt(np.mean(vp ** 2))
        q[np.abs(up * vp) <= threshold] = 0
    return q


def quadrant_analysis(u, v, flux, hole=0.0, reference="time", u_mean=None, v_mean=None,
                      weights=None):
    """Quadrant fractions of time and of particle flux (module docstring).

    Parameters
    ----------
    u, v : (n,) array
        Streamwise and vertical fluid velocity at the probe [m/s] (or fluctuations with
        ``reference="none"``).
    flux : (n,) array
        Local particle flux at the same instants [m/s] (any unit: only ratios are used).
    hole : float
        Hole size H [-] (0: every sample off the axes is an event).
    reference : {"time", "running", "plane", "none"}
    u_mean, v_mean : (n,) array, optional
        Plane means for ``reference="plane"``.
    weights : (n,) array, optional
        Time interval of each sample [s] (uniform by default).

    Returns
    -------
    dict with ``quadrants`` (a dict per name in ``QUADRANTS``: ``time_fraction``,
    ``flux_fraction``, ``flux_per_time`` = flux_fraction / time_fraction, ``samples``),
    ``hole`` (time and flux fractions of the hole), ``u_rms``, ``v_rms``, ``uv`` (mean u'v'),
    ``samples``, ``total_flux`` (weighted mean of ``flux``).
    """
    up, vp = fluctuations(u, v, reference, u_mean, v_mean)
    f = np.asarray(flux, float)
    if not (up.shape == vp.shape == f.shape) or up.ndim != 1:
        raise ValueError(f"u, v and flux must be 1-d of one length: {up.shape}, {vp.shape}, "
                         f"{f.shape}")
    if up.size == 0:
        raise ValueError("empty time series")
    w = np.ones_like(up) if weights is None else np.asarray(weights, float)
    q = classify(up, vp, hole)
    wt = np.sum(w)
    wf = np.sum(w * f)
    out = {"quadrants": {}, "samples": int(up.size), "hole_size": float(hole),
           "reference": reference, "u_rms": float(np.sqrt(np.mean(up ** 2))),
           "v_rms": float(np.sqrt(np.mean(vp ** 2))), "uv": float(np.mean(up * vp)),
           "total_flux": float(wf / wt)}
    for k, name in enumerate(("hole",) + QUADRANTS):
        sel = q == k
        tf = float(np.sum(w[sel]) / wt)
        ff = float(np.sum(w[sel] * f[sel]) / wf) if wf != 0.0 else float("nan")
        entry = {"time_fraction": tf, "flux_fraction": ff, "samples": int(np.sum(sel)),
                 "flux_per_time": ff / tf if tf > 0.0 else float("nan")}
        if k == 0:
            out["hole"] = entry
        else:
            out["quadrants"][name] = entry
    return out


# ---------------------------------------------------------------------- recorder
class QuadrantProbe:
    """Records u, v, plane means and the local particle flux at a probe of a CoupledModel.

    Parameters
    ----------
    point : sequence of 3 float
        Probe centre [m] (above the bed).
    box : sequence of 3 float, optional
        Edge lengths of the fluid box [m]: the probe velocity is then the volume mean of the
        cells whose centres lie in it (at least the nearest cell); unset = trilinear value at
        ``point``.
    flux_box : sequence of 3 float
        Edge lengths of the box of the particle flux [m] (centred on ``point``; wrapped on
        periodic axes).
    interval : int
        Record every ``interval`` fluid steps (``record`` skips the others).
    """

    fields = ("time", "step", "u", "v", "u_plane", "v_plane", "flux", "particles_in_box")

    def __init__(self, point, flux_box, box=None, interval=1):
        self.point = np.asarray(point, float)
        self.flux_box = np.asarray(flux_box, float)
        self.box = None if box is None else np.asarray(box, float)
        self.interval = max(1, int(interval))
        self.data = {k: [] for k in self.fields}
        self._interp = None
        self._interp_block = None  # the block ``_interp`` was made for
        self._last_step = None

    # -------------------------------------------------------------- sampling
    def _velocity(self, model):
        """u, v at the probe. On ranks (``model.flow.block`` set; collective) the rank whose
        block holds the point interpolates it from its grown block, the box mean sums each
        block's cells of the box, and the ranks add their parts."""
        flow = model.flow
        u = np.ascontiguousarray(flow.velocity.interior[:2])
        block = flow.block
        if self.box is None:
            if self._interp is None or self._interp_block is not block:  # a rebalance
                self._interp = Interpolator(flow.grid, flow.periodic) if block is None \
                    else BlockInterpolation(block)                      # moves the blocks
                self._interp_block = block
            if block is None:
                return np.asarray(self._interp(u, self.point[None, :])).reshape(-1)[:2]
            mine = self.point[None, :][block.holds(self.point)]
            part = np.asarray(self._interp(u, mine)).reshape(len(mine), 2).sum(axis=0)
            return np.asarray(model.global_sum(part), float)
        grid = flow.grid if block is None else block.whole
        masks = []
        for a in range(3):  # the box's cells on the whole grid (the same on every rank)
            c = np.asarray(grid.centers[a])
            m = np.abs(c - self.point[a]) <= 0.5 * self.box[a]
            if not m.any():
                m = np.abs(c - self.point[a]) == np.min(np.abs(c - self.point[a]))
            if block is not None:  # this rank's part of them
                m = m[block.block[a][0]:block.block[a][1]]
            masks.append(m)
        sub = np.ix_(*masks)
        vol = flow.grid.cell_volumes[sub]
        sums = np.array([np.sum(u[0][sub] * vol), np.sum(u[1][sub] * vol), np.sum(vol)])
        sums = np.asarray(model.global_sum(sums), float)
        return sums[:2] / sums[2]

    def _plane(self, model):
        flow = model.flow
        prof = flow.plane_average(flow.velocity.interior[:2], axis=1)  # (2, ny)
        y = np.asarray(flow.whole_grid.centers[1])  # plane_average: the whole grid's
        return np.array([np.interp(self.point[1], y, prof[a]) for a in (0, 1)])

    def _flux(self, model):
        """The particle flux through the flux box: its particles' volume times x velocity
        over the box volume [m/s], and their count (each rank's own particles; on ranks
        summed over them, collective)."""
        p = model.dem.particles
        d = p.position - self.point[None, :]
        block = model.flow.block
        grid, periodic = (model.flow.grid, model.flow.periodic) if block is None \
            else (block.whole, block.periodic)  # the whole domain's box and faces
        lo = np.asarray(grid.lower, float)
        hi = np.asarray(grid.upper, float)
        for a in range(3):
            if periodic[a]:
                length = hi[a] - lo[a]
                d[:, a] -= length * np.round(d[:, a] / length)
        inside = np.all(np.abs(d) <= 0.5 * self.flux_box[None, :], axis=1)
        vol = (4.0 / 3.0) * np.pi * p.radius[inside] ** 3
        flux, count = model.global_sum(np.array([np.sum(vol * p.velocity[inside, 0]),
                                                 float(np.count_nonzero(inside))]))
        return float(flux / np.prod(self.flux_box)), int(round(count))

    def sample(self, model):
        """``(u, v, u_plane, v_plane, flux, particles_in_box)`` of ``model`` now (the
        recorded fields after time and step)."""
        uv = self._velocity(model)
        plane = self._plane(model)
        flux, count = self._flux(model)
        return float(uv[0]), float(uv[1]), float(plane[0]), float(plane[1]), flux, count

    def record(self, model, force=False):
        """Sample ``model`` now (every ``interval``-th step, once per step; ``force``
        samples regardless of the interval)."""
        step = int(model.steps)
        if step == self._last_step or (not force and step % self.interval):
            return False
        self._last_step = step
        for k, val in zip(self.fields, (model.time, step) + self.sample(model)):
            self.data[k].append(float(val) if k != "step" else int(val))
        return True

    def run(self, model, steps):
        """Step ``model`` ``steps`` fluid steps, recording after each (the small driver loop)."""
        for _ in range(int(steps)):
            model.step()
            self.record(model)
        return self

    def wrap(self, inner=None):
        """An ``extra_diagnostics`` callable recording the probe whenever the model's
        ``diagnostics()`` is called and returning ``inner(model)`` (no extra columns), e.g.
        ``model.extra_diagnostics = probe.wrap(model.extra_diagnostics)``: samples at the
        run's timeseries interval."""
        probe = self

        class _Wrapped:
            columns = getattr(inner, "columns", ())

            def __call__(self, model):
                probe.record(model, force=True)
                return inner(model) if inner is not None else {}

        return _Wrapped()

    # -------------------------------------------------------------- output
    def arrays(self):
        return {k: np.asarray(v) for k, v in self.data.items()}

    def save(self, path):
        """Write the record as CSV (``fields`` columns)."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        a = self.arrays()
        with open(path, "w", newline="") as handle:
            w = csv.writer(handle)
            w.writerow(self.fields)
            for i in range(len(a["time"])):
                w.writerow([repr(a[k][i].item()) for k in self.fields])
        return path

    def analyse(self, hole=0.0, reference="time"):
        a = self.arrays()
        return quadrant_analysis(a["u"], a["v"], a["flux"], hole, reference,
                                 a["u_plane"], a["v_plane"])


def read_probe(path):
    """The arrays of a CSV written by ``QuadrantProbe.save``."""
    with open(path, newline="") as handle:
        rows = list(csv.reader(handle))
    head = rows[0]
    return {k: np.array([float(r[i]) for r in rows[1:]]) for i, k in enumerate(head)}


#: timeseries.csv column suffixes of a probe recorded by the run (``sediment.probe_points``),
#: in the order of ``QuadrantProbe.sample``
RECORDED_SUFFIXES = ("u", "v", "u_plane", "v_plane", "flux", "particles")


def recorded_columns(index):
    """The timeseries.csv columns of the run's probe ``index`` (``probe<index>_u`` ...)."""
    return tuple(f"probe{index}_{suffix}" for suffix in RECORDED_SUFFIXES)


def read_recorded_probe(run_dir, index=0, start=None, end=None):
    """The record of probe ``index`` that a run with ``sediment.probe_points`` wrote into its
    ``timeseries.csv``, as the arrays of ``read_probe`` (``time``, ``u``, ``v``, ``u_plane``,
    ``v_plane``, ``flux``, ``particles_in_box``), cut to ``start < time <= end`` [s]."""
    table = read_timeseries(Path(run_dir) / "timeseries.csv")
    names = recorded_columns(index)
    missing = [c for c in names if c not in table]
    if missing:
        raise ValueError(f"{run_dir}/timeseries.csv has no probe {index} (columns {missing} "
                         f"missing; record one with sediment.probe_points)")
    t = np.asarray(table["time"], float)
    keep = np.ones(t.size, bool)
    if start is not None:
        keep &= t > start
    if end is not None:
        keep &= t <= end
    out = {"time": t[keep]}
    for suffix, column in zip(RECORDED_SUFFIXES, names):
        out["particles_in_box" if suffix == "particles" else suffix] = \
            np.asarray(table[column], float)[keep]
    return out


# ---------------------------------------------------------------------- post-processing
def read_seed_table(path=SEED_TABLE):
    """{event: {pct_sediment_transport, pct_event_time, integrated_measure}} of table 4.4."""
    out = {}
    path = seed_table_path() if path is None else path
    opened = path.open(newline="") if hasattr(path, "is_file") else open(path, newline="")
    with opened as handle:
        for row in csv.DictReader(line for line in handle if not line.startswith("#")):
            out[row["event"]] = {k: float(v) for k, v in row.items() if k != "event"}
    return out


def write_quadrant_table(result, output, seed=SEED_TABLE, note=""):
    """Write ``quadrant.csv`` (our percentages next to table 4.4's), ``quadrant.json`` and
    ``quadrant.png`` into ``output``; returns the rows."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    output = Path(output)
    output.mkdir(parents=True, exist_ok=True)
    if seed is None:
        seed = seed_table_path()
    exists = seed.is_file() if hasattr(seed, "is_file") else Path(seed).exists()
    ref = read_seed_table(seed) if exists else {}
    rows = []
    for name in QUADRANTS:
        q = result["quadrants"][name]
        s = ref.get(name, {})
        rows.append({"event": name, "pct_sediment_transport": 100.0 * q["flux_fraction"],
                     "pct_event_time": 100.0 * q["time_fraction"],
                     "integrated_measure": 100.0 * q["flux_per_time"],
                     "seed_pct_sediment_transport": s.get("pct_sediment_transport"),
                     "seed_pct_event_time": s.get("pct_event_time"),
                     "seed_integrated_measure": s.get("integrated_measure")})
    with open(output / "quadrant.csv", "w", newline="") as handle:
        w = csv.DictWriter(handle, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    (output / "quadrant.json").write_text(json.dumps({"note": note, **result}, indent=2))
    fig, axes = plt.subplots(1, 2, figsize=(9, 3.8))
    x = np.arange(len(QUADRANTS))
    for ax, key, title in ((axes[0], "pct_event_time", "time in quadrant [%]"),
                           (axes[1], "pct_sediment_transport", "particle flux carried [%]")):
        ax.bar(x - 0.2, [r[key] for r in rows], 0.4, label="this run")
        if ref:
            ax.bar(x + 0.2, [r["seed_" + key] or 0.0 for r in rows], 0.4,
                   label="dissertation table 4.4")
        ax.set_xticks(x, ["Q1 outward", "Q2 ejection", "Q3 inward", "Q4 sweep"], fontsize=8)
        ax.set_title(title, fontsize=9)
        ax.legend(fontsize=7)
    fig.suptitle(f"quadrant analysis, H = {result['hole_size']:g}, "
                 f"{result['samples']} samples" + (f" ({note})" if note else ""), fontsize=9)
    fig.tight_layout()
    fig.savefig(output / "quadrant.png", dpi=120)
    plt.close(fig)
    return rows


# ---------------------------------------------------------------------- driver / CLI
def probe_run(run_dir, point, flux_box, window, output=None, box=None, interval=1, hole=0.0,
              reference="time", checkpoint=None, note=""):
    """Continue a coupled run directory from its checkpoint (``cases.sediment_channel.sensitivity
    .restart_model``, configuration unchanged; the run directory is not written) for
    ``window`` simulated seconds with a ``QuadrantProbe``; writes ``probe.csv`` and the
    quadrant table / figure into ``output``. Returns ``(probe, result)``."""
    # the driver's restart (sensitivity builds the case, whose set-up imports this module)
    from grainflow.cases.sediment_channel.sensitivity import restart_model

    model, _, _ = restart_model(run_dir, None, None, checkpoint=checkpoint)
    probe = QuadrantProbe(point, flux_box, box=box, interval=interval)
    probe.run(model, max(1, int(round(window / model.dt))))
    result = probe.analyse(hole, reference)
    if output is not None:
        probe.save(Path(output) / "probe.csv")
        write_quadrant_table(result, output, note=note)
    return probe, result


def _triple(text):
    values = [float(v) for v in text.split(",")]
    if len(values) != 3:
        raise ValueError(f"{text!r}: expected three comma-separated numbers")
    return values


def main(argv=None):
    import argparse

    parser = argparse.ArgumentParser(
        description="Quadrant analysis above the bed (table 4.4): continue RUN_DIR from its "
                    "checkpoint with a probe, or analyse a recorded probe.csv")
    parser.add_argument("source", help="a coupled run directory, or a probe.csv")
    parser.add_argument("--point", type=_triple, help="probe x,y,z [m]")
    parser.add_argument("--flux-box", type=_triple, help="particle-flux box edges [m]")
    parser.add_argument("--box", type=_triple, default=None, help="fluid box edges [m]")
    parser.add_argument("--window", type=float, default=0.0, help="simulated seconds")
    parser.add_argument("--interval", type=int, default=1, help="record every N fluid steps")
    parser.add_argument("--hole", type=float, default=0.0)
    parser.add_argument("--reference", choices=list(REFERENCES), default="time")
    parser.add_argument("--checkpoint", default=None)
    parser.add_argument("--output", required=True)
    parser.add_argument("--note", default="")
    parser.add_argument("--recorded", type=int, default=None, metavar="I",
                        help="analyse probe I that the run recorded in its timeseries.csv "
                             "(sediment.probe_points) instead of continuing it")
    parser.add_argument("--between", default=None, metavar="A,B",
                        help="with --recorded: the samples with A < time <= B [s]")
    args = parser.parse_args(argv)
    source = Path(args.source)
    if args.recorded is not None or source.suffix == ".csv":
        if args.recorded is not None:
            start, end = (None, None) if args.between is None else \
                [float(v) for v in args.between.split(",")]
            a = read_recorded_probe(source, args.recorded, start, end)
        else:
            a = read_probe(source)
        result = quadrant_analysis(a["u"], a["v"], a["flux"], args.hole, args.reference,
                                   a["u_plane"], a["v_plane"])
        write_quadrant_table(result, args.output, note=args.note)
    else:
        if args.point is None or args.flux_box is None or args.window <= 0.0:
            parser.error("a run directory needs --point, --flux-box and --window")
        _, result = probe_run(source, args.point, args.flux_box, args.window, args.output,
                              args.box, args.interval, args.hole, args.reference,
                              args.checkpoint, args.note)
    for name in QUADRANTS:
        q = result["quadrants"][name]
        print(f"{name:20s} time {100 * q['time_fraction']:5.1f} %  flux "
              f"{100 * q['flux_fraction']:6.1f} %")
    print(f"output in {args.output}")


if __name__ == "__main__":
    main()
