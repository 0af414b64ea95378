"""`handmap mapper` as a child process of the demo (or `handmap serve`), restarted if it dies.

The mapper runs in a process of its own so that nothing of the dashboard (viser's threads, the
scene's numpy work, the GIL they hold) can delay a cycle; its loop thread asks for real-time
priority there (app/realtime.py). The child joins the parent's Zenoh session by connecting to the
parent's listen endpoints (or to the routers the parent connects to), so every message still
travels through Zenoh. It gets its whole configuration (its MapperNodeConfig, the MapperConfig and
its session) as one document on its stdin (`handmap mapper --node-config -`,
app/mapping/node_document.py), so every field arrives as the parent holds it. When it exits
unexpectedly it is started again after `restart_delay_s`, with the newest configuration the parent
knows (`config_source`) and in the engagement the operator last chose (`engaged_source`: a restart
is never more engaged than the mapper was before it), and the restart is counted.
The child says it is ready to map with its `mapper/ready` liveliness token (REFERENCE.md section 9),
which the parent's RemoteMapper waits for (`wait_ready`); the token goes when the child dies.

With `--zenoh-config FILE` the child uses the same file: it must let a second node join (e.g.
connect to a router), as it would for any `handmap mapper` on the network.
"""

from __future__ import annotations

import logging
import threading
from collections.abc import Callable
from dataclasses import dataclass, replace

from app.child import Child
from app.mapping.mapper import MapperConfig
from app.mapping.node import MapperNodeConfig
from app.mapping.node_document import NodeDocument, encode_document
from app.transport.session import SessionConfig

log = logging.getLogger("app.mapper.process")


def child_session(parent: SessionConfig) -> SessionConfig:
    """The Zenoh session of a child node that joins the parent's: the same config file, or a peer (a
    client, if the parent is one) connecting to where the parent listens and to what it connects to."""
    if parent.zenoh_config is not None:
        return SessionConfig(zenoh_config=parent.zenoh_config)
    client = parent.mode == "client"
    listening = [e.replace("/0.0.0.0:", "/127.0.0.1:").replace("/[::]:", "/[::1]:") for e in parent.listen or ()]
    return SessionConfig(
        mode="client" if client else "peer",
        connect=(*listening, *(parent.connect or ())),
        listen=None if client else ("tcp/127.0.0.1:0",),
        multicast_scouting=parent.multicast_scouting or None,
    )


@dataclass
class MapperProcessStatus:
    """What the parent can tell about its mapper child."""

    pid: int | None  # None before the first start and after stop
    running: bool
    restarts: int  # unexpected exits that were restarted
    last_exit: int | None = None  # exit code of the last unexpected exit (negative: a signal)


class MapperProcess:
    """Starts, watches and stops one `handmap mapper` child."""

    def __init__(
        self,
        node: MapperNodeConfig,
        config_source: Callable[[], MapperConfig],
        session: SessionConfig,
        restart_delay_s: float = 1.0,
        engaged_source: Callable[[], bool | None] = lambda: None,
    ) -> None:
        """config_source() gives the configuration to start (and restart) with; session: the
        parent's session as it listens (see child_session); engaged_source() the engagement to
        restart in (None: unknown, then disengaged unless the mapper was started engaged and never said otherwise)."""
        self.node, self.config_source, self.session = node, config_source, session
        self.engaged_source = engaged_source
        self.restart_delay_s = restart_delay_s
        self._child: Child | None = None
        self._stop = threading.Event()
        self._lock = threading.Lock()
        self._restarts = 0
        self._last_exit: int | None = None
        self._watcher: threading.Thread | None = None

    def start(self) -> MapperProcess:
        """Start the child and the thread that restarts it; returns self (does not wait for it)."""
        self._spawn()
        self._watcher = threading.Thread(target=self._watch, name="mapper-process", daemon=True)
        self._watcher.start()
        return self

    def _spawn(self, restart: bool = False) -> None:
        node = self.node
        if restart:
            known = self.engaged_source()
            node = replace(node, engaged=node.engaged if known is None else known)
            log.warning("mapper process: restarting %s", "ENGAGED (as before the exit)" if node.engaged
                        else "DISENGAGED: engage again to command the robot")  # fmt: skip
        session = child_session(self.session)
        document = encode_document(NodeDocument(node, self.config_source(), session))
        child = Child("app.cli", ["mapper", "--node-config", "-"], stdin=document)
        with self._lock:
            self._child = child
        log.info("mapper process %d started (Zenoh %s)", child.pid, session.describe())

    def _watch(self) -> None:
        while not self._stop.wait(0.2):
            with self._lock:
                child = self._child
            if child is None or child.alive():
                continue
            code = child.returncode
            with self._lock:
                self._restarts += 1
                self._last_exit = code
            log.error(
                "mapper process %d exited (code %s); restarting in %.1f s (restart %d)",
                child.pid, code, self.restart_delay_s, self._restarts,
            )  # fmt: skip
            if self._stop.wait(self.restart_delay_s):
                return
            self._spawn(restart=True)

    def stop(self, timeout: float = 5.0) -> None:
        """Stop watching, then SIGTERM the child (SIGKILL after timeout [s]). Idempotent."""
        self._stop.set()
        if self._watcher is not None:
            self._watcher.join(2.0)
            self._watcher = None
        with self._lock:
            child, self._child = self._child, None
        if child is not None:
            code = child.stop(timeout)
            log.info("mapper process %d stopped (code %s)", child.pid, code)

    def status(self) -> MapperProcessStatus:
        with self._lock:
            child = self._child
            return MapperProcessStatus(
                pid=None if child is None else child.pid,
                running=child is not None and child.alive(),
                restarts=self._restarts,
                last_exit=self._last_exit,
            )
