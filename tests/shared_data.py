"""Data that lives in `../shared` beside the checkout (never in the repository): tests that need it
skip, naming the missing file."""

from __future__ import annotations

from pathlib import Path

import pytest

SHARED = Path(__file__).resolve().parents[2] / "shared"
RECORDED_KEYPOINTS = SHARED / "data" / "mediapipe_right_hand" / "keypoints.npy"  # (621, 21, 3) MediaPipe

needs_recorded_hand = pytest.mark.skipif(
    not RECORDED_KEYPOINTS.is_file(), reason=f"no recorded hand at {RECORDED_KEYPOINTS} (../shared beside the checkout)"
)
