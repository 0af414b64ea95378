"""The Mapper: the mapping of REFERENCE.md section 6, optimizer ordering, limits, state and bad input."""

import dataclasses
import os
import subprocess
import sys

import numpy as np
import pytest
from deadlines import deadline_s
from numba import types
from zenoh_util import REPO

from app.errors import ConfigError, InputError
from app.hands.kinematics import feature_points
from app.hands.profile import load_profile
from app.mapping import kernels
from app.mapping.mapper import OPTIMIZERS, Mapper, MapperConfig
from app.mapping.normalization import normalization
from tests.conftest import random_postures


def generic_distance(human, robot, grouping, theta_h, theta_r):
    """REFERENCE.md section 5 from scratch over all 26 points: numpy kinematics, normalization, RMS."""
    norm = normalization(human, robot, grouping)
    hat_h = norm.human(feature_points(human, theta_h))
    hat_r = norm.robot(feature_points(robot, theta_r))
    return np.sqrt(np.mean(np.sum((hat_h - hat_r) ** 2, axis=-1), axis=-1))


def test_identical_hands_with_k1_give_zero_distance(human):
    mapper = Mapper(human, human, MapperConfig(optimizer="fixed"))
    for theta in random_postures(human, 50, seed=1):
        result = mapper.step(theta)
        assert pytest.approx(0.0, abs=1e-12) == result.D and result.D_k1 == pytest.approx(0.0, abs=1e-12)
        np.testing.assert_allclose(result.theta_r, theta, atol=1e-15)


def test_identical_hands_golden_finds_k1(human):
    """Cold start at k = 1 is the exact optimum: the first searched coordinate (abd) lands within
    eps/2 of it, the later ones compensate only that residual, and D stays near zero.

    0.6 x a posture keeps k theta inside the limits for every k <= 1.5 (no clipping plateaus).
    """
    mapper = Mapper(human, human, MapperConfig(warm_start=False))
    for row in 0.6 * random_postures(human, 20, seed=2):
        result = mapper.step(row)
        abd = np.abs(row[0::4]) > np.radians(3)
        assert np.all(np.abs(result.k[0::4][abd] - 1.0) <= 0.005 + 1e-12)
        assert result.D < 0.01


@pytest.mark.parametrize("grouping", ["per_point", "per_finger", "per_hand"])
def test_distance_decomposes_over_fingers(human, robot, grouping):
    """The kernel's per-finger sums equal a whole-hand evaluation of the robot angles it returns."""
    mapper = Mapper(human, robot, MapperConfig(grouping=grouping))
    theta = random_postures(human, 40, seed=3)
    batch = mapper.map_trajectory(theta)
    np.testing.assert_allclose(batch.D, generic_distance(human, robot, grouping, theta, batch.theta_r), atol=1e-12)
    fixed = np.clip(theta, robot.limits[:, 0], robot.limits[:, 1])
    np.testing.assert_allclose(batch.D_k1, generic_distance(human, robot, grouping, theta, fixed), atol=1e-12)


def test_optimizers_are_ordered_on_random_postures(human, robot):
    """exhaustive <= refined <= golden <= fixed, each cold-started on the same postures.

    golden <= fixed holds on almost every posture, not all: see the plateau test below.
    """
    theta = random_postures(human, 60, seed=4)
    D = {
        name: Mapper(human, robot, MapperConfig(optimizer=name, warm_start=False)).map_trajectory(theta).D
        for name in OPTIMIZERS
    }
    assert np.mean(D["golden"] <= D["fixed"] + 1e-3) >= 0.95
    assert D["golden"].mean() < 0.9 * D["fixed"].mean()  # the optimization does something
    assert np.all(D["refined"] <= D["golden"] + 1e-12)  # refined starts from golden's result
    assert np.all(D["refined"] <= D["fixed"] + 1e-12)  # ... and from a grid that holds k = 1
    assert np.all(D["exhaustive"] <= D["refined"] + 1e-4)
    assert np.all(D["exhaustive"] <= D["nelder_mead"] + 1e-4)


def test_golden_is_trapped_on_a_clipping_plateau_and_refined_is_not(human, robot):
    """little_mcp at -81 deg clips at the robot's -90 deg for k > 1.11: D(k) is flat there, the
    first bracket's x2 lands on the plateau, the tie rule keeps [x1, x2] on it, and golden's
    search ends far above the k = 1 mapping. refined's grid start (k = 1) escapes it."""
    theta = np.radians([6.2, -7.7, -17.6, 24.3, -24.9, -9, -32.4, -18, -13.3, 4.7,
                        -62.6, -2.2, -9.4, -39.8, -1.5, -47.6, 21.2, -81.2, -3.3, -5.4])  # fmt: skip
    golden = Mapper(human, robot).step(theta)
    refined = Mapper(human, robot, MapperConfig(optimizer="refined")).step(theta)
    assert golden.k[17] > 1.11 and golden.D_k1 < golden.D
    assert golden.D_k1 > refined.D and refined.k[17] < 1.11


