"""Running a node (or several, e.g. one mapper per hand) from the command line: until it ends or
SIGINT/SIGTERM, with a status line now and then."""

from __future__ import annotations

import gc
import logging
import signal
from collections.abc import Callable, Sequence
from types import FrameType

from app.transport.node import Node

STATUS_EVERY_S = 5.0


def freeze_startup_objects() -> None:
    """Collect once, then move every object alive now (imports, models, compiled kernels: ~80k) out of
    the collector's reach: a full collection pauses all threads ~25 ms otherwise, a latency spike
    in the middle of a stream. Call once a node has started."""
    gc.collect()
    gc.freeze()


def run_node(
    node: Node | Sequence[Node], status: Callable[[], str], log: logging.Logger, every_s: float = STATUS_EVERY_S
) -> int:
    """Start the node (or nodes, in order), log status() every every_s seconds until one ends or a signal
    stops them; stop them in reverse order; exit code 0."""
    nodes = [node] if isinstance(node, Node) else list(node)

    def on_signal(signum: int, frame: FrameType | None) -> None:
        for n in nodes:
            n.stop_soon()

    previous = signal.signal(signal.SIGTERM, on_signal)
    started: list[Node] = []
    try:
        for n in nodes:
            started.append(n.start())
        freeze_startup_objects()
        while not nodes[0].wait(every_s) and not any(n.wait(0) for n in nodes[1:]):
            log.info(status())
    except KeyboardInterrupt:
        pass
    finally:
        for n in reversed(started):
            n.stop()
        signal.signal(signal.SIGTERM, previous)
    return 0
