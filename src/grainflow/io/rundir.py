"""Run-directory preparation and crash-safe file writing.

A run directory holds everything a simulation produces. It is prepared once,
before the first time step, with two provenance files:

``config.toml``
    The fully resolved configuration (defaults filled in) exactly as the run
    used it, so that the run can be repeated from this file alone.
``versions.json``
    Versions of grainflow and its dependencies, the platform, the host, the
    date (UTC) and the git revision of the grainflow source tree.

All writes go through :func:`atomic_write_bytes`, which writes a temporary
file in the destination directory, flushes it to disk and renames it over the
destination. A reader (or a crash) therefore only ever sees the old or the new
complete file, never a partial one.
"""

from __future__ import annotations

import datetime as _dt
import importlib.metadata
import json
import os
import pathlib
import platform
import socket
import subprocess
import sys
import tempfile

import grainflow

__all__ = [
    "RUN_FILES",
    "atomic_write_bytes",
    "clear_run",
    "existing_run_files",
    "atomic_write_text",
    "collect_versions",
    "git_revision",
    "prepare_run_directory",
]

#: Distributions whose versions are recorded in ``versions.json``.
_DEPENDENCIES = ("numpy", "numba", "h5py", "matplotlib")

#: The files a run writes into its directory (what ``--overwrite`` removes first).
RUN_FILES = ("config.toml", "versions.json", "timeseries.csv", "particles.h5", "particles.xdmf",
             "fluid.h5", "fluid.xdmf", "checkpoint.npz", "checkpoint_unstable.npz",
             "summary.json", "summary.png", "void_fraction.png")

#: Seconds allowed for each git command before the revision counts as unknown.
_GIT_TIMEOUT_S = 5.0


