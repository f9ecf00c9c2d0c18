"""Fluid-particle coupling numerics (models.md 3.3-3.7).

* ``void_fraction``: vertex-weighted deposition of particle volume (eps_f) and forces [N/m^3]
* ``interpolation``: trilinear interpolation of cell-centred fields to particles
* ``dual_grid``: single-grid and dual-grid mappers behind one interface
  (``make_void_fraction_mapper``)
* ``guidance``: pre-run checks of the coupling ratios

See docs/physics/coupling.md.
"""

from grainflow.coupling.dual_grid import (DualGridMapper, SingleGridMapper,
                                          make_void_fraction_mapper)
from grainflow.coupling.guidance import Advice, check_coupling, format_advice
from grainflow.coupling.interpolation import Interpolator, interpolate
from grainflow.coupling.void_fraction import (VertexDeposition, fluid_fraction, force_density,
                                              solids_fraction, sphere_volumes)

__all__ = [
    "Advice", "DualGridMapper", "Interpolator", "SingleGridMapper", "VertexDeposition",
    "check_coupling", "fluid_fraction", "force_density", "format_advice", "interpolate",
    "make_void_fraction_mapper", "solids_fraction", "sphere_volumes",
]
