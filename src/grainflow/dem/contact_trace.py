"""Force against time of chosen contacts (``[output] contact_trace``).

Each traced contact is a particle pair ``[i, j]`` or a particle and a domain-face wall
``[i, "y-"]`` (permanent particle ids, as in the snapshots). ``ContactTrace`` is the
DEMModel's ``contact_probe``: before each force evaluation it copies the contact state
(tangential spring or force) the kernels start from, after it evaluates the kernels' own
pointwise contact function (``soft_sphere.build_force_kernels(...)["contact"]``) with that
state and the same geometry, so the traced force is the one the kernels applied. One row per
step at which the contact touches::

    time [s], step, contact (index in output.contact_trace), particle, partner (particle
    id; -1 for a wall), overlap [m], normal_force [N] (repulsive > 0), tangential_force [N]
    (magnitude), fx, fy, fz [N] (force on ``particle``), nx, ny, nz (unit normal from
    ``particle`` to its partner)
"""

import math

import numpy as np

from grainflow.dem.soft_sphere import WALL_PLANE
from grainflow.numerics.neighbors import minimum_image

FACES = ("x-", "x+", "y-", "y+", "z-", "z+")
COLUMNS = ("time", "step", "contact", "particle", "partner", "overlap", "normal_force",
           "tangential_force", "fx", "fy", "fz", "nx", "ny", "nz")


def face_wall_index(model, face):
    """Index of the kernel wall on a domain face (a plane through the face with the normal
    into the domain), or ValueError."""
    axis, low = FACES.index(face) // 2, face.endswith("-")
    for w in range(len(model.wall_type)):
        g = model.wall_geometry[w]
        normal = np.zeros(3)
        normal[axis] = 1.0 if low else -1.0
        bound = model.lower[axis] if low else model.upper[axis]
        if model.wall_type[w] == WALL_PLANE and np.array_equal(g[3:], normal) and \
                g[axis] == bound:
            return w
    raise ValueError(f"output.contact_trace: no wall on face {face!r} (domain.walls lists "
                     f"the face walls; a periodic axis has none)")


