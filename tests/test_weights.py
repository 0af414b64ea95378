"""Per-point weights of D (app/mapping/weights.py), the presets and grasp-aware `auto` (app/mapping/grasp.py)."""

import dataclasses
import itertools
import json
import re
import subprocess

import numpy as np
import pytest
from cli_util import script
from deadlines import deadline_s
from shared_data import RECORDED_KEYPOINTS, needs_recorded_hand

from app.bench.mapping import demo_motion, recorded_motion
from app.bench.weights import fingertip_distances
from app.errors import ConfigError
from app.hands.kinematics import feature_points
from app.mapping import grasp
from app.mapping.grasp import GraspSelector
from app.mapping.mapper import Mapper, MapperConfig
from app.mapping.weights import PRESETS, focus_weights, point_weights, tip_focus
from tests.conftest import random_postures


def weighted_distance(mapper, theta_h, theta_r, w):
    """D_w from scratch: numpy kinematics of both hands, the mapper's normalization, a weighted mean over 26 points."""
    lim, norm, w = mapper.human.limits, mapper.norm, np.broadcast_to(w, 26)
    hat_h = norm.human(feature_points(mapper.human, np.clip(theta_h, lim[:, 0], lim[:, 1])))
    hat_r = norm.robot(feature_points(mapper.robot, theta_r))
    return np.sqrt(np.sum(w * np.sum((hat_h - hat_r) ** 2, axis=-1), axis=-1) / np.sum(w))


@pytest.mark.parametrize("weights", ["power", (1.0,) * 26, (2.5,) * 26, (1.0,) * 5])
def test_uniform_weights_give_the_plain_distance(human, robot, weights):
    theta = random_postures(human, 40, seed=11)
    plain = Mapper(human, robot).map_trajectory(theta)
    batch = Mapper(human, robot, MapperConfig(weights=weights)).map_trajectory(theta)
    for got in (batch.D, batch.D_uniform):
        np.testing.assert_allclose(got, plain.D, rtol=0, atol=1e-12)
    np.testing.assert_allclose(batch.D_k1, plain.D_k1, rtol=0, atol=1e-12)
    np.testing.assert_allclose(batch.D, weighted_distance(Mapper(human, robot), theta, batch.theta_r, 1.0), atol=1e-12)
    assert set(batch.weights) == {weights if isinstance(weights, str) else "custom"}


def test_weighted_distance_equals_an_independent_computation(human, robot):
    w = np.random.default_rng(12).uniform(0.0, 5.0, 26)
    mapper = Mapper(human, robot, MapperConfig(weights=tuple(w)))
    theta = random_postures(human, 40, seed=13)
    batch = mapper.map_trajectory(theta)
    np.testing.assert_allclose(batch.D, weighted_distance(mapper, theta, batch.theta_r, w), atol=1e-12)
    fixed = np.clip(theta, robot.limits[:, 0], robot.limits[:, 1])
    np.testing.assert_allclose(batch.D_k1, weighted_distance(mapper, theta, fixed, w), atol=1e-12)
    np.testing.assert_allclose(batch.D_uniform, weighted_distance(mapper, theta, batch.theta_r, 1.0), atol=1e-12)
    np.testing.assert_allclose(batch.D_k1_uniform, weighted_distance(mapper, theta, fixed, 1.0), atol=1e-12)
    online = Mapper(human, robot, MapperConfig(weights=tuple(w)))
    for t in (0, 1, 2):
        result = online.step(theta[t])
        assert pytest.approx(batch.D[t], abs=1e-12) == result.D and result.weights == "custom"


def _tip_errors(human, robot, theta, weights):
    mapper = Mapper(human, robot, MapperConfig(weights=weights))
    batch = mapper.map_trajectory(theta)
    normalized, _ = fingertip_distances(human, robot, mapper.norm, theta, batch.theta_r)
    return normalized.mean(), normalized[:, :2].mean()


def _check_presets_keep_their_promise(human, robot, theta):
    power, power_pinch = _tip_errors(human, robot, theta, "power")
    precision, _ = _tip_errors(human, robot, theta, "precision")
    _, pinch = _tip_errors(human, robot, theta, "pinch")
    assert precision < power  # every fingertip closer
    assert pinch < power_pinch  # the thumb and index tips closer


def test_presets_lower_the_fingertip_error_they_promise_on_the_demo_motion(human, robot):
    _check_presets_keep_their_promise(human, robot, demo_motion(human))


@needs_recorded_hand
def test_presets_lower_the_fingertip_error_they_promise_on_recorded_motion(human, robot):
    _check_presets_keep_their_promise(human, robot, recorded_motion(human, RECORDED_KEYPOINTS))


@pytest.mark.parametrize(
    ("weights", "message"),
    [
        ("heavy", r"'heavy' is not a preset; expected a preset \(power, precision, pinch, auto\), 5 numbers"),
        ((1.0,) * 7, r"5 numbers \(base, MCP, PIP, DIP, tip of every finger\) or 26 .*; got 7 numbers"),
        ((1.0,) * 25 + (-1.0,), "must not be negative; got -1 at little tip"),
        ((0.0,) * 5, "at least one must be above 0"),
        ((1.0, float("nan"), 1.0, 1.0, 1.0), "expected a non-empty string or a list of numbers"),
        ({"tip": 2}, "expected a non-empty string or a list of numbers"),
    ],
)
def test_invalid_weights_are_refused_naming_the_valid_shapes(weights, message):
    with pytest.raises(ConfigError, match=message):
        dataclasses.replace(MapperConfig(), weights=weights)


