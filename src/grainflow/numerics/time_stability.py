"""Linear stability of the second-order Adams-Bashforth step for central advection.

The flow solver advances advection by AB2 (``fluid.solver``, ``time_scheme = "ab2cn"``). For
one Fourier mode ``exp(i k x)`` of a field advected by the velocity ``u`` with the central
flux of the finite-volume scheme, ``du/dt = lambda u`` with the purely imaginary eigenvalue

    lambda = -i sum_a u_a sin(k_a dx_a) / dx_a,

largest in modulus for ``k_a dx_a = pi / 2`` (four cells per wavelength), where
``|lambda| dt`` equals the CFL number ``C = dt sum_a |u_a| / dx_a`` (``FlowSolver.cfl``). AB2,
``y^{n+1} = y^n + z (3/2 y^n - 1/2 y^{n-1})`` with ``z = lambda dt``, has the characteristic
polynomial

    g^2 - (1 + 3 z / 2) g + z / 2 = 0,

and on the imaginary axis its principal root has ``|g| = 1 + C^4 / 4 + O(C^6) > 1``: AB2 with
central advection is weakly unstable at every CFL number, and only the damping in the flow
(viscosity, the drag sink, the collocated projection) keeps the grid-scale modes bounded.
The growth per step (``ab2_growth``):

    C       0.1      0.3      0.5     0.7     1.0     1.5     2.0
    |g|-1   2.6e-5   2.4e-3   0.027   0.145   0.52    1.26    2.00

Below ``C = 0.5`` a grid-scale disturbance grows by less than 3 % per step, which the
Crank-Nicolson viscous damping of that mode, ``2 d / (1 + d)`` per step with
``d = nu dt sum_a 1 / dx_a^2``, balances up to cell Reynolds numbers ``|u| dx / nu`` of about
110 (cubic cells, the stream along one axis: ``d = 3 C / Re_dx``, and ``|g| - 1 = 2 d`` at
C = 0.5 for Re_dx = 3 / 0.027); above ``C = 1`` it grows by more
than half its amplitude every step (ten-fold in six steps), faster than any damping of the
scheme short of a dense particle bed's drag. Hence the coupled run's defaults
(``coupling.CoupledModel``): fluid steps are cut to keep ``C <= CFL_TARGET = 0.5`` and the
run stops past ``CFL_LIMIT = 1.0``. The amplification is tested against the flow solver
itself (``tests/verification/test_ab2_stability.py``: a transverse mode carried by a uniform
stream grows by exactly the recurrence's factor).
"""

from __future__ import annotations

import numpy as np

#: CFL number the coupled run keeps its fluid step below [-]
CFL_TARGET = 0.5
#: CFL number past which the coupled run stops with a checkpoint [-]
CFL_LIMIT = 1.0


def ab2_roots(cfl):
    """The two roots of the AB2 characteristic polynomial for ``z = i cfl``.

    Parameters
    ----------
    cfl : float
        ``|lambda| dt`` [-], the CFL number of the most amplified central-advection mode.

    Returns
    -------
    numpy.ndarray
        Complex roots, the principal (largest modulus) first.
    """
    z = 1j * float(cfl)
    roots = np.roots([1.0, -(1.0 + 1.5 * z), 0.5 * z])
    return roots[np.argsort(-np.abs(roots))]


def ab2_growth(cfl):
    """Growth per step ``|g| - 1`` [-] of the principal AB2 root for central advection at
    the CFL number ``cfl`` (module docstring)."""
    return float(np.abs(ab2_roots(cfl)[0]) - 1.0)


def ab2_sequence(cfl, steps):
    """Amplitudes ``y^0 .. y^steps`` of the AB2 recurrence for ``z = -i cfl`` started with one
    explicit Euler step (as the flow solver starts), ``y^0 = 1``.

    Parameters
    ----------
    cfl : float
        ``|lambda| dt`` [-].
    steps : int
        Number of steps.

    Returns
    -------
    numpy.ndarray
        Complex amplitudes, shape (steps + 1,).
    """
    z = -1j * float(cfl)
    y = np.empty(int(steps) + 1, dtype=complex)
    y[0] = 1.0
    if steps >= 1:
        y[1] = (1.0 + z) * y[0]
    for n in range(1, int(steps)):
        y[n + 1] = y[n] + z * (1.5 * y[n] - 0.5 * y[n - 1])
    return y


def fluid_cycles(cfl, substeps, target=CFL_TARGET, previous=1):
    """Number of fluid steps in one coupled step of ``substeps`` particle steps.

    The coupled step of length ``dt = substeps dt_p`` is split into ``m`` fluid steps of
    ``substeps // m`` or ``substeps // m + 1`` particle steps each, the smallest ``m`` with
    ``cfl / m <= target`` (``cfl`` the CFL number of the whole step), at most ``substeps``,
    and at least ``ceil(previous / 2)`` so that the fluid step grows by at most a factor of
    about 2 from one coupled step to the next (AB2 with a variable step extrapolates with the
    ratio of consecutive steps, whose growth it tolerates worse than its decrease).

    Parameters
    ----------
    cfl : float
        CFL number of the coupled step ``dt`` [-].
    substeps : int
        Particle steps per coupled step.
    target : float
        CFL number to stay below [-].
    previous : int
        Fluid steps of the previous coupled step.

    Returns
    -------
    int
    """
    need = int(np.ceil(cfl / target - 1e-12)) if cfl > target else 1
    return int(min(int(substeps), max(need, (int(previous) + 1) // 2, 1)))


def split_substeps(substeps, cycles):
    """Particle steps of each fluid step when ``substeps`` are split over ``cycles`` fluid
    steps: as equal as integers allow, the longer ones first (e.g. 10 over 3: 4, 3, 3)."""
    base, extra = divmod(int(substeps), int(cycles))
    return [base + 1 if k < extra else base for k in range(int(cycles))]
