"""Diagnostic plots written as PNG files.

The figures are drawn with Matplotlib's object-oriented API on an explicit
Agg canvas (:class:`matplotlib.backends.backend_agg.FigureCanvasAgg`). This
never opens a window, needs no display, and does not change the global
backend that ``matplotlib.pyplot`` uses elsewhere in the same process
(calling ``matplotlib.use("Agg")`` from a library would). PNGs are written
atomically.
"""

from __future__ import annotations

import io
import pathlib

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from .fields import count_field_snapshots, read_field_grid, read_field_snapshot
from .rundir import atomic_write_bytes
from .snapshots import count_snapshots, read_snapshot
from .timeseries import read_timeseries

__all__ = ["plot_xy", "summary_plot"]

#: Panels of the summary plot: (candidate column names, y label, log y if positive).
_PANELS = (
    (("kinetic_energy",), "kinetic energy [J]", True),
    (("max_overlap_fraction",), "max overlap fraction [-]", False),
    (("contact_count",), "contact count [-]", False),
    (("mean_coordination_number", "coordination_number", "mean_coordination"),
     "mean coordination number [-]", False),
)
#: Columns never plotted on the y axis.
_ABSCISSAE = ("time", "step")


def _new_figure(nrows: int, ncols: int, size: tuple[float, float]):
    figure = Figure(figsize=size, layout="constrained")
    FigureCanvasAgg(figure)
    return figure, figure.subplots(nrows, ncols, squeeze=False)


def _save(figure: Figure, png_path, dpi: int) -> pathlib.Path:
    buffer = io.BytesIO()
    figure.savefig(buffer, format="png", dpi=dpi)
    path = pathlib.Path(png_path)
    path.parent.mkdir(parents=True, exist_ok=True)
    return atomic_write_bytes(path, buffer.getvalue())


def _has_data(values: np.ndarray) -> bool:
    return bool(np.isfinite(values).any())


def _draw(axes, x: np.ndarray, series: dict[str, np.ndarray], ylabel: str,
          log_if_positive: bool) -> None:
    for label, y in series.items():
        axes.plot(x, y, label=label, linewidth=1.2, marker="." if len(x) < 30 else None)
    values = np.concatenate([y[np.isfinite(y)] for y in series.values()])
    if log_if_positive and values.size and np.all(values > 0):
        axes.set_yscale("log")
    axes.set_ylabel(ylabel)
    if len(series) > 1:
        axes.legend(fontsize="small")
    axes.grid(True, alpha=0.3)


def summary_plot(timeseries_csv, png_path, title: str = "",
                 extra_panels=()) -> pathlib.Path:
    """Four-panel overview of a run's time series.

    Panels, against column ``time`` (or the row number if there is none):
    ``kinetic_energy`` (log scale when all values are positive),
    ``max_overlap_fraction``, ``contact_count`` and the mean coordination
    number (``mean_coordination_number``, ``coordination_number`` or
    ``mean_coordination``). Panels whose column is missing or holds no
    finite value are filled with the remaining columns (other than ``time``
    and ``step``), one per panel, the last free panel overlaying any that
    are left; a panel with nothing to show says so.

    Parameters
    ----------
    timeseries_csv : str or os.PathLike
        CSV written by :class:`grainflow.io.timeseries.TimeSeriesWriter`.
    png_path : str or os.PathLike
        PNG to write (atomically; parent directories are created).
    title : str, optional
        Figure title.
    extra_panels : sequence of (dict of str to (x, y), str), optional
        Further panels below the four, two per row: curves ``label -> (time, values)`` and
        the y label (a coupled run's pressure drop and bed height, :func:`coupled_panels`).

    Returns
    -------
    pathlib.Path
        The path of the PNG.
    """
    data = read_timeseries(timeseries_csv)
    n_rows = len(next(iter(data.values())))
    if "time" in data:
        x, xlabel = data["time"], "time [s]"
    else:
        x, xlabel = np.arange(n_rows, dtype=np.float64), "row"

    used = set(_ABSCISSAE)
    panels: list[tuple[dict, str, bool] | None] = []
    for candidates, ylabel, log in _PANELS:
        name = next((c for c in candidates if c in data and _has_data(data[c])), None)
        panels.append(None if name is None else ({name: data[name]}, ylabel, log))
        used.update(candidates)
    remaining = [c for c in data if c not in used and _has_data(data[c])]
    free = [i for i, panel in enumerate(panels) if panel is None]
    for k, i in enumerate(free):
        if not remaining:
            break
        take = remaining if k == len(free) - 1 else remaining[:1]
        remaining = remaining[len(take):]
        ylabel = take[0] if len(take) == 1 else "other columns"
        panels[i] = ({c: data[c] for c in take}, ylabel, False)

    extra = [panel for panel in extra_panels if panel and panel[0]]
    rows = 2 + (len(extra) + 1) // 2
    figure, axes = _new_figure(rows, 2, (10.0, 3.75 * rows))
    for (curves, ylabel), ax in zip(extra, axes.flat[4:]):
        for label, (xe, ye) in curves.items():
            ax.plot(np.asarray(xe, float), np.asarray(ye, float), label=label, linewidth=1.2)
        ax.set_xlabel("time [s]")
        ax.set_ylabel(ylabel)
        ax.legend(fontsize="small")
        ax.grid(True, alpha=0.3)
    for ax in list(axes.flat)[4 + len(extra):]:
        ax.set_axis_off()
    for panel, ax in zip(panels, axes.flat):
        if panel is None:
            ax.text(0.5, 0.5, "no data", ha="center", va="center", transform=ax.transAxes,
                    color="0.5")
            ax.set_xticks([])
            ax.set_yticks([])
        else:
            _draw(ax, x, *panel)
            ax.set_xlabel(xlabel)
    if title:
        figure.suptitle(title)
    return _save(figure, png_path, dpi=120)


