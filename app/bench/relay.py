"""The raw relay: a process that forwards every payload from one key to another, inside the Zenoh
callback (no decoding, no thread hand-over), padded with spaces to the size of a command.

The latency benchmark puts it where the mapper would be, to measure the raw Zenoh latency of the
same path (glove -> middle process -> sink) with the same payload sizes:

    python -m app.bench.relay --listen tcp/127.0.0.1:7500 --in-key a/glove/joints --out-key a/robot/command
"""

from __future__ import annotations

import argparse
import logging
import signal
import threading
from collections.abc import Sequence
from types import FrameType
from typing import Any

from app.transport.session import COMMAND, SessionConfig, declare_publisher, open_session

log = logging.getLogger("app.bench.relay")


def main(argv: Sequence[str] | None = None) -> int:
    """Forward until SIGTERM or SIGINT."""
    p = argparse.ArgumentParser(prog="python -m app.bench.relay", description=__doc__)
    p.add_argument("--listen", action="append", default=None, help="endpoint to listen on (repeatable)")
    p.add_argument("--connect", action="append", default=None, help="endpoint to connect to (repeatable)")
    p.add_argument("--in-key", required=True, help="key expression to subscribe to")
    p.add_argument("--out-key", required=True, help="key expression to put every payload on")
    p.add_argument("--pad", type=int, default=0, help="spaces appended to every payload (JSON allows them)")
    args = p.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(levelname)s %(name)s: %(message)s")
    config = SessionConfig(
        listen=None if args.listen is None else tuple(args.listen),
        connect=None if args.connect is None else tuple(args.connect),
    )
    stop = threading.Event()

    def on_signal(signum: int, frame: FrameType | None) -> None:
        stop.set()

    signal.signal(signal.SIGTERM, on_signal)
    signal.signal(signal.SIGINT, on_signal)
    session = open_session(config)
    publisher = declare_publisher(session, args.out_key, COMMAND)
    pad = b" " * max(0, args.pad)
    forwarded = [0]

    def on_sample(sample: Any) -> None:
        publisher.put(sample.payload.to_bytes() + pad)
        forwarded[0] += 1

    subscriber = session.declare_subscriber(args.in_key, on_sample)
    log.info("relay: forwarding %s -> %s (+%d bytes), Zenoh %s", args.in_key, args.out_key, len(pad), config.describe())
    stop.wait()
    subscriber.undeclare()
    publisher.undeclare()
    session.close()
    log.info("relay: stopped after %d messages", forwarded[0])
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
