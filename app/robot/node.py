"""The robot node: the simulated hand as a robot on the network (REFERENCE.md section 9).

Subscribes to `<prefix>/<hand>/robot/command` through a newest-wins mailbox, steps MuJoCo paced
to the wall clock, applies the newest command before each burst of steps, and publishes the
measured joints on `robot/state` at `state_rate_hz` (JointState-shaped: position, velocity, plus
`target`, `tracking_error` and the seq of the command in force). Both carry the robot's joints
(`SimulatedHand.joint_names`): the canonical 20 for a D-H hand, a robot profile's command joints by
name for a URDF hand; a command for other joints is rejected and counted. When commands stop, the hand
holds the last good target; a command the codec rejects never replaces it, and one the
simulation rejects (NaN) is counted and held over as well. The node's own velocity limit
(`RobotNodeConfig.max_velocity`: 6 rad/s by default, twice the mapper's) bounds every joint's speed
towards the target, whoever sent it: the mapper limits its commands, but another publisher on
`robot/command` (a script, a replay, a ROS node) need not, and a real robot's driver should guard
the same way. The state's `setpoint` is where the actuators are now headed, and `limited_steps`
counts the physics steps in which the limit held a joint back. A state holding NaN or infinity (a
diverging simulation, a faulty sensor) is not published: it is counted (`states_not_finite`) and
logged at a limited rate, and the next good state goes out as usual.

With `task` (`--task cube`, app/robot/task.py) the simulated hand stands in a grasping task scene: a
table, an object and a base the operator moves, from the newest pose on `<prefix>/<hand>/robot/wrist`
(app/transport/wrist_pose.py; newest stamp wins, a malformed one is counted and the base stays where
it was, and so is one made for another episode than the running one: after a reset the base starts from
its reset pose, whatever was in flight); the state then adds the task's status, the fingertip forces
and the object's and the base's poses (`TaskScene.report`), and the episode's (`Episodes.report`),
which `robot/episode` resets, starts, stops and marks (app/robot/episodes.py).

With `ros2` (app/ros2) the node is also a ROS 2 node: it takes its commands from the ROS command
topic (JointState of its joints by name) instead of `robot/command`, and puts every state on the ROS
state topic too (JointState, positions only).
"""

from __future__ import annotations

import logging
import threading
import time
from dataclasses import dataclass, field
from operator import attrgetter
from pathlib import Path
from typing import Any

from app.errors import ConfigError
from app.hands.profile import load_robot
from app.hands.sides import check_robot
from app.robot.driver import DRIVERS, RobotDriver, open_driver
from app.robot.dynamixel import TORQUE_POLICIES
from app.robot.episodes import Episodes
from app.robot.ros2 import RosDriverConfig, RosHand
from app.robot.sim import HandState, check_max_velocity
from app.robot.task import TaskScene, task_named
from app.ros2.messages import JOINT_STATE, encode_joint_state
from app.ros2.participant import ByName, RosConfig, RosParticipant, RosPublisher, joint_state_reader
from app.transport.codec import EncodeError, decoder_for, encode_joints, joint_set
from app.transport.keys import Keys
from app.transport.mailbox import Mailbox
from app.transport.node import Node
from app.transport.query import serve_queryable
from app.transport.ratelimit import RejectLog
from app.transport.session import STATE, Session, SessionConfig, declare_publisher
from app.transport.wrist_pose import decode_wrist_pose
from app.validate import check_fields

log = logging.getLogger("app.robot")
MAX_WAIT_S = 0.001  # longest wait for a command between physics bursts [s]
MAX_CATCH_UP_S = 0.25  # a larger lag of the physics behind the wall clock is skipped, not replayed [s]
ROBOT_MAX_VELOCITY = 6.0  # [rad/s]: twice the mapper's default, below common hands' servos (app/MANUAL.md, "Safety")


