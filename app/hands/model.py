"""Hand model files (REFERENCE.md section 7): load and validate `hand_models/<name>/hand.toml`; left hands.

A hand.toml gives a right hand in the frames of REFERENCE.md section 2. A left hand is the mirror image of a right
one and its file says only that: `mirror_of = "<right model>"` (with its own name and description).
`mirrored` builds it: the reflection MIRROR across the palm's x-z plane (y, the index-to-little axis,
changes sign) turns every frame T of the right hand into MIRROR @ T @ diag(1, 1, -1), a proper
frame again whose z (joint) axis is the reflected axis turned over. In D-H terms every joint angle keeps
its value and sign (a positive abduction still moves a finger towards the little finger) and only the
twist alpha1 from the abduction to the flexion axis changes sign (-90 -> +90 deg); the bases become
R' = MIRROR R diag(1, 1, -1), p' = MIRROR p. So the same canonical angles give the mirror image:
points_left(theta) = MIRROR @ points_right(theta). The left palm frame: x distal, z palmar, y from the
little finger towards the index.
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from app.errors import ModelError
from app.joints import FINGERS, JOINTS
from app.paths import shipped

MODELS_DIR = shipped("hand_models")

_TOP_KEYS = {"name", "kind", "description", "source", "finger"}
_MIRROR_KEYS = {"name", "description", "mirror_of"}
_FINGER_KEYS = {"name", "base_xyz_mm", "base_rpy_deg", "a1_mm", "lengths_mm", "limits_deg"}
_KINDS = ("robot", "human")
SIDES = ("left", "right")
MIRROR = np.diag([1.0, -1.0, 1.0])  # reflection of the palm frame across its x-z (sagittal) plane
_FLIP_Z = np.diag([1.0, 1.0, -1.0])  # turns a reflected frame's z axis over: a proper frame again


@dataclass(frozen=True, eq=False)
class Finger:
    """One finger of the D-H family (REFERENCE.md section 2), in SI units.

    R_palm_base: (3, 3) rotation of the base frame {0} in the palm frame {P}.
    p_palm_base: (3,) origin of {0} in {P} [m].
    a1: abduction-to-flexion axis offset [m]; lengths: (L1, L2, L3) [m].
    limits: (4, 2) [lo, hi] per joint abd, mcp, pip, dip [rad].
    """

    name: str
    R_palm_base: np.ndarray
    p_palm_base: np.ndarray
    a1: float
    lengths: tuple[float, float, float]
    limits: np.ndarray


@dataclass(frozen=True, eq=False)
class HandModel:
    """A five-finger, 20-joint hand; `limits` is the robot's joint limits or the human's range of motion.

    side: "right", or "left" for the mirror image of a right model (module docstring);
    mirror_of: the name of the model this one mirrors (None for a model written out in full).
    """

    name: str
    kind: str
    description: str
    source: str
    fingers: tuple[Finger, ...]
    path: Path | None = None
    side: str = "right"
    mirror_of: str | None = None

    @property
    def limits(self) -> np.ndarray:
        """(20, 2) [lo, hi] per canonical joint [rad]."""
        return np.concatenate([f.limits for f in self.fingers])

    @property
    def twist(self) -> float:
        """sin(alpha1) of the twist from the abduction to the flexion axis: -1 right (-90 deg), +1 left."""
        return -1.0 if self.side == "right" else 1.0

    def base_maps(self) -> np.ndarray:
        """(5, 3, 3) per finger the map from a right finger's chain coordinates (alpha1 = -90 deg) into the
        palm frame: R_palm_base, times diag(1, 1, -1) on a left hand (a reflection, whose chain is the
        right one mirrored), so that the closed-form kinematics serve both sides unchanged."""
        flip = np.eye(3) if self.side == "right" else _FLIP_Z
        return np.array([f.R_palm_base @ flip for f in self.fingers])

    def params(self) -> np.ndarray:
        """(5, 16) packed kinematic parameters per finger: the base map (9, row-major; `base_maps`), p (3),
        a1, L1, L2, L3 [m]."""
        rows = zip(self.base_maps(), self.fingers, strict=True)
        return np.array([np.concatenate([A.ravel(), f.p_palm_base, [f.a1], f.lengths]) for A, f in rows])


def mirrored(hand: HandModel, name: str | None = None, description: str | None = None) -> HandModel:
    """The mirror image of `hand` across the palm's x-z plane (module docstring): a left hand from a right
    one and back; every joint keeps its limits. name, description: the new model's (default: derived)."""
    fingers = tuple(
        replace(f, R_palm_base=MIRROR @ f.R_palm_base @ _FLIP_Z, p_palm_base=MIRROR @ f.p_palm_base)
        for f in hand.fingers
    )
    side = "left" if hand.side == "right" else "right"
    return replace(
        hand,
        name=name or f"{hand.name} (mirrored)",
        description=description or f"{hand.description}, mirrored into a {side} hand",
        fingers=fingers,
        side=side,
        mirror_of=hand.name,
    )


