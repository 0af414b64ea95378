"""`handmap robots import URDF [-o DIR]`: write a robot profile for a hand URDF and print what was decided."""

from __future__ import annotations

import argparse
from pathlib import Path

from app.errors import ModelError
from app.hands.importer import import_urdf
from app.hands.profile import PROFILE_FILE, UNDECIDED
from app.paths import output_dir


def register(robots: argparse.ArgumentParser) -> None:
    """The `robots` options: its `import` subcommand."""
    actions = robots.add_subparsers(dest="action", required=True, metavar="ACTION")
    p = actions.add_parser(
        "import",
        help="write a profile.toml for a hand URDF, deciding palm, fingers, thumb, side and joint signs",
        description="Write DIR/profile.toml for the hand in URDF from its geometry alone (names are not read) "
        f"and print every decision. What cannot be decided is written as {UNDECIDED!r} and must be edited "
        "before the profile loads.",
    )
    p.add_argument("urdf", type=Path, metavar="URDF", help="the hand's URDF file")
    p.add_argument(
        "-o", "--out", type=Path, default=None, metavar="DIR", help=f"default: {output_dir('hand_models')}/<URDF name>/"
    )
    p.add_argument("--force", action="store_true", help="overwrite an existing DIR/profile.toml")
    p.set_defaults(func=run_import)


def run_import(args: argparse.Namespace) -> int:
    """Import, print the decisions as a table, write the profile."""
    result = import_urdf(args.urdf)
    folder = args.out if args.out is not None else output_dir("hand_models") / result.name
    path = folder / PROFILE_FILE
    if path.exists() and not args.force:
        raise ModelError(f"{path} exists; pass --force to overwrite it, or -o another folder")
    print(result.table())
    folder.mkdir(parents=True, exist_ok=True)
    path.write_text(result.toml(folder))
    undecided = sum(d.kind == "undecided" for d in result.decisions)
    print(f"wrote {path}" + (f" with {undecided} {UNDECIDED} entries: edit them before use" if undecided else ""))
    return 0
