"""Hostile problem files (tests/data/hostile/): each one is refused by `validate` and `run`
with exit 2, a message that names its key, no traceback, and nothing written outside the
run folder. The first line of each file says what the message must match:
``# expect: <regex>``."""
from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

from workbench.cli import main

HOSTILE = Path(__file__).resolve().parent / "data" / "hostile"
CASES = sorted(HOSTILE.glob("*.yaml"))


def _expect(path: Path) -> str:
    first = path.read_text(errors="replace").splitlines()[0]
    assert first.startswith("# expect: "), f"{path.name}: first line must say '# expect: ...'"
    return first[len("# expect: "):]


@pytest.mark.parametrize("path", CASES, ids=[p.stem for p in CASES])
def test_hostile_file_is_refused_by_validate(path, capsys):
    assert main(["validate", str(path)]) == 2
    err = capsys.readouterr().err
    assert re.search(_expect(path), err), err
    assert "Traceback" not in err


def test_catalogue_is_not_empty():
    assert len(CASES) >= 10


@pytest.mark.parametrize("name", ["options_jit_shell", "options_output_file"])
def test_run_never_executes_or_writes_through_solver_options(name, tmp_path):
    """The shell command in the file never runs, the output file is never written."""
    src = HOSTILE / f"{name}.yaml"
    work = tmp_path / "work"
    work.mkdir()
    prob = work / "p.yaml"
    prob.write_text(src.read_text())
    exe = Path(sys.executable).parent / "workbench"
    cmd = [str(exe)] if exe.exists() else [sys.executable, "-m", "workbench.cli"]
    r = subprocess.run(cmd + ["run", str(prob), "--out", str(work / "results"), "--quiet"],
                       cwd=work, capture_output=True, text=True, timeout=120)
    assert r.returncode == 2, r.stderr
    assert re.search(_expect(src), r.stderr)
    assert not (work / "PWNED").exists()
    assert not list(tmp_path.rglob("escaped.txt"))
    assert not (work / "results").exists() or not any((work / "results").rglob("plan.npz"))


def test_python_api_checks_options_too():
    """A spec mutated after loading is checked again when the solver is built."""
    import workbench as wb
    from workbench.errors import ConfigError
    from workbench.plan import plan
    prob = wb.load_problem(HOSTILE.parents[2] / "problems" / "mass_spring_damper.yaml")
    prob.plan.options = {"jit": True, "compiler": "shell"}
    with pytest.raises(ConfigError, match="'jit' is refused"):
        plan(prob)
