"""handmap's nodes as an rmw_zenoh participant sees them, over real Zenoh sessions on loopback.

The test's side is written from rmw_zenoh's design document, independently of app/ros2: it builds
the data keys and parses the liveliness tokens itself, encodes and decodes CDR with mcap_ros2's
dynamic (de)serializer from message definitions written here, and reads and writes the attachment
with zenoh.ext's serializer (the one rmw_zenoh_cpp uses). Topology as ROS 2 runs it: a Zenoh router
(rmw_zenohd's role) that the ROS participant (a peer) and handmap's nodes connect to.
"""

from __future__ import annotations

import contextlib
import logging
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import xxhash
import zenoh
from conftest import random_postures
from deadlines import wait_until
from mcap_ros2._dynamic import generate_dynamic, serialize_dynamic
from node_util import NO_LIMITS, processes
from zenoh.ext import Int64, z_deserialize, z_serialize
from zenoh_util import endpoint, free_port

from app.bench.ros2 import Ros2BenchConfig, format_ros2, ros2_benchmark
from app.cli import build_parser, main
from app.commands.mapper_options import mapper_node_config_from_args
from app.glove.node import GloveConfig, GloveNode
from app.glove.profile import load_profile
from app.hands.model import HandModel
from app.joints import JOINT_NAMES
from app.mapping.mapper import MapperConfig
from app.mapping.node import MapperNode, MapperNodeConfig
from app.mapping.node_document import NodeDocument, decode_document, encode_document
from app.robot.node import RobotNode, RobotNodeConfig
from app.ros2 import messages
from app.ros2.participant import RosConfig
from app.ros2.rmw_zenoh import Attachment, AttachmentError, RosNameError, RosNodeName, RosQos, topic_key
from app.transport.keys import Keys
from app.transport.session import SessionConfig

# The JointState hash of rmw_zenoh's design document (the example key); hashes of other types
# are read from the tokens and checked against the data keys.
JOINT_STATE = (
    "sensor_msgs::msg::dds_::JointState_",
    "RIHS01_a13ee3a330e346c9d87b5aa18d24e11690752bd33a0350f11c5882bc9179260e",
)
ARRAY_TYPE = "std_msgs::msg::dds_::Float64MultiArray_"
ROS_DEFAULT_QOS = "::,10:,:,:,,"  # reliable, volatile, keep last 10: only the depth differs from rmw_zenoh's defaults
_SEPARATOR = "=" * 80
JOINT_STATE_MSG = f"""std_msgs/Header header
string[] name
float64[] position
float64[] velocity
float64[] effort
{_SEPARATOR}
MSG: std_msgs/Header
builtin_interfaces/Time stamp
string frame_id
{_SEPARATOR}
MSG: builtin_interfaces/Time
int32 sec
uint32 nanosec
"""
ARRAY_MSG = f"""std_msgs/MultiArrayLayout layout
float64[] data
{_SEPARATOR}
MSG: std_msgs/MultiArrayLayout
std_msgs/MultiArrayDimension[] dim
uint32 data_offset
{_SEPARATOR}
MSG: std_msgs/MultiArrayDimension
string label
uint32 size
uint32 stride
"""
decode_joint_state = generate_dynamic("sensor_msgs/JointState", JOINT_STATE_MSG)["sensor_msgs/JointState"]
encode_joint_state = serialize_dynamic("sensor_msgs/JointState", JOINT_STATE_MSG)["sensor_msgs/JointState"]
decode_array = generate_dynamic("std_msgs/Float64MultiArray", ARRAY_MSG)["std_msgs/Float64MultiArray"]
TOKEN_FIELDS = ("domain", "zid", "nid", "eid", "kind", "enclave", "namespace", "node", "topic", "type", "hash", "qos")


def data_key(domain: int, topic: str, dds_type: str = JOINT_STATE[0], hash_: str = JOINT_STATE[1]) -> str:
    """`<domain>/<fully qualified topic without its leading '/'>/<DDS type>/<type hash>`."""
    return f"{domain}/{topic[1:]}/{dds_type}/{hash_}"


