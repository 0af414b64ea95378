"""The task view: a grasping task scene (app/robot/task.py) as the robot node reports it, and the
operator's hold on the hand's base.

It appears when a hand's robot/state first carries a task (`task` and the fields of
MANUAL.md "Grasping tasks in simulation"), behind that hand's pair (TASK_OFFSET), drawn in the
task's own world frame (z up, the table's top 5 cm above its floor):

- the table and the object (its pose from `object_pose`, its shape and size from the task's name);
- the robot hand as measured, its palm frame at `palm_pose` (the same drawing as the commanded robot);
- one sphere at each fingertip whose radius grows with that fingertip's contact force (FORCE_MM_PER_N,
  from a FORCE_MIN_MM dot at 0 N), red while it presses;
- a transform gizmo (viser's transform controls) at the base: dragging it publishes the base's pose on
  `robot/wrist` (app/transport/wrist_pose.py), and so do the Task folder's nudge buttons (NUDGE_M per
  click along the world's axes); a client that is locked by the passcode moves nothing (the gizmo
  springs back);
- the Task folder: the task's status (lifted, held, succeeded), the five fingertip forces [N], the
  episode (number, seed, running, outcome and whether it is the operator's mark) and its buttons:
  new episode (the next seed), start, stop, mark success, mark failure, each one request on
  `robot/episode` (app/robot/episodes.py); the robot's error reply (a start of a running episode)
  is shown under them. A new episode puts the gizmo back where the reset put the base, and so does
  another source moving the base (the headset's clutch, app/xr/base_clutch.py) once this dashboard has
  sent nothing for OTHERS_AFTER_S: the gizmo shows where the base is headed.

Threading: `update` runs on the dashboard thread and is the only one that changes the page; the gizmo's
and the buttons' callbacks (viser's threads) and the episode replies (Zenoh's) only publish, ask and
leave what the page should show under a lock, for the next `update`.
"""

from __future__ import annotations

import json
import math
import threading
import time
from typing import Any

import numpy as np
import viser
from scipy.spatial.transform import Rotation

from app.dashboard.assets import Theme
from app.dashboard.lock import Passcode
from app.dashboard.scene import TIP_POINTS, robot_drawing
from app.hands.model import HandModel
from app.hands.profile import RobotProfile
from app.joints import FINGERS
from app.robot.task import TABLE_CENTRE_M, TABLE_HALF_M, TABLE_TOP_M, Task, task_named
from app.transport.keys import Keys
from app.transport.query import ask_later
from app.transport.session import COMMAND, Session, declare_publisher
from app.transport.wrist_pose import encode_wrist_pose

TASK_OFFSET = np.array([0.05, 0.5, 0.0])  # the task world's origin in the dashboard's scene, behind the pair [m]
# the first camera of a page opened once a task shows: higher, over the pair onto the task's table [m]
CAMERA_POSITION, CAMERA_LOOK_AT = (0.15, -0.70, 0.70), (0.12, 0.28, 0.08)
GIZMO_SCALE = 0.12  # the transform gizmo's size [m]
NUDGE_M = 0.01  # a nudge button moves the base this far [m]
FORCE_MIN_MM, FORCE_MM_PER_N, FORCE_MAX_MM = 2.0, 1.5, 15.0  # fingertip sphere radius: at 0 N, per N, at most [mm]
PRESSING_N = 0.05  # a fingertip pressing harder than this is drawn pressing [N]
TABLE_RGB = (115, 90, 64)
PRESSING_RGB, IDLE_RGB = (230, 40, 40), (120, 120, 120)
NUDGES = {"x−": (0, -1), "x+": (0, 1), "y−": (1, -1), "y+": (1, 1), "down": (2, -1), "up": (2, 1)}
EPISODE_REQUESTS = {  # the episode buttons and what each asks robot/episode
    "new episode": b'{"reset": true}',
    "start": b'{"start": true}',
    "stop": b'{"stop": true}',
    "success": b'{"outcome": "success"}',
    "failure": b'{"outcome": "failure"}',
}
ANSWER_S = 2.0  # an episode request without an answer for this long is reported as unanswered [s]
OTHERS_AFTER_S = 1.0  # this long after its own last pose, the gizmo follows the base's pose from elsewhere [s]


