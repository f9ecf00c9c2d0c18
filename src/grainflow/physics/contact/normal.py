"""Normal contact laws (pointwise, scalars in and out).

Every normal law has the signature::

    law(overlap, approach_velocity, effective_mass, effective_radius,
        normal_stiffness, damping_factor, effective_youngs, restitution)
        -> (normal_force, tangent_stiffness)

``overlap`` delta_n > 0 [m]; ``approach_velocity`` v_n = v_c . n [m/s], positive when the
surfaces approach (n points from particle i to its partner). ``normal_force`` [N] is the
magnitude of the repulsive force along -n on particle i (it may turn slightly tensile at the
end of a damped contact, as the analytic solution the restitution formula rests on does; the
force kernels clip it at zero only with ``contact.clip_normal_force``).
``tangent_stiffness`` dF_n/d(delta_n) [N/m] is used by tangential models that need a
collision time (model C).
"""

import math

from numba import njit


@njit(cache=True, inline="always")
def linear_spring_dashpot(overlap, approach_velocity, effective_mass, effective_radius,
                          normal_stiffness, damping_factor, effective_youngs, restitution):
    """Linear spring-dashpot (Cundall & Strack 1979; models.md 4.1).

    ``F_n = k_n delta_n + eta_n v_n`` with ``eta_n = alpha sqrt(m* k_n)``.
    """
    eta = damping_factor * math.sqrt(effective_mass * normal_stiffness)
    return normal_stiffness * overlap + eta * approach_velocity, normal_stiffness


@njit(cache=True, inline="always")
def hertz(overlap, approach_velocity, effective_mass, effective_radius,
          normal_stiffness, damping_factor, effective_youngs, restitution):
    """Hertz elastic contact with the Tsuji-type viscoelastic dashpot.

    ``F_n = (4/3) E* sqrt(R*) delta^1.5 + 2 sqrt(5/6) |beta| sqrt(S_n m*) v_n``,
    ``S_n = 2 E* sqrt(R* delta)``, ``beta = ln e / sqrt(ln^2 e + pi^2)``
    (Johnson 1985; Tsuji et al. 1992; the form used by LIGGGHTS and MFiX).
    """
    root = math.sqrt(effective_radius * overlap)
    tangent = 2.0 * effective_youngs * root
    if restitution >= 1.0:
        beta = 0.0
    elif restitution <= 0.0:
        beta = 1.0
    else:
        log_e = math.log(restitution)
        beta = -log_e / math.sqrt(log_e * log_e + math.pi * math.pi)
    eta = 2.0 * math.sqrt(5.0 / 6.0) * beta * math.sqrt(tangent * effective_mass)
    return (2.0 / 3.0) * tangent * overlap + eta * approach_velocity, tangent


@njit(cache=True, inline="always")
def hertz_given_damping(overlap, approach_velocity, effective_mass, effective_radius,
                        normal_stiffness, damping_factor, effective_youngs, restitution):
    """``hertz`` with beta = damping_factor / 2 given (beta(e) = alpha(e)/2 for the same e)
    instead of computed from ``restitution``: the law of ``contact.clip_normal_force``, whose
    damping is calibrated for the clip (``damping_ratio_for_clipped_restitution``, beta > 1
    below e = exp(-2))."""
    root = math.sqrt(effective_radius * overlap)
    tangent = 2.0 * effective_youngs * root
    beta = 0.5 * damping_factor
    eta = 2.0 * math.sqrt(5.0 / 6.0) * beta * math.sqrt(tangent * effective_mass)
    return (2.0 / 3.0) * tangent * overlap + eta * approach_velocity, tangent


#: the law that takes each law's place when the force is clipped at zero (its damping from
#: the pair table's P_CLIPPED_DAMPING column)
CLIPPED_LAWS = {hertz: hertz_given_damping}
