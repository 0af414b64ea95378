"""The robot's own velocity limit, in real MuJoCo and over real Zenoh: whoever publishes on
robot/command, the actuators' setpoint moves towards the target at most at the limit (in simulated
time), a pause adds nothing to the budget, and the setpoint never leaves the joint limits.

The setpoint of a jump is checked step by step against its closed form (each joint moves v * dt
per physics step until it reaches its target); the node is checked against the same bound between
any two published states, using their simulated time, so a slow machine cannot make it fail.
"""

from __future__ import annotations

import numpy as np
import pytest
from deadlines import wait_until
from node_util import KEYS, command_until_settled, robot_setup, states

from app.cli import build_parser
from app.commands.robot import robot_velocity
from app.errors import ConfigError
from app.hands.model import MODELS_DIR
from app.robot import SimulatedHand
from app.robot.node import MAX_CATCH_UP_S, ROBOT_MAX_VELOCITY, RobotNodeConfig

V = 2.0  # [rad/s]
EPS = 1e-12  # [rad]: rounding of the setpoint's steps


def _hand(max_velocity: float | None) -> SimulatedHand:
    """The paper's robot hand (fps_hand) without scene objects (nothing to bump into)."""
    return SimulatedHand(MODELS_DIR / "fps_hand" / "fps_hand.xml", max_velocity)


def _setpoints(hand: SimulatedHand, steps: int) -> np.ndarray:
    """(steps, n) the setpoint after each physics step."""
    out = []
    for _ in range(steps):
        hand.step()
        out.append(hand.state().setpoint)
    return np.array(out)


def test_a_jump_ramps_at_the_velocity_limit_exactly() -> None:
    hand = _hand(V)
    start = hand.state().setpoint
    lo, hi = hand.limits[:, 0], hand.limits[:, 1]
    target = lo + 0.83 * (hi - lo)
    hand.set_target(target)
    assert np.array_equal(hand.state().target, target) and np.array_equal(hand.state().setpoint, start)
    budget = V * hand.timestep
    steps_needed = int(np.ceil(np.abs(target - start).max() / budget))
    got = _setpoints(hand, steps_needed + 50)
    k = np.arange(1, len(got) + 1)[:, None]
    expected = start + np.sign(target - start) * np.minimum(k * budget, np.abs(target - start))
    np.testing.assert_allclose(got, expected, rtol=0, atol=1e-9)
    assert np.array_equal(got[-1], target)  # it lands on the target exactly
    assert hand.limited_steps == steps_needed - 1  # every step but the one that arrives
    speeds = np.abs(np.array(_measured_speeds(hand, target)))
    assert speeds.max() <= 1.05 * V  # the joints themselves follow at the limit, not faster


def _measured_speeds(hand: SimulatedHand, back: np.ndarray) -> list[float]:
    """The largest measured joint speed [rad/s] of each physics step of a jump from back's mirror to back."""
    lo, hi = hand.limits[:, 0], hand.limits[:, 1]
    hand.set_target(lo + hi - back)
    speeds = []
    for _ in range(round(2.0 / hand.timestep)):
        hand.step()
        speeds.append(float(np.abs(hand.state().velocity).max()))
    return speeds


def test_without_limits_the_setpoint_jumps_and_the_joints_are_much_faster() -> None:
    hand = _hand(None)
    target = hand.limits[:, 0] + 0.83 * (hand.limits[:, 1] - hand.limits[:, 0])
    hand.set_target(target)
    assert np.array_equal(hand.state().setpoint, target)  # at once, before any step
    assert max(_measured_speeds(hand, target)) > 5 * V
    assert hand.limited_steps == 0


def test_a_pause_adds_nothing_to_the_budget_and_a_new_target_turns_the_ramp() -> None:
    hand = _hand(V)
    lo, hi = hand.limits[:, 0], hand.limits[:, 1]
    hand.set_target(lo + 0.2 * (hi - lo))
    _setpoints(hand, 2000)  # arrived, then held for a long time
    before = hand.state().setpoint
    far = lo + 0.9 * (hi - lo)
    hand.set_target(far)
    got = _setpoints(hand, 100)
    moves = np.abs(np.diff(np.vstack([before, got]), axis=0))
    assert moves.max() <= V * hand.timestep + EPS
    assert np.isclose(moves[0].max(), V * hand.timestep)  # the first step after the pause: one step's budget
    hand.set_target(lo + 0.1 * (hi - lo))  # back again, in mid-ramp
    back = _setpoints(hand, 100)
    assert np.abs(np.diff(np.vstack([got[-1], back]), axis=0)).max() <= V * hand.timestep + EPS


