"""Temporal consistency of a mapping: how often the robot's command jumps while its input barely moves.

A frame jerks when any robot joint's command steps by more than JERK_FACTOR times the step of the
input that drives it plus JERK_SLACK_DEG: single-frame steps of several degrees with nothing moving on
the operator's side, which per-cycle optima that flip on a plateau of D produce (REFERENCE.md section 6).
"""

from __future__ import annotations

import numpy as np

from app.errors import InputError
from app.mapping.mapper import Mapper

JERK_FACTOR = 2.0  # a command may step by twice its input's step ...
JERK_SLACK_DEG = 1.0  # ... plus this much [deg]


def joint_inputs(mapper: Mapper, theta_h: np.ndarray) -> np.ndarray:
    """(T, n_command) the value each robot command joint follows [rad]: its source row over the human
    angles theta_h (T, 20), clipped into the human range of motion as the mapper clips them (the human
    joint itself for a D-H robot); 0 for held joints."""
    source = np.zeros((len(mapper.joint_names), theta_h.shape[-1]))
    for finger in mapper.target.fingers:
        if finger is not None:
            source[finger.command_index] = finger.source
    rom = mapper.human.limits
    return np.clip(theta_h, rom[:, 0], rom[:, 1]) @ source.T


def jerk_fraction(theta_in: np.ndarray, theta_r: np.ndarray) -> float:
    """The fraction of frame steps (of T - 1) in which some joint's command theta_r (T, n) [rad] steps by
    more than JERK_FACTOR |its input's step| + JERK_SLACK_DEG, the inputs theta_in (T, n) [rad]
    (joint_inputs). 0 for fewer than two frames."""
    theta_in, theta_r = np.asarray(theta_in, dtype=np.float64), np.asarray(theta_r, dtype=np.float64)
    if theta_in.shape != theta_r.shape or theta_r.ndim != 2:
        raise InputError(f"jerk_fraction takes inputs and commands of one shape (T, n), got {theta_in.shape} "
                         f"and {theta_r.shape}")  # fmt: skip
    if len(theta_r) < 2:
        return 0.0
    step_in, step_r = np.abs(np.diff(theta_in, axis=0)), np.abs(np.diff(theta_r, axis=0))
    jerks = step_r > JERK_FACTOR * step_in + np.radians(JERK_SLACK_DEG)
    return float(jerks.any(axis=1).mean())
