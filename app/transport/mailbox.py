"""The newest-wins mailbox: the hand-over from a Zenoh callback to a node's own loop thread.

The callback (`Mailbox.on_sample`, run on a Zenoh thread) only checks the size, decodes and
either puts the message or counts a rejection; it never raises and never runs node logic
(app/ARCHITECTURE.md, "Threads"). The consumer thread `take()`s the newest message it has not yet
seen; a message overwritten before it was taken is counted as dropped. A rejected sample leaves
the slot alone, so the last good message stays in force whatever garbage follows it.

A mailbox given `stamp_of` (the message's own stamp [s, time.time()]) also orders by stamp, on
arrival: a message not newer than the newest accepted one is rejected (`not_newer`: a replay, a
duplicate, a late sample), and so is one stamped more than `max_ahead_s` ahead of this machine's
clock (`future_stamp`: it never becomes the reference a clock running ahead could hold everything
back with). So a flood of old or duplicate samples costs its decode and displaces nothing.

    box = Mailbox(decode_joints, name=keys.glove_joints)
    box.subscribe(session, keys.glove_joints)         # the mailbox keeps the subscriber alive
    letter = box.take(timeout=0.01)                   # Letter(value, t_received) or None

This module does not import zenoh: it only uses `session.declare_subscriber` and
`sample.payload`, so it is tested with real sessions and usable with fakes alike.
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Generic, TypeVar

from app.transport.codec import MAX_PAYLOAD_BYTES, DecodeError, Reject
from app.transport.ratelimit import RejectLog

T = TypeVar("T")
log = logging.getLogger("app.transport")

INTERNAL = "internal"  # rejection reason for a decoder that raised something else than DecodeError
MAX_AHEAD_S = 0.5  # a stamped message at most this far ahead of the local clock is accepted [s]


@dataclass(frozen=True, slots=True)
class Letter(Generic[T]):
    """One delivered message. t_received: time.time() [s] when the callback got the sample."""

    value: T
    t_received: float
    number: int  # 1, 2, ...: the count of good messages put so far when this one arrived


@dataclass(frozen=True)
class MailboxStats:
    """Counters of a mailbox, a consistent snapshot."""

    received: int  # good messages put (decoded and accepted)
    taken: int  # messages handed to the consumer
    dropped: int  # good messages overwritten by a newer one before they were taken
    rejected: int  # samples that failed size check or decoding (sum of rejected_by_reason)
    rejected_by_reason: dict[str, int]  # Reject value (or "internal") -> count

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready form, for metrics messages."""
        return {
            "received": self.received,
            "taken": self.taken,
            "dropped": self.dropped,
            "rejected": self.rejected,
            "rejected_by_reason": dict(self.rejected_by_reason),
        }


