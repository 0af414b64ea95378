"""`handmap robots import` on hands of every kind, generated here as URDF files: each imports with the
expected roles and signs, loads, passes `robots check` and maps a demo motion within its limits."""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
import pytest

from app.cli import main
from app.glove.motions import make_motion
from app.hands.importer import ImportedProfile, import_urdf
from app.hands.model import load_hand
from app.hands.profile import PROFILE_FILE, RobotProfile, load_profile
from app.joints import FINGERS
from app.mapping.mapper import Mapper
from app.mapping.problem import profile_target
from app.mapping.profile_check import check_profile


@dataclass(frozen=True)
class J:
    """One generated joint: its origin from the previous link (xyz [m], rpy [rad]), axis, limits [deg], mimic."""

    name: str
    xyz: tuple[float, float, float]
    axis: tuple[float, float, float]
    limits: tuple[float, float]
    mimic: tuple[str, float, float] | None = None
    rpy: tuple[float, float, float] = (0.0, 0.0, 0.0)
    type: str = "revolute"


def finger(f: str, y: float, flex_axis: float = -1.0, abd: bool = True) -> list[J]:
    """A 4-joint finger along +x at y [m] (palm front +z): abd, mcp, pip, dip; flexion positive for flex_axis -1."""
    lim = (-10.0, 90.0) if flex_axis < 0 else (-90.0, 10.0)
    joints = [J(f"{f}_abd", (0.09, y, 0.0), (0.0, 0.0, 1.0), (-20.0, 20.0))] if abd else []
    first = (0.005, 0.0, 0.0) if abd else (0.095, y, 0.0)
    return [
        *joints,
        J(f"{f}_mcp", first, (0.0, flex_axis, 0.0), lim),
        J(f"{f}_pip", (0.045, 0.0, 0.0), (0.0, flex_axis, 0.0), lim),
        J(f"{f}_dip", (0.03, 0.0, 0.0), (0.0, flex_axis, 0.0), lim),
    ]


def thumb(mimic_dip: bool = False) -> list[J]:
    """A 4-joint thumb below the index pointing to -y: rotation towards the palm, abduction, two flexions."""
    dip = ("thumb_pip", 0.8, 0.0) if mimic_dip else None
    return [
        J("thumb_rot", (-0.046, -0.019, -0.018), (-1.0, 0.0, 0.0), (15.0, 80.0)),
        J("thumb_abd", (-0.03, -0.038, 0.005), (0.0, -1.0, 0.0), (-6.0, 67.0)),
        J("thumb_pip", (0.0, -0.017, 0.0), (0.0, 0.0, 1.0), (-11.0, 94.0)),
        J("thumb_dip", (0.0, -0.052, 0.0), (0.0, 0.0, 1.0), (-9.0, 98.0), dip),
    ]


TIP = {"thumb": (0.0, -0.04, 0.0)}


def _link(name: str) -> str:
    """A link with a small inertia (MuJoCo, which reads these files too, refuses massless moving bodies)."""
    inertia = 'ixx="1e-7" ixy="0" ixz="0" iyy="1e-7" iyz="0" izz="1e-7"'
    return f'<link name="{name}"><inertial><mass value="0.005"/><inertia {inertia}/></inertial></link>'


