"""The glove node: publishes human joint angles on `<prefix>/<hand>/glove/joints` at a fixed rate.

Sources: a synthetic motion (`app/glove/motions.py`), a replay of a trajectory CSV (REFERENCE.md section 8)
or of an MCAP recording's glove samples (`app/recording/mcap_file.py`), a 21-keypoint hand-tracking
recording (`app/glove/keypoints.py`) or a raw data-glove recording read through a glove profile and its
calibration (`app/glove/profile.py`, REFERENCE.md section 10), all seen as a `Source`:
angles as a function of *source time*. Source time advances with wall time times `speed` and
stands still while paused (the node keeps publishing the held pose, as a real glove keeps
streaming; stopping the stream is what `stop()` is for). Switching the source at run time
blends from the last published pose into the new source over 0.5 s (minimum jerk), so the hand
never jumps.

Each message is the REFERENCE.md section 9 JSON with `stamp` = time.time() at publication, `seq` 0, 1, 2, ...
and the extra field `t_source` [s] (where in the motion or file the angles come from). With `ros2`
(app/ros2) the node is a ROS 2 node instead and publishes a JointState of the 20 canonical joints
[rad] on the glove topic (stamp and sequence number in rmw_zenoh's attachment).
Synthetic motions stay inside the human range of motion; replayed and tracked angles are
published as measured (the mapper clips and counts, REFERENCE.md section 6).

Threading: one publishing thread owns the loop; `set_*`, `pause`, `resume`, `status` may be
called from any thread (a lock guards the few fields they touch). Usable in-process (the demo)
with a borrowed session, or as `handmap glove` with its own.
"""

from __future__ import annotations

import logging
import threading
import time
from collections import deque
from dataclasses import dataclass, field
from pathlib import Path
from typing import Protocol

import numpy as np

from app.errors import HandmapError, InputError
from app.glove.motions import MOTIONS, Motion, make_motion, minimum_jerk
from app.glove.raw import raw_angles
from app.hands.model import load_hand
from app.hands.sides import check_human
from app.joints import JOINT_NAMES, N_JOINTS
from app.ros2.messages import JOINT_STATE, encode_joint_state
from app.ros2.participant import RosConfig, RosParticipant, RosPublisher
from app.trajectory import read_trajectory, trajectory_format
from app.transport.codec import encode_joints
from app.transport.keys import Keys
from app.transport.node import Node
from app.transport.ratelimit import RejectLog
from app.transport.session import GLOVE, GLOVE_CLOSING, Publisher, Session, SessionConfig, declare_publisher
from app.validate import check_fields

log = logging.getLogger(__name__)

BLEND_S = 0.5  # source-time seconds over which a new source takes over from the last pose
MAX_RATE_HZ = 10_000.0


class GloveError(HandmapError):
    """A glove setting or input file that cannot be used (names what would have worked)."""


class Source(Protocol):
    """Joint angles as a function of source time."""

    name: str
    duration: float | None  # source seconds until it ends; None: endless (or looping)

    def at(self, t: float) -> np.ndarray:
        """(20,) joint angles [rad] at source time t [s] (t >= 0)."""
        ...


class MotionSource:
    """A synthetic motion; endless."""

    def __init__(self, motion: Motion) -> None:
        self.motion, self.name = motion, motion.name
        self.duration: float | None = None

    def at(self, t: float) -> np.ndarray:
        return self.motion(t)


