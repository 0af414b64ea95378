"""The JSON message of REFERENCE.md section 9: JointState-shaped angles, encoded fast, decoded strictly.

Wire shape (UTF-8 JSON object, Zenoh encoding `application/json`):

    {"stamp": <float s>, "seq": <int >= 0>, "name": [<20 names>]?, "position": [<20 rad>],
     "velocity": [<20 rad/s>]?, <extra>...}

- `name` may be omitted when `position` is in canonical order (REFERENCE.md section 1); when present it
  must name each of the 20 canonical joints once, in any order, and `position` / `velocity`
  follow it. Decoding always returns canonical order.
- A robot profile's `robot/command` and `robot/state` carry the robot's own joints instead
  (`decoder_for(profile.command_order)`, `encode_joints(..., names=...)`): `name` is then required
  and must name each of the robot's joints once, in any order; decoding returns the robot's command
  order. The glove key always carries the 20 canonical human joints.
- Any other top-level field is kept in `JointMessage.extra` (e.g. stage timestamps for the
  latency split, `"t_mapped": 1.7e9`). Extra values must be a string, a finite number, a bool,
  null, or a flat list of finite numbers.

A `robot/state` decoder (`decoder_for(names, robot_state=True)`, `decode_robot_state` for the 20
canonical joints) also checks the per-joint extras `target` and `tracking_error`: one number per
joint each, when present, following `name` like `position` (reordered alike).

`decode` never raises anything but `DecodeError`, whose `reason` is one `Reject` member: that is
what the mailbox counts and the rate-limited log names. Nothing the network sends gets past it
as anything else (fuzzed in tests/test_codec.py).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from enum import StrEnum
from typing import Any

import numpy as np
import orjson

from app.errors import HandmapError
from app.joints import JOINT_NAMES

MAX_PAYLOAD_BYTES = 64 * 1024  # a 20-joint message is ~0.5 KiB; anything above 64 KiB is rejected unread
MAX_EXTRA_FIELDS = 64  # extra top-level fields beyond stamp, seq, name, position, velocity
MAX_EXTRA_LIST = 1024  # longest list allowed as an extra value
MAX_STRING = 1024  # longest string allowed as an extra value
_RESERVED = ("stamp", "seq", "name", "position", "velocity")
_SEQ_MAX = 2**63 - 1
STATE_VECTORS = ("target", "tracking_error", "setpoint")  # per-joint extras of a robot/state message, following `name`


class Reject(StrEnum):
    """Why a payload was rejected; the value is what counters and logs show."""

    TOO_LARGE = "too_large"  # more than MAX_PAYLOAD_BYTES
    NOT_UTF8 = "not_utf8"  # bytes that are not UTF-8 text
    MALFORMED_JSON = "malformed_json"  # not JSON (also: empty, NaN/Infinity literals, too deep)
    NOT_OBJECT = "not_object"  # JSON, but not an object
    MISSING_FIELD = "missing_field"  # no stamp, seq or position
    BAD_TYPE = "bad_type"  # a field of the wrong type (a string where a number goes, ...)
    WRONG_LENGTH = "wrong_length"  # position, name or velocity not one value per expected joint
    UNKNOWN_NAME = "unknown_name"  # a name that is not one of the expected joints
    DUPLICATE_NAME = "duplicate_name"  # a joint named twice
    NOT_FINITE = "not_finite"  # a number that overflows to infinity (1e999)
    NOT_CDR = "not_cdr"  # a ROS 2 sample whose bytes are not a CDR message of the topic's type
    NO_ATTACHMENT = "no_attachment"  # a ROS 2 sample without rmw_zenoh's attachment (as a ROS subscriber drops it)
    OLD_RMW_ZENOH_ATTACHMENT = "old_rmw_zenoh_attachment"  # rmw_zenoh_cpp 0.2.0-0.2.3's labelled attachment
    NOT_NEWER = "not_newer"  # a stamp not after the newest accepted one (a replay, a late or duplicate sample)
    FUTURE_STAMP = "future_stamp"  # a stamp further ahead of this machine's clock than a mailbox allows


class CodecError(HandmapError):
    """Base of the codec's errors."""


