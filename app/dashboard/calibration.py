"""The "Calibrate" tab: the dashboard's calibration wizard for a raw data glove (REFERENCE.md section 10).

    handmap serve --calibrate-profile cyberglove2 [--calibrate-raw KEY]

The device bridge publishes raw samples on KEY (default `<prefix>/<hand>/glove/raw`), where the
raw-glove node (`handmap glove --profile P --listen-raw KEY`) converts them for the mapper. The wizard
listens on the same key (app/glove/pose_recorder.py) and walks the operator through the protocol of
app/glove/calibration.py in POSES order, rest first: one pose at a time, its name and instruction,
Record ... Stop around the pose's performance (rest -> pose -> rest), the samples counted, a live sign
that samples arrive; Record again redoes a pose (Go to pose returns to the one chosen in the list),
Skip leaves it out (any subset that determines every joint is enough). Fit runs `fit_calibration`,
the fit of `handmap calibrate` (always partial, so that the report can name what is open): residual
per channel, channels that never moved, joints the poses leave undetermined and the poses to add.
Save and Apply refuse such a fit unless the client ticks "accept a partial calibration".

Files: no path crosses the websocket. Save writes `<recordings>/calibrations/<profile>-<time>.toml`
(the calibration) and `.csv` next to it (the labelled raw recording the fit used, exactly), and shows
the `handmap calibrate` command that repeats the fit offline. Apply sends the calibration's text to the
raw-glove node's queryable `<prefix>/<hand>/glove/calibration` (app/glove/listen.py) and shows its reply:
applied, or refused with the reason (the node keeps its old calibration).

Threading (controls.py): the callbacks run on viser's thread pool and only call the thread-safe
`CalibrationWizard` (its recorder takes samples on a Zenoh thread; the fit is a small least-squares
problem, done in the callback) and the client's Notices; each client's `CalibrationPanel` is built and
rendered by the dashboard thread. Every input is registered with the client's lock: a locked client
changes nothing.
"""

from __future__ import annotations

import contextlib
import json
import shlex
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import viser

from app.dashboard.assets import DashboardError
from app.dashboard.controls import Notices, notice_markdown
from app.dashboard.lock import ClientLock
from app.errors import GloveProfileError, HandmapError
from app.glove.calibration import INSTRUCTIONS, POSES, CalibrationReport, calibration_toml, fit_calibration
from app.glove.pose_recorder import PoseRecorder, RecorderStatus
from app.glove.profile import load_profile
from app.glove.raw import RawRecording, write_raw
from app.hands.model import HandModel
from app.hands.sides import DEFAULT_HUMAN
from app.transport.keys import Keys, check_key
from app.transport.query import ask
from app.transport.session import Session, TransportError
from app.validate import check_fields

LABEL_COLUMN = "pose"  # the label column of the saved raw CSV (`handmap calibrate --labels pose`)
APPLY_TIMEOUT_S = 3.0  # how long Apply waits for the raw-glove node's reply [s]
QUIET_S = 1.0  # no sample for longer: the live sign turns red [s]
RENDER_PERIOD_S = 0.25  # a panel re-renders at most this often [s]


@dataclass(frozen=True)
class CalibrationConfig:
    """The wizard's glove (`--calibrate-profile`, `--calibrate-raw`)."""

    profile: str  # glove profile: a shipped name (cyberglove2, manus, senseglove_dk1) or a .toml path
    raw_key: str = ""  # the key the device bridge publishes raw samples on ("": <prefix>/<hand>/glove/raw)

    def __post_init__(self) -> None:
        check_fields(self, DashboardError, may_be_empty=("raw_key",))
        if self.raw_key:
            check_key(self.raw_key, "raw_key")
        load_profile(self.profile)  # a GloveProfileError names the shipped profiles


@dataclass(frozen=True)
class Saved:
    """What Save wrote: the calibration, the raw recording it was fitted on, the command that repeats the fit."""

    toml: Path
    csv: Path
    command: str