def urdf_text(fingers: dict[str, list[J]], rename: dict[str, str] | None = None) -> str:
    """A URDF: a root `base`, the palm below it, each finger a chain from the palm ending in a fixed tip link."""
    name = (rename or {}).get
    lines = ['<robot name="generated">', _link("base"), _link("palm")]
    lines.append(
        '<joint name="mount" type="fixed"><parent link="base"/><child link="palm"/>'
        '<origin xyz="0 0 0.05" rpy="0.3 -0.2 0.5"/></joint>'
    )
    for f, joints in fingers.items():
        parent = "palm"
        for j in joints:
            link = name(j.name + "_link", j.name + "_link")
            mimic = (
                ""
                if j.mimic is None
                else f'<mimic joint="{name(j.mimic[0], j.mimic[0])}" multiplier="{j.mimic[1]}" offset="{j.mimic[2]}"/>'
            )
            lo, hi = np.radians(j.limits)
            lines += [
                _link(link),
                f'<joint name="{name(j.name, j.name)}" type="{j.type}"><parent link="{parent}"/><child link="{link}"/>'
                f'<origin xyz="{" ".join(map(str, j.xyz))}" rpy="{" ".join(map(str, j.rpy))}"/>'
                f'<axis xyz="{" ".join(map(str, j.axis))}"/><limit lower="{lo}" upper="{hi}" effort="1" velocity="1"/>'
                f"{mimic}</joint>",
            ]
            parent = link
        tip = name(f + "_tip", f + "_tip")
        xyz = " ".join(map(str, TIP.get(f, (0.025, 0.0, 0.0))))
        lines += [_link(tip), f'<joint name="{tip}_joint" type="fixed"><parent link="{parent}"/>'
                  f'<child link="{tip}"/><origin xyz="{xyz}"/></joint>']  # fmt: skip
    return "\n".join([*lines, "</robot>"])


def hand(**changes: list[J]) -> dict[str, list[J]]:
    """Thumb, index, middle, ring, little (little absent if given as [])."""
    out = {"thumb": thumb(), "index": finger("index", -0.03), "middle": finger("middle", -0.01)}
    out |= {"ring": finger("ring", 0.01), "little": finger("little", 0.03)}
    out |= changes
    return {f: j for f, j in out.items() if j}


def with_mimic(joints: list[J], name: str, leader: str, multiplier: float, offset: float = 0.0) -> list[J]:
    return [replace(j, mimic=(leader, multiplier, offset)) if j.name == name else j for j in joints]


def curled(joints: list[J]) -> list[J]:
    """The finger's zero pose curled by 25 deg at every flexion joint and spread 8 deg, its ranges shifted."""
    out = []
    for j in joints:
        if j.axis[1]:
            out.append(replace(j, rpy=(0.0, -np.radians(25.0), 0.0), limits=(j.limits[0] - 25, j.limits[1] - 25)))
        else:
            out.append(replace(j, rpy=(0.0, 0.0, np.radians(8.0))))
    return out


SPREAD = hand(
    index=finger("index", -0.03),
    middle=finger("middle", -0.01, abd=False),
    ring=with_mimic(finger("ring", 0.01), "ring_abd", "index_abd", -1.0),
    little=with_mimic(finger("little", 0.03), "little_abd", "index_abd", -1.5),
)
ONE_ACTUATOR = with_mimic(with_mimic(finger("middle", -0.01, abd=False), "middle_pip", "middle_mcp", 1.0),
                          "middle_dip", "middle_mcp", 0.8)  # fmt: skip
LEAP_LIKE = [finger("index", -0.03)[i] for i in (1, 0, 2, 3)]  # flexion first, then abduction (LEAP)
LEAP_LIKE[1] = replace(LEAP_LIKE[1], xyz=(0.005, 0.0, 0.0))
LEAP_LIKE[0] = replace(LEAP_LIKE[0], xyz=(0.09, -0.03, 0.0))

