"""The dead-man switch and the ramp, over real Zenoh: a disengaged mapper maps but commands nothing,
engaging starts from where the robot is, stale input disengages and says why, replayed or late glove
samples are not mapped twice, garbage on robot/state leaves the last good state in force; and through
the real CLI processes with the MuJoCo robot: the robot holds while disengaged, and no command steps
more than one glove period's worth of the velocity limit, neither after a pause, nor as the first
command, nor after a mapper restart.
"""

from __future__ import annotations

import itertools
import json
import signal
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from deadlines import deadline_s, wait_until
from node_util import KEYS, JointSender, Recorder, mapper_setup, prime, processes, quiet, recording, states
from test_safety import flood
from zenoh_util import endpoint, free_port, session

from app.commands.mapper import status as mapper_status
from app.hands.model import HandModel
from app.mapping.limits import MotionLimits
from app.transport.codec import encode_joints
from app.transport.query import ask
from app.transport.session import COMMAND, SessionConfig, put

LIMITS = MotionLimits(max_velocity=2.0, max_step_s=0.01)
BOUND = 2.0 * 0.01  # rad: one glove period's worth of the velocity limit


def engage(hub, engaged: bool) -> dict:
    ok, body = ask(hub, KEYS.mapper_engage, json.dumps({"engaged": engaged}).encode(), timeout=deadline_s(10))
    assert ok, body
    return json.loads(body)


def stream(glove: JointSender, posture: np.ndarray, seq: int, n: int) -> int:
    """Send posture n times at ~100 Hz from seq on; returns the next seq."""
    for _ in range(n):
        glove.send(posture, seq)
        seq += 1
        time.sleep(0.01)
    return seq


def fist(human: HandModel) -> np.ndarray:
    theta = 0.8 * human.limits[:, 0]  # flexion is negative: towards the lower limits
    theta[0::4] = 0.0
    return theta


def test_disengaged_maps_without_commanding_and_engaging_ramps_from_the_robot(human: HandModel) -> None:
    robot_at = np.full(20, -0.3)  # where the (pretend) robot reports it is
    robot_at[0::4] = 0.0
    with mapper_setup(engaged=False, limits=LIMITS) as (node, hub, glove, rec):
        state = JointSender(hub, KEYS.robot_state)
        seq, deadline = 1, time.monotonic() + deadline_s(60)
        while not any(m.get("seq", 0) >= 1 for m in rec.objects(KEYS.mapper_metrics)):  # mapped, not commanded
            state.send(robot_at, seq)
            seq = stream(glove, fist(human), seq, 5)
            assert time.monotonic() < deadline, "no metrics"
        assert rec.count(KEYS.robot_command) == 0
        assert engage(hub, False)["engaged"] is False  # asking for the current state changes nothing
        metrics = [m for m in rec.objects(KEYS.mapper_metrics) if "seq" in m]
        assert all(m["engaged"] is False and m["commanded"] is False for m in metrics)
        assert all(m["theta_r"] is None for m in metrics)  # nothing published: no command to show, not the robot's
        assert "disengaged" in metrics[-1]["engage_reason"]

        answer = engage(hub, True)
        assert answer["engaged"] is True and answer["reason"] == "engaged by request" and answer["since"] > 0
        for _ in range(40):
            state.send(robot_at, seq)
            seq = stream(glove, fist(human), seq, 1)
        assert wait_until(lambda: rec.count(KEYS.robot_command) >= 20)
        commands = rec.joints(KEYS.robot_command)
        first = commands[0].position
        assert np.abs(first - robot_at).max() <= BOUND * (1 + 1e-9)  # from where the robot is ...
        assert np.abs(first - node.last_cycle().result.theta_r).max() > 10 * BOUND  # type: ignore[union-attr]
        steps = np.abs(np.diff(np.stack([c.position for c in commands]), axis=0)).max(axis=1)
        assert steps.max() <= BOUND * (1 + 1e-9)  # ... at the limit

        put(hub, KEYS.mapper_engage, b'{"engaged": false}', COMMAND)  # a plain put works too
        assert wait_until(lambda: not node.engagement.engaged)
        seq = stream(glove, np.zeros(20), seq, 3)
        assert wait_until(lambda: quiet(node))
        n = rec.count(KEYS.robot_command)
        stream(glove, np.zeros(20), seq, 20)
        assert wait_until(lambda: quiet(node))
        cycle = node.last_cycle()
        assert rec.count(KEYS.robot_command) == n and cycle is not None and cycle.commanded is False
        last_sent = rec.joints(KEYS.robot_command)[-1].position
        np.testing.assert_array_equal(cycle.command, last_sent)  # disengaged: the last command published
        assert np.array_equal([m for m in rec.objects(KEYS.mapper_metrics) if "seq" in m][-1]["theta_r"], last_sent)


