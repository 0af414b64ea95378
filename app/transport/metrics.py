"""The `mapper/metrics` message (REFERENCE.md section 9): one msgspec schema that the mapper node
encodes and every observer (the dashboard's RemoteMapper, recorders, tests) decodes strictly.

A flat JSON object. Every message carries the status fields (`MetricsStatus`); a message about a
mapping cycle (it has `seq`) carries the cycle's fields too (`MetricsCycle`). Fields not in the
schema are ignored on decoding, so a newer mapper's extra fields do not break an older dashboard.
Numbers must be finite, counts non-negative integers; the vectors must have one value per joint
(`theta_h` the 20 canonical joints, `k`, `theta_r`, `theta_mapped` the `robot_joints`).
"""

from __future__ import annotations

from typing import Annotated, Any

import msgspec
import numpy as np

from app.joints import JOINT_NAMES, N_JOINTS
from app.transport.codec import MAX_PAYLOAD_BYTES, DecodeError, Reject, encode_json

_LARGEST = float(np.finfo(np.float64).max)
Finite = Annotated[float, msgspec.Meta(ge=-_LARGEST, le=_LARGEST)]  # the bounds refuse inf and NaN
Count = Annotated[int, msgspec.Meta(ge=0)]
Vector = list[Finite]

PHASES = {  # the node's start-up phase (metrics `phase`) -> what it is doing, as the dashboard says it
    "compiling": "loading the mapping kernels (compiled on a first start: up to a minute)",
    "normalization": "computing normalization bounds",
    "waiting": "waiting for glove samples",
    "mapping": "mapping",
}
READY_PHASES = ("waiting", "mapping")  # the phases of a node that maps the glove samples it gets


class MailboxCounters(msgspec.Struct):
    """A mailbox's counters (app/transport/mailbox.py MailboxStats)."""

    received: Count
    taken: Count
    dropped: Count
    rejected: Count
    rejected_by_reason: dict[str, Count] = msgspec.field(default_factory=dict)


class MetricsStatus(msgspec.Struct, kw_only=True):
    """The mapper's state, in every metrics message. Times from time.time() [s]."""

    stamp: Finite
    phase: str | None = None  # one of PHASES (None: a mapper that does not say)
    stale: bool
    glove_rate_hz: Finite
    engaged: bool
    engage_reason: Annotated[str, msgspec.Meta(max_length=200)]
    engaged_since: Finite
    glove: MailboxCounters
    robot_state: MailboxCounters | None = None
    clipped_human: Count
    velocity_limited: Count
    map_failures: Count
    out_of_order: Count
    not_commanded: Count
    glove_restarts: Count
    config_version: Count
    config_rejected: Count


class MetricsCycle(MetricsStatus, kw_only=True):
    """The status and one mapping cycle. Angles [rad], durations [us], times [s]."""

    seq: Count  # the glove sample's seq, = the command's
    commanded: bool  # a command was published (False while disengaged)
    D: Finite  # Generalized Distance of the optimized mapping
    D_k1: Finite  # ... of the fixed k = 1 mapping
    D_uniform: Finite  # D with every point weighted alike (= D under the default weights, `power`)
    D_k1_uniform: Finite  # ... of the k = 1 mapping
    weights: Annotated[str, msgspec.Meta(max_length=40)]  # the point weights in force: a preset's name
    # (auto: the one it chose) or "custom" (app/mapping/weights.py; app/mapping/remote.py checks the name)
    robot_joints: list[str]  # the robot's command joints, the order of k, theta_r, theta_mapped
    k: Vector
    theta_h: Vector  # (20,) human angles as received
    theta_r: Vector | None  # the command published (after the velocity limit); not commanded: the last one
    # published, None before the first
    theta_mapped: Vector  # the mapping's target (before the velocity limit)
    iterations: Count
    evaluations: Count
    clipped: Count
    optimizer: str
    cycle_us: Finite
    glove_stamp: Finite
    t_received: Finite
    t_published: Finite
    latency_us: Finite


# The counters status_of collects, and the mailbox counts it shows of the glove's.
COUNTERS = ("clipped_human", "velocity_limited", "map_failures", "out_of_order", "glove_restarts", "not_commanded",
             "config_version", "config_rejected")  # fmt: skip
MAILBOX_COUNTS = ("received", "taken", "dropped", "rejected")


def _builtin(value: Any) -> Any:
    if isinstance(value, np.generic):  # a numpy scalar among the counts
        return value.item()
    raise NotImplementedError(f"{type(value).__name__} is not part of a metrics message")


def encode_metrics(message: MetricsStatus) -> bytes:
    """The message as JSON bytes; EncodeError when a number is not finite."""
    return encode_json(msgspec.to_builtins(message, enc_hook=_builtin))


def _check_lengths(cycle: MetricsCycle, robot_joints: tuple[str, ...]) -> None:
    if tuple(cycle.robot_joints) != robot_joints:
        shown = ", ".join(cycle.robot_joints)[:80]
        raise DecodeError(Reject.BAD_TYPE, f"robot_joints must be {', '.join(robot_joints)}, got {shown}")
    for key, n in (("theta_h", N_JOINTS), ("k", len(robot_joints)), ("theta_r", len(robot_joints)),
                   ("theta_mapped", len(robot_joints))):  # fmt: skip
        value = getattr(cycle, key)
        if value is not None and len(value) != n:
            raise DecodeError(Reject.WRONG_LENGTH, f"{key} must be a list of {n} numbers")


def decode_metrics(payload: bytes, robot_joints: tuple[str, ...] = JOINT_NAMES) -> MetricsStatus:
    """A metrics payload -> MetricsCycle (it has `seq`) or MetricsStatus; raises DecodeError.

    robot_joints: the joints the observer expects (a mapper driving another robot is refused)."""
    if len(payload) > MAX_PAYLOAD_BYTES:
        raise DecodeError(Reject.TOO_LARGE, f"{len(payload)} bytes, at most {MAX_PAYLOAD_BYTES}")
    try:
        obj = msgspec.json.decode(payload)
    except msgspec.DecodeError as e:
        raise DecodeError(Reject.MALFORMED_JSON, str(e)) from None
    if not isinstance(obj, dict):
        raise DecodeError(Reject.NOT_OBJECT, f"a JSON object is needed, got {type(obj).__name__}")
    try:
        message = msgspec.convert(obj, MetricsCycle if "seq" in obj else MetricsStatus)
    except msgspec.ValidationError as e:
        raise DecodeError(Reject.BAD_TYPE, str(e)) from None
    if message.phase is not None and message.phase not in PHASES:
        raise DecodeError(Reject.BAD_TYPE, f"phase must be one of {', '.join(PHASES)}, got {message.phase[:40]}")
    if isinstance(message, MetricsCycle):
        _check_lengths(message, robot_joints)
    return message


def status_of(message: MetricsStatus) -> dict[str, Any]:
    """The status an observer shows: stale, engaged, engage_reason, engaged_since, glove_rate_hz,
    config_version, phase and the counters (a dict of integers, the glove's mailbox among them)."""
    counters: dict[str, Any] = {key: getattr(message, key) for key in COUNTERS}
    counters["glove"] = {key: getattr(message.glove, key) for key in MAILBOX_COUNTS}
    return {
        "stale": message.stale,
        "engaged": message.engaged,
        "engage_reason": message.engage_reason,
        "glove_rate_hz": message.glove_rate_hz,
        "engaged_since": message.engaged_since,
        "config_version": message.config_version,
        "phase": message.phase,
        "counters": counters,
    }
