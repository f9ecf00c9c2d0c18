"""Per-face boundary conditions and halo (ghost-cell) filling for cell-centred fields.

Ghost geometry (``StructuredGrid.extended_centers``): on a non-periodic side the ghost cells
mirror the interior cells about the boundary face, so ghost ``k`` (k = 0 touches the face) and
interior cell ``k`` sit at equal distances ``d_k = |x_k - x_face|`` on either side. Then, with
``m`` the mirror interior cell of ghost ``g``:

* ``Dirichlet(value)``: ``phi_g = 2 value - phi_m``. Linear interpolation between the first
  interior and first ghost centre (weight exactly 1/2 because the face is midway) returns
  ``value`` at the face; exact for fields linear in the wall-normal coordinate, and the
  ghost value is a second-order (O(dx^2)) extrapolation for smooth fields on stretched grids.
* ``Neumann(gradient)``: ``dphi/dn = gradient`` with ``n`` the *outward* normal, so on both
  sides ``phi_g = phi_m + gradient * 2 d_m``; the central difference across the face gives the
  gradient exactly for linear fields and to O(dx^2) for smooth ones (the face is midway).
* ``Periodic()``: ghosts are copies of the wrapped interior cells (both sides of the axis).
* ``FreeSlip()`` (3-component fields): the normal component is Dirichlet 0, the two tangential
  components Neumann 0.

Units: ``value`` in the field's unit, ``gradient`` in field unit per metre.

Edges and corners: axes are filled in the order x, y, z, each over the full extent of the
other two axes including their halos, so corner ghosts are consistent extrapolations of
extrapolations. Second-order face-normal stencils (``operators``) never read corners.
"""

from __future__ import annotations

import dataclasses
import weakref

import numpy as np

from grainflow.numerics.grids import AXES

SIDES = ("lower", "upper")
FACE_NAMES = tuple(f"{a}_{s}" for a in AXES for s in SIDES)


class BoundaryError(ValueError):
    """Boundary conditions are inconsistent; the message names the face, value and what is
    allowed."""


@dataclasses.dataclass(frozen=True)
class Periodic:
    """Periodic face (must be paired with ``Periodic`` on the opposite face)."""


@dataclasses.dataclass(frozen=True, eq=False)
class Dirichlet:
    """Prescribed face value (no-slip wall ``u = 0``, velocity inlet, fixed pressure).

    ``value``: scalar; per-component sequence of length ``components`` (e.g. ``(0, U, 0)``
    [m/s] for a uniform inlet); or an array over the face, shape ``(n_a, n_b)`` or
    ``(components, n_a, n_b)`` with ``(n_a, n_b)`` the interior cells of the face in axis order.
    """

    value: object = 0.0


@dataclasses.dataclass(frozen=True, eq=False)
class Neumann:
    """Prescribed outward-normal gradient ``dphi/dn`` at the face (field unit / m).

    ``gradient = 0`` is a zero-gradient outflow. Shapes as ``Dirichlet.value``.
    """

    gradient: object = 0.0


@dataclasses.dataclass(frozen=True)
class FreeSlip:
    """Free-slip wall for a 3-component vector: ``u_n = 0``, ``du_t/dn = 0``."""


@dataclasses.dataclass(frozen=True, eq=False)
class Inflow:
    """Velocity inlet through a permeable face (the fluidized bed's distributor).

    ``superficial_velocity``: per-component sequence ``(u_x, u_y, u_z)`` [m/s] (or a face array
    as ``Dirichlet.value``), the superficial velocity ``eps u`` entering the domain. The flow
    solver imposes the face flux ``eps_f U_f = u_s . n`` and the interstitial Dirichlet value
    ``u_s / eps`` of the adjacent cell; ``fill_halo`` alone (no eps known) treats it as
    ``Dirichlet(superficial_velocity)``.
    """

    superficial_velocity: object = 0.0


@dataclasses.dataclass(frozen=True)
class Outflow:
    """Outflow / pressure-outlet face: zero normal gradient of the velocity (``Neumann(0)``),
    with the flow solver correcting the outgoing face fluxes uniformly so that the discrete
    continuity equation holds globally (inflow plus the change of fluid volume)."""


