"""The dashboard in a real headless Chromium, on a real demo stack (Zenoh, MuJoCo, viser), plus its pure parts.

One stack (glove at 100 Hz, mapper, robot, dashboard; free ports) and one browser serve the module;
an observer Zenoh session that connects to the stack's endpoint stands for an external node and
checks what travels on the network. Browser interactions poll server-side state with generous
timeouts: the machine is small and shared, and viser coalesces rapid slider updates.
"""

from __future__ import annotations

import json
import re
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
from dashboard_util import (
    PAGE_TIMEOUT_S,
    VIEWPORT,
    body_text,
    config_over_zenoh,
    controls_of,
    dashboard_page,
    demo_stack,
    fair_browsers,
    lower_bound_thumb,
    observer_of,
    pick,
    pump,
)
from deadlines import COLD_START_S, browser_timeout_ms, deadline_s, wait_until
from node_util import JointSender

from app.dashboard.app import DashboardConfig
from app.dashboard.controls import FOCUS_FOLDER, NO_RECORDINGS, global_bound_change, global_bounds
from app.dashboard.plots import PlotHistory, Row, reduction_percent
from app.dashboard.recorder import recording_columns
from app.dashboard.scene import ROBOT_LABELS, SceneFrame, points_from_links, quat_wxyz
from app.dashboard.server import ServerConfig
from app.dashboard.status import RecentCounts, StatusInputs, Thresholds, render_status
from app.glove.motions import make_motion
from app.glove.node import BLEND_S
from app.hands.kinematics import feature_points, link_transforms
from app.joints import JOINT_NAMES, N_JOINTS
from app.mapping.mapper import COLLIDE_WEIGHT, PINCH_WEIGHT, MapperConfig
from app.mapping.node import MapperNodeConfig
from app.mapping.normalization import normalization
from app.stack import Stack
from app.trajectory import read_trajectory
from app.transport.codec import decode_joints
from app.transport.metrics import PHASES
from app.transport.session import Session, free_tcp_port

pytest.importorskip("playwright.sync_api")


# ------------------------------------------------------------------------------ fixtures


@pytest.fixture(scope="module")
def stack(tmp_path_factory) -> Iterator[Stack]:
    """Glove at 100 Hz, mapper, MuJoCo robot, dashboard on loopback."""
    recordings = tmp_path_factory.mktemp("recordings")
    with demo_stack(DashboardConfig(server=ServerConfig(port=free_tcp_port()), recordings=recordings)) as s:
        yield s


@pytest.fixture(scope="module")
def observer(stack: Stack) -> Iterator[Session]:
    with observer_of(stack) as session:
        yield session


@pytest.fixture(scope="module")
def client(stack: Stack, browser):
    with dashboard_page(stack, browser) as c:
        yield c


def write_trajectory(path, rows: int = 3):
    """A valid trajectory CSV: t = 0, 1, ... [s] and every joint at 5 degrees."""
    lines = [",".join(("t", *JOINT_NAMES))] + [",".join([str(t)] + ["5"] * N_JOINTS) for t in range(rows)]
    path.write_text("\n".join(lines) + "\n")
    return path


# ------------------------------------------------------------------------------ in the browser


@pytest.mark.process
def test_page_loads_and_the_3d_canvas_is_not_blank(client, tmp_path):
    """The 3D view's own pixels (read in the page, not an element screenshot: that waits for the
    canvas to stop changing, which software WebGL never does), then the screenshot tool's shot."""
    from screenshot import canvas_colours, save_screenshot

    colours: list[tuple[int, float]] = []

    def painted() -> bool:
        png = client.view_png()
        if png is None:
            return False
        colours.append(canvas_colours(png))
        return colours[-1][0] > 50 and colours[-1][1] > 2.0

    assert pump(client.page, painted, timeout=45), f"the 3D view stayed blank: (colours, grey std) {colours[-3:]}"
    png = save_screenshot(client.page, tmp_path / "dashboard.png")
    assert canvas_colours(png)[0] > 50


def test_the_readme_screenshot_shows_todays_page(stack: Stack, browser) -> None:
    """web_assets/screenshot.png was made from the page as it is: the structure tests/screenshot.py
    wrote beside it (every folder, tab, button and input in order) is what a fresh page gets now."""
    from browser import open_dashboard
    from screenshot import SCREENSHOT, read_structure, structure_path

    committed = read_structure(structure_path(SCREENSHOT))
    assert stack.dashboard is not None
    page = open_dashboard(browser, stack.dashboard.url, timeout_s=PAGE_TIMEOUT_S, viewport=VIEWPORT)
    try:
        seen: list[list[str]] = []

        def built_as_committed() -> bool:  # the page builds its controls in the ticks after it connects
            seen.append(page.structure())
            return seen[-1] == committed

        built = pump(page.page, built_as_committed, timeout=30)
    finally:
        page.close()
    added = [line for line in seen[-1] if line not in committed]
    gone = [line for line in committed if line not in seen[-1]]
    assert built, (
        f"the page changed since web_assets/screenshot.png was made (new: {added[:8]}, gone: {gone[:8]}, "
        f"or the order); make both again: .venv/bin/python tests/screenshot.py"
    )


