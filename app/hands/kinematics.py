"""Forward kinematics of the D-H finger family (REFERENCE.md section 2) and the Feature Points Set (section 3).

The compiled `finger_points_into` is the single implementation: the vectorized public
`feature_points` and the mapper's kernels both call it.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from app.errors import InputError
from app.hands.model import HandModel
from app.joints import N_JOINTS, N_POINTS


@njit(cache=True, fastmath=False, nogil=True)
def finger_points_into(pf: np.ndarray, th: np.ndarray, out: np.ndarray) -> None:
    """Points p1..p5 of one finger in the palm frame (a right finger's chain, mapped by the packed base
    map: the same code serves a left hand, whose map is a reflection; HandModel.base_maps).

    pf: (16,) packed finger parameters (HandModel.params row); th: (4,) abd, mcp, pip, dip [rad];
    out: (5, 3) written with p1..p5 [m].
    """
    a1, L1, L2, L3 = pf[12], pf[13], pf[14], pf[15]
    c1, s1 = np.cos(th[0]), np.sin(th[0])
    q2 = th[1]
    q23 = q2 + th[2]
    q234 = q23 + th[3]
    r2 = a1
    r3 = r2 + L1 * np.cos(q2)
    r4 = r3 + L2 * np.cos(q23)
    r5 = r4 + L3 * np.cos(q234)
    z3 = -L1 * np.sin(q2)
    z4 = z3 - L2 * np.sin(q23)
    z5 = z4 - L3 * np.sin(q234)
    rs = (0.0, r2, r3, r4, r5)
    zs = (0.0, 0.0, z3, z4, z5)
    for i in range(5):
        lx, ly, lz = c1 * rs[i], s1 * rs[i], zs[i]
        for c in range(3):
            out[i, c] = pf[3 * c] * lx + pf[3 * c + 1] * ly + pf[3 * c + 2] * lz + pf[9 + c]


@njit(cache=True, nogil=True)
def _feature_points_batch(params: np.ndarray, theta: np.ndarray, out: np.ndarray) -> None:
    """params: (5, 16); theta: (B, 20) [rad]; out: (B, 26, 3) [m], palm origin left at zero."""
    for b in range(theta.shape[0]):
        for f in range(5):
            finger_points_into(params[f], theta[b, 4 * f : 4 * f + 4], out[b, 1 + 5 * f : 6 + 5 * f])


def feature_points(hand: HandModel | np.ndarray, theta: np.ndarray) -> np.ndarray:
    """Feature Points Set of a hand: theta (..., 20) [rad] -> (..., 26, 3) [m] in the palm frame.

    hand: a HandModel or its packed (5, 16) `params()`. Order: palm origin, then p1..p5 per finger.
    """
    params = hand.params() if isinstance(hand, HandModel) else np.asarray(hand, dtype=np.float64)
    theta = np.asarray(theta, dtype=np.float64)
    if theta.shape[-1:] != (N_JOINTS,):
        raise InputError(f"theta must have shape (..., {N_JOINTS}), got {theta.shape}")
    flat = np.ascontiguousarray(theta.reshape(-1, N_JOINTS))
    out = np.zeros((flat.shape[0], N_POINTS, 3))
    _feature_points_batch(params, flat, out)
    return out.reshape((*theta.shape[:-1], N_POINTS, 3))


LINKS = ("knuckle", "proximal", "medial", "distal", "tip")  # the frames whose origins are p1..p5


def link_transforms(hand: HandModel, theta: np.ndarray) -> np.ndarray:
    """Poses of every finger link in the palm frame: theta (..., 20) [rad] -> (..., 5, 5, 4, 4).

    [..., f, i] is T_palm_link of finger f's link LINKS[i] (the D-H frame after joint i+1, the tip
    frame last), so link meshes drawn in their own frames can be posed without a URDF solver. Proper
    frames on either side: a left hand's are its right twin's as MIRROR @ T @ diag(1, 1, -1).
    """
    theta = np.asarray(theta, dtype=np.float64)
    if theta.shape[-1:] != (N_JOINTS,):
        raise InputError(f"theta must have shape (..., {N_JOINTS}), got {theta.shape}")
    batch = theta.shape[:-1]
    out = np.zeros((*batch, 5, 5, 4, 4))
    for f, finger in enumerate(hand.fingers):
        T = np.zeros((*batch, 4, 4))
        T[..., :3, :3], T[..., :3, 3], T[..., 3, 3] = finger.R_palm_base, finger.p_palm_base, 1.0
        alpha1 = hand.twist * np.pi / 2
        steps = ((0.0, 0.0), (finger.a1, alpha1), (finger.lengths[0], 0.0), (finger.lengths[1], 0.0))
        for i, (a, alpha) in enumerate(steps):
            T = T @ _dh(a, alpha, theta[..., 4 * f + i])
            out[..., f, i, :, :] = T
        out[..., f, 4, :, :] = T @ _dh(finger.lengths[2], 0.0, np.zeros(batch))
    return out


def _dh(a: float, alpha: float, q: np.ndarray) -> np.ndarray:
    """Modified D-H transform Rx(alpha) Tx(a) Rz(q), batched over q (...,) -> (..., 4, 4)."""
    c, s = np.cos(q), np.sin(q)
    ca, sa = np.cos(alpha), np.sin(alpha)
    T = np.zeros((*np.shape(q), 4, 4))
    T[..., 0, 0], T[..., 0, 1], T[..., 0, 3] = c, -s, a
    T[..., 1, 0], T[..., 1, 1], T[..., 1, 2] = ca * s, ca * c, -sa
    T[..., 2, 0], T[..., 2, 1], T[..., 2, 2] = sa * s, sa * c, ca
    T[..., 3, 3] = 1.0
    return T
