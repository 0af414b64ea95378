"""The self-check of a robot profile: one-finger flexion motions, each must curl its own finger and no other.

For each finger the profile drives, the human finger's mcp, pip and dip go from 0 to FLEX of their
flexion limit (the default human model of the profile's side, the others held at 0) and the robot's
command is the profile's at k = 1: theta_r = clip(S theta_h + b) within the mapper's limits (held
joints at their hold value). Passing means: the robot's fingertip moves at least MIN_TRAVEL of the
finger's length, towards the palm: a finger's tip within ANGLE_MAX of the human fingertip's direction
(in the palm frame) and towards the palm front (+z), the thumb's tip nearer the centre of the other
fingers' bases (where a thumb curls to); each of its joints driven by that flexion (a thumb's: by its
pip and dip; its mcp sweeps the thumb and is judged by the whole motion alone), moved alone, moves
the tip towards the palm too (the palm front, or that centre) and none stays at a limit; and no point
of any other finger moves more than STILL.
A failure names what to edit: the joint whose source sign is wrong, or that sits at a limit.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from app.hands.chain import chain_feature_points
from app.hands.kinematics import feature_points
from app.hands.model import load_hand
from app.hands.profile import RobotProfile
from app.hands.sides import DEFAULT_HUMAN
from app.joints import FINGERS, joint_index
from app.mapping.problem import profile_target

FLEX = 0.6  # fraction of the human flexion limit the motion reaches
MIN_TRAVEL = 0.15  # the robot tip moves at least this fraction of its finger's length
ANGLE_MAX = 70.0  # [deg] between the robot's and the human's tip displacement
STILL = 1e-3  # [m] another finger's points move less than this


@dataclass(frozen=True)
class FingerCheck:
    """The result of one finger's flexion motion: ok, and a one-line message (what to edit if not ok)."""

    finger: str
    ok: bool
    message: str


def _tip(f: int) -> int:
    return 5 + 5 * f


def check_profile(profile: RobotProfile) -> list[FingerCheck]:
    """Run the one-finger flexion motion of every finger the profile drives (FINGERS order)."""
    human = load_hand(DEFAULT_HUMAN[profile.side])
    target = profile_target(profile)
    S, limits, driven = profile.source_matrix(), target.limits, target.driven
    b = np.array([profile.joints[n].offset if n in profile.joints else 0.0 for n in profile.command_order])

    def command(theta: np.ndarray) -> np.ndarray:
        return np.where(driven, np.clip(S @ theta + b, limits[:, 0], limits[:, 1]), target.hold)

    theta0 = np.zeros(20)
    q0 = command(theta0)
    P0, H0 = chain_feature_points(profile, q0), feature_points(human, theta0)
    out = []
    for f, chain in enumerate(profile.fingers):
        if chain is None or not any(j.finger == chain.name for j in profile.joints.values()):
            continue
        theta = theta0.copy()
        for joint in ("mcp", "pip", "dip"):
            i = joint_index(f"{chain.name}_{joint}")
            lo, hi = human.limits[i]
            theta[i] = FLEX * (lo if abs(lo) > abs(hi) else hi)
        q = command(theta)
        P = chain_feature_points(profile, q)
        out.append(_judge(profile, f, q0, q, P0, P, feature_points(human, theta)[_tip(f)] - H0[_tip(f)]))
    return out


