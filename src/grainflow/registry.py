"""Named registries for every pluggable family (contact laws, cases, ...).

The TOML strings, ``grainflow list <family>`` and the parametrised tests all read these.
"""

import difflib


class Registry:
    """A name -> object mapping that fails with a 'did you mean' suggestion.

    Parameters
    ----------
    family : str
        Family name shown in messages and by ``grainflow list``.
    """

    def __init__(self, family):
        self.family = family
        self._items = {}
        self._descriptions = {}

    def register(self, name, item, description=""):
        if name in self._items:
            raise ValueError(f"{self.family} {name!r} is already registered")
        self._items[name] = item
        self._descriptions[name] = description
        return item

    def get(self, name, key=None):
        """Return the entry ``name``; ``key`` names the config key for the error message."""
        try:
            return self._items[name]
        except KeyError:
            close = difflib.get_close_matches(str(name), list(self._items), n=1)
            hint = f"; did you mean {close[0]!r}?" if close else ""
            where = f"{key} = " if key else ""
            raise KeyError(
                f"{where}{name!r}: unknown {self.family}; allowed: {', '.join(self._items)}{hint}"
            ) from None

    def names(self):
        return list(self._items)

    def describe(self, name):
        return self._descriptions[name]

    def __contains__(self, name):
        return name in self._items

    def __iter__(self):
        return iter(self._items)

    def __len__(self):
        return len(self._items)

    def __repr__(self):
        return repr(tuple(self._items))


FAMILIES = {}


def family(name):
    """Get or create the registry of a family."""
    if name not in FAMILIES:
        FAMILIES[name] = Registry(name)
    return FAMILIES[name]


def choices(name, entries):
    """The registry ``name`` of a choice list: every key of ``entries`` (``{choice:
    description}``) registered as itself, in order. Iterating over it, ``in`` and ``len``
    work as on the tuple of the choices; ``grainflow list NAME`` shows the descriptions."""
    registry = family(name)
    for choice, description in entries.items():
        if choice not in registry:
            registry.register(choice, choice, description)
    return registry
