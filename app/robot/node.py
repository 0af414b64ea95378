"""The robot node: the simulated hand as a robot on the network (SPEC 9).

Subscribes to `<prefix>/<hand>/robot/command` through a newest-wins mailbox, steps MuJoCo paced
to the wall clock, applies the newest command before each burst of steps, and publishes the
measured joints on `robot/state` at `state_rate_hz` (JointState-shaped: position, velocity, plus
`target`, `tracking_error` and the seq of the command in force). When commands stop, the hand
holds the last good target; a command the codec rejects never replaces it, and one the
simulation rejects (NaN) is counted and held over as well.
"""

from __future__ import annotations

import logging
import threading
import time
from dataclasses import dataclass, field
from typing import Any

from app.errors import ConfigError, HandmapError
from app.robot.sim import HandState, SimulatedHand
from app.transport.codec import decode_joints, encode_joints
from app.transport.keys import Keys
from app.transport.mailbox import Mailbox
from app.transport.session import STATE, Session, SessionConfig, declare_publisher, open_session

log = logging.getLogger("app.robot")
MAX_WAIT_S = 0.001  # longest wait for a command between physics bursts [s]
MAX_CATCH_UP_S = 0.25  # a larger lag of the physics behind the wall clock is skipped, not replayed [s]


@dataclass(frozen=True)
class RobotNodeConfig:
    """Which hand to simulate and how often to report it."""

    model: str = "seed_robot"  # hand model in hand_models/ or a path to an MJCF file
    keys: Keys = field(default_factory=Keys)  # key expressions (prefix, hand)
    state_rate_hz: float = 200.0  # robot/state publication rate [Hz]

    def __post_init__(self) -> None:
        if not 0 < self.state_rate_hz <= 2000:
            raise ConfigError(f"state_rate_hz: expected 0 < rate <= 2000, got {self.state_rate_hz}")


class RobotNode:
    """Steps a SimulatedHand in real time on its own thread, driven by Zenoh commands."""

    def __init__(self, config: RobotNodeConfig | None = None, session: Session | SessionConfig | None = None) -> None:
        """session: an open Zenoh session to borrow (not closed by stop), or a SessionConfig /
        None to open one at start (closed by stop)."""
        self.config = config or RobotNodeConfig()
        self.hand = SimulatedHand(self.config.model)
        self.commands = Mailbox(decode_joints, name=self.config.keys.robot_command)
        self._session_arg = session
        self._session: Session | None = None
        self._owns_session = False
        self._handles: list[Any] = []
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._lock = threading.Lock()
        self._command_seq = -1
        self._published = 0
        self._last_state: HandState | None = None

    def start(self) -> RobotNode:
        """Open the session (unless borrowed), subscribe, start stepping and publishing."""
        if self._thread is not None:
            raise HandmapError("the robot node is already started")
        if isinstance(self._session_arg, SessionConfig) or self._session_arg is None:
            self._session = open_session(self._session_arg)
            self._owns_session = True
        else:
            self._session = self._session_arg
        keys = self.config.keys
        self._state = declare_publisher(self._session, keys.robot_state, STATE)
        self._handles = [self._state, self.commands.subscribe(self._session, keys.robot_command)]
        self._thread = threading.Thread(target=self._run, name="robot", daemon=True)
        self._thread.start()
        log.info("robot: simulating %s, commands on %s, state at %g Hz", self.hand.path.parent.name,
                 keys.robot_command, self.config.state_rate_hz)  # fmt: skip
        return self

    def stop(self, timeout: float = 2.0) -> None:
        """Stop stepping, undeclare, close an owned session. Idempotent."""
        self._stop.set()
        self.commands.close()
        if self._thread is not None and self._thread is not threading.current_thread():
            self._thread.join(timeout)
        for handle in reversed(self._handles):
            try:
                handle.undeclare()
            except Exception as e:
                log.debug("robot: undeclare failed: %s", e)
        self._handles = []
        if self._owns_session and self._session is not None:
            self._session.close()
        self._session = None

    def __enter__(self) -> RobotNode:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()

    def state(self) -> HandState | None:
        """The last published state, or None before the first."""
        with self._lock:
            return self._last_state

    def counters(self) -> dict[str, Any]:
        """Commands received/dropped/rejected, targets clipped/rejected by the simulation, states sent."""
        with self._lock:
            seq, published = self._command_seq, self._published
        return {
            "commands": self.commands.stats().as_dict(),
            "clipped_targets": self.hand.clipped_targets,
            "rejected_targets": self.hand.rejected_targets,
            "command_seq": seq,
            "states_published": published,
        }

    def _run(self) -> None:
        try:
            self._loop()
        except Exception:  # never silently: the thread is the node
            log.exception("robot: the loop failed")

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
            now = time.perf_counter()
            behind = (now - start) - (hand.time - sim_start)
            if behind > MAX_CATCH_UP_S:  # the machine stalled: skip the lost time, do not burst
                sim_start += behind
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
        payload = encode_joints(
            state.position,
            stamp=time.time(),
            seq=seq,
            velocity=state.velocity,
            extra={
                "sim_time": state.time,
                "target": state.target.tolist(),
                "tracking_error": state.tracking_error.tolist(),
                "command_seq": command_seq,
            },
        )
        self._state.put(payload)
        with self._lock:
            self._last_state = state
            self._published += 1
