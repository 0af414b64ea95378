"""Fitting a robot profile's offsets b to the human hand (`handmap robots fit`).

In theta_r = clip(k s + b) the per-cycle k scales a joint's motion; it cannot move the joint's zero.
The offset b is the robot angle that the human's zero becomes, and a profile's b is a guess (the
importer's: 0, or the nearest limit; a hand-written one's), far off where the robot's zero pose is
not a human's: the Allegro and LEAP thumbs at b = 0 stand where no human thumb does, and no k fixes
that. `fit_offsets` chooses b per driven joint by coordinate search. The objective is the mean D
(every point weighing 1) of the mapping as configured (its optimizer, from a reset mapper) over the
human model's own synthetic motions (`fit_motion`, app/glove/motions.py): no recording is needed,
and none of the motion a result is judged on enters the fit.

D depends on b twice: through the mapping, and through the robot's normalization box (REFERENCE.md
section 4: the robot is swept through the k = 1 mapping with its offsets), so each trial is mapped
and measured with the box of its own offsets. A box costs seconds (grid, then refinement), a trial
must cost milliseconds: trials take the box from the grid alone (COARSE_GRID points per human joint,
the human's box alike, each finger's swept once per offsets it is tried with), and the result's D
is measured with the real one.

The search: for each step of STEPS_DEG, PASSES passes over the joints in command order; a joint tries
b + m * step for m = +-1 .. +-SPAN, inside its robot limits, every other joint at its current b, and
takes the best trial if it lowers D by more than TOLERANCE.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np

from app.glove.motions import motion
from app.hands.model import HandModel
from app.hands.profile import RobotProfile
from app.mapping.mapper import Mapper, MapperConfig
from app.mapping.normalization import coarse_normalization

FIT_MOTIONS = ("random", "pinch_power", "open_close", "wave")  # the human model's synthetic motions
FIT_SECONDS = 20.0  # of each motion
FIT_RATE_HZ = 10.0  # frames per second sampled from each
STEPS_DEG = (10.0, 4.0)  # the search's step sizes, coarse to fine [deg]
SPAN = 6  # trials per side of the current offset, per step
PASSES = 2  # passes over the joints per step
TOLERANCE = 1e-4  # a trial must lower the mean D by more than this to be taken
COARSE_GRID = 11  # grid points per human joint of a trial's normalization box


def fit_motion(seconds: float = FIT_SECONDS, rate_hz: float = FIT_RATE_HZ, seed: int = 0) -> np.ndarray:
    """(T, 20) human angles [rad]: each of FIT_MOTIONS for `seconds`, sampled at `rate_hz`, one after another."""
    t = np.arange(0.0, seconds, 1.0 / rate_hz)
    return np.concatenate([motion(name, t, seed=seed) for name in FIT_MOTIONS])


def with_offsets(profile: RobotProfile, offsets: dict[str, float]) -> RobotProfile:
    """The profile with the driven joints named in `offsets` at those offsets b [rad]."""
    joints = {
        name: replace(j, offset=float(offsets[name])) if name in offsets else j for name, j in profile.joints.items()
    }
    return replace(profile, joints=joints)


@dataclass(frozen=True)
class OffsetFit:
    """What a fit found: per driven joint (command order) the offset before and after [deg], and the
    mean D on the fit motion before (the profile's normalization) and after (the fitted offsets' own)."""

    joints: tuple[str, ...]
    before_deg: np.ndarray  # (n,)
    after_deg: np.ndarray  # (n,)
    D_before: float
    D_after: float
    evaluations: int  # mappings of the whole fit motion
    elapsed_s: float

    def changed(self) -> dict[str, float]:
        """The joints whose offset moved -> the new offset [deg]."""
        return {j: float(a) for j, b, a in zip(self.joints, self.before_deg, self.after_deg, strict=True) if a != b}

    def table(self) -> str:
        """One line per driven joint: before, after, change [deg]; then D before and after."""
        lines = [f"{'joint':12s} {'offset before':>14s} {'fitted':>8s} {'change':>8s}"]
        for j, b, a in zip(self.joints, self.before_deg, self.after_deg, strict=True):
            lines.append(f"{j:12s} {b:12.1f} deg {a:8.1f} {a - b:+8.1f}" + ("" if a != b else "  (kept)"))
        lines.append(f"mean D on the fit motion: {self.D_before:.4f} with the profile's offsets, {self.D_after:.4f} "
                     f"fitted ({self.evaluations} mappings of it, {self.elapsed_s:.0f} s)")  # fmt: skip
        return "\n".join(lines)


class TrialDistance:
    """The search's objective: the mean D over theta (T, 20) [rad] of the mapping as configured, with
    the robot's offsets b, measured on the coarse normalization box of those offsets."""

    def __init__(self, human: HandModel, profile: RobotProfile, config: MapperConfig, theta: np.ndarray):
        self.human, self.theta = human, theta
        self.mapper = Mapper(human, profile, config)
        self.own = self.mapper.fit(config)  # lo, hi and offsets: the profile's own
        self._boxes: dict[bytes, tuple] = {}  # each finger's coarse box, per offsets it was swept with

    def offsets(self, changed: dict[str, float]) -> np.ndarray:
        """The profile's offsets (n,) [rad] with the joints named in `changed` set to theirs [rad]."""
        b = np.array(self.own.offsets)
        for j, v in changed.items():
            b[self.mapper.joint_names.index(j)] = v
        return b

    def __call__(self, b: np.ndarray) -> float:
        """Mean D with offsets b (n,) [rad], from a reset mapper."""
        own, mapper = self.own, self.mapper
        mapper.set_config(replace(own, offsets=tuple(b)))
        target = mapper.own_target.with_settings(np.array(own.lo), np.array(own.hi), b)
        box = coarse_normalization(self.human, target, own.grouping, COARSE_GRID, self._boxes)
        mapper.use_normalization(box)
        mapper.reset()
        return float(mapper.map_trajectory(self.theta).D_uniform.mean())