def rotation_rpy(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """R = Rz(yaw) @ Ry(pitch) @ Rx(roll), angles in radians -> (3, 3) (URDF's rpy). In numpy, not
    scipy's Rotation: loading a model (the glove does) must not import scipy (tests/test_cli.py)."""
    cr, sr, cp, sp, cy, sy = np.cos(roll), np.sin(roll), np.cos(pitch), np.sin(pitch), np.cos(yaw), np.sin(yaw)
    Rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    Ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    Rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    return Rz @ Ry @ Rx


def available_models() -> list[str]:
    """Names of the hand model folders in `hand_models/`."""
    return sorted(p.parent.name for p in MODELS_DIR.glob("*/hand.toml"))


def load_hand(name_or_path: str | Path) -> HandModel:
    """Load a hand model by folder name (`seed_robot`) or by path to a hand.toml; raises ModelError."""
    path = Path(name_or_path)
    if path.suffix != ".toml":
        path = MODELS_DIR / str(name_or_path) / "hand.toml"
        if not path.is_file():
            raise ModelError(
                f"no hand model {str(name_or_path)!r} (looked for {path}); available: "
                f"{', '.join(available_models()) or 'none'}"
            )
    return parse_hand(read_toml(path), path)


def mirror_files() -> dict[str, str]:
    """Model name -> the model it mirrors, for every hand.toml in `hand_models/` that is a mirror file."""
    out = {}
    for path in MODELS_DIR.glob("*/hand.toml"):
        twin = read_toml(path).get("mirror_of")
        if isinstance(twin, str):
            out[path.parent.name] = twin
    return out


def read_toml(path: Path) -> dict[str, Any]:
    """The parsed TOML file at path; raises ModelError naming the file if it cannot be read or parsed."""
    try:
        return tomllib.loads(path.read_text())
    except OSError as e:
        raise ModelError(f"{path}: cannot read: {e.strerror}") from None
    except tomllib.TOMLDecodeError as e:
        raise ModelError(f"{path}: not valid TOML: {e}") from None


def parse_hand(data: dict[str, Any], path: Path) -> HandModel:
    """Validate the parsed TOML of a hand model; every error names the file and the key."""

    def fail(key: str, message: str) -> ModelError:
        return ModelError(f"{path}: {key}: {message}")

    if "mirror_of" in data:
        return _parse_mirror(data, path, fail)
    for key in data:
        if key not in _TOP_KEYS:
            raise fail(key, f"unknown key; valid keys: {', '.join(sorted(_TOP_KEYS))}")
    for key in ("name", "kind", "description", "source"):
        if not isinstance(data.get(key), str):
            raise fail(key, "missing or not a string")
    if data["kind"] not in _KINDS:
        raise fail("kind", f"{data['kind']!r} is not one of {', '.join(_KINDS)}")
    tables = data.get("finger")
    if tables is None:
        raise fail("finger", "missing: expected five [[finger]] tables")
    if isinstance(tables, dict):
        raise fail("finger", "expected five [[finger]] tables (double brackets), got one [finger] table")
    if not isinstance(tables, list):
        raise fail("finger", f"expected five [[finger]] tables, got {_kind(tables)}")
    for i, t in enumerate(tables):
        if not isinstance(t, dict):
            raise fail(f"finger[{i}]", f"expected a [[finger]] table, got {_kind(t)}")
    names = [t.get("name") for t in tables]
    if names != list(FINGERS):
        missing = [f for f in FINGERS if f not in names]
        detail = f"missing {', '.join(missing)}" if missing else f"got {names}"
        raise fail("finger", f"expected fingers {', '.join(FINGERS)} in this order; {detail}")
    fingers = tuple(_parse_finger(t, lambda k, m, n=t["name"]: fail(f"finger.{n}.{k}", m)) for t in tables)
    return HandModel(data["name"], data["kind"], data["description"], data["source"], fingers, path)


def _parse_mirror(data: dict[str, Any], path: Path, fail: Any) -> HandModel:
    """A mirror file: name, description and `mirror_of`, the right model (a sibling folder) it mirrors."""
    for key in data:
        if key not in _MIRROR_KEYS:
            raise fail(key, f"unknown key in a mirror file; valid keys: {', '.join(sorted(_MIRROR_KEYS))}")
    for key in sorted(_MIRROR_KEYS):
        if not isinstance(data.get(key), str):
            raise fail(key, "missing or not a string")
    twin_path = path.parent.parent / data["mirror_of"] / "hand.toml"
    if not twin_path.is_file() or twin_path.resolve() == path.resolve():
        raise fail("mirror_of", f"no other hand model {data['mirror_of']!r} beside this one (looked for {twin_path})")
    twin_data = read_toml(twin_path)
    if "mirror_of" in twin_data:
        raise fail("mirror_of", f"{data['mirror_of']!r} is itself a mirror of {twin_data['mirror_of']!r}: "
                                f"name {twin_data['mirror_of']!r}, the model written out in full")  # fmt: skip
    twin = parse_hand(twin_data, twin_path)
    return replace(mirrored(twin, data["name"], data["description"]), path=path)


def _kind(value: Any) -> str:
    """How a TOML value reads, for errors: `the integer 3`, `the string 'x'`, ..."""
    kinds = {bool: "the boolean", int: "the integer", float: "the number", str: "the string", list: "the array"}
    text = repr(value)
    return f"{kinds.get(type(value), type(value).__name__)} {text if len(text) <= 40 else text[:37] + '...'}"


def _numbers(value: Any, length: int, key: str, fail: Any) -> list[float]:
    ok = isinstance(value, list) and all(isinstance(v, int | float) and not isinstance(v, bool) for v in value)
    if not ok:
        raise fail(key, f"expected a list of {length} numbers, got {value!r}")
    if len(value) != length:
        raise fail(key, f"expected {length} numbers, got {len(value)}")
    if not all(np.isfinite(value)):
        raise fail(key, "values must be finite")
    return [float(v) for v in value]


def _parse_finger(t: dict[str, Any], fail: Any) -> Finger:
    for key in t:
        if key not in _FINGER_KEYS:
            raise fail(key, f"unknown key; valid keys: {', '.join(sorted(_FINGER_KEYS))}")
    for key in _FINGER_KEYS - {"name"}:
        if key not in t:
            raise fail(key, "missing")
    xyz = _numbers(t["base_xyz_mm"], 3, "base_xyz_mm", fail)
    rpy = _numbers(t["base_rpy_deg"], 3, "base_rpy_deg", fail)
    (a1,) = _numbers([t["a1_mm"]], 1, "a1_mm", fail)
    if a1 < 0:
        raise fail("a1_mm", f"must be >= 0, got {a1}")
    lengths = _numbers(t["lengths_mm"], 3, "lengths_mm", fail)
    for i, length in enumerate(lengths):
        if length <= 0:
            raise fail(f"lengths_mm[{i}]", f"must be positive, got {length}")
    limits = t["limits_deg"]
    if not isinstance(limits, list) or len(limits) != 4:
        raise fail("limits_deg", f"expected 4 [lo, hi] pairs (one per joint {', '.join(JOINTS)})")
    pairs = []
    for joint, pair in zip(JOINTS, limits, strict=True):
        lo, hi = _numbers(pair, 2, f"limits_deg.{joint}", fail)
        if not lo < hi:
            raise fail(f"limits_deg.{joint}", f"lo must be below hi, got [{lo}, {hi}]")
        pairs.append((lo, hi))
    return Finger(
        name=t["name"],
        R_palm_base=rotation_rpy(*np.radians(rpy)),
        p_palm_base=np.array(xyz) / 1000.0,
        a1=a1 / 1000.0,
        lengths=(lengths[0] / 1000.0, lengths[1] / 1000.0, lengths[2] / 1000.0),
        limits=np.radians(np.array(pairs)),
    )
