"""The `handmap` command line as a user runs it: console scripts, and a running command's output.

Console scripts are looked up beside the Python that runs the tests first (a venv's `bin/`, also
when the venv is not activated: `.venv/bin/python -m pytest`), then on PATH, so a test never runs
another environment's `handmap` or `ruff`.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Iterator, Sequence
from pathlib import Path

from deadlines import deadline_s

REPO = Path(__file__).resolve().parents[1]
STOP_S = deadline_s(10.0)  # for a clean exit after SIGTERM


def script(name: str, bin_dir: Path | None = None) -> str:
    """The console script `name` in bin_dir (default: beside sys.executable), else on PATH, else the
    bare name (running it then fails, naming it)."""
    return shutil.which(name, path=str(bin_dir or Path(sys.executable).parent)) or shutil.which(name) or name


@contextlib.contextmanager
def running(
    argv: Sequence[str], cwd: Path, env: dict[str, str] | None = None
) -> Iterator[tuple[subprocess.Popen, list[str]]]:
    """Run argv in cwd; yields the process and its output lines (read on a thread). Always ended.

    env: the whole environment (default: this one, with the checkout first on PYTHONPATH).
    """
    if env is None:
        env = {**os.environ, "PYTHONPATH": str(REPO)}
    proc = subprocess.Popen(
        list(argv),
        cwd=cwd,
        env={**env, "PYTHONUNBUFFERED": "1"},
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    lines: list[str] = []
    reader = threading.Thread(target=lambda: lines.extend(iter(proc.stdout.readline, "")), daemon=True)  # type: ignore[union-attr]
    reader.start()
    try:
        yield proc, lines
    finally:
        if proc.poll() is None:
            proc.kill()
        proc.wait(10)
        reader.join(5)
        if proc.stdout:
            proc.stdout.close()


def wait_for_line(proc: subprocess.Popen, lines: list[str], needle: str, timeout: float) -> str:
    """The first output line holding needle; fails after timeout [s] or when the process ends first."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        for line in list(lines):
            if needle in line:
                return line
        if proc.poll() is not None:
            break
        time.sleep(0.05)
    raise AssertionError(f"no line with {needle!r} within {timeout:g} s (exit {proc.poll()}):\n" + "".join(lines[-40:]))


def url_in(line: str) -> str:
    return next(word for word in line.split() if word.startswith("http://")).rstrip(";,")


def stop_with_sigterm(proc: subprocess.Popen, lines: list[str]) -> None:
    """SIGTERM, then the process must exit with 0 within STOP_S."""
    proc.send_signal(signal.SIGTERM)
    try:
        code = proc.wait(STOP_S)
    except subprocess.TimeoutExpired:
        raise AssertionError(f"did not stop within {STOP_S:g} s of SIGTERM:\n" + "".join(lines[-30:])) from None
    assert code == 0, "".join(lines[-30:])
