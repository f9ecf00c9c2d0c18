"""LES subgrid-scale (eddy-viscosity) models on stretched collocated grids.

Conventions
-----------
* Velocity gradient ``g[i, j] = du_i/dx_j`` (``operators.gradient`` layout, shape
  ``(3, 3, nx, ny, nz)``); strain rate ``S_ij = (g_ij + g_ji)/2``; ``|S| = sqrt(2 S_ij S_ij)``
  [1/s].
* Grid filter width ``Delta = (dx dy dz)^(1/3)`` per cell [m].
* Static Smagorinsky: ``nu_t = (C_s Delta)^2 |S|`` [m^2/s]; the argument ``coefficient`` is
  the Smagorinsky **constant C_s** (not C_s^2), default 0.1.
* Dynamic Smagorinsky (Germano et al. 1991, least squares of Lilly 1992), written in the
  **C Delta^2 form** ``tau_ij - (1/3) tau_kk delta_ij = -2 C Delta^2 |S| S_ij`` with
  ``C = C_s^2``; ``nu_t = C Delta^2 |S|``. The *local* C is clipped to ``clip`` (default
  [0, 0.04], i.e. C_s <= 0.2, as in the dissertation).

  With ``<.>`` the test filter and ``Delta_hat = test_filter_ratio * Delta``:

  - Leonard (Germano) term ``L_ij = <u_i u_j> - <u_i><u_j>``;
  - ``M_ij = 2 ( <Delta^2 |S| S_ij> - Delta_hat^2 |S_hat| S_hat_ij )`` with
    ``S_hat = S(<u>)``, so the Germano identity reads ``L_ij^d ~= C M_ij``;
  - ``C = <L_ij^d M_ij^d>_h / <M_kl^d M_kl^d>_h`` (``^d``: deviatoric part; ``<.>_h``: optional
    volume-weighted average over homogeneous axes ``average_axes``), with ``C = 0`` where the
    denominator is below ``tiny * max(M:M)`` (safe denominator), then clipped.

Test filter
-----------
Along each axis the 3-point trapezoidal box filter centred on cell ``i``:
``<f>_i = w_- f_{i-1} + f_i / 2 + w_+ f_{i+1}``, ``w_- = h+/(2(h- + h+))``,
``w_+ = h-/(2(h- + h+))`` (``h-``/``h+`` the centre spacings to the neighbours, ghost geometry
of ``StructuredGrid.extended_centers``). It is the trapezoidal-rule mean of the piecewise-linear
interpolant over ``[x_i - a, x_i + a]``, ``a = 2 h- h+/(h- + h+)``; on a uniform grid it is
``(1/4, 1/2, 1/4)`` (width 2 dx, hence ``test_filter_ratio = 2``). Weights are positive and sum
to 1 and the first moment vanishes, so constants and linear fields are preserved exactly on any
stretched grid; the second moment is ``sum w (x - x_i)^2 = h- h+ / 2``. The 3-D filter is the
tensor product x, y, z and reads the velocity halo (filled with ``fill_halo``: periodic copies
or boundary ghosts); it covers the interior only. Derived cell quantities (``|S| S_ij``,
``<u>``) are given ghost values by periodic wrapping or, on non-periodic axes, linear
extrapolation to the mirrored ghost centres (exact for linear fields).

Backends
--------
``backend="numba"`` (default) runs the fused kernels of ``fluid/les_kernels.py`` (serial
builds below 8192 cells); ``backend="numpy"`` runs the NumPy reference in this module
(array operations as written above). The two agree to round-off (tested to 1e-12 relative).
``germano_terms`` (the full L and M tensors, a diagnostic) is NumPy only.

Note on a linear velocity field (e.g. pure shear ``u = (G y, 0, 0)``): the filter preserves
``u`` but not the quadratic ``u_i u_j``, so ``L_11 = G^2 h- h+ / 2 != 0``; yet ``L`` is diagonal
while ``M`` only has the 12/21 entries, so ``L^d : M^d = 0`` and the dynamic ``C = 0`` exactly.
"""

from __future__ import annotations

import numpy as np

from grainflow.fluid import les_kernels
from grainflow.numerics.fields import Field
from grainflow.numerics.operators import gradient
from grainflow.registry import choices, family

