"""`handmap robots import hand.xml`: MJCF hands, read through MuJoCo's compiled model. The MJCF files are
MuJoCo's own conversion of URDF hands (its `<mimic>` become joint equality constraints), with position
actuators added: importing the MJCF decides what importing the URDF decides, the profile loads and
passes the check, and the simulated robot runs the MJCF's own actuators."""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np
import pytest
from test_import_fixtures import FIXTURES, urdf_text

from app.cli import main
from app.errors import ModelError
from app.hands.bodies import profile_bodies
from app.hands.importer import import_urdf
from app.hands.profile import PROFILE_FILE, load_profile
from app.hands.visuals import body_meshes
from app.mapping.profile_check import check_profile
from app.robot.sim import SimulatedHand
from tests.test_importer import _shipped, assignment

COMPILER = '<mujoco><compiler balanceinertia="true" fusestatic="false" discardvisual="true"/></mujoco>'
KP = 3.0  # the converted hands' actuator gain [N m / rad] (the URDF path's is another)


def mjcf_of(urdf: str, path: Path, meshdir: Path | None = None) -> Path:
    """MuJoCo's MJCF of a URDF text, written to `path`, as a servo hand: no gravity, joint armature, one
    position actuator (kp = KP, critically damped, ctrlrange = the joint's range) per hinge that no joint
    equality makes a follower."""
    at = urdf.index(">", urdf.index("<robot")) + 1
    spec = mujoco.MjSpec.from_string(urdf[:at] + COMPILER + urdf[at:])
    if meshdir is not None:
        spec.meshdir = str(meshdir)
    spec.option.gravity = [0.0, 0.0, 0.0]
    followers = {e.name1 for e in spec.equalities}
    for joint in spec.joints:
        joint.armature = 0.01  # [kg m^2]: a servo's rotor; the generated links weigh 5 g
        if joint.type == mujoco.mjtJoint.mjJNT_HINGE and joint.name not in followers:
            actuator = spec.add_actuator(name=joint.name, target=joint.name, trntype=mujoco.mjtTrn.mjTRN_JOINT)
            actuator.set_to_position(kp=KP, dampratio=1.0)
            actuator.ctrlrange, actuator.ctrllimited = joint.range, True
    spec.compile()
    path.write_text(spec.to_xml())
    return path


def decisions(urdf: Path) -> dict[str, tuple[dict[str, float], float]]:
    return {d.joint: (d.source, round(d.offset, 6)) for d in import_urdf(urdf).decisions if d.source}


@pytest.mark.parametrize("name", ["three_joint_thumb_with_mimics", "two_joint_finger_with_linkage", "flexion_first"])
def test_an_mjcf_hand_imports_as_its_urdf_does_and_runs_its_own_actuators(name: str, tmp_path: Path) -> None:
    text = urdf_text(FIXTURES[name])
    (tmp_path / "hand.urdf").write_text(text)
    mjcf = mjcf_of(text, tmp_path / "hand.xml")
    assert decisions(mjcf) == decisions(tmp_path / "hand.urdf")
    result = import_urdf(mjcf)
    (tmp_path / PROFILE_FILE).write_text(result.toml(tmp_path))
    assert 'mjcf = "hand.xml"' in (tmp_path / PROFILE_FILE).read_text()
    profile = load_profile(tmp_path)
    assert all(c.ok for c in check_profile(profile))
    hand = SimulatedHand(tmp_path / PROFILE_FILE)
    assert hand.path == mjcf and np.all(hand.model.actuator_gainprm[:, 0] == KP)
    target = np.clip(np.full(len(hand.joint_names), 0.3), hand.limits[:, 0], hand.limits[:, 1])
    hand.set_target(target)
    hand.advance(2.0)
    np.testing.assert_allclose(hand.state().position, target, atol=0.02)


def test_the_allegro_hand_as_mjcf_gives_the_shipped_profile_and_its_meshes(tmp_path: Path) -> None:
    shipped = _shipped("allegro_hand")
    mjcf = mjcf_of(shipped.tree.path.read_text(), tmp_path / "allegro.xml", meshdir=shipped.tree.path.parent)
    result = import_urdf(mjcf, name="allegro_mjcf")
    (tmp_path / PROFILE_FILE).write_text(result.toml(tmp_path))
    imported = load_profile(tmp_path)
    assert assignment(imported, {}) == assignment(shipped, {})
    thumb = imported.joints["joint_12.0"]
    assert thumb.offset == pytest.approx(thumb.limits[0], abs=1e-6)  # 15 deg: a range excluding 0 (shipped: fitted)
    meshes = body_meshes(imported, profile_bodies(imported))
    assert sum(m is not None and len(m.faces) > 0 for m in meshes) >= 16


def test_a_slide_joint_is_refused_in_one_line(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    text = urdf_text(FIXTURES["four_fingers"])
    mjcf = mjcf_of(text, tmp_path / "hand.xml")
    mjcf.write_text(mjcf.read_text().replace('name="index_pip"', 'name="index_pip" type="slide"', 1))
    with pytest.raises(ModelError, match=r"joint 'index_pip' is a slide \(prismatic\) joint"):
        import_urdf(mjcf)
    assert main(["robots", "import", str(mjcf), "-o", str(tmp_path / "out")]) == 2
    assert "\n" not in capsys.readouterr().err.strip()
