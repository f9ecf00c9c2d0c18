"""Registered cases: embedded TOML files that ``grainflow run NAME`` loads.

``load_case(name_or_path, overrides)`` accepts a registered name or a path to a TOML file.
The top-level ``kind`` picks the configuration: ``"dem"`` (default; ``grainflow.config
.CaseConfig``), ``"particles-in-fluid"``
(``grainflow.cases.particles_in_fluid.config.ParticlesInFluidConfig``) or ``"cfd-dem"``
(``grainflow.cases.coupled_config.CoupledCaseConfig``).
"""

import copy
import sys
import tomllib
from importlib import resources
from pathlib import Path

from grainflow.cases.builder import build_model
from grainflow.cases.coupled_builder import build_coupled
from grainflow.cases.coupled_config import load_coupled_config
from grainflow.cases.particles_in_fluid.config import load_pif_config
from grainflow.cases.particles_in_fluid.model import build_particles_in_fluid
from grainflow.cases.particles_in_fluid.runner import build_simulation as build_pif_simulation
from grainflow.config import ConfigError, apply_override, load_dem_config
from grainflow.dem.distributed import DistributedDEM
from grainflow.registry import choices, family
from grainflow.simulation.simulation import Simulation, check_run_directory_once

CASES = family("case")
DEFAULT_CASE = "bubbling-bed"

for _name, _file in (("settle-box", "settle_box.toml"), ("fcc-bed", "fcc_bed.toml"),
                     ("settling-sphere", "settling_sphere.toml"),
                     ("oscillating-sphere", "oscillating_sphere.toml"),
                     ("bouncing-sphere", "bouncing_sphere.toml"),
                     ("hard-sphere-bed", "hard_sphere_bed.toml"),
                     ("fluidized-column", "fluidized_column.toml"),
                     ("bubbling-bed", "bubbling_bed.toml"),
                     ("sscp1", "sscp1.toml"),
                     ("sediment-channel", "sediment_channel.toml"),
                     ("ribbed-duct", "ribbed_duct.toml")):
    _text = resources.files(__package__).joinpath(_file).read_text()
    CASES.register(_name, _file, tomllib.loads(_text).get("description", ""))


def case_data(name_or_path):
    """The raw TOML dict of a registered case or a case file."""
    if name_or_path in CASES:
        text = resources.files(__package__).joinpath(CASES.get(name_or_path)).read_text()
        return tomllib.loads(text)
    path = Path(name_or_path)
    if path.suffix == ".toml" or path.exists():
        if not path.exists():
            raise ConfigError(f"case file {path} does not exist")
        try:
            return tomllib.loads(path.read_text())
        except tomllib.TOMLDecodeError as exc:
            raise ConfigError(f"{path}: not valid TOML: {exc}") from None
    try:
        CASES.get(name_or_path, "case")
    except KeyError as exc:
        raise ConfigError(exc.args[0]) from None


#: the top-level ``kind`` values of a case file; "dem" (the default) is a CaseConfig
KINDS = choices("case_kind", {
    "dem": "particles alone (grainflow.config.CaseConfig; the default)",
    "particles-in-fluid": "single particles in a quiescent or prescribed flow",
    "cfd-dem": "particles coupled to the volume-averaged fluid solver"})


def load_config(data, overrides=()):
    """Config from a dict (a parsed TOML file) plus ``--set`` overrides, checked.

    The top-level ``kind`` picks the configuration: "dem" (default) gives a
    ``grainflow.config.CaseConfig`` (which has no ``kind`` field: an explicit ``kind = "dem"``
    is accepted and dropped); "particles-in-fluid" gives
    ``grainflow.cases.particles_in_fluid.config.ParticlesInFluidConfig``; "cfd-dem" gives
    ``grainflow.cases.coupled_config.CoupledCaseConfig``.
    """
    data = copy.deepcopy(data)
    for assignment in overrides:
        apply_override(data, assignment)
    kind = data.pop("kind", "dem")
    if kind not in KINDS:
        raise ConfigError(f"kind = {kind!r}: allowed {', '.join(repr(k) for k in KINDS)}")
    if kind == "particles-in-fluid":
        return load_pif_config({"kind": kind, **data})
    if kind == "cfd-dem":
        return load_coupled_config({"kind": kind, **data})
    return load_dem_config(data)


