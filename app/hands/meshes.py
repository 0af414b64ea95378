"""Visual meshes of a hand, made with trimesh: phalanges, knuckle brackets and the palm.

Every mesh is the convex hull of a few spheres, so the shapes are rounded, watertight and convex
(a convex mesh is also an exact MuJoCo collision shape). Sphere points are snapped to a 0.1 um grid
before the hull is taken, so the hull's vertices are exact grid points and the binary STL written
by `stl_bytes` is the same bytes on every run.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import trimesh

_GRID = 1e-7  # [m] vertices are snapped to this grid before the hull (reproducible float32 STL)
_SPHERE_SUBDIVISIONS = 2  # icosphere level: 162 vertices per sphere


def _sphere_points(center: Sequence[float], radius: float) -> np.ndarray:
    """(162, 3) points of an icosphere of `radius` [m] around `center` [m]."""
    sphere = trimesh.creation.icosphere(subdivisions=_SPHERE_SUBDIVISIONS, radius=radius)
    return np.asarray(sphere.vertices) + np.asarray(center, dtype=np.float64)


def hull_of_spheres(centers: np.ndarray, radii: np.ndarray) -> trimesh.Trimesh:
    """Convex hull of spheres: centers (K, 3) [m], radii (K,) [m] -> a watertight convex mesh."""
    centers = np.asarray(centers, dtype=np.float64)
    radii = np.asarray(radii, dtype=np.float64)
    points = np.concatenate([_sphere_points(c, r) for c, r in zip(centers, radii, strict=True)])
    points = np.round(points / _GRID) * _GRID + 0.0  # + 0.0 turns -0.0 into 0.0
    return trimesh.convex.convex_hull(points)


def tapered_capsule(length: float, r_start: float, r_end: float) -> trimesh.Trimesh:
    """A rounded human phalanx along +x: sphere r_start [m] at the origin, r_end [m] at x = length [m]."""
    return hull_of_spheres(np.array([[0.0, 0.0, 0.0], [length, 0.0, 0.0]]), np.array([r_start, r_end]))


def rounded_bar(length: float, half_width: float, edge_radius: float) -> trimesh.Trimesh:
    """A robot link along +x: a box of cross-section 2 half_width [m] with rounded edges.

    The rounding spheres (edge_radius [m]) sit at x = 0 and x = length, so the bar reaches
    edge_radius beyond both ends.
    """
    inner = half_width - edge_radius
    corners = np.array([[x, y, z] for x in (0.0, length) for y in (-inner, inner) for z in (-inner, inner)])
    return hull_of_spheres(corners, np.full(len(corners), edge_radius))


def palm_slab(
    outline_xy: np.ndarray, half_thickness: float, bulges: np.ndarray, bulge_radii: np.ndarray
) -> trimesh.Trimesh:
    """A rounded palm: the hull of spheres of half_thickness [m] on an outline in the palm plane z = 0.

    outline_xy: (K, 2) outline points [m] (knuckles and wrist corners); bulges: (B, 3) centres [m]
    of more spheres of bulge_radii (B,) [m] (thenar and hypothenar eminences).
    """
    outline_xy = np.asarray(outline_xy, dtype=np.float64)
    centers = np.column_stack([outline_xy, np.zeros(len(outline_xy))])
    centers = np.vstack([centers, np.asarray(bulges, dtype=np.float64)])
    radii = np.concatenate([np.full(len(outline_xy), half_thickness), np.asarray(bulge_radii, dtype=np.float64)])
    return hull_of_spheres(centers, radii)


def stl_bytes(mesh: trimesh.Trimesh) -> bytes:
    """Binary STL of a mesh (zero header, float32): read by yourdfpy, viser and MuJoCo alike."""
    data = mesh.export(file_type="stl")
    assert isinstance(data, bytes)
    return data
