"""Shared fixtures: where the real, ground-truthed data lives (read in place, never copied)."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SHARED_DATA = Path(os.environ.get("CAMGEOM_SHARED_DATA", ROOT.parent / "shared" / "data"))


def shared(*parts: str) -> Path:
    """Path of a file under ../shared/data; skips the test (with the reason) where it is absent."""
    p = SHARED_DATA.joinpath(*parts)
    if not p.exists():
        pytest.skip(f"shared test data not found: {p} (set CAMGEOM_SHARED_DATA)")
    return p


@pytest.fixture
def rng():
    import numpy as np

    return np.random.default_rng(12345)
