"""Calibrating a glove profile from a labelled raw recording (`handmap calibrate`; REFERENCE.md section 10).

The operator performs poses, each from rest to the pose and back, and a label column names them:
`rest` (hand relaxed, fingers straight), `fist`, `spread`, `<finger>_flex` / `<finger>_ext` for
index, middle, ring, little (that finger fully flexed / extended, the others at rest), `thumb_abd`,
`thumb_add`, `thumb_flex`, `thumb_ext`; any other label (empty included) is unlabelled. Each
labelled segment (a run of one label) gives one observation: a rest segment its median, any other
its extreme, the samples farthest from the segment's own start and end (within 5% of the farthest;
distance in the profile's nominal degrees), not its mean.

Nominal angles of the poses come from the human model's range of motion [lo, hi] (`pose_angles`);
a joint a pose does not fix (the thumb in a fist or a spread) is left out of that pose's equations.
The fit: every channel's gain and offset and every coupling weight of the profile (app/glove/profile.py)
at once, by linear least squares (numpy.linalg.lstsq, minimum norm about the profile's own values)
over one observation per pose (the mean of its repetitions: repeating a pose adds no independent
direction) and every joint the pose fixes; the residuals are over every repetition. A channel that
does not move across the poses of its joints keeps the profile's gain; a joint whose parameters the
poses leave open (a null direction of the fit touches it) is *undetermined*: the report names it and
the poses to add, and `fit_calibration` refuses unless `partial` (then the open directions keep the
profile's values).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from app.errors import GloveProfileError
from app.glove.profile import Calibration, GloveProfile
from app.glove.raw import RawRecording
from app.joints import FINGERS, JOINT_NAMES, N_JOINTS, joint_index

FLEXIONS = ("mcp", "pip", "dip")
POSES: tuple[str, ...] = (
    "rest",
    "fist",
    "spread",
    *(f"{f}_{m}" for f in FINGERS[1:] for m in ("flex", "ext")),
    "thumb_abd",
    "thumb_add",
    "thumb_flex",
    "thumb_ext",
)
INSTRUCTIONS: dict[str, str] = {
    "rest": "hold the hand relaxed and flat, fingers straight and together, thumb beside the index",
    "fist": "from rest, close a full fist (thumb as it comes), hold it, open back to rest",
    "spread": "from rest, spread the fingers as wide as they go, fingers straight, hold, back to rest",
    **{
        f"{f}_{m}": f"from rest, {'flex' if m == 'flex' else 'extend (bend back)'} the {f} finger alone as far as "
        "it goes, the others at rest, hold, back to rest"
        for f in FINGERS[1:]
        for m in ("flex", "ext")
    },
    "thumb_abd": "from rest, move the thumb away from the index (palm flat), hold, back to rest",
    "thumb_add": "from rest, press the thumb against the side of the index, hold, back to rest",
    "thumb_flex": "from rest, bend the thumb's joints fully into the palm, hold, back to rest",
    "thumb_ext": "from rest, stretch the thumb's joints fully back, hold, back to rest",
}  # pose -> what the operator does (the dashboard's calibration wizard shows it)
EXTREME_WITHIN = 0.95  # an extreme: the samples at least this fraction of the segment's largest distance
MOVED_NOISE = 10.0  # a channel moved if its range over the observations exceeds this many noise sigmas
RCOND = 1e-6  # relative singular value below which a direction of the (column-normalized) fit is open


def pose_angles(label: str, limits_deg: np.ndarray) -> np.ndarray:
    """(20,) nominal angles [deg] of pose `label` for a hand with range of motion limits_deg (20, 2) [lo, hi];
    NaN where the pose does not fix the joint. rest: all 0; fist: the four fingers' flexions at lo, thumb
    free; spread: abductions index lo, middle 0, ring hi / 2, little hi, fingers straight, thumb free;
    <finger>_flex / _ext: that finger's flexions at lo / hi, the rest 0; thumb_abd / thumb_add: thumb_abd at
    lo (away from the index) / hi; thumb_flex / thumb_ext: the thumb's flexions at lo / hi."""
    if label not in POSES:
        raise GloveProfileError(f"unknown pose {label!r}; valid: {', '.join(POSES)}")
    lo, hi = limits_deg[:, 0], limits_deg[:, 1]
    out = np.zeros(N_JOINTS)
    flex = [joint_index(f"{f}_{j}") for f in FINGERS[1:] for j in FLEXIONS]
    thumb = [joint_index(f"thumb_{j}") for j in ("abd", *FLEXIONS)]
    if label == "fist":
        out[flex] = lo[flex]
        out[thumb] = np.nan
    elif label == "spread":
        for name, value in (("index", lo), ("ring", hi / 2), ("little", hi)):
            i = joint_index(f"{name}_abd")
            out[i] = value[i]
        out[thumb] = np.nan
    elif label.startswith("thumb_"):
        move = label.split("_")[1]
        if move in ("abd", "add"):
            out[thumb[0]] = (lo if move == "abd" else hi)[thumb[0]]
        else:
            out[thumb[1:]] = (lo if move == "flex" else hi)[thumb[1:]]
    elif label != "rest":
        finger, move = label.split("_")
        idx = [joint_index(f"{finger}_{j}") for j in FLEXIONS]
        out[idx] = (lo if move == "flex" else hi)[idx]
    return out


