"""Reference data shipped with grainflow: the tables and digitised experiments that the cases,
validations and tests read.

* ``tables/``: the dissertation's tables (set-ups and reported results): ``settling_spheres``,
  ``oscillating_sphere``, ``bouncing_spheres``, ``sediment_cases``, ``sediment_quadrant``,
  ``sediment_grid_study``, ``sediment_sensitivity_base``, ``sscp1_bed``;
* ``experiments/``: digitised measurements and DNS profiles: ten Cate et al. (2002) E1-E4
  velocity and gap histories, the MFiX DEM04 / DEM05 verification data (sliding sphere,
  Kharaz et al. 2001 oblique impact) and Moser, Kim & Mansour (1999) channel flow at
  Re_tau = 180 (``mkm1999_channel_re180.csv``).

Each CSV is an unchanged copy of the project's reference table of the same name and starts
with its provenance header (``#`` lines: source, set-up parameters, units, column meanings).
They are package data (``pyproject.toml``), so an installed grainflow, wheel or editable,
needs nothing beside it. Read them through :func:`reference_path` or :func:`reference_text`;
``grainflow.validation.read_reference_csv(reference_path(kind, name))`` gives the header and
the rows.
"""

from importlib import resources

#: the folders of reference data
KINDS = ("tables", "experiments")


def _check_kind(kind):
    if kind not in KINDS:
        raise ValueError(f"unknown kind of reference data {kind!r}: one of {', '.join(KINDS)}")


def reference_path(kind, name):
    """The packaged reference file ``KIND/NAME``, e.g. ``reference_path("tables",
    "sscp1_bed.csv")``.

    Returns an ``importlib.resources`` Traversable (a ``pathlib.Path`` for an ordinary install,
    wheel or editable): ``open()`` and ``read_text()`` work on it, and so does
    ``grainflow.validation.read_reference_csv``. Raises ValueError for a ``kind`` not in
    :data:`KINDS`, FileNotFoundError for a file that is not there.
    """
    _check_kind(kind)
    path = resources.files(__name__) / kind / name
    if not path.is_file():
        raise FileNotFoundError(f"no reference data file {kind}/{name} in grainflow.data "
                                f"(available: {', '.join(reference_names(kind))})")
    return path


def reference_text(kind, name):
    """The text of the packaged reference file ``KIND/NAME`` (provenance header included)."""
    return reference_path(kind, name).read_text(encoding="utf-8")


def reference_names(kind):
    """Sorted names of the packaged files of ``kind`` ("tables" or "experiments")."""
    _check_kind(kind)
    folder = resources.files(__name__) / kind
    return sorted(entry.name for entry in folder.iterdir()
                  if entry.is_file() and entry.name.endswith(".csv"))
