"""`handmap recording`: work on recorded MCAP files. `repair FILE` writes a complete copy of a recording
cut short by a crash (no summary: `mcap`'s indexed reader and `ros2 bag` refuse it) from every complete
record, next to it as FILE-repaired.mcap by default; the original is never changed. `lerobot FILE`
makes a LeRobot dataset of the task episodes in a recording of a task scene (app/dataset/from_recording.py;
needs the lerobot extra, as `handmap record --format lerobot`).
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path

from app.commands.record import add_dataset_arguments, image_size
from app.hands.profile import load_robot, robot_joint_names
from app.hands.sides import DEFAULT_ROBOT
from app.recording.naming import open_recording
from app.recording.repair import repair


def register(p: argparse.ArgumentParser) -> None:
    """The `recording` subcommands."""
    sub = p.add_subparsers(dest="action", required=True, metavar="ACTION")
    r = sub.add_parser("repair", help="write a complete copy of an MCAP file cut short by a crash")
    r.add_argument("file", type=Path, help="the MCAP file to read (not changed)")
    r.add_argument("-o", "--output", type=Path, help="the new file to write (default: FILE-repaired.mcap beside it)")
    r.set_defaults(func=run_repair)
    d = sub.add_parser("lerobot", help="make a LeRobot dataset of the task episodes in an MCAP recording")
    d.add_argument("file", type=Path, help="the MCAP file, recorded while the robot ran a task scene (--task)")
    d.add_argument("-o", "--output", type=Path, help="the dataset's folder (default: FILE-lerobot beside it)")
    d.add_argument("--robot", help=f"the robot recorded (default: {DEFAULT_ROBOT['right']}, the demo's)")
    add_dataset_arguments(d)
    d.set_defaults(func=run_lerobot)


def run_repair(args: argparse.Namespace) -> int:
    """Repair args.file into args.output (a new file); print what was kept and what was left out."""
    target = args.output or args.file.with_name(f"{args.file.stem}-repaired.mcap")
    report = repair(args.file, open_recording(target), target)
    print(report.describe())
    return 0


def run_lerobot(args: argparse.Namespace) -> int:
    """Convert args.file into the dataset args.output; print what it holds."""
    os.environ.setdefault("MUJOCO_GL", "egl")  # offscreen rendering without a display: before mujoco loads
    from app.dataset.from_recording import convert_recording
    from app.dataset.lerobot_dataset import DatasetWriter

    width, height = image_size(args.image_size)
    robot = args.robot or DEFAULT_ROBOT["right"]
    root = args.output or args.file.with_name(f"{args.file.stem}-lerobot")
    writer = DatasetWriter(root, robot_joint_names(load_robot(robot)), Path(robot).stem, args.fps, width, height)
    status = convert_recording(args.file, robot, writer)
    print(f"the dataset {root} holds {status.episodes_saved} episodes ({status.frames} frames written from "
          f"{args.file}; {status.episodes_dropped} reset before they stopped, not kept)")  # fmt: skip
    return 0
