"""The motion limiter: the step of a command is bounded by one glove period's worth of the velocity
limit, whatever time has passed; the acceleration limit gives the trapezoidal profile of closed form."""

from __future__ import annotations

import numpy as np
import pytest

from app.mapping.limits import MotionLimiter, MotionLimits


def test_a_pause_adds_nothing_to_the_next_step() -> None:
    limiter = MotionLimiter(MotionLimits(max_velocity=2.0, max_step_s=0.01))
    limiter.reset(np.zeros(3))
    target = np.array([1.5, -1.5, 0.001])
    command, limited = limiter.step(target, dt=1.5)  # 1.5 s after the previous command
    assert limited and np.allclose(command, [0.02, -0.02, 0.001], rtol=0, atol=1e-15)
    command, _ = limiter.step(target, dt=0.004)  # a faster glove: its own, shorter, period counts
    assert np.allclose(command, [0.028, -0.028, 0.001], rtol=0, atol=1e-15)


def test_reachable_targets_are_met_exactly_and_unlimited_runs_straight_through() -> None:
    rng = np.random.default_rng(3)
    limiter = MotionLimiter(MotionLimits(max_velocity=3.0))
    p = rng.uniform(-1, 1, 20)
    limiter.reset(p)
    target = p + rng.uniform(-0.03, 0.03, 20)  # within 3 rad/s x 10 ms
    command, limited = limiter.step(target, dt=0.01)
    assert not limited and np.array_equal(command, target)  # bit for bit: no rounding of p + (target - p)
    free = MotionLimiter(MotionLimits(max_velocity=None))
    free.reset(p)
    assert np.array_equal(free.step(-p, dt=5.0)[0], -p)


def test_no_known_position_goes_to_the_target_and_then_limits() -> None:
    limiter = MotionLimiter(MotionLimits(max_velocity=1.0))
    assert limiter.position is None
    command, limited = limiter.step(np.ones(2), dt=0.0)
    assert not limited and np.array_equal(command, np.ones(2)) and np.array_equal(limiter.position, np.ones(2))
    command, limited = limiter.step(np.zeros(2), dt=0.01)
    assert limited and np.allclose(command, 0.99)


@pytest.mark.parametrize(("v", "a", "distance"), [(2.0, 40.0, 1.0), (3.0, 100.0, 0.05), (1.0, 5.0, 2.0)])
def test_acceleration_limit_follows_the_closed_form_trapezoid(v: float, a: float, distance: float) -> None:
    """Rest to rest over distance d: a trapezoid lasts d/v + v/a (a triangle 2 sqrt(d/a) when d < v^2/a);
    the simulated profile takes that long (within three steps), never exceeds v, changes speed by at
    most a*h per step (the two landing steps by 1.2 a*h), and never passes the target."""
    h = 0.001
    limiter = MotionLimiter(MotionLimits(max_velocity=v, max_acceleration=a, max_step_s=h))
    limiter.reset(np.zeros(1))
    positions = [0.0]
    for _ in range(20_000):
        command, limited = limiter.step(np.array([distance]), dt=h)
        positions.append(float(command[0]))
        if not limited:
            break
    x = np.array(positions)
    speed = np.diff(x) / h
    expected = distance / v + v / a if distance > v * v / a else 2 * np.sqrt(distance / a)
    assert abs((len(x) - 1) * h - expected) <= 3 * h, ((len(x) - 1) * h, expected)
    assert speed.max() <= v * (1 + 1e-9) and x.max() <= distance and x[-1] == distance
    change = np.abs(np.diff(np.concatenate([[0.0], speed, [0.0]])))  # from rest, to rest
    assert np.all(change[:-2] <= a * h * (1 + 1e-6)), change.max() / h
    assert np.all(change[-2:] <= 1.2 * a * h)  # landing on the target exactly rounds the last two steps


def test_hold_brings_the_velocity_to_rest() -> None:
    h, a = 0.01, 10.0
    limiter = MotionLimiter(MotionLimits(max_velocity=5.0, max_acceleration=a, max_step_s=h))
    limiter.reset(np.zeros(1))
    for _ in range(20):
        before = limiter.position
        command, _ = limiter.step(np.array([10.0]), dt=h)
    moving = (command - before) / h
    limiter.hold()  # a pause: the robot stood still at the last command
    after, _ = limiter.step(np.array([10.0]), dt=h)
    assert moving[0] > 1.5 and (after - command)[0] / h == pytest.approx(a * h)  # speeds up again from rest


def test_a_start_outside_the_joint_limits_never_gives_a_command_outside_them() -> None:
    """A robot/state from the network (valid JSON, finite) far outside the limits: the ramp starts at the
    nearest limit; a joint that the acceleration limit carries past a reversed target stops at its limit."""
    bounds = np.array([[-1.0, 1.0], [-0.5, 0.5]])
    limiter = MotionLimiter(MotionLimits(max_velocity=2.0, max_acceleration=50.0), bounds)
    limiter.reset(np.array([100.0, -100.0]))
    assert np.array_equal(limiter.position, [1.0, -0.5])
    commands = [limiter.step(np.array([0.0, 0.5]), dt=0.01)[0] for _ in range(20)]
    commands += [limiter.step(np.array([1.0, -0.5]), dt=0.01)[0] for _ in range(200)]
    commands += [limiter.step(np.array([-1.0, 0.5]), dt=0.01)[0] for _ in range(200)]
    theta = np.stack(commands)
    assert np.all(theta >= bounds[:, 0]) and np.all(theta <= bounds[:, 1])
    assert np.abs(np.diff(theta, axis=0)).max() <= 2.0 * 0.01 * (1 + 1e-9)
