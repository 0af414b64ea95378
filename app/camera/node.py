"""The camera node: frames -> the tracked hand -> the 20 human joint angles on `<prefix>/<hand>/glove/joints`
(the glove's own message, app/glove/node.py), and a picture on `<prefix>/<hand>/camera/image`.

Calibration (open hand): the first `calibration_frames` frames that show a hand are taken as the
operator's open, flat hand (fingers straight and together, thumb alongside the index), and their
median angles are zero (`KeypointAdapter`), as a glove's rest pose is. So the operator shows the open
hand first; nothing goes out on the glove key until then (the picture says "calibrating").

Every later frame: a hand gives its angles; no hand (or landmarks that give no angles) is counted,
logged at a limited rate, and the last good pose is published again, so the mapper and the robot
hold it while the stream keeps its rate. Each message has the extra fields `t_source` (the frame's
time in the source [s]), `frame` (its index) and `tracked` (false: a held pose). Angles are
published as measured (the mapper clips and counts, REFERENCE.md section 6).

A video file is paced at its frame rate, and every frame is tracked, also when tracking is slower
than that (the video then plays slower); a camera delivers at its own rate. The node stops at the
end of a file. Angles go out on the glove's dropping stream (newest wins), and at the end of a file
the last pose once more, with the next seq, through a blocking publisher, as a glove's finite stream
ends: never dropped. Pictures go out at most `image_rate_hz` times a second, `image_width` px wide,
and once more for the last frame (at the end of a file through a blocking publisher too).
Threading: one loop thread owns the video and the tracker; `status()` from any thread.
"""

from __future__ import annotations

import logging
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from app.camera.picture import picture_jpeg
from app.camera.tracker import Detection, HandTracker
from app.camera.video import Video, VideoError, open_camera, open_video
from app.glove.keypoints import KeypointAdapter, raw_angles
from app.glove.node import next_deadline
from app.hands.model import load_hand
from app.hands.sides import check_human
from app.transport.camera_image import CameraImage, encode_camera_image
from app.transport.codec import encode_joints
from app.transport.keys import Keys
from app.transport.node import Node
from app.transport.ratelimit import RejectLog
from app.transport.session import (
    GLOVE,
    GLOVE_CLOSING,
    IMAGE,
    IMAGE_CLOSING,
    Publisher,
    Session,
    SessionConfig,
    declare_publisher,
)
from app.validate import check_fields

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class CameraConfig:
    """What the camera node films and publishes."""

    video: Path | None = None  # a video file to track (any format OpenCV decodes)
    device: int | None = None  # else the camera with this index (/dev/video<device>)
    calibration_frames: int = 10  # the first frames with a hand: the open hand, whose median angles are zero
    image_rate_hz: float = 10.0  # pictures to the dashboard per second, at most
    image_width: int = 320  # width of those pictures [px]
    human: str = "human_default"  # human hand model (keypoint kinematics); of keys.hand's side
    keys: Keys = field(default_factory=Keys)  # key expressions (prefix, hand: the filmed hand's side)
    with_names: bool = False  # send the `name` list in every joint message

    def __post_init__(self) -> None:
        check_fields(self, VideoError)
        if (self.video is None) == (self.device is None):
            raise VideoError("give either --video FILE or --device N (a camera), not both and not neither")
        if not 1 <= self.calibration_frames <= 1000:
            raise VideoError(f"calibration_frames {self.calibration_frames}: expected 1..1000 frames")
        if not 0 < self.image_rate_hz <= 60:
            raise VideoError(f"image_rate_hz {self.image_rate_hz}: expected 0 < rate <= 60 [Hz]")
        if not 32 <= self.image_width <= 1920:
            raise VideoError(f"image_width {self.image_width}: expected 32..1920 px")

    def open(self) -> Video:
        """The video file or camera this configuration names (raises VideoError)."""
        if self.video is not None:
            return open_video(self.video)
        assert self.device is not None  # __post_init__: one of the two
        return open_camera(self.device)


