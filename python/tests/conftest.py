"""Shared paths and helpers of the Python tests."""

from __future__ import annotations

import json
import os
import subprocess
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
PAPER_SIM = str(REPO / "scenes" / "paper_sim.toml")
PAPER_EXPERIMENT = str(REPO / "scenes" / "paper_experiment.toml")


def cli(*args: str, check: bool = True) -> subprocess.CompletedProcess:
    """The coteleop CLI of this checkout (built by `cargo test --release`,
    which .ci/run runs first), through cargo so CARGO_TARGET_DIR holds."""
    return subprocess.run(
        ["cargo", "run", "--release", "-q", "--", *args],
        cwd=REPO,
        check=check,
        capture_output=True,
        text=True,
    )


def cli_summary(tmp: Path, scene: str, *sets: str) -> dict:
    out = tmp / "cli_summary.json"
    args = ["run", scene, "--no-record", "--summary", str(out)]
    for s in sets:
        args += ["--set", s]
    cli(*args)
    return json.loads(out.read_text())


@pytest.fixture
def paper_sim() -> str:
    return PAPER_SIM
