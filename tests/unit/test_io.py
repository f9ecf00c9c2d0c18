"""Unit tests for grainflow.io: snapshots, XDMF index, time series, run dirs, plots."""

from __future__ import annotations

import datetime as dt
import gzip
import json
import os
import platform
import re
import xml.etree.ElementTree as ET

import h5py
import numpy as np
import pytest

import grainflow
from grainflow.io import rundir
from grainflow.io.plots import plot_xy, summary_plot
from grainflow.io.rundir import (
    atomic_write_bytes,
    atomic_write_text,
    collect_versions,
    git_revision,
    prepare_run_directory,
)
from grainflow.io.snapshots import SnapshotWriter, count_snapshots, read_snapshot, snapshot_times
from grainflow.io.timeseries import TimeSeriesWriter, read_timeseries


def make_fields(n: int, seed: int) -> dict[str, np.ndarray]:
    rng = np.random.default_rng(seed)
    return {
        "position": rng.uniform(-1.0, 1.0, (n, 3)),
        "velocity": rng.normal(size=(n, 3)),
        "angular_velocity": rng.normal(size=(n, 3)),
        "radius": rng.uniform(1e-3, 2e-3, n),
        "material": rng.integers(0, 3, n).astype(np.int32),
        "id": np.arange(n, dtype=np.int64) + 100 * seed,
    }


SIZES = (5, 11, 2)
TIMES = (0.0, 0.125, 0.3)


@pytest.fixture
def three_snapshots(tmp_path):
    writer = SnapshotWriter(tmp_path, metadata={"config_toml": "dt = 1e-5\n", "note": "test"})
    written = []
    for k, (n, t) in enumerate(zip(SIZES, TIMES)):
        fields = make_fields(n, seed=k)
        assert writer.write(t, 10 * k, fields) == k
        written.append((t, 10 * k, fields))
    return tmp_path, written


def test_snapshots_round_trip_exactly(three_snapshots):
    run_dir, written = three_snapshots
    h5_path = run_dir / "particles.h5"
    assert count_snapshots(h5_path) == 3
    np.testing.assert_array_equal(snapshot_times(h5_path), TIMES)
    for k, (t, step, fields) in enumerate(written):
        t_read, step_read, read = read_snapshot(h5_path, k)
        assert (t_read, step_read) == (t, step)
        assert set(read) == set(fields)
        for name, array in fields.items():
            assert read[name].dtype == array.dtype, name
            assert np.array_equal(read[name], array), name
    t_last, _, last = read_snapshot(h5_path)
    assert t_last == TIMES[-1] and last["position"].shape == (SIZES[-1], 3)
    with pytest.raises(IndexError):
        read_snapshot(h5_path, 3)
    with h5py.File(h5_path, "r") as h5:
        assert h5.attrs["config_toml"] == "dt = 1e-5\n"
        assert h5.attrs["note"] == "test"
        assert sorted(h5["snapshots"]) == ["000000", "000001", "000002"]
        assert h5["snapshots/000001"].attrs["step"] == 10


def test_xdmf_grids_match_snapshots_and_reference_existing_datasets(three_snapshots):
    run_dir, written = three_snapshots
    xdmf = run_dir / "particles.xdmf"
    root = ET.parse(xdmf).getroot()
    assert root.tag == "Xdmf" and root.get("Version") == "3.0"
    collection = root.find("Domain/Grid")
    assert collection.get("GridType") == "Collection"
    assert collection.get("CollectionType") == "Temporal"
    grids = collection.findall("Grid")
    assert len(grids) == len(written)
    expected_type = {np.dtype("float64"): ("Float", "8"), np.dtype("int32"): ("Int", "4"),
                     np.dtype("int64"): ("Int", "8")}
    with h5py.File(run_dir / "particles.h5", "r") as h5:
        for grid, (t, _, fields) in zip(grids, written):
            n = fields["position"].shape[0]
            assert float(grid.find("Time").get("Value")) == t
            topology = grid.find("Topology")
            assert topology.get("TopologyType") == "Polyvertex"
            assert topology.get("NumberOfElements") == str(n)
            assert topology.get("NodesPerElement") == "1"
            geometry = grid.find("Geometry")
            assert geometry.get("GeometryType") == "XYZ"
            assert geometry.find("DataItem").get("Dimensions") == f"{n} 3"
            attributes = {a.get("Name"): a for a in grid.findall("Attribute")}
            assert set(attributes) == set(fields) - {"position"}
            for name, attribute in attributes.items():
                kind = "Vector" if fields[name].ndim == 2 else "Scalar"
                assert attribute.get("AttributeType") == kind
                assert attribute.get("Center") == "Node"
            for item in grid.iter("DataItem"):
                assert item.get("Format") == "HDF"
                file_name, h5_path = item.text.strip().split(":", 1)
                assert (xdmf.parent / file_name).exists()
                dataset = h5[h5_path]
                dims = tuple(int(d) for d in item.get("Dimensions").split())
                assert dims == dataset.shape and dims[0] == n
                assert (item.get("NumberType"), item.get("Precision")) == expected_type[dataset.dtype]
            ids = h5[topology.find("DataItem").text.strip().split(":", 1)[1]][()]
            assert np.array_equal(ids, np.arange(n))


