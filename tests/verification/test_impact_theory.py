"""Single impacts through the public API against the theory of elastic and damped contact.

Every reference is computed here, independently of the engine: the Hertz closed forms
(Johnson 1985, 11.1) and the 1-D Hertz ODE integrated by SciPy to 1e-12, the linear
oscillator in closed form, rigid-body impulse theory (Maw, Barber & Fawcett 1976) for gross
sliding, the tangential oscillator of a stuck contact for the stiffness ratio k_t/k_n, and
the tangential contact ODE of the incremental Mindlin law (docs/physics/contact.md).
Tolerances: the error was measured first (the value is stated beside each tolerance), the
tolerance set 3-10 x above it. ``validation/impact-theory/impact_theory.py`` runs the same
cases over finer sweeps and writes the figures and metrics.json.

Axes: the wall is the plane y = 0 (normal +y), a sphere above it; pairs collide along x.
"""

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from grainflow.dem.interactions import Material, PairParameters, pair_table
from grainflow.dem.model import DEMModel
from grainflow.dem.particles import Particles
from grainflow.dem.walls import PlaneWall

GLASS = Material("glass", 2500.0, 70e9, 0.25)
STEEL = Material("steel", 7800.0, 210e9, 0.30)
R_GLASS, R_STEEL = 1.0e-3, 1.5e-3
G = 9.81


# ---------------------------------------------------------------- references (independent)
def youngs_star(*pairs):
    """1/E* = sum (1 - nu^2)/E over the bodies ``(E, nu)`` (a rigid body adds nothing)."""
    return 1.0 / sum((1.0 - nu * nu) / e for e, nu in pairs)


def shear_star(*pairs):
    """1/G* = sum 2 (2 - nu)(1 + nu)/E over the bodies (Mindlin 1949)."""
    return 1.0 / sum(2.0 * (2.0 - nu) * (1.0 + nu) / e for e, nu in pairs)


def sphere_mass(radius, density):
    return density * 4.0 / 3.0 * math.pi * radius**3


def hertz_closed_forms(m_eff, r_eff, e_star, speed):
    """Elastic Hertz impact at approach speed v: ``(t_c, F_max, delta_max)``,
    delta_max = (15 m* v^2 / (16 E* sqrt(R*)))^(2/5), F_max = (4/3) E* sqrt(R*) delta_max^1.5,
    t_c = (4/5) B(2/5, 1/2) delta_max / v (Johnson 1985, eq. 11.24 and the integral of
    dt = d delta / sqrt(v^2 - (4/5) K delta^(5/2) / m*))."""
    delta_max = (15.0 * m_eff * speed**2 / (16.0 * e_star * math.sqrt(r_eff))) ** 0.4
    f_max = 4.0 / 3.0 * e_star * math.sqrt(r_eff) * delta_max**1.5
    beta_fn = math.gamma(0.4) * math.gamma(0.5) / math.gamma(0.9)
    return 0.8 * beta_fn * delta_max / speed, f_max, delta_max


def tsuji_beta(e):
    """beta of the Tsuji dashpot for restitution e (beta = -ln e / sqrt(ln^2 e + pi^2))."""
    if e >= 1.0:
        return 0.0
    return -math.log(e) / math.sqrt(math.log(e) ** 2 + math.pi**2)


def hertz_ode(m_eff, r_eff, e_star, speed, e=1.0):
    """The Hertz-Tsuji impact m* delta'' = -K delta^1.5 - sqrt(5) beta sqrt(K m*)
    delta^(1/4) delta' (K = (4/3) E* sqrt(R*)), delta(0) = 0, delta'(0) = v, integrated
    with DOP853 to rtol 1e-12 until the overlap returns to zero. Returns a dict: ``force(t)``
    [N] and ``overlap(t)`` [m] (dense output), ``duration`` [s], ``restitution``."""
    k = 4.0 / 3.0 * e_star * math.sqrt(r_eff)
    c = math.sqrt(5.0) * tsuji_beta(e) * math.sqrt(k * m_eff)

    def rate(t, y):
        x = max(y[0], 0.0)
        return [y[1], -(k * x**1.5 + c * x**0.25 * y[1]) / m_eff]

    def end(t, y):
        return y[0]
    end.terminal, end.direction = True, -1
    t_elastic = hertz_closed_forms(m_eff, r_eff, e_star, speed)[0]
    out = solve_ivp(rate, (0.0, 10.0 * t_elastic), [0.0, speed], method="DOP853", rtol=1e-12,
                    atol=1e-20, events=end, dense_output=True, first_step=1e-4 * t_elastic)
    duration = float(out.t_events[0][0])

    def overlap(t):
        return np.maximum(out.sol(np.clip(t, 0.0, duration))[0], 0.0)

    def force(t):
        y = out.sol(np.clip(t, 0.0, duration))
        x = np.maximum(y[0], 0.0)
        return np.where((t >= 0.0) & (t <= duration), k * x**1.5 + c * x**0.25 * y[1], 0.0)

    return {"force": force, "overlap": overlap, "duration": duration,
            "restitution": -float(out.y_events[0][0][1]) / speed}


# ---------------------------------------------------------------- driving the engine
def build(position, radius, density, material, velocity, materials, dt, normal="hertz",
          tangential="A-limited", walls=(), angular_velocity=None, stiffness=1e4,
          tangential_stiffness=None, restitution=1.0, friction=0.0, tangential_damping_ratio=None,
          clip=False, gravity=(0.0, 0.0, 0.0), reach=0.02):
    """A DEMModel of a few spheres through the public constructors (one PairParameters for
    every material pair)."""
    particles = Particles.from_spheres(np.asarray(position, float), radius, density,
                                       material=material, velocity=velocity,
                                       angular_velocity=angular_velocity)
    kt = stiffness if tangential_stiffness is None else tangential_stiffness
    params = PairParameters(stiffness, kt, restitution, friction,
                            tangential_damping_ratio=tangential_damping_ratio)
    table = pair_table(materials, lambda i, j: params)
    return DEMModel(particles, table, list(walls), (-reach,) * 3, (reach,) * 3, [False] * 3,
                    gravity, dt, normal_model=normal, tangential_model=tangential,
                    clip_normal_force=clip)


def rigid_floor():
    return PlaneWall((0.0, 0.0, 0.0), (0.0, 1.0, 0.0), material=0, rigid=True)