def parse_token(key: str) -> dict[str, str]:
    """The chunks of an `@ros2_lv/...` token by name (a node's has no topic, type, hash, qos)."""
    chunks = key.split("/")
    assert chunks[0] == "@ros2_lv", key
    return dict(zip(TOKEN_FIELDS, chunks[1:], strict=False))


def joint_state(names: list[str], positions: np.ndarray, stamp_ns: int = 0) -> bytes:
    sec, nanosec = divmod(stamp_ns, 1_000_000_000)
    header = {"stamp": {"sec": sec, "nanosec": nanosec}, "frame_id": ""}
    return bytes(encode_joint_state({"header": header, "name": names, "position": list(positions),
                                     "velocity": [], "effort": []}))  # fmt: skip


def attachment(seq: int, gid: bytes = bytes(range(16)), ahead_s: float = 0.0) -> bytes:
    """rmw_zenoh's attachment: seq, the source timestamp (now + ahead_s) [ns], the publisher's GID."""
    return z_serialize((Int64(seq), Int64(time.time_ns() + int(ahead_s * 1e9)), gid)).to_bytes()


def old_attachment(seq: int) -> bytes:
    """rmw_zenoh_cpp 0.2.0-0.2.3's attachment: each field after its name, through Zenoh's serializer (77 bytes)."""
    fields = ("sequence_number", Int64(seq), "source_timestamp", Int64(time.time_ns()), "source_gid", bytes(16))
    return z_serialize(fields).to_bytes()


def read_attachment(data: bytes) -> tuple[int, int, bytes]:
    assert len(data) == 33 and data[16] == 0x10, data.hex()
    seq, stamp, gid = z_deserialize(tuple[Int64, Int64, bytes], zenoh.ZBytes(data))
    return int(seq), int(stamp), bytes(gid)


def _config(mode: str, listen: str, connect: str = "") -> zenoh.Config:
    """A Zenoh config as rmw_zenoh's defaults have it, on loopback: multicast scouting off."""
    cfg = zenoh.Config()
    cfg.insert_json5("mode", f'"{mode}"')
    cfg.insert_json5("scouting/multicast/enabled", "false")
    cfg.insert_json5("listen/endpoints", f'["{listen}"]')
    cfg.insert_json5("connect/endpoints", f'["{connect}"]' if connect else "[]")
    return cfg


class Participant:
    """A ROS 2 participant as rmw_zenoh runs one: a peer connected to the router; it watches the graph's
    tokens and records samples (payload, attachment) on data keys."""

    def __init__(self, session: zenoh.Session, domain: int) -> None:
        self.session = session
        self._lock = threading.Lock()
        self._tokens: set[str] = set()
        self._samples: dict[str, list[tuple[str, bytes, bytes | None]]] = {}
        self._handles: list[Any] = [
            session.liveliness().declare_subscriber(f"@ros2_lv/{domain}/**", self._on_token, history=True)
        ]

    def _on_token(self, sample: zenoh.Sample) -> None:
        with self._lock:
            if sample.kind == zenoh.SampleKind.PUT:
                self._tokens.add(str(sample.key_expr))
            else:
                self._tokens.discard(str(sample.key_expr))

    def tokens_of_all(self) -> list[dict[str, str]]:
        with self._lock:
            return [parse_token(t) for t in sorted(self._tokens)]

    def tokens(self, zid: str) -> list[dict[str, str]]:
        return [t for t in self.tokens_of_all() if t["zid"] == zid]

    def tap(self, key: str) -> None:
        self._samples[key] = []

        def on_sample(sample: zenoh.Sample) -> None:
            extra = None if sample.attachment is None else sample.attachment.to_bytes()
            with self._lock:
                self._samples[key].append((str(sample.key_expr), sample.payload.to_bytes(), extra))

        self._handles.append(self.session.declare_subscriber(key, on_sample))

    def samples(self, key: str) -> list[tuple[str, bytes, bytes | None]]:
        with self._lock:
            return list(self._samples[key])

    def answer(self, publisher: zenoh.Publisher, payload: bytes, key: str, seq: int) -> int:
        """Put payload (with attachments seq + 1, seq + 2, ...) until a new sample arrives on key (the first
        puts may precede the routes); returns the last seq put."""
        before = len(self.samples(key))
        while len(self.samples(key)) == before:
            seq += 1
            publisher.put(payload, attachment=attachment(seq))
            wait_until(lambda: len(self.samples(key)) > before, timeout=0.5)
        return seq


