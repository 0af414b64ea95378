"""An MJCF hand read through MuJoCo's compiled model: its kinematic tree, as the UrdfTree a URDF gives, and its geoms.

Bodies become links (named as the bodies), hinge joints revolute joints (limited: their range, else
continuous), a body without joints a fixed joint, and joint equality constraints (`<equality><joint
joint1="follower" joint2="leader" polycoef="a0 a1 ...">`, as MuJoCo Menagerie couples linkages)
`<mimic>` (multiplier a1, offset a0: the linear part). A hinge whose axis does not pass through its
body's origin gets a link of its own at the joint (`<body>:<joint>`), from which a fixed joint leads
to the body; several hinges in one body chain that way. A leaf body's sites become fixed links (a
fingertip site is the tip the importer looks for). Slide and ball joints are refused in one line; a
free joint (a floating base) is read as fixed. `geom_meshes` gives each body's shapes for drawing.
Units: metres and radians.
"""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np
import trimesh

from app.errors import ModelError
from app.hands.urdf_tree import UrdfJoint, UrdfTree

_HINGE, _SLIDE, _BALL = (
    int(t) for t in (mujoco.mjtJoint.mjJNT_HINGE, mujoco.mjtJoint.mjJNT_SLIDE, mujoco.mjtJoint.mjJNT_BALL)
)


def compiled(path: Path) -> mujoco.MjModel:
    """MuJoCo's compiled model of an MJCF file; raises ModelError (one line)."""
    try:
        return mujoco.MjModel.from_xml_path(str(path))
    except ValueError as e:
        raise ModelError(f"{path}: MuJoCo cannot load it: {str(e).splitlines()[0]}") from None


def body_names(m: mujoco.MjModel) -> list[str]:
    """The link name of every body: its name, or `body<id>` for an unnamed one."""
    return [m.body(b).name or f"body{b}" for b in range(m.nbody)]


def rotation(quat: np.ndarray) -> np.ndarray:
    """(3, 3) rotation of a MuJoCo quaternion (w, x, y, z)."""
    R = np.zeros(9)
    mujoco.mju_quat2Mat(R, np.asarray(quat, dtype=np.float64))
    return R.reshape(3, 3)


def load_mjcf_tree(path: Path) -> UrdfTree:
    """Parse an MJCF file's body tree through MuJoCo; raises ModelError (one line) naming what is wrong."""
    m = compiled(path)
    body = body_names(m)
    joint = [m.joint(j).name or f"joint{j}" for j in range(m.njnt)]
    mimic = _mimics(m, joint, path)
    links, joints = [body[0]], []
    for b in range(1, m.nbody):
        parent = body[int(m.body_parentid[b])]
        R, p = rotation(m.body_quat[b]), m.body_pos[b].copy()
        hinges: list[int] = []
        for j in map(int, np.flatnonzero(m.jnt_bodyid == b)):
            kind = int(m.jnt_type[j])
            if kind in (_SLIDE, _BALL):
                what = "a slide (prismatic)" if kind == _SLIDE else "a ball"
                raise ModelError(f"{path}: joint {joint[j]!r} is {what} joint; hand chains take hinge joints")
            if kind == _HINGE:
                hinges.append(j)
        for k, j in enumerate(hinges):
            c = m.jnt_pos[j]
            last = k == len(hinges) - 1 and not np.any(c)
            child = body[b] if last else f"{body[b]}:{joint[j]}"
            limits = (float(m.jnt_range[j, 0]), float(m.jnt_range[j, 1])) if m.jnt_limited[j] else None
            revolute = "revolute" if limits is not None else "continuous"
            axis, follows = m.jnt_axis[j].copy(), mimic.get(joint[j])
            joints.append(UrdfJoint(joint[j], revolute, parent, child, R, R @ c + p, axis, limits, follows))
            if child != body[b]:
                links.append(child)
            parent, R, p = child, np.eye(3), -c
        if parent != body[b]:
            joints.append(UrdfJoint(f"{body[b]}:fixed", "fixed", parent, body[b], R, p, np.zeros(3), None, None))
        links.append(body[b])
    has_child = set(m.body_parentid[1:])
    for s in range(m.nsite):
        b = int(m.site_bodyid[s])
        if b not in has_child and b > 0:
            name = m.site(s).name or f"site{s}"
            R, p = rotation(m.site_quat[s]), m.site_pos[s].copy()
            joints.append(UrdfJoint(f"{name}:fixed", "fixed", body[b], name, R, p, np.zeros(3), None, None))
            links.append(name)
    by_name = {j.name: j for j in joints}
    return UrdfTree(path, body[0], tuple(links), by_name, {j.child: j for j in joints})


