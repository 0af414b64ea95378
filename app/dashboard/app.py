"""The dashboard: a viser server, the scene, the plots, the controls and the thread that updates them.

    dashboard = Dashboard(DashboardConfig(), mapper, session, glove=glove).start()
    print(dashboard.url)          # http://127.0.0.1:8080 (or the next free port, logged)
    ...
    dashboard.stop()

One thread of its own (`dashboard`) owns every scene and GUI handle: each tick (default 40 Hz) it
drains the mapper's cycles, reads the newest robot/state, poses the hands inside one
`server.atomic()`, shows the newest camera picture if one came (camera.py), and at lower rates
resends the plots (5 Hz), the status panel (4 Hz) and the trails (20 Hz). GUI callbacks only write
into thread-safe setters (see controls.py). The mapper keeps its own rate: the dashboard never runs
the mapper, and a slow tick is skipped, not caught up. Late clients get the current scene from
viser's own replay; each client's controls are built by this thread on the tick after it connects
(and dropped when it leaves), with the current state, locked until it enters the passcode when the
server has one (lock.py).
"""

from __future__ import annotations

import contextlib
import logging
import threading
import time
from collections import deque
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from app.dashboard.assets import DashboardError, Theme, load_theme
from app.dashboard.calibration import CalibrationConfig, CalibrationWizard
from app.dashboard.camera import CameraPanel
from app.dashboard.controls import Controls, ControlState, Shared
from app.dashboard.feed import Feed
from app.dashboard.files import RecordingFiles, UploadDir
from app.dashboard.lock import Passcode
from app.dashboard.plots import CYCLE_MS, PlotHistory, Plots, Row
from app.dashboard.recorder import Recorder
from app.dashboard.scene import HandScene, SceneFrame, ViewOptions
from app.dashboard.server import ServerConfig, start_server, url
from app.dashboard.status import StatusInputs, Thresholds, render_status
from app.glove.node import GloveNode
from app.mapping.mapper import MapperConfig
from app.mapping.node import Cycle
from app.mapping.normalization import Normalization, normalization
from app.mapping.remote import RemoteMapper
from app.mapping.weights import weights_shown
from app.transport.keys import Keys
from app.transport.ratelimit import RejectLog
from app.transport.session import Session
from app.validate import check_fields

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
    thresholds: Thresholds = field(default_factory=Thresholds)
    calibration: CalibrationConfig | None = None  # the Calibrate tab's glove (calibration.py); None: no tab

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
    scene_updates: int  # ticks that posed the scene with new data
    update_rate_hz: float  # scene updates per second over the last ~5 s
    tick_ms_median: float  # tick work time over the last ~5 s [ms]
    tick_ms_p99: float
    clients: int  # browser clients connected now


