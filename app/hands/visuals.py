"""The visual meshes of a robot profile's bodies, read from its URDF or MJCF, merged per body and decimated.

An MJCF hand's geoms come from MuJoCo's compiled model (meshes, boxes, spheres, capsules, cylinders).
For a URDF, yourdfpy reads each link's `<visual>` elements (origin, and a mesh file with its scale, a box, a
cylinder or a sphere); trimesh reads the mesh files (found relative to the URDF, or through
`package://`). The visuals of the links a body carries (app/hands/bodies.py) become one mesh in
the body's frame [m], so each body is one scene node. A mesh that cannot be read (a missing file, a
format trimesh has no reader for, an empty file) is replaced by a stand-in, the convex hull of
STAND_IN_RADIUS spheres at the link's origin and at the origins of its child links, and a warning
names the file and why; nothing is raised.

Budget: the dashboard renders in browsers without a GPU too (software WebGL), and draws the robot
twice (commanded and measured). The Shadow hand's visuals hold 49.6k triangles, its palm alone
11.7k; a body above MAX_FACES is decimated to at most MAX_FACES triangles, which keeps the Shadow
hand at 14.0k and the Allegro hand at 12.9k (from 27.3k) per drawing, near the D-H hands' 6-9k,
with a body mesh's detail at about 1-2 mm, finer than what the default view shows. Decimation
clusters vertices on a grid (the cell chosen by bisection to meet the budget; deterministic, no
dependency beyond numpy): coarser than quadric decimation, but these shapes are drawn in one
colour, so only the silhouette matters.
"""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np
import trimesh
import yourdfpy

from app.hands.bodies import ProfileBodies
from app.hands.meshes import hull_of_spheres
from app.hands.profile import RobotProfile

log = logging.getLogger("app.hands.visuals")

MAX_FACES = 800  # triangles per body mesh at most
STAND_IN_RADIUS = 0.007  # [m] the spheres of a stand-in for a mesh that cannot be read


def body_meshes(profile: RobotProfile, bodies: ProfileBodies) -> list[trimesh.Trimesh | None]:
    """One mesh per body (in the body's frame [m], at most MAX_FACES triangles), None for a body
    whose links have no visuals. Never raises for a bad mesh file: a stand-in and a warning instead."""
    if profile.tree.path.suffix == ".xml":
        from app.hands.mjcf_tree import geom_meshes  # MuJoCo is loaded for MJCF hands only

        visuals = geom_meshes(profile.tree.path)
    else:
        visuals = _urdf_visuals(profile)
    out: list[trimesh.Trimesh | None] = []
    for body in bodies.bodies:
        parts = [mesh.copy().apply_transform(T) for name, T in body.links.items() for mesh in visuals.get(name, [])]
        out.append(decimate(_merged(parts), MAX_FACES) if parts else None)
    return out


def _urdf_visuals(profile: RobotProfile) -> dict[str, list[trimesh.Trimesh]]:
    """Each link's URDF `<visual>` shapes in the link's frame [m]."""
    urdf = yourdfpy.URDF.load(str(profile.tree.path), build_scene_graph=False, load_meshes=False)
    out: dict[str, list[trimesh.Trimesh]] = {}
    for link in urdf.robot.links:
        for visual in link.visuals:
            mesh = shape_mesh(visual, profile, link.name)
            if mesh is not None:
                out.setdefault(link.name, []).append(
                    mesh.apply_transform(np.eye(4) if visual.origin is None else visual.origin)
                )
    return out


def _merged(parts: list[trimesh.Trimesh]) -> trimesh.Trimesh:
    """One mesh of all parts (their vertices and faces appended)."""
    offsets = np.cumsum([0] + [len(p.vertices) for p in parts[:-1]])
    vertices = np.vstack([p.vertices for p in parts])
    faces = np.vstack([np.asarray(p.faces) + o for p, o in zip(parts, offsets, strict=True)])
    return trimesh.Trimesh(vertices, faces, process=False)


