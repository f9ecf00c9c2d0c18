"""A scaled-down sediment channel (issue 6) in CI: 12 x 16 x 8 fluid cells (y wall-refined:
8 cells of 0.25 mm, then stretched), 800 sand grains of 0.5 mm (l = 1) or 100 parcels of
l = 2, water driven by rho u_tau^2 / H (u_tau = 0.05 m/s, H = 8 mm), dual grid, full
coupling, k = 100 N/m, e = 0.01, f = 0.6. Checks physical facts, not numbers of a long run:

* momentum balance from rest: the x momentum of fluid plus particles equals the impulse of
  the driving pressure gradient less the wall loss, which stays below the Stokes-layer value
  (4/3) sqrt(nu t / pi) / H of the impulse (the bed shelters the floor);
* started at 16 u_tau: u_b, q* and C_f are recorded in timeseries.csv, finite, q* >= 0; the
  bed stays in the channel; particle count and volume are conserved; parcels deposit the
  same solid volume as the particles they stand for;
* a run restarted from its checkpoint reproduces the uninterrupted run bit for bit.
"""

import math

import numpy as np
import pytest

from grainflow.cases.coupled_builder import build_coupled
from grainflow.cases import load_case
from grainflow.config import ConfigError
from grainflow.cases import load_config
from grainflow.io.timeseries import read_timeseries
from grainflow.cases import build_simulation

from sediment_helpers import D, H, LX, LZ, NU, small_channel  # noqa: F401 (shared)


def test_momentum_balance_from_rest():
    model, info = build_coupled(small_channel(factor=0.0))
    force = info["body_force"][0]
    assert force == pytest.approx(1000.0 * 0.05 ** 2 / H)
    volume = LX * H * LZ
    for n in (5, 20, 60):
        model.run(n - model.steps)
        ratio = model.total_momentum()[0] / (force * volume * model.time)
        stokes = 4.0 / 3.0 * math.sqrt(NU * model.time / math.pi) / H
        assert 1.0 - 1.5 * stokes < ratio <= 1.0 + 1e-9, (n, ratio, stokes)


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    out = {}
    for lam in (1.0, 2.0):
        path = tmp_path_factory.mktemp(f"sed{lam:g}")
        sim = build_simulation(small_channel(lam), path, progress=False)
        volume0 = float(np.sum(sim.model.particles.radius ** 3))
        count0 = sim.model.particles.count
        sim.run()
        out[lam] = (path, sim, volume0, count0)
    return out


def test_channel_diagnostics_and_bed(runs):
    for lam, (path, sim, volume0, count0) in runs.items():
        ts = read_timeseries(path / "timeseries.csv")
        for col in ("u_b", "q_star", "C_f"):
            assert np.all(np.isfinite(ts[col])), col
        assert len(ts["q_star"]) == 21
        assert ts["q_star"].min() >= 0.0 and ts["q_star"][-1] > 0.0
        # 16 u_tau (superficial) plus the seeded perturbations' mean: measured 1.8e-3 off at
        # l = 1 and 2 (NUMBA_NUM_THREADS=1 and 2); asserted 1 %, 5.6 x
        assert ts["u_b"][0] == pytest.approx(16 * 0.05, rel=0.01)
        assert ts["C_f"][-1] == pytest.approx((0.05 / ts["u_b"][-1]) ** 2)
        p = sim.model.particles
        assert p.count == count0 == (800 if lam == 1.0 else 100)
        assert float(np.sum(p.radius ** 3)) == volume0
        y, r = p.position[:, 1], p.radius
        assert np.all(y - r > -0.1 * r) and np.all(y + r < H + 0.1 * r)
        # deposited solid volume = the original particles' volume, (800 pi/6 d^3)
        mapper = sim.model.mapper
        solid = np.sum((1.0 - mapper.fluid_fraction(p.position, p.radius))
                       * sim.model.flow.grid.cell_volumes)
        assert solid == pytest.approx(800 * math.pi / 6.0 * D ** 3, rel=1e-9)
    # parcels carry the particles' flux over this short start-up (the grains start at the
    # fluid velocity, so q* is near 11.5 at both l and falls 9 %): measured q*(l = 2) / q*(l = 1)
    # 1.0032-1.0111 over the 21 samples, 1.0068 at the end (NUMBA_NUM_THREADS=1 and 2, same
    # digits; the 1.1 % at t = 0 is the two beds' different random places); asserted within
    # 4 % at every sample, 3.6 x the largest
    q1 = read_timeseries(runs[1.0][0] / "timeseries.csv")["q_star"]
    q2 = read_timeseries(runs[2.0][0] / "timeseries.csv")["q_star"]
    assert np.all(np.abs(q2 / q1 - 1.0) < 0.04), q2 / q1


