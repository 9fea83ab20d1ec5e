"""Per-point Functions compiled to C once, and cached by a hash of the generated code.

A large model (a 7-joint arm's RNEA is ~1000 SX instructions) makes the NLP's exact
Hessian dear in CasADi's SX virtual machine: every Ipopt iteration evaluates the per-point
Hessian at every point. :func:`compiled` generates C for one per-point Function together
with the derivatives CasADi asks for when it differentiates an MX graph that calls it
(its Jacobian ``jac_f``, its reverse derivative ``adj1_f`` and that one's Jacobian
``jac_adj1_f``, which is the per-point Hessian of the Lagrangian), compiles it with the
system C compiler into ``$WORKBENCH_CACHE`` (default ``~/.cache/workbench/plan``), named by
the SHA-256 of the code and the compiler command, and loads it with ``casadi.external``.
The library does not depend on the horizon N, so one compilation serves every mesh, every
refinement pass and every later run of the same model. When no compiler is found or the
compilation fails, the caller keeps the interpreted Function (``None`` is returned).
"""
from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import tempfile
import time
import warnings
from pathlib import Path

import casadi as ca

#: compile a per-point Function when it has at least this many SX instructions (below it
#: the expanded SX graph is as fast and builds in a fraction of a second)
MIN_INSTRUCTIONS = 400
CFLAGS = ("-O1", "-shared", "-fPIC")

_loaded: dict[str, ca.Function] = {}
_failed: set[str] = set()
#: seconds spent generating / compiling, and cache hits, per library (for reports)
LOG: list[dict] = []


def cache_dir() -> Path:
    d = os.environ.get("WORKBENCH_CACHE")
    base = Path(d) if d else Path.home() / ".cache" / "workbench"
    return base / "plan"


def compiler() -> str | None:
    cc = os.environ.get("CC") or "gcc"
    return shutil.which(cc) or shutil.which("cc")


def worth_compiling(fn: ca.Function) -> bool:
    try:
        return fn.n_instructions() >= MIN_INSTRUCTIONS
    except RuntimeError:              # not an SX Function
        return False


def compiled(fn: ca.Function) -> ca.Function | None:
    """``fn`` (an SX Function) as an external Function whose first and second derivatives
    come from the same compiled library; None when it cannot be compiled here."""
    cc = compiler()
    if cc is None:
        return None
    t0 = time.perf_counter()
    name = fn.name()
    funcs = [fn, fn.jacobian()]
    adj = fn.reverse(1)
    funcs += [adj, adj.jacobian()]
    with tempfile.TemporaryDirectory(prefix="wbcg") as tmp:
        cg = ca.CodeGenerator("wbplan.c", {"with_header": False})
        for f in funcs:
            cg.add(f)
        cg.generate(tmp + os.sep)
        src = Path(tmp, "wbplan.c").read_text()
        cmd = [cc, *CFLAGS]
        key = hashlib.sha256("\0".join([ca.__version__, " ".join(cmd), src]).encode()).hexdigest()
        if key in _loaded:
            return _loaded[key]
        if key in _failed:
            return None
        lib = cache_dir() / f"{name}_{key[:20]}.so"
        gen_s = time.perf_counter() - t0
        hit = lib.is_file()
        if not hit:
            try:
                lib.parent.mkdir(parents=True, exist_ok=True)
                c = Path(tmp, "wbplan.c")
                out = Path(tmp, "wbplan.so")
                subprocess.run(cmd + ["-o", str(out), str(c), "-lm"], check=True,
                               capture_output=True, text=True, timeout=600)
                part = lib.with_suffix(f".{os.getpid()}.part")
                shutil.copyfile(out, part)
                os.replace(part, lib)           # atomic: parallel runs see whole files
            except (OSError, subprocess.SubprocessError) as exc:
                _failed.add(key)
                msg = getattr(exc, "stderr", "") or str(exc)
                warnings.warn(f"workbench.plan: compiling {name} failed, using the "
                              f"interpreter ({str(msg).strip()[:200]})", RuntimeWarning,
                              stacklevel=2)
                return None
    try:
        ext = ca.external(name, str(lib))
    except RuntimeError as exc:
        _failed.add(key)
        warnings.warn(f"workbench.plan: loading {lib} failed, using the interpreter "
                      f"({str(exc)[:200]})", RuntimeWarning, stacklevel=2)
        return None
    _loaded[key] = ext
    LOG.append({"function": name, "library": str(lib), "cached": hit,
                "generate_s": round(gen_s, 3), "total_s": round(time.perf_counter() - t0, 3)})
    return ext
