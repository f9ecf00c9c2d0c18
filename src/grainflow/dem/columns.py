"""Time-series columns of the DEM engine (``timeseries.csv`` of every run), SI units; the coupled
model appends its fluid columns."""

DEM_COLUMNS = ("time", "step", "kinetic_energy", "translational_energy", "rotational_energy",
               "max_overlap_fraction", "contact_count", "coordination_number", "max_speed",
               "momentum_x", "momentum_y", "momentum_z", "neighbor_rebuilds")