@contextlib.contextmanager
def ros_graph(domain: int) -> Iterator[tuple[Participant, SessionConfig]]:
    """(the ROS participant, the SessionConfig of a handmap node that connects to the router)."""
    port = free_port()
    router = _config("router", endpoint(port))
    with zenoh.open(router), zenoh.open(_config("peer", "tcp/127.0.0.1:0", endpoint(port))) as peer:
        yield Participant(peer, domain), SessionConfig(connect=(endpoint(port),))


def test_an_rmw_zenoh_participant_sees_the_mapper_and_drives_it(human: HandModel) -> None:
    ros = RosConfig(domain_id=7, namespace="lab", array_topic="/forward_position_controller/commands")
    with ros_graph(7) as (participant, node_session):
        participant.tap(data_key(7, "/lab/right/joint_commands"))
        participant.tap(f"7/forward_position_controller/commands/{ARRAY_TYPE}/*")
        node = MapperNode(MapperNodeConfig(engaged=True, limits=NO_LIMITS, ros2=ros), session=node_session)
        with node:
            assert wait_until(lambda: node.phase in ("waiting", "mapping"), timeout=600), node.phase
            assert node.session is not None
            zid = str(node.session.zid())
            assert wait_until(lambda: len(participant.tokens(zid)) == 4, timeout=20), participant.tokens(zid)
            tokens = {(t["kind"], t.get("topic")): t for t in participant.tokens(zid)}
            glove_pub = participant.session.declare_publisher(data_key(7, "/lab/joint_states"))
            postures = random_postures(human, 4, seed=5)
            order = np.random.default_rng(5).permutation(len(JOINT_NAMES))  # names in another order than ours
            names = [JOINT_NAMES[i] for i in order]
            commands_key = data_key(7, "/lab/right/joint_commands")
            seq = 0
            for posture in postures:  # lockstep: each sample, then its command
                seq = participant.answer(glove_pub, joint_state(names, posture[order]), commands_key, seq)
            cycle = node.last_cycle()
            arrays_key = f"7/forward_position_controller/commands/{ARRAY_TYPE}/*"
            assert wait_until(lambda: len(participant.samples(arrays_key)) >= len(postures))
            commands, arrays = participant.samples(commands_key), participant.samples(arrays_key)
    node_token = tokens[("NN", None)]
    assert (node_token["domain"], node_token["nid"], node_token["eid"]) == ("7", node_token["nid"], node_token["nid"])
    assert (node_token["enclave"], node_token["namespace"], node_token["node"]) == ("%", "%lab", "handmap_right_mapper")
    glove_sub = tokens[("MS", "%lab%joint_states")]
    command_pub = tokens[("MP", "%lab%right%joint_commands")]
    array_pub = tokens[("MP", "%forward_position_controller%commands")]
    for endpoint_token in (glove_sub, command_pub, array_pub):
        assert endpoint_token["nid"] == node_token["nid"] and endpoint_token["qos"] == ROS_DEFAULT_QOS
        assert endpoint_token["namespace"] == "%lab" and endpoint_token["node"] == "handmap_right_mapper"
    assert len({t["eid"] for t in tokens.values()}) == 4
    assert (glove_sub["type"], glove_sub["hash"]) == JOINT_STATE == (command_pub["type"], command_pub["hash"])
    assert array_pub["type"] == ARRAY_TYPE and array_pub["hash"].startswith("RIHS01_")
    assert {key for key, _, _ in arrays} == {data_key(7, "/forward_position_controller/commands", ARRAY_TYPE,
                                                      array_pub["hash"])}  # fmt: skip
    assert cycle is not None and np.array_equal(cycle.theta_h, postures[-1])  # mapped by name into canonical order
    last = decode_joint_state(commands[-1][1])
    assert list(last.name) == list(node.robot_joints)
    assert np.array_equal(np.asarray(last.position), cycle.command)
    assert np.array_equal(np.asarray(decode_array(arrays[-1][1]).data), cycle.command)
    attachments = [read_attachment(extra) for _, _, extra in commands if extra is not None]
    assert len(attachments) == len(commands)
    assert [a[0] for a in attachments] == list(range(1, len(commands) + 1))
    assert all(abs(a[1] - time.time_ns()) < 600e9 for a in attachments) and len({a[2] for a in attachments}) == 1


