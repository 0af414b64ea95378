"""Calibrating a glove profile from a labelled raw recording (app/glove/calibration.py, `handmap calibrate`).

On a CyberGlove II recording the tests synthesize from known angles (tests/raw_glove.py: random gains,
signs and offsets per sensor, cross-talk of the thumb sensors, between-finger abduction sensors, noise;
fixed seed): calibrating on the first two repetitions of the protocol and applying the result to the
last two recovers the true angles within the stated error, each single-finger movement moves that
finger most, and the angles stay inside the range of motion. Too few poses and a sensor that never
moved are named; the calibration file reads back as it was fitted.

The fit is bounded by the range of motion: a glove that reads the PIP joints hyperextended in two
extension poses (ten repetitions, calibrated on three, judged on seven) still calibrates to angles
inside it, where the unbounded least squares does not, and the report names those two poses to
redo; a clean recording gives the glove's true gains and the same numbers as a closed-form line fit.
The bounded solver agrees with scipy's bounded-variable least squares on box bounds.
"""

from __future__ import annotations

import csv
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from deadlines import deadline_s
from raw_glove import PROFILE, Recording, synthesize
from zenoh_util import REPO

from app.errors import GloveProfileError
from app.glove.calibration import (
    REDO_DEG,
    ROM_MARGIN_DEG,
    bounded_lstsq,
    calibration_toml,
    fit_calibration,
    observations,
    per_pose,
    pose_angles,
    write_calibration,
)
from app.glove.profile import load_calibration, load_profile
from app.glove.raw import RawRecording, raw_angles
from app.joints import FINGERS, JOINT_NAMES, joint_index

MAX_ERROR_DEG = 5.0  # the stated error: largest |recovered - true| of any joint, any sample of later repetitions
RMS_ERROR_DEG = 1.0  # and its rms over all joints and samples
USED = [PROFILE.channels.index(c) for c in PROFILE.used]


@pytest.fixture(scope="module")
def recording(limits_deg: np.ndarray) -> Recording:
    return synthesize(limits_deg, reps=4, seed=7)


def part(rec: Recording, rows: np.ndarray) -> RawRecording:
    return RawRecording(
        rec.t[rows], PROFILE.used, rec.raw[rows][:, USED], [rec.labels[i] for i in np.flatnonzero(rows)]
    )


