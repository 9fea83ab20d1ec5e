"""``--set key=value`` overrides: dotted keys set in a copy of the raw problem mapping."""
from __future__ import annotations

import copy
from typing import Any, Mapping

import yaml

from ..errors import ConfigError
from .yaml_io import yaml_load

#: the most dotted parts of a ``--set`` key (the schema is 6 deep; 32 leaves room)
MAX_KEY_PARTS = 32
#: the most characters of one ``--set`` item (a longer value belongs in the file)
MAX_SET_CHARS = 10_000


def _parse_override_value(text: str):
    """A value typed as text is read as YAML (``200`` -> int); text that is not YAML stays text."""
    try:
        return yaml_load(text)
    except yaml.YAMLError:
        return text


def apply_overrides(raw: dict, overrides: Mapping[str, Any] | None) -> dict:
    """Set dotted keys (``plan.intervals``) in a copy of ``raw``; values given as strings
    are read as YAML (``200`` -> int, ``[1, 2]`` -> list)."""
    out = copy.deepcopy(raw)
    for key, value in (overrides or {}).items():
        if isinstance(value, str):
            value = _parse_override_value(value)
        key = str(key)
        if len(key) > MAX_SET_CHARS:
            raise ConfigError(f"a key of {len(key):,} characters (at most {MAX_SET_CHARS:,})",
                              "--set")
        parts = [p for p in key.split(".") if p]
        if not parts:
            raise ConfigError(f"empty override key {key!r}")
        if len(parts) > MAX_KEY_PARTS:
            raise ConfigError(f"a key {len(parts):,} levels deep ({key[:40]!r}...); the problem "
                              f"format is a few levels deep (at most {MAX_KEY_PARTS})", "--set")
        node = out
        for i, p in enumerate(parts[:-1]):
            nxt = node.get(p) if isinstance(node, dict) else None
            if nxt is None:
                nxt = {}
                node[p] = nxt
            elif not isinstance(nxt, dict):
                raise ConfigError(f"cannot set '{key}': '{'.'.join(parts[:i + 1])}' is not a "
                                  f"mapping (it is {nxt!r})", "--set")
            node = nxt
        node[parts[-1]] = value
    return out


def parse_set_args(items) -> dict:
    """``["plan.intervals=200", ...]`` -> ``{"plan.intervals": "200"}``."""
    out = {}
    for item in items or []:
        if len(item) > MAX_SET_CHARS:
            head = item.split("=", 1)[0][:60]
            raise ConfigError(f"'{head}=...' is {len(item):,} characters long, over "
                              f"{MAX_SET_CHARS:,} (a key or a value that long belongs in the "
                              "problem file)", "--set")
        if "=" not in item:
            raise ConfigError(f"expected key=value, got {item!r}", "--set")
        k, v = item.split("=", 1)
        out[k.strip()] = v.strip()
    return out
