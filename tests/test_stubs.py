"""The shipped type stubs must describe the native module exactly (mypy's stubtest)."""

import subprocess
import sys
from pathlib import Path

import pytest


def test_stubs_match_the_native_module():
    pytest.importorskip("mypy")
    run = subprocess.run(
        [sys.executable, "-m", "mypy.stubtest", "camgeom._camgeom", "--allowlist", str(Path(__file__).with_name("stubtest_allowlist.txt"))],
        capture_output=True,
        text=True,
    )
    assert run.returncode == 0, run.stdout + run.stderr
