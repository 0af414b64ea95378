"""Recording a session, as MCAP (the default) or CSV, which `handmap map` and `--replay` read back, or
a task scene's episodes as a LeRobot dataset.

MCAP (`start("mcap")`): the hand's Zenoh streams as they arrive on the dashboard's session, glove
samples, commands, robot states and the mapper's metrics (app/recording/streams.py; layout in
app/recording/mcap_file.py). CSV (`start("csv")`): every mapper cycle as one row. LeRobot
(`start("lerobot")`, a robot in a task scene only): a `handmap record --format lerobot` child
process writes the episodes into a dataset folder (app/dashboard/dataset_recording.py).

CSV columns (REFERENCE.md section 8 plus extras, which the trajectory reader ignores):
`t` [s] from the first recorded glove sample (its glove stamp), the 20 canonical joints = the
human angles as received [deg], `robot_<joint>` = the command published [deg] and `k_<joint>` for
each robot command joint under its own name, in the robot's command order (the canonical 20 for a
D-H hand, e.g. `robot_FFJ3` for the Shadow hand), `D`, `D_k1` (weighted by the mapper's weights),
`D_uniform`, `D_k1_uniform` (every point weighing 1), then `seq`, `stamp` (the glove's time.time()
[s]), `cycle_us`, `latency_us`, `iterations`, `evaluations`, `clipped`: all numbers.

Threading: `on_cycle` is a mapper listener (loop thread): it only appends to a deque, and the MCAP
recorder's Zenoh callback only queues. `flush` (the dashboard thread, every tick) writes the CSV
rows pending, the MCAP recorder its own streams on its thread; `start`/`stop` may be called from
any thread (GUI callbacks). One lock guards the file.
"""

from __future__ import annotations

import csv
import logging
import threading
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any

import numpy as np

from app.dashboard.assets import DashboardError
from app.dashboard.dataset_recording import DatasetRecording
from app.hands.model import HandModel
from app.hands.profile import RobotProfile
from app.joints import JOINT_NAMES
from app.mapping.node import Cycle
from app.recording.naming import open_new_recording
from app.recording.streams import RecordingSummary, StreamRecorder
from app.ros2.participant import RosConfig
from app.transport.keys import Keys

log = logging.getLogger("app.dashboard")

EXTRA_COLUMNS = ("seq", "stamp", "cycle_us", "latency_us", "iterations", "evaluations", "clipped")
MAX_PENDING = 100_000  # cycles held between flushes before the oldest are dropped (and counted)
FORMATS = ("mcap", "csv", "lerobot")  # what Record writes; the first is the default


def recording_columns(robot_joints: Sequence[str]) -> tuple[str, ...]:
    """The header of a recording of a robot with these command joints (in command order)."""
    return (
        "t",
        *JOINT_NAMES,
        *(f"robot_{n}" for n in robot_joints),
        *(f"k_{n}" for n in robot_joints),
        "D",
        "D_k1",
        "D_uniform",
        "D_k1_uniform",
        *EXTRA_COLUMNS,
    )


def recording_text(recording: Recording) -> str:
    """The status panel's words for a running recording, e.g. "handmap-....mcap (1200 messages)"."""
    note = f", {recording.note}" if recording.note else ""
    return f"{recording.path.name} ({recording.rows} {recording.unit}{note})"


@dataclass(frozen=True)
class Recording:
    """A finished (or running) recording."""

    path: Path  # the file (CSV, MCAP) or the dataset's folder (LeRobot)
    rows: int  # rows (CSV), messages (MCAP) or episodes (LeRobot) written
    seconds: float  # span of t (CSV) or of the receive times (MCAP), time since the start (LeRobot) [s]
    skipped: int  # not written: a CSV cycle whose glove stamp is not after the previous one, an MCAP message
    # that did not decode, or an overflow
    unit: str = "rows"  # what `rows` counts: "rows", "messages" or "episodes"
    note: str = ""  # what else there is to say (LeRobot: starting, recording, frames, or why it ended)


