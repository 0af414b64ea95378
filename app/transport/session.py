"""Zenoh session configuration in one place, and the publishers of each stream with its QoS.

Defaults (no Zenoh config file given), chosen so that nothing is reachable from outside the
machine unless the user asks:

- mode `peer`, multicast scouting off (peers find each other through the endpoints they are
  given, then through gossip on those links);
- listen: `tcp/127.0.0.1:0` for a peer (loopback, an ephemeral port: enough for the peers of
  one machine to mesh), `tcp/127.0.0.1:7447` for a router, nothing for a client;
- connect: nothing (the node commands pass their own defaults, see `app/commands/session_options.py`);
- connect retries every 0.1 s growing to 1 s (Zenoh's default grows to 4 s), so that a node whose
  peer restarts is talking again within about a second.

Bounds on what any peer can make a session hold (`BOUNDS`, in every session):

- shared memory off: a Zenoh 1.10 receiver keeps each sending peer's shared-memory pool (16 MiB)
  mapped after that peer has left, about 20 MB more per peer session that sent a message above
  3 KiB; handmap's messages are a few hundred bytes, camera pictures ~20 KiB, so TCP costs nothing;
- `MAX_MESSAGE_BYTES` per message (Zenoh's default is 1 GiB): a larger one is dropped by Zenoh
  before any callback, and the link stays up;
- `MAX_SESSIONS` peer sessions at once (Zenoh's default 1000).

With a Zenoh JSON5 config file (`zenoh_config`), the file is the base (TLS, access control, ...
work as Zenoh documents them); a bound is applied over it where the file leaves Zenoh's default
value, so a value the file sets wins. Then the fields of `SessionConfig` that are set (not None)
are applied.

Congestion control per stream (`StreamQoS`): robot commands BLOCK (a command must never be
dropped silently under load; on loopback BLOCK sustained ~500k msg/s here), glove samples and
robot state DROP (newest wins: a late sample is worth less than the next one, and a blocked
glove would only add latency), metrics DROP at a low priority.
"""

from __future__ import annotations

import json
import socket
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import zenoh

from app.errors import HandmapError
from app.transport.camera_image import MAX_IMAGE_BYTES
from app.validate import check_fields

Session = zenoh.Session  # re-exported: only app/transport imports zenoh
Publisher = zenoh.Publisher

Mode = Literal["peer", "client", "router"]
MODES: tuple[str, ...] = ("peer", "client", "router")
DEFAULT_ENDPOINT = "tcp/127.0.0.1:7447"  # where the listening node of a one-machine setup listens
_DEFAULT_LISTEN: dict[str, tuple[str, ...]] = {
    "peer": ("tcp/127.0.0.1:0",),
    "router": (DEFAULT_ENDPOINT,),
    "client": (),
}
_RETRY = "{period_init_ms: 100, period_max_ms: 1000, period_increase_factor: 2}"
MAX_MESSAGE_BYTES = MAX_IMAGE_BYTES + 64 * 1024  # the largest message, a camera picture, and its header room
MAX_SESSIONS = 64  # peer sessions at once: every node of two hands and their tools, many times over
BOUNDS: dict[str, str] = {  # Zenoh config key -> JSON5 value (see the module docstring)
    "transport/shared_memory/enabled": "false",
    "transport/link/rx/max_message_size": str(MAX_MESSAGE_BYTES),
    "transport/unicast/max_sessions": str(MAX_SESSIONS),
}


class TransportError(HandmapError):
    """A Zenoh session that cannot be configured or opened (names the setting or endpoint)."""


def _value(cfg: zenoh.Config, key: str) -> Any:
    return json.loads(cfg.get_json(key))