def recovered(rec: Recording, limits_deg: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Calibrated on repetitions 0 and 1: (rows of repetitions 2 and 3, their recovered angles [deg])."""
    report = fit_calibration(PROFILE, part(rec, rec.rep < 2), limits_deg)
    later = rec.rep >= 2
    return later, np.degrees(PROFILE.channel_map(report.calibration)(rec.raw[later][:, USED]))


def test_calibration_recovers_the_angles_of_later_repetitions(recording: Recording, limits_deg: np.ndarray) -> None:
    later, theta = recovered(recording, limits_deg)
    error = theta - recording.theta[later]
    assert np.abs(error).max() < MAX_ERROR_DEG, np.abs(error).max(axis=0).round(2)
    assert np.sqrt(np.mean(error**2)) < RMS_ERROR_DEG
    uncalibrated = np.degrees(PROFILE.channel_map()(recording.raw[later][:, USED])) - recording.theta[later]
    assert np.abs(uncalibrated).max() > 20 * MAX_ERROR_DEG  # the profile alone is far off: the fit did the work


@pytest.mark.parametrize("finger", FINGERS)
def test_a_single_finger_movement_moves_that_finger_most(
    finger: str, recording: Recording, limits_deg: np.ndarray
) -> None:
    later, theta = recovered(recording, limits_deg)
    labels = np.array(recording.labels)[later]
    pose = "thumb_flex" if finger == "thumb" else f"{finger}_flex"
    moving = theta[labels == pose]
    rest = theta[labels == "rest"].mean(axis=0)
    flexion = np.abs(moving - rest).reshape(-1, 5, 4)[:, :, 1:].sum(axis=2).max(axis=0)  # (5,) per finger [deg]
    assert FINGERS[int(np.argmax(flexion))] == finger, flexion.round(1)
    others = np.delete(flexion, FINGERS.index(finger))
    assert others.max() < 3 * MAX_ERROR_DEG < flexion.max() / 5, flexion.round(1)  # small against the movement
    lo, hi = limits_deg[:, 0] - MAX_ERROR_DEG, limits_deg[:, 1] + MAX_ERROR_DEG
    assert np.all(theta >= lo) and np.all(theta <= hi)  # inside the range of motion (within the stated error)


def test_a_pose_is_observed_at_its_extreme_not_its_mean(recording: Recording, limits_deg: np.ndarray) -> None:
    obs = observations(PROFILE, part(recording, recording.rep == 0), limits_deg)
    fist = obs.values[obs.poses.index("fist")]
    rows = np.flatnonzero((np.array(recording.labels) == "fist") & (recording.rep == 0))
    k = PROFILE.used.index("IndexMPJ")
    held = recording.raw[rows][:, USED][:, k]
    peak = held[np.argmax(np.abs(held - held[0]))]
    assert abs(fist[k] - peak) < 3 * 0.3 + 0.05 * abs(peak - held[0])  # at the hold, within the noise
    assert abs(fist[k] - held.mean()) > 0.2 * abs(peak - held[0])  # not the segment's mean


def test_too_few_poses_names_the_joints_that_stay_undetermined(recording: Recording, limits_deg: np.ndarray) -> None:
    rows = (recording.rep == 0) & np.isin(recording.labels, ["", "rest", "fist"])
    with pytest.raises(GloveProfileError, match="undetermined") as caught:
        fit_calibration(PROFILE, part(recording, rows), limits_deg)
    message = str(caught.value)
    for joint in ("thumb_abd", "thumb_mcp", "index_abd", "ring_abd", "little_abd"):
        assert joint in message
    assert "index_abd (add: spread)" in message and "thumb_abd (add: thumb_abd, thumb_add)" in message
    assert "index_mcp" not in message  # rest and fist determine the flexions of the four fingers
    report = fit_calibration(PROFILE, part(recording, rows), limits_deg, partial=True)
    assert set(report.undetermined) == {
        "thumb_abd",
        "thumb_mcp",
        "thumb_pip",
        "thumb_dip",
        "index_abd",
        "ring_abd",
        "little_abd",
    }
    # the thumb moves in the fist, but the fist leaves its angles free: it moved, and is still undetermined
    assert set(report.never_moved) == {"MiddleIndexAb", "RingMiddleAb", "PinkieRingAb"}


def test_repetitions_of_one_pose_do_not_determine_more(limits_deg: np.ndarray) -> None:
    """Two thumb poses repeated twice: four observations, but two directions for the thumb's abduction sensor
    (gain, offset, coupling: three unknowns); its scatter must not be fitted as if it were information."""
    rec = synthesize(limits_deg, reps=2, seed=5, poses=("fist", "spread", "thumb_abd", "thumb_flex"))
    report = fit_calibration(PROFILE, part(rec, rec.rep >= 0), limits_deg, partial=True)
    assert report.undetermined == {"thumb_abd": "add: thumb_add", "thumb_mcp": "add: thumb_ext"}


def test_a_sensor_that_never_moves_is_warned_about(recording: Recording, limits_deg: np.ndarray) -> None:
    stuck = part(recording, recording.rep < 2)
    k = PROFILE.used.index("RingPIJ")
    values = stuck.values.copy()
    values[:, k] = 128.0 + np.random.default_rng(1).normal(0.0, 0.3, len(values))
    report = fit_calibration(
        PROFILE, RawRecording(stuck.t, stuck.channels, values, stuck.labels), limits_deg, partial=True
    )
    assert report.never_moved == ("RingPIJ",)
    assert list(report.undetermined) == ["ring_pip"]
    assert "warning: channel RingPIJ never moved in the recording" in report.lines()
    assert "undetermined: ring_pip (its channels did not move enough in fist, ring_flex)" in report.lines()


def test_pose_angles_come_from_the_range_of_motion(limits_deg: np.ndarray) -> None:
    assert np.all(pose_angles("rest", limits_deg) == 0)
    fist = pose_angles("fist", limits_deg)
    assert fist[joint_index("index_pip")] == limits_deg[joint_index("index_pip"), 0] and np.isnan(fist[:4]).all()
    assert pose_angles("thumb_abd", limits_deg)[0] == pytest.approx(-30.0)  # away from the index
    assert pose_angles("thumb_add", limits_deg)[0] == pytest.approx(30.0)
    ext = pose_angles("ring_ext", limits_deg)
    assert ext[joint_index("ring_mcp")] == limits_deg[joint_index("ring_mcp"), 1] and ext[joint_index("index_mcp")] == 0
    with pytest.raises(GloveProfileError, match="valid: rest, fist, spread"):
        pose_angles("wave", limits_deg)


def test_the_calibration_file_reads_back_as_fitted(
    tmp_path: Path, recording: Recording, limits_deg: np.ndarray
) -> None:
    report = fit_calibration(PROFILE, part(recording, recording.rep < 2), limits_deg)
    write_calibration(tmp_path / "cal.toml", PROFILE, report, "synthetic")
    again = PROFILE.channel_map(load_calibration(tmp_path / "cal.toml", PROFILE))
    fitted = PROFILE.channel_map(report.calibration)
    assert np.allclose(again.A, fitted.A, rtol=1e-12, atol=0) and np.allclose(again.b, fitted.b, rtol=1e-12, atol=1e-15)
    with pytest.raises(GloveProfileError, match="for glove profile 'cyberglove2', not 'manus'"):
        load_calibration(tmp_path / "cal.toml", load_profile("manus"))


BIAS_DEG = 30.0  # how far the glove reads the PIP joint hyperextended in the biased poses
BIASED = {"index_ext": {"index_pip": BIAS_DEG}, "ring_ext": {"ring_pip": BIAS_DEG}}


@pytest.fixture(scope="module")
def biased(limits_deg: np.ndarray) -> Recording:
    """Ten repetitions by a glove that rucks over the index and ring PIP joints in their extension poses."""
    return synthesize(limits_deg, reps=10, seed=11, bias=BIASED)


def outside_deg(theta: np.ndarray, limits_deg: np.ndarray) -> np.ndarray:
    """How far [deg] each angle (..., 20) lies outside limits_deg (20, 2) (or one joint's: (...), (2,)); 0 inside."""
    return np.maximum(np.maximum(theta - limits_deg[..., 1], limits_deg[..., 0] - theta), 0.0)


def line_fit(x: np.ndarray, y: np.ndarray) -> tuple[float, float]:
    """Closed-form least-squares line y = a x + b."""
    a = float(np.sum((x - x.mean()) * (y - y.mean())) / np.sum((x - x.mean()) ** 2))
    return a, float(y.mean() - a * x.mean())


def test_a_hyperextension_bias_calibrates_inside_the_range_of_motion(biased: Recording, limits_deg: np.ndarray) -> None:
    report = fit_calibration(PROFILE, part(biased, biased.rep < 3), limits_deg)
    later = biased.rep >= 3
    theta = np.degrees(PROFILE.channel_map(report.calibration)(biased.raw[later][:, USED]))
    assert outside_deg(theta, limits_deg).max() < ROM_MARGIN_DEG + 2.0, outside_deg(theta, limits_deg).max(axis=0)
    assert set(report.held_to_range) == {"index_pip", "ring_pip"}
    assert min(report.held_to_range.values()) > 10.0  # unbounded, the extension poses read far beyond it
    # the unbounded fit of the same observations, in closed form: IndexPIJ alone drives index_pip (sign -1)
    means = per_pose(observations(PROFILE, part(biased, biased.rep < 3), limits_deg))
    k, j = PROFILE.used.index("IndexPIJ"), joint_index("index_pip")
    gain, offset = line_fit(means.values[:, k], -means.targets[:, j])
    unbounded = -(gain * biased.raw[later][:, USED][:, k] + offset)
    assert outside_deg(unbounded, limits_deg[j]).max() > 10.0  # where the range of motion made the difference
    # every joint the bias does not touch still comes out right
    error = np.abs(theta - biased.theta[later]).max(axis=0)
    untouched = [i for i, name in enumerate(JOINT_NAMES) if name not in ("index_pip", "ring_pip")]
    assert error[untouched].max() < 2 * MAX_ERROR_DEG, dict(zip(JOINT_NAMES, error.round(1), strict=True))


def test_the_report_names_the_pose_to_redo(tmp_path: Path, biased: Recording, limits_deg: np.ndarray) -> None:
    report = fit_calibration(PROFILE, part(biased, biased.rep < 3), limits_deg)
    assert set(report.redo) == {"index_ext", "ring_ext"}
    assert report.redo["index_ext"].keys() == {"IndexPIJ"} and report.redo["ring_ext"].keys() == {"RingPIJ"}
    assert all(r < REDO_DEG for chs in report.redo.values() for r in chs.values())  # the others agree without it
    assert report.residual_channel_deg["IndexPIJ"] > REDO_DEG > report.residual_channel_deg["IndexMPJ"]
    assert max(report.residual_pose_deg["IndexPIJ"].values()) > REDO_DEG
    assert max(report.residual_pose_deg["MiddlePIJ"].values()) < REDO_DEG
    assert any(line.startswith("redo pose index_ext: IndexPIJ residual") for line in report.lines())
    write_calibration(tmp_path / "cal.toml", PROFILE, report, "biased")
    text = (tmp_path / "cal.toml").read_text()
    assert 'redo.index_ext = { "IndexPIJ" = ' in text and "held_to_range.index_pip = " in text
    assert 'pose_residual_deg."IndexPIJ" = { rest = ' in text
    plain = synthesize(limits_deg, reps=3, seed=11)
    report = fit_calibration(PROFILE, part(plain, plain.rep >= 0), limits_deg)
    assert report.redo == {} and report.held_to_range == {} and not report.range_unmet
    assert not any(line.startswith(("redo", "held")) for line in report.lines())


def test_single_finger_movements_with_hyperextension_stay_inside_and_name_the_extensions(
    limits_deg: np.ndarray,
) -> None:
    """Rest and twelve single-finger movements (no fist, no spread: the abductions stay undetermined), ten
    repetitions, calibrated on three and judged on seven; the glove reads every PIP hyperextended (15 to 30
    deg) in that finger's extension."""
    moves = tuple(f"{f}_{m}" for f in FINGERS[1:] for m in ("flex", "ext"))
    moves += ("thumb_abd", "thumb_add", "thumb_flex", "thumb_ext")
    bias = {f"{f}_ext": {f"{f}_pip": deg} for f, deg in zip(FINGERS[1:], (30.0, 15.0, 25.0, 20.0), strict=True)}
    rec = synthesize(limits_deg, reps=10, seed=11, poses=("rest", *moves), bias=bias)
    report = fit_calibration(PROFILE, part(rec, rec.rep < 3), limits_deg, partial=True)
    assert set(report.undetermined) == {"index_abd", "ring_abd", "little_abd"}
    later = rec.rep >= 3
    theta = np.degrees(PROFILE.channel_map(report.calibration)(rec.raw[later][:, USED]))
    sensed = [j for j, name in enumerate(JOINT_NAMES) if name not in report.undetermined]
    assert outside_deg(theta, limits_deg)[:, sensed].max() < ROM_MARGIN_DEG + 2.0
    assert report.redo.keys() == set(bias)  # the extension, not the flexion (without which all is straight)
    assert {c for chs in report.redo.values() for c in chs} == {"IndexPIJ", "MiddlePIJ", "RingPIJ", "PinkiePIJ"}


@pytest.mark.parametrize(
    ("bias", "pose", "channel"),
    [
        ({"index_flex": {"index_pip": 50.0}}, "index_flex", "IndexPIJ"),  # flexed half-way: short of the pose
        ({"fist": {"middle_mcp": 40.0}}, "fist", "MiddleMPJ"),
        ({"rest": {"ring_dip": -25.0}}, "rest", "RingDIJ"),  # a curled rest: the others all agree without it
    ],
)
def test_the_pose_the_others_disagree_with_is_named(
    bias: dict[str, dict[str, float]], pose: str, channel: str, limits_deg: np.ndarray
) -> None:
    rec = synthesize(limits_deg, reps=3, seed=11, bias=bias)
    report = fit_calibration(PROFILE, part(rec, rec.rep >= 0), limits_deg)
    assert report.redo.keys() == {pose} and report.redo[pose].keys() == {channel}, report.redo


def test_a_clean_recording_gives_the_true_gains(limits_deg: np.ndarray) -> None:
    rec = synthesize(limits_deg, reps=3, seed=11, reach=(1.0, 1.0))  # the operator reaches every pose
    recording = part(rec, rec.rep >= 0)
    cal = fit_calibration(PROFILE, recording, limits_deg).calibration
    # every sensor reads one joint (sign -1 in the profile), but the thumb's abduction and rotation sensors
    # mix two: inverting [[1, 0.25], [0.2, 1]] scales both by 1 / 0.95
    true = {c: (1 / 0.95 if c in ("ThumbAb", "ThumbRotate") else 1.0) / rec.gain[PROFILE.channels.index(c)]
            for c in PROFILE.used}  # fmt: skip
    for ch in PROFILE.used:
        assert cal.gains[ch] == pytest.approx(true[ch], rel=0.015), ch
    means = per_pose(observations(PROFILE, recording, limits_deg))
    for finger, glove in (("index", "Index"), ("middle", "Middle"), ("ring", "Ring"), ("little", "Pinkie")):
        for joint, sensor in (("mcp", "MPJ"), ("pip", "PIJ"), ("dip", "DIJ")):
            ch, j = f"{glove}{sensor}", joint_index(f"{finger}_{joint}")
            fixed = ~np.isnan(means.targets[:, j])
            gain, offset = line_fit(means.values[fixed, PROFILE.used.index(ch)], -means.targets[fixed, j])
            assert cal.gains[ch] == pytest.approx(gain, rel=1e-9) and cal.offsets[ch] == pytest.approx(offset, rel=1e-9)


def test_bounded_least_squares_agrees_with_scipys_on_box_bounds() -> None:
    from scipy.optimize import lsq_linear

    rng = np.random.default_rng(3)
    bound = 0
    for _ in range(40):
        m, n = rng.integers(4, 12), rng.integers(1, 5)
        E, f = rng.normal(size=(m, n)), rng.normal(size=m) * 3
        lo, hi = -rng.uniform(0.0, 1.0, n), rng.uniform(0.0, 1.0, n)
        x, x0, null, feasible = bounded_lstsq(E, f, np.vstack([np.eye(n), -np.eye(n)]), np.concatenate([hi, -lo]))
        expected = lsq_linear(E, f, bounds=(lo, hi), method="bvls", tol=1e-12).x
        assert feasible and null.shape == (0, n)
        assert np.allclose(x, expected, atol=1e-8), (x, expected)
        assert np.allclose(x0, np.linalg.lstsq(E, f, rcond=None)[0], atol=1e-10)
        bound += not np.allclose(x, x0)
    assert bound > 20  # most problems had their bounds active
    E = np.ones((3, 1))
    x, x0, _, feasible = bounded_lstsq(E, np.ones(3), np.array([[1.0], [-1.0]]), np.array([-1.0, -1.0]))
    assert not feasible and x == pytest.approx(x0)  # x <= -1 and x >= 1: nothing meets both


def test_a_calibration_file_of_an_earlier_handmap_still_reads(
    tmp_path: Path, recording: Recording, limits_deg: np.ndarray
) -> None:
    """A file written before the report carried pose residuals, redo and held_to_range reads the same."""
    report = fit_calibration(PROFILE, part(recording, recording.rep < 2), limits_deg)
    text = calibration_toml(PROFILE, report, "synthetic")
    new = ("pose_residual_deg.", "redo.", "held_to_range.", "range_unmet")
    older = "\n".join(line for line in text.splitlines() if not line.startswith(new))
    assert older != text and "pose_residual_deg" not in older
    (tmp_path / "old.toml").write_text(older)
    assert load_calibration(tmp_path / "old.toml", PROFILE) == report.calibration


def write_raw_csv(path: Path, rec: Recording, rows: np.ndarray, label: str = "pose") -> None:
    with path.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["t", *PROFILE.channels, label])
        for i in np.flatnonzero(rows):
            w.writerow([f"{rec.t[i]:.4f}", *[f"{v:.4f}" for v in rec.raw[i]], rec.labels[i]])


def handmap(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "app.cli", *args], cwd=REPO, capture_output=True, text=True, timeout=deadline_s(300)
    )


