"""handmap's MCAP recordings: one hand's streams, every channel CDR of a standard ROS 2 type, written and read.

Layout (REFERENCE.md section 8), profile `ros2`, one channel per topic; the streams' topics are their
Zenoh keys with a leading `/` (with `--ros2`: the ROS topics they travel on, e.g. `/joint_states`):

| topic (under `/<prefix>/<hand>/`) | type | what |
|---|---|---|
| `glove/joints` | `sensor_msgs/msg/JointState` | the 20 canonical human joints [rad] |
| `robot/command` | `sensor_msgs/msg/JointState` | the robot's command joints [rad] |
| `robot/state` | `sensor_msgs/msg/JointState` | the measured robot joints [rad] |
| `mapper/metrics` | `diagnostic_msgs/msg/DiagnosticArray` | every metrics message, each field a KeyValue (JSON text) |
| `mapper/k` | `sensor_msgs/msg/JointState` | per cycle: k by robot joint name, header stamp = the glove stamp |
| `mapper/D`, `mapper/D_k1`, `mapper/cycle_us`, `mapper/latency_us` | `std_msgs/msg/Float64` | per cycle, to plot |
| `robot/task` | `diagnostic_msgs/msg/DiagnosticArray` | a task scene's robot/state whole, each field a KeyValue |

Every schema is `ros2msg`, the definition text as rosbag2 writes it, and every channel the metadata
rosbag2's MCAP storage writes (`offered_qos_profiles` as its YAML, `topic_type_hash` as RIHS01), so
`ros2 bag play` and rosbags' reader take the file (one serialization format, `cdr`). A metadata
record `rosbag2` names the ROS distribution of the type definitions, one named `handmap` the prefix,
the hand, the robot's command joints and the glove topic. Every message: log time = when the recorder
received it, publish time = the sender's stamp (both [ns] since the epoch; a ROS sample's: its
attachment's), sequence = the message's seq modulo 2**32 (a ROS sample's: its attachment's sequence
number); a JointState the recorder encodes has the sender's stamp as header stamp; a ROS sample is
stored as it was sent.

The `robot/task` channel exists only in a recording of a robot in a task scene (`--task`): its
robot/state messages carry the task's and the episode's fields, which a JointState cannot, so each
such state is also written whole there (stamp, seq, name, position and every extra field), what
`handmap recording lerobot` makes a LeRobot dataset from (app/dataset/from_recording.py).

Reading: `glove_trajectory` gives every glove sample (what `handmap glove --replay` sends again);
`mapped_trajectory` gives the glove samples the mapper mapped, found through the seq and glove stamp
of each metrics cycle, with the first cycle's k as the warm start of the rest (what `handmap map`
maps, so that the same settings reproduce the live run's k). Files of the older layout (metrics on a
`json` channel) read too. A file cut short (its recorder was killed: no summary) is read up to its
last complete chunk (app/recording/repair.py), its loss logged; a file that is not MCAP, is damaged
or has no glove topic is refused naming what is wrong.
"""

from __future__ import annotations

import json
import logging
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any

import msgspec
import numpy as np
import orjson

from app.errors import TrajectoryFileError
from app.joints import JOINT_NAMES
from app.recording.repair import RecordScan
from app.ros2 import messages
from app.ros2.messages import DIAGNOSTIC_ARRAY, FLOAT64, JOINT_STATE, RosPayloadError
from app.ros2.participant import RosConfig
from app.ros2.rmw_zenoh import DEFAULT_QOS, RosQos
from app.transport.keys import Keys
from app.transport.metrics import MetricsCycle

ROS_DISTRO = "jazzy"  # the type store app/ros2/messages.py takes its definitions and hashes from
METRICS_SCHEMA = "handmap/MapperMetrics"  # the metrics' JSON channel of recordings before the DiagnosticArray
GLOVE, COMMAND, STATE, METRICS = "glove/joints", "robot/command", "robot/state", "mapper/metrics"
TASK = "robot/task"  # a task scene's robot/state, whole
JOINT_STREAMS = (GLOVE, COMMAND, STATE)  # the streams recorded as JointState, below `<prefix>/<hand>/` (no ROS 2)
log = logging.getLogger("app.recording")
_SEQUENCE_MOD = 2**32
_NS = 1_000_000_000

