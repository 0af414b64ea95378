"""A handmap node as a ROS 2 node on rmw_zenoh: its tokens, its publishers and subscribers, its topics.

    ros = RosParticipant(session, config.node_name("mapper", "right"))       # the node's NN token
    commands = ros.publisher(config.topic(config.command_topic, "right"), JOINT_STATE, COMMAND)  # + MP
    commands.put(encode_joint_state(names, positions, stamp_ns))               # + the attachment
    ros.subscribe(topic, JOINT_STATE, mailbox, joint_state_reader(ByName(CANONICAL)))  # + MS
    ros.undeclare()                                                            # (a Node does it at stop)

Wire layout: app/ros2/rmw_zenoh.py; CDR: app/ros2/messages.py. A subscriber, like rmw_zenoh's, refuses a
sample without the attachment; it and a sample whose bytes are not CDR of the topic's type are
counted in the mailbox (`no_attachment`, `not_cdr`; rmw_zenoh_cpp 0.2.0-0.2.3's labelled attachment
as `old_rmw_zenoh_attachment`, with one log line naming the version needed) and rate-limited in the
log, and the last good message stays in force.

A received JointState becomes a JointMessage through an input profile (`InputProfile`), the one
pluggable step from a topic's joint names to the joints the node works in: `ByName` (the default)
takes exactly those joints by name, in any order; a glove profile's channels (a Manus or SenseGlove
driver's JointState) are read by app/glove/ros_input.py. Its stamp
is the attachment's source timestamp and its seq the attachment's sequence number (the publisher's
clock and counter, as handmap's JSON carries them; many drivers leave header.stamp at zero);
header.stamp rides along as `header_stamp` [s].
"""

from __future__ import annotations

import itertools
import logging
import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from app.ros2.messages import RosPayloadError, decode_joint_state
from app.ros2.rmw_zenoh import (
    PUBLISHER,
    SUBSCRIBER,
    Attachment,
    AttachmentError,
    OldAttachmentError,
    RosNameError,
    RosNodeName,
    check_namespace,
    fully_qualified,
    gid,
    topic_key,
)
from app.transport.codec import DecodeError, JointMessage, JointSet, Reject, in_joint_order
from app.transport.mailbox import Mailbox
from app.transport.session import Publisher, Session, StreamQoS, declare_publisher
from app.validate import check_fields

log = logging.getLogger("app.ros2")
HAND = "{hand}"  # in a topic name: replaced by the node's --hand (right, left)
HAND_ID = "{hand_id}"  # in a topic name: replaced by Shadow's id of the hand (rh, lh)
PLACEHOLDERS = (HAND, HAND_ID)


def hand_id(hand: str) -> str:
    """Shadow's id of a hand in ROS names: rh for right, lh for left."""
    return f"{hand[0]}h"