def _fsync_directory(directory: pathlib.Path) -> None:
    """Flush a directory entry to disk (best effort; a no-op where unsupported)."""
    try:
        fd = os.open(directory, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def atomic_write_bytes(path: str | os.PathLike, data: bytes) -> pathlib.Path:
    """Write ``data`` to ``path`` atomically.

    The bytes are written to a temporary file in the same directory, flushed
    and fsynced, then moved over ``path`` with :func:`os.replace`, which is
    atomic on POSIX and Windows when source and destination share a file
    system. On any error the temporary file is removed and ``path`` is left
    untouched.

    Parameters
    ----------
    path : str or os.PathLike
        Destination file. Its parent directory must exist.
    data : bytes
        Complete new content of the file.

    Returns
    -------
    pathlib.Path
        The destination path.
    """
    path = pathlib.Path(path)
    directory = path.parent if str(path.parent) else pathlib.Path(".")
    # Keep the permissions of an existing file; new files get rw-r--r--
    # (mkstemp alone would create them readable by the owner only).
    try:
        mode = path.stat().st_mode & 0o777
    except FileNotFoundError:
        mode = 0o644
    fd, tmp_name = tempfile.mkstemp(dir=directory, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as handle:
            handle.write(data)
            handle.flush()
            os.fsync(handle.fileno())
        os.chmod(tmp_name, mode)
        os.replace(tmp_name, path)
    except BaseException:
        try:
            os.unlink(tmp_name)
        except FileNotFoundError:
            pass
        raise
    _fsync_directory(directory)
    return path


def atomic_write_text(path: str | os.PathLike, text: str, encoding: str = "utf-8") -> pathlib.Path:
    """Write ``text`` to ``path`` atomically (see :func:`atomic_write_bytes`).

    Parameters
    ----------
    path : str or os.PathLike
        Destination file. Its parent directory must exist.
    text : str
        Complete new content of the file. Newlines are written as given
        (no platform translation).
    encoding : str, optional
        Text encoding, UTF-8 by default.

    Returns
    -------
    pathlib.Path
        The destination path.
    """
    return atomic_write_bytes(path, text.encode(encoding))


def _run_git(args: list[str], cwd: pathlib.Path) -> str | None:
    """Run a read-only git command; return its stripped stdout or ``None``."""
    env = dict(os.environ)
    # Never take .git/index.lock: another process may be committing.
    env["GIT_OPTIONAL_LOCKS"] = "0"
    try:
        result = subprocess.run(
            ["git", "--no-optional-locks", *args],
            cwd=cwd,
            env=env,
            stdin=subprocess.DEVNULL,
            capture_output=True,
            text=True,
            timeout=_GIT_TIMEOUT_S,
            check=False,
        )
    except (OSError, subprocess.SubprocessError):
        return None
    if result.returncode != 0:
        return None
    return result.stdout.strip()


def git_revision(directory: str | os.PathLike | None = None) -> tuple[str, bool | None]:
    """Git revision of the checkout containing ``directory``.

    Parameters
    ----------
    directory : str or os.PathLike, optional
        Directory inside the checkout. Defaults to the directory of the
        installed ``grainflow`` package.

    Returns
    -------
    revision : str
        The commit hash of ``HEAD``, or ``"unknown"`` when ``directory`` is
        not in a git checkout, git is not installed, or git took longer than
        5 s.
    dirty : bool or None
        Whether ``git status --porcelain`` reports modified or untracked
        files; ``None`` when the revision is unknown or the status could not
        be obtained.
    """
    if directory is None:
        directory = pathlib.Path(grainflow.__file__).resolve().parent
    directory = pathlib.Path(directory)
    revision = _run_git(["rev-parse", "HEAD"], directory)
    if not revision:
        return "unknown", None
    status = _run_git(["status", "--porcelain"], directory)
    return revision, (None if status is None else bool(status))


def _distribution_version(name: str) -> str:
    """Installed version of distribution ``name`` or ``"not installed"``."""
    try:
        return importlib.metadata.version(name)
    except importlib.metadata.PackageNotFoundError:
        pass
    module = sys.modules.get(name)
    version = getattr(module, "__version__", None)
    return str(version) if version is not None else "not installed"


def collect_versions() -> dict:
    """Versions and environment facts recorded with every run.

    Returns
    -------
    dict
        Keys: ``grainflow`` (``grainflow.__version__``), ``python``,
        ``numpy``, ``numba``, ``h5py``, ``matplotlib`` (version strings, or
        ``"not installed"``), ``platform`` (:func:`platform.platform`),
        ``hostname``, ``cpu_count``, ``date_utc`` (ISO 8601 with offset),
        ``git_revision`` (commit hash with a ``-dirty`` suffix when the tree
        has uncommitted changes, or ``"unknown"``) and ``git_dirty``
        (bool, or ``None`` when unknown).
    """
    revision, dirty = git_revision()
    versions = {
        "grainflow": str(grainflow.__version__),
        "python": platform.python_version(),
    }
    for name in _DEPENDENCIES:
        versions[name] = _distribution_version(name)
    versions.update(
        platform=platform.platform(),
        hostname=socket.gethostname(),
        cpu_count=os.cpu_count(),
        date_utc=_dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
        git_revision=revision + ("-dirty" if dirty else ""),
        git_dirty=dirty,
    )
    return versions


def prepare_run_directory(
    output_dir: str | os.PathLike,
    resolved_config_toml: str,
    overwrite_ok: bool = True,
) -> pathlib.Path:
    """Create a run directory and write its provenance files.

    Parameters
    ----------
    output_dir : str or os.PathLike
        Directory to create (parents included) or reuse.
    resolved_config_toml : str
        The resolved configuration as TOML text; written verbatim to
        ``config.toml``.
    overwrite_ok : bool, optional
        If ``False``, refuse to reuse a directory that already holds a
        ``config.toml`` (i.e. an earlier run). Default ``True``: existing
        ``config.toml`` and ``versions.json`` are replaced and other files
        are left alone (restarts reuse their directory).

    Returns
    -------
    pathlib.Path
        The absolute path of the run directory.

    Raises
    ------
    FileExistsError
        If ``overwrite_ok`` is ``False`` and the directory already holds a
        run, or if ``output_dir`` exists and is not a directory.
    """
    run_dir = pathlib.Path(output_dir).expanduser().resolve()
    if run_dir.exists() and not run_dir.is_dir():
        raise FileExistsError(f"{run_dir} exists and is not a directory")
    if not overwrite_ok and (run_dir / "config.toml").exists():
        raise FileExistsError(
            f"{run_dir} already contains a run (config.toml); "
            "choose another output directory or allow overwriting"
        )
    run_dir.mkdir(parents=True, exist_ok=True)
    atomic_write_text(run_dir / "config.toml", resolved_config_toml)
    versions_text = json.dumps(collect_versions(), indent=2, sort_keys=True) + "\n"
    atomic_write_text(run_dir / "versions.json", versions_text)
    return run_dir


def existing_run_files(output_dir: str | os.PathLike) -> list[str]:
    """The names of :data:`RUN_FILES` present in ``output_dir`` (empty: no run there)."""
    run_dir = pathlib.Path(output_dir)
    if not run_dir.is_dir():
        return []
    return [name for name in RUN_FILES if (run_dir / name).exists()]


def clear_run(output_dir: str | os.PathLike) -> list[str]:
    """Remove the files of an earlier run (:data:`RUN_FILES`, and temporary files a killed
    write left) from ``output_dir``; other files stay. Returns the names removed."""
    run_dir = pathlib.Path(output_dir)
    removed = existing_run_files(run_dir)
    for name in removed:
        (run_dir / name).unlink()
    for leftover in list(run_dir.glob(".*.tmp")) + list(run_dir.glob("checkpoint*.npz*.tmp")):
        leftover.unlink()
    return removed
