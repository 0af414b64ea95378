"""`handmap demo`: the whole system: a synthetic glove, the MuJoCo robot and the dashboard on one
Zenoh peer session listening on tcp/127.0.0.1:7447 (a free port if that is taken), and the mapper in
a child process joined to it, so an external glove, robot or monitor can join too. Open the printed
address in a browser."""

from __future__ import annotations

import argparse
import logging
from dataclasses import replace

from app.commands.dashboard_options import add_stack_arguments, run_stack, stack_config_from_args
from app.commands.mapper_options import models_from_args
from app.glove.motions import MOTIONS
from app.glove.node import GloveConfig
from app.robot.node import RobotNodeConfig

log = logging.getLogger("app.commands.demo")


def register(p: argparse.ArgumentParser) -> None:
    """The `demo` options."""
    p.add_argument("--motion", choices=MOTIONS, default="pinch_power", help="demo motion (default: pinch_power)")
    p.add_argument("--rate", type=float, default=100.0, help="glove rate [Hz] (default: 100)")
    p.add_argument("--seed", type=int, default=0, help="seed of the demo motion (default: 0)")
    p.add_argument("--speed", type=float, default=1.0, help="motion speed, 1 = real time (default: 1)")
    p.add_argument("--state-rate", type=float, default=200.0, help="robot/state rate [Hz] (default: 200)")
    add_stack_arguments(p, engaged=True)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Run everything until Ctrl-C / SIGTERM (or --duration)."""
    config = stack_config_from_args(args, fallback_listen=args.listen is None and args.zenoh_config is None)
    keys = config.keys
    human, robot = models_from_args(args)
    ros2 = config.mapper.ros2  # with --ros2 the demo's glove and robot speak ROS 2 as well
    glove = GloveConfig(
        motion=args.motion, rate_hz=args.rate, seed=args.seed, speed=args.speed, human=human, keys=keys, ros2=ros2
    )
    robot_node = RobotNodeConfig(
        robot=robot, keys=keys, state_rate_hz=args.state_rate, allow_mirror=args.allow_mirror, ros2=ros2
    )
    return run_stack(replace(config, glove=glove, robot=robot_node), "demo", log, args.duration)
