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


_skipped: list[str] = []


def pytest_runtest_logreport(report):
    # an xfail ran and failed as its reason says (reported as such): not a test that did not run
    if report.skipped and not hasattr(report, "wasxfail"):
        _skipped.append(report.nodeid)


def pytest_sessionfinish(session, exitstatus):
    """With CAMGEOM_NO_SKIP=1 (CI, beside ../shared), a skipped test fails the run: every
    data-driven and cross-check test must run there."""
    if os.environ.get("CAMGEOM_NO_SKIP") == "1" and _skipped:
        reporter = session.config.pluginmanager.get_plugin("terminalreporter")
        if reporter is not None:
            reporter.write_line(f"CAMGEOM_NO_SKIP=1: {len(_skipped)} test(s) skipped, which fails the run: " + ", ".join(_skipped[:10]), red=True)
        session.exitstatus = 1
