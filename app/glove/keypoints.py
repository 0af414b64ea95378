"""21-keypoint hand tracking (MediaPipe / MANO order) -> the 20 human joint angles of REFERENCE.md section 1.

Method: per frame, a palm frame {P} from the keypoints (x: wrist -> middle MCP, y: towards the
little MCP on a right hand and towards the index MCP on a left one, z = x × y: palmar on either).
Each finger's bone directions, mapped into the chain coordinates of that finger of the human model
(its base map, HandModel.base_maps: a left hand's is a reflection), are inverted through the
model's own D-H chain:
b1 ~ (c1 c2, s1 c2, -s2) gives abd and mcp, b2 and b3 give mcp+pip and mcp+pip+dip. Thumb keypoints
CMC, MCP, IP, tip take the places of a finger's MCP, PIP, DIP, tip. A calibration pose (the operator's
open, flat hand: one frame, or several whose median angles count) is subtracted, so it maps to
all-zero angles.
"""

from __future__ import annotations

import numpy as np

from app.errors import InputError
from app.hands.model import HandModel

WRIST, INDEX_MCP, MIDDLE_MCP, LITTLE_MCP = 0, 5, 9, 17
CHAINS = np.array([[1, 2, 3, 4], [5, 6, 7, 8], [9, 10, 11, 12], [13, 14, 15, 16], [17, 18, 19, 20]])


def palm_frames(keypoints: np.ndarray, side: str) -> np.ndarray:
    """(..., 21, 3) keypoints of a `side` hand -> (..., 3, 3) rotations whose columns are the palm axes x, y, z."""
    x = keypoints[..., MIDDLE_MCP, :] - keypoints[..., WRIST, :]
    x /= np.linalg.norm(x, axis=-1, keepdims=True)
    y = keypoints[..., LITTLE_MCP, :] - keypoints[..., INDEX_MCP, :]
    if side == "left":
        y = -y
    y -= np.sum(y * x, axis=-1, keepdims=True) * x
    y /= np.linalg.norm(y, axis=-1, keepdims=True)
    return np.stack([x, y, np.cross(x, y)], axis=-1)


def raw_angles(human: HandModel, keypoints: np.ndarray) -> np.ndarray:
    """(..., 21, 3) keypoints [m] -> (..., 20) joint angles [rad], before calibration."""
    keypoints = np.asarray(keypoints, dtype=np.float64)
    if keypoints.shape[-2:] != (21, 3):
        raise InputError(f"keypoints must have shape (..., 21, 3), got {keypoints.shape}")
    if not np.isfinite(keypoints).all():
        raise InputError("keypoints must be finite")
    R_world_palm = palm_frames(keypoints, human.side)
    out = np.empty((*keypoints.shape[:-2], 20))
    for f, (chain, A_palm_chain) in enumerate(zip(CHAINS, human.base_maps(), strict=True)):
        pts = keypoints[..., chain, :]  # (..., 4, 3): base joint, then three more joints/tip
        bones = np.diff(pts, axis=-2)  # (..., 3, 3)
        A_world_chain = R_world_palm @ A_palm_chain  # orthogonal: its transpose maps back
        d = np.einsum("...ji,...bj->...bi", A_world_chain, bones)  # bones in the finger's chain coordinates
        abd = _abduction(d)
        planar = d[..., :, 0] * np.cos(abd)[..., None] + d[..., :, 1] * np.sin(abd)[..., None]
        cumulative = np.arctan2(-d[..., :, 2], planar)  # q2, q2+q3, q2+q3+q4
        flex = np.diff(cumulative, axis=-1, prepend=0.0)
        out[..., 4 * f] = abd
        out[..., 4 * f + 1 : 4 * f + 4] = (flex + np.pi) % (2 * np.pi) - np.pi
    return out


def _abduction(d: np.ndarray) -> np.ndarray:
    """Abduction from bone directions d (..., 3, 3) in the finger base frame.

    From the proximal bone's heading while it lies near the palm plane; once the MCP is flexed past
    60 deg that heading is ill-conditioned, and the flexion axis (normal of the finger plane,
    -(b1 x b2 + b2 x b3) = |..| (-s1, c1, 0) for a flexing finger) gives it instead.
    """
    b1 = d[..., 0, :]
    heading = np.arctan2(b1[..., 1], b1[..., 0])
    normal = -(np.cross(d[..., 0, :], d[..., 1, :]) + np.cross(d[..., 1, :], d[..., 2, :]))
    from_normal = np.arctan2(-normal[..., 0], normal[..., 1])
    lengths = np.linalg.norm(d, axis=-1)
    steep = b1[..., 2] ** 2 > 0.75 * np.sum(b1**2, axis=-1)
    planar_enough = np.linalg.norm(normal, axis=-1) > 0.2 * lengths[..., 1] * (lengths[..., 0] + lengths[..., 2])
    return np.where(steep & planar_enough, from_normal, heading)


class KeypointAdapter:
    """Keypoints -> calibrated joint angles; the calibration pose maps to zero angles."""

    def __init__(self, human: HandModel, calibration: np.ndarray | None = None) -> None:
        """calibration: (21, 3) keypoints of the open, flat hand, or (N, 21, 3) frames of it (their
        per-joint median angles are zero: a tracker's jitter averages out), or None for no calibration."""
        self.human = human
        if calibration is None:
            self.zero = np.zeros(20)
        else:
            self.zero = np.median(raw_angles(human, calibration).reshape(-1, 20), axis=0)

    def __call__(self, keypoints: np.ndarray) -> np.ndarray:
        """(..., 21, 3) keypoints [m] -> (..., 20) joint angles [rad] in canonical order."""
        return raw_angles(self.human, keypoints) - self.zero


def most_open_frame(human: HandModel, keypoints: np.ndarray) -> int:
    """Index of the frame (T, 21, 3) whose four fingers are least flexed: a calibration candidate."""
    raw = raw_angles(human, keypoints)
    flexion = raw[:, 4:].reshape(len(raw), 4, 4)[:, :, 1:].sum(axis=(1, 2))
    return int(np.argmax(flexion))
