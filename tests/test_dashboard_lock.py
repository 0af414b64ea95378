"""The dashboard off localhost: every client is locked until it enters the passcode, in a real
headless Chromium on a real stack (Zenoh, the mapper process, the demo glove, viser on 0.0.0.0).

A module of its own, with a light stack (no MuJoCo robot; slow scene and plot updates): its two pages
load on a loaded 2-core machine, where next to test_dashboard.py's page and stack they did not.
"""

from __future__ import annotations

from collections.abc import Iterator

import pytest
from dashboard_util import (
    PAGE_TIMEOUT_S,
    body_text,
    config_over_zenoh,
    demo_stack,
    fair_browsers,
    input_for,
    lower_bound_thumb,
    observer_of,
    pump,
)

from app.dashboard.app import DashboardConfig
from app.dashboard.calibration import CalibrationConfig
from app.dashboard.server import ServerConfig
from app.dashboard.stack import Stack
from app.glove.node import GloveConfig
from app.joints import N_JOINTS
from app.transport.session import Session, free_tcp_port

pytest.importorskip("playwright.sync_api")
PASSCODE = "lab-passcode-7"


@pytest.fixture(scope="module")
def stack(tmp_path_factory) -> Iterator[Stack]:
    """Glove (pinch_power, 30 Hz) and mapper, no robot; the dashboard on every interface with a passcode."""
    dashboard = DashboardConfig(
        server=ServerConfig(host="0.0.0.0", port=free_tcp_port(), passcode=PASSCODE),
        scene_rate_hz=5.0, trail_rate_hz=5.0, plot_rate_hz=1.0,
        recordings=tmp_path_factory.mktemp("recordings"),
        calibration=CalibrationConfig("cyberglove2"),
    )  # fmt: skip
    with demo_stack(dashboard, robot=None, glove=GloveConfig(motion="pinch_power", rate_hz=30.0, seed=0)) as s:
        yield s


@pytest.fixture(scope="module")
def observer(stack: Stack) -> Iterator[Session]:
    with observer_of(stack) as session:
        yield session


def test_a_locked_page_can_stop_the_robot_but_not_start_it(stack, browser, observer):
    """Stopping is always allowed: on a locked page Engage is disabled, a pointer click on Disengage stops the
    commands, and so does the Esc shortcut (before: Disengage was disabled and refused on a locked page)."""
    from app.dashboard.browser import open_dashboard

    dashboard, keys = stack.dashboard, stack.config.keys
    assert dashboard is not None
    commands: list[float] = []
    sub = observer.declare_subscriber(keys.robot_command, lambda _: commands.append(1))
    fair_browsers()
    page = open_dashboard(browser, f"http://127.0.0.1:{dashboard.server.get_port()}", timeout_s=PAGE_TIMEOUT_S)
    try:
        assert "Disengage works without it" in body_text(page.page)
        engage = page.page.get_by_role("button", name="Engage", exact=True)
        disengage = page.page.get_by_role("button", name="Disengage", exact=True)
        for stop in ("click", "escape"):
            stack.mapper.set_engaged(True)
            assert pump(page.page, lambda: disengage.is_enabled() and not engage.is_enabled())
            assert pump(page.page, lambda: len(commands) > 5), "no commands while engaged"
            if stop == "click":
                disengage.click()
            else:
                page.page.keyboard.press("Escape")
            assert pump(page.page, lambda: stack.mapper.engagement().engaged is False), stop  # type: ignore[union-attr]
            assert pump(page.page, lambda: not disengage.is_enabled() and not engage.is_enabled()), stop
            seq = stack.mapper.last_cycle().seq  # type: ignore[union-attr]
            assert pump(page.page, lambda seq=seq: stack.mapper.last_cycle().seq > seq + 20)  # type: ignore[union-attr]
            n = len(commands)  # (commands in flight when it disengaged have arrived meanwhile)
            assert pump(page.page, lambda seq=seq: stack.mapper.last_cycle().seq > seq + 40)  # type: ignore[union-attr]
            assert len(commands) == n, f"{stop}: commands went on"
    finally:
        page.close()
        sub.undeclare()
        stack.mapper.set_engaged(True)


