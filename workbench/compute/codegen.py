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
#: called with a line of text before a library is compiled (not when it is cached); the
#: command line prints it, so that a first run that compiles for seconds says so
NOTICE = None

#: where a Function is worth compiling: below this many SX instructions the interpreter
#: (or an expanded SX graph) is as fast and costs no compile time
MIN_INSTRUCTIONS = 400
#: where a small Function mapped over many points is worth compiling: its instructions
#: times the points at least this (the interpreter's per-call cost is paid at every point;
#: two links at N = 100, 466 instructions at 201 points, evaluate 2-3x faster compiled)
MIN_MAPPED = 20_000
#: the planner's libraries of more SX instructions than this compile with -O0: a 6-joint
#: arm's forward dynamics with their first and second derivatives (144,000 instructions)
#: took 81 s at -O1 and take 6.3 s at -O0, the solve 0.6 -> 0.87 s (UR5, explicit HS,
#: N = 30); below it -O1 compiles in half a minute or less
MAX_OPTIMIZED = 50_000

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


def compile_library(name: str, funcs: list[ca.Function], flags=("-O1",), extra_c: str = ""
                    ) -> Path | None:
    """C code of ``funcs`` (and ``extra_c`` after it) in one shared library (cached); None
    when it cannot be built."""
    cc = compiler()
    if cc is None:
        return None
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="wbcg") as tmp:
        cg = ca.CodeGenerator("wbcg.c", {"with_header": False, "casadi_int": "long long int"})
        for f in funcs:
            cg.add(f)
        cg.generate(tmp + os.sep)
        src = Path(tmp, "wbcg.c").read_text() + extra_c
        if extra_c:
            Path(tmp, "wbcg.c").write_text(src)
        cmd = [cc, *flags, "-shared", "-fPIC"]
        key = hashlib.sha256("\0".join([ca.__version__, " ".join(cmd), src]).encode()).hexdigest()
        lib = cache_dir() / f"{name}_{key[:20]}.so"
        if key in _failed:
            return None
        hit = lib.is_file()
        if not hit:
            if NOTICE is not None:          # the CLI says why the first run of a model waits
                NOTICE(f"compiling {name} to C (once per model; cached in {cache_dir()})")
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


def compiled(fn: ca.Function, *, derivatives: bool = False, flags=("-O1",),
             max_optimized: int | None = None) -> ca.Function | None:
    """``fn`` as an external Function from a compiled library, or None.

    ``derivatives``: also compile what CasADi asks for when it differentiates an MX graph
    that calls ``fn`` twice (its Jacobian, its reverse derivative and that one's Jacobian,
    i.e. the per-point Hessian of a Lagrangian), so that no derivative falls back to the VM;
    ``"first"``: the Jacobian and the reverse derivative only (gradients, no Hessians).
    ``max_optimized``: a library of more SX instructions than this is compiled with -O0
    instead of ``flags`` (gcc's optimising passes grow faster than the code: see
    :data:`MAX_OPTIMIZED`).
    """
    key = (fn.serialize(), derivatives, tuple(flags), max_optimized, compiler())
    k = hashlib.sha256(repr(key).encode()).hexdigest()
    if k in _loaded:
        return _loaded[k]
    funcs = [fn]
    if derivatives:
        adj = fn.reverse(1)
        funcs += [fn.jacobian(), adj] + ([] if derivatives == "first" else [adj.jacobian()])
    if max_optimized is not None and sum(n_instructions(f) for f in funcs) > max_optimized:
        flags = ("-O0",)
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


