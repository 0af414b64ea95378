"""`handmap camera`: MediaPipe Hands on real footage of a hand (../shared/data), published over real Zenoh
as a glove publishes; its angles checked against the recorded keypoints of the same frames; a video
that cannot be opened and frames without a hand. The wire message of the pictures is checked here too."""

from __future__ import annotations

import base64
import logging
import re
import subprocess
import sys

import imageio.v3 as iio
import numpy as np
import orjson
import pytest
from deadlines import deadline_s, wait_until
from node_util import processes, recording
from shared_data import RECORDED_KEYPOINTS, needs_recorded_video
from zenoh_util import REPO, endpoint, free_port, session

from app.dashboard.camera import decode_picture
from app.glove.keypoints import KeypointAdapter, raw_angles
from app.hands.model import load_hand
from app.transport.camera_image import CameraImage, decode_camera_image, encode_camera_image
from app.transport.codec import DecodeError
from app.transport.keys import Keys
from app.transport.session import SessionConfig

KEYS = Keys()
MOVING = (180, 90)  # frames 180..269 of the filmed hand: every finger flexes and extends (30-110 deg)
CALIBRATION = 10


def camera_util():
    """The clip helpers (they skip the test without OpenCV and mediapipe)."""
    import camera_util

    return camera_util


@pytest.mark.process
@needs_recorded_video
def test_camera_command_gives_angles_that_follow_the_filmed_hand(tmp_path):
    cu = camera_util()
    start, count = MOVING
    clip = cu.write_clip(tmp_path / "moving.avi", cu.recorded_frames(start, count))
    port = free_port()
    with (
        session(SessionConfig(listen=(endpoint(port),))) as hub,
        recording(hub, KEYS.glove_joints, KEYS.camera_image) as rec,
        processes(tmp_path) as start_process,
    ):
        camera = start_process("camera", "camera", "--video", str(clip), "--connect", endpoint(port),
                               "--calibration-frames", str(CALIBRATION))  # fmt: skip
        assert wait_until(lambda: not camera.alive(), timeout=deadline_s(300)), "the camera did not end with its video"
        assert camera.returncode == 0, camera.log_path.read_text()[-3000:]
        assert f"; {count - CALIBRATION + 1} published" in camera.log_path.read_text()  # every frame, the last twice
        messages = rec.joints(KEYS.glove_joints)
        pictures = [decode_camera_image(p) for _, p in rec.raw(KEYS.camera_image)]
    # every frame after the open-hand calibration is published once, in order, as the glove's message (a
    # starved link may drop one: the stream drops, newest wins), then the last pose once more, blocking
    *stream, closing = messages
    frames = [m.extra["frame"] for m in stream]
    assert np.all(np.diff(frames) > 0) and frames[0] >= CALIBRATION and frames[-1] < count, frames
    assert [m.seq for m in stream] == [f - CALIBRATION for f in frames]
    assert (closing.seq, closing.extra["frame"]) == (count - CALIBRATION, count - 1)
    assert len(stream) >= (count - CALIBRATION) // 2, frames  # (a loaded run dropped 1 of 80)
    assert all(m.extra["tracked"] for m in messages)
    assert [m.extra["t_source"] for m in stream] == pytest.approx(np.array(frames) / cu.FPS)
    # ... and the angles follow the recorded keypoints of the same frames, calibrated on the same frames
    human = load_hand("human_default")
    recorded = np.load(RECORDED_KEYPOINTS)[start : start + count]
    expected = np.degrees(KeypointAdapter(human, recorded[:CALIBRATION])(recorded))[frames]
    got = np.degrees(np.array([m.position for m in stream]))
    error = np.abs(got - expected)
    assert np.median(error, axis=0).max() < 3.0, np.round(np.median(error, axis=0), 1)
    moving = np.ptp(expected, axis=0) > 20.0
    assert moving.sum() >= 15, np.round(np.ptp(expected, axis=0))  # the clip moves most joints
    correlation = [np.corrcoef(got[:, j], expected[:, j])[0, 1] for j in np.flatnonzero(moving)]
    assert min(correlation) > 0.9, np.round(correlation, 3)
    # pictures: the last frame's among them, with the counters at that frame
    assert pictures and pictures[-1].frame == count - 1 and pictures[-1].frames == count
    assert pictures[-1].no_hand == 0 and pictures[-1].calibrating == 0 and pictures[-1].tracked
    assert np.all(np.diff([p.seq for p in pictures]) > 0)  # in order (a starved link may drop one before the last)
    # a picture of a tracked frame has the landmarks drawn on it (orange points, app/camera/picture.py)
    rgb = iio.imread(pictures[-1].jpeg, extension=".jpg", mode="RGB").astype(int)
    assert rgb.shape == (180, 320, 3)  # the filmed 1280 x 720, downscaled
    orange = np.abs(rgb - (255, 140, 0)).max(axis=-1) < 50
    assert orange.sum() > 80, orange.sum()  # 162 with the landmarks, 16 without (the yellow duck)