def run_contact(model, overlap_of, max_steps=400000):
    """Step through one contact. Returns ``(t, overlap, force)`` at every step from the one
    before the first touch to the first one after the contact (``t`` the model time,
    ``overlap`` of ``overlap_of(model)``, ``force`` the normal force on particle 0 along the
    wall normal / the pair's line, from ``model.force`` with no gravity)."""
    times, overlaps, forces = [], [], []
    touched = False
    for _ in range(max_steps):
        times.append(model.time)
        overlaps.append(overlap_of(model))
        forces.append(float(model.force[0, 1] if model.walls else -model.force[0, 0]))
        model.step()
        if model.max_overlap[0] > 0.0:
            touched = True
        elif touched:
            times.append(model.time)
            overlaps.append(overlap_of(model))
            forces.append(float(model.force[0, 1] if model.walls else -model.force[0, 0]))
            return np.array(times), np.array(overlaps), np.array(forces)
    raise AssertionError("the contact did not end")


def wall_overlap(model):
    return model.particles.radius[0] - model.particles.position[0, 1]


def pair_overlap(model):
    p = model.particles
    return p.radius[0] + p.radius[1] - float(np.linalg.norm(p.position[1] - p.position[0]))


def crossing_times(t, overlap):
    """First touch and separation [s], the overlap's zero crossings interpolated linearly."""
    inside = np.nonzero(overlap > 0.0)[0]
    a, b = inside[0], inside[-1]
    t_in = t[a - 1] + (t[a] - t[a - 1]) * overlap[a - 1] / (overlap[a - 1] - overlap[a])
    t_out = t[b] + (t[b + 1] - t[b]) * overlap[b] / (overlap[b] - overlap[b + 1])
    return t_in, t_out


# ---------------------------------------------------------------- normal impact: the cases
def wall_impact(speed=1.0, steps=2000, e=1.0, normal="hertz", clip=False, stiffness=1e4):
    """Glass sphere (r = 1 mm) on a rigid wall at ``speed``; dt = (elastic t_c)/``steps``.
    Returns the record and the theory's parameters (m*, R*, E*, k)."""
    m = sphere_mass(R_GLASS, GLASS.density)
    e_star = youngs_star((GLASS.youngs_modulus, GLASS.poisson_ratio))
    k = 2.0 * stiffness  # rigid wall, linear law: the particle's own spring (two in series)
    t_c = (hertz_closed_forms(m, R_GLASS, e_star, speed)[0] if normal == "hertz"
           else math.pi * math.sqrt(m / k))
    dt = t_c / steps
    start = R_GLASS + 0.5 * speed * dt  # first touch half a step after t = 0
    model = build([[0.0, start, 0.0]], R_GLASS, GLASS.density, 0, [[0.0, -speed, 0.0]],
                  [GLASS], dt, normal=normal, walls=[rigid_floor()], restitution=e,
                  stiffness=stiffness, clip=clip)
    t, overlap, force = run_contact(model, wall_overlap)
    v_out = model.particles.velocity[0, 1]
    return {"t": t, "overlap": overlap, "force": force, "t_touch": 0.5 * dt, "dt": dt,
            "restitution": v_out / speed, "m_eff": m, "r_eff": R_GLASS, "e_star": e_star,
            "k": k, "speed": speed}


def pair_impact(speed=1.0, steps=2000, e=1.0, normal="hertz", clip=False, stiffness=1e4):
    """Glass sphere (r = 1 mm) moving +x against a steel sphere (r = 1.5 mm) moving -x at the
    relative approach ``speed``, in the centre-of-mass frame; dt = (elastic t_c)/``steps``.
    The linear law takes ``stiffness`` as the pair's k_n."""
    m1, m2 = sphere_mass(R_GLASS, GLASS.density), sphere_mass(R_STEEL, STEEL.density)
    m_eff = m1 * m2 / (m1 + m2)
    r_eff = R_GLASS * R_STEEL / (R_GLASS + R_STEEL)
    e_star = youngs_star((GLASS.youngs_modulus, GLASS.poisson_ratio),
                         (STEEL.youngs_modulus, STEEL.poisson_ratio))
    t_c = (hertz_closed_forms(m_eff, r_eff, e_star, speed)[0] if normal == "hertz"
           else math.pi * math.sqrt(m_eff / stiffness))
    dt = t_c / steps
    v1, v2 = speed * m2 / (m1 + m2), -speed * m1 / (m1 + m2)
    gap = 0.5 * speed * dt
    model = build([[0.0, 0.0, 0.0], [R_GLASS + R_STEEL + gap, 0.0, 0.0]], [R_GLASS, R_STEEL],
                  [GLASS.density, STEEL.density], [0, 1], [[v1, 0, 0], [v2, 0, 0]],
                  [GLASS, STEEL], dt, normal=normal, restitution=e, stiffness=stiffness,
                  clip=clip)
    t, overlap, force = run_contact(model, pair_overlap)
    v = model.particles.velocity[:, 0]
    return {"t": t, "overlap": overlap, "force": force, "t_touch": 0.5 * dt, "dt": dt,
            "restitution": (v[1] - v[0]) / speed, "m_eff": m_eff, "r_eff": r_eff,
            "e_star": e_star, "k": stiffness, "speed": speed,
            "momentum": m1 * v[0] + m2 * v[1], "momentum_scale": m_eff * speed}


def hertz_errors(record, e=1.0):
    """Relative errors of the engine's impact against the Hertz closed forms (elastic) and
    the integrated ODE: contact time, peak force, peak overlap, and the force-time curve
    (max over the steps of |F - F_ode(t)| / F_max)."""
    ode = hertz_ode(record["m_eff"], record["r_eff"], record["e_star"], record["speed"], e)
    t_c, f_max, delta_max = hertz_closed_forms(record["m_eff"], record["r_eff"],
                                               record["e_star"], record["speed"])
    t_in, t_out = crossing_times(record["t"], record["overlap"])
    tau = record["t"] - record["t_touch"]
    ode_force = ode["force"](tau)
    peak = float(ode_force.max()) if e < 1.0 else f_max
    errors = {"contact_time": (t_out - t_in) / ode["duration"] - 1.0,
              "touch_time": (t_in - record["t_touch"]) / ode["duration"],
              "force_curve": float(np.max(np.abs(record["force"] - ode_force))) / peak,
              "ode_contact_time_vs_closed_form": ode["duration"] / t_c - 1.0 if e >= 1.0
              else math.nan}
    if e >= 1.0:
        errors["peak_force"] = record["force"].max() / f_max - 1.0
        errors["peak_overlap"] = record["overlap"].max() / delta_max - 1.0
    else:
        errors["peak_force"] = record["force"].max() / peak - 1.0
        errors["peak_overlap"] = (record["overlap"].max()
                                  / float(ode["overlap"](tau).max()) - 1.0)
        errors["restitution"] = record["restitution"] / ode["restitution"] - 1.0
    return errors


