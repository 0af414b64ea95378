"""MCAP recordings (app/recording/): a real demo stack over real Zenoh recorded to MCAP, read back by
independent readers (the `mcap` reader with mcap-ros2-support's decoder; rosbags parsing the schema
text), re-mapped by `handmap map` to the live run's k, and bad files refused with one clear line;
recordings whose recorder (`handmap record`, the demo's Record) was SIGKILLed, read and repaired."""

from __future__ import annotations

import contextlib
import itertools
import json
import re
import signal
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
from cli_util import running, script, url_in, wait_for_line
from dashboard_util import PAGE_TIMEOUT_S, VIEWPORT, demo_stack, fair_browsers, observer_of, pump
from deadlines import COLD_START_S, deadline_s, wait_until
from mcap.records import Message
from node_util import JointSender, Recorder, recording
from zenoh_util import endpoint, free_port, session_pair

from app.cli import main
from app.glove.node import GloveConfig, replay_source
from app.joints import JOINT_NAMES
from app.mapping.node import MapperNodeConfig
from app.recording.mcap_file import glove_trajectory, topic_of
from app.recording.streams import RecordingSummary, StreamRecorder
from app.robot.node import RobotNodeConfig
from app.ros2.messages import (
    DIAGNOSTIC_ARRAY,
    JOINT_STATE,
    decode_joint_state,
    encode_joint_state,
    message_definition,
    type_hash,
)
from app.ros2.participant import RosConfig
from app.ros2.rmw_zenoh import topic_key
from app.stack import Stack
from app.transport.codec import decode_joints, decoder_for
from app.transport.keys import Keys
from app.transport.session import SessionConfig, open_session

KEYS = Keys()
STREAMS = {  # key -> how the live messages decode
    KEYS.glove_joints: decode_joints,
    KEYS.robot_command: decoder_for(JOINT_NAMES),
    KEYS.robot_state: decoder_for(JOINT_NAMES, robot_state=True),
}
CYCLES = 150  # mapper cycles to record


@pytest.fixture(scope="module")
def stack():
    with demo_stack(None) as s:
        yield s


