"""Static walls: infinite planes and axis-aligned boxes (inside or outside).

A box with ``side="inside"`` (particles inside, e.g. a container) becomes its six planes; a
box with ``side="outside"`` (an obstacle or rib) is handled as a solid block whose contact
point is the point of the box closest to the particle centre.

A ``rigid`` wall has infinite mass (as every wall) and infinite stiffness: its contacts take
the stiffness and the elastic moduli of the particle's side alone
(``grainflow.dem.interactions.with_rigid_walls``), the rest of the pair parameters (restitution,
friction, rolling friction) from the wall's material as for other walls.
"""

from dataclasses import dataclass

import numpy as np

from grainflow.dem.soft_sphere import WALL_BOX_OUTSIDE, WALL_PLANE


@dataclass(frozen=True)
class PlaneWall:
    """Infinite plane through ``point`` [m] with unit ``normal`` pointing into the domain."""

    point: tuple
    normal: tuple
    material: int = 0
    rigid: bool = False


@dataclass(frozen=True)
class BoxWall:
    """Axis-aligned box ``[lower, upper]`` [m]; particles on its ``side`` ("inside"/"outside")."""

    lower: tuple
    upper: tuple
    side: str = "inside"
    material: int = 0
    rigid: bool = False


def expand_walls(walls):
    """Flatten walls into kernel arrays ``(wall_type, wall_geometry, wall_material)``."""
    types, geometry, materials = [], [], []
    for wall in walls:
        if isinstance(wall, PlaneWall):
            normal = np.asarray(wall.normal, float)
            normal = normal / np.linalg.norm(normal)
            types.append(WALL_PLANE)
            geometry.append(np.concatenate([np.asarray(wall.point, float), normal]))
            materials.append(wall.material)
        elif isinstance(wall, BoxWall) and wall.side == "inside":
            for axis in range(3):
                for bound, sign in ((wall.lower, 1.0), (wall.upper, -1.0)):
                    point = np.zeros(3)
                    point[axis] = bound[axis]
                    normal = np.zeros(3)
                    normal[axis] = sign
                    types.append(WALL_PLANE)
                    geometry.append(np.concatenate([point, normal]))
                    materials.append(wall.material)
        elif isinstance(wall, BoxWall) and wall.side == "outside":
            types.append(WALL_BOX_OUTSIDE)
            geometry.append(np.concatenate([np.asarray(wall.lower, float),
                                            np.asarray(wall.upper, float)]))
            materials.append(wall.material)
        else:
            raise ValueError(f"unknown wall {wall!r}")
    return (np.asarray(types, np.int32).reshape(-1),
            np.asarray(geometry, np.float64).reshape(-1, 6),
            np.asarray(materials, np.int32).reshape(-1))


def expanded_rigidity(walls):
    """``rigid`` of every kernel wall of :func:`expand_walls` (bool, same order)."""
    flags = []
    for wall in walls:
        inside_box = isinstance(wall, BoxWall) and wall.side == "inside"
        flags.extend([bool(getattr(wall, "rigid", False))] * (6 if inside_box else 1))
    return np.asarray(flags, bool)


def distance_to_wall(position, wall_type, geometry):
    """Signed distance [m] of points (N, 3) from one wall (negative: inside a box obstacle)."""
    if wall_type == WALL_PLANE:
        return (position - geometry[:3]) @ geometry[3:]
    closest = np.clip(position, geometry[:3], geometry[3:])
    dist = np.linalg.norm(closest - position, axis=1)
    inside = np.all((position > geometry[:3]) & (position < geometry[3:]), axis=1)
    return np.where(inside, -1.0, dist)
