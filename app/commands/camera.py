"""`handmap camera`: track the hand in a camera or a video file (MediaPipe Hands, on the CPU) and publish
its joint angles as a glove does, with the picture for the dashboard."""

from __future__ import annotations

import argparse
import logging
from pathlib import Path

from app.commands.running import run_node
from app.errors import HandmapError
from app.hands.sides import DEFAULT_HUMAN
from app.transport.options import add_session_arguments, keys_from_args, session_config_from_args
from app.transport.session import DEFAULT_ENDPOINT

log = logging.getLogger("app.commands.camera")


def register(p: argparse.ArgumentParser) -> None:
    """The `camera` options."""
    p.description = __doc__ + f" Connects to {DEFAULT_ENDPOINT} by default (where the mapper listens)."
    source = p.add_mutually_exclusive_group(required=True)
    source.add_argument("--device", type=int, metavar="N", help="camera index N (/dev/videoN)")
    source.add_argument("--video", type=Path, metavar="FILE", help="a video file instead of a camera (.mp4, .avi, ...)")
    p.add_argument(
        "--calibration-frames",
        type=int,
        default=10,
        metavar="N",
        help="the first N frames with a hand show the open, flat hand: their angles are zero (default: 10)",
    )
    p.add_argument("--image-rate", type=float, default=10.0, help="pictures to the dashboard per second (default: 10)")
    p.add_argument("--image-width", type=int, default=320, help="width of those pictures [px] (default: 320)")
    p.add_argument("--human", help="human hand model (default: human_default, human_default_left for --hand left)")
    p.add_argument("--with-names", action="store_true", help="send the joint names in every message")
    add_session_arguments(p, connect=(DEFAULT_ENDPOINT,))
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Track and publish until the video ends, or SIGINT/SIGTERM."""
    try:  # OpenCV and mediapipe are imported by this command only: `pip install 'handmap[camera]'`
        from app.camera.node import CameraConfig, CameraNode
    except ModuleNotFoundError as e:
        raise HandmapError(
            f"handmap camera needs mediapipe and OpenCV ({e.name} is not installed): pip install 'handmap[camera]'"
        ) from None
    config = CameraConfig(
        video=args.video,
        device=args.device,
        calibration_frames=args.calibration_frames,
        image_rate_hz=args.image_rate,
        image_width=args.image_width,
        human=args.human or DEFAULT_HUMAN[args.hand],
        keys=keys_from_args(args),
        with_names=args.with_names,
    )
    session = session_config_from_args(args)
    log.info("camera: Zenoh %s", session.describe())
    node = CameraNode(config, session)

    def status() -> str:
        s = node.status()
        calibrating = f", calibrating ({s.calibrating} frames to go)" if s.calibrating else ""
        return (
            f"camera: {s.source}: {s.frames} frames, {s.tracked} with a hand, {s.no_hand} without{calibrating}; "
            f"{s.published} published"
        )

    run_node(node, status, log)
    log.info(status().replace("camera:", "camera: stopped:", 1))
    return 0