class DecodeError(CodecError):
    """A payload that is not a valid joint message; `reason` says which rule it broke."""

    def __init__(self, reason: Reject, detail: str) -> None:
        super().__init__(f"{reason.value}: {detail}")
        self.reason = reason
        self.detail = detail


class EncodeError(CodecError):
    """Joint values that must not go on the wire (wrong shape, NaN/inf, a reserved extra field)."""


@dataclass(frozen=True, slots=True, eq=False)
class JointMessage:
    """A decoded joint message.

    stamp: sender's time.time() when it sent [s]; seq: sender's counter, increasing by 1.
    position: (n,) [rad] and velocity: (n,) [rad/s] or None, both in the decoder's joint order
    (the 20 canonical joints, or a robot's command joints).
    extra: every other top-level field, as sent (e.g. stage timestamps [s]).
    """

    stamp: float
    seq: int
    position: np.ndarray
    velocity: np.ndarray | None = None
    extra: dict[str, Any] = field(default_factory=dict)


@dataclass(frozen=True, eq=False)
class JointSet:
    """The joints a message carries, in the order the program uses: names (n,), their index, and
    whether `name` may be left out (only for the canonical 20, whose order REFERENCE.md section 1 fixes)."""

    names: tuple[str, ...]
    name_optional: bool
    index: dict[str, int] = field(init=False)  # name -> position in names
    listed: list[str] = field(init=False)  # names as a list (what the `name` field holds)

    def __post_init__(self) -> None:
        object.__setattr__(self, "index", {n: i for i, n in enumerate(self.names)})
        object.__setattr__(self, "listed", list(self.names))
        if len(self.index) != len(self.names):
            raise ValueError(f"joint names must be unique, got {self.names}")

    def describe(self) -> str:
        if self.name_optional:
            return "<finger>_<abd|mcp|pip|dip> for thumb, index, middle, ring, little (REFERENCE.md section 1)"
        return ", ".join(self.names)


CANONICAL = JointSet(JOINT_NAMES, name_optional=True)


def joint_set(names: Sequence[str]) -> JointSet:
    """The JointSet for a name list: CANONICAL for the 20 canonical joints in order, else a robot's."""
    names = tuple(names)
    return CANONICAL if names == JOINT_NAMES else JointSet(names, name_optional=False)


# ---------------------------------------------------------------------------------------- encode


def encode_json(obj: Any) -> bytes:
    """A JSON-ready object (numpy arrays allowed) -> compact UTF-8 JSON bytes; raises EncodeError.

    orjson writes the shortest repr of every float (round-trips exactly) in ~1/8 of json.dumps's
    time. NaN and infinity are refused, naming where they are (e.g. `theta_r[3]`): orjson would
    write them as null, which a receiver cannot tell from a missing value.
    """
    try:
        data = orjson.dumps(obj, option=orjson.OPT_SERIALIZE_NUMPY)
    except TypeError as e:  # orjson.JSONEncodeError: unsupported type, nesting, ...
        raise EncodeError(f"not JSON-ready (numbers, strings, bools, lists, arrays): {e}") from None
    if b"null" in data:  # NaN and infinity came out as null (or a None or a string holds "null"): look
        where = _non_finite(obj, "")
        if where is not None:
            raise EncodeError(f"{where or 'the value'}: NaN or infinity cannot go on the wire; numbers must be finite")
    return data