def free_tcp_port(host: str = "127.0.0.1") -> int:
    """A TCP port on host that was free a moment ago (for a listen endpoint or a server)."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind((host, 0))
        return int(s.getsockname()[1])


def _endpoints(value: Sequence[str] | None, what: str) -> tuple[str, ...] | None:
    if value is None:
        return None
    if isinstance(value, str):
        raise TransportError(f"{what}: expected a list of endpoints, got the string {value!r}")
    out = tuple(value)
    for e in out:
        proto, sep, address = str(e).partition("/")
        if not (isinstance(e, str) and sep and proto and address):
            raise TransportError(
                f"{what}: {e!r} is not an endpoint; expected <proto>/<address>, e.g. {DEFAULT_ENDPOINT}"
            )
    return out


@dataclass(frozen=True)
class SessionConfig:
    """How a node joins the Zenoh network. None means "the default" (or the config file's value)."""

    mode: Mode | None = None  # peer (default), client (needs connect) or router
    listen: tuple[str, ...] | None = None  # endpoints to listen on; None: see the module docstring
    connect: tuple[str, ...] | None = None  # endpoints to connect to (routers or peers)
    multicast_scouting: bool | None = None  # UDP multicast discovery; None: off
    zenoh_config: Path | None = None  # a Zenoh JSON5 config file, used as the base, never rewritten

    def __post_init__(self) -> None:
        if self.mode is not None and self.mode not in MODES:
            raise TransportError(f"mode {self.mode!r}: expected one of {', '.join(MODES)}")
        object.__setattr__(self, "listen", _endpoints(self.listen, "listen"))
        object.__setattr__(self, "connect", _endpoints(self.connect, "connect"))
        check_fields(self, TransportError)
        if self.zenoh_config is not None:
            return
        if self.mode == "client" and self.listen:
            raise TransportError("a client cannot listen; drop --listen, or use --mode peer or router")
        if self.mode == "client" and not self.connect and not self.multicast_scouting:
            raise TransportError(
                f"a client needs a router or peer to connect to: pass --connect (e.g. {DEFAULT_ENDPOINT})"
            )

    def to_zenoh(self) -> zenoh.Config:
        """The zenoh.Config this describes; raises TransportError naming the bad setting."""
        if self.zenoh_config is not None:
            if not self.zenoh_config.is_file():
                raise TransportError(f"zenoh config {self.zenoh_config}: no such file")
            try:
                cfg = zenoh.Config.from_file(str(self.zenoh_config))
            except zenoh.ZError as e:
                raise TransportError(f"zenoh config {self.zenoh_config}: {e}") from None
            default = zenoh.Config()  # a bound applies where the file left Zenoh's default
            overrides = {k: v for k, v in BOUNDS.items() if _value(cfg, k) == _value(default, k)}
        else:
            cfg = zenoh.Config()
            mode = self.mode or "peer"
            overrides = {
                **BOUNDS,
                "mode": json.dumps(mode),
                "scouting/multicast/enabled": "false",
                "listen/endpoints": json.dumps(list(_DEFAULT_LISTEN[mode])),
                "connect/retry": _RETRY,
            }
        if self.mode is not None:
            overrides["mode"] = json.dumps(self.mode)
        if self.multicast_scouting is not None:
            overrides["scouting/multicast/enabled"] = json.dumps(self.multicast_scouting)
        if self.listen is not None:
            overrides["listen/endpoints"] = json.dumps(list(self.listen))
        if self.connect is not None:
            overrides["connect/endpoints"] = json.dumps(list(self.connect))
        for key, value in overrides.items():
            try:
                cfg.insert_json5(key, value)
            except zenoh.ZError as e:
                raise TransportError(f"zenoh config {key} = {value}: {e}") from None
        return cfg

    def describe(self) -> str:
        """One line for logs: mode, listen and connect endpoints as they will be used."""
        if self.zenoh_config is not None:
            base = f"config file {self.zenoh_config}"
            parts = [
                f"{k}={v}"
                for k, v in (
                    ("mode", self.mode),
                    ("listen", self.listen),
                    ("connect", self.connect),
                )
                if v is not None
            ]
            return base + (" with " + " ".join(parts) if parts else "")
        mode = self.mode or "peer"
        listen = self.listen if self.listen is not None else _DEFAULT_LISTEN[mode]
        connect = self.connect or ()
        return f"mode={mode} listen={','.join(listen) or '-'} connect={','.join(connect) or '-'}"


def open_session(cfg: SessionConfig | None = None) -> zenoh.Session:
    """Open a Zenoh session; close it with `session.close()` (or use it as a context manager).

    A peer whose connect endpoints have no listener yet opens anyway and connects when one
    appears; a client fails at once. Raises TransportError naming the endpoints.
    """
    cfg = cfg or SessionConfig()
    zcfg = cfg.to_zenoh()
    try:
        return zenoh.open(zcfg)
    except zenoh.ZError as e:
        raise TransportError(f"cannot open a Zenoh session ({cfg.describe()}): {e}") from None


# ------------------------------------------------------------------------------------ streams

Congestion = Literal["block", "drop"]
PriorityName = Literal[
    "real_time",
    "interactive_high",
    "interactive_low",
    "data_high",
    "data",
    "data_low",
    "background",
]


@dataclass(frozen=True)
class StreamQoS:
    """Quality of service of one stream's publisher."""

    congestion: Congestion  # block: wait for queue space (never drop); drop: drop when the queue is full
    priority: PriorityName  # Zenoh priority; higher ones overtake lower ones on a congested link
    express: bool  # send at once instead of batching with other messages (lower latency)


GLOVE = StreamQoS("drop", "interactive_high", express=True)  # newest wins; the next sample is 1-10 ms away
GLOVE_CLOSING = StreamQoS("block", "interactive_high", express=True)  # a finite stream's last pose: never dropped
COMMAND = StreamQoS("block", "real_time", express=True)  # never silently dropped
STATE = StreamQoS("drop", "data_high", express=True)  # measured robot joints, newest wins
METRICS = StreamQoS("drop", "data", express=False)  # for dashboards and the bench; batching is fine
CONFIG = StreamQoS("block", "interactive_low", express=True)  # rare puts that must arrive
IMAGE = StreamQoS("drop", "data_low", express=False)  # camera pictures for a dashboard, below every control stream
IMAGE_CLOSING = StreamQoS("block", "data_low", express=True)  # a video file's last picture: never dropped

_CONGESTION = {"block": zenoh.CongestionControl.BLOCK, "drop": zenoh.CongestionControl.DROP}
_PRIORITY = {
    "real_time": zenoh.Priority.REAL_TIME,
    "interactive_high": zenoh.Priority.INTERACTIVE_HIGH,
    "interactive_low": zenoh.Priority.INTERACTIVE_LOW,
    "data_high": zenoh.Priority.DATA_HIGH,
    "data": zenoh.Priority.DATA,
    "data_low": zenoh.Priority.DATA_LOW,
    "background": zenoh.Priority.BACKGROUND,
}


def declare_publisher(session: zenoh.Session, key_expr: str, qos: StreamQoS, *, cdr: bool = False) -> zenoh.Publisher:
    """A publisher of JSON payloads (`application/json`) on key_expr with the stream's QoS; cdr: of ROS 2
    CDR bytes instead, under Zenoh's default encoding (`zenoh/bytes`, as rmw_zenoh sends them).

    Use `publisher.put(payload_bytes)` (`attachment=` bytes rides along); undeclared when the session closes.
    """
    try:
        return session.declare_publisher(
            key_expr,
            encoding=zenoh.Encoding.ZENOH_BYTES if cdr else zenoh.Encoding.APPLICATION_JSON,
            congestion_control=_CONGESTION[qos.congestion],
            priority=_PRIORITY[qos.priority],
            express=qos.express,
        )
    except KeyError as e:
        raise TransportError(f"unknown QoS value {e.args[0]!r} for {key_expr}") from None
    except zenoh.ZError as e:
        raise TransportError(f"cannot declare a publisher on {key_expr!r}: {e}") from None


def put(session: zenoh.Session, key_expr: str, payload: bytes, qos: StreamQoS) -> None:
    """One JSON put without a declared publisher (for rare messages, e.g. a config update)."""
    session.put(
        key_expr,
        payload,
        encoding=zenoh.Encoding.APPLICATION_JSON,
        congestion_control=_CONGESTION[qos.congestion],
        priority=_PRIORITY[qos.priority],
        express=qos.express,
    )


def has_subscribers(publisher: zenoh.Publisher) -> bool:
    """Whether some subscriber matches the publisher's key expression (declarations arrived).

    Note: zenoh-python 1.10's stub types `Publisher.matching_status` as bool, but it returns a
    MatchingStatus object that is always truthy; its `.matching` is the answer.
    """
    status: Any = publisher.matching_status
    return bool(status.matching)


def wait_for_subscribers(publisher: zenoh.Publisher, timeout: float = 5.0) -> bool:
    """Poll `has_subscribers` every 5 ms for up to timeout [s]; True once one matches."""
    deadline = time.monotonic() + timeout
    while not has_subscribers(publisher):
        if time.monotonic() >= deadline:
            return False
        time.sleep(0.005)
    return True