def _mimics(m: mujoco.MjModel, joint: list[str], path: Path) -> dict[str, tuple[str, float, float]]:
    """follower -> (leader, multiplier, offset [rad]) of the active joint equality constraints."""
    out = {}
    for e in range(m.neq):
        if int(m.eq_type[e]) != int(mujoco.mjtEq.mjEQ_JOINT) or not m.eq_active0[e] or m.eq_obj2id[e] < 0:
            continue
        follower, leader = int(m.eq_obj1id[e]), int(m.eq_obj2id[e])
        a = m.eq_data[e, :5]
        y0, x0 = m.qpos0[m.jnt_qposadr[follower]], m.qpos0[m.jnt_qposadr[leader]]
        out[joint[follower]] = (joint[leader], float(a[1]), float(a[0] + y0 - a[1] * x0))
    return out


def geom_meshes(path: Path) -> dict[str, list[trimesh.Trimesh]]:
    """Each body's geoms in the body's frame [m], from MuJoCo's compiled model: the visual-only ones
    (contype = conaffinity = 0) where the model has any, else all."""
    m = compiled(path)
    names = body_names(m)
    visual = (m.geom_contype == 0) & (m.geom_conaffinity == 0)
    out: dict[str, list[trimesh.Trimesh]] = {}
    for g in np.flatnonzero(visual) if visual.any() else range(m.ngeom):
        mesh = _geom_mesh(m, int(g))
        if mesh is not None:
            T = np.eye(4)
            T[:3, :3], T[:3, 3] = rotation(m.geom_quat[g]), m.geom_pos[g]
            out.setdefault(names[m.geom_bodyid[g]], []).append(mesh.apply_transform(T))
    return out


def _geom_mesh(m: mujoco.MjModel, g: int) -> trimesh.Trimesh | None:
    """A geom's shape in its own frame [m] (None for a plane or a height field)."""
    kind, size = int(m.geom_type[g]), m.geom_size[g]
    if kind == mujoco.mjtGeom.mjGEOM_MESH:
        i = m.geom_dataid[g]
        v, f = m.mesh_vertadr[i], m.mesh_faceadr[i]
        return trimesh.Trimesh(
            m.mesh_vert[v : v + m.mesh_vertnum[i]], m.mesh_face[f : f + m.mesh_facenum[i]], process=False
        )
    if kind == mujoco.mjtGeom.mjGEOM_BOX:
        return trimesh.creation.box(extents=2.0 * size)
    if kind == mujoco.mjtGeom.mjGEOM_SPHERE:
        return trimesh.creation.icosphere(subdivisions=2, radius=size[0])
    if kind == mujoco.mjtGeom.mjGEOM_ELLIPSOID:
        return trimesh.creation.icosphere(subdivisions=2).apply_scale(size)
    if kind == mujoco.mjtGeom.mjGEOM_CAPSULE:
        return trimesh.creation.capsule(height=2.0 * size[1], radius=size[0])
    if kind == mujoco.mjtGeom.mjGEOM_CYLINDER:
        return trimesh.creation.cylinder(radius=size[0], height=2.0 * size[1])
    return None
