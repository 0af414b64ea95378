"""handmap's MCAP recordings: one hand's streams as ROS 2 JointState and JSON channels, written and read.

Layout (REFERENCE.md section 8), profile `ros2`, one channel per stream, topic = "/" + its Zenoh key:

| topic (under `/<prefix>/<hand>/`) | schema (format) | encoding | what |
|---|---|---|---|
| `glove/joints` | `sensor_msgs/msg/JointState` (`ros2msg`) | `cdr` | the 20 canonical human joints [rad] |
| `robot/command` | `sensor_msgs/msg/JointState` (`ros2msg`) | `cdr` | the robot's command joints [rad] |
| `robot/state` | `sensor_msgs/msg/JointState` (`ros2msg`) | `cdr` | the measured robot joints [rad] |
| `mapper/metrics` | `handmap/MapperMetrics` (`jsonschema`) | `json` | the mapper's metrics messages, verbatim |

The JointState schemas hold the full message definition text and the channels the metadata rosbag2's
MCAP storage writes (`offered_qos_profiles` as its YAML, `topic_type_hash` as RIHS01); a metadata record
`rosbag2` names the ROS distribution of the type definitions, one named `handmap` the prefix, the hand
and the robot's command joints. Every message: log time = when the recorder received it, publish time
= the sender's stamp (both [ns] since the epoch), sequence = the message's seq modulo 2**32 (JointState
has no seq of its own); a JointState's header stamp is the sender's stamp too.

Reading: `glove_trajectory` gives every glove sample (what `handmap glove --replay` sends again);
`mapped_trajectory` gives the glove samples the mapper mapped, found through the seq and glove stamp
of each metrics cycle, with the first cycle's k as the warm start of the rest (what `handmap map`
maps, so that the same settings reproduce the live run's k). A file cut short (its recorder was
killed: no summary) is read up to its last complete chunk (app/recording/repair.py), its loss logged;
a file that is not MCAP, is damaged or has no glove topic is refused naming what is wrong.
"""

from __future__ import annotations

import json
import logging
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any

import msgspec
import numpy as np

from app.errors import TrajectoryFileError
from app.joints import JOINT_NAMES
from app.mapping.metrics import MetricsCycle, MetricsStatus
from app.recording.repair import RecordScan
from app.ros2 import messages
from app.ros2.messages import JOINT_STATE, RosPayloadError
from app.ros2.rmw_zenoh import DEFAULT_QOS, RosQos
from app.transport.keys import Keys

ROS_DISTRO = "jazzy"  # the type store app/ros2/messages.py takes its definitions and hashes from
METRICS_SCHEMA = "handmap/MapperMetrics"
GLOVE, COMMAND, STATE, METRICS = "glove/joints", "robot/command", "robot/state", "mapper/metrics"
JOINT_STREAMS = (GLOVE, COMMAND, STATE)  # the streams recorded as JointState, below `<prefix>/<hand>/`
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


def metrics_json_schema() -> dict[str, Any]:
    """The metrics channel's JSON schema, made from the message's own schema (app/mapping/metrics.py): a
    cycle's fields, of which only the status fields are required (a status message has no cycle)."""
    _, defs = msgspec.json.schema_components([MetricsCycle], ref_template="#/$defs/{name}")
    schema = defs.pop("MetricsCycle")
    schema["required"] = [name for name in schema["required"] if name in MetricsStatus.__struct_fields__]
    return {**schema, "title": METRICS_SCHEMA, "$defs": defs}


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


