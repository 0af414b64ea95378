"""The camera picture the dashboard shows: the frame, downscaled, with the tracked hand drawn, as a JPEG."""

from __future__ import annotations

import cv2
import numpy as np

# The lines drawn between the 21 keypoints (MediaPipe order): along each finger, and the palm's outline.
BONES = (
    (0, 1), (1, 2), (2, 3), (3, 4),
    (0, 5), (5, 6), (6, 7), (7, 8),
    (5, 9), (9, 10), (10, 11), (11, 12),
    (9, 13), (13, 14), (14, 15), (15, 16),
    (13, 17), (0, 17), (17, 18), (18, 19), (19, 20),
)  # fmt: skip
BONE_BGR = (255, 255, 255)
POINT_BGR = (0, 140, 255)  # orange
TEXT_BGR = (0, 220, 255)


def picture_jpeg(
    frame_bgr: np.ndarray, pixels: np.ndarray | None, note: str, width: int = 320, quality: int = 70
) -> bytes:
    """(H, W, 3) uint8 BGR frame, (21, 2) landmarks [px] or None, a line of text -> JPEG bytes, `width` px wide."""
    scale = width / frame_bgr.shape[1]
    small = cv2.resize(frame_bgr, (width, max(1, round(frame_bgr.shape[0] * scale))), interpolation=cv2.INTER_AREA)
    if pixels is not None:
        p = np.round(pixels * scale).astype(np.int32)
        for a, b in BONES:
            cv2.line(small, tuple(p[a]), tuple(p[b]), BONE_BGR, 1, cv2.LINE_AA)
        for q in p:
            cv2.circle(small, tuple(q), 2, POINT_BGR, -1, cv2.LINE_AA)
    if note:
        cv2.putText(small, note, (4, 14), cv2.FONT_HERSHEY_SIMPLEX, 0.4, TEXT_BGR, 1, cv2.LINE_AA)
    ok, jpeg = cv2.imencode(".jpg", small, [cv2.IMWRITE_JPEG_QUALITY, quality])
    assert ok, "OpenCV encodes any uint8 BGR image as JPEG"
    return jpeg.tobytes()
