"""The wrist pose message on `<prefix>/<hand>/robot/wrist` (REFERENCE.md section 9): where the operator
puts the robot hand's base in a task scene (app/robot/task.py), from the dashboard's gizmo or any
other source, to the robot node.

Wire shape (UTF-8 JSON object, Zenoh encoding `application/json`):

    {"stamp": <float s>, "seq": <int >= 0>, "position": [x, y, z], "orientation": [w, x, y, z],
     "episode": <int >= 0>?}

`position` [m] is the hand's root frame's origin in the scene's world frame (z up, the table's top at
0.05 m); `orientation` its unit quaternion in MuJoCo's and viser's order, w first (normalized on
receipt; one of length below 1e-6 is refused). `episode`, optional, is the robot's episode the pose
was made for (robot/state's `episode`): the robot drops a pose for another episode, so poses in flight
when an episode is reset never pull the base away from its reset pose. `decode_wrist_pose` raises only
`DecodeError`, like the joint codec: a malformed pose never moves the hand, and the last good one stays
in force.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from app.transport.codec import DecodeError, Reject, decode_json_object, encode_json

MIN_QUATERNION_NORM = 1e-6  # a shorter orientation quaternion has no direction: refused


@dataclass(frozen=True, eq=False)
class WristPose:
    """position (3,) [m]; orientation (4,) unit quaternion, w x y z; stamp [s, time.time()]; seq."""

    position: np.ndarray
    orientation: np.ndarray
    stamp: float
    seq: int
    episode: int | None = None  # the episode it was made for; None: any


def encode_wrist_pose(
    position: np.ndarray, orientation: np.ndarray, seq: int, stamp: float | None = None, episode: int | None = None
) -> bytes:
    """The message for one pose (stamp: now when None; episode: None for any); raises EncodeError for NaN
    or infinity."""
    p, q = np.asarray(position, dtype=float).tolist(), np.asarray(orientation, dtype=float).tolist()
    message = {"stamp": time.time() if stamp is None else stamp, "seq": seq, "position": p, "orientation": q}
    return encode_json(message if episode is None else {**message, "episode": episode})


def decode_wrist_pose(payload: bytes | bytearray | memoryview) -> WristPose:
    """The message's pose, its quaternion normalized; raises DecodeError naming the field at fault."""
    obj = decode_json_object(payload)
    for name in ("stamp", "seq", "position", "orientation"):
        if name not in obj:
            raise DecodeError(Reject.MISSING_FIELD, f"no {name!r}; a wrist pose has stamp, seq, position, orientation")
    stamp, seq = obj["stamp"], obj["seq"]
    if type(stamp) not in (int, float) or not math.isfinite(stamp):
        raise DecodeError(Reject.BAD_TYPE, "stamp: expected a number [s]")
    if type(seq) is not int or seq < 0:
        raise DecodeError(Reject.BAD_TYPE, "seq: expected an integer >= 0")
    episode = obj.get("episode")
    if episode is not None and (type(episode) is not int or episode < 0):
        raise DecodeError(Reject.BAD_TYPE, "episode: expected an integer >= 0 (robot/state's episode), or leave it out")
    position = _vector(obj, "position", 3, "[x, y, z] in metres")
    orientation = _vector(obj, "orientation", 4, "a quaternion [w, x, y, z]")
    norm = float(np.linalg.norm(orientation))
    if norm < MIN_QUATERNION_NORM:
        raise DecodeError(Reject.BAD_TYPE, f"orientation: a quaternion of length {norm:.3g} has no direction")
    return WristPose(position, orientation / norm, float(stamp), seq, episode)


def _vector(obj: dict[str, Any], name: str, n: int, what: str) -> np.ndarray:
    values = obj[name]
    if not isinstance(values, list) or any(type(v) not in (int, float) for v in values):
        raise DecodeError(Reject.BAD_TYPE, f"{name}: expected {what}")
    if len(values) != n:
        raise DecodeError(Reject.WRONG_LENGTH, f"{name} has {len(values)} values; expected {what}")
    try:
        out = np.array(values, dtype=np.float64)
    except OverflowError:
        raise DecodeError(Reject.NOT_FINITE, f"{name}: a number too large for a float") from None
    if not np.all(np.isfinite(out)):
        raise DecodeError(Reject.NOT_FINITE, f"{name}: {values}")
    return out
