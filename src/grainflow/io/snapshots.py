"""Particle snapshots in HDF5 with an XDMF 3 index for ParaView.

Layout of the HDF5 file (all quantities in SI units)::

    /                      attrs: format, format_version, units, + metadata
    /snapshots/000000      attrs: time [s], step, n_particles, complete
        position           (N, 3) float64 [m]
        velocity           (N, 3)         [m/s]      (any further fields
        radius             (N,)           [m]         the caller passes)
        _xdmf_topology     (N,) int       vertex ids 0..N-1 for XDMF
    /snapshots/000001 ...

Each :meth:`SnapshotWriter.write` opens the file, adds one group and closes
the file again, so a run that crashes leaves a readable file. A group is
marked ``complete`` only once all its datasets are written; incomplete groups
are ignored by the readers and deleted when a writer next opens the file.
Dataset names starting with ``_`` are reserved for the writer.

After every change the XDMF file (``particles.xdmf`` beside ``particles.h5``)
is rewritten atomically: a temporal collection of ``Polyvertex`` grids, one
per snapshot, that references the HDF5 datasets by relative path.
"""

from __future__ import annotations

import os
import pathlib
import xml.etree.ElementTree as ET
from dataclasses import dataclass

import h5py
import numpy as np

from .h5 import open_for_writing
from .rundir import atomic_write_text
from .snapshot_log import (GROUP, SnapshotLog, complete_groups, count_groups, drop_incomplete,
                           group_times, read_group)

__all__ = ["SnapshotWriter", "count_snapshots", "read_snapshot", "snapshot_times"]

FORMAT_NAME = "grainflow-particles"
FORMAT_VERSION = 1
_TOPOLOGY = "_xdmf_topology"
_BOOL_ATTR = "grainflow_dtype"


@dataclass(frozen=True)
class _Entry:
    """What the XDMF index needs to know about one stored snapshot."""

    index: int
    name: str
    time: float
    n: int
    fields: tuple  # ((name, shape, dtype), ...), reserved datasets included


def _entry(index: int, group: h5py.Group) -> _Entry:
    fields = tuple((name, ds.shape, ds.dtype) for name, ds in group.items()
                   if isinstance(ds, h5py.Dataset))
    return _Entry(index, group.name.rsplit("/", 1)[-1], float(group.attrs["time"]),
                  int(group.attrs["n_particles"]), fields)


def _xdmf_number_type(dtype: np.dtype) -> tuple[str, int]:
    """XDMF ``NumberType`` and ``Precision`` of an HDF5 dataset dtype."""
    if dtype.kind == "f":
        return "Float", dtype.itemsize
    if dtype.kind in "iu":
        if dtype.itemsize == 1:
            return ("Char" if dtype.kind == "i" else "UChar"), 1
        return ("Int" if dtype.kind == "i" else "UInt"), dtype.itemsize
    raise TypeError(f"dtype {dtype} has no XDMF number type")


def _data_item(parent: ET.Element, ref: str, shape: tuple, dtype: np.dtype) -> None:
    number_type, precision = _xdmf_number_type(dtype)
    dims = " ".join(str(d) for d in shape)
    item = ET.SubElement(parent, "DataItem", Format="HDF", Dimensions=dims,
                         NumberType=number_type, Precision=str(precision))
    item.text = ref


_ATTRIBUTE_TYPES = {3: "Vector", 6: "Tensor6", 9: "Tensor"}


def xdmf_document(h5_name: str, entries: list[_Entry]) -> str:
    """XDMF 3 text indexing ``entries`` of the HDF5 file ``h5_name``.

    Fields of shape (N,) become ``Scalar`` attributes, (N, 3) ``Vector``,
    (N, 6) ``Tensor6``, (N, 9) ``Tensor``, other (N, k) ``Matrix``; fields of
    higher rank are not indexed. Snapshots without particles are left out
    (ParaView's XDMF 3 reader crashes on empty grids), so ParaView shows the
    previous snapshot at their times.
    """
    root = ET.Element("Xdmf", Version="3.0")
    domain = ET.SubElement(root, "Domain")
    series = ET.SubElement(domain, "Grid", Name="particles", GridType="Collection",
                           CollectionType="Temporal")
    for entry in entries:
        if entry.n == 0:
            continue
        prefix = f"{h5_name}:/{GROUP}/{entry.name}/"
        fields = {name: (shape, dtype) for name, shape, dtype in entry.fields}
        grid = ET.SubElement(series, "Grid", Name=f"particles_{entry.name}", GridType="Uniform")
        ET.SubElement(grid, "Time", Value=repr(entry.time))
        topology = ET.SubElement(grid, "Topology", TopologyType="Polyvertex",
                                 NumberOfElements=str(entry.n), NodesPerElement="1")
        _data_item(topology, prefix + _TOPOLOGY, *fields[_TOPOLOGY])
        geometry = ET.SubElement(grid, "Geometry", GeometryType="XYZ")
        _data_item(geometry, prefix + "position", *fields["position"])
        for name, (shape, dtype) in fields.items():
            if name == "position" or name.startswith("_") or len(shape) > 2:
                continue
            kind = "Scalar" if len(shape) == 1 else _ATTRIBUTE_TYPES.get(shape[1], "Matrix")
            attribute = ET.SubElement(grid, "Attribute", Name=name, AttributeType=kind,
                                      Center="Node")
            _data_item(attribute, prefix + name, shape, dtype)
    ET.indent(root, space="  ")
    header = '<?xml version="1.0" ?>\n<!DOCTYPE Xdmf SYSTEM "Xdmf.dtd" []>\n'
    return header + ET.tostring(root, encoding="unicode") + "\n"


