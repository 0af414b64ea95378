"""`handmap router`: a Zenoh router in a Python session, for machines without `zenohd`.

The glove, mapper, robot and dashboard then run as clients (`--mode client --connect
tcp/<router-ip>:7447`) or peers that connect to it, and reach each other only through it. Every
node that connects or leaves is logged with its Zenoh id, its kind and its address. The router
routes every key; it does not look at the payloads.
"""

from __future__ import annotations

import argparse
import logging
import signal
import threading
from pathlib import Path
from types import FrameType
from typing import Any

from app.errors import HandmapError
from app.transport.session import DEFAULT_ENDPOINT, Session, SessionConfig, open_session

log = logging.getLogger("app.commands.router")
STATUS_EVERY_S = 30.0


class RouterError(HandmapError):
    """A router option that cannot work (names what would)."""


def register(p: argparse.ArgumentParser) -> None:
    """The `router` options."""
    p.add_argument(
        "--listen",
        action="append",
        metavar="ENDPOINT",
        help=f"endpoint to listen on, repeatable or comma-separated (default: {DEFAULT_ENDPOINT}; "
        "tcp/0.0.0.0:7447 for other machines)",
    )
    p.add_argument(
        "--connect",
        action="append",
        metavar="ENDPOINT",
        help="another router to connect to, repeatable or comma-separated (default: none)",
    )
    p.add_argument(
        "--multicast-scouting",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="discover peers by UDP multicast (default: off)",
    )
    p.add_argument(
        "--zenoh-config",
        type=Path,
        metavar="FILE.json5",
        help="a Zenoh JSON5 config file (TLS, access control, ...), used untouched as the base",
    )
    p.set_defaults(func=run)


def _endpoints(values: list[str] | None) -> tuple[str, ...] | None:
    if values is None:
        return None
    return tuple(e.strip() for v in values for e in v.split(",") if e.strip())


def router_config(args: argparse.Namespace) -> SessionConfig:
    """The router's SessionConfig: router mode, listening on DEFAULT_ENDPOINT unless told otherwise."""
    listen = _endpoints(args.listen)
    if listen == ():
        raise RouterError(f"a router must listen somewhere: pass --listen, e.g. --listen {DEFAULT_ENDPOINT}")
    if args.zenoh_config is None and listen is None:
        listen = (DEFAULT_ENDPOINT,)
    return SessionConfig(
        mode="router",
        listen=listen,
        connect=_endpoints(args.connect),
        multicast_scouting=args.multicast_scouting,
        zenoh_config=args.zenoh_config,
    )


class ConnectionLog:
    """Logs every node that connects to or leaves the router's session; counts who is connected."""

    def __init__(self, session: Session) -> None:
        self.session = session
        self._lock = threading.Lock()
        self._connected: dict[str, str] = {}  # zid -> kind ("client", "peer", "router")
        self._listener = session.info.declare_transport_events_listener(self._on_event, history=True)

    def counts(self) -> dict[str, int]:
        """How many nodes of each kind are connected now."""
        with self._lock:
            kinds = list(self._connected.values())
        return {kind: kinds.count(kind) for kind in sorted(set(kinds))}

    def summary(self) -> str:
        counts = self.counts()
        total = sum(counts.values())
        kinds = ", ".join(f"{n} {kind}{'s' if n > 1 else ''}" for kind, n in counts.items())
        return f"{total} connected" + (f": {kinds}" if total else "")

    def _on_event(self, event: Any) -> None:
        try:
            transport = event.transport
            zid, kind = str(transport.zid), str(transport.whatami)
            if str(event.kind).endswith("PUT"):
                links = [link.dst for link in self.session.info.links() if str(link.zid) == zid]
                with self._lock:
                    self._connected[zid] = kind
                log.info("router: %s %s connected from %s (%s)", kind, zid, ", ".join(links) or "?", self.summary())
            else:
                with self._lock:
                    self._connected.pop(zid, None)
                log.info("router: %s %s left (%s)", kind, zid, self.summary())
        except Exception as e:  # never take the Zenoh thread down
            log.warning("router: cannot report a connection event: %s", e)

    def close(self) -> None:
        try:
            self._listener.undeclare()
        except Exception as e:  # the session may be closed already
            log.debug("router: undeclare failed: %s", e)


def run(args: argparse.Namespace) -> int:
    """Route until SIGINT/SIGTERM, logging connections and a status line now and then."""
    config = router_config(args)
    session = open_session(config)
    log.info("router: Zenoh %s, id %s", config.describe(), session.info.zid())
    connections = ConnectionLog(session)
    stop = threading.Event()

    def on_signal(signum: int, frame: FrameType | None) -> None:
        stop.set()

    previous = signal.signal(signal.SIGTERM, on_signal)
    try:
        while not stop.wait(STATUS_EVERY_S):
            log.info("router: %s", connections.summary())
    except KeyboardInterrupt:
        pass
    finally:
        connections.close()
        session.close()
        signal.signal(signal.SIGTERM, previous)
    log.info("router: stopped")
    return 0
