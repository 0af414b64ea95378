"""Left hands: the mirrored models are the mirror image of their right twins (feature points, link frames,
the meshes the dashboard draws), a left pair maps as the right pair does, a left glove and robot are
refused on the other side unless mirroring is asked for, and `--hand left` runs end to end over Zenoh."""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest
from cli_util import running, script, stop_with_sigterm, wait_for_line
from deadlines import COLD_START_S, deadline_s, wait_until
from node_util import Recorder, processes, recording
from shared_data import RECORDED_KEYPOINTS, needs_recorded_hand
from zenoh_util import endpoint, free_port, session

from app.cli import main
from app.dashboard.scene import quat_wxyz, relative_rotations
from app.glove.keypoints import KeypointAdapter, most_open_frame
from app.glove.motions import MOTIONS, make_motion
from app.hands.body import body_plan
from app.hands.importer import import_urdf
from app.hands.kinematics import feature_points, link_transforms
from app.hands.model import MIRROR, MODELS_DIR, HandModel, load_hand, mirrored
from app.hands.profile import PROFILE_FILE, load_profile
from app.hands.sides import mapping_pair
from app.joints import JOINT_NAMES, N_JOINTS
from app.mapping.mapper import Mapper, MapperConfig
from app.trajectory import joint_columns, read_trajectory, write_trajectory
from app.transport.keys import Keys
from app.transport.session import SessionConfig
from tests.conftest import random_postures
from tests.test_importer import assignment

TWINS = [("human_default", "human_default_left"), ("fps_hand", "fps_hand_left")]
FLIP_Z = np.diag([1.0, 1.0, -1.0])
LEFT = Keys(hand="left")
STARTUP_S = COLD_START_S  # for a process to come up, cold caches included (scaled by deadlines.py)


@pytest.fixture(scope="module", params=TWINS, ids=[left for _, left in TWINS])
def twins(request: pytest.FixtureRequest) -> tuple[HandModel, HandModel]:
    right, left = request.param
    return load_hand(right), load_hand(left)


def _poses(hand: HandModel, seed: int) -> np.ndarray:
    """(66, 20): the limit corners and 64 random poses, some beyond the limits (the kinematics do not clip)."""
    return np.vstack([hand.limits.T, random_postures(hand, 64, seed=seed, margin=0.3)])


# ------------------------------------------------------------------------------ geometry


