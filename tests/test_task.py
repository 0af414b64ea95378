"""The grasping task scene (app/robot/task.py) in real MuJoCo: a scripted operator picks up the cube
and holds it, and fails when it opens early; reset draws the object's pose from its seed; every
task's object rests on the table under a hand that clears it; the scene is a robot driver.

The scripted operator is app/bench/grasp_script.py's; the hand's joints are held to the robot node's
velocity limit (6 rad/s).
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
import time

import mujoco
import numpy as np
import pytest
from deadlines import wait_until
from node_util import KEYS, robot_setup, states

from app.bench.grasp_script import CONTROL_S, script
from app.errors import ConfigError, InputError
from app.glove.motions import make_motion
from app.hands.kinematics import feature_points
from app.hands.model import load_hand
from app.joints import FINGERS
from app.robot.episodes import Episodes
from app.robot.node import ROBOT_MAX_VELOCITY
from app.robot.task import BASE_MAX_SPEED, BASE_MAX_TURN, SPOT_JITTER_M, TABLE_TOP_M, TASKS, YAW_JITTER_RAD, TaskScene
from app.transport.codec import DecodeError, Reject
from app.transport.query import ask
from app.transport.session import COMMAND, declare_publisher
from app.transport.wrist_pose import decode_wrist_pose, encode_wrist_pose
from tests.test_chain import _profile


def _operate(scene: TaskScene, seconds: float, open_at: float | None = None) -> list[np.ndarray]:
    """Run the scripted grasp in the scene for `seconds` [s] from the episode's start, as fast as it
    computes. Returns the (5,) fingertip forces [N] of every cycle."""
    start, orientation = scene.default_wrist
    centre = scene.object_pose()[0]
    forces = []
    for i in range(round(seconds / CONTROL_S)):
        wrist, posture = script(i * CONTROL_S, start, centre, open_at)
        scene.set_wrist(wrist, orientation)
        assert scene.set_target(posture)
        scene.advance(CONTROL_S)
        forces.append(scene.fingertip_forces())
    return forces


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_a_scripted_operator_picks_up_the_cube_and_holds_it(seed: int) -> None:
    scene = TaskScene("fps_hand", "cube", seed=seed, max_velocity=ROBOT_MAX_VELOCITY)
    forces = _operate(scene, 7.0)
    status = scene.status()
    assert status.succeeded and scene.success()
    assert status.lifted > TASKS["cube"].lift_m and status.touching_hand and not status.touching_table
    assert status.held >= TASKS["cube"].hold_s
    held = np.array(forces[-50:])  # the last second: the cube in the hand
    fingers = held[:, [FINGERS.index(f) for f in ("index", "middle", "ring", "little")]]
    assert fingers.min() > 0.05  # all four fingertips press on the cube all along (POWER's thumb lies over them)
    assert np.all(np.isfinite(held)) and held.max() < 50.0  # a grip, not a solver blow-up


def test_an_operator_who_opens_the_hand_early_drops_the_cube_and_fails() -> None:
    scene = TaskScene("fps_hand", "cube", seed=0, max_velocity=ROBOT_MAX_VELOCITY)
    _operate(scene, 8.0, open_at=5.0)  # lifted at about 4 s, opened 1 s later: before the 2 s hold
    status = scene.status()
    assert not status.succeeded
    assert status.held == 0.0 and status.lifted < 0.01 and status.touching_table and not status.touching_hand
    assert not np.any(scene.fingertip_forces() > 0.05)


def test_the_success_rule_needs_the_object_held_not_just_lifted() -> None:
    """The rule's parts, each on its own: the cube resting on the table never succeeds however long."""
    scene = TaskScene("fps_hand", "cube", seed=0)
    scene.advance(3.0)
    status = scene.status()
    assert status.touching_table and not status.touching_hand and not status.succeeded
    assert abs(status.lifted) < 1e-3 and status.held == 0.0 and status.time == pytest.approx(3.0)


