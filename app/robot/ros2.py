"""The ROS 2 driver: a robot hand whose controller lives in ROS 2 (a ros2_control position controller, or
a hand's own ROS driver) behind the robot driver interface (app/robot/driver.py), on rmw_zenoh
(app/ros2).

Every `cycle_hz` cycle the setpoint moves towards the target (clipped into the URDF limits) by at
most max_velocity * dt, dt the time since the last cycle (at most MAX_STEP_S), and goes out as
sensor_msgs/JointState of the profile's command joints on the command topic. The measured joints
come from a JointState topic (default /joint_states), by joint name (`ByName`: exactly the command
joints, in any order).

Safety: the setpoint starts at the first measured position, and nothing is published before one
has arrived (a controller holds its last goal meanwhile); no command for `stale_after_s` holds the
setpoint where it is. Faults are counted, never raised: `stale` (no joint state yet, or none for
`stale_after_s`: state() then reports the setpoint as the position), `rejected` (joint states that
do not name exactly the command joints, or are not CDR of a JointState; by reason in
`state_rejected`). The driver needs the node's Zenoh session: `connect(session)` when the node starts.
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from app.errors import ConfigError
from app.hands.profile import load_profile
from app.robot.sim import HandState, readonly, store_target
from app.ros2.messages import JOINT_STATE, encode_joint_state
from app.ros2.participant import ByName, RosConfig, RosParticipant, RosPublisher, joint_state_reader
from app.transport.codec import JointMessage, decoder_for, joint_set
from app.transport.mailbox import Mailbox
from app.transport.session import COMMAND, Session

MAX_STEP_S = 0.05  # the longest time one published step may make up for [s]
DRIVER_COMMAND_TOPIC = "{hand}/position_controller/joint_commands"  # JointState setpoints: handmap -> controller
DRIVER_STATE_TOPIC = "/joint_states"  # JointState of the measured joints: controller -> handmap


@dataclass(frozen=True)
class RosDriverConfig:
    """Where the ROS 2 driver's controller is: domain, namespace, the two topics ({hand}: the node's side)."""

    domain_id: int = 0  # ROS_DOMAIN_ID (the CLI: --ros-domain-id, else $ROS_DOMAIN_ID)
    namespace: str = "/"  # the namespace relative topics resolve in (--ros-namespace)
    command_topic: str = DRIVER_COMMAND_TOPIC  # JointState setpoints out
    state_topic: str = DRIVER_STATE_TOPIC  # JointState measured joints in
    cycle_hz: float = 100.0  # setpoints published a second
    stale_after_s: float = 0.25  # a joint state (or a command) older than this is stale [s]

    def __post_init__(self) -> None:
        if not 0 < self.cycle_hz <= 1000:
            raise ConfigError(f"cycle_hz: expected 0 < rate <= 1000, got {self.cycle_hz}")
        if not self.stale_after_s > 0:
            raise ConfigError(f"stale_after_s: expected > 0 [s], got {self.stale_after_s}")
        self.ros()  # raises RosNameError for a bad domain, namespace or topic

    def ros(self) -> RosConfig:
        """The domain and namespace as a RosConfig (its own topic fields unused), checking the driver's topics."""
        config = RosConfig(domain_id=self.domain_id, namespace=self.namespace)
        for template in (self.command_topic, self.state_topic):
            config.topic(template, "right")
        return config


