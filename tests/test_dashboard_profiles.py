"""The dashboard with a URDF robot (a robot profile): drawn from its meshes, plotted, controlled and
recorded by its own joint names.

Without a browser: the scene of the Shadow and the Allegro hand on a real viser server (every body
where our kinematics of the profile put it, the robot points are `chain_feature_points` of the
command, Allegro's absent little finger has no points and no error lines), a mesh that cannot be
read becomes a stand-in, a recording names the robot's joints and `handmap map --robot` reads it
back, and the sliders' changes reach a real mapper node over Zenoh. In headless Chromium, on one
demo stack with the Shadow hand (glove, mapper process, MuJoCo robot, dashboard): the page gets
the robot's meshes and draws them and its feature points, and the sliders set the k bounds and
offsets of the robot's own joints. Skipped, saying so, where the URDFs are not on this machine
(no ../shared/robots and no $HANDMAP_ROBOTS).
"""

from __future__ import annotations

import io
import json
import tomllib
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
import viser.transforms as tf
from conftest import random_postures
from dashboard_util import (
    PAGE_TIMEOUT_S,
    body_text,
    controls_of,
    demo_stack,
    fair_browsers,
    lower_bound_thumb,
    pick,
    pump,
    type_number,
)
from deadlines import ANSWER_S, deadline_s, wait_until
from node_util import KEYS, mapper_setup, prime

from app.dashboard.app import DashboardConfig
from app.dashboard.assets import load_theme
from app.dashboard.controls import global_bound_change
from app.dashboard.recorder import Recorder
from app.dashboard.scene import R_WORLD_PALM, HandScene, SceneFrame
from app.dashboard.server import ServerConfig, start_server
from app.hands.bodies import profile_bodies
from app.hands.chain import chain_feature_points
from app.hands.model import HandModel
from app.hands.profile import PROFILE_FILE, RobotProfile, parse_profile
from app.hands.visuals import MAX_FACES, STAND_IN_RADIUS, body_meshes
from app.joints import JOINT_NAMES
from app.mapping.mapper import Mapper
from app.mapping.node import Cycle, MapperNodeConfig
from app.mapping.remote import RemoteMapper
from app.robot.node import RobotNodeConfig
from app.stack import Stack
from app.transport.query import ask
from app.transport.session import SessionConfig, free_tcp_port, open_session
from tests.test_chain import _profile, random_commands

URDF_ROBOTS = ("shadow_hand", "allegro_hand")
VIEWPORT = {"width": 1500, "height": 760}  # the 3D view between the two panels: ~700 px wide, both hands in it


def world_poses(scene: HandScene) -> np.ndarray:
    """(B, 4, 4) the world pose of every body node of the scene's commanded robot, composed from the
    scene nodes' own positions and orientations (what the browser composes)."""
    hand = scene.robot_hand
    T_root = np.eye(4)
    T_root[:3, :3], T_root[:3, 3] = tf.SO3(np.asarray(hand.root.wxyz)).as_matrix(), hand.root.position
    out = []
    for body, node in zip(hand.bodies.bodies, hand.links, strict=True):
        local = np.eye(4)
        local[:3, :3], local[:3, 3] = tf.SO3(np.asarray(node.wxyz)).as_matrix(), node.position
        out.append((T_root if body.parent < 0 else out[body.parent]) @ local)
    return np.array(out)