# ---------------------------------------------------------------------------------------
_BATCH_C = r"""
#include <stdlib.h>
/* {name} over n columns.  Input i: element r of column k at in[i][r*ies[i] + c*ics[i]],
   c = iidx[i][k] where iidx[i] is given (a table's columns picked per point), else k (rows
   nri[i]); output j likewise with oes, ocs (rows nro[j]).  Unit element strides are read /
   written in place, others through a per-column buffer. */
CASADI_SYMBOL_EXPORT int {name}_batch(long long n, const casadi_real** in, const long long* ies,
                                      const long long* ics, const long long* nri,
                                      const long long** iidx,
                                      casadi_real** out, const long long* oes,
                                      const long long* ocs, const long long* nro) {{
  casadi_int sz_arg, sz_res, sz_iw, sz_w, k, r, tot_i = 0, tot_o = 0;
  int i, j, flag = 0;
  const casadi_real** arg; casadi_real** res; casadi_int* iw; casadi_real *w, *buf, *b;
  const int nin = {nin}, nout = {nout};
  {name}_work(&sz_arg, &sz_res, &sz_iw, &sz_w);
  for (i = 0; i < nin; ++i) tot_i += nri[i];
  for (j = 0; j < nout; ++j) tot_o += nro[j];
  arg = (const casadi_real**) malloc(sizeof(casadi_real*) * (sz_arg > nin ? sz_arg : nin));
  res = (casadi_real**) malloc(sizeof(casadi_real*) * (sz_res > nout ? sz_res : nout));
  iw = (casadi_int*) malloc(sizeof(casadi_int) * (sz_iw > 0 ? sz_iw : 1));
  w = (casadi_real*) malloc(sizeof(casadi_real) * (sz_w > 0 ? sz_w : 1));
  buf = (casadi_real*) malloc(sizeof(casadi_real) * (tot_i + tot_o + 1));
  if (!arg || !res || !iw || !w || !buf) flag = -1;
  for (k = 0; k < n && !flag; ++k) {{
    b = buf;
    for (i = 0; i < nin; ++i) {{
      const casadi_real* col = in[i] + (iidx[i] ? iidx[i][k] : k) * ics[i];
      if (ies[i] == 1) {{
        arg[i] = col;
      }} else {{
        for (r = 0; r < nri[i]; ++r) b[r] = col[r * ies[i]];
        arg[i] = b;
        b += nri[i];
      }}
    }}
    for (j = 0; j < nout; ++j) {{
      if (oes[j] == 1) {{
        res[j] = out[j] + k * ocs[j];
      }} else {{
        res[j] = b;
        b += nro[j];
      }}
    }}
    flag = {name}(arg, res, iw, w, 0);
    for (j = 0; j < nout; ++j)
      if (oes[j] != 1)
        for (r = 0; r < nro[j]; ++r) out[j][r * oes[j] + k * ocs[j]] = res[j][r];
  }}
  free(arg); free(res); free(iw); free(w); free(buf);
  return flag;
}}
"""

_batched: dict[str, object] = {}


class Picked:
    """An input of a :func:`batched` call given as a table and the column each point takes:
    column k of the input is ``table[:, index[k]]`` (read in C, never gathered in Python)."""

    __slots__ = ("table", "index")

    def __init__(self, table, index):
        self.table, self.index = table, index


