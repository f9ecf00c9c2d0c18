"""Errors that every layer may raise: bad input (``ConfigError``, with the check that builds its
message) and a run that went unstable (``InstabilityError``).

The base of the package beside ``grainflow.registry``: it imports nothing from grainflow, so an
engine, the run loop or a case builder can reject bad input with the same one-line message
that the case-file loader gives (key, value, unit, what is allowed).
"""

import difflib

import numpy as np


class ConfigError(ValueError):
    """A case configuration is invalid; the message names key, value, unit and allowed range."""


def check_choice(key, value, allowed):
    """Raise ConfigError unless ``value`` is one of ``allowed`` (with a 'did you mean')."""
    if value not in allowed:
        close = difflib.get_close_matches(str(value), [str(a) for a in allowed], n=1)
        hint = f"; did you mean {close[0]!r}?" if close else ""
        raise ConfigError(f"{key} = {value!r}: allowed {', '.join(repr(a) for a in allowed)}"
                          + hint)


class InstabilityError(RuntimeError):
    """A run went unstable (non-finite state, a particle leaving the domain, an overlap or a
    fluid CFL past its bound); ``particle`` is the permanent id of the offending particle."""

    def __init__(self, message, particle=None, reason=""):
        super().__init__(message)
        self.particle = particle
        self.reason = reason


def is_number_like(value):
    """True when ``value`` converts to a float array (a number, a list of numbers, ...)."""
    try:
        np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        return False
    return True


def value_error(key, value, unit, allowed):
    """The one-line ConfigError ``key = value unit: allowed ...``."""
    return ConfigError(f"{key} = {value!r} {unit}: allowed {allowed}")


def checked_positive(key, value, unit, allow_zero=False):
    """``value`` as a float array; ConfigError unless every entry is finite and > 0 (>= 0
    with ``allow_zero``)."""
    arr = np.asarray(value, dtype=float) if is_number_like(value) else None
    if arr is None or arr.size == 0 or not np.all(np.isfinite(arr)) or \
            (np.any(arr < 0) if allow_zero else np.any(arr <= 0)):
        raise value_error(key, value, unit, ">= 0" if allow_zero else "> 0 (finite)")
    return arr


def checked_vector(key, value, unit, n=None):
    """``value`` as a finite 3-vector (or, with ``n``, an (n, 3) array); ConfigError
    otherwise."""
    if not is_number_like(value):
        raise value_error(key, value, unit, "a finite 3-vector")
    arr = np.asarray(value, dtype=float)
    shapes = [(3,)] + ([(n, 3)] if n is not None else [])
    if arr.shape not in shapes or not np.all(np.isfinite(arr)):
        raise value_error(key, value, unit, "a finite 3-vector" + (
            f" or an ({n}, 3) array" if n is not None else ""))
    return arr