def test_the_console_line_starts_with_the_engagement_and_says_how_to_engage() -> None:
    """`handmap mapper`'s status line (app/commands/mapper.py): disengaged it says so first, with how to
    engage (before: "seq 359, 95 Hz, D 0.0382" while the robot got nothing); engaged, ENGAGED."""
    with mapper_setup(engaged=False) as (node, hub, glove, _):
        waiting = mapper_status(node)
        stream(glove, np.zeros(20), 1, 5)
        assert wait_until(lambda: node.last_cycle() is not None)
        disengaged = mapper_status(node, "right")
        engage(hub, True)
        engaged = mapper_status(node, "right")
    assert waiting.startswith("mapper: DISENGAGED (started disengaged") and "waiting for glove samples" in waiting
    assert disengaged.startswith("mapper right: DISENGAGED") and "; seq " in disengaged
    assert f'a get on {KEYS.mapper_engage} with {{"engaged": true}}' in disengaged
    assert engaged.startswith("mapper right: ENGAGED; seq ")


@pytest.mark.parametrize(
    "payload",
    [b"yes", b"[true]", b'{"engaged": "yes"}', b'{"engaged": 1}', b'{"engaged": true, "hand": "left"}', b"{}",
     b'{"engaged": NaN}', b"\xff\xfe"],
)  # fmt: skip
def test_bad_engage_requests_are_refused_with_the_expected_form(payload: bytes) -> None:
    with mapper_setup(engaged=False) as (node, hub, glove, _):
        ok, body = ask(hub, KEYS.mapper_engage, payload, timeout=deadline_s(10))
        received = node.glove.stats().received
        put(hub, KEYS.mapper_engage, payload, COMMAND)
        glove.send(np.zeros(20), seq=1)  # after the put, on the same link with the same QoS: it arrives after it
        assert wait_until(lambda: node.glove.stats().received > received)
        state_ok, state = ask(hub, KEYS.mapper_engage, timeout=deadline_s(10))
    assert not ok and '{"engaged": true}' in json.loads(body)["error"]
    assert state_ok and json.loads(state)["engaged"] is False and not node.engagement.engaged


@pytest.mark.parametrize("ahead_s", [1e6, 2.0])
def test_a_stamp_from_the_future_is_refused_and_holds_nothing_back(ahead_s: float) -> None:
    """One well-formed sample stamped ahead of the mapper's clock (a spoof, a glove clock running ahead):
    refused and counted as future_stamp; the samples after it are mapped and commanded (before: none was,
    for good at +1e6 s, while the status said engaged and not stale)."""
    with mapper_setup() as (node, _, glove, rec):
        prime(node, glove, rec, np.zeros(20))
        glove.send(np.zeros(20), 1, time.time() + ahead_s)
        assert wait_until(lambda: node.counters()["glove"]["rejected_by_reason"].get("future_stamp") == 1)
        n = rec.count(KEYS.robot_command)
        stream(glove, np.zeros(20), 2, 20)
        assert wait_until(lambda: rec.count(KEYS.robot_command) >= n + 15), "the mapper was held back"
        assert not node.stale
    assert {c.seq for c in rec.joints(KEYS.robot_command, n)} <= set(range(2, 22))


