"""A child process `python -m <module> ...` of this interpreter: started, watched, stopped for sure.

    child = Child("app.cli", ["mapper", "--connect", "tcp/127.0.0.1:7447"])   # output: this console
    child = Child("app.cli", [...], log_path=Path("mapper.log"))               # output: a file
    child = Child("app.cli", ["mapper", "--node-config", "-"], stdin=document)  # input: these bytes
    child.stop()                                                               # SIGTERM, then SIGKILL

A child imports the same `app` as this process, installed or in a checkout: the folder holding it
goes first on the child's PYTHONPATH, and `-P` keeps the working directory (which the child shares
with this process) off its import path, so an unrelated `app/` folder there is never imported.

A child runs in a session of its own (Ctrl-C in the terminal reaches only the parent, which stops
its children in order) and gets SIGKILL from the kernel if the parent dies (Linux
PR_SET_PDEATHSIG), so no child outlives a killed parent.
"""

from __future__ import annotations

import contextlib
import ctypes
import os
import re
import signal
import subprocess
import sys
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import IO

import psutil

from app.errors import HandmapError
from app.paths import PACKAGE

_PR_SET_PDEATHSIG = 1


class ChildError(HandmapError):
    """A child process that did not start, answer or end as expected (names its log)."""


def _die_with_parent() -> None:  # runs in the child between fork and exec
    if sys.platform.startswith("linux"):
        # SIGKILL, not SIGTERM: an orphan has no one to report to, and a graceful stop can wait on a session
        # whose peer is gone (seen: a mapper child of a killed demo that did not stop held the demo's output open)
        ctypes.CDLL(None, use_errno=True).prctl(_PR_SET_PDEATHSIG, signal.SIGKILL)


class Child:
    """One child process; stdout and stderr go to `log_path`, or to this process's when None; `env`:
    variables set for it over this process's environment; `stdin`: what it reads on standard input (then
    end of file), None: this process's standard input; `python`: the interpreter (another venv's, with
    this `app` first on its path)."""

    def __init__(
        self,
        module: str,
        args: Sequence[str],
        log_path: Path | None = None,
        env: Mapping[str, str] | None = None,
        stdin: bytes | None = None,
        python: str | Path = sys.executable,
    ) -> None:
        self.args = [module, *args]
        self.name = module if log_path is None else log_path.stem
        self.log_path = log_path
        self._log: IO[str] | None = None if log_path is None else open(log_path, "w")  # noqa: SIM115 (closed in stop)
        child_env = {**os.environ, "PYTHONUNBUFFERED": "1", **(env or {})}
        child_env["PYTHONPATH"] = os.pathsep.join(
            p for p in (str(PACKAGE.parent), child_env.get("PYTHONPATH", "")) if p
        )
        self.popen = subprocess.Popen(
            [str(python), "-P", "-m", module, *args],
            env=child_env,
            stdin=None if stdin is None else subprocess.PIPE,
            stdout=self._log,
            stderr=None if self._log is None else subprocess.STDOUT,
            start_new_session=True,
            preexec_fn=_die_with_parent,
        )
        if stdin is not None:
            assert self.popen.stdin is not None
            with contextlib.suppress(BrokenPipeError):  # it exited before reading: its exit code and log say why
                self.popen.stdin.write(stdin)
            self.popen.stdin.close()

    @property
    def pid(self) -> int:
        return self.popen.pid

    def alive(self) -> bool:
        return self.popen.poll() is None

    @property
    def returncode(self) -> int | None:
        """The exit code (negative: killed by that signal), None while it runs."""
        return self.popen.poll()

    def log(self) -> str:
        """What the child has written so far ("" when its output goes to this console)."""
        if self.log_path is None:
            return ""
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
        """Resident set size of the process [bytes], 0 once it has exited."""
        try:
            return int(psutil.Process(self.pid).memory_info().rss)
        except psutil.Error:
            return 0

    def tail(self, lines: int = 8) -> str:
        """The last lines of the log, for error messages."""
        if self.log_path is None:
            return "(its output went to this console)"
        text = self.log().strip().splitlines()[-lines:]
        return f"(log {self.log_path}) " + " | ".join(text)

    def kill(self) -> None:
        """SIGKILL (a crash, as far as the others can tell) and reap."""
        if self.alive():
            self.popen.kill()
        self.popen.wait(10)

    def stop(self, timeout: float = 10.0) -> int | None:
        """SIGTERM, then SIGKILL after timeout [s]; reaps the process and closes its log."""
        if self.alive():
            self.popen.send_signal(signal.SIGTERM)
            try:
                self.popen.wait(timeout)
            except subprocess.TimeoutExpired:
                self.popen.kill()
                self.popen.wait(10)
        if self._log is not None:
            self._log.close()
        return self.popen.returncode
