"""The mapper node: glove samples in, robot commands and metrics out, configuration served over Zenoh.

Threads (CONVENTIONS: threading rule): the Zenoh callback only decodes into a newest-wins mailbox;
the node's own loop thread is the only owner of the Mapper. Configuration changes from any thread
(the queryable, a dashboard) are validated at once and applied by the loop before its next cycle.

Streams (SPEC 9, keys under `<prefix>/<hand>/`):
- in `glove/joints`: human angles; out `robot/command`: set-points with the glove sample's seq, so
  every glove sample the loop takes gives exactly one command; out `mapper/metrics`: one JSON per
  cycle, and every `status_period_s` while no glove sample arrives. Always: stamp, stale,
  glove_rate_hz, the counters (glove mailbox, clipped_human, velocity_limited, map_failures,
  config_version, config_rejected); after a cycle also seq, theta_h, theta_r (the command),
  theta_mapped (before the velocity limit), k, D, D_k1, iterations, evaluations, clipped,
  optimizer, cycle_us and the stage stamps glove_stamp, t_received, t_published [s], latency_us.
  app/mapping/remote.py reads it back into a Cycle (the dashboard's view of a mapper process).
- `mapper/config` queryable: a get returns the configuration as JSON; a get with a JSON object as
  payload changes the given settings and answers with the new configuration, or with
  `{"error": ...}` when it is refused. A plain put on the key is applied the same way (refusals
  are counted and logged, a put has nobody to answer).

Safety: commands are always inside the robot limits (the mapper clips); an optional joint velocity
limit bounds each command's step from the previous one; with no glove sample for `stale_after_s`
the node publishes no new command (the robot holds the last one) and reports `stale`. A command
or metrics message holding NaN or infinity is never sent (the codec refuses it): it counts in
`map_failures`, is logged at a limited rate, and the robot holds the last command.

Timing: the loop thread asks for SCHED_FIFO `realtime_priority` (app/realtime.py), so a browser
or dashboard on the same machine does not preempt a cycle; refused, it runs normally and says so.
"""

from __future__ import annotations

import json
import logging
import threading
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from app.errors import ConfigError, HandmapError
from app.hands.model import load_hand
from app.joints import N_JOINTS
from app.mapping.mapper import Mapper, MapperConfig, MapResult
from app.realtime import MAX_PRIORITY, raise_thread_priority
from app.transport.codec import (
    DecodeError,
    EncodeError,
    JointMessage,
    decode_joints,
    decode_json_object,
    encode_joints,
    encode_json,
)
from app.transport.keys import Keys
from app.transport.mailbox import Mailbox
from app.transport.node import Node
from app.transport.query import serve_queryable
from app.transport.ratelimit import RejectLog
from app.transport.session import COMMAND, METRICS, Session, SessionConfig, declare_publisher
from app.validate import check_fields

log = logging.getLogger("app.mapper")


@dataclass(frozen=True)
class MapperNodeConfig:
    """What the mapper node maps and how it guards the robot."""

    human: str = "human_default"  # human hand model (range of motion, kinematics)
    robot: str = "seed_robot"  # robot hand model (limits, kinematics)
    keys: Keys = field(default_factory=Keys)  # key expressions (prefix, hand)
    stale_after_s: float = 0.25  # no glove sample for this long: hold the last command, report stale
    max_velocity: float | None = None  # joint velocity limit on commands [rad/s]; None: none
    status_period_s: float = 0.1  # metrics period while no glove sample arrives [s]
    realtime_priority: int = 50  # SCHED_FIFO priority of the loop thread, 1..99 (0: normal scheduling)

    def __post_init__(self) -> None:
        check_fields(self)
        if not self.stale_after_s > 0:
            raise ConfigError(f"stale_after_s: must be positive, got {self.stale_after_s}")
        if self.max_velocity is not None and not self.max_velocity > 0:
            raise ConfigError(f"max_velocity: must be positive rad/s or None, got {self.max_velocity}")
        if not self.status_period_s > 0:
            raise ConfigError(f"status_period_s: must be positive, got {self.status_period_s}")
        if not 0 <= self.realtime_priority <= MAX_PRIORITY:
            raise ConfigError(f"realtime_priority: 0 (off) or 1..{MAX_PRIORITY}, got {self.realtime_priority}")


