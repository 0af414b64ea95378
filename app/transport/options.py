"""The Zenoh command-line options every node shares: --mode, --listen, --connect, --zenoh-config,
--multicast-scouting, --prefix, --hand.

    add_session_arguments(parser, connect=(DEFAULT_ENDPOINT,))   # the node's defaults
    cfg = session_config_from_args(args); keys = keys_from_args(args)

Resolution, in this order:
1. `--zenoh-config FILE`: the file is the base; only the options given on the command line are
   applied over it (the node's default endpoints are not).
2. Neither `--listen` nor `--connect` given: the node's defaults (`listen=`, `connect=` of
   `add_session_arguments`). A one-machine setup has one node listen on tcp/127.0.0.1:7447 and the
   others connect there; peers then mesh through gossip on loopback.
3. Otherwise exactly the endpoints given (`--listen` alone means connect to nothing, and the
   reverse), so a command line never mixes with hidden defaults.
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from pathlib import Path

from app.hands.model import SIDES
from app.transport.keys import Keys
from app.transport.session import DEFAULT_ENDPOINT, MODES, SessionConfig

_DEFAULTS = "_session_defaults"


def _split(values: list[str] | None) -> tuple[str, ...] | None:
    if values is None:
        return None
    return tuple(e.strip() for v in values for e in v.split(",") if e.strip())


def add_session_arguments(
    parser: argparse.ArgumentParser,
    *,
    listen: Sequence[str] = (),
    connect: Sequence[str] = (),
) -> None:
    """Add the session and key options to parser; listen/connect: this node's default endpoints."""
    group = parser.add_argument_group("Zenoh session")
    group.add_argument(
        "--mode",
        choices=MODES,
        default=None,
        help="Zenoh mode (default: peer; client needs --connect; router routes for others)",
    )
    group.add_argument(
        "--listen",
        action="append",
        metavar="ENDPOINT",
        help=f"endpoint to listen on, repeatable or comma-separated, e.g. {DEFAULT_ENDPOINT} "
        f"(default: {', '.join(listen) or 'tcp/127.0.0.1:0 for a peer'})",
    )
    group.add_argument(
        "--connect",
        action="append",
        metavar="ENDPOINT",
        help=f"endpoint to connect to, repeatable or comma-separated (default: {', '.join(connect) or 'none'})",
    )
    group.add_argument(
        "--multicast-scouting",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="discover peers by UDP multicast (default: off)",
    )
    group.add_argument(
        "--zenoh-config",
        type=Path,
        metavar="FILE.json5",
        help="a Zenoh JSON5 config file (TLS, access control, ...), used untouched as the base",
    )
    group.add_argument(
        "--prefix",
        default="handmap",
        help="first chunk(s) of every key expression (default: handmap)",
    )
    group.add_argument(
        "--hand",
        choices=SIDES,
        default="right",
        help="the glove's side, the hand id in the key expressions: <prefix>/<hand>/... (default: right)",
    )
    parser.set_defaults(**{_DEFAULTS: (tuple(listen), tuple(connect))})


def session_config_from_args(args: argparse.Namespace) -> SessionConfig:
    """The SessionConfig the parsed options describe (resolution rules in the module docstring)."""
    listen, connect = _split(args.listen), _split(args.connect)
    default_listen, default_connect = getattr(args, _DEFAULTS, ((), ()))
    if args.zenoh_config is None and listen is None and connect is None:
        listen = default_listen or None  # None: SessionConfig's loopback default for the mode
        connect = default_connect
    return SessionConfig(
        mode=args.mode,
        listen=listen,
        connect=connect,
        multicast_scouting=args.multicast_scouting,
        zenoh_config=args.zenoh_config,
    )


def keys_from_args(args: argparse.Namespace) -> Keys:
    """Keys(prefix, hand) from the parsed options."""
    return Keys(args.prefix, args.hand)