_NO_PERIODIC = (False, False, False)
BACKENDS = choices("les_backend", {
    "numba": "compiled kernels (the default)", "numpy": "array expressions (reference)"})

__all__ = ["strain_rate", "strain_rate_magnitude", "filter_width", "test_filter",
           "smagorinsky_viscosity", "germano_terms", "dynamic_smagorinsky_coefficient",
           "dynamic_smagorinsky_viscosity", "vreman_viscosity", "NoModel", "Smagorinsky",
           "Vreman", "DynamicSmagorinsky", "BlockDynamicSmagorinsky",
           "LES_MODELS", "make_les_model"]


# --------------------------------------------------------------------------- kinematics
def strain_rate(velocity_gradient):
    """Symmetric part ``S_ij = (g_ij + g_ji)/2`` of ``g[i, j] = du_i/dx_j`` [1/s]."""
    g = np.asarray(velocity_gradient, dtype=np.float64)
    if g.ndim < 2 or g.shape[:2] != (3, 3):
        raise ValueError(f"velocity_gradient shape = {g.shape}: expected (3, 3, ...)")
    return 0.5 * (g + np.swapaxes(g, 0, 1))


def strain_rate_magnitude(velocity_gradient):
    """``|S| = sqrt(2 S_ij S_ij)`` [1/s] from ``g[i, j] = du_i/dx_j``, shape ``g.shape[2:]``."""
    s = strain_rate(velocity_gradient)
    return np.sqrt(2.0 * np.einsum("ij...,ij...->...", s, s))


def filter_width(grid):
    """Grid filter width ``Delta = (dx_i dy_j dz_k)^(1/3)`` [m], shape ``(nx, ny, nz)``."""
    return np.cbrt(grid.cell_volumes)


def _check(velocity_field, grid, periodic):
    if not isinstance(velocity_field, Field) or velocity_field.components != 3:
        raise ValueError("velocity_field: expected a 3-component Field")
    if velocity_field.halo < 1:
        raise ValueError(f"{velocity_field.name!r}: LES models need halo >= 1")
    if grid is None:
        grid = velocity_field.grid
    if tuple(grid.shape) != tuple(velocity_field.grid.shape):
        raise ValueError(f"grid shape {grid.shape} != field grid shape "
                         f"{velocity_field.grid.shape}")
    periodic = tuple(bool(p) for p in periodic)
    if len(periodic) != 3:
        raise ValueError(f"periodic = {periodic!r}: expected 3 flags")
    return grid, periodic


def _backend(backend):
    if backend not in BACKENDS:
        raise ValueError(f"backend = {backend!r}: allowed {', '.join(map(repr, BACKENDS))}")
    return backend


def _kernels():
    return les_kernels


# --------------------------------------------------------------------------- test filter
def _weights(grid, axis, halo, periodic, filtered=True):
    """(w-, w+, centre) of the test filter on ``axis``; (0, 0, 1) where it is not filtered."""
    n = grid.shape[axis]
    if not filtered:
        return np.zeros(n), np.zeros(n), np.ones(n)
    xe = grid.extended_centers(axis, halo, bool(periodic))
    hm = xe[halo:halo + n] - xe[halo - 1:halo + n - 1]
    hp = xe[halo + 1:halo + n + 1] - xe[halo:halo + n]
    return hp / (2.0 * (hm + hp)), hm / (2.0 * (hm + hp)), np.full(n, 0.5)


def _filter_axis(data, grid, axis, halo, periodic, trim, filtered=True):
    """Filter array axis ``-3 + axis`` (length n + 2 halo); keep n (trim) or n + 2 halo."""
    ax = data.ndim - 3 + axis
    n = grid.shape[axis]
    wm, wp, wc = _weights(grid, axis, halo, periodic, filtered)
    shape = [1] * data.ndim
    shape[ax] = n
    wm, wp, wc = wm.reshape(shape), wp.reshape(shape), wc.reshape(shape)

    def take(lo):
        idx = [slice(None)] * data.ndim
        idx[ax] = slice(lo, lo + n)
        return data[tuple(idx)]

    return wm * take(halo - 1) + wc * take(halo) + wp * take(halo + 1)


