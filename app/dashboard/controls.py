"""The controls: engage / disengage, mapping settings, demo glove, recording and view switches, as
viser GUI inputs.

Every browser client gets its own set (`Controls`, built on the dashboard thread when the client
connects), so that each one can be locked on its own (lock.py): off localhost, a client changes
nothing until it has entered the passcode. What they control is shared: one mapper configuration,
one glove, one recorder, one view of the scene; a change from one client (or over Zenoh) shows
up in every client's inputs. With two hands every client has one `Controls` per hand, each in a
folder of its own (`title`) acting on that hand's `Shared` only; the passcode box is built once,
above them (`unlock`), and unlocks the client for both.

Threading rule (app/ARCHITECTURE.md, "Threads"): the callbacks run on viser's thread pool and only write into
thread-safe setters: `RemoteMapper.update_config` (validated; a ConfigError is shown, nothing is
applied: the same path as the Zenoh config queryable), `RemoteMapper.set_engaged` (the mapper's
`mapper/engage` queryable), the glove node's `set_*` / `pause` /
`resume`, the recorder, the lock-protected `ControlState` (view switches) and the client's
`Notices`, which the dashboard thread renders (`Controls.render`). They never touch scene handles.

Files: no path crosses the websocket. Record writes <recordings>/handmap-<time>.mcap, or .csv as the
format dropdown beside it says (the browser that stops it gets the file as a download), or a LeRobot
dataset folder <recordings>/handmap-<time>/ (not downloaded: a folder to train from); replay takes
a name from the list of recordings (CSV and MCAP) in the recordings directory, re-checked on the
server (files.py), or an upload.

Bounds and offsets are per robot command joint, named as the robot names them (the canonical 20
for a D-H hand, a robot profile's URDF joints, whose own k bounds and offsets they override: the
mapper's configuration holds one value per command joint); the per-joint dropdowns offer the joints
the mapper drives (a held joint, e.g. the Shadow hand's wrist, has no k). The "global" pair is the
(lo, hi) most joints share; a joint whose pair differs is an override. Moving a global slider
changes every joint that is not overridden; "Apply override" sets one joint; "Clear overrides"
gives every joint the global pair.

The mapper's two terms beyond D (app/REFERENCE.md section 6) are checkboxes: "keep fingers apart" sets
collision_weight to COLLIDE_WEIGHT (or 0), "keep pinches" pinch_weight to PINCH_WEIGHT (or 0); a weight
set otherwise (over Zenoh, the command line) shows as checked when it is above 0.

Weights: the dropdown picks a preset (power, precision, pinch), auto, or custom; custom weights are
the five per-finger sliders from "whole finger" (0) to "fingertip" (1) (app/mapping/weights.py,
`focus_weights`); moving a slider makes the weights custom. A preset shows on the sliders as how
much more its tips count than the rest of each finger; auto leaves them where they were.

Server-side assignments (`sync`, on the dashboard thread, when the configuration changed from
anywhere, e.g. a Zenoh put) also fire the callbacks, with `event.client` None: they are ignored.
"""

from __future__ import annotations

import contextlib
import logging
import threading
import time
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING, Any

import numpy as np
import viser

from app.dashboard.assets import help_markdown
from app.dashboard.files import RecordingFiles, UploadDir, check_size, shown
from app.dashboard.lock import ClientLock, Passcode
from app.dashboard.recorder import Recorder
from app.dashboard.scene import TRAIL_MODES, ViewOptions
from app.dashboard.server import client_address
from app.dashboard.uploads import UploadGate
from app.errors import ConfigError, HandmapError
from app.glove.motions import MOTIONS
from app.glove.node import GloveNode, replay_source
from app.joints import FINGERS
from app.mapping.mapper import (
    COLLIDE_WEIGHT,
    EPS_RANGE,
    OPTIMIZERS,
    PINCH_WEIGHT,
    REALTIME_OPTIMIZERS,
    SWEEPS_RANGE,
    MapperConfig,
)
from app.mapping.node import Engagement
from app.mapping.normalization import GROUPINGS
from app.mapping.remote import RemoteMapper
from app.mapping.weights import AUTO, CUSTOM, WEIGHT_NAMES, focus_weights, point_weights, tip_focus, weights_label
from app.transport.ratelimit import RejectLog

if TYPE_CHECKING:
    from app.dashboard.calibration import CalibrationWizard

log = logging.getLogger("app.dashboard")

