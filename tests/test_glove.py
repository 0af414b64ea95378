"""Glove sources and the glove node.

Motions: inside the human range of motion for long runs, smooth, deterministic by seed,
distinct from each other, and doing what their names say. The pacing, on a made-up clock: the
requested rate, no catch-up bursts. The node over real Zenoh: never ahead of its rate, increasing
seq, run-time control (pause, speed, motion switch without a jump; from the messages themselves),
CSV replay reproducing the file (in-process and as `handmap glove` in a child process), and
keypoint recordings turned into angles.
"""

from __future__ import annotations

import itertools
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from deadlines import deadline_s, wait_until
from shared_data import RECORDED_KEYPOINTS, needs_recorded_hand
from zenoh_util import child, endpoint, free_port, session

from app.errors import HandmapError
from app.glove.keypoints import KeypointAdapter, most_open_frame
from app.glove.motions import MOTIONS, UnknownMotion, human_limits, make_motion, minimum_jerk, motion
from app.glove.node import BLEND_S, GloveConfig, GloveError, GloveNode, TrajectorySource, next_deadline
from app.hands.kinematics import feature_points
from app.hands.model import load_hand
from app.trajectory import joint_columns, read_trajectory, write_trajectory
from app.transport.codec import JointMessage, decode_joints
from app.transport.keys import Keys
from app.transport.mailbox import Mailbox
from app.transport.session import SessionConfig

SEEDED = [m for m in MOTIONS if m != "rom_sweep"]
MAX_SPEED = 4.0  # rad/s: brisk but human; the motions peak near 3


# ------------------------------------------------------------------------------ motions


@pytest.mark.parametrize("name", MOTIONS)
def test_motion_stays_in_range_of_motion_for_long_runs(name: str) -> None:
    lim = human_limits()
    t = np.arange(0.0, 600.0, 0.01)  # ten minutes at 100 Hz
    theta = make_motion(name, seed=3)._raw(t)  # before the safety clip: inside by construction
    assert theta.shape == (len(t), 20) and np.isfinite(theta).all()
    assert np.all(theta >= lim[:, 0] - 1e-12) and np.all(theta <= lim[:, 1] + 1e-12)


@pytest.mark.parametrize("name", MOTIONS)
def test_motion_is_smooth(name: str) -> None:
    m = make_motion(name, seed=1)
    span = m.period if m.period is not None else 120.0
    dt = 1e-3
    t = np.arange(-1.0, span + 1.0, dt)  # across the period wrap too
    theta = m(t)
    velocity = np.diff(theta, axis=0) / dt
    acceleration = np.diff(velocity, axis=0) / dt
    assert np.abs(velocity).max() < MAX_SPEED
    assert np.abs(acceleration).max() < 60.0  # no kinks: a jump would show as ~1000 here
    if m.period is not None:  # cycles repeat up to the random wobble (exactly without one)
        tolerance = 1e-9 if name == "rom_sweep" else 0.1
        assert np.abs(m(t[:3000]) - m(t[:3000] + m.period)).max() < tolerance


@pytest.mark.parametrize("name", MOTIONS)
def test_motion_is_deterministic_by_seed(name: str) -> None:
    t = np.linspace(0, 30, 301)
    assert np.array_equal(motion(name, t, seed=5), motion(name, t, seed=5))
    if name in SEEDED:
        assert np.abs(motion(name, t, seed=5) - motion(name, t, seed=6)).max() > 1e-3


def test_motions_differ_from_each_other() -> None:
    t = np.linspace(0, 60, 2001)
    runs = {name: motion(name, t, seed=0) for name in MOTIONS}
    for a, b in itertools.combinations(MOTIONS, 2):
        assert np.abs(runs[a] - runs[b]).mean() > 0.05, (a, b)


def test_scalar_time_gives_one_pose() -> None:
    assert motion("wave", 1.25).shape == (20,)
    assert motion("random", np.zeros((3, 4))).shape == (3, 4, 20)


