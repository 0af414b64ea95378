"""Chain kinematics of robot profiles: the compiled kernel against yourdfpy and MuJoCo (and the closed-form D-H).

Random joint vectors inside the URDF limits (fixed seed); joints are matched by name, never by order.
A profile whose URDF is not on this machine (../shared/robots, $HANDMAP_ROBOTS) is skipped, saying so.
"""

from __future__ import annotations

import re
import tomllib
import xml.etree.ElementTree as ET
from pathlib import Path

import mujoco
import numpy as np
import pytest
import yourdfpy

from app.errors import InputError, ModelError
from app.hands.chain import chain_feature_points, pack_chains
from app.hands.kinematics import feature_points
from app.hands.model import load_hand
from app.hands.profile import PROFILE_FILE, RobotProfile, load_profile, parse_profile

PROFILES = ("fps_hand", "shadow_hand", "allegro_hand")
MUJOCO_URDF = '<mujoco><compiler balanceinertia="true" fusestatic="false" discardvisual="true"/></mujoco>'
N_SAMPLES = 50


def _profile(name: str) -> RobotProfile:
    try:
        return load_profile(name)
    except ModelError as e:
        if "not found; looked in" in str(e):
            pytest.skip(f"the URDF of {name} is not on this machine: {e}")
        raise


def random_commands(profile: RobotProfile, n: int, seed: int = 7) -> np.ndarray:
    """(n, n_command) joint vectors uniform inside the URDF limits (continuous joints: +-pi) [rad]."""
    limits = np.array([profile.tree.joints[j].limits or (-np.pi, np.pi) for j in profile.command_order])
    return np.random.default_rng(seed).uniform(limits[:, 0], limits[:, 1], size=(n, len(limits)))


def expected_points(profile: RobotProfile, link_positions: dict[str, np.ndarray]) -> np.ndarray:
    """(26, 3) feature points from link origins given in the palm link frame, turned into the palm frame."""
    out = np.full((26, 3), np.nan)
    out[0] = 0.0
    for f, finger in enumerate(profile.fingers):
        for i, point in enumerate(finger.points if finger is not None else ()):
            a, b = link_positions[point.link_a], link_positions[point.link_b]
            out[1 + 5 * f + i] = ((1.0 - point.fraction) * a + point.fraction * b) @ profile.R_link_palm
    return out


def mujoco_model(urdf: Path, tmp_path: Path) -> mujoco.MjModel:
    """MuJoCo's own URDF import with the compiler options hand URDFs need (meshes from the URDF's folder)."""
    text = urdf.read_text()
    extension = MUJOCO_URDF.replace("<compiler ", f'<compiler meshdir="{urdf.parent}" strippath="false" ')
    text = re.sub(r"(<robot[^>]*>)", lambda m: m.group(1) + extension, text, count=1)
    path = tmp_path / urdf.name
    path.write_text(text)
    return mujoco.MjModel.from_xml_path(str(path))


@pytest.mark.parametrize("name", PROFILES)
def test_chain_points_agree_with_yourdfpy(name: str) -> None:
    profile = _profile(name)
    urdf = yourdfpy.URDF.load(str(profile.tree.path), load_meshes=False, build_collision_scene_graph=False)
    q = random_commands(profile, N_SAMPLES)
    points = chain_feature_points(profile, q)
    for n in range(N_SAMPLES):
        values = profile.urdf_joint_values(q[n])
        urdf.update_cfg({j: values[j] for j in urdf.actuated_joint_names})  # yourdfpy resolves mimics itself
        links = {link: urdf.get_transform(link, profile.palm_link)[:3, 3] for link in profile.tree.links}
        np.testing.assert_allclose(points[n], expected_points(profile, links), rtol=0, atol=1e-9)


