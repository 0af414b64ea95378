"""The controls: mapping settings, demo glove, recording and view switches, as viser GUI inputs.

Threading rule (CONVENTIONS): the callbacks run on viser's thread pool and only write into
thread-safe setters: `RemoteMapper.update_config` (validated; a ConfigError is shown, nothing is
applied: the same path as the Zenoh config queryable), the glove node's `set_*` / `pause` /
`resume`, the recorder, and the lock-protected `ControlState` (view switches, notices) that the
dashboard thread reads on its next tick. They never touch scene handles.

Bounds: the "global" pair is the (lo, hi) most joints share; a joint whose pair differs is an
override. Moving a global slider changes every joint that is not overridden; "Apply override"
sets one joint; "Clear overrides" gives every joint the global pair.

Server-side assignments (`sync`, on the dashboard thread, when the configuration changed from
anywhere, e.g. a Zenoh put) also fire the callbacks, with `event.client` None: they are ignored.
"""

from __future__ import annotations

import logging
import tempfile
import threading
import time
from collections import Counter
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
import viser

from app.dashboard.assets import help_markdown
from app.dashboard.recorder import Recorder
from app.dashboard.scene import TRAIL_MODES, ViewOptions
from app.errors import ConfigError, HandmapError
from app.glove.motions import MOTIONS
from app.glove.node import GloveNode, replay_source
from app.joints import FINGERS, JOINT_NAMES, N_JOINTS
from app.mapping.mapper import OPTIMIZERS, REALTIME_OPTIMIZERS, MapperConfig
from app.mapping.normalization import GROUPINGS
from app.mapping.remote import RemoteMapper

log = logging.getLogger("app.dashboard")

LO_RANGE = (0.05, 2.0)  # global lower-bound slider [k]
HI_RANGE = (0.1, 3.0)  # global upper-bound slider [k]
BOUND_STEP = 0.05


def global_bounds(config: MapperConfig) -> tuple[float, float, list[int]]:
    """-> (lo, hi) most joints share, and the indices of the joints whose pair differs (overrides)."""
    pairs = list(zip(config.lo, config.hi, strict=True))
    (lo, hi), _ = Counter(pairs).most_common(1)[0]
    return lo, hi, [i for i, p in enumerate(pairs) if p != (lo, hi)]


def global_bound_change(config: MapperConfig, lo: float | None = None, hi: float | None = None) -> dict[str, Any]:
    """The changes that set the global lo and/or hi on every joint that is not overridden."""
    overrides = global_bounds(config)[2]
    new_lo, new_hi = list(config.lo), list(config.hi)
    for i in range(N_JOINTS):
        if i in overrides:
            continue
        if lo is not None:
            new_lo[i] = float(lo)
        if hi is not None:
            new_hi[i] = float(hi)
    return {"lo": new_lo, "hi": new_hi}


@dataclass(frozen=True)
class Notice:
    """The outcome of the last change in one area of the GUI."""

    text: str
    error: bool
    t: float  # time.time() [s]