def _filter_full(data, grid, halo, periodic, filter_axes=(0, 1, 2)):
    """Tensor-product test filter of ``data`` shaped ``(..., nx+2h, ny+2h, nz+2h)`` ->
    ``(..., nx, ny, nz)`` along ``filter_axes`` (the others only trimmed)."""
    out = np.asarray(data, dtype=np.float64)
    for a in range(3):
        out = _filter_axis(out, grid, a, halo, periodic[a], True, a in filter_axes)
    return out


def test_filter(field, periodic=_NO_PERIODIC, filter_axes=(0, 1, 2)):
    """Box test filter (3-point trapezoidal per axis in ``filter_axes``, see module notes)
    of a Field with a filled halo; returns the interior ``(components, nx, ny, nz)``."""
    if field.halo < 1:
        raise ValueError(f"{field.name!r}: the test filter needs halo >= 1")
    return _filter_full(field.data, field.grid, field.halo, tuple(bool(p) for p in periodic),
                        _filter_axes(filter_axes))


test_filter.__test__ = False  # not a pytest test


def _pad(values, grid, halo, periodic):
    """Interior array ``(..., nx, ny, nz)`` -> ``(..., nx+2h, ny+2h, nz+2h)`` with ghost values
    wrapped (periodic) or linearly extrapolated to the mirrored ghost centres."""
    out = np.asarray(values, dtype=np.float64)
    for a in range(3):
        ax = out.ndim - 3 + a
        n = grid.shape[a]
        mode = "wrap" if periodic[a] else "edge"
        pad = [(0, 0)] * out.ndim
        pad[ax] = (halo, halo)
        ext = np.pad(out, pad, mode=mode)
        if not periodic[a] and n >= 2:
            xe = grid.extended_centers(a, halo, False)
            c = grid.centers[a]
            view = np.moveaxis(ext, ax, 0)
            f0, f1 = view[halo], view[halo + 1]
            g0, g1 = view[halo + n - 1], view[halo + n - 2]
            for k in range(halo):
                lo, hi = halo - 1 - k, halo + n + k
                view[lo] = f0 + (f1 - f0) * (xe[lo] - c[0]) / (c[1] - c[0])
                view[hi] = g0 + (g1 - g0) * (xe[hi] - c[n - 1]) / (c[n - 2] - c[n - 1])
        out = ext
    return out


# --------------------------------------------------------------------------- models
def smagorinsky_viscosity(velocity_field, grid=None, periodic=_NO_PERIODIC, coefficient=0.1,
                          backend="numba"):
    """Static Smagorinsky eddy viscosity ``nu_t = (C_s Delta)^2 |S|`` [m^2/s].

    ``coefficient`` is the constant **C_s** (not C_s^2). The velocity halo must be filled.
    ``backend``: ``"numba"`` (fused kernel) or ``"numpy"`` (reference).
    Returns shape ``(nx, ny, nz)``.
    """
    grid, periodic = _check(velocity_field, grid, periodic)
    cs = float(coefficient)
    if not np.isfinite(cs) or cs < 0.0:
        raise ValueError(f"coefficient = {coefficient!r}: allowed a finite C_s >= 0")
    if _backend(backend) == "numba":
        k = _kernels()
        return k.smagorinsky(velocity_field, k.geometry(grid, periodic), cs)
    s = strain_rate_magnitude(gradient(velocity_field, periodic))
    return (cs * filter_width(grid)) ** 2 * s


def _deviatoric(t):
    tr = np.einsum("ii...->...", t) / 3.0
    out = t.copy()
    for i in range(3):
        out[i, i] -= tr
    return out