def test_truncate_after_time_then_numbering_continues(tmp_path):
    writer = SnapshotWriter(tmp_path)
    for k in range(4):
        writer.write(float(k), k, make_fields(3 + k, seed=k))
    resumed = SnapshotWriter(tmp_path)  # a restarted run opens the existing file
    assert resumed.count == 4 and resumed.next_index == 4
    assert resumed.truncate_after_time(1.5) == 2
    h5_path = tmp_path / "particles.h5"
    assert count_snapshots(h5_path) == 2
    new_fields = make_fields(9, seed=42)
    assert resumed.write(2.0, 2, new_fields) == 2
    t, step, read = read_snapshot(h5_path)
    assert (t, step) == (2.0, 2) and np.array_equal(read["position"], new_fields["position"])
    with h5py.File(h5_path, "r") as h5:
        assert sorted(h5["snapshots"]) == ["000000", "000001", "000002"]
    grids = ET.parse(tmp_path / "particles.xdmf").getroot().findall("Domain/Grid/Grid")
    assert [float(g.find("Time").get("Value")) for g in grids] == [0.0, 1.0, 2.0]
    assert grids[-1].find("Topology").get("NumberOfElements") == "9"
    assert resumed.truncate_after_time(5.0) == 0


def test_incomplete_snapshot_from_crash_is_ignored_and_replaced(tmp_path):
    SnapshotWriter(tmp_path).write(0.0, 0, make_fields(4, seed=0))
    h5_path = tmp_path / "particles.h5"
    with h5py.File(h5_path, "a") as h5:  # what a crash in the middle of write() leaves
        group = h5.create_group("snapshots/000001")
        group.attrs["complete"] = False
        group.create_dataset("position", data=np.zeros((2, 3)))
    assert count_snapshots(h5_path) == 1
    writer = SnapshotWriter(tmp_path)
    assert writer.next_index == 1
    assert writer.write(0.5, 5, make_fields(6, seed=1)) == 1
    assert read_snapshot(h5_path)[2]["position"].shape == (6, 3)


def test_write_rejects_bad_input_without_touching_file(tmp_path):
    writer = SnapshotWriter(tmp_path)
    writer.write(1.0, 1, make_fields(3, seed=0))
    with pytest.raises(KeyError):
        writer.write(2.0, 2, {"radius": np.ones(3)})
    with pytest.raises(ValueError):
        writer.write(2.0, 2, {"position": np.zeros((3, 3)), "radius": np.ones(4)})
    with pytest.raises(ValueError):
        writer.write(0.5, 2, make_fields(3, seed=1))  # earlier than the last snapshot
    with pytest.raises(ValueError):
        writer.write(2.0, 2, {"position": np.zeros((3, 3)), "_xdmf_topology": np.ones(3)})
    assert count_snapshots(tmp_path / "particles.h5") == 1


def test_empty_snapshot_and_bool_field(tmp_path):
    writer = SnapshotWriter(tmp_path)
    writer.write(0.0, 0, {"position": np.zeros((0, 3)), "radius": np.zeros(0)})
    assert not (tmp_path / "particles.xdmf").exists()  # nothing ParaView could show
    flags = np.array([True, False, True])
    writer.write(1.0, 1, {"position": np.ones((3, 3)), "stuck": flags})
    t, _, read = read_snapshot(tmp_path / "particles.h5", 0)
    assert t == 0.0 and read["position"].shape == (0, 3)
    assert read_snapshot(tmp_path / "particles.h5")[2]["stuck"].dtype == bool
    assert np.array_equal(read_snapshot(tmp_path / "particles.h5")[2]["stuck"], flags)
    grids = ET.parse(tmp_path / "particles.xdmf").getroot().findall("Domain/Grid/Grid")
    assert len(grids) == 1 and grids[0].find("Topology").get("NumberOfElements") == "3"