@pytest.mark.process
def test_the_controls_exist_and_pause_resume_the_glove(client, stack):
    page = client.page
    for tab in ("Plots", "Mapping", "Demo", "Record", "View", "Help"):
        assert page.get_by_role("tab", name=tab).count() == 1, tab
    text = body_text(page)
    for label in ("k lower bound", "k upper bound", "eps", "sweeps", "optimizer", "grouping", "warm start",
                  "Reset mapping to defaults", "Generalized Distance D vs D(k=1)", "k of the index finger",
                  "Mapper cycle and glove-to-command latency", "Robot tracking error", "Zenoh", "Glove"):  # fmt: skip
        assert label in text, label
    page.get_by_role("tab", name="Demo").click()
    text = body_text(page)
    for label in ("motion", "speed", "Pause", "Resume", "recording", "Replay recording (loop)",
                  "Upload CSV and replay"):  # fmt: skip
        assert label in text, label
    # pause from the page: the glove holds its pose (the mapper keeps mapping it; the scene stands still)
    page.get_by_role("button", name="Pause", exact=True).click()
    assert pump(page, lambda: stack.glove.status().paused), "Pause did not reach the glove"
    page.get_by_role("tab", name="Record").click()
    text = body_text(page)
    for label in ("handmap-<time>.mcap", "Record", "Stop and save"):
        assert label in text, label
    assert "record to" not in text  # no path box: the server names the file
    page.get_by_role("tab", name="View").click()
    text = body_text(page)
    for label in ("overlay hands", "feature points", "error lines", "measured robot (ghost)", "normalized view",
                  "trails", "k plot finger"):  # fmt: skip
        assert label in text, label
    page.get_by_role("tab", name="Help").click()
    assert "What you see" in body_text(page)
    page.get_by_role("tab", name="Demo").click()
    page.get_by_role("button", name="Resume", exact=True).click()
    assert pump(page, lambda: not stack.glove.status().paused), "Resume did not reach the glove"
    stack.glove.pause()  # the following tests need the mapper, not a moving scene (software WebGL is slow)
    page.get_by_role("tab", name="Mapping").click()


@pytest.mark.process
def test_disengage_and_engage_from_the_page(client, stack, observer):
    """The big buttons reach the mapper's mapper/engage with one pointer click each: disengaged, no command
    goes out (the MuJoCo robot holds) and the page says so; engaged again, commands flow. They sit at the
    top of the panel and do not move while the status below them changes; only the button that makes sense
    for the state is enabled."""
    page, keys = client.page, stack.config.keys
    commands: list[int] = []
    sub = observer.declare_subscriber(keys.robot_command, lambda s: commands.append(1))
    try:
        assert pump(page, lambda: page.get_by_text("ENGAGED", exact=True).count() > 0), "no engagement shown"
        assert pump(page, lambda: len(commands) > 5), "no commands before disengaging"
        engage = page.get_by_role("button", name="Engage", exact=True)
        disengage = page.get_by_role("button", name="Disengage", exact=True)
        assert pump(page, lambda: disengage.is_enabled() and not engage.is_enabled())
        boxes = []
        for _ in range(5):  # the status panel refreshes 4 times a second meanwhile
            boxes.append(disengage.bounding_box())
            page.wait_for_timeout(500)
        assert boxes[0] is not None and all(b == boxes[0] for b in boxes), boxes
        disengage.click()
        assert pump(page, lambda: stack.mapper.engagement() and not stack.mapper.engagement().engaged)
        assert pump(page, lambda: page.get_by_text("DISENGAGED", exact=True).count() > 0)
        assert "disengaged by request" in body_text(page)
        assert pump(page, lambda: engage.is_enabled() and not disengage.is_enabled())
        assert disengage.bounding_box() == boxes[0]

        def mapped(cycles: int) -> bool:
            seq = stack.mapper.last_cycle().seq  # type: ignore[union-attr]
            return pump(page, lambda: stack.mapper.last_cycle().seq > seq + cycles)  # type: ignore[union-attr]

        assert mapped(20)  # commands in flight when the mapper disengaged arrive meanwhile
        n = len(commands)
        assert mapped(20)  # still mapping ...
        assert len(commands) == n  # ... but commanding nothing
        scene = stack.dashboard.hands[0].scene
        assert scene.labels["robot"].text == ROBOT_LABELS["held"]  # the drawing says it is the last command
        shown, robot_target = stack.mapper.last_cycle().command, stack.robot.state().target  # type: ignore[union-attr]
        np.testing.assert_allclose(shown, robot_target, atol=1e-12)  # what the robot got, not the mapping's result
        engage.click()
        assert pump(page, lambda: stack.mapper.engagement().engaged), "Engage did not engage"  # type: ignore[union-attr]
        assert pump(page, lambda: len(commands) > n + 5), "commands did not resume after Engage"
        assert stack.mapper.engagement().engaged  # type: ignore[union-attr]
        assert disengage.bounding_box() == boxes[0]
        assert pump(page, lambda: scene.labels["robot"].text == ROBOT_LABELS["commanded"])
    finally:
        sub.undeclare()
        stack.mapper.set_engaged(True)


SOAK_S = 120.0  # [s] two clients working the page


