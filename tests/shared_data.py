"""Data that lives in `../shared` beside the checkout (never in the repository): tests that need it
skip, naming the missing file."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

# beside the checkout, or where $HANDMAP_SHARED says (a git worktree elsewhere)
SHARED = Path(os.environ.get("HANDMAP_SHARED") or Path(__file__).resolve().parents[2] / "shared")
RECORDED_KEYPOINTS = SHARED / "data" / "mediapipe_right_hand" / "keypoints.npy"  # (621, 21, 3) MediaPipe
RECORDED_VIDEO = RECORDED_KEYPOINTS.with_name("human_hand_video.mp4")  # frame i gives RECORDED_KEYPOINTS[i]

needs_recorded_hand = pytest.mark.skipif(
    not RECORDED_KEYPOINTS.is_file(), reason=f"no recorded hand at {RECORDED_KEYPOINTS} (../shared beside the checkout)"
)
needs_recorded_video = pytest.mark.skipif(
    not (RECORDED_VIDEO.is_file() and RECORDED_KEYPOINTS.is_file()),
    reason=f"no filmed hand at {RECORDED_VIDEO} (../shared beside the checkout)",
)
