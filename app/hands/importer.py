"""Import: a robot profile for a hand URDF never seen before, decided from its geometry (names are hints only).

Everything is computed with the URDF's own forward kinematics, in the palm link's frame:
- finger leaves: leaf links below a movable joint that has no other leaf below it; the palm is their
  deepest common ancestor, and each finger chain runs from the palm to its leaf (the tip point).
- the thumb: the chain whose base-to-tip direction (all joints at zero) departs most from the mean of
  the others'.
- y (across the palm): the largest family of parallel joint axes on the other fingers (flexion axes
  are parallel within a finger and across fingers; a finger has at most one abduction joint); x (towards
  the fingers): the mean direction from each finger's first to its second flexion joint (to the tip if
  it has one), made normal to y, so a curled zero pose does not tilt it; z = x cross y (palm front).
  The sign of y is chosen so that flexion joints go further towards the palm front than away from it
  (the range side: fingers flex far and hyperextend little); where every range is symmetric the thumb's
  side of the palm is the guess, marked UNDECIDED.
- the side: right if the thumb (the mean of its links' origins) lies on the -y side of the fingers' bases,
  else left; finger order:
  the other chains sorted along y from the thumb's side (index, middle, ring, little; absent ones last).
- a finger joint (mimic joints included) is flexion if its axis lies within 45 deg of y, else an
  abduction candidate; the candidate that moves the tip most purely along y (at the part-flexed pose,
  every joint at the middle of its range) follows abd, the others are held. Flexion joints from the palm
  follow mcp, pip, dip; with two, the distal one follows pip + dip, with one it follows mcp + pip + dip
  (the finger's combined flexion); with more than three the proximal extras are held. Sign: +1 if a
  positive robot angle turns the finger the way a positive human angle does (flexion: the sense of the
  rotation about y; abduction: the tip's motion along y).
- the thumb: its distal joints with axes parallel to the last one follow pip and dip (one: pip + dip),
  flexing where a positive angle moves the tip towards the centre of the fingers' bases (at the
  part-flexed pose; a motion mostly across that direction is a best guess). Of the joints before them
  (one per family of parallel axes, the most proximal) the first two drive mcp (the one that moves the
  tip more purely along y: opposition sweeps across the palm) and abd (the other); a lone one drives
  mcp if it moves the tip mostly along y, else abd. Signs: mcp by the tip's motion along y, abd by
  the whole tip motion, each against the human's (a match below MATCH_MIN: a best guess).
- an actuator (a non-mimic joint) takes the least-squares combination of what its joints follow: with
  joints theta_i = m_i q + o_i (itself m = 1, its URDF mimic joints their multiplier and offset) each
  following s_i * (a sum of human joints), q = sum(m_i s_i h_i) / sum(m_i^2) - sum(m_i o_i) / sum(m_i^2);
  one actuator may so drive a whole finger, or spread several (the first finger it moves owns it). An
  offset outside the actuator's range is moved to its nearest limit (a range that excludes 0: a resting
  human hand then puts the joint at that limit, and flexing moves it off).
  Actuators that move no finger are held at 0 (at the nearest limit if 0 is outside the range).
The human side of every comparison is the default human model of the robot's side.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from app.errors import ModelError
from app.hands.kinematics import feature_points
from app.hands.model import load_hand
from app.hands.profile import UNDECIDED, robot_search_path
from app.hands.sides import DEFAULT_HUMAN
from app.hands.urdf_tree import UrdfJoint, UrdfTree, load_tree
from app.hands.xmltext import rpy_from_matrix
from app.joints import FINGERS, JOINT_NAMES, joint_index

STEP = 1e-4  # finite-difference step of a joint [rad]
PARALLEL = 0.95  # |cos| above which two joint axes are one family
FLEXION_COS = np.cos(np.radians(45.0))  # a flexion axis lies within 45 deg of y
MATCH_MIN = 0.3  # |cos| of a thumb joint's tip motion with the human's below which its role is a guess


@dataclass(frozen=True)
class JointRole:
    """What one movable chain joint follows: theta = sign * sum(human joints), or nothing (held)."""

    finger: str
    joint: str
    humans: tuple[str, ...]  # empty: held
    sign: int
    why: str
    limits: tuple[float, float] | None  # [rad] (None: continuous)
    guessed: bool = False


@dataclass(frozen=True)
class JointDecision:
    """One command joint: its source coefficients over human joints (empty: held at `hold` [rad])."""

    finger: str
    joint: str
    source: dict[str, float]
    offset: float  # [rad]
    hold: float  # [rad]
    limits: tuple[float, float] | None
    why: str
    guessed: bool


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
    roles: list[JointRole] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)  # palm-level best guesses

    @property
    def guesses(self) -> list[str]:
        """Every best guess: palm-level notes, then joints."""
        return self.notes + [f"{d.joint}: {d.why}" for d in self.decisions if d.guessed]

    def toml(self, folder: Path) -> str:
        """The profile text; the URDF path is relative to a robot search folder or to `folder`."""
        urdf = _relative_urdf(self.urdf, folder)
        rpy = [round(float(v), 4) for v in np.degrees(rpy_from_matrix(self.R_link_palm))]
        held = [d for d in self.decisions if not d.source]
        lines = [
            f"# Imported by `handmap robots import` from {self.urdf.name}; `handmap robots check` tests it.",
            f'# "{UNDECIDED}" comments mark best guesses the geometry could not settle: check those first.',
            *(f"# {UNDECIDED} (best guess): {note}" for note in self.notes),
            f'name = "{self.name}"',
            f'description = "{self.name}, imported from {self.urdf.name}"',
            f'{"mjcf" if self.urdf.suffix == ".xml" else "urdf"} = "{urdf}"',
            f'palm_link = "{self.palm}"',
            f"palm_rpy_deg = {rpy}",
            f'side = "{self.side}"',
            "command_order = [" + ", ".join(f'"{j}"' for j in self.command_order) + "]",
            "hold_deg = {" + ", ".join(f' "{d.joint}" = {round(float(np.degrees(d.hold)), 4)}' for d in held) + " }",
            "",
            "[finger]",
        ]
        lines += [f'{f} = "absent"' for f in FINGERS if f not in self.chains]
        for finger in FINGERS:
            if finger in self.chains:
                end, points = self.chains[finger]
                lines += ["", f"[finger.{finger}]", f'chain = "{end}"', f"points = [{', '.join(map(_point, points))}]"]
        for d in self.decisions:
            if d.source:
                terms = ", ".join(f"{h} = {c}" for h, c in d.source.items())
                mark = f"{UNDECIDED} (best guess): " if d.guessed else ""
                lines += ["", f'[joint."{d.joint}"]  # {mark}{d.why}', f"source = {{ {terms} }}"]
                if d.offset:
                    lines.append(f"offset_deg = {round(float(np.degrees(d.offset)), 4)}")
        return "\n".join(lines) + "\n"

    def table(self) -> str:
        """The decisions as a text table, one row per movable joint on a finger chain, then the held rest."""
        rows = [("joint", "human joint", "sign", "range [deg]", "why")]
        for r in self.roles:
            rows.append((r.joint, "+".join(r.humans) or "held", f"{r.sign:+d}" if r.humans else "-",
                         _range(r.limits), ("GUESS: " if r.guessed else "") + r.why))  # fmt: skip
        on_chains = {r.joint for r in self.roles}
        rows += [(d.joint, "held", "-", _range(d.limits), d.why) for d in self.decisions if d.joint not in on_chains]
        widths = [max(len(r[c]) for r in rows) for c in range(4)]
        head = [f"palm: {self.palm}   side: {self.side}   urdf: {self.urdf}"]
        head += [f"{f}: chain to {self.chains[f][0]}" if f in self.chains else f"{f}: absent" for f in FINGERS]
        body = ["  ".join([*(v.ljust(w) for v, w in zip(r[:4], widths, strict=True)), r[4]]) for r in rows]
        return "\n".join(head + body)


def _range(limits: tuple[float, float] | None) -> str:
    return "continuous" if limits is None else f"{np.degrees(limits[0]):.0f}..{np.degrees(limits[1]):.0f}"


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


class _Hand:
    """A URDF's kinematics below its palm link: link poses and joint axes for joint values by name."""

    def __init__(self, tree: UrdfTree, palm: str) -> None:
        self.tree, self.palm = tree, palm
        self.own = [j.name for j in tree.joints.values() if j.movable and j.mimic is None]

    def values(self, own: dict[str, float]) -> dict[str, float]:
        """Every movable joint's value from the non-mimic ones' (mimic joints follow their leaders)."""
        out = {}
        for joint in self.tree.joints.values():
            if joint.movable:
                leader, multiplier, offset = self.tree.leader(joint.name)
                out[joint.name] = multiplier * own.get(leader, 0.0) + offset
        return out

    def poses(self, values: dict[str, float]) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
        """(4x4 pose of every link below the palm, unit axis of every joint below it), in the palm link frame."""
        poses, axes = {self.palm: np.eye(4)}, {}
        todo = [self.palm]
        while todo:
            link = todo.pop()
            for joint in self.tree.children(link):
                T = np.eye(4)
                T[:3, :3], T[:3, 3] = joint.R_origin, joint.p_origin
                T = poses[link] @ T
                axes[joint.name] = T[:3, :3] @ joint.axis
                if joint.movable:
                    T[:3, :3] = T[:3, :3] @ _axis_rotation(joint.axis, values[joint.name])
                poses[joint.child] = T
                todo.append(joint.child)
        return poses, axes

    def tip_motion(self, values: dict[str, float], joint: str, leaf: str) -> np.ndarray:
        """(3,) velocity of `leaf`'s origin per radian of `joint` alone (no mimic follows it) [m/rad]."""
        base = self.poses(values)[0][leaf][:3, 3]
        stepped = dict(values)
        stepped[joint] += STEP
        return (self.poses(stepped)[0][leaf][:3, 3] - base) / STEP


