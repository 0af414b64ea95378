"""`handmap models build [NAME ...]`: generate URDF, MJCF, scene and meshes from each hand.toml.

They are written into `hand_models/<name>/` of a checkout; an installed package is never written
(its models come built): there they go to `<cache>/hand_models/<name>/` (app/paths.py).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from app.hands.generate import out_of_date, write_generated
from app.hands.model import available_models, load_hand
from app.paths import output_dir


def register(models: argparse.ArgumentParser) -> None:
    """The `models` options: its `build` subcommand."""
    actions = models.add_subparsers(dest="action", required=True, metavar="ACTION")
    build = actions.add_parser(
        "build",
        help="generate <name>.urdf, <name>.xml, scene.xml and assets/ from hand.toml",
        description="Generate each model's URDF, MJCF (<name>.xml, scene.xml) and meshes (assets/*.stl) "
        "from its hand_models/<name>/hand.toml. Output is reproducible bit for bit; files whose bytes "
        "would not change are left alone.",
    )
    build.add_argument("names", nargs="*", metavar="NAME", help="model folders to build (default: all)")
    build.add_argument(
        "--check", action="store_true", help="write nothing; exit 1 if any generated file is out of date"
    )
    build.add_argument(
        "--out",
        type=Path,
        default=None,
        metavar="DIR",
        help=f"write into DIR/<name>/ (default: {output_dir('hand_models')}/<name>/)",
    )
    build.set_defaults(func=run_build)


def _display(path: Path) -> str:
    try:
        return str(path.relative_to(Path.cwd()))
    except ValueError:
        return str(path)


def run_build(args: argparse.Namespace) -> int:
    """Build (or with --check, verify) the named models; prints one line per file."""
    names = args.names or available_models()
    hands = [load_hand(name) for name in names]  # fail before writing anything if a name is wrong
    root = args.out if args.out is not None else output_dir("hand_models")
    if args.check:
        stale = [p for hand in hands for p in out_of_date(hand, root / hand.name)]
        for path in stale:
            print(f"out of date: {_display(path)}")
        if stale:
            print(f"{len(stale)} generated file(s) out of date: run `handmap models build`", file=sys.stderr)
            return 1
        print(f"up to date: {', '.join(h.name for h in hands)}")
        return 0
    for hand in hands:
        changes = write_generated(hand, root / hand.name)
        for change in changes:
            if change.status != "unchanged":
                print(f"{change.status:>9}  {_display(change.path)} ({change.size} bytes)")
        n_written = sum(c.status == "written" for c in changes)
        print(
            f"{hand.name}: {n_written} written, {sum(c.status == 'unchanged' for c in changes)} unchanged, "
            f"{sum(c.status == 'removed' for c in changes)} removed"
        )
    return 0
