"""Recording one hand's Zenoh streams into an MCAP file (layout: app/recording/mcap_file.py).

    recorder = StreamRecorder(session, keys, robot_joints, open("rec.mcap", "xb")).start()
    recorder.flush()              # often (10 Hz or more): writes what has arrived
    summary = recorder.stop()     # writes the rest and the file's summary

It subscribes to `<prefix>/<hand>/**` (Keys.everything) and records glove/joints, robot/command,
robot/state and mapper/metrics; other keys (puts on the config and engage queryables) are not
recorded. Threading (CONVENTIONS: threading rule): the Zenoh callback only appends (key, payload,
receive time) to a bounded queue; `flush` decodes and writes on the caller's thread (the dashboard's
tick, the record command's loop). A payload that does not decode as its stream's message (the JSON
codec's rules; the robot's own joints on robot/*) is counted per topic and logged at a limited rate,
never written; a full queue (flushes stopped for MAX_PENDING messages) drops the oldest, counted.
A flush closes the open MCAP chunk once it is CHUNK_S old and hands it to the OS, so a recorder
killed mid-recording leaves a file whose complete chunks hold all but its last CHUNK_S (plus one
flush period); `handmap recording repair` makes it complete (app/recording/repair.py).
"""

from __future__ import annotations

import contextlib
import logging
import math
import threading
import time
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any

from app.joints import JOINT_NAMES
from app.recording.mcap_file import COMMAND, GLOVE, METRICS, STATE, McapRecordingWriter, topic_of
from app.ros2.messages import RosPayloadError
from app.transport.codec import DecodeError, JointMessage, decode_joints, decode_json_object, decoder_for
from app.transport.keys import Keys
from app.transport.ratelimit import RejectLog

log = logging.getLogger("app.recording")

MAX_PENDING = 200_000  # messages held between two flushes before the oldest are dropped (and counted)
CHUNK_S = 0.5  # a flush closes the open chunk once it is this old [s]: what a crash of the recorder loses


@dataclass(frozen=True)
class RecordingSummary:
    """What a stream recording wrote: messages per topic, rejected per topic, dropped, span of receive times."""

    path: Path
    counts: dict[str, int]
    rejected: dict[str, int]
    dropped: int
    seconds: float

    @property
    def messages(self) -> int:
        return sum(self.counts.values())

    def describe(self) -> str:
        """One line per topic, e.g. `/handmap/right/glove/joints: 1234 messages`, then rejects and drops."""
        lines = [f"{topic}: {n} messages" + (f" ({self.rejected[topic]} rejected)" if self.rejected[topic] else "")
                 for topic, n in self.counts.items()]  # fmt: skip
        if self.dropped:
            lines.append(f"{self.dropped} messages dropped (the recorder fell behind)")
        return "\n".join(lines)


class StreamRecorder:
    """Records a hand's streams from a Zenoh session into an MCAP file until stopped."""

    def __init__(self, session: Any, keys: Keys, robot_joints: Sequence[str], file: IO[bytes]) -> None:
        """session: an open Zenoh session (not closed here); robot_joints: the robot's command joints in
        command order (robot/command and robot/state carry them); file: opened for writing, binary."""
        self.session, self.keys = session, keys
        self.path = Path(getattr(file, "name", "recording.mcap"))
        self.robot_joints = tuple(robot_joints)
        decode_robot: Callable[[bytes], JointMessage] = decoder_for(self.robot_joints)
        self._joint_streams: dict[str, tuple[Callable[[bytes], JointMessage], tuple[str, ...]]] = {
            f"{keys.base}/{GLOVE}": (decode_joints, JOINT_NAMES),
            f"{keys.base}/{COMMAND}": (decode_robot, self.robot_joints),
            f"{keys.base}/{STATE}": (decoder_for(self.robot_joints, robot_state=True), self.robot_joints),
        }
        self._metrics_key = f"{keys.base}/{METRICS}"
        self._writer = McapRecordingWriter(file, keys, self.robot_joints)
        self._lock = threading.Lock()  # guards the writer
        self._pending: deque[tuple[str, bytes, int]] = deque(maxlen=MAX_PENDING)
        self._dropped = 0
        self._rejected = dict.fromkeys(self._writer.counts, 0)
        self._reject_log = RejectLog(log, f"{keys.everything} messages recorded")
        self._first_ns: int | None = None
        self._last_ns = 0
        self._chunk_opened = time.monotonic()
        self._subscriber: Any = None
        self._closed = False

    def start(self) -> StreamRecorder:
        """Subscribe; returns self."""
        self._subscriber = self.session.declare_subscriber(self.keys.everything, self._on_sample)
        log.info("recording %s to %s", self.keys.everything, self.path)
        return self

    def _on_sample(self, sample: Any) -> None:  # Zenoh thread: queue only
        key = str(sample.key_expr)
        if key in self._joint_streams or key == self._metrics_key:
            if len(self._pending) == MAX_PENDING:
                self._dropped += 1
            self._pending.append((key, sample.payload.to_bytes(), time.time_ns()))

    def flush(self) -> None:
        """Decode and write what has arrived (any one thread at a time)."""
        with self._lock:
            if not self._closed:
                self._write_pending()
                if time.monotonic() - self._chunk_opened >= CHUNK_S:
                    self._writer.flush()
                    self._chunk_opened = time.monotonic()

    def _write_pending(self) -> None:
        while self._pending:
            key, payload, log_ns = self._pending.popleft()
            topic = topic_of(key)
            try:
                self._write(key, payload, log_ns)
            except (DecodeError, RosPayloadError) as e:
                self._rejected[topic] += 1
                self._reject_log.note(topic, str(e))
                continue
            if self._first_ns is None:
                self._first_ns = log_ns
            self._last_ns = log_ns

    def _write(self, key: str, payload: bytes, log_ns: int) -> None:
        if key == self._metrics_key:
            obj = decode_json_object(payload)
            stamp: Any = obj.get("stamp")
            seq: Any = obj.get("seq")
            good_stamp = type(stamp) in (int, float) and math.isfinite(stamp)
            good_seq = type(seq) is int and seq >= 0
            self._writer.metrics(payload, stamp if good_stamp else None, seq if good_seq else None, log_ns)
            return
        decode, names = self._joint_streams[key]
        message = decode(payload)
        self._writer.joint_state(key[len(self.keys.base) + 1 :], names, message.position, message.stamp,
                                 message.seq, log_ns)  # fmt: skip

    def status(self) -> RecordingSummary:
        """What has been written so far."""
        with self._lock:
            return self._summary()

    def _summary(self) -> RecordingSummary:
        seconds = 0.0 if self._first_ns is None else (self._last_ns - self._first_ns) / 1e9
        return RecordingSummary(self.path, dict(self._writer.counts), dict(self._rejected), self._dropped, seconds)

    def stop(self) -> RecordingSummary:
        """Unsubscribe, write what is queued and the file's summary, close it; returns what was recorded.
        Idempotent."""
        if self._subscriber is not None:
            with contextlib.suppress(Exception):  # the session may be closed already
                self._subscriber.undeclare()
            self._subscriber = None
        with self._lock:
            if not self._closed:
                self._write_pending()
                self._writer.close()
                self._closed = True
            summary = self._summary()
        self._reject_log.flush()
        log.info("recorded %d messages (%.1f s) to %s", summary.messages, summary.seconds, summary.path)
        return summary
