"""The raw-glove node (`handmap glove --listen-raw KEY`): raw channel samples in, canonical angles out.

A device bridge puts raw samples (app/glove/raw.py: `{"t": ..., "channels": {...}}`) on KEY. The
node decodes each one in a newest-wins mailbox (a bad one is counted and logged at a limited rate,
and the last good pose stays the last one published), converts it through the glove profile and its
calibration on its own thread, and publishes it on `<prefix>/<hand>/glove/joints` as the glove node
does (REFERENCE.md section 9): `stamp` = time.time() at publication, `seq` 0, 1, 2, ... and
`t_source` = the sample's own `t`. It publishes one message per sample it takes, at the device's
rate; a sample overtaken by a newer one before the thread took it is dropped (counted).
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass
from typing import Any

from app.errors import HandmapError
from app.glove.profile import ChannelMap
from app.glove.raw import RawSample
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

    published: int
    seq: int  # -1: none yet
    errors: int  # samples whose angles could not be encoded (logged)
    raw: MailboxStats


class RawGloveNode(Node):
    """Subscribes to raw samples on `raw_key`, publishes their canonical angles on keys.glove_joints."""

    thread_name = "glove-listen"

    def __init__(
        self,
        channel_map: ChannelMap,
        decode: Any,
        raw_key: str,
        keys: Keys,
        session: Session | SessionConfig | None = None,
        duration_s: float | None = None,
    ) -> None:
        """channel_map: the profile with its calibration; decode: raw_decoder(profile); duration_s: stop
        after this many seconds (None: until stopped)."""
        super().__init__(session)
        self.map, self.raw_key, self.keys, self.duration_s = channel_map, raw_key, keys, duration_s
        self.mailbox: Mailbox[RawSample] = Mailbox(decode, name=raw_key)
        self._publisher: Publisher | None = None
        self._error_log = RejectLog(log, f"{keys.glove_joints} (angles not sent)")
        self._published = self._errors = 0
        self._seq = -1

    def _declare(self, session: Session) -> list[Any]:
        self._publisher = declare_publisher(session, self.keys.glove_joints, GLOVE)
        subscriber = self.mailbox.subscribe(session, self.raw_key)
        log.info("glove: raw samples on %s -> %s", self.raw_key, self.keys.glove_joints)
        return [self._publisher, subscriber]

    def _wake(self) -> None:
        self.mailbox.close()

    def status(self) -> ListenStatus:
        return ListenStatus(self._published, self._seq, self._errors, self.mailbox.stats())

    def _loop(self) -> None:
        publisher = self._publisher
        assert publisher is not None
        end = None if self.duration_s is None else time.monotonic() + self.duration_s
        seq = 0
        while not self._stop.is_set() and (end is None or time.monotonic() < end):
            letter = self.mailbox.take(timeout=0.1)
            if letter is None:
                continue
            sample = letter.value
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
