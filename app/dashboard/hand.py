"""One hand on the dashboard: its scene pair, feed, plot history, plots, status, recorder and controls.

The dashboard (app.py) shows one or two hands on one viser server; each is a `HandView`, driven by
the one dashboard thread (`tick`), so two hands cost two ticks' worth of work in one thread and
no new threading. A hand's parts only see that hand: its mapper (as `RemoteMapper`, over its
own keys), its robot/state and camera picture, its demo glove, its recorder, its view switches and
the k-plot finger (`ControlState`). What the hands share comes from the dashboard: the server,
the Zenoh session, the theme, the recordings directory and uploads, the passcode and the log of
refused changes (`Common`).

With one hand everything looks as it always did (no labels, no per-hand titles). With two, each
part carries the hand's label: the scene pair's title ("left hand"), the plots tab, the status
and camera folders, and every client's controls of the hand in a folder of its own ("Left hand"),
so a slider acts on that hand's mapper only.
"""

from __future__ import annotations

import contextlib
import logging
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from app.dashboard.assets import Theme
from app.dashboard.calibration import CalibrationConfig, CalibrationWizard
from app.dashboard.camera import CameraPanel
from app.dashboard.controls import AFTER_CONTROLS_ORDER, Controls, ControlState, Shared
from app.dashboard.feed import Feed, joint_gaps
from app.dashboard.files import RecordingFiles, UploadDir
from app.dashboard.lock import Passcode
from app.dashboard.plots import CYCLE_MS, PlotHistory, Plots, Row
from app.dashboard.recorder import Recorder, recording_text
from app.dashboard.scene import HandScene, SceneFrame, ViewOptions
from app.dashboard.status import HELD_BACK_DEG, RecentCounts, StatusInputs, Thresholds, driver_fields, render_status
from app.dashboard.task import TaskView
from app.errors import HandmapError
from app.glove.node import GloveNode
from app.mapping.node import Cycle
from app.mapping.normalization import Normalization, normalization
from app.mapping.remote import RemoteMapper
from app.mapping.weights import weights_shown
from app.ros2.participant import RosConfig
from app.transport.codec import JointMessage
from app.transport.keys import Keys
from app.transport.ratelimit import RejectLog
from app.transport.session import Session

DROPPED = ("glove", "dropped")  # the glove samples superseded before the mapper took them, among the counts
log = logging.getLogger("app.dashboard")


@dataclass(frozen=True)
class HandSource:
    """One hand the dashboard shows: its mapper as seen over Zenoh, its keys, its demo glove (None: external)."""

    mapper: RemoteMapper
    keys: Keys
    glove: GloveNode | None = None
    ros2: RosConfig | None = None  # the hand's ROS 2 topics (--ros2), where Record takes its streams from


@dataclass(frozen=True)
class Common:
    """What the hands of one dashboard share."""

    server: Any  # the viser server
    session: Session  # the Zenoh session robot/state and camera pictures are read on
    theme: Theme
    files: RecordingFiles  # the recordings directory, offered for replay by name
    uploads: UploadDir
    passcode: Passcode
    rejects: RejectLog  # refused control changes, over all clients and hands
    window_s: float  # plot window [s]
    thresholds: Thresholds
    endpoint: str  # the Zenoh endpoint the status panel shows ("": the hand's key base)
    calibration: CalibrationConfig | None  # the Calibrate tab's glove (None: no tab); each hand its own wizard
    mappers: tuple[RemoteMapper, ...] = ()  # every hand's mapper, in slot order (what "Disengage all" stops)
    faults: Callable[[], str] = str  # the dashboard thread's fault warning, "" while no tick has failed


