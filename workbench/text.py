"""Values as short display text, for the CLI's tables, bench summaries and the report.

* :func:`number` — a number to a format spec (``".4g"``; ``"int"`` for a whole number),
  bools as yes/no, ``None`` as the caller's placeholder; anything else as its ``str``.
* :func:`readable` — the report's richer form: NaN and ±∞ spelled out, very small or large
  values in exponent form, lists (first 12 entries) and paths (their name).
* :func:`compact` — a grid or parameter value as a label: mappings and lists as compact JSON.
* :func:`short_key` — a dotted key by its last part (``plan.solver`` -> ``solver``).
* :func:`safe` — text for a terminal: control characters (escape sequences from a file
  name, a problem name or a message) written as ``\\xNN``.
"""
from __future__ import annotations

import json
import math
import re
from pathlib import Path

import numpy as np

_NUMBERS = (int, float, np.integer, np.floating)


def number(v, spec: str = ".4g", *, none: str = "", exact_ints: bool = False) -> str:
    """``v`` formatted with ``spec`` (``"int"``: ``str(int(v))``); NaN and ±inf as Python
    writes them. ``exact_ints``: integers are written in full, not through ``spec``."""
    if v is None:
        return none
    if isinstance(v, bool):
        return "yes" if v else "no"
    if not isinstance(v, _NUMBERS):
        return str(v)
    if isinstance(v, (int, np.integer)) and exact_ints:
        return str(int(v))
    if isinstance(v, (float, np.floating)) and math.isnan(v):
        return "nan"
    if spec == "int":
        return str(int(v))
    return format(float(v) if isinstance(v, np.floating) else v, spec)


def readable(v, digits: int = 4) -> str:
    """A value as short text: floats to ``digits`` significant figures, inf as ∞."""
    if v is None:
        return "—"
    if isinstance(v, (bool, np.bool_)):
        return "yes" if v else "no"
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    if isinstance(v, (float, np.floating)):
        v = float(v)
        if math.isnan(v):
            return "NaN"
        if math.isinf(v):
            return "∞" if v > 0 else "−∞"
        if v != 0 and (abs(v) < 1e-3 or abs(v) >= 1e5):
            return f"{v:.{digits - 1}e}"
        return f"{v:.{digits}g}"
    if isinstance(v, np.ndarray):
        v = v.tolist()
    if isinstance(v, (list, tuple)):
        if len(v) > 12:
            return ("[" + ", ".join(readable(x, digits) for x in v[:12])
                    + f", … ({len(v)} values)]")
        return "[" + ", ".join(readable(x, digits) for x in v) + "]"
    if isinstance(v, Path):
        return v.name
    return str(v)


def compact(v, none: str = "") -> str:
    """A grid value as a short label (mappings and lists as compact JSON)."""
    if isinstance(v, (dict, list)):
        return json.dumps(v, separators=(",", ":"), sort_keys=True)
    if v is None:
        return none
    return str(v)


GENERIC_LEAVES = {"max", "min", "lower", "upper", "q", "dq", "value", "tol", "force", "mass"}


def short_key(key: str) -> str:
    """``plan.solver`` -> ``solver``; ``limits.tau.max`` -> ``tau.max`` (a leaf that says
    little on its own keeps its parent)."""
    parts = str(key).split(".")
    if len(parts) > 2 and parts[-1] in GENERIC_LEAVES:
        return ".".join(parts[-2:])
    return parts[-1]


# C0 controls, DEL and the C1 controls (the 8-bit CSI/OSC introducers); with lines=True,
# newlines and tabs are kept
_CONTROL = re.compile(r"[\x00-\x1f\x7f-\x9f]")
_CONTROL_BUT_LINES = re.compile(r"[\x00-\x08\x0b-\x1f\x7f-\x9f]")


def _escape(m: re.Match) -> str:
    c = m.group()
    return {"\n": "\\n", "\t": "\\t", "\r": "\\r"}.get(c, f"\\x{ord(c):02x}")


def safe(text, *, lines: bool = False) -> str:
    """``str(text)`` with every control character escaped (``\\x1b``, ``\\n``, ...), so
    that a name or message cannot move the cursor, retitle the terminal or hide text.
    ``lines``: newlines and tabs are kept (a multi-line message)."""
    return (_CONTROL_BUT_LINES if lines else _CONTROL).sub(_escape, str(text))
