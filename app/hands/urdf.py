"""The URDF of a hand: its body plan as links (visual meshes, collision shapes, inertials) and joints.

Revolute joints carry the canonical names (`index_pip`), axis z and the model's limits; each
fingertip is a fixed `<finger>_tip` link. Mesh paths are relative to the URDF (`assets/*.stl`).
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET

from app.hands.body import HandBody, Joint, Link
from app.hands.xmltext import num, rpy_from_matrix, to_text, vec

ASSETS_DIR = "assets"  # meshes, relative to the URDF and MJCF files


def _origin(parent: ET.Element, xyz: tuple[float, ...] | list[float], rpy: tuple[float, ...] = (0.0, 0.0, 0.0)) -> None:
    ET.SubElement(parent, "origin", xyz=vec(xyz), rpy=vec(rpy))


def _link(link: Link) -> ET.Element:
    el = ET.Element("link", name=link.name)
    if link.inertial is not None:
        inertial = ET.SubElement(el, "inertial")
        _origin(inertial, list(link.inertial.com))
        ET.SubElement(inertial, "mass", value=num(link.inertial.mass))
        i = link.inertial.inertia
        ET.SubElement(
            inertial,
            "inertia",
            ixx=num(i[0, 0]),
            ixy=num(i[0, 1]),
            ixz=num(i[0, 2]),
            iyy=num(i[1, 1]),
            iyz=num(i[1, 2]),
            izz=num(i[2, 2]),
        )
    mesh_file = f"{ASSETS_DIR}/{link.mesh}.stl" if link.mesh else None
    if mesh_file is not None:
        visual = ET.SubElement(el, "visual")
        _origin(visual, (0.0, 0.0, 0.0))
        ET.SubElement(ET.SubElement(visual, "geometry"), "mesh", filename=mesh_file)
        ET.SubElement(visual, "material", name=str(link.material))
    if link.axle is not None:
        visual = ET.SubElement(el, "visual", name=f"{link.name}_axle")
        _origin(visual, (0.0, 0.0, 0.0))
        ET.SubElement(
            ET.SubElement(visual, "geometry"),
            "cylinder",
            radius=num(link.axle.radius),
            length=num(2.0 * link.axle.half_length),
        )
        ET.SubElement(visual, "material", name=link.axle.material)
    if link.mesh_collision and mesh_file is not None:
        collision = ET.SubElement(el, "collision")
        _origin(collision, (0.0, 0.0, 0.0))
        ET.SubElement(ET.SubElement(collision, "geometry"), "mesh", filename=mesh_file)
    if link.capsule is not None:  # URDF has no capsule: a cylinder over the capsule's segment
        collision = ET.SubElement(el, "collision")
        _origin(collision, (0.5 * link.capsule.length, 0.0, 0.0), (0.0, math.pi / 2, 0.0))
        ET.SubElement(
            ET.SubElement(collision, "geometry"),
            "cylinder",
            radius=num(link.capsule.radius),
            length=num(link.capsule.length),
        )
    return el


def _joint(joint: Joint) -> ET.Element:
    el = ET.Element("joint", name=joint.name, type="revolute" if joint.revolute else "fixed")
    _origin(el, list(joint.p_parent_joint), rpy_from_matrix(joint.R_parent_joint))
    ET.SubElement(el, "parent", link=joint.parent)
    ET.SubElement(el, "child", link=joint.child)
    if joint.limits is not None:
        ET.SubElement(el, "axis", xyz="0 0 1")
        ET.SubElement(
            el,
            "limit",
            lower=num(joint.limits[0]),
            upper=num(joint.limits[1]),
            effort=num(joint.effort),
            velocity=num(joint.velocity),
        )
    return el


def urdf_bytes(body: HandBody, comment: str) -> bytes:
    """The URDF file of a body plan, UTF-8; `comment` says where it came from."""
    robot = ET.Element("robot", name=body.name)
    for material in body.materials:
        ET.SubElement(ET.SubElement(robot, "material", name=material.name), "color", rgba=vec(material.rgba))
    links = {link.name: link for link in body.links}
    robot.append(_link(links["palm"]))
    for joint in body.joints:  # each joint followed by its child link: reads top-down along every finger
        robot.append(_joint(joint))
        robot.append(_link(links[joint.child]))
    return to_text(robot, comment)