# ---------------------------------------------------------------- normal impact: the tests
# measured relative errors at dt = t_c/2000 (second order in dt); tolerances below
# (the measured values in the tests)
WALL_HERTZ_TOLERANCE = {"contact_time": 1e-6, "peak_force": 2e-6, "peak_overlap": 1.5e-6,
                        "force_curve": 2e-6, "touch_time": 1e-12}


def test_hertz_sphere_on_a_rigid_wall():
    record = wall_impact()
    err = hertz_errors(record)
    # the ODE against the closed form (both references): measured 2.3e-13
    assert abs(err["ode_contact_time_vs_closed_form"]) < 1e-12
    # measured: contact time -1.3e-7 (tolerance 7.7 x), peak force -3.4e-7 (5.9 x), peak
    # overlap -2.3e-7 (6.6 x), force curve 2.9e-7 of F_max (7 x), first touch at the
    # exact time (0 to round-off; tolerance 1e-12 of t_c)
    for key, tolerance in WALL_HERTZ_TOLERANCE.items():
        assert abs(err[key]) < tolerance, (key, err[key])
    assert record["restitution"] == pytest.approx(1.0, abs=1e-11)  # measured -2.3e-12


def test_hertz_spheres_of_different_size_and_material():
    # glass r = 1 mm on steel r = 1.5 mm: m*, R*, E* of both bodies
    record = pair_impact()
    err = hertz_errors(record)
    # measured: the wall's figures to two digits (the same dimensionless impact): contact
    # time -1.3e-7, peak force -3.4e-7, peak overlap -2.3e-7, force curve 2.9e-7
    for key, tolerance in WALL_HERTZ_TOLERANCE.items():
        assert abs(err[key]) < tolerance, (key, err[key])
    assert record["restitution"] == pytest.approx(1.0, abs=5e-12)  # measured 7.2e-13
    # total momentum (zero in the centre-of-mass frame): measured 3.4e-15 m* v
    assert abs(record["momentum"]) < 3e-14 * record["momentum_scale"]


def test_hertz_impact_error_is_second_order_in_dt():
    # the force curve's error falls 4x per halving of dt (a test that would catch a first-
    # order slip in the contact kinematics); measured 1.82e-5 at t_c/250, 4.55e-6 at t_c/500
    # (ratio 4.00), 1.14e-6 at t_c/1000
    coarse = hertz_errors(wall_impact(steps=250))["force_curve"]
    fine = hertz_errors(wall_impact(steps=500))["force_curve"]
    assert 3.5 < coarse / fine < 4.5


# ---------------------------------------------------------------- restitution
def linear_oscillator(m_eff, k, speed, e):
    """Damped linear impact in closed form: zeta = -ln e / sqrt(pi^2 + ln^2 e) (from
    e = exp(-zeta pi / sqrt(1 - zeta^2))), delta(t) = v/omega_d exp(-zeta omega t)
    sin(omega_d t), F = k delta + 2 zeta sqrt(m* k) delta', contact time pi/omega_d."""
    zeta = 0.0 if e >= 1.0 else -math.log(e) / math.sqrt(math.pi**2 + math.log(e) ** 2)
    omega = math.sqrt(k / m_eff)
    omega_d = omega * math.sqrt(1.0 - zeta * zeta)
    duration = math.pi / omega_d

    def force(t):
        tt = np.clip(t, 0.0, duration)
        decay = np.exp(-zeta * omega * tt)
        delta = speed / omega_d * decay * np.sin(omega_d * tt)
        rate = speed * decay * (np.cos(omega_d * tt) - zeta * omega / omega_d
                                * np.sin(omega_d * tt))
        return np.where((t >= 0) & (t <= duration),
                        k * delta + 2.0 * zeta * math.sqrt(m_eff * k) * rate, 0.0)
    return {"force": force, "duration": duration}


def restitution_errors(record, e, normal):
    """Relative errors of restitution and contact time and the force-time curve's error
    (of the peak force) against the damped theory (closed form for the linear law, the
    integrated Hertz-Tsuji ODE for Hertz)."""
    if normal == "hertz":
        ref = hertz_ode(record["m_eff"], record["r_eff"], record["e_star"], record["speed"], e)
        assert ref["restitution"] == pytest.approx(e, rel=1e-9)  # Tsuji's beta(e) is exact
    else:
        ref = linear_oscillator(record["m_eff"], record["k"], record["speed"], e)
    tau = record["t"] - record["t_touch"]
    expected = ref["force"](tau)
    t_in, t_out = crossing_times(record["t"], record["overlap"])
    # the curve where both are in contact, a step away from the ends (the damped linear force
    # jumps there, by eta v at the touch)
    inner = (tau > record["dt"]) & (tau < ref["duration"] - record["dt"])
    return {"restitution": record["restitution"] / e - 1.0,
            "contact_time": (t_out - t_in) / ref["duration"] - 1.0,
            "force_curve": float(np.max(np.abs(record["force"] - expected)[inner]))
            / float(expected.max())}


RESTITUTIONS = [0.1, 0.3, 0.5, 0.7, 0.9, 1.0]
#: measured relative errors (restitution, contact time, force-time curve of the peak force)
#: at dt = t_c/1000 and 0.5 m/s, the same for the sphere on the rigid wall and the glass-steel
#: pair to two digits; first order in dt (the step in which the contact ends). Every
#: tolerance is 5 x the measured value (10 x where the error is round-off, e = 1).
RESTITUTION_MEASURED = {
    ("linear", 0.1): (2.2e-3, 4.3e-4, 1.9e-3), ("linear", 0.3): (1.4e-4, 4.8e-4, 9.7e-4),
    ("linear", 0.5): (6.3e-4, 3.3e-4, 7.1e-4), ("linear", 0.7): (1.2e-4, 1.8e-4, 4.8e-4),
    ("linear", 0.9): (1.2e-4, 5.4e-5, 1.7e-4), ("linear", 1.0): (9.0e-13, 4.2e-7, 1.3e-6),
    ("hertz", 0.1): (2.3e-3, 1.1e-4, 1.2e-3), ("hertz", 0.3): (5.0e-4, 3.4e-4, 4.7e-3),
    ("hertz", 0.5): (2.2e-4, 2.6e-4, 2.6e-3), ("hertz", 0.7): (9.2e-5, 1.5e-4, 1.3e-3),
    ("hertz", 0.9): (9.8e-6, 4.7e-5, 1.2e-4), ("hertz", 1.0): (2.9e-11, 5.1e-7, 1.2e-6)}
