"""Record a task scene's episodes over Zenoh into a LeRobot dataset (`handmap record --format lerobot`).

The recorder reads two streams of one hand: `robot/state` of a robot in a task scene (its joints, the
targets in force, the task's and the episode's fields: REFERENCE.md section 9) and `glove/joints` (the
operator's angles), newest wins. Every 1/fps seconds of its own clock it samples the newest of both
into one frame (app/dataset/lerobot_dataset.py has the layout); the scene's picture comes from a
replica of the robot's task scene (`TaskScene.show`: the state's joints, object and palm poses; then
its camera renders it offscreen), so no image travels over the network and the robot's loop never
renders.

The rules of what becomes a frame live in `EpisodeSampler`, which `handmap recording lerobot` uses too
on a recording's messages (app/dataset/from_recording.py): the same dataset from the same streams.
Episodes follow the robot's (app/robot/episodes.py): frames are kept while the state says its episode
runs; when the state says that episode has stopped, one last frame (`next.done`, with the fixed
outcome) ends it and the episode is saved (and the dataset finalized); when the state shows a new
episode while one was being kept (reset without stop), the kept frames are dropped. An episode that
is already running when the recorder starts is not kept (it would begin in its middle). Nothing is kept
before the first glove sample (an episode that stops before one came is not kept), or while
robot/state is older than STALE_S (the frame would repeat a frozen state: counted in `stale_frames`).
"""

from __future__ import annotations

import logging
import threading
import time
from collections import deque
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from app.dataset.lerobot_dataset import IMAGE, DatasetWriter
from app.errors import HandmapError
from app.hands.profile import load_robot
from app.robot.task import TaskScene, task_named
from app.transport.codec import JointMessage, decode_joints, decoder_for
from app.transport.keys import Keys
from app.transport.mailbox import Mailbox
from app.transport.ratelimit import RejectLog
from app.transport.session import Session

log = logging.getLogger("app.dataset")
STALE_S = 0.5  # a robot/state older than this is not sampled [s]
RENDERS_KEPT = 100  # the status keeps the render times of this many newest frames


@dataclass
class TaskRecordingStatus:
    """What the recorder has done so far."""

    episodes_saved: int = 0  # episodes on disk (with those of a resumed dataset)
    episodes_dropped: int = 0  # episodes reset before they stopped
    frames: int = 0  # frames written, all episodes
    stale_frames: int = 0  # sampling times skipped: no fresh robot/state
    render_ms: list[float] = field(default_factory=list)  # the newest RENDERS_KEPT frames' render times [ms]


