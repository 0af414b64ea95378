"""Robot profiles: how a real robot hand, given as a URDF, is driven from the 20 human joints.

One TOML file per robot, `hand_models/<name>/profile.toml` (written by hand or by `handmap robots
import`). Angles in the file are in degrees, lengths come from the URDF (metres). A complete example
(the Allegro hand, abridged to one finger of each kind):

    name = "allegro_hand"
    description = "Wonik Allegro Hand v4, right"
    urdf = "allegro_hand/allegro_hand_right.urdf"  # relative to this file, else on the robot search path
                                   # (an MJCF hand: mjcf = "hand.xml" instead)
    palm_link = "base_link"        # feature points are given in this link's frame ...
    palm_rpy_deg = [0, -90, 180]   # ... turned by this rotation (roll, pitch, yaw of handmap's palm
                                   # frame in the palm link: x towards the fingers, y across the palm
                                   # from the index to the little finger, z out of the palm's front;
                                   # on a left hand y runs from the little finger to the index)
    side = "right"                 # or "left": a glove of the same side drives it (app/hands/sides.py)
    command_order = ["joint_0.0", "joint_1.0", ...]  # every movable, non-mimic URDF joint, once
    hold_deg = { }                 # joints held at a fixed value [deg], e.g. { WRJ1 = 0.0 }

    [finger]
    little = "absent"              # no robot finger for the human little finger

    [finger.index]
    chain = "link_3.0_tip"         # the chain runs from palm_link down to this link
    # feature points base, MCP, PIP, DIP, tip: a link's origin, or a point a fraction along two links
    points = ["link_0.0", "link_1.0", "link_2.0", "link_3.0", "link_3.0_tip"]
    # e.g. { between = ["link_2.0", "link_3.0"], fraction = 0.5 }

    [joint."joint_1.0"]            # one table per driven joint
    source = { index_mcp = -1.0 }  # theta_r = clip(k * sum(c * theta_h) + b) within the URDF limits
    offset_deg = 0.0               # b (default 0)
    k_bounds = [0.5, 1.5]          # bounds of k (default [0.5, 1.5])

A real hand's bus (motor IDs, zero offsets, directions, baud rate, gains) goes in an optional
`[driver]` section: app/hands/driver_section.py.

Every command joint is either driven (`[joint.NAME]`) or held (`hold_deg`). URDF `<mimic>` joints take
no command and no k: they follow their leader (after its clip). A driven joint belongs to the first
finger (thumb, index, middle, ring, little) whose chain it moves; a later finger's chain it moves too
(through a mimic joint: one actuator spreading several fingers) reads it as that first finger set it,
so the mapping problem still splits per finger. A value that starts with "UNDECIDED"
(left by the importer) is refused with its key until a person replaces it.

An MJCF hand (`mjcf = "hand.xml"`, MuJoCo Menagerie layout) is read through MuJoCo's compiled model
(app/hands/mjcf_tree.py: bodies as links, hinges as joints, joint equality couplings as mimic joints),
and the simulated robot then runs that MJCF itself, with its own actuators and gains.

The URDF is never copied into the repository: a relative `urdf` is looked up beside the profile,
then in each folder of `$HANDMAP_ROBOTS` (colon-separated), then in `../shared/robots` seen from the
current directory (where a checkout run from its own folder has it; an installed package has no
checkout beside it).
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any, Literal

import msgspec
import numpy as np

from app.errors import ModelError
from app.hands.driver_section import DriverSection, parse_driver
from app.hands.model import MODELS_DIR, RENAMED, SIDES, HandModel, available_models, load_hand, read_toml, rotation_rpy
from app.hands.urdf_tree import UrdfTree, load_tree
from app.joints import FINGERS, JOINT_NAMES, N_JOINTS, joint_index
from app.paths import output_dir
from app.schema import Finite, decode_table

PROFILE_FILE = "profile.toml"
ROBOTS_ENV = "HANDMAP_ROBOTS"
SHARED_ROBOTS = Path("..", "shared", "robots")  # seen from the current directory
POINTS = ("base", "mcp", "pip", "dip", "tip")  # the five feature points of a finger
UNDECIDED = "UNDECIDED"
DEFAULT_K_BOUNDS = (0.5, 1.5)

# what would have worked, in the schema (an annotation holds no f-string: they are evaluated from text) and errors
_POINT = 'a link of the chain or { between = ["a", "b"], fraction = 0.5 }'
_POINTS = f"{len(POINTS)} points ({', '.join(POINTS)})"
_SOURCE = f"a table of human joints and signed coefficients, e.g. {{ {JOINT_NAMES[5]} = -1.0 }}"
_K_BOUNDS = f"[lo, hi] with lo < hi, e.g. {list(DEFAULT_K_BOUNDS)}"
_FINGERS = f'one entry per finger {", ".join(FINGERS)} (a table or "absent")'


class _Between(msgspec.Struct, forbid_unknown_fields=True):
    """A feature point a fraction along two links of the chain."""

    between: Annotated[list[str], msgspec.Meta(description="two links of the chain")]
    fraction: Finite


class _FingerTable(msgspec.Struct, forbid_unknown_fields=True):
    """A `[finger.NAME]` table: the chain and its five feature points."""

    chain: str
    points: Annotated[
        list[Annotated[str | _Between, msgspec.Meta(description=_POINT)]],
        msgspec.Meta(description=_POINTS),
    ]


class _JointTable(msgspec.Struct, forbid_unknown_fields=True):
    """A `[joint."NAME"]` table: a driven joint."""

    source: Annotated[
        dict[str, Finite],
        msgspec.Meta(description=_SOURCE),
    ]
    offset_deg: Annotated[Finite, msgspec.Meta(description="a finite number of degrees")] = 0.0
    k_bounds: Annotated[tuple[Finite, Finite], msgspec.Meta(description=_K_BOUNDS)] = DEFAULT_K_BOUNDS


class _ProfileFile(msgspec.Struct, forbid_unknown_fields=True):
    """A profile.toml (module docstring); side and the lengths of lists are checked with their own words."""

    name: str
    description: str
    palm_link: str
    side: str
    command_order: Annotated[list[str], msgspec.Meta(description="a list of joint names")]
    finger: Annotated[
        dict[str, Annotated[_FingerTable | Literal["absent"], msgspec.Meta(description='a table, or "absent"')]],
        msgspec.Meta(description=_FINGERS),
    ]
    urdf: str | None = None
    mjcf: str | None = None
    palm_rpy_deg: Annotated[list[Finite], msgspec.Meta(description="3 finite numbers [roll, pitch, yaw]")] = (
        msgspec.field(default_factory=lambda: [0.0, 0.0, 0.0])
    )
    hold_deg: Annotated[dict[str, Finite], msgspec.Meta(description="a table { joint = degrees }")] = {}
    joint: Annotated[dict[str, _JointTable], msgspec.Meta(description='tables [joint."NAME"]')] = {}
    driver: dict[str, Any] | None = None  # decoded by parse_driver (app/hands/driver_section.py)


@dataclass(frozen=True)
class FeaturePoint:
    """(1 - fraction) * origin(link_a) + fraction * origin(link_b); a link frame has link_a == link_b."""

    link_a: str
    link_b: str
    fraction: float


@dataclass(frozen=True)
class FingerChain:
    """The robot chain a human finger drives: palm_link down to `end`; points: (5,) base, MCP, PIP, DIP, tip."""

    name: str
    end: str
    points: tuple[FeaturePoint, ...]


@dataclass(frozen=True, eq=False)
class DrivenJoint:
    """A robot joint set from the glove: theta_r = clip(k * source @ theta_h + offset, limits).

    source: (20,) coefficients over the canonical human joints; offset [rad]; k_bounds (lo, hi);
    limits (lo, hi) [rad] from the URDF (infinite for a continuous joint); finger: the first chain it moves.
    """

    name: str
    source: np.ndarray
    offset: float
    k_bounds: tuple[float, float]
    limits: tuple[float, float]
    finger: str


@dataclass(frozen=True, eq=False)
class RobotProfile:
    """A validated robot profile. fingers[f] is None where the robot has no finger for FINGERS[f]."""

    name: str
    description: str
    path: Path
    tree: UrdfTree
    palm_link: str
    R_link_palm: np.ndarray  # (3, 3) handmap's palm frame axes in the palm link frame
    side: str
    command_order: tuple[str, ...]
    hold: dict[str, float]  # [rad]
    fingers: tuple[FingerChain | None, ...]
    joints: dict[str, DrivenJoint]
    driver: DriverSection | None = None  # the real hand's bus (app/hands/driver_section.py), None: none given

    @property
    def present(self) -> np.ndarray:
        """(5,) bool: which human fingers have a robot chain."""
        return np.array([f is not None for f in self.fingers])

    def command_index(self, joint: str) -> int:
        """Position of a robot joint in the command vector; raises ModelError naming the valid ones."""
        try:
            return self.command_order.index(joint)
        except ValueError:
            valid = ", ".join(self.command_order)
            raise ModelError(f"{self.path}: no command joint {joint!r}; valid: {valid}") from None

    def urdf_joint_values(self, q: np.ndarray) -> dict[str, float]:
        """Every movable URDF joint's value [rad], mimic joints included, from q: (n_command,) [rad]."""
        values = {}
        for joint in self.tree.joints.values():
            if joint.movable:
                leader, multiplier, offset = self.tree.leader(joint.name)
                values[joint.name] = multiplier * float(q[self.command_index(leader)]) + offset
        return values

    def source_matrix(self) -> np.ndarray:
        """(n_command, 20): row j maps the human angles onto command joint j (zero for held joints)."""
        S = np.zeros((len(self.command_order), N_JOINTS))
        for j, name in enumerate(self.command_order):
            if name in self.joints:
                S[j] = self.joints[name].source
        return S


