"""The clutch that moves a task scene's robot base (app/robot/task.py) with the operator's wrist.

Absolute poses do not transfer: the headset's reference space has its origin wherever the session
started, the scene's world has the table. So, as a surgical or industrial teleoperation clutch does,
the motion is relative: at `engage` the operator's wrist pose (R_h0, p_h0) and the base's commanded
pose (R_b0, p_b0) are tied together; afterwards the base is

    p_b = p_b0 + M (p_h - p_h0)            R_b = (M R_h R_h0^T M^T) R_b0

where M (`XR_TO_WORLD`) turns the tracker's axes into the world's: WebXR's y up, -z ahead of the
operator and +x to the right become the world's +z up, +x ahead (the way the default hand's fingers
point) and -y to the right. So a hand moved 10 cm forward moves the base 10 cm along +x, and a wrist
turned 30 deg about the vertical turns the base 30 deg about the vertical, wherever the operator
stands in the headset's space. `release` lets go: the base stays where it was last sent.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from app.errors import InputError

# the tracker's axes in the world's: v_world = XR_TO_WORLD @ v_xr (x_w = -z_xr, y_w = -x_xr, z_w = y_xr)
XR_TO_WORLD = np.array([[0.0, 0.0, -1.0], [-1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
ORTHONORMAL_TOLERANCE = 1e-3  # a wrist rotation further from orthonormal than this is not a pose


class BaseClutch:
    """Relative motion of the operator's wrist onto the base (module docstring). Not thread-safe: one owner."""

    def __init__(self, frame: np.ndarray = XR_TO_WORLD) -> None:
        """frame: (3, 3) rotation, the tracker's axes in the world's."""
        self.frame = Rotation.from_matrix(frame)
        self._anchor: tuple[np.ndarray, Rotation, np.ndarray, Rotation] | None = None  # p_h0, R_h0, p_b0, R_b0

    @property
    def engaged(self) -> bool:
        return self._anchor is not None

    def engage(self, wrist: np.ndarray, position: np.ndarray, orientation: np.ndarray) -> None:
        """Tie the operator's wrist pose (4, 4) in the tracker's space [m] to the base's pose: position (3,)
        [m], orientation (4,) quaternion w x y z, in the world. Raises InputError if the wrist is no pose."""
        p_h, R_h = wrist_pose(wrist)
        R_b = Rotation.from_quat(np.asarray(orientation, dtype=np.float64), scalar_first=True)
        self._anchor = p_h, R_h, np.asarray(position, dtype=np.float64).copy(), R_b

    def release(self) -> None:
        self._anchor = None

    def follow(self, wrist: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The base's pose for the operator's wrist pose (4, 4): position (3,) [m], quaternion (4,) w x y z.
        Raises InputError if the wrist is no pose; RuntimeError if not engaged."""
        if self._anchor is None:
            raise RuntimeError("the clutch is not engaged")
        p_h0, R_h0, p_b0, R_b0 = self._anchor
        p_h, R_h = wrist_pose(wrist)
        M = self.frame
        position = p_b0 + M.apply(p_h - p_h0)
        orientation = M * R_h * R_h0.inv() * M.inv() * R_b0
        return position, orientation.as_quat(scalar_first=True)


def wrist_pose(wrist: np.ndarray) -> tuple[np.ndarray, Rotation]:
    """Position (3,) [m] and rotation of a pose (4, 4); InputError if it is not finite, not that shape or
    its rotation part is not a rotation (within ORTHONORMAL_TOLERANCE)."""
    T = np.asarray(wrist, dtype=np.float64)
    if T.shape != (4, 4) or not np.isfinite(T).all():
        raise InputError(f"a wrist pose is a finite (4, 4) matrix; got shape {T.shape}")
    R = T[:3, :3]
    if np.abs(R.T @ R - np.eye(3)).max() > ORTHONORMAL_TOLERANCE or np.linalg.det(R) < 0:
        raise InputError("the wrist pose's rotation is not a rotation (orthonormal, determinant +1)")
    return T[:3, 3].copy(), Rotation.from_matrix(R)
