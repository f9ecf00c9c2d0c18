"""Cell-centred fluid fields in HDF5 with an XDMF 3 index for ParaView.

Layout of the HDF5 file (all quantities in SI units)::

    /                      attrs: format, format_version, units, + metadata
    /grid                  attrs: shape (nx, ny, nz)
        x_faces            (nx + 1,) float64 [m]
        y_faces            (ny + 1,) float64 [m]
        z_faces            (nz + 1,) float64 [m]
    /snapshots/000000      attrs: time [s], step, complete
        pressure           (nz, ny, nx)      e.g. [Pa]       (scalar)
        velocity           (nz, ny, nx, 3)   e.g. [m/s]      (vector)
    /snapshots/000001 ...

Axis order (important when reading the HDF5 file directly)
----------------------------------------------------------
grainflow holds fields as ``(nx, ny, nz)`` / ``(components, nx, ny, nz)``
C-ordered arrays (z fastest). XDMF's ``3DRectMesh`` topology, however, lists
its ``Dimensions`` in the order **Z Y X** and expects cell data with **x
varying fastest**. The writer therefore stores every field *transposed*:
a scalar ``a[i, j, k]`` is stored as ``stored[k, j, i]`` (shape
``(nz, ny, nx)``), a ``k``-component field ``v[c, i, j, k]`` as
``stored[k, j, i, c]`` (shape ``(nz, ny, nx, components)``). The topology's
``Dimensions`` are the node counts ``"nz+1 ny+1 nx+1"`` and the
``VXVYVZ`` geometry references the face coordinates ``x_faces``, ``y_faces``,
``z_faces`` (so stretched grids are shown exactly). :func:`read_field_snapshot`
undoes the transposition and returns grainflow's ``(nx, ny, nz)`` order.
Each dataset carries an attribute ``components`` (0 for a scalar, else the
number of components) so the reader knows which layout it holds.

Fields of 3 components become XDMF ``Vector`` attributes, 6 ``Tensor6``,
9 ``Tensor``, any other count ``Matrix``; all have ``Center="Cell"``.

As in :mod:`grainflow.io.snapshots`, each :meth:`FieldWriter.write` opens
the file, adds one group and closes the file; a group is marked ``complete``
only once all its datasets are written, incomplete groups are ignored by the
readers and deleted when a writer next opens the file, and after every
change the XDMF file (``fluid.xdmf`` beside ``fluid.h5``) is rewritten
atomically with :func:`grainflow.io.rundir.atomic_write_text`.
"""

from __future__ import annotations

import os
import pathlib
import xml.etree.ElementTree as ET
from dataclasses import dataclass

import h5py
import numpy as np

from grainflow.numerics.fields import Field
from grainflow.numerics.grids import StructuredGrid

from .h5 import open_for_reading, open_for_writing
from .rundir import atomic_write_text
from .snapshot_log import (GROUP, SnapshotLog, complete_groups, count_groups, drop_incomplete,
                           group_times, read_group)
from .snapshots import _data_item

__all__ = [
    "FieldWriter",
    "count_field_snapshots",
    "field_snapshot_times",
    "read_field_grid",
    "read_field_snapshot",
]

FORMAT_NAME = "grainflow-fluid"
FORMAT_VERSION = 1
_GRID = "grid"
_FACES = ("x_faces", "y_faces", "z_faces")
_COMPONENTS_ATTR = "components"
_BOOL_ATTR = "grainflow_dtype"
_ATTRIBUTE_TYPES = {3: "Vector", 6: "Tensor6", 9: "Tensor"}


@dataclass(frozen=True)
class _Entry:
    """What the XDMF index needs to know about one stored snapshot."""

    index: int
    name: str
    time: float
    fields: tuple  # ((name, stored shape, dtype, components), ...)


def _entry(index: int, group: h5py.Group) -> _Entry:
    fields = tuple((name, ds.shape, ds.dtype, int(ds.attrs.get(_COMPONENTS_ATTR, 0)))
                   for name, ds in group.items() if isinstance(ds, h5py.Dataset))
    return _Entry(index, group.name.rsplit("/", 1)[-1], float(group.attrs["time"]), fields)