@dataclass(frozen=True)
class CameraStatus:
    """A snapshot of the node, for logs and tests."""

    source: str  # the video file's name or "camera N"
    frames: int  # frames read
    tracked: int  # frames that gave a hand with angles (the calibration frames included)
    no_hand: int  # frames without a usable hand
    calibrating: int  # open-hand frames the calibration still needs (0: calibrated)
    clipped: int  # angles set to the nearest limit of the human range of motion (KeypointAdapter.clipped)
    published: int  # joint messages published (at the end of a file, its last pose twice)
    images: int  # pictures published
    position: np.ndarray | None  # (20,) last published angles [rad]


class CameraNode(Node):
    """Tracks the hand in a video or camera and publishes its angles as a glove does."""

    thread_name = "camera"

    def __init__(self, config: CameraConfig, session: Session | SessionConfig | None = None) -> None:
        """Opens the video (raises VideoError) and loads the tracker; session as for GloveNode."""
        super().__init__(session)
        self.config = config
        self.human = load_hand(config.human)
        check_human(config.keys.hand, self.human)
        self.video = config.open()
        self.tracker = HandTracker()
        log.info("camera: tracking %s (%g fps)", self.video.name, self.video.fps)
        self._lock = threading.Lock()
        self._calibration: list[np.ndarray] = []  # (21, 3) keypoints of the open hand's first frames
        self._adapter: KeypointAdapter | None = None
        self._position: np.ndarray | None = None
        self._tracked = self._no_hand = self._published = self._images = 0
        self._no_hand_log = RejectLog(log, f"camera {self.video.name}: frames")
        self._joints: Publisher | None = None
        self._last_pose: Publisher | None = None  # the same stream, blocking: a file's last pose
        self._pictures: Publisher | None = None
        self._last_picture: Publisher | None = None  # the same stream, blocking: a file's last picture
        self._closed = False

    def _declare(self, session: Session) -> list[Publisher]:
        keys = self.config.keys
        self._joints = declare_publisher(session, keys.glove_joints, GLOVE)
        self._last_pose = declare_publisher(session, keys.glove_joints, GLOVE_CLOSING)
        self._pictures = declare_publisher(session, keys.camera_image, IMAGE)
        self._last_picture = declare_publisher(session, keys.camera_image, IMAGE_CLOSING)
        log.info("camera: angles on %s, pictures on %s", keys.glove_joints, keys.camera_image)
        return [self._joints, self._last_pose, self._pictures, self._last_picture]

    def stop(self, timeout: float = 5.0) -> None:
        """Stop the loop (as Node.stop), then release the tracker and the video. Idempotent."""
        super().stop(timeout)
        if not self.running and not self._closed:
            self._closed = True
            self.tracker.close()
            self.video.close()

    def status(self) -> CameraStatus:
        """A consistent snapshot (any thread)."""
        with self._lock:
            return CameraStatus(
                source=self.video.name,
                frames=self.video.frames_read,
                tracked=self._tracked,
                no_hand=self._no_hand,
                calibrating=self.config.calibration_frames - len(self._calibration) if self._adapter is None else 0,
                clipped=0 if self._adapter is None else int(self._adapter.clipped.sum()),
                published=self._published,
                images=self._images,
                position=None if self._position is None else self._position.copy(),
            )

    # ----------------------------------------------------------------- the loop (own thread)

    def _angles(self, detection: Detection | None, frame: int) -> np.ndarray | None:
        """The frame's (20,) angles [rad]; None while calibrating or without a usable hand (counted)."""
        reason = "no hand detected"
        adapter = self._adapter  # written by this thread only
        if detection is not None:  # one conversion: the adapter's, or the raw angles while calibrating
            theta = raw_angles(self.human, detection.world) if adapter is None else adapter(detection.world)
        if detection is not None and np.isfinite(theta).all():
            with self._lock:
                self._tracked += 1
                if adapter is not None:
                    return theta
                self._calibration.append(detection.world)
                if len(self._calibration) < self.config.calibration_frames:
                    return None
                self._adapter = KeypointAdapter(self.human, np.stack(self._calibration))
            log.info("camera: calibrated on the open hand of frames up to %d", frame)
            return None
        if detection is not None:
            reason = "the landmarks give no angles (degenerate hand)"
        with self._lock:
            self._no_hand += 1
        self._no_hand_log.note("no_hand", f"frame {frame}: {reason}; the last good pose is held")
        return None

    def _note(self, tracked: bool) -> str:
        """The line written on the picture."""
        status = self.status()
        if status.calibrating:
            return f"calibrating: show the open hand ({status.calibrating} frames to go)"
        return "" if tracked else f"no hand: holding the last pose ({status.no_hand} frames)"

    def _send_pose(
        self, publisher: Publisher, theta: np.ndarray, frame: int, t: float, tracked: bool, seq: int
    ) -> None:
        extra = {"t_source": t, "frame": frame, "tracked": tracked}
        message = encode_joints(theta, stamp=time.time(), seq=seq, extra=extra, with_names=self.config.with_names)
        publisher.put(message)
        with self._lock:
            self._published += 1

    def _send_picture(
        self, publisher: Publisher, frame: int, t: float, image: np.ndarray, detection: Detection | None, seq: int
    ) -> None:
        tracked = detection is not None
        jpeg = picture_jpeg(image, None if detection is None else detection.pixels, self._note(tracked),
                            width=self.config.image_width)  # fmt: skip
        s = self.status()
        message = CameraImage(
            stamp=time.time(), seq=seq, source=s.source, frame=frame, t_source=t, tracked=tracked,
            frames=s.frames, no_hand=s.no_hand, calibrating=s.calibrating, jpeg=jpeg,
        )  # fmt: skip
        publisher.put(encode_camera_image(message))
        with self._lock:
            self._images += 1

    def _loop(self) -> None:
        joints, last_pose, pictures, last_picture = self._joints, self._last_pose, self._pictures, self._last_picture
        assert joints is not None and last_pose is not None and pictures is not None and last_picture is not None
        video = self.video
        period = 1.0 / video.fps if video.is_file else 0.0
        deadline = next_picture = time.perf_counter()
        seq = picture_seq = 0
        last, unsent = None, False  # (frame, t, image, detection) of the newest frame; its picture not sent yet
        pose = None  # (theta, frame, t, tracked) of the newest pose published
        while not self._stop.is_set():
            if video.is_file:
                now = time.perf_counter()
                if now < deadline and self._stop.wait(deadline - now):
                    break
                deadline, _ = next_deadline(deadline, time.perf_counter(), period)
            got = video.read()
            if got is None:
                log.info("camera: %s ended after %d frames", video.name, video.frames_read)
                break
            t, image = got
            frame = video.frames_read - 1
            detection = self.tracker(image)
            theta = self._angles(detection, frame)
            if theta is not None:
                with self._lock:
                    self._position = theta
            held = self._position  # this thread is its only writer
            if held is not None:
                pose = (held, frame, t, theta is not None)
                self._send_pose(joints, *pose, seq=seq)
                seq += 1
            last, unsent = (frame, t, image, detection), True
            if time.perf_counter() >= next_picture:
                self._send_picture(pictures, *last, seq=picture_seq)
                picture_seq, unsent = picture_seq + 1, False
                next_picture = time.perf_counter() + 1.0 / self.config.image_rate_hz
        if last is not None and not self._stop.is_set():
            # a file that ended: its last pose and its last frame's picture once more through the blocking
            # publishers (the dropping ones may lose them on a starved link, and nothing later would replace them)
            if pose is not None:
                self._send_pose(last_pose, *pose, seq=seq)
            self._send_picture(last_picture, *last, seq=picture_seq)
        elif last is not None and unsent:
            self._send_picture(pictures, *last, seq=picture_seq)
        self._no_hand_log.flush()
