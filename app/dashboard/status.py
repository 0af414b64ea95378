"""The status panel: engagement, what the mapper waits for before it maps, connection, glove rate,
stale input, rejected messages, cycle time, latency, warnings.

`render_status` turns a snapshot (`StatusInputs`, gathered by the dashboard thread) into the
markdown of the panel plus the list of warnings, each raised when a value leaves its bound in
`Thresholds`. Pure functions: tested without a browser.
"""

from __future__ import annotations

import dataclasses
from collections import deque
from dataclasses import dataclass, field

from app.errors import ConfigError
from app.validate import check_fields

HELD_BACK_DEG = 0.01  # a joint whose setpoint is further than this from its target is held back [deg]
DRIVER_FIELDS = ("driver", "fault", "fault_active", "bus_cycle_ms")  # robot/state fields of a real driver shown here
RECENT_S = 10.0  # the panel warns about rejected messages seen in this last stretch [s], then it stops


class RecentCounts:
    """How much running totals grew over the last RECENT_S: a warning about them fades when they stop."""

    def __init__(self, window_s: float = RECENT_S) -> None:
        self.window_s = window_s
        self._history: deque[tuple[float, dict[tuple[str, str], int]]] = deque()

    def update(self, now: float, totals: dict[tuple[str, str], int]) -> dict[tuple[str, str], int]:
        """totals at now [s] (key: (stream, reason)) -> each one's growth over the window, only those that grew."""
        self._history.append((now, dict(totals)))
        while len(self._history) > 1 and self._history[1][0] <= now - self.window_s:
            self._history.popleft()  # the base: the newest totals from at least window_s ago (or the first)
        base = self._history[0][1]
        return {key: n - base.get(key, 0) for key, n in totals.items() if n > base.get(key, 0)}


@dataclass(frozen=True)
class Thresholds:
    """When the status panel warns."""

    min_glove_hz: float = 20.0  # glove samples taken by the mapper per second
    max_cycle_ms: float = 2.0  # longest mapper cycle over the plot window [ms]
    max_latency_ms: float = 20.0  # glove-to-command latency [ms]
    max_state_age_s: float = 0.5  # age of the newest robot/state message [s]
    max_tracking_deg: float = 10.0  # largest robot tracking error [deg]

    def __post_init__(self) -> None:
        check_fields(self)
        bad = [f.name for f in dataclasses.fields(self) if not getattr(self, f.name) > 0]
        if bad:
            raise ConfigError(f"{', '.join(bad)}: thresholds must be positive")