def xdmf_document(h5_name: str, shape: tuple, entries: list[_Entry]) -> str:
    """XDMF 3 text indexing ``entries`` of the HDF5 file ``h5_name``.

    ``shape`` is the grid's cell count ``(nx, ny, nz)``. Every snapshot is a
    uniform ``3DRectMesh`` grid with node ``Dimensions="nz+1 ny+1 nx+1"``
    (XDMF order Z Y X) and ``VXVYVZ`` geometry from ``/grid/{x,y,z}_faces``.
    """
    nx, ny, nz = shape
    root = ET.Element("Xdmf", Version="3.0")
    domain = ET.SubElement(root, "Domain")
    series = ET.SubElement(domain, "Grid", Name="fluid", GridType="Collection",
                           CollectionType="Temporal")
    node_dims = f"{nz + 1} {ny + 1} {nx + 1}"
    face_counts = (nx + 1, ny + 1, nz + 1)
    for entry in entries:
        prefix = f"{h5_name}:/{GROUP}/{entry.name}/"
        grid = ET.SubElement(series, "Grid", Name=f"fluid_{entry.name}", GridType="Uniform")
        ET.SubElement(grid, "Time", Value=repr(entry.time))
        ET.SubElement(grid, "Topology", TopologyType="3DRectMesh", Dimensions=node_dims)
        geometry = ET.SubElement(grid, "Geometry", GeometryType="VXVYVZ")
        for face_name, count in zip(_FACES, face_counts):
            _data_item(geometry, f"{h5_name}:/{_GRID}/{face_name}", (count,),
                       np.dtype(np.float64))
        for name, stored_shape, dtype, components in entry.fields:
            kind = "Scalar" if components == 0 else _ATTRIBUTE_TYPES.get(components, "Matrix")
            attribute = ET.SubElement(grid, "Attribute", Name=name, AttributeType=kind,
                                      Center="Cell")
            _data_item(attribute, prefix + name, stored_shape, dtype)
    ET.indent(root, space="  ")
    header = '<?xml version="1.0" ?>\n<!DOCTYPE Xdmf SYSTEM "Xdmf.dtd" []>\n'
    return header + ET.tostring(root, encoding="unicode") + "\n"


def _prepare_fields(fields: dict, grid: StructuredGrid) -> dict[str, tuple[np.ndarray, int]]:
    """Validate one snapshot's fields; return ``name -> (stored array, components)``.

    The stored array is transposed to XDMF order (see the module docstring).
    """
    if not isinstance(fields, dict):
        raise TypeError(f"fields must be a dict of name -> array, got {type(fields).__name__}")
    shape = tuple(grid.shape)
    prepared = {}
    for name, value in fields.items():
        if not isinstance(name, str) or not name or "/" in name or name.startswith("_"):
            raise ValueError(f"invalid field name {name!r}: need non-empty, no '/' or leading '_'")
        if isinstance(value, Field):
            if value.grid is not grid and not all(
                    a.shape == b.shape and np.array_equal(a, b)
                    for a, b in zip(value.grid.faces, grid.faces)):
                raise ValueError(f"field {name!r} lives on another grid ({value.grid!r}) "
                                 f"than the writer's ({grid!r})")
            array = value.interior
        else:
            array = np.asarray(value)
        if array.dtype.kind not in "biuf":
            raise TypeError(f"field {name!r} has unsupported dtype {array.dtype}")
        if array.shape == shape:
            components = 0
            stored = array.transpose(2, 1, 0)
        elif array.ndim == 4 and array.shape[1:] == shape and array.shape[0] >= 1:
            if array.shape[0] == 1:
                components = 0  # a one-component field is stored as a scalar
                stored = array[0].transpose(2, 1, 0)
            else:
                components = array.shape[0]
                stored = array.transpose(3, 2, 1, 0)
        else:
            raise ValueError(f"field {name!r} has shape {array.shape}, expected {shape} "
                             f"(scalar) or (components, *{shape})")
        if stored.dtype.kind == "f" and stored.dtype.itemsize < 4:
            stored = stored.astype(np.float32)
        prepared[name] = (np.ascontiguousarray(stored), components)
    return prepared


def _grid_faces(grid) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    if not isinstance(grid, StructuredGrid):
        raise TypeError(f"grid must be a StructuredGrid, got {type(grid).__name__}")
    return tuple(np.asarray(f, dtype=np.float64) for f in grid.faces)


