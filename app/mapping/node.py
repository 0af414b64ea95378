"""The mapper node: glove samples in, robot commands and metrics out, configuration served over Zenoh.

Threads (app/ARCHITECTURE.md, "Threads"): the Zenoh callback only decodes into a newest-wins mailbox;
the node's own loop thread is the only owner of the Mapper. Configuration changes from any thread
(the queryable, a dashboard) are validated at once and applied by the loop before its next cycle.

Streams (REFERENCE.md section 9, keys under `<prefix>/<hand>/`):
- in `glove/joints`: human angles; out `robot/command`: set-points with the glove sample's seq, so
  every glove sample the loop takes gives exactly one command; out `mapper/metrics`: one JSON per
  cycle, and every `status_period_s` while no glove sample arrives. Always: stamp, phase, stale,
  glove_rate_hz, engaged, engage_reason, engaged_since, the counters (glove and robot_state mailboxes,
  clipped_human, velocity_limited, map_failures, out_of_order, glove_restarts, not_commanded, config_version,
  config_rejected); after a cycle also seq, commanded (a command was published), theta_h, theta_r
  (the command; when none was published the last one that was, null before the first), theta_mapped (before the motion
  limits), k (these three: one value per robot command joint, in the order that `robot_joints`
  names), D, D_k1 (weighted by the configuration's `weights`), D_uniform, D_k1_uniform (every point
  weighing 1: comparable whatever the weights), weights (the preset in force: its name, the one `auto`
  chose, or "custom" for numbers), iterations, evaluations, clipped, optimizer, cycle_us and the stage stamps
  glove_stamp, t_received, t_published [s], latency_us.
  app/mapping/remote.py reads it back into a Cycle (the dashboard's view of a mapper process).
- `mapper/config` queryable: a get returns the configuration as JSON; a get with a JSON object as
  payload changes the given settings and answers with the new configuration, or with
  `{"error": ...}` when it is refused. A plain put on the key is applied the same way (refusals
  are counted and logged, a put has nobody to answer).

- `mapper/engage` queryable (the dead-man switch): a get returns `{"engaged", "reason", "since"}`;
  a get with `{"engaged": true|false}` engages or disengages and answers with the new state; a plain
  put is applied the same way.
- in `robot/state`: the measured joints, where an engaged mapper starts its ramp from.
- `mapper/ready` liveliness token (app/transport/presence.py): held from the end of the warm-up (below)
  until the node stops, so a parent or a dashboard waits for it to know the mapper maps what it gets,
  and sees it go when the node stops or its process dies.
- With `ros2` (app/ros2, app/MANUAL.md "With ROS 2") the node is also a ROS 2 node: it takes the glove
  from the ROS glove topic (JointState, through `glove_input`, app/glove/ros_input.py) instead of `glove/joints`,
  and puts every command it publishes on the ROS command topic too (JointState of the robot's
  joints, and Float64MultiArray on the array topic when one is set).

Joints: `glove/joints` carries the 20 canonical human joints; `robot/command` and `robot/state` carry
the robot's joints: the canonical 20 for a D-H robot (fps_hand), a robot profile's command joints
by name (`command_order`) for a URDF robot (`--robot shadow_hand`). A robot/state for other joints
is rejected and counted in the robot_state mailbox.

Safety (app/MANUAL.md, "Safety"): commands are always inside the robot limits (the mapper clips). The node
starts disengaged unless configured otherwise; disengaged it keeps mapping (metrics, the dashboard)
but publishes no command, so the robot holds. Engaging starts from where the robot is (its newest
`robot/state`, else the last command sent). The motion limiter (app/mapping/limits.py) bounds every
command's step by `max_velocity` times one glove period at most, so neither a pause, a restart nor
the first command after engaging can jump. With no glove sample for `stale_after_s` the node
publishes no new command (the robot holds the last one) and reports `stale`; after
`disengage_after_s` it disengages and says why; a loop that was itself not running (the process
stopped or starved) does not count its own pause as the glove's silence. The glove mailbox orders
by stamp on arrival (app/transport/mailbox.py): a sample not newer than the newest accepted one (a
replay, out of order, a flood of old ones) is counted in `out_of_order` and never displaces a good one,
and one stamped over MAX_AHEAD_S ahead of this machine's clock is refused (`future_stamp`), so no
stamp can hold the mapper back; a newer stamp with a lower seq is a restarted glove (counted, mapped).
A command or metrics message holding NaN or infinity is never sent (nor fed to the limiter): it
counts in `map_failures`, is logged at a limited rate, and the robot holds the last command.

Start-up (`phase` in every metrics message, PHASES): the node joins Zenoh and serves its keys at
once, then gets its Mapper ready on a worker thread (app/mapping/warmup.py): "compiling" (the numba
kernels: tens of seconds on a first start, then loaded from numba's cache) and "normalization" (the
normalization bounds: computed meanwhile by a spawned process on a first start, then read from the
disk cache), while the loop thread publishes metrics with the phase every `status_period_s`; then
"waiting" until the first glove sample and "mapping" from the first cycle on. Glove samples that
arrive meanwhile are superseded (counted as dropped) by newer ones. Each optimizer has a kernel of
its own (only the configured one is compiled at start): the first switch to another one says
"compiling" again until its kernel is compiled (seconds) or loaded from the cache, then maps with it.

Timing: the loop thread asks for SCHED_FIFO `realtime_priority` (app/realtime.py) once the Mapper is
built, so a browser or dashboard on the same machine does not preempt a cycle; refused, it runs
normally and says so.
"""

