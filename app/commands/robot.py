"""`handmap robot`: the MuJoCo simulated hand as a robot on the network (commands in, state out)."""

from __future__ import annotations

import argparse
import logging

from app.commands.running import run_node
from app.commands.session_options import (
    add_ros2_arguments,
    add_session_arguments,
    keys_from_args,
    ros2_config_from_args,
    session_config_from_args,
)
from app.hands.sides import DEFAULT_ROBOT
from app.robot.node import ROBOT_MAX_VELOCITY, RobotNode, RobotNodeConfig
from app.transport.session import DEFAULT_ENDPOINT

log = logging.getLogger("app.commands.robot")


def register(p: argparse.ArgumentParser) -> None:
    """The `robot` options."""
    p.description = __doc__ + f" Connects to {DEFAULT_ENDPOINT} by default (where the mapper listens)."
    p.add_argument(
        "--robot",
        "--model",  # its name until the robot profiles came; deprecated
        dest="robot",
        help="robot hand: a D-H model, a robot profile (e.g. shadow_hand, allegro_hand; loads its URDF) or an "
        "MJCF file (default: fps_hand, fps_hand_left for --hand left); --model is a deprecated alias",
    )
    p.add_argument(
        "--allow-mirror", action="store_true", help="serve the keys of a glove of the other side than the robot's"
    )
    p.add_argument("--state-rate", type=float, default=200.0, help="robot/state rate [Hz] (default: 200)")
    add_robot_velocity_argument(p)
    add_session_arguments(p, connect=(DEFAULT_ENDPOINT,))
    add_ros2_arguments(p)
    p.set_defaults(func=run)


def add_robot_velocity_argument(p: argparse.ArgumentParser, flag: str = "--max-velocity") -> None:
    """flag: the simulated robot's own joint velocity limit [rad/s] (0: none), read by robot_velocity."""
    p.add_argument(
        flag,
        type=float,
        default=ROBOT_MAX_VELOCITY,
        metavar="RAD_S",
        help="the robot's own joint velocity limit towards any command, whoever sent it, 0: none "
        f"(default: {ROBOT_MAX_VELOCITY:g})",
    )


def robot_velocity(value: float) -> float | None:
    """The RobotNodeConfig.max_velocity of the option's value: 0 is None (no limit)."""
    return value or None


def run(args: argparse.Namespace) -> int:
    """Simulate until SIGINT/SIGTERM, logging a status line every few seconds."""
    config = RobotNodeConfig(
        robot=args.robot or DEFAULT_ROBOT[args.hand],
        keys=keys_from_args(args),
        state_rate_hz=args.state_rate,
        allow_mirror=args.allow_mirror,
        ros2=ros2_config_from_args(args),
        max_velocity=robot_velocity(args.max_velocity),
    )
    session = session_config_from_args(args)
    log.info("robot: Zenoh %s", session.describe())
    node = RobotNode(config, session)

    def status() -> str:
        c, state = node.counters(), node.state()
        error = 0.0 if state is None else float(abs(state.tracking_error).max())
        return (
            f"robot: command seq {c['command_seq']}, {c['commands']['received']} received, "
            f"{c['commands']['rejected']} rejected, {c['clipped_targets']} targets clipped, "
            f"{c['limited_steps']} steps at the velocity limit, "
            f"max tracking error {error:.4f} rad"
        )

    return run_node(node, status, log)
