"""What `handmap demo` and `handmap serve` share: the dashboard options and running the stack until a signal."""

from __future__ import annotations

import argparse
import logging
import signal
import threading
import time
from pathlib import Path
from types import FrameType

from app.commands.running import freeze_startup_objects
from app.dashboard.app import DashboardConfig
from app.dashboard.server import DEFAULT_HOST, DEFAULT_PORT, ServerConfig
from app.dashboard.stack import Stack, StackConfig

STATUS_EVERY_S = 10.0


def add_dashboard_arguments(p: argparse.ArgumentParser) -> None:
    """--host, --port, --recordings, --duration."""
    group = p.add_argument_group("dashboard")
    group.add_argument(
        "--host",
        default=DEFAULT_HOST,
        help=f"interface the page is served on (default: {DEFAULT_HOST}; 0.0.0.0: every interface)",
    )
    group.add_argument(
        "--port",
        type=int,
        default=DEFAULT_PORT,
        help=f"port of the page (default: {DEFAULT_PORT}; the next free one if it is taken)",
    )
    group.add_argument(
        "--recordings",
        type=Path,
        default=Path("recordings"),
        help="where Record saves when no file is given (default: ./recordings)",
    )
    group.add_argument("--duration", type=float, metavar="S", help="stop after S seconds (default: run until Ctrl-C)")


def dashboard_config_from_args(args: argparse.Namespace) -> DashboardConfig:
    return DashboardConfig(server=ServerConfig(host=args.host, port=args.port), recordings=args.recordings)


def run_stack(config: StackConfig, name: str, log: logging.Logger, duration: float | None = None) -> int:
    """Start the stack, print where the page is, run until Ctrl-C, SIGTERM or `duration`; stop cleanly."""
    stop = threading.Event()

    def on_signal(signum: int, frame: FrameType | None) -> None:
        stop.set()

    previous = signal.signal(signal.SIGTERM, on_signal)
    t0 = time.monotonic()
    stack = Stack(config)
    try:
        stack.start()
        freeze_startup_objects()
        assert stack.dashboard is not None and stack.mapper is not None
        dashboard = stack.dashboard
        requested = config.dashboard.server.port if config.dashboard else DEFAULT_PORT
        moved = "" if dashboard.server.get_port() == requested else f" (port {requested} is taken)"
        print(
            f"handmap {name}: dashboard at {dashboard.url}{moved}; Zenoh peer listening on {stack.endpoint}; "
            f"started in {time.monotonic() - t0:.1f} s. Ctrl-C stops.",
            flush=True,
        )
        deadline = None if duration is None else t0 + duration
        while not stop.is_set():
            wait = STATUS_EVERY_S if deadline is None else min(STATUS_EVERY_S, deadline - time.monotonic())
            if wait <= 0 or stop.wait(wait):
                break
            s, cycle = dashboard.stats(), stack.mapper.last_cycle()
            d = "no glove samples yet" if cycle is None else f"D {cycle.result.D:.4f} (k=1: {cycle.result.D_k1:.4f})"
            log.info(
                "%s: %s, %.0f Hz glove, scene %.0f updates/s, %d client(s)",
                name,
                d,
                stack.mapper.glove_rate_hz(),
                s.update_rate_hz,
                s.clients,
            )
    except KeyboardInterrupt:
        pass
    finally:
        stack.stop()
        signal.signal(signal.SIGTERM, previous)
    print(f"handmap {name}: stopped", flush=True)
    return 0