@pytest.mark.process
def test_a_flood_of_old_samples_from_another_peer_displaces_no_glove_sample(tmp_path: Path) -> None:
    """A `handmap mapper` process; the glove streams 200 samples at 100 Hz while a second publisher floods
    valid samples with old stamps as fast as it can: they are refused on arrival (not_newer), so the glove's
    samples keep their commands (before: the flood took their place in the newest-wins mailbox, 15 of 97
    commands a second were left)."""
    port = free_port()
    with (
        session(SessionConfig(listen=(endpoint(port),))) as hub,
        recording(hub, KEYS.robot_command, KEYS.mapper_metrics) as rec,
        processes(tmp_path) as start,
    ):
        mapper = start("mapper", "mapper", "--engaged", "--max-velocity", "0", "--connect", endpoint(port))
        glove, flooder = JointSender(hub, KEYS.glove_joints), JointSender(hub, KEYS.glove_joints)
        deadline = time.monotonic() + deadline_s(120)
        while rec.count(KEYS.robot_command) == 0:  # until the mapper is up
            assert time.monotonic() < deadline, mapper.log()
            glove.send(np.zeros(20), seq=0)
            time.sleep(0.1)
        old = encode_joints(np.zeros(20), stamp=time.time() - 60.0, seq=10**6)
        done, flooded = threading.Event(), [0]

        def flood_old() -> None:
            while not done.is_set():
                flooder.put_raw(old)
                flooded[0] += 1

        thread = threading.Thread(target=flood_old, daemon=True)
        n = rec.count(KEYS.robot_command)
        thread.start()
        try:
            stream(glove, np.zeros(20), 1, 200)
        finally:
            done.set()
            thread.join(10)
        assert wait_until(lambda: rec.objects(KEYS.mapper_metrics)[-1]["out_of_order"] >= flooded[0], timeout=60)
        commanded = {c.seq for c in rec.joints(KEYS.robot_command, n)}
        final = rec.objects(KEYS.mapper_metrics)[-1]
    assert flooded[0] > 2000, flooded
    assert len(commanded & set(range(1, 201))) >= 180, (len(commanded), final["glove"])


@pytest.mark.process
def test_a_stopped_mapper_process_does_not_blame_the_glove(tmp_path: Path) -> None:
    """SIGSTOP the mapper for longer than its disengage_after (1 s) while the glove streams: on SIGCONT it
    maps on, engaged (before: it disengaged with "glove stale for 1 s", though the glove never stopped)."""
    port = free_port()
    with (
        session(SessionConfig(listen=(endpoint(port),))) as hub,
        recording(hub, KEYS.robot_command, KEYS.mapper_metrics) as rec,
        processes(tmp_path) as start,
    ):
        mapper = start("mapper", "mapper", "--engaged", "--max-velocity", "0", "--disengage-after", "1",
                       "--connect", endpoint(port))  # fmt: skip
        glove = JointSender(hub, KEYS.glove_joints)
        seq, deadline = 1, time.monotonic() + deadline_s(120)
        while rec.count(KEYS.robot_command) < 20:  # up and commanding
            assert time.monotonic() < deadline, mapper.log()
            seq = stream(glove, np.zeros(20), seq, 5)
        mapper.popen.send_signal(signal.SIGSTOP)
        try:
            seq = stream(glove, np.zeros(20), seq, 150)  # 1.5 s
        finally:
            mapper.popen.send_signal(signal.SIGCONT)
        n = rec.count(KEYS.robot_command)
        deadline = time.monotonic() + deadline_s(30)
        while rec.count(KEYS.robot_command) < n + 20:
            assert time.monotonic() < deadline, "no commands after SIGCONT: " + mapper.log()[-2000:]
            seq = stream(glove, np.zeros(20), seq, 5)
        metrics = rec.objects(KEYS.mapper_metrics)
    assert all(m["engaged"] for m in metrics), next(m["engage_reason"] for m in metrics if not m["engaged"])
    assert "the loop did not run for" in mapper.log()