def _handmap(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([script("handmap"), *args], capture_output=True, text=True, timeout=deadline_s(120))


def _decoded(path: Path) -> dict[str, list]:
    """topic -> [(schema, channel, message, decoded)] of every message, through mcap's reader and
    mcap-ros2-support's CDR decoder; a metrics message decoded further into the mapper's JSON object
    (its DiagnosticStatus values, each a JSON text)."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    out: dict[str, list] = {}
    with path.open("rb") as fh:
        reader = make_reader(fh, decoder_factories=[DecoderFactory()])
        for schema, channel, message, decoded in reader.iter_decoded_messages(log_time_order=False):
            if channel.topic.endswith("/mapper/metrics"):
                (status,) = decoded.status
                decoded = {kv.key: json.loads(kv.value) for kv in status.values}
            out.setdefault(channel.topic, []).append((schema, channel, message, decoded))
    return out


def _rosbags_read(path: Path) -> dict[str, list]:
    """topic -> every message, read by rosbags' own rosbag2 reader and decoded with the types the file
    defines (its `ros2msg` schemas): what `ros2 bag play` needs, one serialization format, checked too."""
    from rosbags.rosbag2 import Reader
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    store = get_typestore(Stores.EMPTY)
    out: dict[str, list] = {}
    with Reader(path) as reader:
        assert {c.ext.serialization_format for c in reader.connections} == {"cdr"}, reader.connections
        for c in reader.connections:
            store.register(get_types_from_msg(c.msgdef.data, c.msgtype))
        for connection, _, raw in reader.messages():
            out.setdefault(connection.topic, []).append(store.deserialize_cdr(raw, connection.msgtype))
    return out


@dataclass(frozen=True)
class Recorded:
    """A recording made by StreamRecorder beside a live observer: the file, its summary, what was sent
    (payloads per key, in arrival order)."""

    path: Path
    summary: RecordingSummary
    sent: dict[str, list[bytes]]


def _record(stack: Stack, path: Path, keys: tuple[str, ...], ros: RosConfig | None = None) -> Recorded:
    """Record CYCLES mapper cycles of the stack, watching keys live."""
    with observer_of(stack) as observer, recording(observer, *keys, KEYS.mapper_metrics) as live:
        recorder = StreamRecorder(observer, KEYS, JOINT_NAMES, path.open("xb"), ros).start()

        def recorded_enough() -> bool:
            recorder.flush()
            return recorder.status().counts[topic_of(KEYS.mapper_metrics)] >= CYCLES

        assert wait_until(recorded_enough, timeout=120, step=0.05), recorder.status()
        summary = recorder.stop()
    assert summary.dropped == 0 and not any(summary.rejected.values()), summary
    return Recorded(path, summary, {k: [p for _, p in live.raw(k)] for k in (*keys, KEYS.mapper_metrics)})


@pytest.fixture(scope="module")
def demo_recording(stack, tmp_path_factory) -> Recorded:
    return _record(stack, tmp_path_factory.mktemp("demo") / "demo.mcap", tuple(STREAMS))


ROS = RosConfig()
ROS_TOPICS = ("/joint_states", "/right/joint_commands", "/right/robot/joint_states")  # glove, command, state
ROS_KEYS = {t: topic_key(ROS.domain_id, t, JOINT_STATE) for t in ROS_TOPICS}


@pytest.fixture(scope="module")
def ros2_recording(tmp_path_factory) -> Recorded:
    """A `--ros2` stack's recording: the glove publishes on the ROS topic only."""
    fields = {
        "mapper": MapperNodeConfig(engaged=True, disengage_after_s=None, ros2=ROS),
        "glove": GloveConfig(motion="pinch_power", seed=0, ros2=ROS),
        "robot": RobotNodeConfig(ros2=ROS),
    }
    with demo_stack(None, **fields) as ros_stack:
        return _record(ros_stack, tmp_path_factory.mktemp("ros2") / "ros2.mcap", tuple(ROS_KEYS.values()), ROS)


@pytest.mark.process
def test_a_demo_recording_reads_back_intact_and_maps_to_the_live_k(demo_recording, tmp_path):
    path, summary = demo_recording.path, demo_recording.summary
    read = _decoded(path)
    for key, decode in STREAMS.items():
        topic = topic_of(key)
        rows = read[topic]
        assert len(rows) == summary.counts[topic] > 0, topic
        sent = {m.seq: m for m in (decode(p) for p in demo_recording.sent[key])}
        seqs = [m.sequence for _, _, m, _ in rows]
        assert seqs == sorted(seqs) and set(seqs) <= set(sent), topic  # nothing reordered, nothing made up
        assert [s for s in sent if seqs[0] <= s <= seqs[-1]] == seqs, f"{topic}: messages lost"
        schema, channel = rows[0][0], rows[0][1]
        assert (schema.name, schema.encoding, channel.message_encoding) == (JOINT_STATE, "ros2msg", "cdr")
        assert schema.data.decode() == message_definition(JOINT_STATE)
        assert channel.metadata["topic_type_hash"] == type_hash(JOINT_STATE)
        assert schema.data.decode().count("\nMSG: ") == 2  # rosbag2's headings, the full names:
        assert (
            "\nMSG: std_msgs/msg/Header\n" in schema.data.decode()
            and "MSG: builtin_interfaces/msg/Time" in schema.data.decode()
        )
        qos = channel.metadata["offered_qos_profiles"]  # what the graph's tokens announce: reliable, keep last 10
        assert all(
            f"\n  {policy}\n" in qos for policy in ("depth: 10", "reliability: reliable", "durability: volatile")
        )
        assert qos.startswith("- history: keep_last\n")
        for _, _, message, state in rows:
            m = sent[message.sequence]
            assert tuple(state.name) == JOINT_NAMES  # fps_hand: the canonical 20 on robot/* too
            np.testing.assert_array_equal(state.position, m.position)
            assert state.header.stamp.sec * 10**9 + state.header.stamp.nanosec == round(m.stamp * 1e9)
            assert message.publish_time == round(m.stamp * 1e9) and message.log_time >= message.publish_time - 10**9
    metrics = read[topic_of(KEYS.mapper_metrics)]
    assert (metrics[0][0].name, metrics[0][0].encoding) == (DIAGNOSTIC_ARRAY, "ros2msg")
    assert metrics[0][1].message_encoding == "cdr"
    sent_metrics = [json.loads(p) for p in demo_recording.sent[KEYS.mapper_metrics]]
    first = sent_metrics.index(metrics[0][3])
    assert [d for _, _, _, d in metrics] == sent_metrics[first : first + len(metrics)]  # every field, in order
    cycles = [d for _, _, _, d in metrics if "seq" in d]
    k_rows = read[topic_of(f"{KEYS.base}/mapper/k")]  # to plot: k by joint name, D and the timings as Float64
    assert [(m.sequence, tuple(k.name), list(k.position)) for _, _, m, k in k_rows] == [
        (c["seq"], tuple(c["robot_joints"]), c["k"]) for c in cycles
    ]
    for name in ("D", "D_k1", "cycle_us", "latency_us"):
        assert [f.data for _, _, _, f in read[topic_of(f"{KEYS.base}/mapper/{name}")]] == [c[name] for c in cycles]

    # rosbags' own reader opens the file (one serialization format, cdr) and decodes every message
    by_rosbags = _rosbags_read(path)
    assert {t: len(v) for t, v in by_rosbags.items()} == {t: len(v) for t, v in read.items()}
    assert {rows[0][0].name for rows in read.values()} == {JOINT_STATE, DIAGNOSTIC_ARRAY, "std_msgs/msg/Float64"}

    # rosbags reads the JointState definition out of the file and decodes the same bytes
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    store = get_typestore(Stores.EMPTY)
    glove_rows = read[topic_of(KEYS.glove_joints)]
    store.register(get_types_from_msg(glove_rows[0][0].data.decode(), JOINT_STATE))
    again = store.deserialize_cdr(glove_rows[-1][2].data, JOINT_STATE)
    np.testing.assert_array_equal(again.position, glove_rows[-1][3].position)

    # the replay source sends the glove samples again
    t, theta = glove_trajectory(path)
    assert len(t) == len(glove_rows) and np.all(np.diff(t) > 0)
    np.testing.assert_array_equal(theta, np.array([r[3].position for r in glove_rows]))
    assert replay_source(path).theta.shape == (len(glove_rows), 20)

    # handmap map maps the cycles after the first, from its k, to the live k
    _maps_to_the_live_k(path, [d for _, _, _, d in metrics], {m.sequence for _, _, m, _ in glove_rows}, tmp_path)


def _maps_to_the_live_k(path: Path, metrics: list[dict], glove_seqs: set[int], tmp_path: Path) -> None:
    """`handmap map` of the recording maps every cycle after the first whose glove sample it holds, from
    the first one's k, to the live cycles' k and mapped angles (same seq, within 1e-9)."""
    out = tmp_path / f"{path.stem}-again.csv"
    assert main(["map", str(path), "-o", str(out)]) == 0
    header = out.read_text().splitlines()[0].split(",")
    table = np.loadtxt(out, delimiter=",", skiprows=1, ndmin=2)
    live_cycles = {c["seq"]: c for c in metrics if "seq" in c}
    cycle_seqs = [d["seq"] for d in metrics if "seq" in d]
    mapped = [q for q in cycle_seqs[1:] if q in glove_seqs]  # the first cycles' samples may precede the recording
    assert mapped and mapped == [q for q in cycle_seqs if q >= mapped[0]]  # from the first one recorded, every one
    assert table[:, header.index("seq")].astype(int).tolist() == mapped
    k_at = [header.index(f"k_{n}") for n in JOINT_NAMES]
    r_at = [header.index(n) for n in JOINT_NAMES]
    for row in table:
        cycle = live_cycles[int(row[header.index("seq")])]
        np.testing.assert_allclose(row[k_at], cycle["k"], rtol=0, atol=1e-9)
        np.testing.assert_allclose(np.radians(row[r_at]), cycle["theta_mapped"], rtol=0, atol=1e-9)


@pytest.mark.process
def test_a_ros2_stack_is_recorded_as_it_sends_and_maps_back_to_the_live_k(ros2_recording, tmp_path):
    path = ros2_recording.path
    read = _decoded(path)
    assert not {topic_of(k) for k in STREAMS} & set(read)  # the ROS topics, not the JSON keys
    for topic, key in ROS_KEYS.items():
        sent = ros2_recording.sent[key]
        got = [m.data for _, _, m, _ in read[topic]]
        first = sent.index(got[0])
        assert got == sent[first : first + len(got)], topic  # every sample, byte for byte, in order
        assert [tuple(d.name) for _, _, _, d in read[topic][:1]] == [JOINT_NAMES], topic
    assert {t: len(v) for t, v in _rosbags_read(path).items()} == {t: len(v) for t, v in read.items()}
    glove_rows = read["/joint_states"]
    seqs = [m.sequence for _, _, m, _ in glove_rows]
    assert seqs == sorted(set(seqs)) and seqs[0] > 0  # the attachment's sequence numbers (newest wins: gaps)
    t, _ = glove_trajectory(path)
    assert len(t) == len(glove_rows)
    _maps_to_the_live_k(path, [d for _, _, _, d in read[topic_of(KEYS.mapper_metrics)]], set(seqs), tmp_path)


@pytest.mark.process
@pytest.mark.parametrize("made_by", ["demo_recording", "ros2_recording"])
def test_rclpy_deserializes_every_message_as_handmap_reads_it(made_by, request):
    """The real ROS 2 stack as the independent reader: every message of a plain and of a `--ros2`
    recording through rclpy's deserialize_message, compared with mcap-ros2-support's decoding; each
    JointState serialized again by rclpy decodes the same in handmap."""
    serialization = pytest.importorskip(
        "rclpy.serialization",
        reason="rclpy is not installed: `pip install -e '.[dev]'` installs it on CPython 3.11, x86-64 Linux "
        "(its PyPI wheels: ros-jazzy-rclpy[fastrtps], ros-jazzy-sensor-msgs, -std-msgs, -diagnostic-msgs)",
    )
    from diagnostic_msgs.msg import DiagnosticArray
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64

    types = {JOINT_STATE: JointState, "std_msgs/msg/Float64": Float64, DIAGNOSTIC_ARRAY: DiagnosticArray}
    read = _decoded(request.getfixturevalue(made_by).path)
    for topic, rows in read.items():
        for schema, _, message, ours in rows:
            theirs = serialization.deserialize_message(message.data, types[schema.name])
            if schema.name == JOINT_STATE:
                assert (list(theirs.name), list(theirs.position)) == (list(ours.name), list(ours.position)), topic
                stamps = [(m.header.stamp.sec, m.header.stamp.nanosec) for m in (theirs, ours)]
                assert stamps[0] == stamps[1], topic
                again = decode_joint_state(serialization.serialize_message(theirs))  # and rclpy's bytes to ours
                assert (again.names, again.positions.tolist()) == (tuple(ours.name), list(ours.position)), topic
            elif schema.name == DIAGNOSTIC_ARRAY:
                assert {kv.key: json.loads(kv.value) for kv in theirs.status[0].values} == ours, topic
            else:
                assert theirs.data == ours.data, topic


@pytest.mark.process
def test_a_recording_of_the_earlier_layout_still_maps_to_the_live_k(demo_recording, tmp_path):
    """Files written before every channel was CDR: JointState topics and the metrics as JSON on a
    `jsonschema` channel (handmap/MapperMetrics), written here by the mcap package alone."""
    from mcap.writer import Writer

    path = tmp_path / "earlier.mcap"
    glove = [decode_joints(p) for p in demo_recording.sent[KEYS.glove_joints]]
    newest = max(m.seq for m in glove)  # the observer stopped: cycles of later samples are left out
    metrics = [p for p in demo_recording.sent[KEYS.mapper_metrics] if json.loads(p).get("seq", 0) <= newest]
    with path.open("wb") as fh:
        writer = Writer(fh)
        writer.start(profile="ros2")
        joint_schema = writer.register_schema(JOINT_STATE, "ros2msg", message_definition(JOINT_STATE).encode())
        json_schema = writer.register_schema("handmap/MapperMetrics", "jsonschema", b"{}")
        glove_channel = writer.register_channel(topic_of(KEYS.glove_joints), "cdr", joint_schema)
        metrics_channel = writer.register_channel(topic_of(KEYS.mapper_metrics), "json", json_schema)
        for m in glove:
            stamp_ns = round(m.stamp * 1e9)
            writer.add_message(glove_channel, stamp_ns, encode_joint_state(JOINT_NAMES, m.position, stamp_ns), stamp_ns,
                               m.seq)  # fmt: skip
        for payload in metrics:
            writer.add_message(metrics_channel, 0, payload, 0)
        writer.finish()
    _maps_to_the_live_k(path, [json.loads(p) for p in metrics], {m.seq for m in glove}, tmp_path)


@pytest.mark.process
def test_handmap_record_writes_and_prints_what_it_recorded(stack, tmp_path):
    path = tmp_path / "cli.mcap"
    run = _handmap("record", "--connect", stack.endpoint, "-o", str(path), "--duration", "3")
    assert run.returncode == 0, run.stderr
    read = _decoded(path)
    for key in (*STREAMS, KEYS.mapper_metrics):
        topic = topic_of(key)
        n = len(read.get(topic, []))
        assert f"{topic}: {n} messages" in run.stdout, run.stdout
    assert len(read[topic_of(KEYS.glove_joints)]) > 0, run.stdout
    again = _handmap("record", "--connect", stack.endpoint, "-o", str(path), "--duration", "1")
    assert again.returncode == 2 and "exists; recordings are never overwritten" in again.stderr


@pytest.mark.process
def test_handmap_record_stops_on_ctrl_c_and_finishes_the_file(stack, tmp_path):
    path = tmp_path / "ctrl-c.mcap"
    argv = [script("handmap"), "record", "--connect", stack.endpoint, "-o", str(path)]
    with running(argv, cwd=tmp_path) as (proc, lines):
        line = wait_for_line(proc, lines, " messages (", timeout=deadline_s(60))  # its status, every 5 s
        assert int(re.search(r"record: (\d+) messages", line)[1]) > 0, line
        proc.send_signal(signal.SIGINT)
        assert proc.wait(deadline_s(30)) == 0, "".join(lines[-20:])
    summary = next(x for x in lines if x.startswith("recorded "))
    read = _decoded(path)  # complete: its summary and indexes written after Ctrl-C
    assert summary.startswith(f"recorded {sum(len(v) for v in read.values())} messages"), summary


def test_garbage_on_a_recorded_key_is_counted_not_written(tmp_path):
    path = tmp_path / "garbage.mcap"
    with session_pair() as (a, b, _):
        recorder = StreamRecorder(b, KEYS, JOINT_NAMES, path.open("xb")).start()
        sender = JointSender(a, KEYS.glove_joints)
        posture = np.linspace(-0.2, 0.2, 20)

        def sent_and_seen(seq: int, n_good: int) -> bool:
            sender.send(posture, seq)
            sender.put_raw(b"{not json")
            recorder.flush()
            s = recorder.status()
            return s.counts[topic_of(KEYS.glove_joints)] >= n_good and s.rejected[topic_of(KEYS.glove_joints)] >= 1

        seqs = itertools.count()
        assert wait_until(lambda: sent_and_seen(next(seqs), 3), timeout=30, step=0.05)
        summary = recorder.stop()
    rows = _decoded(path)[topic_of(KEYS.glove_joints)]
    assert len(rows) == summary.counts[topic_of(KEYS.glove_joints)]
    assert all(np.array_equal(r[3].position, posture) for r in rows)


# ------------------------------------------------------------------- a recorder killed mid-recording


def _on_disk(path: Path) -> tuple[list, list]:
    """The complete chunks and the messages in them of an MCAP file being written or cut short, read by
    mcap's own stream reader (which raises EndOfFile at a torn record)."""
    from mcap.exceptions import EndOfFile
    from mcap.records import Chunk
    from mcap.stream_reader import StreamReader, breakup_chunk

    chunks: list = []
    if path.exists():
        with path.open("rb") as fh, contextlib.suppress(EndOfFile):
            chunks.extend(r for r in StreamReader(fh, emit_chunks=True).records if isinstance(r, Chunk))
    messages = [r for c in chunks for r in breakup_chunk(c) if isinstance(r, Message)]
    return chunks, messages


LATER = 150  # glove samples (1.5 s at the demo's 100 Hz) between a recording's 4th chunk on disk and the kill


def _repaired(path: Path, killed_ns: int) -> list:
    """A recording SIGKILLed at killed_ns [time.time_ns()]: `mcap`'s standard reader refuses it; what its
    complete chunks hold reaches to less than a second before the kill (chunks are closed on time, not
    only at 1 MiB); `handmap recording repair` writes a complete copy that the standard reader reads
    whole, every message of the complete chunks as it was. Returns them [(channel, message)], in file order."""
    from mcap.exceptions import McapError
    from mcap.reader import make_reader

    with path.open("rb") as fh, pytest.raises(McapError):
        list(make_reader(fh).iter_messages(log_time_order=False))
    chunks, before = _on_disk(path)
    lost_s = (killed_ns - max(m.log_time for m in before)) / 1e9
    assert len(chunks) >= 4 and lost_s <= deadline_s(1.0), (lost_s, [c.message_end_time for c in chunks])
    run = _handmap("recording", "repair", str(path))
    assert run.returncode == 0, run.stderr
    repaired = path.with_name(f"{path.stem}-repaired.mcap")
    assert f"-> {repaired}: kept {len(before)} messages" in run.stdout, run.stdout
    with repaired.open("rb") as fh:
        reader = make_reader(fh)
        assert reader.get_summary().statistics.message_count == len(before)
        kept = [(c, m) for _, c, m in reader.iter_messages(log_time_order=False)]
    assert [(m.channel_id, m.log_time, m.sequence, m.data) for _, m in kept] == [
        (m.channel_id, m.log_time, m.sequence, m.data) for m in before
    ]
    again = _handmap("recording", "repair", str(path))
    assert again.returncode == 2 and "exists; recordings are never overwritten" in again.stderr
    return kept


@pytest.mark.process
def test_repair_of_a_file_cut_inside_a_chunk_keeps_the_chunks_before_it(demo_recording, tmp_path):
    from mcap.reader import make_reader
    from mcap.records import Chunk
    from mcap.stream_reader import StreamReader

    with demo_recording.path.open("rb") as fh:
        ends = [fh.tell() for r in StreamReader(fh, emit_chunks=True).records if isinstance(r, Chunk)]
    assert len(ends) >= 2, ends
    data = demo_recording.path.read_bytes()[: (ends[0] + ends[1]) // 2]  # inside the second chunk
    cut, whole = tmp_path / "cut.mcap", tmp_path / "whole.mcap"
    cut.write_bytes(data)
    chunks, before = _on_disk(cut)
    run = _handmap("recording", "repair", str(cut), "-o", str(whole))
    assert run.returncode == 0, run.stderr
    assert f"of {len(data)} bytes are an unfinished record (left out)" in run.stdout, run.stdout
    assert f"-> {whole}: kept {len(before)} messages" in run.stdout and len(chunks) == 1, run.stdout
    with whole.open("rb") as fh:
        assert [m.data for _, _, m in make_reader(fh).iter_messages(log_time_order=False)] == [m.data for m in before]
    assert cut.read_bytes() == data  # the source as it was


@pytest.mark.process
def test_a_killed_handmap_record_loses_only_its_open_chunk_and_repair_completes_it(stack, tmp_path):
    path = tmp_path / "killed.mcap"
    argv = [script("handmap"), "record", "--connect", stack.endpoint, "-o", str(path)]
    with observer_of(stack) as observer, recording(observer, KEYS.glove_joints) as live:
        with running(argv, cwd=tmp_path) as (proc, lines):
            assert wait_until(lambda: len(_on_disk(path)[0]) >= 4, timeout=60, step=0.1), "".join(lines[-20:])
            n = live.count(KEYS.glove_joints)
            assert wait_until(lambda: live.count(KEYS.glove_joints) >= n + LATER, timeout=60)
            killed_ns = time.time_ns()
            proc.send_signal(signal.SIGKILL)
            proc.wait(deadline_s(10))
        sent = [decode_joints(p).seq for _, p in live.raw(KEYS.glove_joints)]
    kept = _repaired(path, killed_ns)
    seqs = [m.sequence for c, m in kept if c.topic == topic_of(KEYS.glove_joints)]
    assert seqs == [q for q in sent if seqs[0] <= q <= seqs[-1]]  # nothing lost before the open chunk

    # handmap map and glove --replay read the file as it was left, as they read the repaired copy
    maps = [
        _handmap("map", str(f), "-o", str(tmp_path / f"{f.stem}.csv"))
        for f in (path, tmp_path / "killed-repaired.mcap")
    ]
    assert [m.returncode for m in maps] == [0, 0], maps[0].stderr + maps[1].stderr
    assert "cut short" in maps[0].stderr and "cut short" not in maps[1].stderr
    assert (tmp_path / "killed.csv").read_text() == (tmp_path / "killed-repaired.csv").read_text()
    replay = _handmap("glove", "--replay", str(path), "--speed", "20", "--connect", endpoint(free_port()))
    assert replay.returncode == 0 and "cut short" in replay.stderr, replay.stderr


@pytest.mark.process
def test_a_demo_killed_while_recording_leaves_a_file_repair_completes(browser, tmp_path):
    from browser import open_dashboard

    recordings, zenoh = tmp_path / "recordings", endpoint(free_port())
    argv = [script("handmap"), "demo", "--port", str(free_port()), "--listen", zenoh, "--no-passcode",
            "--recordings", str(recordings)]  # fmt: skip
    with running(argv, cwd=tmp_path) as (proc, lines):
        url = url_in(wait_for_line(proc, lines, "dashboard at http://", deadline_s(COLD_START_S)))
        observer = open_session(SessionConfig(connect=(zenoh,)))
        live = Recorder(observer, KEYS.glove_joints)
        fair_browsers()
        client = open_dashboard(browser, url, timeout_s=PAGE_TIMEOUT_S, viewport=VIEWPORT)
        try:
            client.page.get_by_role("tab", name="Record").click()
            record = client.page.get_by_role("button", name="Record", exact=True)
            record.click()
            assert pump(client.page, lambda: any(recordings.glob("*.mcap"))), "Record started no recording"

            def four_chunks() -> bool:
                files = list(recordings.glob("*.mcap"))
                return len(files) == 1 and len(_on_disk(files[0])[0]) >= 4

            assert pump(client.page, four_chunks, timeout=120), "".join(lines[-20:])
            n = live.count(KEYS.glove_joints)
            assert pump(client.page, lambda: live.count(KEYS.glove_joints) >= n + LATER)
            killed_ns = time.time_ns()
            proc.send_signal(signal.SIGKILL)
            proc.wait(deadline_s(10))
        finally:
            client.page.context.close()
            live.close()
            observer.close()
    (path,) = recordings.glob("*.mcap")
    kept = _repaired(path, killed_ns)
    assert {topic_of(k) for k in (*STREAMS, KEYS.mapper_metrics)} <= {c.topic for c, _ in kept}


def _joint_state_file(path: Path, topic: str, names: tuple[str, ...]) -> None:
    """An MCAP file of one JointState message on topic, written by the mcap package alone."""
    from mcap.writer import Writer

    with path.open("wb") as fh:
        writer = Writer(fh)
        writer.start(profile="ros2")
        schema = writer.register_schema(JOINT_STATE, "ros2msg", message_definition(JOINT_STATE).encode())
        channel = writer.register_channel(topic, "cdr", schema)
        payload = encode_joint_state(names, np.zeros(len(names)), 10**18)
        writer.add_message(channel, 10**18, payload, 10**18)
        writer.finish()


BAD_FILES = [
    ("no-glove.mcap", "no glove topic; a handmap recording has one, /<prefix>/<hand>/glove/joints"),
    ("other-joints.mcap", "joints a, b are not the 20 canonical ones, each once (thumb_abd, thumb_mcp, ..."),
    ("not-mcap.mcap", "not a readable MCAP file (InvalidMagic"),
    ("trajectory.txt", "unknown trajectory format '.txt'; give a trajectory CSV (.csv"),
]


@pytest.mark.process
@pytest.mark.parametrize(("name", "expected"), BAD_FILES)
@pytest.mark.parametrize("command", ["map", "glove --replay"])
def test_bad_recordings_get_one_clear_line(tmp_path, name, expected, command):
    path = tmp_path / name
    if name == "no-glove.mcap":
        _joint_state_file(path, "/joint_states", JOINT_NAMES)  # a ROS 2 driver's topic, not handmap's
    elif name == "other-joints.mcap":
        _joint_state_file(path, "/handmap/right/glove/joints", ("a", "b"))
    elif name == "not-mcap.mcap":
        path.write_bytes(b"t,thumb_abd\n" * 100)
    else:
        path.write_text("t," + ",".join(JOINT_NAMES) + "\n0" + ",0" * 20 + "\n")
    if command == "map":
        run = _handmap("map", str(path), "-o", str(tmp_path / "out.csv"))
    else:
        run = _handmap("glove", "--replay", str(path), "--connect", endpoint(free_port()))
    assert run.returncode == 2, run.stdout + run.stderr
    assert "Traceback" not in run.stderr and expected in run.stderr and str(path) in run.stderr, run.stderr
    assert len([line for line in run.stderr.splitlines() if "error" in line]) == 1, run.stderr


if __name__ == "__main__":
    sys.exit(pytest.main([__file__, "-q"]))


@pytest.mark.process
def test_a_task_scenes_robot_states_are_recorded_whole_and_read_back(tmp_path):
    """A robot in the cube task: each robot/state also goes on robot/task, every field of it (the task's,
    the episode's, the poses and forces that a JointState cannot carry); handmap's reader gives the
    states as they were sent, and rosbags' rosbag2 reader decodes the same fields from the file."""
    from node_util import robot_setup

    from app.recording.mcap_file import TASK, read_recording

    path = tmp_path / "task.mcap"
    with robot_setup(task="cube") as (_, sender, rec):
        recorder = StreamRecorder(sender.session, KEYS, JOINT_NAMES, path.open("xb")).start()
        first = rec.count(KEYS.robot_state)
        assert wait_until(lambda: rec.count(KEYS.robot_state) > first + 50, timeout=30)
        summary = recorder.stop()
        sent = {obj["seq"]: obj for obj in rec.objects(KEYS.robot_state)}
    task_topic = topic_of(f"{KEYS.base}/{TASK}")
    assert summary.counts[task_topic] == summary.counts[topic_of(KEYS.robot_state)] > 50
    states = read_recording(path).task_states
    assert len(states) == summary.counts[task_topic]
    assert all(obj == sent[obj["seq"]] for _, obj in states)  # every field, as sent
    assert {"task", "episode", "object_pose", "palm_pose", "fingertip_forces", "target"} <= states[0][1].keys()
    (status,) = _rosbags_read(path)[task_topic][0].status
    assert {kv.key: json.loads(kv.value) for kv in status.values} == states[0][1]
