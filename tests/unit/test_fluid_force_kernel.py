"""The fused fluid-force kernel against the composable NumPy forms it replaces.

Reference: trilinear interpolation by ``coupling`` mappers, the vectorised dense drag laws of
``physics.dense_drag`` and the force expressions of models.md 3.1 / 3.5 written out in NumPy
here (independently of the kernel's loop). Agreement to round-off (1e-12 relative) for every
drag law, both momentum models, every coupling mode's drag velocity, single and dual grids,
representative particles, and the serial and parallel builds.
"""

import numpy as np
import pytest

from grainflow.coupling import fluid_force_kernel as ffk
from grainflow.coupling.dual_grid import make_void_fraction_mapper
from grainflow.numerics.compile import PARALLEL_FROM
from grainflow.numerics.grids import StructuredGrid
from grainflow.physics.dense_drag import dense_drag_law, law_number

RHO, MU = 1.2, 1.8e-5
GRAVITY = np.array([0.0, -9.81, 0.0])


def _setup(n=500, seed=3):
    rng = np.random.default_rng(seed)
    grid = StructuredGrid.uniform([0, 0, 0], [0.06, 0.09, 0.03], (6, 9, 3))
    shape = grid.shape
    u = rng.normal(0.0, 1.0, (3,) + shape)
    eps = rng.uniform(0.35, 1.0, shape)
    grad = rng.normal(0.0, 5.0, (3,) + shape)
    pos = rng.uniform([0, 0, 0], [0.06, 0.09, 0.03], (n, 3))
    vel = rng.normal(0.0, 0.5, (n, 3))
    radius = rng.uniform(0.5e-3, 1.5e-3, n)
    return grid, u, eps, grad, pos, vel, radius


def _reference(mapper, law, u, eps_field, grad, pos, vel, radius, parcel, model, mode, eps_min):
    ui = mapper.interpolate(u, pos)
    eps = np.clip(mapper.interpolate(eps_field, pos), eps_min, 1.0)
    a = np.ones_like(eps)
    b = np.zeros_like(eps)
    if mode == "revised-partial-interstitial":
        a = 1.0 / eps
    elif mode == "revised-partial-flux":
        a, b = 1.0 / eps, -(1.0 - eps) / eps
    slip = a[:, None] * ui + b[:, None] * vel - vel
    d = 2.0 * radius / parcel
    c = dense_drag_law(law).particle_coefficient(eps, np.linalg.norm(slip, axis=1), d, RHO,
                                                 MU) * np.pi / 6.0 * d ** 3 * parcel ** 3
    if model == "B":
        c = c / eps
        other = -RHO * (4.0 / 3.0) * np.pi * radius[:, None] ** 3 * GRAVITY[None]
    else:
        other = -RHO * (4.0 / 3.0) * np.pi * radius[:, None] ** 3 * mapper.interpolate(grad, pos)
    return c[:, None] * slip + other, c, slip


CASES = [(law, "B", "full", "single", 1.0) for law in
         ("gidaspow-blend", "gidaspow", "wen-yu", "ergun", "di-felice", "beetstra",
          "syamlal-obrien")] + [
    ("gidaspow-blend", "A", "full", "single", 1.0),
    ("gidaspow-blend", "B", "revised-partial-interstitial", "single", 1.0),
    ("di-felice", "B", "revised-partial-flux", "dual", 1.0),
    ("gidaspow-blend", "A", "partial", "dual", 2.0),
]