class TrajectorySource:
    """Samples t (T,) [s], theta (T, 20) [rad], linearly interpolated; optionally looping.

    Source time 0 is the first sample. Looping repeats with a period of the file's span plus
    one mean sample interval, so the last and the first sample do not coincide.
    """

    def __init__(self, t: np.ndarray, theta: np.ndarray, *, loop: bool = False, name: str = "replay") -> None:
        t = np.asarray(t, dtype=np.float64)
        theta = np.asarray(theta, dtype=np.float64)
        if t.ndim != 1 or theta.shape != (len(t), N_JOINTS) or len(t) == 0:
            raise GloveError(f"trajectory: expected t (T,) and theta (T, {N_JOINTS}), got {t.shape} and {theta.shape}")
        if len(t) > 1 and not np.all(np.diff(t) > 0):
            raise GloveError("trajectory: t must increase")
        if not np.isfinite(theta).all():
            bad = np.flatnonzero(~np.isfinite(theta).all(axis=1))
            raise GloveError(f"trajectory: non-finite angles in samples {bad[:5].tolist()}...")
        self.name, self.loop = name, loop
        self.t = t - t[0]
        self.theta = theta
        span = float(self.t[-1])
        step = span / (len(t) - 1) if len(t) > 1 else 0.0
        self.period = span + step
        self.duration: float | None = None if loop else span

    def at(self, t: float) -> np.ndarray:
        if self.loop and self.period > 0:
            t = t % self.period
            if t > self.t[-1]:  # between the last sample and the wrap: blend back to the first
                s = (t - self.t[-1]) / (self.period - self.t[-1])
                return self.theta[-1] + s * (self.theta[0] - self.theta[-1])
        i = int(np.searchsorted(self.t, t, side="right")) - 1
        if i < 0:
            return self.theta[0].copy()
        if i >= len(self.t) - 1:
            return self.theta[-1].copy()
        s = (t - self.t[i]) / (self.t[i + 1] - self.t[i])
        return self.theta[i] + s * (self.theta[i + 1] - self.theta[i])


def replay_source(path: str | Path, *, loop: bool = False) -> TrajectorySource:
    """A trajectory CSV (REFERENCE.md section 8) or the glove samples of an MCAP recording as a source."""
    if trajectory_format(path) == "mcap":
        from app.recording.mcap_file import glove_trajectory

        t, theta = glove_trajectory(path)
    else:
        t, theta = read_trajectory(path)
    return TrajectorySource(t, theta, loop=loop, name=f"replay:{Path(path).name}")


def keypoint_source(
    path: str | Path, *, fps: float = 30.0, loop: bool = False, human: str = "human_default"
) -> TrajectorySource:
    """A (T, 21, 3) keypoint recording [m] at `fps` as a source of joint angles.

    Calibration: the abductions of the recording's most open frame (`most_open_frame`) are zero
    (KeypointAdapter); the angles clipped to the range of motion are logged.
    """
    from app.glove.keypoints import KeypointAdapter, most_open_frame  # compiled (numba): loaded when used

    path = Path(path)
    try:
        keypoints = np.load(path, allow_pickle=False)
    except (OSError, ValueError) as e:
        raise GloveError(f"{path}: cannot read a .npy array of shape (T, 21, 3): {e}") from None
    if keypoints.ndim != 3 or keypoints.shape[1:] != (21, 3) or len(keypoints) == 0:
        raise GloveError(f"{path}: expected keypoints of shape (T, 21, 3) [m], got {keypoints.shape}")
    if not fps > 0:
        raise GloveError(f"keypoints fps must be positive, got {fps}")
    model = load_hand(human)
    try:
        adapter = KeypointAdapter(model, keypoints[most_open_frame(model, keypoints)])
        theta = adapter(keypoints)
    except InputError as e:
        raise GloveError(f"{path}: {e}") from None
    log.info("keypoints %s: %s", path.name, adapter.clip_summary(theta.size))
    t = np.arange(len(keypoints)) / fps
    return TrajectorySource(t, theta, loop=loop, name=f"keypoints:{path.name}")


def raw_source(
    path: Path, profile: str | Path, calibration: Path | None = None, *, loop: bool = False
) -> TrajectorySource:
    """A raw glove recording (REFERENCE.md section 10) as a source: its channels through the profile
    (and the calibration file, if given) as canonical angles."""
    t, theta = raw_angles(path, profile, calibration)
    return TrajectorySource(t, theta, loop=loop, name=f"raw:{path.name}")


def next_deadline(deadline: float, now: float, period: float) -> tuple[float, bool]:
    """The glove's pacing: a tick due at `deadline` ran at `now` (both [s], now >= deadline); ->
    (when the next tick is due, whether this one was an overrun: it ran when the next tick was
    already more than a period overdue).

    Ticks are due one `period` [s] apart; a late tick does not send a catch-up pair: the next one
    is at least half a period after it.
    """
    due = deadline + period
    return max(due, now + period / 2), now - due > period


