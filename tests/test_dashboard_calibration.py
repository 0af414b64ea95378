"""The dashboard's calibration wizard (app/dashboard/calibration.py) in a real headless Chromium, on a real
stack (Zenoh, the mapper process, viser) with a real raw-glove node (app/glove/listen.py) beside it.

A test publisher streams the synthesized raw CyberGlove II samples (tests/raw_glove.py) of each pose on
the raw key while the test clicks Record pose and Stop pose, skipping the single-finger poses. Fitted
too early (the thumb not yet recorded) the page names the undetermined joints and Save refuses; after
the thumb poses, Fit shows the report, Save writes a calibration that recovers the true angles within
test_calibration's bound and a raw CSV with which the command shown in the page repeats the fit, and
Apply reaches the raw-glove node, whose published angles then match the truth.

A module of its own, with a light stack (no robot, no demo glove; slow scene and plot updates), as
test_dashboard_lock.py.
"""

from __future__ import annotations

import shlex
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
from dashboard_util import PAGE_TIMEOUT_S, assert_failed_ticks, body_text, fair_browsers, observer_of, pump
from deadlines import COLD_START_S, wait_until
from node_util import recording
from raw_glove import PROFILE, SUBSET, Recording, pose_rows, raw_message, synthesize
from test_calibration import MAX_ERROR_DEG, USED
from zenoh_util import REPO, wait_matched

from app.dashboard.app import DashboardConfig
from app.dashboard.calibration import CalibrationConfig
from app.dashboard.server import ServerConfig
from app.glove.listen import RawGloveNode
from app.glove.profile import load_calibration
from app.mapping.node import MapperNodeConfig
from app.stack import Stack, StackConfig
from app.transport.session import COMMAND, Session, SessionConfig, declare_publisher, free_tcp_port

pytestmark = pytest.mark.process

pytest.importorskip("playwright.sync_api")


@pytest.fixture(scope="module")
def rec(limits_deg: np.ndarray) -> Recording:
    return synthesize(limits_deg, reps=4, seed=7)


@pytest.fixture(scope="module")
def stack(tmp_path_factory) -> Iterator[Stack]:
    """Mapper and dashboard with the Calibrate tab for cyberglove2; the glove and the robot are external."""
    dashboard = DashboardConfig(
        server=ServerConfig(port=free_tcp_port()),
        scene_rate_hz=5.0, trail_rate_hz=5.0, plot_rate_hz=1.0,
        recordings=tmp_path_factory.mktemp("recordings"),
        calibration=CalibrationConfig("cyberglove2"),
    )  # fmt: skip
    config = StackConfig(
        session=SessionConfig(listen=(f"tcp/127.0.0.1:{free_tcp_port()}",)),
        fallback_listen=False,
        mapper=MapperNodeConfig(engaged=True, disengage_after_s=None),
        glove=None,
        robot=None,
        dashboard=dashboard,
    )
    with Stack(config) as s:
        yield s
        assert_failed_ticks(s)


@pytest.fixture(scope="module")
def observer(stack: Stack) -> Iterator[Session]:
    with observer_of(stack) as session:
        yield session


