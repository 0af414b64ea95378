"""The raw-glove node (`handmap glove --listen-raw KEY`): raw channel samples in, canonical angles out.

A device bridge puts raw samples (app/glove/raw.py: `{"t": ..., "channels": {...}}`) on KEY. The
node decodes each one in a newest-wins mailbox (a bad one is counted and logged at a limited rate,
and the last good pose stays the last one published), converts it through the glove profile and its
calibration on its own thread, and publishes it on `<prefix>/<hand>/glove/joints` as the glove node
does (REFERENCE.md section 9): `stamp` = time.time() at publication, `seq` 0, 1, 2, ... and
`t_source` = the sample's own `t`. It publishes one message per sample it takes, at the device's
rate; a sample overtaken by a newer one before the thread took it is dropped (counted). With
`record`, it publishes nothing and keeps the angles instead (`recorded()`, for `--to-csv`); a sample
whose `t` is not after the last one kept is left out (counted as out of order).
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from app.errors import HandmapError
from app.glove.profile import Calibration, GloveProfile
from app.glove.raw import RawSample, raw_decoder
from app.transport.codec import encode_joints
from app.transport.keys import Keys
from app.transport.mailbox import Mailbox, MailboxStats
from app.transport.node import Node
from app.transport.ratelimit import RejectLog
from app.transport.session import GLOVE, Publisher, Session, SessionConfig, declare_publisher

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class ListenStatus:
    """A snapshot of the node: published messages, the last seq, and the raw mailbox's counters."""

    published: int  # messages published (recording: samples kept)
    seq: int  # -1: none yet
    errors: int  # samples whose angles could not be encoded (logged)
    out_of_order: int  # recording: samples whose t was not after the last one kept
    raw: MailboxStats


class RawGloveNode(Node):
    """Subscribes to raw samples on `raw_key`, publishes their canonical angles on keys.glove_joints."""

    thread_name = "glove-listen"

    def __init__(
        self,
        profile: GloveProfile,
        calibration: Calibration | None,
        raw_key: str,
        keys: Keys,
        session: Session | SessionConfig | None = None,
        duration_s: float | None = None,
        record: bool = False,
    ) -> None:
        """calibration: the profile's (None: its own weights); duration_s: stop after this many seconds
        (None: until stopped); record: keep the angles instead of publishing them."""
        super().__init__(session)
        self.map = profile.channel_map(calibration)
        self.raw_key, self.keys, self.duration_s = raw_key, keys, duration_s
        self.mailbox: Mailbox[RawSample] = Mailbox(raw_decoder(profile), name=raw_key)
        self._publisher: Publisher | None = None
        self._error_log = RejectLog(log, f"{keys.glove_joints} (angles not sent)")
        self._published = self._errors = self._out_of_order = 0
        self._seq = -1
        self.record = record
        self._t: list[float] = []
        self._theta: list[np.ndarray] = []

    def _declare(self, session: Session) -> list[Any]:
        subscriber = self.mailbox.subscribe(session, self.raw_key)
        if self.record:
            log.info("glove: recording raw samples on %s", self.raw_key)
            return [subscriber]
        self._publisher = declare_publisher(session, self.keys.glove_joints, GLOVE)
        log.info("glove: raw samples on %s -> %s", self.raw_key, self.keys.glove_joints)
        return [self._publisher, subscriber]

    def _wake(self) -> None:
        self.mailbox.close()

    def status(self) -> ListenStatus:
        return ListenStatus(self._published, self._seq, self._errors, self._out_of_order, self.mailbox.stats())

    def recorded(self) -> tuple[np.ndarray, np.ndarray]:
        """With `record`, once stopped: t (T,) [s, the samples' own], theta (T, 20) [rad]."""
        return np.array(self._t), np.array(self._theta).reshape(-1, 20)

    def _loop(self) -> None:
        publisher = self._publisher
        end = None if self.duration_s is None else time.monotonic() + self.duration_s
        seq = 0
        while not self._stop.is_set() and (end is None or time.monotonic() < end):
            letter = self.mailbox.take(timeout=0.1)
            if letter is None:
                continue
            sample = letter.value
            if self.record:
                self._keep(sample)
                continue
            assert publisher is not None
            try:
                payload = encode_joints(
                    self.map(sample.values), stamp=time.time(), seq=seq, extra={"t_source": sample.t}
                )
            except HandmapError as e:
                self._errors += 1
                self._error_log.note("not_sent", f"raw sample at t = {sample.t}: {e}")
                continue
            publisher.put(payload)
            self._seq, self._published = seq, self._published + 1
            seq += 1
        self._error_log.flush()

    def _keep(self, sample: RawSample) -> None:
        if self._t and sample.t <= self._t[-1]:
            self._out_of_order += 1
            return
        self._t.append(sample.t)
        self._theta.append(self.map(sample.values))
        self._published += 1