def test_restart_reproduces_the_run_bit_for_bit(runs, tmp_path):
    path_full, sim_full, _, _ = runs[1.0]
    config = small_channel(1.0)
    first = build_simulation(config, tmp_path, progress=False)
    first.run(stop_time=0.016)
    second = build_simulation(config, tmp_path, restart=True, progress=False)
    second.run()
    a, b = sim_full.model.state_dict(), second.model.state_dict()
    for key in ("position", "velocity", "fluid.velocity"):
        k = key if key in a else next(k for k in a if k.endswith(key))
        assert np.array_equal(np.asarray(a[k]), np.asarray(b[k])), k
    assert (tmp_path / "timeseries.csv").read_text() == \
        (path_full / "timeseries.csv").read_text()


def test_restart_may_change_the_fluid_step(runs, tmp_path):
    """After a stop (e.g. the fluid CFL bound) a run continues with a smaller fluid step
    (``--restart --set coupling.substeps=5``): it ends at the same simulated time, the time
    series goes on from the checkpoint at the new step, and the state stays close to the
    uninterrupted run at the old step (the step only changes the discretisation error)."""
    path_full, sim_full, _, _ = runs[1.0]
    first = build_simulation(small_channel(1.0), tmp_path, progress=False)
    first.run(stop_time=0.016)
    assert first.model.steps == 100 and first.model.time == pytest.approx(0.016)
    finer = small_channel(1.0, overrides=["coupling.substeps=5"])  # fluid dt 1.6e-4 -> 8e-5 s
    second = build_simulation(finer, tmp_path, restart=True, progress=False)
    assert second.end_step == 100 + 200
    assert "substeps = 5" in (tmp_path / "config.toml").read_text()  # what it goes on with
    second.run()
    assert second.model.time == pytest.approx(0.032, abs=1e-12)
    assert second.model.steps == 300
    ts = read_timeseries(tmp_path / "timeseries.csv")
    assert np.all(np.diff(ts["time"]) > 0.0) and np.all(np.diff(ts["step"]) > 0)
    assert ts["time"][-1] == pytest.approx(0.032, abs=1e-12)
    assert np.diff(ts["time"])[-1] == pytest.approx(0.0016, rel=1e-6)  # every 20 new steps
    full = read_timeseries(path_full / "timeseries.csv")
    assert ts["u_b"][-1] == pytest.approx(full["u_b"][-1], rel=2e-3)
    assert ts["q_star"][-1] == pytest.approx(full["q_star"][-1], rel=0.1)
    assert not np.array_equal(second.model.particles.position,
                              sim_full.model.particles.position)  # it did take the new step


def test_registered_case_selects_the_dissertation_cases():
    from grainflow.cases.sediment_channel import channel as sediment

    c1 = load_case("sediment-channel")
    assert c1.sediment.case == 1 and c1.fluid.cells == [120, 65, 60]
    r1 = sediment.resolve_config(c1)
    assert r1.particles.insert[0].count == 115_728
    assert r1.fluid.body_force[0] == pytest.approx(1000.0 * (584 * NU / 0.04) ** 2 / 0.04)
    assert r1.fluid.initial_velocity[0] == pytest.approx(16 * 584 * NU / 0.04)
    for case, shields in sediment.CASE_SHIELDS.items():
        c = load_case("sediment-channel", [f"sediment.case={case}"])
        assert sediment.case_shields(c) == pytest.approx(shields, rel=0.01), case
        assert sediment.resolve_config(c).particles.insert[0].count == (
            115_728 if case <= 5 else 330_028)
    with pytest.raises(ConfigError, match="sediment.case = 11"):
        load_case("sediment-channel", ["sediment.case=11"])
    with pytest.raises(ConfigError, match="fluid.body_force"):
        load_case("sediment-channel", ["fluid.body_force=[1.0,0,0]"])
    with pytest.raises(ConfigError, match="fluid.y_first_width"):
        load_case("sediment-channel", ["fluid.y_first_width=0.01"])


