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

A new calibration can arrive while it runs: the queryable `<prefix>/<hand>/glove/calibration` takes
the text of a calibration file (TOML, as `handmap calibrate` and the dashboard's wizard write it) as a
get's payload, validates it against the node's profile with the loader of `--calibration`
(`calibration_from_text`), and replies `{"profile": ..., "calibration": ..., "applied": n}` once the
new channel map is in force, or an error `{"error": why}` (the old calibration stays). The map is
swapped in one assignment, which the loop reads once per sample: a sample is converted by the old
map or the new one, never by a mix. A get without payload returns the same reply for what runs.
"""

from __future__ import annotations

import logging
import threading
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from app.errors import GloveProfileError, HandmapError
from app.glove.profile import Calibration, GloveProfile, calibration_from_text
from app.glove.raw import RawSample, raw_decoder
from app.transport.codec import encode_joints, encode_json
from app.transport.keys import Keys, check_key
from app.transport.mailbox import Mailbox, MailboxStats
from app.transport.node import Node
from app.transport.query import serve_queryable
from app.transport.ratelimit import RejectLog
from app.transport.session import GLOVE, Publisher, Session, SessionConfig, declare_publisher

log = logging.getLogger(__name__)
MAX_CALIBRATION_BYTES = 2**18  # largest calibration text the queryable reads (a written one has ~3 KB)


@dataclass(frozen=True)
class ListenStatus:
    """A snapshot of the node: published messages, the last seq, and the raw mailbox's counters."""

    published: int  # messages published (recording: samples kept)
    seq: int  # -1: none yet
    errors: int  # samples whose angles could not be encoded (logged)
    out_of_order: int  # recording: samples whose t was not after the last one kept
    raw: MailboxStats
    calibration: str  # what the channel map comes from: "profile weights", a file, or the calibration key
    calibrations_applied: int  # calibrations taken over the calibration key
    calibrations_refused: int  # and refused there (the old one stayed)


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
        calibration_source: str = "",
    ) -> None:
        """calibration: the profile's (None: its own weights), calibration_source: where it comes from (its
        file); duration_s: stop after this many seconds (None: until stopped); record: keep the angles
        instead of publishing them."""
        super().__init__(session)
        self.profile = profile
        self.map = profile.channel_map(calibration)  # replaced whole by a new calibration (module docstring)
        self._calibration = calibration_source or ("profile weights" if calibration is None else "given")
        self._applied = self._refused = 0
        self._lock = threading.Lock()
        self._calibration_log = RejectLog(log, f"{keys.glove_calibration} (calibration refused)")
        self.raw_key, self.keys, self.duration_s = check_key(raw_key, "raw_key"), keys, duration_s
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
        queryable = serve_queryable(session, self.keys.glove_calibration, self._answer_calibration)
        if self.record:
            log.info("glove: recording raw samples on %s", self.raw_key)
            return [queryable, subscriber]
        self._publisher = declare_publisher(session, self.keys.glove_joints, GLOVE)
        log.info(
            "glove: raw samples on %s -> %s; new calibrations on %s",
            self.raw_key,
            self.keys.glove_joints,
            self.keys.glove_calibration,
        )
        return [self._publisher, queryable, subscriber]

    def set_calibration(self, text: str, where: str) -> None:
        """Apply a calibration file's text (any thread); raises GloveProfileError (why, what fits) and
        keeps the old one."""
        channel_map = self.profile.channel_map(calibration_from_text(text, where, self.profile))
        with self._lock:
            self.map = channel_map
            self._calibration, self._applied = where, self._applied + 1
        log.info("glove: calibration from %s applied", where)

    def _answer_calibration(self, payload: bytes | None) -> tuple[bool, bytes]:
        """The calibration queryable (a Zenoh thread): apply the payload if there is one; reply what runs."""
        where = f"the calibration sent on {self.keys.glove_calibration}"
        if payload:
            try:
                if len(payload) > MAX_CALIBRATION_BYTES:
                    raise GloveProfileError(f"{where}: {len(payload)} bytes; at most {MAX_CALIBRATION_BYTES}")
                try:
                    text = payload.decode("utf-8")
                except UnicodeDecodeError as e:
                    raise GloveProfileError(f"{where}: not UTF-8 text (a calibration TOML file): {e}") from None
                self.set_calibration(text, where)
            except GloveProfileError as e:
                with self._lock:
                    self._refused += 1
                self._calibration_log.note("refused", str(e))
                return False, encode_json({"error": str(e)})
        with self._lock:
            answer = {"profile": self.profile.name, "calibration": self._calibration, "applied": self._applied}
        return True, encode_json(answer)

    def _wake(self) -> None:
        self.mailbox.close()

    def status(self) -> ListenStatus:
        with self._lock:
            calibration, applied, refused = self._calibration, self._applied, self._refused
        return ListenStatus(
            self._published, self._seq, self._errors, self._out_of_order, self.mailbox.stats(),
            calibration, applied, refused,
        )  # fmt: skip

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
                theta = self.map(sample.values)  # the map in force now (a new calibration swaps it whole)
                payload = encode_joints(theta, stamp=time.time(), seq=seq, extra={"t_source": sample.t})
            except HandmapError as e:
                self._errors += 1
                self._error_log.note("not_sent", f"raw sample at t = {sample.t}: {e}")
                continue
            publisher.put(payload)
            self._seq, self._published = seq, self._published + 1
            seq += 1
        self._error_log.flush()
        self._calibration_log.flush()

    def _keep(self, sample: RawSample) -> None:
        if self._t and sample.t <= self._t[-1]:
            self._out_of_order += 1
            return
        self._t.append(sample.t)
        self._theta.append(self.map(sample.values))
        self._published += 1
