"""`handmap glove`: publish human joint angles (synthetic motion, CSV replay or keypoints)."""

from __future__ import annotations

import argparse
import logging
from pathlib import Path

from app.commands.running import run_node
from app.glove.motions import MOTIONS
from app.glove.node import GloveConfig, GloveNode
from app.hands.sides import DEFAULT_HUMAN
from app.transport.options import (
    add_ros2_arguments,
    add_session_arguments,
    keys_from_args,
    ros2_config_from_args,
    session_config_from_args,
)
from app.transport.session import DEFAULT_ENDPOINT

log = logging.getLogger("app.commands.glove")


def register(p: argparse.ArgumentParser) -> None:
    """The `glove` options."""
    p.description = __doc__ + f" Connects to {DEFAULT_ENDPOINT} by default (where the mapper listens)."
    p.add_argument(
        "--motion",
        choices=MOTIONS,
        default="pinch_power",
        help="synthetic motion (default: pinch_power)",
    )
    p.add_argument("--rate", type=float, default=100.0, help="publication rate [Hz] (default: 100)")
    p.add_argument("--seed", type=int, default=0, help="seed of the synthetic motion (default: 0)")
    p.add_argument("--replay", type=Path, metavar="FILE.csv", help="replay a trajectory CSV (REFERENCE.md section 8)")
    p.add_argument("--keypoints", type=Path, metavar="FILE.npy", help="(T, 21, 3) MediaPipe keypoints [m]")
    p.add_argument("--keypoints-fps", type=float, default=30.0, help="frame rate of --keypoints (default: 30)")
    p.add_argument("--loop", action="store_true", help="repeat the replay or keypoints instead of stopping")
    p.add_argument("--speed", type=float, default=1.0, help="playback speed, 1 = real time (default: 1)")
    p.add_argument(
        "--duration",
        type=float,
        metavar="S",
        help="stop after S seconds (default: run until Ctrl-C)",
    )
    p.add_argument("--human", help="human hand model (default: human_default, human_default_left for --hand left)")
    p.add_argument("--with-names", action="store_true", help="send the joint names in every message")
    add_session_arguments(p, connect=(DEFAULT_ENDPOINT,))
    add_ros2_arguments(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Publish until the duration is reached, the replay ends, or SIGINT/SIGTERM."""
    config = GloveConfig(
        motion=args.motion,
        rate_hz=args.rate,
        seed=args.seed,
        replay=args.replay,
        keypoints=args.keypoints,
        keypoints_fps=args.keypoints_fps,
        loop=args.loop,
        speed=args.speed,
        duration_s=args.duration,
        human=args.human or DEFAULT_HUMAN[args.hand],
        keys=keys_from_args(args),
        with_names=args.with_names,
        ros2=ros2_config_from_args(args),
    )
    session = session_config_from_args(args)
    log.info("glove: Zenoh %s", session.describe())
    node = GloveNode(config, session)

    def status() -> str:
        s = node.status()
        paused = " (paused)" if s.paused else ""
        return (
            f"glove: {s.published} published, {s.measured_rate_hz:.1f} Hz, seq {s.seq}, "
            f"{s.source} at {s.t_source:.2f} s{paused}"
        )

    run_node(node, status, log)
    s = node.status()
    log.info(
        "glove: stopped after %d messages (last seq %d, %d overruns)",
        s.published,
        s.seq,
        s.overruns,
    )
    return 0