BASES_Y = (-0.03, -0.01, 0.01, 0.03)  # index, middle, ring, little [m]
FIXTURES: dict[str, dict[str, list[J]]] = {
    "three_joint_thumb_with_mimics": hand(thumb=thumb(mimic_dip=True)),
    "two_joint_thumb": hand(thumb=[j for j in thumb(mimic_dip=True) if j.name != "thumb_abd"]),
    "one_joint_finger": hand(ring=[finger("ring", 0.01, abd=False)[0]]),
    "two_joint_finger_with_linkage": hand(
        index=with_mimic(finger("index", -0.03), "index_dip", "index_pip", 0.7, 0.05)
    ),
    "spread_actuator_negative_multipliers": SPREAD,
    "one_actuator_finger": hand(middle=ONE_ACTUATOR),
    "four_fingers": hand(little=[]),
    "three_fingers": hand(ring=[], little=[]),
    "flexion_first": hand(index=LEAP_LIKE, middle=[finger("middle", -0.01)[i] for i in (1, 0, 2, 3)]),
    "negative_axes": hand(**{f: finger(f, y, flex_axis=1.0) for f, y in (("index", -0.03), ("ring", 0.01))}),
    "numbered_names": hand(),
    "non_flat_zero_pose": hand(
        **{f: curled(finger(f, y)) for f, y in zip(FINGERS[1:], (-0.03, -0.01, 0.01, 0.03), strict=True)}
    ),
}
# what must come out, (joint -> source) for the joints that show the structure; flexion is positive on
# these fingers (unless negative_axes) and negative on the human: coefficient -1
EXPECTED: dict[str, dict[str, dict[str, float]]] = {
    "three_joint_thumb_with_mimics": {
        "thumb_rot": {"thumb_mcp": -1.0},
        "thumb_abd": {"thumb_abd": -1.0},
        "thumb_pip": {"thumb_pip": round(-1 / 1.64, 4), "thumb_dip": round(-0.8 / 1.64, 4)},
    },
    "two_joint_thumb": {
        "thumb_rot": {"thumb_mcp": -1.0},
        "thumb_pip": {"thumb_pip": round(-1 / 1.64, 4), "thumb_dip": round(-0.8 / 1.64, 4)},
    },
    "one_joint_finger": {"ring_mcp": {"ring_mcp": -1.0, "ring_pip": -1.0, "ring_dip": -1.0}},
    "two_joint_finger_with_linkage": {
        "index_pip": {"index_pip": round(-1 / 1.49, 4), "index_dip": round(-0.7 / 1.49, 4)},
        "index_mcp": {"index_mcp": -1.0},
    },
    "spread_actuator_negative_multipliers": {
        "index_abd": {
            "index_abd": round(1 / 4.25, 4),
            "ring_abd": round(-1 / 4.25, 4),
            "little_abd": round(-1.5 / 4.25, 4),
        },
        "middle_mcp": {"middle_mcp": -1.0},
    },
    "one_actuator_finger": {
        "middle_mcp": {
            "middle_mcp": round(-1 / 2.64, 4),
            "middle_pip": round(-1 / 2.64, 4),
            "middle_dip": round(-0.8 / 2.64, 4),
        },
    },
    "four_fingers": {"ring_abd": {"ring_abd": 1.0}, "ring_dip": {"ring_dip": -1.0}},
    "three_fingers": {"middle_abd": {"middle_abd": 1.0}, "thumb_rot": {"thumb_mcp": -1.0}},
    "flexion_first": {
        "index_mcp": {"index_mcp": -1.0},
        "index_abd": {"index_abd": 1.0},
        "index_pip": {"index_pip": -1.0},
    },
    "negative_axes": {
        "index_mcp": {"index_mcp": 1.0},
        "ring_dip": {"ring_dip": 1.0},
        "middle_pip": {"middle_pip": -1.0},
    },
    "numbered_names": {"index_mcp": {"index_mcp": -1.0}, "little_abd": {"little_abd": 1.0}},
    "non_flat_zero_pose": {
        "index_mcp": {"index_mcp": -1.0},
        "ring_abd": {"ring_abd": 1.0},
        "little_dip": {"little_dip": -1.0},
    },
}
OFFSETS = {("two_joint_finger_with_linkage", "index_pip"): -0.7 * 0.05 / 1.49}  # [rad]: -sum(m o) / sum(m^2)


def _numbered(fingers: dict[str, list[J]]) -> dict[str, str]:
    names = [j.name for joints in fingers.values() for j in joints]
    return {n: str(i) for i, n in enumerate(names)} | {n + "_link": f"l{i}" for i, n in enumerate(names)}