def test_reset_draws_the_objects_pose_from_its_seed_and_starts_a_new_episode() -> None:
    scene = TaskScene("fps_hand", "cube", seed=3, max_velocity=ROBOT_MAX_VELOCITY)
    first = [a.copy() for a in scene.object_pose()]
    _operate(scene, 7.0)
    assert scene.success()
    clock = scene.time
    scene.reset(3)
    np.testing.assert_allclose(scene.object_pose()[0], first[0], atol=1e-12)
    np.testing.assert_allclose(scene.object_pose()[1], first[1], atol=1e-12)
    assert not scene.success() and scene.status().time == 0.0 and scene.time == clock  # the clock runs on
    np.testing.assert_allclose(scene.wrist()[0], scene.default_wrist[0])
    np.testing.assert_allclose(scene.state().position, scene.state().target, atol=1e-9)
    poses = []
    for seed in range(8):
        scene.reset(seed)
        position, quaternion = scene.object_pose()
        yaw = 2 * math.atan2(quaternion[3], quaternion[0])
        assert np.all(np.abs(position[:2] - [0.07, 0.0]) <= SPOT_JITTER_M) and abs(yaw) <= YAW_JITTER_RAD
        poses.append(position[:2])
    assert len({tuple(np.round(p, 6)) for p in poses}) == 8  # eight seeds, eight places


@pytest.mark.parametrize("task", list(TASKS))
@pytest.mark.parametrize("robot", ["fps_hand", "shadow_hand", "allegro_hand", "leap_hand"])
def test_every_task_object_rests_on_the_table_below_a_hand_that_clears_it(robot: str, task: str) -> None:
    if robot != "fps_hand":
        _profile(robot)  # skips when the URDF is not on this machine
    scene = TaskScene(robot, task, seed=0)
    scene.advance(1.0)
    status = scene.status()
    assert status.touching_table and not status.touching_hand
    assert abs(status.lifted) < 1e-3
    assert scene.object_pose()[0][2] == pytest.approx(TABLE_TOP_M + TASKS[task].rest_height, abs=1e-3)
    assert not np.any(scene.fingertip_forces())
    np.testing.assert_allclose(scene.wrist()[0], scene.default_wrist[0])  # the hand hangs on its base
    report = scene.report()
    assert report["task"] == task and report["task_succeeded"] is False and len(report["fingertip_forces"]) == 5
    assert len(report["object_pose"]) == len(report["wrist_pose"]) == len(report["palm_pose"]) == 7


def test_the_demos_motion_at_the_start_pose_leaves_the_cube_where_it_rests() -> None:
    """Before the operator brings the hand down, its fingers may do anything: the demo's own pinch and
    power grasps (fps_hand, k = 1, 8 s in the simulation) never touch the cube (they pushed it 21 mm,
    pressing 8.7 N, while the start pose cleared only the open hand)."""
    human = load_hand("human_default")
    motion = make_motion("pinch_power", seed=0, limits=human.limits)
    scene = TaskScene("fps_hand", "cube", seed=0)
    rest = scene.object_pose()[0].copy()
    for t in np.arange(0.0, 8.0, 0.01):
        assert scene.set_target(motion(np.array([t]))[0])
        scene.advance(0.01)
        assert not np.any(scene.fingertip_forces()), t
    np.testing.assert_allclose(scene.object_pose()[0][:2], rest[:2], atol=1e-5)  # not pushed (it settles 0.1 mm)


@pytest.mark.parametrize("robot", ["fps_hand", "shadow_hand", "allegro_hand", "leap_hand"])
def test_no_posture_of_the_fingers_reaches_the_object_from_the_start_pose(robot: str) -> None:
    """Postures drawn across every finger joint's range (another seed than the scene's own placement),
    posed kinematically at the start pose: no hand geom is in contact with the object."""
    if robot != "fps_hand":
        _profile(robot)  # skips when the URDF is not on this machine
    scene = TaskScene(robot, "cube", seed=0)
    m, d = scene.model, scene.data
    obj = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "task_object")
    hinges = [j for j in range(m.njnt) if m.jnt_limited[j] and m.jnt_type[j] == int(mujoco.mjtJoint.mjJNT_HINGE)]
    lo, hi = m.jnt_range[hinges].T
    for posture in np.random.default_rng(7).uniform(lo, hi, (300, len(hinges))):
        d.qpos[:] = m.qpos0
        d.qpos[m.jnt_qposadr[hinges]] = posture
        mujoco.mj_forward(m, d)
        touching = [i for i in range(d.ncon) if obj in (d.contact[i].geom1, d.contact[i].geom2)
                    and {d.contact[i].geom1, d.contact[i].geom2} - {obj, *_world_geoms(m)}]  # fmt: skip
        assert not touching, posture