def test_two_clients_working_the_page_for_minutes_fail_no_tick(client, stack, browser, observer):
    """Two browsers for two minutes, as two operators: one presses slider keys (configurations go to the
    mapper), the other switches tabs and view options (scene and GUI updates from viser's threads) while the
    dashboard thread poses the scene 30 times a second: no tick fails, and both pages keep updating."""
    from browser import open_dashboard

    assert stack.dashboard is not None
    other = open_dashboard(browser, stack.dashboard.url, timeout_s=PAGE_TIMEOUT_S, viewport=VIEWPORT)
    page, second = client.page, other.page
    presses = toggles = 0
    try:
        assert pump(page, lambda: stack.dashboard.stats().clients == 2)
        before = stack.dashboard.stats()
        thumb = lower_bound_thumb(page)
        points_box = second.get_by_role("checkbox", name="feature points")
        t_end = time.monotonic() + SOAK_S
        while time.monotonic() < t_end or presses < 6:  # (a loaded machine takes up to a minute a round)
            thumb.focus()
            for key in ("ArrowRight", "ArrowLeft"):  # up a step and back: it ends where it began
                thumb.press(key, delay=0)
            presses += 2
            second.get_by_role("tab", name="View").click()
            points_box.click()
            toggles += 1
            second.get_by_role("tab", name="Mapping").click()
            page.wait_for_timeout(200)
        after = stack.dashboard.stats()
        assert after.failed_ticks == before.failed_ticks == 0, stack.dashboard.fault_warning()
        assert after.scene_updates > before.scene_updates + 10 * SOAK_S / deadline_s(1.0), (before, after)
    finally:
        if toggles % 2:
            second.get_by_role("tab", name="View").click()
            points_box.click()
        other.close()
    assert pump(page, lambda: lower_bound_thumb(page).get_attribute("aria-valuenow") == "0.5")
    assert pump(page, lambda: config_over_zenoh(observer, stack)["lo"] == pytest.approx([0.5] * N_JOINTS))


@pytest.mark.process
def test_the_status_says_when_the_robot_s_own_velocity_limit_holds_it_back(client, stack, observer):
    """With the mapper disengaged, another publisher on robot/command jumps the MuJoCo robot between
    two far poses every 0.1 s: its velocity limit ramps every joint, and the status panel names
    the joints held back; once the jumps stop and the robot reaches its target, the line goes."""
    page = client.page
    assert stack.robot is not None and stack.mapper is not None
    lo, hi = stack.robot.hand.limits.T
    poses = (lo + 0.1 * (hi - lo), lo + 0.9 * (hi - lo))
    sender, done = JointSender(observer, stack.config.keys.robot_command), threading.Event()

    def jump() -> None:
        seq = 0
        while not done.wait(0.1):
            seq += 1
            sender.send(poses[seq % 2], seq)

    stack.mapper.set_engaged(False)
    jumper = threading.Thread(target=jump, daemon=True)
    try:
        assert wait_until(lambda: not stack.mapper.engagement().engaged)  # type: ignore[union-attr]
        jumper.start()
        limiting = re.compile(r"velocity limit holds back (\d+) joints?, up to ([\d.]+)° \((\w+)\)")
        seen: list[re.Match] = []  # the line as first read: a starved jumper lets the robot catch up (the line goes)
        assert pump(page, lambda: seen.extend(limiting.finditer(body_text(page))) or seen), body_text(page)[-800:]
        n, gap, joint = seen[0].groups()
        # a setpoint inside the limits is at most 90% of a range from either pose (the first jump starts
        # wherever the mapper left the robot)
        assert 1 <= int(n) <= N_JOINTS and 0 < float(gap) <= np.degrees(0.9 * (hi - lo)).max() + 0.1
        assert joint in JOINT_NAMES
        done.set()
        jumper.join()
        assert pump(page, lambda: "velocity limit" not in body_text(page)), "the line stayed after the robot arrived"
    finally:
        done.set()
        stack.mapper.set_engaged(True)


@pytest.mark.process
def test_moving_the_lower_bound_changes_the_mapper_configuration(client, stack, observer):
    page = client.page
    keys = stack.config.keys
    assert config_over_zenoh(observer, stack)["lo"] == [0.5] * N_JOINTS
    metrics: list[dict] = []
    sub = observer.declare_subscriber(keys.mapper_metrics, lambda s: metrics.append(json.loads(s.payload.to_bytes())))
    try:
        version0 = stack.mapper.counters()["config_version"]
        thumb = lower_bound_thumb(page)
        thumb.focus()
        for _ in range(4):  # 0.5 -> 0.7 in steps of 0.05, faster than the mapper answers (no wait between keys)
            thumb.press("ArrowRight", delay=0)
        assert pump(page, lambda: config_over_zenoh(observer, stack)["lo"] == pytest.approx([0.7] * N_JOINTS)), (
            f"mapper/config still says lo = {config_over_zenoh(observer, stack)['lo'][:2]}..."
        )
        assert thumb.get_attribute("aria-valuenow") == "0.7"  # no accepted echo moved it back
        # the metrics of the following cycles: a new configuration version, and every k inside [0.7, 1.5]
        start = len(metrics)

        def applied() -> bool:
            new = [m for m in metrics[start:] if "k" in m and m["config_version"] > version0]
            return len(new) >= 5 and all(min(m["k"]) >= 0.7 - 1e-12 for m in new[-5:])

        assert pump(page, applied), "the metrics do not show the new lower bound"
        # an invalid lower bound (above hi = 1.5) is shown as an error and not applied
        thumb.press("End")
        assert pump(page, lambda: page.get_by_text("lo must be below hi", exact=False).count() > 0), (
            "the refused setting is not shown in the page"
        )
        assert page.get_by_text("not applied", exact=False).count() > 0
        assert config_over_zenoh(observer, stack)["lo"] == pytest.approx([0.7] * N_JOINTS)
        # ... and the slider shows the value in force again at once (before: the refused 2 stayed on screen)
        assert pump(page, lambda: thumb.get_attribute("aria-valuenow") == "0.7", timeout=5), thumb.get_attribute(
            "aria-valuenow"
        )
    finally:
        sub.undeclare()
        stack.mapper.update_config({"lo": 0.5})
    # a change from elsewhere (here: the mapper directly) shows up in the page
    assert pump(page, lambda: lower_bound_thumb(page).get_attribute("aria-valuenow") == "0.5")


