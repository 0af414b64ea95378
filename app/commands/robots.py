"""`handmap robots import FILE [-o DIR]`, `handmap robots check PROFILE` and `handmap robots fit PROFILE`: write a
robot profile for a hand URDF or MJCF from its geometry, print what was decided, check a profile with one-finger
flexion motions, and fit its offsets to the human hand's motions."""

from __future__ import annotations

import argparse
from pathlib import Path

from app.errors import ModelError
from app.hands.importer import import_urdf
from app.hands.model import load_hand
from app.hands.profile import PROFILE_FILE, UNDECIDED, load_profile
from app.hands.profile_edit import with_offsets_text
from app.mapping.mapper import OPTIMIZERS, MapperConfig
from app.mapping.offset_fit import FIT_MOTIONS, FIT_SECONDS, fit_motion, fit_offsets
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
    f = actions.add_parser(
        "fit",
        help="fit a robot profile's offsets (the robot angle a human zero becomes) to the human hand's motions",
        description="Choose each driven joint's offset_deg by coordinate search, minimizing the mean D of the "
        f"mapping over the human model's synthetic motions ({', '.join(FIT_MOTIONS)}); print before and after, "
        "and with --write put the fitted offsets into the profile.toml (every other line kept) and check it as "
        "`robots check` does (exit status 1 if a finger fails). Takes minutes.",
    )
    f.add_argument("profile", metavar="PROFILE", help="a profile by name (allegro_hand), folder or profile.toml path")
    f.add_argument("--write", action="store_true", help="write the fitted offsets into the profile.toml")
    f.add_argument("--joints", default=None, metavar="A,B", help="fit only these driven joints (default: all)")
    f.add_argument("--optimizer", default="golden", choices=OPTIMIZERS, help="the mapping to fit for (default golden)")
    f.add_argument(
        "--seconds", type=float, default=FIT_SECONDS, metavar="S", help="of each motion (default %(default)g)"
    )
    f.add_argument(
        "--human", default="human_default", metavar="NAME", help="the human hand model (default %(default)s)"
    )
    f.set_defaults(func=run_fit)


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
    status = _print_check(path)
    print(f"next: handmap robots fit {folder} --write  (fits its offsets to the human hand's motions: minutes)")
    return status


def run_check(args: argparse.Namespace) -> int:
    """Check a profile; 1 if a finger fails."""
    return _print_check(args.profile)


def run_fit(args: argparse.Namespace) -> int:
    """Fit, print the table, write the profile if asked."""
    profile = load_profile(args.profile)
    joints = None
    if args.joints is not None:
        joints = tuple(j.strip() for j in args.joints.split(",") if j.strip())
        unknown = [j for j in joints if j not in profile.joints]
        if unknown or not joints:
            driven = ", ".join(j for j in profile.command_order if j in profile.joints)
            raise ModelError(f"--joints: {', '.join(unknown) or 'none given'} not driven joints of {profile.name}; "
                             f"driven: {driven}")  # fmt: skip
    if not args.seconds > 0:
        raise ModelError(f"--seconds must be > 0, got {args.seconds:g}")
    print(f"fitting the offsets of {profile.name} ({profile.path}) on {args.seconds:g} s of each of "
          f"{', '.join(FIT_MOTIONS)} ({args.optimizer})", flush=True)  # fmt: skip
    result = fit_offsets(
        load_hand(args.human),
        profile,
        MapperConfig(optimizer=args.optimizer),
        fit_motion(args.seconds),
        joints=joints,
        progress=lambda line: print(line, flush=True),
    )
    print(result.table())
    changed = result.changed()
    if not changed:
        print("every offset kept: nothing to write")
        return 0
    if not args.write:
        print(f"pass --write to put them into {profile.path}")
        return 0
    profile.path.write_text(with_offsets_text(profile.path.read_text(), profile.path, changed))
    print(f"wrote the offsets of {', '.join(changed)} into {profile.path}")
    return _print_check(profile.path)


def _print_check(profile: str | Path) -> int:
    results = check_profile(load_profile(profile))
    for r in results:
        print(f"check {r.finger}: {'ok' if r.ok else 'FAILED'}: {r.message}")
    failed = [r.finger for r in results if not r.ok]
    print(f"check: {'failed for ' + ', '.join(failed) + ': edit the profile as said' if failed else 'passed'}")
    return 1 if failed else 0
