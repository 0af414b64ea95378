"""`handmap glove`: publish human joint angles (synthetic motion, CSV replay, keypoints or a data glove's raw channels).

A data glove goes through a glove profile (`--profile`, REFERENCE.md section 10) and its calibration
(`--calibration`, from `handmap calibrate`): `--raw FILE.csv` replays a raw recording (or, with
`--to-csv OUT.csv`, writes its angles as a trajectory CSV instead of publishing), `--listen-raw KEY`
converts raw samples arriving on a Zenoh key as they come (with `--to-csv`, records them until it stops)
and takes a new calibration at run time on `<prefix>/<hand>/glove/calibration` (app/glove/listen.py).
"""

from __future__ import annotations

import argparse
import logging
from pathlib import Path

from app.commands.glove_options import add_glove_arguments, glove_fields, glove_session
from app.commands.running import run_node
from app.commands.session_options import add_ros2_arguments, keys_from_args, ros2_config_from_args
from app.glove.listen import RawGloveNode
from app.glove.motions import MOTIONS
from app.glove.node import GloveConfig, GloveError, GloveNode
from app.glove.profile import load_calibration, load_profile
from app.glove.raw import raw_angles
from app.trajectory import check_writable, joint_columns, write_trajectory
from app.transport.keys import check_key
from app.transport.session import DEFAULT_ENDPOINT

log = logging.getLogger("app.commands.glove")


def register(p: argparse.ArgumentParser) -> None:
    """The `glove` options."""
    p.description = __doc__ + f" Connects to {DEFAULT_ENDPOINT} by default (where the mapper listens)."
    p.add_argument(
        "--motion",
        choices=MOTIONS,
        default="pinch_power",
        help="synthetic motion (default: pinch_power)",
    )
    p.add_argument("--rate", type=float, default=100.0, help="publication rate [Hz] (default: 100)")
    p.add_argument("--seed", type=int, default=0, help="seed of the synthetic motion (default: 0)")
    p.add_argument(
        "--replay",
        type=Path,
        metavar="FILE",
        help="replay a trajectory CSV (REFERENCE.md section 8) or the glove samples of an MCAP recording",
    )
    p.add_argument("--keypoints", type=Path, metavar="FILE.npy", help="(T, 21, 3) MediaPipe keypoints [m]")
    p.add_argument("--keypoints-fps", type=float, default=30.0, help="frame rate of --keypoints (default: 30)")
    p.add_argument("--profile", metavar="P", help="glove profile of --raw / --listen-raw: shipped name or .toml path")
    p.add_argument("--calibration", type=Path, metavar="C", help="calibration file of that profile (handmap calibrate)")
    p.add_argument("--raw", type=Path, metavar="FILE.csv", help="replay a raw glove recording through --profile")
    p.add_argument("--listen-raw", metavar="KEY", help="convert raw glove samples arriving on this Zenoh key (JSON)")
    p.add_argument(
        "--to-csv", type=Path, metavar="OUT.csv", help="write the angles as a trajectory CSV instead of publishing"
    )
    p.add_argument("--loop", action="store_true", help="repeat the replay or keypoints instead of stopping")
    p.add_argument("--speed", type=float, default=1.0, help="playback speed, 1 = real time (default: 1)")
    p.add_argument(
        "--duration",
        type=float,
        metavar="S",
        help="stop after S seconds (default: run until Ctrl-C)",
    )
    add_glove_arguments(p)
    add_ros2_arguments(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Publish until the duration is reached, the replay ends, or SIGINT/SIGTERM."""
    if args.listen_raw is not None:
        return listen(args)
    if args.to_csv is not None:
        return write_csv(args)
    config = GloveConfig(
        motion=args.motion,
        rate_hz=args.rate,
        seed=args.seed,
        replay=args.replay,
        keypoints=args.keypoints,
        keypoints_fps=args.keypoints_fps,
        raw=args.raw,
        profile=args.profile,
        calibration=args.calibration,
        loop=args.loop,
        speed=args.speed,
        duration_s=args.duration,
        **glove_fields(args),
        ros2=ros2_config_from_args(args),
    )
    node = GloveNode(config, glove_session(args, log))

    def status() -> str:
        s = node.status()
        paused = " (paused)" if s.paused else ""
        return (
            f"glove: {s.published} published, {s.measured_rate_hz:.1f} Hz, seq {s.seq}, "
            f"{s.source} at {s.t_source:.2f} s{paused}"
        )

    run_node(node, status, log)
    s = node.status()
    log.info(
        "glove: stopped after %d messages (last seq %d, %d overruns)",
        s.published,
        s.seq,
        s.overruns,
    )
    return 0


def write_csv(args: argparse.Namespace) -> int:
    """--raw FILE.csv --to-csv OUT.csv: the recording's angles as a trajectory CSV (REFERENCE.md section 8)."""
    if args.raw is None or args.profile is None:
        raise GloveError(
            "--to-csv OUT.csv converts raw channels: give --profile P and --raw FILE.csv or --listen-raw KEY"
        )
    t, theta = raw_angles(args.raw, args.profile, args.calibration)
    write_trajectory(check_writable(args.to_csv), t, joint_columns(theta))
    log.info("glove: wrote %d samples (%.3f s) to %s", len(t), t[-1] - t[0], args.to_csv)
    return 0


def listen(args: argparse.Namespace) -> int:
    """--listen-raw KEY: raw samples on KEY -> canonical angles on glove/joints, until the duration or a signal."""
    if args.profile is None or args.raw is not None or args.replay is not None or args.keypoints is not None:
        raise GloveError(
            "--listen-raw KEY goes with --profile P (and optionally --calibration C), without a file to replay"
        )
    check_key(args.listen_raw, "--listen-raw")
    if args.ros2:
        raise GloveError("--listen-raw publishes on the JSON glove key; --ros2 goes with a motion, --replay or --raw")
    profile = load_profile(args.profile)
    calibration = None if args.calibration is None else load_calibration(args.calibration, profile)
    session = glove_session(args, log)
    out = None if args.to_csv is None else check_writable(args.to_csv)
    keys = keys_from_args(args)
    node = RawGloveNode(
        profile, calibration, args.listen_raw, keys, session, args.duration, record=out is not None,
        calibration_source="" if args.calibration is None else str(args.calibration),
    )  # fmt: skip
    done = "recorded" if out is not None else "published"

    def status() -> str:
        s = node.status()
        return (
            f"glove: {s.published} {done} (seq {s.seq}); raw: {s.raw.received} received, {s.raw.rejected} rejected; "
            f"calibration: {s.calibration}"
        )

    run_node(node, status, log)
    log.info("glove: stopped after %d messages (last seq %d)", node.status().published, node.status().seq)
    if out is not None:
        t, theta = node.recorded()
        if not len(t):
            raise GloveError(f"no raw samples arrived on {args.listen_raw}; nothing written to {out}")
        write_trajectory(out, t, joint_columns(theta))
        log.info("glove: wrote %d samples to %s (%d out of order left out)", len(t), out, node.status().out_of_order)
    return 0
