"""Blocked cells: solid obstacles (ribs, baffles, tubes as boxes) inside a structured grid.

A blocked cell is a grid cell filled by a solid. The flow solver keeps its velocity at zero,
lets no flux cross any of its faces (its pressure coefficient is zero: ``numerics.poisson``,
"Blocked cells") and treats the faces it shares with fluid cells as no-slip walls. This
module holds the geometry only:

* ``box_mask`` turns axis-aligned boxes ``[lower, upper]`` [m] into a cell mask, snapping each
  corner to the nearest grid line and reporting the corners that were moved;
* ``BlockedCells`` derives from the mask what the solver needs: the open-face masks (a face is
  open when neither adjacent cell is blocked; box-boundary faces take their one cell) and the
  *wall links*, every (fluid cell, face) pair whose neighbour across the face is blocked, with
  the wall distance ``h_w = |x_f - x_c|`` from the fluid cell's centre to the solid face.

A no-slip face at distance ``h_w`` carries the viscous flux ``nu (0 - u_c) / h_w`` per unit
area (the same one-sided wall gradient as a box wall with its ghost ``u_g = -u_c``); the
collocated solver's compact face gradient would instead use the centre distance
``x_R - x_L`` and the blocked cell's value, which the solver corrects per wall link.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from grainflow.numerics.grids import AXES


def _snap(coordinate, lines):
    """Index of the grid line nearest to ``coordinate`` and that line's coordinate."""
    i = int(np.argmin(np.abs(lines - coordinate)))
    return i, float(lines[i])


def box_mask(grid, boxes, key="fluid.solids"):
    """Cell mask of axis-aligned solid boxes.

    Parameters
    ----------
    grid : StructuredGrid
    boxes : sequence of (lower, upper)
        Corners [m] of each box (3 floats each, lower < upper on every axis). Each corner
        coordinate is snapped to the nearest grid line (face coordinate).
    key : str
        Name used in messages (``fluid.solids[i].lower`` ...).

    Returns
    -------
    mask : ndarray of bool (nx, ny, nz)
        True in the cells inside a box.
    snapped : list of (lower, upper)
        The boxes' corners on the grid lines [m] (tuples of 3 floats).
    moved : list of str
        One line per corner coordinate that was not on a grid line (where it was snapped),
        for a warning.

    Raises
    ------
    ValueError
        A corner outside the domain, or a box that covers no cell after snapping.
    """
    mask = np.zeros(tuple(grid.shape), dtype=bool)
    moved, snapped_boxes = [], []
    for b, (lower, upper) in enumerate(boxes):
        index, corners = [], ([], [])
        for a in range(3):
            lines = np.asarray(grid.faces[a])
            span = []
            for side, value in (("lower", lower[a]), ("upper", upper[a])):
                name = f"{key}[{b}].{side}[{a}]"
                if not lines[0] - 1e-12 <= value <= lines[-1] + 1e-12:
                    raise ValueError(f"{name} = {value!r} m: allowed {lines[0]:.6g} <= "
                                     f"{AXES[a]} <= {lines[-1]:.6g} (the domain)")
                i, snapped = _snap(value, lines)
                tol = 1e-9 * max(abs(lines[-1] - lines[0]), 1.0)
                if abs(snapped - value) > tol:
                    moved.append(f"{name} = {value:.6g} m snapped to the grid line "
                                 f"{snapped:.6g} m")
                span.append(i)
                corners[0 if side == "lower" else 1].append(snapped)
            if span[1] <= span[0]:
                raise ValueError(f"{key}[{b}]: {AXES[a]} from {lower[a]!r} to {upper[a]!r} m "
                                 f"covers no cell of the grid after snapping to grid lines "
                                 f"(allowed: lower < upper, at least one cell wide)")
            index.append(slice(span[0], span[1]))
        mask[tuple(index)] = True
        snapped_boxes.append((tuple(corners[0]), tuple(corners[1])))
    return mask, snapped_boxes, moved


@dataclasses.dataclass(frozen=True)
class WallLinks:
    """The fluid cells of one (axis, side) whose neighbour across that face is blocked.

    Attributes
    ----------
    axis, side : int
        Face normal axis and side of the fluid cell (0 lower, 1 upper).
    cells : tuple of 3 int arrays
        Interior indices (i, j, k) of the fluid cells.
    neighbours : tuple of 3 int arrays
        Halo-1 indices of the blocked neighbour (periodic wrap applied), for arrays with a
        one-cell halo.
    face : int array
        Index along ``axis`` of the shared face in the axis's face arrays (n_a + 1 faces).
    inv_wall_distance : float array
        ``1 / h_w`` [1/m], ``h_w`` the distance from the fluid cell's centre to the face.
    """

    axis: int
    side: int
    cells: tuple
    neighbours: tuple
    face: np.ndarray
    inv_wall_distance: np.ndarray


