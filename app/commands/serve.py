"""`handmap serve`: the dashboard and the mapper, for an external glove and robot (real or
`handmap glove` / `handmap robot`). Listens on tcp/127.0.0.1:7447 by default, where those connect."""

from __future__ import annotations

import argparse
import logging

from app.commands.dashboard_options import add_dashboard_arguments, dashboard_config_from_args, run_stack
from app.commands.mapper_options import (
    add_mapper_arguments,
    add_mapper_node_arguments,
    mapper_config_from_args,
    mapper_node_config_from_args,
)
from app.dashboard.stack import StackConfig
from app.transport.options import add_session_arguments, keys_from_args, session_config_from_args
from app.transport.session import DEFAULT_ENDPOINT

log = logging.getLogger("app.commands.serve")


def register(p: argparse.ArgumentParser) -> None:
    """The `serve` options."""
    add_mapper_arguments(p)
    add_mapper_node_arguments(p)
    add_dashboard_arguments(p)
    add_session_arguments(p, listen=(DEFAULT_ENDPOINT,))
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Serve until Ctrl-C / SIGTERM (or --duration)."""
    keys = keys_from_args(args)
    config = StackConfig(
        session=session_config_from_args(args),
        fallback_listen=False,  # external nodes connect to the given endpoint: never move it silently
        keys=keys,
        mapper=mapper_node_config_from_args(args, keys),
        mapper_config=mapper_config_from_args(args),
        glove=None,
        robot=None,
        dashboard=dashboard_config_from_args(args),
    )
    return run_stack(config, "serve", log, args.duration)