@dataclass(frozen=True)
class RosConfig:
    """The ROS 2 side of a node: its domain, namespace and topic names (relative ones resolve in the namespace)."""

    domain_id: int = 0  # ROS_DOMAIN_ID of the graph to join (the CLI defaults to $ROS_DOMAIN_ID)
    namespace: str = "/"  # the nodes' namespace, e.g. /lab (a leading '/' is added)
    glove_topic: str = "joint_states"  # JointState of the 20 canonical human joints: glove -> mapper
    command_topic: str = f"{HAND}/joint_commands"  # JointState of the robot's joints: mapper -> robot
    array_topic: str = ""  # the command as Float64MultiArray too ("": off), e.g. /forward_position_controller/commands
    state_topic: str = f"{HAND}/robot/joint_states"  # JointState of the measured robot joints: robot -> anyone
    glove_profile: str = ""  # glove profile (name or path) whose channels the glove topic names; "": canonical names
    glove_calibration: Path | None = None  # that profile's calibration file (handmap calibrate)

    def __post_init__(self) -> None:
        check_fields(self, RosNameError, may_be_empty=("array_topic", "glove_profile"))
        if self.glove_calibration is not None and not self.glove_profile:
            raise RosNameError("glove_calibration: goes with a glove_profile (--ros-glove-profile NAME)")
        object.__setattr__(self, "namespace", check_namespace(self.namespace))  # '/' or '/a/b'
        self.node_name("mapper", "right")  # raises RosNameError for a bad domain id
        for template in (self.glove_topic, self.command_topic, self.array_topic, self.state_topic):
            if template:
                self.topic(template, "right")

    def for_hands(self, sides: tuple[str, ...]) -> RosConfig:
        """This configuration for the hands `sides` at once, each on topics of its own: with more than
        one, the default glove topic becomes `{hand}/joint_states` (`/left/joint_states`, ...), and any
        other topic without `{hand}` or `{hand_id}` is refused (RosNameError), since every hand would share it."""
        if len(sides) < 2:
            return self
        default = RosConfig.glove_topic
        config = replace(self, glove_topic=f"{HAND}/{default}") if self.glove_topic == default else self
        shared = [
            (f"--ros-{name.removesuffix('_topic')}-topic", template)
            for name, template in (("glove_topic", config.glove_topic), ("array_topic", config.array_topic),
                                   ("command_topic", config.command_topic), ("state_topic", config.state_topic))
            if template and not any(p in template for p in PLACEHOLDERS)
        ]  # fmt: skip
        if shared:
            flag, template = shared[0]
            example = f"/{HAND}{template}" if template.startswith("/") else f"{HAND}/{template}"
            raise RosNameError(
                f"--hands {','.join(sides)} with {', '.join(f'{f} {t}' for f, t in shared)}: every hand would share "
                f"it; put {HAND} in the name (replaced by {', '.join(sides)}) or {HAND_ID} (replaced by "
                f"{', '.join(map(hand_id, sides))}), e.g. {flag} '{example}'"
            )
        return config

    def node_name(self, role: str, hand: str) -> RosNodeName:
        """The ROS node of one handmap node, e.g. /handmap_right_mapper."""
        return RosNodeName(self.domain_id, self.namespace, f"handmap_{hand}_{role}")

    def topic(self, template: str, hand: str) -> str:
        """The fully qualified topic of a template (one of the *_topic fields) for this hand."""
        return fully_qualified(self.namespace, template.replace(HAND, hand).replace(HAND_ID, hand_id(hand)))


_counters: dict[str, Iterator[int]] = {}
_counters_lock = threading.Lock()


def _entity_ids(zid: str) -> Iterator[int]:
    """The one id counter of a Zenoh session (rmw_zenoh counts node and entity ids per session from 0)."""
    with _counters_lock:
        return _counters.setdefault(zid, itertools.count())


class RosPublisher:
    """Puts CDR payloads with rmw_zenoh's attachment (sequence number from 1, time.time_ns(), GID).

    `closing`: the same ROS publisher (its GID, its sequence numbers) through a second Zenoh publisher of
    the key with other QoS (e.g. blocking, for a finite stream's last message), or None."""

    def __init__(self, publisher: Publisher, gid: bytes, sequence: Iterator[int] | None = None) -> None:
        self.publisher, self.gid = publisher, gid
        self._sequence = itertools.count(1) if sequence is None else sequence
        self.closing: RosPublisher | None = None

    def put(self, payload: bytes) -> None:
        attachment = Attachment(next(self._sequence), time.time_ns(), self.gid)
        self.publisher.put(payload, attachment=attachment.encode())


