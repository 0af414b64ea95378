"""The README's picture of the headset page: the demo stack with `--xr` (both hands, MuJoCo robots) and
the emulated Quest 3 (tests/xr_headset.py) in headless Chromium, engaged, saved as a PNG.

    .venv/bin/python tests/xr_screenshot.py [-o web_assets/screenshot-xr.png]

Run it in a checkout set up by the README's test command. Both emulated hands hold a half-closed
grasp of the human model; the picture is what the session draws: the tracked joints, the robots'
commanded (cyan) and measured (grey) feature points above them, and the ENGAGE and STOP buttons.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np
from browser import headless_browser
from deadlines import wait_until
from xr_headset import open_headset

from app.glove.keypoints import keypoints_of
from app.hands.model import load_hand
from app.mapping.node import MapperNodeConfig
from app.robot.node import RobotNodeConfig
from app.stack import HandNodes, Stack, StackConfig
from app.transport.keys import Keys
from app.transport.session import SessionConfig, free_tcp_port
from app.xr.node import XrConfig

SCREENSHOT = Path(__file__).resolve().parents[1] / "web_assets" / "screenshot-xr.png"
GRASP_DEG = [5.0, 35.0, 45.0, 25.0]  # abduction, MCP, PIP, DIP of every finger


def shoot(output: Path) -> None:
    robots = {"left": "fps_hand_left", "right": "fps_hand"}
    hands = tuple(
        HandNodes(
            Keys(hand=side),
            MapperNodeConfig(human=human, robot=robots[side], engaged=True),
            robot=RobotNodeConfig(robot=robots[side]),
        )
        for side, human in (("left", "human_default_left"), ("right", "human_default"))
    )
    config = StackConfig(session=SessionConfig(listen=(f"tcp/127.0.0.1:{free_tcp_port()}",)), dashboard=None,
                         hands=hands, glove=None,
                         xr=XrConfig(port=0, calibration_frames=5, robots=robots))  # fmt: skip
    pose = keypoints_of(load_hand("human_default"), np.radians(np.tile(GRASP_DEG, 5)))
    with Stack(config) as stack, headless_browser() as browser:
        assert stack.xr is not None and stack.wait_mapper(timeout=600), "the mappers did not start"
        page = open_headset(browser, stack.xr.url, pose)
        drawn = "handmapXr.robot.left && handmapXr.robot.right && handmapXr.robot.right.measured"
        assert wait_until(lambda: page.evaluate(drawn), timeout=120), "no robot drawn"
        time.sleep(2.0)  # the robots reach the commanded pose
        page.screenshot(path=str(output))
    print(f"wrote {output}")


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("-o", "--output", type=Path, default=SCREENSHOT, help=f"default: {SCREENSHOT}")
    shoot(p.parse_args(argv).output)
    return 0


if __name__ == "__main__":
    sys.exit(main())