@pytest.mark.process
def test_the_weights_dropdown_and_a_finger_slider_reach_the_mapper(client, stack, observer):
    """A preset picked in the page goes to mapper/config, the status line names the weights in force;
    a finger's slider makes the weights custom (1 - focus on the finger's base..DIP points)."""
    page = client.page
    try:
        page.locator("input[value='power']").first.click()
        page.get_by_role("option", name="pinch", exact=True).click()
        assert pump(page, lambda: config_over_zenoh(observer, stack)["weights"] == "pinch"), "pinch not applied"
        assert pump(page, lambda: "weights pinch, weighted D" in body_text(page)), "the status does not say pinch"
        page.get_by_text(FOCUS_FOLDER, exact=True).click()
        index = page.locator('[role="slider"][aria-valuemin="0"][aria-valuemax="1"]').nth(1)
        index.wait_for(state="visible")  # the folder is open: a thumb in a closed one takes no focus (and no key)
        assert pump(page, lambda: index.get_attribute("aria-valuenow") == "0.85"), "pinch's index focus not shown"
        index.press("ArrowRight")  # (press focuses the thumb first)

        def custom() -> bool:
            weights = config_over_zenoh(observer, stack)["weights"]
            return isinstance(weights, list) and weights[6:11] == pytest.approx([0.1, 0.1, 0.1, 0.1, 1.0])

        assert pump(page, custom), f"weights are {config_over_zenoh(observer, stack)['weights']}"
        assert pump(page, lambda: page.locator("input[value='custom']").count() > 0), "the dropdown does not say custom"
        assert pump(page, lambda: stack.mapper.last_cycle().result.weights == "custom")  # type: ignore[union-attr]
    finally:
        stack.mapper.update_config({"weights": "power"})
    assert pump(page, lambda: page.locator("input[value='power']").count() > 0)


@pytest.mark.process
def test_levenberg_is_one_click_away_in_the_optimizer_dropdown(client, stack, observer):
    """Picking levenberg in the page puts it on mapper/config, and the mapper's cycles run it."""
    page = client.page
    try:
        page.locator("input[value='golden']").first.click()
        page.get_by_role("option", name="levenberg", exact=True).click()
        assert pump(page, lambda: config_over_zenoh(observer, stack)["optimizer"] == "levenberg"), "not applied"
        assert pump(page, lambda: stack.mapper.last_cycle().config.optimizer == "levenberg")  # type: ignore[union-attr]
    finally:
        stack.mapper.update_config({"optimizer": "golden"})
    assert pump(page, lambda: page.locator("input[value='golden']").count() > 0)


@pytest.mark.process
@pytest.mark.parametrize(
    ("label", "field", "weight"),
    [("keep pinches", "pinch_weight", PINCH_WEIGHT), ("keep fingers apart", "collision_weight", COLLIDE_WEIGHT)],
)
def test_keep_pinches_and_keep_fingers_apart_are_one_click_each(client, stack, observer, label, field, weight):
    """The checkbox puts its term's weight on mapper/config (and 0 when cleared), and the mapper's cycles run
    with it."""
    page = client.page
    box = page.get_by_role("checkbox", name=label)
    try:
        box.click()
        assert pump(page, lambda: config_over_zenoh(observer, stack)[field] == weight), f"{label} not applied"
        assert pump(page, lambda: getattr(stack.mapper.last_cycle().config, field) == weight)  # type: ignore[union-attr]
        assert box.is_checked()
        box.click()
        assert pump(page, lambda: config_over_zenoh(observer, stack)[field] == 0.0), f"{label} not cleared"
    finally:
        stack.mapper.update_config({field: 0.0})
    assert pump(page, lambda: not box.is_checked())