def test_the_same_angles_give_the_mirror_image_of_the_feature_points(twins):
    right, left = twins
    assert (right.side, left.side, left.mirror_of) == ("right", "left", right.name)
    theta = _poses(right, seed=10)
    np.testing.assert_allclose(feature_points(left, theta), feature_points(right, theta) @ MIRROR, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(left.limits, right.limits)  # every joint keeps its range and its sign
    # the thumb's base lies on the other side of the palm: a mirror image, not the same hand turned over
    assert feature_points(right, theta)[:, 1, 1].max() < 0 < feature_points(left, theta)[:, 1, 1].min()


def test_mirroring_twice_gives_the_right_hand_back(twins):
    right, left = twins
    back = mirrored(left)
    assert back.side == "right"
    theta = _poses(right, seed=11)
    np.testing.assert_array_equal(feature_points(back, theta), feature_points(right, theta))


def test_left_link_frames_are_rotations_and_mirror_the_right_ones(twins):
    """Every link frame of the left hand is MIRROR @ T_right @ diag(1, 1, -1): proper (a reflection is
    not a rotation: no scene node could carry MIRROR @ T_right), with the same joint angles."""
    right, left = twins
    theta = _poses(right, seed=12)
    T_left, T_right = link_transforms(left, theta), link_transforms(right, theta)
    expected = T_right.copy()
    expected[..., :3, :3] = MIRROR @ T_right[..., :3, :3] @ FLIP_Z
    expected[..., :3, 3] = T_right[..., :3, 3] @ MIRROR
    np.testing.assert_allclose(T_left, expected, rtol=0, atol=1e-12)
    np.testing.assert_allclose(np.linalg.det(T_left[..., :3, :3]), 1.0, rtol=0, atol=1e-12)


def _drawn_vertices(hand: HandModel, theta: np.ndarray) -> dict[str, np.ndarray]:
    """Link name -> its mesh's vertices in the palm frame [m] as the dashboard poses them: each link a
    child of the one before it, turned by the quaternion the scene sends (app/dashboard/scene.py)."""
    body = body_plan(hand)
    T0, T = link_transforms(hand, np.zeros(N_JOINTS)), link_transforms(hand, theta)
    wxyz = quat_wxyz(relative_rotations(T))
    out = {"palm": np.asarray(body.meshes["palm"].vertices)}
    for f, finger in enumerate(hand.fingers):
        T_palm, T0_parent = np.eye(4), np.eye(4)
        for i, suffix in enumerate(("knuckle", "proximal", "medial", "distal")):
            w, x, y, z = wxyz[f, i]
            R = np.array(
                [
                    [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                    [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                    [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
                ]
            )
            step = np.eye(4)
            step[:3, :3], step[:3, 3] = R, (np.linalg.inv(T0_parent) @ T0[f, i])[:3, 3]
            T_palm, T0_parent = T_palm @ step, T0[f, i]
            mesh = body.link(f"{finger.name}_{suffix}").mesh
            if mesh is not None:
                v = np.asarray(body.meshes[mesh].vertices)
                out[mesh] = v @ T_palm[:3, :3].T + T_palm[:3, 3]
    return out


def _rows(points: np.ndarray) -> np.ndarray:
    """Points sorted as rows, rounded to 1e-9 m: the same set in any order gives the same array."""
    return np.unique(np.round(points, 9), axis=0)


def test_the_dashboard_draws_the_mirror_image_with_outward_normals(twins):
    right, left = twins
    for theta in random_postures(right, 3, seed=13):
        drawn_left, drawn_right = _drawn_vertices(left, theta), _drawn_vertices(right, theta)
        assert drawn_left.keys() == drawn_right.keys() and len(drawn_left) > 5
        for name, vertices in drawn_left.items():
            np.testing.assert_array_equal(_rows(vertices), _rows(drawn_right[name] @ MIRROR), err_msg=name)
    for name, mesh in body_plan(left).meshes.items():
        # outward normals: a reflected mesh whose winding was not flipped would have a negative volume and
        # face normals pointing into the (convex) shape
        assert mesh.is_winding_consistent and mesh.is_watertight and mesh.volume > 0, name
        outward = np.einsum("ij,ij->i", mesh.triangles_center - mesh.centroid, mesh.face_normals)
        assert outward.min() > 0, name


def test_left_inertials_mirror_the_right_ones(twins):
    right, left = twins
    for link_r, link_l in zip(body_plan(right).links, body_plan(left).links, strict=True):
        if link_r.inertial is None or link_l.inertial is None:
            assert link_r.inertial is link_l.inertial is None
            continue
        scale = np.abs(link_r.inertial.inertia).max()
        np.testing.assert_allclose(link_l.inertial.com, link_r.inertial.com @ MIRROR, rtol=0, atol=1e-6)
        assert link_l.inertial.mass == link_r.inertial.mass
        expected = MIRROR @ link_r.inertial.inertia @ MIRROR if link_r.name == "palm" else link_r.inertial.inertia
        np.testing.assert_allclose(link_l.inertial.inertia, expected, rtol=0, atol=1e-5 * scale, err_msg=link_r.name)


# ------------------------------------------------------------------------------ mapping


@pytest.fixture(scope="module")
def pairs() -> tuple[tuple[HandModel, HandModel], tuple[HandModel, HandModel]]:
    """((human_default, fps_hand), (human_default_left, fps_hand_left))."""
    return (load_hand("human_default"), load_hand("fps_hand")), (
        load_hand("human_default_left"),
        load_hand("fps_hand_left"),
    )


def _demo_motions() -> np.ndarray:
    """(T, 20): every demo motion for 2 s at 50 Hz [rad] (fixed seeds): the canonical angles a demo
    glove publishes, whichever --hand it runs as."""
    t = np.arange(0.0, 2.0, 0.02)
    return np.concatenate([make_motion(name, seed=4)(t) for name in MOTIONS])


@pytest.mark.parametrize("optimizer", ["golden", "refined", "fixed"])
def test_a_left_pair_maps_the_demo_motions_as_the_right_pair(pairs, optimizer):
    """The normalizations of the two pairs agree to ~1e-16, not bitwise (their offsets are not computed
    antisymmetrically); nelder_mead, warm-started from its own last result along the motion, can turn
    such a difference into another local minimum, so it is left out here. refined runs without smoothing:
    its simplex's wandering along flat directions moves the next cycle's trust region (REFERENCE.md
    section 6), which turned that difference into D differences of ~3e-11."""
    (human_r, robot_r), (human_l, robot_l) = pairs
    theta = _demo_motions()
    config = MapperConfig(optimizer=optimizer, **({"smoothing_deg": 0.0} if optimizer == "refined" else {}))
    right = Mapper(human_r, robot_r, config).map_trajectory(theta)
    left = Mapper(human_l, robot_l, config).map_trajectory(theta)
    np.testing.assert_allclose(left.D, right.D, rtol=0, atol=1e-12)
    np.testing.assert_allclose(left.D_k1, right.D_k1, rtol=0, atol=1e-12)
    if optimizer in ("golden", "fixed"):  # deterministic searches: the same steps (refined's simplex may
        np.testing.assert_array_equal(left.k, right.k)  # wander along directions where D is flat)
        np.testing.assert_array_equal(left.theta_r, right.theta_r)
    assert right.D.mean() < right.D_k1.mean() or optimizer == "fixed"


def test_the_left_urdf_as_a_robot_profile_gives_the_same_distance(pairs, tmp_path):
    """fps_hand's profile over the generated left URDF (side left): the generic chain kinematics on the
    mirrored URDF give the D of the D-H left pair, which is the right pair's."""
    (human_r, robot_r), (human_l, _) = pairs
    text = (MODELS_DIR / "fps_hand" / PROFILE_FILE).read_text()
    text = text.replace('urdf = "fps_hand.urdf"', f'urdf = "{MODELS_DIR / "fps_hand_left" / "fps_hand_left.urdf"}"')
    text = text.replace('side = "right"', 'side = "left"')
    (tmp_path / PROFILE_FILE).write_text(text)
    profile = load_profile(tmp_path / PROFILE_FILE)
    assert profile.side == "left"
    theta = _demo_motions()[::3]
    right = Mapper(human_r, robot_r).map_trajectory(theta)
    left = Mapper(human_l, profile).map_trajectory(theta)
    np.testing.assert_allclose(left.D, right.D, rtol=0, atol=1e-12)
    np.testing.assert_allclose(left.theta_r, right.theta_r, rtol=0, atol=1e-12)


@needs_recorded_hand
def test_a_mirrored_recorded_hand_gives_the_same_angles_and_the_same_distance(pairs):
    """The filmed right hand's keypoints, mirrored (x -> -x in the camera frame), are a left hand: the
    left model reads the same canonical angles from them, and the left pair maps them to the same D."""
    (human_r, robot_r), (human_l, robot_l) = pairs
    keypoints = np.load(RECORDED_KEYPOINTS)[:300]
    mirrored_keypoints = keypoints * np.array([-1.0, 1.0, 1.0])
    frame = most_open_frame(human_r, keypoints)
    assert most_open_frame(human_l, mirrored_keypoints) == frame
    theta_r = KeypointAdapter(human_r, keypoints[frame])(keypoints)
    theta_l = KeypointAdapter(human_l, mirrored_keypoints[frame])(mirrored_keypoints)
    np.testing.assert_allclose(theta_l, theta_r, rtol=0, atol=1e-12)
    # a right-hand reading of the mirrored hand would get the abductions wrong: the test can tell
    wrong = KeypointAdapter(human_r, mirrored_keypoints[frame])(mirrored_keypoints)
    assert np.abs(wrong - theta_r).max() > 0.1
    right = Mapper(human_r, robot_r).map_trajectory(theta_r)
    left = Mapper(human_l, robot_l).map_trajectory(theta_l)
    np.testing.assert_allclose(left.D, right.D, rtol=0, atol=1e-12)


def test_the_importer_reads_the_left_urdf_as_the_mirror_of_the_right_one(tmp_path):
    """`handmap robots import` on the generated left URDF: side left, the same chains, points, human
    joints and signs as on the right URDF (the signs are judged against the human hand of its side)."""
    imported = {}
    for name in ("fps_hand", "fps_hand_left"):
        result = import_urdf(MODELS_DIR / name / f"{name}.urdf", name=f"imported_{name}")
        (tmp_path / name).mkdir()
        (tmp_path / name / PROFILE_FILE).write_text(result.toml(tmp_path / name))
        imported[name] = assignment(load_profile(tmp_path / name / PROFILE_FILE), {})
    right, left = imported["fps_hand"], imported["fps_hand_left"]
    assert (right.pop("side"), left.pop("side")) == ("right", "left")
    assert left == right
    assert right["joints"]["index_abd"] == ("index_abd", 1.0)  # judged by the right human hand


def test_mirroring_pairs_a_glove_with_a_robot_of_the_other_side():
    human, robot = mapping_pair("left", "human_default_left", "fps_hand", allow_mirror=True)
    assert (human.side, robot.side) == ("right", "right")
    theta = random_postures(robot, 8, seed=14)
    np.testing.assert_array_equal(feature_points(human, theta), feature_points(load_hand("human_default"), theta))


# ------------------------------------------------------------------------------ the command line


def _csv(path: Path) -> Path:
    t = np.arange(0.0, 1.0, 0.02)
    write_trajectory(path, t, joint_columns(make_motion("pinch_power", seed=1)(t), ""))
    return path


@pytest.mark.parametrize(
    ("argv", "expected"),
    [
        (["mapper", "--hand", "left", "--robot", "fps_hand"], "use --robot fps_hand_left (its mirror image)"),
        (["mapper", "--robot", "fps_hand_left"], "use --robot fps_hand (its mirror image), or --allow-mirror"),
        (["mapper", "--hand", "left", "--human", "human_default"], "use --human human_default_left"),
        (["robot", "--hand", "left", "--robot", "fps_hand"], "use --robot fps_hand_left"),
        (["glove", "--hand", "left", "--human", "human_default"], "use --human human_default_left"),
        (["serve", "--hand", "left", "--robot", "shadow_hand"], "left robot model (fps_hand_left;"),
    ],
)
def test_a_glove_and_a_robot_of_different_sides_are_refused(argv, expected, capsys):
    """Refused with the model that would match, before any node starts."""
    extra = ["--listen", endpoint(free_port())] + (["--port", str(free_port())] if argv[0] == "serve" else [])
    assert main([*argv, *extra]) == 2
    err = capsys.readouterr().err
    if "not found; looked in" in err:
        pytest.skip(f"the URDF of {argv[-1]} is not on this machine: {err}")
    assert expected in err and "Traceback" not in err, err


def test_map_refuses_a_left_recording_on_a_right_robot_unless_mirroring_is_allowed(tmp_path, capsys):
    csv = _csv(tmp_path / "recording.csv")
    out = {name: tmp_path / f"{name}.csv" for name in ("right", "left", "mirror")}
    assert main(["map", str(csv), "-o", str(out["right"])]) == 0
    assert main(["map", str(csv), "-o", str(out["left"]), "--hand", "left"]) == 0  # the left pair
    assert main(["map", str(csv), "-o", str(out["mirror"]), "--hand", "left", "--robot", "fps_hand"]) == 2
    assert "use --robot fps_hand_left (its mirror image), or --allow-mirror" in capsys.readouterr().err
    args = ["map", str(csv), "-o", str(out["mirror"]), "--hand", "left", "--robot", "fps_hand", "--allow-mirror"]
    assert main(args) == 0
    assert len(read_trajectory(out["right"])[0]) == 50
    for name in ("left", "mirror"):  # the same robot angles and D, column for column
        assert out[name].read_text() == out["right"].read_text(), name


# ------------------------------------------------------------------------------ over Zenoh


@pytest.mark.process
def test_a_left_glove_drives_the_left_robot_through_the_left_keys(tmp_path):
    """glove, mapper and robot as processes with --hand left: every command on handmap/left, nothing on
    handmap/right, the left pair in the logs, and each cycle what the right pair maps from the same angles."""
    port = free_port()
    at_mapper = ["--connect", endpoint(port), "--hand", "left"]
    everything_right = Keys(hand="right").everything
    with (
        processes(tmp_path) as start,
        session(SessionConfig(connect=(endpoint(port),))) as observer,
        recording(observer, LEFT.robot_command, LEFT.robot_state, LEFT.mapper_metrics, everything_right) as rec,
    ):
        settings = json.dumps({"warm_start": False})  # every cycle from k = 1: comparable one by one
        mapper = start(
            "mapper", "mapper", "--engaged", "--hand", "left", "--listen", endpoint(port), "--settings", settings
        )
        robot = start("robot", "robot", *at_mapper)
        assert wait_until(lambda: rec.count(LEFT.robot_state) > 10, timeout=STARTUP_S), mapper.log() + robot.log()
        assert mapper.wait_log(r"mapper: human_default_left -> fps_hand_left on handmap/left", deadline_s(STARTUP_S))
        assert "robot: simulating fps_hand_left, commands on handmap/left/robot/command" in robot.log()
        glove = start("glove", "glove", *at_mapper, "--rate", "100", "--duration", "2")
        assert glove.wait(2 + deadline_s(STARTUP_S)) == 0, glove.log()
        assert "handmap/left/glove/joints" in glove.log()
        last = int(re.findall(r"last seq (\d+)", glove.log())[-1])

        def last_cycle_in() -> bool:
            cycles = [m for m in rec.objects(LEFT.mapper_metrics) if "seq" in m]
            return bool(cycles) and cycles[-1]["seq"] == last

        assert wait_until(last_cycle_in, timeout=20), mapper.log()
        _check_cycles(rec)
        assert rec.count(LEFT.robot_command) > 0
        assert rec.count(everything_right) == 0  # nothing strayed onto the right hand's keys
        assert mapper.stop() == 0 and robot.stop() == 0
    assert "Traceback" not in mapper.log() + robot.log() + glove.log()


def _check_cycles(rec: Recorder) -> None:
    """Each mapped cycle equals the right pair's mapping of its human angles (warm start off)."""
    right = Mapper(load_hand("human_default"), load_hand("fps_hand"), MapperConfig(warm_start=False))
    cycles = [m for m in rec.objects(LEFT.mapper_metrics) if "seq" in m]
    assert len(cycles) > 20
    for m in cycles:
        expected = right.step(np.array(m["theta_h"]))
        assert m["robot_joints"] == list(JOINT_NAMES)
        assert abs(m["D"] - expected.D) < 1e-12 and abs(m["D_k1"] - expected.D_k1) < 1e-12
        np.testing.assert_array_equal(m["theta_mapped"], expected.theta_r)
        np.testing.assert_array_equal(m["k"], expected.k)


@pytest.mark.process
def test_the_demo_runs_a_left_hand(tmp_path):
    """`handmap demo --hand left`: the page is served (its scene holds the left pair) and the left
    robot follows the mapper process's commands on handmap/left; nothing goes to handmap/right."""
    zenoh = endpoint(free_port())
    args = [script("handmap"), "demo", "--hand", "left", "--port", str(free_port()), "--listen", zenoh]
    with running(args, tmp_path) as (proc, lines):
        wait_for_line(proc, lines, "dashboard at http://", deadline_s(STARTUP_S))
        everything_right = Keys(hand="right").everything
        with (
            session(SessionConfig(connect=(zenoh,))) as observer,
            recording(observer, LEFT.robot_state, everything_right) as rec,
        ):

            def followed() -> bool:
                states = rec.joints(LEFT.robot_state, max(0, rec.count(LEFT.robot_state) - 1))
                return bool(states) and states[-1].extra["command_seq"] >= 0

            assert wait_until(followed, timeout=30), "".join(lines[-30:])
            assert rec.count(everything_right) == 0
        stop_with_sigterm(proc, lines)
    assert not any("Traceback" in line for line in lines)
