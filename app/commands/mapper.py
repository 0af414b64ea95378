"""`handmap mapper`: map glove samples to robot commands over Zenoh, serving its configuration."""

from __future__ import annotations

import argparse
import logging

from app.commands.mapper_options import add_mapper_arguments, mapper_config_from_args
from app.commands.running import run_node
from app.mapping.node import MapperNode, MapperNodeConfig
from app.transport.options import add_session_arguments, keys_from_args, session_config_from_args
from app.transport.session import DEFAULT_ENDPOINT

log = logging.getLogger("app.commands.mapper")


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the `mapper` subcommand."""
    p = subparsers.add_parser(
        "mapper",
        help="map glove samples to robot commands (Feature Points Set), serve mapper/config",
        description=__doc__ + f" Listens on {DEFAULT_ENDPOINT} by default (the glove and robot connect there).",
    )
    add_mapper_arguments(p)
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
    mapper_config = mapper_config_from_args(args)
    session = session_config_from_args(args)
    log.info("mapper: Zenoh %s", session.describe())
    node = MapperNode(node_config, mapper_config, session)

    def status() -> str:
        cycle, glove = node.last_cycle(), node.counters()["glove"]
        if cycle is None or node.stale:
            return f"mapper: waiting for glove samples on {node_config.keys.glove_joints} (stale)"
        r = cycle.result
        return (
            f"mapper: seq {cycle.seq}, {node.glove_rate_hz():.0f} Hz, D {r.D:.4f} (k=1: {r.D_k1:.4f}), "
            f"cycle {1e6 * r.elapsed_s:.0f} us, latency {1e6 * cycle.latency_s:.0f} us, "
            f"dropped {glove['dropped']}, rejected {glove['rejected']}"
        )

    return run_node(node, status, log)