class Recorder:
    """Writes an MCAP or a CSV file between start() and stop()."""

    def __init__(
        self,
        directory: Path | str,
        robot_joints: Sequence[str],
        session: Any = None,
        keys: Keys | None = None,
        ros: RosConfig | None = None,
        dataset: tuple[HandModel | RobotProfile, str, Callable[[], bool]] | None = None,
    ) -> None:
        """robot_joints: the robot's command joints, in command order (RemoteMapper.robot_joints);
        session, keys: the Zenoh session and the hand an MCAP recording subscribes to (None: CSV only);
        ros: the stack's ROS 2 topics, where an MCAP recording takes the glove samples, commands and
        states from (None: the JSON keys); dataset: for LeRobot recordings, the robot, the dashboard's
        Zenoh endpoint and whether the robot runs a task scene now (None: no LeRobot recording)."""
        self.directory = Path(directory)
        self.robot_joints = tuple(robot_joints)
        self.session, self.keys, self.ros, self.dataset = session, keys, ros, dataset
        self.columns = recording_columns(robot_joints)
        self._stream: StreamRecorder | None = None  # while recording MCAP
        self._child: DatasetRecording | None = None  # while recording a LeRobot dataset
        self._lock = threading.Lock()
        self._pending: deque[Cycle] = deque(maxlen=MAX_PENDING)
        self._active = False
        self._file: IO[str] | None = None
        self._writer: Any = None  # a csv writer while recording
        self._path: Path | None = None
        self._t0: float | None = None
        self._last_t = -np.inf
        self._rows = 0
        self._skipped = 0
        self._overflow = 0  # cycles dropped because MAX_PENDING were waiting for a flush

    @property
    def recording(self) -> bool:
        return self._active

    def start(self, format: str = FORMATS[0]) -> Path:
        """Open a new file <directory>/handmap-YYYYmmdd-HHMMSS.mcap (or .csv; -2, -3, ... within one
        second) and record from now on. The name is always the recorder's own: no caller picks a path."""
        if format not in FORMATS:
            raise DashboardError(f"unknown recording format {format!r}; choose {' or '.join(FORMATS)}")
        keys = self.keys
        if format == "mcap" and (self.session is None or keys is None):
            raise DashboardError("MCAP recording needs the dashboard's Zenoh session; choose csv")
        with self._lock:
            if self._active:
                raise DashboardError(f"already recording to {self._path}; stop it first")
            if format == "lerobot":
                return self._start_dataset()
            fh, target = open_new_recording(self.directory, f".{format}", binary=format == "mcap")
            if keys is not None and format == "mcap":
                self._stream = StreamRecorder(self.session, keys, self.robot_joints, fh, self.ros).start()
                self._path, self._active = target, True
                log.info("dashboard: recording to %s", target)
                return target
            self._file, self._path = fh, target
            self._writer = csv.writer(fh)
            self._writer.writerow(self.columns)
            self._t0, self._last_t = None, -np.inf
            self._rows = self._skipped = 0
            self._pending.clear()
            self._overflow = 0
            self._active = True
        log.info("dashboard: recording to %s", target)
        return target

    def _start_dataset(self) -> Path:
        if self.dataset is None or self.keys is None:
            raise DashboardError("this dashboard records no LeRobot datasets (no Zenoh session); choose mcap or csv")
        robot, endpoint, runs_task = self.dataset
        if not runs_task():
            raise DashboardError("a LeRobot dataset records a task scene's episodes, and this robot runs no task: "
                                 "start it with --task cube (or cylinder, sphere, pinch); or record MCAP")  # fmt: skip
        self._child = DatasetRecording(self.directory, self.keys, robot, endpoint)
        self._path, self._active = self._child.root, True
        return self._child.root

    def on_cycle(self, cycle: Cycle) -> None:
        """Mapper listener: queue the cycle while recording CSV (cheap)."""
        if self._active and self._stream is None:
            if len(self._pending) == MAX_PENDING:
                self._overflow += 1
            self._pending.append(cycle)

    def flush(self) -> None:
        """Write the CSV rows queued (the dashboard thread calls this every tick; an MCAP recording
        writes on its own thread)."""
        with self._lock:
            if self._stream is None:
                self._write_pending()

    def _write_pending(self) -> None:
        writer = self._writer
        if writer is None:
            self._pending.clear()
            return
        rows = []
        while self._pending:
            c = self._pending.popleft()
            if self._t0 is None:
                self._t0 = c.glove_stamp
            t = c.glove_stamp - self._t0
            if not t > self._last_t:
                self._skipped += 1
                continue
            self._last_t = t
            r = c.result
            command = np.full(len(r.k), np.nan) if c.command is None else np.degrees(c.command)  # nan: none yet
            values = np.concatenate(
                [[t], np.degrees(c.theta_h), command, r.k, [r.D, r.D_k1, r.D_uniform, r.D_k1_uniform]]
            )
            extra = (
                c.seq,
                f"{c.glove_stamp:.6f}",
                f"{1e6 * r.elapsed_s:.1f}",
                f"{1e6 * c.latency_s:.1f}",
                r.iterations,
                r.evaluations,
                r.clipped,
            )
            rows.append([f"{v:.9g}" for v in values] + [str(v) for v in extra])
        writer.writerows(rows)
        self._rows += len(rows)

    def stop(self) -> Recording:
        """Stop, write what is queued, close the file; returns what was recorded."""
        with self._lock:
            if not self._active or self._path is None:
                raise DashboardError("not recording; press Record first")
            self._active = False
            child, self._child = self._child, None
            if child is None and self._stream is not None:
                result = self._stream_recording(self._stream.stop())
                self._stream = None
                return result
            if child is None:
                self._write_pending()
                if self._file is not None:
                    self._file.close()
                result = Recording(self._path, self._rows, max(0.0, self._last_t), self._skipped + self._overflow)
                self._file = self._writer = None
        if child is not None:  # outside the lock: the status goes on while the dataset is finished
            return self._stop_dataset(child)
        log.info("dashboard: recorded %d rows (%.1f s) to %s", result.rows, result.seconds, result.path)
        return result

    def status(self) -> Recording | None:
        """The running recording so far, or None."""
        with self._lock:
            if not self._active or self._path is None:
                return None
            if self._child is not None:
                return self._dataset_recording(self._child, self._child.state())
            if self._stream is not None:
                return self._stream_recording(self._stream.status())
            return Recording(self._path, self._rows, max(0.0, float(self._last_t)), self._skipped + self._overflow)

    def _stop_dataset(self, child: DatasetRecording) -> Recording:
        code = child.stop()
        if code != 0:
            raise DashboardError(f"the dataset recorder ended with code {code}; the episodes saved before are in "
                                 f"{child.root}: {child.child.tail()}")  # fmt: skip
        result = self._dataset_recording(child, "finished")
        log.info("dashboard: recorded %d episodes (%s) into %s", result.rows, result.note, result.path)
        return result

    @staticmethod
    def _dataset_recording(child: DatasetRecording, state: str) -> Recording:
        episodes, frames = child.episodes()
        return Recording(child.root, episodes, child.seconds(), 0, "episodes", f"{state}, {frames} frames")

    def _stream_recording(self, summary: RecordingSummary) -> Recording:
        skipped = summary.dropped + sum(summary.rejected.values())
        return Recording(summary.path, summary.messages, summary.seconds, skipped, "messages")
