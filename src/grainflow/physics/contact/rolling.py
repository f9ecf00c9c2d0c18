"""Rolling-resistance laws (pointwise).

Signature::

    law(wx, wy, wz, normal_force, effective_radius, rolling_friction) -> (mx, my, mz)

``w`` is the relative angular velocity omega_i - omega_j [rad/s]; the returned torque [N m]
acts on particle i.
"""

import math

from numba import njit


@njit(cache=True, inline="always")
def no_rolling_resistance(wx, wy, wz, normal_force, effective_radius, rolling_friction):
    """No rolling resistance: zero torque."""
    return 0.0, 0.0, 0.0


@njit(cache=True, inline="always")
def constant_torque(wx, wy, wz, normal_force, effective_radius, rolling_friction):
    """Constant directional torque (Zhou et al. 1999; Ai et al. 2011 model A).

    ``M_r = -mu_r R* |F_n| w / |w|``.
    """
    w = math.sqrt(wx * wx + wy * wy + wz * wz)
    if w <= 1e-300:
        return 0.0, 0.0, 0.0
    scale = -rolling_friction * effective_radius * abs(normal_force) / w
    return scale * wx, scale * wy, scale * wz
