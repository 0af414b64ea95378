"""`handmap recording`: work on recorded MCAP files. `repair FILE` writes a complete copy of a recording
cut short by a crash (no summary: `mcap`'s indexed reader and `ros2 bag` refuse it) from every complete
record, next to it as FILE-repaired.mcap by default; the original is never changed.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from app.recording.naming import open_recording
from app.recording.repair import repair


def register(p: argparse.ArgumentParser) -> None:
    """The `recording` subcommands."""
    sub = p.add_subparsers(dest="action", required=True, metavar="ACTION")
    r = sub.add_parser("repair", help="write a complete copy of an MCAP file cut short by a crash")
    r.add_argument("file", type=Path, help="the MCAP file to read (not changed)")
    r.add_argument("-o", "--output", type=Path, help="the new file to write (default: FILE-repaired.mcap beside it)")
    r.set_defaults(func=run_repair)


def run_repair(args: argparse.Namespace) -> int:
    """Repair args.file into args.output (a new file); print what was kept and what was left out."""
    target = args.output or args.file.with_name(f"{args.file.stem}-repaired.mcap")
    report = repair(args.file, open_recording(target), target)
    print(report.describe())
    return 0
