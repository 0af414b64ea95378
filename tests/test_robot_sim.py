"""The simulated hand in real MuJoCo: interface, step response, smooth tracking, limits, bad targets.

Stated performance (the servos of app/hands/body.py: w = 80 rad/s, zeta = 1.2, on the hand-only MJCF):
- a step of every joint at once settles to within 2% of the step (+0.1 mrad) in at most 0.12 s,
  overshoots by at most 1% of the step, and is within 1e-6 rad of the target after 0.4 s;
- a 0.5 Hz sinusoid over 60% of each joint's range is tracked, after 0.3 s, within 1.1 x the
  servo's linear lag error |E/R(j w)| x amplitude (about 9.4% of the amplitude: a ~30 ms lag);
- no joint passes its limits by more than 1 mrad under these commands (MuJoCo's limit constraint
  is soft: under violent random full-range targets with contacts, by up to 0.02 rad).
"""

from __future__ import annotations

import os
import subprocess
import sys
import time

import numpy as np
import pytest
from deadlines import deadline_s

from app.errors import InputError, ModelError, UnknownJoint
from app.hands.body import SERVO_DAMPING_RATIO, SERVO_NATURAL_FREQUENCY
from app.hands.mjcf import TIMESTEP
from app.hands.model import MODELS_DIR, load_hand
from app.joints import JOINT_NAMES, joint_index
from app.robot import HandState, SimulatedHand

LIMIT_TOLERANCE = 1e-3  # [rad]


def _hand_only(name: str) -> SimulatedHand:
    """The hand without scene objects (nothing to bump into while tracking)."""
    return SimulatedHand(MODELS_DIR / name / f"{name}.xml")


def _run(hand: SimulatedHand, seconds: float) -> np.ndarray:
    """Step for `seconds`, returning (steps, 20) joint positions after every step."""
    out = []
    for _ in range(round(seconds / hand.timestep)):
        hand.step()
        out.append(hand.state().position)
    return np.array(out)


def _beyond_limits(hand: SimulatedHand, positions: np.ndarray) -> float:
    """Largest excursion [rad] of any joint past its limits (negative when inside)."""
    lo, hi = hand.limits[:, 0], hand.limits[:, 1]
    return float(np.max(np.maximum(positions - hi, lo - positions)))


def test_interface_of_the_default_hand() -> None:
    hand = SimulatedHand()
    assert hand.path == MODELS_DIR / "fps_hand" / "scene.xml"
    assert hand.joint_names == JOINT_NAMES
    np.testing.assert_array_equal(hand.limits, load_hand("fps_hand").limits)
    assert hand.limits.shape == (20, 2) and hand.timestep == TIMESTEP
    assert hand.time == 0.0 and hand.clipped_targets == 0 and hand.rejected_targets == 0
    state = hand.state()
    assert isinstance(state, HandState)
    for a in (state.position, state.velocity, state.target, state.tracking_error):
        assert a.shape == (20,) and not a.flags.writeable
    hand.step(5)
    assert hand.time == pytest.approx(5 * hand.timestep)
    hand.advance(0.1)
    assert hand.time == pytest.approx(0.1 + 5 * hand.timestep, abs=hand.timestep / 2)


def test_unknown_model_names_what_exists() -> None:
    with pytest.raises(ModelError, match="fps_hand"):
        SimulatedHand("no_such_hand")
    with pytest.raises(ModelError):
        SimulatedHand(MODELS_DIR / "no_such_hand.xml")