def segments(labels: list[str]) -> list[tuple[str, int, int]]:
    """(label, start, stop) of every run of one pose label (stop exclusive); unlabelled runs left out."""
    out: list[tuple[str, int, int]] = []
    start = 0
    for i in range(1, len(labels) + 1):
        if i == len(labels) or labels[i] != labels[start]:
            if labels[start] in POSES:
                out.append((labels[start], start, i))
            start = i
    return out


@dataclass(frozen=True, eq=False)
class Observations:
    """One row per labelled segment: its pose, its channel values (n,) and the pose's nominal angles (20,) [deg]."""

    poses: list[str]
    values: np.ndarray  # (N, n) channel units, in the profile's used order
    targets: np.ndarray  # (N, 20) deg, NaN where the pose leaves a joint free


def observations(profile: GloveProfile, recording: RawRecording, limits_deg: np.ndarray) -> Observations:
    """The observations of a labelled recording (module docstring: median of a rest, extreme of a pose)."""
    assert recording.labels is not None
    weight = np.ones(len(recording.channels))  # nominal degrees per channel unit, for distances
    for k, ch in enumerate(recording.channels):
        w = [abs(x) for s in profile.joints.values() for c, x in (*s.terms.items(), *s.coupling.items()) if c == ch]
        weight[k] = max([x for x in w if x > 0], default=1.0)
    poses, rows = [], []
    for label, start, stop in segments(recording.labels):
        seg = recording.values[start:stop]
        if label == "rest":
            rows.append(np.median(seg, axis=0))
        else:
            ends = 0.5 * (seg[0] + seg[-1])
            distance = np.linalg.norm((seg - ends) * weight, axis=1)
            far = distance >= EXTREME_WITHIN * distance.max()
            rows.append(seg[far].mean(axis=0))
        poses.append(label)
    if not rows:
        seen = sorted(set(recording.labels) - {""})[:8]
        raise GloveProfileError(
            f"no labelled poses in the recording (labels seen: {', '.join(seen) or 'none'}); "
            f"label the poses with: {', '.join(POSES)}"
        )
    targets = np.stack([pose_angles(p, limits_deg) for p in poses])
    return Observations(poses, np.stack(rows), targets)


