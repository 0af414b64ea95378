"""The mapper as the dashboard sees it, over real Zenoh: RemoteMapper, the mapper child process, real-time priority.

- A starting mapper says what it waits for (its start-up phase) until it maps, and commands nothing
  before; RemoteMapper puts that in words for the dashboard.
- RemoteMapper rebuilds every cycle of a real MapperNode from its metrics (the same seq, k, D,
  angles and config), changes the configuration through the queryable (a refusal raises with the
  mapper's reason), follows changes made by others, and counts garbage on the metrics key
  without losing the last good cycle.
- MapperProcess runs the real `handmap mapper` in a child; killed, it is restarted with the newest
  configuration; a killed parent takes its mapper child with it.
- The mapper's loop thread runs under SCHED_FIFO when allowed, and says what would work when not.
"""

from __future__ import annotations

import dataclasses
import json
import logging
import os
import re
import signal
import subprocess
import sys
import textwrap
import threading
import time
from dataclasses import MISSING
from pathlib import Path

import msgspec
import numpy as np
import pytest
from conftest import random_postures
from deadlines import deadline_s, wait_until
from hypothesis import given, settings
from hypothesis import strategies as st
from node_util import KEYS, NO_LIMITS, JointSender, mapper_setup, prime, recording
from zenoh_util import REPO, endpoint, free_port, session

from app.errors import ConfigError
from app.hands.model import HandModel
from app.joints import JOINT_NAMES
from app.mapping.limits import MotionLimits
from app.mapping.mapper import MapperConfig, fit_config
from app.mapping.node import MapperNode, MapperNodeConfig
from app.mapping.node_document import NodeDocument, decode_document
from app.mapping.normalization import bounds_on_disk
from app.mapping.process import MapperProcess, child_session
from app.mapping.remote import RemoteMapper, decode_observed
from app.realtime import raise_thread_priority
from app.ros2.participant import RosConfig
from app.transport.codec import DecodeError, EncodeError, encode_json
from app.transport.keys import Keys
from app.transport.metrics import PHASES, MetricsCycle, decode_metrics, encode_metrics, status_of
from app.transport.session import COMMAND, SessionConfig, put


@pytest.mark.process
def test_remote_cycles_equal_the_nodes_own(human: HandModel, robot: HandModel) -> None:
    postures = random_postures(human, 30, seed=5)
    with mapper_setup() as (node, hub, glove, rec):
        remote = RemoteMapper(hub, KEYS, human, robot).start()
        got = []
        remote.add_listener(got.append)
        try:
            prime(node, glove, rec, postures[0])
            node_cycles = []
            node.add_listener(node_cycles.append)
            got.clear()
            for seq, posture in enumerate(postures[1:], start=1):
                n = len(node_cycles)
                glove.send(posture, seq=seq)
                assert wait_until(lambda n=n: len(node_cycles) > n, timeout=5)
            assert wait_until(lambda: len(got) >= len(node_cycles), timeout=5)
            by_seq = {c.seq: c for c in got}
            for mine in node_cycles:
                theirs = by_seq[mine.seq]
                np.testing.assert_array_equal(theirs.theta_h, mine.theta_h)
                np.testing.assert_array_equal(theirs.command, mine.command)
                np.testing.assert_array_equal(theirs.result.theta_r, mine.result.theta_r)
                np.testing.assert_array_equal(theirs.result.k, mine.result.k)
                assert (theirs.result.D, theirs.result.D_k1) == (mine.result.D, mine.result.D_k1)
                assert theirs.result.evaluations == mine.result.evaluations
                assert theirs.result.elapsed_s == pytest.approx(mine.result.elapsed_s, rel=1e-9)
                assert (theirs.glove_stamp, theirs.t_published) == (mine.glove_stamp, mine.t_published)
                assert theirs.config == mine.config
            assert remote.connected and not remote.stale
            assert remote.counters()["glove"]["taken"] == node.counters()["glove"]["taken"]
            assert remote.last_cycle().seq == len(postures) - 1
        finally:
            remote.stop()


