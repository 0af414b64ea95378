"""Recording one hand's Zenoh streams into an MCAP file (layout: app/recording/mcap_file.py).

    recorder = StreamRecorder(session, keys, robot_joints, open("rec.mcap", "xb")).start()
    recorder.status()             # what has been written (its own thread writes every FLUSH_S)
    summary = recorder.stop()     # writes the rest and the file's summary

It subscribes to `<prefix>/<hand>/**` (Keys.everything) and records glove/joints, robot/command,
robot/state and mapper/metrics, and a task scene's robot/state also whole on robot/task; other keys
(puts on the config and engage queryables) are not
recorded. With a RosConfig (a `--ros2` stack, whose glove publishes on its ROS topic only) it records
the glove samples, commands and states from their ROS 2 keys instead, each sample's CDR bytes as sent
(a sample without rmw_zenoh's attachment, or not CDR of a JointState, is rejected and counted), and
the metrics from mapper/metrics. Threading (app/ARCHITECTURE.md, "Threads"): the Zenoh callback only
appends (key, payload, attachment, receive time) to a bounded queue; the recorder's own thread
decodes and writes it every FLUSH_S (`flush` does it at once; one lock guards the file), so no
caller's loop (the dashboard's tick, the record command) does file work or decides when a chunk
closes. A payload that does not decode as its stream's message (the JSON
codec's rules; the robot's own joints on robot/*) is counted per topic and logged at a limited rate,
never written; a full queue (writing stalled for MAX_PENDING messages) drops the oldest, counted.
A flush closes the open MCAP chunk once it is CHUNK_S old and hands it to the OS, so a recorder
killed mid-recording leaves a file whose complete chunks hold all but its last CHUNK_S (plus one
FLUSH_S); `handmap recording repair` makes it complete (app/recording/repair.py).
"""

from __future__ import annotations

import contextlib
import logging
import threading
import time
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any

from app.joints import JOINT_NAMES
from app.recording.mcap_file import METRICS, McapRecordingWriter, Topics
from app.ros2.messages import JOINT_STATE, RosPayloadError, decode_joint_state
from app.ros2.participant import RosConfig
from app.ros2.rmw_zenoh import Attachment, AttachmentError, topic_key
from app.transport.codec import DecodeError, JointMessage, decode_joints, decode_json_object, decoder_for
from app.transport.keys import Keys
from app.transport.ratelimit import RejectLog

log = logging.getLogger("app.recording")

MAX_PENDING = 200_000  # messages held between two flushes before the oldest are dropped (and counted)
FLUSH_S = 0.1  # how often the writer thread writes what has arrived [s]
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
        lines = [f"{topic}: {n} messages" + (f" ({r} rejected)" if (r := self.rejected.get(topic, 0)) else "")
                 for topic, n in self.counts.items()]  # fmt: skip
        if self.dropped:
            lines.append(f"{self.dropped} messages dropped (the recorder fell behind)")
        return "\n".join(lines)


