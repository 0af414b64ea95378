"""`handmap xr`: serve the headset page (WebXR hand tracking) and publish both hands' joint angles as
two gloves do, on `<prefix>/left/glove/joints` and `<prefix>/right/glove/joints`."""

from __future__ import annotations

import argparse
import logging
from pathlib import Path

from app.commands.running import run_node
from app.commands.session_options import add_session_arguments, session_config_from_args
from app.dashboard.lock import is_loopback, random_passcode
from app.hands.sides import DEFAULT_HUMAN
from app.transport.session import DEFAULT_ENDPOINT
from app.xr import XR_PORT
from app.xr.certificate import Certificate, server_certificate
from app.xr.node import XrConfig, XrNode

log = logging.getLogger("app.commands.xr")


def register(p: argparse.ArgumentParser) -> None:
    """The `xr` options."""
    p.description = __doc__ + f" Connects to {DEFAULT_ENDPOINT} by default (where the mapper listens)."
    page = p.add_argument_group("headset page")
    page.add_argument(
        "--host",
        default="127.0.0.1",
        help="address of the page (default: 127.0.0.1; 0.0.0.0 for a headset on the LAN, over HTTPS)",
    )
    page.add_argument("--port", type=int, default=XR_PORT, help=f"port of the page (default: {XR_PORT})")
    page.add_argument(
        "--passcode",
        metavar="X",
        help="engaging from a headset off this machine needs X (default: a random one, printed)",
    )
    page.add_argument(
        "--cert",
        type=Path,
        metavar="CERT.pem",
        help="TLS certificate (default off loopback: a self-signed one, kept in the cache)",
    )
    page.add_argument("--key", type=Path, metavar="KEY.pem", help="the certificate's private key (with --cert)")
    page.add_argument(
        "--calibration-frames",
        type=int,
        default=30,
        metavar="N",
        help="each hand's first N tracked frames show the open hand, fingers together (default: 30)",
    )
    page.add_argument("--human-left", default=DEFAULT_HUMAN["left"], help="left human hand model")
    page.add_argument("--human-right", default=DEFAULT_HUMAN["right"], help="right human hand model")
    page.add_argument(
        "--robot-left", metavar="ROBOT", help="the left hand's robot, drawn in the session (default: none)"
    )
    page.add_argument("--robot-right", metavar="ROBOT", help="the right hand's robot, drawn in the session")
    page.add_argument("--allow-mirror", action="store_true", help="a robot of the other side (as the mapper's)")
    page.add_argument("--with-names", action="store_true", help="send the joint names in every message")
    add_session_arguments(p, connect=(DEFAULT_ENDPOINT,), hand=False)
    p.set_defaults(func=run)  # fmt: skip


def headset_certificate(host: str, cert: Path | None, key: Path | None) -> Certificate | None:
    """The page's certificate for `host` (None: plain HTTP, on loopback without --cert); says on the
    console which it is and that the headset must trust it."""
    if is_loopback(host) and cert is None:
        return None
    certificate = server_certificate(host, cert, key)
    made = "self-signed, made by handmap" if certificate.made else "yours"
    print(f"handmap: the headset page's HTTPS certificate is {certificate.cert} ({made}) for "
          f"{', '.join(certificate.names)}; SHA-256 {certificate.fingerprint}. The headset must trust it "
          f"once: README, \"With a headset\"", flush=True)  # fmt: skip
    return certificate


def run(args: argparse.Namespace) -> int:
    """Serve and publish until SIGINT/SIGTERM."""
    passcode = args.passcode or (None if is_loopback(args.host) else random_passcode())
    certificate = headset_certificate(args.host, args.cert, args.key)
    config = XrConfig(host=args.host, port=args.port, calibration_frames=args.calibration_frames, passcode=passcode,
                      prefix=args.prefix, humans={"left": args.human_left, "right": args.human_right},
                      robots={side: robot for side, robot in (("left", args.robot_left), ("right", args.robot_right))
                              if robot is not None},
                      allow_mirror=args.allow_mirror, with_names=args.with_names)  # fmt: skip
    session = session_config_from_args(args)
    log.info("xr: Zenoh %s", session.describe())
    node = XrNode(config, session, certificate)
    if passcode is not None and args.passcode is None:
        print(f"handmap xr: engaging from the headset needs the passcode {passcode}  (--passcode X sets one)",
              flush=True)  # fmt: skip

    def status() -> str:
        parts = []
        for side, s in node.status().items():
            state = {None: "no mapper", True: "ENGAGED", False: "DISENGAGED"}[s.engaged]
            calibrating = f", calibrating ({s.calibrating} frames to go)" if s.calibrating else ""
            parts.append(f"{side} {state}: {s.frames} frames, {s.published} published{calibrating}")
        return f"xr: {node.url}: " + "; ".join(parts)

    run_node(node, status, log)
    return 0