@pytest.mark.process
def test_switching_the_demo_motion_changes_the_glove_stream(client, stack, observer):
    page = client.page
    keys = stack.config.keys
    human = stack.mapper.human
    messages: list = []
    lock = threading.Lock()

    def on_glove(sample) -> None:
        with lock:
            messages.append(decode_joints(sample.payload.to_bytes()))

    sub = observer.declare_subscriber(keys.glove_joints, on_glove)
    try:
        stack.glove.resume()
        page.get_by_role("tab", name="Demo").click()
        assert pump(page, lambda: len(messages) > 20), "no glove messages reach the observer"
        page.locator("input[value='pinch_power']").first.click()
        page.get_by_role("option", name="wave", exact=True).click()
        assert pump(page, lambda: stack.glove.status().source == "wave"), "the glove did not switch"
        with lock:
            n_switch = len(messages)
        # after the switch the stream restarts at source time 0 and, once blended, is exactly the wave motion
        assert pump(page, lambda: len(messages) > n_switch + 120)
        with lock:
            received = list(messages)
        wave = make_motion("wave", seed=stack.config.glove.seed, limits=human.limits)
        pinch = make_motion("pinch_power", seed=stack.config.glove.seed, limits=human.limits)
        restart = next(
            i for i in range(1, len(received)) if received[i].extra["t_source"] < received[i - 1].extra["t_source"]
        )
        before, after = received[:restart], received[restart:]
        for m in before[-10:]:
            assert np.allclose(m.position, pinch(m.extra["t_source"]), atol=1e-9)
        settled = [m for m in after if m.extra["t_source"] > BLEND_S + 0.05]
        assert len(settled) > 20
        for m in settled:
            assert np.allclose(m.position, wave(m.extra["t_source"]), atol=1e-9)
        assert not np.allclose(settled[-1].position, pinch(settled[-1].extra["t_source"]), atol=1e-3)
    finally:
        sub.undeclare()
        stack.glove.set_motion("pinch_power")
        stack.glove.pause()
        page.get_by_role("tab", name="Mapping").click()


@pytest.mark.process
def test_two_clients_both_receive_updates_and_a_late_one_sees_the_current_state(client, stack, browser, observer):
    from browser import open_dashboard

    # change the configuration over Zenoh (a put by an external node) before the second client connects
    observer.put(stack.config.keys.mapper_config, json.dumps({"lo": 0.6}).encode())
    assert wait_until(lambda: stack.mapper.mapper_config.lo == (0.6,) * N_JOINTS, timeout=30)
    assert pump(client.page, lambda: lower_bound_thumb(client.page).get_attribute("aria-valuenow") == "0.6")
    fair_browsers()
    second = open_dashboard(  # a second software-WebGL page beside the first has taken over 120 s to load under load
        browser,
        stack.dashboard.url,
        timeout_s=PAGE_TIMEOUT_S,
        viewport=VIEWPORT,
        load_timeout_s=deadline_s(COLD_START_S),
    )
    stack.glove.resume()
    try:
        assert lower_bound_thumb(second.page).get_attribute("aria-valuenow") == "0.6"
        assert pump(second.page, lambda: stack.dashboard.stats().clients == 2)
        first0, second0 = client.received()["scene"], second.received()["scene"]

        def both_updated() -> bool:
            return client.received()["scene"] >= first0 + 10 and second.received()["scene"] >= second0 + 10

        assert pump(second.page, both_updated), (
            f"scene updates since the second client came: first {client.received()['scene'] - first0}, "
            f"second {second.received()['scene'] - second0} (of 10 each)"
        )

        def seq_shown(page) -> int:
            text = page.get_by_text("seq", exact=False).first.inner_text()
            return int(text.rsplit("seq", 1)[1].split()[0].strip(","))

        s1, s2 = seq_shown(client.page), seq_shown(second.page)
        assert pump(second.page, lambda: seq_shown(client.page) > s1 and seq_shown(second.page) > s2)
    finally:
        stack.glove.pause()
        second.close()
        stack.mapper.update_config({"lo": 0.5})


def _record_and_save(page, stack, suffix: str, tmp_path) -> Path:
    """Record until 100 rows or messages are written, stop; the saved file (named by the server, in the
    recordings directory), checked against the download the browser got."""
    recordings, recorder = stack.dashboard.config.recordings, stack.dashboard.hands[0].recorder
    before = set(recordings.glob(f"*{suffix}"))
    # one pointer click (the status panel is below the controls: its changes never move the button)
    record = page.get_by_role("button", name="Record", exact=True)
    record.click()
    assert pump(page, lambda: recorder.status() is not None), (
        f"Record started no recording; the page's notice: {controls_of(stack).notices.notices().get('record')}"
    )
    assert pump(page, lambda: (s := recorder.status()) is not None and s.rows >= 100), recorder.status()
    with page.expect_download(timeout=browser_timeout_ms(60)) as download:
        page.get_by_role("button", name="Stop and save").click()
    (saved,) = set(recordings.glob(f"*{suffix}")) - before
    assert pump(page, lambda: page.get_by_text(f"to {saved.name}; it is in the replay list", exact=False).count() > 0)
    assert re.fullmatch(rf"handmap-\d{{8}}-\d{{6}}(-\d+)?{re.escape(suffix)}", saved.name), saved.name
    assert download.value.suggested_filename == saved.name
    downloaded = tmp_path / f"downloaded{suffix}"
    download.value.save_as(downloaded)
    assert downloaded.read_bytes() == saved.read_bytes()
    return saved


