"""Tangential contact models A, A-limited, B, C and D (dissertation chapter 7; models.md 4.2)
and the incremental Mindlin law ``mindlin_incremental``.

Every tangential law has the signature::

    law(s0, s1, s2,                      # per-contact state (3 floats, zero at first touch)
        vtx, vty, vtz,                   # tangential relative velocity of i at the contact [m/s]
        nx, ny, nz,                      # unit normal from i to its partner
        normal_force, approach_velocity, overlap,          # [N], [m/s], [m]
        effective_mass, effective_radius,                  # [kg], [m]
        normal_tangent_stiffness, tangential_stiffness,    # [N/m], [N/m]
        damping_factor, tangential_damping,                # alpha [-], alpha_t [-]
        friction, shear_modulus,                           # [-], G* [Pa]
        restitution, tangential_restitution, dt)           # [-], beta_0 [-], [s]
        -> (ftx, fty, ftz, s0, s1, s2)

``ft`` is the tangential force on particle i [N]. The tangential dashpot is
``eta_t = alpha_t sqrt(m* k_t)``; ``alpha_t`` is the normal damping factor alpha unless
``tangential_damping_ratio`` zeta_t is set (then ``alpha_t = 2 zeta_t``; the pair table's
``P_TANGENTIAL_DAMPING``). The normal damping factor alpha itself enters only model C's
collision time. The Coulomb bound ``|F_t| <= f |F_n|`` holds for every model.

Kernel-local names: ``s`` spring (tangential displacement, m), ``vt`` tangential velocity,
``fn`` normal force magnitude, ``f`` friction coefficient, ``kt`` tangential stiffness.
"""

import math

from numba import njit

_TINY = 1e-300


@njit(cache=True, inline="always")
def _rotate_onto_plane(s0, s1, s2, nx, ny, nz):
    """Project a stored spring onto the current tangent plane, keeping its length."""
    length2 = s0 * s0 + s1 * s1 + s2 * s2
    if length2 == 0.0:
        return 0.0, 0.0, 0.0
    sn = s0 * nx + s1 * ny + s2 * nz
    p0 = s0 - sn * nx
    p1 = s1 - sn * ny
    p2 = s2 - sn * nz
    plen2 = p0 * p0 + p1 * p1 + p2 * p2
    if plen2 <= _TINY:
        return 0.0, 0.0, 0.0
    scale = math.sqrt(length2 / plen2)
    return p0 * scale, p1 * scale, p2 * scale


@njit(cache=True, inline="always")
def _coulomb_cap(fx, fy, fz, bound):
    """Scale a force onto the Coulomb cone ``|F| <= bound``."""
    mag = math.sqrt(fx * fx + fy * fy + fz * fz)
    if mag > bound:
        if mag <= _TINY:
            return 0.0, 0.0, 0.0
        scale = bound / mag
        return fx * scale, fy * scale, fz * scale
    return fx, fy, fz


@njit(cache=True, inline="always")
def _spring_dashpot(s0, s1, s2, vtx, vty, vtz, nx, ny, nz, normal_force, kt,
                    tangential_damping, friction, effective_mass, dt, limit_spring):
    """Incremental spring ``s += v_t dt`` with dashpot, slider, optional spring truncation."""
    s0, s1, s2 = _rotate_onto_plane(s0, s1, s2, nx, ny, nz)
    s0 += vtx * dt
    s1 += vty * dt
    s2 += vtz * dt
    bound = friction * abs(normal_force)
    if limit_spring:
        slen = math.sqrt(s0 * s0 + s1 * s1 + s2 * s2)
        if kt * slen > bound:
            scale = bound / (kt * slen)
            s0 *= scale
            s1 *= scale
            s2 *= scale
    eta = tangential_damping * math.sqrt(effective_mass * kt)
    fx, fy, fz = _coulomb_cap(-kt * s0 - eta * vtx, -kt * s1 - eta * vty, -kt * s2 - eta * vtz, bound)
    return fx, fy, fz, s0, s1, s2


