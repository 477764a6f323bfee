"""The type stubs match the module (mypy's stubtest), when mypy is installed."""

import subprocess
import sys
from pathlib import Path

import pytest


def test_stubs_match_the_module():
    pytest.importorskip("mypy")
    p = subprocess.run(
        [sys.executable, "-m", "mypy.stubtest", "rpfc"],
        capture_output=True, text=True, cwd=Path(__file__).parent,
    )
    assert p.returncode == 0, p.stdout + p.stderr
