"""rmw_zenoh's wire layout: topic names, data keys, liveliness tokens, the QoS string and the attachment.

The layout follows the `jazzy` branch of ros2/rmw_zenoh (rmw_zenoh_cpp on Zenoh 1.x; Kilted and Rolling
write the same chunks), checked against its `docs/design.md` and `liveliness_utils.cpp`,
`attachment_helpers.cpp`, `rmw_publisher_data.cpp`, `rmw_subscription_data.cpp` and `qos.cpp`:

- data key `<domain>/<fully qualified topic without its leading />/<DDS type>/<type hash>`, e.g.
  `0/joint_states/sensor_msgs::msg::dds_::JointState_/RIHS01_a13e...` (the inner `/` of a namespaced
  topic stay: `0/lab/joint_states/...`);
- liveliness tokens, one per node (`NN`), publisher (`MP`) and subscriber (`MS`):
  `@ros2_lv/<domain>/<zid>/<node id>/<entity id>/<kind>/<enclave>/<namespace>/<node>` and, for a
  publisher or subscriber, `/<topic>/<DDS type>/<type hash>/<qos>`; every name chunk is mangled (each
  `/` replaced by `%`, the root namespace and an unset enclave are `%`); a node's entity id repeats
  its node id; ids count from 0 per session;
- the QoS string `<reliability>:<durability>:<history>,<depth>:<deadline s>,<ns>:<lifespan s>,<ns>:
  <liveliness>,<lease s>,<ns>`, each field empty where it equals rmw_zenoh's default (reliable,
  volatile, keep last, depth 42, infinite durations, automatic liveliness): `::,10:,:,:,,` for the
  ROS default profile (depth 10);
- the attachment on every sample, 33 bytes: sequence number (int64 LE, from 1), source timestamp
  (int64 LE, ns since the epoch), 0x10 (the GID's length) and the 16-byte GID; an rmw_zenoh
  subscriber drops a sample without one. rmw_zenoh_cpp 0.2.0-0.2.3 (the first Jazzy releases) wrote
  a labelled attachment instead, 77 bytes: each field after its name as a length-prefixed string
  (`sequence_number`, `source_timestamp`, `source_gid`); it is recognized (OldAttachmentError) so
  that a subscriber can say which rmw_zenoh version it needs, not read. The GID is rmw_zenoh's: the
  XXH3-128 hash of the entity's liveliness token, its low 64 bits then its high 64 bits, each little
  endian (what `ros2 topic info -v` shows and `MessageInfo.publisher_gid` carries).
"""

from __future__ import annotations

import re
import struct
from dataclasses import dataclass

import xxhash

from app.errors import HandmapError
from app.ros2.messages import dds_type_name, type_hash

LIVELINESS_PREFIX = "@ros2_lv"
NODE, PUBLISHER, SUBSCRIBER = "NN", "MP", "MS"
GID_BYTES = 16
_ATTACHMENT = struct.Struct("<qqB")
ATTACHMENT_BYTES = _ATTACHMENT.size + GID_BYTES  # 33
_TOKEN = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")  # one chunk of a ROS name (REP 144 / topic_and_service_names)


class RosNameError(HandmapError):
    """A ROS 2 setting that ROS would refuse: domain id, node, namespace or topic name (says what would work)."""


class AttachmentError(HandmapError):
    """Bytes that are not rmw_zenoh's 33-byte attachment (says what was found)."""


class OldAttachmentError(AttachmentError):
    """rmw_zenoh_cpp 0.2.0-0.2.3's labelled attachment (77 bytes): a publisher on a too old rmw_zenoh."""


NEEDED_RMW_ZENOH = "rmw_zenoh_cpp 0.2.4 or later"  # the first with the 33-byte attachment
# the labelled attachment's start: the length-prefixed name of its first field
_OLD_ATTACHMENT_START = bytes([len(b"sequence_number")]) + b"sequence_number"
OLD_ATTACHMENT_BYTES = 77  # 3 names (16 + 17 + 11 bytes with their lengths), 2 int64, 0x10 + a 16-byte GID


def _check_tokens(name: str, what: str) -> None:
    for token in name.strip("/").split("/"):
        if not _TOKEN.fullmatch(token):
            raise RosNameError(
                f"{what} {name!r}: each part between '/' must be letters, digits and '_', not starting "
                "with a digit (e.g. 'joint_states', '/lab/right/joint_commands')"
            )


def check_node_name(name: str) -> str:
    """name, if it is a valid ROS 2 node name (one token, e.g. 'handmap_right_mapper')."""
    if "/" in name:
        raise RosNameError(f"node name {name!r}: one token without '/' (e.g. 'handmap_right_mapper')")
    _check_tokens(name, "node name")
    return name


def check_namespace(namespace: str) -> str:
    """The namespace as ROS writes it: '/' (the root) or '/a/b' (a leading '/' is added)."""
    if namespace in ("", "/"):
        return "/"
    namespace = namespace if namespace.startswith("/") else "/" + namespace
    if namespace.endswith("/") or "//" in namespace:
        raise RosNameError(f"namespace {namespace!r}: no trailing or doubled '/' (e.g. '/lab')")
    _check_tokens(namespace, "namespace")
    return namespace


