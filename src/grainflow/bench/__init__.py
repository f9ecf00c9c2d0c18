"""Benchmarks behind ``grainflow bench ...``: one module per engine or coupled case.

``dem`` (the dense particle bed), ``fluid`` (the flow solver on the sediment and bed grids),
``poisson`` (the pressure solvers), ``history`` (the history-force models), ``coupled``
(a coupled case from its packed or a saved state), ``deposition`` (particle-to-grid
deposition and interpolation kernels), ``machine`` (the machine's own memory bandwidth and
arithmetic rate). The layer above every engine: benchmarks import engines and cases, nothing
imports a benchmark but the command line.
"""