@dataclasses.dataclass(frozen=True)
class Interface:
    """Face shared with a neighbouring block of a domain decomposition
    (``parallel.blocks``): its ghosts are the neighbour's cells, which the halo exchange
    writes; ``fill_halo`` leaves them as they are, and the flow solver treats the face as an
    interior one (no prescribed flux)."""


@dataclasses.dataclass(frozen=True)
class BoundaryConditions:
    """One condition per face of the box, named ``x_lower``, ``x_upper``, ..., ``z_upper``."""

    x_lower: object
    x_upper: object
    y_lower: object
    y_upper: object
    z_lower: object
    z_upper: object

    def __post_init__(self):
        for name in FACE_NAMES:
            bc = getattr(self, name)
            if not isinstance(bc, (Periodic, Dirichlet, Neumann, FreeSlip, Inflow, Outflow,
                                   Interface)):
                raise BoundaryError(f"{name} = {bc!r}: allowed Periodic(), Dirichlet(value), "
                                    f"Neumann(gradient), FreeSlip(), "
                                    f"Inflow(superficial_velocity), Outflow(), Interface()")
        for a in AXES:
            lo, hi = getattr(self, f"{a}_lower"), getattr(self, f"{a}_upper")
            if isinstance(lo, Periodic) != isinstance(hi, Periodic):
                raise BoundaryError(f"{a}_lower = {lo!r}, {a}_upper = {hi!r}: periodic faces "
                                    f"must come in pairs (both sides of axis {a})")

    @classmethod
    def from_axes(cls, x, y, z):
        """Build from one condition per axis (both sides) or a ``(lower, upper)`` pair each."""
        kw = {}
        for a, spec in zip(AXES, (x, y, z)):
            lo, hi = spec if isinstance(spec, (tuple, list)) else (spec, spec)
            kw[f"{a}_lower"], kw[f"{a}_upper"] = lo, hi
        return cls(**kw)

    @classmethod
    def all_periodic(cls):
        return cls.from_axes(Periodic(), Periodic(), Periodic())

    def face(self, axis, side):
        return getattr(self, f"{AXES[axis]}_{SIDES[side]}")

    @property
    def periodic(self):
        """Per-axis periodic flags, as the operators take them."""
        return tuple(isinstance(self.face(a, 0), Periodic) for a in range(3))

    def with_interfaces(self, faces):
        """These conditions with ``Interface()`` on ``faces`` ((axis, side) pairs: the
        block faces a rank shares with its neighbours)."""
        if not faces:
            return self
        kw = {name: getattr(self, name) for name in FACE_NAMES}
        for axis, side in faces:
            kw[f"{AXES[axis]}_{SIDES[side]}"] = Interface()
        return type(self)(**kw)

    def check(self, field):
        """Raise BoundaryError unless these conditions fit ``field`` (components, face shapes)."""
        for a in range(3):
            for s in range(2):
                bc = self.face(a, s)
                name = f"{AXES[a]}_{SIDES[s]}"
                if isinstance(bc, FreeSlip) and field.components != 3:
                    raise BoundaryError(f"{name} = FreeSlip() on {field.name!r} with "
                                        f"{field.components} components: allowed only for "
                                        f"3-component vector fields")
                if isinstance(bc, (Dirichlet, Neumann, Inflow)):
                    _cached_face_array(bc, field, a, name)


#: checked, padded face arrays per condition object (conditions are frozen, compared by
#: identity) and field layout: ``fill_halo`` runs several times per fluid step
_FACE_ARRAYS = weakref.WeakKeyDictionary()


def _cached_face_array(bc, field, axis, name):
    """``_face_array`` of the condition's value, computed once per field layout."""
    key = (field.components, field.halo, tuple(field.grid.shape), axis)
    per_bc = _FACE_ARRAYS.setdefault(bc, {})
    if key not in per_bc:
        per_bc[key] = _face_array(_raw_value(bc), field, axis, name)
    return per_bc[key]


