"""The headset node: a web page for a headset's browser that streams both hands' WebXR joints, turned
into the 20 human joint angles of each hand on `<prefix>/<side>/glove/joints` (the glove's message).

One HTTPS server (plain HTTP on loopback, where browsers count it as secure) serves the page
(web_assets/xr/) and, on `/ws`, the websocket it streams on. Each XR frame the page sends the 25 joint
positions and the wrist pose of each tracked hand; the node picks the 21 keypoints
(app/xr/joints.py) and converts them with the keypoint adapter, as the camera does. Calibration: each
hand's first `calibration_frames` tracked frames of a connection are the open hand with the fingers
together (their median abductions are zero); nothing goes out for that hand until then. A hand that
is not tracked publishes nothing: the mapper holds, then disengages after its stale timeout, as for
a glove that stops. Each message has the extra fields `t_source` (the XR frame's time [s]), `frame`
(the page's frame count), `tracked` (true) and `t_sent` (the page's wall clock when it sent the frame
[s], Date.now(): a latency where the clocks agree).

One headset drives the hands at a time: a second connection is closed with the reason. The page's
Engage and Disengage ask each hand's mapper (`<prefix>/<side>/mapper/engage`); off loopback,
engaging needs the passcode (as the dashboard's controls), disengaging never does.
The node answers every frame with its status (per hand: calibrating, published, engaged), at most
STATUS_HZ times a second, and, for a hand given a robot, that robot's newest commanded
(`robot/command`) and measured (`robot/state`) feature points at most ROBOT_HZ times a second, which
the page draws above the operator's hand.

In a task scene (the hand's robot/state carries a `wrist_pose`, app/robot/task.py), the headset also
moves the robot's base: while the hand's mapper is engaged, every frame's wrist pose goes through the
hand's clutch (app/xr/base_clutch.py: the base moves as the wrist moves relative to where both were
at engagement, tied again after an episode reset) to `<prefix>/<side>/robot/wrist`; disengaged, the
base stays where it was last sent (and the dashboard's gizmo can move it).

Threading: the server's loop on the node's thread, one thread per connection; `status()` from any thread.
"""

from __future__ import annotations

import functools
import json
import logging
import mimetypes
import ssl
import threading
import time
from dataclasses import dataclass, field
from http import HTTPStatus
from typing import Any

import numpy as np
from websockets.datastructures import Headers
from websockets.exceptions import ConnectionClosed
from websockets.http11 import Request, Response
from websockets.sync.server import Server, ServerConnection, serve

from app.dashboard.lock import Passcode, is_loopback
from app.errors import HandmapError, InputError
from app.glove.keypoints import KeypointAdapter, raw_angles
from app.hands.chain import robot_feature_points
from app.hands.model import HandModel, load_hand
from app.hands.profile import RobotProfile, robot_joint_names
from app.hands.sides import DEFAULT_HUMAN, check_human, mapping_pair
from app.paths import shipped
from app.transport.codec import DecodeError, JointMessage, decode_json_object, decoder_for, encode_joints, encode_json
from app.transport.keys import Keys
from app.transport.mailbox import Mailbox
from app.transport.node import Node
from app.transport.query import ask_later
from app.transport.ratelimit import RejectLog
from app.transport.session import GLOVE, Publisher, Session, SessionConfig, declare_publisher
from app.transport.wrist_pose import encode_wrist_pose
from app.xr import XR_PORT
from app.xr.base_clutch import BaseClutch
from app.xr.certificate import WILDCARDS, Certificate, machine_names
from app.xr.joints import keypoints_from_xr

log = logging.getLogger(__name__)
http_log = logging.getLogger("app.xr.http")  # the server's own lines: each page request is one at INFO
http_log.setLevel(logging.WARNING)

