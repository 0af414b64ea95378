"""Hand model files (SPEC section 7): load and validate `hand_models/<name>/hand.toml`."""

from __future__ import annotations

import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from app.errors import ModelError
from app.joints import FINGERS, JOINTS
from app.paths import shipped

MODELS_DIR = shipped("hand_models")

_TOP_KEYS = {"name", "kind", "description", "source", "finger"}
_FINGER_KEYS = {"name", "base_xyz_mm", "base_rpy_deg", "a1_mm", "lengths_mm", "limits_deg"}
_KINDS = ("robot", "human")


@dataclass(frozen=True, eq=False)
class Finger:
    """One finger of the D-H family (SPEC section 2), in SI units.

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
    """A five-finger, 20-joint hand; `limits` is the robot's joint limits or the human's range of motion."""

    name: str
    kind: str
    description: str
    source: str
    fingers: tuple[Finger, ...]
    path: Path | None = None

    @property
    def limits(self) -> np.ndarray:
        """(20, 2) [lo, hi] per canonical joint [rad]."""
        return np.concatenate([f.limits for f in self.fingers])

    def params(self) -> np.ndarray:
        """(5, 16) packed kinematic parameters per finger: R (9, row-major), p (3), a1, L1, L2, L3 [m]."""
        return np.array(
            [np.concatenate([f.R_palm_base.ravel(), f.p_palm_base, [f.a1], f.lengths]) for f in self.fingers]
        )


def rotation_rpy(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """R = Rz(yaw) @ Ry(pitch) @ Rx(roll), angles in radians -> (3, 3)."""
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