def imported(name: str, folder: Path) -> tuple[ImportedProfile, RobotProfile, dict[str, str]]:
    fingers = FIXTURES[name]
    rename = _numbered(fingers) if name == "numbered_names" else {}
    (folder / "hand.urdf").write_text(urdf_text(fingers, rename))
    result = import_urdf(folder / "hand.urdf")
    (folder / PROFILE_FILE).write_text(result.toml(folder))
    return result, load_profile(folder), rename


@pytest.mark.parametrize("name", FIXTURES)
def test_each_kind_of_hand_imports_with_the_expected_roles_loads_and_passes_the_check(
    name: str, tmp_path: Path
) -> None:
    result, profile, rename = imported(name, tmp_path)
    sources = {d.joint: d.source for d in result.decisions}
    for joint, source in EXPECTED[name].items():
        assert sources[rename.get(joint, joint)] == pytest.approx(source, abs=1e-4), joint
    for (fixture, joint), offset in OFFSETS.items():
        if fixture == name:
            assert profile.joints[joint].offset == pytest.approx(offset, abs=1e-4)
    present = [f for f in FINGERS if f in FIXTURES[name]]
    assert [f.name for f in profile.fingers if f is not None] == present
    assert not result.guesses, result.guesses
    checks = check_profile(profile)
    assert [c.finger for c in checks] == present
    assert all(c.ok for c in checks), [c.message for c in checks if not c.ok]


@pytest.mark.parametrize("name", ["spread_actuator_negative_multipliers", "one_actuator_finger", "flexion_first"])
def test_a_demo_motion_maps_within_the_limits(name: str, tmp_path: Path) -> None:
    _, profile, _ = imported(name, tmp_path)
    theta = make_motion("pinch_power", seed=3)(np.arange(0.0, 2.0, 0.1))
    out = Mapper(load_hand("human_default"), profile).map_trajectory(theta)
    limits = profile_target(profile).limits
    assert np.all(out.theta_r >= limits[:, 0] - 1e-12) and np.all(out.theta_r <= limits[:, 1] + 1e-12)
    assert np.ptp(out.theta_r, axis=0)[profile.command_index("index_abd" if "spread" in name else "middle_mcp")] > 0.05


def test_a_broken_sign_fails_the_check_naming_the_joint_to_edit(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    imported("four_fingers", tmp_path)
    text = (
        (tmp_path / PROFILE_FILE).read_text().replace("source = { index_pip = -1.0 }", "source = { index_pip = 1.0 }")
    )
    (tmp_path / PROFILE_FILE).write_text(text)
    assert main(["robots", "check", str(tmp_path)]) == 1
    out = capsys.readouterr().out
    assert 'check index: FAILED: flexing the human index: [joint."index_pip"] turns the tip away from the palm' in out
    assert "check middle: ok" in out


def test_symmetric_flexion_ranges_give_a_marked_best_guess_that_loads_and_drives(tmp_path: Path) -> None:
    fingers = {f: [replace(j, limits=(-90.0, 90.0)) for j in js] for f, js in hand().items() if f != "thumb"}
    (tmp_path / "hand.urdf").write_text(urdf_text({"thumb": thumb(), **fingers}))
    result = import_urdf(tmp_path / "hand.urdf")
    assert result.guesses and "palm front" in result.guesses[0]
    text = result.toml(tmp_path)
    assert "# UNDECIDED (best guess): palm front" in text
    (tmp_path / PROFILE_FILE).write_text(text)
    assert all(c.ok for c in check_profile(load_profile(tmp_path)))


def test_a_prismatic_joint_is_refused_in_one_line(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    fingers = hand(index=[replace(j, type="prismatic") if j.name == "index_pip" else j for j in finger("index", -0.03)])
    (tmp_path / "hand.urdf").write_text(urdf_text(fingers))
    assert main(["robots", "import", str(tmp_path / "hand.urdf"), "-o", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip()
    assert "joint 'index_pip': type 'prismatic' is not supported" in err and "\n" not in err