def _axis_rotation(axis: np.ndarray, angle: float) -> np.ndarray:
    K = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + np.sin(angle) * K + (1 - np.cos(angle)) * K @ K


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


def _cos(a: np.ndarray, b: np.ndarray) -> float:
    return float(_unit(a) @ _unit(b))


def _families(axes: list[np.ndarray]) -> list[list[int]]:
    """Indices of axes grouped into families of parallel (or antiparallel) axes, largest first."""
    out: list[list[int]] = []
    for i, a in enumerate(axes):
        for family in out:
            if abs(float(axes[family[0]] @ a)) > PARALLEL:
                family.append(i)
                break
        else:
            out.append([i])
    return sorted(out, key=len, reverse=True)


@dataclass(frozen=True)
class _Human:
    """The default human hand of one side: tip motions per joint at the part-flexed pose, (20, 3) [m/rad],
    and per flexion joint +1 if a positive angle curls the tip towards the palm front at the flat pose
    (else -1; 0 for abd), (20,)."""

    motion: np.ndarray
    curl: np.ndarray
    limits: np.ndarray  # (20, 2) [rad]


def _human(side: str) -> _Human:
    hand = load_hand(DEFAULT_HUMAN[side])
    motion, curl = np.zeros((20, 3)), np.zeros(20)
    for theta, out in ((hand.limits.mean(axis=1), motion), (np.zeros(20), None)):
        base = feature_points(hand, theta)
        for j in range(20):
            t = theta.copy()
            t[j] += STEP
            v = (feature_points(hand, t) - base)[5 + 5 * (j // 4)] / STEP
            if out is not None:
                out[j] = v
            elif j % 4:  # +1: a positive angle curls the tip towards the palm front (+z)
                curl[j] = np.sign(v[2])
    return _Human(motion, curl, hand.limits)


def import_urdf(urdf: Path, name: str | None = None) -> ImportedProfile:
    """Decide a profile for the hand in `urdf` (a URDF, or an MJCF .xml); raises ModelError (one line)
    for what cannot be driven."""
    tree = load_tree(urdf)
    leaves = _finger_leaves(tree)
    if len(leaves) < 2:
        raise ModelError(f"{urdf}: found {len(leaves)} finger chain(s); a hand needs at least two movable chains")
    if len(leaves) > 5:
        raise ModelError(f"{urdf}: found {len(leaves)} finger chains; a profile drives at most five")
    palm = _deepest_common_ancestor(tree, leaves)
    hand = _Hand(tree, palm)
    chains = {leaf: [j for j in tree.path_joints(palm, leaf) or [] if j.movable] for leaf in leaves}
    zero = hand.values({})
    flexed = hand.values({n: float(np.mean(tree.joints[n].limits or (0.0, 0.0))) for n in hand.own})
    zero_poses, zero_axes = hand.poses(zero)
    pos = {link: T[:3, 3] for link, T in zero_poses.items()}
    base = {leaf: pos[chains[leaf][0].child] if chains[leaf] else pos[palm] for leaf in leaves}
    direction = {leaf: _unit(pos[leaf] - base[leaf]) for leaf in leaves}

    def departure(leaf: str) -> float:
        others = _unit(np.sum([direction[o] for o in leaves if o != leaf], axis=0))
        return float(np.arccos(np.clip(direction[leaf] @ others, -1.0, 1.0)))

    thumb = max(leaves, key=departure)
    fingers = [leaf for leaf in leaves if leaf != thumb]
    thumb_mean = np.mean([pos[j.child] for j in chains[thumb]] + [pos[thumb]], axis=0)
    R, notes = _palm_frame(fingers, chains, pos, zero_axes, thumb_mean)
    y = R[:, 1]
    side = "right" if thumb_mean @ y < np.mean([base[leaf] @ y for leaf in fingers]) else "left"
    fingers.sort(key=lambda leaf: float(base[leaf] @ y) * (1.0 if side == "right" else -1.0))
    names = {thumb: "thumb"} | dict(zip(fingers, FINGERS[1:], strict=False))
    human = _human(side)
    result = ImportedProfile(urdf.resolve(), name or tree.path.stem, palm, side, R, list(hand.own), notes=notes)
    flexed_pos = {link: R.T @ T[:3, 3] for link, T in hand.poses(flexed)[0].items()}
    centre = np.mean([flexed_pos[chains[leaf][0].child] for leaf in fingers], axis=0)
    for leaf in [thumb, *fingers]:
        finger = names[leaf]
        axes = [R.T @ zero_axes[j.name] for j in chains[leaf]]
        motions = [R.T @ hand.tip_motion(flexed, j.name, leaf) for j in chains[leaf]]
        if finger == "thumb":
            roles = _thumb_roles(chains[leaf], axes, motions, human, _unit(centre - flexed_pos[leaf]))
        else:
            roles = _finger_roles(finger, chains[leaf], axes, motions, human)
        result.roles += roles
        result.chains[finger] = (leaf, _points(chains[leaf], roles, leaf))
    result.decisions = _actuators(tree, hand.own, result.roles)
    return result


def _palm_frame(
    fingers: list[str],
    chains: dict[str, list[UrdfJoint]],
    pos: dict[str, np.ndarray],
    axes: dict[str, np.ndarray],
    thumb: np.ndarray,
) -> tuple[np.ndarray, list[str]]:
    """(R_link_palm (3, 3): handmap's palm axes x, y, z as columns in the palm link frame, best-guess notes)."""
    joints = [j for leaf in fingers for j in chains[leaf]]
    families = _families([axes[j.name] for j in joints])
    if len(families) > 1 and len(families[0]) == len(families[1]):  # a tie: the family across the bases
        across = _unit(pos[chains[fingers[-1]][0].child] - pos[chains[fingers[0]][0].child])
        families[:2] = sorted(families[:2], key=lambda f: -abs(float(axes[joints[f[0]].name] @ across)))
    ref = axes[joints[families[0][0]].name]
    y = _unit(np.sum([axes[joints[i].name] * np.sign(axes[joints[i].name] @ ref) for i in families[0]], axis=0))
    x = np.zeros(3)
    for leaf in fingers:
        flex = [j for j in chains[leaf] if abs(float(axes[j.name] @ y)) >= FLEXION_COS]
        start = pos[flex[0].child] if flex else pos[chains[leaf][0].child]
        end = pos[flex[1].child] if len(flex) > 1 else pos[leaf]
        x += _unit(end - start)
    x = _unit(x - (x @ y) * y)
    # a flexion joint goes further towards the palm front: positive angles turn the tip to +z iff a.y < 0
    vote = sum(
        -np.sign(axes[j.name] @ y) * sum(j.limits)
        for j in joints
        if j.limits is not None and abs(float(axes[j.name] @ y)) >= FLEXION_COS
    )
    notes = []
    if abs(vote) < np.radians(5.0):  # symmetric ranges: the thumb sits on the palm's front
        centre = np.mean([pos[chains[leaf][0].child] for leaf in fingers], axis=0)
        vote = float((thumb - centre) @ np.cross(x, y))
        notes.append("palm front: the flexion ranges are symmetric, so the palm front was taken as the thumb's side")
    if vote < 0:
        y = -y
    return np.column_stack([x, y, np.cross(x, y)]), notes


def _finger_roles(
    finger: str, joints: list[UrdfJoint], axes: list[np.ndarray], motions: list[np.ndarray], human: _Human
) -> list[JointRole]:
    """Roles of a finger's movable chain joints (proximal first); axes, motions in the palm frame."""
    flex = [i for i, a in enumerate(axes) if abs(a[1]) >= FLEXION_COS]
    candidates = [i for i in range(len(joints)) if i not in flex]
    purity = {i: abs(motions[i][1]) / max(float(np.linalg.norm(motions[i])), 1e-15) for i in candidates}
    abd = max(candidates, key=lambda i: (purity[i], abs(motions[i][1])), default=None)
    groups = {3: ("mcp", "pip", "dip"), 2: ("mcp", "pip+dip"), 1: ("mcp+pip+dip",)}[min(len(flex), 3)] if flex else ()
    driven = dict(zip(flex[-3:], groups, strict=True))
    out = []
    for i, joint in enumerate(joints):
        if i == abd:
            h = human.motion[joint_index(f"{finger}_abd")]
            sign = int(np.sign(motions[i][1] * h[1])) or 1
            guessed = purity[i] < MATCH_MIN
            why = f"moves the tip across the palm ({purity[i]:.2f} of its motion along y)"
            out.append(JointRole(finger, joint.name, (f"{finger}_abd",), sign, why, joint.limits, guessed))
        elif i in driven:
            humans = tuple(f"{finger}_{r}" for r in driven[i].split("+"))
            turn = -int(np.sign(axes[i][1]))  # +1: a positive angle curls the tip towards the palm front
            sign = turn * int(human.curl[joint_index(humans[0])])
            range_side = "" if joint.limits is None else f", range {_range(joint.limits)}"
            why = f"axis across the palm; positive {'curls' if turn > 0 else 'opens'} the finger{range_side}"
            out.append(JointRole(finger, joint.name, humans, sign, why, joint.limits))
        else:
            why = "a second abduction joint" if i in candidates else "a flexion joint proximal to mcp, pip, dip"
            out.append(JointRole(finger, joint.name, (), 0, f"held: {why}", joint.limits))
    return out


def _thumb_roles(
    joints: list[UrdfJoint],
    axes: list[np.ndarray],
    motions: list[np.ndarray],
    human: _Human,
    towards: np.ndarray,
) -> list[JointRole]:
    """Roles of the thumb's movable chain joints: distal flexion by parallel axes, the rest by tip motion."""
    n = len(joints)
    distal = [n - 1]
    while distal[0] > 0 and abs(float(axes[distal[0] - 1] @ axes[n - 1])) > PARALLEL:
        distal.insert(0, distal[0] - 1)
    flexion = {distal[0]: ("pip", "dip")} if len(distal) == 1 else {distal[-2]: ("pip",), distal[-1]: ("dip",)}
    proximal: list[int] = []  # one joint per family of parallel axes, the most proximal
    for i in range(distal[-1] if len(distal) == 1 else distal[-2]):
        if i not in flexion and not any(abs(float(axes[i] @ axes[k])) > PARALLEL for k in proximal):
            proximal.append(i)
    purity = {i: abs(motions[i][1]) / max(float(np.linalg.norm(motions[i])), 1e-15) for i in proximal}
    by_purity = sorted(proximal[:2], key=lambda i: -purity[i])  # the first two: opposition sweeps across the palm
    if len(by_purity) == 1:
        sweep = {by_purity[0]: "mcp" if purity[by_purity[0]] >= 0.5 else "abd"}
    else:
        sweep = dict(zip(by_purity, ("mcp", "abd"), strict=False))
    out = []
    for i, joint in enumerate(joints):
        if i in sweep:
            h = human.motion[joint_index(f"thumb_{sweep[i]}")]
            match = _cos(motions[i], h)
            if sweep[i] == "mcp":  # along y: the sweep across the palm
                c, why = motions[i][1] * h[1], f"moves the tip across the palm ({purity[i]:.2f} of its motion along y)"
            else:  # out of the palm and across it at once: the whole direction
                c, why = match, f"moves the tip out of the palm (cos {match:+.2f} with the human's)"
            guessed = abs(match) < MATCH_MIN and sweep[i] == "abd"
            sign = int(np.sign(c)) or 1
            out.append(JointRole("thumb", joint.name, (f"thumb_{sweep[i]}",), sign, why, joint.limits, guessed))
        elif i in flexion:
            humans = tuple(f"thumb_{r}" for r in flexion[i])
            out.append(replace(_flexion_sign(joint, motions[i], towards, human, humans[0]), humans=humans))
        else:
            parallel = any(abs(float(axes[i] @ axes[k])) > PARALLEL for k in [*sweep, *flexion])
            why = "held: parallel to a driven joint" if parallel else "held: a third joint before the flexion ones"
            out.append(JointRole("thumb", joint.name, (), 0, why, joint.limits))
    return out


def _flexion_sign(joint: UrdfJoint, motion: np.ndarray, towards: np.ndarray, human: _Human, h: str) -> JointRole:
    """A thumb flexion joint: positive flexes it if a positive angle moves the tip towards the palm
    (`towards`: the unit vector from the tip to the centre of the fingers' bases); a motion mostly
    across that direction is a guess."""
    approach = float(motion @ towards) / max(float(np.linalg.norm(motion)), 1e-15)
    human_side = int(np.sign(sum(human.limits[joint_index(h)])))  # the side the human's flexion goes further
    sign = (int(np.sign(approach)) or 1) * human_side
    what = "towards the palm" if approach > 0 else "away from the palm"
    why = f"distal, axis parallel to the last joint's; positive moves the tip {what}, range {_range(joint.limits)}"
    return JointRole("thumb", joint.name, (), sign, why, joint.limits, abs(approach) < MATCH_MIN)


def _actuators(tree: UrdfTree, own: list[str], roles: list[JointRole]) -> list[JointDecision]:
    """Each command joint's least-squares source over what its chain joints follow (or its hold)."""
    out = []
    for name in own:
        terms: dict[str, float] = {}
        mm, mo, fingers, whys, guessed = 0.0, 0.0, [], [], False
        for role in roles:
            leader, m, o = tree.leader(role.joint)
            if leader != name or not role.humans or m == 0:
                continue
            mm, mo = mm + m * m, mo + m * o
            for h in role.humans:
                terms[h] = terms.get(h, 0.0) + m * role.sign
            fingers.append(role.finger)
            whys.append(role.why if role.joint == name else f"{role.joint} (x{m:g}) follows {'+'.join(role.humans)}")
            guessed |= role.guessed
        limits = tree.joints[name].limits
        if not terms:
            hold = 0.0 if limits is None else float(np.clip(0.0, *limits))
            out.append(JointDecision("-", name, {}, 0.0, hold, limits, "held: moves no finger chain", False))
            continue
        source = {h: round(c / mm, 4) for h, c in sorted(terms.items(), key=lambda t: JOINT_NAMES.index(t[0]))}
        offset = -mo / mm if limits is None else float(np.clip(-mo / mm, *limits))  # a range excluding 0
        out.append(JointDecision(fingers[0], name, source, offset, 0.0, limits, "; ".join(whys), guessed))
    return out


def _points(joints: list[UrdfJoint], roles: list[JointRole], leaf: str) -> list[str | dict[str, object]]:
    """Feature points base, MCP, PIP, DIP, tip: the child links of the joints that follow those human
    joints (base and MCP: of abd and mcp, proximal first), points no joint follows spaced evenly towards the tip."""
    order = [j.child for j in joints]
    link: dict[str, str] = {}
    for joint, role in zip(joints, roles, strict=True):
        if role.humans:
            link.setdefault(role.humans[0].rsplit("_", 1)[1], joint.child)
    first = sorted((link[r] for r in ("abd", "mcp") if r in link), key=order.index)
    if len(first) == 2:
        link["abd"], link["mcp"] = first
    known: list[str | None] = [link.get(r) for r in ("abd", "mcp", "pip", "dip")]
    known[0] = known[0] or (joints[0].parent if joints else leaf)
    points: list[str | dict[str, object]] = []
    for i, name in enumerate(known):
        if name is None:
            continue
        points.append(name)
        missing = next((k for k, later in enumerate(known[i + 1 :]) if later is not None), len(known) - i - 1)
        points += [{"between": [name, leaf], "fraction": round(k / (missing + 1), 4)} for k in range(1, missing + 1)]
    return [*points, leaf]