@pytest.mark.parametrize("name", URDF_ROBOTS)
def test_the_scene_draws_a_profile_robot_where_its_kinematics_put_it(human: HandModel, name: str) -> None:
    profile = _profile(name)
    n = len(profile.command_order)
    mapper = Mapper(human, profile)
    server = start_server(ServerConfig(port=free_tcp_port()), load_theme())
    try:
        scene = HandScene(server, human, profile, load_theme())
        bodies = scene.robot_hand.bodies
        present = ~np.isnan(chain_feature_points(profile, np.zeros(n))[:, 0])
        assert np.array_equal(scene.present, present) and present.sum() == 1 + 5 * sum(
            f is not None for f in profile.fingers
        )
        assert len(scene.robot_hand.meshes) == len(scene.ghost.meshes) >= len(bodies.bodies) - 2
        postures, commands = random_postures(human, 6, seed=11), random_commands(profile, 6, seed=11)
        for theta_h, command in zip(postures, commands, strict=True):
            result = mapper.step(theta_h)
            frame = SceneFrame(theta_h, command, True, result.theta_r, command, mapper.norm, human.limits)
            with server.atomic():
                scene.update(frame, slow_tick=True)
            expected = chain_feature_points(profile, command)[present]
            np.testing.assert_allclose(scene.robot_points.points, expected, rtol=0, atol=1e-6)  # float32
            assert scene.errors.points.shape == (present.sum(), 2, 3)
            np.testing.assert_allclose(scene.errors.points[:, 0], expected, rtol=0, atol=1e-6)
            assert scene.norm_robot.points.shape == scene.norm_human.points.shape == (present.sum(), 3)
            assert scene.last_D_view == pytest.approx(result.D, abs=1e-12)  # the normalized view measures D
            # every body node where the profile's kinematics put it (links turn at most MIN_TURN_RAD late)
            T_world = world_poses(scene)
            T_palm = bodies.poses(bodies.rotations(command))
            expected_origins = scene.robot_hand.root.position + T_palm[:, :3, 3] @ R_WORLD_PALM.T
            np.testing.assert_allclose(T_world[:, :3, 3], expected_origins, rtol=0, atol=1e-3)
    finally:
        server.stop()


def test_meshes_are_within_the_budget_and_an_unreadable_one_becomes_a_stand_in(
    tmp_path: Path, caplog: pytest.LogCaptureFixture
) -> None:
    """Allegro with one mesh file missing and another that is no mesh: two warnings, two stand-ins, no raise."""
    source = _profile("allegro_hand")
    urdf = source.tree.path.read_text()
    urdf = urdf.replace("meshes/visual/link_0.0.obj", "meshes/visual/gone.obj", 1)  # link_0.0's
    urdf = urdf.replace("meshes/visual/link_0.0.obj", "broken.obj", 1)  # the next user of that file: link_4.0
    assert "gone.obj" in urdf and "broken.obj" in urdf
    (tmp_path / "broken.obj").write_text("this is not a mesh\n")
    (tmp_path / "meshes").symlink_to(source.tree.path.parent / "meshes")
    (tmp_path / "robot.urdf").write_text(urdf)
    data = tomllib.loads(source.path.read_text()) | {"urdf": "robot.urdf"}
    profile = parse_profile(data, tmp_path / PROFILE_FILE)
    bodies = profile_bodies(profile)
    with caplog.at_level("WARNING", logger="app.hands.visuals"):
        meshes = body_meshes(profile, bodies)
    warned = [r.getMessage() for r in caplog.records if r.name == "app.hands.visuals"]
    assert len(warned) == 2 and all("drawing a stand-in shape" in w for w in warned), warned
    assert any("link 'link_0.0'" in w and "gone.obj (no such file)" in w for w in warned)
    assert any("link 'link_4.0'" in w and "broken.obj" in w for w in warned)
    names = [b.name for b in bodies.bodies]
    for link in ("link_0.0", "link_4.0"):
        stand_in = meshes[names.index(link)]
        assert stand_in is not None and stand_in.is_watertight
        assert np.linalg.norm(stand_in.vertices, axis=1).min() < 2 * STAND_IN_RADIUS  # around the link's origin
    full = body_meshes(source, profile_bodies(source))
    assert all(m is not None and len(m.faces) <= MAX_FACES for m in full)
    assert sum(len(m.faces) for m in full if m is not None) < 15_000


