"""Plain Python values (dict, list, str, int, float, bool, None) from numpy-laden ones, for
JSON and YAML writers: metrics.json, the run index, bench records, plan files, the report's
problem listing.

    to_plain({"x": np.float64(1.0), "q": np.zeros(2), "p": Path("a")})
    # {'x': 1.0, 'q': [0.0, 0.0], 'p': 'a'}

``strict_json``: NaN becomes None and ±inf the strings "inf" / "-inf" (strict JSON has
neither); otherwise they stay floats (Python's json and YAML write them). Anything else
unknown becomes its ``str``.
"""
from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import numpy as np


def to_plain(obj, strict_json: bool = False):
    if isinstance(obj, Mapping):
        return {str(k): to_plain(v, strict_json) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [to_plain(v, strict_json) for v in obj]
    if isinstance(obj, np.ndarray):
        return to_plain(obj.tolist(), strict_json)
    if isinstance(obj, np.generic):
        obj = obj.item()
    if obj is None or isinstance(obj, (str, bool, int)):
        return obj
    if isinstance(obj, float):
        if strict_json and obj != obj:
            return None
        if strict_json and obj in (float("inf"), float("-inf")):
            return "inf" if obj > 0 else "-inf"
        return obj
    if isinstance(obj, Path):
        return str(obj)
    return str(obj)