@dataclass(frozen=True)
class CalibrationReport:
    """The result of a fit: the calibration and how well the observations determine and fit it."""

    calibration: Calibration
    poses: dict[str, int]  # pose -> segments used
    residual_joint_deg: dict[str, float]  # rms over the joint's equations
    residual_channel_deg: dict[str, float]  # rms over the equations of the joints the channel drives
    never_moved: tuple[str, ...]  # channels whose range over all observations stays within the noise
    undetermined: dict[str, str]  # joint -> the poses that would determine it
    ignored_labels: tuple[str, ...]  # labels that are not poses (a typo shows here)

    def lines(self) -> list[str]:
        """The report as text lines (what `handmap calibrate` prints)."""
        out = ["poses: " + ", ".join(f"{p} x{n}" for p, n in self.poses.items())]
        if self.ignored_labels:
            out.append(f"ignored labels (not poses): {', '.join(self.ignored_labels)}")
        cal = self.calibration
        for ch, res in self.residual_channel_deg.items():
            out.append(f"  {ch:>16}: gain {cal.gains.get(ch, 1.0):+.4g}, offset {cal.offsets.get(ch, 0.0):+.4g}, "
                       f"residual {res:.2f} deg")  # fmt: skip
        for joint, weights in cal.coupling.items():
            out.append(f"  {joint} coupling: " + ", ".join(f"{c} {w:+.4g} deg/unit" for c, w in weights.items()))
        for ch in self.never_moved:
            out.append(f"warning: channel {ch} never moved in the recording")
        for joint, hint in self.undetermined.items():
            out.append(f"undetermined: {joint} ({hint})")
        return out


def fit_calibration(
    profile: GloveProfile, recording: RawRecording, limits_deg: np.ndarray, *, partial: bool = False
) -> CalibrationReport:
    """Fit the profile's channel gains, offsets and couplings to a labelled recording (module docstring).

    limits_deg: (20, 2) the human model's range of motion [deg]. Raises GloveProfileError naming the
    undetermined joints (and the poses that would determine them) unless partial.
    """
    obs = observations(profile, recording, limits_deg)
    channels, values = recording.channels, recording.values
    col = {c: k for k, c in enumerate(channels)}
    noise = np.median(np.abs(np.diff(values, axis=0)), axis=0) / (0.6745 * math.sqrt(2)) if len(values) > 2 else 0.0
    floor = np.maximum(MOVED_NOISE * noise, 1e-9 * np.maximum(1.0, np.abs(values).max(axis=0)))
    ref = np.median(obs.values, axis=0)
    # fitted on one observation per pose (the mean of its repetitions): repetitions of one pose add no
    # independent direction, and a direction only they would fix is open, not a fit to their scatter
    means = per_pose(obs)
    fit, every = _Design(profile, means, col, ref), _Design(profile, obs, col, ref)

    def moves(ch: str, joints: list[str]) -> bool:
        """Whether channel ch varies beyond its noise across the equations of these joints."""
        seen = means.values[fit.row_obs[np.isin(fit.row_joint, joints)], col[ch]]
        return len(seen) > 0 and float(np.ptp(seen)) > floor[col[ch]]

    free = np.array([not ch or moves(ch, joints) for ch, joints in fit.moved_by])
    delta = np.zeros(len(fit.names))
    null = np.zeros((0, int(free.sum())))
    scale = np.ones(int(free.sum()))
    if len(fit.r):
        scale = np.linalg.norm(fit.D[:, free], axis=0)
        scale[scale == 0] = 1.0
        Ds = fit.D[:, free] / scale
        x, *_ = np.linalg.lstsq(Ds, fit.r - fit.D @ fit.u_nom, rcond=RCOND)
        delta[free] = x / scale
        _, s, Vt = np.linalg.svd(Ds)
        rank = int(np.sum(s > RCOND * s[0])) if len(s) and s[0] > 0 else 0
        null = Vt[rank:]
    undetermined = {
        name: _missing_poses(name, means.poses, limits_deg)
        for name in JOINT_NAMES
        if fit.is_open(name, free, scale, null)
    }
    if undetermined and not partial:
        raise GloveProfileError(
            "too few poses: these joints stay undetermined: "
            + "; ".join(f"{j} ({hint})" for j, hint in undetermined.items())
            + f"; poses given: {', '.join(dict.fromkeys(obs.poses))} (or accept a partial calibration)"
        )
    u = fit.u_nom + delta
    residual = every.D @ u - every.r  # over every repetition

    def rms(joints: list[str]) -> float:
        sel = np.isin(every.row_joint, joints)
        return float(np.sqrt(np.mean(residual[sel] ** 2))) if sel.any() else float("nan")

    span = np.ptp(values, axis=0)
    return CalibrationReport(
        calibration=fit.calibration(u),
        poses={p: obs.poses.count(p) for p in dict.fromkeys(obs.poses)},
        residual_joint_deg={j: rms([j]) for j in JOINT_NAMES if j in every.row_joint},
        residual_channel_deg={c: rms(fit.drives[c]) for c in channels},
        never_moved=tuple(c for c in channels if span[col[c]] <= floor[col[c]]),
        undetermined=undetermined,
        ignored_labels=tuple(sorted({lab for lab in recording.labels or [] if lab and lab not in POSES})),
    )


