"""Array forms of the single-particle drag and lift laws, shared by the particles-in-fluid
driver (a prescribed flow) and the coupled model's point forces (``coupling.point_forces``).

``drag_coefficients`` evaluates ``grainflow.physics.drag.drag_force_coefficient`` (Schiller &
Naumann 1933: beta = 3 pi mu d |U| f(Re) [kg/s], F = beta U) per particle; ``lift_forces``
sums the shear lift (Saffman 1965 with Mei's 1992 correction) and the rotational lift (Rubinow
& Keller 1961) of ``grainflow.physics.lift`` per particle [N]. Each loop kernel is compiled on
first use and cached.
"""

import functools

import numpy as np
from numba import njit

from grainflow.physics.drag import drag_force_coefficient
from grainflow.physics.lift import rubinow_keller_lift, saffman_mei_lift


@functools.lru_cache(maxsize=None)
def _drag_kernel():
    """Loop kernel ``kernel(speed (n,), diameter (n,), rho_f, mu_f, out (n,))`` over the
    pointwise Schiller-Naumann law (a Numba dispatcher; a Python loop otherwise)."""
    law = drag_force_coefficient
    if hasattr(law, "py_func"):
        @njit
        def kernel(speed, diameter, fluid_density, dynamic_viscosity, out):
            for i in range(speed.shape[0]):
                out[i] = law(speed[i], diameter[i], fluid_density, dynamic_viscosity)
        return kernel

    def kernel(speed, diameter, fluid_density, dynamic_viscosity, out):
        for i in range(speed.shape[0]):
            out[i] = law(float(speed[i]), float(diameter[i]), fluid_density, dynamic_viscosity)
    return kernel


@functools.lru_cache(maxsize=None)
def _lift_kernel():
    """Loop kernel over the pointwise lift laws of ``grainflow.physics.lift``:
    ``kernel(slip (n,3), vorticity (n,3), rotation (n,3), d (n,), rho_f, mu, saffman, magnus,
    out (n,3))``; ``rotation`` is the relative rotation w_p - curl(u)/2."""
    @njit
    def kernel(slip, vort, rot, diameter, fluid_density, dynamic_viscosity, saffman, magnus,
               out):
        for i in range(slip.shape[0]):
            fx = fy = fz = 0.0
            if saffman:
                ax, ay, az = saffman_mei_lift(slip[i, 0], slip[i, 1], slip[i, 2], vort[i, 0],
                                              vort[i, 1], vort[i, 2], diameter[i],
                                              fluid_density, dynamic_viscosity)
                fx += ax
                fy += ay
                fz += az
            if magnus:
                ax, ay, az = rubinow_keller_lift(slip[i, 0], slip[i, 1], slip[i, 2], rot[i, 0],
                                                 rot[i, 1], rot[i, 2], diameter[i],
                                                 fluid_density)
                fx += ax
                fy += ay
                fz += az
            out[i, 0] = fx
            out[i, 1] = fy
            out[i, 2] = fz
    return kernel


def lift_forces(slip, vorticity, rotation, diameter, fluid_density, dynamic_viscosity,
                saffman=True, magnus=False):
    """Lift [N] per particle, shape (n, 3): Saffman-Mei and/or Magnus over arrays.

    ``slip`` U = u - v (n, 3) [m/s], ``vorticity`` curl(u) (n, 3) or (3,) [1/s], ``rotation``
    the relative rotation w_p - curl(u)/2 (n, 3) or (3,) [rad/s], ``diameter`` scalar or (n,)
    [m]; laws and references in ``grainflow.physics.lift``.
    """
    slip = np.ascontiguousarray(slip, dtype=float)
    n = slip.shape[0]
    vort = np.ascontiguousarray(np.broadcast_to(np.asarray(vorticity, float), (n, 3)))
    rot = np.ascontiguousarray(np.broadcast_to(np.asarray(rotation, float), (n, 3)))
    d = np.ascontiguousarray(np.broadcast_to(np.asarray(diameter, float), (n,)))
    out = np.empty((n, 3))
    _lift_kernel()(slip, vort, rot, d, float(fluid_density), float(dynamic_viscosity),
                   bool(saffman), bool(magnus), out)
    return out


def drag_coefficients(slip_speed, diameter, fluid_density, dynamic_viscosity):
    """beta [kg/s] per particle: ``drag_force_coefficient`` over arrays (n,) of |U| and d."""
    speed = np.ascontiguousarray(slip_speed, dtype=float)
    d = np.ascontiguousarray(np.broadcast_to(np.asarray(diameter, float), speed.shape))
    out = np.empty_like(speed)
    _drag_kernel()(speed, d, float(fluid_density), float(dynamic_viscosity), out)
    return out
