"""Continuous-phase (fluid) solvers: projection and fractional-step time advancement."""

from grainflow.fluid.projection import Projection
from grainflow.fluid.solver import FlowSolver, IncompressibleFlow

__all__ = ["Projection", "FlowSolver", "IncompressibleFlow"]
