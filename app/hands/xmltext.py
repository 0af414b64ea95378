"""How numbers and rotations are written into the generated URDF and MJCF text.

Floats are written with `repr` (the shortest text that reads back to the same double), so a frame
read back from the files is the frame computed here to the last bit of its text; rotations become
URDF roll-pitch-yaw or MJCF quaternions without losing precision.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from collections.abc import Iterable

import numpy as np


def num(x: float) -> str:
    """A float as its shortest round-trip text; -0.0 is written 0.0."""
    return repr(float(x) + 0.0)


def vec(values: Iterable[float]) -> str:
    """Numbers separated by single spaces."""
    return " ".join(num(v) for v in values)


def rpy_from_matrix(R: np.ndarray) -> tuple[float, float, float]:
    """(roll, pitch, yaw) [rad] with R = Rz(yaw) @ Ry(pitch) @ Rx(roll), the URDF convention; R (3, 3)."""
    cos_pitch = math.hypot(float(R[0, 0]), float(R[1, 0]))
    pitch = math.atan2(-float(R[2, 0]), cos_pitch)
    if cos_pitch < 1e-12:  # gimbal lock: put the whole turn into roll
        return math.atan2(-float(R[1, 2]), float(R[1, 1])), pitch, 0.0
    return math.atan2(float(R[2, 1]), float(R[2, 2])), pitch, math.atan2(float(R[1, 0]), float(R[0, 0]))


def quat_from_matrix(R: np.ndarray) -> tuple[float, float, float, float]:
    """Unit quaternion (w, x, y, z), w >= 0, of a rotation matrix R (3, 3) (Shepperd's method)."""
    m = np.asarray(R, dtype=np.float64)
    trace = m[0, 0] + m[1, 1] + m[2, 2]
    candidates = (trace, m[0, 0], m[1, 1], m[2, 2])
    k = int(np.argmax(candidates))
    if k == 0:
        s = 2.0 * math.sqrt(1.0 + trace)
        q = (0.25 * s, (m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s)
    elif k == 1:
        s = 2.0 * math.sqrt(1.0 + m[0, 0] - m[1, 1] - m[2, 2])
        q = ((m[2, 1] - m[1, 2]) / s, 0.25 * s, (m[0, 1] + m[1, 0]) / s, (m[0, 2] + m[2, 0]) / s)
    elif k == 2:
        s = 2.0 * math.sqrt(1.0 + m[1, 1] - m[0, 0] - m[2, 2])
        q = ((m[0, 2] - m[2, 0]) / s, (m[0, 1] + m[1, 0]) / s, 0.25 * s, (m[1, 2] + m[2, 1]) / s)
    else:
        s = 2.0 * math.sqrt(1.0 + m[2, 2] - m[0, 0] - m[1, 1])
        q = ((m[1, 0] - m[0, 1]) / s, (m[0, 2] + m[2, 0]) / s, (m[1, 2] + m[2, 1]) / s, 0.25 * s)
    sign = -1.0 if q[0] < 0 else 1.0
    w, x, y, z = (sign * float(v) for v in q)
    return w, x, y, z


def to_text(root: ET.Element, comment: str) -> bytes:
    """An element tree as indented UTF-8 XML bytes, `comment` first inside the root, newline-terminated."""
    root.insert(0, ET.Comment(f" {comment} "))
    ET.indent(root, space="  ")
    return (
        b'<?xml version="1.0" encoding="utf-8"?>\n' + ET.tostring(root, encoding="utf-8", xml_declaration=False) + b"\n"
    )