from __future__ import annotations

import json
import logging
import threading
import time
from collections import deque
from collections.abc import Callable
from concurrent.futures import Future
from dataclasses import dataclass, field
from operator import attrgetter
from typing import Any, TypeVar

import numpy as np

from app.errors import ConfigError, HandmapError
from app.glove.ros_input import glove_input
from app.hands.sides import mapping_pair
from app.mapping import kernels
from app.mapping.limits import MotionLimiter, MotionLimits
from app.mapping.mapper import Mapper, MapperConfig, MapResult, fit_config
from app.mapping.problem import robot_target
from app.mapping.warmup import ready_mapper
from app.realtime import MAX_PRIORITY, raise_thread_priority
from app.ros2.messages import FLOAT64_MULTI_ARRAY, JOINT_STATE, encode_float64_array, encode_joint_state
from app.ros2.participant import RosConfig, RosParticipant, RosPublisher, joint_state_reader
from app.transport.codec import (
    DecodeError,
    EncodeError,
    JointMessage,
    Reject,
    decode_joints,
    decode_json_object,
    decoder_for,
    encode_joints,
    encode_json,
    joint_set,
)
from app.transport.keys import Keys
from app.transport.mailbox import Mailbox
from app.transport.metrics import PHASES, MailboxCounters, MetricsCycle, MetricsStatus, encode_metrics
from app.transport.node import Node
from app.transport.presence import declare_presence
from app.transport.query import serve_queryable
from app.transport.ratelimit import RejectLog
from app.transport.session import COMMAND, METRICS, Session, SessionConfig, declare_publisher
from app.validate import check_fields

log = logging.getLogger("app.mapper")
T = TypeVar("T")
ROBOT_STATE_FRESH_S = 0.5  # a robot/state older than this is not where an engaged mapper starts from [s]
ROBOT_STATE_WAIT_S = 1.0  # an engaged mapper with no robot/state and no last command waits this long for one [s]