def test_timeseries_append_truncate_read(tmp_path):
    path = tmp_path / "timeseries.csv"
    columns = ["time", "step", "kinetic_energy", "contact_count"]
    with TimeSeriesWriter(path, columns) as ts:
        for k in range(5):
            ts.append({"time": 0.1 * k, "step": 1000 * k + 123456789,
                       "kinetic_energy": 1.0 / 3.0 * 10.0 ** -k, "contact_count": np.int64(k)})
        ts.append({"time": 0.5, "step": 0})  # missing columns -> nan
        with pytest.raises(KeyError):
            ts.append({"time": 0.6, "bogus": 1.0})
    text = path.read_text()
    assert text.splitlines()[0] == ",".join(columns)
    assert text.splitlines()[2] == "0.1,123457789,0.03333333333,1"
    data = read_timeseries(path)
    assert list(data) == columns
    np.testing.assert_array_equal(data["time"][:5], [0.0, 0.1, 0.2, 0.3, 0.4])
    np.testing.assert_array_equal(data["step"][:5], 1000 * np.arange(5) + 123456789)
    np.testing.assert_allclose(data["kinetic_energy"][:5], 10.0 ** -np.arange(5) / 3.0, rtol=1e-9)
    assert np.isnan(data["kinetic_energy"][5]) and np.isnan(data["contact_count"][5])

    reopened = TimeSeriesWriter(path, columns)  # restart: no second header
    assert reopened.truncate_after("time", 0.25) == 3
    reopened.append({"time": 0.3, "step": 7, "kinetic_energy": 2.5, "contact_count": 4})
    reopened.close()
    data = read_timeseries(path)
    np.testing.assert_array_equal(data["time"], [0.0, 0.1, 0.2, 0.3])
    np.testing.assert_array_equal(data["kinetic_energy"][-1:], [2.5])
    assert path.read_text().count("time,") == 1
    assert sorted(os.listdir(tmp_path)) == ["timeseries.csv"]
    with pytest.raises(ValueError):
        TimeSeriesWriter(path, ["time", "other"])


def test_timeseries_of_an_older_version_gains_the_new_columns(tmp_path):
    # a restart of a run written before a diagnostic column existed: the file is rewritten
    # with the full header, the old rows nan in the new column, the partial line dropped
    path = tmp_path / "ts.csv"
    path.write_text("time,value\n0,1\n1,2\n2,")
    ts = TimeSeriesWriter(path, ["time", "cycles", "value"])
    ts.append({"time": 2, "cycles": 3, "value": 3})
    ts.close()
    assert path.read_text() == "time,cycles,value\n0,nan,1\n1,nan,2\n2,3,3\n"
    with pytest.raises(ValueError):  # a column the writer does not know is still an error
        TimeSeriesWriter(path, ["time", "value"])


def test_timeseries_drops_partial_last_line(tmp_path):
    path = tmp_path / "ts.csv"
    path.write_text("time,value\n0,1\n1,2\n2,")  # interrupted mid-line
    assert len(read_timeseries(path)["time"]) == 2
    ts = TimeSeriesWriter(path, ["time", "value"])
    ts.append({"time": 2, "value": 3})
    ts.close()
    assert path.read_text() == "time,value\n0,1\n1,2\n2,3\n"


def test_timeseries_read_from_a_gzip_copy(tmp_path):
    # the reduced series in validation/ are the same CSV compressed (csv.writer's \r\n ends)
    path = tmp_path / "ts.csv"
    with TimeSeriesWriter(path, ["time", "value"]) as ts:
        for k in range(4):
            ts.append({"time": 0.02 * k, "value": 1.0 / 3.0 * k})
        ts.append({"time": 0.08})
    packed = tmp_path / "series.csv.gz"
    with gzip.open(packed, "wt", newline="") as handle:
        handle.write(path.read_text().replace("\n", "\r\n"))
    plain, unpacked = read_timeseries(path), read_timeseries(packed)
    assert list(unpacked) == ["time", "value"]
    for name in plain:
        assert unpacked[name].tobytes() == plain[name].tobytes()
    assert np.isnan(unpacked["value"][-1])


