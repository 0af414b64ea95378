"""Min-max normalization of feature points over the human range of motion (REFERENCE.md section 4).

Bounds are the true extremes of every coordinate of every feature point over the box of the human
model's range of motion, for the human and for the robot kinematics alike: a grid per finger over
the human joints that drive it (17 points per joint), then bounded L-BFGS-B refinement from the
best distinct grid points of each extreme. The robot is swept through its mapping at k = 1 without
clipping at its limits: the D-H hand at theta_r = theta_h, a robot profile at
q = S @ theta_h + b (its own offsets b, held joints at their value, mimic joints following), so a
robot joint with fewer or more joints than the human finger is swept over exactly the human
motions that drive it, and fps_hand's profile gets the D-H hand's bounds. A finger the robot does
not have gets zero range (degenerate, left out). That takes a second or a few per hand, so results
are cached in memory and on disk (handmap's cache directory, app/paths.py), keyed by the
kinematics, the mapping, the range and the source of this module and of the kinematics.
"""

from __future__ import annotations

import functools
import hashlib
import logging
import os
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from app.errors import ConfigError
from app.hands import chain, kinematics
from app.hands.chain import chain_feature_points, chain_points_into
from app.hands.kinematics import feature_points, finger_points_into
from app.hands.model import HandModel
from app.joints import N_JOINTS, N_POINTS
from app.mapping.problem import FingerProblem, RobotTarget
from app.paths import cache_dir

GROUPINGS = ("per_point", "per_finger", "per_hand")
DEGENERATE_RANGE = 1e-9  # [m]: a coordinate that moves less than this carries no shape information
GRID_PER_JOINT = 17
MAX_GRID = 1_500_000  # postures of one finger's grid (17^5): a finger that more human joints drive (a robot's
# spread actuator) gets fewer points per joint, not a grid of 17^8 postures (tens of GB); refinement follows anyway
STARTS_PER_EXTREME = 6


@dataclass(frozen=True, eq=False)
class Bounds:
    """True extremes of a hand's feature points over a range of motion.

    lo, hi: (26, 3) [m]; argmin, argmax: (26, 3, 20) the human posture attaining them [rad]
    (zero but for the joints that drive the point's finger; zeros for the palm origin).
    """

    lo: np.ndarray
    hi: np.ndarray
    argmin: np.ndarray
    argmax: np.ndarray


@dataclass(frozen=True, eq=False)
class Normalization:
    """Affine maps s_hat = s * scale + offset for both hands; degenerate coordinates have 0 and 0.

    scale_h, offset_h, scale_r, offset_r: (26, 3).
    """

    grouping: str
    scale_h: np.ndarray
    offset_h: np.ndarray
    scale_r: np.ndarray
    offset_r: np.ndarray

    def human(self, p: np.ndarray) -> np.ndarray:
        """(..., 26, 3) human feature points [m] -> normalized, dimensionless."""
        return p * self.scale_h + self.offset_h

    def robot(self, p: np.ndarray) -> np.ndarray:
        """(..., 26, 3) robot feature points [m] -> normalized, dimensionless."""
        return p * self.scale_r + self.offset_r


def extreme_bounds(hand: HandModel, rom: np.ndarray) -> Bounds:
    """Bounds of `hand`'s feature points over the joint box `rom` (20, 2) [rad] (usually the human's)."""
    return _cached_bounds(hand.params().tobytes(), np.ascontiguousarray(rom, dtype=float).tobytes())


def mapped_bounds(target: RobotTarget, rom: np.ndarray) -> Bounds:
    """Bounds of a profile robot's feature points over the human box `rom` (20, 2) [rad], mapped at k = 1."""
    if target.chains is None:
        raise ValueError("mapped_bounds takes a robot profile's target; for the D-H hand use extreme_bounds")
    rom = np.ascontiguousarray(rom, dtype=float)
    return _disk_cached(_mapped_key(target, rom), lambda: _compute_mapped_bounds(target, rom))


def bounds_on_disk(human: HandModel, robot: HandModel | RobotTarget) -> bool:
    """True when every bound that normalization(human, robot) needs is in the disk cache (none to compute)."""
    rom = np.ascontiguousarray(human.limits, dtype=float)
    keys = [_extreme_key(human.params().tobytes(), rom.tobytes())]
    if isinstance(robot, HandModel):
        keys.append(_extreme_key(robot.params().tobytes(), rom.tobytes()))
    else:
        keys.append(_mapped_key(robot, rom))
    return all(_cache_path(key).is_file() for key in keys)


