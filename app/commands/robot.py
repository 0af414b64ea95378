"""`handmap robot`: the MuJoCo simulated hand as a robot on the network (commands in, state out)."""

from __future__ import annotations

import argparse
import logging
import signal
import threading
from types import FrameType

from app.robot.node import RobotNode, RobotNodeConfig
from app.transport.options import add_session_arguments, keys_from_args, session_config_from_args
from app.transport.session import DEFAULT_ENDPOINT

log = logging.getLogger("app.commands.robot")
STATUS_EVERY_S = 5.0


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the `robot` subcommand."""
    p = subparsers.add_parser(
        "robot",
        help="simulate the robot hand in MuJoCo: subscribe to robot/command, publish robot/state",
        description=__doc__ + f" Connects to {DEFAULT_ENDPOINT} by default (where the mapper listens).",
    )
    p.add_argument("--model", default="seed_robot", help="hand model or MJCF file (default: seed_robot)")
    p.add_argument("--state-rate", type=float, default=200.0, help="robot/state rate [Hz] (default: 200)")
    add_session_arguments(p, connect=(DEFAULT_ENDPOINT,))
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Simulate until SIGINT/SIGTERM, logging a status line every few seconds."""
    config = RobotNodeConfig(model=args.model, keys=keys_from_args(args), state_rate_hz=args.state_rate)
    session = session_config_from_args(args)
    log.info("robot: Zenoh %s", session.describe())
    node = RobotNode(config, session)
    stop = threading.Event()

    def on_signal(signum: int, frame: FrameType | None) -> None:
        stop.set()

    previous = signal.signal(signal.SIGTERM, on_signal)
    node.start()
    try:
        while not stop.wait(STATUS_EVERY_S):
            c, state = node.counters(), node.state()
            error = 0.0 if state is None else float(abs(state.tracking_error).max())
            log.info(
                "robot: command seq %d, %d received, %d rejected, %d targets clipped, max tracking error %.4f rad",
                c["command_seq"], c["commands"]["received"], c["commands"]["rejected"], c["clipped_targets"], error,
            )  # fmt: skip
    except KeyboardInterrupt:
        pass
    finally:
        node.stop()
        signal.signal(signal.SIGTERM, previous)
    return 0
