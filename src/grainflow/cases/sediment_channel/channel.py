"""Open-channel sediment transport with CFD-DEM (dissertation chapters 4-5; issue 6).

The ``[sediment]`` table of a coupled case (``cases.coupled_config.SedimentConfig``) makes it a
sediment channel: x streamwise (periodic), y vertical (no-slip bed, free-slip top), z
spanwise (periodic). With ``case = 1..10`` (``CASES``, the dissertation's table 4.1) or an
explicit ``friction_velocity`` u_tau the builder (``resolve_config``) derives, without
writing them back into the configuration:

* the mean pressure gradient ``fluid.body_force = [rho u_tau^2 / H, 0, 0]`` [N/m^3] that
  balances the wall shear stress ``rho u_tau^2`` of a channel of depth H at steady state
  (the particles' drag is part of that wall stress once a bed is present);
* the initial fluid velocity ``initial_velocity_factor u_tau`` along x (16 u_tau in the
  dissertation), with ``fluid.initial_perturbation`` for the seeded perturbations;
* the count of the first ``[[particles.insert]]`` table (the bed): 115,728 (cases 1-5,
  bedload) or 330,028 (6-10, suspended), or ``sediment.bed_particles``.
* with ``bed = "poured"``: that table placed at random (``method = "random"``) in a loose
  layer of solids fraction ``POUR_PACKING`` over its footprint, ``bed_solid_depth /
  POUR_PACKING`` deep from its lower face; the builder then lets it settle under buoyant
  gravity ``g (1 - rho_f / rho_p)`` with the DEM alone for ``pour_time`` and starts the run
  from that bed at rest (``pour_bed``) - the dissertation poured and settled its bed before
  the flow started.

Diagnostics (models.md 5; ``ChannelDiagnostics``, columns in ``timeseries.csv``):

* ``u_b``: bulk velocity, the volume mean of the superficial streamwise velocity over the
  whole channel (bed included) [m/s];
* ``q_star``: Einstein number ``q / sqrt((s - 1) g d^3)`` with the volumetric flux per unit
  width ``q = sum_p V_p v_x,p / (L_x L_z)`` [m^2/s] and d the original particle diameter
  (parcels carry n_p original volumes, so q does not change with the parcel factor);
* ``C_f``: friction coefficient ``(u_tau / u_b)^2`` (models.md 5, ``physics.sediment
  .friction_factor``; some texts carry a factor 2, 2 (u_tau/u_b)^2 = tau_w / (rho u_b^2 / 2)).
* with ``probe_points``: per probe i the quadrant-probe record of
  ``cases.sediment_channel.quadrant`` (``probe<i>_u``, ``_v``, ``_u_plane``, ``_v_plane``,
  ``_flux``, ``_particles``), so the quadrant analysis of table 4.4 can take any window of the run
  (``python -m grainflow.cases.sediment_channel.quadrant RUN_DIR --recorded I --between A,B``).

``slab_profiles`` gives the solids fraction and the solids velocity in horizontal slabs one
particle diameter thick (dissertation figs. 4.8-4.9), with the exact sphere-slab volumes.
"""

from __future__ import annotations

import copy
import math

import numpy as np

from grainflow.config import ConfigError
from grainflow.cases.sediment_channel.quadrant import QuadrantProbe, recorded_columns
from grainflow.dem.insertion import vertical_axis
from grainflow.physics.sediment import shields_parameter

#: water near 25 C and the channel depth of the dissertation's runs (sediment_cases.csv)
NU_WATER = 8.9e-7  # m^2/s
CHANNEL_HEIGHT = 0.04  # m
BEDLOAD_PARTICLES = 115_728
SUSPENDED_PARTICLES = 330_028

#: case -> (regime, Re_tau); u_tau = Re_tau nu / H. (The u_tau column of sediment_cases.csv
#: is shifted by one row for cases 6-9; Re_tau and the Shields column agree with each other.)
CASE_TABLE = {1: ("bedload", 584), 2: ("bedload", 998), 3: ("bedload", 1346),
              4: ("bedload", 1762), 5: ("bedload", 2170), 6: ("suspended", 3382),
              7: ("suspended", 3754), 8: ("suspended", 4240), 9: ("suspended", 4680),
              10: ("suspended", 5080)}