def shape_mesh(
    visual: yourdfpy.Visual | yourdfpy.Collision, profile: RobotProfile, link: str
) -> trimesh.Trimesh | None:
    """A `<visual>` or `<collision>` element's shape in its own frame [m]; a stand-in (and a warning) when its
    mesh cannot be read."""
    geometry = visual.geometry
    if geometry is None:
        return None
    if geometry.box is not None:
        return trimesh.creation.box(extents=geometry.box.size)
    if geometry.cylinder is not None:
        return trimesh.creation.cylinder(radius=geometry.cylinder.radius, height=geometry.cylinder.length)
    if geometry.sphere is not None:
        return trimesh.creation.icosphere(subdivisions=2, radius=geometry.sphere.radius)
    if geometry.mesh is None:
        return None
    path = _mesh_path(geometry.mesh.filename, profile.tree.path.parent)
    try:
        if not path.is_file():
            raise FileNotFoundError("no such file")
        mesh = trimesh.load(path, force="mesh", process=False)  # decimate() merges its vertices once
        if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
            raise ValueError("no triangles in it")
    except Exception as e:  # trimesh raises many kinds for files it cannot read
        log.warning(
            "%s: link %r: cannot read the visual mesh %s (%s); drawing a stand-in shape",
            profile.tree.path.name, link, path, str(e) or type(e).__name__,
        )  # fmt: skip
        return stand_in(profile, link)
    if geometry.mesh.scale is not None:
        mesh.apply_scale(geometry.mesh.scale)
    return mesh


def _mesh_path(filename: str, urdf_dir: Path) -> Path:
    """A visual's mesh file: relative to the URDF's folder or absolute; `package://` and `file://` names
    as yourdfpy resolves them (the package looked up in the URDF's folder and above)."""
    if "://" in filename:
        return Path(yourdfpy.filename_handler_magic(filename, dir=str(urdf_dir)))
    return urdf_dir / filename


def stand_in(profile: RobotProfile, link: str) -> trimesh.Trimesh:
    """The convex hull of STAND_IN_RADIUS spheres at the link's origin and its child links' origins."""
    centres = [np.zeros(3)] + [joint.p_origin for joint in profile.tree.children(link)]
    return hull_of_spheres(np.array(centres), np.full(len(centres), STAND_IN_RADIUS))


def decimate(mesh: trimesh.Trimesh, max_faces: int) -> trimesh.Trimesh:
    """mesh with at most max_faces triangles: vertices clustered on the coarsest grid needed (bisection
    on the cell size, 12 steps), each cluster at its mean, collapsed and repeated triangles dropped."""
    extent = float(np.ptp(mesh.vertices, axis=0).max()) if len(mesh.vertices) else 0.0
    merged = _clustered(mesh, 1e-9 * max(extent, 1e-3))  # duplicate vertices (OBJ files repeat them) merged
    if len(merged.faces) <= max_faces:
        return merged
    fine, coarse = 0.0, extent
    best = _clustered(merged, coarse)
    for _ in range(12):
        cell = 0.5 * (fine + coarse)
        candidate = _clustered(merged, cell)
        if len(candidate.faces) <= max_faces:
            coarse, best = cell, candidate
        else:
            fine = cell
    return best


def _clustered(mesh: trimesh.Trimesh, cell: float) -> trimesh.Trimesh:
    """mesh with its vertices merged per grid cell of edge `cell` [m]."""
    vertices = np.asarray(mesh.vertices, dtype=np.float64)
    grid = np.floor((vertices - vertices.min(axis=0)) / cell).astype(np.int64)
    size = grid.max(axis=0) + 1
    keys = (grid[:, 0] * size[1] + grid[:, 1]) * size[2] + grid[:, 2]  # one integer per cell (< 2^63 here)
    _, cluster = np.unique(keys, return_inverse=True)
    n = int(cluster.max()) + 1
    centres = np.zeros((n, 3))
    np.add.at(centres, cluster, vertices)
    centres /= np.bincount(cluster, minlength=n)[:, None]
    faces = cluster[np.asarray(mesh.faces)]
    keep = (faces[:, 0] != faces[:, 1]) & (faces[:, 1] != faces[:, 2]) & (faces[:, 0] != faces[:, 2])
    faces = faces[keep]
    ordered = np.sort(faces, axis=1)
    _, first = np.unique((ordered[:, 0] * n + ordered[:, 1]) * n + ordered[:, 2], return_index=True)
    return trimesh.Trimesh(centres, faces[np.sort(first)], process=False)
