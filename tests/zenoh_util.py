"""Helpers for tests over real Zenoh on loopback: free ports, session pairs, child processes.

Every helper closes what it opens (sessions, processes), also when the test fails.
"""

from __future__ import annotations

import contextlib
import os
import subprocess
import sys
from collections.abc import Iterator, Sequence
from pathlib import Path

from deadlines import deadline_s

from app.transport.session import Session, SessionConfig, open_session, wait_for_subscribers
from app.transport.session import free_tcp_port as free_port

REPO = Path(__file__).resolve().parents[1]


def endpoint(port: int) -> str:
    return f"tcp/127.0.0.1:{port}"


@contextlib.contextmanager
def session(cfg: SessionConfig) -> Iterator[Session]:
    s = open_session(cfg)
    try:
        yield s
    finally:
        s.close()


@contextlib.contextmanager
def session_pair() -> Iterator[tuple[Session, Session, int]]:
    """(listener, connector, port): two peers in this process, multicast scouting off."""
    port = free_port()
    with (
        session(SessionConfig(listen=(endpoint(port),))) as a,
        session(SessionConfig(connect=(endpoint(port),))) as b,
    ):
        yield a, b, port


def wait_matched(publisher: object, timeout: float = 5.0) -> None:
    """Wait until a publisher sees a matching subscriber (declarations have propagated)."""
    assert wait_for_subscribers(publisher, deadline_s(timeout)), "no subscriber matched"  # type: ignore[arg-type]


@contextlib.contextmanager
def child(args: Sequence[str], *, env: dict[str, str] | None = None) -> Iterator[subprocess.Popen[str]]:
    """A Python child process (`python <args>`) in the repo; terminated and reaped on exit."""
    full_env = {**os.environ, "PYTHONPATH": str(REPO), **(env or {})}
    proc = subprocess.Popen(
        [sys.executable, *args],
        cwd=REPO,
        env=full_env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        yield proc
    finally:
        if proc.poll() is None:
            proc.terminate()
            try:
                proc.wait(5)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait(5)
        if proc.stdout:
            proc.stdout.close()
        if proc.stderr:
            proc.stderr.close()
