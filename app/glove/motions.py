"""Synthetic human hand motions: deterministic functions of time -> the 20 joint angles [rad].

Every motion stays inside the human range of motion it is built for (by construction: key poses
are clipped into the limits, transitions are convex blends, and a final clip guards the rest),
moves smoothly (minimum-jerk transitions, band-limited signals: bounded velocity) and is a pure
function of time and seed, so a run is repeatable with `--seed`.

- `pinch_power`: the paper's grasp sequence: open hand -> precision pinch (thumb tip on index tip,
  solved on `human_default`'s kinematics) -> power grasp (fingers wrapped, thumb over them) ->
  open; period 7.2 s.
- `open_close`: open hand <-> fist, the index leading and the little finger lagging; 3.4 s.
- `wave`: the fingers flex and extend one after another (thumb, index, ..., little); 3.6 s.
- `rom_sweep`: one joint at a time (canonical order) from the open pose through its lower
  limit, its upper limit and back, the others held open; about 45 s per cycle. Ignores its random seed.
- `random`: smooth band-limited motion (0.05-0.5 Hz), flexion coupled within each finger and
  across the hand as real hands are; never repeats; seeded.

The keyframed motions and `wave` carry a wobble of about 1 deg from a fixed random seed (a real hand never
holds still), so two seeds give two slightly different, equally valid runs.
"""

from __future__ import annotations

import functools
from collections.abc import Callable

import numpy as np

from app.errors import HandmapError
from app.hands.model import load_hand
from app.joints import N_JOINTS

MOTIONS: tuple[str, ...] = ("pinch_power", "open_close", "wave", "rom_sweep", "random")


class UnknownMotion(HandmapError):
    """A motion name that is not one of MOTIONS."""

    def __init__(self, name: str) -> None:
        super().__init__(f"unknown motion {name!r}; valid: {', '.join(MOTIONS)}")
        self.name = name


def _pose(rows: list[list[float]]) -> np.ndarray:
    """5 rows (thumb..little) of abd, mcp, pip, dip [deg] -> (20,) [rad]."""
    return np.radians(np.array(rows, dtype=np.float64).ravel())


# Key poses of an adult right hand [deg]; rows thumb, index, middle, ring, little (REFERENCE.md section 1).
OPEN = _pose([[5, 0, -7, -5], [-5, -5, -7, -3], [0, -5, -7, -3], [4, -6, -7, -4], [8, -8, -7, -4]])
PINCH = _pose(
    [
        [-7, -23, -17, -6],
        [4, -40, -49, -24],
        [0, -30, -40, -20],
        [0, -35, -45, -25],
        [0, -40, -50, -25],
    ]
)
POWER = _pose(
    [
        [-15, 13, -60, -55],
        [-2, -70, -85, -45],
        [0, -72, -88, -48],
        [2, -74, -88, -50],
        [4, -76, -85, -50],
    ]
)
FIST = _pose(
    [
        [-20, 10, -55, -50],
        [-2, -82, -93, -55],
        [0, -83, -93, -58],
        [2, -84, -93, -60],
        [4, -84, -92, -60],
    ]
)
CURL = _pose(
    [
        [-10, -30, -50, -40],
        [0, -60, -70, -40],
        [0, -62, -72, -42],
        [0, -64, -72, -42],
        [0, -66, -70, -40],
    ]
)
WOBBLE_RAD = np.radians(1.2)  # amplitude scale of the random wobble


@functools.cache
def human_limits() -> np.ndarray:
    """(20, 2) [lo, hi] range of motion of `human_default` [rad] (read once)."""
    limits = load_hand("human_default").limits
    limits.setflags(write=False)
    return limits


def minimum_jerk(s: np.ndarray) -> np.ndarray:
    """Minimum-jerk blend 10 s^3 - 15 s^4 + 6 s^5 of s clipped to [0, 1] (zero velocity at ends)."""
    s = np.clip(s, 0.0, 1.0)
    return s * s * s * (10.0 + s * (-15.0 + 6.0 * s))


