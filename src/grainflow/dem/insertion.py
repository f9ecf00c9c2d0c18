"""Particle insertion: lattices, random non-overlapping fill, size distributions.

Pour-and-settle is a run: insert loosely with ``random_fill`` and let gravity settle the bed
(the ``settle-box`` case); ``packing_fraction`` then measures the settled bed.
"""

import math

import numpy as np

from grainflow.io.snapshots import read_snapshot


def fcc_lattice(cells, spacing, origin=(0.0, 0.0, 0.0)):
    """Face-centred cubic lattice points.

    Parameters
    ----------
    cells : (3,) int  number of cubic unit cells per axis (4 points each)
    spacing : float  nearest-neighbour distance [m]; the cube edge is ``spacing * sqrt(2)``
    origin : (3,) float  position of the first point [m]
    """
    a = spacing * math.sqrt(2.0)
    basis = np.array([[0, 0, 0], [0.5, 0.5, 0], [0.5, 0, 0.5], [0, 0.5, 0.5]])
    grid = np.stack(np.meshgrid(*[np.arange(c) for c in cells], indexing="ij"), -1).reshape(-1, 3)
    points = (grid[:, None, :] + basis[None, :, :]).reshape(-1, 3) * a
    return points + np.asarray(origin, float)


def cubic_lattice(lower, upper, spacing):
    """Simple cubic lattice filling the box ``[lower, upper]`` with the given spacing [m]."""
    lower = np.asarray(lower, float)
    upper = np.asarray(upper, float)
    counts = np.floor((upper - lower) / spacing + 1e-9).astype(int)
    axes = [lower[d] + spacing * (0.5 + np.arange(max(counts[d], 0))) for d in range(3)]
    return np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, 3)


def sample_radii(count, diameter, diameter_max=None, rng=None):
    """Radii [m]: monodisperse, or uniform in diameter on ``[diameter, diameter_max]``."""
    if diameter_max is None or diameter_max == diameter:
        return np.full(count, 0.5 * diameter)
    rng = np.random.default_rng() if rng is None else rng
    return 0.5 * rng.uniform(diameter, diameter_max, count)


def random_fill(lower, upper, radii, rng, max_attempts=200, gap=0.0, periodic=(False,) * 3):
    """Random sequential placement of spheres without overlap inside a box.

    Each sphere is kept fully inside ``[lower, upper]`` (on periodic axes its centre may lie
    anywhere), placed largest first with up to ``max_attempts`` tries each; a grid hash keeps
    the overlap test O(1).

    Returns
    -------
    positions : (K, 3) float, radii : (K,) float
        ``K < len(radii)`` when the region is too full; the caller reports it.
    """
    lower = np.asarray(lower, float)
    upper = np.asarray(upper, float)
    radii = np.sort(np.asarray(radii, float))[::-1]
    if radii.size == 0:
        return np.zeros((0, 3)), np.zeros(0)
    rmax = radii[0]
    cell = 2.0 * rmax + gap
    shape = np.maximum(1, np.floor((upper - lower) / cell).astype(int))
    cell_size = (upper - lower) / shape
    length = upper - lower
    buckets = {}
    placed, kept = [], []
    failures = 0
    for r in radii:
        if failures >= 20:  # region saturated: stop early (the caller reports the shortfall)
            break
        lo = np.where(periodic, lower, lower + r)
        hi = np.where(periodic, upper, upper - r)
        if np.any(hi < lo):
            continue
        for _ in range(max_attempts):
            x = lo + rng.random(3) * (hi - lo)
            key = np.floor((x - lower) / cell_size).astype(int)
            ok = True
            for off in np.ndindex(3, 3, 3):
                k = key + np.array(off) - 1
                k = np.where(periodic, k % shape, k)
                for j in buckets.get(tuple(k), ()):
                    d = placed[j] - x
                    d = np.where(periodic, d - length * np.round(d / length), d)
                    if d @ d < (kept[j] + r + gap) ** 2:
                        ok = False
                        break
                if not ok:
                    break
            if ok:
                buckets.setdefault(tuple(np.where(periodic, key % shape, key)), []).append(len(placed))
                placed.append(x)
                kept.append(r)
                failures = 0
                break
        else:
            failures += 1
    return np.array(placed).reshape(-1, 3), np.array(kept)


def vertical_axis(gravity):
    """Index of the axis along gravity ``(3,)`` [m/s^2] (the largest component; 1, i.e. y,
    without gravity)."""
    g = np.asarray(gravity, float)
    return int(np.argmax(np.abs(g))) if np.any(g != 0) else 1


