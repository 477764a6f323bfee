"""Shared fixtures: the rpfc CLI (built with cargo, or $RPFC_CLI) and CSV readers."""

import csv
import json
import math
import os
import shutil
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[3]


def _target_dir() -> Path:
    meta = subprocess.run(
        ["cargo", "metadata", "--format-version", "1", "--no-deps"],
        cwd=ROOT, check=True, capture_output=True, text=True,
    )
    return Path(json.loads(meta.stdout)["target_directory"])


@pytest.fixture(scope="session")
def cli() -> Path:
    """The rpfc binary: $RPFC_CLI, else `cargo build -p rpfc` of this checkout (a no-op
    after the workspace's `cargo test`)."""
    env = os.environ.get("RPFC_CLI")
    if env:
        return Path(env)
    if shutil.which("cargo") is None:
        pytest.skip("no cargo to build the rpfc CLI (set RPFC_CLI)")
    subprocess.run(["nice", "-n", "10", "cargo", "build", "--quiet", "-p", "rpfc"], cwd=ROOT, check=True)
    return _target_dir() / "debug" / "rpfc"


def run_cli(cli: Path, *args: str) -> subprocess.CompletedProcess:
    p = subprocess.run([str(cli), *args], capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
    return p


def read_trace_csv(path: Path):
    """trace.csv as (header, rows of cells)."""
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    return rows[0], rows[1:]


def cell_value(cell: str) -> float:
    return math.nan if cell == "" else float(cell)


def same_float(a: float, b: float) -> bool:
    """Equal to the last bit (NaN equals NaN)."""
    return (math.isnan(a) and math.isnan(b)) or (a == b and math.copysign(1, a) == math.copysign(1, b))
