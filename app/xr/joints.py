"""WebXR hand joints -> the 21 keypoints of app/glove/keypoints.py (REFERENCE.md section 12).

The WebXR Hand Input API tracks 25 joints per hand, in the order of `XR_JOINTS`; each joint's pose
sits at the joint, its -z along the bone towards the fingertip. The keypoint adapter takes MediaPipe's
21 (wrist, then per finger 4 points from its base to its tip): the thumb's metacarpal joint is its
CMC, and each finger's "phalanx-proximal" joint its MCP. The four finger metacarpal joints (deep in the
palm, near the wrist) have no keypoint and are dropped. Keypoints go out in the wrist joint's frame.
"""

from __future__ import annotations

import numpy as np

from app.errors import InputError

FINGERS = ("index-finger", "middle-finger", "ring-finger", "pinky-finger")
XR_JOINTS = (
    "wrist",
    "thumb-metacarpal", "thumb-phalanx-proximal", "thumb-phalanx-distal", "thumb-tip",
    *(f"{f}-{j}" for f in FINGERS for j in ("metacarpal", "phalanx-proximal", "phalanx-intermediate",
                                             "phalanx-distal", "tip")),
)  # fmt: skip
# keypoint i of the 21 is XR joint KEYPOINT_JOINTS[i]
KEYPOINT_JOINTS = np.array([0, 1, 2, 3, 4, *(5 * f + j for f in range(1, 5) for j in range(1, 5))])


def keypoints_from_xr(positions: np.ndarray, wrist: np.ndarray) -> np.ndarray:
    """The 21 keypoints (21, 3) [m] in the wrist frame, from the 25 joint positions (25, 3) [m] and the
    wrist joint's pose (4, 4) (both in one XR reference space). InputError if not finite or not that shape."""
    positions, wrist = np.asarray(positions, dtype=np.float64), np.asarray(wrist, dtype=np.float64)
    if positions.shape != (25, 3) or wrist.shape != (4, 4):
        raise InputError(f"expected 25 joint positions (25, 3) and a wrist pose (4, 4), got {positions.shape} "
                         f"and {wrist.shape}")  # fmt: skip
    if not (np.isfinite(positions).all() and np.isfinite(wrist).all()):
        raise InputError("joint positions and the wrist pose must be finite")
    rotation, origin = wrist[:3, :3], wrist[:3, 3]
    return (positions[KEYPOINT_JOINTS] - origin) @ rotation