class _Design:
    """The linear least-squares problem D u = r of a calibration (one row per observation and fixed joint).

    Unknowns u, by name: `gain:<ch>` and `level:<ch>` for each channel some joint reads as a term (its
    calibrated value about the median reading ref: gain * (c - ref) + level), `coupling:<joint>:<ch>`.
    """

    def __init__(self, profile: GloveProfile, obs: Observations, col: dict[str, int], ref: np.ndarray) -> None:
        self.profile, self.col, self.ref = profile, col, ref
        joints = profile.joints
        self.terms = [c for c in col if any(c in s.terms for s in joints.values())]
        couplings = [(j, c) for j in JOINT_NAMES for c in joints[j].coupling]
        self.names = [f"gain:{c}" for c in self.terms] + [f"level:{c}" for c in self.terms]
        self.names += [f"coupling:{j}:{c}" for j, c in couplings]
        self.at = {n: i for i, n in enumerate(self.names)}
        self.u_nom = np.array(
            [1.0] * len(self.terms)
            + [self.ref[col[c]] for c in self.terms]
            + [joints[j].coupling[c] for j, c in couplings]
        )
        self.drives = {c: [j for j in JOINT_NAMES if c in joints[j].terms or c in joints[j].coupling] for c in col}
        # per unknown: the channel whose movement it needs, over the equations of which joints (a level needs none)
        self.moved_by: list[tuple[str, list[str]]] = [
            (c, [j for j in JOINT_NAMES if c in joints[j].terms]) for c in self.terms
        ]
        self.moved_by += [("", [])] * len(self.terms) + [(c, [j]) for j, c in couplings]
        rows, rhs, row_joint, row_obs = [], [], [], []
        for n, c in enumerate(obs.values):
            for j, name in enumerate(JOINT_NAMES):
                src = joints[name]
                if math.isnan(obs.targets[n, j]) or not (src.terms or src.coupling):
                    continue
                row = np.zeros(len(self.names))
                for ch, w in src.terms.items():
                    row[self.at[f"gain:{ch}"]] = w * (c[col[ch]] - self.ref[col[ch]])
                    row[self.at[f"level:{ch}"]] = w
                for ch in src.coupling:
                    row[self.at[f"coupling:{name}:{ch}"]] = c[col[ch]]
                rows.append(row)
                rhs.append(obs.targets[n, j] - src.offset_deg)
                row_joint.append(name)
                row_obs.append(n)
        self.D = np.array(rows).reshape(-1, len(self.names))
        self.r = np.array(rhs)
        self.row_joint = np.array(row_joint, dtype=str)
        self.row_obs = np.array(row_obs, dtype=int)

    def is_open(self, joint: str, free: np.ndarray, scale: np.ndarray, null: np.ndarray) -> bool:
        """Whether the fit leaves some of `joint`'s output open: a fixed unknown it needs (a channel that did not
        move), or a null direction of the column-scaled free problem that changes its gains, couplings or level."""
        src = self.profile.joints[joint]
        if not (src.terms or src.coupling):
            return False  # held: nothing to determine
        needed = [f"gain:{c}" for c in src.terms] + [f"coupling:{joint}:{c}" for c in src.coupling]
        if not len(self.r) or any(not free[self.at[n]] for n in needed):
            return True
        column = {n: k for k, n in enumerate(n for n, f in zip(self.names, free, strict=True) if f)}
        functionals = []
        for n in needed:
            f = np.zeros(len(column))
            f[column[n]] = 1.0 / scale[column[n]]
            functionals.append(f)
        level = np.zeros(len(column))
        for ch, w in src.terms.items():
            level[column[f"level:{ch}"]] = w / scale[column[f"level:{ch}"]]
        functionals.append(level)
        return any(np.linalg.norm(null @ f) > 1e-6 * np.linalg.norm(f) for f in functionals if f.any())

    def calibration(self, u: np.ndarray) -> Calibration:
        """The calibration of a solution u: offset = level - gain * ref per channel."""
        gains = {c: float(u[self.at[f"gain:{c}"]]) for c in self.terms}
        offsets = {c: float(u[self.at[f"level:{c}"]] - gains[c] * self.ref[self.col[c]]) for c in self.terms}
        coupling: dict[str, dict[str, float]] = {}
        for name, value in zip(self.names, u, strict=True):
            if name.startswith("coupling:"):
                _, joint, ch = name.split(":", 2)
                coupling.setdefault(joint, {})[ch] = float(value)
        return Calibration(gains, offsets, coupling)


