"""The dashboard off localhost: every client is locked until it enters the passcode, in a real
headless Chromium on a real stack (Zenoh, the mapper process, the demo glove, viser on 0.0.0.0).

A module of its own, with a light stack (no MuJoCo robot; slow scene and plot updates): its two pages
load on a loaded 2-core machine, where next to test_dashboard.py's page and stack they did not.
"""

from __future__ import annotations

import contextlib
import logging
from collections.abc import Iterator
from typing import Any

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
from deadlines import wait_until
from viser import _messages
from viser_wire import WireClient

from app.dashboard.app import DashboardConfig
from app.dashboard.calibration import CalibrationConfig
from app.dashboard.files import MAX_FILE_BYTES
from app.dashboard.server import MESSAGE_ERRORS, ServerConfig, client_address
from app.glove.node import GloveConfig
from app.joints import N_JOINTS
from app.stack import Stack
from app.transport.session import Session, free_tcp_port

pytestmark = pytest.mark.process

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
    from browser import open_dashboard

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
    from browser import open_dashboard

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


# ------------------------------------------------------------------ uploads, spoken on the websocket

MIB = 2**20
UPLOAD = "Upload CSV and replay"


@contextlib.contextmanager
def wire_client(stack: Stack) -> Iterator[tuple[WireClient, Any, Any]]:
    """A client without a browser (tests/viser_wire.py), its server-side handle and its controls."""
    dashboard = stack.dashboard
    assert dashboard is not None
    wire = WireClient(dashboard.server.get_port())
    try:
        uuid = wire.uuid(UPLOAD)
        clients = dashboard.server.get_clients()
        client = next(c for c in clients.values() if uuid in c.gui._gui_input_handle_from_uuid)
        assert wait_until(lambda: client.client_id in dashboard.hands[0].controls)
        yield wire, client, dashboard.hands[0].controls[client.client_id]
    finally:
        wire.close()


def buffered(client: Any) -> int:
    """Bytes viser holds for the client's unfinished uploads."""
    states = list(client.gui._current_file_upload_states.values())
    return sum(len(part) for state in states for part in state["parts"].values())


def refusals(controls: Any) -> int:
    gate = getattr(controls, "upload_gate", None)
    return 0 if gate is None else gate.refusals


def start(uuid: str, transfer: str, size: int, parts: int) -> _messages.FileTransferStartUpload:
    return _messages.FileTransferStartUpload(uuid, transfer, "x.csv", "text/csv", parts, size)


def part(uuid: str, transfer: str, index: int, content: bytes) -> _messages.FileTransferPart:
    return _messages.FileTransferPart(uuid, transfer, index, content)


def test_a_locked_clients_upload_is_refused_before_viser_buffers_it(stack):
    with wire_client(stack) as (wire, client, controls):
        uuid = wire.uuid(UPLOAD)
        wire.send(start(uuid, "locked", 16 * MIB, 16))  # under the size cap: only the lock refuses it
        for i in range(15):  # an upload that never completes
            wire.send(part(uuid, "locked", i, bytes(MIB)))
        wire.send(start(uuid, "probe", 1, 1))  # handled after every part above: one client's messages keep order
        assert wait_until(lambda: refusals(controls) >= 2 or buffered(client) > 0, timeout=30)
        assert buffered(client) == 0 and client.gui._current_file_upload_states == {}
        assert refusals(controls) == 2 and wait_until(lambda: wire.said("upload refused: locked"))


def test_an_unlocked_client_uploads_and_a_too_large_upload_is_refused_early(stack):
    dashboard = stack.dashboard
    with wire_client(stack) as (wire, client, controls):
        wire.update("passcode", {"value": PASSCODE})
        wire.update("Unlock", {"value": True})
        assert wait_until(lambda: dashboard.passcode.unlocked(client.client_id), timeout=30)
        assert client_address(client) == "127.0.0.1"  # what the passcode's limit per address counts by
        uuid = wire.uuid(UPLOAD)
        wire.send(start(uuid, "huge", MAX_FILE_BYTES + 1, 65))  # declared too large: refused at once
        for i in range(8):
            wire.send(part(uuid, "huge", i, bytes(MIB)))
        assert wait_until(lambda: wire.said("upload refused: the upload has 64.0 MiB; the limit is 64 MiB"))
        wire.send(start(uuid, "liar", 1000, 4))  # declared small, then more than that: dropped at the first part
        for i in range(4):
            wire.send(part(uuid, "liar", i, bytes(MIB)))
        assert wait_until(lambda: wire.said("upload refused: the upload sent more than the 1000 bytes it announced"))
        content = b"not a trajectory,but an upload\n" * 100
        wire.send(start(uuid, "fine", len(content), 2))
        wire.send(part(uuid, "fine", 0, content[:1000]))
        wire.send(part(uuid, "fine", 1, content[1000:]))

        def saved() -> bool:
            folder = dashboard.uploads.path
            return folder is not None and any(p.read_bytes() == content for p in folder.glob("upload-*.csv"))

        assert wait_until(saved, timeout=30), "the unlocked client's upload did not arrive"
        assert buffered(client) == 0 and client.gui._current_file_upload_states == {}
        assert refusals(controls) == 2
    assert stack.glove.status().source == "pinch_power"  # (the upload was no trajectory: nothing replayed)


def test_messages_viser_cannot_apply_are_counted_in_one_line_not_a_traceback_each(stack, caplog):
    n = 60
    with caplog.at_level(logging.INFO), wire_client(stack) as (wire, _, _):
        before = MESSAGE_ERRORS.count
        for i in range(n):
            updates = {"no_such_property": i} if i % 2 else {"value": "not a number"}
            wire.update("k lower bound", updates)
        assert wait_until(lambda: MESSAGE_ERRORS.count - before == n, timeout=30), MESSAGE_ERRORS.count - before
    assert not [r for r in caplog.records if r.exc_info], "a traceback was logged"
    lines = [r.getMessage() for r in caplog.records if "client messages viser could not apply" in r.getMessage()]
    assert 1 <= len(lines) <= 4, lines  # one line per reason per 5 s, not one per message
    assert any("AssertionError" in line or "ValueError" in line for line in lines)