def _key(kinematics_file: str, *parts: bytes) -> hashlib._Hash:
    key = hashlib.sha256(b"".join(parts))
    for module in (__file__, kinematics_file):
        key.update(Path(module).read_bytes())
    return key


def _extreme_key(params_bytes: bytes, rom_bytes: bytes) -> hashlib._Hash:
    return _key(kinematics.__file__, params_bytes, rom_bytes)


def _mapped_key(target: RobotTarget, rom: np.ndarray) -> hashlib._Hash:
    assert target.chains is not None
    key = _key(chain.__file__, target.chains.rows.tobytes(), target.hold.tobytes(), rom.tobytes())
    for finger in target.fingers:
        if finger is not None:
            key.update(finger.source.tobytes() + finger.command_index.tobytes() + finger.offsets.tobytes())
    return key


def _cache_path(key: hashlib._Hash) -> Path:
    return cache_dir() / f"bounds-{key.hexdigest()[:32]}.npz"


@functools.lru_cache(maxsize=32)
def _cached_bounds(params_bytes: bytes, rom_bytes: bytes) -> Bounds:
    # copies: a read-only buffer would compile the kinematics once more, for read-only arrays
    params, rom = np.frombuffer(params_bytes).reshape(5, 16).copy(), np.frombuffer(rom_bytes).reshape(20, 2).copy()
    return _disk_cached(_extreme_key(params_bytes, rom_bytes), lambda: _compute_bounds(params, rom))


def _disk_cached(key: hashlib._Hash, compute: Callable[[], Bounds]) -> Bounds:
    """The bounds stored under key in cache_dir(), else compute() stored there (a failed write is logged)."""
    path = _cache_path(key)
    try:
        with np.load(path) as z:
            return Bounds(z["lo"], z["hi"], z["argmin"], z["argmax"])
    except (OSError, KeyError, ValueError):
        pass
    bounds = compute()
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_suffix(f".{os.getpid()}.tmp.npz")
        np.savez(tmp, lo=bounds.lo, hi=bounds.hi, argmin=bounds.argmin, argmax=bounds.argmax)
        tmp.replace(path)
    except OSError as e:
        logging.getLogger(__name__).warning("cannot cache normalization bounds in %s: %s", path.parent, e)
    return bounds


Points = Callable[[np.ndarray], np.ndarray]  # human postures (..., 20) [rad] -> one finger's points (..., 5, 3) [m]
Finger = tuple[np.ndarray, Points, Points]  # the human joints that drive it, its points in batch, at one posture


def _human_fingers(params: np.ndarray) -> list[Finger | None]:
    """The D-H hand's five fingers (params (5, 16)) as _sweep takes them."""

    def finger(f: int) -> Finger:
        def batch(theta: np.ndarray) -> np.ndarray:
            return feature_points(params, theta)[:, 1 + 5 * f : 6 + 5 * f]

        def one(theta: np.ndarray) -> np.ndarray:
            out = np.zeros((5, 3))
            finger_points_into(params[f], theta[4 * f : 4 * f + 4], out)
            return out

        return np.arange(4 * f, 4 * f + 4), batch, one

    return [finger(f) for f in range(5)]


def _compute_bounds(params: np.ndarray, rom: np.ndarray) -> Bounds:
    return _sweep(_human_fingers(params), rom)


def _mapped_fingers(target: RobotTarget) -> list[Finger | None]:
    """A profile robot's fingers, mapped at k = 1 with its offsets, as _sweep takes them (None: absent)."""
    assert target.chains is not None
    packed = target.chains

    def commands(theta: np.ndarray, f: int) -> np.ndarray:
        problem = target.fingers[f]
        assert problem is not None
        q = np.tile(target.hold, (*theta.shape[:-1], 1))
        q[..., problem.command_index] = theta @ problem.source.T + problem.offsets
        return q

    def finger(f: int, problem: FingerProblem) -> Finger:
        def batch(theta: np.ndarray) -> np.ndarray:
            return chain_feature_points(packed, commands(theta, f))[:, 1 + 5 * f : 6 + 5 * f]

        def one(theta: np.ndarray) -> np.ndarray:
            out = np.zeros((5, 3))
            chain_points_into(packed.rows[f], commands(theta, f), out)
            return out

        return np.flatnonzero(np.any(problem.source != 0, axis=0)), batch, one

    return [None if problem is None else finger(f, problem) for f, problem in enumerate(target.fingers)]


