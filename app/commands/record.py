"""`handmap record`: record one hand's streams from Zenoh into an MCAP file until Ctrl-C or --duration.

Records `<prefix>/<hand>/**`: the glove samples, the robot commands and states as ROS 2 JointState and
the mapper's metrics as DiagnosticArray (layout: app/recording/mcap_file.py), then prints what it
recorded. With `--ros2` (and the stack's --ros-* options) the glove samples, commands and states are
recorded from the ROS 2 topics, as a `--ros2` stack sends them.
"""

from __future__ import annotations

import argparse
import logging
import signal
import threading
import time
from pathlib import Path
from types import FrameType

from app.commands.session_options import (
    add_ros2_arguments,
    add_session_arguments,
    keys_from_args,
    ros2_config_from_args,
    session_config_from_args,
)
from app.errors import ConfigError
from app.hands.profile import load_robot, robot_joint_names
from app.hands.sides import DEFAULT_ROBOT
from app.recording.naming import open_new_recording, open_recording
from app.recording.streams import StreamRecorder
from app.transport.session import DEFAULT_ENDPOINT, open_session

log = logging.getLogger("app.commands.record")
POLL_S = 0.1  # how often the loop looks at the duration and the status time (the recorder writes on its own)
STATUS_EVERY_S = 5.0


def register(p: argparse.ArgumentParser) -> None:
    """The `record` options."""
    p.description = __doc__ + f" Connects to {DEFAULT_ENDPOINT} by default (where the demo and serve listen)."
    p.add_argument("-o", "--output", type=Path, help="the MCAP file to write (default: recordings/handmap-<time>.mcap)")
    p.add_argument("--duration", type=float, metavar="S", help="stop after S seconds (default: run until Ctrl-C)")
    p.add_argument(
        "--robot",
        help="the robot whose joints robot/command and robot/state carry (default: fps_hand, fps_hand_left "
        "for --hand left; a profile such as shadow_hand)",
    )
    add_session_arguments(p, connect=(DEFAULT_ENDPOINT,))
    add_ros2_arguments(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Record until the duration has passed or SIGINT/SIGTERM; print the messages per topic."""
    keys = keys_from_args(args)
    ros = ros2_config_from_args(args)
    joints = robot_joint_names(load_robot(args.robot or DEFAULT_ROBOT[args.hand]))
    if args.duration is not None and not args.duration > 0:
        raise ConfigError(f"--duration: a positive number of seconds, got {args.duration}")
    if args.output is None:
        file, path = open_new_recording(Path("recordings"), ".mcap", binary=True)
    else:
        file, path = open_recording(args.output), args.output
    config = session_config_from_args(args)
    stop = threading.Event()

    def on_signal(signum: int, frame: FrameType | None) -> None:
        stop.set()

    # Ctrl-C as SIGTERM: it sets `stop` instead of raising KeyboardInterrupt wherever the main thread is
    # (inside the MCAP writer, under the recorder's lock), so the file is always finished.
    previous = {signum: signal.signal(signum, on_signal) for signum in (signal.SIGINT, signal.SIGTERM)}
    session = open_session(config)
    recorder = StreamRecorder(session, keys, joints, file, ros).start()
    print(f"recording {keys.everything} from {config.describe()} to {path} (Ctrl-C stops)", flush=True)
    t_end = None if args.duration is None else time.monotonic() + args.duration
    last_status = time.monotonic()
    try:
        while not stop.wait(POLL_S) and (t_end is None or time.monotonic() < t_end):
            if time.monotonic() - last_status >= STATUS_EVERY_S:
                last_status = time.monotonic()
                s = recorder.status()
                log.info("record: %d messages (%.1f s) to %s", s.messages, s.seconds, path)
    finally:
        summary = recorder.stop()
        session.close()
        for signum, handler in previous.items():
            signal.signal(signum, handler)
    print(f"recorded {summary.messages} messages over {summary.seconds:.1f} s to {path}:\n{summary.describe()}")
    return 0