def germano_terms(velocity_field, grid=None, periodic=_NO_PERIODIC, test_filter_ratio=2,
                  filter_axes=(0, 1, 2)):
    """Germano-identity tensors ``(L_ij, M_ij)``, each ``(3, 3, nx, ny, nz)`` (module notes):
    ``L = <u_i u_j> - <u_i><u_j>`` [m^2/s^2] and
    ``M = 2 (<Delta^2 |S| S_ij> - (ratio Delta)^2 |S_hat| S_hat_ij)`` [m^2/s^2], so that
    ``L^d ~= C M`` with ``C = C_s^2``; ``ratio = effective_ratio(test_filter_ratio,
    filter_axes)``."""
    grid, periodic = _check(velocity_field, grid, periodic)
    axes = _filter_axes(filter_axes)
    ratio = effective_ratio(test_filter_ratio, axes)
    h = velocity_field.halo
    u = velocity_field.data
    u_hat = _filter_full(u, grid, h, periodic, axes)
    uu_hat = _filter_full(u[:, None] * u[None, :], grid, h, periodic, axes)
    lij = uu_hat - u_hat[:, None] * u_hat[None, :]

    delta2 = filter_width(grid) ** 2
    g = gradient(velocity_field, periodic)
    s = strain_rate(g)
    s_mag = np.sqrt(2.0 * np.einsum("ij...,ij...->...", s, s))
    term = _filter_full(_pad(delta2 * s_mag * s, grid, 1, periodic), grid, 1, periodic, axes)

    hat_field = Field(grid, 3, 1, "filtered velocity", _pad(u_hat, grid, 1, periodic))
    s_hat = strain_rate(gradient(hat_field, periodic))
    s_hat_mag = np.sqrt(2.0 * np.einsum("ij...,ij...->...", s_hat, s_hat))
    mij = 2.0 * (term - ratio ** 2 * delta2 * s_hat_mag * s_hat)
    return lij, mij


def _average(values, grid, axes):
    if not axes:
        return values
    w = grid.cell_volumes
    return (np.sum(values * w, axis=axes, keepdims=True)
            / np.sum(w, axis=axes, keepdims=True)) * np.ones_like(values)


def _axes(average_axes):
    if average_axes is None:
        return ()
    axes = tuple(sorted({int(a) for a in np.atleast_1d(average_axes)}))
    if any(a not in (0, 1, 2) for a in axes):
        raise ValueError(f"average_axes = {average_axes!r}: allowed axes 0, 1, 2")
    return axes


def _filter_axes(filter_axes):
    axes = tuple(sorted({int(a) for a in np.atleast_1d(filter_axes)}))
    if not axes or any(a not in (0, 1, 2) for a in axes):
        raise ValueError(f"filter_axes = {filter_axes!r}: allowed one or more of the axes "
                         f"0, 1, 2")
    return axes


def effective_ratio(test_filter_ratio, filter_axes=(0, 1, 2)):
    """Ratio of the test-filter width to the grid-filter width ``Delta = (dx dy dz)^(1/3)``
    when each axis of ``filter_axes`` is widened by ``test_filter_ratio`` and the others are
    not: ``ratio^(len(filter_axes) / 3)`` (``(2 dx dy 2 dz)^(1/3) / Delta = 4^(1/3)`` for a
    filter in x and z only, as in Germano et al. 1991)."""
    ratio = float(test_filter_ratio)
    if not np.isfinite(ratio) or ratio <= 0.0:
        raise ValueError(f"test_filter_ratio = {test_filter_ratio!r}: allowed a number > 0")
    return ratio ** (len(_filter_axes(filter_axes)) / 3.0)


def _clip(clip):
    if clip is not None:
        lo, hi = float(clip[0]), float(clip[1])
        if not lo <= hi:
            raise ValueError(f"clip = {clip!r}: need lower <= upper")
    return clip


def _dynamic_numba(velocity_field, grid, periodic, clip, test_filter_ratio, average_axes,
                   tiny=1e-12, want_coefficient=True, filter_axes=(0, 1, 2)):
    """``(C, nu_t)`` from the fused kernels (``les_kernels.dynamic``)."""
    axes = _axes(average_axes)
    filtered = _filter_axes(filter_axes)
    ratio = effective_ratio(test_filter_ratio, filtered)
    clip = _clip(clip)
    k = _kernels()
    return k.dynamic(velocity_field, k.geometry(grid, periodic, filtered), clip, ratio, axes,
                     tiny, want_coefficient)


