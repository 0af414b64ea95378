"""MediaPipe Hands on one frame: the 21 landmarks of one hand, in metres and in pixels.

The legacy `mediapipe.solutions.hands` graph runs the palm detector and the hand landmark model that
ship inside the mediapipe wheel (`mediapipe/modules/palm_detection`, `.../hand_landmark`; 0.10.14,
the last release that has both these models and no numpy<2 pin), so nothing is downloaded at run
time. (The Tasks API of mediapipe >= 0.10.30 needs a `.task` model file fetched from the internet.)
In video mode the detector runs until it finds a hand; then each frame's landmarks locate the next.
One hand is tracked: the first one found.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import mediapipe as mp
import numpy as np


@dataclass(frozen=True)
class Detection:
    """One tracked hand in one frame (MediaPipe / MANO keypoint order, app/glove/keypoints.py)."""

    world: np.ndarray  # (21, 3) world landmarks [m], origin near the hand's centre, camera-aligned axes
    pixels: np.ndarray  # (21, 2) image landmarks [px] in the frame (x right, y down)


class HandTracker:
    """Frames of one video, in order -> the hand in each (or None)."""

    def __init__(self, min_detection_confidence: float = 0.5, min_tracking_confidence: float = 0.5) -> None:
        self._hands = mp.solutions.hands.Hands(
            static_image_mode=False,
            max_num_hands=1,
            model_complexity=1,  # the full landmark model (0: the lite one)
            min_detection_confidence=min_detection_confidence,
            min_tracking_confidence=min_tracking_confidence,
        )

    def __call__(self, frame_bgr: np.ndarray) -> Detection | None:
        """(H, W, 3) uint8 BGR frame -> the hand in it, or None when there is none."""
        result = self._hands.process(cv2.cvtColor(frame_bgr, cv2.COLOR_BGR2RGB))
        if not result.multi_hand_world_landmarks:
            return None
        height, width = frame_bgr.shape[:2]
        world = np.array([(p.x, p.y, p.z) for p in result.multi_hand_world_landmarks[0].landmark])
        pixels = np.array([(p.x * width, p.y * height) for p in result.multi_hand_landmarks[0].landmark])
        return Detection(world=world, pixels=pixels)

    def close(self) -> None:
        self._hands.close()
