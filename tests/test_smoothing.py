"""Temporal consistency of the mapping (smoothing_deg, REFERENCE.md section 6): no command jumps while
the input barely moves, for every optimizer, at a D within 1% of the per-frame optimum."""

import math
from pathlib import Path

import numpy as np
import pytest
from shared_data import RECORDED_KEYPOINTS, needs_recorded_hand

from app.bench.mapping import recorded_motion
from app.bench.smoothness import jerk_fraction, joint_inputs
from app.errors import ConfigError
from app.glove.motions import make_motion
from app.mapping import kernels
from app.mapping.mapper import REALTIME_OPTIMIZERS, Mapper, MapperConfig
from tests.conftest import random_postures

OFF = {"smoothing_deg": 0.0}
RATE_HZ = 120.0


def smooth_motion(human, names=("pinch_power", "open_close", "wave")) -> np.ndarray:
    """(T, 20) [rad]: one period of each seeded demo motion, at RATE_HZ."""
    parts = []
    for name in names:
        motion = make_motion(name, seed=3, limits=human.limits)
        parts.append(motion(np.arange(0.0, motion.period, 1.0 / RATE_HZ)))
    return np.concatenate(parts)


def test_smoothing_is_on_by_default_and_bounded():
    assert MapperConfig().smoothing_deg == 0.9
    with pytest.raises(ConfigError, match=r"smoothing_deg: must be within 0\.\.30 deg per cycle"):
        MapperConfig(smoothing_deg=-1.0)


def test_jerk_fraction_counts_a_command_step_the_input_does_not_explain():
    theta_in = np.radians([[10.0, 0.0], [10.5, 0.0], [11.0, 0.0]])
    still = np.radians([[10.0, 0.0], [11.9, 0.9], [12.9, 0.0]])  # 1.9 <= 2 * 0.5 + 1; 0.9 <= 1; 1.0 <= 2
    assert jerk_fraction(theta_in, still) == 0.0
    jerk = np.radians([[10.0, 0.0], [12.1, 0.0], [12.1, 1.2]])  # 2.1 > 2; then 1.2 > 1
    assert jerk_fraction(theta_in, jerk) == 1.0


@pytest.mark.parametrize("optimizer", [o for o in REALTIME_OPTIMIZERS if o != "fixed"])
def test_no_jerk_on_smooth_motion_for_every_optimizer(human, robot, optimizer):
    """At most 0.1% of frames jerk with the default smoothing, where the same optimizer without it
    jerks on more than 1% (nelder_mead, which moves k little from its warm start, on some)."""
    theta = smooth_motion(human)
    smooth = Mapper(human, robot, MapperConfig(optimizer=optimizer))
    plain = Mapper(human, robot, MapperConfig(optimizer=optimizer, **OFF))
    assert jerk_fraction(joint_inputs(smooth, theta), smooth.map_trajectory(theta).theta_r) <= 0.001
    if optimizer != "nelder_mead":
        assert jerk_fraction(joint_inputs(plain, theta), plain.map_trajectory(theta).theta_r) > 0.01


@pytest.mark.parametrize("optimizer", ["golden", "levenberg", "exhaustive"])
def test_a_change_of_k_never_moves_a_command_more_than_the_bound(human, robot, optimizer):
    """Random postures one after another (no smooth motion at all): per cycle, the part of each command's
    step that comes from k's change, clip(k s + b) - clip(k_prev s + b) at this cycle's s, is at most
    smoothing_deg plus half the input's own step."""
    theta = random_postures(human, 40 if optimizer != "exhaustive" else 6, seed=21)
    config = MapperConfig(optimizer=optimizer, smoothing_deg=0.5)
    mapper = Mapper(human, robot, config)
    batch = mapper.map_trajectory(theta)
    s = joint_inputs(mapper, theta)
    lim = robot.limits
    from_k = np.abs(
        np.clip(batch.k[1:] * s[1:], lim[:, 0], lim[:, 1]) - np.clip(batch.k[:-1] * s[1:], lim[:, 0], lim[:, 1])
    )
    allowed = math.radians(0.5) + kernels.TRUST_FOLLOW * np.abs(np.diff(s, axis=0))
    assert np.all(from_k <= allowed + 1e-12), (from_k - allowed).max()


