"""The Mapper: configuration, state between cycles, and the online and batch mapping paths (SPEC 6).

The robot is a D-H HandModel (the closed-form fast path; theta_r and k in the 20 canonical joints)
or a RobotProfile (URDF chains; theta_r and k in the profile's command order, `Mapper.joint_names`).
For a profile, theta_r = clip(k * (S @ theta_h) + b) per driven robot joint with the profile's S, b
and k bounds and its URDF limits (app/mapping/problem.py); held joints keep their value (k = 1,
unused), mimic joints follow their leader after the clip; MapperConfig's lo, hi and offsets apply
to the D-H hand only, its eps, sweeps, optimizer, grouping and warm_start to both. D runs over the
palm origin and the fingers the robot has: a human finger without a robot finger (the little finger
on a four-finger hand) is left out of D and of the normalization, and its angles drive nothing.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from app.errors import ConfigError, InputError
from app.hands.model import HandModel
from app.hands.profile import RobotProfile, robot_joint_names
from app.joints import JOINT_NAMES, N_JOINTS
from app.mapping import kernels
from app.mapping.normalization import GROUPINGS, Normalization, normalization
from app.mapping.problem import RobotTarget, dh_target, profile_target
from app.validate import check_fields

OPTIMIZERS = tuple(kernels.METHODS)
REALTIME_OPTIMIZERS = ("golden", "refined", "nelder_mead", "fixed")


K_LIMIT = 100.0  # |k| bound: k = 100 turns 1 deg into 100 deg; at +-1.7e308 the search overflowed to NaN
OFFSET_LIMIT = math.pi  # |b| bound [rad]: half a turn either way


def _per_joint(value: Any) -> Any:
    """One number -> that number for every joint; anything else as given (check_fields checks it)."""
    return (value,) * N_JOINTS if isinstance(value, int | float) and not isinstance(value, bool) else value


@dataclass(frozen=True)
class MapperConfig:
    """Settings of the mapping; validated on construction, replaceable between cycles."""

    lo: tuple[float, ...] = (0.5,) * N_JOINTS  # lower bound of each k (canonical order; D-H robot), within +-K_LIMIT
    hi: tuple[float, ...] = (1.5,) * N_JOINTS  # upper bound of each k (D-H robot; a profile has its own)
    eps: float = 0.01  # golden section stops when the bracket is narrower than this
    sweeps: int = 1  # coordinate-wise passes over abd, mcp, pip, dip per cycle
    optimizer: str = "golden"  # golden (the seed's), refined, nelder_mead, exhaustive, fixed
    grouping: str = "per_point"  # normalization grouping: per_point, per_finger, per_hand
    offsets: tuple[float, ...] = (0.0,) * N_JOINTS  # b of theta_r = k theta_h + b [rad], within +-pi (D-H robot)
    warm_start: bool = True  # start each cycle from the previous k* (else from k = 1)

    def __post_init__(self) -> None:
        for name in ("lo", "hi", "offsets"):
            object.__setattr__(self, name, _per_joint(getattr(self, name)))
        check_fields(self)
        for name, limit, what in (("lo", K_LIMIT, "100"), ("hi", K_LIMIT, "100"), ("offsets", OFFSET_LIMIT, "pi rad")):
            values = getattr(self, name)
            if len(values) != N_JOINTS:
                raise ConfigError(f"{name}: expected one number or {N_JOINTS} (one per joint), got {len(values)}")
            bad = [f"{v:g} for {JOINT_NAMES[i]}" for i, v in enumerate(values) if not -limit <= v <= limit]
            if bad:
                got = f"{values[0]:g} for every joint" if len(set(values)) == 1 else ", ".join(bad)
                raise ConfigError(f"{name}: values must be within +-{what}; got {got}")
        wrong = [
            f"{JOINT_NAMES[i]} [{lo}, {hi}]"
            for i, (lo, hi) in enumerate(zip(self.lo, self.hi, strict=True))
            if not lo < hi
        ]
        if len(wrong) == N_JOINTS and len(set(self.lo)) == 1 and len(set(self.hi)) == 1:
            raise ConfigError(f"bounds: lo must be below hi, got lo {self.lo[0]}, hi {self.hi[0]} for every joint")
        if wrong:
            raise ConfigError(f"bounds: lo must be below hi; not for {', '.join(wrong)}")
        if not self.eps > 0:
            raise ConfigError(f"eps: must be a positive number, got {self.eps!r}")
        if not 1 <= self.sweeps <= 100:
            raise ConfigError(f"sweeps: must be an integer in 1..100, got {self.sweeps!r}")
        if self.optimizer not in OPTIMIZERS:
            raise ConfigError(f"optimizer: {self.optimizer!r} is not one of {', '.join(OPTIMIZERS)}")
        if self.grouping not in GROUPINGS:
            raise ConfigError(f"grouping: {self.grouping!r} is not one of {', '.join(GROUPINGS)}")

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON-ready form (lists for the per-joint tuples)."""
        return {
            f.name: list(v) if isinstance(v := getattr(self, f.name), tuple) else v for f in dataclasses.fields(self)
        }

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], base: MapperConfig | None = None) -> MapperConfig:
        """A config from a (partial) dict over `base` (default: the defaults); unknown keys are refused."""
        fields = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(data) - fields)
        if unknown:
            raise ConfigError(f"unknown setting {', '.join(unknown)}; valid: {', '.join(sorted(fields))}")
        return dataclasses.replace(base or cls(), **dict(data))


