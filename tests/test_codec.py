"""The REFERENCE.md section 9 joint message: exact round trips, every rejection reason, and fuzzing.

Property: whatever bytes arrive, decode_joints returns a valid JointMessage or raises
DecodeError with a Reject reason; nothing else escapes.
"""

from __future__ import annotations

import json
import logging
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from app.joints import JOINT_NAMES
from app.transport.codec import (
    MAX_PAYLOAD_BYTES,
    DecodeError,
    EncodeError,
    JointMessage,
    Reject,
    decode_joints,
    decode_json_object,
    decoder_for,
    encode_joints,
    encode_json,
    joint_set,
)
from app.transport.ratelimit import RejectLog

RNG = np.random.default_rng(7)
FUZZ = settings(max_examples=400, deadline=None, suppress_health_check=[HealthCheck.too_slow])


def message(**fields: object) -> bytes:
    """A valid message with fields replaced (None removes a field)."""
    base: dict[str, object] = {"stamp": 12.5, "seq": 3, "position": [0.1] * 20}
    base.update(fields)
    return json.dumps({k: v for k, v in base.items() if v is not None}).encode()


MARK = 123456.75


def overflow(**fields: object) -> bytes:
    """A message whose MARK numbers are written as 1e999 (a float literal that overflows to inf)."""
    return message(**fields).replace(str(MARK).encode(), b"1e999")


def assert_valid(m: JointMessage) -> None:
    assert m.position.shape == (20,) and m.position.dtype == np.float64
    assert np.isfinite(m.position).all() and math.isfinite(m.stamp)
    assert isinstance(m.seq, int) and m.seq >= 0
    assert m.velocity is None or (m.velocity.shape == (20,) and np.isfinite(m.velocity).all())


# ------------------------------------------------------------------------------ round trips


@pytest.mark.parametrize("with_names", [False, True])
def test_round_trip_is_exact(with_names: bool) -> None:
    for seq in range(50):
        pos = RNG.uniform(-2, 2, 20) * 10.0 ** RNG.integers(-12, 3)
        vel = RNG.normal(size=20)
        stamp = 1.7e9 + RNG.uniform()
        extra = {
            "t_mapped": stamp + 1e-4,
            "stage": "glove",
            "k": [1.0, 0.5],
            "flag": True,
            "none": None,
        }
        data = encode_joints(pos, stamp=stamp, seq=seq, velocity=vel, extra=extra, with_names=with_names)
        m = decode_joints(data)
        assert np.array_equal(m.position, pos) and np.array_equal(m.velocity, vel)
        assert (m.stamp, m.seq, m.extra) == (stamp, seq, extra)
        assert ('"name"' in data.decode()) == with_names


def test_named_joints_in_any_order_come_back_canonical() -> None:
    order = RNG.permutation(20)
    names = [JOINT_NAMES[i] for i in order]
    pos = np.arange(20) * 0.01
    vel = -pos
    m = decode_joints(message(name=names, position=pos[order].tolist(), velocity=vel[order].tolist()))
    assert np.array_equal(m.position, pos) and np.array_equal(m.velocity, vel)


def test_integers_and_minimal_message_decode() -> None:
    m = decode_joints(b'{"stamp":1,"seq":0,"position":[0,0,0,0,0,0,0,0,0,0,0,0,0,0,0,0,0,0,0,1]}')
    assert m.stamp == 1.0 and m.position[-1] == 1.0 and m.velocity is None and m.extra == {}


def test_encode_refuses_what_must_not_go_on_the_wire() -> None:
    ok = np.zeros(20)
    with pytest.raises(EncodeError, match=r"shape \(20,\)"):
        encode_joints(np.zeros(19), stamp=0.0, seq=0)
    bad = ok.copy()
    bad[5] = np.nan
    with pytest.raises(EncodeError, match="index_mcp"):
        encode_joints(bad, stamp=0.0, seq=0)
    with pytest.raises(EncodeError, match="velocity"):
        encode_joints(ok, stamp=0.0, seq=0, velocity=np.full(20, np.inf))
    with pytest.raises(EncodeError, match="stamp"):
        encode_joints(ok, stamp=math.inf, seq=0)
    for seq in (-1, True, 1.5, 2**63):
        with pytest.raises(EncodeError, match="seq"):
            encode_joints(ok, stamp=0.0, seq=seq)  # type: ignore[arg-type]
    with pytest.raises(EncodeError, match="clash"):
        encode_joints(ok, stamp=0.0, seq=0, extra={"position": 1})
    with pytest.raises(EncodeError, match="x: NaN or infinity"):
        encode_joints(ok, stamp=0.0, seq=0, extra={"x": math.nan})
    with pytest.raises(EncodeError, match=r"target\[3\]: NaN or infinity"):
        encode_joints(ok, stamp=0.0, seq=0, extra={"target": [0.0, 0.0, 0.0, math.inf]})


