"""Grasp-aware weighting (`weights = "auto"`): the weight preset the human posture asks for, with hysteresis.

Two features of the human hand, from the human model's kinematics every cycle:
- closure c in [0, 1]: the flexion (MCP + PIP + DIP) of the index, middle, ring and little finger
  as a fraction of their range of motion, averaged (0: fully extended, 1: a fist);
- pinch distance d [m]: between the thumb tip and the index tip, in the palm frame.

The preset is `power` while the hand is closed (c above CLOSED_ENTER to enter, kept until c falls
below CLOSED_EXIT), else `pinch` while the tips touch (d below PINCH_ENTER_M to enter, kept until d
rises above PINCH_EXIT_M), else `precision` (an open or half-open hand: the fingertips matter). A
closed hand wins over a pinch: in a fist the thumb may rest near the index tip. The bands between
enter and exit are the hysteresis: a posture that wavers around one threshold switches once, not
every cycle. Thresholds from `human_default` on the demo motions: a pinch brings the tips within
0.5 cm at c = 0.5, a power grasp or fist reaches c = 0.8 to 0.9, an open hand c = 0.2.
"""

from __future__ import annotations

import numpy as np

from app.hands.kinematics import feature_points
from app.hands.model import HandModel

CLOSED_ENTER, CLOSED_EXIT = 0.7, 0.6  # closure that enters / leaves `power`
PINCH_ENTER_M, PINCH_EXIT_M = 0.015, 0.03  # thumb-index tip distance that enters / leaves `pinch` [m]
THUMB_TIP, INDEX_TIP = 5, 10  # feature point indices (palm origin, then p1..p5 per finger)
FLEXION = np.array([4 * f + j for f in range(1, 5) for j in (1, 2, 3)])  # mcp, pip, dip of index..little
START = "precision"  # the preset before the first posture


class GraspSelector:
    """Chooses power, pinch or precision from each posture (module docstring); remembers the last choice."""

    def __init__(self, human: HandModel) -> None:
        self._params = human.params()
        lim = human.limits[FLEXION]
        self._extended, self._span = lim[:, 1].sum() / 4, (lim[:, 1] - lim[:, 0]).sum() / 4
        self.preset = START

    def features(self, theta_h: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """theta_h (..., 20) [rad] -> closure (...,) in [0, 1] and pinch distance (...,) [m]."""
        flexion = theta_h[..., FLEXION].reshape(*theta_h.shape[:-1], 4, 3).sum(axis=-1).mean(axis=-1)
        closure = np.clip((self._extended - flexion) / self._span, 0.0, 1.0)
        p = feature_points(self._params, theta_h)
        return closure, np.linalg.norm(p[..., THUMB_TIP, :] - p[..., INDEX_TIP, :], axis=-1)

    def update(self, theta_h: np.ndarray) -> str:
        """The preset for one posture theta_h (20,) [rad], given the one before."""
        closure, distance = self.features(theta_h)
        return self._choose(float(closure), float(distance))

    def along(self, theta_h: np.ndarray) -> list[str]:
        """The presets of a trajectory theta_h (T, 20) [rad], in order, as update() would give them."""
        closure, distance = self.features(theta_h)
        return [self._choose(c, d) for c, d in zip(closure.tolist(), distance.tolist(), strict=True)]

    def _choose(self, closure: float, distance: float) -> str:
        closed = closure > (CLOSED_EXIT if self.preset == "power" else CLOSED_ENTER)
        pinched = distance < (PINCH_EXIT_M if self.preset == "pinch" else PINCH_ENTER_M)
        self.preset = "power" if closed else "pinch" if pinched else "precision"
        return self.preset