#: the clipped normal force (contact.clip_normal_force, damping recalibrated for the clip):
#: measured relative error of the restitution at the same dt, wall and pair alike
CLIPPED_MEASURED = {("linear", 0.1): 2.9e-3, ("linear", 0.3): 7.4e-4, ("linear", 0.5): 2.5e-4,
                    ("linear", 0.7): 6.4e-5, ("linear", 0.9): 6.0e-6,
                    ("hertz", 0.1): 2.3e-3, ("hertz", 0.3): 6.6e-4, ("hertz", 0.5): 2.3e-4,
                    ("hertz", 0.7): 6.6e-5, ("hertz", 0.9): 8.0e-6}


@pytest.mark.parametrize("impact", ["wall", "pair"])
@pytest.mark.parametrize("normal", ["linear", "hertz"])
@pytest.mark.parametrize("e", RESTITUTIONS)
def test_restitution_is_recovered(impact, normal, e):
    run = wall_impact if impact == "wall" else pair_impact
    record = run(speed=0.5, steps=1000, e=e, normal=normal)
    err = restitution_errors(record, e, normal)
    margin = 10.0 if e == 1.0 else 5.0
    for key, measured in zip(("restitution", "contact_time", "force_curve"),
                             RESTITUTION_MEASURED[normal, e]):
        assert abs(err[key]) < margin * measured, (key, err[key], measured)


@pytest.mark.parametrize("impact", ["wall", "pair"])
@pytest.mark.parametrize("normal", ["linear", "hertz"])
@pytest.mark.parametrize("e", RESTITUTIONS[:-1])
def test_clipped_restitution_is_recovered(impact, normal, e):
    run = wall_impact if impact == "wall" else pair_impact
    record = run(speed=0.5, steps=1000, e=e, normal=normal, clip=True)
    assert record["force"].min() >= 0.0  # never pulls
    assert abs(record["restitution"] / e - 1.0) < 5.0 * CLIPPED_MEASURED[normal, e]


# ---------------------------------------------------------------- oblique impact
def oblique_impact(theta_deg, normal, tangential, e=0.5, friction=0.1, clip=True, speed=1.0,
                   steps=1000, tangential_stiffness=None, tangential_damping_ratio=None):
    """Glass sphere on the rigid floor at ``speed``, ``theta_deg`` from the normal, no spin;
    dt = (elastic normal t_c at V_n)/``steps``. Returns the state after the contact:
    normal restitution e' = v_y'/V_n, v_x', omega_z', contact-point velocity
    v_x' + R omega_z', the impulses per unit mass (normal, tangential) and V_n, V_t."""
    theta = math.radians(theta_deg)
    vn, vt = speed * math.cos(theta), speed * math.sin(theta)
    m = sphere_mass(R_GLASS, GLASS.density)
    e_star = youngs_star((GLASS.youngs_modulus, GLASS.poisson_ratio))
    k = 1e4
    t_c = (hertz_closed_forms(m, R_GLASS, e_star, vn)[0] if normal == "hertz"
           else math.pi * math.sqrt(m / (2.0 * k)))
    dt = t_c / steps
    model = build([[0.0, R_GLASS + 0.5 * vn * dt, 0.0]], R_GLASS, GLASS.density, 0,
                  [[vt, -vn, 0.0]], [GLASS], dt, normal=normal, tangential=tangential,
                  walls=[rigid_floor()], stiffness=k, tangential_stiffness=tangential_stiffness,
                  restitution=e, friction=friction,
                  tangential_damping_ratio=tangential_damping_ratio, clip=clip)
    run_contact(model, wall_overlap)
    v, w = model.particles.velocity[0], model.particles.angular_velocity[0]
    return {"e": v[1] / vn, "vx": v[0], "wz": w[2], "contact_point": v[0] + R_GLASS * w[2],
            "impulse_n": v[1] + vn, "impulse_t": vt - v[0], "vn": vn, "vt": vt,
            "angle_deg": math.degrees(math.atan2(v[0], v[1]))}


def rigid_body_sliding(vn, vt, e, friction):
    """Rigid-body impulse theory of a sphere sliding throughout the contact (Maw, Barber &
    Fawcett 1976; Coulomb friction): J_n = (1 + e) m V_n, J_t = f J_n against the slip,
    v_x' = V_t - f (1 + e) V_n, omega_z' = -(5/2) f (1 + e) V_n / R (I = (2/5) m R^2),
    contact point V_t - (7/2) f (1 + e) V_n, rebound angle atan(v_x' / (e V_n))."""
    jt = friction * (1.0 + e) * vn
    vx = vt - jt
    return {"vx": vx, "wz": -2.5 * jt / R_GLASS, "contact_point": vt - 3.5 * jt,
            "angle_deg": math.degrees(math.atan2(vx, e * vn))}


def lever_arm_share(normal, vn, k_wall=2e4):
    """int delta F_n dt / (R J_n) of the elastic normal impact (J_n = 2 m V_n): the part of
    the friction impulse's moment that the shortened lever arm R - delta takes away from the
    rigid-body spin (closed form pi delta_max / (4 R) for the linear law; the Hertz ODE
    integrated by Simpson's rule over 4001 points)."""
    m = sphere_mass(R_GLASS, GLASS.density)
    if normal == "linear":
        return math.pi / 4.0 * vn * math.sqrt(m / k_wall) / R_GLASS
    e_star = youngs_star((GLASS.youngs_modulus, GLASS.poisson_ratio))
    ode = hertz_ode(m, R_GLASS, e_star, vn)
    t = np.linspace(0.0, ode["duration"], 4001)
    y = ode["overlap"](t) * ode["force"](t)
    h = t[1] - t[0]
    integral = h / 3.0 * (y[0] + y[-1] + 4.0 * y[1:-1:2].sum() + 2.0 * y[2:-1:2].sum())
    return integral / (R_GLASS * 2.0 * m * vn)


SLIDING_MODELS = [("linear", "A-limited"), ("linear", "B"), ("linear", "C"), ("linear", "D"),
                  ("hertz", "A-limited"), ("hertz", "B"), ("hertz", "C"), ("hertz", "D"),
                  ("hertz", "mindlin-incremental")]


