"""Benchmark of the pressure solver (grainflow.numerics.poisson); not wired into the CLI.

Cubic shapes: unit-aspect uniform grids periodic in all axes. Other shapes (the sediment
channel, 120 x 65 x 60): periodic in x and z, uniform there (L_x = 2, L_z = 1), zero flux in
y (L_y = 1) with tanh clustering towards y = 0 (first cell about 0.2 of the uniform size).
``BED_SHAPE`` (40 x 100 x 6): the SSCP-I fluidized-bed grid, 0.23 x 1.22 x 0.076 m, zero flux
on every face. Methods: ``fft`` (where the grid allows it), ``eigen`` and ``mgpcg`` with
eps = 1, and ``mgpcg-eps`` with a smooth eps in [0.4, 1]; the right-hand side is a fixed
random field.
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
                      tolerance=1e-6, repeats=2):
    """Time solves per shape and method.

    Returns
    -------
    list of dict
        ``shape, method, iterations, seconds`` (per solve, best of ``repeats`` after one
        warm-up), ``cell_solves_per_second`` (cells / seconds), ``relative_residual``.
    """
    rng = np.random.default_rng(0)
    rows = []
    for shape in shapes:
        faces, periodic = _bench_grid(shape)
        rhs = rng.standard_normal(shape)
        X = np.meshgrid(*[0.5 * (f[:-1] + f[1:]) for f in faces], indexing="ij")
        eps_var = 0.7 + 0.3 * np.sin(np.pi * X[0]) * np.cos(2 * np.pi * X[2])
        for name, method, eps in (("fft", "fft", 1.0), ("eigen", "eigen", 1.0),
                                  ("mgpcg", "mgpcg", 1.0), ("mgpcg-eps", "mgpcg", eps_var)):
            try:
                solver = PoissonSolver(faces, periodic, method=method)
            except ValueError:  # the FFT path needs periodic uniform axes
                continue
            solver.set_coefficient(eps)
            solver.solve(rhs, tolerance=tolerance)  # warm-up: compilation, hierarchy
            best = np.inf
            for _ in range(repeats):
                t0 = time.perf_counter()
                _, info = solver.solve(rhs, tolerance=tolerance)
                best = min(best, time.perf_counter() - t0)
            rows.append(dict(shape=tuple(shape), method=name, iterations=info["iterations"],
                             seconds=best, cell_solves_per_second=int(np.prod(shape)) / best,
                             relative_residual=info["relative_residual"]))
    return rows


def format_poisson_bench(rows):
    """Plain-text table of :func:`run_poisson_bench` rows."""
    lines = [f"{'shape':>14} {'method':>10} {'iters':>5} {'s/solve':>9} {'cells/s':>10} "
             f"{'residual':>9}"]
    for r in rows:
        lines.append(f"{'x'.join(map(str, r['shape'])):>14} {r['method']:>10} "
                     f"{r['iterations']:>5d} {r['seconds']:>9.4f} "
                     f"{r['cell_solves_per_second']:>10.3e} {r['relative_residual']:>9.2e}")
    return "\n".join(lines)
