"""Import heuristics: a robot profile for a hand URDF never seen before, decided from geometry, not names.

- finger leaves: leaf links below a movable joint that has no other leaf below it; the palm is their
  deepest common ancestor, and each finger chain runs from the palm to its leaf (the tip point).
- the thumb: the chain whose base-to-tip direction (all joints at zero) departs most from the mean of
  the others'.
- the palm frame: x the mean base-to-tip direction of the other fingers; z (palm front) the way their
  tips move from zero to the part-flexed pose (every joint at the middle of its range), made normal
  to x; y = z x x. The side: right if the thumb's base lies on the -y side of the fingers, else left.
- finger order: the non-thumb chains sorted by base position along y from the thumb's side: index,
  middle, ring, little; a hand with fewer gets the last ones `absent`.
- a finger joint at the part-flexed pose: abduction if it moves the tip more along y than along z,
  else flexion; the abduction joint that moves the tip most purely along y drives abd; of the
  flexion joints the last three (proximal to distal) drive mcp, pip, dip, more proximal ones are
  held at 0. A thumb's last two joints drive pip and dip, of its first two the one
  that moves the tip more along y drives mcp (opposition sweeps across the palm), the other abd.
- signs: +1 if a positive robot angle moves the tip the same way (along y for abduction and the
  thumb's mcp, along z otherwise; the whole direction for the thumb's abduction, which moves the
  tip out of the palm and across it at once) as a positive angle of the human joint on the default human model
  of the robot's side (`human_default`, or `human_default_left` for a left hand: on a left hand y
  runs from the little finger towards the index, and the palm frame is the mirror image).
- mimic joints come from the URDF and take no command; joints on no finger chain are held at 0.
Anything it cannot decide is written as "UNDECIDED: ..." (refused at load until a person edits it).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from functools import partial
from pathlib import Path

import numpy as np

from app.errors import ModelError
from app.hands.kinematics import feature_points
from app.hands.model import load_hand
from app.hands.profile import UNDECIDED, robot_search_path
from app.hands.sides import DEFAULT_HUMAN
from app.hands.urdf_tree import UrdfJoint, UrdfTree, load_urdf_tree
from app.hands.xmltext import rpy_from_matrix
from app.joints import FINGERS, joint_index

STEP = 1e-4  # finite-difference step of a joint [rad]


@dataclass(frozen=True)
class JointDecision:
    """What the importer decided for one robot joint: a human joint and sign, or a held value."""

    finger: str
    joint: str
    kind: str  # "abduction", "flexion", "held", "undecided"
    human: str | None
    sign: int


@dataclass
class ImportedProfile:
    """The decisions of one import; `toml(dir)` is the profile file written into dir."""

    urdf: Path
    name: str
    palm: str
    side: str
    R_link_palm: np.ndarray
    command_order: list[str]
    chains: dict[str, tuple[str, list[str | dict[str, object]]]] = field(default_factory=dict)
    decisions: list[JointDecision] = field(default_factory=list)

    def toml(self, folder: Path) -> str:
        """The profile text; the URDF path is relative to a robot search folder or to `folder`."""
        urdf = _relative_urdf(self.urdf, folder)
        rpy = [round(float(v), 4) for v in np.degrees(rpy_from_matrix(self.R_link_palm))]
        lines = [
            f"# Imported by `handmap robots import` from {self.urdf.name}: check every decision, then replace",
            f'# each "{UNDECIDED}" entry. The heuristics are described in app/hands/importer.py.',
            f'name = "{self.name}"',
            f'description = "{self.name}, imported from {self.urdf.name}"',
            f'urdf = "{urdf}"',
            f'palm_link = "{self.palm}"',
            f"palm_rpy_deg = {rpy}",
            f'side = "{self.side}"',
            "command_order = [" + ", ".join(f'"{j}"' for j in self.command_order) + "]",
            "hold_deg = { "
            + ", ".join(f'"{d.joint}" = {_hold_value(d)}' for d in self.decisions if d.kind in ("held", "undecided"))
            + " }",
            "",
            "[finger]",
        ]
        lines += [f'{f} = "absent"' for f in FINGERS if f not in self.chains]
        for finger in FINGERS:
            if finger in self.chains:
                end, points = self.chains[finger]
                lines += ["", f"[finger.{finger}]", f'chain = "{end}"', f"points = [{', '.join(map(_point, points))}]"]
        for d in self.decisions:
            if d.kind in ("abduction", "flexion"):
                lines += ["", f'[joint."{d.joint}"]', f"source = {{ {d.human} = {float(d.sign)} }}  # {d.kind}"]
        return "\n".join(lines) + "\n"

    def table(self) -> str:
        """The decisions as a text table, one row per robot joint."""
        rows = [("finger", "robot joint", "kind", "human joint", "sign")]
        rows += [(d.finger, d.joint, d.kind, d.human or "-", f"{d.sign:+d}" if d.sign else "-") for d in self.decisions]
        widths = [max(len(r[c]) for r in rows) for c in range(5)]
        head = [f"palm: {self.palm}   side: {self.side}   urdf: {self.urdf}"]
        head += [f"{f}: chain to {self.chains[f][0]}" if f in self.chains else f"{f}: absent" for f in FINGERS]
        return "\n".join(head + ["  ".join(v.ljust(w) for v, w in zip(r, widths, strict=True)) for r in rows])


def _hold_value(d: JointDecision) -> str:
    return "0.0" if d.kind == "held" else f'"{UNDECIDED}: {d.human}"'


def _point(p: str | dict[str, object]) -> str:
    if isinstance(p, str):
        return f'"{p}"'
    links: list[str] = list(p["between"])  # type: ignore[call-overload]
    return f'{{ between = ["{links[0]}", "{links[1]}"], fraction = {p["fraction"]} }}'


def _relative_urdf(urdf: Path, folder: Path) -> str:
    for base in robot_search_path():
        if base.is_dir() and urdf.is_relative_to(base.resolve()):
            return str(urdf.relative_to(base.resolve()))
    try:
        return str(urdf.relative_to(folder.resolve()))
    except ValueError:
        return str(urdf)


def _link_positions(tree: UrdfTree, values: dict[str, float], frame: str) -> dict[str, np.ndarray]:
    """Origins of every link below `frame`, in `frame` [m], for joint values by name [rad]."""
    out = {frame: np.zeros(3)}
    poses = {frame: np.eye(4)}
    todo = [frame]
    while todo:
        link = todo.pop()
        for joint in tree.children(link):
            T = np.eye(4)
            T[:3, :3], T[:3, 3] = joint.R_origin, joint.p_origin
            if joint.movable:
                T[:3, :3] = T[:3, :3] @ _axis_rotation(joint.axis, values[joint.name])
            poses[joint.child] = poses[link] @ T
            out[joint.child] = poses[joint.child][:3, 3]
            todo.append(joint.child)
    return out


def _axis_rotation(axis: np.ndarray, angle: float) -> np.ndarray:
    K = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + np.sin(angle) * K + (1 - np.cos(angle)) * K @ K


def _values(tree: UrdfTree, own: dict[str, float]) -> dict[str, float]:
    """Every movable joint's value from the non-mimic ones (mimic joints follow their leaders)."""
    out = {}
    for joint in tree.joints.values():
        if joint.movable:
            leader, multiplier, offset = tree.leader(joint.name)
            out[joint.name] = multiplier * own[leader] + offset
    return out


