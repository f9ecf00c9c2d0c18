"""Cell-centred scalar and vector fields with ghost-cell halos.

Layout: one C-contiguous float64 array ``data`` of shape
``(components, nx + 2h, ny + 2h, nz + 2h)``; the last axis (z) is fastest. Interior cell
``(i, j, k)`` of the grid is ``data[c, i + h, j + h, k + h]``; halo index ``h - 1`` is the
ghost cell touching the lower face, ``h + n`` the one touching the upper face.
``interior`` is a writable view (no copy). Ghost values are filled by
``grainflow.numerics.boundaries.fill_halo``.
"""

from __future__ import annotations

import numpy as np

from grainflow.numerics.grids import GridError, StructuredGrid


class Field:
    """Cell-centred field of ``components`` values per cell with a halo of ``halo`` cells.

    Parameters
    ----------
    grid : StructuredGrid
    components : int
        1 for a scalar (pressure [Pa], void fraction [-]), 3 for a vector (velocity [m/s]).
    halo : int
        Ghost cells per side (default 1; second-order operators need 1).
    name : str
        Label used in error messages and output.
    data : ndarray, optional
        Existing array of the full shape to wrap (not copied if already float64, C-order).
    """

    __slots__ = ("grid", "components", "halo", "name", "data")

    def __init__(self, grid, components=1, halo=1, name="field", data=None):
        if not isinstance(grid, StructuredGrid):
            raise TypeError(f"{name}: grid must be a StructuredGrid, got {type(grid).__name__}")
        for key, value, low in (("components", components, 1), ("halo", halo, 0)):
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < low:
                raise GridError(f"{name}.{key} = {value!r}: allowed an integer >= {low}")
        if halo > min(grid.shape):
            raise GridError(f"{name}.halo = {halo!r} cells: allowed <= {min(grid.shape)} "
                            f"(fewest cells on an axis of grid shape {grid.shape})")
        self.grid = grid
        self.components = int(components)
        self.halo = int(halo)
        self.name = name
        shape = self.full_shape
        if data is None:
            self.data = np.zeros(shape, dtype=np.float64)
        else:
            data = np.ascontiguousarray(data, dtype=np.float64)
            if data.shape != shape:
                raise GridError(f"{name}.data shape = {data.shape}: expected {shape} "
                                f"(components, nx+2h, ny+2h, nz+2h)")
            self.data = data

    @property
    def full_shape(self):
        h = self.halo
        return (self.components,) + tuple(n + 2 * h for n in self.grid.shape)

    @property
    def shape(self):
        """Interior shape ``(components, nx, ny, nz)``."""
        return (self.components,) + tuple(self.grid.shape)

    @property
    def interior_slices(self):
        h = self.halo
        return (slice(None),) + tuple(slice(h, h + n) for n in self.grid.shape)

    @property
    def interior(self):
        """Writable view of the interior cells, shape ``(components, nx, ny, nz)``."""
        return self.data[self.interior_slices]

    def component(self, c):
        """View of component ``c`` including the halo, shape ``(nx+2h, ny+2h, nz+2h)``."""
        return self.data[c]

    def copy(self, name=None):
        return Field(self.grid, self.components, self.halo, name or self.name, self.data.copy())

    def zeros_like(self, name=None, components=None):
        return Field(self.grid, components or self.components, self.halo, name or self.name)

    def set_interior(self, values):
        """Assign ``values`` broadcastable to ``(components, nx, ny, nz)``."""
        self.interior[...] = values
        return self

    @classmethod
    def from_function(cls, grid, function, components=1, halo=1, name="field",
                      periodic=(False, False, False), include_halo=False):
        """Field with ``function(x, y, z)`` [returns shape (components, ...) or (...)] sampled
        at the cell centres; with ``include_halo`` also at the ghost centres (mirrored or
        wrapped geometry, see ``StructuredGrid.extended_centers``)."""
        f = cls(grid, components, halo, name)
        if include_halo:
            coords = [grid.extended_centers(a, halo, periodic[a]) for a in range(3)]
            target = f.data
        else:
            coords = list(grid.centers)
            target = f.interior
        x, y, z = np.meshgrid(*coords, indexing="ij")
        target[...] = np.asarray(function(x, y, z), dtype=np.float64)
        return f

    def __repr__(self):
        return (f"Field({self.name!r}, components={self.components}, halo={self.halo}, "
                f"grid shape={self.grid.shape})")


def scalar_field(grid, halo=1, name="scalar"):
    """Scalar (1-component) field of zeros."""
    return Field(grid, 1, halo, name)


def vector_field(grid, halo=1, name="vector"):
    """3-component vector field of zeros."""
    return Field(grid, 3, halo, name)
