"""The lifecycle every handmap node shares: a Zenoh session (borrowed or owned), the declared
publishers/subscribers/queryables kept alive, and one loop thread that never dies silently.

    class MyNode(Node):
        thread_name = "my"
        def _declare(self, session): return [declare_publisher(session, key, qos)]
        def _loop(self): while not self._stop.is_set(): ...

A node given an open session borrows it (stop() leaves it open: the demo runs every node on one
session); given a SessionConfig or None it opens its own at start() and closes it at stop().
"""

from __future__ import annotations

import logging
import threading
from collections.abc import Iterable
from typing import Any

from app.errors import HandmapError
from app.transport.session import Session, SessionConfig, open_session

log = logging.getLogger("app.transport")


class Node:
    """Base of the glove, mapper and robot nodes (start, stop, wait, context manager)."""

    thread_name = "node"

    def __init__(self, session: Session | SessionConfig | None = None) -> None:
        self._session_arg = session
        self.session: Session | None = None
        self._owns_session = False
        self._handles: list[Any] = []
        self._stop = threading.Event()
        self._done = threading.Event()
        self._thread: threading.Thread | None = None

    # ----------------------------------------------------------------- what a node defines

    def _declare(self, session: Session) -> Iterable[Any]:
        """Declare the node's publishers, subscribers and queryables; returns them (kept alive)."""
        raise NotImplementedError

    def _loop(self) -> None:
        """The node's work, on its own thread, until self._stop is set."""
        raise NotImplementedError

    def _wake(self) -> None:
        """Make a waiting _loop notice the stop (e.g. close the mailbox it waits on)."""

    # ----------------------------------------------------------------- lifecycle

    def start(self) -> Any:
        """Open the session (unless borrowed), declare the streams and start the loop; returns self."""
        if self._thread is not None:
            raise HandmapError(f"the {self.thread_name} node is already started")
        if isinstance(self._session_arg, SessionConfig) or self._session_arg is None:
            self.session = open_session(self._session_arg)
            self._owns_session = True
        else:
            self.session = self._session_arg
        self._handles = list(self._declare(self.session))
        self._thread = threading.Thread(target=self._run, name=self.thread_name, daemon=True)
        self._thread.start()
        return self

    def stop(self, timeout: float = 2.0) -> None:
        """Stop the loop, undeclare everything, close an owned session. Idempotent."""
        self.stop_soon()
        if self._thread is not None and self._thread is not threading.current_thread():
            self._thread.join(timeout)
        for handle in reversed(self._handles):
            try:
                handle.undeclare()
            except Exception as e:  # the session may be closed already
                log.debug("%s: undeclare failed: %s", self.thread_name, e)
        self._handles = []
        if self._owns_session and self.session is not None:
            self.session.close()
        self.session = None

    def stop_soon(self) -> None:
        """Ask the loop to end without waiting for it (safe from a signal handler); then stop()."""
        self._stop.set()
        self._wake()

    def wait(self, timeout: float | None = None) -> bool:
        """Wait until the loop has ended (stopped, or finished its work); True if it has."""
        return self._done.wait(timeout)

    @property
    def running(self) -> bool:
        """True between start() and the end of the loop."""
        return self._thread is not None and not self._done.is_set()

    def __enter__(self) -> Any:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()

    def _run(self) -> None:
        try:
            self._loop()
        except Exception:  # never silently: the thread is the node
            log.exception("%s: the loop failed", self.thread_name)
        finally:
            self._done.set()