def test_exhaustive_beats_a_dense_grid(human, robot):
    """Per finger, no point of a 13^4 grid over the k box does better than exhaustive (each cycle's own
    optimum: smoothing off, which searches near the previous k only)."""
    theta = random_postures(human, 3, seed=5)
    mapper = Mapper(human, robot, MapperConfig(optimizer="exhaustive", smoothing_deg=0.0))
    axis = np.linspace(0.5, 1.5, 13)
    grid = np.stack(np.meshgrid(axis, axis, axis, axis, indexing="ij"), -1).reshape(-1, 4)
    for row in theta:
        result = mapper.step(row)
        best_k = result.k.copy()
        for f in range(5):
            ks = np.tile(best_k, (len(grid), 1))
            ks[:, 4 * f : 4 * f + 4] = grid
            theta_r = np.clip(ks * row, robot.limits[:, 0], robot.limits[:, 1])
            D = generic_distance(human, robot, "per_point", np.broadcast_to(row, theta_r.shape), theta_r)
            assert D.min() + 1e-9 >= result.D


@pytest.mark.parametrize("optimizer", OPTIMIZERS)
def test_k_and_theta_r_stay_inside_their_bounds(human, robot, optimizer):
    rng = np.random.default_rng(6)
    lo = rng.uniform(0.2, 0.9, 20)
    hi = lo + rng.uniform(0.2, 1.0, 20)
    offsets = rng.uniform(-0.3, 0.3, 20)
    mapper = Mapper(human, robot, MapperConfig(optimizer=optimizer, lo=tuple(lo), hi=tuple(hi), offsets=tuple(offsets)))
    theta = random_postures(human, 8 if optimizer == "exhaustive" else 80, seed=7, margin=0.5)
    batch = mapper.map_trajectory(theta)
    if optimizer != "fixed":
        assert np.all(batch.k >= lo) and np.all(batch.k <= hi)
    lim = robot.limits
    assert np.all(batch.theta_r >= lim[:, 0]) and np.all(batch.theta_r <= lim[:, 1])
    clipped_h = np.clip(theta, human.limits[:, 0], human.limits[:, 1])
    np.testing.assert_allclose(batch.theta_r, np.clip(batch.k * clipped_h + offsets, lim[:, 0], lim[:, 1]), atol=1e-15)


def test_golden_spends_eleven_evaluations_per_joint_without_ties(human, robot):
    """Small non-zero angles: nothing clips, so no coordinate is flat and no tie occurs."""
    signs = np.tile([1.0, -1.0, -1.0, -1.0], 5)  # abd out, the three flexions flexed
    theta = np.radians(np.random.default_rng(8).uniform(5, 12, 20) * signs)
    result = Mapper(human, robot).step(theta)
    assert result.evaluations == 20 * 11 and result.iterations == 20 * 10


def test_flat_coordinates_tie_to_the_middle_of_the_bounds(human, robot):
    """A joint at zero human angle does not change D: every comparison ties, k* = (lo + hi) / 2."""
    result = Mapper(human, robot, MapperConfig(lo=0.6, hi=1.2)).step(np.zeros(20))
    np.testing.assert_allclose(result.k, 0.9, atol=1e-12)


def test_batch_equals_online(human, robot):
    theta = random_postures(human, 30, seed=9)
    online = Mapper(human, robot)
    steps = [online.step(row) for row in theta]
    batch = Mapper(human, robot).map_trajectory(theta)
    np.testing.assert_array_equal(batch.k, np.array([s.k for s in steps]))
    np.testing.assert_array_equal(batch.D, np.array([s.D for s in steps]))
    assert list(batch.evaluations) == [s.evaluations for s in steps]


def test_warm_start_carries_k_between_cycles(human, robot):
    theta = random_postures(human, 2, seed=10)
    mapper = Mapper(human, robot)
    first = mapper.step(theta[0])
    warm = mapper.step(theta[1])
    cold = Mapper(human, robot).step(theta[1])
    assert not np.array_equal(warm.k, cold.k)
    np.testing.assert_array_equal(mapper.k, warm.k)
    assert not np.array_equal(first.k, np.ones(20))


