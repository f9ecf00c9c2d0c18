"""Unit tests for grainflow.io.fields: fluid-field HDF5 snapshots and their XDMF index."""

from __future__ import annotations

import xml.etree.ElementTree as ET

import h5py
import numpy as np
import pytest

from grainflow.io.fields import (
    FieldWriter,
    count_field_snapshots,
    field_snapshot_times,
    read_field_grid,
    read_field_snapshot,
)
from grainflow.numerics.fields import Field
from grainflow.numerics.grids import Geometric, StructuredGrid, Tanh, Uniform

SHAPE = (5, 4, 3)  # distinct per axis so any transposition mistake shows
TIMES = (0.0, 0.25, 0.5)


@pytest.fixture
def grid():
    g = StructuredGrid.stretched(
        Geometric(0.0, SHAPE[0], 1.2, upper=1.0),
        Tanh(-0.5, 0.5, SHAPE[1], 1.5),
        Uniform(0.0, 0.3, SHAPE[2]),
    )
    assert g.shape == SHAPE
    assert not np.allclose(np.diff(g.x_faces), np.diff(g.x_faces)[0])  # really stretched
    return g


def make_fields(grid, seed):
    rng = np.random.default_rng(seed)
    velocity = Field(grid, components=3, halo=2, name="velocity")
    velocity.data[...] = rng.normal(size=velocity.full_shape)  # halo garbage must be dropped
    return {
        "pressure": rng.normal(size=SHAPE),
        "velocity": velocity,
        "void_fraction": rng.uniform(0.4, 1.0, (3,) + SHAPE).astype(np.float32),
        "solid": rng.integers(0, 2, SHAPE).astype(bool),
    }


def expected(fields):
    return {name: (value.interior.copy() if isinstance(value, Field) else value)
            for name, value in fields.items()}


@pytest.fixture
def written(tmp_path, grid):
    writer = FieldWriter(tmp_path, grid, metadata={"config_toml": "dt = 1e-4\n"})
    snaps = []
    for k, t in enumerate(TIMES):
        fields = make_fields(grid, seed=k)
        assert writer.write(t, 7 * k, fields) == k
        snaps.append((t, 7 * k, expected(fields)))
    return tmp_path, writer, snaps


def test_round_trip_exact_on_stretched_grid(written, grid):
    run_dir, _, snaps = written
    h5_path = run_dir / "fluid.h5"
    assert count_field_snapshots(h5_path) == len(TIMES)
    np.testing.assert_array_equal(field_snapshot_times(h5_path), TIMES)
    for k, (t, step, fields) in enumerate(snaps):
        t_read, step_read, read = read_field_snapshot(h5_path, k)
        assert (t_read, step_read) == (t, step)
        assert set(read) == set(fields)
        for name, array in fields.items():
            assert read[name].shape == array.shape, name
            assert read[name].dtype == array.dtype, name
            assert np.array_equal(read[name], array), name
    t_last, _, last = read_field_snapshot(h5_path)
    assert t_last == TIMES[-1] and last["velocity"].shape == (3,) + SHAPE
    stored_grid = read_field_grid(h5_path)
    for a in range(3):
        assert np.array_equal(stored_grid.faces[a], grid.faces[a])
    with h5py.File(h5_path, "r") as h5:
        assert h5.attrs["format"] == "grainflow-fluid"
        assert h5.attrs["units"] == "SI"
        assert h5.attrs["config_toml"] == "dt = 1e-4\n"
    with pytest.raises(IndexError):
        read_field_snapshot(h5_path, len(TIMES))


def test_stored_layout_is_xdmf_order(written):
    """Scalars stored as (nz, ny, nx), vectors as (nz, ny, nx, 3): x fastest."""
    run_dir, _, snaps = written
    fields = snaps[0][2]
    with h5py.File(run_dir / "fluid.h5", "r") as h5:
        group = h5["snapshots/000000"]
        p = group["pressure"][()]
        v = group["velocity"][()]
    assert p.shape == SHAPE[::-1] and v.shape == SHAPE[::-1] + (3,)
    i, j, k = 4, 1, 2
    assert p[k, j, i] == fields["pressure"][i, j, k]
    assert np.array_equal(v[k, j, i], fields["velocity"][:, i, j, k])


