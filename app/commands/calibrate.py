"""`handmap calibrate RAW.csv --profile P --labels COLUMN -o calibration.toml`: fit a glove profile.

RAW.csv holds `t`, one column per channel under the profile's names and the label column naming the
poses (app/glove/calibration.py). The fit is bounded by the human model's range of motion. Prints
what was fitted (gain, offset, residual and worst-fitted pose per channel, couplings), the joints the
bound held, the poses to redo, a warning for every channel that never moved, and the joints the poses
cannot determine; refuses, naming them, unless --partial (those joints then keep the profile's values).
"""

from __future__ import annotations

import argparse
import logging
from pathlib import Path

import numpy as np

from app.glove.calibration import POSES, fit_calibration, write_calibration
from app.glove.profile import available_profiles, load_profile
from app.glove.raw import read_raw
from app.hands.model import load_hand
from app.hands.sides import DEFAULT_HUMAN
from app.trajectory import check_writable

log = logging.getLogger("app.commands.calibrate")


def register(p: argparse.ArgumentParser) -> None:
    """The `calibrate` options."""
    p.add_argument("raw", type=Path, metavar="RAW.csv", help="raw recording: t, the profile's channels, the labels")
    p.add_argument("--profile", required=True, help=f"glove profile: {', '.join(available_profiles())} or a .toml path")
    p.add_argument("--labels", required=True, metavar="COLUMN", help=f"the label column ({', '.join(POSES[:4])}, ...)")
    p.add_argument(
        "-o", "--out", type=Path, required=True, metavar="calibration.toml", help="calibration file to write"
    )
    p.add_argument("--human", default=DEFAULT_HUMAN["right"], help="human model whose range of motion sets the poses")
    p.add_argument("--partial", action="store_true", help="write it even if some joints stay undetermined")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Fit, print the report, write the file; exit code 0."""
    out = check_writable(args.out)
    profile = load_profile(args.profile)
    recording = read_raw(args.raw, profile, label_column=args.labels)
    limits_deg = np.degrees(load_hand(args.human).limits)
    report = fit_calibration(profile, recording, limits_deg, partial=args.partial)
    for line in report.lines():
        print(line)
    write_calibration(out, profile, report, args.raw.name)
    print(f"wrote {out} (glove profile {profile.name})")
    return 0