def test_rom_sweep_visits_every_limit() -> None:
    m = make_motion("rom_sweep")
    assert m.period is not None
    theta = m(np.arange(0.0, m.period, 1e-3))
    lim = human_limits()
    assert np.allclose(theta.min(axis=0), lim[:, 0], atol=1e-4)
    assert np.allclose(theta.max(axis=0), lim[:, 1], atol=1e-4)


def test_pinch_power_pinches_then_grasps(human) -> None:
    m = make_motion("pinch_power", seed=0)
    pinch, power, open_ = m(2.7), m(5.2), m(0.5)  # inside the pinch hold, the power hold, the open hold
    p = feature_points(human, np.stack([pinch, power, open_]))
    thumb_tip, index_tip = p[:, 5], p[:, 10]
    assert np.linalg.norm(thumb_tip[0] - index_tip[0]) < 0.008  # tips meet (wobble ~1 deg)
    assert np.linalg.norm(thumb_tip[2] - index_tip[2]) > 0.05  # apart when open
    flexion = lambda th: -th[4:].reshape(4, 4)[:, 1:].sum()  # noqa: E731
    assert flexion(power) > flexion(pinch) + 1.0 > flexion(open_) + 1.0


def test_wave_moves_the_fingers_one_after_another() -> None:
    t = np.arange(0.0, 3.6, 0.01)
    theta = motion("wave", t)
    curl = -theta.reshape(len(t), 5, 4)[:, :, 1:].sum(axis=2)  # (T, 5) flexion per finger
    peaks = t[np.argmax(curl, axis=0)]
    assert np.all(np.diff(peaks) > 0.4)  # thumb, index, middle, ring, little in turn


def test_motions_respect_a_narrower_range_of_motion() -> None:
    lim = human_limits() * 0.5  # half the range, still lo < hi
    for name in MOTIONS:
        theta = make_motion(name, seed=2, limits=lim)._raw(np.arange(0.0, 60.0, 0.01))
        assert np.all(theta >= lim[:, 0] - 1e-12) and np.all(theta <= lim[:, 1] + 1e-12), name


def test_unknown_motion_lists_the_valid_ones() -> None:
    with pytest.raises(UnknownMotion, match="pinch_power, open_close, wave, rom_sweep, random"):
        make_motion("jazz_hands")
    with pytest.raises(GloveError, match="expected one of"):
        GloveConfig(motion="jazz_hands")


# ------------------------------------------------------------------------------ sources


def test_trajectory_source_interpolates_and_loops() -> None:
    t = np.array([10.0, 10.5, 11.0])
    theta = np.stack([np.zeros(20), np.ones(20), np.full(20, 3.0)])
    once = TrajectorySource(t, theta)
    assert once.duration == 1.0
    assert np.allclose(once.at(0.25), 0.5) and np.allclose(once.at(0.75), 2.0)
    assert np.allclose(once.at(5.0), 3.0)  # holds the last sample
    looped = TrajectorySource(t, theta, loop=True)
    assert looped.duration is None and looped.period == 1.5
    assert np.allclose(looped.at(1.5 + 0.25), 0.5)
    assert np.allclose(looped.at(1.25), 1.5)  # between the last sample and the wrap: back to the first
    with pytest.raises(GloveError, match="increase"):
        TrajectorySource(np.array([0.0, 0.0]), np.zeros((2, 20)))


def test_glove_config_checks_its_fields() -> None:
    with pytest.raises(GloveError, match="rate"):
        GloveConfig(rate_hz=0)
    with pytest.raises(GloveError, match="speed"):
        GloveConfig(speed=-1)
    with pytest.raises(GloveError, match="either"):
        GloveConfig(replay=Path("a.csv"), keypoints=Path("b.npy"))
    with pytest.raises(HandmapError, match=r"\(T, 21, 3\)"):
        GloveConfig(keypoints=Path(__file__)).source()


# ------------------------------------------------------------------------------ the node over Zenoh