@pytest.mark.process
def test_a_recording_names_the_robot_s_joints_and_map_reads_it_back(human: HandModel, tmp_path: Path) -> None:
    from app.cli import main

    profile = _profile("allegro_hand")
    names, n = profile.command_order, len(profile.command_order)
    mapper = Mapper(human, profile)
    recorder = Recorder(tmp_path, names)
    path = recorder.start("csv")
    postures = random_postures(human, 30, seed=4)
    commands = []
    for seq, theta_h in enumerate(postures):
        result = mapper.step(theta_h)
        commands.append(result.theta_r)
        stamp = 100.0 + 0.01 * seq
        recorder.on_cycle(Cycle(seq, theta_h, result, result.theta_r, stamp, stamp, stamp, mapper.config, True))
    recorder.flush()
    assert recorder.stop().rows == len(postures)
    header = path.read_text().splitlines()[0].split(",")
    assert header[1:21] == list(JOINT_NAMES)
    assert header[21 : 21 + n] == [f"robot_{j}" for j in names] and header[21 + n : 21 + 2 * n] == [
        f"k_{j}" for j in names
    ]
    table = np.loadtxt(path, delimiter=",", skiprows=1)
    np.testing.assert_allclose(table[:, 21 : 21 + n], np.degrees(commands), rtol=0, atol=1e-6)
    out = tmp_path / "again.csv"
    assert main(["map", str(path), "-o", str(out), "--robot", "allegro_hand"]) == 0
    again = np.loadtxt(out, delimiter=",", skiprows=1)
    assert out.read_text().splitlines()[0].split(",")[1 : 1 + n] == [f"robot_{j}" for j in names]
    np.testing.assert_allclose(again[:, 1 : 1 + n], table[:, 21 : 21 + n], rtol=0, atol=1e-5)


@pytest.mark.process
def test_the_bound_and_offset_changes_reach_a_profile_mapper_over_zenoh(human: HandModel) -> None:
    """What the sliders' callbacks send (global_bound_change, a per-joint override, an offset) through
    the RemoteMapper to a real mapper node driving the Shadow hand: its configuration and its cycles."""
    profile = _profile("shadow_hand")
    names, n = profile.command_order, len(profile.command_order)
    ff, mf = names.index("FFJ3"), names.index("MFJ3")
    with mapper_setup(robot="shadow_hand") as (node, hub, glove, rec):
        prime(node, glove, rec, np.zeros(20))
        remote = RemoteMapper(hub, KEYS, human, profile).start()
        try:
            assert remote.wait_ready(deadline_s(20))
            assert remote.mapper_config.lo == (0.5,) * n  # the profile's own, one per command joint
            remote.update_config(global_bound_change(remote.mapper_config, lo=0.7))
            lo, hi = list(remote.mapper_config.lo), list(remote.mapper_config.hi)
            lo[ff], hi[ff] = 1.2, 1.3
            remote.update_config({"lo": lo, "hi": hi})
            offsets = list(remote.mapper_config.offsets)
            offsets[mf] = np.radians(10.0)
            remote.update_config({"offsets": offsets})
            assert node.mapper_config.lo[ff] == 1.2 and node.mapper_config.lo[mf] == 0.7
            assert node.mapper_config.offsets[mf] == pytest.approx(np.radians(10.0)) and len(node.mapper_config.lo) == n
            m0 = rec.count(KEYS.mapper_metrics)
            for seq, theta_h in enumerate(random_postures(human, 5, seed=8), start=1):
                glove.send(theta_h, seq)
            assert wait_until(lambda: any(m.get("seq") == 5 for m in rec.objects(KEYS.mapper_metrics, m0)), timeout=20)
            cycles = [m for m in rec.objects(KEYS.mapper_metrics, m0) if m.get("seq", 0) >= 1]
            driven = remote.own_target.driven
            for m in cycles:
                k = np.array(m["k"])
                assert 1.2 <= k[ff] <= 1.3 and np.all(k[driven] >= 0.7)
                theta = np.clip(np.array(m["theta_h"]), *human.limits.T)
                b = np.radians(10.0)
                expected = np.clip(k[mf] * profile.joints["MFJ3"].source @ theta + b, *profile.joints["MFJ3"].limits)
                assert m["theta_mapped"][mf] == pytest.approx(expected, abs=1e-12)
        finally:
            remote.stop()


# ------------------------------------------------------------------------------ in headless Chromium


@pytest.fixture(scope="module")
def shadow(tmp_path_factory: pytest.TempPathFactory) -> Iterator[tuple[Stack, RobotProfile]]:
    """The demo stack with the Shadow hand (what `handmap demo --robot shadow_hand` runs)."""
    profile = _profile("shadow_hand")
    dashboard = DashboardConfig(server=ServerConfig(port=free_tcp_port()), recordings=tmp_path_factory.mktemp("rec"))
    mapper = MapperNodeConfig(robot="shadow_hand", engaged=True, disengage_after_s=None)
    # a cold start (the Shadow hand's normalization, numba compiling in the mapper process) takes a while
    with demo_stack(dashboard, mapper=mapper, robot=RobotNodeConfig(robot="shadow_hand")) as stack:
        yield stack, profile