def robot_search_path() -> list[Path]:
    """Folders where a relative `urdf` is looked up after the profile's own folder, in order."""
    env = [Path(p) for p in os.environ.get(ROBOTS_ENV, "").split(":") if p]
    return [*env, Path.cwd() / SHARED_ROBOTS]


def _model_folders() -> list[Path]:
    """Where hand model folders are found by name: the shipped `hand_models/`, then the folder that
    `handmap robots import` writes into by default (the user cache for an installed package)."""
    return list(dict.fromkeys((MODELS_DIR, output_dir("hand_models"))))


def model_folder(name: str) -> Path:
    """The first folder `name` (an old name of RENAMED: today's) in _model_folders() that holds a hand.toml or
    profile.toml (else the shipped one)."""
    name = RENAMED.get(name, name)
    for base in _model_folders():
        if (base / name / "hand.toml").is_file() or (base / name / PROFILE_FILE).is_file():
            return base / name
    return MODELS_DIR / name


def _looked_in(name_or_path: str | Path, files: str) -> str:
    """'looked for FILES in A': the folder a path names, else every folder where a name is looked up."""
    path = Path(name_or_path)
    folders = [path] if path.is_dir() else [base / str(name_or_path) for base in _model_folders()]
    return f"looked for {files} in {' and '.join(map(str, folders))}"