@contextlib.contextmanager
def ros_mapper(posture: np.ndarray) -> Iterator[tuple[Any, MapperNode, Any, str, int]]:
    """(participant, node, glove publisher, tapped command key, seq of the last priming sample): a ROS 2 mapper
    node, engaged, on a graph of its own, primed with posture until its command came back."""
    with ros_graph(0) as (participant, node_session):
        key = data_key(0, "/right/joint_commands")
        participant.tap(key)
        node = MapperNode(MapperNodeConfig(engaged=True, limits=NO_LIMITS, ros2=RosConfig()), session=node_session)
        with node:
            assert wait_until(lambda: node.phase in ("waiting", "mapping"), timeout=600), node.phase
            glove = participant.session.declare_publisher(data_key(0, "/joint_states"))
            seq = participant.answer(glove, joint_state(list(JOINT_NAMES), posture), key, 0)
            yield participant, node, glove, key, seq


def test_samples_without_attachment_or_with_bad_cdr_are_counted_and_the_mapper_carries_on(
    human: HandModel, caplog: pytest.LogCaptureFixture
) -> None:
    caplog.set_level(logging.WARNING, logger="app.ros2")
    posture = random_postures(human, 1, seed=8)[0]
    names = list(JOINT_NAMES)
    with ros_mapper(posture) as (participant, node, glove, key, seq):
        good = joint_state(names, posture)
        bad = {
            "no_attachment": [(good, None), (good, attachment(seq + 1)[:20])],
            "not_cdr": [(b"\x00\x01\x00\x00" + b"\xff" * 40, attachment(seq + 2)), (b"{}", attachment(seq + 3))],
            "unknown_name": [(joint_state(["index_pp", *names[1:]], posture), attachment(seq + 4))],
            "not_finite": [(joint_state(names, np.full(20, np.nan)), attachment(seq + 5))],
            "old_rmw_zenoh_attachment": [(good, old_attachment(seq + 6)), (good, old_attachment(seq + 7))],
        }
        for samples in bad.values():
            for payload, extra in samples:
                glove.put(payload, attachment=extra)

        def rejected() -> dict[str, int]:
            return node.counters()["glove"]["rejected_by_reason"]

        assert wait_until(lambda: sum(rejected().values()) == 8, timeout=10), rejected()
        n = len(participant.samples(key))
        glove.put(joint_state(names, posture), attachment=attachment(seq + 8))
        assert wait_until(lambda: len(participant.samples(key)) > n, timeout=10), "no command after the bad ones"
        assert node.running
    assert rejected() == {reason: len(samples) for reason, samples in bad.items()}
    old = [m for r in caplog.records if (m := r.getMessage()).startswith("ros2: ") and "0.2.0-0.2.3" in m]
    assert len(old) == 1 and "rmw_zenoh_cpp 0.2.4 or later" in old[0], old  # once, naming the version needed
    # (beside the rate-limited lines of every rejection)