LO_RANGE = (0.05, 2.0)  # global lower-bound slider [k]
HI_RANGE = (0.1, 3.0)  # global upper-bound slider [k]
BOUND_STEP = 0.05
RECORD_FORMATS = ("MCAP", "CSV", "LeRobot")  # the Record tab's format dropdown, the default first
# The engagement blocks come first in the panel: viser orders what is not given an order by a counter from 1.
ENGAGE_ORDER = -100.0
AFTER_CONTROLS_ORDER = 1e9  # what changes its height as data comes (status, camera) goes after the controls
ONE_LINE_CHARS = 52  # what fits one line of the panel (its default width)
HOLD_S = 1.0  # an input the operator used shows no accepted value for this long after their last use [s]
REFUSAL_SHOWN_S = 10.0  # a refused Engage or Disengage is shown under the buttons this long [s]
NO_RECORDINGS = "(no recordings yet)"  # the replay list's only entry when the directory has no CSV
WEIGHT_CHOICES = (*WEIGHT_NAMES, CUSTOM)  # the weights dropdown: the presets, auto, and the sliders' own
FOCUS_FOLDER = "Weights per finger: 0 whole finger, 1 fingertip"  # the folder of the per-finger sliders


def global_bounds(config: MapperConfig) -> tuple[float, float, list[int]]:
    """-> (lo, hi) most joints share, and the indices of the joints whose pair differs (overrides)."""
    pairs = list(zip(config.lo, config.hi, strict=True))
    (lo, hi), _ = Counter(pairs).most_common(1)[0]
    return lo, hi, [i for i, p in enumerate(pairs) if p != (lo, hi)]


def global_bound_change(config: MapperConfig, lo: float | None = None, hi: float | None = None) -> dict[str, Any]:
    """The changes that set the global lo and/or hi on every joint that is not overridden."""
    overrides = global_bounds(config)[2]
    new_lo, new_hi = list(config.lo), list(config.hi)
    for i in range(len(new_lo)):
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
    """The view switches every client shares (the scene is one for all). Thread-safe."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._view = ViewOptions()
        self._finger = "index"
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


class Notices:
    """One client's outcome messages by area (engage, mapping, demo, record, lock). Thread-safe.

    Errors are logged through the shared RejectLog (counted, rate-limited: a client can send a
    flood), the rest at info level."""

    def __init__(self, rejects: RejectLog) -> None:
        self._lock = threading.Lock()
        self._notices: dict[str, Notice] = {}
        self._rejects = rejects
        self.version = 0

    def note(self, area: str, text: str, error: bool = False) -> None:
        with self._lock:
            self._notices[area] = Notice(text, error, time.time())
            self.version += 1
        if error:
            self._rejects.note(area, text)
        else:
            log.info("dashboard %s: %s", area, text)

    def notices(self) -> dict[str, Notice]:
        with self._lock:
            return dict(self._notices)


def notice_markdown(notice: Notice | None) -> str:
    """A notice as markdown: errors say 'not applied' in bold."""
    if notice is None:
        return ""
    return f"**⚠️ {notice.text}**" if notice.error else f"✅ {notice.text}"


@dataclass(frozen=True)
class Shared:
    """What every client's controls act on."""

    mapper: RemoteMapper
    glove: GloveNode | None  # the demo glove (None: external)
    recorder: Recorder
    files: RecordingFiles  # the recordings directory, offered for replay by name
    uploads: UploadDir
    state: ControlState
    defaults: MapperConfig  # what "Reset mapping to defaults" applies
    passcode: Passcode
    rejects: RejectLog  # refused changes, over all clients
    calibration: CalibrationWizard | None = None  # the Calibrate tab's wizard (calibration.py); None: no tab
    config_lock: threading.Lock = field(default_factory=threading.Lock)  # one configuration change at a time
    all_mappers: tuple[RemoteMapper, ...] = ()  # every hand's mapper (the shortcut and "Disengage all" stop them all)