class Listener:
    """A listening session in the test, collecting every glove message in arrival order."""

    def __init__(self, keys: Keys | None = None) -> None:
        self.port = free_port()
        self.keys = keys or Keys()
        self.messages: list[JointMessage] = []
        self._lock = threading.Lock()

    def __enter__(self) -> Listener:
        self._ctx = session(SessionConfig(listen=(endpoint(self.port),)))
        self.session = self._ctx.__enter__()
        self._sub = self.session.declare_subscriber(self.keys.glove_joints, self._on_sample)
        return self

    def _on_sample(self, sample) -> None:
        m = decode_joints(sample.payload.to_bytes())
        with self._lock:
            self.messages.append(m)

    def __exit__(self, *exc: object) -> None:
        self._sub.undeclare()
        self._ctx.__exit__(*exc)

    def config(self) -> SessionConfig:
        return SessionConfig(connect=(endpoint(self.port),))

    def snapshot(self) -> list[JointMessage]:
        with self._lock:
            return list(self.messages)


def after(listener: Listener, seq: int, n: int) -> list[JointMessage]:
    """The first n messages with a seq above `seq`, once they have arrived."""
    newer = lambda: [m for m in listener.snapshot() if m.seq > seq]  # noqa: E731
    assert wait_until(lambda: len(newer()) >= n, timeout=30), f"{len(newer())} of {n} messages after seq {seq}"
    return newer()[:n]


def test_pacing_keeps_the_period_and_sends_no_catch_up_pair() -> None:
    """The glove's schedule on a made-up clock: on time, ticks are exactly one period apart; a late
    tick is followed by one half a period later (not by a burst), and the schedule goes on from there."""
    period, deadline, ticks, overruns = 0.01, 0.0, [], 0
    late = {5: 0.008, 9: 0.035}  # tick -> how late it runs [s]
    for i in range(15):
        now = deadline + late.get(i, 0.0)
        ticks.append(now)
        deadline, overrun = next_deadline(deadline, now, period)
        overruns += overrun
    gaps = np.diff(ticks)
    assert np.allclose(gaps[:4], period) and np.allclose(gaps[10:], period)  # the requested rate
    assert gaps[4] == pytest.approx(period + 0.008) and gaps[5] == pytest.approx(period / 2)  # no catch-up pair
    assert gaps[8] == pytest.approx(period + 0.035) and gaps[9] == pytest.approx(period / 2)
    assert np.all(gaps >= period / 2 - 1e-12) and overruns == 1  # only the tick two periods behind


@pytest.mark.parametrize("rate", [100.0, 500.0])
def test_node_publishes_at_the_requested_rate(rate: float) -> None:
    """Paced by its own clock, never ahead of it: sample seq k is stamped at least k periods after the
    start (however slow the machine, which can only make it later), in order, inside the range of motion."""
    with Listener() as listener:
        t_start = time.time()
        node = GloveNode(GloveConfig(motion="open_close", rate_hz=rate), listener.config())
        with node:
            assert wait_until(lambda: len(listener.snapshot()) >= rate, timeout=30)  # a nominal second
        got = listener.snapshot()
    seqs = np.array([m.seq for m in got])
    stamps = np.array([m.stamp for m in got])
    assert np.all(np.diff(seqs) > 0) and np.all(np.diff(stamps) > 0)
    assert np.all(stamps - t_start >= seqs / rate - 0.005), "ahead of the requested rate"  # 5 ms: clock slew
    lim = human_limits()
    positions = np.stack([m.position for m in got])
    assert np.all(positions >= lim[:, 0]) and np.all(positions <= lim[:, 1])
    assert node.status().published >= len(got) and node.status().seq >= seqs[-1]