def test_weights_round_trip_as_json_and_change_a_running_mapper(human, robot):
    config = MapperConfig(weights=(1.0, 1.0, 1.0, 2.0, 4.0))
    assert MapperConfig.from_dict(config.to_dict()) == config
    assert MapperConfig.from_dict({"weights": "pinch"}).weights == "pinch"
    mapper = Mapper(human, robot)
    theta = random_postures(human, 1, seed=14)[0]
    before = mapper.step(theta)
    mapper.reset()
    mapper.set_config(MapperConfig(weights="pinch"))
    after = mapper.step(theta)
    assert after.weights == "pinch" and not np.allclose(after.k[:8], before.k[:8])
    np.testing.assert_allclose(after.k[8:], before.k[8:])  # middle, ring, little keep uniform weights


def test_tip_focus_slider_reads_back_its_weights():
    focus = np.array([0.0, 0.25, 0.5, 0.75, 1.0])
    w = focus_weights(focus)
    np.testing.assert_allclose(tip_focus(w), focus)
    assert w[0] == 1.0 and w[25] == 1.0 and w[21] == 0.0  # palm, little tip, little base
    np.testing.assert_allclose(tip_focus(point_weights("power")), 0.0)
    assert tip_focus(PRESETS["pinch"])[1] > tip_focus(PRESETS["pinch"])[2]


def _pinch_sweep(human, distances_m):
    """Postures between the open hand and a tip pinch of the demo motion, one per wanted thumb-index distance."""
    theta = demo_motion(human)
    selector = GraspSelector(human)
    closure, distance = selector.features(theta)
    open_pose, pinch_pose = theta[np.argmax(distance * (closure < 0.6))], theta[np.argmin(distance)]
    s = np.linspace(0.0, 1.0, 2001)[:, None]
    path = (1 - s) * open_pose + s * pinch_pose
    _, along = selector.features(path)
    return path[[np.argmin(np.abs(along - d)) for d in distances_m]]


def test_auto_switches_once_per_crossing_of_the_hysteresis_band(human):
    """A pinch distance wavering around PINCH_ENTER_M (inside the band) switches once; leaving the band
    and coming back switches every time."""
    enter, leave = grasp.PINCH_ENTER_M, grasp.PINCH_EXIT_M
    wobble = enter + 0.003 * np.sin(np.arange(60) * 1.3)  # crosses enter ~20 times, never reaches leave
    selector = GraspSelector(human)
    chosen = selector.along(_pinch_sweep(human, np.concatenate([[2 * leave], wobble])))
    switches = sum(a != b for a, b in itertools.pairwise(chosen))
    assert chosen[0] == "precision" and chosen[-1] == "pinch" and switches == 1
    back_and_forth = np.tile([enter - 0.004, leave + 0.004], 5)
    chosen = GraspSelector(human).along(_pinch_sweep(human, back_and_forth))
    assert chosen == ["pinch", "precision"] * 5


def test_auto_follows_the_grasp_online_and_in_batch(human, robot):
    theta = demo_motion(human)[:72]  # one period of pinch_power: open, pinch, power, open
    batch = Mapper(human, robot, MapperConfig(weights="auto")).map_trajectory(theta)
    assert [p for i, p in enumerate(batch.weights) if i == 0 or p != batch.weights[i - 1]] == [
        "precision", "pinch", "power", "precision"
    ]  # fmt: skip
    online = Mapper(human, robot, MapperConfig(weights="auto"))
    results = [online.step(row) for row in theta]
    assert tuple(r.weights for r in results) == batch.weights
    np.testing.assert_allclose([r.D for r in results], batch.D, atol=1e-12)
    np.testing.assert_allclose([r.k for r in results], batch.k, atol=1e-12)


@pytest.mark.process
def test_bench_prints_the_presets_against_k1(tmp_path):
    out = tmp_path / "weights.json"
    run = subprocess.run([script("handmap"), "bench", "--weights", "--json", str(out)], capture_output=True,
                         text=True, timeout=deadline_s(300))  # fmt: skip
    assert run.returncode == 0, run.stderr
    for row in ("k = 1", "power", "precision", "pinch", "auto"):
        assert re.search(rf"^{row} +\d\.\d{{4}} ", run.stdout, re.MULTILINE), (row, run.stdout)
    presets = json.loads(out.read_text())["weights"]["presets"]
    assert presets["precision"]["tip_normalized"] < presets["power"]["tip_normalized"]
    assert presets["pinch"]["thumb_index_tip_normalized"] < presets["power"]["thumb_index_tip_normalized"]
    assert presets["power"]["mean_D"] < presets["k = 1"]["mean_D"]
    assert set(presets["auto"]["weights_share"]) == {"power", "precision", "pinch"}