class Controls:
    """One client's GUI inputs (built on the dashboard thread) and their callbacks."""

    def __init__(self, client: viser.ClientHandle, shared: Shared, title: str = "", slot: int = 0) -> None:
        """title: the folder the controls go in ("": none, as for the only hand); slot: the hand's place, 0 for
        the first, whose controls also build what is per client, not per hand: the box that unlocks the client
        (with a passcode), the gate of the client's uploads (uploads.py; refusals shown in the Demo tab), the
        disengage shortcut and, with two hands, "Disengage all"."""
        self.client, self.shared = client, shared
        self.mapper, self.glove, self.recorder, self.state = shared.mapper, shared.glove, shared.recorder, shared.state
        self.notices = Notices(shared.rejects)
        self.lock = ClientLock(shared.passcode, client.client_id, self._refused)
        self._resync = False  # a locked client's message moved an input, or a value was refused: show the state again
        self._holds: dict[int, float] = {}  # id(input) -> time.monotonic() of the operator's last use of it
        self._holds_lock = threading.Lock()
        if slot == 0:
            self.upload_gate = UploadGate(
                client, lambda: self.lock.locked, lambda text: self.notices.note("demo", text, error=True)
            )
        self._rendered: tuple[Any, ...] = (None, -1, -1, None)  # config, view version, notices version, names
        gui = client.gui
        config = self.mapper.mapper_config
        g_lo, g_hi, _ = global_bounds(config)
        self.names = self.mapper.robot_joints  # the robot's command joints, as the configuration orders them
        driven = tuple(n for n, d in zip(self.names, self.mapper.own_target.driven, strict=True) if d)
        self._driven = self.mapper.own_target.driven
        # ------------------------------------------------------------- engagement (the dead-man switch)
        # At the top of the panel, above everything that changes its height, one block per hand of a fixed
        # height: the state, the two buttons, one line of why (or of a refusal of the last press).
        order = ENGAGE_ORDER + 10 * slot
        self.engagement = gui.add_markdown("", order=order)
        ramp, hold = "publish commands: the robot ramps to the mapping", "no more commands: the robot holds"
        self._hand = title.lower()  # "" for the only hand
        side = f" {self._hand}" if title else ""
        self.engage = gui.add_button(
            f"Engage{side}", color="green", icon=viser.Icon.PLAYER_PLAY, hint=ramp, disabled=True, order=order + 1
        )
        self.disengage = gui.add_button(
            f"Disengage{side}", color="red", icon=viser.Icon.PLAYER_STOP, order=order + 2,
            hint=f"{hold} (works on a locked page too; Esc stops every hand)",
        )  # fmt: skip
        self.engage_reason = gui.add_markdown("", order=order + 3)
        # ------------------------------------------------------------- per client: shortcut, all, lock
        self.lock_notice = gui.add_markdown("")
        self.lock_folder: Any = None
        if slot == 0:
            stop_all = gui.add_command("Disengage every hand", hotkey="escape", icon=viser.Icon.PLAYER_STOP,
                                       description="the robot holds; works on a locked page too")  # fmt: skip
            stop_all.on_trigger(lambda _: self._disengage_all())
            if len(shared.all_mappers) > 1:
                all_button = gui.add_button("Disengage all", color="red", icon=viser.Icon.PLAYER_STOP,
                                            hint="every hand holds (Esc)", order=ENGAGE_ORDER + 40)  # fmt: skip
                all_button.on_click(lambda event: self._disengage_all() if event.client is not None else None)
            self.lock_notice = gui.add_markdown("", order=ENGAGE_ORDER + 50)
            if shared.passcode.required:
                with gui.add_folder("Controls locked", order=ENGAGE_ORDER + 51) as self.lock_folder:
                    gui.add_markdown("Enter the passcode to change anything: the one given with --passcode, else "
                                     "the one the server printed at start. Disengage works without it.")  # fmt: skip
                    self.passcode_box = gui.add_text("passcode", "", hint="--passcode, or printed at start")
                    self.unlock = gui.add_button("Unlock")
        with gui.add_folder(title) if title else contextlib.nullcontext():
            tabs = gui.add_tab_group()
            # ------------------------------------------------------------- mapping
            with tabs.add_tab("Mapping", viser.Icon.ADJUSTMENTS):
                self.mapping_notice = gui.add_markdown("")
                self.lo = gui.add_slider(
                    "k lower bound",
                    *LO_RANGE,
                    BOUND_STEP,
                    g_lo,
                    hint="lower bound of every k (joints without an override)",
                )
                self.hi = gui.add_slider(
                    "k upper bound",
                    *HI_RANGE,
                    BOUND_STEP,
                    g_hi,
                    hint="upper bound of every k (joints without an override)",
                )
                with gui.add_folder("Per-joint bounds", expand_by_default=False):
                    self.joint = gui.add_dropdown("joint", driven, initial_value=_pick("index_pip", driven))
                    self.joint_lo = gui.add_number("joint lo", g_lo, step=0.01)
                    self.joint_hi = gui.add_number("joint hi", g_hi, step=0.01)
                    self.apply_override = gui.add_button("Apply override")
                    self.clear_overrides = gui.add_button("Clear overrides")
                    self.overrides = gui.add_markdown("")
                self.eps = gui.add_number(
                    "eps",
                    config.eps,
                    min=EPS_RANGE[0],
                    max=EPS_RANGE[1],
                    step=0.001,
                    hint="golden section stops when the bracket is narrower than this",
                )
                self.sweeps = gui.add_slider(
                    "sweeps", *SWEEPS_RANGE, 1, config.sweeps, hint="coordinate-wise passes per cycle"
                )
                self.optimizer = gui.add_dropdown("optimizer", REALTIME_OPTIMIZERS, initial_value=_realtime(config))
                self.grouping = gui.add_dropdown(
                    "grouping",
                    GROUPINGS,
                    initial_value=config.grouping,
                    hint="normalization bounds per point, per finger or per hand",
                )
                self.warm_start = gui.add_checkbox("warm start", config.warm_start, hint="start from the previous k*")
                self.apart = gui.add_checkbox(
                    "keep fingers apart",
                    config.collision_weight > 0.0,
                    hint="the robot's fingers stay out of each other (the collision term, weight "
                    f"{COLLIDE_WEIGHT:g}); D rises a little where they would collide",
                )
                self.pinches = gui.add_checkbox(
                    "keep pinches",
                    config.pinch_weight > 0.0,
                    hint="the robot's thumb and index tips close as far as the operator's when those are under "
                    f"4 cm apart (the pinch term, weight {PINCH_WEIGHT:g}); D rises while pinching",
                )
                self.weights = gui.add_dropdown(
                    "weights",
                    WEIGHT_CHOICES,
                    initial_value=weights_label(config.weights),
                    hint="which feature points D weighs most: power = uniform, precision = fingertips and DIP, "
                    "pinch = thumb and index tips, auto = chosen from the hand's posture, custom = the sliders below",
                )
                with gui.add_folder(FOCUS_FOLDER, expand_by_default=False):
                    focus = self._focus(config)
                    self.focus = {
                        finger: gui.add_slider(
                            finger,
                            0.0,
                            1.0,
                            0.05,
                            float(focus[f]),
                            hint="0: every point of the finger alike; 1: its fingertip alone "
                            "(sets the weights to custom)",
                        )
                        for f, finger in enumerate(FINGERS)
                        if finger in self.mapper.own_target.finger_joints
                    }
                with gui.add_folder("Offsets b [deg]", expand_by_default=False):
                    self.offset_joint = gui.add_dropdown(
                        "offset joint", driven, initial_value=_pick("thumb_abd", driven)
                    )
                    self.offset = gui.add_number("offset [deg]", 0.0, min=-90.0, max=90.0, step=0.5)
                    self.apply_offset = gui.add_button("Apply offset")
                    self.zero_offsets = gui.add_button("Zero all offsets")
                    self.offsets = gui.add_markdown("")
                self.reset = gui.add_button("Reset mapping to defaults")
            # ------------------------------------------------------------- demo glove
            with tabs.add_tab("Demo", viser.Icon.HAND_STOP):
                self.demo_notice = gui.add_markdown("")
                if self.glove is None:
                    gui.add_markdown(
                        "The glove is external (`handmap serve`): its motion, speed and replay "
                        "are controlled where it runs, e.g. `handmap glove --motion wave`."
                    )
                else:
                    status = self.glove.status()
                    current = status.source if status.source in MOTIONS else MOTIONS[0]
                    self.motion = gui.add_dropdown("motion", MOTIONS, initial_value=current)
                    self.speed = gui.add_slider("speed", 0.1, 3.0, 0.1, status.speed, hint="source seconds per second")
                    self.pause = gui.add_button(
                        "Pause", hint="the glove holds its pose"
                    )  # a button group cannot be disabled
                    self.resume = gui.add_button("Resume")
                    self.replay_name = gui.add_dropdown(
                        "recording", (NO_RECORDINGS,), hint=f"the CSV and MCAP files in {shared.files.directory}"
                    )
                    self.replay = gui.add_button("Replay recording (loop)")
                    self.upload = gui.add_upload_button("Upload CSV and replay", mime_type="text/csv")
            # ------------------------------------------------------------- record
            with tabs.add_tab("Record", viser.Icon.PLAYER_RECORD):
                self.record_notice = gui.add_markdown("")
                gui.add_markdown(
                    f"Saves to `{shared.files.directory}/handmap-<time>.mcap`: glove, commands and robot state as "
                    "ROS 2 JointState and the mapper's metrics (Foxglove, `ros2 bag`), or `.csv`: one row per "
                    "cycle. Stop also downloads the file to this browser. LeRobot (a robot in a task scene): a "
                    "dataset folder `handmap-<time>/` of the episodes started and stopped while it records "
                    "(the Task folder's buttons), for training as it is."
                )
                self.record_format = gui.add_dropdown(
                    "file format", RECORD_FORMATS, initial_value=RECORD_FORMATS[0],
                    hint="MCAP (default), CSV, or LeRobot: a dataset of the task's episodes",
                )  # fmt: skip
                self.record = gui.add_button("Record", color="red")
                self.stop_record = gui.add_button("Stop and save")
            # ------------------------------------------------------------- calibrate (a raw data glove)
            self.calibration = (
                None if shared.calibration is None else shared.calibration.panel(gui, tabs, self.lock, self.notices)
            )
            # ------------------------------------------------------------- view
            with tabs.add_tab("View", viser.Icon.EYE):
                v, finger = self.state.view()
                self.overlay = gui.add_checkbox("overlay hands", v.overlay)
                self.points = gui.add_checkbox("feature points", v.points)
                self.errors = gui.add_checkbox("error lines", v.errors)
                self.ghost = gui.add_checkbox("measured robot (ghost)", v.ghost)
                self.normalized = gui.add_checkbox("normalized view", v.normalized)
                self.trails = gui.add_dropdown("trails", TRAIL_MODES, initial_value=v.trails)
                fingers = tuple(self.mapper.own_target.finger_joints)  # the fingers that drive a robot joint
                self.finger = gui.add_dropdown("k plot finger", fingers, initial_value=_pick(finger, fingers))
            with tabs.add_tab("Help", viser.Icon.HELP):
                gui.add_markdown(help_markdown())
        self._wire()

    # ----------------------------------------------------------------- callbacks (viser thread pool)

    def _refused(self, text: str) -> None:
        """A locked client's message was ignored: say so, and show the real state again."""
        self.notices.note("lock", text, error=True)
        self._resync = True

    def _on_config(self, handle: Any, callback: Callable[[Any], None]) -> None:
        """lock.on for an input or button that changes the mapper configuration: one change at a time per
        hand, each reading the inputs when its turn comes (so the newest value is applied last), and the
        input is the operator's for HOLD_S after their last use of it: `sync` shows it no accepted value
        meanwhile (an older one on its way back would move the thumb back under a key being pressed)."""

        def serialized(event: Any) -> None:
            with self._holds_lock:
                self._holds[id(handle)] = time.monotonic()
            with self.shared.config_lock:
                callback(event)

        self.lock.on(handle, serialized)

    def _held(self, handle: Any) -> bool:
        """True while the operator's own use of handle is recent (see _on_config)."""
        with self._holds_lock:
            t = self._holds.get(id(handle))
        return t is not None and time.monotonic() - t < HOLD_S

    def _show_input(self, handle: Any, value: Any) -> None:
        """Show an accepted value in a configuration input the operator is not using."""
        if not self._held(handle):
            _show(handle, value)

    def _change(self, what: str, changes: dict[str, Any]) -> None:
        """Apply changes through the mapper's validated configuration; show the outcome (a refused value
        goes back to the one in force at once)."""
        try:
            self.mapper.update_config(changes)
        except ConfigError as e:
            self.notices.note("mapping", f"{what}: not applied: {e}", error=True)
            with self._holds_lock:
                self._holds.clear()
            self._resync = True
            return
        self.notices.note("mapping", f"{what}: applied from the next cycle")

    def _focus(self, config: MapperConfig) -> np.ndarray:
        """(5,) the per-finger tip focus of config's weights (0 for auto, whose choice changes by the cycle)."""
        return np.zeros(len(FINGERS)) if config.weights == AUTO else tip_focus(point_weights(config.weights))

    def _weights_change(self, custom: bool = False) -> dict[str, Any]:
        """The configuration change the weights dropdown (or, custom, the sliders) asks for."""
        if not custom and self.weights.value != CUSTOM:
            return {"weights": self.weights.value}
        focus = np.array([self.focus[f].value if f in self.focus else 0.0 for f in FINGERS])
        return {"weights": focus_weights(focus).tolist()}

    def _engage(self, engaged: bool, mapper: RemoteMapper | None = None) -> None:
        """Engage or disengage the mapper (default: this hand's); show its answer."""
        mapper = mapper or self.mapper
        try:
            answer = mapper.set_engaged(engaged)
        except ConfigError as e:
            self.notices.note("engage", f"not {'engaged' if engaged else 'disengaged'}: {e}", error=True)
            return
        self.notices.note("engage", f"{'engaged' if answer.engaged else 'disengaged'} ({answer.reason})")

    def _disengage_all(self) -> None:
        """Disengage every hand's mapper (stopping needs no passcode)."""
        for mapper in self.shared.all_mappers or (self.mapper,):
            self._engage(False, mapper)

    def _wire(self) -> None:
        on = self.lock.on
        self.engage.on_click(self.lock.guard(lambda _: self._engage(True)))  # its disabled state is render's
        self.disengage.on_click(lambda event: self._engage(False) if event.client is not None else None)
        if self.lock_folder is not None:

            @self.unlock.on_click
            def _(event: Any) -> None:
                reason = self.shared.passcode.enter(
                    self.client.client_id, self.passcode_box.value, client_address(self.client)
                )
                self.notices.note(
                    "lock", reason or "unlocked: the controls of this browser work now", reason is not None
                )

        on = self._on_config
        on(
            self.lo,
            lambda _: self._change(
                f"lower bound {self.lo.value:g}", global_bound_change(self.mapper.mapper_config, lo=self.lo.value)
            ),
        )
        on(
            self.hi,
            lambda _: self._change(
                f"upper bound {self.hi.value:g}", global_bound_change(self.mapper.mapper_config, hi=self.hi.value)
            ),
        )

        def apply_override(event: Any) -> None:
            cfg = self.mapper.mapper_config
            i = self.names.index(self.joint.value)
            lo, hi = list(cfg.lo), list(cfg.hi)
            lo[i], hi[i] = float(self.joint_lo.value), float(self.joint_hi.value)
            self._change(f"{self.joint.value} bounds [{lo[i]:g}, {hi[i]:g}]", {"lo": lo, "hi": hi})

        def clear_overrides(event: Any) -> None:
            g_lo, g_hi, _ = global_bounds(self.mapper.mapper_config)
            self._change("clear overrides", {"lo": g_lo, "hi": g_hi})

        def apply_offset(event: Any) -> None:
            offsets = list(self.mapper.mapper_config.offsets)
            i = self.names.index(self.offset_joint.value)
            offsets[i] = float(np.radians(self.offset.value))
            self._change(f"offset {self.offset_joint.value} {self.offset.value:g}°", {"offsets": offsets})

        on(self.apply_override, apply_override)
        on(self.clear_overrides, clear_overrides)
        on(self.eps, lambda _: self._change(f"eps {self.eps.value:g}", {"eps": float(self.eps.value)}))
        on(self.sweeps, lambda _: self._change(f"sweeps {self.sweeps.value}", {"sweeps": int(self.sweeps.value)}))
        on(
            self.optimizer,
            lambda _: self._change(f"optimizer {self.optimizer.value}", {"optimizer": self.optimizer.value}),
        )
        on(self.grouping, lambda _: self._change(f"grouping {self.grouping.value}", {"grouping": self.grouping.value}))
        on(
            self.warm_start,
            lambda _: self._change(f"warm start {self.warm_start.value}", {"warm_start": bool(self.warm_start.value)}),
        )
        on(
            self.apart,
            lambda _: self._change(f"keep fingers apart {self.apart.value}",
                                   {"collision_weight": COLLIDE_WEIGHT if self.apart.value else 0.0}),
        )  # fmt: skip
        on(
            self.pinches,
            lambda _: self._change(f"keep pinches {self.pinches.value}",
                                   {"pinch_weight": PINCH_WEIGHT if self.pinches.value else 0.0}),
        )  # fmt: skip
        on(self.apply_offset, apply_offset)
        on(self.weights, lambda _: self._change(f"weights {self.weights.value}", self._weights_change()))
        for finger, slider in self.focus.items():

            def focus_changed(event: Any, finger: str = finger, slider: Any = slider) -> None:
                self._change(f"{finger} tip focus {slider.value:g}", self._weights_change(custom=True))

            on(slider, focus_changed)
        on(self.zero_offsets, lambda _: self._change("zero offsets", {"offsets": 0.0}))
        on(self.reset, lambda _: self._change("reset to defaults", self.shared.defaults.to_dict()))
        # the inputs that only pick what a button applies: disabled too, so a locked page offers nothing
        self.lock.register(self.joint, self.joint_lo, self.joint_hi, self.offset_joint, self.offset)
        self._wire_demo()
        self._wire_record()
        self._wire_view()

    def _wire_demo(self) -> None:
        glove, on = self.glove, self.lock.on
        if glove is None:
            return
        on(
            self.motion,
            lambda _: self._glove("motion " + self.motion.value, lambda: glove.set_motion(self.motion.value)),
        )
        on(
            self.speed,
            lambda _: self._glove(f"speed {self.speed.value:g}", lambda: glove.set_speed(float(self.speed.value))),
        )

        def replay(event: Any) -> None:
            name = self.replay_name.value  # offered by the server, but any string a client sent
            self._glove(
                f"replaying {shown(name)} (loop)",
                lambda: glove.set_source(replay_source(self.shared.files.resolve(name), loop=True)),
            )

        def upload(event: Any) -> None:
            file = self.upload.value
            self._glove(
                f"replaying the upload {shown(file.name)} (loop)",
                lambda: glove.set_source(replay_source(self.shared.uploads.save(file.content), loop=True)),
            )

        on(self.pause, lambda _: self._glove("paused", lambda: glove.set_paused(True)))
        on(self.resume, lambda _: self._glove("resumed", lambda: glove.set_paused(False)))
        self.lock.register(self.replay_name)
        on(self.replay, replay)
        on(self.upload, upload)

    def _glove(self, what: str, action: Any) -> None:
        try:
            action()
        except HandmapError as e:
            self.notices.note("demo", f"{what}: not done: {e}", error=True)
            return
        self.notices.note("demo", what)

    def _wire_record(self) -> None:
        def record(event: Any) -> None:
            try:
                path = self.recorder.start(str(self.record_format.value).lower())  # checked by the recorder
            except HandmapError as e:
                self.notices.note("record", str(e), error=True)
                return
            if path.suffix:
                self.notices.note("record", f"recording to {path.name}")
            else:
                self.notices.note("record", f"recording a LeRobot dataset into {path.name}/: the recorder is starting; "
                                            "episodes started once the status says recording are kept")  # fmt: skip

        def stop(event: Any) -> None:
            try:
                rec = self.recorder.stop()
            except HandmapError as e:
                self.notices.note("record", str(e), error=True)
                return
            if rec.unit == "episodes":  # a dataset folder: trained from where it is, not downloaded
                episodes = f"{rec.rows} episode" + ("" if rec.rows == 1 else "s")
                self.notices.note("record", f"saved {episodes} ({rec.note}) to the LeRobot dataset "
                                            f"{rec.path}: LeRobotDataset(repo_id, root=it) loads it")  # fmt: skip
                return
            text = f"saved {rec.rows} {rec.unit} ({rec.seconds:.1f} s) to {rec.path.name}; it is in the replay list"
            try:
                check_size(rec.path.stat().st_size, rec.path.name)
                event.client.send_file_download(rec.path.name, rec.path.read_bytes(), save_immediately=True)
            except (HandmapError, OSError) as e:
                text += f"; no download: {e}"
            self.notices.note("record", text)

        self.lock.register(self.record_format)
        self.lock.on(self.record, record)
        self.lock.on(self.stop_record, stop)

    def _wire_view(self) -> None:
        for handle, field_name in (
            (self.overlay, "overlay"),
            (self.points, "points"),
            (self.errors, "errors"),
            (self.ghost, "ghost"),
            (self.normalized, "normalized"),
            (self.trails, "trails"),
        ):

            def callback(event: Any, handle: Any = handle, field_name: str = field_name) -> None:
                self.state.set_view(**{field_name: handle.value})

            self.lock.on(handle, callback)
        self.lock.on(self.finger, lambda _: self.state.set_finger(self.finger.value))

    # ----------------------------------------------------------------- dashboard thread

    def render(self, config: MapperConfig, names: tuple[str, ...], engagement: Engagement | None) -> None:
        """Show what changed since the last call: the engagement (None: no word from the mapper), the
        configuration, the shared view, the recordings list (names), the notices and the lock state
        (the dashboard thread)."""
        self._show_engagement(engagement)
        last_config, last_view, last_notices, last_names = self._rendered
        with self._holds_lock:
            released = bool(self._holds) and time.monotonic() - max(self._holds.values()) >= HOLD_S
            if released:
                self._holds.clear()
        resync, self._resync = self._resync or released, False
        if self.lock.show() and self.lock_folder is not None and not self.lock.locked:
            self.lock_folder.remove()
        if config is not last_config or resync:
            self.sync(config)
        view_version = self.state.version
        if view_version != last_view or resync:
            self._sync_view()
        if self.glove is not None and names != last_names:
            self.replay_name.options = names or (NO_RECORDINGS,)
        notices_version = self.notices.version
        if notices_version != last_notices:
            self._show_notices(self.notices.notices())
        if self.calibration is not None:
            self.calibration.render()
        self._rendered = (config, view_version, notices_version, names)

    def _show_engagement(self, engagement: Engagement | None) -> None:
        """The state line, the reason below the buttons, and the one button that makes sense enabled
        (Disengage whenever the mapper may be engaged, locked or not; Engage only unlocked and disengaged)."""
        state, reason = engagement_markdown(engagement, self._hand)
        refused = self.notices.notices().get("engage")
        if refused is not None and refused.error and time.time() - refused.t < REFUSAL_SHOWN_S:
            reason = f"⚠️ {refused.text}"
        reason = one_line(reason)
        if self.engagement.content != state:
            self.engagement.content = state
        if self.engage_reason.content != reason:
            self.engage_reason.content = reason
        engaged = None if engagement is None else engagement.engaged
        _disable(self.engage, self.lock.locked or engaged is not False)
        _disable(self.disengage, engaged is False)

    def sync(self, config: MapperConfig) -> None:
        """Show an accepted configuration in the inputs."""
        g_lo, g_hi, all_overrides = global_bounds(config)
        overrides = [i for i in all_overrides if self._driven[i]]  # a held joint's pair is never used
        show = self._show_input
        show(self.lo, g_lo)
        show(self.hi, g_hi)
        show(self.eps, config.eps)
        show(self.sweeps, config.sweeps)
        if config.optimizer in REALTIME_OPTIMIZERS:
            show(self.optimizer, config.optimizer)
        show(self.grouping, config.grouping)
        show(self.warm_start, config.warm_start)
        show(self.apart, config.collision_weight > 0.0)
        show(self.pinches, config.pinch_weight > 0.0)
        show(self.weights, weights_label(config.weights))
        focus = self._focus(config)
        for f, finger in enumerate(FINGERS):
            if finger in self.focus and config.weights != AUTO:
                show(self.focus[finger], round(float(focus[f]), 2))
        self.overrides.content = (
            "overrides: " + ", ".join(f"{self.names[i]} [{config.lo[i]:g}, {config.hi[i]:g}]" for i in overrides)
            if overrides
            else f"no overrides: every joint in [{g_lo:g}, {g_hi:g}]"
        )
        nonzero = [i for i, b in enumerate(config.offsets) if b != 0.0 and self._driven[i]]
        self.offsets.content = (
            ", ".join(f"{self.names[i]} {np.degrees(config.offsets[i]):+.1f}°" for i in nonzero)
            if nonzero
            else "all offsets 0"
        )

    def _sync_view(self) -> None:
        view, finger = self.state.view()
        for handle, value in (
            (self.overlay, view.overlay),
            (self.points, view.points),
            (self.errors, view.errors),
            (self.ghost, view.ghost),
            (self.normalized, view.normalized),
            (self.trails, view.trails),
            (self.finger, finger),
        ):
            _show(handle, value)

    def _show_notices(self, notices: dict[str, Notice]) -> None:
        for area, handle in (
            ("lock", self.lock_notice),
            ("mapping", self.mapping_notice),
            ("demo", self.demo_notice),
            ("record", self.record_notice),
        ):
            text = notice_markdown(notices.get(area))
            if handle.content != text:
                handle.content = text