SIDES = ("left", "right")
STATUS_HZ = 10.0  # status messages to the page per second, at most
ENGAGE_TIMEOUT_S = 2.0  # an engage or a poll of the engagement not answered by then: nothing changes
POLL_S = 0.5  # the mappers' engagement is asked for this often while a headset is connected [s]
ROBOT_HZ = 30.0  # the robots' poses to the page per second, at most
ROBOT_LIFT_M = 0.12  # the robot is drawn this far above the back of the operator's hand [m]
# handmap's palm frame (x to the fingers, y across the palm, z palmar) -> the WebXR wrist joint's
# (-z along the fingers, +y out of the back of the hand): p_wrist = PALM_TO_WRIST @ p_palm
PALM_TO_WRIST = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, -1.0], [-1.0, 0.0, 0.0]])
PAGE = "xr"  # the page's folder in web_assets/


class XrError(HandmapError):
    """A headset node configuration that cannot run."""


@dataclass(frozen=True)
class XrConfig:
    """Where the page is served and what the hands publish."""

    host: str = "127.0.0.1"  # the page's address; a headset on the LAN needs 0.0.0.0 or the LAN address
    port: int = XR_PORT
    calibration_frames: int = 30  # each hand's first tracked frames: the open hand, fingers together
    passcode: str | None = None  # engaging off loopback needs it; None: no lock (a loopback host only)
    prefix: str = Keys().prefix
    humans: dict[str, str] = field(default_factory=lambda: dict(DEFAULT_HUMAN))  # side -> human model
    robots: dict[str, str] = field(default_factory=dict)  # side -> its robot, drawn in the session (else not)
    allow_mirror: bool = False  # a robot of the other side, as the mapper's --allow-mirror
    with_names: bool = False  # send the `name` list in every joint message

    def __post_init__(self) -> None:
        if not 0 <= self.port <= 65535:
            raise XrError(f"port {self.port}: expected 0..65535 (0: any free port)")
        if not 1 <= self.calibration_frames <= 1000:
            raise XrError(f"calibration_frames {self.calibration_frames}: expected 1..1000 frames")
        if self.passcode is None and not is_loopback(self.host):
            raise XrError(f"--xr-host {self.host} reaches other machines: give a passcode (or let one be made)")


@dataclass(frozen=True)
class HandStatus:
    """One hand of the node, for logs, the page and tests."""

    frames: int  # frames received with this hand tracked
    calibrating: int  # open-hand frames its calibration still needs (0: calibrated)
    published: int  # joint messages published
    rejected: int  # frames whose joints gave no angles
    engaged: bool | None  # the mapper's newest answer; None: not known
    position: np.ndarray | None  # (20,) last published angles [rad]
    base_poses: int  # poses of the task scene's base published (robot/wrist)


class _Hand:
    """One side's adapter, counters, publisher and robot (its lock: the node's)."""

    def __init__(self, side: str, human: HandModel, keys: Keys, robot: HandModel | RobotProfile | None) -> None:
        self.side, self.human, self.keys = side, human, keys
        self.robot_points = None if robot is None else robot_feature_points(robot)
        self.joint_names = () if robot is None else robot_joint_names(robot)
        self.commanded: Mailbox[JointMessage] | None = None  # robot/command, newest (with a robot only)
        self.measured: Mailbox[JointMessage] | None = None  # robot/state, newest
        self.calibration: list[np.ndarray] = []  # (21, 3) keypoints of the open hand's first frames
        self.adapter: KeypointAdapter | None = None
        self.frames = self.published = self.rejected = 0
        self.engaged: bool | None = None
        self.position: np.ndarray | None = None
        self.publisher: Publisher | None = None
        self.clutch = BaseClutch()  # the wrist -> the task scene's base, while engaged
        self.clutch_episode: int | None = None  # the robot's episode the clutch was tied in
        self.base_poses = 0  # base poses published on robot/wrist
        self.base_publisher: Publisher | None = None