def test_the_setpoint_stays_inside_the_joint_limits() -> None:
    hand = _hand(V)
    lo, hi = hand.limits[:, 0], hand.limits[:, 1]
    hand.set_target(hi + 1.0)
    got = _setpoints(hand, 2000)
    assert np.all(got >= lo) and np.all(got <= hi) and np.array_equal(got[-1], hi)
    assert hand.clipped_targets == 1


def _between_states_within(got: list, v: float) -> None:
    setpoints = np.stack([np.array(s.extra["setpoint"]) for s in got])
    sim_time = np.array([s.extra["sim_time"] for s in got])
    moves = np.abs(np.diff(setpoints, axis=0)).max(axis=1)
    assert np.all(moves <= v * np.diff(sim_time) + 1e-9), (moves / np.diff(sim_time)).max()


def test_the_node_limits_a_jump_from_any_publisher() -> None:
    """A publisher that is not the mapper puts a jump over 90% of every joint's range straight on
    robot/command: a ramp longer than the longest burst of physics the node runs between two states
    (MAX_CATCH_UP_S), so the first state of the command shows it on its way."""
    v = ROBOT_MAX_VELOCITY
    with robot_setup() as (node, sender, rec):
        lo, hi = node.hand.limits[:, 0], node.hand.limits[:, 1]
        start, target = lo + 0.05 * (hi - lo), lo + 0.95 * (hi - lo)
        assert np.abs(target - start).max() / v > MAX_CATCH_UP_S
        command_until_settled(sender, rec, start, seq=1)
        n0 = rec.count(KEYS.robot_state)
        state = command_until_settled(sender, rec, target, seq=2)
        got = [s for s in states(rec, n0) if s.extra["sim_time"] <= state.extra["sim_time"]]
        counters = node.counters()
    commanded = [s for s in got if s.extra["command_seq"] == 2]
    assert np.array_equal(commanded[0].extra["target"], target)  # taken at once: the target is in force
    assert not np.array_equal(commanded[0].extra["setpoint"], target)  # the actuators are on their way
    _between_states_within(got, v)
    duration = commanded[-1].extra["sim_time"] - got[0].extra["sim_time"]
    assert duration >= np.abs(target - np.array(got[0].extra["setpoint"])).max() / v - 1e-9  # not sooner
    assert counters["limited_steps"] > 0


def test_a_node_without_limits_takes_the_jump_at_once() -> None:
    with robot_setup(max_velocity=None) as (node, sender, rec):
        target = node.hand.limits[:, 0] + 0.9 * (node.hand.limits[:, 1] - node.hand.limits[:, 0])
        n0 = rec.count(KEYS.robot_state)
        sender.send(target, 1)
        assert wait_until(lambda: any(s.extra["command_seq"] == 1 for s in states(rec, n0)), timeout=20)
        first = next(s for s in states(rec, n0) if s.extra["command_seq"] == 1)
        assert node.counters()["limited_steps"] == 0
    assert np.array_equal(first.extra["setpoint"], target)


@pytest.mark.parametrize(("value", "expected"), [([], ROBOT_MAX_VELOCITY), (["4"], 4.0), (["0"], None)])
def test_robot_and_demo_options(value: list[str], expected: float | None) -> None:
    parser = build_parser()
    robot = parser.parse_args(["robot", *(["--max-velocity", *value] if value else [])])
    demo = parser.parse_args(["demo", *(["--robot-max-velocity", *value] if value else [])])
    assert robot_velocity(robot.max_velocity) == robot_velocity(demo.robot_max_velocity) == expected
    assert RobotNodeConfig(max_velocity=expected).max_velocity == expected


def test_a_bad_limit_is_refused_naming_what_works() -> None:
    with pytest.raises(ConfigError, match="max_velocity: a positive number of rad/s or None"):
        RobotNodeConfig(max_velocity=robot_velocity(-1.0))
    with pytest.raises(ConfigError, match="max_velocity: a positive number of rad/s or None"):
        SimulatedHand("fps_hand", -1.0)
