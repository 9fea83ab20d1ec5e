"""Model sanity at load (M positive definite, energies finite), the joint-count limit and the
LaTeX guard (issue 16)."""
from __future__ import annotations

import time

import pytest

from workbench.errors import ConfigError
from workbench.models.lagrangian import energy_latex, expanded_terms
from workbench.models.library import LIBRARY, build_model
from workbench.limits import ENV_ALLOW


@pytest.fixture(autouse=True)
def _no_allow_large(monkeypatch):
    monkeypatch.setenv(ENV_ALLOW, "0")


@pytest.mark.parametrize("name", sorted(LIBRARY))
def test_every_builtin_passes_the_sanity_check(name):
    build_model({"builtin": name})


def _lag(T, V="0"):
    return {"lagrangian": {"coordinates": ["x", "y"], "kinetic": T, "potential": V}}


def test_indefinite_mass_matrix_is_refused_with_the_state_and_eigenvalue():
    with pytest.raises(ConfigError, match=r"^model\.lagrangian\.kinetic: negative kinetic "
                                          r"energy: M\(q\) is not positive definite at q = "
                                          r"\[.*\] \(eigenvalue -0\.3\)"):
        build_model(_lag("0.5*dx^2 - 0.15*dy^2"))


def test_energies_must_be_finite():
    with pytest.raises(ConfigError, match=r"potential\: the potential energy V\(q\) is"):
        build_model(_lag("0.5*dx^2 + 0.5*dy^2", "x/(x-x)"))
    with pytest.raises(ConfigError, match=r"kinetic: the kinetic energy T\(q, dq\) is"):
        build_model(_lag("0.5*dx^2 + 0.5*dy^2 + sqrt(-1 - x^2)*dx^2"))


def test_builtin_params_must_be_finite():
    with pytest.raises(ConfigError, match=r"model\.params\.g: expected finite"):
        build_model({"builtin": "pendulum", "params": {"g": float("inf")}})


def _chain_urdf(n: int) -> str:
    links = "".join(f'<link name="l{i}"><inertial><mass value="1"/><inertia ixx="0.1" '
                    f'iyy="0.1" izz="0.1" ixy="0" ixz="0" iyz="0"/></inertial></link>'
                    for i in range(1, n + 1))
    joints = "".join(f'<joint name="j{i}" type="revolute"><parent link="l{i - 1}"/>'
                     f'<child link="l{i}"/><origin xyz="0.1 0 0"/><axis xyz="0 0 1"/>'
                     f'<limit lower="-1" upper="1" effort="1" velocity="1"/></joint>'
                     for i in range(1, n + 1))
    return f'<robot name="long"><link name="l0"/>{links}{joints}</robot>'


def test_a_200_joint_urdf_is_refused_quickly(tmp_path):
    p = tmp_path / "long.urdf"
    p.write_text(_chain_urdf(200))
    t = time.perf_counter()
    with pytest.raises(ConfigError, match=r"^model\.urdf: long\.urdf: moving joints = 200 is "
                                          r"over the limit 30 .*--allow-large"):
        build_model({"urdf": str(p), "tip": "l200"})
    assert time.perf_counter() - t < 5.0


def test_expanded_terms_estimate():
    import sympy as sp
    x, y = sp.symbols("x y")
    assert expanded_terms((x + y) ** 2) == 3
    assert expanded_terms((sp.sin(x) + sp.cos(x) + x + 1) ** 16) == 969
    assert expanded_terms(x * y + 1) == 2


def test_large_latex_is_skipped_with_a_note_not_derived():
    import sympy  # noqa: F401 - its import is not what is timed
    t = time.perf_counter()
    tex = energy_latex(["x"], "0.5*dx^2", "(sin(x)+cos(x)+x+1)^16")
    assert time.perf_counter() - t < 1.0
    assert tex.startswith(r"\text{(equations of motion not printed") and "latex.terms" in tex
    assert "WORKBENCH_LIMIT_LATEX_TERMS" in tex


def test_small_latex_is_still_derived():
    tex = energy_latex(["x"], "0.5*m*dx^2", "0.5*k*x^2", params={"m": 1.0, "k": 2.0})
    assert tex == r"m \ddot{x} + k x = \tau_{x}"