# rosbag2's QoS YAML (rosbag2_storage/qos.cpp, version 9: policies by name); durations {0, 0}: the default
_QOS_YAML = """- history: {history}
  depth: {depth}
  reliability: {reliability}
  durability: {durability}
  deadline:
    sec: 0
    nsec: 0
  lifespan:
    sec: 0
    nsec: 0
  liveliness: automatic
  liveliness_lease_duration:
    sec: 0
    nsec: 0
  avoid_ros_namespace_conventions: false
"""


def topic_of(key: str) -> str:
    """The MCAP (ROS 2) topic of a Zenoh key: `handmap/right/glove/joints` -> `/handmap/right/glove/joints`."""
    return "/" + key


def offered_qos(qos: RosQos = DEFAULT_QOS) -> str:
    """The `offered_qos_profiles` YAML of a topic, as rosbag2 writes it: the QoS its publishers announce on
    the ROS graph (every handmap publisher: DEFAULT_QOS, reliable, keep last 10, volatile)."""
    return _QOS_YAML.format(
        history="keep_all" if qos.keep_all else "keep_last",
        depth=qos.depth,
        reliability="reliable" if qos.reliable else "best_effort",
        durability="transient_local" if qos.transient_local else "volatile",
    )


def to_ns(stamp_s: float) -> int:
    """A time.time() stamp [s] -> [ns], as the recordings store it (the same float gives the same ns)."""
    return round(stamp_s * _NS)


@dataclass(frozen=True)
class Topics:
    """The topics of one hand's recording: where its glove samples, commands and robot states are (the
    Zenoh keys with a leading `/`, or with ROS 2 the ROS topics, e.g. `/joint_states`), and the
    mapper's metrics (always `/<prefix>/<hand>/mapper/...`)."""

    glove: str
    command: str
    state: str
    metrics_base: str  # `/<prefix>/<hand>/mapper`

    @classmethod
    def of(cls, keys: Keys, ros: RosConfig | None = None) -> Topics:
        """The topics of a stack on keys, with ros its ROS 2 topics."""
        mapper = topic_of(f"{keys.base}/mapper")
        if ros is None:
            glove, command, state = (topic_of(f"{keys.base}/{s}") for s in JOINT_STREAMS)
            return cls(glove, command, state, mapper)
        hand = keys.hand
        return cls(
            ros.topic(ros.glove_topic, hand),
            ros.topic(ros.command_topic, hand),
            ros.topic(ros.state_topic, hand),
            mapper,
        )

    @property
    def metrics(self) -> str:
        return f"{self.metrics_base}/metrics"


METRIC_SCALARS = ("D", "D_k1", "cycle_us", "latency_us")  # a cycle's numbers on std_msgs/Float64 topics, to plot