def fit_offsets(
    human: HandModel,
    profile: RobotProfile,
    config: MapperConfig | None = None,
    theta: np.ndarray | None = None,
    *,
    joints: tuple[str, ...] | None = None,
    progress: Callable[[str], None] | None = None,
) -> OffsetFit:
    """Fit the offsets of `joints` (default: every driven joint) on theta (T, 20) [rad] (default:
    fit_motion()); config: the mapping to fit for (its lo, hi and offsets are the profile's own).
    `progress` receives one line per step."""
    config = replace(config or MapperConfig(), lo=(), hi=(), offsets=())
    theta = fit_motion() if theta is None else np.asarray(theta, dtype=np.float64)
    names = tuple(j for j in profile.command_order if j in profile.joints)
    fitted = tuple(names if joints is None else joints)
    offsets = {j: profile.joints[j].offset for j in names}
    start = time.perf_counter()
    trial_distance = TrialDistance(human, profile, config, theta)

    def mean_d(trial: dict[str, float]) -> float:
        return trial_distance(trial_distance.offsets(trial))

    D_search = mean_d(offsets)
    evaluations = 1
    for step in np.radians(STEPS_DEG):
        for _ in range(PASSES):
            for j in fitted:
                lo, hi = profile.joints[j].limits
                trials = [v for m in range(1, SPAN + 1) for v in (offsets[j] - m * step, offsets[j] + m * step)]
                scored = [(mean_d({**offsets, j: v}), v) for v in trials if max(lo, -np.pi) <= v <= min(hi, np.pi)]
                evaluations += len(scored)
                if scored and min(scored)[0] < D_search - TOLERANCE:
                    D_search, offsets[j] = min(scored)
        if progress is not None:
            progress(f"steps of {np.degrees(step):.0f} deg: mean D {D_search:.4f} on coarse boxes "
                     f"({evaluations} mappings, {time.perf_counter() - start:.0f} s)")  # fmt: skip

    def exact(p: RobotProfile) -> float:
        return float(Mapper(human, p, config).map_trajectory(theta).D_uniform.mean())

    return OffsetFit(
        names,
        np.array([np.degrees(profile.joints[j].offset) for j in names]),
        np.array([np.degrees(offsets[j]) for j in names]),
        exact(profile),
        exact(with_offsets(profile, offsets)),
        evaluations + 2,
        time.perf_counter() - start,
    )
