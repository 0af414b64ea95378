"""The MJCF of a hand (`<name>.xml`) and its scene (`scene.xml`), organized as mujoco_menagerie does.

`<name>.xml`: one default class per hand (named after it) with sub-classes `visual`, `axle`,
`collision`; bodies named as the URDF links; hinge joints and position actuators both carry the
canonical joint names; sites at the 26 feature points (`palm_origin`, `<finger>_p1` .. `_p5`).
The palm is mounted palm-down, `MOUNT_HEIGHT` above the floor. Hand geoms collide with the world
but not with each other (contype 2, conaffinity 1), and every hand body has gravity compensation:
the servos hold a pose against gravity, as a real hand's joint servos do.

`scene.xml` includes the hand and adds light, floor, a camera `closeup` and, for robots, a table
with a ball and a cylinder to grasp.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET

import numpy as np

from app.hands.body import HandBody, Joint, Link
from app.hands.urdf import ASSETS_DIR
from app.hands.xmltext import num, quat_from_matrix, to_text, vec

TIMESTEP = 0.001  # [s] (0.002 let joints slammed at ~60 rad/s pass their soft limits by 0.04 rad)
MOUNT_HEIGHT = 0.2  # [m] palm origin above the floor
SOLREF_LIMIT = "0.002 1"  # joint limits: stiffest stable time constant (2 timesteps), critically damped
_MOUNT_QUAT = (0.0, 1.0, 0.0, 0.0)  # half turn about world x: palm z (palmar side) faces down
_FEATURE_RGBA = (0.9, 0.15, 0.15, 1.0)


def feature_sites(fingers: tuple[str, ...]) -> tuple[str, ...]:
    """Names of the 26 feature-point sites, in Feature Points Set order."""
    return ("palm_origin", *(f"{f}_p{i}" for f in fingers for i in range(1, 6)))


def _geoms(el: ET.Element, link: Link) -> None:
    if link.axle is not None:
        ET.SubElement(
            el,
            "geom",
            {"class": "axle", "size": vec((link.axle.radius, link.axle.half_length)), "material": link.axle.material},
        )
    if link.mesh is not None:
        ET.SubElement(el, "geom", {"class": "visual", "mesh": link.mesh, "material": str(link.material)})
    if link.mesh_collision and link.mesh is not None:
        ET.SubElement(el, "geom", {"class": "collision", "type": "mesh", "mesh": link.mesh})
    if link.capsule is not None:
        ET.SubElement(
            el,
            "geom",
            {
                "class": "collision",
                "size": num(link.capsule.radius),
                "fromto": vec((0.0, 0.0, 0.0, link.capsule.length, 0.0, 0.0)),
            },
        )


def _inertial(el: ET.Element, link: Link) -> None:
    assert link.inertial is not None
    i = link.inertial.inertia
    ET.SubElement(
        el,
        "inertial",
        pos=vec(link.inertial.com),
        mass=num(link.inertial.mass),
        fullinertia=vec((i[0, 0], i[1, 1], i[2, 2], i[0, 1], i[0, 2], i[1, 2])),
    )


def _body(parent: ET.Element, joint: Joint, body: HandBody, children: dict[str, list[Joint]]) -> None:
    """The body moved by `joint`, with its joint, geoms, feature site and the bodies below it."""
    link = body.link(joint.child)
    attrs = {"name": link.name, "pos": vec(joint.p_parent_joint)}
    if not np.array_equal(joint.R_parent_joint, np.eye(3)):
        attrs["quat"] = vec(quat_from_matrix(joint.R_parent_joint))
    attrs["gravcomp"] = "1"
    el = ET.SubElement(parent, "body", attrs)
    _inertial(el, link)
    assert joint.limits is not None
    ET.SubElement(el, "joint", name=joint.name, range=vec(joint.limits))
    _geoms(el, link)
    finger, _, _ = joint.name.partition("_")
    point = 1 + ("abd", "mcp", "pip", "dip").index(joint.name.split("_", 1)[1])
    ET.SubElement(el, "site", name=f"{finger}_p{point}")
    for child in children.get(link.name, []):
        if child.revolute:
            _body(el, child, body, children)
        else:  # the fingertip frame becomes the last feature site
            ET.SubElement(el, "site", name=f"{finger}_p5", pos=vec(child.p_parent_joint))


def hand_mjcf_bytes(body: HandBody, comment: str) -> bytes:
    """The hand's MJCF (`<name>.xml`), UTF-8; `comment` says where it came from."""
    root = ET.Element("mujoco", model=body.name)
    ET.SubElement(root, "compiler", angle="radian", meshdir=ASSETS_DIR, autolimits="true")
    ET.SubElement(root, "option", timestep=num(TIMESTEP), integrator="implicitfast")

    default = ET.SubElement(ET.SubElement(root, "default"), "default", {"class": body.name})
    ET.SubElement(default, "joint", axis="0 0 1", armature=num(body.armature), solreflimit=SOLREF_LIMIT)
    ET.SubElement(default, "site", size="0.003", group="4", rgba=vec(_FEATURE_RGBA))
    visual = ET.SubElement(default, "default", {"class": "visual"})
    ET.SubElement(visual, "geom", type="mesh", contype="0", conaffinity="0", group="2")
    axle = ET.SubElement(default, "default", {"class": "axle"})
    ET.SubElement(axle, "geom", type="cylinder", contype="0", conaffinity="0", group="2")
    collision = ET.SubElement(default, "default", {"class": "collision"})
    ET.SubElement(collision, "geom", type="capsule", group="3", contype="2", conaffinity="1")

    asset = ET.SubElement(root, "asset")
    for material in body.materials:
        ET.SubElement(asset, "material", name=material.name, rgba=vec(material.rgba), specular="0.5", shininess="0.5")
    for mesh in body.meshes:
        ET.SubElement(asset, "mesh", name=mesh, file=f"{mesh}.stl")

    worldbody = ET.SubElement(root, "worldbody")
    palm = body.link("palm")
    el = ET.SubElement(
        worldbody,
        "body",
        {"name": "palm", "childclass": body.name, "pos": vec((0.0, 0.0, MOUNT_HEIGHT)), "quat": vec(_MOUNT_QUAT)},
    )
    _inertial(el, palm)
    _geoms(el, palm)
    ET.SubElement(el, "site", name="palm_origin")
    children: dict[str, list[Joint]] = {}
    for joint in body.joints:
        children.setdefault(joint.parent, []).append(joint)
    for joint in children["palm"]:
        _body(el, joint, body, children)

    actuator = ET.SubElement(root, "actuator")
    for joint in body.joints:
        if joint.limits is not None:
            ET.SubElement(
                actuator,
                "position",
                {
                    "class": body.name,
                    "name": joint.name,
                    "joint": joint.name,
                    "ctrlrange": vec(joint.limits),
                    "kp": num(joint.kp),
                    "kv": num(joint.kv),
                },
            )
    return to_text(root, comment)


