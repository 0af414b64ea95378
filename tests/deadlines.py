"""How long the tests wait before they give up: every deadline in the suite, from one setting.

A test waits for a state (a message arrived, a process started, the page shows a value) by
polling it until a deadline; the deadline only decides how long a *broken* run takes to fail, never
whether a working one passes. A slow or loaded machine raises them all at once:

    HANDMAP_TEST_TIMEOUT_SCALE=3 python3 -m pytest -q     # every deadline x3 (default 1)

The same factor applies to the Playwright timeouts of the browser tests (`browser_timeout_ms`).
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable

ENV = "HANDMAP_TEST_TIMEOUT_SCALE"


def _scale() -> float:
    text = os.environ.get(ENV, "1")
    try:
        value = float(text)
    except ValueError:
        value = float("nan")
    if not value >= 1.0:
        raise ValueError(f"{ENV}={text!r}: expected a number >= 1 (e.g. 3 on a machine three times slower)")
    return value


SCALE = _scale()
# A node's first start (its kernels compiled, its normalization bounds computed into a fresh cache):
# 2-20 s on a quiet machine, minutes next to a loaded test process. Like every deadline, it only bounds
# how long a broken start takes to fail.
COLD_START_S = 300.0
# A mapper process's answer on mapper/config: well under a second, but next to a loaded test process
# one busy with its first cycles of another optimizer left a query unanswered for over 5 s.
ANSWER_S = 30.0


def deadline_s(seconds: float) -> float:
    """A deadline of `seconds` [s] on a quiet machine, scaled for this one."""
    return seconds * SCALE


def browser_timeout_ms(seconds: float = 30.0) -> float:
    """A Playwright timeout [ms]: `seconds` on a quiet machine, scaled for this one."""
    return 1000.0 * deadline_s(seconds)


def wait_until(predicate: Callable[[], object], timeout: float = 5.0, step: float = 0.005) -> bool:
    """Poll predicate every `step` [s] until it is true or deadline_s(timeout) passes; returns its last value.

    A predicate that raises LookupError (`received[-1]` while nothing has arrived yet, seen when a
    starved process's first message came after the first poll) is not true yet; the last call, at
    the deadline, lets it raise."""
    deadline = time.monotonic() + deadline_s(timeout)
    while time.monotonic() < deadline:
        try:
            if predicate():
                return True
        except LookupError:
            pass
        time.sleep(step)
    return bool(predicate())
