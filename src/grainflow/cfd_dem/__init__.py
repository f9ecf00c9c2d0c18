"""Coupled CFD-DEM: the flow solver and the DEM engine joined (models.md 3)."""

from grainflow.cfd_dem.coupled import MODES, CoupledModel

__all__ = ["CoupledModel", "MODES"]
