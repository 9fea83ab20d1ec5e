"""Small results worth keeping between runs: one file per key under
``$WORKBENCH_CACHE/memo/<kind>/`` (beside the compiled code of :mod:`.codegen`).

The report derives a Lagrangian model's equations of motion with sympy (1.6 s for the
two-link arm, every run) and renders each line with matplotlib's mathtext (0.1-0.2 s a
line); both depend only on their inputs and the library versions, which make the key.
A cache that cannot be read or written is passed by: the value is computed as before.
"""
from __future__ import annotations

import functools
import hashlib
import os
import tempfile
from importlib import metadata
from pathlib import Path
from typing import Callable

from .codegen import cache_dir


@functools.lru_cache(maxsize=None)      # one metadata lookup per library and process
def _version(dist: str) -> str:
    try:
        return metadata.version(dist)
    except metadata.PackageNotFoundError:
        return "-"


def root() -> Path:
    return cache_dir().parent / "memo"


def memo(kind: str, parts: tuple, make: Callable[[], bytes | None],
         libraries: tuple[str, ...] = ()) -> bytes | None:
    """``make()``'s bytes, kept under a key of ``kind``, ``parts`` (their repr), this
    package's version and those of ``libraries``; None results are not kept."""
    from .. import __version__
    ident = repr((kind, parts, __version__, tuple(_version(d) for d in libraries)))
    path = root() / kind / (hashlib.sha256(ident.encode()).hexdigest()[:32] + ".bin")
    try:
        return path.read_bytes()
    except OSError:
        pass
    value = make()
    if value is None:
        return None
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=".tmp-")
        with os.fdopen(fd, "wb") as fh:
            fh.write(value)
        os.replace(tmp, path)              # whole or absent, for a run beside this one
    except OSError:
        pass
    return value
