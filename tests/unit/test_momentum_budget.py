"""The contact-force sum of the time series (``contact_force_*``), with ``fluid_force_*`` the
terms of the particles' momentum budget (validation.sscp1_series.momentum_budget)."""

import numpy as np
import pytest

from grainflow.dem.walls import PlaneWall

from conftest import make_model

G = 9.81


def test_walls_carry_the_weight_of_a_resting_stack():
    # three spheres stacked on a floor, settled: the pair forces cancel in the sum, so the
    # contact-force sum is the floor's force and equals the weight (measured 1e-9 relative
    # after the settling; bound 1e-6)
    r = 1e-3
    pos = [(0.0, r * (1 + 2 * k) * 0.999, 0.0) for k in range(3)]
    model = make_model(pos, radius=r, walls=[PlaneWall((0, 0, 0), (0, 1, 0))],
                       gravity=(0.0, -G, 0.0), restitution=0.1, friction=0.0,
                       dt_fraction=40)
    for _ in range(60000):
        model.step()
    d = model.diagnostics()
    weight = float(np.sum(model.particles.mass)) * G
    assert d["contact_force_y"] == pytest.approx(weight, rel=1e-6)
    assert abs(d["contact_force_x"]) < 1e-9 * weight