def test_a_stream_that_ends_sends_its_last_pose_once_more_never_dropped() -> None:
    """The glove's publisher drops the newest sample on a full queue (a starved link); a stream that ends
    on its own repeats its last pose through a blocking publisher, so the robot ends where the stream does."""
    with Listener() as listener:
        node = GloveNode(GloveConfig(motion="open_close", rate_hz=100.0, duration_s=0.3), listener.config())
        with node:
            assert node.wait(deadline_s(10)), "the glove did not stop after its duration"
        final = node.status()
        assert wait_until(lambda: listener.snapshot() and listener.snapshot()[-1].seq == final.seq, timeout=10)
        got = listener.snapshot()
    closing, before = got[-1], got[-2]
    assert final.published == final.seq + 1 and closing.seq == final.seq
    assert before.seq == closing.seq - 1  # (a loaded link may drop `before`, never `closing`)
    assert np.array_equal(closing.position, before.position)
    assert closing.extra["t_source"] == before.extra["t_source"]


def test_node_run_time_control() -> None:
    limits = load_hand("human_default").limits
    with Listener() as listener:
        node = GloveNode(GloveConfig(motion="wave", rate_hz=200.0), listener.config()).start()
        try:
            assert wait_until(lambda: len(listener.snapshot()) > 20)
            node.pause()
            held = after(listener, node.status().seq, 30)  # computed after the pause: still streaming
            assert all(np.array_equal(m.position, held[0].position) for m in held)
            assert len({m.extra["t_source"] for m in held}) == 1
            node.set_speed(3.0)
            node.resume()
            fast = after(listener, node.status().seq + 1, 60)  # (the tick in flight may still be paused)
            # source seconds per wall second, pair by pair from the node's own stamps (the median
            # ignores a pair whose tick was preempted between reading the clock and stamping)
            pairs = [
                (b.extra["t_source"] - a.extra["t_source"]) / (b.stamp - a.stamp) for a, b in itertools.pairwise(fast)
            ]
            assert 2.7 < np.median(pairs) < 3.3
            node.set_speed(1.0)
            s = node.status().seq
            node.set_motion("random", seed=4)
            assert wait_until(lambda: node.status().source == "random")

            def restarted() -> bool:  # a sample of the new motion past the blend has arrived
                ms = [m for m in listener.snapshot() if m.seq >= s]
                return any(b.extra["t_source"] < a.extra["t_source"] for a, b in itertools.pairwise(ms)) and (
                    ms[-1].extra["t_source"] > BLEND_S + 0.1
                )

            assert wait_until(restarted, timeout=30)
        finally:
            node.stop()
    messages = [m for m in listener.snapshot() if m.seq >= s - 1]
    switch = next(
        i for i in range(1, len(messages)) if messages[i].extra["t_source"] < messages[i - 1].extra["t_source"]
    )
    new = make_motion("random", seed=4, limits=limits)
    # the new motion takes over from the last pose published before the switch (the one before it
    # if a tick was in flight): minimum jerk from there, so the hand does not jump; then exactly it
    before = [m.position for m in messages[max(switch - 2, 0) : switch]]
    for m in messages[switch:]:
        t = m.extra["t_source"]
        if t >= BLEND_S:
            assert np.allclose(m.position, new(t), atol=1e-9)
            continue
        blends = [p + float(minimum_jerk(np.asarray(t / BLEND_S))) * (new(t) - p) for p in before]
        assert any(np.allclose(m.position, b, atol=1e-9) for b in blends), t
    st = node.status()
    assert not st.running and st.errors == 0


def test_node_borrows_a_session_without_closing_it() -> None:
    port = free_port()
    with session(SessionConfig(listen=(endpoint(port),))) as shared:
        box = Mailbox(decode_joints)
        box.subscribe(shared, Keys().glove_joints)
        with GloveNode(GloveConfig(rate_hz=100.0), shared):
            assert wait_until(lambda: box.stats().received >= 10)
        assert not shared.is_closed()


def write_csv(path: Path, duration: float = 1.0, step: float = 0.02) -> tuple[np.ndarray, np.ndarray]:
    t = np.arange(0.0, duration + 1e-9, step) + 3.0  # the file's time need not start at 0
    theta = motion("random", t, seed=9)
    write_trajectory(path, t, joint_columns(theta))
    t_file, theta_file = read_trajectory(path)  # what the file holds (9 significant digits)
    return t_file - t_file[0], theta_file