def test_a_ros_glove_sample_stamped_in_the_future_is_refused_and_holds_nothing_back(human: HandModel) -> None:
    """The attachment's source timestamp is the sample's stamp: one 1e6 s ahead is counted as future_stamp,
    and the next samples are commanded (before: nothing was, for good)."""
    posture = random_postures(human, 1, seed=8)[0]
    names = list(JOINT_NAMES)
    with ros_mapper(posture) as (participant, node, glove, key, seq):
        glove.put(joint_state(names, posture), attachment=attachment(seq + 1, ahead_s=1e6))
        rejected = node.counters()["glove"]["rejected_by_reason"]
        assert wait_until(lambda: node.counters()["glove"]["rejected_by_reason"].get("future_stamp") == 1), rejected
        n = len(participant.samples(key))
        for i in range(2, 12):
            glove.put(joint_state(names, posture), attachment=attachment(seq + i))
            time.sleep(0.01)
        assert wait_until(lambda: len(participant.samples(key)) >= n + 8, timeout=10), "held back by the stamp"


def test_the_robot_takes_ros_commands_and_publishes_its_state_as_joint_state(robot: HandModel) -> None:
    low, high = robot.limits[:, 0], robot.limits[:, 1]
    target = low + np.linspace(0.2, 0.8, 20) * (high - low)  # inside the limits: nothing clipped
    with ros_graph(0) as (participant, node_session):
        state_key = data_key(0, "/right/robot/joint_states")
        participant.tap(state_key)
        node = RobotNode(RobotNodeConfig(ros2=RosConfig()), session=node_session)
        with node:
            commands = participant.session.declare_publisher(data_key(0, "/right/joint_commands"))
            names = list(node.hand.joint_names)

            def settled() -> bool:
                commands.put(joint_state(names, target), attachment=attachment(len(participant.samples(state_key))))
                samples = participant.samples(state_key)
                return bool(samples) and np.abs(decode_joint_state(samples[-1][1]).position - target).max() < 0.02

            assert wait_until(settled, timeout=30, step=0.05), node.counters()
            zid = str(node.session.zid()) if node.session is not None else ""
            kinds = {(t["kind"], t.get("topic")) for t in participant.tokens(zid)}
    assert kinds == {("NN", None), ("MS", "%right%joint_commands"), ("MP", "%right%robot%joint_states")}
    _, last, extra = participant.samples(state_key)[-1]
    assert list(decode_joint_state(last).name) == names and extra is not None and read_attachment(extra)[0] > 1


def test_the_glove_publishes_a_joint_state_of_the_canonical_joints(human: HandModel) -> None:
    with ros_graph(3) as (participant, node_session):
        key = data_key(3, "/joint_states")
        participant.tap(key)
        config = GloveConfig(rate_hz=50.0, keys=Keys(), ros2=RosConfig(domain_id=3), duration_s=1.0)
        with GloveNode(config, node_session) as glove:
            assert wait_until(lambda: len(participant.samples(key)) >= 10, timeout=20)
            publishers = [t for t in participant.tokens_of_all() if t["kind"] == "MP"]

            # a stream that ends sends its last pose again through a blocking twin of the same ROS publisher
            def last_sent() -> bool:  # its sequence number is the count of samples the node published
                numbers = [read_attachment(extra)[0] for _, _, extra in participant.samples(key) if extra]
                return not glove.status().running and max(numbers) == glove.status().published

            assert wait_until(last_sent, timeout=20), glove.status()
            samples = participant.samples(key)
    (token,) = [t for t in publishers if t["topic"] == "%joint_states"]  # one ROS publisher per topic and node
    token_key = "/".join(["@ros2_lv", *(token[f] for f in TOKEN_FIELDS)])
    digest = xxhash.xxh3_128_digest(token_key.encode())  # canonical: the high half, then the low, big endian
    rmw_zenoh_gid = digest[8:][::-1] + digest[:8][::-1]  # rmw_zenoh: the low half, then the high, little endian
    assert {read_attachment(extra)[2] for _, _, extra in samples if extra is not None} == {rmw_zenoh_gid}
    states = [decode_joint_state(payload) for _, payload, _ in samples]
    assert all(list(s.name) == list(JOINT_NAMES) for s in states)
    position = np.array([s.position for s in states])
    assert np.all(position >= human.limits[:, 0] - 1e-9) and np.all(position <= human.limits[:, 1] + 1e-9)
    seqs = [read_attachment(extra)[0] for _, _, extra in samples if extra is not None]
    # every sample has its attachment, seq in order (the glove's stream drops, newest wins: a starved link may lose one)
    assert len(seqs) == len(samples) and np.all(np.diff(seqs) > 0), seqs  # also the last, from the twin


