"""The mapper on robot profiles: fps_hand's profile against the D-H engine, optimizers cross-checked
against an independent numpy distance and dense grids, and every command inside the URDF limits.

Shadow and Allegro are skipped (saying so) where their URDFs are not on this machine.
"""

from __future__ import annotations

import subprocess
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from cli_util import script
from shared_data import RECORDED_KEYPOINTS, needs_recorded_hand

from app.bench.mapping import recorded_motion
from app.errors import ConfigError
from app.glove.motions import make_motion
from app.hands.chain import chain_feature_points
from app.hands.kinematics import feature_points
from app.hands.model import load_hand
from app.hands.profile import RobotProfile
from app.joints import JOINT_NAMES
from app.mapping.mapper import REALTIME_OPTIMIZERS, Mapper, MapperConfig, TrajectoryResult
from app.mapping.weights import PRESETS
from app.trajectory import joint_columns, write_trajectory
from tests.conftest import random_postures
from tests.test_chain import _profile, with_mimic

URDF_ROBOTS = ("shadow_hand", "allegro_hand", "leap_hand")


def _motion(seconds: float = 4.0) -> np.ndarray:
    """(T, 20) recorded-like demo motion at 50 Hz [rad], three motions back to back (fixed seeds)."""
    t = np.arange(0.0, seconds, 0.02)
    return np.concatenate([make_motion(name, seed=3)(t) for name in ("pinch_power", "open_close", "wave")])


def distance(mapper: Mapper, theta_h: np.ndarray, k: np.ndarray) -> tuple[float, np.ndarray]:
    """Independent of the kernels: (D, command q) for human angles theta_h (20,) and k (n_command,)."""
    assert isinstance(mapper.robot, RobotProfile)
    theta_h = np.clip(theta_h, mapper.human.limits[:, 0], mapper.human.limits[:, 1])
    q = mapper.target.hold.copy()
    for finger in mapper.target.fingers:
        if finger is not None:
            j = finger.command_index
            q[j] = np.clip(k[j] * (finger.source @ theta_h) + finger.offsets, *finger.limits.T)
    p_r, p_h = chain_feature_points(mapper.robot, q), feature_points(mapper.human, theta_h)
    d = mapper.norm.robot(p_r) - mapper.norm.human(p_h)
    rows = [0] + [1 + 5 * f + i for f, fin in enumerate(mapper.target.fingers) if fin is not None for i in range(5)]
    return float(np.sqrt(np.sum(d[rows] ** 2) / len(rows))), q


@pytest.mark.parametrize("optimizer", ["golden", "fixed"])
def test_seed_profile_gives_the_d_h_distance(human, robot, optimizer):
    theta = _motion()
    config = MapperConfig(optimizer=optimizer)
    dh = Mapper(human, robot, config).map_trajectory(theta)
    mapper = Mapper(human, _profile("fps_hand"), config)
    assert mapper.joint_names == JOINT_NAMES
    prof = mapper.map_trajectory(theta)
    np.testing.assert_allclose(prof.D, dh.D, rtol=0, atol=1e-12)
    np.testing.assert_allclose(prof.D_k1, dh.D_k1, rtol=0, atol=1e-12)
    np.testing.assert_allclose(prof.theta_r, dh.theta_r, rtol=0, atol=1e-12)
    assert prof.D.mean() < prof.D_k1.mean() or optimizer == "fixed"


@needs_recorded_hand
def test_seed_profile_gives_the_d_h_distance_on_the_recorded_hand(human, robot):
    theta = recorded_motion(human, RECORDED_KEYPOINTS)[:400]
    dh = Mapper(human, robot).map_trajectory(theta)
    prof = Mapper(human, _profile("fps_hand")).map_trajectory(theta)
    np.testing.assert_allclose(prof.D, dh.D, rtol=0, atol=1e-12)


@pytest.mark.parametrize("name", ["fps_hand", *URDF_ROBOTS])
def test_kernel_distance_matches_an_independent_one(human, name):
    mapper = Mapper(human, _profile(name), MapperConfig(optimizer="golden"))
    for theta_h in _motion(1.0)[::10]:
        result = mapper.step(theta_h)
        D, q = distance(mapper, theta_h, result.k)
        assert abs(result.D - D) < 1e-12
        assert distance(mapper, theta_h, np.ones(len(q)))[0] == pytest.approx(result.D_k1, abs=1e-12)
        np.testing.assert_allclose(result.theta_r, q, rtol=0, atol=1e-12)


