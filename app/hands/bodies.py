"""A robot profile's hand as rigid bodies, posed from the command vector by our own kinematics (numpy).

A *body* is the palm link, or the child link of a movable URDF joint below it, together with every
link fixed to it (their meshes are drawn as one). Every link below the palm link belongs to exactly
one body; the links above it (a wrist, a forearm) are left out, as the D-H hand has none. A body's
pose relative to its parent body is a constant origin times the rotation of its joint, so for
drawing only its orientation relative to the parent ever changes:

    R_parent_body(q) = R_origin @ Rot(axis, multiplier * q[command] + offset)   (mimic joints resolved)

The palm body sits in handmap's palm frame {P} (x towards the fingers, z out of the palm's front)
turned by R_palm_link = R_link_palm.T. Feature points come from the same poses (a link's origin, or
a point a fraction of the way between two), so `feature_points` agrees with the compiled
`chain_feature_points` (tests/test_dashboard_profiles.py) and what is drawn is what is mapped.
Shapes: q (..., n_command) [rad] -> `rotations` (..., B, 3, 3) -> `poses` (..., B, 4, 4) [m] ->
`feature_points` (..., 26, 3) [m].
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from app.errors import InputError
from app.hands.profile import RobotProfile
from app.joints import N_POINTS


@dataclass(frozen=True, eq=False)
class Body:
    """One rigid body: `name` is the link it starts at; links[name] = T_body_link (4, 4) of every link
    it carries (itself: identity). parent: index of the parent body (-1: the palm frame); p_parent (3,)
    [m] and R_origin (3, 3): its joint's origin in the parent body's frame; axis (3,) in this body's
    frame; command: the command index of the joint's leader (-1: rigid); multiplier, offset [rad]: mimic."""

    name: str
    links: dict[str, np.ndarray]
    parent: int
    p_parent: np.ndarray
    R_origin: np.ndarray
    axis: np.ndarray
    command: int
    multiplier: float
    offset: float


@dataclass(frozen=True, eq=False)
class ProfileBodies:
    """The bodies of a profile (parents before children) and where its 26 feature points sit on them."""

    bodies: tuple[Body, ...]
    n_command: int
    point_bodies: np.ndarray  # (26, 2) body index of each point's link a and link b (-1: absent finger)
    point_offsets: np.ndarray  # (26, 2, 3) those links' origins in their bodies' frames [m]
    point_fraction: np.ndarray  # (26,) the fraction of the way from link a to link b
    present: np.ndarray  # (26,) bool: the palm origin and the points of the fingers the robot has

    def rotations(self, q: np.ndarray) -> np.ndarray:
        """q (..., n_command) [rad] -> (..., B, 3, 3) each body's rotation relative to its parent."""
        q = np.asarray(q, dtype=np.float64)
        if q.shape[-1:] != (self.n_command,):
            raise InputError(f"q must have shape (..., {self.n_command}) (the command joints), got {q.shape}")
        bodies = self.bodies
        index = np.array([max(b.command, 0) for b in bodies])
        moving = np.array([b.command >= 0 for b in bodies])
        angle = np.where(moving, q[..., index] * [b.multiplier for b in bodies] + [b.offset for b in bodies], 0.0)
        axis = np.array([b.axis for b in bodies])
        R_joint = _rodrigues(axis, angle)
        return np.array([b.R_origin for b in bodies]) @ R_joint

    def poses(self, R_rel: np.ndarray) -> np.ndarray:
        """(..., B, 3, 3) rotations relative to the parents (`rotations`) -> (..., B, 4, 4) T_palm_body."""
        T = np.zeros((*R_rel.shape[:-2], 4, 4))
        T[..., 3, 3] = 1.0
        for i, body in enumerate(self.bodies):
            local = np.zeros((*R_rel.shape[:-3], 4, 4))
            local[..., :3, :3], local[..., :3, 3], local[..., 3, 3] = R_rel[..., i, :, :], body.p_parent, 1.0
            T[..., i, :, :] = local if body.parent < 0 else T[..., body.parent, :, :] @ local
        return T

    def feature_points(self, T_palm_body: np.ndarray) -> np.ndarray:
        """(..., B, 4, 4) body poses -> (..., 26, 3) feature points in the palm frame [m]; NaN for
        absent fingers, the palm origin at zero (the order of REFERENCE.md section 3)."""
        out = np.full((*T_palm_body.shape[:-3], N_POINTS, 3), np.nan)
        out[..., 0, :] = 0.0
        rows = np.flatnonzero(self.present)[1:]
        ends = []
        for e in range(2):
            T = T_palm_body[..., self.point_bodies[rows, e], :, :]  # (..., P, 4, 4)
            ends.append(np.einsum("...ij,...j->...i", T[..., :3, :3], self.point_offsets[rows, e]) + T[..., :3, 3])
        f = self.point_fraction[rows, None]
        out[..., rows, :] = (1.0 - f) * ends[0] + f * ends[1]
        return out