def available_profiles() -> list[str]:
    """Names of the hand model folders that hold a profile.toml (shipped or imported)."""
    return sorted({p.parent.name for base in _model_folders() for p in base.glob(f"*/{PROFILE_FILE}")})


def load_profile(name_or_path: str | Path) -> RobotProfile:
    """Load a profile by folder name (`allegro_hand`: shipped, or where `handmap robots import` writes by
    default), folder path or profile.toml path; raises ModelError."""
    path = Path(name_or_path)
    if path.suffix != ".toml":
        path = (path if path.is_dir() else model_folder(str(name_or_path))) / PROFILE_FILE
        if not path.is_file():
            raise ModelError(
                f"no robot profile {str(name_or_path)!r} ({_looked_in(name_or_path, PROFILE_FILE)}); available: "
                f"{', '.join(available_profiles()) or 'none'}"
            )
    return parse_profile(read_toml(path), path)


def load_robot(name_or_path: str | Path) -> HandModel | RobotProfile:
    """A robot hand by folder name or path: its D-H model (hand.toml, the fast path) where it has one,
    else its robot profile (profile.toml); raises ModelError naming both kinds that exist."""
    path = Path(name_or_path)
    folder = path if path.is_dir() else model_folder(str(name_or_path))
    if path.name == PROFILE_FILE or (path.suffix != ".toml" and not (folder / "hand.toml").is_file()):
        if path.name == PROFILE_FILE or (folder / PROFILE_FILE).is_file():
            return load_profile(name_or_path)
        raise ModelError(
            f"no robot hand {str(name_or_path)!r} ({_looked_in(name_or_path, f'hand.toml and {PROFILE_FILE}')}); "
            f"D-H models: {', '.join(available_models())}; robot profiles: {', '.join(available_profiles())}"
        )
    return load_hand(path / "hand.toml" if path.is_dir() else name_or_path)


