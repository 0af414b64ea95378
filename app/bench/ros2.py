"""ROS 2 next to handmap's JSON in one run: the cost of a message, and the glove-to-command path.

- codec: encode + decode of one 20-joint glove sample, as handmap's JSON (`encode_joints`,
  `decode_joints`) and as a ROS 2 JointState in CDR (`encode_joint_state`, `decode_joint_state`, and
  the attachment); the median over `batches` batches of `messages` each [us per message].
- path: a real mapper node in this process on its own Zenoh session, fed by this process over a
  second session on loopback, one sample at a time (the next once the command is back, at most
  `rate_hz`): glove sample put -> command arrived [us], once with the JSON keys and once with the
  ROS 2 topics (CDR in, CDR out; the ROS 2 mapper also puts the JSON command). The same mapper
  settings, the same postures (seed 0).
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from app.bench.stats import percentiles_us
from app.glove.motions import make_motion
from app.hands.model import load_hand
from app.joints import JOINT_NAMES
from app.mapping.limits import MotionLimits
from app.mapping.node import MapperNode, MapperNodeConfig
from app.ros2.messages import JOINT_STATE, decode_joint_state, encode_joint_state
from app.ros2.participant import RosConfig, RosParticipant
from app.ros2.rmw_zenoh import Attachment, topic_key
from app.transport.codec import decode_joints, encode_joints
from app.transport.keys import Keys
from app.transport.metrics import READY_PHASES
from app.transport.session import GLOVE, SessionConfig, declare_publisher, free_tcp_port, open_session

READY_S = 600.0  # longest wait for a mapper to be ready (a first start compiles its kernel)
ANSWER_S = 2.0  # longest wait for one command [s]


@dataclass(frozen=True)
class Ros2BenchConfig:
    """How much to measure."""

    messages: int = 2000  # messages per codec batch
    batches: int = 5  # codec batches (the median is reported)
    samples: int = 500  # glove samples per path
    rate_hz: float = 200.0  # at most this many samples per second on a path


def _postures(n: int) -> np.ndarray:
    motion = make_motion("pinch_power", seed=0, limits=load_hand("human_default").limits)
    return np.stack([motion(0.01 * i) for i in range(n)])


def _per_message_us(work: Callable[[], None], config: Ros2BenchConfig) -> float:
    times = []
    for _ in range(config.batches):
        t0 = time.perf_counter()
        for _ in range(config.messages):
            work()
        times.append((time.perf_counter() - t0) / config.messages)
    return 1e6 * float(np.median(times))


def codec_benchmark(config: Ros2BenchConfig) -> dict[str, float]:
    """us per message: JSON and CDR encode + decode of a 20-joint sample (CDR also with the attachment)."""
    theta = _postures(1)[0]
    attachment = Attachment(1, time.time_ns(), bytes(16)).encode()

    def json_trip() -> None:
        decode_joints(encode_joints(theta, stamp=time.time(), seq=1))

    def cdr_trip() -> None:
        decode_joint_state(encode_joint_state(JOINT_NAMES, theta, time.time_ns()))
        Attachment.decode(attachment)

    return {"json_us": _per_message_us(json_trip, config), "cdr_us": _per_message_us(cdr_trip, config)}


def _path(ros: RosConfig | None, postures: np.ndarray, rate_hz: float) -> dict[str, Any]:
    """Latencies [s] of one path: a mapper node (JSON, or ROS 2 with ros) fed sample by sample."""
    keys = Keys()
    port = free_tcp_port()
    arrived = threading.Event()
    with open_session(SessionConfig(listen=(f"tcp/127.0.0.1:{port}",))) as hub:
        node_config = MapperNodeConfig(engaged=True, limits=MotionLimits(max_velocity=None), realtime_priority=0,
                                       ros2=ros)  # fmt: skip
        node = MapperNode(node_config, session=SessionConfig(connect=(f"tcp/127.0.0.1:{port}",)))
        participant = None
        if ros is None:
            command_key = keys.robot_command
            publisher = declare_publisher(hub, keys.glove_joints, GLOVE)

            def send(theta: np.ndarray, seq: int) -> None:
                publisher.put(encode_joints(theta, stamp=time.time(), seq=seq))
        else:
            command_key = topic_key(ros.domain_id, ros.topic(ros.command_topic, keys.hand), JOINT_STATE)
            participant = RosParticipant(hub, ros.node_name("bench_glove", keys.hand))
            glove = participant.publisher(ros.topic(ros.glove_topic, keys.hand), JOINT_STATE, GLOVE)

            def send(theta: np.ndarray, seq: int) -> None:
                glove.put(encode_joint_state(JOINT_NAMES, theta, time.time_ns()))

        subscriber = hub.declare_subscriber(command_key, lambda _: arrived.set())
        latencies, lost = [], 0
        with node:
            deadline = time.monotonic() + READY_S
            while node.phase not in READY_PHASES and time.monotonic() < deadline:
                time.sleep(0.05)
            for seq in range(20):  # warm-up: until commands come back
                arrived.clear()
                send(postures[0], seq)
                if arrived.wait(ANSWER_S / 4):
                    break
            period = 1.0 / rate_hz
            for seq, theta in enumerate(postures, start=100):
                arrived.clear()
                t0 = time.perf_counter()
                send(theta, seq)
                if arrived.wait(ANSWER_S):
                    latencies.append(time.perf_counter() - t0)
                else:
                    lost += 1
                time.sleep(max(0.0, period - (time.perf_counter() - t0)))
            rejected = node.counters()["glove"]["rejected"]
        subscriber.undeclare()
        if participant is not None:
            participant.undeclare()
    return {"samples": len(latencies), **percentiles_us(np.array(latencies)), "lost": lost, "rejected": rejected}


def ros2_benchmark(config: Ros2BenchConfig) -> dict[str, Any]:
    """The codec figures and both paths, in this run."""
    postures = _postures(config.samples)
    return {
        "config": asdict(config),
        "codec": codec_benchmark(config),
        "json_path": _path(None, postures, config.rate_hz),
        "ros2_path": _path(RosConfig(), postures, config.rate_hz),
    }


def format_ros2(result: dict[str, Any]) -> str:
    """The figures as a few lines."""
    codec, cfg = result["codec"], result["config"]
    lines = [
        f"ROS 2 next to JSON, 20 joints: encode + decode {codec['json_us']:.1f} us (JSON) vs "
        f"{codec['cdr_us']:.1f} us (CDR JointState + attachment) per message",
        f"glove -> command through a mapper node on loopback, {cfg['samples']} samples one at a time; microseconds",
        f"{'path':8s} {'samples':>8s} {'p50':>8s} {'p90':>8s} {'p99':>8s} {'max':>8s} {'lost':>5s}",
    ]
    for name, key in (("JSON", "json_path"), ("ROS 2", "ros2_path")):
        p = result[key]
        lines.append(
            f"{name:8s} {p['samples']:8d} {p['median_us']:8.0f} {p['p90_us']:8.0f} {p['p99_us']:8.0f} "
            f"{p['max_us']:8.0f} {p['lost']:5d}"
        )
    return "\n".join(lines)