@dataclass(frozen=True)
class WizardView:
    """A snapshot of the wizard for rendering."""

    pose: str | None  # the pose the wizard is at (None: every pose recorded or skipped)
    recorder: RecorderStatus
    report: CalibrationReport | None  # the last fit
    saved: Saved | None  # the last save
    applied: str  # the raw-glove node's last reply to Apply ("" before)


class CalibrationWizard:
    """The wizard's shared side (one per dashboard): the recorder, the pose it is at, the last fit and save.
    Thread-safe; every action raises HandmapError saying what would work, and changes nothing then."""

    def __init__(self, config: CalibrationConfig, keys: Keys, human: HandModel, directory: Path, session: Session):
        """human: the model whose range of motion gives the poses' nominal angles; directory: where Save writes."""
        self.config, self.directory, self.session = config, Path(directory), session
        self.profile = load_profile(config.profile)
        self.raw_key = config.raw_key or keys.glove_raw
        self.calibration_key = keys.glove_calibration
        self.human = human
        self.limits_deg = np.degrees(human.limits)
        self.recorder = PoseRecorder(self.profile, self.raw_key)
        self._lock = threading.Lock()
        self._pose: str | None = POSES[0]
        self._fit: tuple[CalibrationReport, RawRecording] | None = None
        self._saved: Saved | None = None
        self._applied = ""
        self._subscriber: Any = None

    def start(self) -> None:
        """Listen on the raw key."""
        self._subscriber = self.recorder.subscribe(self.session)

    def stop(self) -> None:
        """Stop listening. Idempotent."""
        if self._subscriber is not None:
            with contextlib.suppress(Exception):  # the session may be closed already
                self._subscriber.undeclare()
            self._subscriber = None
        self.recorder.mailbox.close()

    def panel(self, gui: Any, tabs: Any, lock: ClientLock, notices: Notices) -> CalibrationPanel:
        """One client's Calibrate tab in `tabs` (the dashboard thread)."""
        return CalibrationPanel(gui, tabs, self, lock, notices)

    # ----------------------------------------------------------------- actions (any thread)

    def select(self, pose: str) -> str:
        """Go to `pose`."""
        if pose not in POSES:
            raise GloveProfileError(f"unknown pose {pose!r}; valid: {', '.join(POSES)}")
        with self._lock:
            self._pose = pose
        return f"{pose}: {INSTRUCTIONS[pose]}"

    def record(self) -> str:
        """Open a take of the current pose."""
        pose = self._current()
        redo = self.recorder.status().takes.get(pose)
        self.recorder.start(pose)
        again = f" (replaces its take of {redo} samples)" if redo else ""
        return f"recording {pose}{again}: {INSTRUCTIONS[pose]}; then press Stop pose"

    def stop_take(self) -> str:
        """Close the open take; the wizard goes on to the next pose to do."""
        pose, n = self.recorder.stop()
        following = self._advance(pose)
        return f"{pose}: {n} samples recorded; next: {following or 'every pose is done: press Fit calibration'}"

    def skip(self) -> str:
        """Leave the current pose out and go on."""
        pose = self._current()
        self.recorder.skip(pose)
        following = self._advance(pose)
        return f"{pose} skipped; next: {following or 'every pose is done: press Fit calibration'}"

    def fit(self) -> CalibrationReport:
        """Fit the takes recorded so far (the fit of `handmap calibrate`, partial: the report names what is open)."""
        recording = self.recorder.recording()
        report = fit_calibration(self.profile, recording, self.limits_deg, partial=True)
        with self._lock:
            self._fit, self._saved, self._applied = (report, recording), None, ""  # what was saved is another fit
        return report

    def save(self, partial: bool) -> Saved:
        """Write the last fit's calibration and its raw recording under `directory`; refuses an incomplete fit
        unless partial."""
        report, recording = self._usable(partial)
        stem = self._free_stem()
        toml, csv = stem.with_suffix(".toml"), stem.with_suffix(".csv")
        write_raw(csv, recording, LABEL_COLUMN)
        toml.write_text(calibration_toml(self.profile, report, csv.name), encoding="utf-8")
        command = ["handmap", "calibrate", str(csv), "--profile", self.config.profile, "--labels", LABEL_COLUMN]
        command += ["-o", str(toml)]
        if self.human.name != DEFAULT_HUMAN["right"]:
            command += ["--human", self.human.name]
        if report.undetermined:
            command.append("--partial")
        saved = Saved(toml, csv, shlex.join(command))
        with self._lock:
            self._saved = saved
        return saved

    def apply(self, partial: bool) -> str:
        """Send the last fit's calibration to the raw-glove node; returns its answer, or raises with its refusal."""
        report, _ = self._usable(partial)
        with self._lock:
            saved = self._saved
        text = calibration_toml(
            self.profile, report, "the dashboard's calibration wizard" if saved is None else saved.csv.name
        )
        try:
            ok, body = ask(self.session, self.calibration_key, text.encode(), APPLY_TIMEOUT_S)
        except TransportError:
            raise DashboardError(
                f"no raw-glove node answered on {self.calibration_key} within {APPLY_TIMEOUT_S:g} s: is "
                f"`handmap glove --profile {self.config.profile} --listen-raw {self.raw_key}` running and connected?"
            ) from None
        answer = _json(body)
        if not ok:
            raise DashboardError(
                f"the raw-glove node refused it (it keeps its calibration): {answer.get('error', body)}"
            )
        reply = (
            f"applied: the raw-glove node converts with {answer.get('calibration')} (profile {answer.get('profile')})"
        )
        with self._lock:
            self._applied = reply
        return reply

    def view(self) -> WizardView:
        """A snapshot (any thread)."""
        with self._lock:
            fit, pose, saved, applied = self._fit, self._pose, self._saved, self._applied
        return WizardView(pose, self.recorder.status(), None if fit is None else fit[0], saved, applied)

    # ----------------------------------------------------------------- helpers

    def _current(self) -> str:
        with self._lock:
            pose = self._pose
        if pose is None:
            raise DashboardError(
                "every pose is recorded or skipped: choose one in the pose list and Go to pose to redo it, or Fit"
            )
        return pose

    def _advance(self, after: str) -> str | None:
        following = self.recorder.next_pose(after)
        with self._lock:
            self._pose = following
        return following

    def _usable(self, partial: bool) -> tuple[CalibrationReport, RawRecording]:
        """The last fit, if it may be saved or applied."""
        with self._lock:
            fit = self._fit
        if fit is None:
            raise DashboardError("no fit yet: record the poses, then press Fit calibration")
        report = fit[0]
        if report.undetermined and not partial:
            open_joints = "; ".join(f"{j} ({hint})" for j, hint in report.undetermined.items())
            raise DashboardError(
                f"these joints stay undetermined: {open_joints}; record those poses and Fit again, or tick "
                "'accept a partial calibration' (the open joints keep the profile's values)"
            )
        return fit

    def _free_stem(self) -> Path:
        """<directory>/<profile>-<time>[-n] that no file uses yet."""
        try:
            self.directory.mkdir(parents=True, exist_ok=True)
        except OSError as e:
            raise DashboardError(f"{self.directory}: cannot create the calibrations directory: {e.strerror}") from None
        base = f"{self.profile.name}-{time.strftime('%Y%m%d-%H%M%S')}"
        n = 1
        while True:
            stem = self.directory / (base if n == 1 else f"{base}-{n}")
            if not stem.with_suffix(".toml").exists() and not stem.with_suffix(".csv").exists():
                return stem
            n += 1


