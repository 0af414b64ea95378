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
from typing import Annotated, Any, Literal

import msgspec
import numpy as np

from app.errors import ModelError
from app.joints import FINGERS, JOINTS
from app.paths import shipped
from app.schema import decode_table

MODELS_DIR = shipped("hand_models")
# Names a model had before: they still load, as the model of its name today.
RENAMED = {"seed_robot": "fps_hand", "seed_robot_left": "fps_hand_left"}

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
    """Load a hand model by folder name (`fps_hand`; an old name of RENAMED too) or by path to a hand.toml;
    raises ModelError."""
    path = Path(name_or_path)
    if path.suffix != ".toml":
        path = MODELS_DIR / RENAMED.get(str(name_or_path), str(name_or_path)) / "hand.toml"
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


_Pair = tuple[float, float]
_LIMITS = f"4 [lo, hi] pairs (one per joint {', '.join(JOINTS)})"  # an annotation holds no f-string
_Triple = Annotated[tuple[float, float, float], msgspec.Meta(description="a list of 3 numbers")]


class _FingerTable(msgspec.Struct, forbid_unknown_fields=True):
    """A [[finger]] table of hand.toml: one finger of the D-H family (REFERENCE.md section 7) [mm, deg]."""

    name: str
    base_xyz_mm: _Triple
    base_rpy_deg: _Triple
    a1_mm: Annotated[float, msgspec.Meta(description="a number of mm >= 0")]
    lengths_mm: _Triple
    limits_deg: Annotated[
        tuple[_Pair, _Pair, _Pair, _Pair],
        msgspec.Meta(description=_LIMITS),
    ]


class _HandFile(msgspec.Struct, forbid_unknown_fields=True):
    """A hand.toml written out in full."""

    name: str
    kind: Literal["robot", "human"]
    description: str
    source: str
    finger: Annotated[
        list[Annotated[_FingerTable, msgspec.Meta(description="a [[finger]] table")]],
        msgspec.Meta(description="five [[finger]] tables"),
    ]


class _MirrorFile(msgspec.Struct, forbid_unknown_fields=True):
    """A hand.toml that is the mirror image of another model (module docstring)."""

    name: str
    description: str
    mirror_of: str


def parse_hand(data: dict[str, Any], path: Path) -> HandModel:
    """Validate the parsed TOML of a hand model; every error names the file and the key."""

    def fail(key: str, message: str) -> ModelError:
        return ModelError(f"{path}: {key}: {message}")

    if "mirror_of" in data:
        return _parse_mirror(decode_table(data, _MirrorFile, fail), path, fail)
    hand = decode_table(data, _HandFile, fail)
    names = [t.name for t in hand.finger]
    if names != list(FINGERS):
        missing = [f for f in FINGERS if f not in names]
        detail = f"missing {', '.join(missing)}" if missing else f"got {names}"
        raise fail("finger", f"expected fingers {', '.join(FINGERS)} in this order; {detail}")
    fingers = tuple(_parse_finger(t, lambda k, m, n=t.name: fail(f"finger.{n}.{k}", m)) for t in hand.finger)
    return HandModel(hand.name, hand.kind, hand.description, hand.source, fingers, path)


def _parse_mirror(data: _MirrorFile, path: Path, fail: Any) -> HandModel:
    """A mirror file: name, description and `mirror_of`, the right model (a sibling folder) it mirrors."""
    twin_path = path.parent.parent / data.mirror_of / "hand.toml"
    if not twin_path.is_file() or twin_path.resolve() == path.resolve():
        raise fail("mirror_of", f"no other hand model {data.mirror_of!r} beside this one (looked for {twin_path})")
    twin_data = read_toml(twin_path)
    if "mirror_of" in twin_data:
        raise fail("mirror_of", f"{data.mirror_of!r} is itself a mirror of {twin_data['mirror_of']!r}: "
                                f"name {twin_data['mirror_of']!r}, the model written out in full")  # fmt: skip
    twin = parse_hand(twin_data, twin_path)
    return replace(mirrored(twin, data.name, data.description), path=path)


def _parse_finger(t: _FingerTable, fail: Any) -> Finger:
    """The Finger of a table, in SI units; raises fail(key, why) for values out of range."""
    numbers = {"base_xyz_mm": t.base_xyz_mm, "base_rpy_deg": t.base_rpy_deg, "a1_mm": (t.a1_mm,),
               "lengths_mm": t.lengths_mm, "limits_deg": [v for pair in t.limits_deg for v in pair]}  # fmt: skip
    for key, values in numbers.items():
        if not np.all(np.isfinite(values)):
            raise fail(key, "values must be finite")
    if t.a1_mm < 0:
        raise fail("a1_mm", f"must be >= 0, got {t.a1_mm}")
    for i, length in enumerate(t.lengths_mm):
        if length <= 0:
            raise fail(f"lengths_mm[{i}]", f"must be positive, got {length}")
    for joint, (lo, hi) in zip(JOINTS, t.limits_deg, strict=True):
        if not lo < hi:
            raise fail(f"limits_deg.{joint}", f"lo must be below hi, got [{lo}, {hi}]")
    xyz, rpy, lengths, pairs, a1 = t.base_xyz_mm, t.base_rpy_deg, t.lengths_mm, t.limits_deg, t.a1_mm
    return Finger(
        name=t.name,
        R_palm_base=rotation_rpy(*np.radians(rpy)),
        p_palm_base=np.array(xyz) / 1000.0,
        a1=a1 / 1000.0,
        lengths=(lengths[0] / 1000.0, lengths[1] / 1000.0, lengths[2] / 1000.0),
        limits=np.radians(np.array(pairs)),
    )