def test_off_localhost_a_client_changes_nothing_until_it_enters_the_passcode(stack, browser, observer):
    from app.dashboard.browser import open_dashboard

    dashboard = stack.dashboard
    assert dashboard is not None
    url = f"http://127.0.0.1:{dashboard.server.get_port()}"  # served on 0.0.0.0, reached over loopback
    config0 = config_over_zenoh(observer, stack)
    small = {"width": 900, "height": 560}  # two software-WebGL pages: fewer pixels to draw
    fair_browsers()
    locked = open_dashboard(browser, url, timeout_s=PAGE_TIMEOUT_S, viewport=small)
    fair_browsers()
    operator = open_dashboard(browser, url, timeout_s=PAGE_TIMEOUT_S, viewport=small)
    try:
        for c in (locked, operator):
            assert pump(c.page, lambda c=c: c.page.get_by_text("Controls locked").count() > 0)
            assert pump(c.page, lambda c=c: lower_bound_thumb(c.page).get_attribute("data-disabled") == "true")
        # the locked client sends what its widgets would (they are disabled) and what a crafted client would
        locked.send_gui_update("k lower bound", {"value": 0.9})
        locked.send_gui_update("Reset mapping to defaults", {"value": True})
        locked.send_gui_update("Record", {"value": True})
        locked.send_gui_update("motion", {"value": "wave"})
        locked.send_gui_update("Record pose", {"value": True})
        locked.send_gui_update("Skip pose", {"value": True})
        assert pump(locked.page, lambda: locked.page.get_by_text("locked: enter the passcode first").count() > 0)
        locked.page.wait_for_timeout(1000)  # room for a change to travel, if one had been made
        assert config_over_zenoh(observer, stack) == config0
        assert not dashboard.hands[0].recorder.recording and stack.glove.status().source == "pinch_power"
        calibration = dashboard.hands[0].calibration.view()
        assert (
            calibration.recorder.recording is None and calibration.pose == "rest" and not calibration.recorder.skipped
        )
        # the locked page is shown the real value again
        assert pump(locked.page, lambda: lower_bound_thumb(locked.page).get_attribute("aria-valuenow") == "0.5")
        # the operator: a wrong passcode is refused, the right one unlocks this client only
        box = input_for(operator.page, "passcode")
        box.fill("not-the-passcode")
        operator.page.get_by_role("button", name="Unlock").click()
        assert pump(operator.page, lambda: operator.page.get_by_text("wrong passcode").count() > 0)
        box.fill(PASSCODE)
        operator.page.get_by_role("button", name="Unlock").click()
        assert pump(operator.page, lambda: operator.page.get_by_text("unlocked").count() > 0)
        assert pump(operator.page, lambda: lower_bound_thumb(operator.page).get_attribute("data-disabled") is None)
        assert dashboard.passcode.failures == 1
        thumb = lower_bound_thumb(operator.page)
        thumb.focus()
        thumb.press("ArrowRight")  # 0.5 -> 0.55
        assert pump(operator.page, lambda: config_over_zenoh(observer, stack)["lo"] == pytest.approx([0.55] * N_JOINTS))
        # the other client stays locked
        assert lower_bound_thumb(locked.page).get_attribute("data-disabled") == "true"
        assert pump(locked.page, lambda: lower_bound_thumb(locked.page).get_attribute("aria-valuenow") == "0.55")
        locked.send_gui_update("k lower bound", {"value": 0.9})
        locked.page.wait_for_timeout(1000)
        assert config_over_zenoh(observer, stack)["lo"] == pytest.approx([0.55] * N_JOINTS)
    finally:
        locked.close()
        operator.close()
        stack.mapper.update_config({"lo": 0.5})