@pytest.mark.parametrize("normal, tangential", SLIDING_MODELS)
@pytest.mark.parametrize("e", [0.5, 1.0])
def test_gross_sliding_against_rigid_body_impulse_theory(normal, tangential, e):
    theta, f = 60.0, 0.1
    # a constant k_t of the order of Mindlin's 8 G* a with Hertz (a soft 2e4 N/m spring cannot
    # reach f F_n within the 8 microsecond contact, and the sphere does not slide throughout)
    kt = 1e6 if normal == "hertz" and tangential in ("A-limited", "C") else None
    out = oblique_impact(theta, normal, tangential, e=e, friction=f, tangential_stiffness=kt)
    assert math.tan(math.radians(theta)) > 3.5 * f * (1.0 + e)  # slides throughout
    # the clipped normal force: the tangential impulse is f times the measured normal
    # impulse; measured 5e-15 - 4.2e-14 (round-off) for every model
    assert abs(out["impulse_t"] / (f * out["impulse_n"]) - 1.0) < 2e-13
    # the normal restitution: measured -2.4e-4 (linear), -2.3e-4 (Hertz) at e = 0.5 (first
    # order in dt), -9e-13 / -2.7e-11 at e = 1
    assert abs(out["e"] / e - 1.0) < (1.2e-3 if e < 1.0 else 2e-10)
    exact = rigid_body_sliding(out["vn"], out["vt"], out["e"], f)  # with the measured e'
    nominal = rigid_body_sliding(out["vn"], out["vt"], e, f)
    # tangential velocity and rebound angle: with e' to round-off (measured 3.9e-15 and
    # 1.8e-15), with the requested e to e's error (measured 7.6e-6 and 5.7e-5 at e = 0.5,
    # 1.8e-12 and 1.3e-11 at e = 1)
    assert out["vx"] == pytest.approx(exact["vx"], rel=2e-14)
    assert out["angle_deg"] == pytest.approx(exact["angle_deg"], rel=1e-14)
    assert out["vx"] == pytest.approx(nominal["vx"], rel=4e-5 if e < 1.0 else 1e-11)
    assert out["angle_deg"] == pytest.approx(nominal["angle_deg"],
                                             rel=3e-4 if e < 1.0 else 7e-11)
    # spin and contact-point velocity: the engine's lever arm is R - delta (the deformed
    # sphere), the theory's R. e = 1: corrected by the elastic theory's int delta F_n dt
    # (lever_arm_share: 9.0e-3 linear, 8.3e-4 Hertz of the spin), the rest measured 3.7e-9 /
    # 3.3e-10 of the spin and 1.8e-9 / 1.6e-10 of the contact point (linear / Hertz);
    # e = 0.5 (clipped, damped): against the rigid body, measured
    # -6.2e-3 / -6.8e-4 of the spin and 1.9e-3 / 2.2e-4 of the contact point (4 x margin)
    if e == 1.0:
        share = lever_arm_share(normal, out["vn"])
        spin = exact["wz"] * (1.0 - share)
        assert out["wz"] == pytest.approx(spin, rel=2e-8 if normal == "linear" else 2e-9)
        assert out["contact_point"] == pytest.approx(exact["vx"] + R_GLASS * spin,
                                                     rel=1e-8 if normal == "linear" else 1e-9)
    else:
        lever = 2.5e-2 if normal == "linear" else 2.8e-3
        assert out["wz"] == pytest.approx(exact["wz"], rel=lever)
        assert out["contact_point"] == pytest.approx(exact["contact_point"], rel=0.3 * lever)


# ---------------------------------------------------------------- no spurious tangential force
def resting_sphere(normal, tangential, normal_vector, velocity, spin, steps=2000):
    """A glass sphere resting at its equilibrium overlap on a rigid plane through the origin
    with unit normal ``normal_vector``, gravity along -n (linear: delta = m g / (2 k_n);
    Hertz: (m g / K)^(2/3)), given a velocity and spin; dt = 1/100 of the period of the
    normal oscillation about the equilibrium. Steps and returns the largest tangential
    contact force over m g, the final velocity and spin, the model."""
    n = np.asarray(normal_vector, float) / np.linalg.norm(normal_vector)
    m = sphere_mass(R_GLASS, GLASS.density)
    k = 1e4
    if normal == "linear":
        delta, stiffness = m * G / (2.0 * k), 2.0 * k
    else:
        big_k = 4.0 / 3.0 * youngs_star((GLASS.youngs_modulus, GLASS.poisson_ratio)) \
            * math.sqrt(R_GLASS)
        delta = (m * G / big_k) ** (2.0 / 3.0)
        stiffness = 1.5 * big_k * math.sqrt(delta)
    dt = 2.0 * math.pi * math.sqrt(m / stiffness) / 100.0
    centre = (R_GLASS - delta) * n
    model = build([centre], R_GLASS, GLASS.density, 0, [velocity], [GLASS], dt, normal=normal,
                  tangential=tangential, walls=[PlaneWall((0.0, 0.0, 0.0), tuple(n),
                                                          rigid=True)],
                  angular_velocity=[spin], stiffness=k, restitution=0.5, friction=0.5,
                  gravity=tuple(-G * n))
    worst = 0.0
    for _ in range(steps):
        model.step()
        force = model.force[0]
        worst = max(worst, float(np.linalg.norm(force - (force @ n) * n)))
    assert model.max_overlap[0] > 0.0  # still resting
    return worst / (m * G), model


TANGENTIAL_MODELS = ["A", "A-limited", "B", "C", "D", "mindlin-incremental"]
TILTED = (0.3, 1.0, -0.45)  # a plane normal off every axis


@pytest.mark.parametrize("normal", ["linear", "hertz"])
@pytest.mark.parametrize("tangential", TANGENTIAL_MODELS)
def test_spin_about_the_normal_gives_no_tangential_force(normal, tangential):
    # a sphere spinning about the normal of the plane it rests on (300 rad/s) has no
    # tangential velocity at the contact: no tangential force, no drift, the spin kept
    n = np.asarray(TILTED) / np.linalg.norm(TILTED)
    worst, model = resting_sphere(normal, tangential, TILTED, (0.0, 0.0, 0.0), 300.0 * n)
    p = model.particles
    drift = p.position[0] - (p.position[0] @ n) * n
    # measured over 2000 steps (every model, both laws): |F_t| <= 7.4e-13 m g (round-off of
    # the tilted normal), drift 2.5e-16 R, spin unchanged to the last bit
    assert worst < 5e-12
    assert np.linalg.norm(drift) < 2e-15 * R_GLASS
    assert np.linalg.norm(p.angular_velocity[0] - 300.0 * n) < 1e-15 * 300.0