@dataclass(frozen=True)
class GloveConfig:
    """What the glove node publishes and how fast."""

    motion: str = "pinch_power"  # synthetic motion (one of MOTIONS) unless replay/keypoints given
    rate_hz: float = 100.0  # publication rate [Hz]
    seed: int = 0  # seed of the synthetic motions (repeatable runs)
    replay: Path | None = None  # trajectory CSV or MCAP recording to replay instead of a motion
    keypoints: Path | None = None  # (T, 21, 3) .npy keypoint recording instead of a motion
    raw: Path | None = None  # raw data-glove CSV (read through `profile`) instead of a motion
    profile: str | None = None  # glove profile of `raw`: a shipped name or a .toml path
    calibration: Path | None = None  # calibration file of that profile (`handmap calibrate`); None: the profile's own
    keypoints_fps: float = 30.0  # frame rate of the keypoint recording [Hz]
    loop: bool = False  # repeat a replay / keypoint recording instead of stopping at its end
    speed: float = 1.0  # source seconds per wall second (0.5: half speed)
    start_s: float = 0.0  # source time the first message plays [s] (the demo's independent second hand)
    duration_s: float | None = None  # stop after this many wall seconds (None: until stopped)
    human: str = "human_default"  # human hand model: range of motion, keypoint kinematics; of keys.hand's side
    keys: Keys = field(default_factory=Keys)  # key expressions (prefix, hand: the glove's side, left or right)
    with_names: bool = False  # send the `name` list in every message (not needed: canonical order)
    ros2: RosConfig | None = None  # publish a ROS 2 JointState on its glove topic instead of the JSON key

    def __post_init__(self) -> None:
        check_fields(self, GloveError)
        if self.motion not in MOTIONS:
            raise GloveError(f"motion {self.motion!r}: expected one of {', '.join(MOTIONS)}")
        if not 0 < self.rate_hz <= MAX_RATE_HZ:
            raise GloveError(f"rate {self.rate_hz} Hz: expected 0 < rate <= {MAX_RATE_HZ:g}")
        if not 0 < self.speed <= 100:
            raise GloveError(f"speed {self.speed}: expected 0 < speed <= 100 (use pause to stop time)")
        if not 0 <= self.start_s < 1e6:
            raise GloveError(f"start_s {self.start_s}: expected 0 <= start < 1e6 s of source time")
        if sum(x is not None for x in (self.replay, self.keypoints, self.raw)) > 1:
            raise GloveError("give either --replay, --keypoints or --raw, not several")
        if (self.raw is None) != (self.profile is None) or (self.calibration is not None and self.profile is None):
            raise GloveError("--raw FILE.csv goes with --profile P (and optionally --calibration C), and they with it")
        if self.duration_s is not None and not self.duration_s > 0:
            raise GloveError(f"duration {self.duration_s} s: expected a positive number of seconds")
        if self.seed < 0:
            raise GloveError(f"seed {self.seed}: expected an integer >= 0")
        if not 0 < self.keypoints_fps <= 1000:
            raise GloveError(f"keypoints_fps {self.keypoints_fps}: expected 0 < fps <= 1000 [Hz]")

    def source(self) -> Source:
        """The source this configuration describes (reads the files)."""
        if self.replay is not None:
            return replay_source(self.replay, loop=self.loop)
        if self.raw is not None and self.profile is not None:
            return raw_source(self.raw, self.profile, self.calibration, loop=self.loop)
        if self.keypoints is not None:
            return keypoint_source(self.keypoints, fps=self.keypoints_fps, loop=self.loop, human=self.human)
        return MotionSource(make_motion(self.motion, seed=self.seed, limits=load_hand(self.human).limits))