@needs_recorded_video
def test_frames_without_a_hand_are_counted_logged_and_hold_the_last_good_pose(tmp_path, caplog):
    cu = camera_util()  # (skips without OpenCV and mediapipe, which app.camera.node imports)
    from app.camera.node import CameraConfig, CameraNode

    hand = cu.recorded_frames(0, 15)
    clip = cu.write_clip(tmp_path / "hand-then-wall.avi", hand + cu.empty_frames(hand[0], 12))
    port = free_port()
    caplog.set_level(logging.WARNING, logger="app.camera.node")
    with (
        session(SessionConfig(listen=(endpoint(port),))) as hub,
        recording(hub, KEYS.glove_joints, KEYS.camera_image) as rec,
    ):
        config = CameraConfig(video=clip, calibration_frames=5)
        node = CameraNode(config, SessionConfig(connect=(endpoint(port),)))
        with node:
            assert node.wait(deadline_s(120)), node.status()
        status = node.status()
        closing_seq = status.published - 1  # the last pose once more, blocking: it always arrives
        assert wait_until(lambda: rec.joints(KEYS.glove_joints)[-1].seq == closing_seq)
        messages = rec.joints(KEYS.glove_joints)
        last_picture = decode_camera_image(rec.raw(KEYS.camera_image)[-1][1])
    assert (status.frames, status.tracked, status.no_hand, status.calibrating) == (27, 15, 12, 0)
    assert status.published == 10 + 12 + 1  # tracked after the calibration, held, the last once more
    # in order, as sent (the stream drops under congestion: a starved link may lose one)
    frames = [m.extra["frame"] for m in messages]
    assert [m.seq for m in messages[:-1]] == [f - 5 for f in frames[:-1]] and frames[-1] == 26, frames
    assert all(m.extra["tracked"] == (m.extra["frame"] < 15) for m in messages), frames
    for m in messages:
        if not m.extra["tracked"]:  # the last good pose, exactly
            np.testing.assert_array_equal(m.position, status.position)
    assert (last_picture.frame, last_picture.tracked, last_picture.no_hand) == (26, False, 12)
    # counted in the log, at a limited rate: a line for the first, one summing the others at the end
    lines = [r.getMessage() for r in caplog.records if "(no_hand)" in r.getMessage()]
    counts = [int(re.search(r"rejected (\d+) sample", line).group(1)) for line in lines]
    assert sum(counts) == 12 and len(lines) <= 3, lines
    assert "hand-then-wall.avi" in lines[0] and "the last good pose is held" in lines[0]


@pytest.mark.process
def test_a_video_that_cannot_be_opened_is_refused_naming_it_and_the_formats_that_work(tmp_path):
    camera_util()
    not_video = tmp_path / "notes.mp4"
    not_video.write_text("this is not a video\n")
    for path, why in ((not_video, "OpenCV cannot decode it"), (tmp_path / "missing.mp4", "does not exist")):
        proc = subprocess.run(
            [sys.executable, "-m", "app.cli", "camera", "--video", str(path), "--connect", endpoint(free_port())],
            cwd=REPO, capture_output=True, text=True, timeout=deadline_s(120),
        )  # fmt: skip
        assert proc.returncode == 2, proc.stderr[-2000:]
        error = proc.stderr.strip().splitlines()[-1]
        assert error.startswith(f"handmap camera: error: video {path}: {why}"), error
        assert ".mp4" in error and ".avi (MJPG" in error and "Traceback" not in proc.stderr, error