def test_the_wizard_records_fits_saves_and_applies_a_calibration(
    stack: Stack, browser, observer: Session, rec: Recording, tmp_path: Path
) -> None:
    from browser import open_dashboard

    dashboard = stack.dashboard
    assert dashboard is not None and dashboard.hands[0].calibration is not None
    wizard, keys = dashboard.hands[0].calibration, stack.config.keys
    raw_key = keys.glove_raw
    node = RawGloveNode(PROFILE, None, raw_key, keys, SessionConfig(connect=(stack.endpoint,)))
    publisher = declare_publisher(observer, raw_key, COMMAND)
    fair_browsers()
    client = open_dashboard(browser, dashboard.url, timeout_s=PAGE_TIMEOUT_S)
    page = client.page
    saved_dir = dashboard.config.recordings / "calibrations"

    def click(name: str, until, what: str) -> None:
        """Click the button once with the pointer (the texts that change go below the buttons) and wait."""
        page.get_by_role("button", name=name, exact=True).click()
        assert pump(page, until), f"{name}: {what}; the page says: {body_text(page)[:1500]}"

    def shows(text: str) -> bool:
        return text in body_text(page)

    try:
        with node, recording(observer, keys.glove_joints) as out:
            page.get_by_role("tab", name="Calibrate").click()
            assert pump(page, lambda: shows("raw samples on") and shows(raw_key))
            wait_matched(publisher, timeout=30)

            def heard() -> bool:  # the wizard and the node both get samples from the key
                publisher.put(raw_message(rec, 0))
                return wizard.recorder.status().raw.received > 0 and node.status().raw.received > 0

            assert wait_until(heard, timeout=30, step=0.1)
            assert pump(page, lambda: shows("samples arriving on"))
            for pose in SUBSET:
                while wizard.view().pose != pose:
                    skipped = wizard.view().pose
                    click("Skip pose", lambda s=skipped: wizard.view().pose != s, f"{skipped} is not skipped")
                assert pump(page, lambda pose=pose: shows(f"{pose}:")), pose  # its instruction
                click("Record pose", lambda pose=pose: wizard.view().recorder.recording == pose, "no take opened")
                rows = pose_rows(rec, pose)
                for i in rows:
                    publisher.put(raw_message(rec, i))
                n_rows = len(rows)
                assert wait_until(lambda n=n_rows: wizard.view().recorder.open_samples == n, timeout=30)
                click("Stop pose", lambda pose=pose: pose in wizard.view().recorder.takes, "the take is not kept")
                assert wizard.view().recorder.takes[pose] == len(rows)
                if pose == "spread":  # too early: the thumb is not recorded yet
                    click("Fit calibration", lambda: shows("undetermined: thumb_abd"), "no undetermined joints")
                    click("Save calibration", lambda: shows("these joints stay undetermined"), "no refusal")
                    assert not saved_dir.exists() or not any(saved_dir.iterdir())
            assert pump(page, lambda: shows(f"{len(pose_rows(rec, 'thumb_ext'))} samples"))
            click("Fit calibration", lambda: shows("every joint is determined"), "the fit is incomplete")
            assert shows("ThumbAb") and shows("residual [deg]")
            click("Save calibration", lambda: wizard.view().saved is not None, "nothing saved")
            saved = wizard.view().saved
            assert saved is not None and saved.toml.parent == saved_dir and saved.csv.exists()
            assert pump(page, lambda: shows(saved.command))
            click("Apply to the glove node", lambda: shows("applied: the raw-glove node"), "not applied")
            assert node.status().calibrations_applied == 1
            later = np.flatnonzero(rec.rep >= 2)[::40]
            start = out.count(keys.glove_joints)
            for n, i in enumerate(later, 1):  # one at a time: the node is newest-wins
                publisher.put(raw_message(rec, i))
                assert wait_until(lambda n=n: out.count(keys.glove_joints) >= start + n, timeout=10)
            got = out.joints(keys.glove_joints, start)
    finally:
        client.close()
    # the saved calibration recovers the true angles of later repetitions
    theta = np.degrees(PROFILE.channel_map(load_calibration(saved.toml, PROFILE))(rec.raw[rec.rep >= 2][:, USED]))
    assert np.abs(theta - rec.theta[rec.rep >= 2]).max() < MAX_ERROR_DEG
    # and so do the angles the node publishes once it was applied
    by_t = {float(rec.t[i]): i for i in later}
    published = np.array([np.degrees(m.position) - rec.theta[by_t[m.extra["t_source"]]] for m in got])
    assert np.abs(published).max() < MAX_ERROR_DEG
    # the command shown in the page repeats the fit offline from the saved CSV
    args = shlex.split(saved.command)
    assert args[:2] == ["handmap", "calibrate"]
    args[args.index("-o") + 1] = str(tmp_path / "again.toml")
    done = subprocess.run(
        [sys.executable, "-m", "app.cli", *args[1:]], cwd=REPO, capture_output=True, text=True, timeout=COLD_START_S
    )
    assert done.returncode == 0, done.stderr
    assert load_calibration(tmp_path / "again.toml", PROFILE) == load_calibration(saved.toml, PROFILE)
