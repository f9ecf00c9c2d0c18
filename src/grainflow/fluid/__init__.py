"""Continuous-phase (fluid) solvers: projection and fractional-step time advancement."""

from grainflow.fluid.projection import Projection
from grainflow.fluid.solver import FlowSolver

__all__ = ["Projection", "FlowSolver"]
