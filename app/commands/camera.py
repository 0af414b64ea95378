"""`handmap camera`: track the hand in a camera or a video file (MediaPipe Hands, on the CPU) and publish
its joint angles as a glove does, with the picture for the dashboard."""

from __future__ import annotations

import argparse
import logging
from pathlib import Path

from app.commands.glove_options import add_glove_arguments, glove_fields, glove_session
from app.commands.running import run_node
from app.errors import HandmapError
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
    p.add_argument(
        "--image-rate", type=float, default=10.0, dest="image_rate_hz", metavar="HZ",
        help="pictures to the dashboard per second (default: 10)",
    )  # fmt: skip
    p.add_argument("--image-width", type=int, default=320, metavar="PX", help="width of those pictures (default: 320)")
    add_glove_arguments(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Track and publish until the video ends, or SIGINT/SIGTERM."""
    try:  # OpenCV and mediapipe are imported by this command only: `pip install 'handmap[camera]'`
        from app.camera.node import CameraConfig, CameraNode
    except ModuleNotFoundError as e:
        raise HandmapError(
            f"handmap camera needs mediapipe and OpenCV ({e.name} is not installed): pip install 'handmap[camera]'"
        ) from None
    options = ("video", "device", "calibration_frames", "image_rate_hz", "image_width")  # named as CameraConfig's
    config = CameraConfig(**{name: getattr(args, name) for name in options}, **glove_fields(args))
    node = CameraNode(config, glove_session(args, log))

    def status() -> str:
        s = node.status()
        calibrating = f", calibrating ({s.calibrating} frames to go)" if s.calibrating else ""
        return (
            f"camera: {s.source}: {s.frames} frames, {s.tracked} with a hand, {s.no_hand} without{calibrating}; "
            f"{s.published} published, {s.clipped} angles clipped to the range of motion"
        )

    run_node(node, status, log)
    log.info(status().replace("camera:", "camera: stopped:", 1))
    return 0