@njit(cache=True, inline="always")
def model_a(s0, s1, s2, vtx, vty, vtz, nx, ny, nz, normal_force, approach_velocity, overlap,
            effective_mass, effective_radius, normal_tangent_stiffness, tangential_stiffness,
            damping_factor, tangential_damping, friction, shear_modulus, restitution,
            tangential_restitution, dt):
    """Model A: Cundall-Strack spring with slider, spring not truncated.

    ``delta_t += v_t dt`` (rotated onto the tangent plane), ``F_t = -k_t delta_t - eta_t v_t``,
    capped at ``f |F_n|``. The stored spring grows without bound while sliding (the known
    defect the dissertation discusses).
    """
    return _spring_dashpot(s0, s1, s2, vtx, vty, vtz, nx, ny, nz, normal_force,
                           tangential_stiffness, tangential_damping, friction, effective_mass,
                           dt, False)


@njit(cache=True, inline="always")
def model_a_limited(s0, s1, s2, vtx, vty, vtz, nx, ny, nz, normal_force, approach_velocity,
                    overlap, effective_mass, effective_radius, normal_tangent_stiffness,
                    tangential_stiffness, damping_factor, tangential_damping, friction,
                    shear_modulus, restitution, tangential_restitution, dt):
    """Model A-limited: model A with the spring truncated, ``k_t |delta_t| <= f |F_n|``."""
    return _spring_dashpot(s0, s1, s2, vtx, vty, vtz, nx, ny, nz, normal_force,
                           tangential_stiffness, tangential_damping, friction, effective_mass,
                           dt, True)


@njit(cache=True, inline="always")
def model_b(s0, s1, s2, vtx, vty, vtz, nx, ny, nz, normal_force, approach_velocity, overlap,
            effective_mass, effective_radius, normal_tangent_stiffness, tangential_stiffness,
            damping_factor, tangential_damping, friction, shear_modulus, restitution,
            tangential_restitution, dt):
    """Model B [OPEN variant: Mindlin]: ``k_t = 8 G* sqrt(R* delta_n)``, truncated spring.

    Requires the materials' Young's modulus and Poisson ratio (G* > 0).
    """
    kt = 8.0 * shear_modulus * math.sqrt(effective_radius * overlap)
    return _spring_dashpot(s0, s1, s2, vtx, vty, vtz, nx, ny, nz, normal_force, kt,
                           tangential_damping, friction, effective_mass, dt, True)


@njit(cache=True, inline="always")
def model_c(s0, s1, s2, vtx, vty, vtz, nx, ny, nz, normal_force, approach_velocity, overlap,
            effective_mass, effective_radius, normal_tangent_stiffness, tangential_stiffness,
            damping_factor, tangential_damping, friction, shear_modulus, restitution,
            tangential_restitution, dt):
    """Model C (no stored state): ``delta_t = t_c v_t``, ``F_t = -(k_t t_c + eta_t) v_t``.

    ``t_c = pi / sqrt(k/m* (1 - alpha^2/4))`` with the current normal tangent stiffness and
    the normal damping factor, ``eta_t = alpha_t sqrt(m* k_t)``; capped at ``f |F_n|``.
    """
    omega2 = normal_tangent_stiffness / effective_mass * (1.0 - 0.25 * damping_factor * damping_factor)
    if omega2 > 0.0:
        collision_time = math.pi / math.sqrt(omega2)
    else:
        collision_time = 0.0
    kt = tangential_stiffness
    coefficient = kt * collision_time + tangential_damping * math.sqrt(effective_mass * kt)
    fx, fy, fz = _coulomb_cap(-coefficient * vtx, -coefficient * vty, -coefficient * vtz,
                              friction * abs(normal_force))
    return fx, fy, fz, 0.0, 0.0, 0.0