@dataclass(frozen=True)
class MapResult:
    """One cycle's result; robot angles in the command order (Mapper.joint_names) [rad], D and D_k1 dimensionless."""

    theta_r: np.ndarray  # (n_command,) robot joint set-points, inside the robot limits (20 for the D-H hand)
    k: np.ndarray  # (n_command,) the coefficients used (1 for held joints)
    D: float  # Generalized Distance with k
    D_k1: float  # Generalized Distance with k = 1 (the fixed mapping), clipping included
    iterations: int  # optimizer iterations (golden: bracket reductions) over the whole hand
    evaluations: int  # objective evaluations of one finger's points inside the optimizer
    elapsed_s: float  # wall time of the cycle [s]
    clipped: int  # human angles that were outside the range of motion and were clipped


@dataclass(frozen=True)
class TrajectoryResult:
    """Batch mapping of T frames."""

    theta_r: np.ndarray  # (T, n_command) [rad]
    k: np.ndarray  # (T, n_command)
    D: np.ndarray  # (T,)
    D_k1: np.ndarray  # (T,)
    iterations: np.ndarray  # (T,)
    evaluations: np.ndarray  # (T,)
    elapsed_s: float  # wall time of the whole batch [s]
    clipped: int  # human angles clipped in all frames


def check_angles(theta: np.ndarray) -> np.ndarray:
    """theta (..., 20) [rad] as float64, all finite; raises InputError naming the bad joints."""
    theta = np.asarray(theta, dtype=np.float64)
    if theta.shape[-1:] != (N_JOINTS,):
        raise InputError(f"joint angles must have shape (..., {N_JOINTS}) in canonical order, got {theta.shape}")
    finite = np.isfinite(theta)
    if not finite.all():
        bad = sorted({JOINT_NAMES[i] for i in np.argwhere(~finite)[:, -1]})
        raise InputError(f"joint angles must be finite; NaN or infinite at {', '.join(bad)}")
    return theta