class RosHand:
    """A robot profile's hand commanded over ROS 2, joint position targets in its command order.

    max_velocity: the robot's own joint speed limit [rad/s] (required); config: the controller's
    domain, namespace, topics and rates; hand: the side, for {hand} in the topics."""

    def __init__(self, robot: str | Path, max_velocity: float | None, config: RosDriverConfig, hand: str) -> None:
        if max_velocity is None:
            raise ConfigError("max_velocity: the ROS 2 driver needs the robot's velocity limit [rad/s], got none")
        ros = config.ros()
        profile = load_profile(robot)
        self.joint_names = profile.command_order
        self._index = {name: i for i, name in enumerate(self.joint_names)}
        lims = [profile.tree.joints[name].limits or (-math.pi, math.pi) for name in self.joint_names]
        self.limits = np.array(lims, dtype=np.float64)
        self.limits.flags.writeable = False
        self.max_velocity, self.stale_after_s = max_velocity, config.stale_after_s
        self.ros, self.hand_side = ros, hand
        self.command_topic = ros.topic(config.command_topic, hand)
        self.state_topic = ros.topic(config.state_topic, hand)
        self._period = 1.0 / config.cycle_hz
        self.measured: Mailbox[JointMessage] = Mailbox(decoder_for(self.joint_names), name=f"ROS 2 {self.state_topic}")
        self._read = joint_state_reader(ByName(joint_set(self.joint_names)))
        self._publisher: RosPublisher | None = None
        self._participant: RosParticipant | None = None
        n = len(self.joint_names)
        self._lock = threading.Lock()  # guards what state(), report() and set_target share with the loop
        self._target = np.clip(np.zeros(n), self.limits[:, 0], self.limits[:, 1])
        self._setpoint = self._target.copy()
        self._position: np.ndarray | None = None  # the newest measured position, None before the first
        self._measured_at: float | None = None  # the driver's time of it [s]
        self._started = False  # the setpoint has been set from a measured position
        self.clipped_targets = self.rejected_targets = self.limited_steps = self.stale_holds = 0
        self.published = 0
        self.stale_faults = 0
        self._stale = False
        self.fault_text = ""
        self._time = 0.0
        self._last_cycle: float | None = None
        self._last_command: float | None = None

    @property
    def time(self) -> float:
        return self._time

    def connect(self, session: Session) -> RosParticipant:
        """Join ROS 2 on the node's session: publish setpoints, read joint states; -> the participant (the
        node undeclares it at stop)."""
        participant = RosParticipant(session, self.ros.node_name("robot_driver", self.hand_side))
        self._publisher = participant.publisher(self.command_topic, JOINT_STATE, COMMAND)
        participant.subscribe(self.state_topic, JOINT_STATE, self.measured, self._read)
        self._participant = participant
        return participant

    def set_target(self, position: np.ndarray | Mapping[str, float]) -> bool:
        """Joint targets [rad] in command order (or {joint: rad}); clipped into the URDF limits (counted);
        one with NaN or infinity is rejected whole (counted, returns False). Raises UnknownJoint, InputError."""
        with self._lock:
            if not store_target(self, position, self._index, self._target):
                return False
            self._last_command = self._time
        return True

    def advance(self, seconds: float) -> None:
        """Let `seconds` [s] pass: take the newest joint state; one cycle (step, publish) once a period has gone by."""
        self._time += max(0.0, seconds)
        letter = self.measured.take()
        with self._lock:
            if letter is not None:
                self._position, self._measured_at = np.array(letter.value.position), self._time
            self._check_stale()
            if self._last_cycle is not None and self._time - self._last_cycle < self._period:
                return
            dt = self._period if self._last_cycle is None else min(self._time - self._last_cycle, MAX_STEP_S)
            self._last_cycle = self._time
            if not self._started:
                if self._position is None:
                    return  # nothing is published before the hand's position is known
                self._setpoint = np.clip(self._position, self.limits[:, 0], self.limits[:, 1])
                if self._last_command is None:
                    self._target = self._setpoint.copy()
                self._started = True
            if self._last_command is not None and self._time - self._last_command > self.stale_after_s:
                self._target, self._last_command = self._setpoint.copy(), None
                self.stale_holds += 1
            step = self._target - self._setpoint
            bound = self.max_velocity * dt
            self.limited_steps += int(np.any(np.abs(step) > bound))
            self._setpoint = self._setpoint + np.clip(step, -bound, bound)
            setpoint = self._setpoint.copy()
        if self._publisher is not None:
            self._publisher.put(encode_joint_state(self.joint_names, setpoint, time.time_ns()))
            self.published += 1

    def _check_stale(self) -> None:
        """Count the start of each stretch without a fresh joint state (none yet counts once stale_after_s passed)."""
        since = self._time if self._measured_at is None else self._time - self._measured_at
        stale = since > self.stale_after_s
        if stale and not self._stale:
            self.stale_faults += 1
            self.fault_text = (
                f"no joint state on {self.state_topic} for {since:.2f} s"
                if self._measured_at is not None
                else f"no joint state on {self.state_topic} yet"
            )
        self._stale = stale

    def state(self) -> HandState:
        """The measured position where a fresh joint state exists, else the setpoint; velocity: 0 (the
        JointState's velocities are not read); target, tracking error (target - position), setpoint."""
        with self._lock:
            fresh = self._position is not None and not self._stale
            position = self._position if fresh and self._position is not None else self._setpoint
            return HandState(
                time=self._time,
                position=readonly(position),
                velocity=readonly(np.zeros(len(self.joint_names))),
                target=readonly(self._target),
                tracking_error=readonly(self._target - position),
                setpoint=readonly(self._setpoint),
            )

    def report(self) -> dict[str, Any]:
        """The driver's fields of robot/state: fault counts (stale, rejected joint states), the newest fault,
        whether one is in force, rejections by reason, setpoints published, stale-command holds."""
        rejected = self.measured.stats().rejected_by_reason
        with self._lock:
            text = self.fault_text
            if rejected and not text:
                text = f"joint states on {self.state_topic} rejected: {', '.join(sorted(rejected))}"
            return {
                "driver": "ros2",
                "faults_stale": self.stale_faults,
                "faults_rejected": sum(rejected.values()),
                "fault": text,
                "fault_active": self._stale,
                "state_rejected": dict(rejected),
                "measured": self._position is not None and not self._stale,
                "setpoints_published": self.published,
                "stale_holds": self.stale_holds,
            }

    def close(self) -> None:
        """Stop reading joint states (the controller holds the last setpoint)."""
        self.measured.close()