def _compute_mapped_bounds(target: RobotTarget, rom: np.ndarray) -> Bounds:
    return _sweep(_mapped_fingers(target), rom)


def grid_per_joint(n_joints: int) -> int:
    """Grid points per joint for a finger that n_joints human joints drive: GRID_PER_JOINT while the grid
    stays within MAX_GRID postures, fewer (at least 3) beyond."""
    n = GRID_PER_JOINT
    while n > 3 and n**n_joints > MAX_GRID:
        n -= 1
    return n


def _sweep(fingers: list[Finger | None], rom: np.ndarray) -> Bounds:
    """Per finger (the human joints that drive it, its points in batch, its points at one posture) or None."""
    lo, hi = np.zeros((N_POINTS, 3)), np.zeros((N_POINTS, 3))
    argmin, argmax = np.zeros((N_POINTS, 3, N_JOINTS)), np.zeros((N_POINTS, 3, N_JOINTS))
    for f, finger in enumerate(fingers):
        if finger is None:
            continue
        joints, _, one = finger
        box = rom[joints]
        grid, pts = _grid_points(finger, rom, grid_per_joint(len(joints)))
        for i in range(5):
            j = 1 + 5 * f + i
            for c in range(3):
                values = pts[:, i, c]
                for sign in (1.0, -1.0):
                    value, arg = _refine(one, joints, box, grid, sign * values, i, c, sign)
                    if sign > 0:
                        lo[j, c], argmin[j, c] = value, arg
                    else:
                        hi[j, c], argmax[j, c] = value, arg
    return Bounds(lo, hi, argmin, argmax)


def _grid_points(finger: Finger, rom: np.ndarray, per_joint: int) -> tuple[np.ndarray, np.ndarray]:
    """A finger's grid over the box rom of its human joints, per_joint points each: (G, n) postures of
    those joints [rad] and (G, 5, 3) the finger's points there [m]."""
    joints, batch, _ = finger
    axes = [np.linspace(a, b, per_joint) for a, b in rom[joints]]
    grid = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, len(joints))
    theta = np.zeros((len(grid), N_JOINTS))
    theta[:, joints] = grid
    return grid, batch(theta)


def _refine(
    one: Points, joints: np.ndarray, box: np.ndarray, grid: np.ndarray, signed: np.ndarray, i: int, c: int, sign: float
) -> tuple[float, np.ndarray]:
    """Minimize sign * coordinate c of point i from the best distinct grid points; (value, posture (20,))."""
    from scipy.optimize import minimize  # here: a start that finds its bounds in the cache never loads scipy

    posture = np.zeros(N_JOINTS)

    def objective(th: np.ndarray) -> float:
        posture[joints] = th
        return sign * one(posture)[i, c]

    order = np.argsort(signed, kind="stable")
    starts: list[np.ndarray] = []
    spacing = (box[:, 1] - box[:, 0]) / (grid_per_joint(len(joints)) - 1)
    for idx in order:
        if all(np.any(np.abs(grid[idx] - s) > 1.5 * spacing) for s in starts):
            starts.append(grid[idx])
            if len(starts) == STARTS_PER_EXTREME:
                break
    best_value, best_arg = float(signed[order[0]]), grid[order[0]].copy()
    for start in starts:
        res = minimize(objective, start, method="L-BFGS-B", bounds=box, options={"ftol": 1e-15, "gtol": 1e-12})
        if res.fun < best_value:
            best_value, best_arg = float(res.fun), np.clip(res.x, box[:, 0], box[:, 1])
    value = sign * objective(best_arg)
    return value, posture.copy()


def normalization(human: HandModel, robot: HandModel | RobotTarget, grouping: str = "per_point") -> Normalization:
    """Normalization of both hands over the human range of motion, grouped as `grouping`.

    robot: the D-H hand, or a robot's target: a D-H one (its fingers' D-H parameters, the same bounds),
    or a robot profile's (its absent fingers come out degenerate).
    """
    if grouping not in GROUPINGS:
        raise ConfigError(f"grouping {grouping!r} is not one of {', '.join(GROUPINGS)}")
    bh = extreme_bounds(human, human.limits)
    if isinstance(robot, HandModel):
        br = extreme_bounds(robot, human.limits)
    elif robot.chains is None:
        params = np.stack([f.kinematics for f in robot.fingers if f is not None])
        br = _cached_bounds(params.tobytes(), np.ascontiguousarray(human.limits, dtype=float).tobytes())
    else:
        br = mapped_bounds(robot, human.limits)
    return _from_bounds((bh.lo, bh.hi), (br.lo, br.hi), grouping)


