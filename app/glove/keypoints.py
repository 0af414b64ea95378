"""21-keypoint hand tracking (MediaPipe / MANO order) -> the 20 human joint angles of REFERENCE.md section 1.

The method is REFERENCE.md section 11. Per frame, a palm frame {P} from the keypoints (x: wrist ->
middle MCP, y: towards the little MCP on a right hand and towards the index MCP on a left one,
z = x × y: palmar on either). Each finger's bones, mapped into the chain coordinates of that finger
of the human model (its base map, HandModel.base_maps: a left hand's is a reflection), give:
- abd: the heading, about the chain's z (the palm normal), of the finger's flexion plane, the plane
  through z that holds the bones best (least squares), not of one bone: so it stays defined when
  the proximal bone points into the palm or past it (a fist);
- mcp, pip, dip: the bones' elevations in that plane, as differences along the chain.
Thumb keypoints CMC, MCP, IP, tip take the places of a finger's MCP, PIP, DIP, tip.

One compiled kernel (`_angles_into`) converts any number of frames, so a single frame (the camera's)
costs a few microseconds and gives exactly the numbers of a whole recording converted at once.
`keypoints_of` goes the other way on the human model itself: the keypoints a tracker would see.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from app.errors import InputError
from app.hands.kinematics import feature_points
from app.hands.model import HandModel
from app.joints import JOINT_NAMES

WRIST, INDEX_MCP, MIDDLE_MCP, LITTLE_MCP = 0, 5, 9, 17
CHAINS = np.array([[1, 2, 3, 4], [5, 6, 7, 8], [9, 10, 11, 12], [13, 14, 15, 16], [17, 18, 19, 20]])
# The flexion plane's heading counts fully once its bones' in-palm-plane spread (the RMS cosine of
# their elevation, from the least-squares fit) reaches PLANE_DEFINED; below, the abduction is scaled
# down towards 0 in proportion: a straight finger pointing into the palm has no abduction to see, and
# MediaPipe's few millimetres of jitter would otherwise set it.
PLANE_DEFINED = 0.25
WRIST_BEHIND = 0.08  # keypoints_of: the wrist lies this far behind the middle MCP, along the palm's x [m]


# The kernel's constants, one flat array (`constants`): fewer arguments make a single frame's call cheaper.
BASE_MAPS, LEFT, ZERO, LO, HI = 0, 45, 46, 66, 86  # the fields' starts; 106 in all


def constants(human: HandModel, zero: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """(106,): the human model's base maps (5, 3, 3) row-major, 1 for a left hand, the offsets
    zero (20,) subtracted [rad] and the clip lo, hi (20,) [rad] (+-inf: none)."""
    left = [1.0 if human.side == "left" else 0.0]
    return np.concatenate([human.base_maps().ravel(), left, zero, lo, hi])


@njit(cache=True, nogil=True)
def _angles_into(keypoints, c, out, clipped):
    """keypoints (T, 21, 3) [m]; c (106,) `constants`; writes out (T, 20) [rad] and adds the
    clipped angles per joint to clipped (20,). Returns the frames with a non-finite keypoint (their
    rows are NaN); a degenerate palm or finger gives NaN too."""
    bad = 0
    bone = np.empty((3, 3))  # one finger's bones in its chain coordinates
    for t in range(keypoints.shape[0]):
        kp = keypoints[t]
        if not np.isfinite(kp).all():
            bad += 1
            out[t, :] = np.nan
            continue
        # palm frame: the columns x, y, z of R_world_palm
        x0, x1, x2 = (
            kp[MIDDLE_MCP, 0] - kp[WRIST, 0],
            kp[MIDDLE_MCP, 1] - kp[WRIST, 1],
            kp[MIDDLE_MCP, 2] - kp[WRIST, 2],
        )
        n = np.sqrt(x0 * x0 + x1 * x1 + x2 * x2)
        x0, x1, x2 = x0 / n, x1 / n, x2 / n
        side = -1.0 if c[LEFT] else 1.0
        y0 = side * (kp[LITTLE_MCP, 0] - kp[INDEX_MCP, 0])
        y1 = side * (kp[LITTLE_MCP, 1] - kp[INDEX_MCP, 1])
        y2 = side * (kp[LITTLE_MCP, 2] - kp[INDEX_MCP, 2])
        along = y0 * x0 + y1 * x1 + y2 * x2
        y0, y1, y2 = y0 - along * x0, y1 - along * x1, y2 - along * x2
        n = np.sqrt(y0 * y0 + y1 * y1 + y2 * y2)
        y0, y1, y2 = y0 / n, y1 / n, y2 / n
        z0, z1, z2 = x1 * y2 - x2 * y1, x2 * y0 - x0 * y2, x0 * y1 - x1 * y0
        for f in range(5):
            A = c[BASE_MAPS + 9 * f : BASE_MAPS + 9 * f + 9].reshape(3, 3)
            total = 0.0
            for b in range(3):
                i0, i1 = CHAINS[f, b], CHAINS[f, b + 1]
                w0, w1, w2 = kp[i1, 0] - kp[i0, 0], kp[i1, 1] - kp[i0, 1], kp[i1, 2] - kp[i0, 2]
                px = w0 * x0 + w1 * x1 + w2 * x2  # the bone in {P}
                py = w0 * y0 + w1 * y1 + w2 * y2
                pz = w0 * z0 + w1 * z1 + w2 * z2
                for i in range(3):  # ... in the chain coordinates: A^T p
                    bone[b, i] = A[0, i] * px + A[1, i] * py + A[2, i] * pz
                total += bone[b, 0] ** 2 + bone[b, 1] ** 2 + bone[b, 2] ** 2
            # least-squares plane through z: the principal axis of the bones' (x, y) projections
            mxx = mxy = myy = 0.0
            for b in range(3):
                mxx += bone[b, 0] * bone[b, 0]
                mxy += bone[b, 0] * bone[b, 1]
                myy += bone[b, 1] * bone[b, 1]
            spread = np.sqrt((mxx - myy) ** 2 + 4.0 * mxy * mxy)  # largest minus smallest eigenvalue
            defined = min(1.0, np.sqrt(spread / total) / PLANE_DEFINED) if total > 0.0 else np.nan
            abd = 0.5 * np.arctan2(2.0 * mxy, mxx - myy) * defined  # heading in (-90, 90] deg
            ca, sa = np.cos(abd), np.sin(abd)
            previous = 0.0
            for b in range(3):
                cumulative = np.arctan2(-bone[b, 2], ca * bone[b, 0] + sa * bone[b, 1])
                angle = (cumulative - previous + np.pi) % (2.0 * np.pi) - np.pi
                previous = cumulative
                out[t, 4 * f + 1 + b] = angle
            out[t, 4 * f] = abd
        for j in range(20):
            v = out[t, j] - c[ZERO + j]
            if v < c[LO + j]:
                v = c[LO + j]
                clipped[j] += 1
            elif v > c[HI + j]:
                v = c[HI + j]
                clipped[j] += 1
            out[t, j] = v
    return bad


def _convert(keypoints: np.ndarray, c: np.ndarray, clipped: np.ndarray) -> np.ndarray:
    """(..., 21, 3) keypoints [m] -> (..., 20) angles [rad] through the kernel; InputError if not that."""
    keypoints = np.asarray(keypoints, dtype=np.float64)
    shape = keypoints.shape
    if shape[-2:] != (21, 3):
        raise InputError(f"keypoints must have shape (..., 21, 3), got {shape}")
    frames = np.ascontiguousarray(keypoints.reshape(-1, 21, 3))
    out = np.empty((len(frames), 20))
    if _angles_into(frames, c, out, clipped):
        raise InputError("keypoints must be finite")
    return out.reshape(*shape[:-2], 20)


def raw_angles(human: HandModel, keypoints: np.ndarray) -> np.ndarray:
    """(..., 21, 3) keypoints [m] -> (..., 20) joint angles [rad], neither calibrated nor clipped."""
    c = constants(human, np.zeros(20), np.full(20, -np.inf), np.full(20, np.inf))
    return _convert(keypoints, c, np.zeros(20, np.int64))


class KeypointAdapter:
    """Keypoints -> joint angles inside the human range of motion, abduction calibrated on a pose with
    the fingers together (REFERENCE.md section 11).

    The calibration subtracts only abduction offsets: fingers held together define zero abduction, and
    the tracker's and the operator's metacarpal spread differ from the model's by several degrees. Flexion
    is never offset: it is measured against the palm plane, which makes a straight finger zero on any
    hand, and an offset taken from a calibration frame that is not quite flat would bend every later frame.
    An angle still outside the human model's range of motion (tracker jitter, a hand more supple than the
    model) is set to the nearest limit, as the mapper would, and counted per joint in `clipped`."""

    def __init__(self, human: HandModel, calibration: np.ndarray | None = None) -> None:
        """calibration: (21, 3) keypoints of the open hand with the fingers together, or (N, 21, 3) frames
        of it (their per-joint median abductions are zero: a tracker's jitter averages out), or None."""
        self.human = human
        self.zero = np.zeros(20)  # subtracted offsets [rad]: the calibration pose's abductions, 0 elsewhere
        if calibration is not None:
            self.zero[0::4] = np.median(raw_angles(human, calibration).reshape(-1, 20)[:, 0::4], axis=0)
        self.clipped = np.zeros(20, np.int64)  # per joint, the angles set to the nearest limit so far
        self._constants = constants(human, self.zero, human.limits[:, 0], human.limits[:, 1])

    def __call__(self, keypoints: np.ndarray) -> np.ndarray:
        """(..., 21, 3) keypoints [m] -> (..., 20) joint angles [rad] in canonical order."""
        return _convert(keypoints, self._constants, self.clipped)

    def clip_summary(self, converted: int) -> str:
        """One line on `clipped` after `converted` angles, e.g. `12 of 12420 angles (0.1%) clipped to the
        range of motion: thumb_pip 9, index_pip 3`."""
        total = int(self.clipped.sum())
        joints = ", ".join(f"{JOINT_NAMES[j]} {self.clipped[j]}" for j in np.argsort(-self.clipped, kind="stable")
                           if self.clipped[j])  # fmt: skip
        share = 100.0 * total / converted if converted else 0.0
        return f"{total} of {converted} angles ({share:.1f}%) clipped to the range of motion" + (
            f": {joints}" if joints else ""
        )


def most_open_frame(human: HandModel, keypoints: np.ndarray) -> int:
    """Index of the frame (T, 21, 3) whose four fingers are least flexed."""
    raw = raw_angles(human, keypoints)
    flexion = raw[:, 4:].reshape(len(raw), 4, 4)[:, :, 1:].sum(axis=(1, 2))
    return int(np.argmax(flexion))


def keypoints_of(human: HandModel, theta: np.ndarray) -> np.ndarray:
    """The 21 keypoints (MediaPipe order) of the human model itself in pose theta (..., 20) [rad] ->
    (..., 21, 3) [m] in its palm frame: each finger's p2..p5 (REFERENCE.md section 2; on the thumb
    CMC, MCP, IP, tip) and the wrist WRIST_BEHIND behind the middle MCP. For a model whose a1 are 0
    (the human models'), raw_angles gives theta back wherever the flexion plane is defined."""
    points = feature_points(human, theta)  # (..., 26, 3): palm origin, then p1..p5 per finger
    out = np.empty((*points.shape[:-2], 21, 3))
    for f, chain in enumerate(CHAINS):
        out[..., chain, :] = points[..., 2 + 5 * f : 6 + 5 * f, :]
    out[..., WRIST, :] = out[..., MIDDLE_MCP, :] - np.array([WRIST_BEHIND, 0.0, 0.0])
    return out