def test_stale_input_disengages_and_says_why(human: HandModel) -> None:
    with mapper_setup(engaged=True, stale_after_s=0.1, disengage_after_s=0.5) as (node, _, glove, rec):
        seq = stream(glove, np.zeros(20), 1, 20)
        assert wait_until(lambda: rec.count(KEYS.robot_command) > 0, timeout=30)
        assert wait_until(lambda: not node.engagement.engaged, timeout=30)  # the glove went silent
        assert node.engagement.reason == "glove stale for 0.5 s"
        assert wait_until(
            lambda: any(m["engage_reason"] == "glove stale for 0.5 s" for m in rec.objects(KEYS.mapper_metrics))
        )
        n = rec.count(KEYS.robot_command)
        stream(glove, fist(human), seq, 30)  # the glove is back: the robot stays put until engaged again
        assert wait_until(lambda: quiet(node))
        assert rec.count(KEYS.robot_command) == n and not node.engagement.engaged


def test_replayed_and_late_glove_samples_are_counted_and_not_mapped(human: HandModel) -> None:
    with mapper_setup() as (node, _, glove, rec):
        stamp = time.time()
        while rec.count(KEYS.robot_command) == 0:  # until the route is up
            glove.send(np.zeros(20), seq=1, stamp=stamp)
            time.sleep(0.1)
        time.sleep(0.3)
        assert wait_until(lambda: quiet(node))
        before = node.counters()
        n = rec.count(KEYS.robot_command)
        for i, (seq, dt) in enumerate([(1, 0.0), (0, -1.0), (1, 0.0)]):  # the same sample again, an older one, again
            glove.send(np.zeros(20), seq, stamp + dt)
            assert wait_until(lambda i=i: node.counters()["out_of_order"] == before["out_of_order"] + i + 1)
        glove.send(fist(human), 0)  # a newer stamp with a lower seq: a restarted glove
        assert wait_until(lambda: rec.count(KEYS.robot_command) == n + 1)
        after = node.counters()
    assert after["out_of_order"] == before["out_of_order"] + 3  # (before: the route-finding repeats)
    assert after["glove"]["rejected_by_reason"]["not_newer"] == after["out_of_order"]
    assert after["glove"]["taken"] == before["glove"]["taken"] + 1  # none of the three reached the loop
    assert after["glove_restarts"] == 1 and rec.joints(KEYS.robot_command)[-1].seq == 0


def test_garbage_on_robot_state_is_counted_and_the_last_good_state_stays(human: HandModel) -> None:
    rng = np.random.default_rng(4)
    robot_at = np.full(20, -0.4)
    robot_at[0::4] = 0.0
    with mapper_setup(engaged=False, limits=LIMITS) as (node, hub, glove, rec):
        state = JointSender(hub, KEYS.robot_state)
        deadline = time.monotonic() + deadline_s(30)
        while node.robot_state.latest is None:  # until the route is up
            state.send(robot_at, 1)
            time.sleep(0.05)
            assert time.monotonic() < deadline, "the mapper never got robot/state"
        bad = [*flood(rng, 500), b'{"stamp": 1.0, "seq": 1, "position": [1e999' + b", 0" * 19 + b"]}",
               json.dumps({"stamp": 1.0, "seq": 1, "position": [0.0] * 19}).encode()]  # fmt: skip
        for payload in bad:
            state.put_raw(payload)
        assert wait_until(lambda: node.robot_state.stats().rejected >= len(bad) - 10, timeout=120)
        engage(hub, True)
        seqs = itertools.count(int(1e6))

        def commanded() -> bool:
            """The robot's state, fresh (ROBOT_STATE_FRESH_S however slow the machine), then garbage
            after it, which must not displace it: the ramp starts from the good one."""
            state.send(robot_at, 2)
            state.put_raw(bad[-2])
            state.put_raw(bad[-1])
            glove.send(np.zeros(20), next(seqs))
            return rec.count(KEYS.robot_command) > 0

        assert wait_until(commanded, timeout=30, step=0.01)
        first = rec.joints(KEYS.robot_command)[0].position
        counters = node.counters()["robot_state"]
    assert np.abs(first - robot_at).max() <= BOUND * (1 + 1e-9)
    assert counters["rejected"] >= len(bad) + 2 and counters["rejected_by_reason"]["wrong_length"] >= 2


