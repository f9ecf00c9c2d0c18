"""Atomic checkpoints: every state array of a run in one ``.npz`` file.

A checkpoint is written to a temporary file in the same directory, flushed to disk and then
renamed over the old one, so a crash (or a full disk) never leaves a half-written checkpoint:
the last complete one stays in place.

Besides the state, a checkpoint holds the resolved configuration it was written with and a
*fingerprint* of the case (:func:`case_fingerprint`): the things a restart cannot change
(case name and kind, domain, fluid grid, particle count, materials). A restart compares the
fingerprint of the case it is given with the checkpoint's (:func:`fingerprint_differences`)
and refuses, listing the differences; what may change (time step, sub-steps, end time,
output schedules, contact and fluid parameters) is not in it.
"""

import json
import os
import tempfile
import tomllib
import zipfile
from pathlib import Path

import numpy as np

from grainflow.errors import ConfigError

#: the non-state entries of a checkpoint file
META_KEYS = ("config_toml", "fingerprint")


class CheckpointError(ConfigError):
    """A checkpoint cannot be read or does not fit the case it is to continue."""


def save_checkpoint(path, state, config_toml, fingerprint=None):
    """Write ``state`` (dict of arrays), the resolved config text and the case fingerprint
    (a JSON-able dict) atomically; an OSError (disk full, permission) leaves the previous
    file at ``path`` untouched and no temporary file behind."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    arrays = dict(state)
    arrays["config_toml"] = np.frombuffer(config_toml.encode(), dtype=np.uint8)
    if fingerprint is not None:
        arrays["fingerprint"] = np.frombuffer(json.dumps(fingerprint).encode(), dtype=np.uint8)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=path.name, suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as handle:
            np.savez(handle, **arrays)
            handle.flush()
            os.fsync(handle.fileno())
        os.chmod(tmp, 0o644)  # mkstemp makes it private; a checkpoint is a plain output
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    return path


def _unreadable(path, why):
    return CheckpointError(
        f"checkpoint {path} cannot be read ({why}): it is truncated, empty or not a grainflow "
        f"checkpoint; restore a good copy, or start the run again with --overwrite")


def load_checkpoint(path, with_fingerprint=False, particles=True):
    """Return ``(state, config_toml)`` (and the stored fingerprint, None for checkpoints
    written before fingerprints, when ``with_fingerprint``) from a checkpoint file.

    ``particles=False``: the checkpoint of a model without particles, which may also lack
    the config text (one written by the model's own code before it ran in ``Simulation``;
    ``config_toml`` is then empty).

    Raises CheckpointError (a ConfigError) naming the file when it is truncated, empty,
    corrupt or lacks the config text or (``particles``) the particle arrays;
    FileNotFoundError when it does not exist."""
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"no checkpoint at {path}")
    try:
        with np.load(path, allow_pickle=False) as data:
            if particles and "config_toml" not in data.files:
                raise _unreadable(path, "no config_toml entry")
            if particles and "particles.radius" not in data.files:
                raise _unreadable(path, "no particle arrays")
            state = {k: data[k].copy() for k in data.files if k not in META_KEYS}
            config_toml = bytes(data["config_toml"]).decode() \
                if "config_toml" in data.files else ""
            fingerprint = json.loads(bytes(data["fingerprint"]).decode()) \
                if "fingerprint" in data.files else None
    except CheckpointError:
        raise
    except (OSError, EOFError, ValueError, KeyError, zipfile.BadZipFile,
            UnicodeDecodeError) as exc:
        if isinstance(exc, OSError) and exc.errno is not None:
            raise  # the file system's error (permission, I/O), not the file's content
        raise _unreadable(path, f"{type(exc).__name__}: {exc}") from None
    if with_fingerprint:
        return state, config_toml, fingerprint
    return state, config_toml


# ---------------------------------------------------------------------- fingerprints
def _round(value):
    return float(f"{float(value):.9g}")


def case_fingerprint(config_data, particle_count, grid=None):
    """What a restart may not change, as a flat ``{label: value}`` dict.

    ``config_data``: the resolved configuration as a dict (``tomllib.loads(to_toml(c))``);
    ``particle_count``: the particles of the model; ``grid``: the fluid grid
    (``numerics.grids.StructuredGrid``) of a coupled case, else None."""
    domain = config_data.get("domain", {})
    fp = {"case": config_data.get("name", "case"),
          "kind": config_data.get("kind", "dem"),
          "domain.lower": [_round(v) for v in domain.get("lower", [])],
          "domain.upper": [_round(v) for v in domain.get("upper", [])],
          "domain.periodic": [bool(v) for v in domain.get("periodic", [])],
          "particle count": int(particle_count)}
    for k, m in enumerate(config_data.get("materials", [])):
        for key in ("name", "density", "youngs_modulus", "poisson_ratio"):
            if key in m:
                value = m[key]
                fp[f"materials[{k}].{key}"] = value if isinstance(value, str) else _round(value)
    if grid is not None:
        fp["fluid grid cells"] = [int(n) for n in grid.shape]
        fp["fluid grid first cell widths [m]"] = [_round(f[1] - f[0]) for f in grid.faces]
        fp["fluid grid last cell widths [m]"] = [_round(f[-1] - f[-2]) for f in grid.faces]
    return fp


def fingerprint_from_checkpoint(state, config_toml):
    """The fingerprint of a checkpoint written before fingerprints were stored: from its
    config text and particle arrays (the fluid grid from the config's cell counts)."""
    try:
        data = tomllib.loads(config_toml)
    except tomllib.TOMLDecodeError:
        data = {}
    count = len(state["particles.radius"]) if "particles.radius" in state else -1
    fp = case_fingerprint(data, count)
    if "fluid" in data and "cells" in data["fluid"]:
        fp["fluid grid cells"] = [int(n) for n in data["fluid"]["cells"]]
    return fp


def fingerprint_differences(saved, current):
    """``["label: checkpoint value -> case value", ...]`` for every label whose value
    differs (labels only one side has count when both sides know the kind of grid)."""
    out = []
    for key in list(saved) + [k for k in current if k not in saved]:
        if key not in current or key not in saved:
            if key.startswith("fluid grid last") or key.startswith("fluid grid first"):
                continue  # an old checkpoint stores only the cell counts
            out.append(f"{key}: {saved.get(key, 'none')} -> {current.get(key, 'none')}")
        elif saved[key] != current[key]:
            out.append(f"{key}: {saved[key]} -> {current[key]}")
    return out