def load_toml(path, overrides=()):
    """``load_config`` of the TOML file ``path``."""
    with open(path, "rb") as handle:
        return load_config(tomllib.load(handle), overrides)


def load_case(name_or_path=DEFAULT_CASE, overrides=()):
    """Checked config of a registered case or case file with ``--set`` overrides.

    A CaseConfig for DEM cases, a ParticlesInFluidConfig for ``kind = "particles-in-fluid"``
    (``load_config`` dispatches on ``kind``).
    """
    return load_config(case_data(name_or_path), overrides)


def _is_particles_in_fluid(config):
    return getattr(config, "kind", "dem") == "particles-in-fluid"


def build(config, restart=False, stream=None):
    """The model of a case configuration and the builder's notes.

    Returns ``(model, info)``: a DEMModel for a CaseConfig, a CoupledModel for a coupled case
    (``kind = "cfd-dem"``; its bed is poured first when the case asks for it, unless
    ``restart``, whose checkpoint holds the bed), the stepping model of a particles-in-fluid
    case (``grainflow.cases.particles_in_fluid.model.build_particles_in_fluid``). ``stream`` takes
    the pouring's progress lines (None: silent).
    """
    if _is_particles_in_fluid(config):
        return build_particles_in_fluid(config)
    if hasattr(config, "fluid"):
        return build_coupled(config, prepare_bed=not restart, stream=stream)
    return build_model(config)


def check_ranks(config, ranks):
    """Refuse (ConfigError, one line, before any build) a case that ``ranks`` > 1 MPI ranks
    cannot run yet: DEM and coupled cases with soft spheres and no contact trace run
    decomposed."""
    if ranks <= 1:
        return
    kind = getattr(config, "kind", "dem")
    if kind not in ("dem", "cfd-dem"):
        raise ConfigError(f"kind = {kind!r} on {ranks} MPI ranks: the decomposed run takes "
                          f"kind = 'dem' and 'cfd-dem' cases; run this case without mpiexec")
    if config.contact.collision_model != "soft_sphere":
        raise ConfigError(f"contact.collision_model = {config.contact.collision_model!r} on "
                          f"{ranks} MPI ranks: the decomposed DEM runs 'soft_sphere' only; run "
                          f"hard spheres without mpiexec")
    if config.output.contact_trace:
        raise ConfigError(f"output.contact_trace on {ranks} MPI ranks: the contact trace "
                          f"follows contacts of one model; run it without mpiexec")


def build_simulation(config, output_dir, restart=False, progress=True, stream=None,
                     overwrite=True, comm=None, decomposition=None):
    """The run of a case: its model built (``build``) and handed to the run loop.

    The run folder is checked first (``check_run_directory``), so a folder that cannot take
    the run ends it before the model is built; the arguments are those of
    :class:`grainflow.simulation.simulation.Simulation`. A particles-in-fluid case runs in
    ``grainflow.cases.particles_in_fluid.runner.ParticlesInFluidSimulation`` (the same loop,
    which also ends at the model's own end, a bounce's second contact). With ``comm`` of several
    ranks (``parallel.communicator.world()`` under ``mpiexec``) a DEM case runs decomposed
    (``dem.distributed.DistributedDEM``; ``decomposition`` the blocks per axis, default
    automatic); the root rank writes the run folder.
    """
    ranks = 1 if comm is None else comm.size
    check_ranks(config, ranks)
    if _is_particles_in_fluid(config):
        return build_pif_simulation(config, output_dir, restart=restart, progress=progress,
                                    stream=stream, overwrite=overwrite)
    check_run_directory_once(Path(output_dir), restart, overwrite, comm)
    root = comm is None or comm.rank == 0
    stream = (stream or sys.stderr) if progress and root else None
    if ranks > 1 and hasattr(config, "fluid"):  # the coupled model on the fluid's blocks
        model, info = build_coupled(config, prepare_bed=not restart, stream=stream,
                                    comm=comm, dims=decomposition)
        info = dict(info, ranks=ranks, decomposition=model.flow.block.decomposition.describe())
    elif ranks > 1:
        model, info = build(config, restart, stream)
        model = DistributedDEM(model, comm, dims=decomposition)
        info = dict(info, ranks=ranks, decomposition=model.decomposition.describe())
    else:
        model, info = build(config, restart, stream)
    return Simulation(config, output_dir, model, info, restart=restart, progress=progress,
                      stream=stream, overwrite=overwrite)

