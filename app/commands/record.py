"""`handmap record`: record one hand's streams from Zenoh into an MCAP file until Ctrl-C or --duration.

Records `<prefix>/<hand>/**`: the glove samples, the robot commands and states as ROS 2 JointState and
the mapper's metrics as DiagnosticArray (layout: app/recording/mcap_file.py), then prints what it
recorded. With `--ros2` (and the stack's --ros-* options) the glove samples, commands and states are
recorded from the ROS 2 topics, as a `--ros2` stack sends them. With `--format lerobot` it records a
task scene's episodes as a LeRobot dataset instead (app/dataset/task_recorder.py).
"""

from __future__ import annotations

import argparse
import logging
import os
import signal
import threading
import time
from collections.abc import Callable
from pathlib import Path
from types import FrameType
from typing import Any

from app.commands.session_options import (
    add_ros2_arguments,
    add_session_arguments,
    keys_from_args,
    ros2_config_from_args,
    session_config_from_args,
)
from app.dataset.lerobot_dataset import LEROBOT_SETUP
from app.errors import ConfigError
from app.hands.profile import load_robot, robot_joint_names
from app.hands.sides import DEFAULT_ROBOT
from app.recording.naming import open_new_recording, open_recording
from app.recording.streams import StreamRecorder
from app.transport.session import DEFAULT_ENDPOINT, Session, open_session

log = logging.getLogger("app.commands.record")
POLL_S = 0.1  # how often the loop looks at the duration and the status time (the recorder writes on its own)
STATUS_EVERY_S = 5.0


FORMATS = ("mcap", "lerobot")


def register(p: argparse.ArgumentParser) -> None:
    """The `record` options."""
    p.description = __doc__ + f" Connects to {DEFAULT_ENDPOINT} by default (where the demo and serve listen)."
    p.add_argument(
        "-o", "--output", type=Path,
        help="the MCAP file to write (default: recordings/handmap-<time>.mcap), or with --format lerobot the "
        "dataset's directory (default: recordings/handmap-<time>; an existing dataset of the same layout gets "
        "the new episodes)",
    )  # fmt: skip
    p.add_argument("--duration", type=float, metavar="S", help="stop after S seconds (default: run until Ctrl-C)")
    p.add_argument(
        "--robot",
        help="the robot whose joints robot/command and robot/state carry (default: fps_hand, fps_hand_left "
        "for --hand left; a profile such as shadow_hand)",
    )
    p.add_argument(
        "--format", choices=FORMATS, default="mcap",
        help="mcap (default): every stream as ROS 2 messages; lerobot: a task scene's episodes (handmap demo "
        "--task) as a LeRobot dataset, with the scene's camera as video (needs the lerobot extra: "
        f"{LEROBOT_SETUP})",
    )  # fmt: skip
    add_dataset_arguments(p, "--format lerobot: ")
    add_session_arguments(p, connect=(DEFAULT_ENDPOINT,))
    add_ros2_arguments(p)
    p.set_defaults(func=run)


def add_dataset_arguments(p: argparse.ArgumentParser, when: str = "") -> None:
    """A LeRobot dataset's --fps and --image-size; when: the help's prefix saying when they apply."""
    p.add_argument("--fps", type=int, default=30, help=f"{when}frames per second (default: 30)")
    p.add_argument("--image-size", default="320x240", metavar="WxH",
                   help=f"{when}the camera's picture (default: 320x240)")  # fmt: skip


def run(args: argparse.Namespace) -> int:
    """Record until the duration has passed or SIGINT/SIGTERM; print what was recorded."""
    if args.duration is not None and not args.duration > 0:
        raise ConfigError(f"--duration: a positive number of seconds, got {args.duration}")
    if args.format == "lerobot":
        return _record_dataset(args)
    keys = keys_from_args(args)
    ros = ros2_config_from_args(args)
    joints = robot_joint_names(load_robot(args.robot or DEFAULT_ROBOT[args.hand]))
    if args.output is None:
        file, path = open_new_recording(Path("recordings"), ".mcap", binary=True)
    else:
        file, path = open_recording(args.output), args.output
    config = session_config_from_args(args)

    def status(recorder: StreamRecorder) -> str:
        s = recorder.status()
        return f"{s.messages} messages ({s.seconds:.1f} s) to {path}"

    summary = _recording(
        args, lambda session: StreamRecorder(session, keys, joints, file, ros).start(), status,
        f"recording {keys.everything} from {config.describe()} to {path} (Ctrl-C stops)",
    )  # fmt: skip
    print(f"recorded {summary.messages} messages over {summary.seconds:.1f} s to {path}:\n{summary.describe()}")
    return 0