def packing_fraction(position, radius, lower, upper, vertical_axis=1, margin=None):
    """Solid volume fraction of a settled bed [-].

    Measured in the slab between ``lower + margin`` and ``(bed top) - margin`` along the
    vertical axis and the full cross-section, where the bed top is the height below which
    lie 98 % of the particle centres, and margin defaults to two mean diameters (to stay clear
    of wall and free-surface layers). Particle volume is counted by centres (a sphere counts
    fully inside if its centre is).
    """
    if position.shape[0] == 0:
        return 0.0
    d_mean = 2.0 * float(np.mean(radius))
    margin = 2.0 * d_mean if margin is None else margin
    heights = position[:, vertical_axis]
    top = float(np.quantile(heights, 0.98)) - margin
    bottom = float(lower[vertical_axis]) + margin
    if top <= bottom:
        raise ValueError("bed too shallow to measure a packing fraction away from its boundaries")
    sel = (heights > bottom) & (heights < top)
    volume = float(np.sum(4.0 / 3.0 * np.pi * radius[sel] ** 3))
    area = 1.0
    for d in range(3):
        if d != vertical_axis:
            area *= float(upper[d] - lower[d])
    return volume / (area * (top - bottom))


# ---------------------------------------------------------------------- particle files
class ParticleFileError(ValueError):
    """A particle file cannot be used; the message names the line (CSV) or dataset."""


#: CSV columns (lower case) -> (field, component); aliases map to the same field
CSV_COLUMNS = {"x": ("position", 0), "y": ("position", 1), "z": ("position", 2),
               "diameter": ("diameter", None), "d": ("diameter", None),
               "radius": ("radius", None), "r": ("radius", None),
               "vx": ("velocity", 0), "vy": ("velocity", 1), "vz": ("velocity", 2),
               "wx": ("angular_velocity", 0), "wy": ("angular_velocity", 1),
               "wz": ("angular_velocity", 2), "material": ("material", None)}


def _check_columns(names):
    import difflib

    seen = {}
    for name in names:
        key = name.strip().lower()
        if key not in CSV_COLUMNS:
            close = difflib.get_close_matches(key, list(CSV_COLUMNS), n=1)
            hint = f"; did you mean {close[0]!r}?" if close else ""
            raise ParticleFileError(
                f"line 1: unknown column {name.strip()!r}{hint} (allowed: x, y, z, diameter or "
                f"radius, vx, vy, vz, wx, wy, wz, material)")
        field = CSV_COLUMNS[key]
        if field in seen.values():
            raise ParticleFileError(f"line 1: column {name.strip()!r} repeats "
                                    f"{[k for k, v in seen.items() if v == field][0]!r}")
        seen[name.strip()] = field
    for axis in "xyz":
        if CSV_COLUMNS[axis] not in seen.values():
            raise ParticleFileError(f"line 1: no column {axis!r}; the header needs x, y, z "
                                    f"(and may add diameter or radius, vx, vy, vz, wx, wy, wz, "
                                    f"material)")
    if ("diameter", None) in seen.values() and ("radius", None) in seen.values():
        raise ParticleFileError("line 1: give diameter or radius, not both")
    return list(seen.values())


def _read_csv(path):
    import csv

    with open(path, newline="", encoding="utf-8") as handle:
        lines = [(k + 1, line) for k, line in enumerate(handle)]
    rows = [(n, line) for n, line in lines if line.strip() and not line.lstrip().startswith("#")]
    if not rows:
        raise ParticleFileError("empty: expected a header line x, y, z[, ...] and one row per "
                                "particle")
    header_line, header = rows[0]
    fields = _check_columns(next(csv.reader([header])))
    body = rows[1:]
    if not body:
        raise ParticleFileError(f"line {header_line}: a header but no particle rows")
    n = len(body)
    out = {"position": np.zeros((n, 3))}
    for name, comp in fields:
        if name in ("velocity", "angular_velocity"):
            out.setdefault(name, np.zeros((n, 3)))
        elif name in ("diameter", "radius"):
            out.setdefault(name, np.zeros(n))
        elif name == "material":
            out.setdefault(name, [None] * n)
    for k, (line_no, line) in enumerate(body):
        values = next(csv.reader([line]))
        if len(values) != len(fields):
            raise ParticleFileError(f"line {line_no}: {len(values)} values, the header has "
                                    f"{len(fields)}")
        for (name, comp), text in zip(fields, values):
            text = text.strip()
            if name == "material":
                out[name][k] = text
                continue
            try:
                value = float(text)
            except ValueError:
                raise ParticleFileError(f"line {line_no}: {text!r} in column {name}"
                                        f"{'' if comp is None else '[' + str(comp) + ']'} is "
                                        f"not a number") from None
            if not math.isfinite(value):
                raise ParticleFileError(f"line {line_no}: {text!r} in column {name} is not "
                                        f"finite")
            if name in ("diameter", "radius") and value <= 0.0:
                raise ParticleFileError(f"line {line_no}: {name} = {value:g} m; allowed > 0")
            if comp is None:
                out[name][k] = value
            else:
                out[name][k, comp] = value
    if "diameter" in out:
        out["radius"] = 0.5 * out.pop("diameter")
    out["lines"] = np.array([n for n, _ in body])
    return out


