"""Forward kinematics of a robot profile's finger chains (URDF origins, revolute axes, mimic joints), compiled.

`pack_chains` turns each finger's chain, palm_link down to its end link, into one float row (5, ROW);
the compiled `chain_points_into` evaluates one finger's five feature points from the robot joint
vector q in the profile's command order, so a per-finger optimizer can call it as it calls the D-H
`finger_points_into`. Row layout (segment s = one URDF joint on the path, top first):
  row[0]                     number of segments n (0: the finger is absent)
  row[PTS + 3 i : +3]        point i: segment a, segment b, fraction f; point = (1 - f) o_a + f o_b,
                             o_s the origin of the child link of segment s (-1: the palm origin)
  row[SEG0 + SEG * s : +SEG] R_origin (9, row-major), p_origin (3) [m], axis (3), command index
                             (-1: fixed joint), mimic multiplier, mimic offset [rad]
  T_palm_child(s) = T_palm_child(s-1) @ [R_origin, p_origin] @ Rot(axis, multiplier * q[index] + offset);
the first segment's origin already holds the turn from the palm link into handmap's palm frame.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numba import njit

from app.errors import InputError
from app.hands.kinematics import feature_points
from app.hands.model import HandModel
from app.hands.profile import RobotProfile
from app.joints import FINGERS, N_POINTS

PTS, SEG0, SEG = 1, 16, 18  # offsets in a packed row: points, first segment, floats per segment
FIXED_JOINT = -1.0


@dataclass(frozen=True, eq=False)
class PackedChains:
    """The five packed finger rows of a profile. rows: (5, ROW); present: (5,) bool; n_command joints."""

    rows: np.ndarray
    present: np.ndarray
    n_command: int


def pack_chains(profile: RobotProfile) -> PackedChains:
    """Pack every present finger's chain (absent fingers get an empty row)."""
    tree, paths = profile.tree, []
    for finger in profile.fingers:
        paths.append([] if finger is None else tree.path_joints(profile.palm_link, finger.end) or [])
    rows = np.zeros((len(FINGERS), SEG0 + SEG * max(len(p) for p in paths)))
    R_palm_link = profile.R_link_palm.T
    for f, (finger, path) in enumerate(zip(profile.fingers, paths, strict=True)):
        if finger is None:
            continue
        row = rows[f]
        row[0] = len(path)
        segment_of = {profile.palm_link: -1} | {joint.child: s for s, joint in enumerate(path)}
        for i, point in enumerate(finger.points):
            row[PTS + 3 * i : PTS + 3 * i + 3] = segment_of[point.link_a], segment_of[point.link_b], point.fraction
        for s, joint in enumerate(path):
            R, p = joint.R_origin, joint.p_origin
            if s == 0:
                R, p = R_palm_link @ R, R_palm_link @ p
            index, multiplier, offset = FIXED_JOINT, 0.0, 0.0
            if joint.movable:
                leader, multiplier, offset = tree.leader(joint.name)
                index = float(profile.command_index(leader))
            row[SEG0 + SEG * s : SEG0 + SEG * (s + 1)] = [*R.ravel(), *p, *joint.axis, index, multiplier, offset]
    return PackedChains(rows, profile.present, len(profile.command_order))


@njit(cache=True, nogil=True)
def _rotation(x: float, y: float, z: float, angle: float) -> tuple[float, ...]:
    """Rotation about the unit axis (x, y, z) by angle [rad], row-major 9-tuple (Rodrigues)."""
    c, s = np.cos(angle), np.sin(angle)
    C = 1.0 - c
    return (
        c + x * x * C, x * y * C - z * s, x * z * C + y * s,
        y * x * C + z * s, c + y * y * C, y * z * C - x * s,
        z * x * C - y * s, z * y * C + x * s, c + z * z * C,
    )  # fmt: skip


@njit(cache=True, nogil=True)
def _matmul(A: tuple[float, ...], B: tuple[float, ...]) -> tuple[float, ...]:
    """Product of two row-major 3x3 matrices given as 9-tuples."""
    return (
        A[0] * B[0] + A[1] * B[3] + A[2] * B[6], A[0] * B[1] + A[1] * B[4] + A[2] * B[7],
        A[0] * B[2] + A[1] * B[5] + A[2] * B[8],
        A[3] * B[0] + A[4] * B[3] + A[5] * B[6], A[3] * B[1] + A[4] * B[4] + A[5] * B[7],
        A[3] * B[2] + A[4] * B[5] + A[5] * B[8],
        A[6] * B[0] + A[7] * B[3] + A[8] * B[6], A[6] * B[1] + A[7] * B[4] + A[8] * B[7],
        A[6] * B[2] + A[7] * B[5] + A[8] * B[8],
    )  # fmt: skip


