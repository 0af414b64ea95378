"""Motion limits of the robot commands: a joint velocity limit that holds across pauses, and an
optional acceleration limit.

    limiter = MotionLimiter(MotionLimits(max_velocity=3.0))
    limiter.reset(robot_position)           # start from where the robot is, at rest
    command = limiter.step(target, dt)      # dt: time since the previous command [s]

The step one command may take is `max_velocity * h` with `h = min(dt, max_step_s)`: the time since
the previous command, capped at one nominal glove period. So a pause (a stale glove, a disengaged
mapper, a restart) never adds to the budget of the next command: after any pause the command ramps
from the last one towards the mapped target at the limit. With `max_acceleration`, each joint's
velocity also changes by at most `max_acceleration * h` per command, and is capped at the speed
from which it can still stop at the target (about `sqrt(2 * max_acceleration * |target - position|)`,
exactly so for steps of h): a trapezoidal speed profile that never passes the target.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from app.errors import ConfigError
from app.validate import check_fields


@dataclass(frozen=True)
class MotionLimits:
    """Per-joint limits on the commanded motion (the same for every joint)."""

    max_velocity: float | None = 3.0  # [rad/s]; None: no limit (see app/MANUAL.md, "Safety", for the default)
    max_acceleration: float | None = None  # [rad/s^2]; None: no limit
    max_step_s: float = 0.01  # longest time one command's step covers [s]: one period of a 100 Hz glove

    def __post_init__(self) -> None:
        check_fields(self)
        for name in ("max_velocity", "max_acceleration"):
            value = getattr(self, name)
            if value is not None and not value > 0:
                raise ConfigError(f"{name}: a positive number or None (no limit), got {value!r}")
        if not 0 < self.max_step_s <= 1:
            raise ConfigError(f"max_step_s: the glove's period in seconds, 0 < s <= 1, got {self.max_step_s!r}")

    @property
    def active(self) -> bool:
        """True when some limit applies."""
        return self.max_velocity is not None or self.max_acceleration is not None


class MotionLimiter:
    """The commanded position and velocity of every joint, moved towards each target within the limits."""

    def __init__(self, limits: MotionLimits, bounds: np.ndarray | None = None) -> None:
        """bounds: (n, 2) joint limits [rad] that every command stays inside, whatever position it
        starts from (a robot/state from the network may lie outside them); None: no such bounds."""
        self.limits = limits
        self._bounds = None if bounds is None else np.asarray(bounds, dtype=np.float64)
        self._position: np.ndarray | None = None
        self._velocity: np.ndarray | None = None

    @property
    def position(self) -> np.ndarray | None:
        """(n,) the last command [rad], or None before the first (and after reset(None))."""
        return None if self._position is None else self._position.copy()

    def reset(self, position: np.ndarray | None) -> None:
        """Start from position (n,) [rad] at rest; None: no known position (the next step goes to its target)."""
        self._position = None if position is None else self._inside(np.array(position, dtype=np.float64))
        self._velocity = None if position is None else np.zeros_like(self._position)

    def _inside(self, position: np.ndarray) -> np.ndarray:
        return position if self._bounds is None else np.clip(position, self._bounds[:, 0], self._bounds[:, 1])

    def hold(self) -> None:
        """The robot has held its position (a pause): keep it, at rest."""
        if self._velocity is not None:
            self._velocity[:] = 0.0

    def step(self, target: np.ndarray, dt: float) -> tuple[np.ndarray, bool]:
        """(command (n,) [rad], limited): the next command towards target (n,) [rad], dt [s] after
        the previous one; limited is True when some joint did not reach its target."""
        target = np.asarray(target, dtype=np.float64)
        if self._position is None or self._velocity is None or not self.limits.active:
            self.reset(target)
            return target.copy(), False
        lim, p = self.limits, self._position
        h = min(max(dt, 0.0), lim.max_step_s)
        error = target - p
        if h == 0.0:
            return p.copy(), bool(np.any(error != 0.0))
        wanted = error / h
        v = wanted
        if lim.max_velocity is not None:
            v = np.clip(v, -lim.max_velocity, lim.max_velocity)
        if lim.max_acceleration is not None:
            a = lim.max_acceleration
            # the fastest speed from which steps that slow down by a*h each still stop within |error|
            stoppable = a * h * (np.sqrt(0.25 + 2.0 * np.abs(error) / (a * h * h)) - 0.5)
            v = np.clip(np.clip(v, -stoppable, stoppable), self._velocity - a * h, self._velocity + a * h)
        command = p + v * h
        # Joints within their limits land on the target exactly (no rounding of p + (target - p));
        # an acceleration-bounded joint that would pass its target stops on it.
        reached = (v == wanted) | ((target - command) * error < 0.0)
        command[reached] = target[reached]
        command = self._inside(command)  # a joint still moving away from a new target stops at its limit
        self._velocity = (command - p) / h
        self._position = command
        return command.copy(), bool(np.any(command != target))
