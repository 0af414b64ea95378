"""Frames from a camera device or a video file (OpenCV), with errors that say what would have worked."""

from __future__ import annotations

import glob
import time
from pathlib import Path

import cv2
import numpy as np

from app.errors import HandmapError

VIDEO_FORMATS = (
    "a video file OpenCV's FFmpeg decodes: .mp4 / .mov (H.264, MPEG-4), .avi (MJPG, XVID), .mkv, .webm (VP8, VP9)"
)
DEFAULT_FPS = 30.0  # for a source that does not say its frame rate


class VideoError(HandmapError):
    """A camera or video file that cannot be opened or read (names it and what would work)."""


class Video:
    """One open camera or video file; `read()` gives its frames in order."""

    def __init__(self, capture: cv2.VideoCapture, name: str, is_file: bool, first: np.ndarray | None = None) -> None:
        """first: the first frame, when opening read it already."""
        self._capture, self.name, self.is_file, self._first = capture, name, is_file, first
        fps = capture.get(cv2.CAP_PROP_FPS)
        self.fps = float(fps) if np.isfinite(fps) and 1.0 <= fps <= 1000.0 else DEFAULT_FPS  # frames per second
        self.frames_read = 0
        self._t0 = time.monotonic()

    def read(self) -> tuple[float, np.ndarray] | None:
        """-> (t [s]: the frame's time in the file, or since the camera opened; (H, W, 3) uint8 BGR frame),
        or None at the end of a file (or when a camera stops delivering)."""
        frame, self._first = self._first, None
        if frame is None:
            ok, frame = self._capture.read()
            frame = frame if ok else None
        if frame is None:
            return None
        t = self.frames_read / self.fps if self.is_file else time.monotonic() - self._t0
        self.frames_read += 1
        return t, frame

    def close(self) -> None:
        self._capture.release()


def open_video(path: Path) -> Video:
    """A video file; raises VideoError naming the path and the formats that work."""
    if not path.is_file():
        what = "is a directory" if path.is_dir() else "does not exist"
        raise VideoError(f"video {path}: {what}; give {VIDEO_FORMATS}, or --device N for a camera")
    capture = cv2.VideoCapture(str(path))
    ok, first = capture.read() if capture.isOpened() else (False, None)  # some unreadable files "open"
    if not ok or first is None:
        capture.release()
        raise VideoError(f"video {path}: OpenCV cannot decode it; give {VIDEO_FORMATS}")
    return Video(capture, path.name, is_file=True, first=first)


def open_camera(device: int) -> Video:
    """Camera `device` (/dev/video<device> on Linux); raises VideoError listing the devices there are."""
    if device < 0:
        raise VideoError(f"camera device {device}: expected an index >= 0 (0 is /dev/video0)")
    capture = cv2.VideoCapture(device)
    if not capture.isOpened():
        capture.release()
        found = sorted(glob.glob("/dev/video*"))
        there = f"video devices here: {', '.join(found)}" if found else "no /dev/video* device here"
        raise VideoError(f"camera device {device} cannot be opened ({there}); or give --video FILE")
    return Video(capture, f"camera {device}", is_file=False)