def _non_finite(obj: Any, path: str) -> str | None:
    """The path of the first NaN or infinity in obj (e.g. `k[3]`), or None."""
    if isinstance(obj, float | np.floating):
        return None if math.isfinite(obj) else path
    if isinstance(obj, np.ndarray):
        if obj.dtype.kind not in "fc":
            return None
        bad = np.flatnonzero(~np.isfinite(obj))
        return None if not len(bad) else path + "".join(f"[{i}]" for i in np.unravel_index(bad[0], obj.shape))
    if isinstance(obj, dict):
        items: Any = ((f"{path}.{k}" if path else str(k), v) for k, v in obj.items())
    elif isinstance(obj, list | tuple):
        items = ((f"{path}[{i}]", v) for i, v in enumerate(obj))
    else:
        return None
    for where, value in items:
        found = _non_finite(value, where)
        if found is not None:
            return found
    return None


def _vector(values: Any, what: str, joints: JointSet) -> np.ndarray:
    arr = np.ascontiguousarray(values, dtype=np.float64)
    n = len(joints.names)
    if arr.shape != (n,):
        order = "canonical joint order" if joints.name_optional else "the robot's command order"
        raise EncodeError(f"{what}: expected shape ({n},) in {order}, got {arr.shape}")
    finite = np.isfinite(arr)
    if not finite.all():
        bad = [joints.names[i] for i in np.flatnonzero(~finite)]
        raise EncodeError(f"{what}: values must be finite; not for {', '.join(bad)}")
    return arr


def encode_joints(
    position: Any,
    *,
    stamp: float,
    seq: int,
    velocity: Any | None = None,
    extra: dict[str, Any] | None = None,
    with_names: bool = False,
    joints: JointSet = CANONICAL,
) -> bytes:
    """(n,) angles [rad] in `joints` order (default: the canonical 20) -> UTF-8 JSON bytes of REFERENCE.md section 9.

    stamp [s] (usually time.time()), seq >= 0. velocity: (n,) [rad/s] or None. extra: more
    top-level fields (names other than stamp, seq, name, position, velocity). with_names adds the
    `name` list (~300 bytes; receivers do not need it for canonical order); a robot's joints always
    carry it. Raises EncodeError.
    ~3 us for 20 joints on the 2-core dev machine; floats round-trip exactly.
    """
    if not math.isfinite(stamp):
        raise EncodeError(f"stamp must be a finite number of seconds, got {stamp!r}")
    if isinstance(seq, bool) or not isinstance(seq, int | np.integer) or not 0 <= seq <= _SEQ_MAX:
        raise EncodeError(f"seq must be an integer in 0..2**63-1, got {seq!r}")
    message: dict[str, Any] = {"stamp": float(stamp), "seq": int(seq)}
    if with_names or not joints.name_optional:
        message["name"] = joints.listed
    message["position"] = _vector(position, "position", joints)
    if velocity is not None:
        message["velocity"] = _vector(velocity, "velocity", joints)
    if extra:
        clash = [k for k in extra if k in _RESERVED]
        if clash:
            raise EncodeError(f"extra fields {clash} clash with the message fields {', '.join(_RESERVED)}")
        message.update(extra)
    return encode_json(message)


# ---------------------------------------------------------------------------------------- decode


def _fail(reason: Reject, detail: str) -> DecodeError:
    return DecodeError(reason, detail)


