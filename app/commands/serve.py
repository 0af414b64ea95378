"""`handmap serve`: the dashboard and the mapper, for an external glove and robot (real or
`handmap glove` / `handmap robot`); `--driver` runs the robot here too (`--driver dynamixel
--serial-port /dev/ttyUSB0 --robot leap_hand`: a real hand on this machine). Listens on
tcp/127.0.0.1:7447 by default, where those connect."""

from __future__ import annotations

import argparse
import logging
from dataclasses import replace

from app.commands.dashboard_options import add_stack_arguments, run_stack, stack_config_from_args
from app.commands.mapper_options import models_from_args
from app.commands.robot import add_driver_arguments, add_robot_velocity_argument, driver_options, robot_velocity
from app.robot.node import RobotNodeConfig

log = logging.getLogger("app.commands.serve")


def register(p: argparse.ArgumentParser) -> None:
    """The `serve` options."""
    add_stack_arguments(p)
    add_driver_arguments(p, default=None)
    add_robot_velocity_argument(p, "--robot-max-velocity")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Serve until Ctrl-C / SIGTERM (or --duration)."""
    # external nodes connect to the given endpoint: never move it silently
    config = stack_config_from_args(args, fallback_listen=False)
    if args.driver is not None:  # the robot runs here, e.g. a real hand on this machine's serial port
        driver = driver_options(args, len(config.hand_nodes()))
        robots = [
            RobotNodeConfig(
                robot=models_from_args(args, hand.keys.hand)[1],
                keys=hand.keys,
                allow_mirror=args.allow_mirror,
                max_velocity=robot_velocity(args.robot_max_velocity),
                **driver,
            )
            for hand in config.hand_nodes()
        ]
        hands = tuple(replace(hand, robot=robot) for hand, robot in zip(config.hand_nodes(), robots, strict=True))
        config = replace(config, hands=hands) if config.hands else replace(config, robot=hands[0].robot)
    return run_stack(config, "serve", log, args.duration)