@dataclass(frozen=True)
class MapperNodeConfig:
    """What the mapper node maps and how it guards the robot."""

    human: str = "human_default"  # human hand model (range of motion, kinematics), of the side keys.hand names
    robot: str = "fps_hand"  # robot hand: a D-H model or a robot profile (name or path; limits, kinematics)
    keys: Keys = field(default_factory=Keys)  # key expressions (prefix, hand: the glove's side, left or right)
    allow_mirror: bool = False  # drive a robot of the other side with the human model's mirror image
    stale_after_s: float = 0.25  # no glove sample for this long: hold the last command, report stale
    limits: MotionLimits = field(default_factory=MotionLimits)  # velocity/acceleration limits on commands
    engaged: bool = False  # start engaged (publishing commands); False: wait for an engage request
    disengage_after_s: float | None = 3.0  # stale input this long disengages [s]; None: never
    status_period_s: float = 0.1  # metrics period while no glove sample arrives [s]
    realtime_priority: int = 50  # SCHED_FIFO priority of the loop thread, 1..99 (0: normal scheduling)
    ros2: RosConfig | None = None  # ROS 2 (app/ros2): glove input from its topic, not glove/joints; commands there too

    def __post_init__(self) -> None:
        check_fields(self)
        if not self.stale_after_s > 0:
            raise ConfigError(f"stale_after_s: must be positive, got {self.stale_after_s}")
        if self.disengage_after_s is not None and not self.disengage_after_s >= self.stale_after_s:
            raise ConfigError(f"disengage_after_s: None or at least stale_after_s ({self.stale_after_s} s), "
                              f"got {self.disengage_after_s}")  # fmt: skip
        if not self.status_period_s > 0:
            raise ConfigError(f"status_period_s: must be positive, got {self.status_period_s}")
        if not 0 <= self.realtime_priority <= MAX_PRIORITY:
            raise ConfigError(f"realtime_priority: 0 (off) or 1..{MAX_PRIORITY}, got {self.realtime_priority}")


@dataclass(frozen=True)
class Engagement:
    """Whether the mapper publishes commands (the dead-man switch), why, and since when."""

    engaged: bool
    reason: str  # e.g. "engaged by request", "glove stale for 3.0 s"
    since: float  # time.time() of the change [s]

    def to_dict(self) -> dict[str, Any]:
        return {"engaged": self.engaged, "reason": self.reason, "since": self.since}


def engagement_line(engagement: Engagement | None, engage_key: str) -> str:
    """How a console status line starts: ENGAGED, or DISENGAGED with why and how to engage (engage_key:
    the mapper's `mapper/engage` key), or WAITING before the mapper is heard from."""
    if engagement is None:
        return "WAITING for the mapper"
    if engagement.engaged:
        return "ENGAGED"
    how = f'the dashboard\'s Engage button, or a get on {engage_key} with {{"engaged": true}}'
    return f"DISENGAGED ({engagement.reason}; engage: {how})"


def parse_engage_request(payload: bytes) -> bool:
    """A `mapper/engage` request `{"engaged": true|false}` -> the wanted state; raises ConfigError."""
    try:
        request = decode_json_object(payload)
    except DecodeError as e:
        raise ConfigError(f'not a JSON object (expected {{"engaged": true}} or {{"engaged": false}}): {e}') from None
    if set(request) != {"engaged"} or type(request["engaged"]) is not bool:
        raise ConfigError(f'expected {{"engaged": true}} or {{"engaged": false}}, got {json.dumps(request)[:80]}')
    return request["engaged"]


@dataclass(frozen=True)
class Cycle:
    """One mapping cycle as the dashboard and recorders see it. Times from time.time() [s]."""

    seq: int  # the glove sample's seq, = the command's
    theta_h: np.ndarray  # (20,) human angles as received [rad]
    result: MapResult  # the mapper's result (theta_r before the velocity limit)
    command: np.ndarray | None  # (n_command,) the set-points published, in the robot's command order [rad]
    # (not commanded: the last published, None before the first)
    glove_stamp: float  # when the glove sent the sample
    t_received: float  # when the Zenoh callback got it
    t_published: float  # when the command was put (or would have been)
    config: MapperConfig  # the configuration this cycle used
    commanded: bool  # this cycle published its command (False while disengaged)

    @property
    def latency_s(self) -> float:
        """Glove-to-command latency [s]."""
        return self.t_published - self.glove_stamp


class CycleListeners:
    """Callbacks called with every cycle, thread-safe; a failing callback is logged, never raised."""

    def __init__(self, log: logging.Logger) -> None:
        self._log = log
        self._lock = threading.Lock()
        self._callbacks: list[Callable[[Cycle], None]] = []

    def add(self, callback: Callable[[Cycle], None]) -> None:
        with self._lock:
            self._callbacks.append(callback)

    def remove(self, callback: Callable[[Cycle], None]) -> None:
        """Raises ValueError when callback was not added."""
        with self._lock:
            self._callbacks.remove(callback)

    def call(self, cycle: Cycle) -> None:
        with self._lock:
            callbacks = list(self._callbacks)
        for callback in callbacks:
            try:
                callback(cycle)
            except Exception:
                self._log.exception("a cycle listener failed")