@pytest.mark.process
def test_remote_config_changes_refusals_and_changes_made_by_others(human: HandModel, robot: HandModel) -> None:
    with mapper_setup() as (node, hub, glove, rec):
        remote = RemoteMapper(hub, KEYS, human, robot).start()  # no config given: fetched
        try:
            prime(node, glove, rec, np.zeros(20))
            assert remote.wait_ready(10)
            assert remote.mapper_config == node.mapper_config
            config = remote.update_config({"lo": 0.6, "eps": 0.02})
            assert config.lo == (0.6,) * 20 and config.eps == 0.02
            assert node.mapper_config == config == remote.mapper_config
            with pytest.raises(ConfigError, match="lo must be below hi"):
                remote.update_config({"lo": 2.0})
            with pytest.raises(ConfigError, match="unknown setting"):
                remote.update_config({"speed": 3})
            assert node.mapper_config == config  # nothing applied
            # a put from elsewhere: the metrics show a new config_version, the remote fetches it
            put(hub, KEYS.mapper_config, encode_json({"optimizer": "refined"}), COMMAND)
            glove.send(np.zeros(20), seq=1)
            assert wait_until(lambda: remote.mapper_config.optimizer == "refined", timeout=5)
            # the next cycle carries the configuration it ran with
            glove.send(np.zeros(20), seq=2)
            assert wait_until(lambda: (c := remote.last_cycle()) is not None and c.seq == 2, timeout=5)
        finally:
            remote.stop()


@pytest.mark.process
def test_remote_without_a_mapper_refuses_with_a_hint(human: HandModel, robot: HandModel) -> None:
    with session(SessionConfig(listen=(endpoint(free_port()),))) as alone:
        remote = RemoteMapper(alone, KEYS, human, robot, MapperConfig(), timeout_s=0.3).start()
        try:
            with pytest.raises(ConfigError, match="handmap mapper"):
                remote.update_config({"eps": 0.02})
            with pytest.raises(ConfigError, match="not sent to the mapper: eps: NaN"):  # before issue 9: sent as null
                remote.update_config({"eps": float("nan")})
            assert remote.stale and not remote.connected and remote.glove_rate_hz() == 0.0
            assert remote.counters()["glove"]["dropped"] == 0
            assert not remote.wait_ready(0.3)
        finally:
            remote.stop()


GARBAGE = [
    b"",
    b"\xff\xfe",
    b"[]",
    b'{"stale": "no"}',
    b'{"stale": false, "glove_rate_hz": 1e999}',
    b'{"stale": false, "glove_rate_hz": 1, "glove": {"dropped": 0}}',
]


@pytest.mark.process
def test_garbage_on_the_metrics_key_is_counted_and_keeps_the_last_cycle(human: HandModel, robot: HandModel) -> None:
    with mapper_setup() as (node, hub, glove, rec):
        remote = RemoteMapper(hub, KEYS, human, robot).start()
        try:
            prime(node, glove, rec, np.zeros(20))
            assert wait_until(lambda: remote.last_cycle() is not None and rec.count(KEYS.mapper_metrics), timeout=5)
            last = remote.last_cycle()  # (both subscribers have heard the mapper)
            good = rec.objects(KEYS.mapper_metrics)[-1]
            bad_cycle = {**good, "seq": 99, "k": [1.0] * 19}  # one short
            for payload in [*GARBAGE, encode_json(bad_cycle), b"x" * 100_000]:
                put(hub, KEYS.mapper_metrics, payload, COMMAND)
            assert wait_until(lambda: remote.rejected == len(GARBAGE) + 2, timeout=5), remote.rejected
            assert remote.last_cycle() is last
        finally:
            remote.stop()


VALID = {
    "stamp": 1.0, "phase": "mapping", "stale": False, "glove_rate_hz": 100.0,
    "engaged": True, "engage_reason": "engaged by request", "engaged_since": 0.5,
    "glove": {"received": 3, "taken": 3, "dropped": 0, "rejected": 1, "rejected_by_reason": {"not_utf8": 1}},
    "clipped_human": 0, "velocity_limited": 0, "map_failures": 0, "out_of_order": 0, "glove_restarts": 0,
    "not_commanded": 0,
    "config_version": 2, "config_rejected": 0, "seq": 7, "commanded": True,
    "D": 0.05, "D_k1": 0.07, "D_uniform": 0.05, "D_k1_uniform": 0.07, "weights": "power",
    "k": [1.0] * 20, "theta_h": [0.1] * 20, "theta_r": [0.1] * 20,
    "theta_mapped": [0.1] * 20, "iterations": 40, "evaluations": 212, "clipped": 0, "optimizer": "golden",
    "cycle_us": 30.0, "glove_stamp": 1.0, "t_received": 1.0, "t_published": 1.0, "latency_us": 100.0,
    "robot_joints": list(JOINT_NAMES),
}  # fmt: skip
JUNK = st.one_of(
    st.none(), st.booleans(), st.integers(), st.floats(), st.text(max_size=5), st.lists(st.floats(), max_size=25)
)