def dynamic_smagorinsky_coefficient(velocity_field, grid=None, periodic=_NO_PERIODIC,
                                    clip=(0.0, 0.04), test_filter_ratio=2, average_axes=None,
                                    tiny=1e-12, backend="numba", filter_axes=(0, 1, 2)):
    """Local dynamic coefficient ``C = C_s^2 = <L^d:M^d>_h / <M^d:M^d>_h`` clipped to ``clip``
    (``None`` for no clipping), shape ``(nx, ny, nz)``; 0 where ``<M:M>_h <= tiny max <M:M>_h``
    or ``M = 0``. ``average_axes``: homogeneous axes to average numerator and denominator over
    (volume-weighted); ``filter_axes``: the test-filtered axes. ``backend``: ``"numba"`` (fused
    kernels) or ``"numpy"`` (reference)."""
    grid, periodic = _check(velocity_field, grid, periodic)
    if _backend(backend) == "numba":
        return _dynamic_numba(velocity_field, grid, periodic, clip, test_filter_ratio,
                              average_axes, tiny, filter_axes=filter_axes)[0]
    axes = _axes(average_axes)
    lij, mij = germano_terms(velocity_field, grid, periodic, test_filter_ratio, filter_axes)
    md = _deviatoric(mij)
    num = _average(np.einsum("ij...,ij...->...", _deviatoric(lij), md), grid, axes)
    den = _average(np.einsum("ij...,ij...->...", md, md), grid, axes)
    floor = max(float(tiny) * float(np.max(den)), np.finfo(np.float64).tiny) \
        if den.size else 0.0
    safe = den > floor
    c = np.where(safe, num / np.where(safe, den, 1.0), 0.0)
    if clip is not None:
        lo, hi = float(clip[0]), float(clip[1])
        if not lo <= hi:
            raise ValueError(f"clip = {clip!r}: need lower <= upper")
        c = np.clip(c, lo, hi)
    return c


def dynamic_smagorinsky_viscosity(velocity_field, grid=None, periodic=_NO_PERIODIC,
                                  clip=(0.0, 0.04), test_filter_ratio=2, average_axes=None,
                                  backend="numba", filter_axes=(0, 1, 2)):
    """Dynamic Smagorinsky (Germano-Lilly) ``nu_t = C Delta^2 |S|`` [m^2/s], ``C = C_s^2``
    from ``dynamic_smagorinsky_coefficient`` (local, clipped to ``clip`` = [0, 0.04] by
    default). Shape ``(nx, ny, nz)``. ``backend``: ``"numba"`` or ``"numpy"``."""
    grid, periodic = _check(velocity_field, grid, periodic)
    if _backend(backend) == "numba":
        return _dynamic_numba(velocity_field, grid, periodic, clip, test_filter_ratio,
                              average_axes, want_coefficient=False,
                              filter_axes=filter_axes)[1]
    c = dynamic_smagorinsky_coefficient(velocity_field, grid, periodic, clip,
                                        test_filter_ratio, average_axes, backend="numpy",
                                        filter_axes=filter_axes)
    s = strain_rate_magnitude(gradient(velocity_field, periodic))
    return c * filter_width(grid) ** 2 * s


# --------------------------------------------------------------------------- registry
class NoModel:
    """No subgrid model: ``nu_t = 0``."""

    def viscosity(self, velocity_field, grid=None, periodic=_NO_PERIODIC):
        grid, _ = _check(velocity_field, grid, periodic)
        return np.zeros(tuple(grid.shape))


