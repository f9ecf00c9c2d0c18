"""Bad inputs and faults through the command line: one line on stderr naming the problem and
what to do, exit 2 (input) or 1 (environment), no traceback, nothing half-written
(issue 26, items 1 and 2)."""

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from grainflow.cases import load_case
from grainflow.cli import main
from grainflow.io.timeseries import read_timeseries
from grainflow.cases import build_simulation

#: a settle-box of 50 beads: built in a fraction of a second, 200 smoke steps in about one
#: (before a case's own --set values, which win)
TINY = ["--quiet", "--set", "particles.insert.0.count=50", "--set", "output.plot=false"]


@pytest.fixture(scope="module")
def checkpoint_dir(tmp_path_factory):
    """A run folder of the tiny settle-box with a checkpoint at t = 0 (no stepping)."""
    path = tmp_path_factory.mktemp("ckpt") / "run"
    config = load_case("settle-box", ["particles.insert.0.count=50", "output.plot=false"])
    build_simulation(config, path, progress=False).write_checkpoint()
    return path


def _copy_run(src, dst):
    dst.mkdir()
    for item in src.iterdir():
        (dst / item.name).write_bytes(item.read_bytes())
    return dst


def _truncated(path):
    data = (path / "checkpoint.npz").read_bytes()
    (path / "checkpoint.npz").write_bytes(data[: len(data) // 2])


def _empty(path):
    (path / "checkpoint.npz").write_bytes(b"")


def _garbage(path):
    (path / "checkpoint.npz").write_bytes(np.random.default_rng(1).bytes(5000))


def _no_particles(path):
    np.savez(path / "checkpoint.npz", config_toml=np.frombuffer(b"x = 1", np.uint8))


# (label, argv after "run" with {tmp} and {ckpt} placeholders, set-up, exit code, words in
# the message, a folder that must not have been created)
CASES = [
    ("output is a file", ["settle-box", "--smoke", "--output", "{tmp}/afile"], None, 2,
     ["afile", "is a file", "--output"], None),
    ("output under a file", ["settle-box", "--smoke", "--output", "{tmp}/afile/run"], None, 1,
     ["afile", "cannot write"], None),
    ("case is a folder", ["{tmp}", "--smoke"], None, 2, ["is a folder", "case"], None),
    ("non-UTF-8 case file", ["{tmp}/bad.toml", "--smoke"], None, 2,
     ["bad.toml", "UTF-8", "line 2"], None),
    ("missing case file", ["{tmp}/nothere.toml"], None, 2, ["nothere.toml", "does not exist"],
     None),
    ("unknown case", ["settle-bx"], None, 2, ["did you mean 'settle-box'"], None),
    ("zero particles", ["settle-box", "--set", "particles.insert.0.count=0", "--output",
                        "{tmp}/z"], None, 2, ["particles.insert[0].count = 0", "count >= 1"],
     "z"),
    ("list without index", ["settle-box", "--set", "materials.density=2600", "--output",
                            "{tmp}/l"], None, 2,
     ["materials is a list", "materials.0.density=2600"], "l"),
    ("index beyond the list", ["settle-box", "--set", "particles.insert.3.count=10",
                               "--output", "{tmp}/i3"], None, 2,
     ["particles.insert has 1 item", "index 3", "allowed 0..1"], "i3"),
    ("value addressed as a table", ["settle-box", "--set", "time.dt.x=1", "--output",
                                    "{tmp}/v"], None, 2, ["time.dt is a value"], "v"),
    ("bad value", ["settle-box", "--set", "contact.friction_coefficient=-1", "--output",
                   "{tmp}/f"], None, 2, ["contact.friction_coefficient = -1.0", ">= 0"], "f"),
    ("diameter beyond the region", ["settle-box", "--set", "particles.insert.0.count=5",
                                    "--set", "particles.insert.0.diameter=0.2", "--output",
                                    "{tmp}/bd"], None, 2,
     ["particles.insert[0].diameter = 0.2 m", "allowed < 0.05 m"], "bd"),
    ("negative stop time", ["settle-box", "--stop-time", "-1", "--output", "{tmp}/sn"], None,
     2, ["--stop-time -1", "> 0"], "sn"),
    ("not-a-number stop time", ["settle-box", "--stop-time", "nan", "--output", "{tmp}/sn"],
     None, 2, ["--stop-time nan"], "sn"),
    ("unparsable stop time", ["settle-box", "--stop-time", "abc"], None, 2,
     ["--stop-time", "invalid float", "--help"], None),
    ("unknown option", ["settle-box", "--frobnicate"], None, 2,
     ["unrecognized arguments", "--frobnicate"], None),
    ("restart without checkpoint", ["settle-box", "--restart", "--output", "{tmp}/none"],
     None, 2, ["no checkpoint", "without --restart"], "none"),
    ("restart and overwrite", ["settle-box", "--restart", "--overwrite", "--output",
                               "{tmp}/ro"], None, 2, ["--restart and --overwrite"], "ro"),
    ("truncated checkpoint", ["settle-box", "--restart", "--output", "{ckpt}"], _truncated, 2,
     ["checkpoint.npz cannot be read", "truncated"], None),
    ("empty checkpoint", ["settle-box", "--restart", "--output", "{ckpt}"], _empty, 2,
     ["checkpoint.npz cannot be read"], None),
    ("corrupt checkpoint", ["settle-box", "--restart", "--output", "{ckpt}"], _garbage, 2,
     ["checkpoint.npz cannot be read"], None),
    ("checkpoint without particles", ["settle-box", "--restart", "--output", "{ckpt}"],
     _no_particles, 2, ["no particle arrays"], None),
    ("restart as another case", ["fcc-bed", "--restart", "--output", "{ckpt}"], None, 2,
     ["does not fit", "case: settle-box -> fcc-bed", "domain.periodic"], None),
    ("restart with another count", ["settle-box", "--set", "particles.insert.0.count=80",
                                    "--restart", "--output", "{ckpt}"], None, 2,
     ["particle count: 50 -> 80"], None),
    ("restart with other materials", ["settle-box", "--set", "materials.0.density=2600",
                                      "--restart", "--output", "{ckpt}"], None, 2,
     ["materials[0].density: 1131.0 -> 2600.0"], None),
    ("run into an earlier run", ["settle-box", "--smoke", "--output", "{ckpt}"], None, 2,
     ["already holds a run", "--restart", "--overwrite"], None),
]


@pytest.mark.parametrize("label, argv, setup, code, words, absent", CASES,
                         ids=[c[0] for c in CASES])
def test_bad_input_gives_one_line_and_exit_code(label, argv, setup, code, words, absent,
                                                tmp_path, checkpoint_dir, capsys):
    (tmp_path / "afile").write_text("not a folder\n")
    (tmp_path / "bad.toml").write_bytes(b'name = "x"\ndescription = "caf\xe9"\n')
    ckpt = _copy_run(checkpoint_dir, tmp_path / "ckpt")
    if setup is not None:
        setup(ckpt)
    before = {p.name: p.read_bytes() for p in ckpt.iterdir()}
    args = [a.format(tmp=tmp_path, ckpt=ckpt) for a in argv]
    rc = main(["run", *TINY, *args])
    captured = capsys.readouterr()
    lines = [line for line in captured.err.splitlines() if line.strip()]
    assert rc == code, captured.err
    assert len(lines) == 1, captured.err
    assert "Traceback" not in captured.err
    for word in words:
        assert word in lines[0], (word, lines[0])
    if absent is not None:
        assert not (tmp_path / absent).exists()
    # nothing half-written: a refused run leaves the run folder as it was
    assert {p.name: p.read_bytes() for p in ckpt.iterdir()} == before


def test_unexpected_error_is_one_line_and_debug_shows_the_traceback(tmp_path, capsys,
                                                                    monkeypatch):
    import grainflow.cases as cases

    def broken(*args, **kwargs):
        raise RuntimeError("something unforeseen\nsecond line")

    monkeypatch.setattr(cases, "build_model", broken)
    argv = ["run", "settle-box", "--output", str(tmp_path / "r"), *TINY]
    assert main(argv) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err
    assert "internal error: RuntimeError: something unforeseen | second line" in err
    assert "--debug" in err
    assert main(["--debug", *argv]) == 1
    assert "Traceback" in capsys.readouterr().err


def test_file_system_error_is_exit_1(tmp_path, capsys, monkeypatch):
    import grainflow.simulation.simulation as simulation

    def refuse(path, *args, **kwargs):
        raise PermissionError(13, "Permission denied", str(path))

    monkeypatch.setattr(simulation, "prepare_run_directory", refuse)
    assert main(["run", "settle-box", "--output", str(tmp_path / "r"), *TINY]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Permission denied" in err and "Traceback" not in err


@pytest.mark.parametrize("argv, code, words", [
    (["run", "{tmp}", "--quiet"], 2, "is a folder"),
    (["run", "settle-box", "--set", "materials.density=2600", "--quiet"], 2,
     "materials.0.density"),
    (["run", "settle-box", "--stop-time", "-1"], 2, "--stop-time -1"),
])
def test_subprocess_errors_are_one_line(argv, code, words, tmp_path):
    env = dict(os.environ, NUMBA_NUM_THREADS="1")
    args = [a.format(tmp=tmp_path) for a in argv]
    done = subprocess.run([sys.executable, "-m", "grainflow.cli", *args], capture_output=True,
                          text=True, cwd=tmp_path, env=env, timeout=120)
    assert done.returncode == code, done.stderr
    lines = [line for line in done.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and words in lines[0] and "Traceback" not in done.stderr
    assert not (Path(tmp_path) / "runs").exists()


# ---------------------------------------------------------------------- run folders (item 2)
def _steps(run):
    return read_timeseries(run / "timeseries.csv")["step"]


def test_overwrite_replaces_an_earlier_run(tmp_path, capsys):
    run = tmp_path / "run"
    argv = ["run", "settle-box", "--smoke", "--output", str(run), *TINY]
    assert main(argv) == 0
    first = _steps(run)
    (run / "notes.txt").write_text("mine\n")
    assert main(argv) == 2  # refused: the earlier run stays as it was
    assert np.array_equal(_steps(run), first)
    assert main([*argv, "--overwrite"]) == 0
    again = _steps(run)
    assert np.array_equal(again, first)  # one run's rows, not two mixed
    assert (run / "notes.txt").read_text() == "mine\n"  # only run files are replaced
    capsys.readouterr()


def test_rerun_of_a_run_folders_config_toml(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    run = tmp_path / "runs" / "settle-box"
    assert main(["run", "settle-box", "--smoke", *TINY]) == 0
    assert (run / "config.toml").exists()
    capsys.readouterr()
    # the README's "rerun it with grainflow run config.toml": into a new folder beside it
    assert main(["run", str(run / "config.toml"), "--smoke", "--quiet"]) == 0
    out = capsys.readouterr().out
    rerun = tmp_path / "runs" / "settle-box-rerun"
    assert str(rerun) in out or "settle-box-rerun" in out
    assert np.array_equal(_steps(rerun), _steps(run))
    assert main(["run", str(run / "config.toml"), "--smoke", "--quiet"]) == 0
    assert (tmp_path / "runs" / "settle-box-rerun2" / "checkpoint.npz").exists()
    # with --restart it continues the folder itself
    assert main(["run", str(run / "config.toml"), "--restart", "--stop-time", "0.006",
                 "--quiet"]) == 0
    assert _steps(run)[-1] == 300
    capsys.readouterr()


@pytest.mark.parametrize("argv, words", [
    (["validate", "nonexist"], "unknown validation"),
    (["list", "nofam"], "unknown family 'nofam'"),
    (["show-config", "{tmp}"], "is a folder"),
    (["bench", "sscp1", "--case", "nonexist"], "unknown case"),
])
def test_other_commands_give_one_line_exit_2(argv, words, tmp_path, capsys):
    assert main([a.format(tmp=tmp_path) for a in argv]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("grainflow: ") and words in err


def test_particles_in_fluid_run_folder_refused_then_overwritten(tmp_path, capsys):
    argv = ["run", "settling-sphere", "--smoke", "--quiet", "--set", "output.plot=false",
            "--output", str(tmp_path / "run")]
    assert main(argv) == 0
    rows = (tmp_path / "run" / "timeseries.csv").read_text()
    capsys.readouterr()
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--overwrite" in err and "--restart" in err
    assert main([*argv, "--overwrite"]) == 0
    assert (tmp_path / "run" / "timeseries.csv").read_text() == rows
