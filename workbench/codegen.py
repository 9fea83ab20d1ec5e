"""CasADi Functions compiled to C once, cached by a hash of the generated code.

Every stage that evaluates a model many times (the planner's per-point Hessians, the
retimer's path dynamics at thousands of points, the tracker's per-tick terms) can trade
CasADi's SX virtual machine for generated C. :func:`compile_library` writes the C code of
a list of Functions with ``CodeGenerator``, compiles it with the system C compiler into
``$WORKBENCH_CACHE/codegen`` (default ``$XDG_CACHE_HOME/workbench/codegen`` or
``~/.cache/workbench/codegen``), names the library by the SHA-256 of the code, the compiler
command and the CasADi version, and writes it atomically (parallel runs see whole files).
:func:`compiled` loads one Function from it with ``casadi.external``. When no compiler is
found or compiling fails, callers get ``None`` and keep the interpreted Function: the
numbers are the same, only slower.
"""
from __future__ import annotations

import hashlib
import logging
import os
import shutil
import subprocess
import tempfile
import time
import warnings
from pathlib import Path

import casadi as ca

log = logging.getLogger(__name__)

#: where a Function is worth compiling: below this many SX instructions the interpreter
#: (or an expanded SX graph) is as fast and costs no compile time
MIN_INSTRUCTIONS = 400

_loaded: dict[str, ca.Function] = {}
_failed: set[str] = set()
#: one entry per library loaded in this process: name, path, cached?, seconds
LOG: list[dict] = []


def cache_dir() -> Path:
    base = os.environ.get("WORKBENCH_CACHE")
    if not base:
        base = os.path.join(os.environ.get("XDG_CACHE_HOME") or os.path.expanduser("~/.cache"),
                            "workbench")
    return Path(base) / "codegen"


def compiler() -> str | None:
    cc = os.environ.get("CC") or "gcc"
    return shutil.which(cc) or shutil.which("cc")


def n_instructions(fn: ca.Function) -> int:
    try:
        return int(fn.n_instructions())
    except RuntimeError:              # not an SX Function
        return 0


def worth_compiling(fn: ca.Function) -> bool:
    return n_instructions(fn) >= MIN_INSTRUCTIONS


def compile_library(name: str, funcs: list[ca.Function], flags=("-O1",)) -> Path | None:
    """C code of ``funcs`` in one shared library (cached); None when it cannot be built."""
    cc = compiler()
    if cc is None:
        return None
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="wbcg") as tmp:
        cg = ca.CodeGenerator("wbcg.c", {"with_header": False})
        for f in funcs:
            cg.add(f)
        cg.generate(tmp + os.sep)
        src = Path(tmp, "wbcg.c").read_text()
        cmd = [cc, *flags, "-shared", "-fPIC"]
        key = hashlib.sha256("\0".join([ca.__version__, " ".join(cmd), src]).encode()).hexdigest()
        lib = cache_dir() / f"{name}_{key[:20]}.so"
        if key in _failed:
            return None
        hit = lib.is_file()
        if not hit:
            try:
                lib.parent.mkdir(parents=True, exist_ok=True)
                out = Path(tmp, "wbcg.so")
                subprocess.run(cmd + ["-o", str(out), str(Path(tmp, "wbcg.c")), "-lm"],
                               check=True, capture_output=True, text=True, timeout=900)
                part = lib.with_name(f"{lib.name}.{os.getpid()}.part")
                shutil.copyfile(out, part)
                os.replace(part, lib)
            except (OSError, subprocess.SubprocessError) as exc:
                _failed.add(key)
                msg = getattr(exc, "stderr", "") or str(exc)
                warnings.warn(f"workbench: compiling {name} failed, using the interpreter "
                              f"({str(msg).strip()[:200]})", RuntimeWarning, stacklevel=3)
                return None
    LOG.append({"function": name, "library": str(lib), "cached": hit,
                "total_s": round(time.perf_counter() - t0, 3)})
    return lib


def compiled(fn: ca.Function, *, derivatives: bool = False, flags=("-O1",)) -> ca.Function | None:
    """``fn`` as an external Function from a compiled library, or None.

    ``derivatives``: also compile what CasADi asks for when it differentiates an MX graph
    that calls ``fn`` twice (its Jacobian, its reverse derivative and that one's Jacobian,
    i.e. the per-point Hessian of a Lagrangian), so that no derivative falls back to the VM.
    """
    key = (fn.serialize(), derivatives, tuple(flags), compiler())
    k = hashlib.sha256(repr(key).encode()).hexdigest()
    if k in _loaded:
        return _loaded[k]
    funcs = [fn]
    if derivatives:
        adj = fn.reverse(1)
        funcs += [fn.jacobian(), adj, adj.jacobian()]
    lib = compile_library(fn.name(), funcs, flags)
    if lib is None:
        return None
    try:
        ext = ca.external(fn.name(), str(lib))
    except RuntimeError as exc:
        warnings.warn(f"workbench: loading {lib} failed, using the interpreter "
                      f"({str(exc)[:200]})", RuntimeWarning, stacklevel=2)
        return None
    _loaded[k] = ext
    return ext