def _finger_leaves(tree: UrdfTree) -> list[str]:
    leaves = tree.leaves()
    below = {
        name: [leaf for leaf in leaves if tree.path_joints(j.child, leaf) is not None]
        for name, j in tree.joints.items()
    }
    return [
        leaf
        for leaf in leaves
        if any(j.movable and below[j.name] == [leaf] for j in tree.path_joints(tree.root, leaf) or [])
    ]


def _deepest_common_ancestor(tree: UrdfTree, leaves: list[str]) -> str:
    paths = [[tree.root, *(j.child for j in tree.path_joints(tree.root, leaf) or [])] for leaf in leaves]
    common = tree.root
    for links in zip(*paths, strict=False):
        if len(set(links)) != 1:
            break
        common = links[0]
    return common


def _unit(v: np.ndarray) -> np.ndarray:
    return v / max(float(np.linalg.norm(v)), 1e-15)


def _human_tip_motion(side: str) -> np.ndarray:
    """(20, 3): how a positive step of each human joint of a `side` hand moves its finger's tip, at the
    part-flexed pose."""
    hand = load_hand(DEFAULT_HUMAN[side])
    theta = hand.limits.mean(axis=1)
    base = feature_points(hand, theta)
    out = np.zeros((20, 3))
    for j in range(20):
        t = theta.copy()
        t[j] += STEP
        out[j] = (feature_points(hand, t) - base)[5 + 5 * (j // 4)] / STEP
    return out


def import_urdf(urdf: Path, name: str | None = None) -> ImportedProfile:
    """Decide a profile for the hand in `urdf`; raises ModelError if no finger chains are found."""
    tree = load_urdf_tree(urdf)
    leaves = _finger_leaves(tree)
    if len(leaves) < 2:
        raise ModelError(f"{urdf}: found {len(leaves)} finger chain(s); a hand needs at least two movable chains")
    palm = _deepest_common_ancestor(tree, leaves)
    chains = {leaf: [j for j in tree.path_joints(palm, leaf) or [] if j.movable and j.mimic is None] for leaf in leaves}
    own = {j.name: 0.0 for j in tree.joints.values() if j.movable and j.mimic is None}
    flexed = {n: float(np.mean(tree.joints[n].limits or (0.0, 0.0))) for n in own}  # continuous: 0
    zero_pos = _link_positions(tree, _values(tree, own), palm)
    flexed_pos = _link_positions(tree, _values(tree, flexed), palm)
    base = {leaf: zero_pos[chains[leaf][0].child] if chains[leaf] else zero_pos[palm] for leaf in leaves}
    direction = {leaf: _unit(zero_pos[leaf] - base[leaf]) for leaf in leaves}

    def departure(leaf: str) -> float:
        others = _unit(np.sum([direction[o] for o in leaves if o != leaf], axis=0))
        return float(np.arccos(np.clip(direction[leaf] @ others, -1.0, 1.0)))

    thumb = max(leaves, key=departure)
    fingers = [leaf for leaf in leaves if leaf != thumb]
    x = _unit(np.sum([direction[leaf] for leaf in fingers], axis=0))
    n = np.sum([flexed_pos[leaf] - zero_pos[leaf] for leaf in fingers], axis=0)
    z = _unit(n - (n @ x) * x)
    y = np.cross(z, x)
    R_link_palm = np.column_stack([x, y, z])
    thumb_y = base[thumb] @ y
    side = "right" if thumb_y < np.mean([base[leaf] @ y for leaf in fingers]) else "left"
    fingers.sort(key=lambda leaf: float(base[leaf] @ y) * (1.0 if side == "right" else -1.0))
    names = dict(zip(fingers, FINGERS[1:], strict=False))
    if len(fingers) > 4:
        raise ModelError(f"{urdf}: found {len(fingers) + 1} finger chains; a profile drives at most five")
    result = ImportedProfile(urdf.resolve(), name or tree.path.stem, palm, side, R_link_palm, list(own))
    human = _human_tip_motion(side)

    def motion(joint: UrdfJoint, leaf: str) -> np.ndarray:
        stepped = dict(flexed)
        stepped[joint.name] += STEP
        moved = _link_positions(tree, _values(tree, stepped), palm)[leaf]
        return R_link_palm.T @ (moved - flexed_pos[leaf]) / STEP

    for leaf, finger in [(thumb, "thumb"), *((leaf, names[leaf]) for leaf in fingers)]:
        decided = _decide(finger, chains[leaf], partial(motion, leaf=leaf), human)
        result.decisions += decided
        result.chains[finger] = (leaf, _points(chains[leaf], decided, leaf))
    on_chains = {d.joint for d in result.decisions}
    result.decisions += [JointDecision("-", j, "held", None, 0) for j in own if j not in on_chains]
    return result


def _decide(
    finger: str, joints: list[UrdfJoint], motion: Callable[[UrdfJoint], np.ndarray], human: np.ndarray
) -> list[JointDecision]:
    """The human joint and sign of each movable, non-mimic joint of one chain (proximal first)."""
    d = [motion(j) for j in joints]
    roles: dict[int, str] = {}
    if finger == "thumb":
        if len(joints) < 4:
            return [JointDecision(finger, j.name, "undecided", "a thumb with fewer than 4 joints", 0) for j in joints]
        first = 0 if abs(d[0][1]) / np.linalg.norm(d[0]) >= abs(d[1][1]) / np.linalg.norm(d[1]) else 1
        roles = {first: "mcp", 1 - first: "abd", len(joints) - 2: "pip", len(joints) - 1: "dip"}
    else:
        across = [abs(v[1]) / max(float(np.linalg.norm(v)), 1e-15) for v in d]
        abduction = [i for i in range(len(joints)) if abs(d[i][1]) > abs(d[i][2])]
        flexion = [i for i in range(len(joints)) if i not in abduction]
        if not flexion:
            return [JointDecision(finger, j.name, "undecided", "no flexion joint on the chain", 0) for j in joints]
        roles = {i: r for i, r in zip(flexion[-3:], ("mcp", "pip", "dip")[: len(flexion[-3:])], strict=True)}
        if abduction:
            roles[max(abduction, key=lambda i: across[i])] = "abd"
    out = []
    for i, joint in enumerate(joints):
        role = roles.get(i)
        if role is None:  # an extra joint: held at 0 if it is not beyond the finger's own flexion joints
            beyond = finger != "thumb" and i > min(k for k, r in roles.items() if r == "mcp")
            kind, note = ("undecided", "an extra joint within the finger") if beyond else ("held", None)
            out.append(JointDecision(finger, joint.name, kind, note, 0))
            continue
        human_joint = f"{finger}_{role}"
        h = human[joint_index(human_joint)]
        if finger == "thumb" and role == "abd":  # it moves the tip out of the palm and across it at once
            sign = int(np.sign(d[i] @ h)) or 1
        else:
            axis = 1 if role == "abd" or (finger == "thumb" and role == "mcp") else 2
            sign = int(np.sign(d[i][axis]) * np.sign(h[axis])) or 1
        kind = "abduction" if role == "abd" else "flexion"
        out.append(JointDecision(finger, joint.name, kind, human_joint, sign))
    return out


def _points(joints: list[UrdfJoint], decided: list[JointDecision], leaf: str) -> list[str | dict[str, object]]:
    """Feature points base, MCP, PIP, DIP, tip as the child links of the joints that drive them."""
    link = {d.human.rsplit("_", 1)[1]: j.child for j, d in zip(joints, decided, strict=True) if d.human and d.sign}
    if decided and decided[0].finger == "thumb" and len(joints) >= 4:  # proximal first: base, then MCP
        link["abd"], link["mcp"] = joints[0].child, joints[1].child
    base = link.get("abd", joints[0].parent if joints else leaf)
    points: list[str | dict[str, object]] = [base]
    for i, role in enumerate(("mcp", "pip", "dip")):
        if role in link:
            points.append(link[role])
        else:
            before = points[-1] if isinstance(points[-1], str) else base
            points.append({"between": [before, leaf], "fraction": round(1.0 / (3 - i), 4)})
    points.append(leaf)
    return points