def test_operator_settings_override_a_profile_s_k_bounds_and_offsets_per_command_joint(human):
    """MapperConfig's lo, hi and offsets are per robot command joint for a profile as for the D-H hand:
    one number sets every joint, n numbers each one; left empty they are the profile's own."""
    profile = _profile("shadow_hand")
    names, n = profile.command_order, len(profile.command_order)
    mapper = Mapper(human, profile, MapperConfig(warm_start=False))
    own = [profile.joints[j].k_bounds if j in profile.joints else (0.5, 1.5) for j in names]
    own_offsets = tuple(profile.joints[j].offset if j in profile.joints else 0.0 for j in names)  # fitted: thumb
    assert list(zip(mapper.config.lo, mapper.config.hi, strict=True)) == own and mapper.config.offsets == own_offsets
    ff, mf = names.index("FFJ3"), names.index("MFJ3")
    lo, hi, offsets = [0.6] * n, [1.4] * n, [0.0] * n
    lo[ff], hi[ff], offsets[mf] = 1.3, 1.4, np.radians(10.0)
    mapper.set_config(MapperConfig(lo=lo, hi=hi, offsets=offsets, warm_start=False))
    assert mapper.config.lo == tuple(lo) and mapper.config.offsets == tuple(offsets)
    driven = mapper.target.driven
    for theta_h in _motion(1.0)[::10]:
        result = mapper.step(theta_h)
        assert 1.3 <= result.k[ff] <= 1.4 and np.all((result.k[driven] >= 0.6) & (result.k[driven] <= 1.4))
        D, q = distance(mapper, theta_h, result.k)  # the independent distance, offsets included
        assert abs(result.D - D) < 1e-12
        np.testing.assert_allclose(result.theta_r, q, rtol=0, atol=1e-12)
        source = profile.joints["MFJ3"].source @ np.clip(theta_h, *human.limits.T)
        limits = profile.joints["MFJ3"].limits
        assert result.theta_r[mf] == pytest.approx(np.clip(result.k[mf] * source + offsets[mf], *limits), abs=1e-12)
    assert mapper.fit(MapperConfig(lo=0.7)).lo == (0.7,) * n
    with pytest.raises(ConfigError, match=rf"lo: expected one number or {n} \(one per robot command joint: WRJ2,"):
        mapper.fit(MapperConfig(lo=[0.5] * 20))
    with pytest.raises(ConfigError, match=r"offsets: expected one number or 20 .*thumb_abd.*, got 21"):
        Mapper(human, load_hand("fps_hand")).fit(MapperConfig(offsets=[0.0] * 21))


@pytest.mark.parametrize("name", URDF_ROBOTS)
def test_golden_on_a_profile_against_a_dense_grid_per_joint(human, name):
    """Each finger's last coordinate: golden's k is as good as the best of 201 points along it (others fixed)."""
    mapper = Mapper(human, _profile(name), MapperConfig(optimizer="golden", warm_start=False))
    worse = []
    for theta_h in _motion(2.0)[::25]:
        result = mapper.step(theta_h)
        for finger in mapper.target.fingers:
            if finger is None:
                continue
            j = finger.command_index[-1]
            k = np.tile(result.k, (201, 1))
            k[:, j] = np.linspace(*finger.k_bounds[-1], 201)
            grid = min(distance(mapper, theta_h, row)[0] for row in k)
            worse.append(result.D - grid)
    assert max(worse) < 1e-4, f"golden above the grid by up to {max(worse):.2e}"


@pytest.mark.parametrize("name", URDF_ROBOTS)
def test_refined_within_one_percent_of_exhaustive(human, name):
    """Each frame's own optimum (smoothing off in both: it searches near the previous k only); with the
    default smoothing refined's mean D stays within 1% of that optimum's too, at the motion's 50 Hz (the
    lag grows as the input is sampled slower: at 25 Hz 1.3% on Shadow, at 5 Hz 6% on LEAP, their fitted
    offsets in force; REFERENCE.md section 6)."""
    profile = _profile(name)

    def mapped(theta: np.ndarray, **config: Any) -> TrajectoryResult:
        return Mapper(human, profile, MapperConfig(**config)).map_trajectory(theta)

    theta = _motion(1.0)[::10]
    exhaustive = mapped(theta, optimizer="exhaustive", smoothing_deg=0.0)
    refined = mapped(theta, optimizer="refined", smoothing_deg=0.0)
    assert np.all(exhaustive.D <= refined.D + 1e-12)
    assert refined.D.mean() <= 1.01 * exhaustive.D.mean()
    assert exhaustive.D.mean() < exhaustive.D_k1.mean()
    theta = _motion(1.0)
    assert (
        mapped(theta, optimizer="refined").D.mean()
        <= 1.01 * mapped(theta, optimizer="exhaustive", smoothing_deg=0.0).D.mean()
    )


def _inside_urdf_limits(profile: RobotProfile, q: np.ndarray) -> list[str]:
    """Joints of profile (mimic joints included) outside their URDF limits at command q, with the value."""
    out = []
    for joint, value in profile.urdf_joint_values(q).items():
        limits = profile.tree.joints[joint].limits
        if limits is not None and not limits[0] - 1e-12 <= value <= limits[1] + 1e-12:
            out.append(f"{joint} = {value:.4f} outside {limits}")
    return out


