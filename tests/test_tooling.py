"""The project's own tooling passes: ruff lint, ruff format and mypy, as configured in pyproject.toml."""

import subprocess
import sys
from pathlib import Path

import pytest
from cli_util import script
from deadlines import deadline_s

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.parametrize(
    "command",
    [
        [script("ruff"), "check", "app", "tests"],
        [script("ruff"), "format", "--check", "app", "tests"],
        [sys.executable, "-m", "mypy"],
    ],
    ids=["ruff-check", "ruff-format", "mypy"],
)
def test_tool_passes(command):
    run = subprocess.run(command, cwd=ROOT, capture_output=True, text=True, timeout=deadline_s(300))
    assert run.returncode == 0, run.stdout + run.stderr