def scene_mjcf_bytes(body: HandBody, comment: str) -> bytes:
    """`scene.xml`: the hand with light, floor, a camera and (robots) objects to grasp, UTF-8."""
    root = ET.Element("mujoco", model=f"{body.name} scene")
    ET.SubElement(root, "include", file=f"{body.name}.xml")
    ET.SubElement(root, "statistic", center="0.06 0 0.15", extent="0.35")
    visual = ET.SubElement(root, "visual")
    ET.SubElement(visual, "headlight", diffuse="0.6 0.6 0.6", ambient="0.3 0.3 0.3", specular="0 0 0")
    ET.SubElement(visual, "rgba", haze="0.15 0.25 0.35 1")
    ET.SubElement(visual, "global", azimuth="150", elevation="-25", offwidth="1280", offheight="960")
    asset = ET.SubElement(root, "asset")
    ET.SubElement(
        asset,
        "texture",
        type="skybox",
        builtin="gradient",
        rgb1="0.3 0.5 0.7",
        rgb2="0 0 0",
        width="256",
        height="1536",
    )
    ET.SubElement(
        asset,
        "texture",
        type="2d",
        name="groundplane",
        builtin="checker",
        mark="edge",
        rgb1="0.2 0.3 0.4",
        rgb2="0.1 0.2 0.3",
        markrgb="0.8 0.8 0.8",
        width="300",
        height="300",
    )
    ET.SubElement(
        asset,
        "material",
        name="groundplane",
        texture="groundplane",
        texuniform="true",
        texrepeat="5 5",
        reflectance="0.2",
    )
    worldbody = ET.SubElement(root, "worldbody")
    ET.SubElement(worldbody, "light", pos="0 0 1.5", dir="0 0 -1", directional="true")
    ET.SubElement(worldbody, "geom", name="floor", size="0 0 0.05", type="plane", material="groundplane")
    ET.SubElement(worldbody, "camera", name="closeup", mode="targetbody", target="palm", pos="0.32 0.3 0.32")
    if body.kind == "robot":
        ET.SubElement(
            worldbody,
            "geom",
            name="table",
            type="box",
            pos="0.1 0 0.035",
            size="0.09 0.12 0.035",
            rgba="0.45 0.35 0.25 1",
        )
        ball = ET.SubElement(worldbody, "body", name="ball", pos="0.1 0 0.105")
        ET.SubElement(ball, "freejoint", name="ball")
        ET.SubElement(ball, "geom", name="ball", type="sphere", size="0.035", mass="0.05", rgba="0.85 0.3 0.2 1")
        cylinder = ET.SubElement(worldbody, "body", name="cylinder", pos="0.12 -0.08 0.11")
        ET.SubElement(cylinder, "freejoint", name="cylinder")
        ET.SubElement(
            cylinder, "geom", name="cylinder", type="cylinder", size="0.018 0.04", mass="0.08", rgba="0.2 0.5 0.8 1"
        )
    return to_text(root, comment)