@pytest.mark.parametrize("normal", ["linear", "hertz"])
@pytest.mark.parametrize("tangential", TANGENTIAL_MODELS)
def test_rolling_without_slip_gives_no_tangential_force(normal, tangential):
    # rolling on the tilted plane with omega = n x v / (R - delta) (the engine's lever arm,
    # the centre's distance from the plane): the contact point does not slip, so no
    # tangential force, and speed and spin are kept. With the lever arm R instead the slip
    # omega delta = 5e-7 m/s (linear) would load the spring.
    m = sphere_mass(R_GLASS, GLASS.density)
    speed = 0.1
    n = np.asarray(TILTED) / np.linalg.norm(TILTED)
    along = np.cross(n, (0.0, 0.0, 1.0))
    velocity = speed * along / np.linalg.norm(along)
    k = 1e4
    delta = (m * G / (2.0 * k) if normal == "linear" else
             (m * G / (4.0 / 3.0 * youngs_star((GLASS.youngs_modulus, GLASS.poisson_ratio))
                       * math.sqrt(R_GLASS))) ** (2.0 / 3.0))
    spin = np.cross(n, velocity) / (R_GLASS - delta)
    worst, model = resting_sphere(normal, tangential, TILTED, velocity, spin)
    p = model.particles
    # measured over 2000 steps: |F_t| <= 3.8e-12 m g, velocity changed by 4.7e-13 of itself
    # (the normal round-off vibration), spin by 5.5e-15
    assert worst < 2e-11
    assert np.linalg.norm(p.velocity[0] - velocity) < 3e-12 * speed
    assert np.linalg.norm(p.angular_velocity[0] - spin) < 3e-14 * np.linalg.norm(spin)


# ---------------------------------------------------------------- stiffness ratio k_t/k_n
def stuck_oscillator_ratio(ratio, zeta_t=0.0):
    """Rebound ratio of the contact-point tangential velocity of a sphere that sticks
    throughout an elastic linear impact: the contact point is an oscillator of mass
    m_t = m* / 3.5 (1/m_t = 1/m* + R^2/I for the wall, the same for a pair with each
    lever arm R_i) on the spring k_t, for the normal contact time pi sqrt(m*/k_n):
    v'/v = exp(-z w T) (cos(w_d T) - z / sqrt(1 - z^2) sin(w_d T)), w T = pi sqrt(3.5
    k_t/k_n), z = zeta_t sqrt(3.5) (the dashpot 2 zeta_t sqrt(m* k_t) on the mass m_t)."""
    wt = math.pi * math.sqrt(3.5 * ratio)
    z = zeta_t * math.sqrt(3.5)
    wd = wt * math.sqrt(1.0 - z * z)
    return math.exp(-z * wt) * (math.cos(wd) - z / math.sqrt(1.0 - z * z) * math.sin(wd))


def stuck_impact(ratio, impact="wall", tangential="A-limited", zeta_t=0.0, steps=2000,
                 speed=0.02):
    """Elastic linear impact (V_n = 0.02 m/s, contact-point V_t = 0.005 m/s, f = 1e3: no
    slip) with k_t = ratio k_n; the contact point's rebound ratio v_t'/v_t."""
    k = 1e4
    vn, vt = speed, 0.25 * speed
    if impact == "wall":
        m = sphere_mass(R_GLASS, GLASS.density)
        dt = math.pi * math.sqrt(m / (2.0 * k)) / steps
        model = build([[0.0, R_GLASS + 0.5 * vn * dt, 0.0]], R_GLASS, GLASS.density, 0,
                      [[vt, -vn, 0.0]], [GLASS], dt, normal="linear", tangential=tangential,
                      walls=[rigid_floor()], stiffness=k, tangential_stiffness=ratio * k,
                      friction=1e3, tangential_damping_ratio=zeta_t)
        run_contact(model, wall_overlap)
        p = model.particles
        return (p.velocity[0, 0] + R_GLASS * p.angular_velocity[0, 2]) / vt
    m1, m2 = sphere_mass(R_GLASS, GLASS.density), sphere_mass(R_STEEL, STEEL.density)
    dt = math.pi * math.sqrt(m1 * m2 / (m1 + m2) / k) / steps
    c1, c2 = m2 / (m1 + m2), -m1 / (m1 + m2)  # centre-of-mass frame
    model = build([[0.0, 0.0, 0.0], [R_GLASS + R_STEEL + 0.5 * vn * dt, 0.0, 0.0]],
                  [R_GLASS, R_STEEL], [GLASS.density, STEEL.density], [0, 1],
                  [[c1 * vn, c1 * vt, 0.0], [c2 * vn, c2 * vt, 0.0]], [GLASS, STEEL], dt,
                  normal="linear", tangential=tangential, stiffness=k,
                  tangential_stiffness=ratio * k, friction=1e3, tangential_damping_ratio=zeta_t)
    run_contact(model, pair_overlap)
    p = model.particles
    # contact-point velocity of 0 against 1 along y: v_y + omega_z x-lever (n = +x)
    slip = ((p.velocity[0, 1] + R_GLASS * p.angular_velocity[0, 2])
            - (p.velocity[1, 1] - R_STEEL * p.angular_velocity[1, 2]))
    return slip / vt


RATIOS = [0.1, 2.0 / 7.0, 0.5, 1.0, 2.0]
#: measured v_t'/v_t - theory at V_n = 2 mm/s, dt = t_c/4000 (first order in dt: twice that
#: at t_c/2000, from the steps in which the contact starts and ends, except at k_t/k_n = 2/7,
#: where omega_t = omega_n and cos(pi) is stationary in the phase; the rest there is the
#: lever arm R - delta, 10 x larger at V_n = 20 mm/s); tolerances 5 x these
STUCK_MEASURED = {"wall": (2.1e-4, 5.2e-5, 3.2e-4, 2.4e-4, 7.7e-4),
                  "pair": (1.7e-4, 6.0e-6, 3.9e-4, 3.1e-4, 7.6e-4)}


@pytest.mark.parametrize("impact", ["wall", "pair"])
@pytest.mark.parametrize("tangential", ["A", "A-limited"])
@pytest.mark.parametrize("ratio", RATIOS)
def test_stuck_contact_point_rebound_for_stiffness_ratios(impact, tangential, ratio):
    # v_t'/v_t = cos(pi sqrt(3.5 k_t/k_n)): -0.284, -1, -0.528, 0.919, -0.442 for the ratios
    out = stuck_impact(ratio, impact, tangential, speed=0.002, steps=4000)
    measured = STUCK_MEASURED[impact][RATIOS.index(ratio)]
    assert abs(out - stuck_oscillator_ratio(ratio)) < 5.0 * measured


@pytest.mark.parametrize("tangential", ["A", "A-limited"])
def test_stuck_contact_point_rebound_with_tangential_damping(tangential):
    # zeta_t = 0.05 and 0.2 (contact.tangential_damping_ratio) at k_t = k_n: 0.547 and 0.108;
    # measured errors 2.0e-4 and 7.0e-6 (tolerances 5 x)
    for zeta, measured in ((0.05, 2.0e-4), (0.2, 7.0e-6)):
        out = stuck_impact(1.0, "wall", tangential, zeta_t=zeta, speed=0.002, steps=4000)
        assert abs(out - stuck_oscillator_ratio(1.0, zeta)) < 5.0 * measured
    # and the default dashpot (alpha of e = 1, i.e. none) is the undamped oscillator
    assert stuck_impact(1.0, "wall", tangential, speed=0.002, steps=4000) == pytest.approx(
        stuck_oscillator_ratio(1.0), abs=5.0 * 2.4e-4)


