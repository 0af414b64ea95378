"""Short videos for the camera tests, cut from the filmed hand in ../shared/data (tests/shared_data.py)
and written with OpenCV, so every test tracks a few seconds of real footage (or footage without a hand)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from shared_data import RECORDED_VIDEO

cv2 = pytest.importorskip("cv2", reason="handmap camera needs OpenCV and mediapipe: pip install -e '.[camera]'")
pytest.importorskip("mediapipe", reason="handmap camera needs mediapipe: pip install -e '.[camera]'")

FPS = 30.0


def recorded_frames(start: int, count: int) -> list[np.ndarray]:
    """Frames start .. start+count-1 of the filmed hand, (H, W, 3) uint8 BGR."""
    capture = cv2.VideoCapture(str(RECORDED_VIDEO))
    capture.set(cv2.CAP_PROP_POS_FRAMES, start)
    frames = []
    for _ in range(count):
        ok, frame = capture.read()
        assert ok, f"{RECORDED_VIDEO} has fewer than {start + count} frames"
        frames.append(frame)
    capture.release()
    return frames


def write_clip(path: Path, frames: list[np.ndarray], fps: float = FPS) -> Path:
    """frames (H, W, 3) uint8 BGR -> an MJPG .avi video at path (high quality: tracking sees the source)."""
    height, width = frames[0].shape[:2]
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), fps, (width, height))
    writer.set(cv2.VIDEOWRITER_PROP_QUALITY, 95)
    for frame in frames:
        writer.write(frame)
    writer.release()
    return path


def empty_frames(like: np.ndarray, count: int) -> list[np.ndarray]:
    """count frames of the size of `like` without a hand: the same grey wall, a little noise (seed 0)."""
    rng = np.random.default_rng(0)
    return [np.clip(128 + rng.normal(0, 4, like.shape), 0, 255).astype(np.uint8) for _ in range(count)]