class McapRecordingWriter:
    """Writes one hand's streams into an MCAP file opened by the caller (binary, writable)."""

    def __init__(self, file: IO[bytes], keys: Keys, robot_joints: Sequence[str]) -> None:
        from mcap.writer import Writer

        self.keys = keys
        self.robot_joints = tuple(robot_joints)
        self.counts = {topic_of(f"{keys.base}/{s}"): 0 for s in (*JOINT_STREAMS, METRICS)}
        self._file = file
        self._writer = Writer(file)
        self._writer.start(profile="ros2", library="handmap")
        self._writer.add_metadata("rosbag2", {"ROS_DISTRO": ROS_DISTRO})
        self._writer.add_metadata(
            "handmap", {"prefix": keys.prefix, "hand": keys.hand, "robot_joints": json.dumps(self.robot_joints)}
        )
        definition = messages.message_definition(JOINT_STATE).encode()
        joint_schema = self._writer.register_schema(JOINT_STATE, "ros2msg", definition)
        metrics_schema = self._writer.register_schema(
            METRICS_SCHEMA, "jsonschema", json.dumps(metrics_json_schema()).encode()
        )
        type_hash = messages.type_hash(JOINT_STATE)
        self._channels = {
            stream: self._writer.register_channel(
                self._topic(stream),
                "cdr",
                joint_schema,
                {"offered_qos_profiles": offered_qos(), "topic_type_hash": type_hash},
            )
            for stream in JOINT_STREAMS
        }
        self._channels[METRICS] = self._writer.register_channel(self._topic(METRICS), "json", metrics_schema)

    def _topic(self, stream: str) -> str:
        return topic_of(f"{self.keys.base}/{stream}")

    def joint_state(
        self, stream: str, names: Sequence[str], position: np.ndarray, stamp_s: float, seq: int, log_ns: int
    ) -> None:
        """One joint message of a JOINT_STREAMS stream: names (n,), position (n,) [rad], the sender's stamp
        [s] and seq, received at log_ns [ns]. Raises RosPayloadError (nothing written) for a stamp outside
        ROS 2's time (0 .. 2**31 s)."""
        stamp_ns = to_ns(stamp_s)
        if not 0 <= stamp_ns < 2**31 * _NS:
            raise RosPayloadError(f"stamp {stamp_s!r} s is outside ROS 2's time (0 to 2**31 s since the epoch)")
        payload = messages.encode_joint_state(tuple(names), position, stamp_ns)
        self._add(stream, payload, log_ns, stamp_ns, seq)

    def metrics(self, payload: bytes, stamp_s: float | None, seq: int | None, log_ns: int) -> None:
        """One mapper metrics message (JSON bytes as sent) with its stamp [s] and seq when it has them."""
        stamp_ns = to_ns(stamp_s) if stamp_s is not None and 0 <= stamp_s < 2**63 / _NS else log_ns
        self._add(METRICS, payload, log_ns, stamp_ns, seq or 0)

    def _add(self, stream: str, payload: bytes, log_ns: int, publish_ns: int, seq: int) -> None:
        self._writer.add_message(self._channels[stream], log_ns, payload, publish_ns, seq % _SEQUENCE_MOD)
        self.counts[self._topic(stream)] += 1

    def flush(self) -> None:
        """Close the open chunk (if it holds a message) and hand everything written to the OS: a crash
        after this loses none of it."""
        self._writer.flush()

    def close(self) -> None:
        """Write the summary (statistics, indexes) and close the file."""
        self._writer.finish()
        self._file.close()


# ---------------------------------------------------------------------------------------- reading


@dataclass(frozen=True)
class JointSeries:
    """The messages of one JointState topic: stamps (T,) [ns], seq (T,) (modulo 2**32), position (T, n) [rad]."""

    names: tuple[str, ...]
    stamp_ns: np.ndarray
    seq: np.ndarray
    position: np.ndarray


@dataclass(frozen=True)
class McapRecording:
    """What a recording holds: its JointState topics by name, the metrics messages in file order."""

    path: Path
    joint_states: dict[str, JointSeries]
    metrics: list[dict[str, Any]]

    def glove(self) -> JointSeries:
        """The glove topic (`.../glove/joints`), in canonical joint order; TrajectoryFileError without one."""
        found = [t for t in self.joint_states if t.endswith(f"/{GLOVE}")]
        if len(found) != 1:
            what = "no glove topic" if not found else f"{len(found)} glove topics ({', '.join(found)})"
            topics = ", ".join(self.joint_states) or "none"
            raise TrajectoryFileError(
                f"{self.path}: {what}; a handmap recording has one, /<prefix>/<hand>/{GLOVE} ({JOINT_STATE}), "
                f"made by `handmap record` or the dashboard's Record; its JointState topics: {topics}"
            )
        series = self.joint_states[found[0]]
        if sorted(series.names) != sorted(JOINT_NAMES):
            raise TrajectoryFileError(
                f"{self.path}: {found[0]}: joints {', '.join(series.names)} are not the 20 canonical ones, "
                f"each once ({', '.join(JOINT_NAMES[:2])}, ..., REFERENCE.md section 1)"
            )
        order = [series.names.index(n) for n in JOINT_NAMES]
        return JointSeries(JOINT_NAMES, series.stamp_ns, series.seq, series.position[:, order])