def test_a_valid_metrics_message_decodes() -> None:
    message = decode_metrics(encode_json(VALID))
    assert isinstance(message, MetricsCycle) and message.seq == 7 and len(message.k) == 20
    status = status_of(message)
    assert status["config_version"] == 2 and status["counters"]["glove"]["rejected"] == 1
    message = decode_metrics(encode_json({k: v for k, v in VALID.items() if k != "seq"}))
    assert not isinstance(message, MetricsCycle) and status_of(message)["glove_rate_hz"] == 100.0


def test_the_node_encodes_the_schema_the_observers_decode() -> None:
    sent = decode_metrics(encode_json(VALID))
    assert decode_metrics(encode_metrics(sent)) == sent
    with pytest.raises(DecodeError, match="Object missing required field `D`"):  # a cycle, all of it
        decode_metrics(encode_json({k: v for k, v in VALID.items() if k != "D"}))
    with pytest.raises(EncodeError, match="D: NaN or infinity cannot go on the wire"):
        encode_metrics(msgspec.structs.replace(sent, D=float("nan")))


def test_the_phase_is_one_the_mapper_can_be_in_or_absent() -> None:
    assert decode_metrics(encode_json({**VALID, "phase": "compiling"})).phase == "compiling"
    assert decode_metrics(encode_json({k: v for k, v in VALID.items() if k != "phase"})).phase is None
    with pytest.raises(DecodeError, match="phase must be one of compiling, normalization"):
        decode_metrics(encode_json({**VALID, "phase": "napping"}))


def test_robot_vectors_decode_for_the_robot_the_mapper_drives() -> None:
    robot = tuple(f"joint_{i}.0" for i in range(16))
    message = {**VALID, "robot_joints": list(robot), "k": [1.0] * 16, "theta_r": [0.1] * 16, "theta_mapped": [0.1] * 16}
    cycle = decode_metrics(encode_json(message), robot)
    assert isinstance(cycle, MetricsCycle) and len(cycle.theta_r) == 16 and len(cycle.theta_h) == 20
    with pytest.raises(DecodeError, match="robot_joints must be thumb_abd"):  # a fps_hand view of a 16-joint mapper
        decode_metrics(encode_json(message))
    with pytest.raises(DecodeError, match="k must be a list of 16 numbers"):
        decode_metrics(encode_json({**message, "k": [1.0] * 20}), robot)


def test_the_dashboard_takes_a_cycle_whose_weights_it_can_name() -> None:
    for weights in ("pinch", "custom"):
        cycle = decode_observed(encode_json({**VALID, "weights": weights}), JOINT_NAMES)
        assert isinstance(cycle, MetricsCycle) and cycle.weights == weights
    assert decode_metrics(encode_json({**VALID, "weights": "auto"})).weights == "auto"  # the schema: any short name
    with pytest.raises(DecodeError, match="weights must be one of power, precision, pinch, custom, got auto"):
        decode_observed(encode_json({**VALID, "weights": "auto"}), JOINT_NAMES)  # auto reports the preset it chose


@settings(max_examples=400, deadline=None)
@given(st.sampled_from(sorted(VALID)), JUNK)
def test_a_field_replaced_by_junk_decodes_checked_or_raises_decode_error(key: str, junk) -> None:
    message = {**VALID, key: junk}
    try:
        payload = encode_json(message)
    except Exception:
        return  # not encodable (NaN is refused on the way out too)
    try:
        decoded = decode_metrics(payload)
    except DecodeError:
        return
    status = status_of(decoded)
    assert type(status["stale"]) is bool and np.isfinite(status["glove_rate_hz"])
    assert all(type(v) is int for k, v in status["counters"].items() if k != "glove")
    if isinstance(decoded, MetricsCycle):
        vectors = [decoded.k, decoded.theta_h] + ([] if decoded.theta_r is None else [decoded.theta_r])
        assert all(np.isfinite(v).all() and len(v) == 20 for v in vectors)  # theta_r: None before a first command
        assert all(type(getattr(decoded, k)) is int and getattr(decoded, k) >= 0
                   for k in ("seq", "iterations", "evaluations", "clipped"))  # fmt: skip


# ---------------------------------------------------------------------------------- start-up