def engagement_markdown(engagement: Engagement | None, hand: str = "") -> tuple[str, str]:
    """(the state as the one big line above the buttons, with the hand's name if given; the reason, below them)."""
    of = f" · {hand}" if hand else ""
    if engagement is None:
        return f"### ⚪ WAITING{of}", "the mapper has not been heard from yet: nothing is commanded"
    if engagement.engaged:
        return f"### 🟢 ENGAGED{of}", f"commands go to the robot ({engagement.reason})"
    return f"### 🔴 DISENGAGED{of}", f"the robot holds: {engagement.reason}"


def one_line(text: str, chars: int = ONE_LINE_CHARS) -> str:
    """text cut to chars characters (with an ellipsis): one line of the control panel."""
    return text if len(text) <= chars else text[: chars - 1] + "…"


def _disable(handle: Any, disabled: bool) -> None:
    """Enable or disable a button from the server, sending only a change."""
    if handle.disabled != disabled:
        handle.disabled = disabled


def _show(handle: Any, value: Any) -> None:
    """Assign an input's value from the server (viser's typed property has no setter for mypy)."""
    handle.value = value


def _pick(preferred: str, options: tuple[str, ...]) -> str:
    """preferred if it is one of the options (a D-H hand's joint or finger), else the first option."""
    return preferred if preferred in options else options[0]


def _realtime(config: MapperConfig) -> str:
    """The optimizer to show in the dropdown (the real-time ones; exhaustive shows as golden)."""
    if config.optimizer not in OPTIMIZERS or config.optimizer not in REALTIME_OPTIMIZERS:
        return "golden"
    return config.optimizer
