"""The append-only snapshot log shared by the particle and fluid-field HDF5 writers.

An HDF5 file holds ``/snapshots/{index:06d}`` groups with attributes ``time`` [s], ``step``
and ``complete``. A group is marked complete only once all its datasets are written; readers
skip incomplete groups and the next writer deletes them. Subclasses decide what goes into a
group (``_fill_group``), what they remember of it (``_entry``: an object with ``index``,
``name`` and ``time``) and how the XDMF index is written (``_update_xdmf``).
"""

from __future__ import annotations

import math
from contextlib import contextmanager

import h5py
import numpy as np

from .h5 import open_for_reading, open_for_writing

GROUP = "snapshots"


def complete_groups(snapshots: h5py.Group) -> list[tuple[int, h5py.Group]]:
    """Complete snapshot groups sorted by index."""
    groups = []
    for name, group in snapshots.items():
        if (name.isdigit() and isinstance(group, h5py.Group)
                and group.attrs.get("complete", False)):
            groups.append((int(name), group))
    groups.sort(key=lambda item: item[0])
    return groups


def drop_incomplete(snapshots: h5py.Group) -> list[tuple[int, h5py.Group]]:
    """Delete groups left incomplete by a crash; return the complete ones."""
    groups = complete_groups(snapshots)
    complete = {group.name.rsplit("/", 1)[-1] for _, group in groups}
    for name in [name for name in snapshots if name not in complete]:
        del snapshots[name]
    return groups


def read_group(path, index, open_groups, decode):
    """``(time, step, fields)`` of complete snapshot ``index`` (negative counts from the end)
    of the HDF5 file ``path``; ``open_groups(h5)`` checks the file kind and returns the
    complete groups, ``decode(dataset)`` turns a stored dataset into the array returned
    (reserved ``_`` datasets are skipped)."""
    with open_for_reading(path) as h5:
        groups = open_groups(h5)
        if not -len(groups) <= index < len(groups):
            raise IndexError(f"snapshot index {index} out of range ({len(groups)} snapshots)")
        group = groups[index][1]
        fields = {name: decode(dataset) for name, dataset in group.items()
                  if not name.startswith("_")}
        return float(group.attrs["time"]), int(group.attrs["step"]), fields


def count_groups(path, open_groups):
    """Number of complete snapshots in ``path`` (``open_groups`` as in ``read_group``)."""
    with open_for_reading(path) as h5:
        return len(open_groups(h5))


def group_times(path, open_groups):
    """Times [s] of the complete snapshots in ``path``, in storage order."""
    with open_for_reading(path) as h5:
        return np.array([g.attrs["time"] for _, g in open_groups(h5)], dtype=np.float64)


class SnapshotLog:
    """Numbering, time checks, crash-safe group creation and truncation of a snapshot file.

    Subclasses set ``self.path``, ``self.xdmf_path`` and ``self._entries`` and implement
    ``_update_xdmf``.
    """

    _entries: list

    @property
    def count(self) -> int:
        """Number of complete snapshots in the file."""
        return len(self._entries)

    @property
    def next_index(self) -> int:
        """Index that the next ``write`` will use."""
        return self._entries[-1].index + 1 if self._entries else 0

    def _checked_time(self, time) -> float:
        time = float(time)
        if not math.isfinite(time):
            raise ValueError(f"time must be finite, got {time}")
        if self._entries and time < self._entries[-1].time:
            raise ValueError(f"time {time} precedes the last snapshot ({self._entries[-1].time})")
        return time

    @contextmanager
    def _new_group(self, time: float, step: int):
        """Create the next group (attrs time, step); mark it complete, or delete it on error."""
        name = f"{self.next_index:06d}"
        with open_for_writing(self.path) as h5:
            group = h5[GROUP].create_group(name)
            try:
                group.attrs["time"] = time
                group.attrs["step"] = int(step)
                group.attrs["complete"] = False
                yield group
                group.attrs["complete"] = True
            except BaseException:
                del h5[GROUP][name]
                raise

    def truncate_after_time(self, t: float) -> int:
        """Delete the snapshots with time > ``t``; numbering continues after the rest.

        Parameters
        ----------
        t : float
            Time [s] of the checkpoint a run restarts from.

        Returns
        -------
        int
            Number of snapshots deleted.
        """
        t = float(t)
        doomed = [entry for entry in self._entries if entry.time > t]
        if doomed:
            with open_for_writing(self.path) as h5:
                for entry in doomed:
                    del h5[GROUP][entry.name]
            self._entries = [entry for entry in self._entries if entry.time <= t]
            self._update_xdmf()
        return len(doomed)

    def _update_xdmf(self) -> None:  # pragma: no cover - abstract
        raise NotImplementedError
