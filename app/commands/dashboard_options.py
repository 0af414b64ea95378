"""What `handmap demo` and `handmap serve` share: their options, the stack they describe, and running it
until a signal."""

from __future__ import annotations

import argparse
import logging
import signal
import threading
import time
from pathlib import Path
from types import FrameType

from app.commands.mapper_options import (
    add_hands_argument,
    add_mapper_arguments,
    add_mapper_node_arguments,
    hands_from_args,
    mapper_config_from_args,
    mapper_node_config_from_args,
)
from app.commands.running import freeze_startup_objects
from app.commands.session_options import add_ros2_arguments, add_session_arguments, session_config_from_args
from app.dashboard.app import DashboardConfig
from app.dashboard.assets import DashboardError
from app.dashboard.calibration import CalibrationConfig
from app.dashboard.lock import is_loopback, random_passcode
from app.dashboard.server import DEFAULT_HOST, DEFAULT_PORT, ServerConfig
from app.hands.sides import DEFAULT_HUMAN
from app.mapping.node import engagement_line
from app.stack import HandNodes, Stack, StackConfig
from app.transport.keys import Keys, check_key
from app.transport.session import DEFAULT_ENDPOINT
from app.xr import XR_PORT

STATUS_EVERY_S = 10.0


def add_stack_arguments(p: argparse.ArgumentParser, engaged: bool = False) -> None:
    """The options of a stack command: the mapper's, its node's (starting engaged or not), the
    dashboard's, the Zenoh session's (listening on DEFAULT_ENDPOINT), --hands and ROS 2's."""
    add_mapper_arguments(p)
    add_mapper_node_arguments(p, engaged=engaged)
    add_dashboard_arguments(p)
    add_session_arguments(p, listen=(DEFAULT_ENDPOINT,))
    add_hands_argument(p)
    add_ros2_arguments(p)
    add_xr_arguments(p)


def add_xr_arguments(p: argparse.ArgumentParser) -> None:
    """--xr and its page's port and certificate (its host and passcode: the dashboard's)."""
    group = p.add_argument_group("headset (WebXR hand tracking; `handmap xr` runs it alone)")
    group.add_argument("--xr", action="store_true", help="serve the headset page: both hands' angles from a "
                       "headset's hand tracking (the demo's synthetic gloves stay off)")  # fmt: skip
    group.add_argument("--xr-port", type=int, default=XR_PORT, help=f"port of the headset page (default: {XR_PORT})")
    group.add_argument(
        "--xr-cert",
        type=Path,
        metavar="CERT.pem",
        help="its TLS certificate (default beyond loopback: a self-signed one, kept in the cache)",
    )
    group.add_argument("--xr-key", type=Path, metavar="KEY.pem", help="the certificate's private key")


def stack_config_from_args(args: argparse.Namespace, fallback_listen: bool) -> StackConfig:
    """The session, mapper(s) and dashboard of the options; no glove and no robot (a command adds its
    own). One hand fills keys and mapper; --hands fills `hands`, one HandNodes per side.
    fallback_listen: may the session listen on a free port when the endpoint is taken."""
    sides = hands_from_args(args)
    if len(sides) > 1 and getattr(args, "calibrate_raw", None) is not None:
        raise DashboardError(
            "--calibrate-raw KEY names one glove; with --hands each hand's Calibrate tab listens on its own "
            f"{Keys(args.prefix, sides[0]).glove_raw.replace(f'/{sides[0]}/', '/<hand>/')}: leave --calibrate-raw out"
        )
    keys = Keys(args.prefix, sides[0])
    hands = tuple(HandNodes(k, mapper_node_config_from_args(args, k)) for k in (Keys(args.prefix, s) for s in sides))
    dashboard = dashboard_config_from_args(args)
    xr = xr_certificate = None
    if args.xr:  # the headset page's server and certificate load only when asked for
        from app.commands.xr import headset_certificate
        from app.xr.node import XrConfig

        humans = {**DEFAULT_HUMAN, **{h.keys.hand: h.mapper.human for h in hands}}
        robots = {h.keys.hand: h.mapper.robot for h in hands}  # drawn in the session, as each mapper maps
        xr = XrConfig(host=args.host, port=args.xr_port, passcode=dashboard.server.passcode, prefix=args.prefix,
                      humans=humans, robots=robots, allow_mirror=any(h.mapper.allow_mirror for h in hands))  # fmt: skip
        xr_certificate = headset_certificate(args.host, args.xr_cert, args.xr_key)
    return StackConfig(
        session=session_config_from_args(args),
        fallback_listen=fallback_listen,
        keys=keys,
        mapper=hands[0].mapper,
        mapper_config=mapper_config_from_args(args),
        glove=None,
        robot=None,
        dashboard=dashboard,
        hands=hands if getattr(args, "hands", None) else (),
        xr=xr,
        xr_certificate=xr_certificate,
    )