def test_atomic_write_replaces_and_leaves_no_temp_files(tmp_path, monkeypatch):
    target = tmp_path / "file.txt"
    atomic_write_text(target, "first\n")
    atomic_write_bytes(target, b"second\n")
    assert target.read_bytes() == b"second\n"
    assert os.listdir(tmp_path) == ["file.txt"]
    assert target.stat().st_mode & 0o777 == 0o644

    def failing_replace(src, dst):
        raise OSError("disk full")

    monkeypatch.setattr(rundir.os, "replace", failing_replace)
    with pytest.raises(OSError, match="disk full"):
        atomic_write_text(target, "third\n")
    assert target.read_text() == "second\n"
    assert os.listdir(tmp_path) == ["file.txt"]


REQUIRED_VERSION_KEYS = {"grainflow", "python", "numpy", "numba", "h5py", "matplotlib",
                         "platform", "hostname", "cpu_count", "date_utc", "git_revision"}


def test_collect_versions_has_keys_and_values():
    versions = collect_versions()
    assert REQUIRED_VERSION_KEYS <= set(versions)
    assert versions["grainflow"] == grainflow.__version__
    assert versions["python"] == platform.python_version()
    assert versions["numpy"] == np.__version__
    assert versions["h5py"] == h5py.__version__
    assert versions["cpu_count"] == os.cpu_count()
    date = dt.datetime.fromisoformat(versions["date_utc"])
    assert date.utcoffset() == dt.timedelta(0)
    assert re.fullmatch(r"unknown|[0-9a-f]{40}(-dirty)?", versions["git_revision"])
    json.dumps(versions)  # must be serialisable


def test_git_revision_outside_checkout_is_unknown(tmp_path):
    assert git_revision(tmp_path) == ("unknown", None)


def test_prepare_run_directory(tmp_path):
    config = '[simulation]\ndt = 1e-05\nname = "drop"\n'
    run_dir = prepare_run_directory(tmp_path / "runs" / "a", config)
    assert run_dir.is_dir() and run_dir.is_absolute()
    assert (run_dir / "config.toml").read_text() == config
    versions = json.loads((run_dir / "versions.json").read_text())
    assert REQUIRED_VERSION_KEYS <= set(versions)
    assert sorted(os.listdir(run_dir)) == ["config.toml", "versions.json"]
    assert prepare_run_directory(run_dir, "x = 1\n") == run_dir
    assert (run_dir / "config.toml").read_text() == "x = 1\n"
    with pytest.raises(FileExistsError):
        prepare_run_directory(run_dir, config, overwrite_ok=False)


def write_csv(path, columns, n=40):
    t = np.linspace(0.0, 1.0, n)
    values = {"time": t, "step": np.arange(n), "kinetic_energy": np.exp(-3 * t) + 1e-9,
              "max_overlap_fraction": 0.01 * t, "contact_count": np.arange(n) % 7,
              "mean_coordination_number": 4 + t, "wall_force": np.sin(t), "potential_energy": t}
    with TimeSeriesWriter(path, columns) as ts:
        for i in range(n):
            ts.append({c: values[c][i] for c in columns})


@pytest.mark.parametrize("columns", [
    ["time", "step", "kinetic_energy", "max_overlap_fraction", "contact_count",
     "mean_coordination_number", "wall_force"],
    ["time", "kinetic_energy", "wall_force", "potential_energy"],
    ["step", "contact_count"],
])
def test_summary_plot_writes_png(tmp_path, columns):
    import matplotlib.image

    csv = tmp_path / "timeseries.csv"
    write_csv(csv, columns)
    png = summary_plot(csv, tmp_path / "plots" / "summary.png", title="test run")
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert matplotlib.image.imread(png).shape[:2] == (900, 1200)


def test_summary_plot_of_header_only_csv(tmp_path):
    csv = tmp_path / "timeseries.csv"
    TimeSeriesWriter(csv, ["time", "kinetic_energy"]).close()
    png = summary_plot(csv, tmp_path / "summary.png")
    assert png.stat().st_size > 0


def test_plot_xy(tmp_path):
    x = np.linspace(0, 1, 20)
    png = plot_xy(tmp_path / "xy.png", x, {"sim": x**2}, xlabel="t [s]", ylabel="z [m]",
                  reference={"analytic": (x, x**2)})
    assert png.read_bytes()[:4] == b"\x89PNG"
    with pytest.raises(ValueError):
        plot_xy(tmp_path / "bad.png", x, x[:-1])
