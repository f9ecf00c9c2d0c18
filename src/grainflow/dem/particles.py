"""Particle data as a structure of arrays."""

from dataclasses import dataclass

import numpy as np

FLOAT = np.float64


@dataclass
class Particles:
    """Particle state, one row per particle (SI units).

    Attributes
    ----------
    position, velocity, angular_velocity : (N, 3) float64  [m], [m/s], [rad/s]
    radius, mass, inertia : (N,) float64  [m], [kg], [kg m^2] (solid sphere I = 2/5 m r^2)
    material : (N,) int32  index into the material list
    ident : (N,) int64  permanent particle id (arrays are reordered for locality)
    """

    position: np.ndarray
    velocity: np.ndarray
    angular_velocity: np.ndarray
    radius: np.ndarray
    mass: np.ndarray
    inertia: np.ndarray
    material: np.ndarray
    ident: np.ndarray

    @classmethod
    def from_spheres(cls, position, radius, density, material=None, velocity=None,
                     angular_velocity=None):
        """Solid spheres from centres, radii and per-particle density [kg/m^3]."""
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

    @property
    def count(self):
        return self.position.shape[0]

    FIELDS = ("position", "velocity", "angular_velocity", "radius", "mass", "inertia",
              "material", "ident")

    def permute(self, order):
        """Reorder every array by ``order`` (new row k = old row order[k])."""
        for name in self.FIELDS:
            setattr(self, name, np.ascontiguousarray(getattr(self, name)[order]))

    def arrays(self):
        return {name: getattr(self, name) for name in self.FIELDS}

    def kinetic_energy(self):
        """Translational and rotational kinetic energy [J]."""
        translational = 0.5 * float(np.dot(self.mass, np.einsum("ij,ij->i", self.velocity, self.velocity)))
        rotational = 0.5 * float(np.dot(self.inertia, np.einsum("ij,ij->i", self.angular_velocity,
                                                                self.angular_velocity)))
        return translational, rotational
