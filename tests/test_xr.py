"""The headset path (app/xr/): WebXR joints -> keypoints, the certificate, the node's protocol, and the page
in headless Chromium with an emulated Quest 3 (Meta's WebXR emulation runtime, npm `iwer`, which the
README's test command installs into the venv) driven by the filmed hand: what reaches Zenoh equals
`handmap glove --keypoints` on the same frames, hand by hand; a hand that loses tracking stops; a
second headset is turned away; Engage and Esc on the page engage and stop a real mapper.
"""

from __future__ import annotations

import contextlib
import datetime
import json
import ssl
import time
import urllib.request
from collections.abc import Iterator

import numpy as np
import pytest
from cli_util import running, script, stop_with_sigterm, wait_for_line
from cryptography import x509
from deadlines import COLD_START_S, deadline_s, wait_until
from node_util import recording
from scipy.spatial.transform import Rotation
from shared_data import RECORDED_KEYPOINTS, needs_recorded_hand
from websockets.exceptions import ConnectionClosed
from websockets.sync.client import connect
from xr_headset import MIRROR, open_headset, set_hands, xr_joints
from zenoh_util import endpoint, free_port, session

from app.errors import HandmapError, InputError
from app.glove.keypoints import keypoints_of
from app.glove.node import keypoint_source
from app.hands.chain import robot_feature_points
from app.hands.model import load_hand
from app.hands.profile import load_robot
from app.hands.sides import DEFAULT_HUMAN
from app.joints import JOINT_NAMES
from app.mapping.node import MapperNode, MapperNodeConfig
from app.robot.node import RobotNode, RobotNodeConfig
from app.transport.codec import decoder_for
from app.transport.keys import Keys
from app.transport.query import ask
from app.transport.session import SessionConfig
from app.xr.base_clutch import XR_TO_WORLD, BaseClutch
from app.xr.certificate import CertificateError, make_certificate, server_certificate
from app.xr.joints import KEYPOINT_JOINTS, XR_JOINTS, keypoints_from_xr
from app.xr.node import PALM_TO_WRIST, ROBOT_LIFT_M, XrConfig, XrError, XrNode

CALIBRATION = 5  # frames
TOLERANCE = 1e-4  # [rad]: the page's poses are float32