def _world_geoms(m) -> set[int]:
    return {mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, g) for g in ("task_table", "task_floor")}


def test_bad_wrist_poses_and_unknown_tasks_are_refused_with_what_would_work() -> None:
    scene = TaskScene("fps_hand", "cube")
    before = scene.wrist()
    for position, quaternion in [([0, 0, math.nan], [1, 0, 0, 0]), ([0, 0], [1, 0, 0, 0]), ([0, 0, 0.2], [0, 0, 0, 0])]:
        with pytest.raises(InputError, match="wrist pose"):
            scene.set_wrist(np.array(position, dtype=float), np.array(quaternion, dtype=float))
    np.testing.assert_array_equal(scene.wrist()[0], before[0])
    with pytest.raises(ConfigError, match="known tasks: cube, cylinder, sphere, pinch"):
        TaskScene("fps_hand", "mug")


def test_the_robot_node_runs_the_task_from_wrist_poses_and_commands_over_zenoh() -> None:
    """The same operator in real time over real Zenoh: wrist poses on robot/wrist, commands on
    robot/command; robot/state reports the grasp, the forces and the success. A malformed pose and one
    with a zero quaternion in between are counted and never move the base."""
    with robot_setup(task="cube") as (node, sender, rec):
        first = states(rec, rec.count(KEYS.robot_state) - 1)[0].extra
        start, orientation = np.array(first["wrist_pose"][:3]), np.array(first["wrist_pose"][3:])
        centre = np.array(first["object_pose"][:3])
        wrists = declare_publisher(sender.session, KEYS.robot_wrist, COMMAND)
        t0 = time.perf_counter()
        seq = 0
        while (t := time.perf_counter() - t0) < 7.0:
            wrist, posture = script(t, start, centre, None)
            wrists.put(encode_wrist_pose(wrist, orientation, seq))
            sender.send(posture, seq)
            if seq == 100:  # in the middle of the reach
                wrists.put(b'{"stamp": 1, "seq": 1, "position": [0, 0], "orientation": [1, 0, 0, 0]}')
                wrists.put(encode_wrist_pose([0.0, 0.0, 0.3], [0.0, 0.0, 0.0, 0.0], seq))
            seq += 1
            time.sleep(CONTROL_S)
        assert wait_until(lambda: states(rec, rec.count(KEYS.robot_state) - 1)[0].extra["task_succeeded"], 10)
        last = states(rec, rec.count(KEYS.robot_state) - 1)[0].extra
        counters = node.counters()["wrist_poses"]
    assert last["task"] == "cube" and last["task_lifted"] > TASKS["cube"].lift_m
    assert min(last["fingertip_forces"][1:]) > 0.05
    assert counters["rejected"] == 2 and counters["received"] >= 300


