"""The task view in a real browser: `demo --task cube`'s dashboard shows the task's status and the
fingertip forces, draws the table, the object and the hand in its scene, and the operator's clicks
on the Task folder's nudge buttons move the simulated hand's base (read back from robot/state over
Zenoh, as any other node would).
"""

from __future__ import annotations

import re
import time
from collections.abc import Iterator

import numpy as np
import pytest
from dashboard_util import (
    body_text,
    dashboard_page,
    demo_stack,
    observer_of,
    pump,
)
from node_util import Recorder, recording

from app.dashboard.app import DashboardConfig
from app.dashboard.server import ServerConfig
from app.dashboard.task import NUDGE_M, OTHERS_AFTER_S
from app.robot.node import RobotNodeConfig
from app.stack import Stack
from app.transport.session import COMMAND, declare_publisher, free_tcp_port
from app.transport.wrist_pose import encode_wrist_pose

pytest.importorskip("playwright.sync_api")


@pytest.fixture(scope="module")
def stack() -> Iterator[Stack]:
    with demo_stack(
        DashboardConfig(server=ServerConfig(port=free_tcp_port())), robot=RobotNodeConfig(task="cube")
    ) as s:
        yield s


@pytest.fixture(scope="module")
def client(stack: Stack, browser):
    with dashboard_page(stack, browser) as c:
        yield c


def _wrist_z(rec: Recorder, stack: Stack) -> float:
    """The base's height [m] in the newest robot/state."""
    return float(rec.objects(stack.config.keys.robot_state)[-1]["wrist_pose"][2])


@pytest.mark.process
def test_the_task_folder_shows_the_status_and_the_nudges_move_the_base(client, stack: Stack) -> None:
    page = client.page
    assert pump(page, lambda: "lifted 0.0 of 5 cm" in body_text(page)), body_text(page)[-600:]
    text = body_text(page)
    assert "cube" in text and "not yet" in text and "on the table" in text and "fingertip forces [N]" in text
    view = stack.dashboard.hands[0].task  # type: ignore[union-attr]
    assert view is not None and view.gizmo.visible
    simulated = stack.robot.hand.object_pose  # type: ignore[union-attr]

    def shown_where_simulated() -> bool:  # a state or two behind the simulation: the demo's fingers may push it
        return bool(np.allclose(view.object.position[:2], simulated()[0][:2], atol=1e-3))

    assert pump(page, shown_where_simulated), (view.object.position, simulated()[0])
    with observer_of(stack) as observer, recording(observer, stack.config.keys.robot_state) as rec:
        assert pump(page, lambda: rec.count(stack.config.keys.robot_state) > 0)
        start = _wrist_z(rec, stack)
        for _ in range(3):
            page.get_by_role("button", name="down", exact=True).click()
        assert pump(page, lambda: view.sent == 3), view.sent
        assert pump(page, lambda: abs(_wrist_z(rec, stack) - (start - 3 * NUDGE_M)) < 1e-9), _wrist_z(rec, stack)
    # the hand drawn in the task view follows the simulated base down
    assert pump(page, lambda: abs(view.hand.root.position[2] - stack.robot.hand.palm_pose()[0][2]) < 0.005)  # type: ignore[union-attr]


@pytest.mark.process
def test_the_episode_buttons_reset_start_mark_and_show_the_robots_refusal(client, stack: Stack) -> None:
    page = client.page
    key = stack.config.keys.robot_state
    with observer_of(stack) as observer, recording(observer, key) as rec:

        def newest() -> dict:
            return rec.objects(key)[-1] if rec.count(key) else {}

        assert pump(page, lambda: "episode 0 (seed 0): not running" in body_text(page)), body_text(page)[-500:]
        page.get_by_role("button", name="stop", exact=True).click()  # nothing runs: the robot says so
        assert pump(page, lambda: "stop: episode 0 is not running; start it first" in body_text(page))
        page.get_by_role("button", name="new episode", exact=True).click()
        assert pump(page, lambda: newest().get("episode") == 1 and newest()["episode_seed"] == 1), newest()
        assert pump(page, lambda: "episode 1 (seed 1): not running" in body_text(page))
        assert "start it first" not in body_text(page)  # the refusal went with the next good answer
        page.get_by_role("button", name="start", exact=True).click()
        assert pump(page, lambda: newest().get("episode_running") is True)
        page.get_by_role("button", name="success", exact=True).click()
        assert pump(page, lambda: newest().get("episode_outcome") == "success" and newest()["episode_marked"])
        assert pump(page, lambda: "running · success (marked by the operator)" in body_text(page))


@pytest.mark.process
def test_the_gizmo_follows_a_base_moved_from_elsewhere_and_nudges_go_on_from_there(client, stack: Stack) -> None:
    """Another source (as the headset's clutch) moves the base: once the dashboard itself has sent nothing
    for OTHERS_AFTER_S the gizmo goes where the base is headed, and a nudge moves on from there, not
    from the dashboard's own last pose."""
    page, key = client.page, stack.config.keys.robot_state
    view = stack.dashboard.hands[0].task  # type: ignore[union-attr]
    with observer_of(stack) as observer, recording(observer, key) as rec:
        elsewhere = declare_publisher(observer, stack.config.keys.robot_wrist, COMMAND)
        assert pump(page, lambda: rec.count(key) > 0)
        newest = rec.objects(key)[-1]
        moved = np.array(newest["wrist_pose"][:3]) + np.array([0.04, -0.03, 0.02])
        time.sleep(OTHERS_AFTER_S)  # the nudges of the tests before are that long ago
        elsewhere.put(encode_wrist_pose(moved, newest["wrist_pose"][3:], seq=0, episode=newest["episode"]))
        assert pump(page, lambda: np.allclose(view.gizmo.position, moved, atol=1e-6)), view.gizmo.position
        page.get_by_role("button", name="up", exact=True).click()
        above = moved + np.array([0.0, 0.0, NUDGE_M])
        assert pump(page, lambda: np.allclose(rec.objects(key)[-1]["wrist_pose"][:3], above, atol=1e-9))


def test_a_lerobot_recording_names_what_it_needs_and_leaves_nothing_behind(tmp_path, monkeypatch) -> None:
    """Record with the file format LeRobot: for a robot that runs no task it says how to start one; without
    the lerobot venv it says how to make it; neither starts a recording or writes a file."""
    from app.dashboard.assets import DashboardError
    from app.dashboard.recorder import Recorder
    from app.hands.profile import load_robot
    from app.joints import JOINT_NAMES
    from app.paths import LEROBOT_ENV, LEROBOT_VENV_SETUP
    from app.transport.keys import Keys

    def recorder(runs_task: bool) -> Recorder:
        dataset = (load_robot("fps_hand"), "tcp/127.0.0.1:7447", lambda: runs_task)
        return Recorder(tmp_path / "recordings", JOINT_NAMES, object(), Keys(), dataset=dataset)

    no_task = recorder(False)
    with pytest.raises(DashboardError, match="runs no task: start it with --task cube"):
        no_task.start("lerobot")
    monkeypatch.setenv(LEROBOT_ENV, str(tmp_path / "no-such-python"))
    no_venv = recorder(True)
    with pytest.raises(DashboardError, match=re.escape(LEROBOT_VENV_SETUP)):
        no_venv.start("lerobot")
    assert no_task.status() is None and no_venv.status() is None and not (tmp_path / "recordings").exists()