def _raw_value(bc):
    """The value or gradient carried by a Dirichlet, Neumann or Inflow condition."""
    if isinstance(bc, Dirichlet):
        return bc.value
    if isinstance(bc, Inflow):
        return bc.superficial_velocity
    return bc.gradient


def _face_array(raw, field, axis, name):
    """Face values broadcastable to ``(components, N_b, N_c)`` over the extended face."""
    v = np.asarray(raw, dtype=np.float64)
    c = field.components
    h = field.halo
    face_shape = tuple(n for b, n in enumerate(field.grid.shape) if b != axis)
    if not np.all(np.isfinite(v)):
        raise BoundaryError(f"{name} on {field.name!r}: values must be finite")
    if v.ndim == 0:
        return v.reshape(1, 1, 1)
    if v.ndim == 1:
        if v.size != c:
            raise BoundaryError(f"{name} on {field.name!r}: per-component value of length "
                                f"{v.size}, expected {c} (components)")
        return v.reshape(c, 1, 1)
    if v.ndim == 2:
        v = v[None]
    if v.ndim != 3 or v.shape[1:] != face_shape or v.shape[0] not in (1, c):
        raise BoundaryError(f"{name} on {field.name!r}: face array of shape {np.shape(raw)}, "
                            f"expected {face_shape} or {(c,) + face_shape}")
    return np.pad(v, ((0, 0), (h, h), (h, h)), mode="edge")


def fill_halo(field, bcs):
    """Fill the ghost cells of ``field`` in place from boundary conditions ``bcs``.

    Parameters
    ----------
    field : Field
        Any halo width; the interior must be set.
    bcs : BoundaryConditions

    Returns
    -------
    Field
        The same field (for chaining).

    Notes
    -----
    Dirichlet ``phi_g = 2 v - phi_m``, Neumann ``phi_g = phi_m + g 2 d_m`` (outward normal),
    periodic copies; see the module docstring for the geometry and accuracy.
    """
    bcs.check(field)
    h = field.halo
    if h == 0:
        return field
    grid = field.grid
    for axis in range(3):
        n = grid.shape[axis]
        view = np.moveaxis(field.data, axis + 1, 1)  # (c, N_axis, N_b, N_c), a view
        for side in range(2):
            bc = bcs.face(axis, side)
            name = f"{AXES[axis]}_{SIDES[side]}"
            # ghost k (k = 0..h-1 outward) mirrors interior cell k (inward) and wraps to
            # the interior cell k from the opposite face; basic slices (views, no copies)
            inward_from_upper = slice(h + n - 1, n - 1, -1)  # h + n - 1, ..., n (n >= 1)
            if side == 0:
                ghost, mirror, wrap = slice(h - 1, None, -1), slice(h, 2 * h), inward_from_upper
            else:
                ghost, mirror, wrap = slice(h + n, 2 * h + n), inward_from_upper, slice(h, 2 * h)
            if isinstance(bc, Interface):  # the halo exchange fills these ghosts
                continue
            if isinstance(bc, Periodic):
                view[:, ghost] = view[:, wrap]
            elif isinstance(bc, (Dirichlet, Inflow)):
                v = _cached_face_array(bc, field, axis, name)[:, None]
                view[:, ghost] = 2.0 * v - view[:, mirror]
            elif isinstance(bc, Outflow):
                view[:, ghost] = view[:, mirror]
            elif isinstance(bc, Neumann):
                ks = np.arange(h)
                centres, faces = grid.centers[axis], grid.faces[axis]
                dist = 2.0 * (centres[ks] - faces[0]) if side == 0 else \
                    2.0 * (faces[-1] - centres[n - 1 - ks])
                g = _cached_face_array(bc, field, axis, name)[:, None]
                view[:, ghost] = view[:, mirror] + g * dist[None, :, None, None]
            else:  # FreeSlip
                tangential = [c for c in range(3) if c != axis]
                view[axis, ghost] = -view[axis, mirror]
                for c in tangential:
                    view[c, ghost] = view[c, mirror]
    return field
