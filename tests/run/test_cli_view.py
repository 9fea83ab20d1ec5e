"""`workbench view RUN`: the run's report.html opened in the browser (webbrowser, a file://
address), rebuilt when missing; its address printed where no browser can open; a folder that
is not a run refused (exit 2)."""
from __future__ import annotations

import webbrowser
from pathlib import Path

import pytest

from workbench.cli import main

ROOT = Path(__file__).resolve().parents[2]
PROBLEM = ROOT / "problems" / "two_link_swingup.yaml"


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory) -> Path:
    """One small run of the two-link swing-up (no plots, no animation: a few seconds)."""
    out = tmp_path_factory.mktemp("results")
    code = main(["run", str(PROBLEM), "--out", str(out), "--quiet", "--set", "plan.intervals=30",
                 "--set", "report.plots=[]", "--set", "report.animation=false"])
    assert code == 0
    (d,) = [p for p in (out / "two_link_swingup").iterdir() if p.is_dir()]
    assert (d / "report.html").is_file()
    return d


@pytest.fixture
def browser(monkeypatch):
    """webbrowser.open recorded (it returns True: a browser opened), with a display."""
    calls = []

    def fake_open(url, *a, **kw):
        calls.append(url)
        return True

    monkeypatch.setattr(webbrowser, "open", fake_open)
    monkeypatch.setenv("DISPLAY", ":0")
    return calls


def test_view_opens_the_report_by_its_file_uri(run_dir, browser, capsys):
    assert main(["view", str(run_dir)]) == 0
    uri = (run_dir / "report.html").resolve().as_uri()
    assert browser == [uri] and uri.startswith("file:///")
    assert f"opened {uri}" in capsys.readouterr().out


def test_view_by_run_id(run_dir, browser):
    assert main(["view", run_dir.name, "--out", str(run_dir.parents[1])]) == 0
    assert browser == [(run_dir / "report.html").resolve().as_uri()]


def test_view_rebuilds_a_missing_report(run_dir, browser, capsys):
    (run_dir / "report.html").unlink()
    assert main(["view", str(run_dir)]) == 0
    page = run_dir / "report.html"
    assert page.is_file() and 'id="scene3d"' in page.read_text(encoding="utf-8")
    assert browser == [page.resolve().as_uri()]
    assert "rebuilding" in capsys.readouterr().err


def test_view_without_a_browser_prints_the_address(run_dir, monkeypatch, capsys):
    monkeypatch.setattr(webbrowser, "open", lambda *a, **kw: False)
    monkeypatch.setenv("DISPLAY", ":0")
    assert main(["view", str(run_dir)]) == 0
    out = capsys.readouterr().out
    assert "no browser could be opened" in out
    assert (run_dir / "report.html").resolve().as_uri() in out

    def broken(*a, **kw):
        raise webbrowser.Error("could not locate runnable browser")

    monkeypatch.setattr(webbrowser, "open", broken)
    assert main(["view", str(run_dir)]) == 0
    assert "no browser could be opened" in capsys.readouterr().out


def test_view_on_a_headless_machine_does_not_try_a_console_browser(run_dir, monkeypatch, capsys):
    called = []
    monkeypatch.setattr(webbrowser, "open", lambda *a, **kw: called.append(a) or True)
    monkeypatch.setattr("sys.platform", "linux")
    for key in ("DISPLAY", "WAYLAND_DISPLAY", "BROWSER"):
        monkeypatch.delenv(key, raising=False)
    assert main(["view", str(run_dir)]) == 0
    assert called == []
    assert str((run_dir / "report.html").resolve()) in capsys.readouterr().out


def test_view_of_a_folder_that_is_not_a_run_exits_2(tmp_path, browser, capsys):
    d = tmp_path / "not_a_run"
    d.mkdir()
    assert main(["view", str(d)]) == 2
    err = capsys.readouterr().err
    assert "not_a_run is not a run folder" in err and "metrics.json" in err
    assert main(["view", str(tmp_path / "nowhere"), "--out", str(tmp_path)]) == 2
    assert "nowhere" in capsys.readouterr().err
    assert browser == []