def _json(body: bytes) -> dict[str, Any]:
    """A queryable's JSON object reply ({} when it is not one)."""
    try:
        answer = json.loads(body)
    except ValueError:
        return {}
    return answer if isinstance(answer, dict) else {}


class CalibrationPanel:
    """One client's Calibrate tab: built and rendered on the dashboard thread, callbacks on viser's pool."""

    def __init__(self, gui: Any, tabs: Any, wizard: CalibrationWizard, lock: ClientLock, notices: Notices) -> None:
        self.wizard, self.lock, self.notices = wizard, lock, notices
        self._rendered: tuple[Any, ...] = ()
        self._next_render = 0.0
        w = wizard
        with tabs.add_tab("Calibrate", viser.Icon.RULER_MEASURE):  # the texts that change go below the buttons
            gui.add_markdown(
                f"Glove profile **{w.profile.name}**, raw samples on `{w.raw_key}`. For each pose: start at rest, "
                "press **Record pose**, do the pose (below) and return to rest, press **Stop pose**. Then **Fit**, "
                f"**Save** (to `{w.directory}`) and **Apply** (to the raw-glove node on `{w.calibration_key}`)."
            )
            self.pose = gui.add_dropdown("pose", POSES, initial_value=POSES[0], hint="the pose the wizard is at")
            self.goto = gui.add_button("Go to pose", hint="go to the pose chosen in the list (to redo it)")
            self.record = gui.add_button("Record pose", color="red", hint="start a take of this pose (again: redo)")
            self.stop = gui.add_button("Stop pose", hint="end the take: the pose is recorded")
            self.skip = gui.add_button("Skip pose", hint="leave this pose out (drops its take)")
            self.fit = gui.add_button("Fit calibration", hint="fit gains, offsets and couplings to the takes")
            self.partial = gui.add_checkbox(
                "accept a partial calibration", False, hint="save / apply even if some joints stay undetermined"
            )
            self.save = gui.add_button(
                "Save calibration", hint=f"write the calibration and its raw CSV to {w.directory}"
            )
            self.apply = gui.add_button("Apply to the glove node", hint=f"send it to {w.calibration_key}")
            self.notice = gui.add_markdown("")
            self.instruction = gui.add_markdown("")
            self.live = gui.add_markdown("")
            self.progress = gui.add_markdown("")
            self.report = gui.add_markdown("")
        self._wire()

    # ----------------------------------------------------------------- callbacks (viser thread pool)

    def _do(self, action: Any) -> None:
        """Run a wizard action; show its outcome (or why it was refused) in this client's notice."""
        try:
            text = action()
        except HandmapError as e:
            self.notices.note("calibrate", str(e), error=True)
            return
        self.notices.note("calibrate", text)

    def _wire(self) -> None:
        w, on = self.wizard, self.lock.on

        def fit() -> str:
            report = w.fit()
            if report.undetermined:
                return f"fitted; {len(report.undetermined)} joints stay undetermined (see the report)"
            return "fitted: every joint is determined; Save or Apply it"

        def save() -> str:
            saved = w.save(bool(self.partial.value))
            return f"saved {saved.toml.name} and {saved.csv.name}"

        # the list only shows the pose until Go to pose: a change of the list's value may also be the
        # browser's late echo of a pose the wizard has moved on from (seen: Skip pose undone under load)
        self.lock.register(self.pose)
        on(self.goto, lambda _: self._do(lambda: w.select(str(self.pose.value))))
        on(self.record, lambda _: self._do(w.record))
        on(self.stop, lambda _: self._do(w.stop_take))
        on(self.skip, lambda _: self._do(w.skip))
        on(self.fit, lambda _: self._do(fit))
        on(self.save, lambda _: self._do(save))
        on(self.apply, lambda _: self._do(lambda: w.apply(bool(self.partial.value))))
        self.lock.register(self.partial)

    # ----------------------------------------------------------------- dashboard thread

    def render(self) -> None:
        """Show what changed (at most every RENDER_PERIOD_S)."""
        now = time.monotonic()
        if now < self._next_render:
            return
        self._next_render = now + RENDER_PERIOD_S
        view = self.wizard.view()
        texts = (
            notice_markdown(self.notices.notices().get("calibrate")),
            live_markdown(view.recorder, self.wizard.raw_key),
            _instruction(view),
            progress_markdown(view.recorder),
            report_markdown(view),
        )
        for handle, text in zip(
            (self.notice, self.live, self.instruction, self.progress, self.report), texts, strict=True
        ):
            if handle.content != text:
                handle.content = text
        if view.pose is not None and self.pose.value != view.pose:
            self.pose.value = view.pose