def test_slab_profiles_split_sphere_volumes_exactly():
    from grainflow.cases.sediment_channel.channel import slab_profiles

    rng = np.random.default_rng(1)
    pos = rng.uniform([0, 0.00025, 0], [LX, H - 0.00025, LZ], (50, 3))
    vel = np.tile([0.2, 0.0, 0.0], (50, 1))
    r = np.full(50, 0.5 * D)
    prof = slab_profiles(pos, vel, r, (0, 0, 0), (LX, H, LZ), D)
    assert prof["centre"].size == 16
    solid = np.sum(prof["solids_fraction"]) * D * LX * LZ
    assert solid == pytest.approx(50 * math.pi / 6 * D ** 3, rel=1e-12)
    full = prof["solids_fraction"] > 0
    assert np.allclose(prof["velocity"][full, 0], 0.2)


@pytest.mark.parametrize("exchange, substep_drag, bound", [
    ("implicit", "resample", 0.05), ("implicit", "frozen", 0.05),
    ("implicit-cell", "resample", None)])
def test_implicit_exchange_gives_the_fluid_the_particles_reaction(exchange, substep_drag,
                                                                  bound):
    """A sheared start (u_x rising linearly from 0 at y = 1 mm to 0.8 m/s at 3 mm, across
    the top of the bed and inside the dual grid's 1.5 mm particle cells; grains at rest):
    per fluid step, the force the implicit exchange gives the fluid,
    ``sum_c (s - K u^{n+1}) V``, equals minus the mean fluid force on the particles over the
    sub-steps up to the change of u, v (and, resampling, of c_p) over the step: measured
    2.5-2.7 % (resample) and 1.1-1.2 % (frozen) over the first 10 steps; asserted 5 %. The
    ``"implicit-cell"`` linearisation about the cell velocity, ``D[c v] - K u``, does not give
    the reaction here (the coarse cells spread K over the faster fluid above the grains):
    13-15 % and growing, asserted above 8 % (in the channel started at 16 u_tau it lost up
    to 3 x the driving force and the flow in the bed reversed after 0.25 s)."""
    model, _ = build_coupled(small_channel(1.0, overrides=[
        "sediment.initial_velocity_factor=0", f"coupling.substep_drag={substep_drag}",
        f"coupling.exchange={exchange}"]))
    flow = model.flow
    y = flow.grid.centers[1]
    u = np.zeros((3,) + tuple(flow.grid.shape))
    u[0] = 0.8 * np.clip((y - 1.0e-3) / 2.0e-3, 0.0, 1.0)[None, :, None]
    flow.set_velocity(u)
    volume = flow.grid.cell_volumes
    mean_force = {"sum": np.zeros(3), "count": 0}
    dem_step = model.dem.step

    def recorded_step():
        mean_force["sum"] += np.sum(model.dem.external_force, axis=0)
        mean_force["count"] += 1
        dem_step()

    model.dem.step = recorded_step
    mismatch = []
    for step in range(10):
        mean_force["sum"][:] = 0.0
        mean_force["count"] = 0
        model.step()
        particles = mean_force["sum"] / mean_force["count"]
        fluid = np.sum((flow.momentum_source - flow.drag_coefficient[None]
                        * flow.velocity.interior) * volume, axis=(1, 2, 3))
        mismatch.append(np.linalg.norm(fluid + particles) / np.linalg.norm(particles))
    if bound is None:  # the cell-linearised form
        assert min(mismatch[3:]) > 0.08, mismatch
    else:
        assert max(mismatch) <= bound, mismatch