def test_the_ros2_options_reach_the_mapper_child_and_bad_ones_are_named(monkeypatch: pytest.MonkeyPatch) -> None:
    parser = build_parser(["mapper"])
    monkeypatch.setenv("ROS_DOMAIN_ID", "5")
    given = ["--ros2", "--ros-namespace", "lab", "--ros-array-topic", "/fpc/commands", "--ros-glove-profile", "manus"]
    node = mapper_node_config_from_args(parser.parse_args(["mapper", *given]), Keys())
    assert node.ros2 == RosConfig(domain_id=5, namespace="/lab", array_topic="/fpc/commands", glove_profile="manus")
    child = decode_document(encode_document(NodeDocument(node, MapperConfig(), SessionConfig())), "the child's")
    assert child.node.ros2 == node.ros2
    assert mapper_node_config_from_args(parser.parse_args(["mapper"]), Keys()).ros2 is None
    monkeypatch.setenv("ROS_DOMAIN_ID", "lab")
    with pytest.raises(RosNameError, match="ROS_DOMAIN_ID='lab'"):
        mapper_node_config_from_args(parser.parse_args(["mapper", "--ros2"]), Keys())
    bad_configs = [
        ({"domain_id": 233}, "0..232"),
        ({"namespace": "/a b"}, "letters, digits"),
        ({"command_topic": "{hand}//x"}, "joint_states"),
        ({"glove_topic": "~/x"}, "absolute"),
        ({"glove_calibration": "cal.toml"}, "goes with a glove_profile"),
    ]
    for bad, why in bad_configs:
        with pytest.raises(RosNameError, match=why):
            RosConfig(**bad)  # type: ignore[arg-type]
    assert main(["glove", "--listen-raw", "raw", "--profile", "manus", "--ros2"]) == 2  # it would publish JSON


def test_tokens_keys_qos_and_attachment_as_rmw_zenoh_writes_them() -> None:
    # The design document's examples: the listener node's token, the talker's QoS (depth 7).
    listener = RosNodeName(2, "/", "listener")
    assert listener.node_token("aac3178e146ba6f1fc6e6a4085e77f21", 0) == (
        "@ros2_lv/2/aac3178e146ba6f1fc6e6a4085e77f21/0/0/NN/%/%/listener"
    )
    assert RosQos(depth=7).token() == "::,7:,:,:,,"
    assert RosQos(reliable=False, transient_local=True, keep_all=True, depth=42).token() == "2:1:2,:,:,:,,"
    assert topic_key(0, "/robot1/joint_states", "sensor_msgs/msg/JointState") == data_key(0, "/robot1/joint_states")
    stamp = time.time_ns()
    ours = Attachment(3, stamp, bytes(range(16))).encode()
    assert read_attachment(ours) == (3, stamp, bytes(range(16)))
    assert Attachment.decode(z_serialize((Int64(9), Int64(stamp), b"\x01" * 16)).to_bytes()).sequence_number == 9
    for bad in (None, b"", ours[:32], ours[:16] + b"\x08" + ours[17:]):
        with pytest.raises(AttachmentError):
            Attachment.decode(bad)
    with pytest.raises(messages.RosPayloadError, match="finite"):  # never on the wire
        messages.encode_joint_state(("a", "b"), np.array([0.0, np.nan]), 0)


def test_the_bench_measures_both_paths_in_one_run() -> None:
    result = ros2_benchmark(Ros2BenchConfig(messages=20, batches=2, samples=8, rate_hz=100.0))
    assert result["codec"]["json_us"] > 0 and result["codec"]["cdr_us"] > 0
    for path in ("json_path", "ros2_path"):
        assert (result[path]["samples"], result[path]["lost"], result[path]["rejected"]) == (8, 0, 0), result[path]
    assert "ROS 2" in format_ros2(result)


