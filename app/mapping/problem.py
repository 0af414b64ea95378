"""A robot hand as the mapper sees it: one command vector and five per-finger problems over it.

Either kind of robot becomes a `RobotTarget`: the D-H hand (`dh_target`, the fast closed-form path,
one 4-joint finger per human finger, command order = the canonical joints) or a robot profile
(`profile_target`, URDF chains, 1..5 driven joints per finger, command order = the profile's).
Everything after this module (normalization, kernels, Mapper) works on targets and never on a
robot's name. Joints are reindexed here, once: finger problem i of a finger writes command joint
`command_index[i]`.

What applies to a profile: its source rows (S @ theta_h), its URDF limits, narrowed so that every
URDF mimic joint following a driven joint stays inside its own limits too (the leader is clipped,
the follower takes multiplier * leader + offset), and its own k bounds and offsets b, which the
operator may override per command joint (`with_settings`, from MapperConfig's lo, hi, offsets), as
for the D-H hand, whose own are DEFAULT_K_BOUNDS and 0.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from app.errors import ModelError
from app.hands.chain import PackedChains, pack_chains
from app.hands.model import HandModel
from app.hands.profile import DEFAULT_K_BOUNDS, RobotProfile
from app.joints import FINGERS, JOINT_NAMES, N_JOINTS
from app.mapping import kernels


@dataclass(frozen=True, eq=False)
class FingerProblem:
    """The n robot joints one human finger drives: theta_r_i = clip(k_i * source_i @ theta_h + offset_i, limits_i).

    kinematics: (16,) D-H finger parameters (kind DH) or a packed chain row (kind CHAIN);
    source (n, 20); command_index (n,) positions in the command vector; offsets (n,) [rad];
    limits (n, 2) [rad]; k_bounds (n, 2).
    """

    kind: float
    kinematics: np.ndarray
    source: np.ndarray
    command_index: np.ndarray
    offsets: np.ndarray
    limits: np.ndarray
    k_bounds: np.ndarray


@dataclass(frozen=True, eq=False)
class RobotTarget:
    """A robot as per-finger problems. fingers[f] is None where the robot has no finger for FINGERS[f].

    joint_names: the command vector's joints in order; hold: (n_command,) the command before mapping
    (held joints at their value, the others 0) [rad]; chains: the profile's packed chains (None for D-H).
    """

    joint_names: tuple[str, ...]
    hold: np.ndarray
    fingers: tuple[FingerProblem | None, ...]
    chains: PackedChains | None

    @property
    def k_bounds(self) -> np.ndarray:
        """(n_command, 2) bounds of every command joint's k; held joints [1, 1]."""
        kb = np.ones((len(self.joint_names), 2))
        for finger in self.fingers:
            if finger is not None:
                kb[finger.command_index] = finger.k_bounds
        return kb

    @property
    def driven(self) -> np.ndarray:
        """(n_command,) bool: the joints a finger problem sets (the others are held)."""
        mask = np.zeros(len(self.joint_names), dtype=bool)
        for finger in self.fingers:
            if finger is not None:
                mask[finger.command_index] = True
        return mask

    @property
    def finger_joints(self) -> dict[str, np.ndarray]:
        """Per human finger that drives any (FINGERS order): the command indices of its driven joints."""
        return {FINGERS[f]: finger.command_index for f, finger in enumerate(self.fingers) if finger is not None}

    def settings(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The robot's own k bounds lo, hi and offsets b [rad], (n_command,) each; held joints get
        DEFAULT_K_BOUNDS and 0, which they never use."""
        n = len(self.joint_names)
        lo, hi, offsets = np.full(n, DEFAULT_K_BOUNDS[0]), np.full(n, DEFAULT_K_BOUNDS[1]), np.zeros(n)
        for finger in self.fingers:
            if finger is not None:
                j = finger.command_index
                lo[j], hi[j], offsets[j] = finger.k_bounds[:, 0], finger.k_bounds[:, 1], finger.offsets
        return lo, hi, offsets

    def with_settings(self, lo: np.ndarray, hi: np.ndarray, offsets: np.ndarray) -> RobotTarget:
        """This robot with every driven joint's k bounds and offset b [rad] from lo, hi, offsets (n_command,)."""
        fingers = tuple(
            None
            if f is None
            else replace(f, k_bounds=np.column_stack([lo[f.command_index], hi[f.command_index]]),
                         offsets=offsets[f.command_index])
            for f in self.fingers
        )  # fmt: skip
        return replace(self, fingers=fingers)

    @property
    def limits(self) -> np.ndarray:
        """(n_command, 2) the joint limits every command stays inside [rad]; held joints at their value."""
        lim = np.repeat(self.hold[:, None], 2, axis=1)
        for finger in self.fingers:
            if finger is not None:
                lim[finger.command_index] = finger.limits
        return lim

    def rows(self, scale_r: np.ndarray, offset_r: np.ndarray, weights: np.ndarray) -> np.ndarray:
        """(5, ROW) kernel rows of the five fingers with the robot normalization scale_r, offset_r (26, 3)
        and the points' weights (26,) in D."""
        width = kernels.KIN + max(len(f.kinematics) for f in self.fingers if f is not None)
        P = np.zeros((len(FINGERS), width))
        for f, finger in enumerate(self.fingers):
            if finger is None:
                continue  # n = 0: left out of D
            pts = slice(1 + 5 * f, 6 + 5 * f)
            P[f] = kernels.pack_finger(
                finger.kind, finger.kinematics, finger.source, finger.command_index, finger.offsets,
                finger.limits, finger.k_bounds, scale_r[pts], offset_r[pts], weights[pts], width,
            )  # fmt: skip
        return P


def robot_target(robot: HandModel | RobotProfile) -> RobotTarget:
    """A robot as the mapper sees it, with its own k bounds and offsets; raises ModelError."""
    return dh_target(robot) if isinstance(robot, HandModel) else profile_target(robot)


def dh_target(robot: HandModel) -> RobotTarget:
    """The D-H hand: finger f drives canonical joints 4f..4f+3, k in DEFAULT_K_BOUNDS, offsets 0."""
    params, limits, eye = robot.params(), robot.limits, np.eye(N_JOINTS)
    fingers = []
    for f in range(len(FINGERS)):
        j = np.arange(4 * f, 4 * f + 4)
        bounds = np.tile(DEFAULT_K_BOUNDS, (4, 1))
        fingers.append(FingerProblem(kernels.DH, params[f], eye[j], j, np.zeros(4), limits[j], bounds))
    return RobotTarget(JOINT_NAMES, np.zeros(N_JOINTS), tuple(fingers), None)


def profile_target(profile: RobotProfile) -> RobotTarget:
    """A robot profile's chains, driven joints, holds and mimic-narrowed limits; raises ModelError."""
    packed = pack_chains(profile)
    hold = np.zeros(len(profile.command_order))
    for name, value in profile.hold.items():
        hold[profile.command_index(name)] = value
    fingers: list[FingerProblem | None] = []
    for f, chain in enumerate(profile.fingers):
        owner = None if chain is None else chain.name
        driven = [
            name for name in profile.command_order if name in profile.joints and profile.joints[name].finger == owner
        ]
        if chain is None or not driven:
            fingers.append(None)
            continue
        if len(driven) > kernels.MAX_JOINTS:
            raise ModelError(
                f"{profile.path}: finger.{chain.name}: {len(driven)} driven joints ({', '.join(driven)}); "
                f"the mapper takes at most {kernels.MAX_JOINTS} per finger: hold the others (hold_deg)"
            )
        joints = [profile.joints[name] for name in driven]
        fingers.append(
            FingerProblem(
                kernels.CHAIN,
                packed.rows[f],
                np.array([j.source for j in joints]),
                np.array([profile.command_index(name) for name in driven]),
                np.array([j.offset for j in joints]),
                np.array([_limits_with_followers(profile, name) for name in driven]),
                np.array([j.k_bounds for j in joints]),
            )
        )
    return RobotTarget(profile.command_order, hold, tuple(fingers), packed)


def _limits_with_followers(profile: RobotProfile, name: str) -> tuple[float, float]:
    """A driven joint's URDF limits [rad], narrowed so that every mimic joint following it stays in its own."""
    lo, hi = profile.joints[name].limits
    for joint in profile.tree.joints.values():
        if not joint.movable or joint.mimic is None or joint.limits is None:
            continue
        leader, multiplier, offset = profile.tree.leader(joint.name)
        if leader != name or multiplier == 0:
            continue
        a, b = sorted(((joint.limits[0] - offset) / multiplier, (joint.limits[1] - offset) / multiplier))
        lo, hi = max(lo, a), min(hi, b)
        if not lo <= hi:
            raise ModelError(
                f"{profile.path}: joint.{name}: no value keeps it and its mimic joint {joint.name!r} "
                f"inside their URDF limits; widen the limits or drop the <mimic>"
            )
    return lo, hi