def batched(fn: ca.Function, flags=("-O2",)):
    """``fn`` evaluated over many points by compiled C in one call, or None.

    Returns ``g(*inputs) -> tuple of outputs``: input i an (rows_i, n) array, a (rows_i,)
    one (the same for every column) or a :class:`Picked` table, output j a dense
    (rows_j, n) array, column k = ``fn`` at column k.  The loop over columns runs in C (called through ctypes, with no CasADi call
    per point and no copy: any float64 layout is read through its strides), so a 7-joint
    inverse dynamics costs ~0.15 µs a point where CasADi's mapped VM costs ~2 µs and the
    numpy rows of :mod:`workbench.compute.numpy_source` ~0.6 µs.  Outputs are dense, row-major.
    """
    import ctypes

    import numpy as np

    k = hashlib.sha256(repr((fn.serialize(), tuple(flags), compiler())).encode()).hexdigest()
    if k in _batched:
        return _batched[k]
    nin, nout = fn.n_in(), fn.n_out()
    args = [ca.SX.sym(fn.name_in(i), fn.size1_in(i), fn.size2_in(i)) for i in range(nin)]
    outs = fn.call(args)
    name = "wbb_" + "".join(c if c.isalnum() else "_" for c in fn.name())
    g = ca.Function(name, args, [ca.densify(o) for o in outs])
    lib = compile_library(name, [g], flags,
                          extra_c=_BATCH_C.format(name=name, nin=nin, nout=nout))
    if lib is None:
        _batched[k] = None
        return None
    try:
        cfn = getattr(ctypes.CDLL(str(lib)), name + "_batch")
    except (OSError, AttributeError) as exc:
        warnings.warn(f"workbench: loading {lib} failed, using the interpreter "
                      f"({str(exc)[:200]})", RuntimeWarning, stacklevel=2)
        _batched[k] = None
        return None
    P = ctypes.POINTER(ctypes.c_double)
    LL = ctypes.POINTER(ctypes.c_longlong)
    cfn.argtypes = [ctypes.c_longlong, ctypes.POINTER(P), LL, LL, LL, ctypes.POINTER(LL),
                    ctypes.POINTER(P), LL, LL, LL]
    cfn.restype = ctypes.c_int
    rows_in = [g.nnz_in(i) for i in range(nin)]
    rows_out = [g.nnz_out(j) for j in range(nout)]
    nri = (ctypes.c_longlong * nin)(*rows_in)
    nro = (ctypes.c_longlong * nout)(*rows_out)
    dummy = np.zeros(1)
    isz = dummy.itemsize

    def call(*xs):
        if len(xs) != nin:
            raise TypeError(f"{fn.name()}: expected {nin} inputs, got {len(xs)}")
        picks = [None] * nin
        xs = list(xs)
        for i, x in enumerate(xs):
            if isinstance(x, Picked):
                picks[i] = np.ascontiguousarray(x.index, dtype=np.int64)
                xs[i] = x.table
        xs = [np.asarray(x, dtype=float) for x in xs]
        n = 1
        for i, x in enumerate(xs):
            if picks[i] is not None:
                n = max(n, picks[i].size)
            elif x.ndim == 2 and x.shape[0] == rows_in[i] and rows_in[i] > 0 and x.shape[1] != 1:
                n = max(n, x.shape[1])
        cols, es, cs = [], [], []
        for i, x in enumerate(xs):
            r = rows_in[i]
            if picks[i] is not None:
                if x.ndim != 2 or x.shape[0] != r or picks[i].size != n:
                    raise ValueError(f"{fn.name()}: input {i}: a ({r}, M) table and {n} "
                                     "column indices expected")
                if picks[i].size and (picks[i].min() < 0 or picks[i].max() >= x.shape[1]):
                    raise ValueError(f"{fn.name()}: input {i}: column index out of range")
                if x.strides[0] % isz or x.strides[1] % isz or min(x.strides) < 0:
                    x = np.ascontiguousarray(x)
                cols.append(x)
                es.append(1 if r == 1 else x.strides[0] // isz)
                cs.append(x.strides[1] // isz)
                continue
            if r == 0:
                cols.append(dummy); es.append(1); cs.append(0)
                continue
            if x.ndim == 1 or x.ndim == 2 and x.shape[1] == 1:
                x = np.ascontiguousarray(x.reshape(-1))
                if x.size != r:
                    raise ValueError(f"{fn.name()}: input {i} has {x.size} rows, expected {r}")
                cols.append(x); es.append(1); cs.append(0)       # one column for all
                continue
            if x.shape != (r, n):
                raise ValueError(f"{fn.name()}: input {i} has shape {x.shape}, expected ({r}, {n})")
            if x.strides[0] % isz or x.strides[1] % isz or min(x.strides) < 0:
                x = np.ascontiguousarray(x)
            cols.append(x)
            es.append(1 if r == 1 else x.strides[0] // isz)     # one row: read in place
            cs.append(x.strides[1] // isz)
        # outputs row-major (rows, n) like every other array of the callers
        res = [np.empty((r, n)) for r in rows_out]
        ptr_out = [o if o.size else dummy for o in res]
        idx = (LL * nin)(*[None if q is None else q.ctypes.data_as(LL) for q in picks])
        flag = cfn(n, (P * nin)(*[c.ctypes.data_as(P) for c in cols]),
                   (ctypes.c_longlong * nin)(*es), (ctypes.c_longlong * nin)(*cs), nri, idx,
                   (P * nout)(*[o.ctypes.data_as(P) for o in ptr_out]),
                   (ctypes.c_longlong * nout)(*[n if r > 1 else 1 for r in rows_out]),
                   (ctypes.c_longlong * nout)(*[1 if r else 0 for r in rows_out]), nro)
        if flag:
            raise RuntimeError(f"{fn.name()}: compiled evaluation failed ({flag})")
        return tuple(res)

    call.compiled = True
    _batched[k] = call
    return call