class ControlState:
    """What the callbacks leave for the dashboard thread: view switches and notices. Thread-safe."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._view = ViewOptions()
        self._finger = "index"
        self._notices: dict[str, Notice] = {}
        self.version = 0  # bumps on every change (the dashboard re-renders when it moved)

    def view(self) -> tuple[ViewOptions, str]:
        with self._lock:
            return self._view, self._finger

    def set_view(self, **changes: Any) -> None:
        with self._lock:
            self._view = replace(self._view, **changes)
            self.version += 1

    def set_finger(self, finger: str) -> None:
        with self._lock:
            self._finger = finger
            self.version += 1

    def note(self, area: str, text: str, error: bool = False) -> None:
        with self._lock:
            self._notices[area] = Notice(text, error, time.time())
            self.version += 1
        (log.warning if error else log.info)("dashboard %s: %s", area, text)

    def notices(self) -> dict[str, Notice]:
        with self._lock:
            return dict(self._notices)


def notice_markdown(notice: Notice | None) -> str:
    """A notice as markdown: errors say 'not applied' in bold."""
    if notice is None:
        return ""
    return f"**⚠️ {notice.text}**" if notice.error else f"✅ {notice.text}"


class Controls:
    """Builds the GUI inputs in the current container and wires their callbacks."""

    def __init__(
        self,
        server: viser.ViserServer,
        mapper: RemoteMapper,
        glove: GloveNode | None,
        recorder: Recorder,
        state: ControlState,
        defaults: MapperConfig,
    ) -> None:
        self.server, self.mapper, self.glove, self.recorder, self.state = server, mapper, glove, recorder, state
        self.defaults = defaults
        gui = server.gui
        config = mapper.mapper_config
        g_lo, g_hi, _ = global_bounds(config)
        tabs = gui.add_tab_group()
        # ------------------------------------------------------------- mapping
        with tabs.add_tab("Mapping", viser.Icon.ADJUSTMENTS):
            self.mapping_notice = gui.add_markdown("")
            self.lo = gui.add_slider(
                "k lower bound", *LO_RANGE, BOUND_STEP, g_lo, hint="lower bound of every k (joints without an override)"
            )
            self.hi = gui.add_slider(
                "k upper bound", *HI_RANGE, BOUND_STEP, g_hi, hint="upper bound of every k (joints without an override)"
            )
            with gui.add_folder("Per-joint bounds", expand_by_default=False):
                self.joint = gui.add_dropdown("joint", JOINT_NAMES, initial_value="index_pip")
                self.joint_lo = gui.add_number("joint lo", g_lo, step=0.01)
                self.joint_hi = gui.add_number("joint hi", g_hi, step=0.01)
                self.apply_override = gui.add_button("Apply override")
                self.clear_overrides = gui.add_button("Clear overrides")
                self.overrides = gui.add_markdown("")
            self.eps = gui.add_number(
                "eps",
                config.eps,
                min=1e-4,
                max=0.5,
                step=0.001,
                hint="golden section stops when the bracket is narrower than this",
            )
            self.sweeps = gui.add_slider("sweeps", 1, 10, 1, config.sweeps, hint="coordinate-wise passes per cycle")
            self.optimizer = gui.add_dropdown("optimizer", REALTIME_OPTIMIZERS, initial_value=_realtime(config))
            self.grouping = gui.add_dropdown(
                "grouping",
                GROUPINGS,
                initial_value=config.grouping,
                hint="normalization bounds per point, per finger or per hand",
            )
            self.warm_start = gui.add_checkbox("warm start", config.warm_start, hint="start from the previous k*")
            with gui.add_folder("Offsets b [deg]", expand_by_default=False):
                self.offset_joint = gui.add_dropdown("offset joint", JOINT_NAMES, initial_value="thumb_abd")
                self.offset = gui.add_number("offset [deg]", 0.0, min=-90.0, max=90.0, step=0.5)
                self.apply_offset = gui.add_button("Apply offset")
                self.zero_offsets = gui.add_button("Zero all offsets")
                self.offsets = gui.add_markdown("")
            self.reset = gui.add_button("Reset mapping to defaults")
        # ------------------------------------------------------------- demo glove
        with tabs.add_tab("Demo", viser.Icon.HAND_STOP):
            self.demo_notice = gui.add_markdown("")
            if glove is None:
                gui.add_markdown(
                    "The glove is external (`handmap serve`): its motion, speed and replay "
                    "are controlled where it runs, e.g. `handmap glove --motion wave`."
                )
            else:
                status = glove.status()
                current = status.source if status.source in MOTIONS else MOTIONS[0]
                self.motion = gui.add_dropdown("motion", MOTIONS, initial_value=current)
                self.speed = gui.add_slider("speed", 0.1, 3.0, 0.1, status.speed, hint="source seconds per second")
                self.pause = gui.add_button_group("glove", ("Pause", "Resume"))
                self.replay_path = gui.add_text("CSV file", "", hint="trajectory CSV (t, 20 joints in degrees)")
                self.replay = gui.add_button("Replay file (loop)")
                self.upload = gui.add_upload_button("Upload CSV and replay", mime_type="text/csv")
        # ------------------------------------------------------------- record
        with tabs.add_tab("Record", viser.Icon.PLAYER_RECORD):
            self.record_notice = gui.add_markdown("")
            self.record_path = gui.add_text("record to", "", hint=f"empty: {recorder.directory}/handmap-<time>.csv")
            self.record = gui.add_button("Record", color="red")
            self.stop_record = gui.add_button("Stop and save")
        # ------------------------------------------------------------- view
        with tabs.add_tab("View", viser.Icon.EYE):
            v = ViewOptions()
            self.overlay = gui.add_checkbox("overlay hands", v.overlay)
            self.points = gui.add_checkbox("feature points", v.points)
            self.errors = gui.add_checkbox("error lines", v.errors)
            self.ghost = gui.add_checkbox("measured robot (ghost)", v.ghost)
            self.normalized = gui.add_checkbox("normalized view", v.normalized)
            self.trails = gui.add_dropdown("trails", TRAIL_MODES, initial_value=v.trails)
            self.finger = gui.add_dropdown("k plot finger", FINGERS, initial_value="index")
        with tabs.add_tab("Help", viser.Icon.HELP):
            gui.add_markdown(help_markdown())
        self._wire()
        self.sync(config)

    # ----------------------------------------------------------------- callbacks (viser thread pool)

    def _change(self, what: str, changes: dict[str, Any]) -> None:
        """Apply changes through the mapper's validated configuration; show the outcome."""
        try:
            self.mapper.update_config(changes)
        except ConfigError as e:
            self.state.note("mapping", f"{what}: not applied: {e}", error=True)
            return
        self.state.note("mapping", f"{what}: applied from the next cycle")

    def _wire(self) -> None:
        def user(event: Any) -> bool:
            return event.client is not None  # None: a server-side assignment (sync)

        @self.lo.on_update
        def _(event: Any) -> None:
            if user(event):
                self._change(
                    f"lower bound {self.lo.value:g}", global_bound_change(self.mapper.mapper_config, lo=self.lo.value)
                )

        @self.hi.on_update
        def _(event: Any) -> None:
            if user(event):
                self._change(
                    f"upper bound {self.hi.value:g}", global_bound_change(self.mapper.mapper_config, hi=self.hi.value)
                )

        @self.apply_override.on_click
        def _(event: Any) -> None:
            cfg = self.mapper.mapper_config
            i = JOINT_NAMES.index(self.joint.value)
            lo, hi = list(cfg.lo), list(cfg.hi)
            lo[i], hi[i] = float(self.joint_lo.value), float(self.joint_hi.value)
            self._change(f"{self.joint.value} bounds [{lo[i]:g}, {hi[i]:g}]", {"lo": lo, "hi": hi})

        @self.clear_overrides.on_click
        def _(event: Any) -> None:
            g_lo, g_hi, _ = global_bounds(self.mapper.mapper_config)
            self._change("clear overrides", {"lo": g_lo, "hi": g_hi})

        @self.eps.on_update
        def _(event: Any) -> None:
            if user(event):
                self._change(f"eps {self.eps.value:g}", {"eps": float(self.eps.value)})

        @self.sweeps.on_update
        def _(event: Any) -> None:
            if user(event):
                self._change(f"sweeps {self.sweeps.value}", {"sweeps": int(self.sweeps.value)})

        @self.optimizer.on_update
        def _(event: Any) -> None:
            if user(event):
                self._change(f"optimizer {self.optimizer.value}", {"optimizer": self.optimizer.value})

        @self.grouping.on_update
        def _(event: Any) -> None:
            if user(event):
                self._change(f"grouping {self.grouping.value}", {"grouping": self.grouping.value})

        @self.warm_start.on_update
        def _(event: Any) -> None:
            if user(event):
                self._change(f"warm start {self.warm_start.value}", {"warm_start": bool(self.warm_start.value)})

        @self.apply_offset.on_click
        def _(event: Any) -> None:
            offsets = list(self.mapper.mapper_config.offsets)
            i = JOINT_NAMES.index(self.offset_joint.value)
            offsets[i] = float(np.radians(self.offset.value))
            self._change(f"offset {self.offset_joint.value} {self.offset.value:g}°", {"offsets": offsets})

        @self.zero_offsets.on_click
        def _(event: Any) -> None:
            self._change("zero offsets", {"offsets": 0.0})

        @self.reset.on_click
        def _(event: Any) -> None:
            self._change("reset to defaults", self.defaults.to_dict())

        self._wire_demo(user)
        self._wire_record()
        self._wire_view(user)

    def _wire_demo(self, user: Any) -> None:
        glove = self.glove
        if glove is None:
            return

        @self.motion.on_update
        def _(event: Any) -> None:
            if user(event):
                self._glove("motion " + self.motion.value, lambda: glove.set_motion(self.motion.value))

        @self.speed.on_update
        def _(event: Any) -> None:
            if user(event):
                self._glove(f"speed {self.speed.value:g}", lambda: glove.set_speed(float(self.speed.value)))

        @self.pause.on_click
        def _(event: Any) -> None:
            paused = self.pause.value == "Pause"
            self._glove("paused" if paused else "resumed", lambda: glove.set_paused(paused))

        @self.replay.on_click
        def _(event: Any) -> None:
            path = self.replay_path.value.strip()
            if not path:
                self.state.note("demo", "replay: type the path of a trajectory CSV first", error=True)
                return
            self._glove(f"replaying {path} (loop)", lambda: glove.set_source(replay_source(path, loop=True)))

        @self.upload.on_upload
        def _(event: Any) -> None:
            file = self.upload.value
            target = Path(tempfile.mkdtemp(prefix="handmap-upload-")) / Path(file.name).name
            target.write_bytes(file.content)
            self._glove(f"replaying {file.name} (loop)", lambda: glove.set_source(replay_source(target, loop=True)))

    def _glove(self, what: str, action: Any) -> None:
        try:
            action()
        except HandmapError as e:
            self.state.note("demo", f"{what}: not done: {e}", error=True)
            return
        self.state.note("demo", what)

    def _wire_record(self) -> None:
        @self.record.on_click
        def _(event: Any) -> None:
            try:
                path = self.recorder.start(self.record_path.value.strip() or None)
            except HandmapError as e:
                self.state.note("record", str(e), error=True)
                return
            self.state.note("record", f"recording to {path}")

        @self.stop_record.on_click
        def _(event: Any) -> None:
            try:
                rec = self.recorder.stop()
            except HandmapError as e:
                self.state.note("record", str(e), error=True)
                return
            self.state.note(
                "record",
                f"saved {rec.rows} rows ({rec.seconds:.1f} s) to {rec.path}; "
                f"`handmap map {rec.path} -o robot.csv` and `handmap glove --replay {rec.path}` read it",
            )
            if event.client is not None:
                try:
                    event.client.send_file_download(rec.path.name, rec.path.read_bytes())
                except OSError as e:
                    log.warning("dashboard: cannot offer %s for download: %s", rec.path, e)

    def _wire_view(self, user: Any) -> None:
        for handle, field_name in (
            (self.overlay, "overlay"),
            (self.points, "points"),
            (self.errors, "errors"),
            (self.ghost, "ghost"),
            (self.normalized, "normalized"),
            (self.trails, "trails"),
        ):

            def callback(event: Any, handle: Any = handle, field_name: str = field_name) -> None:
                if user(event):
                    self.state.set_view(**{field_name: handle.value})

            handle.on_update(callback)

        @self.finger.on_update
        def _(event: Any) -> None:
            if user(event):
                self.state.set_finger(self.finger.value)

    # ----------------------------------------------------------------- dashboard thread

    def sync(self, config: MapperConfig) -> None:
        """Show an accepted configuration in the inputs (the dashboard thread, when it changed)."""
        g_lo, g_hi, overrides = global_bounds(config)
        _show(self.lo, g_lo)
        _show(self.hi, g_hi)
        _show(self.eps, config.eps)
        _show(self.sweeps, config.sweeps)
        if config.optimizer in REALTIME_OPTIMIZERS:
            _show(self.optimizer, config.optimizer)
        _show(self.grouping, config.grouping)
        _show(self.warm_start, config.warm_start)
        self.overrides.content = (
            "overrides: " + ", ".join(f"{JOINT_NAMES[i]} [{config.lo[i]:g}, {config.hi[i]:g}]" for i in overrides)
            if overrides
            else f"no overrides: every joint in [{g_lo:g}, {g_hi:g}]"
        )
        nonzero = [i for i, b in enumerate(config.offsets) if b != 0.0]
        self.offsets.content = (
            ", ".join(f"{JOINT_NAMES[i]} {np.degrees(config.offsets[i]):+.1f}°" for i in nonzero)
            if nonzero
            else "all offsets 0"
        )

    def show_notices(self, notices: dict[str, Notice]) -> None:
        """Render the notices in their tabs (the dashboard thread)."""
        for area, handle in (
            ("mapping", self.mapping_notice),
            ("demo", self.demo_notice),
            ("record", self.record_notice),
        ):
            text = notice_markdown(notices.get(area))
            if handle.content != text:
                handle.content = text


def _show(handle: Any, value: Any) -> None:
    """Assign an input's value from the server (viser's typed property has no setter for mypy)."""
    handle.value = value


def _realtime(config: MapperConfig) -> str:
    """The optimizer to show in the dropdown (the real-time ones; exhaustive shows as golden)."""
    if config.optimizer not in OPTIMIZERS or config.optimizer not in REALTIME_OPTIMIZERS:
        return "golden"
    return config.optimizer
