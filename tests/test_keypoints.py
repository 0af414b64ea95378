"""The keypoint adapter (app/glove/keypoints.py): the human model's own keypoints give its angles back,
abduction stays defined through a bend, one frame at a time gives the batch's numbers, the calibration
offsets only abductions, and the clip to the range of motion is counted. Fixed seeds throughout."""

from __future__ import annotations

import numpy as np
import pytest
from shared_data import RECORDED_KEYPOINTS, needs_recorded_hand

from app.errors import InputError
from app.glove.keypoints import PLANE_DEFINED, KeypointAdapter, keypoints_of, most_open_frame, raw_angles
from app.hands.model import load_hand, mirrored

HUMAN = load_hand("human_default")
DEG = np.pi / 180.0


def _rigid(keypoints: np.ndarray, seed: int) -> np.ndarray:
    """keypoints (..., 21, 3) turned and moved by one random rigid transform: a camera's view of them."""
    rng = np.random.default_rng(seed)
    q, r = np.linalg.qr(rng.normal(size=(3, 3)))
    rotation = q * np.sign(np.diag(r))
    if np.linalg.det(rotation) < 0:
        rotation[:, 0] *= -1
    return keypoints @ rotation.T + rng.normal(size=3)


def _plane_spread(human, theta: np.ndarray) -> np.ndarray:
    """(T, 5): per finger the RMS cosine of its bones' elevation out of the palm plane, length-weighted:
    the adapter's measure of how well its flexion plane is defined (PLANE_DEFINED)."""
    lengths = np.array([f.lengths for f in human.fingers])  # (5, 3)
    flexion = theta.reshape(-1, 5, 4)[..., 1:]
    cosines = np.cos(np.cumsum(flexion, axis=-1))
    return np.sqrt((lengths**2 * cosines**2).sum(-1) / (lengths**2).sum(-1))


@pytest.mark.parametrize("side", ["right", "left"])
def test_the_models_own_keypoints_give_its_angles_back(side):
    """Random postures in the range of motion -> the model's keypoints in a camera's frame -> the same
    angles, exactly where the flexion plane is defined; elsewhere the abduction is scaled towards 0
    (never away from it or past it) and the flexions stay within a degree."""
    human = HUMAN if side == "right" else mirrored(HUMAN)
    rng = np.random.default_rng(0)
    theta = rng.uniform(human.limits[:, 0], human.limits[:, 1], size=(4000, 20))
    got = raw_angles(human, _rigid(keypoints_of(human, theta), seed=1))
    defined = _plane_spread(human, theta) >= PLANE_DEFINED  # (T, 5)
    assert 0.9 < defined.mean() < 1.0  # both kinds occur
    error = np.abs(got - theta).reshape(-1, 5, 4)
    assert error[defined].max() < 1e-9
    abd, true_abd = got[:, 0::4][~defined], theta[:, 0::4][~defined]
    assert np.all(abd * true_abd >= 0) and np.all(np.abs(abd) <= np.abs(true_abd) + 1e-12)
    assert error[~defined][:, 1:].max() < 1.0 * DEG


def test_abduction_stays_put_while_the_finger_bends_past_the_palm_normal():
    """A finger abducted 20 deg flexes at its MCP from +20 to -110 deg (PIP and DIP curled): the abduction
    reads 20 deg all the way, also past -90 deg, where its proximal bone turns to point backwards
    (that bone's own heading jumps by 180 deg there)."""
    mcp = np.radians(np.linspace(20.0, -110.0, 131))
    theta = np.zeros((len(mcp), 20))
    theta[:, 4:] = np.tile(np.radians([20.0, 0.0, -30.0, -20.0]), 4)
    theta[:, 5::4] = mcp[:, None]
    got = raw_angles(HUMAN, _rigid(keypoints_of(HUMAN, theta), seed=2))
    np.testing.assert_allclose(got[:, 4:], theta[:, 4:], rtol=0, atol=1e-9)
    proximal_heading = np.degrees(np.arctan2(np.sin(0.35) * np.cos(mcp), np.cos(0.35) * np.cos(mcp)))
    assert np.ptp(proximal_heading) > 170  # what a one-bone heading would have read


def test_a_straight_finger_pointing_into_the_palm_has_no_abduction_to_see():
    theta = np.zeros(20)
    theta[4:8] = np.radians([25.0, -90.0, 0.0, 0.0])  # index: abducted, then straight into the palm
    got = raw_angles(HUMAN, keypoints_of(HUMAN, theta))
    np.testing.assert_allclose(got[4:8], np.radians([0.0, -90.0, 0.0, 0.0]), atol=1e-9)


def test_abduction_of_noisy_fists_stays_near_the_truth():
    """MediaPipe-like jitter (2 mm per keypoint) on curled fingers (MCP -110..-60 deg, PIP -100..-40 deg):
    the abductions stay within 40 deg of the truth and within 20 deg in 99% of fingers, never flipped."""
    rng = np.random.default_rng(3)
    n = 3000
    theta = np.zeros((n, 20))
    theta[:, 0::4] = np.radians(rng.uniform(-20.0, 20.0, (n, 5)))
    theta[:, 1::4] = np.radians(rng.uniform(-110.0, -60.0, (n, 5)))
    theta[:, 2::4] = np.radians(rng.uniform(-100.0, -40.0, (n, 5)))
    theta[:, 3::4] = np.radians(rng.uniform(-70.0, 0.0, (n, 5)))
    keypoints = keypoints_of(HUMAN, theta) + rng.normal(0.0, 0.002, (n, 21, 3))
    error = np.degrees(np.abs(raw_angles(HUMAN, keypoints) - theta)[:, 4::4])  # the four fingers
    assert error.max() < 40.0 and np.percentile(error, 99) < 20.0, (error.max(), np.percentile(error, 99))


