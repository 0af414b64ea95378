"""Every hand model folder: required files, up-to-date generated assets, loading in yourdfpy and
MuJoCo, 1 s of stepping without MuJoCo warnings, and the same feature points from three views."""

from __future__ import annotations

import re
import xml.etree.ElementTree as ET
from pathlib import Path

import mujoco
import numpy as np
import pytest
import yourdfpy

from app.cli import main
from app.hands.body import feature_frames
from app.hands.generate import generated_files, write_generated
from app.hands.kinematics import feature_points
from app.hands.mjcf import feature_sites
from app.hands.model import MODELS_DIR, HandModel, available_models, load_hand
from app.joints import FINGERS, JOINT_NAMES

MODELS = available_models()


def test_default_models_exist() -> None:
    assert {"human_default", "fps_hand"} <= set(MODELS)


@pytest.fixture(scope="module", params=MODELS)
def hand(request: pytest.FixtureRequest) -> HandModel:
    return load_hand(request.param)


def _configurations(hand: HandModel, n: int, seed: int) -> np.ndarray:
    """(n + 2, 20): the lower and upper limit corners, then n uniform draws inside the limits."""
    lim = hand.limits
    draws = np.random.default_rng(seed).uniform(lim[:, 0], lim[:, 1], size=(n, 20))
    return np.vstack([lim[:, 0], lim[:, 1], draws])


def _referenced_meshes(folder: Path, name: str) -> set[str]:
    urdf = ET.parse(folder / f"{name}.urdf").getroot()
    from_urdf = {m.get("filename", "") for m in urdf.iter("mesh")}
    mjcf = ET.parse(folder / f"{name}.xml").getroot()
    meshdir = mjcf.find("compiler").get("meshdir")  # type: ignore[union-attr]
    from_mjcf = {f"{meshdir}/{m.get('file')}" for m in mjcf.iter("mesh") if m.get("file")}
    assert from_urdf == from_mjcf, "URDF and MJCF must use the same meshes"
    return from_urdf


def test_folder_has_required_files(hand: HandModel) -> None:
    folder = MODELS_DIR / hand.name
    assert hand.name == folder.name, "hand.toml's name must be its folder's name"
    for rel in ("hand.toml", "README.md", f"{hand.name}.urdf", f"{hand.name}.xml", "scene.xml"):
        assert (folder / rel).is_file(), f"{folder / rel} is missing"
    readme = (folder / "README.md").read_text()
    assert re.search(r"^#+ Generated files", readme, re.MULTILINE), "README needs a 'Generated files' section"
    meshes = _referenced_meshes(folder, hand.name)
    assert meshes, "no meshes referenced"
    for rel in meshes:
        assert (folder / rel).is_file(), f"referenced mesh {rel} is missing"
    on_disk = {f"assets/{p.name}" for p in (folder / "assets").iterdir()}
    assert on_disk == meshes, f"unreferenced files in assets/: {sorted(on_disk - meshes)}"


def test_generated_files_are_up_to_date(hand: HandModel, tmp_path: Path) -> None:
    """Regenerating into a fresh folder gives exactly the committed bytes (and nothing else)."""
    folder = MODELS_DIR / hand.name
    write_generated(hand, tmp_path)
    fresh = sorted(p.relative_to(tmp_path) for p in tmp_path.rglob("*") if p.is_file())
    assert fresh, "nothing generated"
    for rel in fresh:
        committed = folder / rel
        assert committed.is_file(), f"{rel} is generated but not in {folder}: run `handmap models build`"
        assert committed.read_bytes() == (tmp_path / rel).read_bytes(), (
            f"{committed} differs from a fresh build: run `handmap models build {hand.name}`"
        )
    assert generated_files(hand) == generated_files(hand), "generation is not deterministic"


def test_urdf_loads_in_yourdfpy(hand: HandModel) -> None:
    urdf = yourdfpy.URDF.load(str(MODELS_DIR / hand.name / f"{hand.name}.urdf"))
    assert urdf.validate()
    assert urdf.base_link == "palm"
    assert sorted(urdf.actuated_joint_names) == sorted(JOINT_NAMES)
    for i, name in enumerate(JOINT_NAMES):
        joint = urdf.joint_map[name]
        assert joint.type == "revolute"
        np.testing.assert_array_equal(joint.axis, [0.0, 0.0, 1.0])
        assert (joint.limit.lower, joint.limit.upper) == tuple(hand.limits[i]), name
    for finger in FINGERS:
        assert urdf.joint_map[f"{finger}_tip_joint"].type == "fixed"
    # every visual mesh was found and read: the scene holds one non-empty geometry per visual
    n_visuals = sum(len(link.visuals) for link in urdf.robot.links)
    assert len(urdf.scene.geometry) == n_visuals > 0
    assert all(len(g.faces) > 0 for g in urdf.scene.geometry.values())
    for link in urdf.robot.links:
        if link.name.endswith("_tip"):
            continue
        assert link.inertial is not None and link.inertial.mass > 0, link.name
        assert np.all(np.linalg.eigvalsh(link.inertial.inertia) > 0), link.name


