"""`handmap robots import FILE [-o DIR]` and `handmap robots check PROFILE`: write a robot profile for a
hand URDF or MJCF from its geometry, print what was decided, and check a profile with one-finger flexion motions."""

from __future__ import annotations

import argparse
from pathlib import Path

from app.errors import ModelError
from app.hands.importer import import_urdf
from app.hands.profile import PROFILE_FILE, UNDECIDED, load_profile
from app.mapping.profile_check import check_profile
from app.paths import output_dir


def register(robots: argparse.ArgumentParser) -> None:
    """The `robots` options: its `import` and `check` subcommands."""
    actions = robots.add_subparsers(dest="action", required=True, metavar="ACTION")
    p = actions.add_parser(
        "import",
        help="write a profile.toml for a hand URDF or MJCF, deciding palm, fingers, thumb, side and joint signs",
        description="Write DIR/profile.toml for the hand in FILE from its geometry (names are not read), print "
        "every decision (joint, human joint, sign, range, why), then check the profile as `robots check` does. "
        f"Best guesses where the geometry cannot tell are marked {UNDECIDED!r} in comments; the profile loads.",
    )
    p.add_argument(
        "urdf", type=Path, metavar="FILE", help="the hand's URDF, or its MJCF (.xml, MuJoCo Menagerie layout)"
    )
    p.add_argument(
        "-o", "--out", type=Path, default=None, metavar="DIR", help=f"default: {output_dir('hand_models')}/<FILE name>/"
    )
    p.add_argument("--force", action="store_true", help="overwrite an existing DIR/profile.toml")
    p.set_defaults(func=run_import)
    c = actions.add_parser(
        "check",
        help="check a robot profile: flexing each human finger alone must curl that robot finger and no other",
        description="Map one-finger flexion motions through the profile (k = 1) and print, per finger, ok or "
        "what to edit. Exit status 1 if any finger fails.",
    )
    c.add_argument("profile", metavar="PROFILE", help="a profile by name (allegro_hand), folder or profile.toml path")
    c.set_defaults(func=run_check)


def run_import(args: argparse.Namespace) -> int:
    """Import, print the decisions as a table, write the profile, check it."""
    result = import_urdf(args.urdf)
    folder = args.out if args.out is not None else output_dir("hand_models") / result.name
    path = folder / PROFILE_FILE
    if path.exists() and not args.force:
        raise ModelError(f"{path} exists; pass --force to overwrite it, or -o another folder")
    print(result.table())
    folder.mkdir(parents=True, exist_ok=True)
    path.write_text(result.toml(folder))
    for guess in result.guesses:
        print(f"{UNDECIDED} (best guess, marked in the profile): {guess}")
    print(f"wrote {path}; drive it with --robot {result.name if args.out is None else folder}")
    return _print_check(path)


def run_check(args: argparse.Namespace) -> int:
    """Check a profile; 1 if a finger fails."""
    return _print_check(args.profile)


def _print_check(profile: str | Path) -> int:
    results = check_profile(load_profile(profile))
    for r in results:
        print(f"check {r.finger}: {'ok' if r.ok else 'FAILED'}: {r.message}")
    failed = [r.finger for r in results if not r.ok]
    print(f"check: {'failed for ' + ', '.join(failed) + ': edit the profile as said' if failed else 'passed'}")
    return 1 if failed else 0