def _wobbled(base: np.ndarray, w: np.ndarray, scale: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """base + scale * w, the wobble faded out near a limit so that it never crosses it.

    |w| <= sqrt(2 * components) < 3.5 for `_band_limited` signals and the fade is
    minimum_jerk(margin / (5 scale)) <= 1.2 margin / (5 scale), so the offset is at most
    0.84 margin: it never reaches the nearest limit. The key poses keep 5 scale = 6 deg inside
    human_default's limits, so there the fade is 1 and the wobble unchanged.
    """
    margin = np.minimum(base - lo, hi - base)
    fade = minimum_jerk(margin / (5.0 * scale))
    return base + scale * fade * w


def _keyframes(tt: np.ndarray, times: np.ndarray, poses: np.ndarray) -> np.ndarray:
    """Periodic minimum-jerk interpolation. tt: (..., 20) per-joint times [s]; times: (K+1,)
    increasing from 0, the last one the period; poses: (K+1, 20) with poses[K] == poses[0]."""
    u = np.mod(tt, times[-1])
    i = np.clip(np.searchsorted(times, u, side="right") - 1, 0, len(times) - 2)
    s = minimum_jerk((u - times[i]) / (times[i + 1] - times[i]))
    j = np.arange(N_JOINTS)
    p0, p1 = poses[i, j], poses[i + 1, j]
    return p0 + s * (p1 - p0)


def _band_limited(
    rng: np.random.Generator, n: int, f_lo: float, f_hi: float, components: int = 6
) -> Callable[[np.ndarray], np.ndarray]:
    """n smooth signals of unit variance, each a sum of `components` sines in [f_lo, f_hi] Hz.
    Returns t (...,) [s] -> (..., n)."""
    freq = rng.uniform(f_lo, f_hi, (components, n))
    phase = rng.uniform(0.0, 2 * np.pi, (components, n))
    amp = rng.uniform(0.5, 1.0, (components, n))
    amp *= np.sqrt(2.0 / np.sum(amp**2, axis=0))  # variance of sum(a sin) = sum(a^2) / 2 = 1

    def signal(t: np.ndarray) -> np.ndarray:
        arg = 2 * np.pi * freq * t[..., None, None] + phase  # (..., components, n)
        return np.einsum("...kn,kn->...n", np.sin(arg), amp)

    return signal


class Motion:
    """A named motion: `motion(t)` maps times t (...,) [s] to joint angles (..., 20) [rad].

    period: seconds of one cycle (the key poses repeat; the random wobble does not, so no two
    cycles are quite the same, as with a real hand), or None. limits: the (20, 2) range of
    motion it stays inside (inclusive).
    """

    def __init__(
        self,
        name: str,
        raw: Callable[[np.ndarray], np.ndarray],
        limits: np.ndarray,
        period: float | None,
    ) -> None:
        self.name, self._raw, self.period = name, raw, period
        self.limits = limits
        self._lo, self._hi = limits[:, 0], limits[:, 1]

    def __call__(self, t: float | np.ndarray) -> np.ndarray:
        """t: scalar or (...,) [s] -> (20,) or (..., 20) [rad]."""
        tt = np.asarray(t, dtype=np.float64)
        return np.clip(self._raw(tt), self._lo, self._hi)

    def __repr__(self) -> str:
        return f"Motion({self.name!r}, period={self.period})"


def make_motion(name: str, *, seed: int = 0, limits: np.ndarray | None = None) -> Motion:
    """Build the motion `name` (one of MOTIONS) for the range of motion `limits` (20, 2) [rad]
    (default: human_default's). Raises UnknownMotion."""
    if name not in MOTIONS:
        raise UnknownMotion(name)
    lim = human_limits() if limits is None else np.asarray(limits, dtype=np.float64)
    if lim.shape != (N_JOINTS, 2) or not np.all(lim[:, 0] < lim[:, 1]):
        raise HandmapError(f"limits must be (20, 2) [lo, hi] with lo < hi [rad], got shape {lim.shape}")
    lo, hi = lim[:, 0], lim[:, 1]
    rng = np.random.default_rng(seed)

    def inside(pose: np.ndarray) -> np.ndarray:
        return np.clip(pose, lo, hi)

    if name == "rom_sweep":
        return _rom_sweep(lim)
    if name == "random":
        return _random(rng, lim)

    wobble = _band_limited(rng, N_JOINTS, 0.1, 0.6)
    scale = np.minimum(WOBBLE_RAD, 0.05 * (hi - lo))

    if name == "pinch_power":
        times = np.array([0.0, 1.0, 2.2, 3.2, 4.6, 5.8, 7.2])
        poses = np.stack([inside(p) for p in (OPEN, OPEN, PINCH, PINCH, POWER, POWER, OPEN)])
        offsets = np.zeros(N_JOINTS)
        period: float = 7.2
    elif name == "open_close":
        times = np.array([0.0, 0.5, 1.7, 2.2, 3.4])
        poses = np.stack([inside(p) for p in (OPEN, OPEN, FIST, FIST, OPEN)])
        # index first, then middle, ring, little; the thumb closes last
        offsets = np.repeat([0.12, 0.0, 0.04, 0.08, 0.12], 4)
        period = 3.4
    else:  # wave
        return _wave(inside(OPEN), inside(CURL), lim, wobble, scale)

    def raw(t: np.ndarray) -> np.ndarray:
        base = _keyframes(t[..., None] - offsets, times, poses)
        return _wobbled(base, wobble(t), scale, lo, hi)

    return Motion(name, raw, lim, period)


def _wave(
    open_: np.ndarray,
    curl: np.ndarray,
    lim: np.ndarray,
    wobble: Callable[[np.ndarray], np.ndarray],
    scale: np.ndarray,
) -> Motion:
    step, width = 0.6, 1.6  # [s] between two fingers' starts; duration of one finger's flexion
    period = 5 * step + step
    start = np.repeat(np.arange(5) * step, 4)

    def raw(t: np.ndarray) -> np.ndarray:
        tau = np.mod(t[..., None] - start, period)
        bump = np.where(tau < width, 0.5 * (1.0 - np.cos(2 * np.pi * tau / width)), 0.0)
        return _wobbled(open_ + bump * (curl - open_), wobble(t), scale, lim[:, 0], lim[:, 1])

    return Motion("wave", raw, lim, period)


def _rom_sweep(lim: np.ndarray, mean_speed: float = 1.5) -> Motion:
    """Each joint: open -> lo -> hi -> open, min-jerk segments of `mean_speed` [rad/s] mean."""
    lo, hi = lim[:, 0], lim[:, 1]
    neutral = np.clip(OPEN, lo, hi)
    times, poses = [0.0], [neutral]
    for j in range(N_JOINTS):
        for target in (lo[j], hi[j], neutral[j]):
            pose = neutral.copy()
            pose[j] = target
            distance = abs(target - poses[-1][j])
            times.append(times[-1] + max(0.3, distance / mean_speed))
            poses.append(pose)
    t_arr, p_arr = np.array(times), np.stack(poses)

    def raw(t: np.ndarray) -> np.ndarray:
        return _keyframes(np.broadcast_to(t[..., None], (*t.shape, N_JOINTS)), t_arr, p_arr)

    return Motion("rom_sweep", raw, lim, float(t_arr[-1]))


_COUPLED_STD = float(np.sqrt(0.55**2 + 0.3**2 + 0.15**2))  # of the sum of unit-variance signals


def _random(rng: np.random.Generator, lim: np.ndarray) -> Motion:
    """Band-limited motion with human-like coupling: flexion = 0.55 hand + 0.3 finger + 0.15 own."""
    lo, hi = lim[:, 0], lim[:, 1]
    mid, half = 0.5 * (lo + hi), 0.5 * (hi - lo) * 0.9
    hand = _band_limited(rng, 1, 0.05, 0.35)
    finger = _band_limited(rng, 5, 0.05, 0.4)
    own = _band_limited(rng, N_JOINTS, 0.05, 0.5)
    flexion = np.tile([False, True, True, True], 5)
    finger_of = np.repeat(np.arange(5), 4)

    def raw(t: np.ndarray) -> np.ndarray:
        o = own(t)
        coupled = (0.55 * hand(t) + 0.3 * finger(t)[..., finger_of] + 0.15 * o) / _COUPLED_STD
        x = np.where(flexion, coupled, o)  # abduction moves on its own
        return mid + half * np.tanh(0.8 * x)

    return Motion("random", raw, lim, None)


def motion(name: str, t: float | np.ndarray, *, seed: int = 0, limits: np.ndarray | None = None) -> np.ndarray:
    """Joint angles [rad] of motion `name` at times t [s]: (20,) for a scalar t, else (..., 20)."""
    return make_motion(name, seed=seed, limits=limits)(t)
