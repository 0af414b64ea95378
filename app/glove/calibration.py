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
at once, by linear least squares (minimum norm about the profile's own values) over one observation
per pose (the mean of its repetitions: repeating a pose adds no independent direction) and every
joint the pose fixes, subject to the range of motion: every observation (every repetition, every
joint, the joints a pose leaves free included) must map inside [lo - ROM_MARGIN_DEG, hi + ROM_MARGIN_DEG]
(`bounded_lstsq`). The residuals are over every repetition, per channel and per pose. A channel that
does not move across the poses of its joints keeps the profile's gain; a joint whose parameters the
poses leave open (a null direction of the fit touches it) is *undetermined*: the report names it and
the poses to add, and `fit_calibration` refuses unless `partial` (then the open directions keep the
profile's values). A pose whose residual on a channel exceeds REDO_DEG is named to redo (`_redo`).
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
ROM_MARGIN_DEG = 3.0  # how far outside the range of motion an observation may map (an operator's reach varies)
REDO_DEG = 5.0  # a pose whose rms residual on a channel exceeds this is named to redo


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
    residual_pose_deg: dict[str, dict[str, float]]  # channel -> pose -> rms over that pose's equations of them
    # pose to perform again -> channel -> rms [deg] of the channel's other poses fitted without it (`_redo`;
    # NaN: no single pose explains the channel's residual, this one has its largest)
    redo: dict[str, dict[str, float]]
    held_to_range: dict[str, float]  # joint -> deg the fit without the range of motion put an observation beyond it
    range_unmet: bool  # the range of motion could not be met at all: the fit is the unbounded one
    never_moved: tuple[str, ...]  # channels whose range over all observations stays within the noise
    undetermined: dict[str, str]  # joint -> the poses that would determine it
    ignored_labels: tuple[str, ...]  # labels that are not poses (a typo shows here)

    def worst_pose(self, channel: str) -> tuple[str, float] | None:
        """(pose, its residual [deg]) of the channel's worst-fitted pose; None if no pose fixes its joints."""
        return max(self.residual_pose_deg[channel].items(), key=lambda kv: kv[1], default=None)

    def lines(self) -> list[str]:
        """The report as text lines (what `handmap calibrate` prints)."""
        out = ["poses: " + ", ".join(f"{p} x{n}" for p, n in self.poses.items())]
        if self.ignored_labels:
            out.append(f"ignored labels (not poses): {', '.join(self.ignored_labels)}")
        cal = self.calibration
        for ch, res in self.residual_channel_deg.items():
            worst = self.worst_pose(ch)
            at = f" (worst pose {worst[0]} {worst[1]:.2f} deg)" if worst is not None else ""
            out.append(f"  {ch:>16}: gain {cal.gains.get(ch, 1.0):+.4g}, offset {cal.offsets.get(ch, 0.0):+.4g}, "
                       f"residual {res:.2f} deg{at}")  # fmt: skip
        for joint, weights in cal.coupling.items():
            out.append(f"  {joint} coupling: " + ", ".join(f"{c} {w:+.4g} deg/unit" for c, w in weights.items()))
        for joint, excess in self.held_to_range.items():
            out.append(
                f"held to the range of motion: {joint} (unbounded, an observation fell {excess:.1f} deg outside)"
            )
        if self.range_unmet:
            out.append(
                "warning: the range of motion cannot be met by any calibration of this profile: fitted without it"
            )
        for ch in self.never_moved:
            out.append(f"warning: channel {ch} never moved in the recording")
        for joint, hint in self.undetermined.items():
            out.append(f"undetermined: {joint} ({hint})")
        for pose, channels in self.redo.items():
            why = "; ".join(
                f"{c} residual {self.residual_channel_deg[c]:.1f} deg, "
                + (f"the other poses fit within {r:.1f} deg without it" if math.isfinite(r) else "its largest")
                for c, r in channels.items()
            )
            out.append(f"redo pose {pose}: {why}")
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
    problem = _Problem(profile, obs, col, np.median(obs.values, axis=0), floor, limits_deg)
    solved = problem.solve()
    undetermined = {
        name: _missing_poses(name, solved.poses, limits_deg) for name in JOINT_NAMES if solved.is_open(name)
    }
    if undetermined and not partial:
        raise GloveProfileError(
            "too few poses: these joints stay undetermined: "
            + "; ".join(f"{j} ({hint})" for j, hint in undetermined.items())
            + f"; poses given: {', '.join(dict.fromkeys(obs.poses))} (or accept a partial calibration)"
        )
    every = problem.every
    residual = every.D @ solved.u - every.r  # over every repetition
    pose_of_row = np.array(obs.poses)[every.row_obs]

    def rms(joints: list[str], pose: str | None = None) -> float:
        sel = np.isin(every.row_joint, joints) & (pose is None or pose_of_row == pose)
        return float(np.sqrt(np.mean(residual[sel] ** 2))) if sel.any() else float("nan")

    drives = problem.fit.drives
    fixes = {c: set(pose_of_row[np.isin(every.row_joint, drives[c])]) for c in channels}  # poses with equations
    per_pose = {c: {p: rms(drives[c], p) for p in dict.fromkeys(obs.poses) if p in fixes[c]} for c in channels}
    span = np.ptp(values, axis=0)
    return CalibrationReport(
        calibration=problem.fit.calibration(solved.u),
        poses={p: obs.poses.count(p) for p in dict.fromkeys(obs.poses)},
        residual_joint_deg={j: rms([j]) for j in JOINT_NAMES if j in every.row_joint},
        residual_channel_deg={c: rms(drives[c]) for c in channels},
        residual_pose_deg=per_pose,
        redo=_redo(problem, per_pose),
        held_to_range=solved.held,
        range_unmet=not solved.feasible,
        never_moved=tuple(c for c in channels if span[col[c]] <= floor[col[c]]),
        undetermined=undetermined,
        ignored_labels=tuple(sorted({lab for lab in recording.labels or [] if lab and lab not in POSES})),
    )


def _redo(problem: _Problem, per_pose: dict[str, dict[str, float]]) -> dict[str, dict[str, float]]:
    """The poses to perform again: for every channel with a pose residual above REDO_DEG, the pose whose
    observations the others do not agree with. Each pose of the channel is left out of the fit in turn
    (its equations and its range-of-motion bounds); a candidate is one whose absence determines the
    channel's joints still, leaves poses of different nominal angles and lets them fit it within REDO_DEG.
    Among candidates: not rest (the reference of every pose, read at each one's start and end) if another
    will do, then one whose own observations the others' fit puts inside the range of motion (a pose
    performed short of its nominal angles, not beyond what a hand can do), then the best fit of the
    others. With no candidate: the pose of the largest residual (REFERENCE.md section 10)."""
    out: dict[str, dict[str, float]] = {}
    left_out: dict[str, _Solved] = {}
    for ch, poses in per_pose.items():
        if not poses or max(poses.values()) <= REDO_DEG:
            continue
        joints = problem.fit.drives[ch]
        ranked = []
        for pose in poses:
            if pose not in left_out:
                left_out[pose] = problem.solve(without=pose)
            solved = left_out[pose]
            every, cons = problem.every, problem.bounds
            others = np.isin(every.row_joint, joints) & (np.array(problem.obs.poses)[every.row_obs] != pose)
            if not others.any() or any(solved.is_open(j) for j in joints):
                continue
            asked = [every.r[others & (every.row_joint == j)] for j in joints]
            if all(np.ptp(a) <= REDO_DEG for a in asked if len(a)):
                continue  # the others ask each joint for one angle only: a zero gain would fit them, telling nothing
            rest_rms = float(np.sqrt(np.mean((every.D[others] @ solved.u - every.r[others]) ** 2)))
            mine = np.isin(cons.row_joint, joints) & (np.array(problem.obs.poses)[cons.row_obs] == pose)
            theta = cons.D[mine] @ solved.u + problem.theta0[mine]
            outside = float(np.max(_outside_deg(theta, cons.row_joint[mine], problem.limits_deg), initial=0.0))
            if rest_rms <= REDO_DEG:
                ranked.append((pose == "rest", outside > ROM_MARGIN_DEG, rest_rms, pose))
        if ranked:
            _, _, without, pose = min(ranked)
        else:
            without, pose = math.nan, max(poses, key=lambda p: poses[p])
        out.setdefault(pose, {})[ch] = without
    return out


@dataclass(frozen=True, eq=False)
class _Solved:
    """A solution of a _Problem: u (the unknowns by _Design.names) and what it leaves open."""

    u: np.ndarray
    poses: list[str]  # the poses it was fitted on
    fit: _Design
    free: np.ndarray  # (len(names),) bool: the unknowns it fitted (the others keep the profile's values)
    scale: np.ndarray  # the free columns' norms
    null: np.ndarray  # (k, free) the open directions of the column-scaled free problem
    held: dict[str, float]  # joint -> how far [deg] the unbounded fit put an observation outside the range
    feasible: bool  # the range of motion could be met

    def is_open(self, joint: str) -> bool:
        """Whether this fit leaves some of `joint`'s output open (_Design.is_open)."""
        return self.fit.is_open(joint, self.free, self.scale, self.null)


class _Problem:
    """The calibration problem of one set of observations: the least-squares design over the per-pose means
    (`fit`), the equations of every repetition (`every`, for residuals) and the range-of-motion bounds
    (`bounds`: one row per observation and joint with parameters, theta = bounds.D u + theta0)."""

    def __init__(
        self,
        profile: GloveProfile,
        obs: Observations,
        col: dict[str, int],
        ref: np.ndarray,
        floor: np.ndarray,
        limits_deg: np.ndarray,
    ) -> None:
        self.profile, self.obs, self.col, self.ref, self.floor, self.limits_deg = (
            profile, obs, col, ref, floor, limits_deg
        )  # fmt: skip
        # fitted on one observation per pose (the mean of its repetitions): repetitions of one pose add no
        # independent direction, and a direction only they would fix is open, not a fit to their scatter
        self.means = per_pose(obs)
        self.fit, self.every = _Design(profile, self.means, col, ref), _Design(profile, obs, col, ref)
        self.bounds = _Design(profile, Observations(obs.poses, obs.values, np.zeros_like(obs.targets)), col, ref)
        self.theta0 = -self.bounds.r  # (rows,) [deg] the joint's offset_deg (the rows' targets were 0)

    def solve(self, without: str | None = None) -> _Solved:
        """The bounded fit, optionally with one pose left out (its equations and its bounds)."""
        fit, bounds = self.fit, self.bounds
        keep = np.array(self.means.poses)[fit.row_obs] != without
        D, r, row_joint, row_obs = fit.D[keep], fit.r[keep], fit.row_joint[keep], fit.row_obs[keep]
        poses = [p for p in self.means.poses if p != without]

        def moves(ch: str, joints: list[str]) -> bool:
            """Whether channel ch varies beyond its noise across the equations of these joints."""
            seen = self.means.values[row_obs[np.isin(row_joint, joints)], self.col[ch]]
            return len(seen) > 0 and float(np.ptp(seen)) > self.floor[self.col[ch]]

        free = np.array([not ch or moves(ch, joints) for ch, joints in fit.moved_by])
        scale = np.linalg.norm(D[:, free], axis=0)
        scale[scale == 0] = 1.0
        in_bounds = np.array(self.obs.poses)[bounds.row_obs] != without
        B, joint_of = bounds.D[in_bounds], bounds.row_joint[in_bounds]
        at = np.array([joint_index(j) for j in joint_of], dtype=int)
        lo, hi = self.limits_deg[at, 0] - ROM_MARGIN_DEG, self.limits_deg[at, 1] + ROM_MARGIN_DEG
        theta_nom = B @ fit.u_nom + self.theta0[in_bounds]
        Bs = B[:, free] / scale
        x, x_free, null, feasible = bounded_lstsq(
            D[:, free] / scale,
            r - D @ fit.u_nom,
            np.vstack([Bs, -Bs]),
            np.concatenate([hi - theta_nom, theta_nom - lo]),
        )
        outside = _outside_deg(theta_nom + Bs @ x_free, joint_of, self.limits_deg)  # of the unbounded fit
        held = {
            j: float(outside[joint_of == j].max())
            for j in JOINT_NAMES
            if (joint_of == j).any() and outside[joint_of == j].max() > ROM_MARGIN_DEG
        }
        u = fit.u_nom.copy()
        u[free] += x / scale
        return _Solved(u, poses, fit, free, scale, null, held, feasible)


def _outside_deg(theta: np.ndarray, joints: np.ndarray, limits_deg: np.ndarray) -> np.ndarray:
    """How far [deg] each angle theta (k,) of the named joints (k,) lies outside the range of motion (0 inside)."""
    at = np.array([joint_index(j) for j in joints], dtype=int)
    return np.maximum(np.maximum(theta - limits_deg[at, 1], limits_deg[at, 0] - theta), 0.0)


def bounded_lstsq(
    E: np.ndarray, f: np.ndarray, C: np.ndarray, d: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, bool]:
    """min |E x - f| subject to C x <= d, over the row space of E (the directions E leaves open, singular
    values below RCOND of the largest, stay 0: lstsq's minimum norm). E (m, n), f (m,), C (p, n), d (p,).

    Returns (x, x_unbounded, open directions (k, n), whether C x <= d could be met: if not, x is x_unbounded).
    Least distance programming by non-negative least squares (Lawson and Hanson): with E = U S V^T and
    z = S V^T x - U^T f the problem is min |z| subject to A z <= d - C x0 (A = C V S^-1), whose solution
    is read off the residual of one NNLS problem in the constraints' dual variables."""
    from scipy.optimize import nnls  # here: the glove's node, which imports this module's poses, needs no scipy

    m, n = E.shape
    if n == 0:
        return np.zeros(0), np.zeros(0), np.zeros((0, 0)), bool(np.all(d >= -1e-9))
    # zero rows change no singular vector and give E at least n rows, so the thin SVD holds every direction
    U, s, Vt = np.linalg.svd(np.vstack([E, np.zeros((max(n - m, 0), n))]), full_matrices=False)
    U = U[:m]
    rank = int(np.sum(s > RCOND * s[0])) if len(s) and s[0] > 0 else 0
    V, s, g = Vt[:rank].T, s[:rank], U[:, :rank].T @ f
    x0 = V @ (g / s)
    slack = d - C @ x0
    if not len(d) or slack.min() >= 0:
        return x0, x0, Vt[rank:], True
    A = (C @ V) / s  # (p, rank)
    M = np.vstack([-A.T, -slack[None, :]])  # the LDP  -A z >= -slack  as  NNLS  min |M w - e_last|, w >= 0
    e = np.zeros(rank + 1)
    e[-1] = 1.0
    w, _ = nnls(M, e, maxiter=50 * M.shape[1])
    res = M @ w - e
    if abs(res[-1]) < 1e-10:
        return x0, x0, Vt[rank:], False  # incompatible bounds
    x = x0 + V @ ((-res[:-1] / res[-1]) / s)
    return x, x0, Vt[rank:], True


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
    lines += ["", "# per channel: rms residual of each pose over the joints the channel drives [deg]"]
    for ch, poses in report.residual_pose_deg.items():
        if poses:
            lines.append(
                f"pose_residual_deg.{key(ch)} = {{ " + ", ".join(f"{p} = {num(r)}" for p, r in poses.items()) + " }"
            )
    lines += [
        "",
        f"# poses to perform again (a pose residual above {REDO_DEG:g} deg): channel = the rms [deg] of its other",
    ]
    lines += ["# poses fitted without this one (nan: no single pose explains the channel's residual)"]
    lines += [f"redo.{p} = {{ " + ", ".join(f"{key(c)} = {num(r)}" for c, r in chs.items()) + " }"
              for p, chs in report.redo.items()]  # fmt: skip
    lines += ["", "# joints the range of motion held: how far [deg] the unbounded fit put an observation outside it"]
    lines += [f"held_to_range.{j} = {num(x)}" for j, x in report.held_to_range.items()]
    lines.append(f"range_unmet = {'true' if report.range_unmet else 'false'}")
    return "\n".join(lines) + "\n"
