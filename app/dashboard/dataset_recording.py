"""A LeRobot dataset recorded from the dashboard's Record tab (file format "LeRobot").

LeRobot's dataset writer needs the lerobot extra (with torch), which lives in a venv of its own
(`lerobot_python`, app/paths.py). So the dashboard starts `handmap record --format lerobot`
(app/dataset/task_recorder.py) with that venv's Python, as a child process (app/child.py) connected to
the dashboard's Zenoh endpoint, for this hand and its robot, into `<recordings>/handmap-<time>/`; its
output goes to `handmap-<time>.log` beside it. It is ready once its log says it has heard the robot's
task (READY, a few seconds after the start: torch loads): episodes started from then on are kept,
each from its start to its stop (the Task folder's episode buttons). The episodes saved so far are the
dataset's own count (`meta/info.json`, `total_episodes`, rewritten at every saved episode). Stop sends
SIGTERM: the recorder finishes the dataset and exits (an episode still running is not kept: only
stopped episodes are); after STOP_S it is killed, and the episodes saved before stay loadable.
"""

from __future__ import annotations

import json
import logging
import time
from pathlib import Path

from app.child import Child
from app.dashboard.assets import DashboardError
from app.hands.model import HandModel
from app.hands.profile import RobotProfile
from app.paths import LEROBOT_ENV, LEROBOT_VENV_SETUP, lerobot_python
from app.recording.naming import open_new_recording
from app.transport.keys import Keys

log = logging.getLogger("app.dashboard")

READY = "episodes that start from now on are kept"  # the recorder's line once it hears the robot's task
STOP_S = 30.0  # a recorder that has not finished the dataset this long after SIGTERM is killed [s]


class DatasetRecording:
    """One running `handmap record --format lerobot` child (module docstring)."""

    def __init__(self, directory: Path, keys: Keys, robot: HandModel | RobotProfile, endpoint: str) -> None:
        """directory: the recordings folder; robot: the hand's robot (the recorder's replica of the scene);
        endpoint: the dashboard's Zenoh endpoint. Raises DashboardError naming what is missing."""
        python = lerobot_python()
        if python is None or not python.is_file():
            raise DashboardError(f"a LeRobot dataset needs the lerobot extra in a venv of its own: "
                                 f"{LEROBOT_VENV_SETUP} (the README's test command makes it), or ${LEROBOT_ENV} "
                                 "naming a Python that has it; or record MCAP")  # fmt: skip
        connect = endpoint.split(",")[0]
        if "/" not in connect:
            raise DashboardError(f"a LeRobot recording connects to the dashboard's Zenoh endpoint; it has none "
                                 f"({endpoint!r}): record MCAP")  # fmt: skip
        log_file, log_path = open_new_recording(directory, ".log", binary=False)  # the name, reserved
        log_file.close()
        self.root = log_path.with_suffix("")
        robot_arg = str(robot.path) if isinstance(robot, RobotProfile) else robot.name
        args = ["record", "--format", "lerobot", "-o", str(self.root), "--connect", connect,
                "--prefix", keys.prefix, "--hand", keys.hand, "--robot", robot_arg]  # fmt: skip
        self.child = Child("app.cli", args, log_path=log_path, python=python)
        self._started = time.monotonic()
        self._ready = False
        log.info("dashboard: recording a LeRobot dataset into %s (%s, its output in %s)", self.root, python, log_path)

    @property
    def ready(self) -> bool:
        """The recorder has heard the robot's task: episodes started from now on are kept."""
        self._ready = self._ready or READY in self.child.log()
        return self._ready

    def state(self) -> str:
        """ "starting", "recording", or why the recorder has ended (its last lines)."""
        if not self.child.alive():
            return f"the dataset recorder ended (code {self.child.returncode}): {self.child.tail()}"
        return "recording" if self.ready else "starting"

    def episodes(self) -> tuple[int, int]:
        """(episodes, frames) saved so far, from the dataset's metadata ((0, 0) before the first)."""
        try:
            info = json.loads((self.root / "meta" / "info.json").read_text())
            return int(info["total_episodes"]), int(info["total_frames"])
        except (OSError, ValueError, KeyError, TypeError):
            return 0, 0

    def seconds(self) -> float:
        return time.monotonic() - self._started

    def stop(self) -> int | None:
        """SIGTERM, wait for the dataset to be finished (STOP_S at most, then SIGKILL); the exit code."""
        return self.child.stop(STOP_S)
