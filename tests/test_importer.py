"""`handmap robots import`: the heuristics reproduce the shipped Shadow, Allegro and LEAP profiles, from
geometry alone (also with every link and joint renamed at random), and every shipped profile passes
`handmap robots check`."""

from __future__ import annotations

import random
import re
from pathlib import Path

import numpy as np
import pytest

from app.bench.mapping import demo_motion
from app.cli import main
from app.errors import ModelError
from app.hands.importer import import_urdf
from app.hands.model import MODELS_DIR, load_hand
from app.hands.profile import PROFILE_FILE, RobotProfile, load_profile
from app.joints import FINGERS, JOINT_NAMES
from app.mapping.mapper import Mapper
from app.mapping.offset_fit import with_offsets
from app.mapping.profile_check import check_profile

SHIPPED = ("shadow_hand", "allegro_hand", "leap_hand")


def _shipped(name: str) -> RobotProfile:
    try:
        return load_profile(name)
    except ModelError as e:
        pytest.skip(f"the URDF of {name} is not on this machine: {e}")


def assignment(profile: RobotProfile, rename: dict[str, str]) -> dict[str, object]:
    """What the importer must reproduce, in the shipped profile's names: chains, points, joints, signs, side."""
    back = {v: k for k, v in rename.items()}
    name = lambda n: back.get(n, n)  # noqa: E731
    joints = {}
    for joint in profile.joints.values():
        (human,) = np.flatnonzero(joint.source)
        joints[name(joint.name)] = (JOINT_NAMES[human], float(np.sign(joint.source[human])))
    return {
        "palm": name(profile.palm_link),
        "side": profile.side,
        "fingers": [None if f is None else (name(f.end), [name(p.link_a) for p in f.points]) for f in profile.fingers],
        "joints": joints,
        "held": sorted(name(j) for j in profile.hold),
    }


def randomized(urdf: Path, folder: Path, seed: int) -> tuple[Path, dict[str, str]]:
    """A copy of the URDF with every link and joint name replaced by a random one; returns the renaming."""
    text = urdf.read_text()
    names = re.findall(r'<(?:link|joint)\s[^>]*?name="([^"]+)"', text)
    rng = random.Random(seed)
    rename = {n: "n" + "".join(rng.choices("abcdefghijklmnopqrstuvwxyz0123456789", k=10)) for n in names}
    text = re.sub(r'\b(name|link|joint)="([^"]+)"', lambda m: f'{m[1]}="{rename.get(m[2], m[2])}"', text)
    path = folder / "hand.urdf"
    path.write_text(text)
    return path, rename


@pytest.mark.parametrize("name", SHIPPED)
@pytest.mark.parametrize("names", ["original", "random"])
def test_import_reproduces_the_shipped_assignment(name: str, names: str, tmp_path: Path) -> None:
    shipped = _shipped(name)
    urdf, rename = shipped.tree.path, {}
    if names == "random":
        urdf, rename = randomized(urdf, tmp_path, seed=2026)
    result = import_urdf(urdf, name="imported")
    (tmp_path / "out").mkdir()
    (tmp_path / "out" / PROFILE_FILE).write_text(result.toml(tmp_path / "out"))
    imported = load_profile(tmp_path / "out" / PROFILE_FILE)
    assert assignment(imported, rename) == assignment(shipped, {})
    angle = np.degrees(np.arccos(np.clip((np.trace(imported.R_link_palm.T @ shipped.R_link_palm) - 1) / 2, -1, 1)))
    assert angle < 10.0, f"imported palm frame {angle:.1f} deg from the shipped one"


def test_cli_prints_the_decisions_and_writes_a_profile_that_loads(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    urdf = _shipped("allegro_hand").tree.path
    assert main(["robots", "import", str(urdf), "-o", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "palm: base_link   side: right" in out and "little: absent" in out
    assert re.search(r"joint_12.0\s+thumb_mcp\s+-1\s+15..80\s+moves the tip across the palm", out)
    assert "check thumb: ok" in out and "check: passed" in out
    assert f"wrote {tmp_path / PROFILE_FILE}" in out
    assert f"next: handmap robots fit {tmp_path} --write" in out
    assert load_profile(tmp_path).fingers[FINGERS.index("little")] is None
    assert main(["robots", "import", str(urdf), "-o", str(tmp_path)]) == 2  # refuses to overwrite
    assert "pass --force to overwrite it" in capsys.readouterr().err


def test_a_three_joint_thumb_imports_loads_and_passes_the_check(tmp_path: Path) -> None:
    """Allegro with its thumb's joint_13 made fixed: the old importer refused "a thumb with fewer than 4 joints"."""
    urdf = _shipped("allegro_hand").tree.path
    text = re.sub(r'(<joint name="joint_13.0" type=)"revolute"', r'\1"fixed"', urdf.read_text())
    (tmp_path / "three_joint_thumb.urdf").write_text(text)
    result = import_urdf(tmp_path / "three_joint_thumb.urdf")
    thumb = {d.joint: d.source for d in result.decisions if d.finger == "thumb"}
    expected = {"joint_12.0": "thumb_mcp", "joint_14.0": "thumb_pip", "joint_15.0": "thumb_dip"}
    assert thumb == {joint: {human: -1.0} for joint, human in expected.items()}
    (tmp_path / PROFILE_FILE).write_text(result.toml(tmp_path))
    assert all(c.ok for c in check_profile(load_profile(tmp_path)))


@pytest.mark.parametrize("name", SHIPPED)
def test_every_shipped_profile_passes_the_check(name: str, capsys: pytest.CaptureFixture[str]) -> None:
    """LEAP's flexion: the old importer held its MCP flexion at 0 and drove the PIP the wrong way."""
    _shipped(name)
    assert main(["robots", "check", name]) == 0
    out = capsys.readouterr().out
    assert out.count(": ok: tip") == 4 + (name == "shadow_hand") and out.endswith("check: passed\n")


def test_the_fps_hand_urdf_imports_with_its_thumb_flexing_the_human_way(tmp_path: Path) -> None:
    """The paper's hand as a URDF: symmetric thumb ranges, flexion negative as the human's; the thumb's
    flexion sign comes from the tip moving towards the palm, not from the range side."""
    result = import_urdf(MODELS_DIR / "fps_hand" / "fps_hand.urdf", name="imported")
    sources = {d.joint: d.source for d in result.decisions}
    assert sources["thumb_pip"] == {"thumb_pip": 1.0} and sources["thumb_dip"] == {"thumb_dip": 1.0}
    assert not result.guesses
    (tmp_path / PROFILE_FILE).write_text(result.toml(tmp_path))
    assert all(c.ok for c in check_profile(load_profile(tmp_path)))


@pytest.mark.parametrize("name", SHIPPED)
def test_the_imported_profile_maps_the_demo_motions_as_the_shipped_one(name: str, tmp_path: Path) -> None:
    """Mean D of golden over the demo motions within 2% of the shipped profile's (they differ in rounding),
    the shipped profile taken with the importer's offsets: its own are fitted (`handmap robots fit`)."""
    shipped = _shipped(name)
    (tmp_path / PROFILE_FILE).write_text(import_urdf(shipped.tree.path, name="imported").toml(tmp_path))
    imported = load_profile(tmp_path)
    unfitted = with_offsets(shipped, {j: imported.joints[j].offset for j in shipped.joints})
    human = load_hand("human_default")
    theta = demo_motion(human)
    D = [Mapper(human, p).map_trajectory(theta).D.mean() for p in (unfitted, imported)]
    assert abs(D[1] - D[0]) <= 0.02 * D[0], D
