"""Counted, rate-limited logging of rejected samples: one line per reason per period, with a count.

A flood of garbage must neither crash a node nor drown its log. `RejectLog.note` counts every
rejection; the first of a reason is logged at once, later ones are summed and logged when the
period has passed (on the next rejection of that reason, or on `flush()`):

    WARNING app.transport: handmap/right/glove/joints: rejected 5321 samples (malformed_json)
    in the last 5.0 s; latest: Expecting value: line 1 column 1 (char 0)

Thread-safe: Zenoh calls `note` from its own threads. No timer thread: a node's loop may call
`flush()` now and then (and at shutdown) so that the tail of a burst is reported too.
"""

from __future__ import annotations

import logging
import math
import threading
import time
from collections.abc import Callable

_DETAIL_CHARS = 160


class RejectLog:
    """Rate-limited warnings about rejected samples of one stream."""

    def __init__(
        self,
        logger: logging.Logger,
        what: str,
        *,
        period_s: float = 5.0,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        """what: the stream named in each line (e.g. the key expression); period_s: seconds between
        two lines of the same reason; clock: monotonic seconds (injectable for tests)."""
        if not period_s >= 0:
            raise ValueError(f"period_s must be >= 0, got {period_s}")
        self.logger, self.what, self.period_s, self._clock = logger, what, period_s, clock
        self._lock = threading.Lock()
        self._pending: dict[str, int] = {}  # reason -> rejections not yet logged
        self._latest: dict[str, str] = {}  # reason -> detail of the latest one
        self._last_line: dict[str, float] = {}  # reason -> clock() when its last line went out

    def note(self, reason: str, detail: str = "") -> None:
        """Count one rejection; log a line if this reason's period has passed."""
        now = self._clock()
        with self._lock:
            self._pending[reason] = self._pending.get(reason, 0) + 1
            self._latest[reason] = detail
            last = self._last_line.get(reason, -math.inf)
            if now - last < self.period_s:
                return
            line = self._take(reason, now, last)
        self._emit(line)

    def flush(self) -> None:
        """Log every reason that has unlogged rejections, whatever its period."""
        now = self._clock()
        with self._lock:
            lines = [self._take(r, now, self._last_line.get(r, -math.inf)) for r, n in self._pending.items() if n]
        for line in lines:
            self._emit(line)

    def _take(self, reason: str, now: float, last: float) -> tuple[str, int, float, str]:
        count = self._pending[reason]
        self._pending[reason] = 0
        self._last_line[reason] = now
        return reason, count, now - last, self._latest.get(reason, "")

    def _emit(self, line: tuple[str, int, float, str]) -> None:
        reason, count, elapsed, detail = line
        detail = detail if len(detail) <= _DETAIL_CHARS else detail[: _DETAIL_CHARS - 3] + "..."
        detail = detail.encode("unicode_escape", "backslashreplace").decode("ascii")  # no control chars
        plural = "sample" if count == 1 else "samples"
        if math.isfinite(elapsed):
            self.logger.warning(
                "%s: rejected %d %s (%s) in the last %.1f s; latest: %s",
                self.what, count, plural, reason, elapsed, detail,
            )  # fmt: skip
        else:
            self.logger.warning("%s: rejected %d %s (%s): %s", self.what, count, plural, reason, detail)
