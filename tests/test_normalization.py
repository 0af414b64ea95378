"""Normalization bounds are the true extremes over the human range of motion (REFERENCE.md section 4)."""

import numpy as np
import pytest
from scipy.optimize import minimize

from app.hands.kinematics import feature_points
from app.mapping.normalization import GROUPINGS, _cached_bounds, extreme_bounds, normalization
from tests.conftest import random_postures


def _corners(hand, n_random: int, seed: int) -> np.ndarray:
    """Random vertices of the range-of-motion box: where many extremes of sums of sinusoids sit."""
    lim = hand.limits
    pick = np.random.default_rng(seed).integers(0, 2, size=(n_random, 20))
    return np.where(pick == 0, lim[:, 0], lim[:, 1])


@pytest.mark.parametrize("which", ["human", "robot"])
def test_no_sample_outside_and_every_bound_attained(which, human, request):
    hand = request.getfixturevalue(which)
    b = extreme_bounds(hand, human.limits)
    samples = np.concatenate([random_postures(human, 100_000, seed=3), _corners(human, 20_000, seed=4)])
    pts = feature_points(hand, samples)
    assert np.all(pts >= b.lo - 1e-12) and np.all(pts <= b.hi + 1e-12)
    lim = human.limits
    for j in range(1, 26):
        f = (j - 1) // 5
        box = lim[4 * f : 4 * f + 4]
        for c in range(3):
            for arg, bound in ((b.argmin[j, c], b.lo[j, c]), (b.argmax[j, c], b.hi[j, c])):
                assert np.all(arg[4 * f : 4 * f + 4] >= box[:, 0]) and np.all(arg[4 * f : 4 * f + 4] <= box[:, 1])
                assert np.count_nonzero(np.delete(arg, np.s_[4 * f : 4 * f + 4])) == 0
                assert abs(feature_points(hand, arg)[j, c] - bound) < 1e-6


def test_bounds_match_dense_grid_for_two_angle_points(human, robot):
    """p3 depends on abd and mcp only: a 601 x 601 grid bounds it to ~1e-7 m independently."""
    lim = human.limits
    for hand in (human, robot):
        b = extreme_bounds(hand, lim)
        for f in range(5):
            a = np.linspace(*lim[4 * f], 601)
            m = np.linspace(*lim[4 * f + 1], 601)
            theta = np.zeros((601 * 601, 20))
            theta[:, 4 * f], theta[:, 4 * f + 1] = np.repeat(a, 601), np.tile(m, 601)
            p3 = feature_points(hand, theta)[:, 3 + 5 * f]
            j = 3 + 5 * f
            assert np.all(b.lo[j] <= p3.min(0) + 1e-12) and np.all(p3.min(0) - b.lo[j] < 2e-7)
            assert np.all(b.hi[j] >= p3.max(0) - 1e-12) and np.all(b.hi[j] - p3.max(0) < 2e-7)


def test_multistart_local_search_never_beats_the_bounds(human, robot):
    """An independent search (Powell, random starts, generic kinematics) finds nothing beyond them."""
    lim = human.limits
    rng = np.random.default_rng(11)
    b = extreme_bounds(robot, lim)
    for j in (5, 10, 15, 20, 25):  # the fingertips depend on all four angles
        f = (j - 1) // 5
        box = lim[4 * f : 4 * f + 4]
        for c in range(3):
            for sign, bound in ((1.0, b.lo[j, c]), (-1.0, b.hi[j, c])):

                def value(th, f=f, j=j, c=c, sign=sign):
                    theta = np.zeros(20)
                    theta[4 * f : 4 * f + 4] = th
                    return sign * feature_points(robot, theta)[j, c]

                for start in rng.uniform(box[:, 0], box[:, 1], size=(4, 4)):
                    res = minimize(value, start, method="Powell", bounds=box)
                    assert res.fun >= sign * bound - 1e-9  # min of sign * x over the box is sign * bound


@pytest.mark.parametrize("grouping", GROUPINGS)
def test_normalized_human_points_fill_the_unit_cube(grouping, human, robot):
    norm = normalization(human, robot, grouping)
    theta = random_postures(human, 20_000, seed=5)
    hat = norm.human(feature_points(human, theta))
    hat_r = norm.robot(feature_points(robot, theta))
    assert hat.min() >= -1 - 1e-12 and hat.max() <= 1 + 1e-12
    assert hat_r.min() >= -1 - 1e-12 and hat_r.max() <= 1 + 1e-12
    assert hat.min() < -0.9 and hat.max() > 0.9


def test_degenerate_coordinates_are_zero_in_both_hands(human, robot):
    norm = normalization(human, robot)
    theta = random_postures(human, 1000, seed=6)
    hat_h, hat_r = norm.human(feature_points(human, theta)), norm.robot(feature_points(robot, theta))
    np.testing.assert_array_equal(hat_h[:, 0], 0.0)  # palm origin
    for f in range(5):  # p1, the finger base, never moves
        np.testing.assert_array_equal(hat_h[:, 1 + 5 * f], 0.0)
        np.testing.assert_array_equal(hat_r[:, 1 + 5 * f], 0.0)
    # human p2 = p1 (a1 = 0) is fixed, so the moving robot p2 must be zeroed too
    np.testing.assert_array_equal(hat_r[:, 7], 0.0)
    assert np.ptp(feature_points(robot, theta)[:, 7, 1]) > 1e-3


def test_bounds_are_computed_once_per_pair(human, robot):
    assert extreme_bounds(robot, human.limits) is extreme_bounds(robot, human.limits)


def test_disk_cache_round_trip_and_corrupt_file(human, tmp_path, monkeypatch):
    monkeypatch.setenv("HANDMAP_CACHE_DIR", str(tmp_path))
    args = (human.params().tobytes(), human.limits.tobytes())
    _cached_bounds.cache_clear()
    fresh = _cached_bounds(*args)
    (cached,) = tmp_path.glob("bounds-*.npz")
    _cached_bounds.cache_clear()
    loaded = _cached_bounds(*args)
    np.testing.assert_array_equal(loaded.lo, fresh.lo)
    np.testing.assert_array_equal(loaded.argmax, fresh.argmax)
    cached.write_bytes(b"not an npz file")
    _cached_bounds.cache_clear()
    np.testing.assert_array_equal(_cached_bounds(*args).hi, fresh.hi)


def test_a_finger_many_human_joints_drive_gets_a_grid_within_the_budget():
    """A robot finger driven by 8 human joints (a spread actuator) swept at 17 points per joint would be 17^8
    postures (tens of GB: seen killing the test run); up to 5 joints keep the full grid."""
    from app.mapping.normalization import GRID_PER_JOINT, MAX_GRID, grid_per_joint

    assert [grid_per_joint(d) for d in range(1, 6)] == [GRID_PER_JOINT] * 5
    for d in range(6, 21):
        n = grid_per_joint(d)
        assert 3 <= n < GRID_PER_JOINT and (n**d <= MAX_GRID or n == 3) and (n + 1) ** d > MAX_GRID