@pytest.mark.parametrize("name", ["fps_hand", "human_default"])
@pytest.mark.parametrize("fraction", [0.0, 0.3, 0.8, 1.0])
def test_step_response_settles_fast_without_overshoot(name: str, fraction: float) -> None:
    hand = _hand_only(name)
    lo, hi = hand.limits[:, 0], hand.limits[:, 1]
    start = hi if fraction < 0.5 else lo  # steps of 70% to 100% of every joint's range
    hand.set_target(start)
    hand.advance(0.5)
    x0 = hand.state().position
    target = np.clip(lo + fraction * (hi - lo), lo, hi)
    hand.set_target(target)
    trajectory = _run(hand, 0.4)

    step = target - x0
    error = target - trajectory
    outside = np.abs(error) > 0.02 * np.abs(step) + 1e-4
    last_outside = [np.flatnonzero(outside[:, j]).max(initial=-1) for j in range(20)]
    settling = (max(last_outside) + 1) * hand.timestep
    overshoot = np.max(-error * np.sign(step), axis=0)
    assert np.all(np.abs(step) >= 0.69 * (hi - lo)), "the test must command a real step"
    assert settling <= 0.12, f"settled after {settling:.3f} s"
    assert np.all(overshoot <= 0.01 * np.abs(step) + 1e-6), f"overshoot {overshoot.max():.2e} rad"
    assert np.abs(error[-1]).max() < 1e-6
    assert _beyond_limits(hand, trajectory) <= LIMIT_TOLERANCE
    state = hand.state()
    np.testing.assert_array_equal(state.target, target)
    np.testing.assert_array_equal(state.tracking_error, state.target - state.position)


@pytest.mark.parametrize("name", ["fps_hand", "human_default"])
def test_tracks_a_smooth_trajectory(name: str) -> None:
    hand = _hand_only(name)
    lo, hi = hand.limits[:, 0], hand.limits[:, 1]
    mid, amp = 0.5 * (lo + hi), 0.3 * (hi - lo)
    f = 0.5  # [Hz]
    phase = np.linspace(0.0, 2.0 * np.pi, 20, endpoint=False)

    def q(t: float) -> np.ndarray:
        return mid + amp * np.sin(2.0 * np.pi * f * t + phase)

    hand.set_target(q(0.0))
    hand.advance(0.5)
    t0 = hand.time
    errors, positions = [], []
    while hand.time - t0 < 2.0:
        hand.set_target(q(hand.time - t0 + hand.timestep))
        hand.step()
        positions.append(hand.state().position)
        if hand.time - t0 > 0.3:
            errors.append(np.abs(hand.state().tracking_error))
    s = 2j * np.pi * f
    w, z = SERVO_NATURAL_FREQUENCY, SERVO_DAMPING_RATIO
    lag = abs((s * s + 2 * z * w * s) / (s * s + 2 * z * w * s + w * w))  # |E/R| of the linear servo
    worst = np.max(errors, axis=0)
    assert np.all(worst <= 1.1 * lag * amp), f"tracking error {np.max(worst / amp):.3f} x amplitude"
    assert np.all(worst > 0.5 * lag * amp), "a servo without feed-forward cannot track with no lag"
    assert _beyond_limits(hand, np.array(positions)) <= LIMIT_TOLERANCE


def test_out_of_range_targets_are_clipped_and_counted() -> None:
    hand = _hand_only("fps_hand")
    lo, hi = hand.limits[:, 0], hand.limits[:, 1]
    wild = np.where(np.arange(20) % 2 == 0, hi + 1.0, lo - 3.0)
    assert hand.set_target(wild) is True
    assert hand.clipped_targets == 1
    expected = np.where(np.arange(20) % 2 == 0, hi, lo)
    np.testing.assert_array_equal(hand.state().target, expected)
    np.testing.assert_array_equal(
        hand.data.ctrl[: hand.model.nu][[hand.model.actuator(n).id for n in JOINT_NAMES]], expected
    )
    trajectory = _run(hand, 0.4)
    assert _beyond_limits(hand, trajectory) <= LIMIT_TOLERANCE
    np.testing.assert_allclose(trajectory[-1], expected, atol=1e-4)
    assert hand.set_target({"index_pip": 100.0}) is True
    assert hand.clipped_targets == 2
    assert hand.state().target[joint_index("index_pip")] == hi[joint_index("index_pip")]
    assert hand.set_target(np.clip(np.zeros(20), lo, hi)) is True
    assert hand.clipped_targets == 2, "an in-range target is not counted"


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_non_finite_targets_are_rejected_and_the_last_good_one_holds(bad: float) -> None:
    hand = _hand_only("fps_hand")
    good = np.clip(np.full(20, -0.3), hand.limits[:, 0], hand.limits[:, 1])
    assert hand.set_target(good)
    hand.advance(0.3)
    target = good.copy()
    target[7] = bad
    assert hand.set_target(target) is False
    assert hand.set_target({"thumb_abd": 0.1, "ring_dip": bad}) is False
    assert hand.rejected_targets == 2 and hand.clipped_targets == 0
    np.testing.assert_array_equal(hand.state().target, good)
    trajectory = _run(hand, 0.3)
    assert np.all(np.isfinite(trajectory))
    np.testing.assert_allclose(trajectory[-1], good, atol=1e-5)


