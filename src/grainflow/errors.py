"""Errors that every layer may raise: bad input (``ConfigError``, with the check that builds its
message) and a run that went unstable (``InstabilityError``).

The base of the package beside ``grainflow.registry``: it imports nothing from grainflow, so an
engine, the run loop or a case builder can reject bad input with the same one-line message
that the case-file loader gives (key, value, unit, what is allowed).
"""

import difflib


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