class McapRecordingWriter:
    """Writes one hand's streams into an MCAP file opened by the caller (binary, writable); every channel
    CDR of a standard ROS 2 type. `counts`: messages written per topic."""

    def __init__(self, file: IO[bytes], keys: Keys, robot_joints: Sequence[str], topics: Topics) -> None:
        from mcap.writer import Writer

        self.keys, self.topics = keys, topics
        self.robot_joints = tuple(robot_joints)
        self._file = file
        self._writer = Writer(file)
        self._writer.start(profile="ros2", library="handmap")
        self._writer.add_metadata("rosbag2", {"ROS_DISTRO": ROS_DISTRO})
        self._writer.add_metadata("handmap", {
            "prefix": keys.prefix, "hand": keys.hand, "robot_joints": json.dumps(self.robot_joints),
            "glove_topic": topics.glove,
        })  # fmt: skip
        self._schemas: dict[str, int] = {}
        self._channels: dict[str, int] = {}
        self.counts: dict[str, int] = {}
        for topic in (topics.glove, topics.command, topics.state):
            self._channel(topic, JOINT_STATE)
        self._channel(topics.metrics, DIAGNOSTIC_ARRAY)

    def _channel(self, topic: str, typename: str) -> int:
        """The channel of topic (registered with its type's schema on first use)."""
        if topic not in self._channels:
            if typename not in self._schemas:
                definition = messages.message_definition(typename).encode()
                self._schemas[typename] = self._writer.register_schema(typename, "ros2msg", definition)
            metadata = {"offered_qos_profiles": offered_qos(), "topic_type_hash": messages.type_hash(typename)}
            self._channels[topic] = self._writer.register_channel(topic, "cdr", self._schemas[typename], metadata)
            self.counts[topic] = 0
        return self._channels[topic]

    def joint_state(
        self, topic: str, names: Sequence[str], position: np.ndarray, stamp_s: float, seq: int, log_ns: int
    ) -> None:
        """One JointState on topic: names (n,), position (n,) [rad], the sender's stamp [s] and seq, received
        at log_ns [ns]. Raises RosPayloadError (nothing written) for a stamp outside ROS 2's time."""
        stamp_ns = _ros_time(stamp_s)
        self._add(
            topic, JOINT_STATE, messages.encode_joint_state(tuple(names), position, stamp_ns), log_ns, stamp_ns, seq
        )

    def cdr(self, topic: str, typename: str, payload: bytes, stamp_ns: int, seq: int, log_ns: int) -> None:
        """A ROS 2 sample as it was sent (CDR bytes of typename), its publisher's timestamp [ns] and sequence number."""
        self._add(topic, typename, payload, log_ns, stamp_ns, seq)

    def metrics(self, obj: dict[str, Any], log_ns: int) -> None:
        """One mapper metrics message (the JSON object as sent): a DiagnosticArray on `mapper/metrics` with
        every field; a cycle also as the k JointState (`mapper/k`) and Float64s (`mapper/D`, ...)."""
        stamp: Any = obj.get("stamp")
        finite = type(stamp) in (int, float) and math.isfinite(stamp) and 0 <= to_ns(stamp) < 2**31 * _NS
        stamp_ns = to_ns(stamp) if finite else log_ns
        seq = obj.get("seq")
        seq = seq if type(seq) is int and seq >= 0 else 0
        engaged, stale = obj.get("engaged") is True, obj.get("stale") is True
        reason = obj.get("engage_reason")
        level = messages.OK if engaged and not stale else messages.WARN
        diagnostics = self._fields(level, "mapper", reason if isinstance(reason, str) else "", obj, stamp_ns)
        self._add(self.topics.metrics, DIAGNOSTIC_ARRAY, diagnostics, log_ns, stamp_ns, seq)
        try:
            cycle = msgspec.convert(obj, MetricsCycle)
            k_stamp_ns = _ros_time(cycle.glove_stamp)
            k = messages.encode_joint_state(tuple(cycle.robot_joints), np.array(cycle.k, dtype=np.float64), k_stamp_ns)
        except (msgspec.ValidationError, RosPayloadError):
            return  # a status message (no cycle), or one whose k does not make a JointState: its fields are above
        base = self.topics.metrics_base
        self._add(f"{base}/k", JOINT_STATE, k, log_ns, k_stamp_ns, seq)
        for name in METRIC_SCALARS:
            self._add(f"{base}/{name}", FLOAT64, messages.encode_float64(getattr(cycle, name)), log_ns, stamp_ns, seq)

    def task_state(self, obj: dict[str, Any], stamp_s: float, seq: int, log_ns: int) -> None:
        """A robot/state of a task scene (its JSON object as sent, stamp [s] and seq checked by the codec):
        a DiagnosticArray on `robot/task` with every field. Raises RosPayloadError for a stamp outside ROS 2's time."""
        stamp_ns = _ros_time(stamp_s)
        diagnostics = self._fields(messages.OK, "task", str(obj.get("task", "")), obj, stamp_ns)
        self._add(topic_of(f"{self.keys.base}/{TASK}"), DIAGNOSTIC_ARRAY, diagnostics, log_ns, stamp_ns, seq)

    def _fields(self, level: int, what: str, message: str, obj: dict[str, Any], stamp_ns: int) -> bytes:
        """A DiagnosticArray (CDR) of one status `handmap_<hand>_<what>` whose values are obj's fields, each
        its JSON text, hardware_id the hand's key base."""
        values = {key: orjson.dumps(value).decode() for key, value in obj.items()}
        status = messages.Diagnostic(level, f"handmap_{self.keys.hand}_{what}", message, self.keys.base, values)
        return messages.encode_diagnostics((status,), stamp_ns)

    def _add(self, topic: str, typename: str, payload: bytes, log_ns: int, publish_ns: int, seq: int) -> None:
        self._writer.add_message(self._channel(topic, typename), log_ns, payload, publish_ns, seq % _SEQUENCE_MOD)
        self.counts[topic] += 1

    def flush(self) -> None:
        """Close the open chunk (if it holds a message) and hand everything written to the OS: a crash
        after this loses none of it."""
        self._writer.flush()

    def close(self) -> None:
        """Write the summary (statistics, indexes) and close the file."""
        self._writer.finish()
        self._file.close()