@pytest.mark.parametrize(
    ("obj", "where"),
    [
        ({"D": math.nan}, "D"),
        ({"k": np.array([1.0, 1.0, np.inf])}, r"k\[2\]"),
        ({"theta_r": np.array([[0.0, 0.0], [0.0, np.nan]], dtype=np.float32)}, r"theta_r\[1\]\[1\]"),
        ({"glove": {"rate": -math.inf}}, "glove.rate"),
        ({"cycles": [{"D": 0.1}, {"D": np.float64("nan")}]}, r"cycles\[1\].D"),
        (math.nan, "the value"),
    ],
)
def test_encode_json_refuses_nan_and_infinity_naming_the_field(obj: object, where: str) -> None:
    """orjson writes NaN as null; the codec refuses it instead (issue 9 item 5)."""
    with pytest.raises(EncodeError, match=f"^{where}: NaN or infinity cannot go on the wire"):
        encode_json(obj)


def test_encode_json_keeps_null_none_and_the_string_null() -> None:
    obj = {"error": None, "note": "null", "k": np.ones(2)}
    assert encode_json(obj) == b'{"error":null,"note":"null","k":[1.0,1.0]}'


# ------------------------------------------------------------------------------ rejections

REJECTIONS = [
    (b"x" * (MAX_PAYLOAD_BYTES + 1), Reject.TOO_LARGE),
    (message() + b" " * (MAX_PAYLOAD_BYTES + 1 - len(message())), Reject.TOO_LARGE),
    (b"\xff\xfe{}", Reject.NOT_UTF8),
    (b"", Reject.MALFORMED_JSON),
    (b"{", Reject.MALFORMED_JSON),
    (b'{"stamp": 1, "seq": 1, "position": [NaN]}', Reject.MALFORMED_JSON),
    (b'{"stamp": Infinity, "seq": 1, "position": []}', Reject.MALFORMED_JSON),
    (b"[" * 50_000 + b"]" * 50_000, Reject.TOO_LARGE),
    (b"[" * 30_000 + b"]" * 30_000, Reject.MALFORMED_JSON),  # too deep
    (b"[1, 2, 3]", Reject.NOT_OBJECT),
    (b'"position"', Reject.NOT_OBJECT),
    (b"null", Reject.NOT_OBJECT),
    (message(stamp=None), Reject.MISSING_FIELD),
    (message(seq=None), Reject.MISSING_FIELD),
    (message(position=None), Reject.MISSING_FIELD),
    (message(stamp="now"), Reject.BAD_TYPE),
    (message(stamp=True), Reject.BAD_TYPE),
    (message(seq=-1), Reject.BAD_TYPE),
    (message(seq=1.0), Reject.BAD_TYPE),
    (message(seq=2**64), Reject.BAD_TYPE),
    (message(position="0" * 20), Reject.BAD_TYPE),
    (message(position=["0.1"] * 20), Reject.BAD_TYPE),
    (message(position=[True] * 20), Reject.BAD_TYPE),
    (message(position=[[0.1]] * 20), Reject.BAD_TYPE),
    (message(velocity={"a": 1}), Reject.BAD_TYPE),
    (message(name="index_abd"), Reject.BAD_TYPE),
    (message(name=[1] * 20), Reject.BAD_TYPE),
    (message(extra={"nested": 1}), Reject.BAD_TYPE),
    (message(note="x" * 2000), Reject.BAD_TYPE),
    (message(**{f"x{i}": i for i in range(100)}), Reject.BAD_TYPE),
    (message(position=[0.1] * 19), Reject.WRONG_LENGTH),
    (message(position=[0.1] * 21), Reject.WRONG_LENGTH),
    (message(position=[]), Reject.WRONG_LENGTH),
    (message(velocity=[0.0] * 5), Reject.WRONG_LENGTH),
    (message(name=list(JOINT_NAMES[:19])), Reject.WRONG_LENGTH),
    (message(name=[*JOINT_NAMES[:19], "index_pp"]), Reject.UNKNOWN_NAME),
    (message(name=[*JOINT_NAMES[:19], "thumb_abd"]), Reject.DUPLICATE_NAME),
    (b'{"stamp": 1e999, "seq": 1, "position": []}', Reject.NOT_FINITE),
    (overflow(position=[0.1] * 19 + [MARK]), Reject.NOT_FINITE),
    (
        b'{"stamp": 1, "seq": 1, "position": [' + b"0," * 19 + b"1" + b"0" * 400 + b"]}",
        Reject.NOT_FINITE,
    ),
    (overflow(velocity=[-MARK] * 20), Reject.NOT_FINITE),
    (overflow(t_mapped=MARK), Reject.NOT_FINITE),
    (overflow(k=[1.0, MARK]), Reject.NOT_FINITE),
]