def per_pose(obs: Observations) -> Observations:
    """One observation per pose: the mean of its repetitions."""
    poses = list(dict.fromkeys(obs.poses))
    at = np.array(obs.poses)
    values = np.stack([obs.values[at == p].mean(axis=0) for p in poses])
    return Observations(poses, values, np.stack([obs.targets[obs.poses.index(p)] for p in poses]))


def _missing_poses(joint: str, given: list[str], limits_deg: np.ndarray) -> str:
    """What would determine `joint`: the poses that move it and were not given (or why those given do not)."""
    j = joint_index(joint)
    moving = [p for p in POSES if abs(np.nan_to_num(pose_angles(p, limits_deg)[j])) > 0]
    missing = [p for p in moving if p not in given]
    if missing:
        return "add: " + ", ".join(missing)
    return f"its channels did not move enough in {', '.join(moving)}"


def write_calibration(path: str | Path, profile: GloveProfile, report: CalibrationReport, recording: str) -> None:
    """Write the calibration file (REFERENCE.md section 10) for `profile`, with the report's residuals."""
    try:
        Path(path).write_text(calibration_toml(profile, report, recording), encoding="utf-8")
    except OSError as e:
        raise GloveProfileError(f"{path}: cannot write: {e.strerror}") from None


def calibration_toml(profile: GloveProfile, report: CalibrationReport, recording: str) -> str:
    """The text of the calibration file for `profile` (recording: what it was fitted on, for its first line)."""
    cal = report.calibration

    def key(name: str) -> str:
        return '"' + name.replace("\\", "\\\\").replace('"', '\\"') + '"'

    def num(x: float) -> str:
        return repr(float(x)) if math.isfinite(x) else "nan"

    lines = [
        f"# handmap calibrate: glove profile {profile.name}, from {recording}",
        f"profile = {key(profile.name)}",
        "poses = { " + ", ".join(f"{p} = {n}" for p, n in report.poses.items()) + " }",
        "undetermined = [" + ", ".join(key(j) for j in report.undetermined) + "]",
        "never_moved = [" + ", ".join(key(c) for c in report.never_moved) + "]",
        "",
        "# per channel: calibrated value = gain * raw + offset [channel units]; residual: rms over its joints [deg]",
    ]
    for ch, res in report.residual_channel_deg.items():
        entry = [f"residual_deg = {num(res)}"]
        if ch in cal.gains:
            entry = [f"gain = {num(cal.gains[ch])}", f"offset = {num(cal.offsets[ch])}", *entry]
        lines.append(f"channels.{key(ch)} = {{ {', '.join(entry)} }}")
    lines += ["", "# per joint: coupling weights [deg per channel unit]"]
    for joint, weights in cal.coupling.items():
        lines.append(f"coupling.{joint} = {{ " + ", ".join(f"{key(c)} = {num(w)}" for c, w in weights.items()) + " }")
    lines += ["", "# per joint: rms residual over the poses that fix it [deg]"]
    lines += [f"residual_deg.{j} = {num(r)}" for j, r in report.residual_joint_deg.items()]
    return "\n".join(lines) + "\n"
