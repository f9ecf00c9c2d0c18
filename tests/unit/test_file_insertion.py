"""Initial particles from a file (issue 26, item 6): ``[[particles.insert]] method = "file"``
with a CSV or HDF5 table of positions (optional diameter, velocity, angular velocity,
material), checked like generated insertions, a bad row named by its line; a grainflow
snapshot of another run is such a file."""

import h5py
import numpy as np
import pytest

from grainflow.cases import load_case
from grainflow.cases.builder import build_model
from grainflow.cli import main
from grainflow.config import ConfigError
from grainflow.cases import build_simulation

D = 3.256e-3


def _file_case(path, *extra):
    return load_case("settle-box", ["particles.insert.0.method=file", "particles.insert.0.count=0",
                                    f"particles.insert.0.file='{path}'", "output.plot=false",
                                    *extra])


def _grid(n=4, spacing=1.5 * D):
    k = np.arange(n)
    return np.array([(0.01 + spacing * i, 0.01 + spacing * j, 0.01 + spacing * m)
                     for i in k for j in k for m in k])


def test_csv_with_every_column(tmp_path):
    pos = _grid()
    n = len(pos)
    rng = np.random.default_rng(3)
    dia = rng.uniform(3.0e-3, 3.3e-3, n)
    vel = rng.normal(size=(n, 3)) * 0.1
    lines = ["# a bed from elsewhere", "x,y,z,diameter,vx,vy,vz,wx,wy,wz,material"]
    lines += [",".join(f"{v:.17g}" for v in (*pos[k], dia[k], *vel[k], 0, 0, k)) + ",bead"
              for k in range(n)]
    (tmp_path / "bed.csv").write_text("\n".join(lines) + "\n")
    model, info = build_model(_file_case(tmp_path / "bed.csv"))
    p = model.particles
    order = np.argsort(p.ident)
    assert p.count == n and not info["warnings"]
    assert np.array_equal(p.position[order], pos)
    assert np.array_equal(p.radius[order], 0.5 * dia)
    assert np.array_equal(p.velocity[order], vel)
    assert np.array_equal(p.angular_velocity[order][:, 2], np.arange(n, dtype=float))


def test_csv_positions_only_take_the_tables_values_and_count_limits(tmp_path):
    pos = _grid(3)
    (tmp_path / "bed.csv").write_text("x, y, z\n" + "".join(
        f"{x:.17g}, {y:.17g}, {z:.17g}\n" for x, y, z in pos))
    model, info = build_model(_file_case(tmp_path / "bed.csv",
                                         "particles.insert.0.velocity=[0.0, -0.5, 0.0]"))
    assert model.particles.count == 27
    assert np.all(model.particles.radius == 0.5 * D)
    assert np.all(model.particles.velocity[:, 1] == -0.5)
    model, info = build_model(_file_case(tmp_path / "bed.csv", "particles.insert.0.count=10"))
    assert model.particles.count == 10 and "first 10 of the 27 rows" in info["warnings"][0]
    with pytest.raises(ConfigError, match=r"count = 30: .* holds only 27 particle rows"):
        build_model(_file_case(tmp_path / "bed.csv", "particles.insert.0.count=30"))


@pytest.mark.parametrize("text, words", [
    ("x,y,z\n0.01,0.01,0.01\n0.02,abc,0.02\n", ["line 3", "'abc' in column position[1]"]),
    ("x,y,z\n0.01,0.01,0.01\n# note\n0.02,0.02\n", ["line 4", "2 values, the header has 3"]),
    ("x,y,z,diamter\n0.01,0.01,0.01,0.003\n", ["line 1", "unknown column 'diamter'",
                                                "did you mean 'diameter'"]),
    ("x,y\n0.01,0.01\n", ["line 1", "no column 'z'"]),
    ("x,y,z,diameter\n0.01,0.01,0.01,-0.003\n", ["line 2", "diameter = -0.003 m"]),
    ("x,y,z,material\n0.01,0.01,0.01,steel\n", ["line 2", "material 'steel'",
                                                 "allowed bead"]),
    ("x,y,z\n0.01,0.01,nan\n", ["line 2", "not finite"]),
    ("", ["empty"]),
    ("x,y,z\n", ["a header but no particle rows"]),
])
def test_bad_csv_rows_are_named_by_line(tmp_path, text, words):
    (tmp_path / "bed.csv").write_text(text)
    with pytest.raises(ConfigError) as error:
        build_model(_file_case(tmp_path / "bed.csv"))
    message = str(error.value)
    assert message.startswith("particles.insert[0].file = ")
    for word in words:
        assert word in message, (word, message)