def _prepare_fields(fields: dict) -> tuple[int, dict[str, np.ndarray]]:
    """Validate the fields of one snapshot; return N and arrays to store."""
    if "position" not in fields:
        raise KeyError("fields must contain 'position'")
    position = np.asarray(fields["position"], dtype=np.float64)
    if position.ndim != 2 or position.shape[1] != 3:
        raise ValueError(f"position must have shape (N, 3), got {position.shape}")
    n = position.shape[0]
    arrays = {"position": position}
    for name, value in fields.items():
        if name == "position":
            continue
        if not isinstance(name, str) or not name or "/" in name or name.startswith("_"):
            raise ValueError(f"invalid field name {name!r}: need non-empty, no '/' or leading '_'")
        array = np.asarray(value)
        if array.dtype.kind not in "biuf":
            raise TypeError(f"field {name!r} has unsupported dtype {array.dtype}")
        if array.ndim == 0 or array.shape[0] != n:
            raise ValueError(f"field {name!r} has shape {array.shape}, expected ({n}, ...)")
        if array.dtype.kind == "f" and array.dtype.itemsize < 4:
            array = array.astype(np.float32)
        arrays[name] = array
    return n, arrays


class SnapshotWriter(SnapshotLog):
    """Append particle snapshots to ``run_dir/filename`` and index them in XDMF.

    Parameters
    ----------
    run_dir : str or os.PathLike
        Directory of the run; created if missing.
    filename : str, optional
        HDF5 file name, ``"particles.h5"`` by default. The XDMF index has
        the same stem with suffix ``.xdmf``.
    metadata : dict of str to str, optional
        Stored as attributes of the root group when the file is created
        (e.g. ``{"config_toml": ..., "versions_json": ...}``). Ignored when
        the file exists already, since it then describes the original run.

    Notes
    -----
    On an existing file the writer continues numbering after the last
    complete snapshot. A run restarting from a checkpoint at time ``t``
    calls :meth:`truncate_after_time` with ``t`` before writing. Space of
    deleted groups stays in the file (``h5repack`` compacts it).
    """

    def __init__(self, run_dir, filename: str = "particles.h5", metadata: dict | None = None):
        self.run_dir = pathlib.Path(run_dir)
        self.run_dir.mkdir(parents=True, exist_ok=True)
        self.path = self.run_dir / filename
        self.xdmf_path = self.path.with_suffix(".xdmf")
        with open_for_writing(self.path) as h5:
            if GROUP not in h5:
                h5.attrs["format"] = FORMAT_NAME
                h5.attrs["format_version"] = FORMAT_VERSION
                h5.attrs["units"] = "SI"
                for key, value in (metadata or {}).items():
                    h5.attrs[str(key)] = str(value)
                h5.create_group(GROUP)
            self._entries = [_entry(i, g) for i, g in drop_incomplete(h5[GROUP])]
        self._update_xdmf()

    def write(self, time: float, step: int, fields: dict) -> int:
        """Store one snapshot and refresh the XDMF index.

        Parameters
        ----------
        time : float
            Simulated time [s]. Must not be earlier than the last snapshot's.
        step : int
            Time-step number.
        fields : dict of str to numpy.ndarray
            Per-particle arrays. ``position`` (N, 3) is required and stored as
            float64; every other array must have leading dimension N and a
            boolean, integer or floating dtype (kept as given; booleans are
            stored as uint8 and restored by :func:`read_snapshot`).

        Returns
        -------
        int
            Index of the new snapshot (its group is ``/snapshots/{index:06d}``).
        """
        time = self._checked_time(time)
        n, arrays = _prepare_fields(fields)
        index = self.next_index
        with self._new_group(time, step) as group:
            group.attrs["n_particles"] = n
            for field, array in arrays.items():
                stored = array.astype(np.uint8) if array.dtype.kind == "b" else array
                dataset = group.create_dataset(field, data=stored)
                if array.dtype.kind == "b":
                    dataset.attrs[_BOOL_ATTR] = "bool"
            ids = np.arange(n, dtype=np.int32 if n < 2**31 else np.int64)
            group.create_dataset(_TOPOLOGY, data=ids)
            entry = _entry(index, group)
        self._entries.append(entry)
        self._update_xdmf()
        return index

    def _update_xdmf(self) -> None:
        if any(entry.n > 0 for entry in self._entries):
            atomic_write_text(self.xdmf_path, xdmf_document(self.path.name, self._entries))
        elif self.xdmf_path.exists():
            os.unlink(self.xdmf_path)  # it would reference deleted snapshots


def _open_snapshots(h5: h5py.File) -> list[tuple[int, h5py.Group]]:
    if GROUP not in h5:
        raise ValueError(f"{h5.filename} is not a grainflow snapshot file")
    return complete_groups(h5[GROUP])


def _decode(dataset) -> np.ndarray:
    array = dataset[()]
    return array.astype(bool) if dataset.attrs.get(_BOOL_ATTR) == "bool" else array


def read_snapshot(path, index: int = -1) -> tuple[float, int, dict[str, np.ndarray]]:
    """Read one snapshot.

    Parameters
    ----------
    path : str or os.PathLike
        HDF5 file written by :class:`SnapshotWriter`.
    index : int, optional
        Position in the time-ordered list of complete snapshots; negative
        values count from the end (default: the last snapshot).

    Returns
    -------
    time : float
    step : int
    fields : dict of str to numpy.ndarray
        The arrays as written (reserved ``_`` datasets omitted).
    """
    return read_group(path, index, _open_snapshots, _decode)


def count_snapshots(path) -> int:
    """Number of complete snapshots in the HDF5 file ``path``."""
    return count_groups(path, _open_snapshots)


def snapshot_times(path) -> np.ndarray:
    """Times [s] of the complete snapshots in ``path``, in storage order."""
    return group_times(path, _open_snapshots)