# ---------------------------------------------------------------- stick regime: Maw et al.
#: the oblique elastic impact of the stick-regime tests: glass on the rigid wall, Hertz,
#: e = 1, f = 0.3, V_n = 0.2 m/s (delta_max/R = 4.4e-4)
MBF_FRICTION, MBF_SPEED = 0.3, 0.2


def mbf_chi():
    """k_t/k_n of the tangent stiffnesses, 8 G* a / (2 E* a) = 2 (1 - nu)/(2 - nu), the factor
    of Maw, Barber & Fawcett's normalised tangential velocity psi = chi u/(f V_n) (u the
    contact point's tangential velocity). In gross sliding at e = 1 psi drops by
    4 kappa = 7 chi (kappa = (1 + m R^2/I)(1 - nu)/(2 - nu) = 1.5 for nu = 0.25)."""
    nu = GLASS.poisson_ratio
    return 2.0 * (1.0 - nu) / (2.0 - nu)


def mindlin_ode_rebound(psi1, steps=40000, friction=MBF_FRICTION, speed=MBF_SPEED,
                        deformed_lever=True):
    """psi2 of the incremental Mindlin law for a sphere on a rigid wall, integrated here
    independently of the engine: the elastic Hertz normal history delta(t) from the ODE
    (``hertz_ode``), then on ``steps`` uniform steps of the contact time the centre velocity
    v, the spin w and the elastic tangential force F, with the lever arm l = R - delta of
    the deformed sphere (``deformed_lever``; else R)::

        m dv/dt = F,   I dw/dt = l F,   u = v + l w   (contact-point slip),
        dF/dt = -8 G* sqrt(R delta) u + min(0, delta'/(2 delta)) F,   |F| <= f F_n

    (a kick-drift-kick split: the unloading factor as the ratio of contact radii over the
    step, the Coulomb bound as a projection). psi2 = chi (v + R w)/(f V_n) after the
    contact. ``friction = inf``: the no-slip theory (psi2/psi1 returned as the second
    value in every case)."""
    m = sphere_mass(R_GLASS, GLASS.density)
    inertia = 0.4 * m * R_GLASS**2
    e_star = youngs_star((GLASS.youngs_modulus, GLASS.poisson_ratio))
    g_star = shear_star((GLASS.youngs_modulus, GLASS.poisson_ratio))
    ode = hertz_ode(m, R_GLASS, e_star, speed)
    chi = mbf_chi()
    scale = 1.0 if math.isinf(friction) else friction
    v = psi1 * scale * speed / chi
    u0, w = v, 0.0
    h = ode["duration"] / steps
    t_end = (np.arange(steps) + 1.0) * h
    delta_end = ode["overlap"](t_end)
    delta_start = ode["overlap"](t_end - h)
    delta_mid = ode["overlap"](t_end - 0.5 * h)
    kt = 8.0 * g_star * np.sqrt(R_GLASS * delta_mid)
    lever = R_GLASS - (delta_mid if deformed_lever else 0.0 * delta_mid)
    bound = friction * ode["force"](t_end)
    force = 0.0
    for i in range(steps):
        v += 0.5 * h * force / m
        w += 0.5 * h * lever[i] * force / inertia
        if delta_end[i] < delta_start[i] and delta_end[i] > 0.0:
            force *= math.sqrt(delta_end[i] / delta_start[i])
        force -= kt[i] * (v + lever[i] * w) * h
        if abs(force) > bound[i]:
            force = math.copysign(bound[i], force)
        v += 0.5 * h * force / m
        w += 0.5 * h * lever[i] * force / inertia
    u = v + R_GLASS * w
    return chi * u / (scale * speed), u / u0


def mbf_engine_rebound(psi1, steps=2000, friction=MBF_FRICTION, speed=MBF_SPEED,
                       tangential="mindlin-incremental"):
    """psi2 (and the measured restitution) of the engine's oblique impact at psi1 (no spin,
    contact-point velocity = centre velocity chi^-1 psi1 f V_n)."""
    m = sphere_mass(R_GLASS, GLASS.density)
    e_star = youngs_star((GLASS.youngs_modulus, GLASS.poisson_ratio))
    dt = hertz_closed_forms(m, R_GLASS, e_star, speed)[0] / steps
    u0 = psi1 * friction * speed / mbf_chi()
    model = build([[0.0, R_GLASS + 0.5 * speed * dt, 0.0]], R_GLASS, GLASS.density, 0,
                  [[u0, -speed, 0.0]], [GLASS], dt, normal="hertz", tangential=tangential,
                  walls=[rigid_floor()], friction=friction)
    run_contact(model, wall_overlap)
    p = model.particles
    u = p.velocity[0, 0] + R_GLASS * p.angular_velocity[0, 2]
    return mbf_chi() * u / (friction * speed), p.velocity[0, 1] / speed


#: psi1 -> measured |psi2(engine, dt = t_c/4000) - psi2(ODE, 40000 steps)|: in the stick
#: regime (psi1 <= 1) first order in dt (twice that at t_c/2000: the steps in which the
#: contact starts and ends), in partial slip the ODE's own step error (1e-5), in gross
#: sliding round-off; tolerances about 5 x these
MBF_MEASURED = {0.05: 1.9e-5, 0.5: 2.3e-4, 1.0: 4.5e-4, 2.0: 3.6e-6, 4.0: 9.1e-6}


@pytest.mark.parametrize("psi1", sorted(MBF_MEASURED))
def test_mindlin_incremental_oblique_impact_against_its_contact_ode(psi1):
    engine, e = mbf_engine_rebound(psi1, steps=4000)
    assert e == pytest.approx(1.0, abs=5e-11)  # elastic (measured -8.7e-12)
    reference, _ = mindlin_ode_rebound(psi1)
    assert abs(engine - reference) < 5.0 * MBF_MEASURED[psi1]


