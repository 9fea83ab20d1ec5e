"""The between-runs cache of small results (workbench.compute.memo): the report's equations
of motion and their mathtext images."""
from __future__ import annotations

from workbench.compute import memo as M
from workbench.models.lagrangian import _energy_latex, energy_latex
from workbench.report.markup import mathtext_png


def test_a_value_is_made_once_per_key_and_none_is_not_kept(tmp_path, monkeypatch):
    monkeypatch.setenv("WORKBENCH_CACHE", str(tmp_path))
    calls = []

    def make(v):
        def f():
            calls.append(v)
            return v
        return f

    assert M.memo("k", ("a",), make(b"1")) == b"1"
    assert M.memo("k", ("a",), make(b"2")) == b"1"          # kept: not made again
    assert M.memo("k", ("b",), make(b"3")) == b"3"          # another key
    assert M.memo("k", ("c",), make(None)) is None
    assert M.memo("k", ("c",), make(b"4")) == b"4"          # None was not kept
    assert calls == [b"1", b"3", None, b"4"]
    assert len(list((tmp_path / "memo" / "k").glob("*.bin"))) == 3


def test_an_unwritable_cache_is_passed_by(tmp_path, monkeypatch):
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    monkeypatch.setenv("WORKBENCH_CACHE", str(blocker))
    assert M.memo("k", ("a",), lambda: b"x") == b"x"
    assert M.memo("k", ("a",), lambda: b"y") == b"y"         # nothing kept, no error


def test_equations_and_images_from_the_cache_equal_fresh_ones(tmp_path, monkeypatch):
    monkeypatch.setenv("WORKBENCH_CACHE", str(tmp_path))
    args = (["x"], "0.5*m*dx^2", "0.5*k*x^2")
    kw = {"params": {"m": 1.0, "k": 2.0}}
    fresh = _energy_latex(*args, **kw)
    assert energy_latex(*args, **kw) == fresh == energy_latex(*args, **kw)
    assert r"\ddot{x}" in fresh
    # another parameter set is another key
    assert energy_latex(*args, params={"m": 1.0, "c": 3.0, "k": 2.0}) == _energy_latex(
        *args, params={"m": 1.0, "c": 3.0, "k": 2.0})
    png = mathtext_png(r"m \ddot{x} + k x = \tau_{x}")
    assert png.startswith(b"\x89PNG") and mathtext_png(r"m \ddot{x} + k x = \tau_{x}") == png
    assert len(list((tmp_path / "memo" / "mathtext_png").glob("*.bin"))) == 1
