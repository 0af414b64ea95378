"""ROS 2 messages in CDR: our bytes against a hand-checked layout and a second, independent decoder."""

from __future__ import annotations

import json
import struct
import sys
from pathlib import Path

import numpy as np
import pytest
from mcap_ros2._dynamic import generate_dynamic, serialize_dynamic

from app.ros2.messages import (
    FLOAT64_MULTI_ARRAY,
    JOINT_STATE,
    TYPES,
    RosPayloadError,
    dds_type_name,
    decode_float64_array,
    decode_joint_state,
    encode_float64_array,
    encode_joint_state,
    message_definition,
    type_hash,
)


def _two_joint_layout() -> bytes:
    """JointState(stamp 1 s + 2 ns, frame '', names a b, positions 1.0 2.0), laid out by hand (XCDR1, LE).

    Alignment counts from the body's start, after the 4-byte encapsulation header.
    """
    body = struct.pack("<iI", 1, 2)  # stamp.sec, stamp.nanosec                     [0, 8)
    body += struct.pack("<I", 1) + b"\x00" + b"\x00" * 3  # frame_id '' + pad to 4    [8, 16)
    body += struct.pack("<I", 2)  # two names                                       [16, 20)
    body += struct.pack("<I", 2) + b"a\x00" + b"\x00" * 2  # 'a'                      [20, 28)
    body += struct.pack("<I", 2) + b"b\x00" + b"\x00" * 2  # 'b'                      [28, 36)
    body += struct.pack("<I", 2) + struct.pack("<dd", 1.0, 2.0)  # positions (40 is 8-aligned)  [36, 56)
    body += struct.pack("<II", 0, 0)  # empty velocity, empty effort                 [56, 64)
    return b"\x00\x01\x00\x00" + body


def test_a_two_joint_joint_state_has_the_hand_checked_layout() -> None:
    ours = encode_joint_state(("a", "b"), np.array([1.0, 2.0]), 1_000_000_002)
    assert ours == _two_joint_layout()
    decoded = decode_joint_state(_two_joint_layout())
    assert decoded.names == ("a", "b")
    assert decoded.positions.tolist() == [1.0, 2.0]
    assert decoded.stamp_ns == 1_000_000_002


def test_an_independent_decoder_reads_our_joint_state_and_we_read_its() -> None:
    definition = message_definition(JOINT_STATE)
    decode_other = generate_dynamic("sensor_msgs/JointState", definition)["sensor_msgs/JointState"]
    encode_other = serialize_dynamic("sensor_msgs/JointState", definition)["sensor_msgs/JointState"]
    rng = np.random.default_rng(7)
    names = tuple(f"joint_{i}" for i in range(16))
    positions = rng.uniform(-1.5, 1.5, 16)
    stamp = 1_765_000_000_123_456_789
    theirs = decode_other(encode_joint_state(names, positions, stamp, "palm"))
    assert list(theirs.name) == list(names)
    assert np.array_equal(np.asarray(theirs.position), positions)
    assert (theirs.header.stamp.sec, theirs.header.stamp.nanosec) == divmod(stamp, 1_000_000_000)
    assert theirs.header.frame_id == "palm"
    ours = decode_joint_state(encode_other(theirs))
    assert ours.names == names and np.array_equal(ours.positions, positions) and ours.stamp_ns == stamp


def test_float64_multi_array_round_trips_through_the_independent_decoder() -> None:
    values = np.array([0.25, -1.0, 3.5])
    definition = message_definition(FLOAT64_MULTI_ARRAY)
    theirs = generate_dynamic("std_msgs/Float64MultiArray", definition)["std_msgs/Float64MultiArray"](
        encode_float64_array(values)
    )
    assert list(theirs.data) == values.tolist() and list(theirs.layout.dim) == []
    assert decode_float64_array(encode_float64_array(values)).tolist() == values.tolist()


def test_type_names_and_hashes_follow_rmw_zenoh() -> None:
    # The JointState hash as rmw_zenoh puts it in keys (its design document's example).
    assert type_hash(JOINT_STATE) == "RIHS01_a13ee3a330e346c9d87b5aa18d24e11690752bd33a0350f11c5882bc9179260e"
    assert dds_type_name(JOINT_STATE) == "sensor_msgs::msg::dds_::JointState_"
    assert dds_type_name(FLOAT64_MULTI_ARRAY) == "std_msgs::msg::dds_::Float64MultiArray_"
    assert type_hash(FLOAT64_MULTI_ARRAY).startswith("RIHS01_") and len(type_hash(FLOAT64_MULTI_ARRAY)) == 71
    with pytest.raises(RosPayloadError, match="handmap speaks sensor_msgs/msg/JointState"):
        type_hash("geometry_msgs/msg/Pose")


@pytest.mark.parametrize(
    ("payload", "why"),
    [
        (b"", "not CDR"),
        (b"abcd", "not CDR"),
        (b"\x00\x00\x00\x00" + b"\x00" * 60, "big-endian"),
        (_two_joint_layout()[:30], "undecodable"),
        (_two_joint_layout()[:4] + b"\xff" * 64, "undecodable"),
    ],
)
def test_bytes_that_are_not_a_joint_state_raise_a_clear_error(payload: bytes, why: str) -> None:
    with pytest.raises(RosPayloadError, match=why):
        decode_joint_state(payload)


def test_names_and_positions_of_different_lengths_are_refused() -> None:
    with pytest.raises(RosPayloadError, match="2 names but positions of shape"):
        encode_joint_state(("a", "b"), np.array([1.0]), 0)
    one_position = struct.pack("<I", 1) + struct.pack("<d", 1.0) + struct.pack("<II", 0, 0)
    mismatched = _two_joint_layout()[:40] + one_position  # the names of the layout, then one position
    with pytest.raises(RosPayloadError, match="2 names but 1 positions"):
        decode_joint_state(mismatched)


def test_bytes_after_the_message_are_ignored_as_ros_readers_ignore_them() -> None:
    # rclpy's serialize_message (rmw_fastrtps) returns its size estimate: 8 bytes more than the message
    padded = decode_joint_state(_two_joint_layout() + bytes(8))
    exact = decode_joint_state(_two_joint_layout())
    assert (padded.names, padded.positions.tolist(), padded.stamp_ns) == (exact.names, [1.0, 2.0], exact.stamp_ns)


@pytest.mark.parametrize("typename", TYPES)
def test_type_hashes_are_those_of_the_installed_ros_type_descriptions(typename: str) -> None:
    """The real ROS 2 packages (rclpy's wheels, the dev extra) ship each type's description with its RIHS01."""
    pytest.importorskip(
        "rclpy", reason="rclpy is not installed: `pip install -e '.[dev]'` installs it on CPython 3.11, x86-64 Linux"
    )
    package, _, name = typename.split("/")
    described = Path(sys.prefix) / "share" / package / "msg" / f"{name}.json"
    hashes = {h["type_name"]: h["hash_string"] for h in json.loads(described.read_text())["type_hashes"]}
    assert hashes[typename] == type_hash(typename)