@njit(cache=True, nogil=True)
def _stored(row: np.ndarray, b: int) -> tuple[float, ...]:
    """The row-major 3x3 matrix stored at row[b : b + 9], as a 9-tuple."""
    return (row[b], row[b + 1], row[b + 2], row[b + 3], row[b + 4], row[b + 5], row[b + 6], row[b + 7], row[b + 8])


@njit(cache=True, fastmath=False, nogil=True)
def chain_points_into(row: np.ndarray, q: np.ndarray, out: np.ndarray) -> None:
    """Feature points base, MCP, PIP, DIP, tip of one finger in the palm frame.

    row: (ROW,) packed chain; q: (n_command,) robot joints in command order [rad]; out: (5, 3) [m].
    """
    out[:] = 0.0
    R: tuple[float, ...] = (1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0)
    px, py, pz = 0.0, 0.0, 0.0
    for s in range(int(row[0])):
        b = SEG0 + SEG * s
        ox, oy, oz = row[b + 9], row[b + 10], row[b + 11]
        px, py, pz = (
            px + R[0] * ox + R[1] * oy + R[2] * oz,
            py + R[3] * ox + R[4] * oy + R[5] * oz,
            pz + R[6] * ox + R[7] * oy + R[8] * oz,
        )
        R = _matmul(R, _stored(row, b))
        j = int(row[b + 15])
        if j >= 0:
            R = _matmul(R, _rotation(row[b + 12], row[b + 13], row[b + 14], row[b + 16] * q[j] + row[b + 17]))
        for i in range(5):
            f = row[PTS + 3 * i + 2]
            if row[PTS + 3 * i] == s:
                out[i, 0] += (1.0 - f) * px
                out[i, 1] += (1.0 - f) * py
                out[i, 2] += (1.0 - f) * pz
            if row[PTS + 3 * i + 1] == s:
                out[i, 0] += f * px
                out[i, 1] += f * py
                out[i, 2] += f * pz


@njit(cache=True, nogil=True)
def _chain_points_batch(rows: np.ndarray, q: np.ndarray, out: np.ndarray) -> None:
    """rows: (5, ROW); q: (B, n_command) [rad]; out: (B, 26, 3) [m], palm origin left at zero."""
    for b in range(q.shape[0]):
        for f in range(5):
            chain_points_into(rows[f], q[b], out[b, 1 + 5 * f : 6 + 5 * f])


def chain_feature_points(chains: PackedChains | RobotProfile, q: np.ndarray) -> np.ndarray:
    """Feature Points Set of a robot hand: q (..., n_command) [rad] -> (..., 26, 3) [m] in the palm frame.

    Order as the D-H hand's: palm origin, then base, MCP, PIP, DIP, tip per finger; NaN for absent fingers.
    """
    packed = pack_chains(chains) if isinstance(chains, RobotProfile) else chains
    q = np.asarray(q, dtype=np.float64)
    if q.shape[-1:] != (packed.n_command,):
        raise InputError(f"q must have shape (..., {packed.n_command}) (the command joints), got {q.shape}")
    flat = np.ascontiguousarray(q.reshape(-1, packed.n_command))
    out = np.zeros((flat.shape[0], N_POINTS, 3))
    _chain_points_batch(packed.rows, flat, out)
    for f in np.flatnonzero(~packed.present):
        out[:, 1 + 5 * f : 6 + 5 * f] = np.nan
    return out.reshape((*q.shape[:-1], N_POINTS, 3))


def robot_feature_points(robot: HandModel | RobotProfile) -> Callable[[np.ndarray], np.ndarray]:
    """The Feature Points Set of any robot hand as a function q (..., n_command) [rad] -> (..., 26, 3) [m]
    in its palm frame (NaN for absent fingers): a D-H hand model's, or a profile's with its chains packed once."""
    if isinstance(robot, HandModel):
        return lambda q: feature_points(robot, q)
    packed = pack_chains(robot)
    return lambda q: chain_feature_points(packed, q)