def test_mindlin_incremental_stick_limit_is_the_no_slip_theory():
    # psi1 -> 0 (Maw, Barber & Fawcett's small-angle limit): psi2/psi1 tends to the rebound
    # ratio of the no-slip elastic tangential theory, the same ODE without the Coulomb bound:
    # 0.56994 with the deformed lever arm (0.57072 with R). Measured at psi1 = 0.05 (the
    # contact slips only near its end): 0.57044 at dt = t_c/2000, 0.57007 at t_c/4000
    _, no_slip = mindlin_ode_rebound(1.0, friction=math.inf)
    assert no_slip == pytest.approx(0.56994, abs=2e-5)  # the ODE itself: 80000 steps 4e-8
    engine, _ = mbf_engine_rebound(0.05, steps=4000)
    assert abs(engine / 0.05 - no_slip) < 6e-4  # measured 1.3e-4 (4.6 x)
    # the contact point reverses its tangential velocity (psi2 < 0) only past psi1 = 1,
    # where the initial stick ends (F/(f F_n) = psi1 at first touch)
    assert mbf_engine_rebound(1.0, steps=4000)[0] > 0.0 > mbf_engine_rebound(2.0, steps=4000)[0]


def test_mindlin_incremental_gross_sliding_limit():
    # psi1 >> 4 kappa = 7 chi = 6: psi2 = psi1 - 7 chi, the rigid-body impulse theory at e = 1,
    # up to the lever arm R - delta: + 5 chi (int delta F_n dt)/(R J_n) (lever_arm_share,
    # 4.0e-4 here). Measured: 1.8e-10 (dt = t_c/2000)
    chi = mbf_chi()
    for psi1 in (8.0, 10.0):
        engine, _ = mbf_engine_rebound(psi1)
        theory = psi1 - 7.0 * chi + 5.0 * chi * lever_arm_share("hertz", MBF_SPEED)
        assert engine == pytest.approx(theory, abs=1e-9)


# ---------------------------------------------------------------- force-time output
class _Rows(list):
    def append(self, row):  # the writer interface of dem.contact_trace
        super().append(dict(row))


@pytest.mark.parametrize("tangential", ["A-limited", "mindlin-incremental"])
def test_contact_trace_is_the_force_the_kernels_applied(tangential):
    # an oblique Hertz impact on the face wall y- and one of a glass and a steel sphere
    # (one contact each, no gravity: model.force is that contact's force); the traced rows
    # against the kernels' force at every step, and the wall's normal force against the ODE
    from grainflow.dem.contact_trace import ContactTrace

    m = sphere_mass(R_GLASS, GLASS.density)
    e_star = youngs_star((GLASS.youngs_modulus, GLASS.poisson_ratio))
    t_c, f_max, _ = hertz_closed_forms(m, R_GLASS, e_star, 1.0)
    dt = t_c / 2000
    particles = Particles.from_spheres(
        [[0.0, R_GLASS + 0.5 * dt, 0.0], [5e-3, 4e-3, 0.0],
         [5e-3 + R_GLASS + R_STEEL + 0.5 * dt, 4e-3, 0.0]],
        [R_GLASS, R_GLASS, R_STEEL], [GLASS.density, GLASS.density, STEEL.density],
        material=[0, 0, 1], velocity=[[0.3, -1.0, 0.0], [1.0, 0.2, 0.0], [0.0, 0.0, 0.0]])
    table = pair_table([GLASS, STEEL], lambda i, j: PairParameters(1e4, 1e6, 1.0, 0.1))
    model = DEMModel(particles, table, [PlaneWall((0.0, 0.0, 0.0), (0.0, 1.0, 0.0),
                                                  rigid=True)],
                     (-0.02, 0.0, -0.02), (0.02, 0.02, 0.02), [False] * 3, (0.0, 0.0, 0.0), dt,
                     normal_model="hertz", tangential_model=tangential)
    rows = _Rows()
    model.contact_probe = ContactTrace(model, [[0, "y-"], [1, 2]], rows)
    worst, checked, curve = 0.0, 0, []
    for _ in range(4000):
        start = len(rows)
        model.step()
        for row in rows[start:]:
            assert row["step"] == model.step_count and row["time"] == model.time
            k = row["particle"]
            traced = np.array([row["fx"], row["fy"], row["fz"]])
            worst = max(worst, float(np.abs(traced - model.force[k]).max()))
            checked += 1
            if row["partner"] == -1:
                curve.append((row["time"] - 0.5 * dt, row["normal_force"]))
    assert checked > 3000
    # measured: the traced force is the kernels' to the last bit (0.0 N)
    assert worst <= 1e-15 * f_max
    ode = hertz_ode(m, R_GLASS, e_star, 1.0)
    t, force = np.array(curve).T
    assert np.max(np.abs(force - ode["force"](t))) < 2e-6 * f_max  # measured 2.9e-7


def test_contact_trace_in_a_case_file(tmp_path):
    from grainflow.cases import build_simulation, load_case
    from grainflow.errors import ConfigError
    from grainflow.io.timeseries import read_timeseries

    trace = "[" + ", ".join(f'[{k}, "y-"]' for k in range(20)) + ", [0, 1]]"
    config = load_case("settle-box", ["particles.insert.0.count=20", "output.plot=false",
                                      "time.end_time=0.1", "output.snapshot_interval=0",
                                      f"output.contact_trace={trace}"])
    build_simulation(config, tmp_path, progress=False).run()
    data = read_timeseries(tmp_path / "contact_trace.csv")
    on_floor = data["partner"] == -1
    assert on_floor.sum() > 100  # beads reached the floor
    assert np.all(data["overlap"] > 0.0)
    assert np.all(data["ny"][on_floor] == -1.0)  # from the bead to the floor
    assert data["normal_force"][on_floor].max() > 0.0
    assert set(data["contact"][on_floor].astype(int)) <= set(range(20))
    steps = data["step"][data["contact"] == data["contact"][0]]
    assert np.all(np.diff(steps) > 0)  # one row per step of a contact
    for bad, message in (
            ('[[0, "w-"]]', "output.contact_trace[0] = [0, 'w-']: expected [i, j] (two "
                            "different particle ids >= 0) or [i, face] with a face x-, x+, y-, "
                            "y+, z-, z+"),
            ("[[3, 3]]", "output.contact_trace[0] = [3, 3]: expected [i, j] (two different "
                         "particle ids >= 0) or [i, face] with a face x-, x+, y-, y+, z-, z+")):
        with pytest.raises(ConfigError) as err:
            load_case("settle-box", [f"output.contact_trace={bad}"])
        assert str(err.value) == message
    config = load_case("settle-box", ["particles.insert.0.count=20",
                                      "output.contact_trace=[[0, 25]]"])
    with pytest.raises(ConfigError) as err:
        build_simulation(config, tmp_path / "other", progress=False)
    assert str(err.value) == ("output.contact_trace[0] = [0, 25]: no particle with id 25 "
                              "(ids 0..19)")