def _judge(
    profile: RobotProfile, f: int, q0: np.ndarray, q: np.ndarray, P0: np.ndarray, P: np.ndarray, human: np.ndarray
) -> FingerCheck:
    """One finger's verdict from the command before (q0) and after (q), their points P0, P (26, 3) [m]
    and the human tip's displacement (3,) [m]."""
    name = FINGERS[f]
    moved = [g for g in range(len(FINGERS)) if g != f and profile.fingers[g] is not None and _shift(P0, P, g) > STILL]
    if moved:
        others = ", ".join(FINGERS[g] for g in moved)
        culprits = [n for k, n in enumerate(profile.command_order) if q[k] != q0[k] and _moves(profile, n, q0, moved)]
        edit = "; ".join(f'[joint."{n}"] source names human joints of {name}' for n in culprits)
        return FingerCheck(name, False, f"flexing the human {name} moves the robot's {others}: {edit}")
    d = P[_tip(f)] - P0[_tip(f)]
    length = float(np.linalg.norm(np.diff(P0[1 + 5 * f : 6 + 5 * f], axis=0), axis=1).sum())
    edits = _diagnose(profile, f, q0, q, P0)
    if np.linalg.norm(d) >= MIN_TRAVEL * length and _towards_palm(profile, f, P0, P, human) and not edits:
        return FingerCheck(name, True, f"tip {1e3 * np.linalg.norm(d):.0f} mm towards the palm")
    edit = "; ".join(edits) or "the tip moves too little or the wrong way: check the points and palm_rpy_deg"
    return FingerCheck(name, False, f"flexing the human {name}: {edit}")


def _towards_palm(profile: RobotProfile, f: int, P0: np.ndarray, P: np.ndarray, human: np.ndarray | None) -> bool:
    """Whether finger f's tip moved from P0 to P (26, 3) towards the palm (see the module docstring);
    human None: one joint's motion, judged by the palm front alone."""
    d = P[_tip(f)] - P0[_tip(f)]
    if FINGERS[f] != "thumb":
        return (human is None or _angle(d, human) <= ANGLE_MAX) and d[2] > 0.0
    bases = [P0[1 + 5 * g] for g in range(1, len(FINGERS)) if profile.fingers[g] is not None]
    centre = np.mean(bases, axis=0)
    return bool(np.linalg.norm(P[_tip(f)] - centre) < np.linalg.norm(P0[_tip(f)] - centre))


def _moves(profile: RobotProfile, joint: str, q0: np.ndarray, fingers: list[int]) -> bool:
    """Whether moving command joint `joint` alone (by 0.1 rad) moves any point of `fingers`."""
    q = q0.copy()
    q[profile.command_index(joint)] += 0.1
    P, P0 = chain_feature_points(profile, q), chain_feature_points(profile, q0)
    return any(_shift(P0, P, g) > STILL for g in fingers)


def _shift(P0: np.ndarray, P: np.ndarray, g: int) -> float:
    """The largest displacement of finger g's five points from P0 to P (26, 3) [m]."""
    return float(np.abs(P[1 + 5 * g : 6 + 5 * g] - P0[1 + 5 * g : 6 + 5 * g]).max())


def _diagnose(profile: RobotProfile, f: int, q0: np.ndarray, q: np.ndarray, P0: np.ndarray) -> list[str]:
    """What to edit: each of the finger's joints driven by its flexion (a thumb's: by pip, dip) that
    stays at a limit or, moved alone, turns the tip away from the palm."""
    first = "pip" if FINGERS[f] == "thumb" else "mcp"  # the thumb's mcp sweeps it: judged with the whole motion
    edits, flexion = [], slice(joint_index(f"{FINGERS[f]}_{first}"), joint_index(f"{FINGERS[f]}_dip") + 1)
    for k, n in enumerate(profile.command_order):
        joint = profile.joints.get(n)
        if joint is None or joint.finger != FINGERS[f] or not joint.source[flexion].any():
            continue
        lo, hi = np.degrees(joint.limits)
        if q[k] == q0[k]:
            edits.append(f'[joint."{n}"] stays at {np.degrees(q[k]):.0f} deg (range {lo:.0f}..{hi:.0f}): flip the '
                         "sign of its source or set offset_deg")  # fmt: skip
            continue
        alone = q0.copy()
        alone[k] = q[k]
        if not _towards_palm(profile, f, P0, chain_feature_points(profile, alone), None):
            edits.append(f'[joint."{n}"] turns the tip away from the palm: flip the sign of its source')
    return edits


def _angle(a: np.ndarray, b: np.ndarray) -> float:
    c = a @ b / max(float(np.linalg.norm(a) * np.linalg.norm(b)), 1e-15)
    return float(np.degrees(np.arccos(np.clip(c, -1.0, 1.0))))
