"""Where a run ran, and its id.

:func:`environment` describes this process (package versions, machine, BLAS, thread
settings) for a run's ``metrics.json`` and a benchmark record; :func:`new_run_id` names a
run folder (pipeline runs, suites and sweeps alike).

The record holds two layouts of the same facts, because both are read back: ``versions``
and ``machine`` (metrics.json, the run index, ``workbench compare``), and the flat keys
``host``, ``python``, ``platform``, ``cpu``, ``cpu_count``, ``cpu_affinity``, ``blas``,
``threads``, ``packages`` (bench ``env.json`` and the summaries written from it).
"""
from __future__ import annotations

import datetime as _dt
import os
import platform
import secrets
import socket
from importlib import metadata
from pathlib import Path

#: the thread-count variables of the BLAS and OpenMP runtimes (bench cases pin each to 1)
THREAD_VARS = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS",
               "VECLIB_MAXIMUM_THREADS", "NUMEXPR_NUM_THREADS")
#: reported as well: they change what the BLAS does
_REPORTED_VARS = THREAD_VARS + ("OPENBLAS_CORETYPE",)
#: the packages a bench record names (metadata versions; missing ones left out)
PACKAGES = ("workbench", "casadi", "numpy", "scipy", "toppra", "pydantic", "osqp", "dask",
            "distributed")
#: the stack a run's metrics name ("unknown" where a version cannot be read)
_RUN_PACKAGES = ("toppra", "osqp", "scipy", "pinocchio", "pydantic", "matplotlib")
_DISTRIBUTIONS = {"pinocchio": "pin"}


def usable_cores() -> int:
    """The cores this process may run on (its CPU affinity where the OS says, else all)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):
        return max(1, os.cpu_count() or 1)


def new_run_id() -> str:
    """UTC time to the millisecond and a random suffix: ``20250101T120000-123-ab12``.
    Ids sort in the order they were made; two in the same millisecond still differ."""
    now = _dt.datetime.now(_dt.timezone.utc)
    return (now.strftime("%Y%m%dT%H%M%S") + f"-{now.microsecond // 1000:03d}-"
            + secrets.token_hex(2))


def _cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.lower().startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def _blas() -> dict:
    try:
        import numpy as np
        cfg = np.show_config(mode="dicts")
        deps = cfg.get("Build Dependencies", {})
        out = {}
        for k in ("blas", "lapack"):
            d = deps.get(k, {})
            out[k] = f"{d.get('name', '?')} {d.get('version', '')}".strip()
        return out
    except Exception:   # older numpy: no dict mode
        return {}


def _run_versions() -> dict:
    import casadi
    import numpy as np

    versions = {"python": platform.python_version(), "casadi": casadi.__version__,
                "numpy": np.__version__}
    for mod in _RUN_PACKAGES:
        try:
            versions[mod] = metadata.version(_DISTRIBUTIONS.get(mod, mod))
        except Exception:  # noqa: BLE001 - a version we cannot read is reported as unknown
            versions[mod] = "unknown"
    try:
        libdir = Path(casadi.__file__).parent
        ipopt = sorted(p.name for p in libdir.glob("libipopt.so.*.*.*"))
        versions["ipopt"] = ipopt[-1].split(".so.")[-1] if ipopt else "bundled"
    except Exception:  # noqa: BLE001
        versions["ipopt"] = "unknown"
    return versions


def _packages() -> dict:
    versions = {}
    for pkg in PACKAGES:
        try:
            versions[pkg] = metadata.version(pkg)
        except metadata.PackageNotFoundError:
            pass
    return versions


def environment() -> dict:
    """Package versions, the machine, BLAS and thread settings of this process."""
    threads = {v: os.environ[v] for v in _REPORTED_VARS if v in os.environ}
    try:
        affinity = len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        affinity = None
    return {
        "versions": _run_versions(),
        "machine": {"platform": platform.platform(),
                    "processor": platform.processor() or platform.machine(),
                    "cpus": os.cpu_count(), "threads": threads},
        "host": socket.gethostname(),
        "python": platform.python_version(),
        "platform": platform.platform(),
        "cpu": _cpu_model(),
        "cpu_count": os.cpu_count(),
        "cpu_affinity": affinity,
        "blas": _blas(),
        "threads": dict(threads),
        "packages": _packages(),
    }