class StreamRecorder:
    """Records a hand's streams from a Zenoh session into an MCAP file until stopped."""

    def __init__(
        self, session: Any, keys: Keys, robot_joints: Sequence[str], file: IO[bytes], ros: RosConfig | None = None
    ) -> None:
        """session: an open Zenoh session (not closed here); robot_joints: the robot's command joints in
        command order (robot/command and robot/state carry them); file: opened for writing, binary; ros:
        the stack's ROS 2 topics (`--ros2`): the glove samples, commands and states are then recorded
        from them, as sent (CDR, the attachment's stamp and sequence number), instead of the JSON keys."""
        self.session, self.keys, self.ros = session, keys, ros
        self.path = Path(getattr(file, "name", "recording.mcap"))
        self.robot_joints = tuple(robot_joints)
        topics = Topics.of(keys, ros)
        self._json: dict[str, tuple[str, Callable[[bytes], JointMessage], tuple[str, ...]]] = {}
        self._ros: dict[str, str] = {}  # ROS data key -> its topic
        self._decode_state = decoder_for(self.robot_joints, robot_state=True)
        if ros is None:
            self._json = {
                keys.glove_joints: (topics.glove, decode_joints, JOINT_NAMES),
                keys.robot_command: (topics.command, decoder_for(self.robot_joints), self.robot_joints),
                keys.robot_state: (topics.state, self._decode_state, self.robot_joints),
            }
        else:
            self._ros = {
                topic_key(ros.domain_id, t, JOINT_STATE): t for t in (topics.glove, topics.command, topics.state)
            }
        self._metrics_key = f"{keys.base}/{METRICS}"
        self._writer = McapRecordingWriter(file, keys, self.robot_joints, topics)
        self._lock = threading.Lock()  # guards the writer
        self._pending: deque[tuple[str, bytes, bytes | None, int]] = deque(maxlen=MAX_PENDING)
        self._dropped = 0
        self._rejected = dict.fromkeys(self._writer.counts, 0)
        self._reject_log = RejectLog(log, f"{keys.everything} messages recorded")
        self._first_ns: int | None = None
        self._last_ns = 0
        self._chunk_opened = time.monotonic()
        self._subscribers: list[Any] = []
        self._closed = False
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="recorder", daemon=True)

    def start(self) -> StreamRecorder:
        """Subscribe and start the writer thread; returns self."""
        for key in (self.keys.everything, *self._ros):
            self._subscribers.append(self.session.declare_subscriber(key, self._on_sample))
        self._thread.start()
        log.info("recording %s to %s", ", ".join((self.keys.everything, *self._ros.values())), self.path)
        return self

    def _run(self) -> None:  # the writer thread
        while not self._stop.wait(FLUSH_S):
            try:
                self.flush()
            except OSError as e:  # the disk is full, the file gone: stop() says it again to its caller
                log.error("recording to %s: %s; nothing more is written", self.path, e)
                return

    def _on_sample(self, sample: Any) -> None:  # Zenoh thread: queue only
        key = str(sample.key_expr)
        if key in self._json or key in self._ros or key in (self._metrics_key, self.keys.robot_state):
            if len(self._pending) == MAX_PENDING:
                self._dropped += 1
            attachment = None if sample.attachment is None else sample.attachment.to_bytes()
            self._pending.append((key, sample.payload.to_bytes(), attachment, time.time_ns()))

    def flush(self) -> None:
        """Decode and write what has arrived now (the writer thread does it every FLUSH_S; any thread may)."""
        with self._lock:
            if not self._closed:
                self._write_pending()
                if time.monotonic() - self._chunk_opened >= CHUNK_S:
                    self._writer.flush()
                    self._chunk_opened = time.monotonic()

    def _write_pending(self) -> None:
        while self._pending:
            key, payload, attachment, log_ns = self._pending.popleft()
            t = self._writer.topics
            topic = self._ros.get(key) or (self._json[key][0] if key in self._json else
                                           t.state if key == self.keys.robot_state else t.metrics)  # fmt: skip
            try:
                self._write(key, payload, attachment, log_ns)
            except (DecodeError, RosPayloadError, AttachmentError) as e:
                self._rejected[topic] += 1
                self._reject_log.note(topic, str(e))
                continue
            if self._first_ns is None:
                self._first_ns = log_ns
            self._last_ns = log_ns

    def _write(self, key: str, payload: bytes, attachment: bytes | None, log_ns: int) -> None:
        if key == self._metrics_key:
            self._writer.metrics(decode_json_object(payload), log_ns)
        elif key == self.keys.robot_state and not self._json:  # with ROS 2: only a task scene's whole state
            self._task_state(payload, self._decode_state(payload), log_ns)
        elif key in self._ros:
            sent = Attachment.decode(attachment)
            decode_joint_state(payload)  # CDR of a JointState, or rejected
            self._writer.cdr(self._ros[key], JOINT_STATE, payload, sent.source_timestamp_ns, sent.sequence_number,
                             log_ns)  # fmt: skip
        else:
            topic, decode, names = self._json[key]
            message = decode(payload)
            self._writer.joint_state(topic, names, message.position, message.stamp, message.seq, log_ns)
            if key == self.keys.robot_state:
                self._task_state(payload, message, log_ns)

    def _task_state(self, payload: bytes, message: JointMessage, log_ns: int) -> None:
        if "task" in message.extra:
            self._writer.task_state(decode_json_object(payload), message.stamp, message.seq, log_ns)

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
        for subscriber in self._subscribers:
            with contextlib.suppress(Exception):  # the session may be closed already
                subscriber.undeclare()
        self._subscribers = []
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join()
        with self._lock:
            if not self._closed:
                self._write_pending()
                self._writer.close()
                self._closed = True
            summary = self._summary()
        self._reject_log.flush()
        log.info("recorded %d messages (%.1f s) to %s", summary.messages, summary.seconds, summary.path)
        return summary