@pytest.mark.process
def test_a_starting_mapper_says_what_it_waits_for_and_commands_only_once_it_maps(
    human: HandModel, robot: HandModel, tmp_path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A first start: no normalization bounds on disk, so a spawned process computes them while the node
    compiles (or loads) its kernels. Meanwhile every metrics message carries the phase, the remote says
    it in words (what the dashboard shows), and the glove samples streaming in give no command; then
    the mapper maps by itself, and the bounds are on disk for the next start."""
    monkeypatch.setenv("HANDMAP_CACHE_DIR", str(tmp_path))  # an empty cache: the bounds must be computed
    assert not bounds_on_disk(human, robot)
    port = free_port()
    config = MapperNodeConfig(engaged=True, limits=NO_LIMITS)
    with (
        session(SessionConfig(listen=(endpoint(port),))) as hub,
        recording(hub, KEYS.robot_command, KEYS.mapper_metrics) as rec,
    ):
        remote = RemoteMapper(hub, KEYS, human, robot, MapperConfig()).start()
        glove = JointSender(hub, KEYS.glove_joints)
        said: list[str | None] = [remote.starting()]
        try:
            with MapperNode(config, session=SessionConfig(connect=(endpoint(port),))) as node:
                seq = iter(range(10**9))

                def commanded() -> bool:
                    said.append(remote.starting())
                    glove.send(np.zeros(20), seq=next(seq))  # a demo glove streams from the start
                    return rec.count(KEYS.robot_command) > 0

                assert wait_until(commanded, timeout=600, step=0.02), f"no command; the mapper said {said[-1]!r}"
                assert wait_until(lambda: remote.starting() is None, timeout=10), remote.starting()
                assert node.phase == "mapping"
        finally:
            remote.stop()
    assert said[0] == "its process is starting (no word from it yet)"
    assert PHASES["normalization"] == "computing normalization bounds" and PHASES["normalization"] in said
    phases = [json.loads(p)["phase"] for _, p in rec.raw(KEYS.mapper_metrics)]
    seen = [p for i, p in enumerate(phases) if i == 0 or p != phases[i - 1]]
    assert seen[-1] == "mapping" and "normalization" in seen
    order = list(PHASES)
    assert [order.index(p) for p in seen] == sorted(order.index(p) for p in seen), seen  # forward only
    first_command = rec.raw(KEYS.robot_command)[0][0]
    last_waiting = max(t for t, p in rec.raw(KEYS.mapper_metrics) if json.loads(p)["phase"] != "mapping")
    assert last_waiting <= first_command  # nothing commanded before it mapped
    assert bounds_on_disk(human, robot)  # the spawned process stored them


# ---------------------------------------------------------------------------------- the child process


@pytest.mark.process
def test_the_mapper_process_is_restarted_with_the_newest_configuration(human: HandModel, robot: HandModel) -> None:
    port = free_port()
    parent = SessionConfig(listen=(endpoint(port),))
    with session(parent) as hub:
        remote = RemoteMapper(hub, KEYS, human, robot, MapperConfig()).start()
        process = MapperProcess(MapperNodeConfig(keys=KEYS), lambda: remote.mapper_config, parent, 0.2).start()
        try:
            assert remote.wait_ready(60), "the mapper process did not answer"
            remote.update_config({"lo": 0.7})
            first = process.status().pid
            assert first is not None
            assert remote.ready
            os.kill(first, signal.SIGKILL)
            assert wait_until(lambda: not remote.ready, timeout=10), "the killed mapper's ready token stayed"
            assert wait_until(lambda: process.status().restarts == 1 and process.status().running, timeout=10)
            assert process.status().pid != first and process.status().last_exit == -signal.SIGKILL
            assert remote.wait_ready(60), "the restarted mapper process did not answer"
            assert remote.mapper_config.lo == (0.7,) * 20  # the restart kept the operator's setting
        finally:
            process.stop()
            remote.stop()
        assert process.status().pid is None
        assert wait_until(lambda: not _alive(first), timeout=5)


@pytest.mark.process
def test_a_mapper_process_killed_while_disengaged_comes_back_disengaged(human: HandModel, robot: HandModel) -> None:
    """Started engaged (as `demo --engaged`), disengaged by the operator, then killed: the restarted child is
    disengaged too and commands nothing while the glove streams (before: it came back "started engaged")."""
    port = free_port()
    parent = SessionConfig(listen=(endpoint(port),))
    with session(parent) as hub, recording(hub, KEYS.robot_command, KEYS.mapper_metrics) as rec:
        remote = RemoteMapper(hub, KEYS, human, robot, MapperConfig()).start()
        node = MapperNodeConfig(keys=KEYS, engaged=True, limits=NO_LIMITS)
        process = MapperProcess(node, lambda: remote.mapper_config, parent, 0.2, remote.engaged_for_restart).start()
        glove = JointSender(hub, KEYS.glove_joints)
        seq = iter(range(1, 10**9))
        try:
            assert remote.wait_ready(deadline_s(120)), "the mapper process did not answer"
            assert wait_until(lambda: glove.send(np.zeros(20), next(seq)) and rec.count(KEYS.robot_command) > 0,
                              timeout=30, step=0.01), "the engaged mapper sent no command"  # fmt: skip
            remote.set_engaged(False)
            first = process.status().pid
            assert first is not None
            assert remote.ready
            os.kill(first, signal.SIGKILL)
            assert wait_until(lambda: not remote.ready, timeout=10), "the killed mapper's ready token stayed"
            assert wait_until(lambda: process.status().restarts == 1 and process.status().running, timeout=10)
            n_commands = rec.count(KEYS.robot_command)
            restarted = process.status().pid
            before = len(rec.raw(KEYS.mapper_metrics))

            def mapped_50() -> bool:  # the new child has mapped 50 glove samples of its own
                glove.send(np.zeros(20), next(seq))
                return sum(m.get("seq", 0) > 0 for m in rec.objects(KEYS.mapper_metrics, before)) >= 50

            assert wait_until(mapped_50, timeout=deadline_s(120), step=0.01), "the restarted mapper maps nothing"
            after = rec.objects(KEYS.mapper_metrics, before)
        finally:
            process.stop()
            remote.stop()
    assert restarted != first
    assert rec.count(KEYS.robot_command) == n_commands  # not one command from the restarted child
    assert after and not any(m["engaged"] for m in after)
    assert after[-1]["engage_reason"].startswith("started disengaged")


def _alive(pid: int | None) -> bool:
    if pid is None:
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    with open(f"/proc/{pid}/stat") as f:
        return f.read().split()[2] != "Z"


@pytest.mark.process
def test_a_killed_parent_takes_its_mapper_process_with_it(tmp_path) -> None:
    script = textwrap.dedent(f"""
        import time
        from app.mapping.mapper import MapperConfig
        from app.mapping.node import MapperNodeConfig
        from app.mapping.process import MapperProcess
        from app.transport.session import SessionConfig, open_session
        parent = SessionConfig(listen=("tcp/127.0.0.1:{free_port()}",))
        hub = open_session(parent)
        process = MapperProcess(MapperNodeConfig(), MapperConfig, parent).start()
        print("CHILD", process.status().pid, flush=True)
        time.sleep(600)
    """)
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    proc = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE, text=True, env=env, cwd=REPO)
    try:
        assert proc.stdout is not None
        line = proc.stdout.readline()
        assert line.startswith("CHILD "), line
        child = int(line.split()[1])
        assert _alive(child)
        proc.kill()
        proc.wait(10)
        assert wait_until(lambda: not _alive(child), timeout=15), "the mapper process outlived its parent"
    finally:
        if proc.poll() is None:
            proc.kill()


@pytest.mark.process
def test_every_node_setting_reaches_the_mapper_child(capfd: pytest.CaptureFixture[str]) -> None:
    """A non-default value of every MapperNodeConfig field arrives in the running child: the child logs the
    document it decoded, and acts on it (its keys, its metrics period, still engaged with no glove)."""
    keys = Keys("lab/rt", "left")
    node = MapperNodeConfig(
        human="human_default_left",
        robot=str(REPO / "hand_models" / "fps_hand" / "hand.toml"),  # a right robot, by path
        keys=keys,
        allow_mirror=True,  # needed: a left glove drives a right robot
        stale_after_s=0.4,
        limits=MotionLimits(max_velocity=2.5, max_acceleration=40.0, max_step_s=0.02),
        engaged=True,
        disengage_after_s=None,  # never: the default (3 s) would disengage without a glove
        status_period_s=0.35,
        realtime_priority=0,
        ros2=RosConfig(domain_id=3, namespace="/lab", glove_topic="{hand}/glove"),
    )
    assert all(getattr(node, f.name) != f.default for f in dataclasses.fields(node) if f.default is not MISSING)
    assert node.keys != Keys() and node.limits != MotionLimits()  # the fields with a default factory
    mapper_config = MapperConfig(lo=(0.6,), eps=0.02)
    parent = SessionConfig(listen=(endpoint(free_port()),))
    with session(parent) as hub, recording(hub, keys.mapper_metrics) as rec:
        remote = RemoteMapper(hub, keys, "human_default_left", node.robot, mapper_config).start()
        process = MapperProcess(node, lambda: mapper_config, parent).start()
        try:
            assert remote.wait_ready(deadline_s(120)), "the mapper process did not say it is ready"
            assert remote.mapper_config == fit_config(mapper_config, remote.own_target)
            n, t_ready = rec.count(keys.mapper_metrics), time.time()
            beyond = t_ready + MapperNodeConfig().disengage_after_s + 0.5  # type: ignore[operator]
            assert wait_until(lambda: rec.objects(keys.mapper_metrics)[-1]["stamp"] > beyond, deadline_s(20))
            stamps = [m["stamp"] for m in rec.objects(keys.mapper_metrics, n)]
            assert len(stamps) >= 5 and np.median(np.diff(stamps)) > 0.3, np.diff(stamps)  # status_period_s
            assert rec.objects(keys.mapper_metrics)[-1]["engaged"] is True
        finally:
            process.stop()
            remote.stop()
    logged = re.search(r"mapper: node configuration (\{.*\})$", capfd.readouterr().err, re.MULTILINE)
    assert logged, "the child did not log its configuration"
    sent = NodeDocument(node, mapper_config, child_session(parent))
    assert decode_document(logged[1], "the child's log") == sent


def test_the_child_session_joins_the_parent() -> None:
    peer = SessionConfig(listen=("tcp/0.0.0.0:7447",), connect=("tcp/10.0.0.2:7447",), multicast_scouting=True)
    assert child_session(peer) == SessionConfig(
        mode="peer", connect=("tcp/127.0.0.1:7447", "tcp/10.0.0.2:7447"), listen=("tcp/127.0.0.1:0",),
        multicast_scouting=True,
    )  # fmt: skip
    client = SessionConfig(mode="client", connect=("tcp/router:7447",))
    assert child_session(client) == SessionConfig(mode="client", connect=("tcp/router:7447",))
    assert child_session(SessionConfig(zenoh_config=Path("z.json5"))) == SessionConfig(zenoh_config=Path("z.json5"))


# ---------------------------------------------------------------------------------- real-time priority


def _policy_in_thread(priority: int) -> tuple[bool, int]:
    box: dict = {}

    def run() -> None:
        box["ok"] = raise_thread_priority(priority, logging.getLogger("test"))
        box["policy"] = os.sched_getscheduler(0)

    t = threading.Thread(target=run)
    t.start()
    t.join()
    return box["ok"], box["policy"]


@pytest.mark.skipif(os.geteuid() != 0, reason="SCHED_FIFO needs root or CAP_SYS_NICE")
def test_the_loop_thread_runs_at_real_time_priority_and_only_it() -> None:
    assert _policy_in_thread(50) == (True, os.SCHED_FIFO)
    assert os.sched_getscheduler(0) == os.SCHED_OTHER  # the calling thread is untouched
    assert _policy_in_thread(0) == (False, os.SCHED_OTHER)
    with pytest.raises(ValueError, match=r"0 \(off\) or 1\.\.99"):
        raise_thread_priority(100, logging.getLogger("test"))


@pytest.mark.process
@pytest.mark.skipif(os.geteuid() != 0, reason="needs root to drop to an unprivileged user")
def test_a_refused_priority_says_what_would_work() -> None:
    script = textwrap.dedent("""
        import logging, os
        from app.realtime import raise_thread_priority   # (nobody may not read this Python's files, e.g. under /root)
        logging.basicConfig(level=logging.INFO, format="%(levelname)s %(message)s")
        os.setgid(65534); os.setuid(65534)   # nobody: no CAP_SYS_NICE, rtprio limit 0
        print("RESULT", raise_thread_priority(50, logging.getLogger("t")), os.sched_getscheduler(0) == os.SCHED_OTHER)
    """)
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    out = subprocess.run(
        [sys.executable, "-c", script], capture_output=True, text=True, env=env, cwd="/", timeout=deadline_s(60)
    )
    assert "RESULT False True" in out.stdout, out.stdout + out.stderr
    assert "CAP_SYS_NICE" in out.stderr and "--realtime-priority 0" in out.stderr
