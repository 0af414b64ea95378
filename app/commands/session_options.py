"""The Zenoh command-line options every node shares: --mode, --listen, --connect, --zenoh-config,
--multicast-scouting, --prefix, --hand; and the ROS 2 group of the nodes that speak it (--ros2, ...).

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
import os
from collections.abc import Sequence
from pathlib import Path

from app.hands.model import SIDES
from app.ros2.participant import HAND, HAND_ID, RosConfig
from app.ros2.rmw_zenoh import RosNameError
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
    hand: bool = True,
) -> None:
    """Add the session and key options to parser; listen/connect: this node's default endpoints;
    hand: whether the node serves one hand (--hand; `handmap xr` serves both)."""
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
    if hand:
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


# ------------------------------------------------------------------------------------ ROS 2


def add_ros2_arguments(parser: argparse.ArgumentParser) -> None:
    """Add --ros2 and its domain, namespace and topic options (defaults: RosConfig's; the domain: $ROS_DOMAIN_ID)."""
    d = RosConfig()
    group = parser.add_argument_group("ROS 2 (rmw_zenoh, no ROS install needed)")
    group.add_argument(
        "--ros2",
        action="store_true",
        help="join the ROS 2 graph on this Zenoh network as rmw_zenoh does (app/MANUAL.md, 'With ROS 2')",
    )
    group.add_argument(
        "--ros-domain-id",
        type=int,
        metavar="N",
        help="ROS_DOMAIN_ID to join, 0..232 (default: $ROS_DOMAIN_ID, else 0)",
    )
    group.add_argument("--ros-namespace", default=d.namespace, metavar="NS", help="namespace of the nodes (default: /)")
    topics = [  # flag, default, what
        ("--ros-glove-topic", d.glove_topic, "glove input, JointState of the 20 canonical joints"),
        ("--ros-command-topic", d.command_topic, "robot command, JointState of the robot's joints"),
        ("--ros-array-topic", d.array_topic, "also the command as Float64MultiArray (forward_position_controller)"),
        ("--ros-state-topic", d.state_topic, "measured robot joints, JointState"),
    ]
    for flag, default, what in topics:
        shown = default.replace("%", "%%") or "off"
        group.add_argument(
            flag,
            default=default,
            metavar="TOPIC",
            help=f"{what} (default: {shown}; {HAND}: --hand, {HAND_ID}: rh or lh)",
        )
    group.add_argument(
        "--ros-glove-profile",
        default="",
        metavar="PROFILE",
        help="the glove topic names this glove profile's channels (e.g. manus, senseglove_dk1; default: the "
        "20 canonical joints)",
    )
    group.add_argument("--ros-glove-calibration", type=Path, metavar="FILE", help="that profile's calibration")


def ros_domain_from_args(args: argparse.Namespace) -> int:
    """--ros-domain-id, else $ROS_DOMAIN_ID, else 0; raises RosNameError for an environment value that is no number."""
    if getattr(args, "ros_domain_id", None) is not None:
        return int(args.ros_domain_id)
    text = os.environ.get("ROS_DOMAIN_ID", "").strip() or "0"
    if not text.isdigit():
        raise RosNameError(f"ROS_DOMAIN_ID={text!r}: expected a domain id 0..232, or pass --ros-domain-id")
    return int(text)


def ros2_config_from_args(args: argparse.Namespace) -> RosConfig | None:
    """The RosConfig of the options, None without --ros2; raises RosNameError naming a bad value."""
    if not args.ros2:
        return None
    return RosConfig(
        domain_id=ros_domain_from_args(args),
        namespace=args.ros_namespace,
        glove_topic=args.ros_glove_topic,
        command_topic=args.ros_command_topic,
        array_topic=args.ros_array_topic,
        state_topic=args.ros_state_topic,
        glove_profile=args.ros_glove_profile,
        glove_calibration=args.ros_glove_calibration,
    )