@dataclass(frozen=True)
class RobotNodeConfig:
    """Which hand to simulate and how often to report it."""

    robot: str = "fps_hand"  # D-H hand or robot profile (name or path), or a path to an MJCF file (no side)
    keys: Keys = field(default_factory=Keys)  # key expressions (prefix, hand: the side of the robot's glove)
    allow_mirror: bool = False  # serve the keys of a glove of the other side than the robot's
    state_rate_hz: float = 200.0  # robot/state publication rate [Hz]
    ros2: RosConfig | None = None  # ROS 2 (app/ros2): commands from its topic instead of robot/command, state on it too
    max_velocity: float | None = ROBOT_MAX_VELOCITY  # [rad/s] the actuators' speed limit towards a target; None: none
    driver: str = "sim"  # what drives the hand (app/robot/driver.py): "sim" (MuJoCo), "dynamixel" (a real bus), "ros2"
    serial_port: str | None = None  # the Dynamixel bus's device, e.g. /dev/ttyUSB0 (driver "dynamixel")
    torque: str = "command"  # Dynamixel torque: on at the first "command", at "start", or "off" (robot/dynamixel.py)
    ros_driver: RosDriverConfig | None = None  # the ROS 2 controller's domain, topics (driver "ros2"; None: defaults)
    task: str | None = None  # a grasping task scene (app/robot/task.py TASKS: "cube", ...) around the simulated hand

    def __post_init__(self) -> None:
        check_fields(self)
        if not 0 < self.state_rate_hz <= 2000:
            raise ConfigError(f"state_rate_hz: expected 0 < rate <= 2000, got {self.state_rate_hz}")
        check_max_velocity(self.max_velocity)
        if self.driver not in DRIVERS:
            raise ConfigError(f"driver: expected one of {', '.join(DRIVERS)}, got {self.driver!r}")
        if self.torque not in TORQUE_POLICIES:
            raise ConfigError(f"torque: expected one of {', '.join(TORQUE_POLICIES)}, got {self.torque!r}")
        if (self.driver == "dynamixel") != (self.serial_port is not None):
            raise ConfigError("serial_port: give it with driver 'dynamixel' (e.g. /dev/ttyUSB0) and only then")
        if self.ros_driver is not None and self.driver != "ros2":
            raise ConfigError(f"ros_driver: goes with driver 'ros2', not {self.driver!r}")
        if self.task is not None:
            task_named(self.task)
            if self.driver != "sim":
                raise ConfigError(f"task: a task scene is simulated; it goes with driver 'sim', not {self.driver!r}")