def plot_xy(
    png_path,
    x,
    ys,
    xlabel: str = "",
    ylabel: str = "",
    title: str = "",
    logx: bool = False,
    logy: bool = False,
    reference: dict | None = None,
) -> pathlib.Path:
    """Line plot of one or more curves against a common abscissa.

    Meant for verification cases that compare a simulated quantity with an
    analytical solution.

    Parameters
    ----------
    png_path : str or os.PathLike
        PNG to write (atomically).
    x : array_like
        Abscissa, shape (M,).
    ys : array_like or dict of str to array_like
        One curve of shape (M,), or several keyed by legend label.
    xlabel, ylabel, title : str, optional
        Axis labels and title.
    logx, logy : bool, optional
        Logarithmic axes.
    reference : dict of str to (array_like, array_like), optional
        Reference curves ``label -> (x_ref, y_ref)``, drawn as dashed black
        lines (e.g. an analytical solution sampled on its own grid).

    Returns
    -------
    pathlib.Path
        The path of the PNG.
    """
    x = np.asarray(x, dtype=np.float64)
    curves = ys if isinstance(ys, dict) else {"": ys}
    figure, axes = _new_figure(1, 1, (6.4, 4.8))
    ax = axes[0, 0]
    for label, y in curves.items():
        y = np.asarray(y, dtype=np.float64)
        if y.shape != x.shape:
            raise ValueError(f"curve {label!r} has shape {y.shape}, x has {x.shape}")
        ax.plot(x, y, label=label or None, linewidth=1.5)
    for label, (x_ref, y_ref) in (reference or {}).items():
        ax.plot(np.asarray(x_ref), np.asarray(y_ref), "k--", linewidth=1.0, label=label)
    if logx:
        ax.set_xscale("log")
    if logy:
        ax.set_yscale("log")
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    if title:
        ax.set_title(title)
    if any(curves) or reference:
        ax.legend(fontsize="small")
    ax.grid(True, alpha=0.3)
    return _save(figure, png_path, dpi=120)


def _evenly(count: int, most: int) -> np.ndarray:
    return np.unique(np.linspace(0, count - 1, min(most, count)).round().astype(int))