class TaskView:
    """One hand's task scene on the dashboard (module docstring)."""

    def __init__(
        self,
        server: viser.ViserServer,
        robot: HandModel | RobotProfile,
        theme: Theme,
        task_name: str,
        keys: Keys,
        session: Session,
        passcode: Passcode,
        root: str = "",
        offset: np.ndarray | None = None,
        title: str = "Task",
        order: float | None = None,
    ) -> None:
        """robot: the hand the robot node simulates; task_name: the state's `task`; root, offset: the hand
        pair's scene path and place (HandScene); title, order: the GUI folder's."""
        self.task: Task = task_named(task_name)
        self.passcode = passcode
        scene = server.scene
        at = (np.zeros(3) if offset is None else np.asarray(offset, dtype=float)) + TASK_OFFSET
        base = f"{root}/task"
        self.frame = scene.add_frame(base, show_axes=False, position=at)
        server.initial_camera.position, server.initial_camera.look_at = CAMERA_POSITION, CAMERA_LOOK_AT
        scene.add_label(f"{base}/label", f"task: {self.task.name}", position=(0.07, 0.0, 0.32))
        half = np.array([*TABLE_HALF_M, TABLE_TOP_M / 2])
        table_at = (*TABLE_CENTRE_M, TABLE_TOP_M / 2)
        scene.add_box(f"{base}/table", color=TABLE_RGB, dimensions=2 * half, position=table_at)
        self.object = _object(scene, f"{base}/object", self.task)
        self.hand = robot_drawing(server, f"{base}/hand", robot, theme)
        self.tips = [
            scene.add_icosphere(f"{base}/tip_{finger}", radius=1e-3, color=IDLE_RGB, subdivisions=2)
            for finger in FINGERS
        ]
        self.gizmo = scene.add_transform_controls(f"{base}/wrist", scale=GIZMO_SCALE, visible=False)
        self.gizmo.on_update(self._dragged)
        gui = server.gui
        with gui.add_folder(title, order=order) as self.folder:
            self.status_md = gui.add_markdown("waiting for the robot's state…")
            self.forces_md = gui.add_markdown("")
            self.buttons = gui.add_button_group("move the base (1 cm)", tuple(NUDGES))
            self.buttons.on_click(self._nudged)
            self.episode_md = gui.add_markdown("")
            self.episode_buttons = gui.add_button_group("episode", tuple(EPISODE_REQUESTS))
            self.episode_buttons.on_click(self._episode_clicked)
            self.reply_md = gui.add_markdown("")
        self._session, self._keys = session, keys
        self._publisher = declare_publisher(session, keys.robot_wrist, COMMAND)
        self._episode: int | None = None  # the episode the gizmo was placed for
        self._place_gizmo = False  # the gizmo is to be put at _wrist on the next update
        self._reply = ""  # what the robot answered the last episode button ("" : fine)
        self._lock = threading.Lock()
        self._wrist: tuple[np.ndarray, np.ndarray] | None = None  # the base pose last sent or first seen
        self._sent_at = -math.inf  # when this dashboard last sent a pose [s, time.monotonic()]
        self._seq = 0
        self.sent = 0  # wrist poses published

    # ----------------------------------------------------------------- the dashboard thread

    def update(self, extra: dict[str, Any], measured: np.ndarray) -> None:
        """Show a robot/state's task fields (its `extra`) and its measured joints (n_command,) [rad]."""
        object_pose, palm_pose = np.asarray(extra["object_pose"]), np.asarray(extra["palm_pose"])
        self.object.position, self.object.wxyz = object_pose[:3], object_pose[3:]
        self.hand.root.position, self.hand.root.wxyz = palm_pose[:3], palm_pose[3:]
        _, points = self.hand.pose(measured)  # (26, 3) in the palm frame
        R = Rotation.from_quat(palm_pose[3:], scalar_first=True).as_matrix()
        forces = np.asarray(extra["fingertip_forces"], dtype=float)
        for f, sphere in enumerate(self.tips):
            tip = points[TIP_POINTS[f]]
            sphere.visible = bool(np.all(np.isfinite(tip)))  # a finger the robot lacks has no tip
            if sphere.visible:
                sphere.position = palm_pose[:3] + R @ tip
                sphere.scale = min(FORCE_MIN_MM + FORCE_MM_PER_N * forces[f], FORCE_MAX_MM)
                sphere.color = PRESSING_RGB if forces[f] > PRESSING_N else IDLE_RGB
        episode, wrist = int(extra.get("episode", 0)), np.asarray(extra["wrist_pose"], dtype=float)
        with self._lock:
            moved_elsewhere = self._wrist is not None and not np.allclose(np.concatenate(self._wrist), wrist)
            if (self._wrist is None or episode != self._episode  # at first and after a reset: where the base is
                    or (moved_elsewhere and time.monotonic() - self._sent_at > OTHERS_AFTER_S)):  # fmt: skip
                self._wrist, self._episode, self._place_gizmo = (wrist[:3], wrist[3:]), episode, True
            place, self._place_gizmo = self._place_gizmo, False
            gizmo, reply = self._wrist, self._reply
        if place:  # the callbacks' changes to the page are made here, on the dashboard thread
            self.gizmo.position, self.gizmo.wxyz = gizmo
            self.gizmo.visible = True
        self.reply_md.content = reply
        self.status_md.content = status_text(extra)
        self.episode_md.content = episode_text(extra)
        self.forces_md.content = "fingertip forces [N]: " + " · ".join(
            f"{finger} {force:.1f}" for finger, force in zip(FINGERS, forces, strict=True)
        )

    def remove(self) -> None:
        """Take the view off the page and stop publishing (the robot now runs another task)."""
        self.frame.remove()
        self.folder.remove()
        self._publisher.undeclare()

    # ----------------------------------------------------------------- viser's and Zenoh's threads

    def _dragged(self, event: Any) -> None:
        """A drag of the gizmo (start, update, end): publish where it is now (viser may run these
        callbacks out of order, so the handle's current pose, not the event's moment, is sent)."""
        if event.client is None:
            return
        if not self.passcode.unlocked(event.client.client_id):
            with self._lock:  # springs back: a locked client moves nothing
                self._place_gizmo = True
            return
        self._send(np.asarray(self.gizmo.position, dtype=float), np.asarray(self.gizmo.wxyz, dtype=float), False)

    def _nudged(self, event: Any) -> None:
        if event.client is None or not self.passcode.unlocked(event.client.client_id):
            return
        axis, sign = NUDGES[event.target.value]
        with self._lock:
            if self._wrist is None:
                return
            position, orientation = self._wrist[0].copy(), self._wrist[1]
        position[axis] += sign * NUDGE_M
        self._send(position, orientation, True)

    def _episode_clicked(self, event: Any) -> None:
        if event.client is None or not self.passcode.unlocked(event.client.client_id):
            return
        name = event.target.value

        def on_reply(ok: bool, body: bytes) -> None:
            with self._lock:
                self._reply = "" if ok else f"{name}: {_error_of(body)}"

        with self._lock:
            self._reply = f"{name}…"
        ask_later(self._session, self._keys.robot_episode, on_reply, lambda: None, ANSWER_S, EPISODE_REQUESTS[name])

    def _send(self, position: np.ndarray, orientation: np.ndarray, move_gizmo: bool) -> None:
        """Publish the base's pose; move_gizmo: put the gizmo there too (a nudge; a drag put it there)."""
        with self._lock:
            self._wrist, self._sent_at = (position, orientation), time.monotonic()
            self._place_gizmo |= move_gizmo
            seq = self._seq
            self._seq += 1
            self._publisher.put(encode_wrist_pose(position, orientation, seq, episode=self._episode))
            self.sent += 1


