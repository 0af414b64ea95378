"""Running a node from the command line: until it ends or SIGINT/SIGTERM, with a status line now and then."""

from __future__ import annotations

import gc
import logging
import signal
from collections.abc import Callable
from types import FrameType

from app.transport.node import Node

STATUS_EVERY_S = 5.0


def freeze_startup_objects() -> None:
    """Collect once, then move every object alive now (imports, models, compiled kernels: ~80k) out of
    the collector's reach: a full collection pauses all threads ~25 ms otherwise, a latency spike
    in the middle of a stream. Call once a node has started."""
    gc.collect()
    gc.freeze()


def run_node(node: Node, status: Callable[[], str], log: logging.Logger, every_s: float = STATUS_EVERY_S) -> int:
    """Start node, log status() every every_s seconds until it ends or a signal stops it; exit code 0."""

    def on_signal(signum: int, frame: FrameType | None) -> None:
        node.stop_soon()

    previous = signal.signal(signal.SIGTERM, on_signal)
    node.start()
    freeze_startup_objects()
    try:
        while not node.wait(every_s):
            log.info(status())
    except KeyboardInterrupt:
        pass
    finally:
        node.stop()
        signal.signal(signal.SIGTERM, previous)
    return 0