@pytest.mark.process
def test_a_camera_that_cannot_be_opened_is_refused_naming_the_devices_there_are():
    camera_util()
    proc = subprocess.run(
        [sys.executable, "-m", "app.cli", "camera", "--device", "57", "--connect", endpoint(free_port())],
        cwd=REPO, capture_output=True, text=True, timeout=deadline_s(120),
    )  # fmt: skip
    assert proc.returncode == 2, proc.stderr[-2000:]
    error = proc.stderr.strip().splitlines()[-1]
    assert re.match(
        r"handmap camera: error: camera device 57 cannot be opened \((video devices here: |no /dev/vi)", error
    )
    assert error.endswith("or give --video FILE"), error


@pytest.mark.process
def test_without_mediapipe_the_camera_command_says_what_to_install(tmp_path):
    probe = (
        "import sys; sys.modules['mediapipe'] = sys.modules['cv2'] = None; from app.cli import main; "
        "sys.exit(main(sys.argv[1:]))"
    )  # (as if neither were installed, whichever this machine has)
    proc = subprocess.run(
        [sys.executable, "-c", probe, "camera", "--video", str(tmp_path / "v.mp4")],
        cwd=REPO, capture_output=True, text=True, timeout=deadline_s(120),
    )  # fmt: skip
    assert proc.returncode == 2, proc.stderr[-2000:]
    assert proc.stderr.strip() == (
        "handmap camera: error: handmap camera needs mediapipe and OpenCV (cv2 is not installed): "
        "pip install 'handmap[camera]'"
    )


def test_the_picture_message_round_trips_and_garbage_is_refused_by_name():
    jpeg = iio.imwrite("<bytes>", np.full((4, 6, 3), 128, np.uint8), extension=".jpg")
    image = CameraImage(stamp=1.5, seq=3, source="v.mp4", frame=7, t_source=0.25, tracked=False, frames=8,
                        no_hand=2, calibrating=0, jpeg=jpeg)  # fmt: skip
    payload = encode_camera_image(image)
    assert decode_camera_image(payload) == image
    message, pixels = decode_picture(payload)
    assert message == image and pixels.shape == (4, 6, 3)
    good = orjson.loads(payload)
    for change, reason in (
        ({"seq": -1}, "seq: expected an integer >= 0"),
        ({"tracked": 1}, "tracked: expected true or false"),
        ({"stamp": "now"}, "stamp: expected a finite number"),
        ({"jpeg": "***"}, "jpeg: not base64"),
        ({"jpeg": base64.b64encode(b"GIF89a").decode()}, "jpeg: not a JPEG file"),
    ):
        with pytest.raises(DecodeError, match=re.escape(reason)):
            decode_camera_image(orjson.dumps(good | change))
    with pytest.raises(DecodeError, match="missing frames"):
        decode_camera_image(orjson.dumps({k: v for k, v in good.items() if k != "frames"}))
    broken = base64.b64encode(jpeg[:3] + b"\x00" * 40).decode()  # starts like a JPEG, is none
    with pytest.raises(DecodeError, match="jpeg: does not decode"):
        decode_picture(orjson.dumps(good | {"jpeg": broken}))


@needs_recorded_video
def test_an_open_hand_over_several_frames_calibrates_its_abductions_to_their_median():
    keypoints = np.load(RECORDED_KEYPOINTS)[:10]
    human = load_hand("human_default")
    adapter = KeypointAdapter(human, keypoints)
    assert adapter.zero.shape == (20,) and adapter(keypoints[0]).shape == (20,)
    raw = raw_angles(human, keypoints)
    np.testing.assert_allclose(adapter.zero[0::4], np.median(raw[:, 0::4], axis=0))
    assert not adapter.zero[np.arange(20) % 4 != 0].any()  # flexion is never offset
    np.testing.assert_allclose(np.median(adapter(keypoints)[:, 0::4], axis=0), 0.0, atol=1e-12)
