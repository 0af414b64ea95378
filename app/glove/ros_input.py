"""A ROS 2 glove topic read through a glove profile: a Manus or SenseGlove driver's JointState names
the glove's own channels, which the profile (app/glove/profile.py) maps to the 20 canonical joints.

    read = joint_state_reader(glove_input(ros_config))   # ByName(CANONICAL) without a glove profile

The mapper node subscribes to the glove topic with this input profile (app/ros2/participant.py
InputProfile); the topic names and the profile's name come from its RosConfig.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from app.glove.profile import ChannelMap, load_calibration, load_profile
from app.ros2.participant import ByName, InputProfile, RosConfig
from app.transport.codec import CANONICAL, DecodeError, Reject


@dataclass(frozen=True, eq=False)
class ProfileInput:
    """A glove profile's channels, found by name among the JointState's (others are ignored), in the
    profile's unit, mapped to the 20 canonical joints [rad]."""

    channels: ChannelMap

    def to_joints(self, names: tuple[str, ...], positions: np.ndarray) -> np.ndarray:
        index = {name: i for i, name in enumerate(names)}
        if len(index) != len(names):
            twice = next(name for name in names if names.count(name) > 1)
            raise DecodeError(Reject.DUPLICATE_NAME, f"joint {twice!r} named twice")
        wanted = self.channels.channels
        missing = [c for c in wanted if c not in index]
        if missing:
            reads = ", ".join(wanted)
            raise DecodeError(Reject.MISSING_FIELD, f"no {missing[0]!r} among the names; the profile reads {reads}")
        raw = np.asarray(positions, dtype=np.float64)[[index[c] for c in wanted]]
        if not np.isfinite(raw).all():
            raise DecodeError(Reject.NOT_FINITE, "a channel the glove profile reads is NaN or infinite")
        return self.channels(raw)


def glove_input(config: RosConfig | None) -> InputProfile:
    """How the glove topic's JointState becomes the 20 canonical joints: by name without a glove profile
    (or without ROS 2), else through config.glove_profile (reads the profile's and calibration's files)."""
    if config is None or not config.glove_profile:
        return ByName(CANONICAL)
    profile = load_profile(config.glove_profile)
    calibration = None if config.glove_calibration is None else load_calibration(config.glove_calibration, profile)
    return ProfileInput(profile.channel_map(calibration))