def robot_joint_names(robot: HandModel | RobotProfile) -> tuple[str, ...]:
    """The joints of a robot's command vector, in order: the canonical 20 for a D-H model."""
    return JOINT_NAMES if isinstance(robot, HandModel) else robot.command_order


def _undecided(value: Any, key: str) -> tuple[str, str] | None:
    """(key, text) of the first UNDECIDED entry inside value, or None."""
    if isinstance(value, str):
        return (key, value) if value.startswith(UNDECIDED) else None
    items = value.items() if isinstance(value, dict) else enumerate(value) if isinstance(value, list) else []
    for k, v in items:
        found = _undecided(v, f"{key}.{k}" if isinstance(k, str) else f"{key}[{k}]")
        if found is not None:
            return found
    return None


def parse_profile(data: dict[str, Any], path: Path) -> RobotProfile:
    """Validate a parsed profile against its URDF; every error names the file and the key."""

    def fail(key: str, message: str) -> ModelError:
        return ModelError(f"{path}: {key}: {message}")

    for key, value in data.items():
        found = _undecided(value, key)
        if found is not None:
            raise fail(found[0], f"left undecided by the importer ({found[1]}): edit it before use")
    profile = decode_table(data, _ProfileFile, fail)
    tree = load_tree(_hand_file(profile, path, fail))
    if profile.palm_link not in tree.links:
        raise fail("palm_link", f"no link {profile.palm_link!r} in {tree.path}; links: {', '.join(tree.links)}")
    if profile.side not in SIDES:
        raise fail("side", f"{profile.side!r} is not one of {', '.join(SIDES)}")
    if len(profile.palm_rpy_deg) != 3:
        raise fail("palm_rpy_deg", f"expected 3 finite numbers [roll, pitch, yaw], got {profile.palm_rpy_deg!r}")
    command_order = _command_order(profile.command_order, tree, fail)
    fingers = _fingers(profile.finger, tree, profile.palm_link, fail)
    hold = profile.hold_deg
    for name in hold:
        if name not in command_order:
            raise fail(f"hold_deg.{name}", f"not a command joint; valid: {', '.join(command_order)}")
    chain_of = _chain_membership(tree, profile.palm_link, fingers)
    joints = {}
    for name, table in profile.joint.items():
        key = f"joint.{name}"
        if name not in command_order:
            leader = tree.joints[name].mimic if name in tree.joints else None
            hint = f"it mimics {leader[0]!r} in the URDF and follows it" if leader else "not a command joint"
            raise fail(key, f"{hint}; valid: {', '.join(command_order)}")
        if name in hold:
            raise fail(key, f"also held in hold_deg.{name}: a joint is either driven or held")
        joints[name] = _driven(name, table, tree, chain_of.get(name, []), lambda k, m, key=key: fail(f"{key}{k}", m))
    for name in command_order:
        if name not in joints and name not in hold:
            raise fail(f"joint.{name}", f"missing: drive it ([joint.{name}] with a source) or hold it (hold_deg)")
    return RobotProfile(
        name=profile.name,
        description=profile.description,
        path=path,
        tree=tree,
        palm_link=profile.palm_link,
        R_link_palm=rotation_rpy(*np.radians(profile.palm_rpy_deg)),
        side=profile.side,
        command_order=command_order,
        hold={name: float(np.radians(v)) for name, v in hold.items()},
        fingers=fingers,
        joints=joints,
        driver=None if profile.driver is None else parse_driver(profile.driver, command_order, fail),
    )


def _hand_file(profile: _ProfileFile, path: Path, fail: Any) -> Path:
    """The profile's hand file, `urdf` (a URDF) or `mjcf` (an MJCF .xml), found as the module docstring says."""
    given = [(key, name) for key, name in (("urdf", profile.urdf), ("mjcf", profile.mjcf)) if name is not None]
    if len(given) != 1:
        raise fail("urdf", 'give the hand\'s file once: urdf = "hand.urdf" or mjcf = "hand.xml"')
    key, name = given[0]
    if (key == "mjcf") != name.endswith(".xml"):
        raise fail(key, f"{name!r}: an MJCF file ends in .xml and goes under mjcf, a URDF under urdf")
    candidates = [path.parent / name] + [folder / name for folder in robot_search_path()]
    for candidate in candidates:
        if candidate.is_file():
            return candidate.resolve()
    raise fail(
        key,
        f"{name!r} not found; looked in {', '.join(str(c.parent) for c in candidates)} "
        f"(give a path relative to the profile, or add the folder holding it to ${ROBOTS_ENV})",
    )