@pytest.mark.parametrize(
    ("payload", "reason"), REJECTIONS, ids=[f"{r.value}-{i}" for i, (_, r) in enumerate(REJECTIONS)]
)
def test_every_rejection_reason(payload: bytes, reason: Reject) -> None:
    with pytest.raises(DecodeError) as info:
        decode_joints(payload)
    assert info.value.reason is reason, info.value.detail
    assert str(info.value).startswith(reason.value)


def test_the_table_covers_every_reason() -> None:
    ros2_only = {
        Reject.NOT_CDR,
        Reject.NO_ATTACHMENT,
        Reject.OLD_RMW_ZENOH_ATTACHMENT,
    }  # a ROS 2 sample's own: tests/test_ros2.py
    ordering = {Reject.NOT_NEWER, Reject.FUTURE_STAMP}  # a stamp-ordered mailbox's own: tests/test_engagement.py
    assert {r for _, r in REJECTIONS} == set(Reject) - ros2_only - ordering


def test_unknown_name_says_what_would_have_worked() -> None:
    with pytest.raises(DecodeError, match=r"'index_pp'.*<finger>_<abd\|mcp\|pip\|dip>"):
        decode_joints(message(name=[*JOINT_NAMES[:19], "index_pp"]))


def test_size_cap_is_inclusive() -> None:
    good = message()
    assert_valid(decode_joints(good + b" " * (MAX_PAYLOAD_BYTES - len(good))))
    assert decode_json_object(b'{"a": [1, 2]}') == {"a": [1, 2]}


# ------------------------------------------------------------------------------ a robot's own joints

ROBOT = tuple(f"joint_{i}.0" for i in range(16))  # an Allegro-like command order, 16 joints


def robot_message(**fields: object) -> bytes:
    return message(**{"name": list(ROBOT), "position": [0.1] * 16, **fields})


def test_robot_joints_round_trip_by_name_in_any_order() -> None:
    decode = decoder_for(ROBOT)
    pos, vel = RNG.uniform(-1, 1, 16), RNG.normal(size=16)
    data = encode_joints(pos, stamp=5.0, seq=2, velocity=vel, joints=joint_set(ROBOT))
    assert json.loads(data)["name"] == list(ROBOT)  # a robot's joints always travel by name
    m = decode(data)
    assert np.array_equal(m.position, pos) and np.array_equal(m.velocity, vel)
    order = RNG.permutation(16)
    m = decode(robot_message(name=[ROBOT[i] for i in order], position=pos[order].tolist()))
    assert np.array_equal(m.position, pos)


def test_robot_state_extras_follow_name() -> None:
    order = RNG.permutation(16)
    target = np.arange(16) * 0.1
    payload = robot_message(name=[ROBOT[i] for i in order], target=target[order].tolist(), tracking_error=[0.0] * 16)
    m = decoder_for(ROBOT, robot_state=True)(payload)
    assert np.array_equal(m.extra["target"], target)


ROBOT_REJECTIONS = [
    (robot_message(name=None), Reject.MISSING_FIELD),  # position alone does not say which robot joint is which
    (robot_message(position=[0.1] * 20), Reject.WRONG_LENGTH),
    (robot_message(name=list(ROBOT[:15])), Reject.WRONG_LENGTH),
    (message(name=list(JOINT_NAMES)), Reject.WRONG_LENGTH),  # the human 20 on a 16-joint robot's key
    (robot_message(name=[*ROBOT[:15], "index_mcp"]), Reject.UNKNOWN_NAME),
    (robot_message(name=[*ROBOT[:15], ROBOT[0]]), Reject.DUPLICATE_NAME),
    (overflow(name=list(ROBOT), position=[0.1] * 15 + [MARK]), Reject.NOT_FINITE),
    (robot_message(target=[0.0] * 20), Reject.WRONG_LENGTH),
    (robot_message(tracking_error="none"), Reject.BAD_TYPE),
]


