"""Canonical names and order of the 20 hand joints (REFERENCE.md section 1); all reindexing lives here."""

from collections.abc import Sequence

import numpy as np

from app.errors import UnknownJoint

FINGERS: tuple[str, ...] = ("thumb", "index", "middle", "ring", "little")
JOINTS: tuple[str, ...] = ("abd", "mcp", "pip", "dip")
JOINT_NAMES: tuple[str, ...] = tuple(f"{f}_{j}" for f in FINGERS for j in JOINTS)
N_JOINTS = len(JOINT_NAMES)  # 20
N_POINTS = 1 + 5 * len(FINGERS)  # 26 feature points: palm origin, then p1..p5 of each finger
_INDEX = {name: i for i, name in enumerate(JOINT_NAMES)}


def joint_index(name: str) -> int:
    """Position of a canonical joint name in the 20-vector; raises UnknownJoint otherwise."""
    try:
        return _INDEX[name]
    except KeyError:
        raise UnknownJoint(name, JOINT_NAMES) from None


def reorder(names: Sequence[str], values: Sequence[float]) -> np.ndarray:
    """Values given under `names` -> (20,) array in canonical order (every joint must be named once)."""
    if len(names) != len(values):
        raise ValueError(f"{len(names)} names but {len(values)} values")
    out = np.zeros(N_JOINTS)
    seen = np.zeros(N_JOINTS, dtype=bool)
    for name, value in zip(names, values, strict=True):
        i = joint_index(name)
        if seen[i]:
            raise ValueError(f"joint {name!r} given twice")
        out[i], seen[i] = value, True
    missing = [JOINT_NAMES[i] for i in np.flatnonzero(~seen)]
    if missing:
        raise ValueError(f"missing joints: {', '.join(missing)}")
    return out
