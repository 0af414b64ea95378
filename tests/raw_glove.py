"""A raw CyberGlove II recording that the tests synthesize from known angles (fixed seed).

The operator performs the calibration protocol `reps` times: each repetition rests, then performs
every pose of app/glove/calibration.POSES (rest -> pose -> rest, minimum jerk, a short hold),
labelled, with unlabelled rest between poses. The true angles reach the pose's nominal angles
within a few percent (an operator does not hit the range of motion exactly); a joint the pose
leaves free takes a value of its own. Each sensor reads a linear combination of joint angles
(`SENSORS`: the between-finger abduction sensors read the spread of two neighbours, the thumb's
abduction and rotation sensors cross-talk) with a random gain, sign and offset, plus noise. A `bias`
makes the sensors read, in the poses it names, joints as if they were bent further than they are (a
glove that rucks over a joint when the finger extends).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import orjson

from app.glove.calibration import POSES, pose_angles
from app.glove.motions import minimum_jerk
from app.glove.profile import load_profile
from app.joints import JOINT_NAMES, joint_index

PROFILE = load_profile("cyberglove2")
RATE_HZ = 50.0
NOISE_COUNTS = 0.3  # sensor noise sigma [counts]
# sensor -> {joint: weight}: what each CyberGlove sensor measures [deg of sensor per deg of joint]
SENSORS: dict[str, dict[str, float]] = {
    "ThumbAb": {"thumb_abd": -1.0, "thumb_mcp": -0.25},
    "ThumbRotate": {"thumb_mcp": -1.0, "thumb_abd": -0.2},
    "ThumbMPJ": {"thumb_pip": -1.0},
    "ThumbIJ": {"thumb_dip": -1.0},
    "MiddleIndexAb": {"middle_abd": 1.0, "index_abd": -1.0},
    "RingMiddleAb": {"ring_abd": 1.0, "middle_abd": -1.0},
    "PinkieRingAb": {"little_abd": 1.0, "ring_abd": -1.0},
    **{
        f"{glove}{joint}": {f"{finger}_{ours}": -1.0}
        for finger, glove in (("index", "Index"), ("middle", "Middle"), ("ring", "Ring"), ("little", "Pinkie"))
        for joint, ours in (("MPJ", "mcp"), ("PIJ", "pip"), ("DIJ", "dip"))
    },
}
# poses that determine every joint of the profile (the single-finger ones left out)
SUBSET = ("rest", "fist", "spread", "thumb_abd", "thumb_add", "thumb_flex", "thumb_ext")
FREE_THUMB = {
    "fist": (-10.0, -40.0, -35.0, -20.0),
    "spread": (-20.0, 0.0, 0.0, 0.0),
}  # the thumb where a pose leaves it


@dataclass(frozen=True, eq=False)
class Recording:
    t: np.ndarray  # (T,) [s]
    raw: np.ndarray  # (T, 22) counts, in PROFILE.channels order
    labels: list[str]  # (T,)
    theta: np.ndarray  # (T, 20) true angles [deg]
    rep: np.ndarray  # (T,) repetition of each sample (-1: between repetitions)
    gain: np.ndarray  # (22,) counts per sensor degree (sign included)
    offset: np.ndarray  # (22,) counts

    def columns(self, rows: slice | np.ndarray = slice(None)) -> dict[str, np.ndarray]:
        return {c: self.raw[rows, i] for i, c in enumerate(PROFILE.channels)}


def sensor_matrix() -> np.ndarray:
    """(22, 20) sensor degrees per joint degree; unused sensors (palm arch, wrist) read nothing."""
    M = np.zeros((len(PROFILE.channels), 20))
    for i, ch in enumerate(PROFILE.channels):
        for joint, w in SENSORS.get(ch, {}).items():
            M[i, joint_index(joint)] = w
    return M


def synthesize(
    limits_deg: np.ndarray,
    reps: int = 4,
    seed: int = 7,
    poses: tuple[str, ...] = POSES,
    reach: tuple[float, float] = (0.95, 1.0),
    bias: dict[str, dict[str, float]] | None = None,
) -> Recording:
    """The protocol performed `reps` times, read by a glove with random gains, signs, offsets and noise.

    reach: the fraction of the nominal pose the operator reaches (uniform); bias: pose -> joint -> degrees
    the sensors read in addition to the joint's true angle, in proportion to how far the pose has come."""
    rng = np.random.default_rng(seed)
    n = len(PROFILE.channels)
    gain = rng.uniform(0.5, 2.0, n) * rng.choice([-1.0, 1.0], n)  # counts per sensor degree
    offset = rng.uniform(60.0, 190.0, n)  # counts
    ramp = minimum_jerk(np.linspace(0.0, 1.0, int(0.7 * RATE_HZ)))
    hold, pause = int(0.5 * RATE_HZ), int(0.3 * RATE_HZ)
    theta, labels, rep = [np.zeros((pause, 20))], [""] * pause, [-1] * pause
    read = [np.zeros((pause, 20))]  # what the sensors read beyond the true angles [deg]
    for r in range(reps):
        for pose in poses:
            target = pose_angles(pose, limits_deg)
            free = np.isnan(target)
            target[free] = np.array(FREE_THUMB.get(pose, (0.0,) * 4))[np.arange(20)[free] % 4]
            target *= rng.uniform(*reach)  # the operator gets close to the nominal pose
            extra = np.zeros(20)
            for joint, deg in (bias or {}).get(pose, {}).items():
                extra[joint_index(joint)] = deg
            shape = np.ones(hold) if pose == "rest" else np.concatenate([ramp, np.ones(hold), ramp[::-1]])
            seg = shape[:, None] * target[None, :]  # a rest's target is 0
            theta += [seg, np.zeros((pause, 20))]
            read += [shape[:, None] * extra[None, :], np.zeros((pause, 20))]
            labels += [pose] * len(seg) + [""] * pause
            rep += [r] * (len(seg) + pause)
    angles = np.concatenate(theta)
    angles += rng.normal(0.0, 0.3, angles.shape) * (np.abs(angles) > 0)  # a little tremor while moving
    angles[:, joint_index("middle_abd")] = 0.0  # the glove's reference finger (cyberglove2.toml)
    sensed = angles + np.concatenate(read)
    raw = (sensed @ sensor_matrix().T) * gain + offset + rng.normal(0.0, NOISE_COUNTS, (len(angles), n))
    t = np.arange(len(angles)) / RATE_HZ
    return Recording(t, raw, labels, angles, np.array(rep), gain, offset)


assert set(SENSORS) <= set(PROFILE.channels) and all(j in JOINT_NAMES for s in SENSORS.values() for j in s)


def pose_rows(rec: Recording, pose: str, rep: int = 0, after: int = 10) -> np.ndarray:
    """The rows of one performance of `pose` in repetition `rep` (rest -> pose -> rest) and `after` rest rows
    that follow it: what an operator's take of the pose holds."""
    idx = np.flatnonzero((np.array(rec.labels) == pose) & (rec.rep == rep))
    return np.arange(idx[0], min(idx[-1] + 1 + after, len(rec.t)))


def raw_message(rec: Recording, i: int) -> bytes:
    """Row i as the device bridge sends it (app/glove/raw.py, the "channels" shape)."""
    channels = {c: float(v) for c, v in zip(PROFILE.channels, rec.raw[i], strict=True)}
    return orjson.dumps({"t": float(rec.t[i]), "channels": channels})
