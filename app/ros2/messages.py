"""The ROS 2 messages handmap speaks, as CDR bytes: encode, decode, type names and hashes.

Serialization goes through `rosbags` (its Jazzy type store): little-endian CDR, XCDR1 body after the
4-byte encapsulation header `00 01 00 00`, as every ROS 2 middleware puts on the wire and rosbag2 and
MCAP store. Type hashes are RIHS01 (REP 2016), computed by rosbags from the type descriptions.

JointState carries names, positions [rad] and a stamp [ns since the epoch]; velocity and effort go
out empty (ROS 2 allows empty arrays) and are ignored on input. Float64 and DiagnosticArray carry the
mapper's metrics in recordings (app/recording/mcap_file.py).
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from functools import cache
from typing import Any

import numpy as np

from app.errors import HandmapError

JOINT_STATE = "sensor_msgs/msg/JointState"
FLOAT64_MULTI_ARRAY = "std_msgs/msg/Float64MultiArray"
FLOAT64 = "std_msgs/msg/Float64"
DIAGNOSTIC_ARRAY = "diagnostic_msgs/msg/DiagnosticArray"
TYPES = (JOINT_STATE, FLOAT64_MULTI_ARRAY, FLOAT64, DIAGNOSTIC_ARRAY)
OK, WARN = 0, 1  # diagnostic_msgs/msg/DiagnosticStatus levels


class RosPayloadError(HandmapError):
    """Bytes that are not a CDR message of the expected ROS 2 type (names the type and what failed)."""


@dataclass(frozen=True)
class JointStateSample:
    """A decoded JointState: names (n,), positions (n,) [rad], stamp [ns], frame id."""

    names: tuple[str, ...]
    positions: np.ndarray
    stamp_ns: int
    frame_id: str = ""


@cache
def _store() -> Any:
    from rosbags.typesys import Stores, get_typestore

    return get_typestore(Stores.ROS2_JAZZY)


def _check_type(typename: str) -> None:
    if typename not in TYPES:
        raise RosPayloadError(f"unsupported ROS 2 type {typename!r}; handmap speaks {', '.join(TYPES)}")


def type_hash(typename: str) -> str:
    """RIHS01 type hash, e.g. 'RIHS01_a13e...' for sensor_msgs/msg/JointState."""
    _check_type(typename)
    return str(_store().hash_rihs01(typename))


def dds_type_name(typename: str) -> str:
    """The DDS-mangled name that rmw_zenoh puts in keys, e.g. 'sensor_msgs::msg::dds_::JointState_'."""
    _check_type(typename)
    package, kind, name = typename.split("/")
    return f"{package}::{kind}::dds_::{name}_"


def message_definition(typename: str) -> str:
    """The full ROS 2 `.msg` text with its dependencies (the `ros2msg` schema of MCAP and rosbag2), each
    dependency headed as rosbag2 heads it, by its full name: `MSG: std_msgs/msg/Header`."""
    _check_type(typename)
    text, _ = _store().generate_msgdef(typename, ros_version=2)
    return re.sub(r"^MSG: (\w+)/(\w+)$", r"MSG: \1/msg/\2", str(text), flags=re.MULTILINE)


def encode_joint_state(names: tuple[str, ...], positions: np.ndarray, stamp_ns: int, frame_id: str = "") -> bytes:
    """CDR bytes of a JointState with these names and positions (n,) [rad] at stamp [ns]."""
    positions = np.asarray(positions, dtype=np.float64)
    if positions.shape != (len(names),):
        raise RosPayloadError(f"JointState: {len(names)} names but positions of shape {positions.shape}")
    if not np.isfinite(positions).all():
        raise RosPayloadError("JointState: positions must be finite (NaN or infinity never goes on the wire)")
    store = _store()
    types = store.types
    sec, nanosec = divmod(int(stamp_ns), 1_000_000_000)
    header = types["std_msgs/msg/Header"](
        stamp=types["builtin_interfaces/msg/Time"](sec=sec, nanosec=nanosec), frame_id=frame_id
    )
    empty = np.zeros(0, dtype=np.float64)
    message = types[JOINT_STATE](header=header, name=list(names), position=positions, velocity=empty, effort=empty)
    return bytes(store.serialize_cdr(message, JOINT_STATE))


def encode_float64_array(values: np.ndarray) -> bytes:
    """CDR bytes of a Float64MultiArray holding values (n,) with an empty layout (one flat vector)."""
    store = _store()
    types = store.types
    layout = types["std_msgs/msg/MultiArrayLayout"](dim=[], data_offset=0)
    message = types[FLOAT64_MULTI_ARRAY](layout=layout, data=np.asarray(values, dtype=np.float64))
    return bytes(store.serialize_cdr(message, FLOAT64_MULTI_ARRAY))


def encode_float64(value: float) -> bytes:
    """CDR bytes of a std_msgs Float64."""
    store = _store()
    return bytes(store.serialize_cdr(store.types[FLOAT64](data=float(value)), FLOAT64))


@dataclass(frozen=True)
class Diagnostic:
    """One diagnostic_msgs/msg/DiagnosticStatus: level (OK, WARN, ...), name, message, hardware id, values
    (key -> text, in order)."""

    level: int
    name: str
    message: str
    hardware_id: str
    values: dict[str, str]


def encode_diagnostics(statuses: tuple[Diagnostic, ...], stamp_ns: int) -> bytes:
    """CDR bytes of a DiagnosticArray of these statuses at stamp [ns since the epoch]."""
    store = _store()
    types = store.types
    sec, nanosec = divmod(int(stamp_ns), 1_000_000_000)
    header = types["std_msgs/msg/Header"](
        stamp=types["builtin_interfaces/msg/Time"](sec=sec, nanosec=nanosec), frame_id=""
    )
    status = [
        types["diagnostic_msgs/msg/DiagnosticStatus"](
            level=d.level, name=d.name, message=d.message, hardware_id=d.hardware_id,
            values=[types["diagnostic_msgs/msg/KeyValue"](key=k, value=v) for k, v in d.values.items()],
        )
        for d in statuses
    ]  # fmt: skip
    return bytes(store.serialize_cdr(types[DIAGNOSTIC_ARRAY](header=header, status=status), DIAGNOSTIC_ARRAY))


def decode_diagnostics(payload: bytes) -> tuple[Diagnostic, ...]:
    """The statuses of a DiagnosticArray in CDR bytes; RosPayloadError if they are not one."""
    message = _deserialize(payload, DIAGNOSTIC_ARRAY)
    return tuple(
        Diagnostic(int(s.level), s.name, s.message, s.hardware_id, {kv.key: kv.value for kv in s.values})
        for s in message.status
    )


def _deserialize(payload: bytes, typename: str) -> Any:
    if len(payload) < 4 or payload[:2] not in (b"\x00\x01", b"\x00\x00"):
        raise RosPayloadError(f"{typename}: not CDR (header {bytes(payload[:4]).hex() or 'empty'}, want 00010000)")
    if payload[:2] == b"\x00\x00":
        raise RosPayloadError(f"{typename}: big-endian CDR (header 00000000) is not supported; send little endian")
    # Bytes after the message are ignored, as ROS's own CDR readers ignore them: rclpy's serialize_message
    # (rmw_fastrtps) hands out its size estimate, 8 bytes more than the message here.
    store = _store()
    msgdef = store.get_msgdef(typename)
    try:
        message, _ = msgdef.deserialize_cdr_le(memoryview(bytes(payload))[4:], 0, msgdef.cls, store)
    except Exception as error:  # rosbags raises several types on truncated or inconsistent bytes
        raise RosPayloadError(f"{typename}: undecodable CDR ({len(payload)} bytes): {error}") from error
    return message


def decode_joint_state(payload: bytes) -> JointStateSample:
    """The JointState in CDR bytes; RosPayloadError if they are not one (or names and positions disagree)."""
    message = _deserialize(payload, JOINT_STATE)
    names = tuple(message.name)
    positions = np.asarray(message.position, dtype=np.float64)
    if positions.shape != (len(names),):
        raise RosPayloadError(f"{JOINT_STATE}: {len(names)} names but {positions.size} positions")
    stamp = message.header.stamp
    return JointStateSample(names, positions, stamp.sec * 1_000_000_000 + stamp.nanosec, message.header.frame_id)


def decode_float64_array(payload: bytes) -> np.ndarray:
    """The data (n,) of a Float64MultiArray in CDR bytes; RosPayloadError if they are not one."""
    return np.asarray(_deserialize(payload, FLOAT64_MULTI_ARRAY).data, dtype=np.float64)