def test_out_of_range_human_angles_are_clipped_and_counted(human, robot):
    theta = np.zeros(20)
    theta[[2, 7, 11]] = [-3.0, 2.0, -2.5]  # beyond the range of motion
    result = Mapper(human, robot).step(theta)
    assert result.clipped == 3
    clipped = theta.copy()
    clipped[[2, 7, 11]] = [human.limits[2, 0], human.limits[7, 1], human.limits[11, 0]]
    assert pytest.approx(Mapper(human, robot).step(clipped).D, abs=1e-15) == result.D


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_non_finite_input_raises_and_leaves_the_state(human, robot, bad):
    theta = random_postures(human, 2, seed=11)
    mapper, reference = Mapper(human, robot), Mapper(human, robot)
    mapper.step(theta[0])
    reference.step(theta[0])
    poisoned = theta[1].copy()
    poisoned[6] = bad
    with pytest.raises(InputError, match="index_pip"):
        mapper.step(poisoned)
    with pytest.raises(InputError, match="20"):
        mapper.step(np.zeros(19))
    with pytest.raises(InputError, match="finite"):
        mapper.map_trajectory(np.array([theta[1], poisoned]))
    np.testing.assert_array_equal(mapper.step(theta[1]).k, reference.step(theta[1]).k)


def test_config_replaced_between_cycles(human, robot):
    mapper = Mapper(human, robot)
    theta = random_postures(human, 3, seed=12)
    mapper.step(theta[0])
    mapper.set_config(MapperConfig(lo=0.95, hi=1.05, optimizer="refined"))
    assert np.all(np.abs(mapper.k - 1.0) <= 0.05 + 1e-12)  # the warm start is clipped into the new bounds
    result = mapper.step(theta[1])
    assert np.all(result.k >= 0.95) and np.all(result.k <= 1.05)


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"lo": 1.5, "hi": 0.5}, "lo must be below hi"),
        ({"lo": (0.5,) * 19, "hi": (1.5,) * 20}, "one per robot command joint; got lo 19, hi 20"),
        ({"eps": 0.0}, "eps"),
        ({"eps": float("nan")}, "eps"),
        ({"sweeps": 0}, "sweeps"),
        ({"optimizer": "gradient"}, "golden, refined"),
        ({"grouping": "per_joint"}, "per_point"),
        ({"offsets": (float("inf"),) * 20}, "finite"),
    ],
)
def test_invalid_config_is_refused_with_what_would_work(change, message):
    with pytest.raises(ConfigError, match=message):
        dataclasses.replace(MapperConfig(), **change)


def test_config_dict_round_trip_and_unknown_keys():
    config = MapperConfig(optimizer="refined", lo=0.7, eps=0.02)
    assert MapperConfig.from_dict(config.to_dict()) == config
    assert MapperConfig.from_dict({"eps": 0.05}, base=config).optimizer == "refined"
    with pytest.raises(ConfigError, match=r"unknown setting bound; valid: .*eps"):
        MapperConfig.from_dict({"bound": 1})


def test_each_optimizer_runs_its_one_kernel_compiled_ahead(human, robot):
    """A start compiles the configured optimizer's kernel (compile_kernel) for MAP_FRAMES_SIGNATURE: online
    and batch, on the D-H robot and on a robot profile (fps_hand's, whose URDF ships), every optimizer
    runs that one specialization of its kernel; and the two grid sizes share one grid_search (a literal
    grid size compiled it twice)."""
    theta = random_postures(human, 3, seed=3)
    for optimizer in OPTIMIZERS:
        kernels.compile_kernel(kernels.METHODS[optimizer])
        for target in (robot, load_profile("fps_hand")):
            mapper = Mapper(human, target, MapperConfig(optimizer=optimizer))
            mapper.step(theta[0])
            mapper.map_trajectory(theta)
        assert kernels.MAP_FRAMES[kernels.METHODS[optimizer]].signatures == [kernels.MAP_FRAMES_SIGNATURE.args]
    assert not any(isinstance(arg, types.Literal) for sig in kernels.grid_search.signatures for arg in sig)


@pytest.mark.process
def test_the_golden_kernel_holds_no_other_optimizer(tmp_path):
    """What a first start compiles: the default optimizer's kernel, without Nelder-Mead, the grids or the
    reference's polish (all five in one kernel took 2-3 times as long to compile)."""
    script = (
        "from app.mapping import kernels as K; K.compile_kernel(K.GOLDEN); "
        "print('OTHERS', [f.__name__ for f in (K.nelder_mead, K.grid_search, K.polish_best) if f.signatures])"
    )
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    out = subprocess.run(
        [sys.executable, "-c", script], cwd=tmp_path, env=env, capture_output=True, text=True, timeout=deadline_s(300)
    )
    assert "OTHERS []" in out.stdout, out.stdout + out.stderr[-2000:]