#: the Shields numbers of the table (for checks): u_tau^2 / ((2650/1000 - 1) g d)
CASE_SHIELDS = {1: 0.0209, 2: 0.061, 3: 0.111, 4: 0.19, 5: 0.288, 6: 0.7, 7: 0.862, 8: 1.1,
                9: 1.34, 10: 1.58}

COLUMNS = ("u_b", "q_star", "C_f")


def case_friction_velocity(case):
    """u_tau [m/s] of case 1..10: ``Re_tau nu / H``."""
    if case not in CASE_TABLE:
        raise ConfigError(f"sediment.case = {case!r}: allowed 1..10 (0 = no table case)")
    return CASE_TABLE[case][1] * NU_WATER / CHANNEL_HEIGHT


def case_bed_particles(case):
    """Number of particles of case 1..10 (bedload 115,728, suspended 330,028)."""
    return BEDLOAD_PARTICLES if CASE_TABLE[case][0] == "bedload" else SUSPENDED_PARTICLES


def friction_velocity(config):
    """u_tau [m/s] of a config's ``[sediment]`` table (None when it sets none)."""
    s = config.sediment
    if s is None:
        return None
    if s.friction_velocity is not None:
        return float(s.friction_velocity)
    return case_friction_velocity(s.case) if s.case else None


def channel_height(config):
    s = config.sediment
    if s is not None and s.height is not None:
        return float(s.height)
    return float(config.domain.upper[1] - config.domain.lower[1])


def check_sediment_config(config):
    """Cross checks of ``[sediment]`` (called by ``check_coupled_consistency``)."""
    s = config.sediment
    f = config.fluid
    if s.case:
        case_friction_velocity(s.case)
    if not config.domain.periodic[0]:
        raise ConfigError("sediment: the channel needs a periodic x axis "
                          "(domain.periodic[0] = true)")
    u_tau = friction_velocity(config)
    if u_tau is not None:
        if any(v != 0.0 for v in f.body_force):
            raise ConfigError(f"fluid.body_force = {f.body_force} N/m^3: the [sediment] table "
                              f"sets the driving pressure gradient rho u_tau^2 / H; leave "
                              f"fluid.body_force unset (or set sediment.case = 0 without "
                              f"sediment.friction_velocity)")
        if s.initial_velocity_factor > 0.0 and f.initial_velocity is not None:
            raise ConfigError(f"fluid.initial_velocity = {f.initial_velocity} m/s: the "
                              f"[sediment] table sets it to initial_velocity_factor u_tau; "
                              f"unset it or set sediment.initial_velocity_factor = 0")
    if (s.case or s.bed_particles is not None) and not config.particles.insert:
        raise ConfigError("sediment: the bed count applies to particles.insert[0]; add a "
                          "[[particles.insert]] table")
    lo, hi = config.domain.lower, config.domain.upper
    for i, point in enumerate(s.probe_points):
        if len(point) != 3 or not all(lo[a] <= point[a] <= hi[a] for a in range(3)):
            raise ConfigError(f"sediment.probe_points[{i}] = {point} m: expected [x, y, z] "
                              f"inside the domain {list(lo)} .. {list(hi)} m")
    if len(s.probe_flux_box) != 3 or min(s.probe_flux_box) <= 0.0:
        raise ConfigError(f"sediment.probe_flux_box = {s.probe_flux_box} m: expected three "
                          f"positive edge lengths [x, y, z]")