def test_particles_start_at_the_fluid_velocity_or_at_rest():
    """``sediment.particles_start``: "fluid" (default, the dissertation's start) gives every
    grain the fluid velocity interpolated to its centre (16 u_tau along x plus the seeded
    perturbations, interstitial in the bed); "rest" leaves them at rest; other values are
    refused naming the key."""
    model, _ = build_coupled(small_channel(1.0))
    p = model.dem.particles
    expected = model.mapper.interpolate(model.flow.velocity.interior, p.position)
    np.testing.assert_allclose(p.velocity, expected, rtol=1e-14, atol=1e-15)
    assert np.mean(p.velocity[:, 0]) >= 16 * 0.05  # 0.8 m/s superficial, more in the bed
    rest, _ = build_coupled(small_channel(1.0, overrides=["sediment.particles_start=rest"]))
    assert not np.any(rest.dem.particles.velocity)
    with pytest.raises(ConfigError, match="sediment.particles_start"):
        build_coupled(small_channel(1.0, overrides=["sediment.particles_start=moving"]))


def test_medium_channel_is_the_registered_case_on_a_quarter_of_the_bed():
    """validation/sediment_channel/medium/medium_channel.toml: the full depth and the same
    cells and bed (grains per unit bed area, bed region height, driving gradient) as the
    registered case, over 0.06 x 0.03 m instead of 0.12 x 0.06 m."""
    from pathlib import Path

    from grainflow.cases.sediment_channel import channel as sediment

    path = Path(__file__).resolve().parents[2] / "validation/sediment_channel/medium/medium_channel.toml"
    full = sediment.resolve_config(load_case("sediment-channel", ["sediment.case=5"]))
    med = sediment.resolve_config(load_case(str(path)))
    lo_f, hi_f = np.array(full.domain.lower), np.array(full.domain.upper)
    lo_m, hi_m = np.array(med.domain.lower), np.array(med.domain.upper)
    assert hi_m[1] - lo_m[1] == hi_f[1] - lo_f[1]  # full depth
    area_f = (hi_f[0] - lo_f[0]) * (hi_f[2] - lo_f[2])
    area_m = (hi_m[0] - lo_m[0]) * (hi_m[2] - lo_m[2])
    assert area_m == pytest.approx(area_f / 4)
    cell_f = (hi_f - lo_f) / np.array(full.fluid.cells)
    cell_m = (hi_m - lo_m) / np.array(med.fluid.cells)
    assert cell_m[[0, 2]] == pytest.approx(cell_f[[0, 2]])
    assert med.fluid.cells[1] == full.fluid.cells[1]
    assert med.fluid.y_first_width == full.fluid.y_first_width
    assert med.fluid.y_uniform_cells == full.fluid.y_uniform_cells
    ins_f, ins_m = full.particles.insert[0], med.particles.insert[0]
    assert ins_m.count / area_m == pytest.approx(ins_f.count / area_f)
    assert ins_m.region_upper[1] == ins_f.region_upper[1]
    assert med.fluid.body_force == pytest.approx(full.fluid.body_force)
    assert sediment.case_shields(med) == pytest.approx(0.288, rel=0.01)