class FieldWriter(SnapshotLog):
    """Append cell-centred fluid snapshots to ``run_dir/filename``, indexed in XDMF.

    Parameters
    ----------
    run_dir : str or os.PathLike
        Directory of the run; created if missing.
    grid : StructuredGrid
        The (possibly stretched) grid all fields live on. Its face
        coordinates are stored once under ``/grid``. On an existing file the
        grid must be identical to the stored one (else ``ValueError``).
    filename : str, optional
        HDF5 file name, ``"fluid.h5"`` by default. The XDMF index has the
        same stem with suffix ``.xdmf``.
    metadata : dict of str to str, optional
        Stored as attributes of the root group when the file is created;
        ignored when the file exists already.

    Notes
    -----
    On an existing file the writer continues numbering after the last
    complete snapshot. A run restarting from a checkpoint at time ``t``
    calls :meth:`truncate_after_time` with ``t`` before writing.
    """

    def __init__(self, run_dir, grid, filename: str = "fluid.h5", metadata: dict | None = None):
        faces = _grid_faces(grid)
        self.grid = grid
        self.shape = tuple(int(n) for n in grid.shape)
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
                if _GRID in h5:
                    del h5[_GRID]
                grid_group = h5.create_group(_GRID)
                grid_group.attrs["shape"] = np.array(self.shape, dtype=np.int64)
                for face_name, f in zip(_FACES, faces):
                    grid_group.create_dataset(face_name, data=f)
                h5.create_group(GROUP)
            else:
                if h5.attrs.get("format") != FORMAT_NAME or _GRID not in h5:
                    raise ValueError(f"{self.path} is not a grainflow fluid-field file")
                for face_name, f in zip(_FACES, faces):
                    stored = h5[_GRID][face_name][()]
                    if stored.shape != f.shape or not np.array_equal(stored, f):
                        raise ValueError(f"{self.path}: grid {face_name} differs from the "
                                         f"grid stored in the file")
            self._entries = [_entry(i, g) for i, g in drop_incomplete(h5[GROUP])]
        self._update_xdmf()

    def write(self, time: float, step: int, fields: dict) -> int:
        """Store one snapshot of cell-centred fields and refresh the XDMF index.

        Parameters
        ----------
        time : float
            Simulated time [s]. Must not be earlier than the last snapshot's.
        step : int
            Time-step number.
        fields : dict of str to numpy.ndarray or Field
            Each value is a scalar array ``(nx, ny, nz)``, a multi-component
            array ``(components, nx, ny, nz)`` (3 for a vector) or a
            :class:`~grainflow.numerics.fields.Field`, of which only the
            interior is written (halo dropped). Dtypes are kept (booleans
            stored as uint8 and restored by :func:`read_field_snapshot`).

        Returns
        -------
        int
            Index of the new snapshot (its group is ``/snapshots/{index:06d}``).
        """
        time = self._checked_time(time)
        arrays = _prepare_fields(fields, self.grid)
        index = self.next_index
        with self._new_group(time, step) as group:
            for field, (array, components) in arrays.items():
                is_bool = array.dtype.kind == "b"
                dataset = group.create_dataset(
                    field, data=array.astype(np.uint8) if is_bool else array)
                dataset.attrs[_COMPONENTS_ATTR] = components
                if is_bool:
                    dataset.attrs[_BOOL_ATTR] = "bool"
            entry = _entry(index, group)
        self._entries.append(entry)
        self._update_xdmf()
        return index

    def _update_xdmf(self) -> None:
        if self._entries:
            atomic_write_text(self.xdmf_path,
                              xdmf_document(self.path.name, self.shape, self._entries))
        elif self.xdmf_path.exists():
            os.unlink(self.xdmf_path)  # it would reference deleted snapshots


def _open_snapshots(h5: h5py.File) -> list[tuple[int, h5py.Group]]:
    if GROUP not in h5 or h5.attrs.get("format") != FORMAT_NAME:
        raise ValueError(f"{h5.filename} is not a grainflow fluid-field file")
    return complete_groups(h5[GROUP])


def _decode(dataset) -> np.ndarray:
    """Stored (z, y, x) order back to grainflow's (components, x, y, z), C-contiguous."""
    stored = dataset[()]
    if int(dataset.attrs.get(_COMPONENTS_ATTR, 0)) == 0:
        array = stored.transpose(2, 1, 0)
    else:
        array = stored.transpose(3, 2, 1, 0)
    array = np.ascontiguousarray(array)
    return array.astype(bool) if dataset.attrs.get(_BOOL_ATTR) == "bool" else array


def read_field_snapshot(path, index: int = -1) -> tuple[float, int, dict[str, np.ndarray]]:
    """Read one fluid snapshot, in grainflow's axis order.

    Parameters
    ----------
    path : str or os.PathLike
        HDF5 file written by :class:`FieldWriter`.
    index : int, optional
        Position in the time-ordered list of complete snapshots; negative
        values count from the end (default: the last snapshot).

    Returns
    -------
    time : float
    step : int
    fields : dict of str to numpy.ndarray
        Scalars as ``(nx, ny, nz)``, k-component fields as
        ``(k, nx, ny, nz)`` (C-contiguous), with the dtype as written.
    """
    return read_group(path, index, _open_snapshots, _decode)


def read_field_grid(path) -> StructuredGrid:
    """The :class:`StructuredGrid` stored in a fluid-field file."""
    with open_for_reading(path) as h5:
        _open_snapshots(h5)
        return StructuredGrid(*(h5[_GRID][name][()] for name in _FACES))


def count_field_snapshots(path) -> int:
    """Number of complete snapshots in the fluid-field file ``path``."""
    return count_groups(path, _open_snapshots)


def field_snapshot_times(path) -> np.ndarray:
    """Times [s] of the complete snapshots in ``path``, in storage order."""
    return group_times(path, _open_snapshots)