def ended_at(listener: Listener, t_end: float) -> list[JointMessage]:
    """Every message received, once the one at source time t_end (a replay's last) has arrived."""
    assert wait_until(lambda: any(m.extra["t_source"] == pytest.approx(t_end) for m in listener.snapshot()))
    return listener.snapshot()


def assert_replays(got: list[JointMessage], t: np.ndarray, theta: np.ndarray) -> None:
    """In order, to the end of the file, every sample the file's interpolation at its source time (the
    closing sample, the last, may repeat the one before it)."""
    ts = np.array([m.extra["t_source"] for m in got])
    assert np.all(np.diff([m.seq for m in got]) > 0) and np.all(np.diff(ts[:-1]) > 0) and ts[-1] >= ts[-2]
    assert ts[-1] == pytest.approx(t[-1])
    expected = np.stack([[np.interp(x, t, theta[:, j]) for j in range(20)] for x in ts])
    assert np.allclose(np.stack([m.position for m in got]), expected, atol=1e-6)


def test_replay_reproduces_the_csv(tmp_path: Path) -> None:
    t, theta = write_csv(tmp_path / "traj.csv")
    speed = 2.0
    with Listener() as listener:
        t_start = time.time()
        node = GloveNode(GloveConfig(replay=tmp_path / "traj.csv", rate_hz=200.0, speed=speed), listener.config())
        with node:
            assert node.wait(deadline_s(10)), "the replay did not end by itself"
        got = ended_at(listener, t[-1])
    assert len(got) <= node.status().published
    assert_replays(got, t, theta)
    # from the start of the file: source time ran from 0 at the start, `speed` times the wall clock
    assert got[0].extra["t_source"] <= speed * (got[0].stamp - t_start)


@pytest.mark.process
def test_handmap_glove_replays_in_its_own_process(tmp_path: Path) -> None:
    t, theta = write_csv(tmp_path / "traj.csv", duration=0.5)
    with Listener(Keys("lab", "left")) as listener:
        args = ["-m", "app.cli", "glove", "--replay", str(tmp_path / "traj.csv"), "--rate", "100"]
        args += ["--connect", endpoint(listener.port), "--prefix", "lab", "--hand", "left"]
        with child(args) as proc:
            _, err = proc.communicate(timeout=deadline_s(120))
            assert proc.returncode == 0, err
        got = ended_at(listener, 0.5)
    assert "ended at 0.500 s" in err
    assert_replays(got, t, theta)
    assert np.allclose(got[-1].position, theta[-1], atol=1e-6)


@pytest.mark.process
def test_handmap_glove_stops_cleanly_on_sigterm() -> None:
    with Listener() as listener, child(["-m", "app.cli", "glove", "--connect", endpoint(listener.port)]) as proc:
        assert wait_until(lambda: len(listener.snapshot()) > 10, timeout=120)  # a cold process start under load
        proc.terminate()
        _, err = proc.communicate(timeout=deadline_s(10))
        assert proc.returncode == 0, err
        assert "stopped after" in err


@needs_recorded_hand
def test_keypoints_mode_publishes_the_adapter_angles() -> None:
    human = load_hand("human_default")
    keypoints = np.load(RECORDED_KEYPOINTS)
    fps = 30.0
    angles = KeypointAdapter(human, keypoints[most_open_frame(human, keypoints)])(keypoints)
    with Listener() as listener:
        node = GloveNode(GloveConfig(keypoints=RECORDED_KEYPOINTS, keypoints_fps=fps, rate_hz=100.0), listener.config())
        with node:
            assert wait_until(lambda: len(listener.snapshot()) > 60, timeout=10)
        got = listener.snapshot()
    frames = np.arange(len(keypoints)) / fps
    for m in got[::7]:
        ts = m.extra["t_source"]
        expected = [np.interp(ts, frames, angles[:, j]) for j in range(20)]
        assert np.allclose(m.position, expected, atol=1e-9)
    spread = np.ptp(np.stack([m.position for m in got]), axis=0)
    assert spread.max() > 0.05  # a moving hand, not a constant