def test_thin_parcel_bed_is_reported():
    """The case's bed (115,728 grains of 0.5 mm over 0.12 x 0.06 m: 1.05 mm of solid) is
    3.5 grain diameters deep at packing 0.6 and 1.75 parcel diameters at l = 2: deep enough
    on the particle grid of 3 original diameters (since b0df6a7: its floor layer moved at under
    1 mm/s); the small CI channel's 800 grains make 0.9 parcel diameters at l = 2 (that bed
    slid at 0.18 m/s), which the builder reports."""
    from grainflow.cases.sediment_channel import channel as sediment

    c1 = load_case("sediment-channel", ["sediment.case=5"])
    assert sediment.bed_depth_in_diameters(c1) == pytest.approx(
        115_728 * math.pi / 6 * D ** 3 / (0.12 * 0.06) / 0.6 / D)
    assert sediment.bed_depth_in_diameters(c1) == pytest.approx(3.51, abs=0.01)
    assert sediment.bed_depth_advice(c1) == []
    c2 = load_case("sediment-channel", ["sediment.case=5", "coupling.parcel_factor=2"])
    assert sediment.bed_depth_in_diameters(c2) == pytest.approx(3.51 / 2, abs=0.01)
    assert sediment.bed_depth_advice(c2) == []
    thin = load_case("sediment-channel", ["sediment.case=5", "coupling.parcel_factor=2",
                                          "sediment.bed_particles=57864"])
    (msg,) = sediment.bed_depth_advice(thin)
    assert "0.88 parcel diameters deep" in msg and "sediment.bed_particles" in msg
    # the builder passes it on (the small CI channel: 800 grains, 0.9 parcel diameters at l = 2)
    _, info = build_coupled(small_channel(2.0))
    assert any("sediment bed" in w for w in info["warnings"])


def _fixed_bed_patch(particle_cell_size):
    """A 12 x 6 mm patch of the medium channel at full depth (case 1 drive, u_tau = 0.013
    m/s), l = 2 parcels of the twice-deep poured bed held fixed, 0.3 s from the 16 u_tau
    start: the plane-mean u(y) [m/s], the cell centres y [m] and the bed top [m]."""
    from pathlib import Path

    from grainflow.cases.sediment_channel import channel as sediment
    from grainflow.cases import load_toml

    path = Path(__file__).resolve().parents[2] / "validation/sediment_channel/medium/medium_channel.toml"
    config = load_toml(path, [
        "domain.upper=[0.012,0.04,0.006]", "fluid.cells=[12,65,6]", "sediment.case=1",
        "sediment.bed=poured", "sediment.bed_particles=2315", "coupling.parcel_factor=2",
        "sediment.particles_start=rest", "coupling.substeps=66",
        "coupling.fixed_particles=true", "particles.insert.0.region_upper=[0.012,0.008,0.006]"])
    config.coupling.particle_cell_size = particle_cell_size
    model, _ = build_coupled(config)
    while model.time < 0.3 - 1e-9:
        model.step()
    flow = model.flow
    y = np.asarray(flow.grid.centers[1])
    u = flow.plane_average(flow.velocity.interior[:1], axis=1)[0]
    p = model.dem.particles
    profile = sediment.slab_profiles(p.position, p.velocity, p.radius, config.domain.lower,
                                     config.domain.upper, float(p.radius[0]))
    top = sediment.bed_top_height(profile["centre"], profile["solids_fraction"])
    return y, u, top, model


def test_parcel_particle_grid_keeps_the_bed_top_sharp():
    """Parcels (l = 2, d_RP = 1 mm) on the dissertation's particle grid of 3 *original*
    diameters (1.5 mm, the default) against 3 parcel diameters (3 mm, the default before
    b0df6a7): over a fixed bed the coarse grid's solids fraction (0.2) reaches 2.5 mm
    above the bed top and the fluid 1.4 mm above it nearly stops (measured 0.006 m/s against
    0.10 m/s with 1.5 mm cells, the clear flow 0.21 m/s), with a backflow of 10 % of that in
    the bed; the 1.5 mm grid's backflow stays below 3 %."""
    from grainflow.coupling.coupled import default_particle_cell_size

    y, u, top, model = _fixed_bed_patch(None)
    assert model.mapper_cell_size == pytest.approx(
        default_particle_cell_size(model.dem.particles.radius, 2.0))
    assert model.mapper_cell_size == pytest.approx(1.5e-3)
    clear = float(np.interp(0.012, y, u))
    above = float(np.interp(top + 1.4e-3, y, u))
    inside = u[y < top]
    assert 0.15 < clear < 0.25
    assert above > 0.3 * clear
    assert inside.min() > -0.03 * clear
    y3, u3, top3, _ = _fixed_bed_patch(3.0e-3)
    assert float(np.interp(top3 + 1.4e-3, y3, u3)) < 0.1 * clear
    assert u3[y3 < top3].min() < -0.05 * clear
