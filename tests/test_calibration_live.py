"""Calibrating while the glove runs: the recorder of labelled takes (app/glove/pose_recorder.py) and the
raw-glove node's calibration queryable (app/glove/listen.py, `<prefix>/<hand>/glove/calibration`).

On the synthesized CyberGlove II recording (tests/raw_glove.py, fixed seed): takes of seven poses of one
repetition (the others skipped, one redone) join into a labelled recording whose fit is the fit of the
raw CSV it writes (what `handmap calibrate` reads) and recovers the angles of later repetitions within
test_calibration's bounds; a take with too few samples is refused and keeps the old one. Over real
Zenoh: bad raw samples are counted by reason, never kept; the node applies a good calibration sent to
its queryable and publishes the true angles, and refuses one for another profile, malformed TOML, text
that is not UTF-8, an unknown channel and a value that is not a number, with the reason, keeping its
calibration. The options of `handmap serve` / `demo` that show the wizard.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import orjson
import pytest
from deadlines import deadline_s, wait_until
from node_util import KEYS, recording
from raw_glove import PROFILE, SUBSET, Recording, pose_rows, raw_message, synthesize
from test_calibration import MAX_ERROR_DEG, RMS_ERROR_DEG, USED
from zenoh_util import endpoint, free_port, session, session_pair, wait_matched

from app.cli import build_parser
from app.commands.dashboard_options import dashboard_config_from_args, stack_config_from_args
from app.dashboard.assets import DashboardError
from app.dashboard.calibration import CalibrationConfig
from app.errors import GloveProfileError
from app.glove.calibration import POSES, calibration_toml, fit_calibration
from app.glove.listen import RawGloveNode
from app.glove.pose_recorder import MIN_TAKE_SAMPLES, PoseRecorder
from app.glove.raw import RawSample, read_raw, write_raw
from app.transport.keys import KeyExprError
from app.transport.query import ask
from app.transport.session import COMMAND, SessionConfig, declare_publisher

RAW_KEY = "lab/cyberglove/raw"


@pytest.fixture(scope="module")
def rec(limits_deg: np.ndarray) -> Recording:
    return synthesize(limits_deg, reps=4, seed=7)


def take(recorder: PoseRecorder, rec: Recording, pose: str, rep: int = 0) -> tuple[str, int]:
    """Record one take of `pose` from repetition `rep`, the samples handed over as a subscriber would."""
    recorder.start(pose)
    for i in pose_rows(rec, pose, rep):
        recorder.add(RawSample(float(rec.t[i]), rec.raw[i, USED]))
    return recorder.stop()


def recovery_error_deg(calibration_map, rec: Recording) -> np.ndarray:
    """|recovered - true| [deg] over repetitions 2 and 3 through a channel map."""
    later = rec.rep >= 2
    return np.abs(np.degrees(calibration_map(rec.raw[later][:, USED])) - rec.theta[later])


def test_takes_join_into_a_recording_that_fits_as_its_csv_does(tmp_path: Path, rec: Recording, limits_deg) -> None:
    recorder = PoseRecorder(PROFILE, RAW_KEY)
    for pose in SUBSET:
        while (next_pose := recorder.next_pose()) not in (pose, None):
            recorder.skip(next_pose)  # the single-finger poses are left out
        rep = 1 if pose == "fist" else 0  # a first attempt at the fist, redone below
        name, n = take(recorder, rec, pose, rep)
        assert name == pose and n == len(pose_rows(rec, pose, rep))
    take(recorder, rec, "fist")  # redo: replaces the first take and goes to the end
    status = recorder.status()
    assert list(status.takes) == [p for p in SUBSET if p != "fist"] + ["fist"]
    assert set(status.skipped) == set(POSES) - set(SUBSET) and recorder.next_pose() is None
    joined = recorder.recording()
    assert joined.labels is not None and joined.labels.count("fist") == len(pose_rows(rec, "fist"))
    report = fit_calibration(PROFILE, joined, limits_deg)  # not partial: every joint is determined
    error = recovery_error_deg(PROFILE.channel_map(report.calibration), rec)
    assert error.max() < MAX_ERROR_DEG and np.sqrt(np.mean(error**2)) < RMS_ERROR_DEG
    # the raw CSV the wizard saves is what `handmap calibrate` reads, and fits the same
    write_raw(tmp_path / "takes.csv", joined, "pose")
    again = fit_calibration(PROFILE, read_raw(tmp_path / "takes.csv", PROFILE, label_column="pose"), limits_deg)
    assert again.calibration == report.calibration and again.residual_channel_deg == report.residual_channel_deg


@pytest.mark.process
def test_a_take_is_checked_and_a_short_one_keeps_the_old_take(rec: Recording) -> None:
    recorder = PoseRecorder(PROFILE, RAW_KEY)
    with pytest.raises(GloveProfileError, match="press Record first"):
        recorder.stop()
    with pytest.raises(GloveProfileError, match="valid: rest, fist"):
        recorder.start("wave")
    with pytest.raises(GloveProfileError, match="no pose recorded yet"):
        recorder.recording()
    take(recorder, rec, "rest")
    recorder.start("rest")
    with pytest.raises(GloveProfileError, match="rest is being recorded: stop it first"):
        recorder.start("fist")
    for i in range(MIN_TAKE_SAMPLES - 1):
        recorder.add(RawSample(100.0 + i, rec.raw[0, USED]))
    recorder.add(RawSample(100.0, rec.raw[0, USED]))  # not after the previous sample: left out, counted
    with pytest.raises(GloveProfileError, match=f"only {MIN_TAKE_SAMPLES - 1} samples arrived.*{RAW_KEY}"):
        recorder.stop()
    status = recorder.status()
    assert status.takes == {"rest": len(pose_rows(rec, "rest"))} and status.out_of_order == 1
    assert status.recording is None
    recorder.add(RawSample(200.0, rec.raw[0, USED]))  # no take open: not kept
    assert recorder.status().takes == {"rest": len(pose_rows(rec, "rest"))}
    assert recorder.next_pose() == "fist" and recorder.next_pose(after="thumb_ext") == "fist"  # wraps


@pytest.mark.process
def test_the_recorder_over_zenoh_counts_bad_samples_and_keeps_good_ones_of_the_open_take(rec: Recording) -> None:
    with session_pair() as (hub, peer, _):
        recorder = PoseRecorder(PROFILE, RAW_KEY)
        subscriber = recorder.subscribe(peer)
        publisher = declare_publisher(hub, RAW_KEY, COMMAND)
        try:

            def heard() -> bool:  # the subscription reached the publisher: a sample comes through
                publisher.put(raw_message(rec, 0))
                return wait_until(lambda: recorder.status().raw.received > 0, timeout=0.2)

            assert wait_until(heard, timeout=30)
            recorder.start("fist")
            rows = pose_rows(rec, "fist")
            for k, i in enumerate(rows):
                publisher.put(raw_message(rec, i))
                if k == 5:
                    for bad in (b"{", b'{"t": 1.0}', orjson.dumps({"t": 1.0, "channels": {"Wrist": 1.0}})):
                        publisher.put(bad)
            assert wait_until(lambda: recorder.status().open_samples == len(rows), timeout=20)
            assert recorder.stop() == ("fist", len(rows))
            status = recorder.status()
        finally:
            subscriber.undeclare()
    assert status.raw.rejected == 3 and set(status.raw.rejected_by_reason) == {
        "malformed_json",
        "missing_field",
        "unknown_name",
    }
    assert status.last_sample_age_s is not None and status.takes == {"fist": len(rows)}
    assert np.array_equal(recorder.recording().values, rec.raw[rows][:, USED])


def test_the_raw_glove_node_applies_a_calibration_sent_to_it_and_refuses_bad_ones(rec: Recording, limits_deg) -> None:
    recorder = PoseRecorder(PROFILE, RAW_KEY)
    for pose in SUBSET:
        take(recorder, rec, pose)
    good = calibration_toml(PROFILE, fit_calibration(PROFILE, recorder.recording(), limits_deg), "takes.csv")
    port = free_port()
    later = np.flatnonzero(rec.rep >= 2)[::20]
    with session(SessionConfig(listen=(endpoint(port),))) as hub, recording(hub, KEYS.glove_joints) as out:
        node = RawGloveNode(PROFILE, None, RAW_KEY, KEYS, SessionConfig(connect=(endpoint(port),)))
        with node:
            ok, body = ask(hub, KEYS.glove_calibration, timeout=deadline_s(30))
            assert ok and orjson.loads(body) == {
                "profile": "cyberglove2",
                "calibration": "profile weights",
                "applied": 0,
            }
            before = node.map
            for bad, why in (
                (good.replace('profile = "cyberglove2"', 'profile = "manus"'), "for glove profile 'manus'"),
                (good + "channels = [", "not a TOML file"),
                (b"\xff\xfe profile", "not UTF-8"),
                (good.replace('channels."IndexMPJ"', 'channels."IndexMCP"'), "channels.IndexMCP: unknown channel"),
                (good.replace("coupling.thumb_abd =", "coupling.thumb_abd.ThumbRotate ="), "expected a finite number"),
            ):
                payload = bad if isinstance(bad, bytes) else bad.encode()
                ok, body = ask(hub, KEYS.glove_calibration, payload, timeout=deadline_s(5))
                assert not ok and why in orjson.loads(body)["error"], body
                assert node.map is before  # the old calibration stays
            assert node.status().calibrations_refused == 5
            ok, body = ask(hub, KEYS.glove_calibration, good.encode(), timeout=deadline_s(5))
            assert ok and orjson.loads(body)["applied"] == 1 and node.map is not before
            publisher = declare_publisher(hub, RAW_KEY, COMMAND)
            wait_matched(publisher)
            start = out.count(KEYS.glove_joints)
            for n, i in enumerate(later, 1):  # one at a time: the node is newest-wins
                publisher.put(raw_message(rec, i))
                assert wait_until(lambda n=n: out.count(KEYS.glove_joints) >= start + n, timeout=10)
            got = out.joints(KEYS.glove_joints, start)
        status = node.status()
    assert status.calibration.endswith(KEYS.glove_calibration) and status.calibrations_applied == 1
    by_t = {float(rec.t[i]): i for i in later}
    error = np.array([np.degrees(m.position) - rec.theta[by_t[m.extra["t_source"]]] for m in got])
    assert np.abs(error).max() < MAX_ERROR_DEG


def test_the_wizard_options_of_serve_and_demo() -> None:
    parser = build_parser()
    assert dashboard_config_from_args(parser.parse_args(["serve"])).calibration is None
    config = dashboard_config_from_args(parser.parse_args(["demo", "--calibrate-profile", "cyberglove2"]))
    assert config.calibration == CalibrationConfig("cyberglove2", "")  # the key: <prefix>/<hand>/glove/raw
    args = parser.parse_args(["serve", "--calibrate-profile", "manus", "--calibrate-raw", RAW_KEY])
    assert dashboard_config_from_args(args).calibration == CalibrationConfig("manus", RAW_KEY)
    with pytest.raises(DashboardError, match="goes with --calibrate-profile P"):
        dashboard_config_from_args(parser.parse_args(["serve", "--calibrate-raw", RAW_KEY]))
    with pytest.raises(GloveProfileError, match="shipped: cyberglove2, manus, senseglove_dk1"):
        dashboard_config_from_args(parser.parse_args(["serve", "--calibrate-profile", "cyberglove3"]))
    bad = ["serve", "--calibrate-profile", "manus", "--calibrate-raw", "lab/*/raw"]
    with pytest.raises(
        KeyExprError, match=r"--calibrate-raw 'lab/\*/raw': must not contain '\*'.*handmap/right/glove/raw"
    ):
        dashboard_config_from_args(parser.parse_args(bad))
    with pytest.raises(KeyExprError, match="raw_key 'lab//raw': no leading, trailing or doubled '/'"):
        CalibrationConfig("manus", "lab//raw")
    two = ["serve", "--hands", "left,right", "--calibrate-profile", "cyberglove2"]
    hands = stack_config_from_args(parser.parse_args(two), fallback_listen=False).hands
    assert [h.keys.glove_raw for h in hands] == ["handmap/left/glove/raw", "handmap/right/glove/raw"]
    with pytest.raises(DashboardError, match=r"each hand's Calibrate tab listens on its own handmap/<hand>/glove/raw"):
        stack_config_from_args(parser.parse_args([*two, "--calibrate-raw", RAW_KEY]), fallback_listen=False)