class Smagorinsky:
    """Static Smagorinsky model ``nu_t = (C_s D Delta)^2 |S|``; ``coefficient`` is C_s;
    ``backend`` "numba" or "numpy".

    ``van_driest_a_plus`` (None: D = 1) switches on the van Driest (1956) damping
    ``D = 1 - exp(-y+ / A+)`` (A+ = 26 is the usual value), with ``y+ = y u_tau / nu`` from the
    distance y to the nearest no-slip wall face and the local friction velocity
    ``u_tau = sqrt(nu |u_t| / y_1)`` of the wall cell in the same grid line (``u_t`` its
    velocity parallel to the wall, relative to a wall at rest; ``y_1`` its centre's distance).
    The flow solver gives the walls and nu through ``bind_walls``; without walls D = 1. On
    one rank's block of a decomposed grid (``bind_walls(..., block=)``) the distances are
    to the whole grid's walls and the wall cells' friction velocity is summed along the
    wall-normal lines over the ranks, so every rank's D is the undivided grid's, bit for bit.
    """

    def __init__(self, coefficient=0.1, backend="numba", van_driest_a_plus=None):
        self.coefficient = float(coefficient)
        self.backend = _backend(backend)
        if van_driest_a_plus is not None and not float(van_driest_a_plus) > 0.0:
            raise ValueError(f"van_driest_a_plus = {van_driest_a_plus!r}: allowed None or a "
                             f"number > 0 (usual 26)")
        self.a_plus = None if van_driest_a_plus is None else float(van_driest_a_plus)
        self.walls = ()
        self.nu = None
        self.block = None

    def bind_walls(self, walls, nu, block=None):
        """No-slip wall faces ``[(axis, side), ...]`` of the whole domain and the kinematic
        viscosity nu [m^2/s] for the van Driest damping (called by ``FlowSolver``);
        ``block`` (``parallel.blocks.GridBlock``) when the velocity is one rank's block."""
        self.walls = tuple((int(a), int(s)) for a, s in walls)
        self.nu = float(nu)
        self.block = block

    def viscosity(self, velocity_field, grid=None, periodic=_NO_PERIODIC):
        nu_t = smagorinsky_viscosity(velocity_field, grid, periodic, self.coefficient,
                                     self.backend)
        if self.a_plus is None or not self.walls or not self.nu:
            return nu_t
        grid = velocity_field.grid if grid is None else grid
        return nu_t * van_driest_damping(velocity_field, grid, self.walls, self.nu,
                                         self.a_plus, block=self.block) ** 2


def wall_friction_velocity(u, axis, side, nu, wall_distance, block=None):
    """Friction velocity ``u_tau = sqrt(nu |u_t| / y_1)`` [m/s] of the wall cells of the
    wall face (``axis``, ``side``), one per grid line normal to it: shape of ``u``'s cells
    with length 1 along ``axis``.

    ``u`` is the velocity (3, nx, ny, nz) [m/s] of the grid, or of ``block``'s cells
    (``parallel.blocks.GridBlock``); ``u_t`` is the wall cell's velocity parallel to the wall
    (at rest), ``y_1 = wall_distance`` [m] its centre's distance. On a block the rank whose
    block holds the wall cells computes them and the others add zero along the wall-normal
    lines (``GridBlock.axes_sum``; collective), so every rank of a line gets the same bits."""
    n = u.shape[axis + 1]
    if block is None:
        at_wall = True
    else:
        lo, hi = block.block[axis]
        at_wall = lo == 0 if side == 0 else hi == block.whole.shape[axis]
    if at_wall:
        first = np.take(u, [0 if side == 0 else n - 1], axis=axis + 1)  # length 1 on axis
        tangential = np.delete(first, axis, axis=0)
        u_par = np.sqrt(np.sum(tangential ** 2, axis=0))
        u_tau = np.sqrt(nu * u_par / wall_distance)
    else:
        shape = list(u.shape[1:])
        shape[axis] = 1
        u_tau = np.zeros(shape)
    return u_tau if block is None else block.axes_sum(u_tau, (axis,))


def van_driest_damping(velocity_field, grid, walls, nu, a_plus=26.0, block=None):
    """van Driest factor ``D = 1 - exp(-y+ / A+)`` per cell (``Smagorinsky``), from the
    nearest of the wall faces ``walls`` [(axis, side)] with the local wall-cell friction
    velocity of each grid line (``wall_friction_velocity``); shape ``(nx, ny, nz)``.

    With ``block`` (``parallel.blocks.GridBlock``; collective) ``velocity_field`` and
    ``grid`` are the block's, ``walls`` the whole domain's, and y is the distance to the
    whole grid's wall face."""
    u = velocity_field.interior
    shape = tuple(grid.shape)
    whole = grid if block is None else block.whole
    best_y = np.full(shape, np.inf)
    yplus = np.full(shape, np.inf)
    for axis, side in walls:
        faces = whole.faces[axis]
        centres = grid.centers[axis]
        dist = centres - faces[0] if side == 0 else faces[-1] - centres
        wall_centre = whole.centers[axis][0 if side == 0 else -1]
        wall_distance = wall_centre - faces[0] if side == 0 else faces[-1] - wall_centre
        u_tau = wall_friction_velocity(u, axis, side, nu, wall_distance, block)
        bshape = [1, 1, 1]
        bshape[axis] = -1
        y = np.broadcast_to(dist.reshape(bshape), shape)
        closer = y < best_y
        best_y = np.where(closer, y, best_y)
        yplus = np.where(closer, y * np.broadcast_to(u_tau, shape) / nu, yplus)
    return 1.0 - np.exp(-yplus / a_plus)