@pytest.mark.process
def test_handmap_calibrate_then_glove_to_csv(tmp_path: Path, recording: Recording) -> None:
    write_raw_csv(tmp_path / "calib.csv", recording, recording.rep < 2)
    write_raw_csv(tmp_path / "later.csv", recording, recording.rep >= 2)
    done = handmap("calibrate", str(tmp_path / "calib.csv"), "--profile", "cyberglove2", "--labels", "pose",
                   "-o", str(tmp_path / "cal.toml"))  # fmt: skip
    assert done.returncode == 0, done.stderr
    assert "ThumbAb: gain" in done.stdout and "thumb_abd coupling: ThumbRotate" in done.stdout
    assert "undetermined" not in done.stdout and "warning" not in done.stdout
    done = handmap("glove", "--profile", "cyberglove2", "--calibration", str(tmp_path / "cal.toml"),
                   "--raw", str(tmp_path / "later.csv"), "--to-csv", str(tmp_path / "traj.csv"))  # fmt: skip
    assert done.returncode == 0, done.stderr
    from app.trajectory import read_trajectory

    t, theta = read_trajectory(tmp_path / "traj.csv")
    assert np.allclose(t, recording.t[recording.rep >= 2], atol=1e-4)
    assert np.abs(np.degrees(theta) - recording.theta[recording.rep >= 2]).max() < MAX_ERROR_DEG
    assert np.allclose(theta, raw_angles(tmp_path / "later.csv", PROFILE, tmp_path / "cal.toml")[1], atol=1e-8)


@pytest.mark.process
def test_handmap_calibrate_with_too_few_poses_fails_naming_them(tmp_path: Path, recording: Recording) -> None:
    rows = (recording.rep == 0) & np.isin(recording.labels, ["", "rest", "fist", "spread"])
    write_raw_csv(tmp_path / "calib.csv", recording, rows)
    args = ["calibrate", str(tmp_path / "calib.csv"), "--profile", "cyberglove2", "--labels", "pose"]
    done = handmap(*args, "-o", str(tmp_path / "cal.toml"))
    assert done.returncode == 2 and "Traceback" not in done.stderr
    assert "too few poses" in done.stderr and "thumb_abd (add: thumb_abd, thumb_add)" in done.stderr
    assert not (tmp_path / "cal.toml").exists()
    done = handmap(*args, "-o", str(tmp_path / "cal.toml"), "--partial")
    assert done.returncode == 0 and "undetermined: thumb_abd" in done.stdout
    assert 'undetermined = ["thumb_abd"' in (tmp_path / "cal.toml").read_text()