def test_mjcf_loads_in_mujoco(hand: HandModel) -> None:
    folder = MODELS_DIR / hand.name
    for file in (f"{hand.name}.xml", "scene.xml"):
        model = mujoco.MjModel.from_xml_path(str(folder / file))
        assert model.nu == 20
        for i, name in enumerate(JOINT_NAMES):
            joint = model.joint(name)
            actuator = model.actuator(name)
            assert actuator.trnid[0] == joint.id
            np.testing.assert_array_equal(joint.range, hand.limits[i])
            np.testing.assert_array_equal(actuator.ctrlrange, hand.limits[i])
            assert model.jnt_limited[joint.id] and model.actuator_ctrllimited[actuator.id]
        for site in feature_sites(FINGERS):
            model.site(site)  # raises KeyError if missing
        assert model.ngeom > 0 and model.nmesh > 0


def test_scene_steps_one_second_without_warnings(hand: HandModel) -> None:
    """Random targets inside ctrlrange at every step for 1 s (as mujoco_menagerie's model test)."""
    model = mujoco.MjModel.from_xml_path(str(MODELS_DIR / hand.name / "scene.xml"))
    data = mujoco.MjData(model)
    rng = np.random.default_rng(3)
    lo, hi = model.actuator_ctrlrange[:, 0], model.actuator_ctrlrange[:, 1]
    while data.time < 1.0:
        data.ctrl[:] = rng.uniform(lo, hi)
        mujoco.mj_step(model, data)
    for name, w in mujoco.mjtWarning.__members__.items():
        if name != "mjNWARNING":
            assert data.warning[int(w)].number == 0, f"MuJoCo warning {name} in {hand.name}/scene.xml"
    assert len(data.warning) == int(mujoco.mjtWarning.mjNWARNING) == 7
    assert np.all(np.isfinite(data.qpos))
    assert data.time >= 1.0


def test_feature_points_agree_between_kinematics_yourdfpy_and_mujoco(hand: HandModel) -> None:
    thetas = _configurations(hand, n=25, seed=11)
    expected = feature_points(hand, thetas)  # (27, 26, 3) in the palm frame

    urdf = yourdfpy.URDF.load(str(MODELS_DIR / hand.name / f"{hand.name}.urdf"), load_meshes=False)
    frames = feature_frames(FINGERS)
    model = mujoco.MjModel.from_xml_path(str(MODELS_DIR / hand.name / "scene.xml"))
    data = mujoco.MjData(model)
    qadr = [model.jnt_qposadr[model.joint(name).id] for name in JOINT_NAMES]
    site_ids = [model.site(s).id for s in feature_sites(FINGERS)]
    palm = model.body("palm").id

    for theta, p_expected in zip(thetas, expected, strict=True):
        urdf.update_cfg(dict(zip(JOINT_NAMES, theta, strict=True)))
        p_urdf = np.array([urdf.get_transform(frame_to=f, frame_from="palm")[:3, 3] for f in frames])
        np.testing.assert_allclose(p_urdf, p_expected, rtol=0, atol=1e-9)

        data.qpos[qadr] = theta
        mujoco.mj_kinematics(model, data)
        R_world_palm = data.xmat[palm].reshape(3, 3)
        p_mujoco = (data.site_xpos[site_ids] - data.xpos[palm]) @ R_world_palm  # rows: R^T (x - p)
        np.testing.assert_allclose(p_mujoco, p_expected, rtol=0, atol=1e-9)

    # the comparison sees a real difference: the fingertips move between configurations
    assert np.ptp(expected[:, 5::5], axis=0).max() > 0.05


def test_cli_builds_into_a_folder_and_checks(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["models", "build", "--out", str(tmp_path), "fps_hand"]) == 0
    out = capsys.readouterr().out
    assert "fps_hand.urdf" in out and "written" in out
    assert (tmp_path / "fps_hand" / "scene.xml").is_file()
    assert main(["models", "build", "--check", "--out", str(tmp_path), "fps_hand"]) == 0
    (tmp_path / "fps_hand" / "scene.xml").write_text("<mujoco/>")
    (tmp_path / "fps_hand" / "assets" / "old.stl").write_bytes(b"")
    assert main(["models", "build", "--check", "--out", str(tmp_path), "fps_hand"]) == 1
    assert "scene.xml" in capsys.readouterr().out
    assert main(["models", "build", "--out", str(tmp_path), "fps_hand"]) == 0
    out = capsys.readouterr().out
    assert "1 written" in out and "1 removed" in out
    assert main(["models", "build", "--check"]) == 0  # the committed models are up to date


def test_cli_names_the_models_that_exist(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["models", "build", "--check", "no_such_hand"]) == 2
    err = capsys.readouterr().err
    assert "no_such_hand" in err and "fps_hand" in err
