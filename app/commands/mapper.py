"""`handmap mapper`: map glove samples to robot commands over Zenoh, serving its configuration."""

from __future__ import annotations

import argparse
import logging
import signal
import threading
from types import FrameType

from app.mapping.mapper import OPTIMIZERS, MapperConfig
from app.mapping.node import MapperNode, MapperNodeConfig
from app.transport.options import add_session_arguments, keys_from_args, session_config_from_args
from app.transport.session import DEFAULT_ENDPOINT

log = logging.getLogger("app.commands.mapper")
STATUS_EVERY_S = 5.0


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the `mapper` subcommand."""
    p = subparsers.add_parser(
        "mapper",
        help="map glove samples to robot commands (Feature Points Set), serve mapper/config",
        description=__doc__ + f" Listens on {DEFAULT_ENDPOINT} by default (the glove and robot connect there).",
    )
    p.add_argument("--human", default="human_default", help="human hand model (default: human_default)")
    p.add_argument("--robot", default="seed_robot", help="robot hand model (default: seed_robot)")
    p.add_argument("--optimizer", default="golden", choices=OPTIMIZERS, help="default: golden (the seed's)")
    p.add_argument("--bounds", nargs=2, type=float, default=(0.5, 1.5), metavar=("LO", "HI"), help="k bounds")
    p.add_argument("--eps", type=float, default=0.01, help="golden-section tolerance (default 0.01)")
    p.add_argument("--sweeps", type=int, default=1, help="coordinate-wise passes per cycle (default 1)")
    p.add_argument("--stale-after", type=float, default=0.25, metavar="S", help="hold after S s without glove")
    p.add_argument("--max-velocity", type=float, metavar="RAD_S", help="joint velocity limit on commands")
    add_session_arguments(p, listen=(DEFAULT_ENDPOINT,))
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Map until SIGINT/SIGTERM, logging a status line every few seconds."""
    node_config = MapperNodeConfig(
        human=args.human, robot=args.robot, keys=keys_from_args(args),
        stale_after_s=args.stale_after, max_velocity=args.max_velocity,
    )  # fmt: skip
    mapper_config = MapperConfig(
        lo=args.bounds[0], hi=args.bounds[1], eps=args.eps, sweeps=args.sweeps, optimizer=args.optimizer
    )
    session = session_config_from_args(args)
    log.info("mapper: Zenoh %s", session.describe())
    node = MapperNode(node_config, mapper_config, session)
    stop = threading.Event()

    def on_signal(signum: int, frame: FrameType | None) -> None:
        stop.set()

    previous = signal.signal(signal.SIGTERM, on_signal)
    node.start()
    try:
        while not stop.wait(STATUS_EVERY_S):
            cycle, counters = node.last_cycle(), node.counters()
            glove = counters["glove"]
            if cycle is None or node.stale:
                log.info("mapper: waiting for glove samples on %s (stale)", node_config.keys.glove_joints)
                continue
            r = cycle.result
            log.info(
                "mapper: seq %d, %.0f Hz, D %.4f (k=1: %.4f), cycle %.0f us, latency %.0f us, "
                "dropped %d, rejected %d",
                cycle.seq, node.glove_rate_hz(), r.D, r.D_k1, 1e6 * r.elapsed_s, 1e6 * cycle.latency_s,
                glove["dropped"], glove["rejected"],
            )  # fmt: skip
    except KeyboardInterrupt:
        pass
    finally:
        node.stop()
        signal.signal(signal.SIGTERM, previous)
    return 0
