"""A poured sediment bed (``sediment.bed = 'poured'``,
``cases.sediment_channel.channel.pour_bed``): the bed's grains placed at random in a loose layer
and settled under buoyant gravity with the DEM alone before the flow starts (the dissertation's
preparation, section 4.2).

* the loose layer holds every grain at the pour's solids fraction;
* after the pour the bed has settled: the kinetic energy left is below 1e-3 of the potential
  energy the grains released, and its solids fraction is that of a random packing of
  frictional spheres (0.55-0.64, random loose to random close), not the 0.70 of the FCC
  lattice the registered cases start from;
* the run starts at t = 0 with the grains at rest (progress lines during the pour); a model built to load a checkpoint
  (``prepare_bed=False``) does not pour.
"""

import io

import numpy as np
import pytest

from grainflow.cases.sediment_channel import channel as sediment
from grainflow.cases.coupled_builder import build_coupled
from grainflow.config import ConfigError
from grainflow.dem.insertion import packing_fraction
from sediment_helpers import D, small_channel

POURED = ["sediment.bed_particles=1800", "time.dt=8e-6", "coupling.substeps=20",
          "sediment.bed=poured", "sediment.pour_time=0.1", "sediment.particles_start=rest"]


def _potential(p, g):
    return float(np.sum(p.mass * g * p.position[:, 1]))


def test_a_poured_bed_settles_into_a_random_packing():
    config = small_channel(1.0, overrides=POURED)
    loose, _ = build_coupled(config, prepare_bed=False)
    lp = loose.dem.particles
    assert lp.count == 1800 and loose.time == 0.0
    lower, upper = config.domain.lower, config.domain.upper
    layer = sediment.resolve_config(config).particles.insert[0]
    assert layer.method == "random"
    solid = float(np.sum(sediment.particle_volumes(lp)))
    area = (upper[0] - lower[0]) * (upper[2] - lower[2])
    assert solid / area / (layer.region_upper[1] - D) == pytest.approx(sediment.POUR_PACKING,
                                                                        rel=1e-9)
    log = io.StringIO()
    model, info = build_coupled(config, stream=log)
    p = model.dem.particles
    g_buoyant = 9.81 * (1.0 - 1000.0 / 2650.0)
    released = _potential(lp, g_buoyant) - _potential(p, g_buoyant)
    assert released > 0.0
    assert info["pour"]["kinetic_energy"] < 1e-3 * released
    fraction = packing_fraction(p.position, p.radius, lower, upper, vertical_axis=1, margin=D)
    assert 0.55 <= fraction <= 0.64
    assert info["pour"]["bed_top"] == pytest.approx(float(np.max(p.position[:, 1] + p.radius)))
    assert model.time == 0.0 and model.steps == 0 and model.dem.step_count == 0
    assert log.getvalue().splitlines()[-1] == "pouring the bed: t = 0.09/0.1 s (90 %)"
    assert not np.any(p.velocity) and not np.any(p.angular_velocity)
    # grains at their loose-layer places in the model built to load a checkpoint
    assert float(np.max(lp.position[:, 1])) > info["pour"]["bed_top"]


def test_a_layer_above_the_domain_is_refused():
    with pytest.raises(ConfigError, match="sediment.bed = 'poured'.*above the domain's top"):
        build_coupled(small_channel(1.0, overrides=POURED[:3] + [
            "sediment.bed_particles=4000", "sediment.bed=poured"]), prepare_bed=False)
    with pytest.raises(ConfigError, match="sediment.bed"):
        small_channel(1.0, overrides=["sediment.bed=piled"])
