"""Nothing the network sends can crash a node or displace its last good state (REFERENCE.md section 9, issues 4 and 9).

Garbage on every key a node subscribes to (the mapper: glove/joints and mapper/config, as puts and
as queries; the robot: robot/command): random bytes, broken and wrong JSON, NaN/Infinity literals,
numbers that overflow, wrong lengths, unknown and duplicate names, deep nesting, 10 MB payloads,
and a flood of thousands of them. Each rejection is counted (mailbox stats, metrics), the log gets
one line per reason per period, the last good command stays in force and the node carries on.
And a node whose peer is killed and restarted carries on without a restart of its own. The
dashboard's robot/state subscriber gets the same garbage; and no node ever puts NaN on the wire
(a NaN command, state or glove sample is counted and skipped, the loop carries on).
"""

from __future__ import annotations

import dataclasses
import itertools
import json
import logging
import math
import signal
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from conftest import random_postures
from deadlines import deadline_s, wait_until
from node_util import (
    KEYS,
    SETTLED,
    JointSender,
    command_until_settled,
    mapper_setup,
    prime,
    processes,
    recording,
    robot_setup,
    states,
)
from zenoh_util import endpoint, free_port, session, session_pair

from app.dashboard.feed import Feed
from app.glove.node import GloveConfig, GloveNode
from app.hands.model import HandModel
from app.mapping.mapper import MapperConfig, MapResult
from app.mapping.remote import RemoteMapper
from app.robot.node import MAX_CATCH_UP_S, RobotNode, RobotNodeConfig
from app.robot.sim import HandState, SimulatedHand
from app.transport.codec import Reject, encode_joints
from app.transport.query import ask
from app.transport.session import COMMAND, SessionConfig, put

BIG = 512 * 1024  # above the codec's 64 KiB, under the session's cap (larger ones never reach a callback)
NAMES = [f"{f}_{j}" for f in ("thumb", "index", "middle", "ring", "little") for j in ("abd", "mcp", "pip", "dip")]


def _message(**fields: object) -> bytes:
    base: dict[str, object] = {"stamp": 1.0, "seq": 5, "position": [0.1] * 20}
    base.update(fields)
    return json.dumps({k: v for k, v in base.items() if v is not ...}).encode()