@pytest.mark.parametrize(
    ("payload", "reason"),
    [
        (b'{"stamp": 1.0, "seq": 0, "position": [0, 0, 0.2]}', Reject.MISSING_FIELD),
        (b'{"stamp": 1.0, "seq": 0, "position": [0, 0], "orientation": [1, 0, 0, 0]}', Reject.WRONG_LENGTH),
        (b'{"stamp": 1.0, "seq": 0, "position": [0, "0", 0], "orientation": [1, 0, 0, 0]}', Reject.BAD_TYPE),
        (b'{"stamp": 1.0, "seq": -1, "position": [0, 0, 0], "orientation": [1, 0, 0, 0]}', Reject.BAD_TYPE),
        (b'{"stamp": 1.0, "seq": 0, "position": [0, 0, 1e999], "orientation": [1, 0, 0, 0]}', Reject.NOT_FINITE),
        (b'{"stamp": 1.0, "seq": 0, "position": [0, 0, 0], "orientation": [0, 0, 0, 1e-9]}', Reject.BAD_TYPE),
        (
            b'{"stamp": 1.0, "seq": 0, "position": [0, 0, 0], "orientation": [1, 0, 0, 0], "episode": -1}',
            Reject.BAD_TYPE,
        ),
        (
            b'{"stamp": 1.0, "seq": 0, "position": [0, 0, 0], "orientation": [1, 0, 0, 0], "episode": 1.5}',
            Reject.BAD_TYPE,
        ),
        (b"[1, 2, 3]", Reject.NOT_OBJECT),
    ],
)
def test_a_wrist_pose_message_is_read_strictly(payload: bytes, reason: Reject) -> None:
    with pytest.raises(DecodeError) as e:
        decode_wrist_pose(payload)
    assert e.value.reason is reason


def test_a_wrist_pose_message_round_trips_with_its_quaternion_normalized() -> None:
    pose = decode_wrist_pose(encode_wrist_pose([0.1, -0.2, 0.3], [0.0, 2.0, 0.0, 0.0], seq=7, stamp=12.5))
    np.testing.assert_array_equal(pose.position, [0.1, -0.2, 0.3])
    np.testing.assert_array_equal(pose.orientation, [0.0, 1.0, 0.0, 0.0])
    assert (pose.seq, pose.stamp, pose.episode) == (7, 12.5, None)
    assert decode_wrist_pose(encode_wrist_pose([0.0, 0.0, 0.2], [1.0, 0.0, 0.0, 0.0], seq=0, episode=4)).episode == 4


def test_a_wrist_pose_made_for_another_episode_is_dropped_and_counted() -> None:
    """A pose in flight when the episode was reset (made for episode 0, arriving in episode 1) never moves
    the base away from its reset pose; one for the running episode, and one for any episode, do."""
    with robot_setup(task="cube") as (node, sender, _):
        wrists = declare_publisher(sender.session, KEYS.robot_wrist, COMMAND)
        assert ask(sender.session, KEYS.robot_episode, b'{"reset": true}', timeout=5.0)[0]
        scene = node.episodes.scene
        start = scene.default_wrist
        wrists.put(encode_wrist_pose(start[0] + (0.05, 0.0, 0.0), start[1], seq=0, episode=0))
        assert wait_until(lambda: node.counters()["wrist_poses_of_other_episodes"] == 1, 10)
        np.testing.assert_array_equal(scene.wrist()[0], start[0])
        wrists.put(encode_wrist_pose(start[0] + (0.0, 0.05, 0.0), start[1], seq=1, episode=1))
        assert wait_until(lambda: np.allclose(scene.wrist()[0], start[0] + (0.0, 0.05, 0.0)), 10)
        wrists.put(encode_wrist_pose(start[0] + (0.0, 0.0, 0.05), start[1], seq=2))
        assert wait_until(lambda: np.allclose(scene.wrist()[0], start[0] + (0.0, 0.0, 0.05)), 10)
        assert node.counters()["wrist_poses_of_other_episodes"] == 1


def test_the_palm_pose_places_the_dh_kinematics_on_the_simulated_links() -> None:
    """The palm frame the state reports, with the engine's own kinematics of the measured joints, puts
    every DIP joint centre (p4) where MuJoCo has that finger's distal link, to 0.1 mm (measured: 16 um), as
    the dashboard draws it."""
    scene = TaskScene("fps_hand", "cube", seed=0, max_velocity=ROBOT_MAX_VELOCITY)
    _operate(scene, 3.0)  # the hand closed on the cube, the base moved and turned by nothing
    position, quaternion = scene.palm_pose()
    R = np.empty(9)
    mujoco.mju_quat2Mat(R, quaternion)
    points = feature_points(load_hand("fps_hand"), scene.state().position)  # (26, 3) in the palm frame
    for f, finger in enumerate(FINGERS):
        dip = position + R.reshape(3, 3) @ points[4 + 5 * f]
        np.testing.assert_allclose(dip, scene.data.body(f"{finger}_distal").xpos, atol=1e-4)  # 0.1 mm


