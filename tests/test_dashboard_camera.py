"""The camera in the dashboard, in a real headless Chromium: `handmap camera`'s node films a clip of the
real hand that then leaves the picture; the mapper maps its angles (they arrive as a glove's), and the
page shows the picture with the landmarks, the camera's status line and that no hand is seen.

A module of its own with a light stack (no glove, no MuJoCo robot, slow scene and plots), as
test_dashboard_lock.py: on a loaded 2-core machine a page loads next to one stack, not two.
"""

from __future__ import annotations

import numpy as np
import pytest
from dashboard_util import PAGE_TIMEOUT_S, VIEWPORT, assert_failed_ticks, body_text, fair_browsers, pump
from deadlines import deadline_s, wait_until
from shared_data import needs_recorded_video

from app.dashboard.app import DashboardConfig
from app.dashboard.server import ServerConfig
from app.mapping.node import MapperNodeConfig
from app.stack import Stack, StackConfig
from app.transport.session import SessionConfig, free_tcp_port

pytestmark = pytest.mark.process

pytest.importorskip("playwright.sync_api")

HAND_FRAMES, EMPTY_FRAMES = 30, 20
# The page's 320 x 180 picture: whether it is laid out, and its mean brightness (0-255) as the page decoded it.
_PICTURE = """() => {
  const img = [...document.querySelectorAll("img")].find(i => i.complete && i.naturalWidth === 320
                                                          && i.naturalHeight === 180);
  if (!img) return null;
  const canvas = document.createElement("canvas");
  canvas.width = 320; canvas.height = 180;
  const g = canvas.getContext("2d");
  g.drawImage(img, 0, 0);
  const d = g.getImageData(0, 0, 320, 180).data;
  let sum = 0;
  for (let k = 0; k < d.length; k += 4) sum += d[k] + d[k + 1] + d[k + 2];
  return { shown: img.getBoundingClientRect().width > 0, mean: sum / (3 * 320 * 180) };
}"""


@needs_recorded_video
def test_the_dashboard_shows_the_camera_picture_and_says_when_no_hand_is_seen(tmp_path, browser):
    import camera_util  # skips without OpenCV and mediapipe
    from browser import open_dashboard

    from app.camera.node import CameraConfig, CameraNode

    hand = camera_util.recorded_frames(180, HAND_FRAMES)
    clip = camera_util.write_clip(tmp_path / "wave.avi", hand + camera_util.empty_frames(hand[0], EMPTY_FRAMES))
    dashboard = DashboardConfig(
        server=ServerConfig(port=free_tcp_port()), scene_rate_hz=5.0, trail_rate_hz=5.0, plot_rate_hz=1.0,
        recordings=tmp_path / "recordings",
    )  # fmt: skip
    config = StackConfig(
        session=SessionConfig(listen=(f"tcp/127.0.0.1:{free_tcp_port()}",)),
        fallback_listen=False,
        mapper=MapperNodeConfig(engaged=True, disengage_after_s=None),
        glove=None,  # the camera is the glove
        robot=None,
        dashboard=dashboard,
    )
    with Stack(config) as stack:
        assert stack.dashboard is not None and stack.mapper is not None and stack.session is not None
        assert stack.wait_mapper(deadline_s(300)), stack.mapper.starting()  # a cold start compiles and sweeps
        fair_browsers()
        page = open_dashboard(browser, stack.dashboard.url, timeout_s=PAGE_TIMEOUT_S, viewport=VIEWPORT)
        try:
            assert "Camera" not in body_text(page.page)  # hidden until a picture comes
            node = CameraNode(CameraConfig(video=clip, calibration_frames=5), stack.session)
            with node:
                assert node.wait(deadline_s(300)), node.status()
            status = node.status()
            assert (status.tracked, status.no_hand) == (HAND_FRAMES, EMPTY_FRAMES)
            # the camera's angles reached the mapper as a glove's would: its newest cycle maps the held pose
            assert wait_until(lambda: stack.mapper.last_cycle() is not None, timeout=deadline_s(60))
            assert wait_until(lambda: np.array_equal(stack.mapper.last_cycle().theta_h, status.position), timeout=60)
            # the page: the status line, the warning and the picture of the last frame
            frames = HAND_FRAMES + EMPTY_FRAMES
            line = f"Camera wave.avi: frame {frames - 1}, {frames} read, no hand in {EMPTY_FRAMES}"
            assert pump(page.page, lambda: line in body_text(page.page)), body_text(page.page)
            assert f"camera sees no hand ({EMPTY_FRAMES} frames so far): the last good pose is held" in body_text(
                page.page
            )
            # the picture: 320 x 180 (the filmed 1280 x 720, downscaled), shown, the grey wall of the last frame
            assert pump(page.page, lambda: (page.page.evaluate(_PICTURE) or {}).get("mean", 0) > 60), (
                page.page.evaluate(_PICTURE)
            )
            assert page.page.evaluate(_PICTURE)["shown"]
        finally:
            page.close()
        assert_failed_ticks(stack)
