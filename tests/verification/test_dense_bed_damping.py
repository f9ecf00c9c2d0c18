"""A settled bed of heavily damped grains must come to rest: the explicit dashpot limit of a
packed bed (``dem.model.maximum_damping_rate``, ``DENSE_DAMPING_NUMBER_MAX``), and the
builder's warnings at that limit and at the lower one of a sheared bed
(``SHEARED_BED_DAMPING_NUMBER_MAX``).

480 sand grains (d = 0.5 mm, 2650 kg/m^3, k = 100 N/m, e = 0.01, f = 0.6: the sediment
channel's contacts) dropped as five staggered layers onto a wall in a periodic box, buoyant
gravity, 0.4 s; the kinetic energy (translation + rotation) over the last 0.1 s. The bed's
potential energy released by the drop is ~1e-8 J. The overlap bound is raised to 0.5 d: beyond
the limit the jitter alone can push a pair past 0.1 d.

The limit is that of the default normal force, which turns slightly tensile at the end of a
damped contact. With the clip and the damping of the unclipped law the same runs gave
1.2e-11 J at 0.45 and 4.8e-12 J at 0.90 (no jitter, but an effective restitution of 0.17
instead of 0.01, Schwager & Poeschel); with ``clip_normal_force`` and its recalibrated
damping (alpha 5.8 times larger at e = 0.01) the limit is not measured yet.
"""

import numpy as np
import pytest
from conftest import make_model

from grainflow.dem.model import DENSE_DAMPING_NUMBER_MAX, SHEARED_BED_DAMPING_NUMBER_MAX, \
    maximum_damping_rate
from grainflow.dem.walls import PlaneWall

D = 5e-4


def _settled_bed_energy(dt, nx=12, nz=8, ny=5, duration=0.4):
    lx, lz, h = 2 * nx * D, 2 * nz * D, 16 * D
    i, j, k = np.meshgrid(np.arange(nx), np.arange(ny), np.arange(nz), indexing="ij")
    pos = np.stack([(i + 0.5 + 0.25 * (j % 2)) * 2 * D, 0.6 * D + 1.2 * D * j,
                    (k + 0.5 + 0.25 * (j % 2)) * 2 * D], -1).reshape(-1, 3)
    pos[:, [0, 2]] += 0.05 * D * np.random.default_rng(1).standard_normal((len(pos), 2))
    walls = [PlaneWall((0, 0, 0), (0, 1, 0)), PlaneWall((0, h, 0), (0, -1, 0))]
    model = make_model(pos, radius=0.5 * D, density=2650.0, lower=(0, 0, 0),
                       upper=(lx, h, lz), periodic=(True, False, True),
                       gravity=(0, -9.81 * (1 - 1 / 2.65), 0), walls=walls, stiffness=100.0,
                       restitution=0.01, friction=0.6, dt=dt,
                       max_overlap_fraction=0.5)
    p = model.particles
    steps = int(round(duration / dt))
    energy = []
    for s in range(steps):
        model.step()
        if s >= 3 * steps // 4 and s % 50 == 0:
            energy.append(0.5 * np.sum(p.mass * np.sum(p.velocity ** 2, 1))
                          + 0.5 * np.sum(p.inertia * np.sum(p.angular_velocity ** 2, 1)))
    rate = maximum_damping_rate(p, model.table, "linear")
    return max(energy), dt * rate


@pytest.mark.parametrize("dt, at_rest", [(8e-6, True), (1.6e-5, False)])
def test_settled_bed_rests_only_below_the_damping_limit(dt, at_rest):
    energy, number = _settled_bed_energy(dt)
    assert (number <= DENSE_DAMPING_NUMBER_MAX) == at_rest
    if at_rest:  # dt eta/m* = 0.45: at rest (measured 2.7e-13 J)
        assert energy < 1e-11
    else:  # 0.90: the documented failure, the bed keeps jittering (measured 1.1e-8 J)
        assert energy > 1e-10


def test_builder_warns_beyond_the_damping_limit():
    from sediment_helpers import small_channel

    from grainflow.cases.coupled_builder import build_coupled

    _, info = build_coupled(small_channel(1.0))  # dt = 1.6e-5 s: 0.90
    assert info["damping_number"] == pytest.approx(0.898, rel=1e-3)
    assert any("dashpot" in w and "8.91e-06 s" in w for w in info["warnings"])
    _, info = build_coupled(small_channel(1.0, overrides=["time.dt=8e-6",
                                                          "coupling.substeps=20"]))
    assert 0.25 < info["damping_number"] <= 0.5  # no jitter, but a sheared bed creeps
    dashpot = [w for w in info["warnings"] if "dashpot" in w]
    advised = 8e-6 * SHEARED_BED_DAMPING_NUMBER_MAX / info["damping_number"]  # 4.46e-6 s
    assert len(dashpot) == 1 and "threshold of motion" in dashpot[0]
    assert f"{advised:.3g} s" in dashpot[0]
    _, info = build_coupled(small_channel(1.0, overrides=["time.dt=4e-6",
                                                          "coupling.substeps=40"]))
    assert info["damping_number"] <= SHEARED_BED_DAMPING_NUMBER_MAX
    assert not any("dashpot" in w for w in info["warnings"])