def _rotation_z(angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def test_the_21_keypoints_are_picked_and_expressed_in_the_wrist_frame() -> None:
    """Against a closed form: keypoints placed in a wrist frame turned 90 deg about z and moved come back."""
    human = load_hand("human_default")
    local = keypoints_of(human, np.zeros(20))  # (21, 3) in the wrist frame
    local = local - local[0]
    rotation, origin = _rotation_z(np.pi / 2), np.array([0.3, -1.2, 0.5])
    wrist = np.eye(4)
    wrist[:3, :3], wrist[:3, 3] = rotation, origin
    world = local @ rotation.T + origin
    np.testing.assert_allclose(keypoints_from_xr(xr_joints(world), wrist), local, atol=1e-12)
    assert XR_JOINTS[KEYPOINT_JOINTS[5]] == "index-finger-phalanx-proximal" and XR_JOINTS[KEYPOINT_JOINTS[1]] == (
        "thumb-metacarpal"
    )
    assert len(XR_JOINTS) == 25 and len(set(KEYPOINT_JOINTS.tolist())) == 21


def test_the_certificate_is_made_once_kept_and_made_again_for_a_new_address(tmp_path, monkeypatch) -> None:
    monkeypatch.setenv("HANDMAP_CACHE_DIR", str(tmp_path))
    first = server_certificate("0.0.0.0")
    assert first.made and {"localhost", "127.0.0.1"} <= set(first.names)
    assert (first.key.stat().st_mode & 0o777) == 0o600
    assert server_certificate("0.0.0.0").fingerprint == first.fingerprint  # kept
    again = server_certificate("10.11.12.13")  # an address it does not name
    assert again.fingerprint != first.fingerprint and "10.11.12.13" in again.names
    cert = x509.load_pem_x509_certificate(again.cert.read_bytes())
    assert cert.not_valid_after_utc - datetime.datetime.now(datetime.UTC) > datetime.timedelta(days=300)
    with pytest.raises(CertificateError, match="both --xr-cert and --xr-key"):
        server_certificate("0.0.0.0", cert=again.cert)
    (tmp_path / "junk.pem").write_text("not a certificate")
    with pytest.raises(CertificateError, match="expected PEM files"):
        server_certificate("0.0.0.0", cert=tmp_path / "junk.pem", key=again.key)
    given = server_certificate("0.0.0.0", cert=again.cert, key=again.key)
    assert not given.made and given.fingerprint == again.fingerprint


def test_off_loopback_the_page_is_https_with_a_passcode(tmp_path) -> None:
    with pytest.raises(XrError, match="give a passcode"):
        XrConfig(host="0.0.0.0")
    with pytest.raises(XrError, match="HTTPS"):
        XrNode(XrConfig(host="0.0.0.0", passcode="correct-horse"), SessionConfig())
    certificate = make_certificate(tmp_path, ("localhost", "127.0.0.1"))
    with _node(XrConfig(host="127.0.0.1", port=0), certificate) as (node, _):
        assert node.url.startswith("https://localhost:")
        context = ssl.create_default_context(cafile=str(certificate.cert))  # verifies the chain and the name
        for path, kind in (("", "text/html"), ("xr.js", "javascript"), ("handmap.crt", "x509")):
            with urllib.request.urlopen(node.url + path, context=context, timeout=10) as answer:
                assert kind in answer.headers["Content-Type"]
        with pytest.raises(urllib.error.HTTPError, match="404"):
            urllib.request.urlopen(node.url + "../pyproject.toml", context=context, timeout=10)


@contextlib.contextmanager
def _node(config: XrConfig, certificate=None) -> Iterator[tuple[XrNode, int]]:
    """A started node on a listening session (port returned: others connect to it); stopped on exit."""
    port = free_port()
    with session(SessionConfig(listen=(endpoint(port),))) as node_session:
        node = XrNode(config, node_session, certificate).start()
        try:
            yield node, port
        finally:
            node.stop()


def _frame(side: str, keypoints: np.ndarray, n: int) -> str:
    wrist = np.eye(4)
    wrist[:3, 3] = keypoints[0]
    joints = xr_joints(keypoints)
    hand = {"joints": joints.ravel().tolist(), "wrist": wrist.T.ravel().tolist()}  # column-major, as WebXR's
    return json.dumps({"type": "frame", "t": n / 90, "frame": n, "hands": {side: hand}})


def _pose(position, yaw_deg: float = 0.0) -> np.ndarray:
    """A wrist pose (4, 4) in the headset's space: at position [m], turned yaw_deg about its vertical (y)."""
    T = np.eye(4)
    T[:3, :3] = Rotation.from_euler("y", yaw_deg, degrees=True).as_matrix()
    T[:3, 3] = position
    return T


def _posed_frame(side: str, keypoints: np.ndarray, n: int, wrist: np.ndarray) -> str:
    """A frame whose hand shows keypoints (21, 3) in the wrist frame, the wrist at the pose (4, 4)."""
    joints = xr_joints(keypoints) @ wrist[:3, :3].T + wrist[:3, 3]
    hand = {"joints": joints.ravel().tolist(), "wrist": wrist.T.ravel().tolist()}
    return json.dumps({"type": "frame", "t": n / 90, "frame": n, "hands": {side: hand}})


def test_the_clutch_moves_the_base_as_the_wrist_moves_since_engagement() -> None:
    """Cross-check against composing the poses by hand: the base's motion in the world is the wrist's
    motion since engagement, with the headset's axes turned into the world's (forward -z -> +x, up y -> +z)."""
    rng = np.random.default_rng(3)
    clutch = BaseClutch()
    start = _pose([0.3, 1.1, -0.4], yaw_deg=70.0)  # the operator stands anywhere, facing anywhere
    base_p, base_q = np.array([0.0, 0.0, 0.2]), Rotation.from_euler("x", 180, degrees=True).as_quat(scalar_first=True)
    clutch.engage(start, base_p, base_q)
    p, q = clutch.follow(start)
    np.testing.assert_allclose(p, base_p, atol=1e-12)
    assert abs(abs(q @ base_q) - 1.0) < 1e-12
    forward = start.copy()
    forward[:3, 3] += (0.0, 0.05, -0.10)  # 10 cm ahead along the headset's -z, 5 cm up
    np.testing.assert_allclose(clutch.follow(forward)[0], base_p + np.array([0.10, 0.0, 0.05]), atol=1e-12)
    for _ in range(20):  # any motion: T_base = W T_wrist T_wrist0^-1 W^-1 T_base0, W the axes' turn
        moved = np.eye(4)
        moved[:3, :3] = Rotation.random(random_state=rng).as_matrix()
        moved[:3, 3] = rng.uniform(-1.0, 1.0, 3)
        W, T_b0 = np.eye(4), np.eye(4)
        W[:3, :3] = XR_TO_WORLD
        T_b0[:3, :3], T_b0[:3, 3] = Rotation.from_quat(base_q, scalar_first=True).as_matrix(), base_p
        expected = W @ moved @ np.linalg.inv(start) @ W.T @ T_b0
        expected[:3, 3] = base_p + XR_TO_WORLD @ (moved[:3, 3] - start[:3, 3])  # not turned about the wrist
        p, q = clutch.follow(moved)
        np.testing.assert_allclose(p, expected[:3, 3], atol=1e-12)
        np.testing.assert_allclose(Rotation.from_quat(q, scalar_first=True).as_matrix(), expected[:3, :3], atol=1e-12)
    with pytest.raises(InputError, match="not a rotation"):
        clutch.follow(np.diag([2.0, 1.0, 1.0, 1.0]))
    clutch.release()
    with pytest.raises(RuntimeError, match="not engaged"):
        clutch.follow(start)


def test_the_headset_moves_a_task_scenes_base_while_engaged_and_lets_go_when_not() -> None:
    """A headset (the page's websocket, as the page speaks it), a real mapper and the robot node in the
    cube task, over Zenoh: engaged, the commanded base moves as the wrist moves (10 cm ahead and 5 cm up,
    turned 30 deg about the vertical); disengaged, the wrist moves and the base stays; after an episode
    reset (the base back at its default pose) the clutch is tied again there."""
    pose = keypoints_of(load_hand("human_default"), np.radians(np.tile([0.0, 20.0, 20.0, 10.0], 5)))
    keys = Keys(hand="right")
    frames = iter(range(10**6))
    with (
        _node(XrConfig(port=0, calibration_frames=CALIBRATION, robots={"right": "fps_hand"})) as (node, port),
        RobotNode(RobotNodeConfig(task="cube"), session=SessionConfig(connect=(endpoint(port),))) as robot,
        MapperNode(MapperNodeConfig(keys=keys, engaged=True), session=SessionConfig(connect=(endpoint(port),))),
        session(SessionConfig(connect=(endpoint(port),))) as observer,
        connect(node.url.replace("http", "ws") + "ws") as headset,
    ):
        scene = robot.episodes.scene
        default_p, default_q = (np.array(v) for v in scene.default_wrist)

        def hold(wrist: np.ndarray, until) -> bool:
            """Send frames at the wrist pose (90 Hz, the page's replies drained) until until() or 30 s."""
            end = time.monotonic() + 30.0
            while time.monotonic() < end:
                headset.send(_posed_frame("right", pose, next(frames), wrist))
                with contextlib.suppress(TimeoutError):
                    while True:
                        headset.recv(timeout=0)
                if until():
                    return True
                time.sleep(1 / 90)
            return False

        def commanded_is(p: np.ndarray, R: np.ndarray) -> bool:
            position, quaternion = scene.wrist()
            turned = Rotation.from_quat(quaternion, scalar_first=True).as_matrix()
            return bool(np.allclose(position, p, atol=1e-9) and np.allclose(turned, R, atol=1e-9))

        start = _pose([0.2, 1.2, -0.3], yaw_deg=-40.0)
        assert hold(start, lambda: node.status()["right"].base_poses >= 5), node.status()
        R0 = Rotation.from_quat(default_q, scalar_first=True).as_matrix()
        assert commanded_is(default_p, R0)
        moved = start.copy()
        moved[:3, :3] = Rotation.from_euler("y", 30, degrees=True).as_matrix() @ start[:3, :3]
        moved[:3, 3] += (0.0, 0.05, -0.10)
        turned = Rotation.from_euler("z", 30, degrees=True).as_matrix() @ R0
        assert hold(moved, lambda: commanded_is(default_p + np.array([0.10, 0.0, 0.05]), turned)), scene.wrist()

        headset.send(json.dumps({"type": "engage", "engaged": False}))
        assert hold(moved, lambda: node.status()["right"].engaged is False)
        sent = node.status()["right"].base_poses
        for _ in range(45):  # half a second of frames with the wrist back at the start: the base stays
            hold(start, lambda: True)
        assert node.status()["right"].base_poses == sent
        assert commanded_is(default_p + np.array([0.10, 0.0, 0.05]), turned)

        headset.send(json.dumps({"type": "engage", "engaged": True}))
        assert ask(observer, keys.robot_episode, b'{"reset": true}', timeout=5.0)[0]
        nudged = start.copy()
        nudged[:3, 3] += (0.02, 0.0, 0.0)  # 2 cm to the operator's right: -y in the world
        assert hold(start, lambda: node.status()["right"].base_poses > sent + 10 and commanded_is(default_p, R0))
        assert hold(nudged, lambda: commanded_is(default_p + np.array([0.0, -0.02, 0.0]), R0)), scene.wrist()


def test_bad_messages_are_counted_and_a_second_headset_is_turned_away() -> None:
    """Over a plain websocket client: junk, wrong shapes and NaN are dropped (the node keeps publishing);
    a second connection is closed with the reason while the first drives."""
    human = load_hand("human_default")
    pose = keypoints_of(human, np.zeros(20))
    with (
        _node(XrConfig(port=0, calibration_frames=2)) as (node, port),
        session(SessionConfig(connect=(endpoint(port),))) as observer,
        recording(observer, Keys().glove_joints) as rec,
        connect(node.url.replace("http", "ws") + "ws") as headset,
    ):
        status = json.loads(headset.recv(timeout=10))
        assert status["type"] == "status" and status["hands"]["right"]["calibrating"] == 2
        bad = [b"\xff\x00", "[1, 2]", json.dumps({"type": "fly"}),
               json.dumps({"type": "frame", "t": 0, "frame": 0, "hands": {"right": {"joints": [0.0] * 7}}}),
               _frame("right", pose * np.nan, 0), _frame("middle", pose, 0)]  # fmt: skip
        for message in bad:
            headset.send(message)
        for n in range(4):
            headset.send(_frame("right", pose, n))
        assert wait_until(lambda: rec.count(Keys().glove_joints) == 2, timeout=10)
        with connect(node.url.replace("http", "ws") + "ws") as second, pytest.raises(ConnectionClosed) as closed:
            second.recv(timeout=10)
        assert "another headset" in closed.value.rcvd.reason
        assert node.rejected_messages == len(bad)
        np.testing.assert_allclose(rec.joints(Keys().glove_joints)[-1].position, 0.0, atol=1e-9)


# ------------------------------------------------------------------------------ the page, in Chromium


@pytest.fixture
def headset_page(browser):
    """A function: (url, keypoints) -> a page with the emulated Quest 3 (tests/xr_headset.py) whose hands
    both show the keypoints (21, 3) from the start, connected, in the XR session."""
    pages = []

    def open_page(url: str, keypoints: np.ndarray):
        try:
            pages.append(open_headset(browser, url, keypoints))
        except HandmapError as e:
            pytest.fail(str(e))
        return pages[-1]

    yield open_page
    for page in pages:
        page.close()


def _show(page, node: XrNode, keypoints: np.ndarray, sides=("left", "right")) -> None:
    """Both emulated hands in this pose until each side of `sides` has received 3 more frames (the
    frames in flight when the pose changed are older)."""
    set_hands(page, keypoints)
    before = {side: s.frames for side, s in node.status().items()}
    assert wait_until(lambda: all(node.status()[s].frames >= before[s] + 3 for s in sides), timeout=60), node.status()


@pytest.mark.browser
@needs_recorded_hand
def test_the_filmed_hand_through_the_headset_equals_glove_keypoints(headset_page, tmp_path) -> None:
    """Filmed frames shown to both emulated hands (the left one mirrored): every angle message on each
    hand's glove key equals `handmap glove --keypoints`'s conversion of one of those frames (its
    calibration frame shown first), and every frame is seen; then the left hand stops being tracked and
    only the right one goes on."""
    film = np.load(RECORDED_KEYPOINTS)[::20]  # 32 frames over the whole clip
    expected = {}
    for side, mirror in (("right", np.ones(3)), ("left", MIRROR)):
        path = tmp_path / f"{side}.npy"
        np.save(path, film * mirror)
        expected[side] = keypoint_source(path, human=DEFAULT_HUMAN[side]).theta  # as `handmap glove --keypoints`
    calibration = int(np.argmin(np.abs(expected["right"][:, 0::4]).sum(axis=1)))  # its abductions: all 0
    keys = {side: Keys(hand=side).glove_joints for side in ("left", "right")}
    with (
        _node(XrConfig(port=0, calibration_frames=CALIBRATION)) as (node, port),
        session(SessionConfig(connect=(endpoint(port),))) as observer,
        recording(observer, *keys.values()) as rec,
    ):
        page = headset_page(node.url, film[calibration])
        assert wait_until(lambda: all(s.calibrating == 0 for s in node.status().values()), timeout=60)
        for frame in film:
            _show(page, node, frame)
        published = {side: s.published for side, s in node.status().items()}
        assert wait_until(lambda: all(rec.count(keys[s]) == published[s] for s in keys), timeout=10)
        decode = decoder_for(JOINT_NAMES)
        for side, key in keys.items():
            got = np.array([decode(p).position for _, p in rec.raw(key)])
            error = np.abs(got[:, None, :] - expected[side][None, :, :]).max(axis=2)  # (messages, frames)
            assert error.min(axis=1).max() < TOLERANCE, side  # each message is one of the frames
            assert error.min(axis=0).max() < TOLERANCE, side  # and each frame was sent
        page.evaluate("handmapTest.device.hands.left.connected = false")
        right = rec.count(keys["right"])
        assert wait_until(lambda: rec.count(keys["right"]) >= right + 5, timeout=60)
        time.sleep(1.0)  # what the page sent before the left hand went: received by now
        stopped = rec.count(keys["left"])
        assert wait_until(lambda: rec.count(keys["right"]) >= right + 15, timeout=60)
        assert rec.count(keys["left"]) == stopped
        assert "NO MAPPER" in page.inner_text("#state")


def _poke(page, button: str) -> None:
    """Move the emulated right hand so that its index fingertip is on the page's `button` (engage or
    stop) in the XR scene, for a few frames, and back."""
    where = page.evaluate("[handmapXr.buttons, handmapXr.tips.right]")
    delta = np.array(where[0][button]) - np.array(where[1])
    move = "([x, y, z]) => { const p = handmapTest.device.hands.right.position; p.set(p.x + x, p.y + y, p.z + z); }"
    frames = page.evaluate("handmapXr.frames")
    page.evaluate(move, delta.tolist())
    assert wait_until(lambda: page.evaluate("handmapXr.frames") >= frames + 5, timeout=30)
    page.evaluate(move, (-delta).tolist())


@pytest.mark.browser
def test_poking_engage_and_stop_in_the_session_drives_a_real_mapper(headset_page) -> None:
    """The right hand's mapper (in this process, on the node's network). In the XR session the page's
    buttons are out of reach (the session covers the page, as a headset's does): the operator pokes the
    scene's ENGAGE with a fingertip, the mapper engages and commands flow, and the page gets the newest
    command's robot pose to draw; STOP disengages it and the commands stop; the page says which."""
    human = load_hand("human_default")
    pose = keypoints_of(human, np.radians(np.tile([0.0, 20.0, 20.0, 10.0], 5)))
    keys = Keys(hand="right")
    config = MapperNodeConfig(keys=keys, disengage_after_s=None)
    with (
        _node(XrConfig(port=0, calibration_frames=CALIBRATION, robots={"right": "fps_hand"})) as (node, port),
        MapperNode(config, session=SessionConfig(connect=(endpoint(port),))) as mapper,
        session(SessionConfig(connect=(endpoint(port),))) as observer,
        recording(observer, keys.robot_command) as rec,
    ):
        page = headset_page(node.url, pose)
        state = lambda: page.inner_text("#state")  # noqa: E731
        assert wait_until(lambda: state() == "DISENGAGED", timeout=60), state()
        assert rec.count(keys.robot_command) == 0
        _poke(page, "engage")
        assert wait_until(lambda: mapper.engagement.engaged, timeout=30)
        assert wait_until(lambda: rec.count(keys.robot_command) >= 5, timeout=60)
        assert wait_until(lambda: state() == "ENGAGED", timeout=30), state()
        # the robot above the hand: the newest command's feature points, in the wrist frame, lifted
        points = robot_feature_points(load_robot("fps_hand"))

        def drawn_is_commanded() -> bool:
            drawn = page.evaluate("handmapXr.robot.right && handmapXr.robot.right.commanded")
            newest = points(rec.joints(keys.robot_command)[-1].position) @ PALM_TO_WRIST.T + (0.0, ROBOT_LIFT_M, 0.0)
            return drawn is not None and np.allclose(np.reshape(drawn, (-1, 3)), newest, atol=1e-9)

        assert wait_until(drawn_is_commanded, timeout=30)
        _poke(page, "stop")
        assert wait_until(lambda: not mapper.engagement.engaged, timeout=30)
        time.sleep(1.0)  # commands sent before the disengage: received by now
        stopped = rec.count(keys.robot_command)
        _show(page, node, pose, sides=("right",))
        assert rec.count(keys.robot_command) == stopped
        assert wait_until(lambda: state() == "DISENGAGED", timeout=30), state()


DEMO_POSE = keypoints_of(load_hand("human_default"), np.radians(np.tile([5.0, 30.0, 40.0, 20.0], 5)))  # (21, 3) [m]


@contextlib.contextmanager
def _demo_xr(tmp_path, options: tuple[str, ...], keys: tuple[str, ...]) -> Iterator[tuple]:
    """`handmap demo --xr *options` running, a recording of keys on its network: (proc, lines, rec, the
    headset page's URL), once the demo says where the page is."""
    zenoh_port = free_port()
    demo = [script("handmap"), "demo", "--xr", *options, "--xr-port", "0", "--port", str(free_port()),
            "--listen", endpoint(zenoh_port)]  # fmt: skip
    with (
        running(demo, tmp_path) as (proc, lines),
        session(SessionConfig(connect=(endpoint(zenoh_port),))) as observer,
        recording(observer, *keys) as rec,
    ):
        line = wait_for_line(proc, lines, "headset page at http://", deadline_s(COLD_START_S))
        yield proc, lines, rec, next(word for word in line.split() if word.startswith("http://localhost")).rstrip(";,")


@pytest.mark.browser
@pytest.mark.process
def test_handmap_demo_xr_maps_the_headset_hands_instead_of_its_gloves(headset_page, tmp_path) -> None:
    """`handmap demo --xr` as a user runs it: no synthetic glove publishes; once the emulated headset shows
    a hand, its angles (with the headset's frame numbers) reach the mapper process, whose commands
    move the demo's robot."""
    keys = Keys()
    with _demo_xr(tmp_path, (), (keys.glove_joints, keys.robot_command)) as (proc, lines, rec, url):
        time.sleep(1.0)
        assert rec.count(keys.glove_joints) == 0, "a synthetic glove publishes beside the headset"
        headset_page(url, DEMO_POSE)
        assert wait_until(lambda: rec.count(keys.glove_joints) >= 10, timeout=60), lines[-20:]
        assert all(m.extra["tracked"] and m.extra["frame"] >= 0 for m in rec.joints(keys.glove_joints))
        assert wait_until(lambda: rec.count(keys.robot_command) >= 10, timeout=deadline_s(COLD_START_S)), lines[-20:]
        stop_with_sigterm(proc, lines)


@pytest.mark.browser
@pytest.mark.process
def test_in_handmap_demo_xr_task_cube_moving_the_hand_moves_the_robots_base(headset_page, tmp_path) -> None:
    """`handmap demo --xr --task cube` as a user runs it: the emulated headset's right hand moves 10 cm
    forward and 5 cm up in the headset's space; the robot's commanded base (robot/state's wrist_pose)
    moves 10 cm along +x and 5 cm up in the scene, through the page, the node's clutch and the robot."""
    keys = Keys()
    with _demo_xr(tmp_path, ("--task", "cube"), (keys.robot_wrist, keys.robot_state)) as (proc, lines, rec, url):
        page = headset_page(url, DEMO_POSE)
        assert wait_until(lambda: rec.count(keys.robot_wrist) >= 10, timeout=deadline_s(COLD_START_S)), lines[-20:]
        wrist = lambda: np.array(rec.objects(keys.robot_state)[-1]["wrist_pose"][:3])  # noqa: E731
        start = wrist()
        page.evaluate("{ const p = handmapTest.device.hands.right.position; p.z -= 0.10; p.y += 0.05; }")
        moved = start + np.array([0.10, 0.0, 0.05])
        assert wait_until(lambda: np.allclose(wrist(), moved, atol=1e-4), timeout=30), (wrist(), moved)
        stop_with_sigterm(proc, lines)


def _notice(headset) -> str:
    """The text of the next notice the node sends (status messages skipped)."""
    while (message := json.loads(headset.recv(timeout=10)))["type"] != "notice":
        pass
    return message["text"]


def test_a_locked_headset_cannot_engage_but_can_always_stop() -> None:
    """With a passcode (a page served beyond loopback has one), over the page's websocket as any client
    could speak it: engaging is refused until the passcode is entered (a wrong one is refused and
    counted), stopping works locked; a real mapper's engagement follows."""
    keys = Keys(hand="right")
    with (
        _node(XrConfig(port=0, passcode="correct-horse")) as (node, port),
        MapperNode(
            MapperNodeConfig(keys=keys, engaged=True), session=SessionConfig(connect=(endpoint(port),))
        ) as mapper,
        connect(node.url.replace("http", "ws") + "ws") as headset,
    ):
        assert json.loads(headset.recv(timeout=10))["locked"] is True
        headset.send(json.dumps({"type": "engage", "engaged": False}))  # stop: allowed while locked
        assert wait_until(lambda: not mapper.engagement.engaged, timeout=30)
        headset.send(json.dumps({"type": "engage", "engaged": True}))
        assert "locked" in _notice(headset)
        time.sleep(0.5)
        assert not mapper.engagement.engaged
        headset.send(json.dumps({"type": "passcode", "code": "wrong-horse"}))
        assert "wrong passcode" in _notice(headset) and node.passcode.failures == 1
        headset.send(json.dumps({"type": "passcode", "code": "correct-horse"}))
        assert _notice(headset) == "unlocked"
        headset.send(json.dumps({"type": "engage", "engaged": True}))
        assert wait_until(lambda: mapper.engagement.engaged, timeout=30)


@pytest.mark.browser
def test_losing_tracking_disengages_the_mapper_as_a_stopped_glove_does(headset_page) -> None:
    """Engaged, the right hand tracked: commands flow. The headset loses that hand: nothing more is
    published for it, and its mapper disengages after its disengage_after_s, saying why."""
    human = load_hand("human_default")
    pose = keypoints_of(human, np.radians(np.tile([0.0, 20.0, 20.0, 10.0], 5)))
    keys = Keys(hand="right")
    config = MapperNodeConfig(keys=keys, engaged=True, disengage_after_s=0.5)
    with (
        _node(XrConfig(port=0, calibration_frames=CALIBRATION)) as (node, port),
        MapperNode(config, session=SessionConfig(connect=(endpoint(port),))) as mapper,
        session(SessionConfig(connect=(endpoint(port),))) as observer,
        recording(observer, keys.robot_command) as rec,
    ):
        page = headset_page(node.url, pose)
        assert wait_until(lambda: rec.count(keys.robot_command) >= 5, timeout=60)
        page.evaluate("handmapTest.device.hands.right.connected = false")
        assert wait_until(lambda: not mapper.engagement.engaged, timeout=30)
        assert "stale" in mapper.engagement.reason, mapper.engagement
        assert wait_until(lambda: "DISENGAGED" in page.inner_text("#state"), timeout=30)