def test_on_a_plateau_k_holds_still_where_the_plain_optimum_flips(human, robot):
    """A posture on a plateau of D in index_dip's k, wobbling by 0.02 deg (a hand held still): after
    30 cycles golden without smoothing still steps index_dip's command by more than 5 deg in one cycle;
    with smoothing it steps by at most 0.9 deg per cycle (the default), stays within 0.5 deg after those 30 cycles,
    and the mean D there is within 0.1% of the plain one's."""
    posture = random_postures(human, 400, seed=0)[214]
    wobble = posture + np.random.default_rng(1).normal(0.0, math.radians(0.02), (60, 20))
    plain = Mapper(human, robot, MapperConfig(**OFF)).map_trajectory(wobble)
    smooth = Mapper(human, robot).map_trajectory(wobble)
    assert np.degrees(np.abs(np.diff(plain.theta_r[30:, 7])).max()) > 5.0
    assert np.degrees(np.abs(np.diff(smooth.theta_r[:, 7])).max()) <= 0.9 + 0.05
    assert np.degrees(np.ptp(smooth.theta_r[30:, 7])) < 0.5
    assert smooth.D[30:].mean() <= 1.001 * plain.D[30:].mean()


@pytest.mark.parametrize("optimizer", ["golden", "levenberg"])
def test_smoothing_keeps_mean_d_within_one_percent_of_the_per_frame_optimum(human, robot, optimizer):
    """On the pinch and power grasp at 60 Hz the smoothed mean D is within 1% of exhaustive's (each frame's
    own optimum, no smoothing)."""
    theta = smooth_motion(human, ("pinch_power",))[::2]
    best = Mapper(human, robot, MapperConfig(optimizer="exhaustive", **OFF)).map_trajectory(theta)
    smooth = Mapper(human, robot, MapperConfig(optimizer=optimizer)).map_trajectory(theta)
    assert smooth.D.mean() <= 1.01 * best.D.mean(), smooth.D.mean() / best.D.mean()


def test_held_posture_converges_to_the_plain_optimum(human, robot):
    """Smoothing slows k down, it does not keep it away: from the k of one random posture, 100 cycles
    on the next (an operator moving fast, then holding) end within 0.1% of levenberg's D without it."""
    theta = random_postures(human, 8, seed=22)
    plain = Mapper(human, robot, MapperConfig(optimizer="levenberg", **OFF))
    smooth = Mapper(human, robot, MapperConfig(optimizer="levenberg"))
    for row in theta:
        for _ in range(100):
            last = smooth.step(row)
        plain.reset()
        assert last.D <= 1.001 * plain.step(row).D


@needs_recorded_hand
def test_no_jerk_on_the_recorded_hand(human, robot):
    """The filmed hand (video rate): golden jerks on more than 5% of frames without smoothing, on none with it."""
    theta = recorded_motion(human, Path(RECORDED_KEYPOINTS))
    smooth, plain = Mapper(human, robot), Mapper(human, robot, MapperConfig(**OFF))
    assert jerk_fraction(joint_inputs(plain, theta), plain.map_trajectory(theta).theta_r) > 0.05
    assert jerk_fraction(joint_inputs(smooth, theta), smooth.map_trajectory(theta).theta_r) <= 0.001


def test_online_and_batch_smooth_alike(human, robot):
    theta = smooth_motion(human, ("wave",))[:120]
    online = Mapper(human, robot)
    steps = [online.step(row) for row in theta]
    batch = Mapper(human, robot).map_trajectory(theta)
    np.testing.assert_array_equal(batch.k, np.array([s.k for s in steps]))
    np.testing.assert_array_equal(batch.theta_r, np.array([s.theta_r for s in steps]))