@pytest.fixture(scope="module")
def page(shadow: tuple[Stack, RobotProfile], browser) -> Iterator[object]:
    from browser import open_dashboard

    stack, _ = shadow
    assert stack.dashboard is not None
    fair_browsers()
    # viser lowers the view's resolution while frames are slow (its adaptive pixel ratio), so two
    # pictures of a slow page differ in size: the pixel test compares pictures at a pinned ratio
    pinned = f"{stack.dashboard.url}?fixedDpr=1"
    client = open_dashboard(browser, pinned, timeout_s=PAGE_TIMEOUT_S, viewport=VIEWPORT)
    yield client
    client.close()


def view_columns(camera, width: int, height: int, world: np.ndarray) -> np.ndarray:
    """The image columns of world points (n, 3) [m] in a view of width x height pixels, seen by a viser
    camera (OpenCV frame: x right, y down, z forward; fov vertical)."""
    R = tf.SO3(np.asarray(camera.wxyz)).as_matrix()
    p = (np.asarray(world) - np.asarray(camera.position)) @ R  # in the camera frame
    focal = 0.5 * height / np.tan(0.5 * camera.fov)
    return 0.5 * width + focal * p[:, 0] / p[:, 2]


def view_pixels(png: bytes) -> np.ndarray:
    from PIL import Image

    return np.asarray(Image.open(io.BytesIO(png)).convert("RGB")).astype(int)


def robot_coloured(rgb: np.ndarray, robot: tuple[int, int, int]) -> np.ndarray:
    """(H, W) bool: pixels of the robot's mesh colour, any shade, also blended with the background."""
    r, g, b = rgb[..., 0], rgb[..., 1], rgb[..., 2]
    tr, tg, tb = robot
    hue = (b - r >= 0.5 * (tb - tr)) & (b - r <= 2 * (tb - tr)) & (b - g >= 0.3 * (tb - tg)) & (g - r < 30)
    return hue & (b < 235) & (b > 40)


