"""Reading YAML: the one place every YAML text of the problem format is parsed.

PyYAML follows YAML 1.1, which reads ``5.0e4`` and ``1e-6`` as strings; engineers write them
as numbers, so the loader also resolves YAML 1.2 floats. Problem files, ``--set`` values,
bench suites and sweeps all come through :func:`yaml_load`.
"""
from __future__ import annotations

import re

import yaml


class _Yaml12Loader(yaml.SafeLoader):
    pass


_Yaml12Loader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"""^(?:[-+]?(?:[0-9][0-9_]*)\.[0-9_]*(?:[eE][-+]?[0-9]+)?
    |[-+]?(?:[0-9][0-9_]*)(?:[eE][-+]?[0-9]+)
    |\.[0-9_]+(?:[eE][-+][0-9]+)?
    |[-+]?\.(?:inf|Inf|INF)
    |\.(?:nan|NaN|NAN))$""", re.X),
    list("-+0123456789."))


def yaml_load(text: str):
    """Parse YAML text with YAML 1.2 number rules (``5.0e4`` is a float)."""
    return yaml.load(text, Loader=_Yaml12Loader)