def vreman_viscosity(velocity_field, grid=None, periodic=_NO_PERIODIC, coefficient=0.1):
    """Vreman (2004, Phys. Fluids 16) eddy viscosity ``nu_t = c sqrt(B_beta / (a_ij a_ij))``
    [m^2/s], shape ``(nx, ny, nz)``.

    ``a_ij = du_j/dx_i``, ``beta_ij = sum_m Delta_m^2 a_mi a_mj`` with the cell widths
    ``Delta_m`` per axis, ``B_beta = beta_11 beta_22 - beta_12^2 + beta_11 beta_33 - beta_13^2
    + beta_22 beta_33 - beta_23^2``, ``c = 2.5 C_s^2`` with ``coefficient`` = C_s (Vreman's
    relation to the Smagorinsky constant). nu_t vanishes where the resolved gradient is one
    of pure shear (B_beta = 0), hence towards a wall without damping, and where a_ij = 0.
    NumPy only (velocity halo filled)."""
    grid, periodic = _check(velocity_field, grid, periodic)
    cs = float(coefficient)
    if not np.isfinite(cs) or cs < 0.0:
        raise ValueError(f"coefficient = {coefficient!r}: allowed a finite C_s >= 0")
    g = gradient(velocity_field, periodic)  # g[i, j] = du_i/dx_j
    a = np.swapaxes(g, 0, 1)  # a[i, j] = du_j/dx_i
    widths = [np.asarray(grid.widths[m]).reshape([-1 if b == m else 1 for b in range(3)])
              for m in range(3)]
    beta = sum(widths[m] ** 2 * a[m][:, None] * a[m][None, :] for m in range(3))
    b_beta = (beta[0, 0] * beta[1, 1] - beta[0, 1] ** 2 + beta[0, 0] * beta[2, 2]
              - beta[0, 2] ** 2 + beta[1, 1] * beta[2, 2] - beta[1, 2] ** 2)
    aa = np.einsum("ij...,ij...->...", a, a)
    ratio = np.where(aa > 0.0, np.maximum(b_beta, 0.0) / np.where(aa > 0.0, aa, 1.0), 0.0)
    return 2.5 * cs * cs * np.sqrt(ratio)


class Vreman:
    """Vreman (2004) model (``vreman_viscosity``); ``coefficient`` is C_s (c = 2.5 C_s^2)."""

    def __init__(self, coefficient=0.1):
        self.coefficient = float(coefficient)

    def viscosity(self, velocity_field, grid=None, periodic=_NO_PERIODIC):
        return vreman_viscosity(velocity_field, grid, periodic, self.coefficient)


class DynamicSmagorinsky:
    """Dynamic Smagorinsky (Germano-Lilly) model; ``clip`` bounds C = C_s^2; ``backend``
    "numba" or "numpy"."""

    def __init__(self, clip=(0.0, 0.04), test_filter_ratio=2, average_axes=None,
                 backend="numba", filter_axes=(0, 1, 2)):
        self.clip = clip
        self.test_filter_ratio = test_filter_ratio
        self.average_axes = average_axes
        self.filter_axes = _filter_axes(filter_axes)
        self.backend = _backend(backend)

    def viscosity(self, velocity_field, grid=None, periodic=_NO_PERIODIC):
        return dynamic_smagorinsky_viscosity(velocity_field, grid, periodic, self.clip,
                                             self.test_filter_ratio, self.average_axes,
                                             self.backend, self.filter_axes)