def add_dashboard_arguments(p: argparse.ArgumentParser) -> None:
    """--host, --port, --passcode / --no-passcode, --recordings, --duration, --calibrate-profile / -raw."""
    group = p.add_argument_group("dashboard")
    group.add_argument(
        "--host",
        default=DEFAULT_HOST,
        help=f"interface the page is served on (default: {DEFAULT_HOST}; 0.0.0.0: every interface)",
    )
    group.add_argument(
        "--port",
        type=int,
        default=DEFAULT_PORT,
        help=f"port of the page (default: {DEFAULT_PORT}; the next free one if it is taken)",
    )
    lock = group.add_mutually_exclusive_group()
    lock.add_argument(
        "--passcode",
        metavar="X",
        help="browsers must enter X before their controls work (default off loopback: a random one, printed)",
    )
    lock.add_argument(
        "--no-passcode",
        action="store_true",
        help="leave the controls open to every browser that reaches the page (with --host beyond loopback)",
    )
    group.add_argument(
        "--recordings",
        type=Path,
        default=Path("recordings"),
        help="where Record saves handmap-<time>.mcap (or .csv) and the recordings the page can replay "
        "(default: ./recordings)",
    )
    group.add_argument("--duration", type=float, metavar="S", help="stop after S seconds (default: run until Ctrl-C)")
    group.add_argument(
        "--calibrate-profile",
        metavar="P",
        help="show the Calibrate tab for a raw data glove of glove profile P (shipped name or .toml path); "
        "it saves to <recordings>/calibrations",
    )
    group.add_argument(
        "--calibrate-raw",
        metavar="KEY",
        help="the Zenoh key of the glove's raw samples (default: <prefix>/<hand>/glove/raw)",
    )


def dashboard_config_from_args(args: argparse.Namespace) -> DashboardConfig:
    """The dashboard settings; beyond loopback without --passcode or --no-passcode, a random passcode
    is made and printed (as Jupyter prints its token)."""
    passcode = args.passcode
    if passcode is None and not args.no_passcode and not is_loopback(args.host):
        passcode = random_passcode()
        print(
            f"handmap {args.command}: the page is served beyond this machine ({args.host}); each browser's "
            f"controls stay locked until it enters the passcode {passcode}  (--passcode X sets one)",
            flush=True,
        )
    server = ServerConfig(host=args.host, port=args.port, passcode=passcode, no_passcode=args.no_passcode)
    if args.calibrate_raw is not None and args.calibrate_profile is None:
        raise DashboardError("--calibrate-raw KEY goes with --calibrate-profile P (the glove profile to calibrate)")
    calibration = None
    if args.calibrate_profile is not None:
        if args.calibrate_raw is not None:
            check_key(args.calibrate_raw, "--calibrate-raw")
        calibration = CalibrationConfig(args.calibrate_profile, args.calibrate_raw or "")
    return DashboardConfig(server=server, recordings=args.recordings, calibration=calibration)


def run_stack(config: StackConfig, name: str, log: logging.Logger, duration: float | None = None) -> int:
    """Start the stack, print where the page is, run until Ctrl-C, SIGTERM or `duration`; stop cleanly."""
    stop = threading.Event()

    def on_signal(signum: int, frame: FrameType | None) -> None:
        stop.set()

    previous = signal.signal(signal.SIGTERM, on_signal)
    t0 = time.monotonic()
    stack = Stack(config)
    try:
        stack.start()
        freeze_startup_objects()
        assert stack.dashboard is not None and stack.mapper is not None
        dashboard = stack.dashboard
        requested = config.dashboard.server.port if config.dashboard else DEFAULT_PORT
        moved = "" if dashboard.server.get_port() == requested else f" (port {requested} is taken)"
        print(
            f"handmap {name}: dashboard at {dashboard.url}{moved}; "
            + ("" if stack.xr is None else f"headset page at {stack.xr.url}; ")
            + f"Zenoh peer listening on {stack.endpoint}; "
            f"started in {time.monotonic() - t0:.1f} s. Ctrl-C stops.",
            flush=True,
        )
        deadline = None if duration is None else t0 + duration
        while not stop.is_set():
            wait = STATUS_EVERY_S if deadline is None else min(STATUS_EVERY_S, deadline - time.monotonic())
            if wait <= 0 or stop.wait(wait):
                break
            s = dashboard.stats()
            for hand in stack.hands:
                assert hand.mapper is not None
                cycle, starting = hand.mapper.last_cycle(), hand.mapper.starting()
                if starting is not None or cycle is None:
                    d = f"mapper not mapping yet: {starting or 'no cycle seen'}"
                else:
                    d = f"D {cycle.result.D:.4f} (k=1: {cycle.result.D_k1:.4f})"
                log.info(
                    "%s: %s; %s, %.0f Hz glove, scene %.0f updates/s, %d client(s)",
                    name if len(stack.hands) == 1 else f"{name} {hand.keys.hand}",
                    engagement_line(hand.mapper.engagement(), hand.keys.mapper_engage),
                    d,
                    hand.mapper.glove_rate_hz(),
                    s.update_rate_hz,
                    s.clients,
                )
    except KeyboardInterrupt:
        pass
    finally:
        stack.stop()
        signal.signal(signal.SIGTERM, previous)
    print(f"handmap {name}: stopped", flush=True)
    return 0