@pytest.mark.process
def test_record_saves_mcap_or_the_chosen_csv_which_map_reads_and_the_replay_list_offers(client, stack, tmp_path):
    from app.cli import main
    from app.recording.mcap_file import glove_trajectory

    page = client.page
    stack.glove.resume()
    page.get_by_role("tab", name="Record").click()
    saved = _record_and_save(page, stack, ".mcap", tmp_path)  # MCAP is the default
    t, theta = glove_trajectory(saved)
    assert len(t) > 0 and np.all(np.diff(t) > 0) and theta.shape == (len(t), N_JOINTS)
    assert main(["map", str(saved), "-o", str(tmp_path / "from-mcap.csv")]) == 0
    pick(page, "file format", "CSV")
    assert pump(page, lambda: controls_of(stack).record_format.value == "CSV")
    csv_file = _record_and_save(page, stack, ".csv", tmp_path)
    header = csv_file.read_text().splitlines()[0].split(",")
    assert tuple(header) == recording_columns(JOINT_NAMES)
    t, theta = read_trajectory(csv_file)
    assert len(t) >= 100 and np.all(np.diff(t) > 0)
    assert np.all(theta >= stack.mapper.human.limits[:, 0] - 1e-6) and np.all(
        theta <= stack.mapper.human.limits[:, 1] + 1e-6
    )
    out = tmp_path / "robot.csv"
    assert main(["map", str(csv_file), "-o", str(out)]) == 0
    assert len(out.read_text().splitlines()) == len(t) + 1
    # replay it from the list the Demo tab offers
    try:
        page.get_by_role("tab", name="Demo").click()
        page.locator("label", has_text="recording").first.locator("xpath=ancestor::*[.//input][1]//input").first.click()
        page.get_by_role("option", name=saved.name, exact=True).click()
        page.get_by_role("button", name="Replay recording (loop)").click()
        assert pump(page, lambda: stack.glove.status().source == f"replay:{saved.name}"), stack.glove.status()
        assert pump(page, lambda: page.get_by_text(f"replaying '{saved.name}' (loop)", exact=False).count() > 0)
    finally:
        stack.glove.set_motion("pinch_power")
        stack.glove.pause()
        page.get_by_role("tab", name="Mapping").click()


@pytest.mark.process
def test_names_a_client_crafts_for_replay_are_refused_with_the_reason_shown(client, stack, tmp_path):
    """The page's dropdown only offers the server's list; the page's own websocket carries what a
    crafted client sends instead (the same message the dropdown sends, with another value)."""
    page = client.page
    recordings = stack.dashboard.config.recordings
    secret = tmp_path / "secret.csv"
    write_trajectory(secret)
    (recordings / "outside.csv").symlink_to(secret)
    page.get_by_role("tab", name="Demo").click()
    source = stack.glove.status().source
    controls = controls_of(stack)

    def listed() -> bool:  # the list offers the directory's files: no change of its options, which resets
        return tuple(controls.replay_name.options) == (tuple(stack.dashboard.files.names()) or (NO_RECORDINGS,))

    assert pump(page, listed)  # a value not among the options (seen under load: a late listing, replayed options[0])
    try:
        for name, reason in (
            (f"../{secret.parent.name}/secret.csv", "names a directory or '..'"),
            (str(secret), "is an absolute path"),
            ("outside.csv", "is a symlink pointing out of"),
            ("secret.csv\0.csv", "contains a NUL byte"),
        ):
            client.send_gui_update("recording", {"value": name})
            assert pump(page, lambda name=name: controls.replay_name.value == name)
            page.get_by_role("button", name="Replay recording (loop)").click()
            assert pump(page, lambda reason=reason: page.get_by_text(reason, exact=False).count() > 0), (
                f"{name!r}: the page does not say {reason!r}; the list holds {controls.replay_name.value!r}, "
                f"the glove plays {stack.glove.status().source}"
            )
            assert page.get_by_text("not done", exact=False).count() > 0
            assert stack.glove.status().source == source, f"{name!r} was replayed"
        assert "outside.csv" not in stack.dashboard.files.names()
    finally:
        (recordings / "outside.csv").unlink()
        page.get_by_role("tab", name="Mapping").click()


@pytest.mark.process
def test_an_upload_is_replayed_from_the_server_s_own_temporary_directory(client, stack, tmp_path):
    page = client.page
    trajectory = write_trajectory(tmp_path / "my trajectory.csv")  # the browser's file name is only shown
    page.get_by_role("tab", name="Demo").click()
    try:
        page.locator("input[type=file]").set_input_files(str(trajectory))
        assert pump(page, lambda: stack.glove.status().source == "replay:upload-1.csv"), stack.glove.status()
        uploads = stack.dashboard.uploads.path
        assert uploads is not None and (uploads / "upload-1.csv").read_bytes() == trajectory.read_bytes()
        assert pump(page, lambda: page.get_by_text("replaying the upload", exact=False).count() > 0)
    finally:
        stack.glove.set_motion("pinch_power")
        stack.glove.pause()
        page.get_by_role("tab", name="Mapping").click()


# ------------------------------------------------------------------------------ without a browser


@pytest.mark.process
def test_the_normalized_view_shows_what_the_mapper_measures(stack):
    """D recomputed from the normalized points the view draws equals the mapper's D of that cycle."""
    for _ in range(5):
        cycle = stack.mapper.last_cycle()
        norm = normalization(stack.mapper.human, stack.mapper.robot, cycle.config.grouping)
        frame = SceneFrame(cycle.theta_h, cycle.command, cycle.commanded, cycle.result.theta_r, None, norm,
                           stack.mapper.human.limits)  # fmt: skip
        n_h, n_r = stack.dashboard.hands[0].scene.normalized_points(frame)
        D = np.sqrt(np.mean(np.sum((n_h - n_r) ** 2, axis=1)))
        assert pytest.approx(cycle.result.D, abs=1e-9) == D
        assert np.all(np.abs(n_h) <= 1 + 1e-9)
        time.sleep(0.05)