def _instruction(view: WizardView) -> str:
    if view.pose is None:
        return "Every pose is recorded or skipped: **Fit calibration** (or pick a pose to redo)."
    s = view.recorder
    if s.recording is not None:
        pose = s.recording
        return f"🔴 **recording {pose}**: {s.open_samples} samples. {INSTRUCTIONS[pose]}; then **Stop pose**."
    done = s.takes.get(view.pose)
    state = f" (recorded: {done} samples; Record again to redo)" if done else ""
    return f"**{view.pose}**{state}: {INSTRUCTIONS[view.pose]}."


def live_markdown(s: RecorderStatus, raw_key: str) -> str:
    """The live sign: do samples arrive on the raw key, and how many were refused."""
    rejected = ""
    if s.raw.rejected:
        reasons = ", ".join(f"{r} {n}" for r, n in sorted(s.raw.rejected_by_reason.items()))
        rejected = f"; **{s.raw.rejected} refused** ({reasons}; see the log)"
    if s.last_sample_age_s is None:
        return f"⚪ no samples on `{raw_key}` yet: is the device bridge publishing there?{rejected}"
    if s.last_sample_age_s > QUIET_S:
        return f"🔴 no sample for {s.last_sample_age_s:.0f} s on `{raw_key}` ({s.raw.received} received){rejected}"
    return f"🟢 samples arriving on `{raw_key}`: {s.raw.received} received{rejected}"


