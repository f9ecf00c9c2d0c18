"""Materials and the per-pair contact parameter table the kernels read."""

import typing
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
    tangential_damping_ratio : float or None  zeta_t [-] >= 0 of the tangential dashpot
        ``eta_t = 2 zeta_t sqrt(m* k_t)``; None (default): ``eta_t = alpha sqrt(m* k_t)``
        with the normal damping factor alpha of the restitution coefficient
    """

    normal_stiffness: float
    tangential_stiffness: float
    restitution_coefficient: float
    friction_coefficient: float
    rolling_friction_coefficient: float = 0.0
    tangential_restitution: float = 0.0
    tangential_damping_ratio: typing.Optional[float] = None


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
            row[ss.P_TANGENTIAL_DAMPING] = (row[ss.P_DAMPING_FACTOR]
                                            if p.tangential_damping_ratio is None
                                            else 2.0 * p.tangential_damping_ratio)
            row[ss.P_FRICTION] = p.friction_coefficient
            row[ss.P_ROLLING_FRICTION] = p.rolling_friction_coefficient
            row[ss.P_EFFECTIVE_YOUNGS] = effective_youngs_modulus(
                a.youngs_modulus, a.poisson_ratio, b.youngs_modulus, b.poisson_ratio)
            row[ss.P_EFFECTIVE_SHEAR] = effective_shear_modulus(
                a.youngs_modulus, a.poisson_ratio, b.youngs_modulus, b.poisson_ratio)
            row[ss.P_RESTITUTION] = p.restitution_coefficient
            row[ss.P_TANGENTIAL_RESTITUTION] = p.tangential_restitution
    return table


#: pair-table columns a rigid wall takes from the particle's side alone (twice the value of a
#: pair of two particles of that material: two equal springs, or compliances, in series)
RIGID_WALL_COLUMNS = (ss.P_NORMAL_STIFFNESS, ss.P_TANGENTIAL_STIFFNESS, ss.P_EFFECTIVE_YOUNGS,
                      ss.P_EFFECTIVE_SHEAR)


def with_rigid_walls(table, wall_material, rigid):
    """The pair table and kernel-wall materials with rigid walls' contacts added.

    A rigid wall (infinite mass and stiffness) contacts particle material i with
    ``E* = E_i / (1 - nu_i^2)``, ``G* = E_i / (2 (2 - nu_i)(1 + nu_i))`` (Hertz, Mindlin) and
    ``k_n = 2 k_n(i, i)``, ``k_t = 2 k_t(i, i)`` (linear law: the particle's own spring of a
    pair of its material, two equal springs in series), all twice the ``(i, i)`` entry of the
    table; restitution, friction and rolling friction are those of the pair (i, wall
    material), as for other walls (the effective mass of every wall contact is m_i).

    Parameters
    ----------
    table : ndarray (M, M, N_PAIR_PARAMETERS)
    wall_material : ndarray (W,) int  material index of each kernel wall
    rigid : ndarray (W,) bool

    Returns
    -------
    (table, wall_material)
        Without rigid walls the arguments themselves. Otherwise a table of shape
        ``(M, M + K, N_PAIR_PARAMETERS)``, column ``M + k`` the rigid contacts with the k-th
        distinct material of rigid walls, and the rigid walls' indices moved there (particle
        pairs only read the first M columns).
    """
    table = np.asarray(table, np.float64)
    wall_material = np.asarray(wall_material, np.int32)
    rigid = np.asarray(rigid, bool)
    if not rigid.any():
        return table, wall_material
    m = table.shape[0]
    if table.shape[1] != m:
        raise ValueError(f"with_rigid_walls: the table has {table.shape[1]} columns for {m} "
                         f"materials (rigid-wall columns added already?)")
    kinds = np.unique(wall_material[rigid])
    extra = table[:, kinds, :].copy()
    own = np.arange(m)
    for column in RIGID_WALL_COLUMNS:
        extra[:, :, column] = 2.0 * table[own, own, column][:, None]
    moved = wall_material.copy()
    moved[rigid] = m + np.searchsorted(kinds, wall_material[rigid])
    return np.ascontiguousarray(np.concatenate([table, extra], axis=1)), moved
