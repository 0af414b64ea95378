"""The ROS 2 driver (`handmap robot --driver ros2`) against a fake ROS 2 position controller, over real
Zenoh sessions on loopback.

The controller is test_ros2.py's rmw_zenoh participant (written from rmw_zenoh's design document, not
from app/ros2): it records the JointState setpoints on the command topic and publishes the measured
joints on /joint_states. The robot node gets its commands on robot/command, as from the mapper.
"""

from __future__ import annotations

import json
import threading
import time
from collections.abc import Iterator
from typing import Any

import numpy as np
import pytest
from deadlines import wait_until
from test_ros2 import attachment, data_key, decode_joint_state, joint_state, read_attachment, ros_graph

from app.cli import build_parser
from app.commands.robot import driver_options
from app.errors import ConfigError, ModelError
from app.hands.profile import load_profile
from app.robot.node import RobotNode, RobotNodeConfig
from app.robot.ros2 import MAX_STEP_S, RosDriverConfig
from app.transport.codec import encode_joints, joint_set
from app.transport.keys import Keys

ROBOT = "leap_hand"
VMAX = 2.0  # [rad/s] the robot's velocity limit in these tests
COMMAND_TOPIC = "/right/position_controller/joint_commands"


@pytest.fixture(scope="module")
def names() -> tuple[str, ...]:
    try:
        return load_profile(ROBOT).command_order
    except ModelError as e:
        pytest.skip(f"the LEAP Hand's URDF is not on this machine (HANDMAP_ROBOTS): {e}")


def _every(period_s: float, put: Any, stop: threading.Event) -> threading.Thread:
    """A thread calling put() every period_s until stop is set."""

    def run() -> None:
        while not stop.is_set():
            put()
            time.sleep(period_s)

    thread = threading.Thread(target=run, daemon=True)
    thread.start()
    return thread


@pytest.fixture
def robot_states() -> Iterator[tuple[Any, list[dict[str, Any]]]]:
    """(a callable that taps robot/state on a session, the decoded states it received)."""
    states: list[dict[str, Any]] = []
    handles: list[Any] = []

    def tap(session: Any) -> None:
        handles.append(
            session.declare_subscriber(Keys().robot_state, lambda s: states.append(json.loads(s.payload.to_bytes())))
        )

    yield tap, states
    for handle in handles:
        handle.undeclare()


def test_setpoints_go_out_as_joint_state_inside_the_limits_and_the_measured_joints_come_back(
    names: tuple[str, ...], robot_states: tuple[Any, list[dict[str, Any]]]
) -> None:
    tap, states = robot_states
    config = RobotNodeConfig(robot=ROBOT, driver="ros2", max_velocity=VMAX, ros_driver=RosDriverConfig())
    with ros_graph(0) as (participant, node_session):
        command_key = data_key(0, COMMAND_TOPIC)
        participant.tap(command_key)
        tap(participant.session)
        node = RobotNode(config, session=node_session)
        low, high = node.hand.limits[:, 0], node.hand.limits[:, 1]
        measured = low + np.linspace(0.3, 0.6, len(names)) * (high - low)  # where the fake controller says it is
        far = high + 1.0  # every joint beyond its upper limit: clipped, reached at VMAX
        joints_out = participant.session.declare_publisher(data_key(0, "/joint_states"))
        command_in = participant.session.declare_publisher(Keys().robot_command)
        seq = iter(range(1, 10**9))
        order = list(reversed(names))  # by name, in another order than the profile's
        stop = threading.Event()
        with node:
            _every(
                0.01, lambda: joints_out.put(joint_state(order, measured[::-1]), attachment=attachment(next(seq))), stop
            )
            assert wait_until(lambda: any(s.get("measured") for s in states), timeout=20), node.hand.report()
            stamp = iter(range(1, 10**9))
            joints = joint_set(names)
            _every(
                0.02,
                lambda: command_in.put(encode_joints(far, stamp=time.time(), seq=next(stamp), joints=joints)),
                stop,
            )

            def reached() -> bool:
                samples = participant.samples(command_key)
                return bool(samples) and np.allclose(decode_joint_state(samples[-1][1]).position, high)

            assert wait_until(reached, timeout=30, step=0.05), node.hand.report()
            stop.set()
            time.sleep(0.05)
    report = node.hand.report()  # the node has stopped: no setpoint after it
    samples = participant.samples(command_key)
    messages = [decode_joint_state(payload) for _, payload, _ in samples]
    assert all(list(m.name) == list(names) for m in messages)
    setpoints = np.array([m.position for m in messages])
    stamps = np.array([read_attachment(extra)[1] for _, _, extra in samples if extra is not None]) / 1e9
    assert len(stamps) == len(setpoints) > 10
    assert np.all(setpoints >= low - 1e-12) and np.all(setpoints <= high + 1e-12)
    assert np.abs(setpoints[0] - measured).max() <= VMAX * MAX_STEP_S + 1e-9  # the ramp starts where the hand is
    steps = np.abs(np.diff(setpoints, axis=0)).max(axis=1)
    assert steps.max() <= VMAX * MAX_STEP_S + 1e-9 and steps.max() > 0
    travel = np.abs(setpoints[-1] - setpoints[0]).max()
    assert travel <= VMAX * (stamps[-1] - stamps[0] + MAX_STEP_S) + 1e-9  # no faster than VMAX overall
    assert report["faults_rejected"] == 0 and report["setpoints_published"] >= len(samples)
    assert node.hand.limited_steps > 0
    fresh = [s for s in states if s.get("measured")]
    assert fresh and np.allclose(fresh[-1]["position"], measured)  # robot/state carries the controller's joints
    assert fresh[-1]["driver"] == "ros2" and np.allclose(fresh[-1]["setpoint"], setpoints[-1], atol=VMAX * MAX_STEP_S)