def test_file_particles_get_the_generated_insertions_checks(tmp_path):
    (tmp_path / "out.csv").write_text("x,y,z\n0.01,0.01,0.01\n0.049,0.05,0.02\n")
    with pytest.raises(ConfigError, match=r"particles.insert\[0\]: particle 1 .* outside the "
                                          r"domain"):
        build_model(_file_case(tmp_path / "out.csv"))
    (tmp_path / "overlap.csv").write_text("x,y,z\n0.01,0.01,0.01\n0.0115,0.01,0.01\n")
    with pytest.raises(ConfigError, match=r"particles.insert\[0\]: particle .* overlaps .*"
                                          r"initial_overlap_limit"):
        build_model(_file_case(tmp_path / "overlap.csv"))
    with pytest.raises(ConfigError, match="no such file"):
        build_model(_file_case(tmp_path / "nothere.csv"))
    with pytest.raises(ConfigError, match="needs the path"):
        load_case("settle-box", ["particles.insert.0.method=file"])


def test_a_snapshot_of_another_run_is_a_particle_file(tmp_path):
    source = load_case("settle-box", ["particles.insert.0.count=60", "output.plot=false",
                                      "time.end_time=0.002", "output.snapshot_interval=0"])
    build_simulation(source, tmp_path / "first", progress=False).run()
    h5 = tmp_path / "first" / "particles.h5"
    model, _ = build_model(_file_case(h5))
    with h5py.File(h5, "r") as f:
        last = f["snapshots"][sorted(f["snapshots"])[-1]]
        position, velocity = np.array(last["position"]), np.array(last["velocity"])
    order = np.argsort(model.particles.ident)
    assert model.particles.count == 60
    assert np.array_equal(model.particles.position[order], position)
    assert np.array_equal(model.particles.velocity[order], velocity)
    # a plain HDF5 table of positions and diameters
    with h5py.File(tmp_path / "table.h5", "w") as f:
        f["position"] = _grid(2)
        f["diameter"] = np.full(8, 3e-3)
    model, _ = build_model(_file_case(tmp_path / "table.h5"))
    assert model.particles.count == 8 and np.all(model.particles.radius == 1.5e-3)


def test_bad_row_through_the_cli_is_one_line(tmp_path, capsys):
    (tmp_path / "bed.csv").write_text("x,y,z\n0.01,0.01,0.01\n0.02,0.02,0.0x\n")
    rc = main(["run", "settle-box", "--quiet", "--output", str(tmp_path / "run"),
               "--set", "particles.insert.0.method=file", "--set",
               f"particles.insert.0.file='{tmp_path / 'bed.csv'}'"])
    err = capsys.readouterr().err
    assert rc == 2 and err.count("\n") == 1 and "line 3" in err
    assert not (tmp_path / "run").exists()


def test_case_file_finds_its_particle_file_beside_it(tmp_path, capsys, monkeypatch):
    (tmp_path / "case").mkdir()
    (tmp_path / "case" / "bed.csv").write_text("x,y,z\n0.01,0.01,0.01\n0.02,0.02,0.02\n")
    assert main(["show-config", "settle-box", "--set", "particles.insert.0.method=file",
                 "--set", "particles.insert.0.file='bed.csv'", "--set",
                 "particles.insert.0.count=0"]) == 0
    (tmp_path / "case" / "case.toml").write_text(capsys.readouterr().out)
    monkeypatch.chdir(tmp_path)
    assert main(["run", "case/case.toml", "--quiet", "--stop-time", "0.0002",
                 "--set", "output.plot=false"]) == 0
    saved = (tmp_path / "runs" / "settle-box" / "config.toml").read_text()
    assert f'file = "{tmp_path / "case" / "bed.csv"}"' in saved
    capsys.readouterr()
