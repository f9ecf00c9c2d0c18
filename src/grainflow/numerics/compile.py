"""Compiling one kernel source as a parallel and a serial Numba dispatcher.

Numba's on-disk cache keys a function by its qualified name and first line, not by its
compile flags: ``njit(parallel=True, cache=True)(f)`` and ``njit(cache=True)(f)`` would share
one cache entry, and the serial dispatcher would load the parallel machine code (measured:
10 us per call instead of 0.3-1 us). ``parallel_and_serial`` compiles the serial build from
a renamed twin of the function, so each build has its own cache entry.

``runs_parallel(family, work)`` is the one place that decides which build a launcher calls:
the threaded build from ``PARALLEL_FROM[family]`` items of work on (particles, cells or
multiply-adds), the serial one below, where a threaded launch costs more than it saves.
"""

import types

import numba
from numba import njit

#: work from which each kernel family runs its threaded build; measured on the 2-core
#: development machine (thread start-up and barriers against the work of one launch)
PARALLEL_FROM = {
    # particles: a threaded launch cost ~15 ms on the loaded machine; 3000 particles ran
    # 30 x slower threaded; the medium sediment channel's 7233 parcels (idle machine,
    # 2026-12-20 at 0bf302b): DEM 0.13 s per fluid step serial against 0.073 s threaded
    "dem": 6000,
    # cells: the flow solver's momentum, implicit-line, gradient and LES kernels
    "fluid-grid": 8192,
    # cells: the pressure solver's smoother, residual and line kernels (a 24,000-cell line
    # sweep on the loaded machine: 22 ms threaded, 0.4 ms serial)
    "pressure": 65536,
    # particles: void-fraction deposition (serial 2 ms at 2e4 and 6-8 ms at 1e5 particles;
    # the threaded build won at 1e5 only on a light load, 4.9 against 8.5 ms)
    "deposition": 50000,
    # particles: trilinear interpolation of the fluid fields
    "interpolation": 50000,
    # particles: the fused drag and exchange kernels of the coupled step
    "fluid-force": 4000,
    # multiply-adds (outputs x stencil): the dual grid's tensor maps
    "grid-map": 1_000_000,
}
#: families that take the threaded build from their size on even with one thread (their
#: chunked sums are part of their bit-for-bit reproducibility for a given thread count)
BY_SIZE_ALONE = ("dem", "fluid-grid", "pressure")


def runs_parallel(family, work):
    """Whether a kernel of ``family`` (a key of ``PARALLEL_FROM``) runs its threaded build
    for ``work`` items: from ``PARALLEL_FROM[family]`` on, and, except for the families in
    ``BY_SIZE_ALONE``, only when Numba has more than one thread."""
    if work < PARALLEL_FROM[family]:
        return False
    return family in BY_SIZE_ALONE or numba.get_num_threads() > 1


def renamed_twin(py_func, suffix):
    """A copy of ``py_func`` whose name and qualified name end in ``suffix``."""
    code = py_func.__code__.replace(co_name=py_func.__name__ + suffix,
                                    co_qualname=py_func.__qualname__ + suffix)
    twin = types.FunctionType(code, py_func.__globals__, code.co_name, py_func.__defaults__,
                              py_func.__closure__)
    twin.__qualname__ = code.co_qualname
    twin.__doc__ = py_func.__doc__
    twin.__module__ = py_func.__module__
    return twin


def parallel_and_serial(py_func, **options):
    """Return ``(parallel, serial)`` dispatchers of one kernel source (``prange`` loops run
    as plain loops in the serial build); ``options`` go to both ``njit`` calls."""
    parallel = njit(parallel=True, **options)(py_func)
    serial = njit(**options)(renamed_twin(py_func, "_serial"))
    return parallel, serial