def check_solid_mask(mask, shape, whole=True):
    """Refuse a solid mask that does not have the grid's ``shape``, or, for the ``whole``
    grid's mask, that blocks every cell (one line each)."""
    if mask.shape != tuple(shape):
        raise ValueError(f"blocked-cell mask has shape {mask.shape}, the grid has "
                         f"{tuple(shape)} cells")
    if whole and mask.all():
        raise ValueError("every cell of the grid is blocked by solids: at least one fluid "
                         "cell must remain")


class BlockedCells:
    """Geometry of the blocked cells of one grid (module docstring).

    Parameters
    ----------
    grid : StructuredGrid
    mask : ndarray of bool (nx, ny, nz)
        True in blocked cells; at least one cell must stay open.
    periodic : tuple of 3 bool
        Periodic axes (a blocked cell next to a periodic face blocks the wrapped face too).
    neighbours : dict, optional
        On one rank's block of a decomposed grid (``grid`` the block's, ``periodic`` its own
        periodic axes): ``{(axis, side): layer}``, the mask of the whole grid's cells across
        each face the block shares with another block (``layer`` the mask's shape with
        length 1 along ``axis``), so that the faces and links at that face are the whole
        grid's. A block may then be wholly blocked (the open cell is checked on the whole
        grid) and ``fluid_volume`` is the block's.

    Attributes
    ----------
    mask, open : bool arrays (nx, ny, nz)
    open_faces : list of 3 float arrays
        1.0 on open faces, 0.0 on faces touching a blocked cell; shape of the solver's face
        arrays (``n_a + 1`` on axis a, the interior cells on the others).
    links : list of WallLinks
        One per (axis, side) with at least one fluid cell against a blocked cell.
    fluid_volume : float
        Volume of the open cells [m^3].
    """

    def __init__(self, grid, mask, periodic, neighbours=None):
        mask = np.asarray(mask, dtype=bool)
        # a block's cells may all be solid; the whole grid's may not
        check_solid_mask(mask, grid.shape, whole=neighbours is None)
        self.neighbours = {key: np.asarray(layer, dtype=bool)
                           for key, layer in (neighbours or {}).items()}
        self.grid = grid
        self.mask = mask
        self.open = ~mask
        self.periodic = tuple(bool(p) for p in periodic)
        self.fluid_volume = float(grid.cell_volumes[self.open].sum())
        self.open_faces = [self._open_faces(a) for a in range(3)]
        self.links = [link for a in range(3) for s in range(2)
                      for link in [self._links(a, s)] if link is not None]

    def _padded(self, axis, boundary_value):
        """The mask with one extra cell each side of ``axis``: the neighbour block's cell
        across a shared face (``neighbours``), the wrapped cell on a periodic axis,
        ``boundary_value`` (None: a copy of the boundary cell) otherwise."""
        layers = []
        for side in (0, 1):
            own = np.take(self.mask, [0 if side == 0 else -1], axis=axis)
            if (axis, side) in self.neighbours:
                layers.append(self.neighbours[(axis, side)])
            elif self.periodic[axis]:
                layers.append(np.take(self.mask, [-1 if side == 0 else 0], axis=axis))
            elif boundary_value is None:
                layers.append(own)
            else:
                layers.append(np.full_like(own, boundary_value))
        return np.concatenate([layers[0], self.mask, layers[1]], axis=axis)

    def _open_faces(self, axis):
        padded = self._padded(axis, None)
        n = self.mask.shape[axis]
        lo = np.take(padded, np.arange(n + 1), axis=axis)
        hi = np.take(padded, np.arange(1, n + 2), axis=axis)
        return np.ascontiguousarray(~(lo | hi), dtype=np.float64)

    def _links(self, axis, side):
        padded = self._padded(axis, False)
        n = self.mask.shape[axis]
        neighbour = np.take(padded, np.arange(n) + (0 if side == 0 else 2), axis=axis)
        cells = np.nonzero(self.open & neighbour)
        if cells[0].size == 0:
            return None
        along = cells[axis]
        face = along + side
        faces = np.asarray(self.grid.faces[axis])
        centres = np.asarray(self.grid.centers[axis])
        inv_wall = 1.0 / np.abs(faces[face] - centres[along])
        halo = [c + 1 for c in cells]
        halo[axis] = halo[axis] + (-1 if side == 0 else 1)
        if self.periodic[axis]:
            halo[axis] = (halo[axis] - 1) % n + 1
        return WallLinks(axis, side, cells, tuple(halo), face, inv_wall)