def _read_hdf5(path):
    import h5py

    with h5py.File(path, "r", locking=False) as h5:
        is_snapshots = "snapshots" in h5
    if is_snapshots:  # a grainflow particles.h5: its last complete snapshot
        try:
            _, _, fields = read_snapshot(path, -1)
        except (IndexError, KeyError) as exc:
            raise ParticleFileError(f"a grainflow snapshot file without a complete snapshot "
                                    f"({exc})") from None
    else:
        with h5py.File(path, "r", locking=False) as h5:
            fields = {k: np.asarray(h5[k]) for k in h5.keys() if isinstance(h5[k], h5py.Dataset)}
    if "position" not in fields:
        raise ParticleFileError(f"no dataset 'position' (N x 3) [m]; found "
                                f"{', '.join(sorted(fields)) or 'none'}")
    position = np.asarray(fields["position"], float)
    if position.ndim != 2 or position.shape[1] != 3 or len(position) == 0:
        raise ParticleFileError(f"dataset position has shape {position.shape}; expected N x 3 "
                                f"with N >= 1")
    out = {"position": position}
    n = len(position)
    for name, shape in (("velocity", (n, 3)), ("angular_velocity", (n, 3)), ("radius", (n,)),
                        ("diameter", (n,)), ("material", (n,))):
        if name in fields:
            value = np.asarray(fields[name])
            if value.shape != shape:
                raise ParticleFileError(f"dataset {name} has shape {value.shape}; expected "
                                        f"{shape}")
            out[name] = value if name == "material" else value.astype(float)
    if "diameter" in out:
        out["radius"] = 0.5 * out.pop("diameter")
    for name in ("position", "velocity", "angular_velocity", "radius"):
        if name in out and not np.all(np.isfinite(out[name])):
            row = int(np.nonzero(~np.all(np.isfinite(out[name].reshape(n, -1)), axis=1))[0][0])
            raise ParticleFileError(f"dataset {name}, row {row}: not finite")
    if "radius" in out and np.any(out["radius"] <= 0):
        row = int(np.argmin(out["radius"]))
        raise ParticleFileError(f"dataset radius, row {row}: {out['radius'][row]:g} m; allowed "
                                f"> 0")
    if "material" in out:
        out["material"] = [m.decode() if isinstance(m, bytes) else
                           (str(m) if isinstance(m, str) else int(m)) for m in out["material"]]
    out["lines"] = None
    return out


def read_particle_file(path):
    """Particles from a CSV or HDF5 file (``[[particles.insert]] method = "file"``).

    CSV: a header line naming the columns (``x, y, z`` [m] needed; ``diameter`` or
    ``radius`` [m], ``vx, vy, vz`` [m/s], ``wx, wy, wz`` [rad/s], ``material`` (a name or an
    index) optional; lines starting with ``#`` are comments), one row per particle. HDF5: a
    grainflow ``particles.h5`` (its last snapshot) or datasets ``position`` (N x 3) and
    optional ``radius`` or ``diameter``, ``velocity``, ``angular_velocity``, ``material``.

    Returns a dict with ``position`` and those optional fields present (``radius``,
    ``velocity``, ``angular_velocity`` as arrays, ``material`` as a list of names or
    indices) and ``lines`` (the CSV line of each row, None for HDF5). Raises
    ParticleFileError naming the line or dataset, FileNotFoundError / OSError for the file.
    """
    import pathlib

    path = pathlib.Path(path)
    if not path.is_file():
        raise ParticleFileError("no such file" if not path.exists() else "not a file")
    if path.suffix.lower() in (".h5", ".hdf5", ".hdf"):
        return _read_hdf5(path)
    try:
        return _read_csv(path)
    except UnicodeDecodeError as exc:
        raise ParticleFileError(f"not UTF-8 text (byte offset {exc.start})") from None
