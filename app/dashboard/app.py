"""The dashboard: a viser server, the scene, the plots, the controls and the thread that updates them.

    dashboard = Dashboard(DashboardConfig(), session, [HandSource(mapper, mapper.keys, glove)]).start()
    print(dashboard.url)          # http://127.0.0.1:8080 (or the next free port, logged)
    ...
    dashboard.stop()

One thread of its own (`dashboard`) owns every scene and GUI handle: each tick (default 40 Hz) it
ticks each hand (hand.py: one or two, each with its own mapper, scene pair, plots, status and
controls): drains the hand's mapper cycles, reads its newest robot/state, poses its pair inside one
`server.atomic()`, shows the newest camera picture if one came (camera.py), and at lower rates
resends the plots (5 Hz), the status panel (4 Hz) and the trails (20 Hz). GUI callbacks only write
into thread-safe setters (see controls.py). The mapper keeps its own rate: the dashboard never runs
the mapper, and a slow tick is skipped, not caught up. Late clients get the current scene from
viser's own replay; each client's controls are built by this thread on the tick after it connects
(and dropped when it leaves), with the current state, locked until it enters the passcode when the
server has one (lock.py).
"""

from __future__ import annotations

import logging
import math
import threading
import time
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from app.dashboard.assets import DashboardError, Theme, load_theme
from app.dashboard.calibration import CalibrationConfig
from app.dashboard.files import RecordingFiles, UploadDir
from app.dashboard.hand import Common, HandSource, HandView
from app.dashboard.lock import Passcode
from app.dashboard.scene import pair_offsets, stage
from app.dashboard.server import ServerConfig, start_server, url
from app.dashboard.status import Thresholds
from app.transport.ratelimit import RejectLog
from app.transport.session import Session
from app.validate import check_fields

FAULT_LOG_S = 10.0  # [s] at most one traceback of a failed tick per this interval

log = logging.getLogger("app.dashboard")


@dataclass(frozen=True)
class DashboardConfig:
    """How the dashboard serves and how often it updates."""

    server: ServerConfig = field(default_factory=ServerConfig)  # host and port
    scene_rate_hz: float = 40.0  # scene updates per second (30 or more with margin for a slow tick)
    plot_rate_hz: float = 5.0  # plot data resends per second
    status_rate_hz: float = 4.0  # status panel refreshes per second
    trail_rate_hz: float = 20.0  # trail samples and measured-robot (ghost) poses per second
    trail_s: float = 2.0  # trail length [s]
    window_s: float = 20.0  # plot window [s] (10-30 s makes sense)
    recordings: Path = Path("recordings")  # where Record saves, and the recordings (CSV, MCAP) offered for replay
    endpoint: str = ""  # the Zenoh endpoint to show in the status panel
    calibration: CalibrationConfig | None = None  # the Calibrate tab's glove (calibration.py); None: no tab
    thresholds: Thresholds = field(default_factory=Thresholds)

    def __post_init__(self) -> None:
        check_fields(self, DashboardError, may_be_empty=("endpoint",))
        for name in ("scene_rate_hz", "plot_rate_hz", "status_rate_hz", "trail_rate_hz"):
            value = getattr(self, name)
            if not 0 < value <= 240:
                raise DashboardError(f"{name}: expected 0 < rate <= 240 Hz, got {value}")
        if not 1.0 <= self.window_s <= 120.0:
            raise DashboardError(f"window_s: expected 1..120 s (10-30 s reads best), got {self.window_s}")
        if not 0.2 <= self.trail_s <= 30.0:
            raise DashboardError(f"trail_s: expected 0.2..30 s, got {self.trail_s}")


@dataclass(frozen=True)
class DashboardStats:
    """How the dashboard thread keeps up (for benchmarks and the status line)."""

    ticks: int  # ticks since start
    failed_ticks: int  # ticks that raised: a bug (logged with its traceback, shown on the page; the thread went on)
    scene_updates: int  # ticks that posed the scene with new data
    update_rate_hz: float  # scene updates per second over the last ~5 s
    tick_ms_median: float  # tick work time over the last ~5 s [ms]
    tick_ms_p99: float
    clients: int  # browser clients connected now


