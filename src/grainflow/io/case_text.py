"""TOML text of a resolved case configuration (the ``config.toml`` of every run folder).

``to_toml`` serialises any configuration dataclass, nested dataclasses and lists included;
unset optional values (None) are left out, so the text loads back into the same
configuration.
"""

import dataclasses

import tomli_w


def _strip_none(value):
    if isinstance(value, dict):
        return {k: _strip_none(v) for k, v in value.items() if v is not None}
    if isinstance(value, list):
        return [_strip_none(v) for v in value]
    return value


def to_toml(config):
    """Fully resolved TOML text of a config (unset optional values omitted)."""
    return tomli_w.dumps(_strip_none(dataclasses.asdict(config)))