def _record_dataset(args: argparse.Namespace) -> int:
    """--format lerobot: the task recorder (app/dataset/task_recorder.py) into a LeRobot dataset."""
    os.environ.setdefault("MUJOCO_GL", "egl")  # offscreen rendering without a display: before mujoco loads
    from app.dataset.lerobot_dataset import DatasetWriter
    from app.dataset.task_recorder import TaskRecorder

    if args.ros2:
        raise ConfigError("--format lerobot reads handmap's own keys (robot/state carries the task); drop --ros2")
    width, height = image_size(args.image_size)
    keys = keys_from_args(args)
    robot = args.robot or DEFAULT_ROBOT[args.hand]
    root = args.output or Path("recordings") / time.strftime("handmap-%Y%m%d-%H%M%S")
    writer = DatasetWriter(root, robot_joint_names(load_robot(robot)), Path(robot).stem, args.fps, width, height)
    config = session_config_from_args(args)

    def status(recorder: TaskRecorder) -> str:
        s = recorder.snapshot()
        render = f", render {max(s.render_ms):.1f} ms max" if s.render_ms else ""
        return f"{s.episodes_saved} episodes, {s.frames} frames{render} in {root}"

    summary = _recording(
        args, lambda session: TaskRecorder(session, keys, robot, writer).start(), status,
        f"recording the task episodes of {keys.base} from {config.describe()} into {root} at {args.fps} fps "
        "(episodes are kept from start to stop; Ctrl-C stops)",
    )  # fmt: skip
    print(f"recorded {summary.frames} frames; the dataset {root} holds {summary.episodes_saved} episodes "
          f"({summary.episodes_dropped} reset before they stopped, not kept)")  # fmt: skip
    return 0


def image_size(text: str) -> tuple[int, int]:
    try:
        width, height = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise ConfigError(f"--image-size: WIDTHxHEIGHT in pixels, e.g. 320x240; got {text!r}") from None
    if not (16 <= width <= 1920 and 16 <= height <= 1080):
        raise ConfigError(f"--image-size: 16x16 to 1920x1080 pixels, got {text!r}")
    return width, height


def _recording(
    args: argparse.Namespace, start: Callable[[Session], Any], status: Callable[[Any], str], intro: str
) -> Any:
    """Open the session, start(session) the recorder, print intro, then wait until SIGINT/SIGTERM or
    --duration, logging status(recorder) every STATUS_EVERY_S; returns what the recorder's stop() returns.

    Ctrl-C as SIGTERM: it sets `stop` instead of raising KeyboardInterrupt wherever the main thread is
    (inside a writer, under a recorder's lock), so the file is always finished."""
    stop = threading.Event()

    def on_signal(signum: int, frame: FrameType | None) -> None:
        stop.set()

    previous = {signum: signal.signal(signum, on_signal) for signum in (signal.SIGINT, signal.SIGTERM)}
    session = open_session(session_config_from_args(args))
    try:
        recorder = start(session)
        print(intro, flush=True)
        t_end = None if args.duration is None else time.monotonic() + args.duration
        last_status = time.monotonic()
        try:
            while not stop.wait(POLL_S) and (t_end is None or time.monotonic() < t_end):
                if time.monotonic() - last_status >= STATUS_EVERY_S:
                    last_status = time.monotonic()
                    log.info("record: %s", status(recorder))
        finally:
            summary = recorder.stop()
    finally:
        session.close()
        for signum, handler in previous.items():
            signal.signal(signum, handler)
    return summary
