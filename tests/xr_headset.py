"""An emulated headset for the headset page's tests and its benchmark: Meta's WebXR emulation runtime
(npm `iwer`, an emulated Quest 3 with hand tracking), which the README's test command installs into
`.venv/npm`, loaded into a Playwright page before the page's own scripts.

Test tooling, not part of the package: `handmap bench --xr` loads this file from the checkout.

    page = open_headset(browser, url, keypoints)    # both hands show keypoints (21, 3); in the session
    set_hands(page, other_keypoints)                # from the next XR frame on
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any

import numpy as np

from app.errors import HandmapError
from app.xr.joints import KEYPOINT_JOINTS, XR_JOINTS

IWER = Path(sys.prefix) / "npm" / "node_modules" / "iwer" / "build" / "iwer.min.js"
MIRROR = np.array([-1.0, 1.0, 1.0])  # a right hand's keypoints -> a left hand's (and iwer's right-hand poses)

SETUP = """
const device = new IWER.XRDevice(IWER.metaQuest3);
device.installRuntime({ forceInstall: true });
device.primaryInputMode = "hand";
window.handmapTest = {
  device,
  // one hand's 25 joint poses (column-major 4x4 each, in iwer's left-hand form: it mirrors a right hand)
  setHand(side, matrices) {
    const hand = device.hands[side];
    const transforms = {};
    JOINTS.forEach((name, i) => { transforms[name] = { offsetMatrix: new Float32Array(matrices[i]), radius: 0.008 }; });
    hand[IWER.P_HAND_INPUT].poses[`film-${side}`] = { jointTransforms: transforms };
    hand.poseId = `film-${side}`;
  },
};
"""


def xr_joints(keypoints: np.ndarray) -> np.ndarray:
    """25 WebXR joint positions (25, 3) carrying the 21 keypoints, each finger metacarpal joint a third
    of the way from the wrist to its MCP (handmap does not use them)."""
    joints = np.empty((25, 3))
    joints[KEYPOINT_JOINTS] = keypoints
    for f in range(1, 5):
        joints[5 * f] = keypoints[0] + (joints[5 * f + 1] - keypoints[0]) / 3.0
    return joints


def matrices(keypoints: np.ndarray) -> list[list[float]]:
    """iwer's joint offsets (25 column-major 4x4) for right-hand keypoints (21, 3) [m]: the left-hand
    form, x mirrored (iwer mirrors it back for the right hand; the left hand shows the mirror image)."""
    out = []
    for p in xr_joints(keypoints * MIRROR):
        m = np.eye(4)
        m[:3, 3] = p
        out.append(m.T.ravel().tolist())
    return out


def set_hands(page: Any, keypoints: np.ndarray) -> None:
    """Both emulated hands show the keypoints (21, 3) [m] (the left one mirrored) from the next XR frame."""
    page.evaluate(
        "([m]) => { handmapTest.setHand('left', m); handmapTest.setHand('right', m); }", [matrices(keypoints)]
    )


def open_headset(browser: Any, url: str, keypoints: np.ndarray) -> Any:
    """A new page of `browser` at url (the headset page) with the emulated Quest 3, both hands showing
    keypoints from the start, in the XR session (a click on Enter XR, as the operator's)."""
    if not IWER.is_file():
        raise HandmapError(f"no WebXR emulator at {IWER}: npm install --prefix {IWER.parents[3]} iwer@2.5.0 "
                           f"(the README's test command)")  # fmt: skip
    page = browser.new_page()
    page.add_init_script(path=str(IWER))
    page.add_init_script(script=f"const JOINTS = {json.dumps(list(XR_JOINTS))};\n{SETUP}")
    page.goto(url)
    set_hands(page, keypoints)
    page.locator("#enter:not([disabled])").click(timeout=30_000)
    return page