@pytest.mark.parametrize("name", PROFILES)
def test_chain_points_agree_with_mujoco(name: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    profile = _profile(name)  # before the chdir: ../shared/robots is seen from the current directory
    monkeypatch.chdir(tmp_path)  # MuJoCo writes MUJOCO_LOG.TXT (mesh warnings) into the working folder
    model = mujoco_model(profile.tree.path, tmp_path)
    data = mujoco.MjData(model)
    q = random_commands(profile, N_SAMPLES, seed=11)
    points = chain_feature_points(profile, q)
    palm = model.body(profile.palm_link).id
    bodies = {link: model.body(link).id for link in profile.tree.links if link != profile.tree.root}
    for n in range(N_SAMPLES):
        for joint, value in profile.urdf_joint_values(q[n]).items():  # by name: MuJoCo's order is depth-first
            data.qpos[model.jnt_qposadr[model.joint(joint).id]] = value
        mujoco.mj_kinematics(model, data)
        R_world_palm = data.xmat[palm].reshape(3, 3)
        links = {link: (data.xpos[b] - data.xpos[palm]) @ R_world_palm for link, b in bodies.items()}
        np.testing.assert_allclose(points[n], expected_points(profile, links), rtol=0, atol=1e-9)


def test_fps_hand_chains_equal_the_closed_form_dh_kinematics() -> None:
    hand = load_hand("fps_hand")
    theta = random_commands(load_profile("fps_hand"), 200, seed=3)
    np.testing.assert_allclose(
        chain_feature_points(load_profile("fps_hand"), theta), feature_points(hand, theta), rtol=0, atol=1e-12
    )


def with_mimic(tmp_path: Path, multiplier: float = 0.8, offset: float = 0.1) -> RobotProfile:
    """fps_hand with index_dip following index_pip (multiplier, offset [rad]) through a URDF <mimic>."""
    source = load_profile("fps_hand")
    robot = ET.parse(source.tree.path).getroot()
    dip = next(el for el in robot.findall("joint") if el.get("name") == "index_dip")
    ET.SubElement(dip, "mimic", joint="index_pip", multiplier=str(multiplier), offset=str(offset))
    (tmp_path / "mimic.urdf").write_bytes(ET.tostring(robot))
    (tmp_path / "assets").symlink_to(source.tree.path.parent / "assets")
    data = tomllib.loads(source.path.read_text())
    data["urdf"] = "mimic.urdf"
    data["command_order"].remove("index_dip")
    del data["joint"]["index_dip"]
    return parse_profile(data, tmp_path / PROFILE_FILE)


def test_mimic_joints_follow_their_leader_in_kernel_yourdfpy_and_mujoco(tmp_path: Path) -> None:
    profile = with_mimic(tmp_path)
    assert len(profile.command_order) == 19 and "index_dip" not in profile.joints
    q = random_commands(profile, N_SAMPLES, seed=5)
    points = chain_feature_points(profile, q)
    urdf = yourdfpy.URDF.load(str(profile.tree.path), load_meshes=False, build_collision_scene_graph=False)
    assert "index_dip" not in urdf.actuated_joint_names
    (tmp_path / "mujoco").mkdir()
    model = mujoco_model(profile.tree.path, tmp_path / "mujoco")
    data = mujoco.MjData(model)
    palm = model.body("palm").id
    for n in range(N_SAMPLES):
        values = profile.urdf_joint_values(q[n])
        assert values["index_dip"] == pytest.approx(0.8 * values["index_pip"] + 0.1, abs=1e-15)
        urdf.update_cfg({j: values[j] for j in urdf.actuated_joint_names})
        links = {link: urdf.get_transform(link, "palm")[:3, 3] for link in profile.tree.links}
        np.testing.assert_allclose(points[n], expected_points(profile, links), rtol=0, atol=1e-9)
        for joint, value in values.items():
            data.qpos[model.jnt_qposadr[model.joint(joint).id]] = value
        mujoco.mj_kinematics(model, data)
        R = data.xmat[palm].reshape(3, 3)
        links = {link: (data.xpos[model.body(link).id] - data.xpos[palm]) @ R for link in profile.tree.links}
        np.testing.assert_allclose(points[n], expected_points(profile, links), rtol=0, atol=1e-9)


def test_packed_rows_and_shape_checks() -> None:
    profile = load_profile("fps_hand")
    packed = pack_chains(profile)
    assert packed.rows.shape == (5, 16 + 18 * 5) and packed.n_command == 20 and packed.present.all()
    assert chain_feature_points(packed, np.zeros((2, 3, 20))).shape == (2, 3, 26, 3)
    with pytest.raises(InputError, match=r"q must have shape \(\.\.\., 20\) \(the command joints\), got \(4, 16\)"):
        chain_feature_points(packed, np.zeros((4, 16)))