def _ros_time(stamp_s: float) -> int:
    """A stamp [s] -> [ns]; RosPayloadError outside ROS 2's time (0 .. 2**31 s since the epoch)."""
    stamp_ns = to_ns(stamp_s)
    if not 0 <= stamp_ns < 2**31 * _NS:
        raise RosPayloadError(f"stamp {stamp_s!r} s is outside ROS 2's time (0 to 2**31 s since the epoch)")
    return stamp_ns


# ---------------------------------------------------------------------------------------- reading


@dataclass(frozen=True)
class JointSeries:
    """The messages of one JointState topic: the senders' stamps (T,) [ns] (MCAP publish times), seq (T,)
    (modulo 2**32), position (T, n) [rad], when the recorder received them (T,) [ns] (MCAP log times)."""

    names: tuple[str, ...]
    stamp_ns: np.ndarray
    seq: np.ndarray
    position: np.ndarray
    log_ns: np.ndarray


@dataclass(frozen=True)
class McapRecording:
    """What a recording holds: its JointState topics by name, the metrics messages in file order (each the
    mapper's JSON object), the glove topic its `handmap` metadata names (None: a file without it), a task
    scene's robot states (robot/task: (log time [ns], the state's JSON object)) in file order."""

    path: Path
    joint_states: dict[str, JointSeries]
    metrics: list[dict[str, Any]]
    glove_topic: str | None = None
    task_states: tuple[tuple[int, dict[str, Any]], ...] = ()

    def glove(self) -> JointSeries:
        """The glove topic (the metadata's, else `.../glove/joints`), in canonical joint order;
        TrajectoryFileError without one."""
        if self.glove_topic is not None:
            found = [self.glove_topic] if self.glove_topic in self.joint_states else []
        else:
            found = [t for t in self.joint_states if t.endswith(f"/{GLOVE}")]
        if len(found) != 1:
            what = "no glove topic" if not found else f"{len(found)} glove topics ({', '.join(found)})"
            what += f" (its metadata names {self.glove_topic}, which has no message)" if self.glove_topic else ""
            topics = ", ".join(self.joint_states) or "none"
            raise TrajectoryFileError(
                f"{self.path}: {what}; a handmap recording has one, /<prefix>/<hand>/{GLOVE} ({JOINT_STATE}) or "
                f"with ROS 2 the glove topic, made by `handmap record` or the dashboard's Record; its JointState "
                f"topics: {topics}"
            )
        series = self.joint_states[found[0]]
        if sorted(series.names) != sorted(JOINT_NAMES):
            raise TrajectoryFileError(
                f"{self.path}: {found[0]}: joints {', '.join(series.names)} are not the 20 canonical ones, "
                f"each once ({', '.join(JOINT_NAMES[:2])}, ..., REFERENCE.md section 1)"
            )
        order = [series.names.index(n) for n in JOINT_NAMES]
        return JointSeries(JOINT_NAMES, series.stamp_ns, series.seq, series.position[:, order], series.log_ns)


def _fields_object(kind: tuple[str, str], data: bytes) -> dict[str, Any]:
    """A metrics message (or a task state) as the JSON object sent: from the DiagnosticArray's values (each
    a JSON text) or, in a file of the older layout, the JSON channel's bytes; ValueError or RosPayloadError
    if it is not one."""
    if kind == (METRICS_SCHEMA, "json"):
        obj = json.loads(data)
    else:
        statuses = messages.decode_diagnostics(data)
        if len(statuses) != 1:
            raise ValueError(f"{len(statuses)} statuses, a handmap metrics message or task state has one")
        obj = {key: json.loads(text) for key, text in statuses[0].values.items()}
    if not isinstance(obj, dict):
        raise ValueError(f"a JSON object is needed, got {type(obj).__name__}")
    return obj