class RobotNode(Node):
    """Drives a robot (app/robot/driver.py: the simulated hand, or a real one) in real time on its own
    thread, from Zenoh commands."""

    thread_name = "robot"

    def __init__(self, config: RobotNodeConfig | None = None, session: Session | SessionConfig | None = None) -> None:
        """session: an open Zenoh session to borrow (not closed by stop), or a SessionConfig /
        None to open one at start (closed by stop)."""
        super().__init__(session)
        self.config = config or RobotNodeConfig()
        if Path(self.config.robot).suffix != ".xml":
            check_robot(self.config.keys.hand, load_robot(self.config.robot), self.config.allow_mirror)
        c = self.config
        self.hand: RobotDriver = open_driver(
            c.driver, c.robot, c.max_velocity, c.serial_port, c.torque, c.ros_driver, c.keys.hand, c.task
        )
        self.wrists = Mailbox(decode_wrist_pose, name=self.config.keys.robot_wrist, stamp_of=attrgetter("stamp"))
        self.episodes = Episodes(self.hand) if isinstance(self.hand, TaskScene) else None
        self._joints = joint_set(self.hand.joint_names)
        ros, keys = self.config.ros2, self.config.keys
        source = keys.robot_command if ros is None else f"ROS 2 {ros.topic(ros.command_topic, keys.hand)}"
        self.commands = Mailbox(decoder_for(self.hand.joint_names), name=source)
        self._lock = threading.Lock()
        self._command_seq = -1
        self._published = 0
        self._unsent = 0  # states not published: they held NaN or infinity
        self._other_episode_wrists = 0  # wrist poses dropped: made for another episode than the running one
        self._unsent_log = RejectLog(log, f"{self.config.keys.robot_state} (not sent)")
        self._last_state: HandState | None = None
        self._ros_state: RosPublisher | None = None

    def _declare(self, session: Session) -> list[Any]:
        keys = self.config.keys
        self._state = declare_publisher(session, keys.robot_state, STATE)
        c = self.config
        on = self.hand.command_topic if isinstance(self.hand, RosHand) else c.serial_port
        log.info(
            "robot: %s %s, commands on %s, state at %g Hz",
            "simulating" if c.driver == "sim" else f"driving ({c.driver} on {on})",
            Path(c.robot).name, self.commands.name, c.state_rate_hz,
        )  # fmt: skip
        handles: list[Any] = [self._state]
        if self.episodes is not None:
            handles.append(self.wrists.subscribe(session, keys.robot_wrist))
            handles.append(serve_queryable(session, keys.robot_episode, self.episodes.answer))
        if isinstance(self.hand, RosHand):  # a driver on the network: it joins ROS 2 on this session
            handles.append(self.hand.connect(session))
        ros = self.config.ros2
        if ros is None:
            return [*handles, self.commands.subscribe(session, keys.robot_command)]
        participant = RosParticipant(session, ros.node_name("robot", keys.hand))
        read = joint_state_reader(ByName(self._joints))
        participant.subscribe(ros.topic(ros.command_topic, keys.hand), JOINT_STATE, self.commands, read)
        self._ros_state = participant.publisher(ros.topic(ros.state_topic, keys.hand), JOINT_STATE, STATE)
        return [*handles, participant]

    def _wake(self) -> None:
        self.commands.close()
        self.wrists.close()

    def stop(self, timeout: float = 2.0) -> None:
        """Stop the loop (Node.stop), then release the hand (a real one as its exit setting says)."""
        super().stop(timeout)
        self.hand.close()

    def state(self) -> HandState | None:
        """The last published state, or None before the first."""
        with self._lock:
            return self._last_state

    def counters(self) -> dict[str, Any]:
        """Commands received/dropped/rejected, targets clipped/rejected by the simulation, physics steps
        held back by the velocity limit, states sent and states not sent because they held NaN or infinity."""
        with self._lock:
            seq, published, unsent = self._command_seq, self._published, self._unsent
            other_episode_wrists = self._other_episode_wrists
        return {
            "commands": self.commands.stats().as_dict(),
            "wrist_poses": self.wrists.stats().as_dict(),
            "wrist_poses_of_other_episodes": other_episode_wrists,
            "clipped_targets": self.hand.clipped_targets,
            "rejected_targets": self.hand.rejected_targets,
            "limited_steps": self.hand.limited_steps,
            "command_seq": seq,
            "states_published": published,
            "states_not_finite": unsent,
        }

    def _loop(self) -> None:
        """Wait up to 1 ms for a command, apply it, catch the physics up with the wall clock, report."""
        hand, period = self.hand, 1.0 / self.config.state_rate_hz
        start = next_state = time.perf_counter()
        sim_start = hand.time
        seq = 0
        while not self._stop.is_set():
            letter = self.commands.take(timeout=MAX_WAIT_S)
            if letter is not None and hand.set_target(letter.value.position):
                with self._lock:
                    self._command_seq = letter.value.seq
            if self.episodes is not None and (wrist := self.wrists.take()) is not None:
                if wrist.value.episode in (None, self.episodes.number):
                    self.episodes.scene.set_wrist(wrist.value.position, wrist.value.orientation)
                else:
                    with self._lock:
                        self._other_episode_wrists += 1
            now = time.perf_counter()
            behind = (now - start) - (hand.time - sim_start)
            if behind > MAX_CATCH_UP_S:  # the machine stalled: skip the lost wall time, do not burst
                start += behind
            elif behind > 0:
                hand.advance(behind)
            if now >= next_state:
                self._publish_state(seq)
                seq += 1
                next_state = max(next_state + period, now)

    def _publish_state(self, seq: int) -> None:
        state = self.hand.state()
        with self._lock:
            command_seq = self._command_seq
        try:
            payload = encode_joints(
                state.position,
                stamp=time.time(),
                seq=seq,
                velocity=state.velocity,
                extra={
                    "sim_time": state.time,
                    "target": state.target.tolist(),
                    "tracking_error": state.tracking_error.tolist(),
                    "setpoint": state.setpoint.tolist(),
                    "command_seq": command_seq,
                    **self.hand.report(),
                    **({} if self.episodes is None else self.episodes.report()),
                },
                joints=self._joints,
            )
        except EncodeError as e:  # a NaN measurement: never on the wire, counted, the loop carries on
            with self._lock:
                self._unsent += 1
            self._unsent_log.note("not_finite", str(e))
            return
        self._state.put(payload)
        if self._ros_state is not None:
            self._ros_state.put(encode_joint_state(self.hand.joint_names, state.position, time.time_ns()))
        with self._lock:
            self._last_state = state
            self._published += 1