class Mailbox(Generic[T]):
    """A one-slot, newest-wins, thread-safe hand-over with counters."""

    def __init__(
        self,
        decode: Callable[[bytes], T],
        *,
        name: str = "mailbox",
        max_payload_bytes: int = MAX_PAYLOAD_BYTES,
        reject_log: RejectLog | None = None,
        stamp_of: Callable[[T], float] | None = None,
        max_ahead_s: float = MAX_AHEAD_S,
    ) -> None:
        """decode: payload bytes -> value, raising DecodeError for a bad payload.
        name: the stream, for log lines; reject_log: where rejections are logged (default: a
        RejectLog on logger `app.transport`, one line per reason per 5 s); stamp_of: value -> its
        stamp [s] to order by (None: newest arrival wins, whatever its stamp); max_ahead_s [s]: see above."""
        self.decode = decode
        self.stamp_of, self.max_ahead_s = stamp_of, max_ahead_s
        self.name = name
        self.max_payload_bytes = max_payload_bytes
        self.reject_log = reject_log or RejectLog(log, name)
        self._cond = threading.Condition(threading.Lock())
        self._pending: Letter[T] | None = None  # newest message not yet taken
        self._latest: Letter[T] | None = None  # newest good message, taken or not
        self._received = self._taken = self._dropped = 0
        self._rejected: dict[str, int] = {}
        self._closed = False
        self._subscribers: list[Any] = []  # kept alive: Zenoh undeclares dropped subscribers

    # ----------------------------------------------------------------- producer side (any thread)

    def on_sample(self, sample: Any) -> None:
        """Zenoh subscriber callback: size check, decode the payload, put or reject. Never raises."""
        self.accept(sample, lambda s: self.decode(s.payload.to_bytes()))

    def accept(self, sample: Any, read: Callable[[Any], T]) -> None:
        """Size check, read(sample) (the payload and whatever else the sample carries, e.g. an attachment),
        put or reject. Never raises; read raises DecodeError for a bad sample."""
        t_received = time.time()
        try:
            size = len(sample.payload)
            if size > self.max_payload_bytes:  # refuse before copying the bytes out of Zenoh
                self.reject(Reject.TOO_LARGE, f"{size} bytes; at most {self.max_payload_bytes} are read")
                return
            value = read(sample)
        except DecodeError as e:
            self.reject(e.reason, e.detail)
            return
        except Exception as e:  # a decoder bug must not take the Zenoh thread down either
            self.reject(INTERNAL, f"{type(e).__name__}: {e}")
            return
        self.put(value, t_received)

    def put(self, value: T, t_received: float | None = None) -> None:
        """Offer a good message; it replaces an untaken one (counted as dropped), unless its stamp is
        refused (see the module docstring)."""
        t = time.time() if t_received is None else t_received
        stamp_of = self.stamp_of
        stamp = None if stamp_of is None else stamp_of(value)
        if stamp is not None and stamp > t + self.max_ahead_s:
            self.reject(Reject.FUTURE_STAMP, f"stamp {stamp:.3f} is {stamp - t:.3f} s ahead of this machine's clock "
                        f"(at most {self.max_ahead_s:g} s): sync the sender's clock (e.g. chrony)")  # fmt: skip
            return
        with self._cond:
            newest = None if stamp_of is None or self._latest is None else stamp_of(self._latest.value)
            fresh = stamp is None or newest is None or stamp > newest
            if fresh:
                self._received += 1
                letter = Letter(value, t, self._received)
                if self._pending is not None:
                    self._dropped += 1
                self._pending = self._latest = letter
                self._cond.notify_all()
        if not fresh:
            self.reject(Reject.NOT_NEWER, f"stamp {stamp} is not after {newest}, the newest accepted")

    def reject(self, reason: str, detail: str = "") -> None:
        """Count a rejected sample under `reason` and log it at a limited rate."""
        key = str(reason)
        with self._cond:
            self._rejected[key] = self._rejected.get(key, 0) + 1
        self.reject_log.note(key, detail)

    # ----------------------------------------------------------------- consumer side

    def take(self, timeout: float | None = 0.0) -> Letter[T] | None:
        """The newest message not taken yet, or None.

        timeout: 0 returns at once; > 0 waits up to that many seconds for one; None waits until
        one arrives or the mailbox is closed.
        """
        with self._cond:
            if self._pending is None and timeout != 0.0 and not self._closed:
                self._cond.wait_for(lambda: self._pending is not None or self._closed, timeout)
            letter, self._pending = self._pending, None
            if letter is not None:
                self._taken += 1
            return letter

    @property
    def latest(self) -> Letter[T] | None:
        """The newest good message, whether taken or not (the one that "stays in force")."""
        with self._cond:
            return self._latest

    def stats(self) -> MailboxStats:
        """A consistent snapshot of the counters."""
        with self._cond:
            rejected = dict(self._rejected)
            return MailboxStats(self._received, self._taken, self._dropped, sum(rejected.values()), rejected)

    def close(self) -> None:
        """Wake every waiting `take` (None unless a message is pending); flush the reject log."""
        with self._cond:
            self._closed = True
            self._cond.notify_all()
        self.reject_log.flush()

    # ----------------------------------------------------------------- wiring

    def subscribe(self, session: Any, key_expr: str, read: Callable[[Any], T] | None = None) -> Any:
        """Declare a subscriber on `key_expr` that feeds this mailbox and return it; read(sample): how a
        sample becomes a value (default: `decode` of its payload, see `accept`).

        Zenoh undeclares a subscriber when its Python object is dropped, so the mailbox keeps a
        reference; `undeclare()` it or close the session to stop the feed.
        """
        callback = self.on_sample if read is None else lambda sample: self.accept(sample, read)
        subscriber = session.declare_subscriber(key_expr, callback)
        self._subscribers.append(subscriber)
        return subscriber
