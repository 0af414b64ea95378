"""Child processes of the benchmarks: `python -m <module> ...` with its output in a log file.

Each child is stopped with SIGTERM and, if it has not exited after a timeout, SIGKILL; `Children`
stops every child it started when its `with` block ends, also on an error.
"""

from __future__ import annotations

import os
import re
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Sequence
from pathlib import Path

from app.errors import HandmapError

REPO = Path(__file__).resolve().parents[2]


def free_port() -> int:
    """A TCP port on 127.0.0.1 that was free a moment ago."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


class ChildError(HandmapError):
    """A benchmark child process that did not start, answer or end as expected (names its log)."""


class Child:
    """One child process; its stdout and stderr go to `log_path`."""

    def __init__(self, module: str, args: Sequence[str], log_path: Path) -> None:
        self.name = log_path.stem
        self.log_path = log_path
        self._log = open(log_path, "w")  # noqa: SIM115 (closed in stop)
        env = {**os.environ, "PYTHONUNBUFFERED": "1"}
        env["PYTHONPATH"] = os.pathsep.join(p for p in (str(REPO), env.get("PYTHONPATH", "")) if p)
        self.popen = subprocess.Popen(
            [sys.executable, "-m", module, *args], cwd=REPO, env=env, stdout=self._log, stderr=subprocess.STDOUT
        )

    @property
    def pid(self) -> int:
        return self.popen.pid

    def alive(self) -> bool:
        return self.popen.poll() is None

    def log(self) -> str:
        try:
            return self.log_path.read_text(errors="replace")
        except OSError:
            return ""

    def wait_log(self, pattern: str, timeout: float) -> re.Match[str]:
        """The first match of a regular expression in the log; raises ChildError after timeout [s]."""
        deadline = time.monotonic() + timeout
        while True:
            m = re.search(pattern, self.log())
            if m:
                return m
            if not self.alive():
                code = self.popen.returncode
                raise ChildError(f"{self.name} exited ({code}) before logging {pattern!r}: {self.tail()}")
            if time.monotonic() > deadline:
                raise ChildError(f"{self.name} did not log {pattern!r} within {timeout:g} s: {self.tail()}")
            time.sleep(0.05)

    def wait(self, timeout: float) -> int:
        """Wait for the exit; raises ChildError after timeout [s]."""
        try:
            return self.popen.wait(timeout)
        except subprocess.TimeoutExpired:
            raise ChildError(f"{self.name} did not end within {timeout:g} s: {self.tail()}") from None

    def rss_bytes(self) -> int:
        """Resident set size of the process [bytes] (Linux /proc), 0 once it has exited."""
        try:
            for line in Path(f"/proc/{self.pid}/status").read_text().splitlines():
                if line.startswith("VmRSS:"):
                    return int(line.split()[1]) * 1024
        except (OSError, ValueError, IndexError):
            pass
        return 0

    def tail(self, lines: int = 8) -> str:
        """The last lines of the log, for error messages."""
        text = self.log().strip().splitlines()[-lines:]
        return f"(log {self.log_path}) " + " | ".join(text)

    def stop(self, timeout: float = 10.0) -> int | None:
        """SIGTERM, then SIGKILL after timeout [s]; reaps the process and closes its log."""
        if self.alive():
            self.popen.send_signal(signal.SIGTERM)
            try:
                self.popen.wait(timeout)
            except subprocess.TimeoutExpired:
                self.popen.kill()
                self.popen.wait(10)
        self._log.close()
        return self.popen.returncode


class Children:
    """Starts children with logs in one folder and stops them all at the end of a `with` block."""

    def __init__(self, log_dir: Path) -> None:
        self.log_dir = log_dir
        log_dir.mkdir(parents=True, exist_ok=True)
        self._started: list[Child] = []

    def start(self, name: str, module: str, *args: str) -> Child:
        child = Child(module, args, self.log_dir / f"{len(self._started):02d}-{name}.log")
        self._started.append(child)
        return child

    def handmap(self, name: str, *args: str) -> Child:
        """A `handmap <args>` command (the real command line)."""
        return self.start(name, "app.cli", *args)

    def __enter__(self) -> Children:
        return self

    def __exit__(self, *exc: object) -> None:
        for child in reversed(self._started):
            child.stop()
