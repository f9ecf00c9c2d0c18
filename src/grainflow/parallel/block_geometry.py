"""Geometry of a rank's block of a structured grid: the conductances of its faces, the
harmonic face means of a cell coefficient and the face transmissibilities of the pressure
operator (eqs. (2)-(3) of ``numerics.poisson``), computed from the whole grid's face
coordinates so that a block face carries exactly the values the undivided grid has there.
"""

from __future__ import annotations

import numpy as np


def block_axis_geometry(faces, periodic, lo, hi):
    """``(conductance, widths)`` of the block's faces ``lo..hi`` along one axis:
    ``1 / (h_l + h_r)`` of each face [1/m] (zero on a non-periodic boundary face and on the
    single face of a one-cell periodic axis) and the widths of the cells on either side
    ``(h_l, h_r)`` [m], from the whole axis's face coordinates (wrapped when periodic)."""
    f = np.asarray(faces, np.float64)
    n = f.size - 1
    centre = 0.5 * (f[:-1] + f[1:])
    hl = np.ones(hi - lo + 1)
    hr = np.ones(hi - lo + 1)
    conductance = np.zeros(hi - lo + 1)
    for local, g in enumerate(range(lo, hi + 1)):
        if 0 < g < n:
            hl[local], hr[local] = f[g] - centre[g - 1], centre[g] - f[g]
        elif periodic and n > 1:  # the wrapped face (g = 0 or g = n)
            hl[local], hr[local] = f[n] - centre[n - 1], centre[0] - f[0]
        else:
            continue
        conductance[local] = 1.0 / (hl[local] + hr[local])
    return conductance, hl, hr


def face_harmonic_means(halo_values, geometry):
    """The distance-weighted harmonic mean ``(h_l + h_r) / (h_l / e_l + h_r / e_r)`` of a
    cell field on every face of a block (eq. (3) of ``numerics.poisson``), per axis
    ``n_a + 1`` faces (face i between cells i - 1 and i); zero where either side is <= 0 (a
    blocked cell, or an unfilled ghost at a box face).

    ``halo_values``: the block's field with one halo layer ``(n_x + 2, n_y + 2, n_z + 2)``,
    ghosts filled; ``geometry``: per axis ``(conductance, h_l, h_r)`` of
    :func:`block_axis_geometry`."""
    out = []
    shape = tuple(n - 2 for n in halo_values.shape)
    for a in range(3):
        _, hl, hr = geometry[a]
        n = shape[a]
        index_l = [slice(1, -1)] * 3
        index_r = [slice(1, -1)] * 3
        index_l[a] = slice(0, n + 1)      # cell on the lower side of face i: i - 1
        index_r[a] = slice(1, n + 2)      # cell on the upper side of face i: i
        lo, hi = halo_values[tuple(index_l)], halo_values[tuple(index_r)]
        along = [1, 1, 1]
        along[a] = -1
        hl_, hr_ = hl.reshape(along), hr.reshape(along)
        with np.errstate(divide="ignore", invalid="ignore"):
            face = (hl_ + hr_) / (hl_ / lo + hr_ / hi)
        out.append(np.where((lo > 0) & (hi > 0), face, 0.0))
    return out


def block_transmissibilities(face_eps, faces, periodic, block):
    """``T_f = eps_f a_f / (h_l + h_r)`` (eq. (2) of ``numerics.poisson``) on the
    ``n_a + 1`` faces of a block per axis, from the face coefficients ``face_eps`` of those
    faces and the whole grid's face coordinates ``faces``; zero on a non-periodic box face."""
    widths = [np.diff(f[lo:hi + 1]) for f, (lo, hi) in zip(faces, block)]
    out = []
    for a in range(3):
        conductance = block_axis_geometry(faces[a], periodic[a], *block[a])[0]
        b, c = [d for d in range(3) if d != a]
        shape, sb, sc = [1, 1, 1], [1, 1, 1], [1, 1, 1]
        shape[a], sb[b], sc[c] = -1, -1, -1
        area = widths[b].reshape(sb) * widths[c].reshape(sc)
        out.append(np.ascontiguousarray(face_eps[a] * conductance.reshape(shape) * area))
    return out