@pytest.mark.process
def test_the_page_draws_the_shadow_hand_s_meshes_and_feature_points(shadow, page) -> None:
    stack, _ = shadow
    dashboard = stack.dashboard
    # the page got every mesh of the robot (commanded and ghost), under the bodies of the Shadow hand
    meshes = {m.name for m in (*dashboard.hands[0].scene.robot_hand.meshes, *dashboard.hands[0].scene.ghost.meshes)}
    assert "/robot/palm/ffknuckle/ffproximal/ffmiddle/ffdistal/mesh" in meshes
    assert pump(page.page, lambda: meshes <= page.mesh_names()), sorted(meshes - page.mesh_names())[:5]
    # its own joints in the plots, the controls and the status
    assert pump(page.page, lambda: "shadow_hand, 24 joints" in body_text(page.page))
    text = body_text(page.page)
    assert "k of the index finger" in text and all(j in text for j in ("FFJ4", "FFJ3", "FFJ2", "FFJ1"))
    # the pixels, the glove paused (a still scene) and the ghost, normalized view, trails and error
    # lines off: the robot's colour in the robot's half of the view (world x > 0, left of the cube),
    # not in the human's (x < 0); its feature points change pixels there when they are switched off
    (client,) = dashboard.server.get_clients().values()
    views: list[np.ndarray] = []

    def halves(rgb: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        height, width, _ = rgb.shape
        at = np.array([[x, 0.0, 0.12] for x in (-0.25, 0.0, 0.25)])
        left, middle, right = np.clip(view_columns(client.camera, width, height, at).round().astype(int), 0, width)
        columns = np.arange(width)
        return (columns >= left) & (columns < middle), (columns >= middle) & (columns < right)

    def robot_in_its_half() -> bool:
        png = page.view_png()
        if png is None:
            return False
        views.append(view_pixels(png))
        human_half, robot_half = halves(views[-1])
        mesh = robot_coloured(views[-1], dashboard.theme.robot)
        return mesh[:, robot_half].sum() > 1500 and mesh[:, robot_half].sum() > 20 * mesh[:, human_half].sum()

    try:
        stack.glove.pause()
        dashboard.hands[0].state.set_view(ghost=False, normalized=False, trails="off", errors=False)
        assert pump(page.page, robot_in_its_half, timeout=90), "the robot's meshes are not drawn in its half"
        with_points = views[-1]
        dashboard.hands[0].state.set_view(points=False)

        def points_gone() -> bool:
            png = page.view_png()
            if png is None:
                return False
            changed = np.abs(view_pixels(png) - with_points).sum(axis=-1) > 60
            return changed[:, halves(with_points)[1]].sum() >= 60

        assert pump(page.page, points_gone, timeout=90), "no feature points of the robot: nothing changed without them"
    finally:
        dashboard.hands[0].state.set_view(ghost=True, normalized=True, trails="fingertips", errors=True, points=True)
        stack.glove.resume()


@pytest.mark.process
def test_the_sliders_set_the_k_bounds_and_offsets_of_the_robot_s_own_joints(shadow, page) -> None:
    stack, profile = shadow
    names, n = profile.command_order, len(profile.command_order)
    ff, mf = names.index("FFJ3"), names.index("MFJ3")
    keys = stack.config.keys
    observer = open_session(SessionConfig(connect=(stack.endpoint,)))
    metrics: list[dict] = []
    sub = observer.declare_subscriber(keys.mapper_metrics, lambda s: metrics.append(json.loads(s.payload.to_bytes())))

    def config() -> dict:
        ok, body = ask(observer, keys.mapper_config, timeout=deadline_s(ANSWER_S))
        assert ok, body
        return json.loads(body)

    p = page.page
    try:
        assert config()["lo"] == [0.5] * n  # the profile's own k bounds, one per command joint
        thumb = lower_bound_thumb(p)
        thumb.focus()
        for _ in range(4):  # 0.5 -> 0.7
            thumb.press("ArrowRight")
        assert pump(p, lambda: config()["lo"] == pytest.approx([0.7] * n)), config()["lo"]
        # a per-joint override and an offset, picked from dropdowns of the Shadow hand's joints
        controls = controls_of(stack)
        assert "FFJ3" in controls.joint.options and "WRJ1" not in controls.joint.options  # held: no k
        p.get_by_text("Per-joint bounds").click()
        pick(p, "joint", "FFJ3")
        type_number(p, "joint lo", "1.2")
        type_number(p, "joint hi", "1.3")
        assert pump(
            p, lambda: (controls.joint.value, controls.joint_lo.value, controls.joint_hi.value) == ("FFJ3", 1.2, 1.3)
        )
        p.get_by_role("button", name="Apply override").click()
        assert pump(p, lambda: config()["lo"][ff] == 1.2 and config()["hi"][ff] == 1.3), config()["lo"]
        p.get_by_text("Offsets b [deg]").click()
        pick(p, "offset joint", "MFJ3")
        type_number(p, "offset [deg]", "10")
        assert pump(p, lambda: (controls.offset_joint.value, controls.offset.value) == ("MFJ3", 10.0))
        p.get_by_role("button", name="Apply offset").click()
        assert pump(p, lambda: config()["offsets"][mf] == pytest.approx(np.radians(10.0))), config()["offsets"]
        assert pump(
            p, lambda: "FFJ3 [1.2, 1.3]" in controls.overrides.content and "MFJ3 +10.0°" in controls.offsets.content
        )
        # the cycles that follow use them
        start = len(metrics)

        def applied() -> bool:
            new = [m for m in metrics[start:] if "k" in m]
            return len(new) >= 5 and all(1.2 <= m["k"][ff] <= 1.3 and min(m["k"]) >= 0.7 - 1e-12 for m in new[-5:])

        assert pump(p, applied), (
            f"the metrics do not show the override: {[m['k'][ff] for m in metrics[-5:] if 'k' in m]}"
        )
    finally:
        sub.undeclare()
        observer.close()
        stack.mapper.update_config({"lo": [], "hi": [], "offsets": []})  # back to the profile's own