def garbage_kinds(rng: np.random.Generator) -> dict[bytes, str]:
    """One payload of each kind of garbage -> the Reject reason the codec must name."""
    zeros = ", ".join(["0"] * 19)
    kinds = {
        rng.bytes(200): Reject.NOT_UTF8,  # random bytes (with a 0x80..0xff byte for sure below)
        b"\xff\xfe" + rng.bytes(50): Reject.NOT_UTF8,
        b"": Reject.MALFORMED_JSON,
        b"{": Reject.MALFORMED_JSON,
        b'{"stamp": 1, "seq": 5, "position": [0.1, 0.2': Reject.MALFORMED_JSON,
        b'{"stamp": 1, "seq": 5, "position": [NaN, ' + zeros.encode() + b"]}": Reject.MALFORMED_JSON,
        b'{"stamp": 1, "seq": 5, "position": [Infinity, ' + zeros.encode() + b"]}": Reject.MALFORMED_JSON,
        b'{"stamp": -Infinity, "seq": 5, "position": [0, ' + zeros.encode() + b"]}": Reject.MALFORMED_JSON,
        b"[" * 100_000 + b"]" * 100_000: Reject.TOO_LARGE,  # 200 kB of nesting
        b"[" * 30_000: Reject.MALFORMED_JSON,  # nesting under the size cap
        b'"position"': Reject.NOT_OBJECT,
        b"[0.1, 0.2]": Reject.NOT_OBJECT,
        b"null": Reject.NOT_OBJECT,
        _message(position=...): Reject.MISSING_FIELD,
        _message(seq=...): Reject.MISSING_FIELD,
        _message(position="0.1 " * 20): Reject.BAD_TYPE,
        _message(position=["0.1"] * 20): Reject.BAD_TYPE,
        _message(seq=-1): Reject.BAD_TYPE,
        _message(seq=1.5): Reject.BAD_TYPE,
        _message(stamp="now"): Reject.BAD_TYPE,
        _message(position=[0.1] * 19): Reject.WRONG_LENGTH,
        _message(position=[0.1] * 21): Reject.WRONG_LENGTH,
        _message(position=[]): Reject.WRONG_LENGTH,
        _message(velocity=[0.0] * 19): Reject.WRONG_LENGTH,
        _message(name=[*NAMES[:19], "index_pp"]): Reject.UNKNOWN_NAME,
        _message(name=[*NAMES[:19], "wrist"]): Reject.UNKNOWN_NAME,
        _message(name=[*NAMES[:19], NAMES[0]]): Reject.DUPLICATE_NAME,
        _message(name=NAMES[:19]): Reject.WRONG_LENGTH,
        _message(extra={"nested": 1}): Reject.BAD_TYPE,
        b'{"stamp": 1, "seq": 5, "position": [1e999, ' + zeros.encode() + b"]}": Reject.NOT_FINITE,
        b'{"stamp": 1, "seq": 5, "position": [1' + b"0" * 400 + b", " + zeros.encode() + b"]}": Reject.NOT_FINITE,
        b'{"stamp": 1, "seq": 1' + b"0" * 5000 + b', "position": [0]}': Reject.NOT_FINITE,  # 5000 digits: inf
        rng.bytes(BIG): Reject.TOO_LARGE,
        b'{"stamp": 1, "seq": 5, "position": [' + b"0.1, " * (BIG // 5) + b"0.1]}": Reject.TOO_LARGE,
    }
    return {k: str(v) for k, v in kinds.items()}


def flood(rng: np.random.Generator, n: int) -> list[bytes]:
    """n small garbage payloads of every kind but the big ones, interleaved."""
    small = [p for p in garbage_kinds(rng) if len(p) < 10_000]
    return [small[i % len(small)] if i % 3 else rng.bytes(int(rng.integers(1, 400))) for i in range(n)]


def transport_lines(caplog: pytest.LogCaptureFixture, key: str) -> list[str]:
    return [r.getMessage() for r in caplog.records if r.name == "app.transport" and key in r.getMessage()]


# ---------------------------------------------------------------------------------- the mapper


def test_garbage_on_glove_joints_is_counted_and_changes_nothing(
    human: HandModel, caplog: pytest.LogCaptureFixture
) -> None:
    rng = np.random.default_rng(0)
    kinds = garbage_kinds(rng)
    burst = flood(rng, 3000)
    good = random_postures(human, 2, seed=1)
    caplog.set_level(logging.WARNING, logger="app.transport")
    with mapper_setup() as (node, _, glove, rec):
        prime(node, glove, rec, good[0])
        n_commands = rec.count(KEYS.robot_command)
        first = rec.joints(KEYS.robot_command)[-1]
        t0 = time.monotonic()
        for payload in kinds:
            glove.put_raw(payload)
        assert wait_until(lambda: node.glove.stats().rejected == len(kinds), timeout=30), node.glove.stats()
        by_reason = node.glove.stats().rejected_by_reason
        expected: dict[str, int] = {}
        for reason in kinds.values():
            expected[reason] = expected.get(reason, 0) + 1
        assert by_reason == expected
        for payload in burst:
            glove.put_raw(payload)
        total = len(kinds) + len(burst)
        assert wait_until(lambda: node.glove.stats().rejected == total, timeout=30), node.glove.stats()
        m0 = rec.count(KEYS.mapper_metrics)
        assert wait_until(lambda: any(m["glove"]["rejected"] == total for m in rec.objects(KEYS.mapper_metrics, m0)))
        assert rec.count(KEYS.robot_command) == n_commands  # no command came out of the garbage
        latest = node.glove.latest
        assert latest is not None and latest.value.seq == 0 and np.array_equal(latest.value.position, good[0])
        assert node.running and node.last_cycle() is not None and node.last_cycle().seq == 0  # type: ignore[union-attr]
        lines_during = len(transport_lines(caplog, KEYS.glove_joints))
        periods = 1 + int((time.monotonic() - t0) / 5.0)  # one line per reason per 5 s at most
        glove.send(good[1], seq=1)  # the stream carries on
        assert wait_until(lambda: rec.count(KEYS.robot_command) == n_commands + 1, timeout=10)
        after = rec.joints(KEYS.robot_command)[-1]
    assert after.seq == 1 and not np.array_equal(after.position, first.position)
    assert 1 <= lines_during <= periods * len(expected)  # whatever the flood
    assert len(transport_lines(caplog, KEYS.glove_joints)) <= (periods + 1) * len(expected)  # + the tail at stop
    assert any("rejected" in line and "samples" in line for line in transport_lines(caplog, KEYS.glove_joints))


CONFIG_GARBAGE = [
    b"\xff\xfe\x00garbage",
    b"",
    b"{",
    b"[" * 30_000,
    b"1" * 5000,
    b'{"eps": NaN}',
    b'{"eps": Infinity}',
    b'{"eps": 1e999}',
    b'{"lo": [0.5, 0.6], "hi": 1.5}',
    b'{"lo": "low"}',
    b'{"lo": null}',
    b'{"sweeps": 1e999}',
    b'{"sweeps": true}',
    b'{"optimizer": ["golden"]}',
    b'{"grouping": "per_atom"}',
    b'{"warm_start": 1}',
    b'{"eps": true}',
    b'{"lo": -1.7e308, "hi": 1.7e308}',  # accepted before issue 9: the search overflowed to NaN k and the loop died
    b'{"offsets": [NaN]}',
    b'{"eps": 0.02, "nonsense": 1}',
    b" " * BIG,
]


def test_garbage_on_mapper_config_is_refused_and_counted(caplog: pytest.LogCaptureFixture) -> None:
    caplog.set_level(logging.WARNING, logger="app.mapper")
    with mapper_setup() as (node, hub, glove, rec):
        prime(node, glove, rec, np.zeros(20))
        ok, body = ask(hub, KEYS.mapper_config, b'{"eps": 0.02}', timeout=deadline_s(5))
        assert ok
        good = json.loads(body)
        queries = [p for p in CONFIG_GARBAGE if p]  # (a query without a payload is a plain get)
        t0 = time.monotonic()
        for payload in queries:  # queries: each answered with the reason
            ok, body = ask(hub, KEYS.mapper_config, payload, timeout=deadline_s(10))
            assert not ok and json.loads(body)["error"], payload[:40]
        assert node.counters()["config_rejected"] == len(queries)
        for _ in range(20):  # puts: nobody to answer, so counted and logged at a limited rate
            for payload in CONFIG_GARBAGE:
                put(hub, KEYS.mapper_config, payload, COMMAND)
        total = len(queries) + 20 * len(CONFIG_GARBAGE)
        assert wait_until(lambda: node.counters()["config_rejected"] == total, timeout=30), node.counters()
        ok, body = ask(hub, KEYS.mapper_config, timeout=deadline_s(5))
        assert ok and json.loads(body) == good
        assert node.mapper_config.to_dict() == good and node.counters()["config_version"] == 1
        glove.send(np.zeros(20), seq=1)  # still mapping, with the good configuration
        assert wait_until(lambda: rec.joints(KEYS.robot_command)[-1].seq == 1)
        m0 = rec.count(KEYS.mapper_metrics)
        assert wait_until(lambda: any(m["config_rejected"] == total for m in rec.objects(KEYS.mapper_metrics, m0)))
        periods = 1 + int((time.monotonic() - t0) / 5.0)  # one line per 5 s at most
    lines = [r for r in caplog.records if "mapper/config" in r.getMessage()]
    assert 1 <= len(lines) <= periods and not any(r.exc_info for r in caplog.records)  # no tracebacks


def test_settings_that_would_stall_the_search_do_not_stop_the_loop(human: HandModel) -> None:
    """eps below what float64 can resolve (and sweeps far beyond what a cycle can afford) refused; the smallest
    eps and the widest bounds allowed accepted, and the loop keeps mapping."""
    postures = random_postures(human, 3, seed=2)
    with mapper_setup() as (node, hub, glove, rec):
        prime(node, glove, rec, postures[0])
        for costly in (b'{"eps": 1e-300}', b'{"sweeps": 100}'):
            ok, body = ask(hub, KEYS.mapper_config, costly, timeout=deadline_s(5))
            assert not ok and b"must be" in body, body
        for seq, change in enumerate([b'{"eps": 0.0001, "sweeps": 10}', b'{"eps": 0.01, "lo": -100, "hi": 100}'], 1):
            ok, body = ask(hub, KEYS.mapper_config, change, timeout=deadline_s(5))
            assert ok, body
            n = rec.count(KEYS.robot_command)
            glove.send(postures[seq], seq)
            assert wait_until(lambda n=n: rec.count(KEYS.robot_command) > n, timeout=10), "the loop hung"
            command = rec.joints(KEYS.robot_command)[-1]
            assert command.seq == seq and node.running
            assert np.all(command.position >= node.robot.limits[:, 0])
            assert np.all(command.position <= node.robot.limits[:, 1])


# ---------------------------------------------------------------------------------- the robot


def test_garbage_on_robot_command_keeps_the_last_good_target(
    robot: HandModel, caplog: pytest.LogCaptureFixture
) -> None:
    rng = np.random.default_rng(3)
    kinds = garbage_kinds(rng)
    burst = flood(rng, 2000)
    lim = robot.limits
    target = lim[:, 0] + 0.4 * (lim[:, 1] - lim[:, 0])
    caplog.set_level(logging.WARNING, logger="app.transport")
    with robot_setup() as (node, sender, rec):
        command_until_settled(sender, rec, target, seq=3)
        for payload in [*kinds, *burst]:
            sender.put_raw(payload)
        total = len(kinds) + len(burst)
        assert wait_until(lambda: node.counters()["commands"]["rejected"] == total, timeout=30), node.counters()
        n0 = rec.count(KEYS.robot_state)
        assert wait_until(lambda: rec.count(KEYS.robot_state) >= n0 + 40, timeout=10)  # still publishing
        after = states(rec, n0)
        counters = node.counters()
        assert node.running
        moved = command_until_settled(sender, rec, np.zeros(20), seq=4)  # and still obeying
    assert all(s.extra["command_seq"] == 3 and np.array_equal(s.extra["target"], target) for s in after)
    assert np.abs(np.stack([s.position for s in after]) - target).max() < SETTLED
    assert counters["commands"]["received"] >= 1 and counters["rejected_targets"] == 0
    assert moved.extra["command_seq"] == 4
    lines = transport_lines(caplog, KEYS.robot_command)
    assert 1 <= len(lines) <= 2 * len(set(kinds.values()))


# ---------------------------------------------------------------------------------- restarts


@pytest.mark.process
def test_glove_and_robot_carry_on_when_the_mapper_is_killed_and_restarted(tmp_path: Path) -> None:
    port = free_port()
    mapper_args = ["mapper", "--engaged", "--disengage-after", "0", "--listen", endpoint(port)]  # a glove restart here
    with (
        session(SessionConfig(connect=(endpoint(port),))) as observer,
        recording(observer, KEYS.glove_joints, KEYS.robot_command, KEYS.robot_state) as rec,
        processes(tmp_path) as start,
    ):
        mapper = start("mapper", *mapper_args)
        glove = start("glove", "glove", "--connect", endpoint(port), "--rate", "100", "--motion", "wave")
        robot = start("robot", "robot", "--connect", endpoint(port))

        def flowing(since: int) -> bool:
            """A command for a glove sample newer than since, in force on the robot."""
            s = states(rec, max(0, rec.count(KEYS.robot_state) - 2))
            return bool(s) and s[-1].extra["command_seq"] > since

        # (this observer's own route to the mapper's commands can come after the robot's)
        assert wait_until(lambda: flowing(0) and rec.count(KEYS.robot_command) > 0, timeout=60), (
            mapper.log() + robot.log()
        )
        mapper.kill()  # as if it crashed (and reaped)
        killed = time.time()
        n_glove, n_state = rec.count(KEYS.glove_joints), rec.count(KEYS.robot_state)
        assert wait_until(
            lambda: rec.count(KEYS.glove_joints) > n_glove + 50 and rec.count(KEYS.robot_state) > n_state + 100,
            timeout=30,
        ), "the glove or the robot stopped with the mapper"
        assert glove.alive() and robot.alive()
        commands = rec.joints(KEYS.robot_command)
        assert all(c.extra["glove_stamp"] < killed for c in commands)  # nobody maps what came after the kill
        held = {s.extra["command_seq"] for s in states(rec, rec.count(KEYS.robot_state) - 50)}
        assert len(held) == 1  # the robot holds the last command it got

        restarted = start("mapper", *mapper_args)  # the same endpoint, a new process
        glove_seq = rec.joints(KEYS.glove_joints)[-1].seq

        def mapped_again() -> list[int]:
            """The seqs of the commands for glove samples sent after the kill."""
            return [c.seq for c in rec.joints(KEYS.robot_command) if c.extra["glove_stamp"] > killed]

        # the robot may reach the new mapper before this observer's own reconnection does (retry back-off)
        def observed() -> bool:
            new = mapped_again()
            return flowing(glove_seq) and bool(new) and new[-1] > glove_seq

        assert wait_until(observed, timeout=60), restarted.log() + robot.log() + glove.log()
        assert glove.alive() and robot.alive()
        again = mapped_again()
        assert again == sorted(set(again)) and again[-1] > glove_seq
        assert "Traceback" not in restarted.log() + glove.log() + robot.log()

        glove.stop()  # and the other way round: the glove goes, the mapper waits, a new glove comes
        assert wait_until(lambda: "stopped after" in glove.log(), timeout=10)
        n = rec.count(KEYS.robot_command)
        last_old = rec.joints(KEYS.robot_command)[-1].seq
        glove2 = start("glove", "glove", "--connect", endpoint(port), "--rate", "100")
        assert wait_until(lambda: any(c.seq < last_old for c in rec.joints(KEYS.robot_command, n)), timeout=60), (
            glove2.log()
        )  # the new glove counts from 0 again
        assert restarted.alive() and robot.alive()


@pytest.mark.process
def test_flood_from_another_process_does_not_starve_the_stream(tmp_path: Path) -> None:
    """Thousands of garbage messages from a second publisher while the glove streams: every good
    sample still gets its command, or is counted as superseded by a newer one."""
    port = free_port()
    with (
        session(SessionConfig(listen=(endpoint(port),))) as hub,
        recording(hub, KEYS.robot_command, KEYS.mapper_metrics) as rec,
        processes(tmp_path) as start,
    ):
        start("mapper", "mapper", "--engaged", "--connect", endpoint(port))
        sender = JointSender(hub, KEYS.glove_joints)
        rng = np.random.default_rng(9)
        deadline = time.monotonic() + deadline_s(60)
        while rec.count(KEYS.robot_command) == 0:  # until the mapper is up
            assert time.monotonic() < deadline, "no mapper"
            sender.send(np.zeros(20), seq=0)
            time.sleep(0.1)
        garbage = flood(rng, 4000)
        for seq in range(1, 101):
            for payload in garbage[40 * (seq - 1) : 40 * seq]:
                sender.put_raw(payload)
            sender.send(np.full(20, -0.01 * (seq % 50)), seq)
            time.sleep(0.005)
        assert wait_until(lambda: rec.joints(KEYS.robot_command)[-1].seq == 100, timeout=10)

        def settled() -> dict | None:
            """The mapper's counters once it has taken or dropped every good sample it received."""
            metrics = rec.objects(KEYS.mapper_metrics)[-1]
            m = metrics["glove"]
            done = m["rejected"] == len(garbage) and m["taken"] + m["dropped"] == m["received"]
            return {**m, "not_commanded": metrics["not_commanded"]} if done else None

        assert wait_until(settled, timeout=10), rec.objects(KEYS.mapper_metrics)[-1]
        counts = settled()
        seqs = [c.seq for c in rec.joints(KEYS.robot_command)]
    assert seqs == sorted(seqs) and seqs[-1] == 100  # in order, to the last one
    # not starved: one command per sample taken (but those taken while the just started mapper waited
    # to hear where the robot is: counted), and a good sample without a command was superseded in the
    # newest-wins mailbox (counted), not lost among the garbage
    assert counts is not None and len(seqs) == counts["taken"] - counts["not_commanded"]
    assert len(set(range(1, 101)) - set(seqs)) <= counts["dropped"]


@pytest.mark.process
def test_a_stalled_robot_process_resumes_real_time_stepping(tmp_path: Path, robot: HandModel) -> None:
    """SIGSTOP the robot for longer than it catches up on (0.25 s): it skips the lost time and steps on
    (its speed against the wall clock is `handmap bench`'s real-time factor)."""
    port = free_port()
    lim = robot.limits
    with (
        session(SessionConfig(listen=(endpoint(port),))) as hub,
        recording(hub, KEYS.robot_state) as rec,
        processes(tmp_path) as start,
    ):
        proc = start("robot", "robot", "--connect", endpoint(port))
        sender = JointSender(hub, KEYS.robot_command)
        assert wait_until(lambda: rec.count(KEYS.robot_state) > 10, timeout=60), proc.log()
        command_until_settled(sender, rec, lim[:, 0] + 0.3 * (lim[:, 1] - lim[:, 0]), seq=1)
        n_before = rec.count(KEYS.robot_state) - 1  # from the last state before the first stop
        for _ in range(2):
            proc.popen.send_signal(signal.SIGSTOP)
            time.sleep(0.6)
            proc.popen.send_signal(signal.SIGCONT)
            time.sleep(0.2)
        n0 = rec.count(KEYS.robot_state)
        assert wait_until(lambda: rec.count(KEYS.robot_state) > n0 + 100, timeout=20)
        around = states(rec, n_before)
        moved = command_until_settled(sender, rec, lim[:, 0] + 0.7 * (lim[:, 1] - lim[:, 0]), seq=2)
    # across every pause of the process (the two stops, and any the machine adds) the physics skipped
    # the lost time instead of replaying it; then it stepped on
    steps = [(b.stamp - a.stamp, b.extra["sim_time"] - a.extra["sim_time"]) for a, b in itertools.pairwise(around)]
    stalls = [(wall, sim) for wall, sim in steps if wall >= 0.5]  # (the two stops may show as one)
    assert sum(wall for wall, _ in stalls) >= 1.1 and max(sim for _, sim in stalls) <= MAX_CATCH_UP_S + 0.05, stalls
    assert all(sim > 0 for _, sim in steps[-100:])
    assert moved.extra["command_seq"] == 2


# ---------------------------------------------------------------------------------- robot/state on the dashboard


def _state(position: np.ndarray, seq: int, **extra: object) -> bytes:
    fields: dict[str, object] = {"target": position.tolist(), "tracking_error": [0.0] * 20, "command_seq": seq}
    fields.update(extra)
    return encode_joints(position, stamp=time.time(), seq=seq, extra=fields)


def state_garbage(rng: np.random.Generator) -> dict[bytes, str]:
    """Generic garbage plus robot/state messages whose per-joint extras are broken."""
    ok = np.zeros(20)
    kinds = garbage_kinds(rng)
    zeros = b"[" + b", ".join([b"0"] * 20) + b"]"
    kinds |= {
        _state(ok, 7, tracking_error=[0.0] * 3): str(Reject.WRONG_LENGTH),
        _state(ok, 7, target=[0.0] * 21): str(Reject.WRONG_LENGTH),
        _state(ok, 7, target="home"): str(Reject.BAD_TYPE),
        _state(ok, 7, tracking_error=[]): str(Reject.WRONG_LENGTH),
        b'{"stamp": 1, "seq": 7, "position": ' + zeros + b', "tracking_error": [NaN]}': str(Reject.MALFORMED_JSON),
        b'{"stamp": 1, "seq": 7, "position": ' + zeros + b', "target": [1e999]}': str(Reject.NOT_FINITE),
    }
    return kinds


@pytest.mark.process
def test_garbage_on_robot_state_is_counted_and_the_dashboard_keeps_the_last_good_state(
    human: HandModel, robot: HandModel
) -> None:
    """The dashboard's robot/state subscriber (app/dashboard/feed.py): what the ghost and the tracking plot read."""
    rng = np.random.default_rng(11)
    kinds = state_garbage(rng)
    burst = flood(rng, 2000)
    good = robot.limits[:, 0] + 0.3 * (robot.limits[:, 1] - robot.limits[:, 0])
    with session_pair() as (hub, dashboard_session, _):
        feed = Feed(RemoteMapper(dashboard_session, KEYS, human, robot, MapperConfig()), dashboard_session, KEYS)
        feed.start()
        try:
            sender = JointSender(hub, KEYS.robot_state)
            assert wait_until(lambda: (sender.put_raw(_state(good, 0)), feed.latest_state() is not None)[1])
            last = _state(good, 0)  # sent after every priming state: once it is the latest, they are all in
            sender.put_raw(last)
            assert wait_until(lambda: feed.latest_state().value.stamp == json.loads(last)["stamp"])  # type: ignore[union-attr]
            received = feed.robot_state.stats().received
            for payload in kinds:
                sender.put_raw(payload)
            assert wait_until(lambda: feed.robot_state.stats().rejected == len(kinds), timeout=30)
            by_reason = feed.robot_state.stats().rejected_by_reason
            for payload in burst:
                sender.put_raw(payload)
            total = len(kinds) + len(burst)
            assert wait_until(lambda: feed.robot_state.stats().rejected == total, timeout=30), feed.robot_state.stats()
            stats = feed.robot_state.stats()
            latest = feed.latest_state()
            sender.put_raw(_state(good * 0.5, 1))  # and the stream carries on
            assert wait_until(lambda: feed.latest_state().value.seq == 1)  # type: ignore[union-attr]
        finally:
            feed.stop()
    expected: dict[str, int] = {}
    for reason in kinds.values():
        expected[reason] = expected.get(reason, 0) + 1
    assert by_reason == expected
    assert stats.received == received  # no garbage counted as a state (nor in the state rate)
    assert latest is not None and latest.value.seq == 0 and np.array_equal(latest.value.position, good)
    assert latest.value.extra["tracking_error"] == [0.0] * 20


def test_robot_states_with_broken_joint_vectors_are_refused_by_the_mapper_too() -> None:
    """The mapper's robot/state mailbox (where an engaged mapper starts its ramp from) checks target,
    setpoint and tracking_error as the dashboard does (before: it took them as good states)."""
    ok = np.zeros(20)
    broken = {
        _state(ok, 7, target=[0.0] * 21): str(Reject.WRONG_LENGTH),
        _state(ok, 7, setpoint=[0.0] * 3): str(Reject.WRONG_LENGTH),
        _state(ok, 7, target="home"): str(Reject.BAD_TYPE),
        _state(ok, 7, tracking_error=[]): str(Reject.WRONG_LENGTH),
    }
    with mapper_setup(engaged=False) as (node, hub, _, _):
        sender = JointSender(hub, KEYS.robot_state)
        assert wait_until(lambda: (sender.put_raw(_state(ok, 0)), node.robot_state.latest is not None)[1])
        for payload in broken:
            sender.put_raw(payload)
        sender.put_raw(_state(ok + 0.1, 8))  # after them, in order (one publisher)

        def the_last_taken() -> bool:
            latest = node.robot_state.latest
            return latest is not None and latest.value.seq == 8

        assert wait_until(the_last_taken), node.robot_state.stats()
        stats, latest = node.robot_state.stats(), node.robot_state.latest
    assert stats.rejected_by_reason == {str(Reject.WRONG_LENGTH): 3, str(Reject.BAD_TYPE): 1}
    assert latest is not None and latest.value.seq == 8


# ---------------------------------------------------------------------------------- NaN never goes on the wire


def test_a_nan_command_is_counted_and_not_sent_and_the_mapper_carries_on(
    human: HandModel, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A solver fault (NaN set-points, or a NaN D in the metrics) is not published; the loop keeps mapping."""
    postures = random_postures(human, 4, seed=5)
    with mapper_setup() as (node, _, glove, rec):
        prime(node, glove, rec, postures[0])
        real_step = node._mapper.step
        fault: dict[str, str] = {}

        def step(theta: np.ndarray) -> MapResult:  # stands in for a solver bug: not-finite results
            result = real_step(theta)
            if fault.get("what") == "command":
                return dataclasses.replace(result, theta_r=np.full(20, np.nan))
            if fault.get("what") == "metrics":
                return dataclasses.replace(result, D=math.nan)
            return result

        monkeypatch.setattr(node._mapper, "step", step)
        n_commands, n_metrics = rec.count(KEYS.robot_command), rec.count(KEYS.mapper_metrics)
        fault["what"] = "command"
        glove.send(postures[1], seq=1)
        assert wait_until(lambda: node.counters()["map_failures"] == 1, timeout=10), node.counters()
        fault["what"] = "metrics"
        glove.send(postures[2], seq=2)
        assert wait_until(lambda: node.counters()["map_failures"] == 2, timeout=10), node.counters()
        fault.clear()
        glove.send(postures[3], seq=3)
        assert wait_until(lambda: rec.joints(KEYS.robot_command)[-1].seq == 3, timeout=10), "the loop died"
        assert wait_until(lambda: any(m.get("seq") == 3 for m in rec.objects(KEYS.mapper_metrics, n_metrics)))
        commands = [c.seq for c in rec.joints(KEYS.robot_command, n_commands)]
        metrics = rec.objects(KEYS.mapper_metrics, n_metrics)
        assert node.running
    assert commands == [2, 3]  # no command for the NaN set-points; the robot held the last one
    assert not any(m.get("seq") in (1, 2) for m in metrics)  # no metrics with NaN (or null) in them
    assert all(np.isfinite(c.position).all() for c in rec.joints(KEYS.robot_command))


class GlitchingHand(SimulatedHand):
    """The real MuJoCo hand whose measurement reads NaN while `glitch` is set (a faulty sensor)."""

    glitch = threading.Event()

    def state(self) -> HandState:
        state = super().state()
        if not self.glitch.is_set():
            return state
        return dataclasses.replace(state, position=np.full(20, np.nan), tracking_error=np.full(20, np.nan))


def test_a_nan_robot_state_is_counted_and_not_sent_and_the_robot_carries_on() -> None:
    port = free_port()
    with session(SessionConfig(listen=(endpoint(port),))) as hub, recording(hub, KEYS.robot_state) as rec:
        node = RobotNode(RobotNodeConfig(), session=SessionConfig(connect=(endpoint(port),)))
        node.hand = GlitchingHand()
        with node:
            assert wait_until(lambda: rec.count(KEYS.robot_state) > 5, timeout=20)
            GlitchingHand.glitch.set()
            try:
                assert wait_until(lambda: node.counters()["states_not_finite"] >= 20, timeout=10), node.counters()
            finally:
                GlitchingHand.glitch.clear()
            n0 = rec.count(KEYS.robot_state)
            assert wait_until(lambda: rec.count(KEYS.robot_state) > n0 + 20, timeout=10), "the robot loop died"
            assert node.running
    assert all(np.isfinite(s.position).all() for s in states(rec))  # every state on the wire decodes, finite


class NaNSource:
    """A glove source whose angles are NaN (a tracker that lost the hand)."""

    name, duration = "nan", None

    def at(self, t: float) -> np.ndarray:
        return np.full(20, np.nan)


def test_nan_glove_angles_are_counted_not_sent_and_logged_at_a_limited_rate(caplog: pytest.LogCaptureFixture) -> None:
    caplog.set_level(logging.WARNING, logger="app.glove.node")
    port = free_port()
    with session(SessionConfig(listen=(endpoint(port),))) as hub, recording(hub, KEYS.glove_joints) as rec:
        node = GloveNode(GloveConfig(rate_hz=200.0), SessionConfig(connect=(endpoint(port),)))
        with node:
            assert wait_until(lambda: rec.count(KEYS.glove_joints) > 5, timeout=20)
            node.set_source(NaNSource())
            assert wait_until(lambda: node.status().errors >= 50, timeout=20), node.status()
            n0 = rec.count(KEYS.glove_joints)
            node.set_motion("wave")
            assert wait_until(lambda: rec.count(KEYS.glove_joints) > n0 + 5, timeout=10), "the glove loop died"
            assert node.running
    assert all(np.isfinite(m.position).all() for m in rec.joints(KEYS.glove_joints))
    lines = [r for r in caplog.records if r.name == "app.glove.node"]
    assert 1 <= len(lines) <= 3, [r.getMessage() for r in lines]  # not one line per tick
