"""The ribbed-duct comparison (validation.ribbed_duct): concentrations with batch-mean errors
and their differences from a reference record in units of the combined error."""

import math

import numpy as np
import pytest

from grainflow.cases.ribbed_duct.analysis import DuctGeometry
from grainflow.validation.ribbed_duct import against, concentrations

G = DuctGeometry(pitch=0.02, height=0.02, rib=0.002, rib_start=0.0075, rib_end=0.0095,
                 span=0.02)


def _uniform_record(seed, snapshots=40, count=4000):
    rng = np.random.default_rng(seed)
    pts = rng.uniform(0.0, 0.02, (snapshots, 3 * count, 3))
    keep = []
    for x in pts:
        rib = (x[:, 0] >= G.rib_start) & (x[:, 0] <= G.rib_end) & \
            ((x[:, 1] < G.rib) | (x[:, 1] > G.height - G.rib))
        keep.append(x[~rib][:count])
    return {"geometry": G, "positions": np.stack(keep),
            "radii": np.full((snapshots, count), 1e-8)}


def test_batch_error_of_independent_snapshots_matches_the_counting_error():
    conc = concentrations(_uniform_record(5))["0.02 um"]
    # a corner region holds 2.0 % of the volume: 80 of 4000 points per snapshot, so one
    # snapshot's concentration has the binomial standard deviation sqrt(80) / 80 = 0.11, and
    # the mean of 40 independent snapshots 0.0177; the batch-means estimate from 4 batches
    # is uncertain by about 40 %: asserted within a factor 2.5
    mean, error = conc["upstream corner"]
    assert mean == pytest.approx(1.0, abs=4 * 0.0177)
    assert 0.0177 / 2.5 < error < 0.0177 * 2.5


def test_differences_in_units_of_the_combined_error():
    ref = {"1 um": {"core": (1.0, 0.03), "rib top": (0.9, 0.0)}}
    out = against({"1 um": {"core": (1.08, 0.04), "rib top": (0.9, 0.0)}}, ref)
    assert out["1 um"]["core"]["difference"] == pytest.approx(0.08)
    assert out["1 um"]["core"]["z"] == pytest.approx(0.08 / 0.05)
    assert math.isnan(out["1 um"]["rib top"]["z"])  # no error on either side


def test_fluid_difference_of_a_shifted_profile():
    from grainflow.validation.ribbed_duct import fluid_difference

    rng = np.random.default_rng(2)
    u = rng.normal(7.5, 2.0, (3, 8, 6, 4))
    shifted = u.copy()
    shifted[0, :, 2, :] += 0.6  # one row across the duct faster by 0.6 m/s
    out = fluid_difference({"mean_u": shifted}, {"mean_u": u})
    assert out["fluid_profile_max_difference_m_s"] == pytest.approx(0.6)
    assert out["fluid_mean_u_rms_difference_m_s"] == pytest.approx(0.6 / np.sqrt(6))
