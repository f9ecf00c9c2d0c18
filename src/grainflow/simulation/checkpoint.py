"""Atomic checkpoints: every state array of a run in one ``.npz`` file.

A checkpoint is written to a temporary file in the same directory, flushed to disk and then
renamed over the old one, so a crash never leaves a half-written checkpoint.
"""

import os
import tempfile
from pathlib import Path

import numpy as np


def save_checkpoint(path, state, config_toml):
    """Write ``state`` (dict of arrays) and the resolved config text atomically."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    arrays = dict(state)
    arrays["config_toml"] = np.frombuffer(config_toml.encode(), dtype=np.uint8)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=path.name, suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as handle:
            np.savez(handle, **arrays)
            handle.flush()
            os.fsync(handle.fileno())
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    return path


def load_checkpoint(path):
    """Return ``(state, config_toml)`` from a checkpoint file."""
    with np.load(path) as data:
        state = {k: data[k].copy() for k in data.files if k != "config_toml"}
        config_toml = bytes(data["config_toml"]).decode()
    return state, config_toml
