"""A mapper node seen over Zenoh: its cycles from `mapper/metrics`, its configuration via `mapper/config`.

    mapper = RemoteMapper(session, keys, "human_default", "fps_hand").start()
    mapper.add_listener(print)                 # every cycle the mapper reports, as a Cycle
    mapper.update_config({"lo": 0.5})          # validated by the mapper; its refusal raises ConfigError
    mapper.stop()

This is how the dashboard sees the mapper (which runs in its own process, so nothing of the
dashboard shares its interpreter or its CPU priority): the same methods as MapperNode's observation
side. Metrics are decoded strictly: a payload that is not a metrics message is counted and logged
at a limited rate, never passed on. The configuration is fetched again (without blocking the
Zenoh thread) whenever the metrics show a new `config_version`, so changes made by other clients
(a Zenoh put, another dashboard) show up too. Whether the mapper is ready (warmed up, mapping what it
gets) is its `mapper/ready` liveliness token (REFERENCE.md section 9), watched from start on.
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from app.errors import ConfigError
from app.hands.model import HandModel, load_hand
from app.hands.profile import RobotProfile, load_robot, robot_joint_names
from app.mapping.mapper import MapperConfig, MapResult, fit_config
from app.mapping.node import Cycle, CycleListeners, Engagement
from app.mapping.problem import robot_target
from app.mapping.weights import CUSTOM, PRESETS
from app.transport.codec import DecodeError, EncodeError, Reject, decode_json_object, encode_json
from app.transport.keys import Keys
from app.transport.metrics import (
    COUNTERS,
    MAILBOX_COUNTS,
    PHASES,
    READY_PHASES,
    MetricsCycle,
    MetricsStatus,
    decode_metrics,
    status_of,
)
from app.transport.presence import watch_presence
from app.transport.query import ask, ask_later
from app.transport.ratelimit import RejectLog
from app.transport.session import Session, TransportError

log = logging.getLogger("app.mapper.remote")

SILENT_AFTER_S = 1.0  # no metrics for this long: the mapper counts as stale (it sends them every 0.1 s)
STARTING_SILENT_AFTER_S = 5.0  # ... while it compiles or waits for bounds: the compiler can hold its interpreter
WEIGHTS_SHOWN = (*PRESETS, CUSTOM)  # what a cycle's `weights` may say (auto reports the preset it chose)


def decode_observed(payload: bytes, robot_joints: tuple[str, ...]) -> MetricsStatus:
    """A metrics payload as decode_metrics gives it, a cycle's `weights` one that this dashboard can show
    (a preset's name or custom); raises DecodeError."""
    message = decode_metrics(payload, robot_joints)
    if isinstance(message, MetricsCycle) and message.weights not in WEIGHTS_SHOWN:
        shown = message.weights[:40]
        raise DecodeError(Reject.BAD_TYPE, f"weights must be one of {', '.join(WEIGHTS_SHOWN)}, got {shown}")
    return message


class RemoteMapper:
    """The observation and configuration side of a mapper node on the network."""

    def __init__(
        self,
        session: Session,
        keys: Keys,
        human: str | HandModel,
        robot: str | HandModel | RobotProfile,
        config: MapperConfig | None = None,
        timeout_s: float = 2.0,
    ) -> None:
        """human, robot: the models the mapper maps between (names or loaded); config: the mapper's
        configuration if known (else fetched at start); timeout_s: how long a query waits."""
        self.session, self.keys, self.timeout_s = session, keys, timeout_s
        self.human = human if isinstance(human, HandModel) else load_hand(human)
        self.robot = load_robot(robot) if isinstance(robot, str) else robot
        self.robot_joints = robot_joint_names(self.robot)
        self.own_target = robot_target(self.robot)  # its own k bounds and offsets, the joints it drives
        self._lock = threading.Lock()
        self._config = fit_config(config or MapperConfig(), self.own_target)
        self._config_known = config is not None
        self._version: int | None = None  # the config_version self._config belongs to
        self._fetching = False
        self._listeners = CycleListeners(log)
        self._last: Cycle | None = None
        self._status: dict[str, Any] | None = None
        self._engaged: tuple[bool, float] | None = None  # the newest engagement known (engaged, since [s])
        self._t_metrics = 0.0  # time.monotonic() of the newest good metrics message
        self._rejects = RejectLog(log, f"{keys.mapper_metrics} messages")
        self.rejected = 0
        self._subscriber: Any = None
        self._ready_watch: Any = None
        self._ready = threading.Event()  # the mapper's `mapper/ready` token is present

    # ----------------------------------------------------------------- lifecycle

    def start(self) -> RemoteMapper:
        """Subscribe to the metrics (and fetch the configuration if not given); returns self."""
        self._subscriber = self.session.declare_subscriber(self.keys.mapper_metrics, self._on_metrics)
        self._ready_watch = watch_presence(self.session, self.keys.mapper_ready, self._on_ready)
        if not self._config_known:
            self._fetch_config()
        return self

    def stop(self) -> None:
        """Undeclare the subscribers. Idempotent."""
        for handle in (self._subscriber, self._ready_watch):
            if handle is None:
                continue
            try:
                handle.undeclare()
            except Exception as e:  # the session may be closed already
                log.debug("remote mapper: undeclare failed: %s", e)
        self._subscriber = self._ready_watch = None
        self._rejects.flush()

    def _on_ready(self, present: bool) -> None:  # Zenoh thread
        if present:
            self._ready.set()
        else:
            self._ready.clear()

    @property
    def ready(self) -> bool:
        """The mapper holds its `mapper/ready` token: it has warmed up and maps the glove samples it gets."""
        return self._ready.is_set()

    def wait_ready(self, timeout: float) -> bool:
        """Wait until the mapper's `mapper/ready` token is present, then take its configuration from its
        config queryable; True if both within timeout [s]."""
        deadline = time.monotonic() + timeout
        if not self._ready.wait(timeout):
            return False
        try:
            ok, body = ask(self.session, self.keys.mapper_config, timeout=max(0.1, deadline - time.monotonic()))
        except TransportError:
            return False
        if ok:
            self._take_config(body, None)
        return ok

    # ----------------------------------------------------------------- configuration

    @property
    def mapper_config(self) -> MapperConfig:
        """The newest configuration known of the mapper."""
        with self._lock:
            return self._config

    def update_config(self, changes: dict[str, Any]) -> MapperConfig:
        """Change some settings through the mapper's queryable; raises ConfigError with the mapper's
        refusal (nothing applied), or when no mapper answers."""
        try:
            payload = encode_json(changes)
        except EncodeError as e:  # e.g. NaN from a GUI field: refused here, as the mapper would
            raise ConfigError(f"not sent to the mapper: {e}") from None
        try:
            ok, body = ask(self.session, self.keys.mapper_config, payload, timeout=self.timeout_s)
        except TransportError as e:
            raise ConfigError(f"{e} (start `handmap mapper` on the same Zenoh network)") from None
        if not ok:
            try:
                message = decode_json_object(body).get("error", body.decode(errors="replace"))
            except DecodeError:
                message = body.decode(errors="replace")[:200]
            raise ConfigError(str(message))
        config = self._take_config(body, None)
        if config is None:
            raise ConfigError(f"the mapper answered with a configuration that does not parse: {body[:120]!r}")
        return config

    def _take_config(self, body: bytes, version: int | None) -> MapperConfig | None:
        try:
            config = fit_config(MapperConfig.from_dict(decode_json_object(body)), self.own_target)
        except (DecodeError, ConfigError) as e:
            log.warning("remote mapper: the configuration on %s does not parse: %s", self.keys.mapper_config, e)
            return None
        with self._lock:
            self._config, self._config_known = config, True
            if version is not None:
                self._version = version
        return config

    def _fetch_config(self, version: int | None = None) -> None:
        """Ask for the configuration without waiting; the reply arrives on a Zenoh thread."""
        with self._lock:
            if self._fetching:
                return
            self._fetching = True

        def on_reply(ok: bool, body: bytes) -> None:
            if ok:
                self._take_config(body, version)

        def on_done() -> None:
            with self._lock:
                self._fetching = False

        try:
            ask_later(self.session, self.keys.mapper_config, on_reply, on_done, self.timeout_s)
        except Exception as e:  # a closing session
            log.debug("remote mapper: cannot ask for the configuration: %s", e)
            on_done()

    # ----------------------------------------------------------------- engagement

    def engagement(self) -> Engagement | None:
        """The mapper's engagement as of its newest metrics, None before the first."""
        with self._lock:
            status = self._status
        return (
            None if status is None else Engagement(status["engaged"], status["engage_reason"], status["engaged_since"])
        )

    def engaged_for_restart(self) -> bool | None:
        """The engagement a restarted mapper process starts in: the newest one known (its metrics, or a
        disengage asked for here since), None when nothing is known yet."""
        with self._lock:
            return None if self._engaged is None else self._engaged[0]

    def _know_engagement(self, engaged: bool, since: float) -> None:
        """Keep (engaged, since) if it is not older than what is known: metrics sent before a disengage
        arrive after it, and must not undo it."""
        with self._lock:
            if self._engaged is None or since >= self._engaged[1]:
                self._engaged = (engaged, since)

    def set_engaged(self, engaged: bool) -> Engagement:
        """Engage or disengage the mapper through its `mapper/engage` queryable; returns its answer.
        Raises ConfigError when it refuses or no mapper answers."""
        if not engaged:  # a disengage counts at once, answered or not: a restart must never undo it
            self._know_engagement(False, time.time())
        try:
            ok, body = ask(self.session, self.keys.mapper_engage, encode_json({"engaged": engaged}), self.timeout_s)
        except TransportError as e:
            raise ConfigError(f"{e} (start `handmap mapper` on the same Zenoh network)") from None
        try:
            answer = decode_json_object(body)
        except DecodeError:
            answer = {}
        if not ok or type(answer.get("engaged")) is not bool:
            raise ConfigError(str(answer.get("error", body[:200].decode(errors="replace"))))
        engagement = Engagement(answer["engaged"], str(answer.get("reason", "")), float(answer.get("since", 0.0)))
        self._know_engagement(engagement.engaged, engagement.since)
        return engagement

    # ----------------------------------------------------------------- metrics (Zenoh thread)

    def _on_metrics(self, sample: Any) -> None:
        try:
            message = decode_observed(sample.payload.to_bytes(), self.robot_joints)
        except DecodeError as e:
            self.rejected += 1
            self._rejects.note(e.reason.value, e.detail)
            return
        except Exception as e:  # never take the Zenoh thread down
            self.rejected += 1
            self._rejects.note("internal", repr(e))
            return
        status = status_of(message)
        version = message.config_version
        with self._lock:
            self._status, self._t_metrics = status, time.monotonic()
            refetch = version != self._version
            config = self._config
        self._know_engagement(status["engaged"], status["engaged_since"])
        if refetch:
            self._fetch_config(version)
        if not isinstance(message, MetricsCycle):
            return
        m = message
        result = MapResult(np.array(m.theta_mapped), np.array(m.k), m.D, m.D_k1, m.iterations, m.evaluations,
                           1e-6 * m.cycle_us, m.clipped, m.D_uniform, m.D_k1_uniform, m.weights)  # fmt: skip
        command = None if m.theta_r is None else np.array(m.theta_r)
        cycle = Cycle(m.seq, np.array(m.theta_h), result, command, m.glove_stamp, m.t_received,
                      m.t_published, config, m.commanded)  # fmt: skip
        with self._lock:
            self._last = cycle
        self._listeners.call(cycle)

    # ----------------------------------------------------------------- observation (any thread)

    def add_listener(self, callback: Callable[[Cycle], None]) -> None:
        """Call callback(cycle) on a Zenoh thread for every cycle reported; it must be quick."""
        self._listeners.add(callback)

    def remove_listener(self, callback: Callable[[Cycle], None]) -> None:
        self._listeners.remove(callback)

    def last_cycle(self) -> Cycle | None:
        """The newest cycle reported, or None before the first."""
        with self._lock:
            return self._last

    def phase(self) -> str | None:
        """The mapper's start-up phase (a key of PHASES) as of its newest metrics; None before the first,
        or from a mapper that does not say."""
        with self._lock:
            return None if self._status is None else self._status["phase"]

    def starting(self) -> str | None:
        """What the mapper does before it maps, in words (PHASES); None once it maps, or when it went silent."""
        if not self.heard:
            return "its process is starting (no word from it yet)"
        phase = self.phase()
        return None if phase in (None, "mapping") or not self.connected else PHASES[phase]

    @property
    def heard(self) -> bool:
        """True once a metrics message has arrived (the mapper process is up)."""
        with self._lock:
            return self._status is not None

    def _silent_locked(self) -> bool:
        """No metrics yet, or none for SILENT_AFTER_S (STARTING_SILENT_AFTER_S while it warms up)."""
        if self._status is None:
            return True
        warming_up = self._status["phase"] not in (None, *READY_PHASES)
        return time.monotonic() - self._t_metrics >= (STARTING_SILENT_AFTER_S if warming_up else SILENT_AFTER_S)

    @property
    def connected(self) -> bool:
        """True while metrics arrive (the mapper sends them at least every 0.1 s)."""
        with self._lock:
            return not self._silent_locked()

    @property
    def stale(self) -> bool:
        """True when the mapper reports stale input, or when it has gone silent."""
        with self._lock:
            return self._silent_locked() or bool(self._status and self._status["stale"])

    def glove_rate_hz(self) -> float:
        """Glove samples the mapper took per second (0 while it is silent)."""
        with self._lock:
            return 0.0 if self._silent_locked() or self._status is None else self._status["glove_rate_hz"]

    def counters(self) -> dict[str, Any]:
        """The mapper's counters as of its newest metrics (zeros before the first)."""
        with self._lock:
            status = self._status
        if status is None:
            return {"glove": dict.fromkeys(MAILBOX_COUNTS, 0), **dict.fromkeys(COUNTERS, 0)}
        return dict(status["counters"])