class HandView:
    """One hand's scene pair, plots, status, recorder and per-client controls (the dashboard thread's)."""

    def __init__(self, source: HandSource, common: Common, label: str = "", slot: int = 0) -> None:
        """label: the hand's name on the page ("": the only hand); slot: the hand's place in every client,
        0 first (its controls come with the passcode box, when there is one, and the disengage shortcut)."""
        self.mapper, self.keys, self.glove = source.mapper, source.keys, source.glove
        self.common, self.label, self.slot = common, label, slot
        self.robot = self.mapper.robot  # a D-H hand or a robot profile
        self.recorder = Recorder(
            common.files.directory, self.mapper.robot_joints, common.session, self.keys, source.ros2,
            dataset=(self.robot, common.endpoint, lambda: self.task is not None),
        )  # fmt: skip
        self.calibration = None if common.calibration is None else CalibrationWizard(
            common.calibration, self.keys, self.mapper.human, common.files.directory / "calibrations", common.session
        )  # fmt: skip
        self.shared = Shared(
            mapper=self.mapper,
            glove=self.glove,
            recorder=self.recorder,
            files=common.files,
            uploads=common.uploads,
            state=ControlState(),
            defaults=self.mapper.mapper_config,
            passcode=common.passcode,
            rejects=common.rejects,
            calibration=self.calibration,
            all_mappers=common.mappers,
        )
        self.state = self.shared.state
        self.controls: dict[int, Controls] = {}  # client id -> its controls of this hand
        self._norms: dict[str, Normalization] = {}
        self._last_cycle: Cycle | None = None
        self._shown: tuple[Any, ...] | None = None  # what the scene shows: (cycle seq, cycle id, state number)
        self._view: ViewOptions | None = None
        self._recent = RecentCounts()  # the counters' growth over the last RECENT_S, for the status panel
        self.task: TaskView | None = None  # the task scene's view, once robot/state carries a task
        self._task_shown = -1  # the number of the robot/state the task view shows
        self._task_log = RejectLog(log, f"{self.keys.robot_state} (task fields)")
        self.root, self.offset = "", np.zeros(3)  # the hand pair's scene path and place [m] (build_scene)

    def titled(self, name: str) -> str:
        """`name`, or with two hands `name: left hand` (the tabs and folders of this hand)."""
        return f"{name}: {self.label}" if self.label else name

    # ----------------------------------------------------------------- building (dashboard start)

    def build_scene(self, trail_samples: int, offset: np.ndarray) -> None:
        """The hand pair at offset (3,) [m], under /<side> with two hands (the top of the scene with one)."""
        self.root = root = f"/{self.keys.hand}" if self.label else ""
        self.offset = offset
        self.scene = HandScene(
            self.common.server,
            self.mapper.human,
            self.robot,
            self.common.theme,
            trail_samples=trail_samples,
            root=root,
            offset=offset,
            title=self.label,
        )

    def build_plots(self) -> None:
        """The plots, in the current GUI container (the hand's tab)."""
        self.plots = Plots(self.common.server, self.common.theme, self.common.window_s, self.mapper.own_target)

    def build_status(self) -> None:
        """The camera panel and the status folder, in the main panel below every control (their changing
        height never moves a button)."""
        gui = self.common.server.gui
        order = AFTER_CONTROLS_ORDER + 2 * self.slot
        self.camera = CameraPanel(self.common.server, self.keys, self.titled("Camera"), order=order)
        with gui.add_folder(self.titled("Status"), order=order + 1):
            self.status_md = gui.add_markdown("starting…")

    def start(self, capacity: int) -> None:
        """Start reading: capacity rows of plot history, the feed, the camera, the recorder's cycles."""
        self.history = PlotHistory(capacity, len(self.mapper.robot_joints))
        self.feed = Feed(self.mapper, self.common.session, self.keys)
        self.feed.start()
        self.camera.start(self.common.session)
        if self.calibration is not None:
            self.calibration.start()
        self.mapper.add_listener(self.recorder.on_cycle)

    def stop(self) -> None:
        """Stop reading; finish a recording."""
        with contextlib.suppress(ValueError):  # not added
            self.mapper.remove_listener(self.recorder.on_cycle)
        self.feed.stop()
        self.camera.stop()
        if self.calibration is not None:
            self.calibration.stop()
        if self.recorder.recording:
            self.recorder.stop()

    def _norm(self, grouping: str) -> Normalization:
        norm = self._norms.get(grouping)
        if norm is None:
            norm = self._norms[grouping] = normalization(self.mapper.human, self.mapper.own_target, grouping)
        return norm

    # ----------------------------------------------------------------- per tick (dashboard thread)

    def tick(
        self, now: float, slow_tick: bool, plot_tick: bool, status_tick: bool, names: tuple[str, ...], clients: dict
    ) -> bool:
        """One dashboard tick of this hand: history row, scene, camera, plots, status, controls.
        names: the recordings offered for replay; clients: viser's clients by id. True if the scene
        was posed with new data."""
        server = self.common.server
        cycles = self.feed.drain()
        self.recorder.flush()
        if cycles:
            self._last_cycle = cycles[-1]
        cycle = self._last_cycle
        letter = self.feed.latest_state()
        state_hz = self.feed.state_rate_hz()
        view, finger = self.state.view()
        # ----------------------------------------------------------- history row
        track, held = (None, None) if letter is None else joint_gaps(letter.value)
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
        posed = False
        if cycle is not None:
            measured = None if letter is None else letter.value.position
            shown = (cycle.seq, id(cycle), None if letter is None else letter.number)
            if shown != self._shown or view != self._view:
                frame = SceneFrame(
                    theta_h=cycle.theta_h,
                    theta_cmd=cycle.command,
                    commanded=cycle.commanded,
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
                posed = True
        elif view != self._view:
            with server.atomic():
                self.scene.apply_options(view)
            self._view = view
        if letter is not None and "task" in letter.value.extra and letter.number != self._task_shown:
            self._show_task(letter.value)
            self._task_shown = letter.number
        # ----------------------------------------------------------- camera, plots, status, controls
        self.camera.update()
        if plot_tick:
            self.plots.update(self.history, now, finger)
        if status_tick:
            self._show_status(now, cycle, letter, (track, held), state_hz, len(clients))
        self._render_controls(clients, names)
        return posed

    def _show_task(self, state: JointMessage) -> None:
        """The task view (task.py), built from the first robot/state with a task; a state whose task
        fields do not make sense (an external robot's) is counted and logged, the view stays as it was."""
        try:
            if self.task is None or self.task.task.name != state.extra["task"]:
                if self.task is not None:
                    self.task.remove()
                self.task = TaskView(self.common.server, self.robot, self.common.theme, state.extra["task"],
                                     self.keys, self.common.session, self.common.passcode, self.root, self.offset,
                                     self.titled("Task"), AFTER_CONTROLS_ORDER + 2 * self.slot - 0.5)  # fmt: skip
            with self.common.server.atomic():
                self.task.update(state.extra, state.position)
        except (KeyError, TypeError, ValueError, HandmapError) as e:
            self._task_log.note("bad_task_fields", f"{type(e).__name__}: {e}")

    def _render_controls(self, clients: dict, names: tuple[str, ...]) -> None:
        """Build this hand's controls of new clients, drop those of clients that left, render the others."""
        config, engagement = self.mapper.mapper_config, self.mapper.engagement()
        for client_id in [c for c in self.controls if c not in clients]:
            del self.controls[client_id]
        for client_id, client in clients.items():
            controls = self.controls.get(client_id)
            if controls is None:
                title = self.label.capitalize()
                controls = self.controls[client_id] = Controls(client, self.shared, title, slot=self.slot)
            controls.render(config, names, engagement)

    def _show_status(
        self,
        now: float,
        cycle: Cycle | None,
        letter: Any,
        gaps: tuple[np.ndarray | None, np.ndarray | None],
        state_hz: float,
        clients: int,
    ) -> None:
        """gaps: joint_gaps of the newest robot state, (n,) [deg] or None each."""
        mapper = self.mapper
        track, held = gaps
        counters = mapper.counters()
        glove_status = None if self.glove is None else self.glove.status()
        rows = self.history.window(now, self.common.window_s)
        info = self.common.session.info
        try:
            zid, peers, routers = str(info.zid()), len(info.peers_zid()), len(info.routers_zid())
        except Exception:  # a closing session
            zid, peers, routers = "closed", 0, 0
        recording = self.recorder.status()
        r = None if cycle is None else cycle.result
        joints = mapper.robot_joints
        engagement = mapper.engagement()
        camera, camera_warnings = self.camera.status(now)
        fault = self.common.faults()
        totals = {
            **{("glove", reason): n for reason, n in counters["glove"].get("rejected_by_reason", {}).items()},
            **{("robot state", reason): n for reason, n in self.feed.robot_state.stats().rejected_by_reason.items()},
            **{("camera image", reason): n for reason, n in self.camera.pictures.stats().rejected_by_reason.items()},
            ("config", "refused"): counters["config_rejected"],
            ("metrics", "not a metrics message"): mapper.rejected,
        }
        recent = self._recent.update(now, {**totals, DROPPED: counters["glove"]["dropped"]})
        by_stream: Counter[str] = Counter()
        for (stream, _), n in totals.items():
            by_stream[stream] += n
        inputs = StatusInputs(
            zid=zid,
            peers=peers,
            routers=routers,
            endpoint=self.common.endpoint or self.keys.base,
            glove_hz=mapper.glove_rate_hz(),
            stale=mapper.stale,
            engaged=None if engagement is None else engagement.engaged,
            engage_reason="" if engagement is None else engagement.reason,
            glove_source=None if glove_status is None else glove_status.source,
            glove_paused=bool(glove_status and glove_status.paused),
            seq=None if cycle is None else cycle.seq,
            rejected=dict(by_stream),
            rejected_recent={key: n for key, n in recent.items() if key != DROPPED},
            dropped=counters["glove"]["dropped"],
            dropped_recent=recent.get(DROPPED, 0),
            out_of_order=counters["out_of_order"],
            clipped_human=counters["clipped_human"],
            cycle_ms=None if r is None else 1e3 * r.elapsed_s,
            cycle_max_ms=float(rows[:, CYCLE_MS].max()) if len(rows) else None,
            latency_ms=None if cycle is None else 1e3 * cycle.latency_s,
            state_age_s=None if letter is None else max(0.0, now - letter.t_received),
            state_hz=state_hz,
            tracking_max_deg=None if track is None else float(track.max()),
            optimizer=mapper.mapper_config.optimizer,
            D=None if r is None else r.D_uniform,
            D_k1=None if r is None else r.D_k1_uniform,
            weights=weights_shown(mapper.mapper_config.weights, None if r is None else r.weights),
            D_weighted=None if r is None else r.D,
            D_k1_weighted=None if r is None else r.D_k1,
            reduction=self.plots.last_reduction,
            clients=clients,
            recording=None if recording is None else recording_text(recording),
            extra=([fault] if fault else []) + camera_warnings + ([] if mapper.connected or not mapper.heard else [
                f"no metrics from the mapper on {self.keys.mapper_metrics}: is its process (`handmap mapper`) "
                "running?"]),
            camera=camera,
            starting=mapper.starting(),
            robot=f"{self.robot.name}, {len(joints)} joints",
            tracking_joint="" if track is None else joints[int(np.argmax(track))],
            held_back={} if held is None else {joints[i]: float(held[i]) for i in np.flatnonzero(held > HELD_BACK_DEG)},
            driver={} if letter is None else driver_fields(letter.value.extra),
        )  # fmt: skip
        text, _ = render_status(inputs, self.common.thresholds)
        if self.status_md.content != text:
            self.status_md.content = text