def _one_at_a_time(adapter: KeypointAdapter, keypoints: np.ndarray) -> np.ndarray:
    return np.stack([adapter(frame) for frame in keypoints])


@needs_recorded_hand
def test_one_frame_at_a_time_gives_the_batch_numbers_on_the_filmed_hand():
    keypoints = np.load(RECORDED_KEYPOINTS)
    calibration = keypoints[most_open_frame(HUMAN, keypoints)]
    batch, single = KeypointAdapter(HUMAN, calibration), KeypointAdapter(HUMAN, calibration)
    theta = batch(keypoints)
    np.testing.assert_array_equal(_one_at_a_time(single, keypoints), theta)
    np.testing.assert_array_equal(single.clipped, batch.clipped)
    np.testing.assert_array_equal(batch(keypoints.reshape(9, 69, 21, 3)).reshape(-1, 20), theta)
    assert single.clipped.sum() > 0  # the recording has angles to clip: the comparison covers the clip


def test_one_frame_at_a_time_gives_the_batch_numbers_on_the_models_keypoints():
    rng = np.random.default_rng(4)
    theta = rng.uniform(HUMAN.limits[:, 0] - 0.2, HUMAN.limits[:, 1] + 0.2, size=(500, 20))
    keypoints = _rigid(keypoints_of(HUMAN, theta), seed=5)
    batch, single = KeypointAdapter(HUMAN, keypoints[0]), KeypointAdapter(HUMAN, keypoints[0])
    np.testing.assert_array_equal(_one_at_a_time(single, keypoints), batch(keypoints))
    np.testing.assert_array_equal(single.clipped, batch.clipped)


@needs_recorded_hand
def test_the_filmed_hands_abductions_stay_anatomical():
    """Uncalibrated, every abduction of the filmed hand lies within 50 deg of the palm's x (a one-bone
    heading read 91 deg on its ring finger); calibrated, under 5% of all angles need the clip."""
    keypoints = np.load(RECORDED_KEYPOINTS)
    assert np.abs(np.degrees(raw_angles(HUMAN, keypoints)[:, 0::4])).max() < 50.0
    adapter = KeypointAdapter(HUMAN, keypoints[most_open_frame(HUMAN, keypoints)])
    theta = adapter(keypoints)
    assert np.all((theta >= HUMAN.limits[:, 0]) & (theta <= HUMAN.limits[:, 1]))
    assert 0 < adapter.clipped.sum() < 0.05 * theta.size, adapter.clip_summary(theta.size)


def test_the_calibration_offsets_abductions_only():
    """An operator whose fingers held together sit at abductions a (not the model's 0), calibrating on
    a pose that is not quite flat (MCP -20, PIP -15 deg): later postures read their abductions less a,
    and their flexions as they are."""
    a = np.radians([6.0, -8.0, 3.0, 5.0, 12.0])
    calibration = np.zeros(20)
    calibration[0::4] = a
    calibration[1::4], calibration[2::4] = -20 * DEG, -15 * DEG
    adapter = KeypointAdapter(HUMAN, keypoints_of(HUMAN, calibration))
    np.testing.assert_allclose(adapter.zero[0::4], a, atol=1e-12)
    rng = np.random.default_rng(6)
    # MCP down to -60 deg only: every finger's flexion plane is defined (PLANE_DEFINED)
    theta = rng.uniform(np.radians([-10, -60, -90, -60]), np.radians([10, 10, 0, 20]), size=(200, 5, 4))
    theta[..., 0] += a
    got = adapter(keypoints_of(HUMAN, theta.reshape(-1, 20))).reshape(-1, 5, 4)
    np.testing.assert_allclose(got[..., 0], theta[..., 0] - a, atol=1e-9)
    np.testing.assert_allclose(got[..., 1:], theta[..., 1:], atol=1e-9)
    assert adapter.clipped.sum() == 0


def test_angles_outside_the_range_of_motion_are_clipped_and_counted():
    theta = np.zeros(20)
    theta[0] = 40 * DEG  # thumb abduction past its 30 deg
    theta[6] = 15 * DEG  # index PIP hyperextended (the model's PIP stops at 0)
    keypoints = keypoints_of(HUMAN, theta)
    np.testing.assert_allclose(raw_angles(HUMAN, keypoints), theta, atol=1e-9)
    adapter = KeypointAdapter(HUMAN)
    expected = theta.copy()
    expected[0], expected[6] = 30 * DEG, 0.0
    np.testing.assert_allclose(adapter(keypoints), expected, atol=1e-9)
    adapter(keypoints)
    assert adapter.clipped[0] == adapter.clipped[6] == 2 and adapter.clipped.sum() == 4
    assert adapter.clip_summary(40) == "4 of 40 angles (10.0%) clipped to the range of motion: thumb_abd 2, index_pip 2"


def test_keypoints_that_are_not_keypoints_are_refused():
    with pytest.raises(InputError, match=r"shape \(\.\.\., 21, 3\), got \(20, 3\)"):
        raw_angles(HUMAN, np.zeros((20, 3)))
    keypoints = keypoints_of(HUMAN, np.zeros((3, 20)))
    keypoints[1, 7, 2] = np.nan
    with pytest.raises(InputError, match="finite"):
        KeypointAdapter(HUMAN)(keypoints)
