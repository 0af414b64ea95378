"""Closed-form finger kinematics against an independent product of modified D-H transforms."""

import numpy as np
import pytest

from app.errors import InputError
from app.hands.kinematics import feature_points
from app.hands.model import HandModel


def dh(a: float, alpha: float, theta: float) -> np.ndarray:
    """Modified D-H transform Rx(alpha) Tx(a) Rz(theta) (d = 0), (4, 4)."""
    ca, sa, ct, st = np.cos(alpha), np.sin(alpha), np.cos(theta), np.sin(theta)
    Rx = np.array([[1, 0, 0, 0], [0, ca, -sa, 0], [0, sa, ca, 0], [0, 0, 0, 1]])
    Tx = np.eye(4)
    Tx[0, 3] = a
    Rz = np.array([[ct, -st, 0, 0], [st, ct, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]])
    return Rx @ Tx @ Rz


def chain_points(hand: HandModel, theta: np.ndarray) -> np.ndarray:
    """(20,) -> (26, 3) by multiplying the D-H table of REFERENCE.md section 2, frame by frame."""
    out = [np.zeros(3)]
    for f, finger in enumerate(hand.fingers):
        t1, t2, t3, t4 = theta[4 * f : 4 * f + 4]
        L1, L2, L3 = finger.lengths
        T = np.eye(4)
        T[:3, :3], T[:3, 3] = finger.R_palm_base, finger.p_palm_base
        frames = []
        for a, alpha, th in ((0.0, 0.0, t1), (finger.a1, -np.pi / 2, t2), (L1, 0.0, t3), (L2, 0.0, t4), (L3, 0.0, 0.0)):
            T = T @ dh(a, alpha, th)
            frames.append(T[:3, 3].copy())
        out.extend(frames)
    return np.array(out)


@pytest.mark.parametrize("which", ["human", "robot"])
def test_closed_form_equals_dh_product(which, request):
    hand = request.getfixturevalue(which)
    rng = np.random.default_rng(7)
    theta = rng.uniform(-np.pi, np.pi, size=(200, 20))
    fast = feature_points(hand, theta)
    for i in range(len(theta)):
        np.testing.assert_allclose(fast[i], chain_points(hand, theta[i]), rtol=0, atol=1e-12)


def test_batch_shapes_and_zero_pose(human):
    theta = np.zeros((3, 4, 20))
    pts = feature_points(human, theta)
    assert pts.shape == (3, 4, 26, 3)
    index = human.fingers[1]
    tip = index.p_palm_base + index.R_palm_base @ np.array([index.a1 + sum(index.lengths), 0, 0])
    np.testing.assert_allclose(pts[1, 2, 10], tip, atol=1e-15)
    np.testing.assert_array_equal(pts[..., 0, :], 0.0)


def test_flexion_moves_fingertips_palmar(human):
    theta = np.zeros(20)
    theta[5:8] = np.radians([-40, -40, -20])  # index mcp, pip, dip flexed
    assert feature_points(human, theta)[10, 2] > 0.03


def test_wrong_shape_is_refused(human):
    with pytest.raises(InputError, match=r"\(\.\.\., 20\)"):
        feature_points(human, np.zeros(19))


def test_link_frame_origins_are_the_feature_points(human, robot):
    from app.hands.kinematics import link_transforms

    theta = np.random.default_rng(9).uniform(-2, 2, size=(7, 20))
    for hand in (human, robot):
        T = link_transforms(hand, theta)
        assert T.shape == (7, 5, 5, 4, 4)
        np.testing.assert_allclose(T[..., :3, 3].reshape(7, 25, 3), feature_points(hand, theta)[:, 1:], atol=1e-12)
        R = T[..., :3, :3]
        np.testing.assert_allclose(R @ np.swapaxes(R, -1, -2), np.broadcast_to(np.eye(3), R.shape), atol=1e-12)
        # each joint turns about its own z axis: the next frame's z equals this one's z after a pure Rz
        np.testing.assert_allclose(T[:, :, 3, :3, 2], T[:, :, 2, :3, 2], atol=1e-12)
