"""grainflow: CFD-DEM for dense particle-laden flows.

This release provides the soft-sphere discrete element (DEM) engine; the
volume-averaged fluid solver and the coupling follow in later releases.
"""

__version__ = "0.1.0"