def test_episodes_are_reset_started_stopped_and_marked_with_the_rule_as_the_default_outcome() -> None:
    scene = TaskScene("fps_hand", "cube", seed=0, max_velocity=ROBOT_MAX_VELOCITY)
    episodes = Episodes(scene)
    assert episodes.report() == {"episode": 0, "episode_seed": 0, "episode_running": False,
                                 "episode_outcome": "failure", "episode_marked": False}  # fmt: skip
    episodes.start()
    _operate(scene, 7.0)
    assert episodes.outcome() == "success"  # the rule was met while it ran
    episodes.stop()
    episodes.set_mark("failure")  # the operator overrules it (say the grasp crushed the object)
    assert episodes.report()["episode_outcome"] == "failure" and episodes.report()["episode_marked"]
    episodes.reset()
    assert episodes.report() == {"episode": 1, "episode_seed": 1, "episode_running": False,
                                 "episode_outcome": "failure", "episode_marked": False}  # fmt: skip
    reference = TaskScene("fps_hand", "cube", seed=1)
    np.testing.assert_allclose(scene.object_pose()[0], reference.object_pose()[0], atol=1e-12)
    episodes.start()
    episodes.set_mark("success")  # marked while it runs: the rule has not been met
    episodes.stop()
    assert episodes.outcome() == "success"


@pytest.mark.parametrize(
    ("request_", "error"),
    [
        (b'{"reset": true, "start": true}', "does one of reset, start, stop, outcome"),
        (b'{"restart": true}', "does one of"),
        (b"{}", "got nothing"),
        (b'{"reset": true, "seed": -1}', "seed: expected an integer 0 .."),
        (b'{"reset": true, "seed": 1.5}', "seed: expected an integer"),
        (b'{"start": true, "seed": 3}', "seed: goes with reset only"),
        (b'{"stop": true}', "is not running; start it first"),
        (b'{"outcome": "great"}', "outcome: expected one of success, failure or null"),
        (b'{"start": 1}', "start: expected true"),
        (b"not json", "malformed_json"),
    ],
)
def test_a_bad_episode_request_gets_an_error_naming_what_works_and_changes_nothing(request_: bytes, error: str) -> None:
    episodes = Episodes(TaskScene("fps_hand", "cube", seed=0))
    before = episodes.report()
    ok, body = episodes.answer(request_)
    assert not ok and error in json.loads(body)["error"]
    assert episodes.report() == before


def test_the_robot_node_serves_episodes_over_zenoh_and_reports_them_in_its_state() -> None:
    with robot_setup(task="cube") as (_, sender, rec):
        ok, body = ask(sender.session, KEYS.robot_episode, b'{"reset": true, "seed": 5}', timeout=5.0)
        assert ok and json.loads(body) == {"task": "cube", "episode": 1, "episode_seed": 5, "episode_running": False,
                                           "episode_outcome": "failure", "episode_marked": False}  # fmt: skip
        assert ask(sender.session, KEYS.robot_episode, b'{"start": true}', timeout=5.0)[0]
        ok, body = ask(sender.session, KEYS.robot_episode, b'{"start": true}', timeout=5.0)
        assert not ok and "running already" in json.loads(body)["error"]

        def running() -> bool:
            extra = states(rec, rec.count(KEYS.robot_state) - 1)[0].extra
            return extra["episode"] == 1 and extra["episode_running"] is True

        assert wait_until(running, 10)
        extra = states(rec, rec.count(KEYS.robot_state) - 1)[0].extra
    reference = TaskScene("fps_hand", "cube", seed=5)
    np.testing.assert_allclose(extra["object_pose"][:2], reference.object_pose()[0][:2], atol=1e-4)
    assert extra["episode_seed"] == 5 and extra["task_time"] < 10.0