def coupled_panels(run_dir, probes=(), vertical_axis: int = 1, most: int = 200) -> list:
    """The extra summary panels of a coupled run (:func:`summary_plot`'s ``extra_panels``):

    * pressure drop [Pa]: the lowest probe minus the highest (``probes``: ``(name, point)``
      pairs; from ``timeseries.csv``), or with fewer than two probes the mean pressure of the
      lowest cell layer minus the highest from ``fluid.h5`` snapshots;
    * bed height [m]: the mean and the 95th percentile of the particle centres' height from
      ``particles.h5`` snapshots (at most ``most`` snapshots, evenly spaced).

    A panel without its data is left out."""
    run_dir = pathlib.Path(run_dir)
    panels = []
    probes = sorted(probes, key=lambda item: item[1][vertical_axis])
    series = run_dir / "timeseries.csv"
    if len(probes) >= 2 and series.exists():
        data = read_timeseries(series)
        low, high = probes[0][0], probes[-1][0]
        if f"p_{low}" in data and f"p_{high}" in data:
            panels.append(({f"p_{low} - p_{high}": (data["time"], data[f"p_{low}"]
                                                    - data[f"p_{high}"])},
                           "pressure drop [Pa]"))
    if not panels and (run_dir / "fluid.h5").exists():
        count = count_field_snapshots(run_dir / "fluid.h5")
        times, drops = [], []
        for k in _evenly(count, most) if count else []:
            t, _, fields = read_field_snapshot(run_dir / "fluid.h5", int(k))
            p = np.moveaxis(fields["pressure"], vertical_axis, 0)
            times.append(t)
            drops.append(float(p[0].mean() - p[-1].mean()))
        if times:
            panels.append(({"bottom - top cell layer": (times, drops)}, "pressure drop [Pa]"))
    if (run_dir / "particles.h5").exists():
        count = count_snapshots(run_dir / "particles.h5")
        times, mean, top = [], [], []
        for k in _evenly(count, most) if count else []:
            t, _, fields = read_snapshot(run_dir / "particles.h5", int(k))
            h = fields["position"][:, vertical_axis]
            if h.size:
                times.append(t)
                mean.append(float(h.mean()))
                top.append(float(np.quantile(h, 0.95)))
        if times:
            panels.append(({"mean of the centres": (times, mean),
                            "95 % of the centres below": (times, top)}, "bed height [m]"))
    return panels


def void_fraction_frames(fluid_h5, png_path, frames: int = 8, vertical_axis: int = 1,
                         title: str = "") -> pathlib.Path:
    """Montage of fluid-fraction snapshots (averaged over the depth axis) from a fluid-field
    file (``io.fields.FieldWriter``): up to ``frames`` snapshots evenly spaced in time, the
    horizontal axis across and ``vertical_axis`` up; colour 0.35 (packed) .. 1 (gas).
    """
    count = count_field_snapshots(fluid_h5)
    if count == 0:
        raise ValueError(f"{fluid_h5}: no fluid snapshots")
    grid = read_field_grid(fluid_h5)
    picks = np.unique(np.linspace(0, count - 1, min(frames, count)).round().astype(int))
    horizontal = 0 if vertical_axis != 0 else 2
    depth = 3 - horizontal - vertical_axis
    xf, yf = grid.faces[horizontal], grid.faces[vertical_axis]
    aspect = float((yf[-1] - yf[0]) / (xf[-1] - xf[0]))
    width = 1.6 * len(picks)
    fig, axes = _new_figure(1, len(picks), (width, min(1.6 * aspect + 0.8, 9.0)))
    axes = axes[0]
    image = None
    names = "xyz"
    for n, (ax, k) in enumerate(zip(axes, picks)):
        t, _, data = read_field_snapshot(fluid_h5, int(k))
        eps = data["fluid_fraction"].mean(axis=depth)
        if horizontal > vertical_axis:
            eps = eps.T
        image = ax.pcolormesh(xf, yf, eps.T, vmin=0.35, vmax=1.0, cmap="viridis_r")
        ax.set_aspect("equal")
        ax.set_title(f"t = {t:.2f} s", fontsize=8)
        ax.set_xticks([xf[0], xf[-1]])
        ax.tick_params(labelsize=6)
        ax.set_xlabel(f"{names[horizontal]} [m]", fontsize=7)
        if n == 0:
            ax.set_ylabel(f"{names[vertical_axis]} [m]", fontsize=7)
        else:
            ax.set_yticklabels([])
    if image is not None:
        fig.colorbar(image, ax=list(axes), fraction=0.03,
                     label=f"fluid fraction [-], averaged over {names[depth]}")
    if title:
        fig.suptitle(title, fontsize=9)
    return _save(fig, png_path, dpi=110)
