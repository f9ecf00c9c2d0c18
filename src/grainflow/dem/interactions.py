"""Materials and the per-pair contact parameter table the kernels read."""

from dataclasses import dataclass

import numpy as np

from grainflow.dem import soft_sphere as ss
from grainflow.physics.contact.parameters import (
    damping_factor_from_restitution,
    effective_shear_modulus,
    effective_youngs_modulus,
)


@dataclass(frozen=True)
class Material:
    """A solid material.

    Parameters
    ----------
    name : str
    density : float  [kg/m^3]
    youngs_modulus : float  [Pa]; 0 = unset (needed only by Hertz and tangential model B)
    poisson_ratio : float  [-]
    """

    name: str
    density: float
    youngs_modulus: float = 0.0
    poisson_ratio: float = 0.3


@dataclass(frozen=True)
class PairParameters:
    """Contact parameters of one material pair.

    Parameters
    ----------
    normal_stiffness : float  k_n [N/m] (linear law)
    tangential_stiffness : float  k_t [N/m]
    restitution_coefficient : float  e [-], in [0, 1]
    friction_coefficient : float  f [-], >= 0
    rolling_friction_coefficient : float  mu_r [-], >= 0
    tangential_restitution : float  beta_0 [-] in [-1, 1] (model D; 0 = contact point stops)
    """

    normal_stiffness: float
    tangential_stiffness: float
    restitution_coefficient: float
    friction_coefficient: float
    rolling_friction_coefficient: float = 0.0
    tangential_restitution: float = 0.0


def pair_table(materials, pair_parameters):
    """Build the ``(M, M, N_PAIR_PARAMETERS)`` table.

    Parameters
    ----------
    materials : sequence of Material
    pair_parameters : callable (i, j) -> PairParameters
    """
    m = len(materials)
    table = np.zeros((m, m, ss.N_PAIR_PARAMETERS))
    for i, a in enumerate(materials):
        for j, b in enumerate(materials):
            p = pair_parameters(i, j)
            row = table[i, j]
            row[ss.P_NORMAL_STIFFNESS] = p.normal_stiffness
            row[ss.P_TANGENTIAL_STIFFNESS] = p.tangential_stiffness
            row[ss.P_DAMPING_FACTOR] = damping_factor_from_restitution(p.restitution_coefficient)
            row[ss.P_FRICTION] = p.friction_coefficient
            row[ss.P_ROLLING_FRICTION] = p.rolling_friction_coefficient
            row[ss.P_EFFECTIVE_YOUNGS] = effective_youngs_modulus(
                a.youngs_modulus, a.poisson_ratio, b.youngs_modulus, b.poisson_ratio)
            row[ss.P_EFFECTIVE_SHEAR] = effective_shear_modulus(
                a.youngs_modulus, a.poisson_ratio, b.youngs_modulus, b.poisson_ratio)
            row[ss.P_RESTITUTION] = p.restitution_coefficient
            row[ss.P_TANGENTIAL_RESTITUTION] = p.tangential_restitution
    return table
