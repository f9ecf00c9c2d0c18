"""Opening the run's HDF5 files so that readers and the running writer do not block each other.

HDF5 locks a file while it is open. A reader holding the lock (a post-processing script, a
viewer) made the next snapshot write of a running simulation fail with ``BlockingIOError``
and the run stop (seen at commit db1583f, 2026-12-14:
``validation/bubbling_bed_drag/analyse.py`` read ``particles.h5`` of a running case). So:

* grainflow's readers open with ``locking=False`` (they never block the writer; a group
  still being written is recognisable: snapshot groups carry ``complete = True`` only once
  written);
* the writer retries a locked file for up to ``WRITE_RETRY_SECONDS`` (an outside reader that
  does take the lock) before it gives up with a message that names the file.
"""

from __future__ import annotations

import errno
import time

import h5py

#: how long a writer waits for an outside reader to release the file [s]
WRITE_RETRY_SECONDS = 60.0
_RETRY_PAUSE = 0.2


def open_for_reading(path):
    """``h5py.File(path, "r")`` without taking the file lock."""
    return h5py.File(path, "r", locking=False)


def open_for_writing(path, mode="a", retry_seconds=WRITE_RETRY_SECONDS):
    """``h5py.File(path, mode)``, retrying while another process holds the file's lock."""
    deadline = time.monotonic() + retry_seconds
    while True:
        try:
            return h5py.File(path, mode)
        except OSError as exc:  # BlockingIOError is an OSError (errno EAGAIN / EWOULDBLOCK)
            locked = isinstance(exc, BlockingIOError) or getattr(exc, "errno", None) in (
                errno.EAGAIN, errno.EWOULDBLOCK) or "lock" in str(exc).lower()
            if not locked:
                raise
            if time.monotonic() >= deadline:
                raise OSError(f"{path}: locked by another process for {retry_seconds:g} s "
                              f"(a viewer or script reading it?); close it, or read with "
                              f"h5py.File(path, 'r', locking=False)") from exc
            time.sleep(_RETRY_PAUSE)