class Dashboard:
    """The dashboard of one hand: call start(), read url, call stop()."""

    def __init__(
        self,
        config: DashboardConfig,
        mapper: RemoteMapper,
        session: Session,
        keys: Keys | None = None,
        glove: GloveNode | None = None,
        theme: Theme | None = None,
    ) -> None:
        """mapper: the mapper as seen over Zenoh (its cycles and configuration); session: an open Zenoh
        session to read robot/state on; glove: the demo glove to control (None: external)."""
        self.robot = mapper.robot  # a D-H hand or a robot profile
        self.config = config
        self.mapper, self.session, self.glove = mapper, session, glove
        self.keys = keys or mapper.keys
        self.theme = theme or load_theme()
        self.recorder = Recorder(config.recordings, mapper.robot_joints, session, self.keys)
        self.calibration = None if config.calibration is None else CalibrationWizard(
            config.calibration, self.keys, mapper.human, config.recordings / "calibrations", session
        )  # fmt: skip
        self.shared = Shared(
            mapper=mapper,
            glove=glove,
            recorder=self.recorder,
            files=RecordingFiles(config.recordings),
            uploads=UploadDir(),
            state=ControlState(),
            defaults=mapper.mapper_config,
            passcode=Passcode(config.server.passcode),
            rejects=RejectLog(log, "dashboard controls"),
            calibration=self.calibration,
        )
        self.state = self.shared.state
        self.controls: dict[int, Controls] = {}  # client id -> its controls (the dashboard thread's)
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._norms: dict[str, Normalization] = {}
        self._server: Any = None
        self._ticks = 0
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
        try:
            self.scene = HandScene(
                server,
                self.mapper.human,
                self.robot,
                self.theme,
                trail_samples=max(3, round(cfg.trail_s * cfg.trail_rate_hz)),
            )
            panel = server.gui.add_panel()
            with panel.add_tab("Plots"):
                self.plots = Plots(server, self.theme, cfg.window_s, self.mapper.own_target)
            panel.dock_left()
            panel.set_width(430)
            self.camera = CameraPanel(server, self.keys)
            with server.gui.add_folder("Status"):
                self.status_md = server.gui.add_markdown("starting…")
            server.gui.main_panel.dock_right()
        except Exception:
            server.stop()
            raise
        capacity = int(cfg.window_s * cfg.scene_rate_hz * 1.5) + 16
        self.history = PlotHistory(capacity, len(self.mapper.robot_joints))
        self.feed = Feed(self.mapper, self.session, self.keys)
        self.feed.start()
        self.camera.start(self.session)
        if self.calibration is not None:
            self.calibration.start()
        self.mapper.add_listener(self.recorder.on_cycle)
        self._thread = threading.Thread(target=self._run, name="dashboard", daemon=True)
        self._thread.start()
        log.info("dashboard: serving %s", self.url)
        return self

    def stop(self, timeout: float = 3.0) -> None:
        """Stop the thread, finish a recording, stop serving. Idempotent."""
        self._stop.set()
        if self._thread is not None and self._thread is not threading.current_thread():
            self._thread.join(timeout)
        self._thread = None
        if self._server is None:
            return
        with contextlib.suppress(ValueError):  # not added
            self.mapper.remove_listener(self.recorder.on_cycle)
        self.feed.stop()
        self.camera.stop()
        if self.calibration is not None:
            self.calibration.stop()
        if self.recorder.recording:
            self.recorder.stop()
        self._server.stop()
        self._server = None
        self.shared.uploads.close()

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
            ticks, updates = self._ticks, self._updates
        span = recent[-1] - recent[0] if len(recent) > 1 else 0.0
        server = self._server
        return DashboardStats(
            ticks=ticks,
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

    def _loop(self) -> None:
        cfg = self.config
        period = 1.0 / cfg.scene_rate_hz
        plot_every = max(1, round(cfg.scene_rate_hz / cfg.plot_rate_hz))
        status_every = max(1, round(cfg.scene_rate_hz / cfg.status_rate_hz))
        slow_every = max(1, round(cfg.scene_rate_hz / cfg.trail_rate_hz))
        self._last_cycle: Cycle | None = None
        self._shown: tuple[Any, ...] | None = None
        self._view: ViewOptions | None = None
        self._state_letter: Any = None
        self._names: tuple[str, ...] = ()
        deadline = time.perf_counter()
        while not self._stop.is_set():
            t0 = time.perf_counter()
            n = self._ticks
            self._tick(n % slow_every == 0, n % plot_every == 0, n % status_every == 0)
            t1 = time.perf_counter()
            with self._lock:
                self._ticks += 1
                self._tick_ms.append(1e3 * (t1 - t0))
            deadline += period
            if t1 - deadline > period:  # more than a tick late: skip, do not burst
                deadline = t1 + period
            self._stop.wait(max(0.0, deadline - time.perf_counter()))

    def _norm(self, grouping: str) -> Normalization:
        norm = self._norms.get(grouping)
        if norm is None:
            norm = self._norms[grouping] = normalization(self.mapper.human, self.mapper.own_target, grouping)
        return norm

    def _tick(self, slow_tick: bool, plot_tick: bool, status_tick: bool) -> None:
        now = time.time()
        server = self._server
        cycles = self.feed.drain()
        self.recorder.flush()
        if cycles:
            self._last_cycle = cycles[-1]
        cycle = self._last_cycle
        letter = self.feed.latest_state()
        state_hz = self.feed.state_rate_hz()
        config = self.mapper.mapper_config
        view, finger = self.state.view()
        # ----------------------------------------------------------- history row
        track = None
        if letter is not None:
            err = letter.value.extra.get("tracking_error")
            if isinstance(err, list) and len(err) == len(self.mapper.robot_joints):
                track = np.degrees(np.abs(np.asarray(err, dtype=float)))
        row = Row(t=now, glove_hz=self.mapper.glove_rate_hz(), state_hz=state_hz)
        if cycles:
            r = cycles[-1].result
            row.D, row.D_k1, row.k = r.D_uniform, r.D_k1_uniform, r.k  # plain D: comparable whatever the weights
            row.lo, row.hi = np.array(cycles[-1].config.lo), np.array(cycles[-1].config.hi)
            row.cycle_ms = 1e3 * max(c.result.elapsed_s for c in cycles)
            row.latency_ms = 1e3 * max(c.latency_s for c in cycles)
        if track is not None:
            row.track_max_deg, row.track_rms_deg = float(track.max()), float(np.sqrt(np.mean(track**2)))
        self.history.append(row)
        # ----------------------------------------------------------- scene
        if cycle is not None:
            measured = None if letter is None else letter.value.position
            shown = (cycle.seq, id(cycle), None if letter is None else letter.number)
            if shown != self._shown or view != self._view:
                frame = SceneFrame(
                    theta_h=cycle.theta_h,
                    theta_cmd=cycle.command,
                    theta_opt=cycle.result.theta_r,
                    theta_meas=measured,
                    norm=self._norm(cycle.config.grouping),
                    human_rom=self.mapper.human.limits,
                )
                with server.atomic():
                    if view != self._view:
                        self.scene.apply_options(view)
                    self.scene.update(frame, slow_tick)
                self._view, self._shown = view, shown
                with self._lock:
                    self._updates += 1
                    self._update_times.append(time.perf_counter())
        elif view != self._view:
            with server.atomic():
                self.scene.apply_options(view)
            self._view = view
        # ----------------------------------------------------------- camera, plots, status, notices
        self.camera.update()
        if plot_tick:
            self.plots.update(self.history, now, finger)
        if status_tick:
            self._show_status(now, cycle, letter, track, state_hz)
        if plot_tick:
            self._names = tuple(self.shared.files.names())
        self._render_controls(config)

    def _render_controls(self, config: MapperConfig) -> None:
        """Build the controls of new clients, drop those of clients that left, render the others."""
        clients = self._server.get_clients()
        engagement = self.mapper.engagement()
        for client_id in [c for c in self.controls if c not in clients]:
            del self.controls[client_id]
            self.shared.passcode.forget(client_id)
        for client_id, client in clients.items():
            controls = self.controls.get(client_id)
            if controls is None:
                controls = self.controls[client_id] = Controls(client, self.shared)
            controls.render(config, self._names, engagement)

    def _show_status(
        self, now: float, cycle: Cycle | None, letter: Any, track: np.ndarray | None, state_hz: float
    ) -> None:
        counters = self.mapper.counters()
        glove_status = None if self.glove is None else self.glove.status()
        rows = self.history.window(now, self.config.window_s)
        info = self.session.info
        try:
            zid, peers, routers = str(info.zid()), len(info.peers_zid()), len(info.routers_zid())
        except Exception:  # a closing session
            zid, peers, routers = "closed", 0, 0
        recording = self.recorder.status()
        r = None if cycle is None else cycle.result
        joints = self.mapper.robot_joints
        engagement = self.mapper.engagement()
        camera, camera_warnings = self.camera.status(now)
        inputs = StatusInputs(
            zid=zid,
            peers=peers,
            routers=routers,
            endpoint=self.config.endpoint or self.keys.base,
            glove_hz=self.mapper.glove_rate_hz(),
            stale=self.mapper.stale,
            engaged=None if engagement is None else engagement.engaged,
            engage_reason="" if engagement is None else engagement.reason,
            glove_source=None if glove_status is None else glove_status.source,
            glove_paused=bool(glove_status and glove_status.paused),
            seq=None if cycle is None else cycle.seq,
            rejected={
                "glove": counters["glove"]["rejected"],
                "robot state": self.feed.robot_state.stats().rejected,
                "config": counters["config_rejected"],
                "metrics": self.mapper.rejected,
                "camera image": self.camera.pictures.stats().rejected,
            },
            dropped=counters["glove"]["dropped"],
            out_of_order=counters["out_of_order"],
            clipped_human=counters["clipped_human"],
            cycle_ms=None if r is None else 1e3 * r.elapsed_s,
            cycle_max_ms=float(rows[:, CYCLE_MS].max()) if len(rows) else None,
            latency_ms=None if cycle is None else 1e3 * cycle.latency_s,
            state_age_s=None if letter is None else max(0.0, now - letter.t_received),
            state_hz=state_hz,
            tracking_max_deg=None if track is None else float(track.max()),
            optimizer=self.mapper.mapper_config.optimizer,
            D=None if r is None else r.D_uniform,
            D_k1=None if r is None else r.D_k1_uniform,
            weights=weights_shown(self.mapper.mapper_config.weights, None if r is None else r.weights),
            D_weighted=None if r is None else r.D,
            D_k1_weighted=None if r is None else r.D_k1,
            reduction=self.plots.last_reduction,
            clients=len(self._server.get_clients()),
            recording=None if recording is None else f"{recording.path.name} ({recording.rows} rows)",
            extra=camera_warnings + ([] if self.mapper.connected or not self.mapper.heard else [
                f"no metrics from the mapper on {self.keys.mapper_metrics}: is its process (`handmap mapper`) "
                "running?"]),
            camera=camera,
            starting=self.mapper.starting(),
            robot=f"{self.robot.name}, {len(joints)} joints",
            tracking_joint="" if track is None else joints[int(np.argmax(track))],
        )  # fmt: skip
        text, _ = render_status(inputs, self.config.thresholds)
        if self.status_md.content != text:
            self.status_md.content = text