def _error_of(body: bytes) -> str:
    """The `error` of a robot's error reply (its text when it is not the JSON object it should be)."""
    try:
        return str(json.loads(body)["error"])
    except (ValueError, KeyError, TypeError):
        return body.decode(errors="replace")[:200]


def status_text(extra: dict[str, Any]) -> str:
    """The Task folder's status line for a robot/state's task fields."""
    task = task_named(extra["task"])
    verdict = "**succeeded**" if extra["task_succeeded"] else "not yet"
    touching = "in the hand" if extra["task_touching_hand"] else "not touched"
    if extra["task_touching_table"]:
        touching += ", on the table"
    lifted_cm = round(100 * extra["task_lifted"], 1) + 0.0  # + 0.0: no "-0.0" for a resting object
    return (
        f"**{task.name}**: {verdict} · lifted {lifted_cm:.1f} of {100 * task.lift_m:.0f} cm · "
        f"held {extra['task_held']:.1f} of {task.hold_s:.0f} s · {touching} · t = {extra['task_time']:.1f} s"
    )


def episode_text(extra: dict[str, Any]) -> str:
    """The Task folder's episode line for a robot/state's episode fields ("" for a robot without them)."""
    if "episode" not in extra:
        return ""
    state = "running" if extra["episode_running"] else "not running"
    whose = "marked by the operator" if extra["episode_marked"] else "by the rule"
    return f"episode {extra['episode']} (seed {extra['episode_seed']}): {state} · {extra['episode_outcome']} ({whose})"


def _object(scene: Any, name: str, task: Task) -> Any:
    """The task's object as a viser primitive at the origin, in the task's colour (`update` places it)."""
    rgb = tuple(round(255 * c) for c in task.rgba[:3])
    if task.shape == "box":
        return scene.add_box(name, color=rgb, dimensions=2 * np.asarray(task.size))
    if task.shape == "cylinder":
        radius, half_height = task.size
        return scene.add_cylinder(name, radius=radius, height=2 * half_height, color=rgb)
    return scene.add_icosphere(name, radius=task.size[0], color=rgb, subdivisions=3)
