"""`handmap bench --peer`: its scoring by one forward kinematics, checked against yourdfpy's, and a run
next to dex-retargeting where that optional extra is installed (it skips, saying so, where it is not)."""

from __future__ import annotations

import importlib.util

import numpy as np
import pytest
import yourdfpy

from app.bench.fingertips import TipVectors, joint_values, link_positions, shape_distance, tip_errors_mm
from app.bench.peer import PEER_EXTRA, PeerMissing, dex_config_class, pinch_mm, robot_peer
from app.errors import ModelError
from app.hands.model import load_hand
from app.hands.profile import load_profile
from app.mapping.mapper import Mapper
from tests.shared_data import RECORDED_KEYPOINTS, needs_recorded_hand

HAS_DEX = importlib.util.find_spec("dex_retargeting") is not None and importlib.util.find_spec("torch") is not None
SHADOW_TIPS = TipVectors(
    ("palm",) * 5, ("thtip", "fftip", "mftip", "rftip", "lftip"), (0,) * 5, (4, 8, 12, 16, 20), 1.2
)  # fmt: skip  (shadow_hand_right.yml's fingertips)


def _profile(name: str):
    try:
        return load_profile(name)
    except ModelError as e:
        pytest.skip(f"the URDF of {name} is not on this machine: {e}")


def _postures(profile, n: int, seed: int) -> np.ndarray:
    """(n, n_command) random commands inside the URDF limits [rad]."""
    rng = np.random.default_rng(seed)
    lim = np.array([profile.tree.joints[name].limits or (-1.0, 1.0) for name in profile.command_order])
    return rng.uniform(lim[:, 0], lim[:, 1], (n, len(lim)))


def _yourdfpy_vectors(profile, vectors: TipVectors, q: np.ndarray) -> np.ndarray:
    """(T, V, 3) [m]: origin-to-tip vectors in the URDF's root frame, by yourdfpy's own kinematics."""
    urdf = yourdfpy.URDF.load(str(profile.tree.path), load_meshes=False, build_collision_scene_graph=False)
    out = []
    for row in q:
        urdf.update_cfg({name: value for name, value in profile.urdf_joint_values(row).items() if name in
                         urdf.actuated_joint_names})  # fmt: skip
        tip = [urdf.get_transform(link, urdf.base_link)[:3, 3] for link in vectors.task_links]
        origin = [urdf.get_transform(link, urdf.base_link)[:3, 3] for link in vectors.origin_links]
        out.append(np.array(tip) - np.array(origin))
    return np.array(out)


def test_fingertip_error_is_what_yourdfpy_kinematics_gives() -> None:
    """A 'human' whose scaled wrist-to-tip vectors are exactly the robot's own (by yourdfpy) scores 0 mm; moving
    one fingertip keypoint by 10 mm / scaling scores 10 mm on that vector alone."""
    shadow = _profile("shadow_hand")
    q = _postures(shadow, 6, seed=3)
    robot = _yourdfpy_vectors(shadow, SHADOW_TIPS, q)
    keypoints = np.zeros((len(q), 21, 3))
    keypoints[:, list(SHADOW_TIPS.human_task)] = robot / SHADOW_TIPS.scaling
    np.testing.assert_allclose(tip_errors_mm(shadow, SHADOW_TIPS, q, keypoints), 0.0, atol=1e-6)
    keypoints[:, 8, 2] += 0.010 / SHADOW_TIPS.scaling  # the index tip, 10 mm on the robot's scale
    errors = tip_errors_mm(shadow, SHADOW_TIPS, q, keypoints)
    np.testing.assert_allclose(errors[:, 1], 10.0, atol=1e-6)
    np.testing.assert_allclose(np.delete(errors, 1, axis=1), 0.0, atol=1e-6)


def test_link_positions_are_yourdfpys_on_the_shipped_urdf() -> None:
    """fps_hand's URDF (generated; on every machine) at random commands: every fingertip where yourdfpy puts it."""
    fps = load_profile("fps_hand")
    leaves = fps.tree.leaves()
    vectors = TipVectors((fps.palm_link,) * len(leaves), tuple(leaves), (0,) * len(leaves), (8,) * len(leaves), 1.0)
    q = _postures(fps, 5, seed=4)
    values = joint_values(fps, q)
    ours = link_positions(fps.tree, values, leaves) - link_positions(fps.tree, values, [fps.palm_link])
    assert len(leaves) == 5
    np.testing.assert_allclose(ours, _yourdfpy_vectors(fps, vectors, q), atol=1e-9)


def test_shape_distance_is_the_mappers_own_distance() -> None:
    """D of a command scored from outside equals the D the mapper reported for it (every point weighing 1)."""
    human, shadow = load_hand("human_default"), _profile("shadow_hand")
    rng = np.random.default_rng(5)
    lim = human.limits
    theta = rng.uniform(lim[:, 0], lim[:, 1], (40, 20))
    mapper = Mapper(human, shadow)
    batch = mapper.map_trajectory(theta)
    np.testing.assert_allclose(shape_distance(human, shadow, mapper.norm, theta, batch.theta_r), batch.D_uniform,
                               rtol=1e-9)  # fmt: skip


def test_pinch_distance_is_the_thumb_index_tip_distance() -> None:
    shadow = _profile("shadow_hand")
    q = _postures(shadow, 4, seed=6)
    v = _yourdfpy_vectors(shadow, SHADOW_TIPS, q)
    np.testing.assert_allclose(pinch_mm(shadow, SHADOW_TIPS, q), 1e3 * np.linalg.norm(v[:, 0] - v[:, 1], axis=-1))


@pytest.mark.skipif(HAS_DEX, reason="dex-retargeting is installed here: the missing-extra error cannot be seen")
def test_without_the_extra_the_error_names_the_install_command() -> None:
    with pytest.raises(PeerMissing, match=r"pip install -e '\.\[peer\]'"):
        dex_config_class()
    assert PEER_EXTRA == "pip install -e '.[peer]'"


@pytest.mark.slow
@needs_recorded_hand
@pytest.mark.skipif(not HAS_DEX, reason=f"dex-retargeting and torch are not installed ({PEER_EXTRA})")
def test_peer_bench_runs_both_tools_on_the_filmed_hand() -> None:
    """Shadow on 60 filmed frames: every row scored; dex-retargeting's vector objective, which aims at the tips,
    lands them nearer than handmap's k = 1, and handmap's golden has the lower D (each wins its own objective)."""
    _profile("shadow_hand")
    keypoints = np.load(RECORDED_KEYPOINTS)[:60]
    result = robot_peer("shadow_hand", keypoints, dex_config_class())
    rows = result["rows"]
    assert {"handmap golden", "handmap fixed", "dex vector", "dex vector_unfiltered", "dex dexpilot"} <= set(rows)
    for row in rows.values():
        assert np.isfinite(row["tip_mm"]) and row["tip_mm"] > 0 and np.isfinite(row["mean_D"])
        assert row["cpu"]["n"] == 60 and row["wall"]["median_us"] > 0
    assert rows["dex vector_unfiltered"]["tip_mm"] < rows["handmap fixed"]["tip_mm"]
    assert rows["handmap golden"]["mean_D"] < rows["dex vector"]["mean_D"]
