"""What the dashboard reads: the mapper's cycles (from its metrics) and the robot's measured state (Zenoh).

The robot state comes from `<prefix>/<hand>/robot/state` through a newest-wins mailbox, not from
an in-process RobotNode, so a real robot on the network shows up the same way as the simulation.
It is decoded strictly, for the robot's own joints by name (`decoder_for`): garbage, NaN, wrong
lengths and floods are counted (shown in the status panel) and the ghost keeps the last good state.
The cycle listener runs on a Zenoh thread (RemoteMapper): it only appends to a bounded deque
that the dashboard thread drains every tick. `joint_gaps` reads what a state says about the robot
following its commands: the tracking error, and how far its own velocity limit holds the setpoint
back from the target.
"""

from __future__ import annotations

import contextlib
import time
from collections import deque
from typing import Any

import numpy as np

from app.mapping.node import Cycle
from app.mapping.remote import RemoteMapper
from app.transport.codec import STATE_VECTORS, JointMessage, decoder_for
from app.transport.keys import Keys
from app.transport.mailbox import Letter, Mailbox
from app.transport.session import Session

INBOX = 4096  # cycles held between two dashboard ticks (at 40 Hz: enough for a 100 kHz glove)


class Feed:
    """Mapper cycles and robot state, handed from their threads to the dashboard thread."""

    def __init__(self, mapper: RemoteMapper, session: Session, keys: Keys) -> None:
        self.mapper, self.session, self.keys = mapper, session, keys
        self._inbox: deque[Cycle] = deque(maxlen=INBOX)
        decode = decoder_for(mapper.robot_joints, robot_state=True)  # the robot's joints, by name
        self.robot_state: Mailbox[JointMessage] = Mailbox(decode, name=keys.robot_state)
        self._subscriber: Any = None
        self._state_counts: deque[tuple[float, int]] = deque()

    def start(self) -> None:
        self.mapper.add_listener(self._on_cycle)
        self._subscriber = self.robot_state.subscribe(self.session, self.keys.robot_state)

    def stop(self) -> None:
        with contextlib.suppress(ValueError):  # not started
            self.mapper.remove_listener(self._on_cycle)
        if self._subscriber is not None:
            with contextlib.suppress(Exception):  # the session may be closed already
                self._subscriber.undeclare()
            self._subscriber = None
        self.robot_state.close()

    def _on_cycle(self, cycle: Cycle) -> None:
        """Mapper listener (Zenoh thread): append only."""
        self._inbox.append(cycle)

    def drain(self) -> list[Cycle]:
        """The cycles since the previous call, oldest first (dashboard thread)."""
        out = []
        while self._inbox:
            out.append(self._inbox.popleft())
        return out

    def latest_state(self) -> Letter[JointMessage] | None:
        """The newest robot/state message, or None before the first."""
        return self.robot_state.latest

    def state_rate_hz(self, now: float | None = None) -> float:
        """robot/state messages per second over about the last second (call once per tick)."""
        now = time.monotonic() if now is None else now
        received = self.robot_state.stats().received
        counts = self._state_counts
        counts.append((now, received))
        while len(counts) > 2 and now - counts[0][0] > 1.0:
            counts.popleft()
        span = now - counts[0][0]
        return (received - counts[0][1]) / span if span > 0.2 else 0.0


def joint_gaps(state: JointMessage) -> tuple[np.ndarray | None, np.ndarray | None]:
    """(n,) |tracking error| and |target - setpoint| [deg] of a decoded robot/state message, None for
    what it does not carry (a robot driver other than `handmap robot` may send positions only)."""
    vectors = {k: np.asarray(v, dtype=float) for k, v in state.extra.items() if k in STATE_VECTORS and v is not None}
    track = vectors.get("tracking_error")
    held = vectors["target"] - vectors["setpoint"] if "target" in vectors and "setpoint" in vectors else None
    return (None if track is None else np.degrees(np.abs(track))), (None if held is None else np.degrees(np.abs(held)))