def test_a_manus_joint_state_is_mapped_through_its_glove_profile(human: HandModel) -> None:
    # The shipped manus profile: each canonical joint is minus one Manus ergonomics channel [deg].
    channels = list(load_profile("manus").channels)
    postures = random_postures(human, 2, seed=9)
    with ros_graph(0) as (participant, node_session):
        key = data_key(0, "/right/joint_commands")
        participant.tap(key)
        ros = RosConfig(glove_profile="manus")
        node = MapperNode(MapperNodeConfig(engaged=True, limits=NO_LIMITS, ros2=ros), session=node_session)
        with node:
            assert wait_until(lambda: node.phase in ("waiting", "mapping"), timeout=600), node.phase
            glove = participant.session.declare_publisher(data_key(0, "/joint_states"))
            names = [*reversed(channels), "WristYaw"]  # another order, and a channel the profile does not read
            seq = 0
            for posture in postures:
                degrees = np.array([*reversed(-np.degrees(posture)), 12.0])
                seq = participant.answer(glove, joint_state(names, degrees), key, seq)
            cycle = node.last_cycle()
            glove.put(joint_state(names[1:], np.zeros(20)), attachment=attachment(seq + 1))  # no PinkyDIPStretch
            assert wait_until(lambda: node.counters()["glove"]["rejected"] == 1, timeout=10)
            rejected = node.counters()["glove"]["rejected_by_reason"]
    assert cycle is not None and np.allclose(cycle.theta_h, postures[-1], rtol=0, atol=1e-12)
    assert rejected == {"missing_field": 1}


@pytest.mark.process
def test_handmap_demo_with_ros2_is_three_ros_nodes_that_drive_each_other(tmp_path: Path) -> None:
    """The console script's demo (glove, mapper process, robot) connected to the router, as the README runs it."""
    with ros_graph(0) as (participant, node_session), processes(tmp_path) as start:
        commands, states = data_key(0, "/right/joint_commands"), data_key(0, "/right/robot/joint_states")
        participant.tap(commands)
        participant.tap(states)
        router = (node_session.connect or ())[0]
        demo = start("demo", "demo", "--ros2", "--port", str(free_port()), "--listen", endpoint(free_port()),
                     "--connect", router)  # fmt: skip

        def nodes() -> set[str]:
            return {t["node"] for t in participant.tokens_of_all() if t["kind"] == "NN"}

        assert wait_until(lambda: nodes() == {f"handmap_right_{n}" for n in ("glove", "mapper", "robot")}, 120), (
            nodes(),
            demo.tail(),
        )
        assert wait_until(lambda: len(participant.samples(commands)) > 50, timeout=120), demo.tail()
        assert wait_until(lambda: len(participant.samples(states)) > 50, timeout=20), demo.tail()
        assert demo.stop() == 0
    command = decode_joint_state(participant.samples(commands)[-1][1])
    assert list(command.name) == list(JOINT_NAMES) and all(extra for _, _, extra in participant.samples(commands))
    assert "Traceback" not in demo.log()


def test_several_hands_get_topics_of_their_own_and_a_shared_one_is_refused() -> None:
    both = ("left", "right")
    assert RosConfig().for_hands(("right",)) == RosConfig()  # one hand: as given
    config = RosConfig().for_hands(both)
    assert [config.topic(config.glove_topic, side) for side in both] == ["/left/joint_states", "/right/joint_states"]
    commands = [config.topic(config.command_topic, side) for side in both]
    assert commands == ["/left/joint_commands", "/right/joint_commands"]
    kept = RosConfig(glove_topic="/gloves/{hand}", array_topic="{hand}/fwd/commands").for_hands(both)
    assert (kept.glove_topic, kept.array_topic) == ("/gloves/{hand}", "{hand}/fwd/commands")
    for field, value, example in [
        ("glove_topic", "/gloves/joint_states", "--ros-glove-topic '/{hand}/gloves/joint_states'"),
        ("array_topic", "/fwd/commands", "--ros-array-topic '/{hand}/fwd/commands'"),
        ("command_topic", "joint_commands", "--ros-command-topic '{hand}/joint_commands'"),
        ("state_topic", "/states", "--ros-state-topic '/{hand}/states'"),
    ]:
        with pytest.raises(RosNameError, match="every hand would share it") as info:
            RosConfig(**{field: value}).for_hands(both)
        assert example in str(info.value) and "--hands left,right" in str(info.value)
    args = build_parser().parse_args(["mapper", "--hands", "left,right", "--ros2", "--ros-array-topic", "/fwd"])
    with pytest.raises(RosNameError, match="--ros-array-topic /fwd: every hand would share it"):
        mapper_node_config_from_args(args, Keys(hand="left"))