@dataclass(frozen=True)
class GloveStatus:
    """A snapshot of the node, for logs and dashboards."""

    running: bool
    source: str  # name of the current source
    published: int  # messages published so far
    seq: int  # seq of the last published message (-1: none yet)
    t_source: float  # source time of the last message [s]
    speed: float
    paused: bool
    rate_hz: float  # requested rate
    measured_rate_hz: float  # over the last second or so (0 before two messages)
    overruns: int  # ticks that were more than one period late (no burst follows: samples stay half a period apart)
    errors: int  # ticks whose angles could not be encoded (logged)
    position: np.ndarray | None  # (20,) last published angles [rad]


class GloveNode(Node):
    """Publishes a source's joint angles at a fixed rate on a thread; controllable at run time."""

    thread_name = "glove"

    def __init__(self, config: GloveConfig, session: Session | SessionConfig | None = None) -> None:
        """session: an open Zenoh session to borrow (not closed by stop), or a SessionConfig /
        None to open one at start (closed by stop)."""
        super().__init__(session)
        check_human(config.keys.hand, load_hand(config.human))
        self.config = config
        self._publisher: Publisher | RosPublisher | None = None
        self._closing: Publisher | RosPublisher | None = None  # the same stream, blocking: a stream's last pose
        self._lock = threading.Lock()
        # control state (under _lock)
        self._source: Source = config.source()
        self._speed = config.speed
        self._paused = False
        self._rate_hz = config.rate_hz
        self._t_source = config.start_s
        self._blend_from: np.ndarray | None = None  # pose to blend from after a switch (source time 0)
        # loop state (published under _lock for status)
        self._seq = -1
        self._published = 0
        self._overruns = 0
        self._errors = 0
        self._error_log = RejectLog(log, f"{config.keys.glove_joints} (angles not sent)")
        self._position: np.ndarray | None = None
        self._rate_window: deque[float] = deque()  # perf_counter() of the last second's messages

    # ----------------------------------------------------------------- lifecycle

    def _declare(self, session: Session) -> list[Publisher | RosParticipant]:
        keys, ros = self.config.keys, self.config.ros2
        handles: list[Publisher | RosParticipant]
        if ros is None:
            where = keys.glove_joints
            self._publisher = declare_publisher(session, where, GLOVE)
            self._closing = declare_publisher(session, where, GLOVE_CLOSING)
            handles = [self._publisher, self._closing]
        else:
            where = ros.topic(ros.glove_topic, keys.hand)
            participant = RosParticipant(session, ros.node_name("glove", keys.hand))
            self._publisher = participant.publisher(where, JOINT_STATE, GLOVE, GLOVE_CLOSING)
            self._closing = self._publisher.closing
            handles = [participant]
        log.info("glove: publishing %s at %g Hz on %s", self._source.name, self._rate_hz, where)
        return handles

    def _encode(self, theta: np.ndarray, seq: int, t_source: float) -> bytes:
        """The message of one tick: JSON (REFERENCE.md section 9), or a ROS 2 JointState."""
        if self.config.ros2 is not None:
            return encode_joint_state(JOINT_NAMES, theta, time.time_ns())
        return encode_joints(
            theta, stamp=time.time(), seq=seq, extra={"t_source": t_source}, with_names=self.config.with_names
        )

    # ----------------------------------------------------------------- control (any thread)

    def set_source(self, source: Source) -> None:
        """Switch to another source, blending from the last pose over BLEND_S source seconds."""
        with self._lock:
            self._blend_from = None if self._position is None else self._position.copy()
            self._t_source = 0.0
            self._source = source

    def set_motion(self, name: str, seed: int | None = None) -> None:
        """Switch to the synthetic motion `name` (one of MOTIONS)."""
        limits = load_hand(self.config.human).limits
        motion = make_motion(name, seed=self.config.seed if seed is None else seed, limits=limits)
        self.set_source(MotionSource(motion))

    def set_speed(self, speed: float) -> None:
        """Source seconds per wall second, 0 < speed <= 100."""
        if not 0 < speed <= 100:
            raise GloveError(f"speed {speed}: expected 0 < speed <= 100 (use pause to stop time)")
        with self._lock:
            self._speed = float(speed)

    def set_rate(self, rate_hz: float) -> None:
        """Publication rate [Hz], 0 < rate <= 10000; takes effect from the next tick."""
        if not 0 < rate_hz <= MAX_RATE_HZ:
            raise GloveError(f"rate {rate_hz} Hz: expected 0 < rate <= {MAX_RATE_HZ:g}")
        with self._lock:
            self._rate_hz = float(rate_hz)

    def pause(self) -> None:
        """Freeze source time; the held pose keeps being published."""
        self.set_paused(True)

    def resume(self) -> None:
        """Let source time run again."""
        self.set_paused(False)

    def set_paused(self, paused: bool) -> None:
        with self._lock:
            self._paused = bool(paused)

    def status(self) -> GloveStatus:
        """A consistent snapshot (any thread)."""
        with self._lock:
            window = self._rate_window
            span = window[-1] - window[0] if len(window) > 1 else 0.0
            rate = (len(window) - 1) / span if span > 0 else 0.0
            return GloveStatus(
                running=self.running,
                source=self._source.name,
                published=self._published,
                seq=self._seq,
                t_source=self._t_source,
                speed=self._speed,
                paused=self._paused,
                rate_hz=self._rate_hz,
                measured_rate_hz=rate,
                overruns=self._overruns,
                errors=self._errors,
                position=None if self._position is None else self._position.copy(),
            )

    # ----------------------------------------------------------------- the loop (own thread)

    def _angles(self, dt: float) -> tuple[np.ndarray, float, bool]:
        """Advance source time by dt wall seconds; -> angles, source time, source ended."""
        with self._lock:
            if not self._paused:
                self._t_source += dt * self._speed
            source, t, blend_from = self._source, self._t_source, self._blend_from
        ended = source.duration is not None and t >= source.duration
        if ended:
            t = source.duration if source.duration is not None else t
        theta = source.at(t)
        if blend_from is not None:
            s = t / BLEND_S
            if s >= 1.0:
                with self._lock:
                    if self._source is source:
                        self._blend_from = None
            else:
                theta = blend_from + float(minimum_jerk(np.asarray(s))) * (theta - blend_from)
        return theta, t, ended

    def _publish(
        self, publisher: Publisher | RosPublisher, theta: np.ndarray, t_source: float, seq: int, now: float
    ) -> bool:
        """Put one sample; False (counted, logged at a limited rate) when it cannot be encoded."""
        try:
            payload = self._encode(theta, seq, t_source)
        except HandmapError as e:
            with self._lock:
                self._errors += 1
            self._error_log.note("not_sent", f"source time {t_source:.3f} s: {e}")
            return False
        publisher.put(payload)
        with self._lock:
            self._seq, self._published, self._position = seq, self._published + 1, theta
            self._rate_window.append(now)
            while now - self._rate_window[0] > 1.0:
                self._rate_window.popleft()
        return True

    def _loop(self) -> None:
        publisher, closing = self._publisher, self._closing
        assert publisher is not None and closing is not None
        t_start = last = time.perf_counter()
        deadline = t_start
        end = None if self.config.duration_s is None else t_start + self.config.duration_s
        seq = 0
        theta, t_source = None, 0.0
        while not self._stop.is_set():
            now = time.perf_counter()
            if now < deadline:
                if self._stop.wait(deadline - now):
                    break
                now = time.perf_counter()
            if end is not None and now >= end:
                break
            theta, t_source, ended = self._angles(now - last)
            last = now
            if self._publish(publisher, theta, t_source, seq, now):
                seq += 1
            if ended:
                log.info("glove: %s ended at %.3f s", self._source.name, t_source)
                break
            with self._lock:
                period = 1.0 / self._rate_hz
            deadline, overrun = next_deadline(deadline, now, period)
            if overrun:
                with self._lock:
                    self._overruns += 1
        if theta is not None and not self._stop.is_set():
            # A stream that ends on its own (its duration, the end of a replay) sends its last pose once
            # more through the blocking publisher: the dropping one may lose the newest sample on a
            # starved link, and no later sample would correct it.
            self._publish(closing, theta, t_source, seq, time.perf_counter())