@dataclass
class Mapper:
    """Maps human joint angles to robot joint angles; holds k* between cycles (the warm start)."""

    human: HandModel
    robot: HandModel | RobotProfile
    config: MapperConfig = field(default_factory=MapperConfig)

    def __post_init__(self) -> None:
        if isinstance(self.robot, RobotProfile):
            self._profile_target = profile_target(self.robot)
        self.joint_names: tuple[str, ...] = robot_joint_names(self.robot)
        self._k = np.ones(len(self.joint_names))
        self._th_h = np.empty(N_JOINTS)
        self._stats = np.empty(4)
        self._rom = np.ascontiguousarray(self.human.limits)
        self._hp = self.human.params()
        self.set_config(self.config)

    def set_config(self, config: MapperConfig) -> None:
        """Replace the configuration; takes effect on the next cycle. k* is kept, clipped into the new bounds."""
        self.config = config
        if isinstance(self.robot, HandModel):
            lo, hi, offsets = np.array(config.lo), np.array(config.hi), np.array(config.offsets)
            self.target: RobotTarget = dh_target(self.robot, lo, hi, offsets)
        else:
            self.target = self._profile_target
        robot = self.robot if isinstance(self.robot, HandModel) else self.target
        self.norm: Normalization = normalization(self.human, robot, config.grouping)
        n = self.norm
        self._palm = float(np.sum((n.offset_h[0] - n.offset_r[0]) ** 2))  # palm origin is (0, 0, 0)
        self._P = self.target.rows(n.scale_r, n.offset_r)
        self._method = kernels.METHODS[config.optimizer]
        kb = self.target.k_bounds
        np.clip(self._k, kb[:, 0], kb[:, 1], out=self._k)

    def reset(self) -> None:
        """Forget the warm start: the next cycle starts from k = 1."""
        self._k[:] = 1.0

    @property
    def k(self) -> np.ndarray:
        """(n_command,) the coefficients of the last cycle (a copy)."""
        return self._k.copy()

    def step(self, theta_h: np.ndarray) -> MapResult:
        """One online cycle: theta_h (20,) human angles [rad] -> MapResult. Bad input leaves the state as it was."""
        t0 = time.perf_counter()
        theta_h = check_angles(theta_h)
        if theta_h.shape != (N_JOINTS,):
            raise InputError(f"step() takes one posture of shape ({N_JOINTS},), got {theta_h.shape}")
        self._th_h[:] = theta_h
        if not self.config.warm_start:
            self._k[:] = 1.0
        th_r = self.target.hold.copy()
        n, c = self.norm, self.config
        clipped = kernels.MAP_FRAMES[self._method](  # a trajectory of one frame, starting from k*
            self._th_h[None], self._hp, n.scale_h, n.offset_h, self._rom, self._P, self._palm,
            c.eps, c.sweeps, False, self._k, self._k[None], th_r[None], self._stats[None],
        )  # fmt: skip
        s = self._stats
        return MapResult(th_r, self._k.copy(), s[0], s[1], int(s[2]), int(s[3]), time.perf_counter() - t0, clipped)

    def map_trajectory(self, theta_h: np.ndarray) -> TrajectoryResult:
        """Batch path: theta_h (T, 20) [rad] mapped in order, warm-started like step(); updates k*."""
        t0 = time.perf_counter()
        theta_h = check_angles(theta_h)
        if theta_h.ndim != 2:
            raise InputError(f"map_trajectory() takes shape (T, {N_JOINTS}), got {theta_h.shape}")
        th_h = np.array(theta_h, dtype=np.float64, order="C")
        T = len(th_h)
        k, stats = np.empty((T, len(self.joint_names))), np.empty((T, 4))
        th_r = np.tile(self.target.hold, (T, 1))
        n, c = self.norm, self.config
        k0 = self._k.copy() if c.warm_start else np.ones(len(self.joint_names))
        clipped = kernels.MAP_FRAMES[self._method](
            th_h, self._hp, n.scale_h, n.offset_h, self._rom, self._P, self._palm,
            c.eps, c.sweeps, c.warm_start, k0, k, th_r, stats,
        )  # fmt: skip
        if T:
            self._k[:] = k[-1]
        elapsed = time.perf_counter() - t0
        return TrajectoryResult(
            th_r,
            k,
            stats[:, 0].copy(),
            stats[:, 1].copy(),
            stats[:, 2].astype(int),
            stats[:, 3].astype(int),
            elapsed,
            clipped,
        )
