"""The `handmap` command line: one subcommand per job, errors as one clear line (no traceback).

Only the module of the command being run is imported (its libraries with it): `handmap --help`
lists every command from the table below without importing any, and `handmap glove` does not load
the mapper's compiler (numba), scipy, MuJoCo or the dashboard (viser).
"""

from __future__ import annotations

import argparse
import importlib
import importlib.metadata
import logging
import sys
from collections.abc import Callable, Collection, Sequence

from app.errors import HandmapError

# name -> (module whose `register(parser)` adds the command's options and sets `func`, one-line help), in the
# order a user meets them: the demo and the dashboard, the nodes, recordings and offline mapping, the hand
# models, the benchmarks
COMMANDS: dict[str, tuple[str, str]] = {
    "demo": (
        "app.commands.demo",
        "glove (demo motion) + mapper (own process) + MuJoCo robot + dashboard; prints the URL",
    ),
    "serve": ("app.commands.serve", "dashboard + mapper for an external glove and robot; prints the URL"),
    "glove": (
        "app.commands.glove",
        "publish human joint angles: synthetic motion, CSV replay, keypoints or a data glove's raw channels",
    ),
    "camera": (
        "app.commands.camera",
        "track the hand in a camera or video (MediaPipe) and publish its angles as a glove",
    ),
    "xr": ("app.commands.xr", "serve the headset page (WebXR hand tracking) and publish both hands' angles as gloves"),
    "mapper": (
        "app.commands.mapper",
        "map glove samples to robot commands (Feature Points Set), serve mapper/config",
    ),
    "robot": (
        "app.commands.robot",
        "simulate the robot hand in MuJoCo: subscribe to robot/command, publish robot/state",
    ),
    "router": (
        "app.commands.router",
        "run a Zenoh router (no zenohd needed): nodes connect to it with --mode client --connect",
    ),
    "record": ("app.commands.record", "record one hand's Zenoh streams into an MCAP file (JointState, metrics)"),
    "recording": ("app.commands.recording", "work on MCAP recordings: `repair FILE` completes one a crash cut short"),
    "map": ("app.commands.map_file", "map a trajectory CSV of human angles to robot angles"),
    "calibrate": (
        "app.commands.calibrate",
        "fit a data glove's profile to a labelled raw recording: gains, offsets, couplings",
    ),
    "robots": ("app.commands.robots", "robot profiles of real hands (URDF)"),
    "models": ("app.commands.models", "hand model assets (URDF, MJCF, meshes)"),
    "bench": ("app.commands.bench", "measure cycle time, evaluations, batch rate and quality"),
}


class CommandParser(argparse.ArgumentParser):
    """A subcommand's parser: it refuses the arguments it does not know itself, so that the error and the
    usage are the command's (`handmap robot: error: unrecognized arguments: ...`), not the top level's."""

    def parse_known_args(  # type: ignore[override]  # typeshed overloads it on the namespace type
        self, args: Sequence[str] | None = None, namespace: argparse.Namespace | None = None
    ) -> tuple[argparse.Namespace, list[str]]:
        parsed, extras = super().parse_known_args(args, namespace)
        if extras:
            self.error(f"unrecognized arguments: {' '.join(extras)}")
        return parsed, extras


class VersionAction(argparse.Action):
    """--version: the installed package's version, read from its metadata when asked (not at every start)."""

    def __init__(self, option_strings: Sequence[str], dest: str, help: str | None = None) -> None:
        super().__init__(option_strings, dest, nargs=0, default=argparse.SUPPRESS, help=help)

    def __call__(self, parser: argparse.ArgumentParser, *_: object) -> None:
        try:
            version = importlib.metadata.version("handmap")
        except importlib.metadata.PackageNotFoundError:
            parser.exit(1, "handmap: no package metadata: this checkout is not installed (pip install -e .)\n")
        print(f"handmap {version}")
        parser.exit()


def build_parser(commands: Collection[str] | None = None) -> argparse.ArgumentParser:
    """The argument parser. commands: the subcommands whose modules are imported and whose options are
    registered (None: all); the others are listed by name and help line only."""
    parser = argparse.ArgumentParser(prog="handmap", description=(__doc__ or "").split("\n\n")[0])
    parser.add_argument("-v", "--verbose", action="store_true", help="log debug messages")
    parser.add_argument("-V", "--version", action=VersionAction, help="print the installed version and exit")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND", parser_class=CommandParser)
    for name, (module_name, help_line) in COMMANDS.items():
        if commands is not None and name not in commands:
            sub.add_parser(name, help=help_line)
            continue
        module = importlib.import_module(module_name)
        module.register(sub.add_parser(name, help=help_line, description=module.__doc__))
    return parser


def command_named(argv: Sequence[str]) -> str | None:
    """The subcommand argv names: its first word that is not an option (None: only options, e.g. --help)."""
    return next((arg for arg in argv if not arg.startswith("-")), None)


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the console script; returns the exit status."""
    argv = sys.argv[1:] if argv is None else argv
    command = command_named(argv)
    parser = build_parser(() if command is None else (command,))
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
