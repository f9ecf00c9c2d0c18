"""Compiling one kernel source as a parallel and a serial Numba dispatcher.

Numba's on-disk cache keys a function by its qualified name and first line, not by its
compile flags: ``njit(parallel=True, cache=True)(f)`` and ``njit(cache=True)(f)`` would share
one cache entry, and the serial dispatcher would load the parallel machine code (measured:
10 us per call instead of 0.3-1 us). ``parallel_and_serial`` compiles the serial build from
a renamed twin of the function, so each build has its own cache entry.
"""

import types

from numba import njit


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