class Dashboard:
    """The dashboard of one or two hands: call start(), read url, call stop()."""

    def __init__(
        self, config: DashboardConfig, session: Session, hands: Sequence[HandSource], theme: Theme | None = None
    ) -> None:
        """session: an open Zenoh session to read robot/state on; hands: one or two hands of different
        sides (shown the left one first, on the left)."""
        sides = [h.keys.hand for h in hands]
        if not 1 <= len(hands) <= 2 or len(set(sides)) != len(sides):
            raise DashboardError(f"the dashboard shows one hand or two of different sides, got {sides or 'none'}")
        self.config, self.session = config, session
        self.sources = tuple(sorted(hands, key=lambda h: h.keys.hand != "left"))
        self.theme = theme or load_theme()
        self.files = RecordingFiles(config.recordings)
        self.uploads = UploadDir()
        self.passcode = Passcode(config.server.passcode)
        self.hands: tuple[HandView, ...] = ()  # built by start(), in the order of `sources`
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._server: Any = None
        self._clients: set[int] = set()
        self._names: tuple[str, ...] = ()
        self._ticks = 0
        self._failed_ticks = 0
        self._last_fault = ""  # the newest failed tick's exception
        self._fault_logged = -math.inf  # time.monotonic() of the last traceback logged
        self._updates = 0
        self._update_times: deque[float] = deque(maxlen=1024)
        self._tick_ms: deque[float] = deque(maxlen=256)
        self._lock = threading.Lock()

    # ----------------------------------------------------------------- lifecycle

    def start(self) -> Dashboard:
        """Serve the page, build the scene and GUI, start the update thread; returns self."""
        if self._thread is not None:
            raise DashboardError("the dashboard is already started")
        cfg = self.config
        server = self._server = start_server(cfg.server, self.theme)
        common = Common(
            server=server,
            session=self.session,
            theme=self.theme,
            files=self.files,
            uploads=self.uploads,
            passcode=self.passcode,
            rejects=RejectLog(log, "dashboard controls"),
            window_s=cfg.window_s,
            thresholds=cfg.thresholds,
            endpoint=cfg.endpoint,
            calibration=cfg.calibration,
            mappers=tuple(source.mapper for source in self.sources),
            faults=self.fault_warning,
        )
        two = len(self.sources) > 1
        self.hands = tuple(
            HandView(source, common, f"{source.keys.hand} hand" if two else "", slot=i)
            for i, source in enumerate(self.sources)
        )
        try:
            stage(server, self.theme, len(self.hands))
            trail_samples = max(3, round(cfg.trail_s * cfg.trail_rate_hz))
            for hand, offset in zip(self.hands, pair_offsets(len(self.hands)), strict=True):
                hand.build_scene(trail_samples, offset)
            panel = server.gui.add_panel()
            for hand in self.hands:
                with panel.add_tab(hand.titled("Plots")):
                    hand.build_plots()
            panel.dock_left()
            panel.set_width(430)
            if two:  # both pairs need the width: the plots start as tabs at the left edge, a click opens them
                panel.minimize()
            for hand in self.hands:
                hand.build_status()
            server.gui.main_panel.dock_right()
        except Exception:
            server.stop()
            raise
        capacity = int(cfg.window_s * cfg.scene_rate_hz * 1.5) + 16
        for hand in self.hands:
            hand.start(capacity)
        self._thread = threading.Thread(target=self._run, name="dashboard", daemon=True)
        self._thread.start()
        log.info("dashboard: serving %s", self.url)
        return self

    def stop(self, timeout: float = 3.0) -> None:
        """Stop the thread, finish recordings, stop serving. Idempotent."""
        self._stop.set()
        if self._thread is not None and self._thread is not threading.current_thread():
            self._thread.join(timeout)
        self._thread = None
        if self._server is None:
            return
        for hand in self.hands:
            hand.stop()
        self._server.stop()
        self._server = None
        self.uploads.close()

    def __enter__(self) -> Dashboard:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()

    @property
    def server(self) -> Any:
        """The viser server (None when stopped)."""
        return self._server

    @property
    def url(self) -> str:
        """The address the page is served on."""
        if self._server is None:
            raise DashboardError("the dashboard is not running; call start() first")
        return url(self._server)

    def stats(self) -> DashboardStats:
        """Update rate and tick times over the last ~5 s (any thread)."""
        now = time.perf_counter()
        with self._lock:
            recent = [t for t in self._update_times if now - t <= 5.0]
            tick_ms = np.array(self._tick_ms) if self._tick_ms else np.zeros(1)
            ticks, updates, failed = self._ticks, self._updates, self._failed_ticks
        span = recent[-1] - recent[0] if len(recent) > 1 else 0.0
        server = self._server
        return DashboardStats(
            ticks=ticks,
            failed_ticks=failed,
            scene_updates=updates,
            update_rate_hz=(len(recent) - 1) / span if span > 0 else 0.0,
            tick_ms_median=float(np.median(tick_ms)),
            tick_ms_p99=float(np.percentile(tick_ms, 99)),
            clients=0 if server is None else len(server.get_clients()),
        )

    # ----------------------------------------------------------------- the thread

    def _run(self) -> None:
        try:
            self._loop()
        except Exception:
            log.exception("dashboard: the update thread failed; the page no longer updates")

    def fault_warning(self) -> str:
        """The status panel's line about failed ticks, "" while none failed (any thread)."""
        with self._lock:
            failed, fault = self._failed_ticks, self._last_fault
        if not failed:
            return ""
        return (f"dashboard fault: {failed} update{'s' if failed > 1 else ''} failed (last: {fault}): the page may "
                "show old data; a bug in handmap, please report it with the dashboard's log")  # fmt: skip

    def _tick_guarded(self, slow_tick: bool, plot_tick: bool, status_tick: bool) -> None:
        """One tick. A tick that raises is a bug: it is counted, logged with its traceback (at most every
        FAULT_LOG_S), named on every page's status panel and in the stats, and the next tick goes on (a
        page that stopped updating would hide a robot that still moves)."""
        try:
            self._tick(slow_tick, plot_tick, status_tick)
        except Exception as e:
            now = time.monotonic()
            with self._lock:
                self._failed_ticks += 1
                self._last_fault = f"{type(e).__name__}: {e}"[:200]
                due, failed = now - self._fault_logged >= FAULT_LOG_S, self._failed_ticks
                if due:
                    self._fault_logged = now
            if due:
                log.exception("dashboard: an update failed (%d so far); the next one sends the page's state again",
                              failed)  # fmt: skip

    def _loop(self) -> None:
        cfg = self.config
        period = 1.0 / cfg.scene_rate_hz
        plot_every = max(1, round(cfg.scene_rate_hz / cfg.plot_rate_hz))
        status_every = max(1, round(cfg.scene_rate_hz / cfg.status_rate_hz))
        slow_every = max(1, round(cfg.scene_rate_hz / cfg.trail_rate_hz))
        deadline = time.perf_counter()
        while not self._stop.is_set():
            t0 = time.perf_counter()
            n = self._ticks
            self._tick_guarded(n % slow_every == 0, n % plot_every == 0, n % status_every == 0)
            t1 = time.perf_counter()
            with self._lock:
                self._ticks += 1
                self._tick_ms.append(1e3 * (t1 - t0))
            deadline += period
            if t1 - deadline > period:  # more than a tick late: skip, do not burst
                deadline = t1 + period
            self._stop.wait(max(0.0, deadline - time.perf_counter()))

    def _tick(self, slow_tick: bool, plot_tick: bool, status_tick: bool) -> None:
        now = time.time()
        clients = self._server.get_clients()
        for client_id in self._clients - set(clients):
            self.passcode.forget(client_id)  # a client that left: its unlock goes with it
        self._clients = set(clients)
        if plot_tick:
            self._names = tuple(self.files.names())
        posed = False
        for hand in self.hands:
            posed = hand.tick(now, slow_tick, plot_tick, status_tick, self._names, clients) or posed
        if posed:
            with self._lock:
                self._updates += 1
                self._update_times.append(time.perf_counter())