class ContactTrace:
    """The contact probe of a DEMModel; ``writer.append(row)`` takes each row (a dict of
    ``COLUMNS``)."""

    def __init__(self, model, entries, writer):
        if getattr(model, "contact_function", None) is None:
            raise ValueError("output.contact_trace: only soft-sphere DEM models have contact "
                             "forces to trace")
        idents = set(int(i) for i in model.particles.ident)
        self.entries = []
        for k, (a, b) in enumerate(entries):
            for v in (a, b):
                if not isinstance(v, str) and int(v) not in idents:
                    raise ValueError(f"output.contact_trace[{k}] = {[a, b]!r}: no particle "
                                     f"with id {v} (ids 0..{model.particles.count - 1})")
            wall = face_wall_index(model, b) if isinstance(b, str) else None
            self.entries.append((k, int(a), None if wall is not None else int(b), wall))
        self.writer = writer
        self._where = None
        self._rebuilds = None
        self._states = []

    def _index(self, model):
        if self._where is None or self._rebuilds != model.rebuild_count:
            ident = model.particles.ident
            self._where = {int(v): i for i, v in enumerate(ident)}
            self._rebuilds = model.rebuild_count
        return self._where

    def before_forces(self, model):
        where = self._index(model)
        rows = model._rows
        self._states = []
        for k, a, b, wall in self.entries:
            i = where[a]
            if wall is not None:
                self._states.append((i, wall, model.wall_history[i, wall].copy(), 1.0))
                continue
            j = where[b]
            state = None
            for owner, partner, sign in ((i, j, 1.0), (j, i, -1.0)):
                lo, hi = rows.row_start[owner], rows.row_start[owner + 1]
                hit = np.nonzero(rows.neighbors[lo:hi] == partner)[0]
                if hit.size:
                    state = (owner, partner, rows.history[lo + hit[0]].copy(), sign)
                    break
            self._states.append(state)  # None: not in the neighbour list, not touching

    def after_forces(self, model):
        t0, s0 = model.time_origin
        step = model.step_count + 1  # the forces at the end of the step being taken
        time = t0 + (step - s0) * model.dt
        for (k, a, b, wall), state in zip(self.entries, self._states):
            if state is None:
                continue
            out = (self._wall(model, *state) if wall is not None
                   else self._pair(model, *state))
            if out is None:
                continue
            overlap, force, normal = out
            fn = -float(force @ normal)
            tangential = force + fn * normal
            self.writer.append({
                "time": time, "step": step, "contact": k, "particle": a,
                "partner": -1 if wall is not None else b, "overlap": overlap,
                "normal_force": fn, "tangential_force": float(np.linalg.norm(tangential)),
                "fx": force[0], "fy": force[1], "fz": force[2],
                "nx": normal[0], "ny": normal[1], "nz": normal[2]})

    @staticmethod
    def _pair(model, i, j, state, sign):
        """The kernel's pair contact of owner i and partner j (``_force_kernels_template
        .pair_kernel``, same arithmetic); (overlap, force on the traced particle, normal
        from it), or None when apart."""
        p = model.particles
        x, v, w = p.position, p.velocity, p.angular_velocity
        d = [minimum_image(x[j, c] - x[i, c], model.period[c], model.inv_period[c])
             for c in range(3)]
        d2 = d[0] * d[0] + d[1] * d[1] + d[2] * d[2]
        ri, rj = p.radius[i], p.radius[j]
        rsum = ri + rj
        if d2 >= rsum * rsum:
            return None
        dist = math.sqrt(d2)
        overlap = rsum - dist
        inv = 1.0 / dist
        nx, ny, nz = d[0] * inv, d[1] * inv, d[2] * inv
        li, lj = ri - 0.5 * overlap, rj - 0.5 * overlap
        ax = li * w[i, 0] + lj * w[j, 0]
        ay = li * w[i, 1] + lj * w[j, 1]
        az = li * w[i, 2] + lj * w[j, 2]
        vcx = v[i, 0] - v[j, 0] + (ay * nz - az * ny)
        vcy = v[i, 1] - v[j, 1] + (az * nx - ax * nz)
        vcz = v[i, 2] - v[j, 2] + (ax * ny - ay * nx)
        m_eff = p.mass[i] * p.mass[j] / (p.mass[i] + p.mass[j])
        out = model.contact_function(
            state[0], state[1], state[2], overlap, nx, ny, nz, vcx, vcy, vcz,
            w[i, 0] - w[j, 0], w[i, 1] - w[j, 1], w[i, 2] - w[j, 2], m_eff, ri * rj / rsum,
            model.table, p.material[i], p.material[j], model.dt)
        return overlap, sign * np.array(out[:3]), sign * np.array([nx, ny, nz])

    @staticmethod
    def _wall(model, i, wall, state, sign):
        """The kernel's contact of particle i with the plane ``wall`` (``wall_kernel``)."""
        p = model.particles
        x, v, w = p.position[i], p.velocity[i], p.angular_velocity[i]
        g = model.wall_geometry[wall]
        dist = (x[0] - g[0]) * g[3] + (x[1] - g[1]) * g[4] + (x[2] - g[2]) * g[5]
        ri = p.radius[i]
        if dist >= ri:
            return None
        nx, ny, nz = -g[3], -g[4], -g[5]
        overlap = ri - dist
        ax, ay, az = dist * w[0], dist * w[1], dist * w[2]
        vcx = v[0] + (ay * nz - az * ny)
        vcy = v[1] + (az * nx - ax * nz)
        vcz = v[2] + (ax * ny - ay * nx)
        out = model.contact_function(
            state[0], state[1], state[2], overlap, nx, ny, nz, vcx, vcy, vcz, w[0], w[1], w[2],
            p.mass[i], ri, model.table, p.material[i], model.wall_material[wall], model.dt)
        return overlap, np.array(out[:3]), np.array([nx, ny, nz])
