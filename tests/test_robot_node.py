"""The robot node over real Zenoh sessions on loopback, with the real MuJoCo hand.

It publishes robot/state with its extras; the state follows a command and settles on it; it holds
position when commands stop; commands outside the limits are clipped and counted.
"""

from __future__ import annotations

import numpy as np
from conftest import random_postures
from deadlines import wait_until
from node_util import KEYS, SETTLED, command_until_settled, robot_setup, states

from app.hands.model import HandModel


def test_state_carries_joints_target_error_and_command_seq(robot: HandModel) -> None:
    with robot_setup() as (node, _, rec):
        n0 = rec.count(KEYS.robot_state)
        assert wait_until(lambda: rec.count(KEYS.robot_state) >= n0 + 100, timeout=20)
        got = states(rec, n0)
        counters = node.counters()
    seqs = [s.seq for s in got]
    assert seqs == sorted(set(seqs))  # increasing, none twice
    sim_time = np.array([s.extra["sim_time"] for s in got])
    assert np.all(np.diff(sim_time) > 0)
    for s in got:
        assert s.velocity is not None and s.extra["command_seq"] == -1  # no command yet
        target, error = np.array(s.extra["target"]), np.array(s.extra["tracking_error"])
        assert target.shape == error.shape == (20,)
        assert np.allclose(error, target - s.position)
        assert np.all(target >= robot.limits[:, 0]) and np.all(target <= robot.limits[:, 1])
    assert counters["states_published"] >= len(got) and counters["commands"]["received"] == 0


def test_state_follows_commands_and_holds_when_they_stop(robot: HandModel) -> None:
    lim = robot.limits
    postures = lim[:, 0] + (lim[:, 1] - lim[:, 0]) * np.random.default_rng(7).uniform(0.2, 0.8, size=(3, 20))
    with robot_setup() as (node, sender, rec):
        for seq, target in enumerate(postures, start=10):
            state = command_until_settled(sender, rec, target, seq)
            assert np.array_equal(state.extra["target"], target)  # inside the limits: taken as sent
            assert np.abs(state.position - target).max() < SETTLED
        # no commands from now on: once the hand has come to rest it must stay where it was sent
        assert wait_until(lambda: np.abs(states(rec, rec.count(KEYS.robot_state) - 1)[0].velocity).max() < 0.05, 20)
        n0 = rec.count(KEYS.robot_state)
        assert wait_until(lambda: rec.count(KEYS.robot_state) >= n0 + 100, timeout=20)
        held = states(rec, n0)
        counters = node.counters()
    final = postures[-1]
    assert all(s.extra["command_seq"] == 12 and np.array_equal(s.extra["target"], final) for s in held)
    positions = np.stack([s.position for s in held])
    assert np.abs(positions - final).max() < SETTLED
    error = np.abs(positions - final).max(axis=1)
    assert error[-1] <= error[0] + 1e-4  # converging on the target, not drifting away
    assert np.abs(np.stack([s.velocity for s in held if s.velocity is not None])).max() < 0.05  # rad/s
    assert counters["commands"]["rejected"] == 0 and counters["clipped_targets"] == 0


def test_commands_outside_the_limits_are_clipped_and_counted(human: HandModel, robot: HandModel) -> None:
    beyond = random_postures(robot, 1, seed=8, margin=1.0)[0]
    beyond[[1, 2]] = robot.limits[[1, 2], 1] + 0.5  # surely outside for two joints
    clipped = np.clip(beyond, robot.limits[:, 0], robot.limits[:, 1])
    with robot_setup() as (node, sender, rec):
        state = command_until_settled(sender, rec, beyond, seq=1)
        counters = node.counters()
    assert np.array_equal(state.extra["target"], clipped)
    lo, hi = robot.limits[:, 0] - SETTLED, robot.limits[:, 1] + SETTLED
    assert np.all(state.position >= lo) and np.all(state.position <= hi)
    assert counters["clipped_targets"] >= 1