@pytest.mark.process
def test_a_robot_never_commanded_is_not_drawn_as_commanded(tmp_path):
    """Started disengaged, the mapper maps but publishes nothing: the commanded robot is hidden and its label
    says nothing was commanded (before: it followed the operator as if commanded)."""
    dashboard = DashboardConfig(server=ServerConfig(port=free_tcp_port()), recordings=tmp_path)
    with demo_stack(dashboard, mapper=MapperNodeConfig(engaged=False, disengage_after_s=None)) as stack:
        assert stack.mapper is not None
        seq = stack.mapper.last_cycle().seq  # type: ignore[union-attr]
        assert wait_until(lambda: stack.mapper.last_cycle().seq > seq + 20)  # type: ignore[union-attr]
        cycle = stack.mapper.last_cycle()
        assert cycle is not None and cycle.command is None and not cycle.commanded
        scene = stack.dashboard.hands[0].scene
        assert wait_until(lambda: scene.labels["robot"].text == ROBOT_LABELS["none"])
        assert not scene.robot_hand.root.visible and not scene.robot_points.visible and not scene.errors.visible


@pytest.mark.process
def test_a_tick_that_raises_is_named_on_the_page_and_the_dashboard_goes_on(monkeypatch, tmp_path, caplog):
    """A scene update that raises (a bug) costs one tick, not the page: it is counted, logged with its
    traceback and named on the status panel; every other dashboard test fails on a failed tick."""
    dashboard = DashboardConfig(server=ServerConfig(port=free_tcp_port()), recordings=tmp_path)
    with demo_stack(dashboard, failed_ticks=1) as stack:
        dashboard_, scene = stack.dashboard, stack.dashboard.hands[0].scene
        real = scene.update
        raised = threading.Event()

        def update_raising_once(*args, **kwargs):
            if not raised.is_set():
                raised.set()
                raise RuntimeError("a bug in the scene update")
            return real(*args, **kwargs)

        before = dashboard_.stats()
        monkeypatch.setattr(scene, "update", update_raising_once)
        assert wait_until(raised.is_set, timeout=30)
        assert wait_until(lambda: dashboard_.stats().scene_updates > before.scene_updates + 5, timeout=30)
        assert dashboard_.stats().failed_ticks == before.failed_ticks + 1
        status = stack.dashboard.hands[0].status_md
        assert wait_until(lambda: "1 update failed (last: RuntimeError: a bug in the scene update)" in status.content)
        assert any(r.exc_info and "a bug in the scene update" in str(r.exc_info[1]) for r in caplog.records)


def test_link_poses_give_the_feature_points(human, robot):
    rng = np.random.default_rng(5)
    for hand in (human, robot):
        theta = rng.uniform(hand.limits[:, 0], hand.limits[:, 1], size=(8, N_JOINTS))
        assert np.allclose(points_from_links(link_transforms(hand, theta)), feature_points(hand, theta), atol=1e-12)