@dataclass(frozen=True)
class Cycle:
    """One mapping cycle as the dashboard and recorders see it. Times from time.time() [s]."""

    seq: int  # the glove sample's seq, = the command's
    theta_h: np.ndarray  # (20,) human angles as received [rad]
    result: MapResult  # the mapper's result (theta_r before the velocity limit)
    command: np.ndarray  # (20,) the set-points published [rad]
    glove_stamp: float  # when the glove sent the sample
    t_received: float  # when the Zenoh callback got it
    t_published: float  # when the command was put
    config: MapperConfig  # the configuration this cycle used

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
        self.human, self.robot = load_hand(self.config.human), load_hand(self.config.robot)
        self._mapper = Mapper(self.human, self.robot, mapper_config or MapperConfig())
        # The first cycle loads the compiled kernels (~0.4 s): pay it here, not on the first glove
        # sample (whose successors would pile up and be dropped meanwhile); then forget that cycle.
        self._mapper.step(np.zeros(N_JOINTS))
        self._mapper.reset()
        self._lock = threading.Lock()
        self._pending_config: MapperConfig | None = None
        self._mapper_config = self._mapper.config  # the newest accepted configuration
        self._config_version = 0
        self._config_rejected = 0
        self._config_log = RejectLog(log, f"{self.config.keys.mapper_config} puts")
        self._unsent_log = RejectLog(log, f"{self.config.keys.base} mapper outputs not sent")
        self._listeners = CycleListeners(log)
        self._last: Cycle | None = None
        self._stale = True
        self._velocity_limited = 0
        self._clipped_human = 0
        self._map_failures = 0
        self._arrivals: deque[float] = deque()
        self.glove = Mailbox(decode_joints, name=self.config.keys.glove_joints)

    # ----------------------------------------------------------------- lifecycle

    def _declare(self, session: Session) -> list[Any]:
        keys = self.config.keys
        self._command = declare_publisher(session, keys.robot_command, COMMAND)
        self._metrics = declare_publisher(session, keys.mapper_metrics, METRICS)
        log.info(
            "mapper: %s -> %s on %s, optimizer %s",
            self.human.name, self.robot.name, keys.base, self.mapper_config.optimizer,
        )  # fmt: skip
        return [
            self._command,
            self._metrics,
            self.glove.subscribe(session, keys.glove_joints),
            serve_queryable(session, keys.mapper_config, self._answer_config),
            session.declare_subscriber(keys.mapper_config, self._on_config_put),
        ]

    def _wake(self) -> None:
        self.glove.close()

    # ----------------------------------------------------------------- configuration (any thread)

    @property
    def mapper_config(self) -> MapperConfig:
        """The newest accepted configuration (applied from the next cycle on)."""
        with self._lock:
            return self._mapper_config

    def set_config(self, config: MapperConfig) -> None:
        """Replace the configuration (already validated by MapperConfig); applied before the next cycle."""
        with self._lock:
            self._pending_config = self._mapper_config = config
            self._config_version += 1
        log.info("mapper: configuration %d: %s", self._config_version, json.dumps(config.to_dict()))

    def update_config(self, changes: dict[str, Any]) -> MapperConfig:
        """Change some settings; raises ConfigError (nothing applied) when the result is invalid."""
        with self._lock:
            base = self._mapper_config
        config = MapperConfig.from_dict(changes, base=base)
        self.set_config(config)
        return config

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
        glove = self.glove.stats().as_dict()
        with self._lock:
            return {
                "glove": glove,
                "clipped_human": self._clipped_human,
                "velocity_limited": self._velocity_limited,
                "map_failures": self._map_failures,
                "config_version": self._config_version,
                "config_rejected": self._config_rejected,
            }

    # ----------------------------------------------------------------- the loop

    def _loop(self) -> None:
        cfg = self.config
        raise_thread_priority(cfg.realtime_priority, log)
        last_sample = last_status = 0.0
        previous: np.ndarray | None = None
        t_previous = 0.0
        while not self._stop.is_set():
            letter = self.glove.take(timeout=min(cfg.stale_after_s, cfg.status_period_s))
            with self._lock:
                pending, self._pending_config = self._pending_config, None
            if pending is not None:
                self._mapper.set_config(pending)
            now = time.time()
            if letter is None:
                if now - last_sample > cfg.stale_after_s:
                    with self._lock:
                        self._stale = True
                if now - last_status >= cfg.status_period_s:
                    self._publish_metrics(None, now)
                    last_status = now
                continue
            message: JointMessage = letter.value
            try:
                result = self._mapper.step(message.position)
            except HandmapError as e:  # the codec admits only finite 20-vectors; count anything else
                with self._lock:
                    self._map_failures += 1
                log.warning("mapper: cannot map glove sample %d: %s", message.seq, e)
                continue
            command = result.theta_r
            limited = False
            if cfg.max_velocity is not None and previous is not None:
                step = cfg.max_velocity * max(time.perf_counter() - t_previous, 0.0)
                command = np.clip(command, previous - step, previous + step)
                limited = bool(np.any(command != result.theta_r))
            t_published = time.time()
            try:
                payload = encode_joints(
                    command,
                    stamp=t_published,
                    seq=message.seq,
                    extra={"glove_stamp": message.stamp, "t_received": letter.t_received},
                )
            except EncodeError as e:  # NaN from the solver: never on the wire; the robot holds the last command
                with self._lock:
                    self._map_failures += 1
                self._unsent_log.note("command", f"glove sample {message.seq}: {e}")
                continue
            self._command.put(payload)
            previous, t_previous = command, time.perf_counter()
            last_sample = last_status = t_published
            cycle = Cycle(message.seq, message.position, result, command, message.stamp, letter.t_received,
                          t_published, self._mapper.config)  # fmt: skip
            with self._lock:
                self._stale = False
                self._last = cycle
                self._clipped_human += result.clipped
                self._velocity_limited += limited
                self._arrivals.append(t_published)
            self._publish_metrics(cycle, t_published)
            self._listeners.call(cycle)

    def _publish_metrics(self, cycle: Cycle | None, now: float) -> None:
        counters = self.counters()
        with self._lock:
            stale, rate = self._stale, self._rate_locked(now)
        body: dict[str, Any] = {"stamp": now, "stale": stale, "glove_rate_hz": rate, **counters}
        if cycle is not None:
            r = cycle.result
            body |= {
                "seq": cycle.seq,
                "D": float(r.D),
                "D_k1": float(r.D_k1),
                "k": r.k,
                "theta_h": cycle.theta_h,
                "theta_r": cycle.command,
                "theta_mapped": r.theta_r,
                "iterations": r.iterations,
                "evaluations": r.evaluations,
                "clipped": r.clipped,
                "optimizer": cycle.config.optimizer,
                "cycle_us": 1e6 * r.elapsed_s,
                "glove_stamp": cycle.glove_stamp,
                "t_received": cycle.t_received,
                "t_published": cycle.t_published,
                "latency_us": 1e6 * cycle.latency_s,
            }
        try:
            self._metrics.put(encode_json(body))
        except EncodeError as e:  # counted with the map failures; the loop carries on
            with self._lock:
                self._map_failures += 1
            self._unsent_log.note("metrics", str(e))
