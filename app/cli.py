"""The `handmap` command line: one subcommand per job, errors as one clear line (no traceback)."""

from __future__ import annotations

import argparse
import logging
import sys
from collections.abc import Callable, Sequence

from app.errors import HandmapError

# Each entry: module path whose `register(subparsers)` adds its subcommand(s) and sets `func`.
SUBCOMMANDS: tuple[str, ...] = (
    "app.commands.map_file",
    "app.commands.bench",
    "app.commands.models",
    "app.commands.robots",
    "app.commands.glove",
    "app.commands.mapper",
    "app.commands.robot",
    "app.commands.router",
    "app.commands.demo",
    "app.commands.serve",
)


def build_parser() -> argparse.ArgumentParser:
    """The argument parser with every subcommand registered."""
    import importlib

    parser = argparse.ArgumentParser(prog="handmap", description=__doc__)
    parser.add_argument("-v", "--verbose", action="store_true", help="log debug messages")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for module in SUBCOMMANDS:
        importlib.import_module(module).register(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the console script; returns the exit status."""
    parser = build_parser()
    args = parser.parse_args(argv)
    logging.basicConfig(
        level=logging.DEBUG if args.verbose else logging.INFO,
        format="%(asctime)s %(levelname)s %(name)s: %(message)s",
    )
    func: Callable[[argparse.Namespace], int] = args.func
    try:
        return func(args)
    except HandmapError as e:
        print(f"handmap {args.command}: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130


if __name__ == "__main__":
    sys.exit(main())