@pytest.mark.parametrize("name", [*URDF_ROBOTS, "mimic"])
@pytest.mark.parametrize("optimizer", REALTIME_OPTIMIZERS)
def test_no_command_outside_the_urdf_limits(human, tmp_path: Path, name, optimizer):
    """Random input beyond the human range (fixed seed), k bounds wide open; a mimic follower at 3x its leader."""
    profile = with_mimic(tmp_path, multiplier=3.0, offset=0.1) if name == "mimic" else _profile(name)
    mapper = Mapper(human, profile, MapperConfig(optimizer=optimizer))
    theta = random_postures(human, 40, seed=9, margin=0.5)
    result = mapper.map_trajectory(theta)
    bad = [v for q in result.theta_r for v in _inside_urdf_limits(profile, q)]
    assert not bad, bad[:5]
    for joint, value in profile.hold.items():
        np.testing.assert_array_equal(result.theta_r[:, profile.command_index(joint)], value)
    if name == "mimic":  # the narrowed leader reaches its narrowed limit: the follower sits on its own
        dip = np.array([profile.urdf_joint_values(q)["index_dip"] for q in result.theta_r])
        assert np.isclose(np.abs(dip).max(), np.pi / 2, atol=1e-9)


def test_absent_little_finger_is_left_out(human):
    """Allegro has no little finger: the human little finger changes neither D nor the command."""
    mapper = Mapper(human, _profile("allegro_hand"))
    assert mapper.target.fingers[4] is None and len(mapper.joint_names) == 16
    theta = _motion(1.0)[::20]
    moved = theta.copy()
    moved[:, 16:20] = human.limits[16:20, 0]
    a, b = mapper.map_trajectory(theta), Mapper(human, _profile("allegro_hand")).map_trajectory(moved)
    np.testing.assert_array_equal(a.D, b.D)
    np.testing.assert_array_equal(a.theta_r, b.theta_r)


def test_weights_on_a_urdf_robot_weigh_the_points_it_has(human):
    """Allegro, pinch weights: D is the weighted mean over the points it has (an independent numpy
    computation from its commands); weights only on its missing little finger are refused."""
    mapper = Mapper(human, _profile("allegro_hand"), MapperConfig(weights="pinch"))
    theta = _motion(1.0)[::20]
    batch = mapper.map_trajectory(theta)
    w = PRESETS["pinch"][:21]  # the palm origin and thumb..ring
    for t in range(len(theta)):
        hat = [mapper.norm.human(feature_points(human, np.clip(theta[t], *human.limits.T))),
               mapper.norm.robot(chain_feature_points(mapper.robot, batch.theta_r[t]))]  # fmt: skip
        squared = np.sum((hat[0] - hat[1]) ** 2, axis=-1)[:21]
        assert batch.D[t] == pytest.approx(np.sqrt(np.sum(w * squared) / np.sum(w)), abs=1e-12)
        assert batch.D_uniform[t] == pytest.approx(np.sqrt(np.mean(squared)), abs=1e-12)
    little_only = (0.0,) * 21 + (1.0,) * 5
    with pytest.raises(ConfigError, match=r"every point this robot has weighs 0 \(it has thumb, index, middle, ring\)"):
        mapper.set_config(MapperConfig(weights=little_only))


@pytest.mark.process
@pytest.mark.parametrize("name", URDF_ROBOTS)
def test_map_command_writes_the_robot_joints_under_their_urdf_names(human, tmp_path: Path, name):
    profile = _profile(name)
    theta = _motion(1.0)[::5]
    t = 0.02 * np.arange(len(theta))
    path, out = tmp_path / "in.csv", tmp_path / "out.csv"
    write_trajectory(path, t, joint_columns(theta))
    command = [script("handmap"), "map", str(path), "-o", str(out), "--robot", name]
    run = subprocess.run(command, capture_output=True, text=True)
    assert run.returncode == 0, run.stderr
    header = out.read_text().splitlines()[0].split(",")
    robot_columns = [c for c in header if c.startswith("robot_")]
    assert robot_columns == [f"robot_{joint}" for joint in profile.command_order]
    assert [c for c in header if c.startswith("k_")] == [f"k_{joint}" for joint in profile.command_order]
    data = np.genfromtxt(out, delimiter=",", names=True, deletechars="")
    q = np.radians(np.column_stack([data[c] for c in robot_columns]))
    expected = Mapper(human, profile).map_trajectory(theta)
    np.testing.assert_allclose(q, expected.theta_r, rtol=0, atol=1e-6)
    np.testing.assert_allclose(data["D"], expected.D, rtol=0, atol=1e-6)