class XrNode(Node):
    """Serves the headset page and publishes each tracked hand's angles as a glove does."""

    thread_name = "xr"

    def __init__(
        self, config: XrConfig, session: Session | SessionConfig | None = None, certificate: Certificate | None = None
    ) -> None:
        """certificate: the TLS certificate to serve with (None: plain HTTP, on a loopback host only)."""
        super().__init__(session)
        if certificate is None and not is_loopback(config.host):
            raise XrError(f"--xr-host {config.host}: a headset needs HTTPS off loopback; give a certificate")
        self.config, self.certificate = config, certificate
        self._lock = threading.Lock()
        self._hands = {}
        for side in SIDES:
            robot = None
            if side in config.robots:  # the robot as its mapper loads it (ModelError names what would match)
                human, robot = mapping_pair(side, config.humans[side], config.robots[side], config.allow_mirror)
            else:
                human = load_hand(config.humans[side])
                check_human(side, human)
            self._hands[side] = _Hand(side, human, Keys(config.prefix, hand=side), robot)
        self.passcode = Passcode(config.passcode)
        self._driver: ServerConnection | None = None  # the connection that drives the hands
        self._server: Server | None = None
        self._rejects = RejectLog(log, "xr")
        self.rejected_messages = 0  # messages from the page that were not understood (counted, logged rate-limited)
        self.port = config.port  # the bound port once started (config.port 0: chosen by the system)

    @property
    def url(self) -> str:
        scheme = "http" if self.certificate is None else "https"
        host = self.config.host
        if is_loopback(host) or host in WILDCARDS:  # a wildcard: the address the LAN reaches this machine by
            host = "localhost" if is_loopback(host) else machine_names(host)[-1]
        return f"{scheme}://{host}:{self.port}/"

    def _declare(self, session: Session) -> list[Any]:
        handles: list[Any] = []
        for hand in self._hands.values():
            hand.publisher = declare_publisher(session, hand.keys.glove_joints, GLOVE)
            handles.append(hand.publisher)
            if hand.robot_points is not None:
                hand.commanded = Mailbox(decoder_for(hand.joint_names), name=hand.keys.robot_command)
                hand.measured = Mailbox(decoder_for(hand.joint_names, robot_state=True), name=hand.keys.robot_state)
                hand.base_publisher = declare_publisher(session, hand.keys.robot_wrist, GLOVE)  # newest wins
                handles += [hand.commanded.subscribe(session, hand.keys.robot_command),
                            hand.measured.subscribe(session, hand.keys.robot_state), hand.base_publisher]  # fmt: skip
        context = None
        if self.certificate is not None:
            context = ssl.SSLContext(ssl.PROTOCOL_TLS_SERVER)
            context.load_cert_chain(self.certificate.cert, self.certificate.key)
        try:
            self._server = serve(self._connection, self.config.host, self.config.port, ssl=context, logger=http_log,
                                 process_request=self._http, max_size=2**16, compression=None)  # fmt: skip
        except OSError as e:
            raise XrError(f"cannot serve the headset page on {self.config.host}:{self.config.port}: {e} "
                          f"(another --xr-port, or 0 for any free one)") from None  # fmt: skip
        self.port = self._server.socket.getsockname()[1]
        log.info("xr: the headset page is at %s (angles on %s and %s)", self.url,
                 *(h.keys.glove_joints for h in self._hands.values()))  # fmt: skip
        return handles

    def _loop(self) -> None:
        assert self._server is not None
        self._server.serve_forever()

    def _wake(self) -> None:
        if self._server is not None:
            self._server.shutdown()

    def status(self) -> dict[str, HandStatus]:
        """Each side's snapshot (any thread)."""
        with self._lock:
            return {
                side: HandStatus(
                    frames=h.frames,
                    calibrating=self.config.calibration_frames - len(h.calibration) if h.adapter is None else 0,
                    published=h.published,
                    rejected=h.rejected,
                    engaged=h.engaged,
                    position=None if h.position is None else h.position.copy(),
                    base_poses=h.base_poses,
                )
                for side, h in self._hands.items()
            }

    # ----------------------------------------------------------------- HTTP: the page's files

    def _http(self, connection: ServerConnection, request: Request) -> Response | None:
        """The page's files; None for the websocket (`/ws`)."""
        path = request.path.split("?", 1)[0]
        if path == "/ws":
            return None
        if path == "/handmap.crt" and self.certificate is not None:  # to install on a headset that needs it
            return _file_response(self.certificate.cert.read_bytes(), "application/x-x509-ca-cert")
        name = "index.html" if path == "/" else path.lstrip("/")
        folder = shipped("web_assets") / PAGE
        file = (folder / name).resolve()
        if file.parent != folder.resolve() or not file.is_file():
            return connection.respond(HTTPStatus.NOT_FOUND, f"{path}: not found (the headset page is /)\n")
        kind = mimetypes.guess_type(file.name)[0] or "application/octet-stream"
        return _file_response(file.read_bytes(), kind)

    # ----------------------------------------------------------------- the websocket (one thread each)

    def _connection(self, connection: ServerConnection) -> None:
        with self._lock:
            if self._driver is not None:
                busy = True
            else:
                busy, self._driver = False, connection
                for hand in self._hands.values():  # a new operator: calibrate again
                    hand.calibration, hand.adapter = [], None
        if busy:
            connection.close(1013, "another headset drives the hands; close it first")
            return
        address = str(connection.remote_address[0])
        log.info("xr: a headset connected from %s", address)
        client = id(connection)
        next_status = next_poll = next_robot = 0.0
        try:
            connection.send(self._status_message(client))
            for message in connection:
                self._take(connection, client, address, message)
                now = time.monotonic()
                if now >= next_poll:
                    next_poll = now + POLL_S
                    self._ask_mappers(None)
                if now >= next_status:
                    next_status = now + 1.0 / STATUS_HZ
                    connection.send(self._status_message(client))
                if now >= next_robot:
                    next_robot = now + 1.0 / ROBOT_HZ
                    if (robots := self._robot_message()) is not None:
                        connection.send(robots)
        except ConnectionClosed:
            pass
        finally:
            self.passcode.forget(client)
            with self._lock:
                self._driver = None
            log.info("xr: the headset from %s disconnected", address)

    def _take(self, connection: ServerConnection, client: int, address: str, message: str | bytes) -> None:
        try:
            body = decode_json_object(message if isinstance(message, bytes) else message.encode())
            kind = body.get("type")
            if kind == "frame":
                self._frame(body)
            elif kind == "engage" and type(body.get("engaged")) is bool:
                self._engage(connection, client, body["engaged"])
            elif kind == "passcode" and isinstance(body.get("code"), str):
                reason = self.passcode.enter(client, body["code"], address)
                connection.send(encode_json({"type": "notice", "text": reason or "unlocked"}).decode())
            else:
                raise InputError(f"unknown message type {kind!r} (frame, engage, passcode)")
        except (InputError, DecodeError, ValueError, TypeError) as e:  # numpy's, for arrays of the wrong shape
            with self._lock:
                self.rejected_messages += 1
            self._rejects.note("message", str(e))

    def _frame(self, body: dict[str, Any]) -> None:
        hands, t, frame = body.get("hands"), body.get("t"), body.get("frame")
        if not isinstance(hands, dict) or not isinstance(t, (int, float)) or not isinstance(frame, int):
            raise InputError("a frame has `hands` {side: {joints, wrist}}, a time `t` [s] and a `frame` number")
        sent = {"t_sent": float(body["sent"])} if isinstance(body.get("sent"), (int, float)) else {}
        for side, pose in hands.items():
            hand = self._hands.get(side)
            if hand is None or not isinstance(pose, dict):
                raise InputError(f"hand {side!r}: expected left or right, each {{joints, wrist}}")
            wrist = np.asarray(pose.get("wrist"), dtype=np.float64).reshape(4, 4).T  # sent column-major
            keypoints = keypoints_from_xr(np.asarray(pose.get("joints"), dtype=np.float64).reshape(25, 3), wrist)
            self._publish(hand, keypoints, {"t_source": float(t), "frame": frame, "tracked": True, **sent})
            self._move_base(hand, wrist)

    def _publish(self, hand: _Hand, keypoints: np.ndarray, extra: dict[str, Any]) -> None:
        with self._lock:
            hand.frames += 1
            adapter = hand.adapter
            if adapter is None:
                if not np.isfinite(raw_angles(hand.human, keypoints)).all():
                    hand.rejected += 1
                    return
                hand.calibration.append(keypoints)
                if len(hand.calibration) == self.config.calibration_frames:
                    hand.adapter = KeypointAdapter(hand.human, np.stack(hand.calibration))
                    log.info("xr: %s hand calibrated on the open hand of %d frames", hand.side, len(hand.calibration))
                return
            theta = adapter(keypoints)
            if not np.isfinite(theta).all():
                hand.rejected += 1
                return
            seq = hand.published
            hand.published += 1
            hand.position = theta
        assert hand.publisher is not None
        hand.publisher.put(encode_joints(theta, stamp=time.time(), seq=seq, extra=extra,
                                         with_names=self.config.with_names))  # fmt: skip

    def _move_base(self, hand: _Hand, wrist: np.ndarray) -> None:
        """In a task scene, while the hand's mapper is engaged: the base's pose for this wrist pose (4, 4) on
        robot/wrist (module docstring). InputError if the wrist is no pose."""
        letter = None if hand.measured is None else hand.measured.latest
        task = {} if letter is None else letter.value.extra
        with self._lock:
            if hand.engaged is not True or "wrist_pose" not in task:
                hand.clutch.release()
                return
            episode = task.get("episode")
            if not hand.clutch.engaged or episode != hand.clutch_episode:
                base = np.asarray(task["wrist_pose"], dtype=np.float64)
                hand.clutch.engage(wrist, base[:3], base[3:])
                hand.clutch_episode = episode if type(episode) is int and episode >= 0 else None
            position, orientation = hand.clutch.follow(wrist)
            seq, episode = hand.base_poses, hand.clutch_episode
            hand.base_poses += 1
        assert hand.base_publisher is not None
        hand.base_publisher.put(encode_wrist_pose(position, orientation, seq, episode=episode))

    def _engage(self, connection: ServerConnection, client: int, engaged: bool) -> None:
        if engaged and not self.passcode.unlocked(client):
            connection.send(encode_json({"type": "notice", "text": "locked: enter the passcode to engage"}).decode())
            return
        log.info("xr: the headset asks to %s", "engage" if engaged else "disengage")
        self._ask_mappers(encode_json({"engaged": engaged}))

    def _ask_mappers(self, payload: bytes | None) -> None:
        """Each hand's mapper/engage without waiting: `payload` engages or disengages, None asks the state."""
        session = self.session
        assert session is not None
        for hand in self._hands.values():
            ask_later(session, hand.keys.mapper_engage, functools.partial(self._answer, hand), _nothing,
                      ENGAGE_TIMEOUT_S, payload)  # fmt: skip

    def _answer(self, hand: _Hand, ok: bool, body: bytes) -> None:
        try:
            answer = decode_json_object(body)
        except DecodeError:
            answer = {}
        if ok and type(answer.get("engaged")) is bool:
            with self._lock:
                hand.engaged = answer["engaged"]
        else:
            self._rejects.note("engage", f"{hand.side} mapper: {answer.get('error', body[:200])!r}")

    def _robot_message(self) -> str | None:
        """Each drawn robot's newest commanded and measured feature points in the operator's wrist frame,
        lifted ROBOT_LIFT_M above the back of the hand; None when there is nothing to draw."""
        hands: dict[str, dict[str, list[float]]] = {}
        for side, hand in self._hands.items():
            for kind, box in (("commanded", hand.commanded), ("measured", hand.measured)):
                letter = None if box is None else box.latest
                if letter is not None and hand.robot_points is not None:
                    points = hand.robot_points(letter.value.position) @ PALM_TO_WRIST.T + (0.0, ROBOT_LIFT_M, 0.0)
                    hands.setdefault(side, {})[kind] = points[np.isfinite(points).all(axis=1)].ravel().tolist()
        return None if not hands else json.dumps({"type": "robot", "hands": hands})

    def _status_message(self, client: int) -> str:
        hands = {
            side: {"calibrating": s.calibrating, "published": s.published, "engaged": s.engaged}
            for side, s in self.status().items()
        }
        return json.dumps({"type": "status", "hands": hands, "locked": not self.passcode.unlocked(client)})


def _nothing() -> None:
    """A query's end, when only its replies matter."""


def _file_response(body: bytes, kind: str) -> Response:
    headers = Headers([("Content-Type", kind), ("Content-Length", str(len(body))), ("Cache-Control", "no-store")])
    return Response(HTTPStatus.OK.value, HTTPStatus.OK.phrase, headers, body)