class BlockDynamicSmagorinsky:
    """The dynamic model (``DynamicSmagorinsky``) on one rank's block of a decomposed grid
    (``parallel.blocks.GridBlock``): the same ``nu_t`` on the block's cells as the model
    gives them on the undivided grid, to round-off.

    The model's stencil reaches two cells: ``|S| S_ij`` and ``<u>`` of a neighbour cell
    are test-filtered, and their gradients read the next cell. The terms ``L^d:M^d``,
    ``M^d:M^d`` and ``|S|`` are therefore computed on the block grown by one cell across
    each interface, from a velocity field with two layers of the neighbours' cells
    (``GridBlock.grown_field``); the grown layer's own values, which see the grid's end
    there, are dropped. The averages over ``average_axes`` are sums over the ranks
    (``GridBlock.axes_sum``), and the safe denominator is ``tiny`` times the largest
    ``<M:M>_h`` of all ranks, as on the whole grid. Kernels: ``les_kernels`` (the numba
    backend).

    Parameters
    ----------
    model : DynamicSmagorinsky
        The model's settings (clip, test-filter ratio, average and filter axes).
    block : parallel.blocks.GridBlock
    """

    #: the safe denominator's fraction of the largest <M:M>_h (``dynamic_smagorinsky_
    #: coefficient``'s default)
    TINY = 1e-12

    def __init__(self, model, block):
        if model.backend != "numba":
            raise ValueError(f"les backend = {model.backend!r} on {block.size} ranks: "
                             f"allowed 'numba' (the decomposed dynamic model runs the "
                             f"compiled kernels)")
        self.model, self.block = model, block
        filtered = model.filter_axes
        self.grown_grid, self.inner = block.grown(1)
        periodic = block.local_periodic
        self.grown_geometry = les_kernels.geometry(self.grown_grid, periodic, filtered)
        self.geometry = les_kernels.geometry(block.grid, periodic, filtered)
        self.ratio = effective_ratio(model.test_filter_ratio, filtered)
        self.clip = _clip(model.clip)
        self.axes = _axes(model.average_axes)
        self.volumes = block.grid.cell_volumes
        self.volume_sums = block.axes_sum(self.volumes, self.axes) if self.axes else None

    def _average(self, values):
        """The volume-weighted mean over ``average_axes`` of the whole grid, on the block's
        cells (collective)."""
        mean = self.block.axes_sum(values * self.volumes, self.axes) / self.volume_sums
        return np.ascontiguousarray(np.broadcast_to(mean, self.geometry.shape))

    def viscosity(self, velocity_field, grid=None, periodic=_NO_PERIODIC):
        """``nu_t = C Delta^2 |S|`` [m^2/s] on the block's cells ``(n_x, n_y, n_z)`` from
        the block's velocity ``Field`` with its halo filled (``GridBlock.fill``;
        collective). ``grid`` and ``periodic`` are the block's and are not used."""
        grown = self.block.grown_field(velocity_field)
        terms = les_kernels.dynamic_terms(grown, self.grown_geometry, self.ratio)
        num, den, smag = (np.ascontiguousarray(t[self.inner]) for t in terms)
        if self.axes:
            num, den = self._average(num), self._average(den)
        largest = self.block.max(float(np.max(den)) if den.size else 0.0)
        floor = les_kernels.denominator_floor(largest, self.TINY)
        return les_kernels.dynamic_from_terms(num, den, smag, self.geometry, self.clip,
                                              floor, want_coefficient=False)[1]


LES_MODELS = family("les_model")
if "none" not in LES_MODELS:
    LES_MODELS.register("none", NoModel, "no subgrid model (nu_t = 0)")
    LES_MODELS.register("smagorinsky", Smagorinsky,
                        "static Smagorinsky nu_t = (C_s D Delta)^2 |S| (options: coefficient = "
                        "C_s, van_driest_a_plus (None: D = 1), backend)")
    LES_MODELS.register("vreman", Vreman,
                        "Vreman (2004) nu_t = 2.5 C_s^2 sqrt(B_beta / a:a), zero in pure shear "
                        "(options: coefficient = C_s, default 0.1)")
    LES_MODELS.register("dynamic-smagorinsky", DynamicSmagorinsky,
                        "dynamic Smagorinsky, Germano-Lilly, local C = C_s^2 clipped to "
                        "[0, 0.04] (options: clip, test_filter_ratio, average_axes, filter_axes, "
                        "backend)")


def make_les_model(name, **options):
    """Instantiate the registered LES model ``name`` with ``options``."""
    return LES_MODELS.get(name, "les_model")(**options)