@pytest.mark.parametrize(("payload", "reason"), ROBOT_REJECTIONS, ids=[r.value for _, r in ROBOT_REJECTIONS])
def test_robot_joints_are_decoded_strictly(payload: bytes, reason: Reject) -> None:
    with pytest.raises(DecodeError) as info:
        decoder_for(ROBOT, robot_state=True)(payload)
    assert info.value.reason is reason, info.value.detail


def test_robot_unknown_name_lists_the_robot_joints() -> None:
    with pytest.raises(DecodeError, match=r"'index_mcp'; valid: joint_0\.0, joint_1\.0, .*joint_15\.0"):
        decoder_for(ROBOT)(robot_message(name=[*ROBOT[:15], "index_mcp"]))


def test_robot_encode_refuses_the_wrong_length_and_nan() -> None:
    with pytest.raises(EncodeError, match=r"expected shape \(16,\) in the robot's command order"):
        encode_joints(np.zeros(20), stamp=1.0, seq=0, joints=joint_set(ROBOT))
    with pytest.raises(EncodeError, match=r"joint_3\.0"):
        encode_joints(np.where(np.arange(16) == 3, np.nan, 0.0), stamp=1.0, seq=0, joints=joint_set(ROBOT))


# ------------------------------------------------------------------------------ fuzzing


def decode_or_reject(data: bytes) -> None:
    try:
        m = decode_joints(data)
    except DecodeError as e:
        assert isinstance(e.reason, Reject)
    else:
        assert_valid(m)


@FUZZ
@given(st.binary(max_size=2048))
def test_arbitrary_bytes_only_ever_reject(data: bytes) -> None:
    decode_or_reject(data)


JSON = st.recursive(
    st.none()
    | st.booleans()
    | st.integers()
    | st.floats(allow_nan=False, allow_infinity=False)
    | st.text(max_size=8)
    | st.sampled_from(JOINT_NAMES),
    lambda inner: st.lists(inner, max_size=22) | st.dictionaries(st.text(max_size=8), inner, max_size=6),
    max_leaves=60,
)


@FUZZ
@given(
    st.dictionaries(
        st.sampled_from(["stamp", "seq", "name", "position", "velocity", "t_x", "extra"]),
        JSON,
        max_size=7,
    )
)
def test_arbitrary_json_objects_only_ever_reject(obj: dict[str, object]) -> None:
    decode_or_reject(json.dumps(obj).encode())


@FUZZ
@given(st.integers(0, 400), st.binary(min_size=1, max_size=8), st.booleans())
def test_corrupted_valid_messages_only_ever_reject(at: int, junk: bytes, replace: bool) -> None:
    good = encode_joints(RNG.uniform(-1, 1, 20), stamp=1.0, seq=1, with_names=True)
    at = min(at, len(good))
    bad = good[:at] + junk + good[at + len(junk) if replace else at :]
    decode_or_reject(bad)


# ------------------------------------------------------------------------------ rate-limited log


class FakeClock:
    def __init__(self) -> None:
        self.now = 100.0

    def __call__(self) -> float:
        return self.now


def test_reject_log_one_line_per_reason_per_period(caplog: pytest.LogCaptureFixture) -> None:
    clock = FakeClock()
    logger = logging.getLogger("test.rejects")
    rl = RejectLog(logger, "handmap/right/glove/joints", period_s=5.0, clock=clock)
    with caplog.at_level(logging.WARNING, logger="test.rejects"):
        for _ in range(1000):
            rl.note("malformed_json", "Expecting value")
            rl.note("wrong_length", "position has 19 values")
        assert len(caplog.records) == 2  # the first of each reason, at once
        clock.now += 5.0
        rl.note("malformed_json", "latest \x00 detail")
        assert len(caplog.records) == 3
        line = caplog.records[-1].getMessage()
        assert "rejected 1000 samples (malformed_json) in the last 5.0 s" in line
        assert "\\x00" in line and "\x00" not in line  # control characters escaped
        rl.flush()
        assert len(caplog.records) == 4
        assert "rejected 999 samples (wrong_length)" in caplog.records[-1].getMessage()
        rl.flush()
        assert len(caplog.records) == 4  # nothing pending