def coarse_normalization(
    human: HandModel, target: RobotTarget, grouping: str, per_joint: int, cache: dict[bytes, tuple] | None = None
) -> Normalization:
    """normalization() of a profile robot from grid extremes alone (per_joint points per human joint, no
    refinement, no disk cache; the human's too, so that both boxes err alike): for a search that needs
    a box per trial (app/mapping/offset_fit.py). cache: a dict kept between calls, keyed by each
    finger's mapping, so that a trial changing one finger's offsets sweeps that finger alone."""
    if grouping not in GROUPINGS:
        raise ConfigError(f"grouping {grouping!r} is not one of {', '.join(GROUPINGS)}")
    rom = np.ascontiguousarray(human.limits, dtype=float)
    cache = {} if cache is None else cache
    boxes = []
    for fingers, keys in (
        (_human_fingers(human.params()), [b"human" + human.params().tobytes()] * 5),
        (_mapped_fingers(target), [_finger_key(target, f) for f in range(5)]),
    ):
        lo, hi = np.zeros((N_POINTS, 3)), np.zeros((N_POINTS, 3))
        for f, (finger, key) in enumerate(zip(fingers, keys, strict=True)):
            if finger is not None:
                key = key + bytes([f, per_joint]) + rom.tobytes()
                if key not in cache:
                    pts = _grid_points(finger, rom, per_joint)[1]
                    cache[key] = (pts.min(axis=0), pts.max(axis=0))
                lo[1 + 5 * f : 6 + 5 * f], hi[1 + 5 * f : 6 + 5 * f] = cache[key]
        boxes.append((lo, hi))
    return _from_bounds(boxes[0], boxes[1], grouping)


def _finger_key(target: RobotTarget, f: int) -> bytes:
    problem = target.fingers[f]
    if problem is None:
        return b""
    assert target.chains is not None
    return b"".join(a.tobytes() for a in (target.chains.rows[f], target.hold, problem.source, problem.offsets))


def _from_bounds(
    human: tuple[np.ndarray, np.ndarray], robot: tuple[np.ndarray, np.ndarray], grouping: str
) -> Normalization:
    """The affine maps from both hands' per-point bounds (lo, hi), (26, 3) each, grouped as `grouping`."""
    lo_h, hi_h = _grouped(*human, grouping)
    lo_r, hi_r = _grouped(*robot, grouping)
    degenerate = (hi_h - lo_h < DEGENERATE_RANGE) | (hi_r - lo_r < DEGENERATE_RANGE)
    scale_h, offset_h = _affine(lo_h, hi_h, degenerate)
    scale_r, offset_r = _affine(lo_r, hi_r, degenerate)
    return Normalization(grouping, scale_h, offset_h, scale_r, offset_r)


def _grouped(lo: np.ndarray, hi: np.ndarray, grouping: str) -> tuple[np.ndarray, np.ndarray]:
    """Per-point bounds lo, hi (26, 3) -> the bounds of each point's group, (26, 3) each.

    per_finger: one min/max per finger and axis over its 5 points, the palm origin its own group;
    per_hand: one min/max per axis over all 26 points.
    """
    if grouping == "per_point":
        return lo, hi
    if grouping == "per_hand":
        return np.broadcast_to(lo.min(0), lo.shape).copy(), np.broadcast_to(hi.max(0), hi.shape).copy()
    lo, hi = lo.copy(), hi.copy()
    for f in range(5):
        s = slice(1 + 5 * f, 6 + 5 * f)
        lo[s], hi[s] = lo[s].min(0), hi[s].max(0)
    return lo, hi


def _affine(lo: np.ndarray, hi: np.ndarray, degenerate: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    span = np.where(degenerate, 1.0, hi - lo)
    scale = np.where(degenerate, 0.0, 2.0 / span)
    offset = np.where(degenerate, 0.0, -1.0 - lo * scale)
    return scale, offset
