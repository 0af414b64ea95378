"""Scoring any robot command by one forward kinematics: the fingertip error of vector retargeting, and D.

`handmap bench --peer` (app/bench/peer.py) maps one motion with handmap and with dex-retargeting
and judges both outputs here, by handmap's own reading of the robot's URDF, so that neither tool
scores itself:

- the fingertip error [mm]: per frame and per fingertip, the distance between the robot's vector
  from an origin link (its palm or wrist) to the fingertip link and the operator's vector from the
  wrist keypoint to the fingertip keypoint times a scaling factor, both in the URDF's root frame,
  as dex-retargeting's vector objective compares them (its teleop configs give the links, the
  keypoints and the factor: `TipVectors`);
- D, the Generalized Distance of REFERENCE.md section 5 with every point weighing 1, between the
  human feature points of the angles handmap maps and the robot's feature points of the command.

Shapes: keypoints (T, 21, 3) [m] in MediaPipe order; q (T, n_command) [rad] in the profile's command
order (mimic joints follow their leaders, as in the URDF).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from app.errors import InputError, ModelError
from app.hands.chain import chain_feature_points
from app.hands.kinematics import feature_points
from app.hands.model import HandModel
from app.hands.profile import RobotProfile
from app.hands.urdf_tree import UrdfTree
from app.mapping.normalization import Normalization

KEYPOINT_TIPS = (4, 8, 12, 16, 20)  # thumb, index, middle, ring, little fingertip keypoints (MediaPipe order)


@dataclass(frozen=True)
class TipVectors:
    """Palm-to-fingertip vectors to compare: robot link origin_links[i] -> task_links[i] against human
    keypoint human_origin[i] -> human_task[i] times `scaling` (the robot's size over the human's)."""

    origin_links: tuple[str, ...]
    task_links: tuple[str, ...]
    human_origin: tuple[int, ...]
    human_task: tuple[int, ...]
    scaling: float

    def __post_init__(self) -> None:
        n = len(self.task_links)
        if not n or {len(self.origin_links), len(self.human_origin), len(self.human_task)} != {n}:
            raise InputError(
                f"TipVectors needs as many origin links, human origins and human keypoints as task links "
                f"(at least one), got {len(self.origin_links)}, {len(self.human_origin)}, {len(self.human_task)} "
                f"and {n}"
            )

    def tips_only(self) -> TipVectors:
        """The vectors that end at a fingertip keypoint (a config may also aim at middle phalanges)."""
        keep = [i for i, k in enumerate(self.human_task) if k in KEYPOINT_TIPS]

        def pick(values: tuple) -> tuple:
            return tuple(values[i] for i in keep)

        return TipVectors(pick(self.origin_links), pick(self.task_links), pick(self.human_origin),
                          pick(self.human_task), self.scaling)  # fmt: skip


def _axis_rotations(axis: np.ndarray, angle: np.ndarray) -> np.ndarray:
    """axis (3,) unit vector, angle (T,) [rad] -> (T, 3, 3) rotations about it."""
    K = np.array([[0.0, -axis[2], axis[1]], [axis[2], 0.0, -axis[0]], [-axis[1], axis[0], 0.0]])
    s, c = np.sin(angle)[:, None, None], np.cos(angle)[:, None, None]
    return np.eye(3) + s * K + (1.0 - c) * (K @ K)


def joint_values(profile: RobotProfile, q: np.ndarray) -> dict[str, np.ndarray]:
    """Every movable URDF joint -> its (T,) values [rad] from the commands q (T, n_command), mimics resolved."""
    q = np.asarray(q, dtype=np.float64)
    if q.ndim != 2 or q.shape[1] != len(profile.command_order):
        raise InputError(f"q must have shape (T, {len(profile.command_order)}) (the command joints of "
                         f"{profile.name}), got {q.shape}")  # fmt: skip
    values = {}
    for joint in profile.tree.joints.values():
        if joint.movable:
            leader, multiplier, offset = profile.tree.leader(joint.name)
            values[joint.name] = multiplier * q[:, profile.command_index(leader)] + offset
    return values


def link_positions(tree: UrdfTree, values: dict[str, np.ndarray], links: Sequence[str]) -> np.ndarray:
    """(T, L, 3) [m]: the origins of `links` in the URDF's root frame, every movable joint at values[name] (T,)."""
    T = len(next(iter(values.values())))
    poses: dict[str, np.ndarray] = {tree.root: np.broadcast_to(np.eye(4), (T, 4, 4))}

    def pose(link: str) -> np.ndarray:
        if link not in poses:
            joint = tree.joint_of.get(link)
            if joint is None:
                raise ModelError(f"{tree.path}: no link {link!r}; links: {', '.join(tree.links)}")
            local = np.zeros((T, 4, 4))
            local[:, :3, :3], local[:, :3, 3], local[:, 3, 3] = joint.R_origin, joint.p_origin, 1.0
            if joint.movable:
                local[:, :3, :3] = local[:, :3, :3] @ _axis_rotations(joint.axis, values[joint.name])
            poses[link] = pose(joint.parent) @ local
        return poses[link]

    return np.stack([pose(link)[:, :3, 3] for link in links], axis=1)


def tip_errors_mm(profile: RobotProfile, vectors: TipVectors, q: np.ndarray, keypoints: np.ndarray) -> np.ndarray:
    """(T, V) [mm]: |robot vector - scaling * human vector| per frame and vector (module docstring)."""
    keypoints = np.asarray(keypoints, dtype=np.float64)
    if keypoints.ndim != 3 or keypoints.shape[1:] != (21, 3) or len(keypoints) != len(q):
        raise InputError(f"keypoints must have shape ({len(q)}, 21, 3), one row per command, got {keypoints.shape}")
    values = joint_values(profile, q)
    links = list(dict.fromkeys((*vectors.origin_links, *vectors.task_links)))
    p = link_positions(profile.tree, values, links)
    robot = p[:, [links.index(n) for n in vectors.task_links]] - p[:, [links.index(n) for n in vectors.origin_links]]
    human = keypoints[:, list(vectors.human_task)] - keypoints[:, list(vectors.human_origin)]
    return 1e3 * np.linalg.norm(robot - vectors.scaling * human, axis=-1)


def shape_distance(
    human: HandModel, profile: RobotProfile, norm: Normalization, theta_h: np.ndarray, q: np.ndarray
) -> np.ndarray:
    """(T,) D with every point weighing 1 between the human angles theta_h (T, 20) [rad] (clipped into the
    human range of motion, as the mapper clips them) and the robot commands q (T, n_command) [rad]."""
    lim = human.limits
    p_h = norm.human(feature_points(human, np.clip(theta_h, lim[:, 0], lim[:, 1])))
    p_r = norm.robot(chain_feature_points(profile, q))
    present = ~np.isnan(p_r[0, :, 0])
    return np.sqrt(np.mean(np.sum((p_h[:, present] - p_r[:, present]) ** 2, axis=-1), axis=-1))
