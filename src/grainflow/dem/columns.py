"""Time-series columns of the DEM engine (``timeseries.csv`` of every run), SI units; the coupled
model appends its fluid columns."""

DEM_COLUMNS = ("time", "step", "kinetic_energy", "translational_energy", "rotational_energy",
               "max_overlap_fraction", "contact_count", "coordination_number", "max_speed",
               "momentum_x", "momentum_y", "momentum_z", "neighbor_rebuilds",
               "contact_force_x", "contact_force_y", "contact_force_z")
#: ``contact_force_*``: the sum of the contact forces on all particles [N]; the pair forces
#: cancel in it, so it is the force of the walls (with hard spheres, which exchange impulses,
#: it is absent: nan)