def resolve_config(config):
    """A copy of ``config`` with the derived sediment and parcel values (module docstring;
    ``coupling.parcel_factor``: counts / l^3, diameters x l, stiffness x l^3) for the
    builder; the config itself is left alone (its TOML stays rerunnable)."""
    out = copy.deepcopy(config)
    s = out.sediment
    if s is not None:
        u_tau = friction_velocity(out)
        if u_tau is not None:
            out.fluid.body_force = [out.fluid.density * u_tau ** 2 / channel_height(out),
                                    0.0, 0.0]
            if s.initial_velocity_factor > 0.0:
                out.fluid.initial_velocity = [s.initial_velocity_factor * u_tau, 0.0, 0.0]
        if s.bed_particles is not None:
            out.particles.insert[0].count = int(s.bed_particles)
        elif s.case:
            out.particles.insert[0].count = case_bed_particles(s.case)
        if s.bed == "poured" and out.particles.insert:
            _loose_layer(out)
    lam = float(out.coupling.parcel_factor)
    if lam != 1.0:
        n_p = lam ** 3
        for ins in out.particles.insert:
            if ins.count:
                ins.count = max(1, int(round(ins.count / n_p)))
            ins.diameter *= lam
            if ins.diameter_max is not None:
                ins.diameter_max *= lam
        c = out.contact
        c.normal_stiffness *= n_p
        if c.tangential_stiffness is not None:
            c.tangential_stiffness *= n_p
        for pair in c.pairs:
            if pair.normal_stiffness is not None:
                pair.normal_stiffness *= n_p
            if pair.tangential_stiffness is not None:
                pair.tangential_stiffness *= n_p
    return out


#: random loose packing used to turn the bed's solid volume into a depth
BED_PACKING = 0.6
#: beds thinner than this many particle (parcel) diameters slide as a whole on the floor
#: (7ccabca, particle grid of 3 original diameters: a parcel bed 0.9 parcel diameters
#: deep slid at 0.18 m/s, one 1.75 deep moved its floor layer at under 1 mm/s; the runs of
#: 2026-12-20, on 3 parcel diameters, had the 1.75 deep bed creep at 12 mm/s and set the
#: bound at 3)
MIN_BED_DIAMETERS = 1.5
#: solids fraction of the loose random layer a poured bed starts from (random sequential
#: placement jams near 0.38 and fails to place the last of many grains from about 0.25)
POUR_PACKING = 0.2


def _solid_volume(insert):
    """Solid volume of an insert table's spheres, ``N pi D^3 / 6`` [m^3]."""
    return insert.count * math.pi / 6.0 * insert.diameter ** 3


def _loose_layer(config):
    """Turn ``particles.insert[0]`` of ``config`` (in place, original particles) into the
    loose random layer of a poured bed (module docstring)."""
    ins = config.particles.insert[0]
    axis = vertical_axis(config.gravity)
    lo = np.array(ins.region_lower if ins.region_lower is not None else config.domain.lower,
                  float)
    hi = np.array(ins.region_upper if ins.region_upper is not None else config.domain.upper,
                  float)
    footprint = float(np.prod(np.delete(hi - lo, axis)))
    solid = _solid_volume(ins)
    # the centres keep a radius from each face: one diameter more for the same fraction
    top = lo[axis] + solid / footprint / POUR_PACKING + ins.diameter
    if top > config.domain.upper[axis]:
        raise ConfigError(f"sediment.bed = 'poured': the loose layer of "
                          f"{ins.count} particles at solids fraction {POUR_PACKING} would "
                          f"reach {top:.4g} m, above the domain's top "
                          f"{config.domain.upper[axis]:.4g} m: use bed = 'lattice' or a taller "
                          f"domain")
    hi[axis] = top
    ins.method = "random"
    ins.region_lower, ins.region_upper = lo.tolist(), hi.tolist()