def test_no_joint_states_is_a_fault_and_nothing_is_commanded(
    names: tuple[str, ...], robot_states: tuple[Any, list[dict[str, Any]]]
) -> None:
    tap, states = robot_states
    config = RobotNodeConfig(robot=ROBOT, driver="ros2", max_velocity=VMAX)
    with ros_graph(0) as (participant, node_session):
        command_key = data_key(0, COMMAND_TOPIC)
        participant.tap(command_key)
        tap(participant.session)
        with RobotNode(config, session=node_session) as node:
            assert wait_until(lambda: any(s.get("faults_stale", 0) >= 1 for s in states), timeout=20), states[-1:]
            joints_out = participant.session.declare_publisher(data_key(0, "/joint_states"))
            partial = list(names[:-1])  # one joint missing: rejected whole
            seq = 0

            def rejected() -> bool:
                nonlocal seq
                seq += 1
                joints_out.put(joint_state(partial, np.zeros(len(partial))), attachment=attachment(seq))
                return node.hand.report()["faults_rejected"] >= 1

            assert wait_until(rejected, timeout=20, step=0.05), node.hand.report()
            time.sleep(0.1)
            report, state = node.hand.report(), node.hand.state()
    assert report["fault_active"] and not report["measured"] and report["faults_stale"] == 1
    assert set(report["state_rejected"]) <= {"wrong_length", "unknown_name"} and report["state_rejected"]
    assert "no joint state on /joint_states" in report["fault"]
    assert participant.samples(command_key) == []  # never a setpoint before the hand's position is known
    assert np.array_equal(state.position, state.setpoint)  # no fresh joint state: the setpoint is reported
    last = states[-1]
    assert last["fault_active"] and last["faults_stale"] == 1 and last["faults_rejected"] >= 1


def test_the_driver_options_reach_the_robot_node_and_shared_topics_are_refused(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("ROS_DOMAIN_ID", "7")
    args = build_parser().parse_args(
        ["robot", "--driver", "ros2", "--ros-namespace", "/lab", "--driver-state-topic", "{hand}/measured"]
    )
    options = driver_options(args)
    assert options["ros_driver"] == RosDriverConfig(
        domain_id=7, namespace="/lab", command_topic="{hand}/position_controller/joint_commands",
        state_topic="{hand}/measured",
    )  # fmt: skip
    shared = build_parser().parse_args(["robot", "--driver", "ros2"])
    with pytest.raises(ConfigError, match=r"/joint_states.*\{hand\}"):
        driver_options(shared, hands=2)
    both = build_parser().parse_args(["robot", "--driver", "ros2", "--ros2"])
    with pytest.raises(ConfigError, match="--ros-glove-topic glove/joint_states"):
        driver_options(both)
    with pytest.raises(ConfigError, match="goes with driver 'ros2'"):
        RobotNodeConfig(ros_driver=RosDriverConfig())