def test_a_replica_shown_a_states_poses_puts_every_body_where_the_simulation_has_it() -> None:
    """What a recorder on another machine does with robot/state: the joints, the object's and the
    palm's pose put a second scene's bodies where the simulated ones are (to a few um)."""
    scene = TaskScene("fps_hand", "cube", seed=2, max_velocity=ROBOT_MAX_VELOCITY)
    replica = TaskScene("fps_hand", "cube", seed=0)
    _operate(scene, 5.0)  # the cube in the air, in the hand
    report = scene.report()
    replica.show(scene.state().position, np.array(report["object_pose"]), np.array(report["palm_pose"]))
    bodies = scene.model.body_mocapid < 0  # all but the base's mocap body (the commanded pose: not drawn)
    np.testing.assert_allclose(replica.data.xpos[bodies], scene.data.xpos[bodies], atol=1e-5)
    with pytest.raises(InputError, match="show: joints"):
        replica.show(np.zeros(3), np.array(report["object_pose"]), np.array(report["palm_pose"]))


_RENDER = """
import numpy as np
from app.robot.sim import SimError
from app.robot.task import TaskScene
scene = TaskScene("fps_hand", "cube", seed=0)
try:
    image = scene.render(96, 64)
except SimError as e:
    print("NO_GL", e)
    raise SystemExit(0)
red = (image[..., 0] > 150) & (image[..., 1] < 110) & (image[..., 2] < 90)  # the cube's colour, lit
assert image.shape == (64, 96, 3) and image.std() > 5, image.shape
assert red.sum() > 20, red.sum()
print("OK")
"""


@pytest.mark.process
def test_the_scenes_camera_sees_the_object_on_the_table() -> None:
    env = dict(os.environ, MUJOCO_GL="egl")
    result = subprocess.run([sys.executable, "-c", _RENDER], env=env, capture_output=True, text=True, timeout=60)
    assert result.returncode == 0, result.stderr
    if result.stdout.startswith("NO_GL"):
        pytest.skip(f"no EGL here: {result.stdout.strip()}")
    assert result.stdout.strip() == "OK"


def test_the_base_travels_to_a_far_pose_within_its_speed_limits_and_the_hand_follows() -> None:
    """A pose 0.6 m away, turned by 120 degrees (as a pause in the stream or a jump of the gizmo would
    send it): the base covers BASE_MAX_SPEED t and BASE_MAX_TURN t, no more (closed form), then arrives;
    the palm, pulled by the weld, never moves much faster than the base."""
    scene = TaskScene("fps_hand", "cube", seed=0, max_velocity=ROBOT_MAX_VELOCITY)
    start_p, start_q = (a.copy() for a in scene.default_wrist)
    goal_p = start_p + np.array([0.0, 0.6, 0.0])
    turn = np.array([0.0, 0.0, 2 * math.pi / 3])  # 120 deg about the base's own z
    goal_q = start_q.copy()
    mujoco.mju_quatIntegrate(goal_q, turn, 1.0)
    scene.set_wrist(goal_p, goal_q)
    np.testing.assert_allclose(scene.wrist()[0], goal_p)  # the command, at once
    palm, speeds = scene.palm_pose()[0].copy(), []
    for _ in range(50):  # 0.5 s
        scene.advance(0.01)
        now = scene.palm_pose()[0].copy()
        speeds.append(np.linalg.norm(now - palm) / 0.01)
        palm = now
    position, quaternion = scene.base()
    assert np.linalg.norm(position - start_p) == pytest.approx(BASE_MAX_SPEED * 0.5, abs=1e-9)
    left = np.empty(3)
    mujoco.mju_subQuat(left, goal_q, quaternion)
    assert np.linalg.norm(left) == pytest.approx(2 * math.pi / 3 - BASE_MAX_TURN * 0.5, abs=1e-6)
    assert max(speeds) < 1.2 * BASE_MAX_SPEED
    scene.advance(1.5)
    np.testing.assert_allclose(scene.base()[0], goal_p, atol=1e-9)
    np.testing.assert_allclose(np.abs(scene.base()[1] @ goal_q), 1.0, atol=1e-9)
    scene.reset(0)
    np.testing.assert_allclose(scene.wrist()[0], start_p)  # a new episode: commanded back at the start
    np.testing.assert_allclose(scene.base()[0], start_p)
