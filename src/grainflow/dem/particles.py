"""Particle data as a structure of arrays in resizable storage.

Each field (position, velocity, ...) lives in a storage array whose first axis, the
*capacity*, is at least the number of rows in use. The rows in use are, in order:

* the ``count`` **owned** particles, rows ``0 .. count - 1``: the particles this model (or,
  in a decomposed run, this rank) integrates;
* the ``ghost_count`` **ghost** particles, rows ``count .. total - 1``: read-only copies of
  particles owned elsewhere (neighbour ranks, periodic images), which a pair kernel may see
  as partners; nothing integrates them and checkpoints do not store them.

``particles.position`` etc. are the owned rows, ``storage[:count]``: C-contiguous views (a
leading slice of a C-contiguous array), so every kernel gets the same arrays, the same bits
and the same compiled signature (Numba layout ``'C'``) as with arrays of exactly ``count``
rows. ``particles.with_ghosts(name)`` is the owned and ghost rows together,
``particles.ghost_rows(name)`` the ghost rows alone.

Adding rows beyond the capacity reallocates every field at ``max(rows, 1.5 x capacity)``
(amortised O(1) per row). A reallocation, and any change of ``count`` or ``ghost_count``,
replaces the views: take ``particles.position`` anew after ``append``, ``remove``,
``set_ghosts``, ``clear_ghosts`` or ``reserve`` rather than keep an older one.
``permute`` and assignment of a whole field write into the storage, so views taken before
them stay valid and see the new values.
"""

import numpy as np

FLOAT = np.float64

#: (dtype, shape of one row) of every field
_LAYOUT = {
    "position": (FLOAT, (3,)),
    "velocity": (FLOAT, (3,)),
    "angular_velocity": (FLOAT, (3,)),
    "radius": (FLOAT, ()),
    "mass": (FLOAT, ()),
    "inertia": (FLOAT, ()),
    "material": (np.int32, ()),
    "ident": (np.int64, ()),
}

#: geometric growth factor of the storage (``reserve``)
GROWTH = 1.5
#: smallest capacity a reallocation gives [rows]
MIN_CAPACITY = 8


class _OwnedRows:
    """A field of ``Particles``: reading gives the owned rows (a view of the storage kept in
    the instance's ``__dict__``, so a read costs what a plain attribute does); assignment
    copies the values into the owned rows (``Particles._assign``)."""

    def __set_name__(self, owner, name):
        self.name = name
        dtype, row = _LAYOUT[name]
        shape = "(N, 3)" if row else "(N,)"
        self.__doc__ = (f"The owned rows of ``{name}``, {shape} {np.dtype(dtype).name} (a "
                        f"view of the storage); assignment copies into them.")

    def __set__(self, particles, value):
        particles._assign(self.name, value)