def read_recording(path: str | Path) -> McapRecording:
    """Every JointState, metrics and task state message of an MCAP file, also of one cut short (its recorder was killed:
    no summary; the messages of its complete chunks are read, the loss logged once); raises
    TrajectoryFileError naming the file and what is wrong (not MCAP, damaged, a message that does not
    decode, joint names that change). Files of the older layout (metrics as JSON) read too."""
    from mcap.records import Channel, Message, Metadata, Schema

    path = Path(path)
    states: dict[str, list[tuple[int, int, np.ndarray, int]]] = {}
    tasks: list[tuple[int, dict[str, Any]]] = []
    names: dict[str, tuple[str, ...]] = {}
    metrics: list[dict[str, Any]] = []
    seen: dict[str, int] = {}  # messages read per topic
    schemas: dict[int, Schema] = {}
    channels: dict[int, tuple[str, tuple[str, str]]] = {}  # id -> topic, (schema name, message encoding)
    glove_topic = None
    scan = RecordScan(path)
    for record in scan:
        if isinstance(record, Schema):
            schemas[record.id] = record
        elif isinstance(record, Channel):
            schema = schemas.get(record.schema_id)
            channels[record.id] = (record.topic, (schema.name if schema else "", record.message_encoding))
        elif isinstance(record, Metadata) and record.name == "handmap":
            glove_topic = record.metadata.get("glove_topic")
        elif isinstance(record, Message) and record.channel_id in channels:
            topic, kind = channels[record.channel_id]
            is_metrics = kind == (METRICS_SCHEMA, "json") or (
                kind == (DIAGNOSTIC_ARRAY, "cdr") and topic.endswith(f"/{METRICS}")
            )
            is_task = kind == (DIAGNOSTIC_ARRAY, "cdr") and topic.endswith(f"/{TASK}")
            if not is_metrics and not is_task and kind != (JOINT_STATE, "cdr"):
                continue  # another program's channel, or one derived from the metrics (k, D, ...)
            seen[topic] = seen.get(topic, 0) + 1
            where = f"{path}: {topic}: message {seen[topic]}"
            try:
                if is_metrics:
                    metrics.append(_fields_object(kind, record.data))
                    continue
                if is_task:
                    tasks.append((record.log_time, _fields_object(kind, record.data)))
                    continue
                sample = messages.decode_joint_state(record.data)
            except (RosPayloadError, ValueError) as e:
                raise TrajectoryFileError(f"{where} does not decode: {e}") from None
            if names.setdefault(topic, sample.names) != sample.names:
                raise TrajectoryFileError(
                    f"{where} names other joints ({', '.join(sample.names[:3])}, ...) than the first "
                    f"({', '.join(names[topic][:3])}, ...); one joint list per topic"
                )
            states.setdefault(topic, []).append(
                (record.publish_time, record.sequence, sample.positions, record.log_time)
            )
    if not scan.complete:
        log.warning(
            "%s: %s: read the %d messages before it; `handmap recording repair %s` writes a complete copy",
            path, scan.describe_end(), sum(seen.values()), path,
        )  # fmt: skip
    series = {
        topic: JointSeries(
            names[topic],
            np.array([s for s, _, _, _ in rows], dtype=np.int64),
            np.array([q for _, q, _, _ in rows], dtype=np.int64),
            np.array([p for _, _, p, _ in rows], dtype=np.float64).reshape(len(rows), len(names[topic])),
            np.array([t for _, _, _, t in rows], dtype=np.int64),
        )
        for topic, rows in states.items()
    }
    return McapRecording(path, series, metrics, glove_topic, tuple(tasks))


def _increasing(stamp_ns: np.ndarray) -> np.ndarray:
    """Indices of the samples newer than every one before them (the mapper maps no other)."""
    newest = np.maximum.accumulate(stamp_ns)
    return np.flatnonzero(np.concatenate([[True], stamp_ns[1:] > newest[:-1]]))


def glove_trajectory(path: str | Path) -> tuple[np.ndarray, np.ndarray]:
    """Every glove sample of a recording -> t (T,) [s] from the first, theta (T, 20) [rad] (canonical order);
    a sample not newer than the one before is left out, as the mapper leaves it."""
    glove = read_recording(path).glove()
    if not len(glove.stamp_ns):
        raise TrajectoryFileError(f"{path}: the glove topic has no messages")
    keep = _increasing(glove.stamp_ns)
    return (glove.stamp_ns[keep] - glove.stamp_ns[keep[0]]) / _NS, glove.position[keep]