@pytest.mark.process
def test_quaternions_of_rotation_matrices():
    import viser.transforms as tf

    rng = np.random.default_rng(7)
    q = rng.normal(size=(200, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    R = np.stack([tf.SO3(qi).as_matrix() for qi in q])
    back = quat_wxyz(R)
    assert np.allclose(np.abs(np.sum(back * q, axis=1)), 1.0, atol=1e-12)
    assert np.all(back[:, 0] >= 0)
    assert np.allclose(quat_wxyz(np.diag([1.0, -1.0, -1.0])), [0, 1, 0, 0])  # 180 degrees: w = 0


def test_global_bounds_keep_per_joint_overrides():
    cfg = MapperConfig(lo=[0.5] * 19 + [0.8], hi=[1.5] * 19 + [1.2])
    assert global_bounds(cfg) == (0.5, 1.5, [19])
    changed = MapperConfig.from_dict(global_bound_change(cfg, lo=0.7), base=cfg)
    assert changed.lo == (0.7,) * 19 + (0.8,) and changed.hi == cfg.hi


def test_plot_history_is_a_bounded_window_and_the_reduction_is_relative():
    history = PlotHistory(capacity=50, n_joints=N_JOINTS)
    for i in range(120):
        history.append(Row(t=100.0 + 0.1 * i, D=0.2 if i % 2 else None, D_k1=0.4, glove_hz=100.0))
    rows = history.window(now=112.0, seconds=3.0)
    assert len(history) == 50 and 28 <= len(rows) <= 31
    assert np.all(rows[:, 0] <= 0) and np.all(rows[:, 0] >= -3.0)
    assert reduction_percent(rows) == pytest.approx(50.0)  # None repeats the previous D


def test_plot_decimation_keeps_the_peaks():
    from app.dashboard.plots import CYCLE_MS, D, decimate

    rows = np.zeros((1000, PlotHistory(1, N_JOINTS).columns))
    rows[:, 0] = np.arange(1000)
    rows[:, D] = np.arange(1000)
    rows[537, CYCLE_MS] = 9.0  # one slow cycle
    out = decimate(rows, 300)
    assert len(out) <= 301 and out[-1, 0] == 999 and out[:, CYCLE_MS].max() == 9.0
    assert np.all(np.diff(out[:, 0]) > 0)
    assert decimate(rows[:200], 300) is not None and len(decimate(rows[:200], 300)) == 200


def test_status_warns_when_values_leave_their_bounds():
    base = dict(
        zid="abcdef0123",
        peers=1,
        routers=0,
        endpoint="tcp/127.0.0.1:7447",
        glove_hz=100.0,
        stale=False,
        engaged=True,
        engage_reason="engaged by request",
        glove_source="pinch_power",
        glove_paused=False,
        seq=10,
        rejected={"glove": 0},
        dropped=0,
        out_of_order=0,
        clipped_human=0,
        cycle_ms=0.06,
        cycle_max_ms=0.3,
        latency_ms=0.4,
        state_age_s=0.01,
        state_hz=200.0,
        tracking_max_deg=0.5,
        optimizer="golden",
        D=0.02,
        D_k1=0.03,
        reduction=33.0,
        clients=1,
        recording=None,
    )
    text, warnings = render_status(StatusInputs(**base), Thresholds())
    assert warnings == [] and "all within bounds" in text and "**ENGAGED** engaged by request" in text
    assert "velocity limit" not in text
    held = render_status(StatusInputs(**base | dict(held_back={"FFJ3": 12.04, "MFJ3": 30.0})), Thresholds())
    assert "· **velocity limit** holds back 2 joints, up to 30.0° (MFJ3)" in held[0] and held[1] == []  # not a fault
    bad = base | dict(stale=True, cycle_max_ms=5.0, state_age_s=None, rejected={"glove": 3, "config": 1},
                      rejected_recent={("glove", "malformed_json"): 2, ("config", "refused"): 1},
                      tracking_max_deg=20.0, engaged=False, engage_reason="glove stale for 3 s", out_of_order=4,
                      dropped=4950, dropped_recent=3)  # fmt: skip
    text, warnings = render_status(StatusInputs(**bad), Thresholds())
    joined = " ".join(warnings)
    for word in ("stale", "5.00 ms", "no robot state", "rejected in the last 10 s: glove (malformed_json 2), "
                 "config (refused 1)", "tracking error", "disengaged (glove stale for 3 s)"):  # fmt: skip
        assert word in joined, word
    assert "stale" in text and "**DISENGAGED** glove stale for 3 s" in text and "out of order 4" in text
    assert "rejected 4 (3 in 10 s), dropped 4950 (3 in 10 s)" in text
    # totals alone (nothing rejected lately) are counted, not warned about: the warning fades
    faded = render_status(StatusInputs(**base | dict(rejected={"glove": 3}, dropped=4950)), Thresholds())
    assert faded[1] == [] and "rejected 3 (0 in 10 s), dropped 4950 (0 in 10 s)" in faded[0]

    # a starting mapper: the panel says what it waits for, not that the glove is stale
    loading = PHASES["compiling"]
    starting = base | dict(stale=True, seq=None, starting=loading)
    text, warnings = render_status(StatusInputs(**starting), Thresholds())
    assert f"**Mapper not mapping yet**: {loading}" in text
    assert warnings == [f"the mapper is not mapping yet ({loading}): the robot hand moves once it maps"]


def test_recent_counts_are_the_growth_over_the_last_ten_seconds():
    recent, key = RecentCounts(), ("glove", "not_newer")
    assert recent.update(0.0, {key: 5}) == {}  # what was counted before the panel looked is history
    assert recent.update(1.0, {key: 8}) == {key: 3}
    assert recent.update(10.5, {key: 8}) == {key: 3}  # still within 10 s of the growth
    assert recent.update(12.0, {key: 8}) == {}  # faded
    assert recent.update(13.0, {key: 9, ("config", "refused"): 1}) == {key: 1, ("config", "refused"): 1}


def test_dashboard_settings_are_checked():
    from app.dashboard.assets import DashboardError

    with pytest.raises(DashboardError, match="scene_rate_hz"):
        DashboardConfig(scene_rate_hz=0)
    with pytest.raises(DashboardError, match="port"):
        ServerConfig(port=70000)


def test_the_theme_and_assets_load():
    from app.dashboard.assets import WEB_ASSETS, help_markdown, load_theme, logo_data_url

    theme = load_theme()
    assert len(theme.fingers) == 5 and theme.brand == (31, 111, 139)
    assert (logo := logo_data_url()) is not None and logo.startswith("data:image/svg+xml;base64,")
    assert "Controls" in help_markdown()
    assert (WEB_ASSETS / "screenshot.png").is_file(), "make it with: .venv/bin/python tests/screenshot.py"


def test_the_help_says_what_record_saves_and_what_replay_offers():
    from app.dashboard.assets import help_markdown
    from app.dashboard.controls import RECORD_FORMATS
    from app.dashboard.files import SUFFIXES

    text = help_markdown()
    record = text.split("- **Record**", 1)[1].split("\n- **", 1)[0]
    assert f"`handmap-<time>.{RECORD_FORMATS[0].lower()}`" in record  # the default file format first
    files = {f: "`handmap-<time>/`" if f == "LeRobot" else f"`handmap-<time>.{f.lower()}`" for f in RECORD_FORMATS}
    assert all(name in record for name in files.values()), files  # a LeRobot dataset is a folder
    demo = text.split("- **Demo**", 1)[1].split("\n- **", 1)[0]
    assert all(suffix.lstrip(".").upper() in demo for suffix in SUFFIXES)