def test_subset_targets_keep_the_others_and_unknown_names_raise() -> None:
    hand = _hand_only("fps_hand")
    before = hand.state().target
    assert hand.set_target({"index_pip": -0.3, "thumb_mcp": 0.2})
    after = hand.state().target
    changed = np.flatnonzero(after != before)
    assert list(changed) == sorted([joint_index("index_pip"), joint_index("thumb_mcp")])
    with pytest.raises(UnknownJoint, match="index_pp"):
        hand.set_target({"index_pp": 0.1, "index_pip": 0.0})
    np.testing.assert_array_equal(hand.state().target, after)  # nothing applied
    with pytest.raises(InputError, match=r"\(20,\)"):
        hand.set_target(np.zeros(19))
    with pytest.raises(InputError):
        hand.set_target({"index_pip": "fast"})  # type: ignore[dict-item]


def test_scene_survives_random_wild_and_broken_targets() -> None:
    """2 s in the scene with objects: random targets every 20 ms, some far outside, some NaN.

    Mostly full-range bang-bang: joints reach ~60 rad/s and slam into the table and the ball, so
    MuJoCo's soft limits (time constant 2 steps) let them up to ~0.01 rad past; 0.02 is the bound.
    """
    hand = SimulatedHand("fps_hand")
    rng = np.random.default_rng(5)
    lo, hi = hand.limits[:, 0], hand.limits[:, 1]
    positions: list[np.ndarray] = []
    for i in range(100):
        target = rng.uniform(lo - 1.0, hi + 1.0)
        if i % 7 == 3:
            target[rng.integers(20)] = np.nan
        hand.set_target(target)
        positions.extend(_run(hand, 0.02))
    assert hand.rejected_targets == len(range(3, 100, 7))
    assert hand.clipped_targets > 50
    assert np.all(np.isfinite(hand.data.qpos))
    assert _beyond_limits(hand, np.array(positions)) <= 0.02
    assert all(w.number == 0 for w in hand.data.warning)


def test_run_realtime_is_paced_to_the_wall_clock() -> None:
    hand = _hand_only("fps_hand")
    start = time.perf_counter()
    hand.run_realtime(0.2)
    wall = time.perf_counter() - start
    assert hand.time == pytest.approx(0.2, abs=hand.timestep / 2)
    assert wall >= 0.2 - hand.timestep, f"ran ahead of the wall clock: {wall:.3f} s"


_RENDER = """
import sys
import numpy as np
from app.robot import SimError, SimulatedHand
hand = SimulatedHand("fps_hand")
try:
    image = hand.render(96, 64)
except SimError as e:
    print("NO_GL", e)
    sys.exit(0)
assert image.shape == (64, 96, 3) and image.dtype == np.uint8, image.shape
assert image.std() > 5, "the image is blank"
print("OK")
"""


@pytest.mark.process
def test_render_offscreen_with_egl() -> None:
    env = dict(os.environ, MUJOCO_GL="egl")
    result = subprocess.run(
        [sys.executable, "-c", _RENDER], env=env, capture_output=True, text=True, timeout=deadline_s(60)
    )
    assert result.returncode == 0, result.stderr
    if result.stdout.startswith("NO_GL"):
        pytest.skip(f"no EGL here: {result.stdout.strip()}")
    assert result.stdout.strip() == "OK"