class EpisodeSampler:
    """What one sampling time makes of the newest robot state and glove sample: a frame, an episode's
    end, or nothing (module docstring). Sampling times come from one thread; `snapshot` from any."""

    def __init__(self, robot: str, writer: DatasetWriter, source: str) -> None:
        """robot: the robot's name or path (its replica renders the pictures); source: what the states come
        from, for the log."""
        self.robot, self.writer = robot, writer
        self.status = TaskRecordingStatus(episodes_saved=writer.episodes)
        self._render_ms: deque[float] = deque(maxlen=RENDERS_KEPT)
        self._scene: TaskScene | None = None
        self._episode: int | None = None  # the robot's episode being kept
        self._first: tuple[int, bool] | None = None  # the first state's (episode, running)
        self._lock = threading.Lock()
        self._log = RejectLog(log, f"{source} (task recording)")
        load_robot(robot)  # names what would work before anything runs

    def snapshot(self) -> TaskRecordingStatus:
        with self._lock:
            s = self.status
            return TaskRecordingStatus(
                s.episodes_saved, s.episodes_dropped, s.frames, s.stale_frames, list(self._render_ms)
            )

    def sample(self, state: JointMessage | None, age_s: float, glove: np.ndarray | None) -> None:
        """One sampling time: the newest robot state (None: none yet) received age_s [s] ago and the newest
        glove angles (20,) [rad] (None: none yet). A state whose task fields do not make sense is
        counted and logged at a limited rate, never raised."""
        try:
            self._sample(state, age_s, glove)
        except (KeyError, TypeError, ValueError, HandmapError) as e:
            self._log.note("bad_task_fields", f"{type(e).__name__}: {e}")

    def _sample(self, state: JointMessage | None, age_s: float, glove: np.ndarray | None) -> None:
        if state is None:
            return
        if age_s > STALE_S:
            with self._lock:
                self.status.stale_frames += 1
            return
        extra = state.extra
        if "episode" not in extra:
            self._log.note("no_task", "the robot runs no task scene (start it with --task)")
            return
        episode, running = int(extra["episode"]), bool(extra["episode_running"])
        if self._first is None:  # an episode already running when the recorder came is not kept in part
            self._first = (episode, running)
            log.info("the robot runs the %s task, episode %d (%s): episodes that start from now on are kept",
                     extra["task"], episode, "running, not kept" if running else "not running")  # fmt: skip
        if self._episode is not None and episode != self._episode:  # reset before it stopped
            self._drop("reset before it stopped")
        if self._episode is None and running and self._first != (episode, True):
            self._episode = episode
        if self._episode is None:  # between episodes: the replica, its renderer and the dataset made ready
            self._replica(extra["task"])
            self.writer.prepare()
        if self._episode is not None and glove is None and not running:
            self._drop("it stopped before a glove sample came")
        if self._episode is None or glove is None:
            return
        self._write(state, glove, done=not running)
        if not running:
            saved = self.writer.save()
            self._episode = None
            with self._lock:
                self.status.episodes_saved = saved
            log.info("episode %d saved (%s): %d episodes in %s", episode, extra["episode_outcome"], saved,
                     self.writer.root)  # fmt: skip

    def _drop(self, why: str) -> None:
        log.info("episode %d not kept: %s", self._episode, why)
        self.writer.discard()
        self._episode = None
        with self._lock:
            self.status.episodes_dropped += 1

    def _replica(self, task: str) -> TaskScene:
        """The replica of the robot's task scene, built (and its renderer made) once per task."""
        if self._scene is None or self._scene.task.name != task:
            self._scene = TaskScene(self.robot, task)
            self._scene.render(*self.writer.image_size)
        return self._scene

    def _write(self, state: JointMessage, human: np.ndarray, done: bool) -> None:
        extra = state.extra
        scene = self._replica(extra["task"])
        palm, obj, base = (np.asarray(extra[k], dtype=np.float32) for k in ("palm_pose", "object_pose", "wrist_pose"))
        scene.show(state.position, obj, palm)
        t = time.perf_counter()
        image = scene.render(*self.writer.image_size)
        render_ms = 1e3 * (time.perf_counter() - t)
        frame = {
            "observation.state": np.concatenate([state.position, palm]).astype(np.float32),
            "action": np.concatenate([np.asarray(extra["target"]), base]).astype(np.float32),
            "observation.human_joints": np.asarray(human, dtype=np.float32),
            "observation.fingertip_forces": np.asarray(extra["fingertip_forces"], dtype=np.float32),
            "observation.environment_state": obj,
            IMAGE: image,
            "next.success": np.array([extra["episode_outcome"] == "success"]),
            "next.done": np.array([done]),
        }
        self.writer.add(frame, task_named(extra["task"]).text)
        with self._lock:
            self.status.frames += 1
            self._render_ms.append(render_ms)


class TaskRecorder:
    """Samples one hand's task streams at fps into a DatasetWriter, on its own thread (module docstring)."""

    def __init__(self, session: Session, keys: Keys, robot: str, writer: DatasetWriter) -> None:
        self.session, self.keys, self.writer = session, keys, writer
        self.sampler = EpisodeSampler(robot, writer, keys.robot_state)
        self.states = Mailbox(decoder_for(writer.robot_joints, robot_state=True), name=keys.robot_state)
        self.gloves = Mailbox(decode_joints, name=keys.glove_joints)
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._subscribers: list[Any] = []

    def start(self) -> TaskRecorder:
        self._subscribers = [self.states.subscribe(self.session, self.keys.robot_state),
                             self.gloves.subscribe(self.session, self.keys.glove_joints)]  # fmt: skip
        self._thread = threading.Thread(target=self._run, name="task-recorder", daemon=True)
        self._thread.start()
        return self

    def stop(self) -> TaskRecordingStatus:
        """Stop sampling; an episode in the middle is dropped (only stopped episodes are kept)."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join()
        for s in self._subscribers:
            s.undeclare()
        self.writer.close()
        return self.snapshot()

    def snapshot(self) -> TaskRecordingStatus:
        return self.sampler.snapshot()

    def _run(self) -> None:
        period = 1.0 / self.writer.fps
        next_t = time.monotonic()
        while not self._stop.is_set():
            next_t += period
            state, glove = self.states.latest, self.gloves.latest
            age = 0.0 if state is None else time.time() - state.t_received
            self.sampler.sample(
                None if state is None else state.value, age, None if glove is None else glove.value.position
            )
            delay = next_t - time.monotonic()
            if delay < -period:  # fell behind (a slow render): sample from now on, do not burst
                next_t = time.monotonic()
            elif delay > 0:
                self._stop.wait(delay)