@dataclass(frozen=True)
class StatusInputs:
    """One snapshot of everything the panel shows."""

    zid: str  # this process's Zenoh id
    peers: int  # Zenoh peers connected to this session
    routers: int  # Zenoh routers connected to this session
    endpoint: str  # where this session listens / connects (for the operator to point a glove at)
    glove_hz: float  # glove samples per second taken by the mapper
    stale: bool  # no glove sample for the mapper's stale_after_s
    engaged: bool | None  # the mapper publishes commands (None: no word from the mapper yet)
    engage_reason: str  # why it is (dis)engaged, as the mapper says
    glove_source: str | None  # the demo glove's source (None: external glove)
    glove_paused: bool
    seq: int | None  # newest cycle's seq
    rejected: dict[str, int]  # stream -> rejected messages since start (glove, robot state, config)
    dropped: int  # glove samples overwritten before the mapper took them
    out_of_order: int  # glove samples not newer than the last one mapped (replayed or late): not mapped
    clipped_human: int  # human angles outside the range of motion (clipped by the mapper)
    cycle_ms: float | None  # newest cycle time [ms]
    cycle_max_ms: float | None  # longest over the plot window [ms]
    latency_ms: float | None  # newest glove-to-command latency [ms]
    state_age_s: float | None  # age of the newest robot/state [s] (None: never received)
    state_hz: float
    tracking_max_deg: float | None
    optimizer: str
    D: float | None  # plain D (every point weighing 1), as the plots show it
    D_k1: float | None
    reduction: float | None  # running reduction over the plot window [%]
    clients: int  # browser clients connected
    recording: str | None  # "file (rows)" while recording
    extra: list[str] = field(default_factory=list)  # more warnings from the caller
    robot: str = ""  # the robot's name and command joint count, e.g. "shadow_hand, 24 joints"
    tracking_joint: str = ""  # the joint with the largest tracking error
    starting: str | None = None  # what the mapper does before it maps, e.g. "computing normalization bounds"
    camera: str | None = None  # the camera's line (app/dashboard/camera.py), None: no camera heard
    weights: str = "power"  # the point weights in force, e.g. "precision", "auto: pinch", "custom"
    D_weighted: float | None = None  # D with those weights (the optimizer's objective) and with k = 1
    D_k1_weighted: float | None = None
    held_back: dict[str, float] = field(default_factory=dict)  # joint -> how far the robot's own velocity
    # limit holds its setpoint back from the target [deg], for the joints held back now
    rejected_recent: dict[tuple[str, str], int] = field(default_factory=dict)  # (stream, reason) -> rejected
    # in the last RECENT_S (RecentCounts), what the warning names
    dropped_recent: int = 0  # glove samples dropped in the last RECENT_S
    driver: dict[str, object] = field(default_factory=dict)  # a real robot driver's robot/state fields
    # (app/robot/dynamixel.py report(): driver, faults_*, fault, fault_active, bus_cycle_ms), {} for the simulation


def _fmt(value: float | None, spec: str, unit: str = "") -> str:
    return "–" if value is None else f"{value:{spec}}{unit}"


def _joints(n: int) -> str:
    return f"{n} joint{'' if n == 1 else 's'}"


def driver_fields(state_extra: dict[str, object]) -> dict[str, object]:
    """The fields of a robot/state message's extras that StatusInputs.driver shows ({} without a driver)."""
    if "driver" not in state_extra:
        return {}
    return {k: v for k, v in state_extra.items() if k in DRIVER_FIELDS or k.startswith("faults_")}


def _driver_line(report: dict[str, object]) -> str:
    """'**Driver** dynamixel: bus cycle 4.2 ms, faults silent 0, hardware 0, crc 1, port 0'."""
    faults = ", ".join(f"{k.removeprefix('faults_')} {v}" for k, v in report.items() if k.startswith("faults_"))
    cycle = report.get("bus_cycle_ms")
    timing = f"bus cycle {cycle:.1f} ms, " if isinstance(cycle, int | float) else ""
    return f"**Driver** {report.get('driver')}: {timing}faults {faults}"