def _rodrigues(axis: np.ndarray, angle: np.ndarray) -> np.ndarray:
    """axis (B, 3) unit vectors, angle (..., B) [rad] -> (..., B, 3, 3) rotations."""
    K = np.zeros((len(axis), 3, 3))
    K[:, 0, 1], K[:, 0, 2], K[:, 1, 2] = -axis[:, 2], axis[:, 1], -axis[:, 0]
    K = K - np.swapaxes(K, -1, -2)
    s, c = np.sin(angle)[..., None, None], np.cos(angle)[..., None, None]
    return np.eye(3) + s * K + (1.0 - c) * (K @ K)


def profile_bodies(profile: RobotProfile) -> ProfileBodies:
    """The bodies below the profile's palm link, parents first, and its feature points on them."""
    tree = profile.tree
    R_palm_link = profile.R_link_palm.T
    bodies: list[Body] = []
    body_of: dict[str, int] = {}  # link -> its body
    link_pose: dict[str, np.ndarray] = {}  # link -> T_body_link

    def add_body(link: str, parent: int, T_parent_origin: np.ndarray, joint_axis: np.ndarray, leader: tuple) -> None:
        command, multiplier, offset = leader
        bodies.append(Body(link, {}, parent, T_parent_origin[:3, 3], T_parent_origin[:3, :3], joint_axis,
                           command, multiplier, offset))  # fmt: skip
        carry(link, len(bodies) - 1, np.eye(4))

    def carry(link: str, body: int, T_body_link: np.ndarray) -> None:
        """Put link on body, then its children: fixed ones on the same body, movable ones as new bodies."""
        body_of[link], link_pose[link] = body, T_body_link
        bodies[body].links[link] = T_body_link
        for joint in tree.children(link):
            T_link_child = np.eye(4)
            T_link_child[:3, :3], T_link_child[:3, 3] = joint.R_origin, joint.p_origin
            if not joint.movable:
                carry(joint.child, body, T_body_link @ T_link_child)
                continue
            name, multiplier, offset = tree.leader(joint.name)
            add_body(joint.child, body, T_body_link @ T_link_child, joint.axis,
                     (profile.command_index(name), multiplier, offset))  # fmt: skip

    T_palm = np.eye(4)
    T_palm[:3, :3] = R_palm_link
    add_body(profile.palm_link, -1, T_palm, np.array([1.0, 0.0, 0.0]), (-1, 0.0, 0.0))
    point_bodies = np.full((N_POINTS, 2), -1)
    point_offsets = np.zeros((N_POINTS, 2, 3))
    point_fraction = np.zeros(N_POINTS)
    present = np.zeros(N_POINTS, dtype=bool)
    present[0] = True
    for f, finger in enumerate(profile.fingers):
        if finger is None:
            continue
        for i, point in enumerate(finger.points):
            row = 1 + 5 * f + i
            present[row], point_fraction[row] = True, point.fraction
            for e, link in enumerate((point.link_a, point.link_b)):
                point_bodies[row, e], point_offsets[row, e] = body_of[link], link_pose[link][:3, 3]
    return ProfileBodies(tuple(bodies), len(profile.command_order), point_bodies, point_offsets, point_fraction,
                         present)  # fmt: skip