def test_xdmf_describes_rectilinear_grids(written, grid):
    run_dir, _, snaps = written
    xdmf = run_dir / "fluid.xdmf"
    root = ET.parse(xdmf).getroot()
    assert root.tag == "Xdmf" and root.get("Version") == "3.0"
    collection = root.find("Domain/Grid")
    assert collection.get("GridType") == "Collection"
    assert collection.get("CollectionType") == "Temporal"
    grids = collection.findall("Grid")
    assert len(grids) == len(TIMES)
    nx, ny, nz = SHAPE
    with h5py.File(run_dir / "fluid.h5", "r") as h5:
        for g, (t, _, fields) in zip(grids, snaps):
            assert float(g.find("Time").get("Value")) == t
            topology = g.find("Topology")
            assert topology.get("TopologyType") == "3DRectMesh"
            assert topology.get("Dimensions") == f"{nz + 1} {ny + 1} {nx + 1}"
            geometry = g.find("Geometry")
            assert geometry.get("GeometryType") == "VXVYVZ"
            items = geometry.findall("DataItem")
            assert len(items) == 3
            for axis, item in enumerate(items):
                file_name, path = item.text.strip().split(":", 1)
                assert file_name == "fluid.h5"
                coords = h5[path][()]
                assert item.get("Dimensions") == str(SHAPE[axis] + 1)
                assert coords.shape == (SHAPE[axis] + 1,)
                assert np.array_equal(coords, grid.faces[axis])
            attributes = {a.get("Name"): a for a in g.findall("Attribute")}
            assert set(attributes) == set(fields)
            for name, attribute in attributes.items():
                assert attribute.get("Center") == "Cell"
                is_vector = fields[name].ndim == 4
                assert attribute.get("AttributeType") == ("Vector" if is_vector else "Scalar")
                item = attribute.find("DataItem")
                assert item.get("Format") == "HDF"
                file_name, path = item.text.strip().split(":", 1)
                assert (xdmf.parent / file_name).exists()
                dataset = h5[path]
                cells = (nz, ny, nx) + ((3,) if is_vector else ())
                assert dataset.shape == cells
                assert item.get("Dimensions") == " ".join(map(str, cells))
                precision = int(item.get("Precision"))
                assert precision == dataset.dtype.itemsize


def test_truncate_after_time_and_reopen(written, grid):
    run_dir, writer, snaps = written
    assert writer.truncate_after_time(0.25) == 1
    assert writer.truncate_after_time(0.25) == 0
    h5_path = run_dir / "fluid.h5"
    np.testing.assert_array_equal(field_snapshot_times(h5_path), TIMES[:2])
    grids = ET.parse(run_dir / "fluid.xdmf").getroot().findall("Domain/Grid/Grid")
    assert [float(g.find("Time").get("Value")) for g in grids] == list(TIMES[:2])
    # a restarted run reopens the file and continues numbering
    reopened = FieldWriter(run_dir, grid)
    assert reopened.count == 2 and reopened.next_index == 2
    assert reopened.write(0.3, 99, {"pressure": np.ones(SHAPE)}) == 2
    t, step, read = read_field_snapshot(h5_path)
    assert (t, step, set(read)) == (0.3, 99, {"pressure"})
    assert reopened.truncate_after_time(-1.0) == 3
    assert count_field_snapshots(h5_path) == 0
    assert not (run_dir / "fluid.xdmf").exists()


def test_incomplete_group_is_ignored_and_removed(written, grid):
    run_dir, _, _ = written
    h5_path = run_dir / "fluid.h5"
    with h5py.File(h5_path, "a") as h5:  # what a crash in the middle of write() leaves
        group = h5["snapshots"].create_group("000003")
        group.attrs["complete"] = False
    assert count_field_snapshots(h5_path) == len(TIMES)
    writer = FieldWriter(run_dir, grid)
    with h5py.File(h5_path, "r") as h5:
        assert "000003" not in h5["snapshots"]
    assert writer.next_index == len(TIMES)


def test_no_temporary_files_left(written):
    run_dir, _, _ = written
    assert sorted(p.name for p in run_dir.iterdir()) == ["fluid.h5", "fluid.xdmf"]


def test_invalid_input_rejected(tmp_path, grid):
    writer = FieldWriter(tmp_path, grid)
    with pytest.raises(ValueError):
        writer.write(0.0, 0, {"pressure": np.zeros(SHAPE[::-1])})
    with pytest.raises(ValueError):
        writer.write(0.0, 0, {"_reserved": np.zeros(SHAPE)})
    with pytest.raises(TypeError):
        writer.write(0.0, 0, {"name": np.zeros(SHAPE, dtype=complex)})
    with pytest.raises(ValueError):
        writer.write(float("nan"), 0, {"pressure": np.zeros(SHAPE)})
    writer.write(1.0, 1, {"pressure": np.zeros(SHAPE)})
    with pytest.raises(ValueError):
        writer.write(0.5, 2, {"pressure": np.zeros(SHAPE)})
    assert writer.count == 1
    other = StructuredGrid.uniform((0, 0, 0), (1, 1, 1), SHAPE)
    with pytest.raises(ValueError):
        FieldWriter(tmp_path, other)
    with pytest.raises(ValueError):
        writer.write(2.0, 3, {"p": Field(other)})
