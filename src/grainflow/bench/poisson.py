"""``grainflow bench poisson``: the pressure solver (grainflow.numerics.poisson).

Cubic shapes: unit-aspect uniform grids periodic in all axes. Other shapes (the sediment
channel, 120 x 65 x 60): periodic in x and z, uniform there (L_x = 2, L_z = 1), zero flux in
y (L_y = 1) with tanh clustering towards y = 0 (first cell about 0.2 of the uniform size).
``BED_SHAPE`` (40 x 100 x 6): the SSCP-I fluidized-bed grid, 0.23 x 1.22 x 0.076 m, zero flux
on every face. Methods: ``fft`` (where the grid allows it), ``eigen`` and ``mgpcg`` with
eps = 1, and ``mgpcg-eps`` with a smooth eps in [0.4, 1]; the right-hand side is a fixed
random field.

``grainflow bench poisson --repeat N``: N rounds in which the methods of a shape take turns
(alternating); the median solve time is reported with the min and max cells/s of the rounds.
"""

import time

import numpy as np

from grainflow.numerics.poisson import PoissonSolver


BED_SHAPE = (40, 100, 6)


def _bench_grid(shape):
    if tuple(shape) == BED_SHAPE:
        return (tuple(np.linspace(0.0, length, n + 1) for n, length in
                      zip(shape, (0.23, 1.22, 0.076))), (False, False, False))
    if len(set(shape)) == 1:
        return tuple(np.linspace(0.0, 1.0, n + 1) for n in shape), (True, True, True)
    s = np.linspace(0.0, 1.0, shape[1] + 1)
    g = 2.5
    y = 1.0 - np.tanh(g * (1.0 - s)) / np.tanh(g)
    return ((np.linspace(0.0, 2.0, shape[0] + 1), y, np.linspace(0.0, 1.0, shape[2] + 1)),
            (True, False, True))


def run_poisson_bench(shapes=((32, 32, 32), (64, 64, 64), (120, 65, 60), BED_SHAPE),
                      tolerance=1e-6, repeats=2, rounds=1):
    """Time solves per shape and method.

    Per shape every method's solver is built and warmed up (compilation, hierarchy) first;
    then ``rounds`` rounds time each method in turn (the methods alternate, so the machine's
    drift falls on all of them alike), each measurement the best of ``repeats`` solves.

    Returns
    -------
    list of dict
        ``shape, method, iterations, seconds`` (per solve, best of ``repeats``; with
        ``rounds > 1`` the median over the rounds), ``cell_solves_per_second`` (cells /
        seconds), ``relative_residual``. With ``rounds > 1`` also ``rounds``,
        ``round_seconds`` (in the order run), ``seconds_min`` / ``seconds_max`` and
        ``cell_solves_per_second_median`` / ``_min`` / ``_max``.
    """
    if int(rounds) < 1:
        raise ValueError(f"bench poisson --repeat = {rounds!r}: must be an integer >= 1")
    rng = np.random.default_rng(0)
    rows = []
    for shape in shapes:
        faces, periodic = _bench_grid(shape)
        rhs = rng.standard_normal(shape)
        X = np.meshgrid(*[0.5 * (f[:-1] + f[1:]) for f in faces], indexing="ij")
        eps_var = 0.7 + 0.3 * np.sin(np.pi * X[0]) * np.cos(2 * np.pi * X[2])
        solvers = []
        for name, method, eps in (("fft", "fft", 1.0), ("eigen", "eigen", 1.0),
                                  ("mgpcg", "mgpcg", 1.0), ("mgpcg-eps", "mgpcg", eps_var)):
            try:
                solver = PoissonSolver(faces, periodic, method=method)
            except ValueError:  # the FFT path needs periodic uniform axes
                continue
            solver.set_coefficient(eps)
            solver.solve(rhs, tolerance=tolerance)  # warm-up: compilation, hierarchy
            solvers.append((name, solver, eps))
        timings = {name: [] for name, _, _ in solvers}
        infos = {}
        for _ in range(int(rounds)):
            for name, solver, _ in solvers:
                best = np.inf
                for _ in range(repeats):
                    t0 = time.perf_counter()
                    _, info = solver.solve(rhs, tolerance=tolerance)
                    best = min(best, time.perf_counter() - t0)
                timings[name].append(best)
                infos[name] = info
        cells = int(np.prod(shape))
        for name, _, _ in solvers:
            seconds = np.array(timings[name])
            row = dict(shape=tuple(shape), method=name, iterations=infos[name]["iterations"],
                       seconds=float(np.median(seconds)),
                       cell_solves_per_second=cells / float(np.median(seconds)),
                       relative_residual=infos[name]["relative_residual"])
            if rounds > 1:
                rate = cells / seconds
                row.update(rounds=int(rounds), round_seconds=[float(t) for t in seconds],
                           seconds_min=float(seconds.min()), seconds_max=float(seconds.max()),
                           cell_solves_per_second_median=float(np.median(rate)),
                           cell_solves_per_second_min=float(rate.min()),
                           cell_solves_per_second_max=float(rate.max()))
            rows.append(row)
    return rows


def format_poisson_bench(rows):
    """Plain-text table of :func:`run_poisson_bench` rows (with ``rounds > 1``: the median
    s/solve and cells/s, and the min and max of cells/s over the rounds)."""
    spread = any(r.get("rounds", 1) > 1 for r in rows)
    lines = [f"{'shape':>14} {'method':>10} {'iters':>5} {'s/solve':>9} {'cells/s':>10} "
             f"{'residual':>9}" + (f" {'min cells/s':>11} {'max cells/s':>11}" if spread else "")]
    for r in rows:
        lines.append(f"{'x'.join(map(str, r['shape'])):>14} {r['method']:>10} "
                     f"{r['iterations']:>5d} {r['seconds']:>9.4f} "
                     f"{r['cell_solves_per_second']:>10.3e} {r['relative_residual']:>9.2e}"
                     + (f" {r['cell_solves_per_second_min']:>11.3e} "
                        f"{r['cell_solves_per_second_max']:>11.3e}" if spread else ""))
    if spread:
        lines.append(f"median of {rows[0]['rounds']} alternating rounds (each the best of the "
                     "round's solves); min / max over the rounds")
    return "\n".join(lines)
