"""`handmap serve`: the dashboard and the mapper, for an external glove and robot (real or
`handmap glove` / `handmap robot`). Listens on tcp/127.0.0.1:7447 by default, where those connect."""

from __future__ import annotations

import argparse
import logging

from app.commands.dashboard_options import add_stack_arguments, run_stack, stack_config_from_args

log = logging.getLogger("app.commands.serve")


def register(p: argparse.ArgumentParser) -> None:
    """The `serve` options."""
    add_stack_arguments(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Serve until Ctrl-C / SIGTERM (or --duration)."""
    # external nodes connect to the given endpoint: never move it silently
    return run_stack(stack_config_from_args(args, fallback_listen=False), "serve", log, args.duration)