def render_status(s: StatusInputs, limits: Thresholds) -> tuple[str, list[str]]:
    """-> (markdown, warnings)."""
    warnings = list(s.extra)
    if s.engaged is False:
        warnings.append(f"disengaged ({s.engage_reason}): the robot holds; press Engage to command it")
    if s.starting is not None:
        warnings.append(f"the mapper is not mapping yet ({s.starting}): the robot hand moves once it maps")
    elif s.stale:
        warnings.append("glove input is stale: the robot holds its last command")
    elif s.glove_hz < limits.min_glove_hz:
        warnings.append(f"glove rate {s.glove_hz:.0f} Hz is below {limits.min_glove_hz:g} Hz")
    if s.cycle_max_ms is not None and s.cycle_max_ms > limits.max_cycle_ms:
        warnings.append(f"mapper cycle took up to {s.cycle_max_ms:.2f} ms (> {limits.max_cycle_ms:g} ms)")
    if s.latency_ms is not None and not s.stale and s.latency_ms > limits.max_latency_ms:
        warnings.append(f"glove-to-command latency {s.latency_ms:.1f} ms (> {limits.max_latency_ms:g} ms)")
    if s.state_age_s is None:
        warnings.append("no robot state received yet on robot/state")
    elif s.state_age_s > limits.max_state_age_s:
        warnings.append(f"robot state is {s.state_age_s:.1f} s old: is the robot running?")
    if s.tracking_max_deg is not None and s.tracking_max_deg > limits.max_tracking_deg:
        warnings.append(f"robot tracking error {s.tracking_max_deg:.1f}° (> {limits.max_tracking_deg:g}°)")
    if s.driver.get("fault_active"):
        warnings.append(f"robot driver fault: {s.driver.get('fault')}")
    rejected, recent = sum(s.rejected.values()), sum(s.rejected_recent.values())
    if recent:
        streams: dict[str, list[str]] = {}
        for (stream, reason), n in s.rejected_recent.items():
            streams.setdefault(stream, []).append(f"{reason} {n}")
        warnings.append(f"rejected in the last {RECENT_S:g} s: "
                        + ", ".join(f"{k} ({', '.join(v)})" for k, v in streams.items()))  # fmt: skip

    glove = (
        "external" if s.glove_source is None else f"demo: {s.glove_source}" + (" (paused)" if s.glove_paused else "")
    )
    state = "never" if s.state_age_s is None else f"{1e3 * s.state_age_s:.0f} ms ago, {s.state_hz:.0f} Hz"
    reduction = "" if s.reduction is None else f" ({s.reduction:+.1f} % lower)"
    limiting = ""
    if s.held_back:
        joint, gap = max(s.held_back.items(), key=lambda item: item[1])
        limiting = f" · **velocity limit** holds back {_joints(len(s.held_back))}, up to {gap:.1f}° ({joint})"
    engagement = {None: "–", True: "🟢 **ENGAGED**", False: "🔴 **DISENGAGED**"}[s.engaged]
    lines = [
        f"{engagement} {s.engage_reason}",
        *([] if s.starting is None else [f"⏳ **Mapper not mapping yet**: {s.starting}"]),
        f"**Zenoh** {s.zid[:8]}, {s.peers} peer(s), {s.routers} router(s), `{s.endpoint}`",
        f"**Glove** {glove}: {s.glove_hz:.0f} Hz{' — **stale**' if s.stale else ''}, seq {_fmt(s.seq, 'd')}",
        *([] if s.camera is None else [s.camera]),
        f"**Mapper** {s.optimizer}: cycle {_fmt(s.cycle_ms, '.3f', ' ms')} (max {_fmt(s.cycle_max_ms, '.2f', ' ms')}),"
        f" latency {_fmt(s.latency_ms, '.2f', ' ms')}",
        f"**D** {_fmt(s.D, '.4f')}, k=1: {_fmt(s.D_k1, '.4f')}{reduction} · **weights** {s.weights}"
        + (
            ""
            if s.weights == "power"
            else f", weighted D {_fmt(s.D_weighted, '.4f')} (k=1: {_fmt(s.D_k1_weighted, '.4f')})"
        ),
        f"**Robot** {s.robot + ': ' if s.robot else ''}state {state}, tracking error max "
        f"{_fmt(s.tracking_max_deg, '.2f', '°')}{f' ({s.tracking_joint})' if s.tracking_joint else ''}" + limiting,
        *([] if not s.driver else [_driver_line(s.driver)]),
        f"**Counters** rejected {rejected} ({recent} in {RECENT_S:g} s), dropped {s.dropped} "
        f"({s.dropped_recent} in {RECENT_S:g} s), out of order {s.out_of_order}, "
        f"human angles clipped {s.clipped_human}",
        f"**Clients** {s.clients}" + (f" · recording {s.recording}" if s.recording else ""),
    ]
    body = "  \n".join(lines)
    if warnings:
        body += "\n\n" + "\n".join(f"- ⚠️ {w}" for w in warnings)
    else:
        body += "\n\n- ✅ all within bounds"
    return body, warnings