@dataclass(frozen=True)
class MappedTrajectory:
    """The glove samples a live mapper mapped: t (T,) [s] from the file's first glove sample, theta (T, 20)
    [rad], seq (T,); k0: the k (n,) the mapper started the first of them from, for robot_joints (None: the
    file has no mapper cycles, and these are all its glove samples)."""

    t: np.ndarray
    theta: np.ndarray
    seq: np.ndarray
    k0: np.ndarray | None
    robot_joints: tuple[str, ...] | None
    missing: int = 0  # mapper cycles after the first mapped whose glove sample is not in the file (left out)
    h0: np.ndarray | None = None  # (20,) [rad] the human angles of the cycle k0 comes from (smoothing starts there)


def _cycle(path: Path, i: int, obj: Any) -> tuple[int, int, np.ndarray, tuple[str, ...], np.ndarray] | None:
    """(seq, glove stamp [ns], k, robot joints, human angles (20,) [rad]) of a metrics message that reports a
    cycle, else None."""
    if not isinstance(obj, dict) or "seq" not in obj:
        return None
    try:
        cycle = msgspec.convert(obj, MetricsCycle)
    except msgspec.ValidationError as e:
        raise TrajectoryFileError(f"{path}: metrics message {i + 1} is not a mapper cycle: {e}") from None
    if len(cycle.k) != len(cycle.robot_joints):
        raise TrajectoryFileError(f"{path}: metrics message {i + 1}: k needs one number per robot joint")
    k, theta_h = np.array(cycle.k, dtype=np.float64), np.array(cycle.theta_h, dtype=np.float64)
    return cycle.seq, to_ns(cycle.glove_stamp), k, tuple(cycle.robot_joints), theta_h


_SAME_STAMP_NS = (
    1000  # a cycle's glove stamp (a float [s], as the mapper holds it) and its sample's [ns] agree this well
)


def _row(index: dict[int, list[tuple[int, int]]], seq: int, stamp_ns: int) -> int | None:
    """The glove sample with this seq whose stamp is the cycle's (a ROS sample's is integer ns, the
    cycle's the same time as a float [s]: they differ by float rounding, < 1 us)."""
    return next((row for s, row in index.get(seq, ()) if abs(s - stamp_ns) <= _SAME_STAMP_NS), None)


def mapped_trajectory(path: str | Path) -> MappedTrajectory:
    """The glove samples the recorded mapper mapped (matched by seq and stamp), from the first cycle whose
    sample the file holds and that follows a recorded cycle, whose k is their warm start (the first
    cycles' samples may precede the recording); all glove samples (no warm start) when the file has no
    cycles. A cycle without its sample later on is left out and counted (the re-map's warm start then
    differs from the live one's)."""
    recording = read_recording(path)
    glove = recording.glove()
    if not len(glove.stamp_ns):
        raise TrajectoryFileError(f"{path}: the glove topic has no messages")
    t0 = glove.stamp_ns[0]
    cycles = [c for i, m in enumerate(recording.metrics) if (c := _cycle(recording.path, i, m)) is not None]
    if not cycles:
        keep = _increasing(glove.stamp_ns)
        return MappedTrajectory((glove.stamp_ns[keep] - t0) / _NS, glove.position[keep], glove.seq[keep], None, None)
    index: dict[int, list[tuple[int, int]]] = {}  # seq -> (stamp [ns], row) of the glove samples
    for i, (q, s) in enumerate(zip(glove.seq, glove.stamp_ns, strict=True)):
        index.setdefault(int(q), []).append((int(s), i))
    joints = cycles[0][3]
    if any(c[3] != joints for c in cycles):
        raise TrajectoryFileError(f"{path}: the mapper's robot_joints change within the recording; map one robot")
    rows = [_row(index, seq % _SEQUENCE_MOD, stamp) for seq, stamp, *_ in cycles]
    first = next((i for i in range(1, len(cycles)) if rows[i] is not None), None)  # its warm start: cycle first - 1
    if first is None:
        raise TrajectoryFileError(
            f"{path}: none of the {len(cycles) - 1} mapper cycles after the first has its glove sample in the file"
        )
    found = [(r, c[0]) for r, c in zip(rows[first:], cycles[first:], strict=True) if r is not None]
    at = np.array([r for r, _ in found])
    return MappedTrajectory(
        (glove.stamp_ns[at] - t0) / _NS,
        glove.position[at],
        np.array([q for _, q in found], dtype=np.int64),
        cycles[first - 1][2],
        joints,
        len(cycles) - first - len(found),
        cycles[first - 1][4],
    )
