"""Calibrating a glove profile from a labelled raw recording (app/glove/calibration.py, `handmap calibrate`).

On a CyberGlove II recording the tests synthesize from known angles (tests/raw_glove.py: random gains,
signs and offsets per sensor, cross-talk of the thumb sensors, between-finger abduction sensors, noise;
fixed seed): calibrating on the first two repetitions of the protocol and applying the result to the
last two recovers the true angles within the stated error, each single-finger movement moves that
finger most, and the angles stay inside the range of motion. Too few poses and a sensor that never
moved are named; the calibration file reads back as it was fitted.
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
from app.glove.calibration import fit_calibration, observations, pose_angles, write_calibration
from app.glove.profile import load_calibration, load_profile
from app.glove.raw import RawRecording, raw_angles
from app.joints import FINGERS, joint_index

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
