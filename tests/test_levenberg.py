"""The levenberg optimizer: exhaustive's D at a bounded cost, inside its bounds, deterministic, warm start."""

from pathlib import Path

import numpy as np
import pytest
from shared_data import RECORDED_KEYPOINTS, needs_recorded_hand

from app.bench.mapping import recorded_motion
from app.mapping import kernels
from app.mapping.mapper import REALTIME_OPTIMIZERS, Mapper, MapperConfig
from tests.conftest import random_postures

CAP = 5 * kernels.LM_MAX_EVALS  # evaluations of a cycle of the 5-finger hand at most


def test_levenberg_is_a_realtime_optimizer_one_click_away():
    assert "levenberg" in REALTIME_OPTIMIZERS  # the dashboard's optimizer dropdown lists these
    assert MapperConfig(optimizer="levenberg").optimizer == "levenberg"


def test_levenberg_reaches_exhaustive_on_every_cold_posture(human, robot):
    """Cold starts (k = 1) on random postures: never more than 1e-6 above exhaustive's D, within
    the evaluation cap, where golden ends above exhaustive on most of them."""
    theta = random_postures(human, 40, seed=4)
    cold = MapperConfig(warm_start=False)
    best = Mapper(human, robot, MapperConfig(optimizer="exhaustive", warm_start=False)).map_trajectory(theta)
    lm = Mapper(human, robot, MapperConfig(optimizer="levenberg", warm_start=False)).map_trajectory(theta)
    golden = Mapper(human, robot, cold).map_trajectory(theta)
    assert np.all(lm.D <= best.D + 1e-6), (lm.D - best.D).max()
    assert np.mean(golden.D > best.D + 1e-4) > 0.5  # the comparison has something to find
    assert np.all(lm.evaluations <= CAP)


@pytest.mark.parametrize(("lo", "hi"), [(0.5, 1.5), (-3.0, 3.0), (0.1, 5.0)])
def test_levenberg_stays_under_its_evaluation_cap_and_inside_its_bounds(human, robot, lo, hi):
    """Postures beyond the range of motion, wide k boxes, cold starts: every cycle within the cap
    (it ran up to 211 of 300 here), every k in its box."""
    theta = random_postures(human, 200, seed=6, margin=0.5)
    config = MapperConfig(optimizer="levenberg", lo=lo, hi=hi, warm_start=False)
    batch = Mapper(human, robot, config).map_trajectory(theta)
    assert np.all(batch.evaluations <= CAP)
    assert np.all(batch.k >= lo) and np.all(batch.k <= hi)


@needs_recorded_hand
def test_levenberg_within_a_tenth_of_a_percent_of_exhaustive_on_recorded_motion(human, robot):
    """Warm-started along 200 frames of the recorded hand: mean D within 0.1% of exhaustive's, fewer
    evaluations per cycle than golden's on average, never more than the cap."""
    theta = recorded_motion(human, Path(RECORDED_KEYPOINTS))[:200]
    best = Mapper(human, robot, MapperConfig(optimizer="exhaustive")).map_trajectory(theta)
    lm = Mapper(human, robot, MapperConfig(optimizer="levenberg")).map_trajectory(theta)
    golden = Mapper(human, robot).map_trajectory(theta)
    assert lm.D.mean() <= 1.001 * best.D.mean()
    assert golden.D.mean() > 1.001 * best.D.mean()
    assert lm.evaluations.mean() < golden.evaluations.mean() and lm.evaluations.max() <= CAP


def test_levenberg_leaves_a_clipping_plateau(human, robot):
    """The posture that traps golden (test_mapper.py): little_mcp clips for k > 1.11, where D is flat;
    levenberg moves k to the plateau's edge and descends from there to below the k = 1 mapping, in one
    cycle (smoothing off: with it k would move that far over several cycles)."""
    theta = np.radians([6.2, -7.7, -17.6, 24.3, -24.9, -9, -32.4, -18, -13.3, 4.7,
                        -62.6, -2.2, -9.4, -39.8, -1.5, -47.6, 21.2, -81.2, -3.3, -5.4])  # fmt: skip
    mapper = Mapper(human, robot, MapperConfig(optimizer="levenberg", lo=1.3, hi=1.5, smoothing_deg=0.0))
    mapper.step(theta)
    mapper.set_config(MapperConfig(optimizer="levenberg", smoothing_deg=0.0))  # the warm start stays on the plateau
    assert mapper.k[17] >= 1.3
    result = mapper.step(theta)
    assert result.k[17] < 1.11 and result.D_k1 > result.D


@pytest.mark.parametrize("warm_start", [True, False])
def test_levenberg_is_deterministic_online_and_batch(human, robot, warm_start):
    theta = random_postures(human, 30, seed=9)
    config = MapperConfig(optimizer="levenberg", warm_start=warm_start)
    online = Mapper(human, robot, config)
    steps = [online.step(row) for row in theta]
    batch = Mapper(human, robot, config).map_trajectory(theta)
    np.testing.assert_array_equal(batch.k, np.array([s.k for s in steps]))
    np.testing.assert_array_equal(batch.D, np.array([s.D for s in steps]))
    assert list(batch.evaluations) == [s.evaluations for s in steps]


def test_levenberg_warm_start_follows_config_changes(human, robot):
    """A new config clips the warm start into its bounds and the next cycle stays in them; warm
    start off (or reset) makes every cycle the cold start of a fresh mapper."""
    theta = random_postures(human, 3, seed=12)
    mapper = Mapper(human, robot, MapperConfig(optimizer="levenberg"))
    mapper.step(theta[0])
    assert not np.allclose(mapper.k, 1.0)
    mapper.set_config(MapperConfig(optimizer="levenberg", lo=0.95, hi=1.05))
    assert np.all(np.abs(mapper.k - 1.0) <= 0.05 + 1e-12)
    result = mapper.step(theta[1])
    assert np.all(result.k >= 0.95) and np.all(result.k <= 1.05)
    fresh = Mapper(human, robot, MapperConfig(optimizer="levenberg", warm_start=False))
    mapper.set_config(MapperConfig(optimizer="levenberg", warm_start=False))
    np.testing.assert_array_equal(mapper.step(theta[2]).k, fresh.step(theta[2]).k)
    mapper.set_config(MapperConfig(optimizer="levenberg"))
    mapper.reset()
    np.testing.assert_array_equal(mapper.step(theta[2]).k, fresh.step(theta[2]).k)
