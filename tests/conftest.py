"""Shared fixtures (kept small)."""
from __future__ import annotations

from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="session")
def problems_dir() -> Path:
    """``problems/`` of this repository: the example problem files and ``robots/``."""
    return ROOT / "problems"