def test_a_vendor_topic_names_the_hands_by_shadow_s_hand_ids() -> None:
    """`{hand_id}` is rh or lh (a SenseGlove or Shadow driver's topics), for one hand or for several."""
    both = ("left", "right")
    config = RosConfig(glove_topic="/senseglove/{hand_id}/joint_states", command_topic="/{hand_id}_trajectory")
    assert config.for_hands(both) == config  # each hand has topics of its own already
    topics = [(config.topic(config.glove_topic, side), config.topic(config.command_topic, side)) for side in both]
    assert topics == [
        ("/senseglove/lh/joint_states", "/lh_trajectory"),
        ("/senseglove/rh/joint_states", "/rh_trajectory"),
    ]
    with pytest.raises(RosNameError, match=r"or \{hand_id\} \(replaced by lh, rh\)"):
        RosConfig(state_topic="/states").for_hands(both)
    args = build_parser().parse_args(["mapper", "--hands", "left,right", "--ros2", "--ros-glove-topic", "/g/{hand_id}"])
    ros = mapper_node_config_from_args(args, Keys(hand="left")).ros2
    assert ros is not None and ros.topic(ros.glove_topic, "left") == "/g/lh"


@pytest.mark.process
def test_handmap_demo_of_two_hands_with_ros2_keeps_each_glove_on_its_own_topic(tmp_path: Path) -> None:
    """Both hands' six nodes on one ROS graph: each glove on its own topic, each mapper subscribed to its
    own glove only, commands on both hands' topics, nothing on the one-hand glove topic."""
    sides = ("left", "right")
    with ros_graph(0) as (participant, node_session), processes(tmp_path) as start:
        gloves = {side: data_key(0, f"/{side}/joint_states") for side in sides}
        commands = {side: data_key(0, f"/{side}/joint_commands") for side in sides}
        one_hand = data_key(0, "/joint_states")
        for key in (*gloves.values(), *commands.values(), one_hand):
            participant.tap(key)
        router = (node_session.connect or ())[0]
        demo = start("demo", "demo", "--hands", "left,right", "--hands-motion", "independent", "--ros2",
                     "--port", str(free_port()), "--listen", endpoint(free_port()), "--connect", router)  # fmt: skip
        expected = {f"handmap_{side}_{n}" for side in sides for n in ("glove", "mapper", "robot")}

        def nodes() -> set[str]:
            return {t["node"] for t in participant.tokens_of_all() if t["kind"] == "NN"}

        assert wait_until(lambda: nodes() == expected, 120), (nodes(), demo.tail())
        assert wait_until(lambda: all(len(participant.samples(k)) > 20 for k in commands.values()), 120), demo.tail()
        subscribed = {(t["node"], t["topic"]) for t in participant.tokens_of_all() if t["kind"] == "MS"}
        assert demo.stop() == 0
    assert {(f"handmap_{side}_mapper", f"%{side}%joint_states") for side in sides} <= subscribed
    assert not [s for s in subscribed if s[1] == "%joint_states"]
    assert participant.samples(one_hand) == []
    left, right = (decode_joint_state(participant.samples(gloves[side])[-1][1]) for side in sides)
    assert not np.allclose(left.position, right.position)  # independent: two different gloves
    assert "Traceback" not in demo.log()