class RosParticipant:
    """One ROS 2 node on a Zenoh session; `undeclare()` removes its tokens, publishers and subscribers."""

    def __init__(self, session: Session, name: RosNodeName) -> None:
        self.session, self.name = session, name
        self.zid = str(session.zid())
        self._ids = _entity_ids(self.zid)
        self.node_id = next(self._ids)
        self.token = name.node_token(self.zid, self.node_id)
        self._handles: list[Any] = [session.liveliness().declare_token(self.token)]
        log.info("ros2: node %s in domain %d", self.token, name.domain_id)

    def _endpoint(self, kind: str, topic: str, typename: str) -> tuple[str, str]:
        """Declare the endpoint's token; -> (token, data key)."""
        token = self.name.endpoint_token(self.zid, self.node_id, next(self._ids), kind, topic, typename)
        self._handles.append(self.session.liveliness().declare_token(token))
        return token, topic_key(self.name.domain_id, topic, typename)

    def publisher(
        self, topic: str, typename: str, qos: StreamQoS, closing_qos: StreamQoS | None = None
    ) -> RosPublisher:
        """A publisher of typename on the fully qualified topic (its Zenoh side with handmap's stream QoS):
        one ROS publisher (one token, one GID); closing_qos gives it a `closing` twin with that QoS."""
        token, key = self._endpoint(PUBLISHER, topic, typename)
        publisher = declare_publisher(self.session, key, qos, cdr=True)
        self._handles.append(publisher)
        ros = RosPublisher(publisher, gid(token))
        if closing_qos is not None:
            twin = declare_publisher(self.session, key, closing_qos, cdr=True)
            self._handles.append(twin)
            ros.closing = RosPublisher(twin, ros.gid, ros._sequence)
        log.info("ros2: publishing %s on %s", typename, topic)
        return ros

    def subscribe(self, topic: str, typename: str, mailbox: Mailbox[Any], read: Callable[[Any], Any]) -> None:
        """Feed mailbox with read(sample) of every sample on the fully qualified topic."""
        _, key = self._endpoint(SUBSCRIBER, topic, typename)
        self._handles.append(mailbox.subscribe(self.session, key, read))
        log.info("ros2: subscribed to %s on %s", typename, topic)

    def undeclare(self) -> None:
        """Undeclare everything, newest first (the session may be closed already)."""
        for handle in reversed(self._handles):
            try:
                handle.undeclare()
            except Exception as e:
                log.debug("ros2: undeclare failed: %s", e)
        self._handles = []


class InputProfile(Protocol):
    """How a received JointState's named positions become the (n,) positions a node works in."""

    def to_joints(self, names: tuple[str, ...], positions: np.ndarray) -> np.ndarray:
        """(n,) positions [rad] in the node's joint order; raises DecodeError naming what did not fit."""
        ...


@dataclass(frozen=True)
class ByName:
    """The JointState names exactly these joints, each once, in any order (radians as they are)."""

    joints: JointSet

    def to_joints(self, names: tuple[str, ...], positions: np.ndarray) -> np.ndarray:
        return in_joint_order(names, positions, self.joints)


_old_attachment_seen = threading.Event()  # the one log line about rmw_zenoh_cpp 0.2.0-0.2.3 has been written


def read_attachment(sample: Any) -> Attachment:
    """The sample's rmw_zenoh attachment; DecodeError when it has none that fits: old_rmw_zenoh_attachment
    (logged once per process, naming the rmw_zenoh version needed) or no_attachment."""
    data = sample.attachment
    try:
        return Attachment.decode(None if data is None else data.to_bytes())
    except OldAttachmentError as e:
        if not _old_attachment_seen.is_set():
            _old_attachment_seen.set()
            log.warning("ros2: %s sends %s; its samples are dropped and counted", sample.key_expr, e)
        raise DecodeError(Reject.OLD_RMW_ZENOH_ATTACHMENT, str(e)) from None
    except AttachmentError as e:
        raise DecodeError(Reject.NO_ATTACHMENT, str(e)) from None


def joint_state_reader(profile: InputProfile) -> Callable[[Any], JointMessage]:
    """read(sample) -> JointMessage of a JointState sample, for `RosParticipant.subscribe`."""

    def read(sample: Any) -> JointMessage:
        attachment = read_attachment(sample)
        try:
            state = decode_joint_state(sample.payload.to_bytes())
        except RosPayloadError as e:
            raise DecodeError(Reject.NOT_CDR, str(e)) from None
        if attachment.sequence_number < 0:
            raise DecodeError(Reject.BAD_TYPE, f"attachment sequence number {attachment.sequence_number} < 0")
        position = profile.to_joints(state.names, state.positions)
        return JointMessage(
            attachment.source_timestamp_ns / 1e9,
            attachment.sequence_number,
            position,
            extra={"header_stamp": state.stamp_ns / 1e9},
        )

    return read
