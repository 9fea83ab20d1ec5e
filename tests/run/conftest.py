import pytest


@pytest.fixture
def saved_figures(monkeypatch):
    """The list of matplotlib Figures saved during the test, in order (each still saved)."""
    from matplotlib.figure import Figure
    seen = []
    real = Figure.savefig

    def grab(self, *args, **kw):
        seen.append(self)
        return real(self, *args, **kw)
    monkeypatch.setattr(Figure, "savefig", grab)
    return seen