def progress_markdown(s: RecorderStatus) -> str:
    """One line per pose: recorded (samples), skipped or to do."""
    rows = []
    for pose in POSES:
        if pose == s.recording:
            mark = f"🔴 recording ({s.open_samples})"
        elif pose in s.takes:
            mark = f"✅ {s.takes[pose]} samples"
        elif pose in s.skipped:
            mark = "skipped"
        else:
            mark = "to do"
        rows.append(f"| {pose} | {mark} |")
    left_out = s.out_of_order + s.overflow
    note = f"\n\n{left_out} samples left out (out of order or beyond a take's limit)" if left_out else ""
    return "| pose | take |\n|---|---|\n" + "\n".join(rows) + note


def report_markdown(view: WizardView) -> str:
    """The last fit's report (residual per channel, never moved, undetermined) and the last save."""
    r = view.report
    if r is None:
        return ""
    cal = r.calibration
    lines = ["**Fit**: poses " + ", ".join(f"{p} ({n})" for p, n in r.poses.items()), ""]
    for joint, hint in r.undetermined.items():
        lines.append(f"- ⚠️ undetermined: **{joint}** ({hint})")
    for ch in r.never_moved:
        lines.append(f"- ⚠️ channel **{ch}** never moved")
    if not r.undetermined:
        lines.append("- every joint is determined")
    for pose, channels in r.redo.items():
        lines.append(f"- ⚠️ redo pose **{pose}** (its residual on {', '.join(channels)})")
    for joint, excess in r.held_to_range.items():
        lines.append(f"- held to the range of motion: **{joint}** (unbounded, {excess:.1f} deg outside)")
    lines += ["", "| channel | gain | offset | residual [deg] | worst pose [deg] |", "|---|---|---|---|---|"]
    for ch, res in r.residual_channel_deg.items():
        gain = f"{cal.gains[ch]:+.4g}" if ch in cal.gains else "-"
        offset = f"{cal.offsets[ch]:+.4g}" if ch in cal.offsets else "-"
        worst = r.worst_pose(ch)
        at = f"{worst[0]} {worst[1]:.2f}" if worst is not None else "-"
        lines.append(f"| {ch} | {gain} | {offset} | {res:.2f} | {at} |")
    if view.saved is not None:
        s = view.saved
        lines += ["", f"**Saved** `{s.toml}` and `{s.csv}`; the same fit offline:", "", f"```\n{s.command}\n```"]
    if view.applied:
        lines += ["", f"**{view.applied}**"]
    return "\n".join(lines)