def read_recording(path: str | Path) -> McapRecording:
    """Every JointState and metrics message of an MCAP file, also of one cut short (its recorder was killed:
    no summary; the messages of its complete chunks are read, the loss logged once); raises
    TrajectoryFileError naming the file and what is wrong (not MCAP, damaged, a message that does not
    decode, joint names that change)."""
    from mcap.records import Channel, Message, Schema

    path = Path(path)
    states: dict[str, list[tuple[int, int, np.ndarray]]] = {}
    names: dict[str, tuple[str, ...]] = {}
    metrics: list[dict[str, Any]] = []
    seen: dict[str, int] = {}  # messages read per topic
    schemas: dict[int, Schema] = {}
    channels: dict[int, tuple[str, tuple[str, str]]] = {}  # id -> topic, (schema name, message encoding)
    scan = RecordScan(path)
    for record in scan:
        if isinstance(record, Schema):
            schemas[record.id] = record
        elif isinstance(record, Channel):
            schema = schemas.get(record.schema_id)
            channels[record.id] = (record.topic, (schema.name if schema else "", record.message_encoding))
        elif isinstance(record, Message) and record.channel_id in channels:
            topic, kind = channels[record.channel_id]
            if kind not in ((JOINT_STATE, "cdr"), (METRICS_SCHEMA, "json")):
                continue  # another program's channel
            seen[topic] = seen.get(topic, 0) + 1
            where = f"{path}: {topic}: message {seen[topic]}"
            try:
                if kind[0] == METRICS_SCHEMA:
                    metrics.append(json.loads(record.data))
                    continue
                sample = messages.decode_joint_state(record.data)
            except (RosPayloadError, ValueError) as e:
                raise TrajectoryFileError(f"{where} does not decode: {e}") from None
            if names.setdefault(topic, sample.names) != sample.names:
                raise TrajectoryFileError(
                    f"{where} names other joints ({', '.join(sample.names[:3])}, ...) than the first "
                    f"({', '.join(names[topic][:3])}, ...); one joint list per topic"
                )
            states.setdefault(topic, []).append((sample.stamp_ns, record.sequence, sample.positions))
    if not scan.complete:
        log.warning(
            "%s: %s: read the %d messages before it; `handmap recording repair %s` writes a complete copy",
            path, scan.describe_end(), sum(seen.values()), path,
        )  # fmt: skip
    series = {
        topic: JointSeries(
            names[topic],
            np.array([s for s, _, _ in rows], dtype=np.int64),
            np.array([q for _, q, _ in rows], dtype=np.int64),
            np.array([p for _, _, p in rows], dtype=np.float64).reshape(len(rows), len(names[topic])),
        )
        for topic, rows in states.items()
    }
    return McapRecording(path, series, metrics)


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


def _cycle(path: Path, i: int, obj: Any) -> tuple[int, int, np.ndarray, tuple[str, ...]] | None:
    """(seq, glove stamp [ns], k, robot joints) of a metrics message that reports a cycle, else None."""
    if not isinstance(obj, dict) or "seq" not in obj:
        return None
    try:
        cycle = msgspec.convert(obj, MetricsCycle)
    except msgspec.ValidationError as e:
        raise TrajectoryFileError(f"{path}: metrics message {i + 1} is not a mapper cycle: {e}") from None
    if len(cycle.k) != len(cycle.robot_joints):
        raise TrajectoryFileError(f"{path}: metrics message {i + 1}: k needs one number per robot joint")
    return cycle.seq, to_ns(cycle.glove_stamp), np.array(cycle.k, dtype=np.float64), tuple(cycle.robot_joints)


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
    index = {(int(q), int(s)): i for i, (q, s) in enumerate(zip(glove.seq, glove.stamp_ns, strict=True))}
    joints = cycles[0][3]
    if any(c[3] != joints for c in cycles):
        raise TrajectoryFileError(f"{path}: the mapper's robot_joints change within the recording; map one robot")
    rows = [index.get((seq % _SEQUENCE_MOD, stamp)) for seq, stamp, _, _ in cycles]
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
    )