def _command_order(value: list[str], tree: UrdfTree, fail: Any) -> tuple[str, ...]:
    actuated = [j.name for j in tree.joints.values() if j.movable and j.mimic is None]
    for name in value:
        joint = tree.joints.get(name)
        if joint is None or not joint.movable:
            raise fail("command_order", f"{name!r} is not a movable URDF joint; valid: {', '.join(actuated)}")
        if joint.mimic is not None:
            raise fail("command_order", f"{name!r} mimics {joint.mimic[0]!r} in the URDF: it takes no command")
        if value.count(name) > 1:
            raise fail("command_order", f"{name!r} is listed twice")
    missing = [name for name in actuated if name not in value]
    if missing:
        raise fail("command_order", f"every movable, non-mimic URDF joint must be listed; missing {missing}")
    return tuple(value)


def _fingers(
    value: Mapping[str, _FingerTable | str], tree: UrdfTree, palm: str, fail: Any
) -> tuple[FingerChain | None, ...]:
    if sorted(value) != sorted(FINGERS):
        raise fail("finger", f"expected {_FINGERS}, got {sorted(value)}")
    out: list[FingerChain | None] = []
    for finger in FINGERS:
        table, key = value[finger], f"finger.{finger}"
        if not isinstance(table, _FingerTable):  # "absent"
            out.append(None)
            continue
        path_joints = tree.path_joints(palm, table.chain) if table.chain in tree.links else None
        if not path_joints:
            raise fail(f"{key}.chain", f"{table.chain!r} is not a link below palm_link {palm!r}")
        on_chain = [palm, *(j.child for j in path_joints)]
        if len(table.points) != len(POINTS):
            raise fail(f"{key}.points", f"expected {_POINTS}")
        parsed = [_point(p, on_chain, lambda m, k=f"{key}.points[{i}]": fail(k, m)) for i, p in enumerate(table.points)]
        out.append(FingerChain(finger, table.chain, tuple(parsed)))
    return tuple(out)


def _point(value: str | _Between, on_chain: list[str], fail: Any) -> FeaturePoint:
    if isinstance(value, str):
        if value not in on_chain:
            raise fail(f"{value!r} is not a link of the chain ({', '.join(on_chain)})")
        return FeaturePoint(value, value, 0.0)
    links, fraction = value.between, value.fraction
    if not (len(links) == 2 and all(link in on_chain for link in links)):
        raise fail(f"between: expected two links of the chain ({', '.join(on_chain)}), got {links!r}")
    if not 0.0 <= fraction <= 1.0:
        raise fail(f"fraction: expected a number in [0, 1], got {fraction!r}")
    return FeaturePoint(links[0], links[1], fraction)


def _chain_membership(tree: UrdfTree, palm: str, fingers: tuple[FingerChain | None, ...]) -> dict[str, list[str]]:
    """Command joint -> the fingers whose chain it moves (itself or through a mimic joint)."""
    out: dict[str, list[str]] = {}
    for finger in fingers:
        if finger is None:
            continue
        for joint in tree.path_joints(palm, finger.end) or []:
            if joint.movable:
                leader = tree.leader(joint.name)[0]
                if finger.name not in out.setdefault(leader, []):
                    out[leader].append(finger.name)
    return out


def _driven(name: str, table: _JointTable, tree: UrdfTree, fingers: list[str], fail: Any) -> DrivenJoint:
    if not fingers:
        raise fail("", "no finger chain passes through it: hold it (hold_deg) instead")
    if not table.source:
        raise fail(".source", f"expected {_SOURCE}")
    source = np.zeros(N_JOINTS)
    for human, c in table.source.items():
        if human not in JOINT_NAMES:
            raise fail(f".source.{human}", f"unknown human joint; valid: {', '.join(JOINT_NAMES)}")
        if c == 0:
            raise fail(f".source.{human}", f"expected a nonzero coefficient, got {c!r}")
        source[joint_index(human)] = c
    lo, hi = table.k_bounds
    if not lo < hi:
        raise fail(".k_bounds", f"expected {_K_BOUNDS}, got {[lo, hi]!r}")
    limits = tree.joints[name].limits or (-np.inf, np.inf)
    return DrivenJoint(name, source, float(np.radians(table.offset_deg)), (lo, hi), limits, fingers[0])
