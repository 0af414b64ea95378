"""`handmap demo`: the whole system: a synthetic glove, the MuJoCo robot and the dashboard on one
Zenoh peer session listening on tcp/127.0.0.1:7447 (a free port if that is taken), and the mapper in
a child process joined to it, so an external glove, robot or monitor can join too. Open the printed
address in a browser.

With `--hands left,right` every hand gets its glove, robot and mapper process, on its own keys.
`--hands-motion mirrored` (the default) has both gloves play the same motion with the same seed: the 20
canonical angles mean the same on either hand, so the robot hands move as mirror images of each
other. `independent` gives the left glove the next seed and starts it half a motion period later
(a seeded motion without a period, `random`, differs by its random seed alone), so the hands differ."""

from __future__ import annotations

import argparse
import logging
from dataclasses import replace
from typing import Any

from app.commands.dashboard_options import add_stack_arguments, run_stack, stack_config_from_args
from app.commands.mapper_options import models_from_args
from app.commands.robot import add_driver_arguments, add_robot_velocity_argument, driver_options, robot_velocity
from app.glove.motions import MOTIONS, make_motion
from app.glove.node import GloveConfig
from app.robot.node import RobotNodeConfig
from app.ros2.participant import RosConfig
from app.stack import HandNodes

HANDS_MOTIONS = ("mirrored", "independent")  # how the demo gloves of two hands move

log = logging.getLogger("app.commands.demo")


def register(p: argparse.ArgumentParser) -> None:
    """The `demo` options."""
    p.add_argument("--motion", choices=MOTIONS, default="pinch_power", help="demo motion (default: pinch_power)")
    p.add_argument("--rate", type=float, default=100.0, help="glove rate [Hz] (default: 100)")
    p.add_argument("--seed", type=int, default=0, help="seed of the demo motion (default: 0)")
    p.add_argument("--speed", type=float, default=1.0, help="motion speed, 1 = real time (default: 1)")
    p.add_argument("--state-rate", type=float, default=200.0, help="robot/state rate [Hz] (default: 200)")
    add_robot_velocity_argument(p, "--robot-max-velocity")
    add_driver_arguments(p)
    p.add_argument(
        "--hands-motion",
        choices=HANDS_MOTIONS,
        default=HANDS_MOTIONS[0],
        help="with --hands: mirrored (default): both gloves play the same angles, the robots move as mirror "
        "images; independent: the left glove plays the next seed, half a period later",
    )
    add_stack_arguments(p, engaged=True)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Run everything until Ctrl-C / SIGTERM (or --duration)."""
    config = stack_config_from_args(args, fallback_listen=args.listen is None and args.zenoh_config is None)
    driver = driver_options(args, len(config.hand_nodes()))
    independent = args.hands_motion == "independent" and len(config.hand_nodes()) > 1  # one hand plays as ever
    hands = tuple(with_demo_nodes(args, hand, config.mapper.ros2, independent, driver) for hand in config.hand_nodes())
    if config.hands:
        config = replace(config, hands=hands)
    else:
        config = replace(config, glove=hands[0].glove, robot=hands[0].robot)
    return run_stack(config, "demo", log, args.duration)


def with_demo_nodes(
    args: argparse.Namespace, hand: HandNodes, ros2: RosConfig | None, independent: bool, driver: dict[str, Any]
) -> HandNodes:
    """hand with its demo glove and robot (with --ros2 they speak ROS 2 as well); independent: a left
    glove plays the next seed, half a period later; driver: the robot's driver options (driver_options)."""
    keys = hand.keys
    human, robot = models_from_args(args, keys.hand)
    seed, start_s = args.seed, 0.0
    if independent and keys.hand == "left":
        period = make_motion(args.motion).period
        seed, start_s = args.seed + 1, 0.0 if period is None else period / 2
    glove = None if args.xr else GloveConfig(  # --xr: the headset's hands instead
        motion=args.motion, rate_hz=args.rate, seed=seed, speed=args.speed, start_s=start_s, human=human, keys=keys,
        ros2=ros2,
    )  # fmt: skip
    robot_node = RobotNodeConfig(
        robot=robot, keys=keys, state_rate_hz=args.state_rate, allow_mirror=args.allow_mirror, ros2=ros2,
        max_velocity=robot_velocity(args.robot_max_velocity), **driver,
    )  # fmt: skip
    return replace(hand, glove=glove, robot=robot_node)