@pytest.mark.parametrize("law, model, mode, kind, parcel", CASES)
@pytest.mark.parametrize("parallel", [False, True])
def test_kernel_matches_numpy_reference(law, model, mode, kind, parcel, parallel, monkeypatch):
    grid, u, eps, grad, pos, vel, radius = _setup()
    mapper = make_void_fraction_mapper(kind, grid, (False, False, False), 0.02)
    kernel = ffk.FluidForceKernel(mapper, law_number(law), RHO, MU, parcel, model, 0.3, mode,
                                  GRAVITY)
    monkeypatch.setitem(PARALLEL_FROM, "fluid-force", 0 if parallel else 10 ** 9)
    fields = np.concatenate([u, eps[None]] + ([grad] if model == "A" else []))
    force = kernel(pos, vel, radius, fields)
    ref_force, ref_c, ref_slip = _reference(mapper, law, u, eps, grad, pos, vel, radius,
                                            parcel, model, mode, 0.3)
    scale = np.max(np.abs(ref_force))
    assert np.max(np.abs(force - ref_force)) <= 1e-12 * scale
    np.testing.assert_allclose(kernel.coefficient, ref_c, rtol=1e-12)
    np.testing.assert_allclose(kernel.slip, ref_slip, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(kernel.drag, ref_c[:, None] * ref_slip, rtol=1e-12, atol=1e-18)


def test_uniform_state_gives_the_drag_law_exactly():
    """Uniform u and eps: every particle gets c (u - v) + buoyancy with c of the pointwise law
    (interpolation of a constant is exact)."""
    grid, _, _, _, pos, vel, radius = _setup(n=50)
    mapper = make_void_fraction_mapper("single", grid)
    kernel = ffk.FluidForceKernel(mapper, law_number("wen-yu"), RHO, MU, 1.0, "B", 0.2, "full",
                                  GRAVITY)
    u = np.zeros((4,) + grid.shape)
    u[1] = 2.0
    u[3] = 0.6
    kernel(pos, vel, radius, u)
    slip = np.array([0.0, 2.0, 0.0])[None] - vel
    w = np.linalg.norm(slip, axis=1)
    law = dense_drag_law("wen-yu").pointwise
    for p in range(5):
        c = law(0.6, w[p], 2 * radius[p], RHO, MU) * np.pi / 6 * (2 * radius[p]) ** 3 / 0.6
        expected = c * slip[p] - RHO * 4 / 3 * np.pi * radius[p] ** 3 * GRAVITY
        np.testing.assert_allclose(kernel.force[p], expected, rtol=1e-13)


def test_revised_partial_variants_differ_for_particles_moving_with_the_fluid():
    """v = u: the flux variant (u - (1 - eps) v) / eps sees no slip (no drag, buoyancy only);
    the interstitial variant u / eps a spurious slip u (1/eps - 1)."""
    grid, _, _, _, pos, _, radius = _setup(n=40)
    mapper = make_void_fraction_mapper("single", grid)
    fields = np.zeros((4,) + grid.shape)
    fields[0], fields[2], fields[3] = 0.7, -0.2, 0.55
    vel = np.tile([0.7, 0.0, -0.2], (pos.shape[0], 1))
    flux = ffk.FluidForceKernel(mapper, law_number("ergun"), RHO, MU, 1.0, "B", 0.2,
                                "revised-partial-flux", GRAVITY)
    flux(pos, vel, radius, fields)
    assert np.max(np.abs(flux.slip)) < 1e-15
    buoyancy = -RHO * (4.0 / 3.0) * np.pi * radius[:, None] ** 3 * GRAVITY[None]
    np.testing.assert_allclose(flux.force, buoyancy, rtol=1e-14, atol=1e-18)
    inter = ffk.FluidForceKernel(mapper, law_number("ergun"), RHO, MU, 1.0, "B", 0.2,
                                 "revised-partial-interstitial", GRAVITY)
    inter(pos, vel, radius, fields)
    np.testing.assert_allclose(inter.slip, vel * (1.0 / 0.55 - 1.0), rtol=1e-12)


@pytest.mark.parametrize("kind", ["single", "dual"])
def test_blended_samples_equal_the_samples_of_the_blended_field(kind):
    """The coupled loop samples u^n and u^{n+1} once per fluid step and blends the samples at
    every sub-step: equal (to round-off) to sampling the time-interpolated field, on the
    single grid and through the dual grid's restriction, with periodic padding."""
    grid, u, eps, _, pos, vel, radius = _setup()
    mapper = make_void_fraction_mapper(kind, grid, (True, False, True), 0.02)
    kernel = ffk.FluidForceKernel(mapper, law_number("gidaspow-blend"), RHO, MU, 1.0, "B", 0.3,
                                  "full", GRAVITY)
    u_new = u + np.random.default_rng(9).normal(0.0, 0.3, u.shape)
    old = kernel.samples(np.concatenate([u, eps[None]]))
    new = kernel.samples(np.concatenate([u_new, eps[None]]))
    for frac in (0.05, 0.5, 0.95):
        direct = np.array(kernel(pos, vel, radius, np.concatenate(
            [u + frac * (u_new - u), eps[None]])))
        blended = kernel.evaluate(pos, vel, radius, kernel.blend(old, new, frac))
        np.testing.assert_allclose(blended, direct, rtol=1e-12, atol=1e-15 * np.abs(direct).max())


@pytest.mark.parametrize("model, mode", [("B", "full"), ("A", "full"),
                                         ("B", "revised-partial-flux")])
def test_frozen_substep_force_against_numpy(model, mode):
    """Frozen-coefficient sub-steps: ``F = c^n (a u(f) + (b - 1) v) + F_other`` with c^n and
    eps_p (so a, b) of the pass with u^n, ``u(f) = u^n + f (u^{n+1} - u^n)`` at the step's
    start positions, F_other of the pass with u^{n+1} (model A: G^{n+1}) and v the sub-step's
    particle velocity; against the NumPy forms to round-off."""
    grid, u, eps, grad, pos, vel, radius = _setup()
    rng = np.random.default_rng(11)
    mapper = make_void_fraction_mapper("single", grid)
    law = "gidaspow-blend"
    kernel = ffk.FluidForceKernel(mapper, law_number(law), RHO, MU, 1.0, model, 0.3, mode,
                                  GRAVITY)
    u_new = u + rng.normal(0.0, 0.3, u.shape)
    grad_new = grad + rng.normal(0.0, 1.0, grad.shape)
    extra = (lambda g: [g] if model == "A" else [])
    kernel(pos, vel, radius, np.concatenate([u, eps[None]] + extra(grad)))
    state = kernel.frozen_start()
    kernel.frozen_end(state, pos, radius, np.concatenate([u_new, eps[None]] + extra(grad_new)))
    _, c_start, _ = _reference(mapper, law, u, eps, grad, pos, vel, radius, 1.0, model, mode,
                               0.3)
    end_force, c_end, slip_end = _reference(mapper, law, u_new, eps, grad_new, pos, vel,
                                            radius, 1.0, model, mode, 0.3)
    other = end_force - c_end[:, None] * slip_end
    eps_p = np.clip(mapper.interpolate(eps, pos), 0.3, 1.0)
    a, b = np.ones_like(eps_p), np.zeros_like(eps_p)
    if mode == "revised-partial-flux":
        a, b = 1.0 / eps_p, -(1.0 - eps_p) / eps_p
    np.testing.assert_allclose(state[:, 1], eps_p, rtol=1e-13)
    v_sub = vel + rng.normal(0.0, 0.1, vel.shape)
    for frac in (0.05, 0.5, 0.95):
        u_frac = mapper.interpolate(u + frac * (u_new - u), pos)
        slip = a[:, None] * u_frac + (b[:, None] - 1.0) * v_sub
        expected = c_start[:, None] * slip + other
        force = kernel.substep(v_sub, state, frac)
        assert np.max(np.abs(force - expected)) <= 1e-12 * np.max(np.abs(expected))
        np.testing.assert_allclose(kernel.slip, slip, rtol=1e-12, atol=1e-14)