def pour_bed(dem, duration, fluid_density, stream=None):
    """Let the particles of ``dem`` settle for ``duration`` [s] with the DEM alone under
    buoyant gravity ``g (1 - rho_f / rho_p)`` (``rho_p`` the mean particle density), then
    put them at rest and set the DEM clock back to zero. ``stream``: progress lines (every
    tenth of the steps) go there.

    Returns
    -------
    dict
        ``steps``; ``max_speed`` and ``kinetic_energy`` [m/s, J] just before the particles
        were put at rest (how settled the bed was); ``bed_top`` [m], the highest particle top
        along gravity.
    """
    p = dem.particles
    gravity = dem.gravity.copy()
    rho_p = float(np.sum(p.mass) / np.sum(particle_volumes(p)))
    dem.gravity = gravity * (1.0 - fluid_density / rho_p)
    steps = int(math.ceil(duration / dem.dt - 1e-9))
    every = max(1, steps // 10)
    try:
        for i in range(steps):
            dem.step()
            if stream is not None and (i + 1) % every == 0 and i + 1 < steps:
                print(f"pouring the bed: t = {dem.time:.3g}/{duration:.3g} s "
                      f"({100 * (i + 1) // steps} %)", file=stream, flush=True)
    finally:
        dem.gravity = gravity
    speed = np.sqrt(np.sum(p.velocity ** 2, axis=1))
    kinetic = 0.5 * float(np.sum(p.mass * speed ** 2))
    p.velocity[...] = 0.0
    p.angular_velocity[...] = 0.0
    dem.step_count, dem.time = 0, 0.0
    axis = vertical_axis(gravity)
    if gravity[axis] <= 0.0:  # the bed's top: the highest particle top against gravity
        top = float(np.max(p.position[:, axis] + p.radius))
    else:
        top = float(np.min(p.position[:, axis] - p.radius))
    return {"steps": steps, "max_speed": float(speed.max()) if speed.size else 0.0,
            "kinetic_energy": kinetic, "bed_top": top}


def _bed_solid_depth_and_diameter(config):
    ins = resolve_config(config).particles.insert[0]
    lo, hi = config.domain.lower, config.domain.upper
    depth = _solid_volume(ins) / ((hi[0] - lo[0]) * (hi[2] - lo[2]))
    return depth, ins.diameter


def bed_solid_depth(config):
    """Solid volume of the bed (``particles.insert[0]``, resolved count and diameter) per
    unit bed area, ``N pi D^3 / 6 / (L_x L_z)`` [m]: the same for grains and their parcels."""
    return _bed_solid_depth_and_diameter(config)[0]


def bed_depth_in_diameters(config):
    """Depth of the bed in its own particle diameters, ``bed_solid_depth / BED_PACKING / D``
    (a parcel of factor l has l^3 fewer members of l times the diameter, so the bed is l times
    fewer parcel diameters deep than grain diameters)."""
    depth, diameter = _bed_solid_depth_and_diameter(config)
    return depth / BED_PACKING / diameter


def bed_depth_advice(config):
    """Warnings (strings) about a bed too thin for its particle size (empty when fine)."""
    if config.sediment is None or not config.particles.insert:
        return []
    n = bed_depth_in_diameters(config)
    if n >= MIN_BED_DIAMETERS or n == 0.0:  # deep enough, or no bed at all
        return []
    lam = float(config.coupling.parcel_factor)
    what = "parcel" if lam != 1.0 else "particle"
    return [f"sediment bed: {n:.2f} {what} diameters deep (solid volume over the bed area at "
            f"packing {BED_PACKING}); a bed thinner than {MIN_BED_DIAMETERS:g} diameters "
            f"slides as a whole on the floor (scaled-down channel, l = 2, tau* = 0.31: a bed "
            f"0.9 parcel diameters deep slid at 0.18 m/s and carried 1.75 x the q* of its "
            f"grains, docs/cases/sediment-channel.md); raise sediment.bed_particles by "
            f"x{MIN_BED_DIAMETERS / n:.2g} or more"]


# ---------------------------------------------------------------------- diagnostics
def particle_volumes(particles):
    return (4.0 / 3.0) * np.pi * particles.radius ** 3


def sediment_flux(particles, bed_area):
    """Volumetric particle flux per unit width ``sum V_p v_x / (L_x L_z)`` [m^2/s]."""
    return float(np.sum(particle_volumes(particles) * particles.velocity[:, 0]) / bed_area)


class ChannelDiagnostics:
    """Callable ``(model) -> {u_b, q_star, C_f}`` given to ``CoupledModel(extra_diagnostics=)``.

    Parameters
    ----------
    diameter : float
        Original particle diameter d [m] (not the parcel's).
    particle_density, fluid_density : float
        rho_p, rho_f [kg/m^3] (s = rho_p / rho_f).
    bed_area : float
        L_x L_z [m^2].
    friction_velocity : float or None
        u_tau [m/s] for C_f (NaN without it).
    gravity : float
        |g| [m/s^2].
    probes : sequence of cases.sediment_channel.quadrant.QuadrantProbe, optional
        Quadrant probes sampled with the other columns (``sediment.probe_points``): probe i
        adds ``cases.sediment_channel.quadrant.recorded_columns(i)``.
    """

    def __init__(self, diameter, particle_density, fluid_density, bed_area,
                 friction_velocity=None, gravity=9.81, probes=()):
        self.d = float(diameter)
        self.s = float(particle_density) / float(fluid_density)
        self.area = float(bed_area)
        self.u_tau = None if friction_velocity is None else float(friction_velocity)
        self.g = float(gravity)
        self.scale = math.sqrt((self.s - 1.0) * self.g * self.d ** 3)
        self.probes = list(probes)
        self.columns = COLUMNS + tuple(c for i in range(len(self.probes))
                                       for c in recorded_columns(i))

    def __call__(self, model):
        u_b = model.flow.bulk_velocity(0)
        q = model.global_sum(sediment_flux(model.dem.particles, self.area))  # every rank's
        cf = (self.u_tau / u_b) ** 2 if self.u_tau is not None and u_b != 0.0 else math.nan
        out = {"u_b": u_b, "q_star": q / self.scale, "C_f": cf}
        for i, probe in enumerate(self.probes):
            out.update(zip(recorded_columns(i), probe.sample(model)))
        return out


def channel_diagnostics(config):
    """The ``ChannelDiagnostics`` of a (checked) config with a ``[sediment]`` table."""
    d = config.particles.insert[0].diameter  # the original diameter (config, not resolved)
    mat = config.materials[[m.name for m in config.materials].index(
        config.particles.insert[0].material)] if config.particles.insert[0].material \
        else config.materials[0]
    lo, hi = np.asarray(config.domain.lower, float), np.asarray(config.domain.upper, float)
    probes = [QuadrantProbe(point, config.sediment.probe_flux_box)
              for point in config.sediment.probe_points]
    return ChannelDiagnostics(d, mat.density, config.fluid.density,
                              (hi[0] - lo[0]) * (hi[2] - lo[2]), friction_velocity(config),
                              float(np.linalg.norm(config.gravity)) or 9.81, probes)


def case_shields(config):
    """tau* of a config's u_tau for its particles (None without u_tau)."""
    u_tau = friction_velocity(config)
    if u_tau is None:
        return None
    dg = channel_diagnostics(config)
    return float(shields_parameter(u_tau, dg.d, dg.s, dg.g))


def _below(y, centre, radius):
    """Volume of spheres (centres ``centre``, radii ``radius``) below the plane at ``y``."""
    z = np.clip(y - centre, -radius, radius)
    return np.pi * (radius ** 2 * z - z ** 3 / 3.0 + 2.0 * radius ** 3 / 3.0)


def slab_profiles(position, velocity, radius, lower, upper, thickness, axis=1):
    """Solids fraction and solids velocity in slabs normal to ``axis``.

    Each sphere's volume is split exactly among the slabs it crosses; the solids fraction is
    the solid volume / slab volume, the solids velocity the volume-weighted mean particle
    velocity (NaN in empty slabs).

    Returns
    -------
    dict with ``centre`` (n,) [m], ``solids_fraction`` (n,) [-], ``velocity`` (n, 3) [m/s].
    """
    lower, upper = np.asarray(lower, float), np.asarray(upper, float)
    n = max(1, int(round((upper[axis] - lower[axis]) / thickness)))
    edges = lower[axis] + thickness * np.arange(n + 1)
    y = np.asarray(position, float)[:, axis]
    r = np.asarray(radius, float)
    cum = np.stack([_below(e, y, r) for e in edges])  # (n+1, N)
    part = np.diff(cum, axis=0)  # (n, N) volume of sphere j in slab i
    vol = np.sum(part, axis=1)
    area = np.prod([upper[b] - lower[b] for b in range(3) if b != axis])
    with np.errstate(invalid="ignore", divide="ignore"):
        vel = (part @ np.asarray(velocity, float)) / vol[:, None]
    vel[vol <= 0.0] = np.nan
    return {"centre": 0.5 * (edges[:-1] + edges[1:]), "solids_fraction": vol / (area * thickness),
            "velocity": vel}


def bed_top_height(centre, solids_fraction, threshold=0.3):
    """Top of the bed [m]: the first height, going up from the floor, where the slab solids
    fraction falls below ``threshold`` [-] (linear between slab centres; about half the
    packed fraction by default, so the bed-load layer above does not count).

    ``centre`` (n,) slab centres [m] and ``solids_fraction`` (n,) from :func:`slab_profiles`.
    Returns the lowest centre when no slab reaches the threshold, the highest when none falls
    below it."""
    centre = np.asarray(centre, float)
    phi = np.asarray(solids_fraction, float)
    dense = np.nonzero(phi >= threshold)[0]
    if dense.size == 0:
        return float(centre[0])
    first = int(dense[0])
    below = np.nonzero(phi[first:] < threshold)[0]
    if below.size == 0:
        return float(centre[-1])
    k = first + int(below[0])  # phi[k - 1] >= threshold > phi[k]
    w = (phi[k - 1] - threshold) / (phi[k - 1] - phi[k])
    return float(centre[k - 1] + w * (centre[k] - centre[k - 1]))


def floor_layer_motion(position, velocity, angular_velocity, radius, floor=0.0, axis=1,
                       flow_axis=0, touch=0.1):
    """Motion of the grains that rest on the channel floor: are they sliding or rolling?

    A grain touches the floor (the plane ``x_axis = floor``, normal ``n`` = +e_axis) when its
    gap ``x_axis - r - floor`` is below ``touch r``. The velocity of its contact point is
    ``v_c = v + w x (-r n)``; for the flow direction e_f this gives the slip
    ``v_c . e_f`` (for y up and x downstream ``v_x + w_z r``): zero for rolling without
    slip, ``v_x`` for sliding without rotation.

    Parameters
    ----------
    position, velocity, angular_velocity : (N, 3) ndarray  [m], [m/s], [1/s]
    radius : (N,) ndarray  [m]
    floor : float  floor position along ``axis`` [m]
    axis, flow_axis : int  floor normal and flow direction
    touch : float  contact gap bound as a fraction of the radius [-]

    Returns
    -------
    dict with ``count`` (grains on the floor), ``velocity`` (their mean velocity along the
    flow [m/s]), ``slip`` (mean contact-point slip along the flow [m/s]) and
    ``rolling_fraction`` ``1 - slip / velocity`` (1: pure rolling, 0: pure sliding; NaN when
    they do not move).
    """
    x = np.asarray(position, float)
    r = np.asarray(radius, float)
    on = x[:, axis] - r - float(floor) < touch * r
    n = np.zeros(3)
    n[axis] = 1.0
    v = np.asarray(velocity, float)[on]
    w = np.asarray(angular_velocity, float)[on]
    contact = v + np.cross(w, -r[on, None] * n[None, :])
    count = int(np.count_nonzero(on))
    if count == 0:
        return {"count": 0, "velocity": math.nan, "slip": math.nan,
                "rolling_fraction": math.nan}
    mean_v = float(np.mean(v[:, flow_axis]))
    slip = float(np.mean(contact[:, flow_axis]))
    return {"count": count, "velocity": mean_v, "slip": slip,
            "rolling_fraction": 1.0 - slip / mean_v if mean_v != 0.0 else math.nan}
