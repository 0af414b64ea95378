"""The kinematic tree of any URDF file: links, joints (origin, axis, limits, `<mimic>`), parent/child paths.

Read with the standard library only (no meshes are loaded). Units as in URDF: metres and radians.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from app.errors import ModelError
from app.hands.model import rotation_rpy

MOVABLE = ("revolute", "continuous")  # the joint types a hand chain may move; "fixed" links rigidly


@dataclass(frozen=True, eq=False)
class UrdfJoint:
    """One `<joint>`: T_parent_child(q) = [R_origin, p_origin] @ Rot(axis, q).

    R_origin: (3, 3); p_origin: (3,) [m]; axis: (3,) unit vector in the child frame;
    limits: (lo, hi) [rad] or None (continuous, fixed); mimic: (leader, multiplier, offset [rad]) or None.
    """

    name: str
    type: str
    parent: str
    child: str
    R_origin: np.ndarray
    p_origin: np.ndarray
    axis: np.ndarray
    limits: tuple[float, float] | None
    mimic: tuple[str, float, float] | None

    @property
    def movable(self) -> bool:
        return self.type in MOVABLE


@dataclass(frozen=True, eq=False)
class UrdfTree:
    """A URDF's links and joints; `joint_of[child]` is the joint whose child is that link."""

    path: Path
    root: str
    links: tuple[str, ...]
    joints: dict[str, UrdfJoint]
    joint_of: dict[str, UrdfJoint]

    def children(self, link: str) -> list[UrdfJoint]:
        """Joints whose parent is `link`, in file order."""
        return [j for j in self.joints.values() if j.parent == link]

    def leaves(self) -> list[str]:
        """Links with no child joint, in file order."""
        parents = {j.parent for j in self.joints.values()}
        return [link for link in self.links if link not in parents]

    def path_joints(self, ancestor: str, link: str) -> list[UrdfJoint] | None:
        """Joints from `ancestor` down to `link`, top first; None if `ancestor` is not above `link`."""
        out: list[UrdfJoint] = []
        while link != ancestor:
            joint = self.joint_of.get(link)
            if joint is None:
                return None
            out.append(joint)
            link = joint.parent
        return out[::-1]

    def leader(self, name: str) -> tuple[str, float, float]:
        """The non-mimic joint that drives `name`: (leader, multiplier, offset), chains of mimics resolved."""
        multiplier, offset = 1.0, 0.0
        seen = {name}
        while (mimic := self.joints[name].mimic) is not None:
            name, m, o = mimic[0], mimic[1], mimic[2]
            multiplier, offset = multiplier * m, multiplier * o + offset
            if name in seen:
                raise ModelError(f"{self.path}: joint {name!r}: mimic joints form a loop")
            seen.add(name)
        return name, multiplier, offset


def _floats(text: str | None, default: tuple[float, ...], where: str) -> np.ndarray:
    if text is None:
        return np.array(default, dtype=float)
    try:
        values = np.array([float(v) for v in text.split()])
    except ValueError:
        raise ModelError(f"{where}: expected {len(default)} numbers, got {text!r}") from None
    if values.shape != (len(default),) or not np.all(np.isfinite(values)):
        raise ModelError(f"{where}: expected {len(default)} finite numbers, got {text!r}")
    return values


def _joint(el: ET.Element, path: Path) -> UrdfJoint:
    name = el.get("name", "")
    where = f"{path}: joint {name!r}"
    jtype = el.get("type", "")
    if jtype not in (*MOVABLE, "fixed"):
        raise ModelError(f"{where}: type {jtype!r} is not supported; hand chains take revolute, continuous, fixed")
    parent, child = el.find("parent"), el.find("child")
    if parent is None or child is None or not parent.get("link") or not child.get("link"):
        raise ModelError(f"{where}: needs <parent link=...> and <child link=...>")
    origin = el.find("origin")
    xyz = _floats(None if origin is None else origin.get("xyz"), (0.0, 0.0, 0.0), f"{where}: origin xyz")
    rpy = _floats(None if origin is None else origin.get("rpy"), (0.0, 0.0, 0.0), f"{where}: origin rpy")
    axis_el = el.find("axis")
    axis = _floats(None if axis_el is None else axis_el.get("xyz"), (1.0, 0.0, 0.0), f"{where}: axis xyz")
    if jtype in MOVABLE:
        norm = float(np.linalg.norm(axis))
        if norm < 1e-12:
            raise ModelError(f"{where}: axis xyz must not be zero")
        axis = axis / norm
    limits = None
    limit = el.find("limit")
    if jtype == "revolute":
        if limit is None or limit.get("lower") is None or limit.get("upper") is None:
            raise ModelError(f"{where}: a revolute joint needs <limit lower=... upper=...>")
        lo_hi = _floats(f"{limit.get('lower')} {limit.get('upper')}", (0.0, 0.0), f"{where}: limit")
        limits = (float(lo_hi[0]), float(lo_hi[1]))
    mimic = None
    mimic_el = el.find("mimic")
    if mimic_el is not None:
        if not mimic_el.get("joint"):
            raise ModelError(f"{where}: <mimic> needs joint=...")
        m = _floats(mimic_el.get("multiplier"), (1.0,), f"{where}: mimic multiplier")
        o = _floats(mimic_el.get("offset"), (0.0,), f"{where}: mimic offset")
        mimic = (str(mimic_el.get("joint")), float(m[0]), float(o[0]))
    return UrdfJoint(
        name, jtype, str(parent.get("link")), str(child.get("link")), rotation_rpy(*rpy), xyz, axis, limits, mimic
    )


def load_urdf_tree(path: Path) -> UrdfTree:
    """Parse a URDF file's tree; raises ModelError naming the file and the element that is wrong."""
    try:
        robot = ET.parse(path).getroot()
    except OSError as e:
        raise ModelError(f"{path}: cannot read the URDF: {e.strerror or e}") from None
    except ET.ParseError as e:
        raise ModelError(f"{path}: not valid XML: {e}") from None
    links = tuple(el.get("name", "") for el in robot.findall("link"))
    joints = {j.name: j for j in (_joint(el, path) for el in robot.findall("joint"))}
    joint_of: dict[str, UrdfJoint] = {}
    for joint in joints.values():
        for link in (joint.parent, joint.child):
            if link not in links:
                raise ModelError(f"{path}: joint {joint.name!r}: no link {link!r}")
        if joint.child in joint_of:
            raise ModelError(f"{path}: link {joint.child!r} is the child of two joints")
        joint_of[joint.child] = joint
    for joint in joints.values():
        if joint.mimic is not None and joint.mimic[0] not in joints:
            raise ModelError(f"{path}: joint {joint.name!r}: mimics an unknown joint {joint.mimic[0]!r}")
    roots = [link for link in links if link not in joint_of]
    if len(roots) != 1:
        raise ModelError(f"{path}: a URDF tree has one root link, found {roots}")
    return UrdfTree(path, roots[0], links, joints, joint_of)


def load_tree(path: Path) -> UrdfTree:
    """The kinematic tree of a hand file: an MJCF file (`.xml`, app/hands/mjcf_tree.py) or a URDF."""
    if path.suffix == ".xml":
        from app.hands.mjcf_tree import load_mjcf_tree  # MuJoCo is loaded for MJCF files only

        return load_mjcf_tree(path)
    return load_urdf_tree(path)