def fully_qualified(namespace: str, topic: str) -> str:
    """The topic's fully qualified name: absolute ('/x') as given, relative ('x') under the namespace."""
    if not topic or topic.endswith("/") or "//" in topic or topic.startswith("~"):
        raise RosNameError(f"topic {topic!r}: e.g. 'joint_states' (in the namespace) or '/joint_states' (absolute)")
    _check_tokens(topic, "topic")
    if topic.startswith("/"):
        return topic
    namespace = check_namespace(namespace)
    return f"{namespace.rstrip('/')}/{topic}"


def mangle(name: str) -> str:
    """A name as one key chunk: every '/' replaced by '%'; an empty name is '%'."""
    return name.replace("/", "%") or "%"


def topic_key(domain_id: int, topic: str, typename: str) -> str:
    """The data key of a fully qualified topic carrying typename (e.g. sensor_msgs/msg/JointState)."""
    return f"{domain_id}/{topic.removeprefix('/')}/{dds_type_name(typename)}/{type_hash(typename)}"


@dataclass(frozen=True)
class RosQos:
    """The QoS an endpoint announces (rmw/types.h values); default: ROS 2's default profile, depth 10."""

    reliable: bool = True  # RELIABLE (1), else BEST_EFFORT (2)
    transient_local: bool = False  # TRANSIENT_LOCAL (1), else VOLATILE (2)
    keep_all: bool = False  # KEEP_ALL (2), else KEEP_LAST (1) with depth
    depth: int = 10  # samples kept (KEEP_LAST)

    def token(self) -> str:
        """The QoS chunk of a liveliness token, fields at rmw_zenoh's defaults left empty."""
        reliability = "" if self.reliable else "2"
        durability = "1" if self.transient_local else ""
        history = "2" if self.keep_all else ""
        depth = "" if self.depth == 42 else str(self.depth)
        return f"{reliability}:{durability}:{history},{depth}:,:,:,,"


DEFAULT_QOS = RosQos()


@dataclass(frozen=True)
class RosNodeName:
    """Where a node sits in the ROS graph: domain, namespace ('/' or '/a/b'), name, enclave."""

    domain_id: int
    namespace: str
    name: str
    enclave: str = "/"  # the SROS enclave; '/' (none) is mangled to '%', as rmw_zenoh writes an unset one

    def __post_init__(self) -> None:
        if not 0 <= self.domain_id <= 232:
            raise RosNameError(f"domain id {self.domain_id}: ROS 2 domain ids are 0..232 (default 0)")
        object.__setattr__(self, "namespace", check_namespace(self.namespace))
        check_node_name(self.name)

    def _chunks(self, zid: str, node_id: int, entity_id: int, kind: str) -> list[str]:
        return [LIVELINESS_PREFIX, str(self.domain_id), zid, str(node_id), str(entity_id), kind,
                mangle(self.enclave), mangle(self.namespace), mangle(self.name)]  # fmt: skip

    def node_token(self, zid: str, node_id: int) -> str:
        """The node's `NN` token (its entity id is its node id)."""
        return "/".join(self._chunks(zid, node_id, node_id, NODE))

    def endpoint_token(
        self, zid: str, node_id: int, entity_id: int, kind: str, topic: str, typename: str, qos: RosQos = DEFAULT_QOS
    ) -> str:
        """The `MP` or `MS` token of an endpoint on a fully qualified topic."""
        chunks = self._chunks(zid, node_id, entity_id, kind)
        chunks += [mangle(topic), dds_type_name(typename), type_hash(typename), qos.token()]
        return "/".join(chunks)


def gid(token: str) -> bytes:
    """The endpoint's 16-byte GID as rmw_zenoh computes it: XXH3-128 of its liveliness token, the
    hash's low half then its high half (little endian, as rmw_zenoh copies them on x86 and ARM)."""
    digest = xxhash.xxh3_128_intdigest(token.encode())
    return (digest & (2**64 - 1)).to_bytes(8, "little") + (digest >> 64).to_bytes(8, "little")


@dataclass(frozen=True)
class Attachment:
    """What rides on every sample: sequence number (from 1), source timestamp [ns since the epoch], GID."""

    sequence_number: int
    source_timestamp_ns: int
    gid: bytes

    def encode(self) -> bytes:
        """The 33 bytes rmw_zenoh writes."""
        return _ATTACHMENT.pack(self.sequence_number, self.source_timestamp_ns, len(self.gid)) + self.gid

    @classmethod
    def decode(cls, data: bytes | None) -> Attachment:
        """The attachment in data; AttachmentError when there is none or it is not 33 bytes with a 16-byte GID."""
        if not data:
            raise AttachmentError("no attachment (an rmw_zenoh publisher sends sequence number, timestamp, GID)")
        if len(data) == OLD_ATTACHMENT_BYTES and bytes(data).startswith(_OLD_ATTACHMENT_START):
            raise OldAttachmentError(
                f"the labelled {OLD_ATTACHMENT_BYTES}-byte attachment of rmw_zenoh_cpp 0.2.0-0.2.3; handmap speaks "
                f"{NEEDED_RMW_ZENOH} (update the ROS side's ros-<distro>-rmw-zenoh-cpp)"
            )
        if len(data) != ATTACHMENT_BYTES or data[_ATTACHMENT.size - 1] != GID_BYTES:
            raise AttachmentError(
                f"attachment of {len(data)} bytes ({bytes(data[:20]).hex()}...); want {ATTACHMENT_BYTES}: "
                "int64 sequence number, int64 timestamp [ns], 0x10, 16-byte GID"
            )
        sequence_number, stamp, _ = _ATTACHMENT.unpack_from(data)
        return cls(sequence_number, stamp, bytes(data[_ATTACHMENT.size :]))