class MapperNode(Node):
    """Runs the Mapper on its own thread between Zenoh streams."""

    thread_name = "mapper"

    def __init__(
        self,
        config: MapperNodeConfig | None = None,
        mapper_config: MapperConfig | None = None,
        session: Session | SessionConfig | None = None,
    ) -> None:
        """session: an open Zenoh session to borrow (not closed by stop), or a SessionConfig /
        None to open one at start (closed by stop)."""
        super().__init__(session)
        self.config = config or MapperNodeConfig()
        c = self.config
        self.human, self.robot = mapping_pair(c.keys.hand, c.human, c.robot, c.allow_mirror)
        self._own_target = robot_target(self.robot)  # the robot with its own k bounds and offsets
        self.robot_joints: tuple[str, ...] = self._own_target.joint_names  # the command's joints, in order
        self._robot_joints = joint_set(self.robot_joints)
        self._mapper: Mapper | None = None  # built by the warm-up, then the loop thread's alone (tests peek)
        self._phase = "compiling"
        self._t_ready = 0.0  # time.time() when the warm-up ended (the loop thread's)
        self._lock = threading.Lock()
        self._pending_config: MapperConfig | None = None
        self._mapper_config = fit_config(mapper_config or MapperConfig(), self._own_target)  # the newest accepted
        self._config_version = 0
        self._config_rejected = 0
        self._config_log = RejectLog(log, f"{self.config.keys.mapper_config} puts")
        self._unsent_log = RejectLog(log, f"{self.config.keys.base} mapper outputs not sent")
        self._listeners = CycleListeners(log)
        self._last: Cycle | None = None
        self._stale = True
        self._velocity_limited = 0
        self._not_commanded = 0  # cycles mapped without a command: disengaged, or waiting for robot/state
        self._glove_restarts = 0
        initially = "started engaged" if self.config.engaged else "started disengaged: engage to command the robot"
        self._engagement = Engagement(self.config.engaged, initially, time.time())
        self._engage_started = self.config.engaged  # the next command starts from where the robot is
        self._engage_log = RejectLog(log, f"{self.config.keys.mapper_engage} puts")
        self._clipped_human = 0
        self._map_failures = 0
        self._arrivals: deque[float] = deque()
        self.glove = Mailbox(decode_joints, name=self.glove_source, stamp_of=attrgetter("stamp"))
        self.glove_input = glove_input(self.config.ros2)  # a ROS 2 glove's JointState -> the 20 canonical joints
        self._ros_command: RosPublisher | None = None
        self._ros_array: RosPublisher | None = None
        self.robot_state = Mailbox(decoder_for(self.robot_joints, robot_state=True), name=self.config.keys.robot_state)

    # ----------------------------------------------------------------- lifecycle

    def _declare(self, session: Session) -> list[Any]:
        keys = self.config.keys
        self._command = declare_publisher(session, keys.robot_command, COMMAND)
        self._metrics = declare_publisher(session, keys.mapper_metrics, METRICS)
        log.info(
            "mapper: %s -> %s on %s, optimizer %s",
            self.human.name, self.robot.name, keys.base, self.mapper_config.optimizer,
        )  # fmt: skip
        glove = self.glove.subscribe(session, keys.glove_joints) if self.config.ros2 is None else self._ros(session)
        return [
            self._command,
            self._metrics,
            glove,
            self.robot_state.subscribe(session, keys.robot_state),
            serve_queryable(session, keys.mapper_config, self._answer_config),
            session.declare_subscriber(keys.mapper_config, self._on_config_put),
            serve_queryable(session, keys.mapper_engage, self._answer_engage),
            session.declare_subscriber(keys.mapper_engage, self._on_engage_put),
        ]

    def _ros(self, session: Session) -> RosParticipant:
        """The node on ROS 2: glove JointState in, the command out as JointState (and Float64MultiArray)."""
        ros, hand = self.config.ros2, self.config.keys.hand
        assert ros is not None
        participant = RosParticipant(session, ros.node_name("mapper", hand))
        read = joint_state_reader(self.glove_input)
        participant.subscribe(ros.topic(ros.glove_topic, hand), JOINT_STATE, self.glove, read)
        self._ros_command = participant.publisher(ros.topic(ros.command_topic, hand), JOINT_STATE, COMMAND)
        if ros.array_topic:
            self._ros_array = participant.publisher(ros.topic(ros.array_topic, hand), FLOAT64_MULTI_ARRAY, COMMAND)
        return participant

    def _publish_ros(self, command: np.ndarray, t_published: float) -> None:
        """The command [rad] (finite: it went out as JSON) on the ROS 2 topics, if the node speaks ROS 2."""
        if self._ros_command is not None:
            self._ros_command.put(encode_joint_state(self.robot_joints, command, int(t_published * 1e9)))
        if self._ros_array is not None:
            self._ros_array.put(encode_float64_array(command))

    def _wake(self) -> None:
        self.glove.close()

    # ----------------------------------------------------------------- configuration (any thread)

    @property
    def mapper_config(self) -> MapperConfig:
        """The newest accepted configuration (applied from the next cycle on)."""
        with self._lock:
            return self._mapper_config

    def set_config(self, config: MapperConfig) -> MapperConfig:
        """Replace the configuration (validated by MapperConfig, fitted to the robot here: raises
        ConfigError, nothing applied); applied before the next cycle. Returns it as fitted."""
        config = fit_config(config, self._own_target)
        with self._lock:
            self._pending_config = self._mapper_config = config
            self._config_version += 1
        log.info("mapper: configuration %d: %s", self._config_version, json.dumps(config.to_dict()))
        return config

    def update_config(self, changes: dict[str, Any]) -> MapperConfig:
        """Change some settings; raises ConfigError (nothing applied) when the result is invalid."""
        with self._lock:
            base = self._mapper_config
        return self.set_config(MapperConfig.from_dict(changes, base=base))

    def _apply_payload(self, payload: bytes) -> MapperConfig:
        try:  # the codec's checks: size cap, strict UTF-8, no NaN/Infinity, no nesting deep enough to recurse
            changes = decode_json_object(payload)
        except DecodeError as e:
            raise ConfigError(f'not a JSON object of settings (e.g. {{"eps": 0.02}}): {e}') from None
        return self.update_config(changes)

    def _answer_config(self, payload: bytes | None) -> tuple[bool, bytes]:
        if payload:
            try:
                self._apply_payload(payload)
            except ConfigError as e:
                with self._lock:
                    self._config_rejected += 1
                return False, encode_json({"error": str(e)})
        return True, encode_json(self.mapper_config.to_dict())

    def _on_config_put(self, sample: Any) -> None:
        try:
            self._apply_payload(sample.payload.to_bytes())
        except ConfigError as e:
            with self._lock:
                self._config_rejected += 1
            self._config_log.note("refused", str(e))
        except Exception as e:  # never take the Zenoh thread down
            log.exception("mapper: config put failed: %s", e)

    # ----------------------------------------------------------------- engagement (any thread)

    @property
    def engagement(self) -> Engagement:
        with self._lock:
            return self._engagement

    def set_engaged(self, engaged: bool, reason: str) -> Engagement:
        """Engage (commands from the next cycle, starting where the robot is) or disengage (no more
        commands: the robot holds); returns the state. A request for the current state changes nothing."""
        with self._lock:
            if engaged == self._engagement.engaged:
                return self._engagement
            self._engagement = Engagement(engaged, reason, time.time())
            self._engage_started = engaged
        log.warning("mapper: %s (%s)", "ENGAGED" if engaged else "DISENGAGED", reason)
        return self.engagement

    def _answer_engage(self, payload: bytes | None) -> tuple[bool, bytes]:
        if payload:
            try:
                engaged = parse_engage_request(payload)
            except ConfigError as e:
                return False, encode_json({"error": str(e)})
            self.set_engaged(engaged, f"{'engaged' if engaged else 'disengaged'} by request")
        return True, encode_json(self.engagement.to_dict())

    def _on_engage_put(self, sample: Any) -> None:
        try:
            engaged = parse_engage_request(sample.payload.to_bytes())
        except ConfigError as e:
            self._engage_log.note("refused", str(e))
            return
        except Exception as e:  # never take the Zenoh thread down
            log.exception("mapper: engage put failed: %s", e)
            return
        self.set_engaged(engaged, f"{'engaged' if engaged else 'disengaged'} by request")

    # ----------------------------------------------------------------- observation (any thread)

    def last_cycle(self) -> Cycle | None:
        """The newest cycle, or None before the first glove sample."""
        with self._lock:
            return self._last

    def add_listener(self, callback: Callable[[Cycle], None]) -> None:
        """Call callback(cycle) on the loop thread after every cycle; it must be quick."""
        self._listeners.add(callback)

    def remove_listener(self, callback: Callable[[Cycle], None]) -> None:
        self._listeners.remove(callback)

    @property
    def phase(self) -> str:
        """Where the node is in its start-up: a key of PHASES ("mapping" once it has mapped a sample)."""
        with self._lock:
            return self._phase

    def _enter(self, phase: str) -> None:
        with self._lock:
            self._phase = phase
        log.info("mapper: %s", PHASES[phase])

    @property
    def glove_source(self) -> str:
        """Where the glove samples come from: the JSON key, or the ROS 2 glove topic."""
        ros, hand = self.config.ros2, self.config.keys.hand
        return self.config.keys.glove_joints if ros is None else f"ROS 2 {ros.topic(ros.glove_topic, hand)}"

    @property
    def stale(self) -> bool:
        """True while no glove sample has arrived for stale_after_s (and before the first one)."""
        with self._lock:
            return self._stale

    def glove_rate_hz(self) -> float:
        """Glove samples taken per second over the last second."""
        with self._lock:
            return self._rate_locked(time.time())

    def _rate_locked(self, now: float) -> float:
        while self._arrivals and now - self._arrivals[0] > 1.0:
            self._arrivals.popleft()
        return float(len(self._arrivals))

    def counters(self) -> dict[str, Any]:
        """Counters for metrics and status lines."""
        glove, robot_state = self.glove.stats().as_dict(), self.robot_state.stats().as_dict()
        with self._lock:
            return {
                "glove": glove,
                "clipped_human": self._clipped_human,
                "robot_state": robot_state,
                "velocity_limited": self._velocity_limited,
                "map_failures": self._map_failures,
                "out_of_order": glove["rejected_by_reason"].get(Reject.NOT_NEWER, 0),
                "not_commanded": self._not_commanded,
                "glove_restarts": self._glove_restarts,
                "config_version": self._config_version,
                "config_rejected": self._config_rejected,
            }

    # ----------------------------------------------------------------- the loop

    def _aside(self, work: Callable[[], T]) -> T | None:
        """work() on a worker thread while this (the loop) thread publishes metrics with the phase every
        status_period_s; its result (its exception is raised here), or None when the node is stopped first."""
        done: Future[T] = Future()

        def run() -> None:
            try:
                done.set_result(work())
            except Exception as e:  # raised again on the loop thread, which logs it
                done.set_exception(e)

        threading.Thread(target=run, name="mapper-aside", daemon=True).start()
        while not self._stop.is_set():
            try:
                return done.result(timeout=self.config.status_period_s)
            except TimeoutError:
                self._publish_metrics(None, time.time())
        return None

    def _warm_up(self) -> Mapper | None:
        """The Mapper, its kernel compiled and its bounds computed (app/mapping/warmup.py), or None when
        the node is stopped first."""
        t0 = time.perf_counter()
        mapper = self._aside(lambda: ready_mapper(self.human, self.robot, self.mapper_config, self._enter))
        if mapper is not None:
            log.info("mapper: ready to map after %.1f s", time.perf_counter() - t0)
            self._enter("waiting")
        return mapper

    def _compile_for(self, config: MapperConfig) -> None:
        """Compile (or load) the kernel of config's optimizer if this process has not yet: the first switch
        to an optimizer waits for it, saying "compiling" meanwhile; the next cycle then uses it."""
        method = kernels.METHODS[config.optimizer]
        if kernels.kernel_loaded(method):
            return
        previous = self.phase
        self._enter("compiling")
        self._aside(lambda: kernels.compile_kernel(method))
        self._enter(previous)

    def _loop(self) -> None:
        mapper = self._warm_up()  # at normal priority: the worker thread it starts must not run as real-time
        if mapper is None:
            return
        assert self.session is not None
        ready = declare_presence(self.session, self.config.keys.mapper_ready)
        try:
            self._map(mapper)
        finally:
            try:
                ready.undeclare()
            except Exception as e:  # the session may be closed already
                log.debug("mapper: undeclaring %s failed: %s", self.config.keys.mapper_ready, e)

    def _map(self, mapper: Mapper) -> None:
        """The loop once the Mapper is ready, until the node stops."""
        cfg = self.config
        self._mapper, self._t_ready = mapper, time.time()
        raise_thread_priority(cfg.realtime_priority, log)
        limiter = MotionLimiter(cfg.limits, mapper.target.limits)
        last_status = time.time()
        last_sample: float | None = None  # time.time() of the last sample mapped
        t_previous = 0.0  # time.perf_counter() of the last command
        last_seq = -1
        t_awake = time.monotonic()  # when the loop last ran
        while not self._stop.is_set():
            letter = self.glove.take(timeout=min(cfg.stale_after_s, cfg.status_period_s))
            paused, t_awake = time.monotonic() - t_awake, time.monotonic()
            if paused > cfg.stale_after_s + cfg.status_period_s and last_sample is not None:
                last_sample += paused  # the loop itself did not run (stopped, starved): not the glove's silence
                log.warning("mapper: the loop did not run for %.1f s (the process was stopped or starved)", paused)
            with self._lock:
                pending, self._pending_config = self._pending_config, None
            if pending is not None:
                self._compile_for(pending)
                if self._stop.is_set():
                    break
                mapper.set_config(pending)
            now = time.time()
            if letter is None:
                self._idle(now, last_sample, limiter)
                if now - last_status >= cfg.status_period_s:
                    self._publish_metrics(None, now)
                    last_status = now
                continue
            message: JointMessage = letter.value  # newer than every sample before it (the mailbox orders)
            if message.seq <= last_seq:
                with self._lock:
                    self._glove_restarts += 1
                log.warning("mapper: glove seq went back from %d to %d with a newer stamp: a restarted glove",
                            last_seq, message.seq)  # fmt: skip
            last_seq = message.seq
            try:
                result = mapper.step(message.position)
            except HandmapError as e:  # the codec admits only finite 20-vectors; count anything else
                with self._lock:
                    self._map_failures += 1
                log.warning("mapper: cannot map glove sample %d: %s", message.seq, e)
                continue
            if not np.isfinite(result.theta_r).all():  # a solver fault: never on the wire, nor in the ramp
                with self._lock:
                    self._map_failures += 1
                self._unsent_log.note("command", f"glove sample {message.seq}: the mapped command is not finite")
                continue
            command, limited = self._command_for(result.theta_r, limiter, time.perf_counter() - t_previous)
            t_published = time.time()
            commanded = command is not None
            if command is not None:
                try:
                    payload = encode_joints(
                        command,
                        stamp=t_published,
                        seq=message.seq,
                        extra={"glove_stamp": message.stamp, "t_received": letter.t_received},
                        joints=self._robot_joints,
                    )
                except EncodeError as e:  # a stamp that is not finite: never on the wire
                    with self._lock:
                        self._map_failures += 1
                    self._unsent_log.note("command", f"glove sample {message.seq}: {e}")
                    continue
                self._command.put(payload)
                self._publish_ros(command, t_published)
                t_previous = time.perf_counter()
            else:
                command = limiter.position  # the last command published (None before the first)
            last_sample = last_status = t_published
            cycle = Cycle(message.seq, message.position, result, command, message.stamp, letter.t_received,
                          t_published, mapper.config, commanded)  # fmt: skip
            with self._lock:
                self._phase = "mapping"
                self._stale = False
                self._last = cycle
                self._clipped_human += result.clipped
                self._velocity_limited += limited
                self._not_commanded += not commanded
                self._arrivals.append(t_published)
            self._publish_metrics(cycle, t_published)
            self._listeners.call(cycle)

    def _idle(self, now: float, last_sample: float | None, limiter: MotionLimiter) -> None:
        """No glove sample at now [s] since last_sample [s] (None: none yet): hold (stale) and, when
        the glove has gone silent for disengage_after_s while engaged, disengage."""
        cfg = self.config
        if last_sample is None or now - last_sample > cfg.stale_after_s:
            limiter.hold()
            with self._lock:
                self._stale = True
        engagement = self.engagement
        if (
            cfg.disengage_after_s is not None
            and engagement.engaged
            and last_sample is not None
            and last_sample > engagement.since  # the glove streamed while engaged, then went silent
            and now - last_sample > cfg.disengage_after_s
        ):
            self.set_engaged(False, f"glove stale for {cfg.disengage_after_s:g} s")

    def _robot_position(self) -> np.ndarray | None:
        """The robot's measured joints [rad] if a robot/state arrived in the last ROBOT_STATE_FRESH_S."""
        letter = self.robot_state.latest
        if letter is None or time.time() - letter.t_received > ROBOT_STATE_FRESH_S:
            return None
        return letter.value.position

    def _command_for(self, target: np.ndarray, limiter: MotionLimiter, dt: float) -> tuple[np.ndarray | None, bool]:
        """(the command to publish, or None while disengaged; limited) for the mapped target [rad]."""
        with self._lock:
            engagement, starting = self._engagement, self._engage_started
        if not engagement.engaged:
            return None, False
        if starting:
            start = self._robot_position()
            if start is None and self.config.limits.active:
                waited = time.time() - max(engagement.since, self._t_ready)  # (a node started engaged: since ready)
                if limiter.position is None and waited < ROBOT_STATE_WAIT_S:
                    return None, False  # where is the robot? wait a little for its state before moving it
                log.warning(
                    "mapper: no robot/state on %s: %s", self.config.keys.robot_state,
                    "the first command goes straight to its target" if limiter.position is None
                    else "the ramp starts from the last command sent",
                )  # fmt: skip
            limiter.reset(start if start is not None else limiter.position)
            with self._lock:
                self._engage_started = False
        return limiter.step(target, dt)

    def _publish_metrics(self, cycle: Cycle | None, now: float) -> None:
        counters = self.counters()
        counters |= {name: MailboxCounters(**counters[name]) for name in ("glove", "robot_state")}
        with self._lock:
            phase, stale, rate = self._phase, self._stale, self._rate_locked(now)
        engagement = self.engagement
        status = {"stamp": now, "phase": phase, "stale": stale, "glove_rate_hz": rate, "engaged": engagement.engaged,
                  "engage_reason": engagement.reason, "engaged_since": engagement.since, **counters}  # fmt: skip
        message = MetricsStatus(**status)
        if cycle is not None:
            r = cycle.result
            message = MetricsCycle(
                **status, seq=cycle.seq, commanded=cycle.commanded, D=float(r.D), D_k1=float(r.D_k1),
                D_uniform=float(r.D_uniform), D_k1_uniform=float(r.D_k1_uniform), weights=r.weights,
                robot_joints=self._robot_joints.listed, k=r.k.tolist(), theta_h=cycle.theta_h.tolist(),
                theta_r=None if cycle.command is None else cycle.command.tolist(),
                theta_mapped=r.theta_r.tolist(), iterations=r.iterations, evaluations=r.evaluations, clipped=r.clipped,
                optimizer=cycle.config.optimizer, cycle_us=1e6 * r.elapsed_s, glove_stamp=cycle.glove_stamp,
                t_received=cycle.t_received, t_published=cycle.t_published, latency_us=1e6 * cycle.latency_s,
            )  # fmt: skip
        try:
            self._metrics.put(encode_metrics(message))
        except EncodeError as e:  # counted with the map failures; the loop carries on
            with self._lock:
                self._map_failures += 1
            self._unsent_log.note("metrics", str(e))