def _short(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def decode_json_object(payload: bytes | bytearray | memoryview) -> dict[str, Any]:
    """Bytes -> a JSON object (dict), with the size cap, strict UTF-8 and no NaN/Infinity literals.

    The first half of `decode_joints`, for other JSON messages (metrics, configuration).
    Raises DecodeError (TOO_LARGE, NOT_UTF8, MALFORMED_JSON, NOT_OBJECT).
    """
    size = len(payload)
    if size > MAX_PAYLOAD_BYTES:
        raise _fail(Reject.TOO_LARGE, f"{size} bytes; at most {MAX_PAYLOAD_BYTES} are read")
    data = bytes(payload)
    if not data:
        raise _fail(Reject.MALFORMED_JSON, "empty payload (a delete, or nothing sent)")
    try:  # orjson: strict UTF-8 and RFC 8259 (no NaN/Infinity literals), depth capped at 1024
        obj = orjson.loads(data)
    except orjson.JSONDecodeError as e:
        message = str(e)
        if "UTF-8" in message:
            raise _fail(Reject.NOT_UTF8, message[:120]) from None
        if "infinity" in message:  # a literal such as 1e999
            raise _fail(Reject.NOT_FINITE, message[:120]) from None
        raise _fail(Reject.MALFORMED_JSON, message[:120]) from None
    except RecursionError:
        raise _fail(Reject.MALFORMED_JSON, "nested too deeply") from None
    if not isinstance(obj, dict):
        raise _fail(Reject.NOT_OBJECT, f"expected a JSON object {{...}}, got {type(obj).__name__}")
    return obj


def _numbers(values: Any, field_name: str) -> list[float]:
    if not isinstance(values, list):
        raise _fail(Reject.BAD_TYPE, f"{field_name} must be a list of numbers, got {type(values).__name__}")
    for v in values:
        tv = type(v)
        if tv is not float and tv is not int:
            raise _fail(Reject.BAD_TYPE, f"{field_name} holds {_short(v)}; expected numbers [rad]")
    return values


def _extra_value(key: str, value: Any) -> None:
    tv = type(value)
    if value is None or tv is bool or tv is int:
        return
    if tv is float:
        if not math.isfinite(value):
            raise _fail(Reject.NOT_FINITE, f"{key} = {value}")
        return
    if tv is str:
        if len(value) > MAX_STRING:
            raise _fail(Reject.BAD_TYPE, f"{key}: string of {len(value)} chars; at most {MAX_STRING}")
        return
    if tv is list:
        if len(value) > MAX_EXTRA_LIST:
            raise _fail(Reject.BAD_TYPE, f"{key}: list of {len(value)}; at most {MAX_EXTRA_LIST}")
        for v in _numbers(value, key):
            if not math.isfinite(v):
                raise _fail(Reject.NOT_FINITE, f"{key} holds {v}")
        return
    raise _fail(
        Reject.BAD_TYPE,
        f"{key}: extra fields must be numbers, strings, bools, null or number lists",
    )


def decoder_for(names: Sequence[str], *, robot_state: bool = False) -> Callable[[bytes], JointMessage]:
    """A strict decoder (UTF-8 JSON bytes -> JointMessage, (n,) arrays in `names` order) for messages
    that carry exactly these joints; robot_state also checks `target` and `tracking_error`.
    The decoder raises only DecodeError. For the 20 canonical joints: `decode_joints`."""
    joints = joint_set(names)

    def decode(payload: bytes | bytearray | memoryview) -> JointMessage:
        obj = decode_json_object(payload)
        try:
            return _joints(obj, joints, robot_state)
        except OverflowError:  # an integer literal too large for a float, e.g. 1 followed by 400 zeros
            raise _fail(Reject.NOT_FINITE, "a number too large for a float") from None

    return decode


decode_joints = decoder_for(JOINT_NAMES)  # the 20 canonical joints (glove, fps_hand)
decode_robot_state = decoder_for(JOINT_NAMES, robot_state=True)  # a D-H robot's robot/state


def _sized(values: list[Any], key: str, n: int) -> list[Any]:
    if len(values) != n:
        raise _fail(Reject.WRONG_LENGTH, f"{key} has {len(values)} values; expected {n}")
    return values


def _joints(obj: dict[str, Any], joints: JointSet, robot_state: bool) -> JointMessage:
    try:
        stamp, seq, position = obj["stamp"], obj["seq"], obj["position"]
    except KeyError as e:
        raise _fail(Reject.MISSING_FIELD, f"no {e.args[0]!r}; a message needs stamp, seq and position") from None
    ts = type(stamp)
    if ts is not float and ts is not int:
        raise _fail(Reject.BAD_TYPE, f"stamp must be a number of seconds, got {_short(stamp)}")
    if not math.isfinite(stamp):
        raise _fail(Reject.NOT_FINITE, f"stamp = {stamp}")
    if type(seq) is not int or not 0 <= seq <= _SEQ_MAX:
        raise _fail(Reject.BAD_TYPE, f"seq must be an integer in 0..2**63-1, got {_short(seq)}")
    n = len(joints.names)
    _sized(_numbers(position, "position"), "position", n)
    velocity = obj.get("velocity")
    if velocity is not None:
        _sized(_numbers(velocity, "velocity"), "velocity", n)
    names = obj.get("name")
    if names is None and not joints.name_optional:
        raise _fail(Reject.MISSING_FIELD, f"no 'name'; this robot's joints travel by name: {joints.describe()}")
    names = None if names is None or names == joints.listed else _check_names(names, joints)  # None: in order
    extra = {}
    if len(obj) > 3:
        extra = {k: v for k, v in obj.items() if k not in _RESERVED}
        if len(extra) > MAX_EXTRA_FIELDS:
            raise _fail(Reject.BAD_TYPE, f"{len(extra)} extra fields; at most {MAX_EXTRA_FIELDS}")
        for k, v in extra.items():
            _extra_value(k, v)
        if robot_state:
            for key in STATE_VECTORS:
                value = extra.get(key)
                if value is None:
                    continue
                if not isinstance(value, list):
                    raise _fail(Reject.BAD_TYPE, f"{key} must be a list of {n} numbers [rad], got {_short(value)}")
                _sized(value, key, n)
                if names is not None:
                    extra[key] = _in_order(names, joints, value).tolist()
    pos = np.array(position, dtype=np.float64)
    vel = None if velocity is None else np.array(velocity, dtype=np.float64)
    if not np.isfinite(pos).all():
        raise _fail(Reject.NOT_FINITE, "position holds a number that overflows (e.g. 1e999)")
    if vel is not None and not np.isfinite(vel).all():
        raise _fail(Reject.NOT_FINITE, "velocity holds a number that overflows (e.g. 1e999)")
    if names is not None:
        pos = _in_order(names, joints, pos)
        if vel is not None:
            vel = _in_order(names, joints, vel)
    return JointMessage(float(stamp), seq, pos, vel, extra)


def in_joint_order(names: Sequence[str], values: np.ndarray, joints: JointSet) -> np.ndarray:
    """values (n,) given under names (each of joints once, any order) -> (n,) in joints order.

    For messages that carry names of their own (a ROS 2 JointState); raises DecodeError like decode."""
    names = _check_names(list(names), joints)
    values = np.asarray(values, dtype=np.float64)
    if values.shape != (len(names),):
        raise _fail(Reject.WRONG_LENGTH, f"{len(names)} names but {values.size} positions")
    if not np.isfinite(values).all():
        raise _fail(Reject.NOT_FINITE, "position holds NaN or infinity")
    return _in_order(names, joints, values)


def _in_order(names: list[str], joints: JointSet, values: Any) -> np.ndarray:
    """Values given under names (checked: each of joints once) -> (n,) array in joints order."""
    out = np.empty(len(joints.names))
    out[[joints.index[name] for name in names]] = values
    return out


def _check_names(names: Any, joints: JointSet) -> list[str]:
    if not isinstance(names, list) or not all(type(n) is str for n in names):
        raise _fail(Reject.BAD_TYPE, "name must be a list of joint name strings")
    n = len(joints.names)
    if len(names) != n:
        raise _fail(Reject.WRONG_LENGTH, f"name has {len(names)} entries; expected {n}")
    known = joints.index
    unknown = [name for name in names if name not in known]
    if unknown:
        raise _fail(Reject.UNKNOWN_NAME, f"unknown joint {_short(unknown[0])}; valid: {joints.describe()}")
    if len(set(names)) != n:
        twice = next(name for name in names if names.count(name) > 1)
        raise _fail(Reject.DUPLICATE_NAME, f"joint {twice!r} named twice")
    return names
