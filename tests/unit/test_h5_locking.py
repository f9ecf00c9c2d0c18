"""A reader of a run's HDF5 file must not stop the running writer (``io.h5``)."""

import subprocess
import sys
import time

import h5py
import numpy as np
import pytest

from grainflow.io.h5 import open_for_reading, open_for_writing

HOLD = """
import sys, time, h5py
sys.path.insert(0, {src!r})
from grainflow.io.h5 import open_for_reading
f = h5py.File({path!r}, "r") if {locking} else open_for_reading({path!r})
print("open", flush=True)
time.sleep({seconds})
f.close()
"""


def _hold(path, seconds, locking):
    import grainflow

    src = str(__import__("pathlib").Path(grainflow.__file__).parents[1])
    proc = subprocess.Popen([sys.executable, "-c", HOLD.format(
        src=src, path=str(path), locking=locking, seconds=seconds)], stdout=subprocess.PIPE,
        text=True)
    assert proc.stdout.readline().strip() == "open"
    return proc


@pytest.fixture
def h5file(tmp_path):
    path = tmp_path / "snap.h5"
    with h5py.File(path, "w") as h5:
        h5["x"] = np.arange(3.0)
    return path


def test_grainflow_readers_do_not_block_the_writer(h5file):
    proc = _hold(h5file, 3.0, locking=False)
    start = time.monotonic()
    with open_for_writing(h5file, retry_seconds=0.0) as h5:
        h5["y"] = np.ones(2)
    assert time.monotonic() - start < 1.0
    proc.wait()
    with open_for_reading(h5file) as h5:
        assert list(h5["y"][:]) == [1.0, 1.0]


def test_writer_waits_for_a_locking_reader_then_writes(h5file):
    proc = _hold(h5file, 1.0, locking=True)
    start = time.monotonic()
    with open_for_writing(h5file, retry_seconds=20.0) as h5:
        h5["z"] = np.zeros(1)
    waited = time.monotonic() - start
    proc.wait()
    assert 0.3 < waited < 10.0  # blocked while the reader held the lock, then written


def test_writer_gives_up_with_the_file_name(h5file):
    proc = _hold(h5file, 3.0, locking=True)
    with pytest.raises(OSError, match="snap.h5: locked by another process"):
        open_for_writing(h5file, retry_seconds=0.3)
    proc.wait()