class Particles:
    """Particle state, one row per particle (SI units), in resizable storage (module
    docstring: owned rows, then ghost rows).

    Parameters
    ----------
    position, velocity, angular_velocity : (N, 3) float64  [m], [m/s], [rad/s]
    radius, mass, inertia : (N,) float64  [m], [kg], [kg m^2] (solid sphere I = 2/5 m r^2)
    material : (N,) int32  index into the material list
    ident : (N,) int64  permanent particle id (arrays are reordered for locality)
        The initial owned rows. Arrays that are C-contiguous and of the field's dtype
        become the storage as they are (no copy; the capacity is then N), others are
        converted.

    Attributes
    ----------
    position, velocity, angular_velocity, radius, mass, inertia, material, ident : ndarray
        The owned rows of each field (C-contiguous views of the storage). Assigning an
        array of the same shape, ``particles.position = x``, copies ``x`` into them (the
        storage and the views already handed out are kept); an array of another row count
        raises ValueError: rows are added and removed by ``append`` and ``remove`` only.
    reallocations : int
        How many times the storage has been reallocated to a larger capacity.

    Notes
    -----
    Pickling and ``copy.copy`` / ``copy.deepcopy`` store the owned rows under the field
    names (the state of the earlier dataclass of exactly N rows, which therefore still
    unpickles) and the ghost rows, if any, under ``"ghosts"``; the copy gets storage of its
    own with the capacity of its rows.
    """

    FIELDS = tuple(_LAYOUT)

    position = _OwnedRows()
    velocity = _OwnedRows()
    angular_velocity = _OwnedRows()
    radius = _OwnedRows()
    mass = _OwnedRows()
    inertia = _OwnedRows()
    material = _OwnedRows()
    ident = _OwnedRows()

    def __init__(self, position, velocity, angular_velocity, radius, mass, inertia,
                 material, ident):
        given = dict(position=position, velocity=velocity, angular_velocity=angular_velocity,
                     radius=radius, mass=mass, inertia=inertia, material=material,
                     ident=ident)
        rows = _checked_rows(given, "Particles")
        storage = {}
        for name, value in rows.items():
            storage[name] = np.ascontiguousarray(value, _LAYOUT[name][0])
        self._storage = storage
        self._count = len(rows["position"])
        self._ghost_count = 0
        self._capacity = self._count
        self.reallocations = 0
        self._refresh_views()

    @classmethod
    def from_spheres(cls, position, radius, density, material=None, velocity=None,
                     angular_velocity=None):
        """Solid spheres from centres [m], radii [m] and per-particle density [kg/m^3]
        (scalars are broadcast to every particle); velocities [m/s] and angular velocities
        [rad/s] default to zero, materials to 0, ids to ``0 .. N-1``."""
        position = np.ascontiguousarray(position, FLOAT).reshape(-1, 3)
        n = position.shape[0]
        radius = np.ascontiguousarray(np.broadcast_to(np.asarray(radius, FLOAT), (n,)))
        density = np.broadcast_to(np.asarray(density, FLOAT), (n,))
        mass = density * (4.0 / 3.0) * np.pi * radius**3
        zeros = np.zeros((n, 3), FLOAT)
        return cls(
            position=position.copy(),
            velocity=zeros.copy() if velocity is None else np.array(
                np.broadcast_to(velocity, (n, 3)), FLOAT),
            angular_velocity=zeros.copy() if angular_velocity is None else np.array(
                np.broadcast_to(angular_velocity, (n, 3)), FLOAT),
            radius=radius.copy(),
            mass=np.ascontiguousarray(mass),
            inertia=np.ascontiguousarray(0.4 * mass * radius**2),
            material=np.zeros(n, np.int32) if material is None else np.array(
                np.broadcast_to(material, (n,)), np.int32),
            ident=np.arange(n, dtype=np.int64),
        )

    # ------------------------------------------------------------------ sizes
    @property
    def count(self):
        """Number of owned particles (rows ``0 .. count - 1``)."""
        return self._count

    @property
    def ghost_count(self):
        """Number of ghost particles (rows ``count .. total - 1``)."""
        return self._ghost_count

    @property
    def total(self):
        """Owned plus ghost particles: the rows in use."""
        return self._count + self._ghost_count

    @property
    def capacity(self):
        """Rows the storage holds (>= ``total``)."""
        return self._capacity

    # ------------------------------------------------------------------ views
    def with_ghosts(self, name):
        """Field ``name``'s owned and ghost rows, ``(total,)`` or ``(total, 3)``
        (C-contiguous view of the storage, owned rows first)."""
        return self._storage[name][:self.total]

    def ghost_rows(self, name):
        """Field ``name``'s ghost rows, ``(ghost_count,)`` or ``(ghost_count, 3)`` (view of
        the storage; ghost k is row ``count + k`` of ``with_ghosts``)."""
        return self._storage[name][self._count:self.total]

    def arrays(self):
        """The owned rows of every field, ``{name: view}`` (what a checkpoint stores)."""
        return {name: self.__dict__[name] for name in self.FIELDS}

    def by_ident(self):
        """Copies of the owned rows of every field ordered by ident, ``{name: array}``
        (what the snapshots store)."""
        order = np.argsort(self.ident)
        return {name: self.__dict__[name][order] for name in self.FIELDS}

    def ghost_arrays(self):
        """The ghost rows of every field, ``{name: view}``."""
        return {name: self.ghost_rows(name) for name in self.FIELDS}

    # ------------------------------------------------------------------ changes
    def reserve(self, rows):
        """Make the capacity at least ``rows``; a reallocation gives
        ``max(rows, 1.5 x capacity, 8)`` rows and keeps the rows in use."""
        rows = int(rows)
        if rows <= self._capacity:
            return
        capacity = max(rows, int(GROWTH * self._capacity), MIN_CAPACITY)
        used = self.total
        for name, old in self._storage.items():
            new = np.empty((capacity,) + old.shape[1:], old.dtype)
            new[:used] = old[:used]
            self._storage[name] = new
        self._capacity = capacity
        self.reallocations += 1
        self._refresh_views()

    def append(self, **fields):
        """Add owned particles after the present ones.

        Parameters
        ----------
        **fields : array_like
            One value per field of ``FIELDS`` (every field is needed; ``append(
            **other.arrays())`` appends another ``Particles``' owned rows), each of k rows,
            ``(k, 3)`` or ``(k,)``; a single row may be given without its row axis. Units as
            in the class docstring; values are cast to the field's dtype within their kind
            (``casting="same_kind"``). ``ident`` are the new particles' permanent ids (the
            caller keeps them unique).

        The new particles become rows ``count .. count + k - 1``; the ghost rows, if any, move
        behind them (the same ghosts in the same order, ghost k at row ``count + k``).
        """
        rows = _checked_rows(fields, "append", single_row=True)
        k = len(rows["position"])
        n, g = self._count, self._ghost_count
        self.reserve(n + k + g)
        for name, values in rows.items():
            store = self._storage[name]
            if g:
                store[n + k:n + k + g] = store[n:n + g]
            np.copyto(store[n:n + k], values, casting="same_kind")
        self._count = n + k
        self._refresh_views()

    def remove(self, which):
        """Remove owned particles, keeping the others in their order (compacting).

        Parameters
        ----------
        which : (count,) bool array or int array
            The rows to remove: a mask over the owned rows, or their indices (repeats
            allowed).

        Returns
        -------
        kept : (count_after,) int64
            The old row of every remaining particle (new row k = old row ``kept[k]``), to
            compact other per-particle arrays the same way. The ghost rows, if any, move
            down behind the owned ones, unchanged.
        """
        n, g = self._count, self._ghost_count
        which = np.asarray(which)
        if which.dtype == bool:
            if which.shape != (n,):
                raise ValueError(f"remove: a mask of shape {which.shape} for {n} particles")
            keep = ~which
        elif which.size and which.dtype.kind not in "iu":
            raise TypeError(f"remove: indices of dtype {which.dtype}, integers or a mask "
                            f"needed")
        else:
            keep = np.ones(n, bool)
            keep[which.astype(np.int64).reshape(-1)] = False
        kept = np.flatnonzero(keep)
        m = kept.size
        for store in self._storage.values():
            store[:m] = store[:n][kept]
            if g:
                store[m:m + g] = store[n:n + g]
        self._count = m
        self._refresh_views()
        return kept

    def permute(self, order):
        """Reorder the owned rows: new row k = old row ``order[k]`` (``order`` a
        permutation of ``range(count)``). Written into the storage: views taken before see
        the new order; the ghost rows are not touched."""
        order = np.asarray(order)
        if order.shape != (self._count,):
            raise ValueError(f"permute: an order of shape {order.shape} for "
                             f"{self._count} particles (remove changes the count)")
        n = self._count
        for store in self._storage.values():
            store[:n] = store[:n][order]

    def set_ghosts(self, arrays):
        """Fill the ghost region, replacing any ghosts there.

        Parameters
        ----------
        arrays : dict of array_like
            One value per field of ``FIELDS`` (every field is needed), each of m rows,
            ``(m, 3)`` or ``(m,)`` (units as in the class docstring): the ghosts become rows
            ``count .. count + m - 1``.
        """
        rows = _checked_rows(arrays, "set_ghosts")
        m = len(rows["position"])
        n = self._count
        self._ghost_count = 0
        self.reserve(n + m)
        for name, values in rows.items():
            np.copyto(self._storage[name][n:n + m], values, casting="same_kind")
        self._ghost_count = m

    def clear_ghosts(self):
        """Drop every ghost (``ghost_count = 0``; the owned rows are not touched)."""
        self._ghost_count = 0

    def _assign(self, name, value):
        """``particles.NAME = value``: copy ``value`` into the owned rows of ``name``
        (same shape required; same-kind casting, e.g. int64 ids into the int32
        materials)."""
        target = self.__dict__[name]
        value = np.asarray(value)
        if value.shape != target.shape:
            raise ValueError(
                f"particles.{name} = array of shape {value.shape}: the owned rows are "
                f"{target.shape}; add or remove particles with append / remove")
        np.copyto(target, value, casting="same_kind")

    def _refresh_views(self):
        """Put the owned rows' views of the present storage and count in ``__dict__``."""
        n = self._count
        for name, store in self._storage.items():
            self.__dict__[name] = store[:n]

    # ------------------------------------------------------------------ copies
    def __getstate__(self):
        state = {name: self.__dict__[name] for name in self.FIELDS}
        if self._ghost_count:
            state["ghosts"] = self.ghost_arrays()
        return state

    def __setstate__(self, state):
        self.__init__(**{name: np.array(state[name], _LAYOUT[name][0])
                         for name in self.FIELDS})
        if state.get("ghosts"):
            self.set_ghosts(state["ghosts"])

    def __repr__(self):
        return (f"Particles(count={self._count}, ghost_count={self._ghost_count}, "
                f"capacity={self._capacity})")

    # ------------------------------------------------------------------ diagnostics
    def kinetic_energy(self):
        """Translational and rotational kinetic energy of the owned particles [J]."""
        translational = 0.5 * float(np.dot(self.mass, np.einsum("ij,ij->i", self.velocity, self.velocity)))
        rotational = 0.5 * float(np.dot(self.inertia, np.einsum("ij,ij->i", self.angular_velocity,
                                                                self.angular_velocity)))
        return translational, rotational


def _checked_rows(fields, caller, single_row=False):
    """``{name: array}`` of every field, checked: all of ``Particles.FIELDS`` present and no
    other, each with the field's row shape and all with the same number of rows. With
    ``single_row`` a value without the row axis is taken as one row."""
    missing = [name for name in _LAYOUT if name not in fields]
    unknown = [name for name in fields if name not in _LAYOUT]
    if missing or unknown:
        raise KeyError(f"{caller}: fields missing {missing}, unknown {unknown}; needed "
                       f"{list(_LAYOUT)}")
    rows = {}
    for name, (dtype, row) in _LAYOUT.items():
        value = np.asarray(fields[name])
        if single_row and value.ndim == len(row):
            value = value[None]
        if value.ndim != len(row) + 1 or value.shape[1:] != row:
            raise ValueError(f"{caller}: {name} of shape {value.shape}, rows of shape {row} "
                             f"needed")
        rows[name] = value
    counts = {len(value) for value in rows.values()}
    if len(counts) != 1:
        raise ValueError(f"{caller}: the fields have different row counts "
                         f"{ {name: len(v) for name, v in rows.items()} }")
    return rows
