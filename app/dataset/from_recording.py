"""An MCAP recording of a task scene -> a LeRobot dataset (`handmap recording lerobot FILE -o DIR`).

A recording made while the robot ran a task scene (`handmap record`, or the dashboard's Record as
MCAP, with the robot on `--task`) holds its robot states whole on `robot/task` and the operator's
angles on the glove topic (app/recording/mcap_file.py). The conversion plays them through the live
recorder's `EpisodeSampler` (app/dataset/task_recorder.py) on the recording's own clock: every 1/fps
seconds from the first task state to the last, the newest state and the newest glove sample received
by then (MCAP log times). So the dataset holds what `handmap record --format lerobot` would have
written live from the same streams: the episodes that started and stopped inside the recording, and
nothing of one that was running when it began or ended.
"""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np
import orjson

from app.dataset.lerobot_dataset import DatasetWriter
from app.dataset.task_recorder import EpisodeSampler, TaskRecordingStatus
from app.errors import TrajectoryFileError
from app.recording.mcap_file import TASK, read_recording
from app.transport.codec import DecodeError, JointMessage, decoder_for

log = logging.getLogger("app.dataset")


def convert_recording(path: Path, robot: str, writer: DatasetWriter) -> TaskRecordingStatus:
    """Write the task episodes of the MCAP file at path into writer (closed at the end); robot: the
    recorded robot's name or path. Raises TrajectoryFileError naming what the file lacks."""
    recording = read_recording(path)
    if not recording.task_states:
        raise TrajectoryFileError(f"{path}: no task states ({TASK}): record while the robot runs a task scene "
                                  f"(handmap demo --task cube) to make a dataset of its episodes")  # fmt: skip
    glove = recording.glove()
    decode = decoder_for(writer.robot_joints, robot_state=True)
    states: list[tuple[int, JointMessage]] = []
    for i, (log_ns, obj) in enumerate(recording.task_states):
        try:
            states.append((log_ns, decode(orjson.dumps(obj))))
        except DecodeError as e:
            raise TrajectoryFileError(
                f"{path}: {TASK} message {i + 1}: {e} (was {robot} the robot recorded?)"
            ) from None
    order = np.argsort(glove.log_ns, kind="stable")
    glove_ns, glove_position = glove.log_ns[order], glove.position[order]
    sampler = EpisodeSampler(robot, writer, f"{path}: {TASK}")
    period_ns = round(1e9 / writer.fps)
    at = 0  # the newest state received by t
    try:
        for t in range(states[0][0], states[-1][0] + 1, period_ns):
            while at + 1 < len(states) and states[at + 1][0] <= t:
                at += 1
            g = int(np.searchsorted(glove_ns, t, side="right")) - 1
            sampler.sample(states[at][1], (t - states[at][0]) / 1e9, glove_position[g] if g >= 0 else None)
    finally:
        writer.close()
    status = sampler.snapshot()
    log.info("%s: %d episodes, %d frames written to %s", path, status.episodes_saved, status.frames, writer.root)
    return status