def command_range(rec: Recorder) -> float:
    """The largest range [rad] any joint's commands have covered so far (0 without commands)."""
    commands = rec.joints(KEYS.robot_command)
    return float(np.ptp(np.stack([c.position for c in commands]), axis=0).max()) if commands else 0.0


@pytest.mark.process
def test_robot_holds_while_disengaged_and_no_command_jumps(tmp_path: Path, human: HandModel) -> None:
    """Real `handmap robot` and `handmap mapper --max-velocity 2` processes, an independent glove (this
    test): disengaged the robot holds; the first command after engaging, the command after a 1.5 s pause
    that resumes far away, and the first command of a restarted mapper each step at most one glove
    period's worth of the limit (20 % margin) from the command (or robot position) before."""
    port = free_port()
    mapper_args = ["mapper", "--listen", endpoint(port), "--max-velocity", "2", "--max-step-time", "0.01",
                   "--disengage-after", "0"]  # fmt: skip  # a starved test (the glove) must not disengage it
    with (
        session(SessionConfig(connect=(endpoint(port),))) as hub,
        recording(hub, KEYS.robot_command, KEYS.robot_state, KEYS.mapper_metrics) as rec,
        processes(tmp_path) as start,
    ):
        glove = JointSender(hub, KEYS.glove_joints)
        mapper = start("mapper", *mapper_args)
        robot = start("robot", "robot", "--connect", endpoint(port))
        seq, deadline = 1, time.monotonic() + deadline_s(120)  # a cold start compiles the kernels
        while not any(m.get("seq", 0) > 0 for m in rec.objects(KEYS.mapper_metrics)):  # up, mapping, disengaged
            seq = stream(glove, fist(human), seq, 10)
            assert time.monotonic() < deadline, mapper.log() + robot.log()
        assert wait_until(lambda: rec.count(KEYS.robot_state) > 50, timeout=60), robot.log()
        seq = stream(glove, fist(human), seq, 50)
        held = states(rec, rec.count(KEYS.robot_state) - 40)
        assert rec.count(KEYS.robot_command) == 0 and all(s.extra["command_seq"] == -1 for s in held)
        assert np.ptp(np.stack([s.position for s in held]), axis=0).max() < 1e-3  # the robot holds still

        engage(hub, True)
        deadline = time.monotonic() + deadline_s(60)
        while command_range(rec) <= 1.0:  # toward the fist, at the limit: a starved mapper takes fewer samples
            seq = stream(glove, fist(human), seq, 10)
            assert time.monotonic() < deadline, mapper.log()
        seq = stream(glove, np.zeros(20), seq, 20)
        time.sleep(1.5)  # the pause (> stale_after_s 0.25 s, < disengage_after_s 3 s)
        seq = stream(glove, fist(human), seq, 60)  # resume far away
        last_before_kill = rec.joints(KEYS.robot_command)[-1]
        mapper.kill()
        time.sleep(0.5)
        mapper = start("mapper", *mapper_args, "--engaged")
        n_before = rec.count(KEYS.robot_command)
        deadline = time.monotonic() + deadline_s(60)
        while rec.count(KEYS.robot_command) < n_before + 30:  # the restarted mapper commands the open hand
            seq = stream(glove, np.zeros(20), seq, 5)
            assert time.monotonic() < deadline, mapper.log()
        commands = rec.joints(KEYS.robot_command)
        robot_states = states(rec)
        assert "Traceback" not in mapper.log() + robot.log()
    theta = np.stack([c.position for c in commands])
    steps = np.abs(np.diff(theta, axis=0)).max(axis=1)
    restart = n_before  # index of the restarted mapper's first command
    first_state = next(s for s in robot_states if s.extra["command_seq"] == -1)
    assert np.abs(theta[0] - first_state.position).max() <= 1.2 * BOUND  # the first command ever
    assert np.delete(steps, restart - 1).max() <= 1.2 * BOUND  # every step but the one across the restart ...
    across = np.abs(theta[restart] - last_before_kill.position).max()
    assert across <= 1.2 * BOUND + 0.02  # ... which starts from the robot, settled on the last command
    assert np.ptp(theta[:restart], axis=0).max() > 1.0 and steps.max() > 0.9 * BOUND  # it did move, at the limit