@njit(cache=True, inline="always")
def model_d(s0, s1, s2, vtx, vty, vtz, nx, ny, nz, normal_force, approach_velocity, overlap,
            effective_mass, effective_radius, normal_tangent_stiffness, tangential_stiffness,
            damping_factor, tangential_damping, friction, shear_modulus, restitution,
            tangential_restitution, dt):
    """Model D [OPEN variant]: no spring; the tangential force follows the normal force.

    ``|F_t| = min(lambda |F_n|, (2/7) m* |v_t| / dt)`` against the current slip direction,
    ``lambda = min(f, (2/7)(1 + beta_0)/(1 + e) |v_t0|/|v_n0|)`` (impulse ratio of Maw,
    Barber & Fawcett 1976) fixed at first contact from the velocities then (no dashpot:
    ``tangential_damping`` is not used). The second bound
    (the force that stops the contact-point slip of a sphere within one step) is grainflow's
    choice: without it the force would keep pushing once slip ends and a sphere could never
    roll. State: ``s0 = lambda``, ``s1 = 1`` once set.
    """
    vt = math.sqrt(vtx * vtx + vty * vty + vtz * vtz)
    if s1 == 0.0:
        vn = abs(approach_velocity)
        stick = 2.0 / 7.0 * (1.0 + tangential_restitution) / (1.0 + restitution)
        if stick * vt < friction * vn:
            s0 = stick * vt / vn
        else:
            s0 = friction
        s1 = 1.0
    if vt <= _TINY:
        return 0.0, 0.0, 0.0, s0, s1, 0.0
    magnitude = min(s0 * abs(normal_force), 2.0 / 7.0 * effective_mass * vt / dt)
    scale = -magnitude / vt
    return scale * vtx, scale * vty, scale * vtz, s0, s1, 0.0


@njit(cache=True, inline="always")
def mindlin_incremental(s0, s1, s2, vtx, vty, vtz, nx, ny, nz, normal_force, approach_velocity,
                        overlap, effective_mass, effective_radius, normal_tangent_stiffness,
                        tangential_stiffness, damping_factor, tangential_damping, friction,
                        shear_modulus, restitution, tangential_restitution, dt):
    """Incremental no-slip Mindlin law with Coulomb slip ("mindlin-incremental").

    The stored state is the elastic tangential force ``F_e`` on i [N], updated as::

        F_e <- F_e (a / a_old)        when the contact unloads (v_n < 0),
                                      a / a_old = sqrt(delta_n / (delta_n - v_n dt))
        F_e <- F_e - k_t v_t dt,      k_t = 8 G* sqrt(R* delta_n)     [N/m]
        F_e <- F_e f |F_n| / |F_e|    if |F_e| > f |F_n|              (slip)
        F_t  = F_e - eta_t v_t,       eta_t = alpha_t sqrt(m* k_t), capped at f |F_n|

    after ``F_e`` is rotated onto the current tangent plane (length kept). The increment
    is the no-slip tangential stiffness of Mindlin (1949) at the current contact radius
    a = sqrt(R* delta_n) (the Hertz contact), applied to the change of the tangential
    displacement, so the force carries the loading history (Mindlin & Deresiewicz 1953;
    the no-slip model compared by Di Renzo & Di Maio 2004); on unloading the force shrinks with the
    contact radius, as Thornton, Cummins & Cleary (2013) recommend (the rate form
    dF_e/dt = -k_t v_t + F_e v_n / (2 delta_n) for v_n < 0; the overlap change over the step
    is taken as v_n dt, the kernel's exact rate of the overlap). Unlike model B (k_t times
    the total displacement), a growing normal load does not raise the tangential force by
    itself. Requires G* > 0 (the materials' Young's modulus and Poisson ratio) and is meant
    for the Hertz normal law. Units: forces [N], velocities [m/s], lengths [m], G* [Pa].
    """
    s0, s1, s2 = _rotate_onto_plane(s0, s1, s2, nx, ny, nz)
    if approach_velocity < 0.0:
        shrink = math.sqrt(overlap / (overlap - approach_velocity * dt))
        s0 *= shrink
        s1 *= shrink
        s2 *= shrink
    kt = 8.0 * shear_modulus * math.sqrt(effective_radius * overlap)
    s0 -= kt * vtx * dt
    s1 -= kt * vty * dt
    s2 -= kt * vtz * dt
    bound = friction * abs(normal_force)
    s0, s1, s2 = _coulomb_cap(s0, s1, s2, bound)
    eta = tangential_damping * math.sqrt(effective_mass * kt)
    fx, fy, fz = _coulomb_cap(s0 - eta * vtx, s1 - eta * vty, s2 - eta * vtz, bound)
    return fx, fy, fz, s0, s1, s2
