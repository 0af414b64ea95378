"""LeRobot datasets of task episodes: `handmap record --format lerobot` (a real process) records what a
real robot node in a task scene and a scripted operator send over real Zenoh, and the `lerobot`
library itself reads it back (`LeRobotDataset` from a local root, its videos decoded).

The lerobot extra lives in a venv of its own, `.venv/lerobot` (the README's test command makes it:
PyPI's lerobot pulls torch, and its dependency draccus installs a top-level `tests` package that would
shadow this directory's modules), or the interpreter $HANDMAP_LEROBOT_PYTHON names: the recorder is its
`handmap`, and the reading happens in a script it runs (READ below), which hands the frames back as
an .npz file.

One session of the operator: a successful grasp (app/bench/grasp_script.py, 7 s), a failed attempt (the
hand never closes, 3 s), a third episode cut by killing the recorder (SIGKILL) in its middle. The
dataset then holds the two finished episodes, each frame the joints, targets and human angles that
were sent, the episodes' task text and outcome, and pictures of the scene that decode.
"""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
from cli_util import running, wait_for_line
from dashboard_util import body_text, dashboard_page, demo_stack, pick, pump
from deadlines import deadline_s, wait_until
from node_util import JointSender, Recorder, recording
from zenoh_util import endpoint, free_port, session

from app.bench.grasp_script import CONTROL_S
from app.bench.grasp_script import script as operator
from app.dashboard.app import DashboardConfig
from app.dashboard.server import ServerConfig
from app.glove.motions import OPEN
from app.hands.model import load_hand
from app.joints import JOINT_NAMES
from app.paths import LEROBOT_VENV_SETUP, lerobot_python
from app.recording.mcap_file import McapRecordingWriter, Topics, read_recording
from app.recording.streams import StreamRecorder
from app.robot.node import RobotNode, RobotNodeConfig
from app.robot.task import TASKS
from app.transport.keys import Keys
from app.transport.query import ask
from app.transport.session import COMMAND, SessionConfig, declare_publisher, free_tcp_port
from app.transport.wrist_pose import encode_wrist_pose

LEROBOT_PYTHON = lerobot_python() or Path(".venv/lerobot/bin/python")
pytestmark = pytest.mark.skipif(
    not LEROBOT_PYTHON.is_file(),
    reason=f"no lerobot venv at {LEROBOT_PYTHON}: {LEROBOT_VENV_SETUP} (the README's test command does)",
)
# The reader, run by the lerobot venv's Python: argv root, out.npz; it loads the dataset with LeRobotDataset
# and saves every frame's non-image features, three decoded pictures and the metadata.
READ = """
import json, sys
import numpy as np
from lerobot.datasets.lerobot_dataset import LeRobotDataset
root, out = sys.argv[1], sys.argv[2]
data = LeRobotDataset("handmap/task", root=root)
frames = data.hf_dataset.with_format("numpy")[:]
keys = [k for k in frames if k != "observation.images.scene"]
first = [int(np.flatnonzero(frames["episode_index"] == e)[0]) for e in range(data.num_episodes)]
images = np.stack([data[i]["observation.images.scene"].numpy() for i in [*first, len(data) - 1]])
meta = {"episodes": data.num_episodes, "fps": data.fps, "robot_type": data.meta.robot_type,
        "tasks": [data[i]["task"] for i in first]}
np.savez(out, images=images, meta=json.dumps(meta), **{k: np.asarray(frames[k]) for k in keys})
"""

KEYS = Keys()
EPISODES = ((7.0, None), (3.0, 0.0))  # (seconds, open_at): a grasp held 2 s; a hand that never closes


def _episode(hub, rec: Recorder, request: bytes) -> dict:
    ok, body = ask(hub, KEYS.robot_episode, request, timeout=deadline_s(5.0))
    assert ok, body
    return json.loads(body)


def _newest(rec: Recorder) -> dict:
    return rec.objects(KEYS.robot_state)[-1]


def _operate(hub, rec: Recorder, seconds: float, open_at: float | None, sent: dict[str, list]) -> None:
    """The scripted operator in real time for `seconds` [s], from the newest state's base and object;
    every posture sent goes into sent["command"] and sent["glove"]."""
    first = _newest(rec)
    start, orientation = np.array(first["wrist_pose"][:3]), np.array(first["wrist_pose"][3:])
    centre = np.array(first["object_pose"][:3])
    wrists = declare_publisher(hub, KEYS.robot_wrist, COMMAND)
    commands = JointSender(hub, KEYS.robot_command)
    gloves = JointSender(hub, KEYS.glove_joints)
    t0 = time.perf_counter()
    seq = sent["seq"]
    while (t := time.perf_counter() - t0) < seconds:
        wrist, posture = operator(t, start, centre, open_at)
        wrists.put(encode_wrist_pose(wrist, orientation, seq))
        commands.send(posture, seq)
        gloves.send(posture, seq)
        sent["posture"].append(posture.astype(np.float32))
        seq += 1
        time.sleep(CONTROL_S)
    sent["seq"] = seq
    wrists.undeclare()


@pytest.fixture(scope="module")
def dataset(tmp_path_factory) -> Iterator[tuple[Path, dict, Path]]:
    """(the dataset's root, what was sent, an MCAP recording of the whole session) after the session above."""
    tmp = tmp_path_factory.mktemp("dataset")
    root, mcap = tmp / "grasps", tmp / "session.mcap"
    port = free_port()
    sent: dict = {"seq": 0, "posture": [OPEN.astype(np.float32)]}
    with (
        session(SessionConfig(listen=(endpoint(port),))) as hub,
        recording(hub, KEYS.robot_state) as rec,
        RobotNode(RobotNodeConfig(task="cube"), session=SessionConfig(connect=(endpoint(port),))),
    ):
        streams = StreamRecorder(hub, KEYS, JOINT_NAMES, mcap.open("xb")).start()
        assert wait_until(lambda: rec.count(KEYS.robot_state) > 5, timeout=deadline_s(20))
        handmap = str(LEROBOT_PYTHON.parent / "handmap")
        argv = [handmap, "record", "--format", "lerobot", "-o", str(root), "--connect", endpoint(port)]
        with running(argv, cwd=tmp) as (proc, lines):
            wait_for_line(proc, lines, "episodes that start from now on are kept", timeout=deadline_s(120))
            for n, (seconds, open_at) in enumerate(EPISODES):
                _episode(hub, rec, b'{"reset": true, "seed": %d}' % (n + 3))
                assert wait_until(lambda n=n: _newest(rec)["episode"] == n + 1, timeout=deadline_s(5))
                _episode(hub, rec, b'{"start": true}')
                _operate(hub, rec, seconds, open_at, sent)
                _episode(hub, rec, b'{"stop": true}')
                wait_for_line(proc, lines, f"episode {n + 1} saved", timeout=deadline_s(60))
            _episode(hub, rec, b'{"reset": true}')
            _episode(hub, rec, b'{"start": true}')
            _operate(hub, rec, 1.0, None, sent)
            proc.send_signal(signal.SIGKILL)  # in the middle of the third episode
            proc.wait(deadline_s(10))
        _operate(hub, rec, 1.0, None, sent)
        streams.stop()  # the third episode still running
    yield root, sent, mcap


def _read(root: Path, tmp: Path) -> dict:
    """What LeRobotDataset reads from root (READ, in the lerobot venv): the frames' arrays, `images`
    (episodes + 1, 3, h, w: each episode's first picture, then the last) and `meta`."""
    out = tmp / "read.npz"
    run = subprocess.run([str(LEROBOT_PYTHON), "-c", READ, str(root), str(out)], capture_output=True, text=True,
                         timeout=deadline_s(120), cwd=tmp)  # fmt: skip
    assert run.returncode == 0, run.stderr[-3000:]
    with np.load(out) as npz:
        read = {k: npz[k] for k in npz.files}
    read["meta"] = json.loads(str(read["meta"]))
    return read


@pytest.fixture(scope="module")
def read(dataset, tmp_path_factory) -> dict:
    return _read(dataset[0], tmp_path_factory.mktemp("read"))


@pytest.mark.process
def test_the_recorded_dataset_loads_with_lerobot_and_holds_the_finished_episodes(dataset, read) -> None:
    sent, meta, episode = dataset[1], read["meta"], read["episode_index"]
    assert meta["episodes"] == len(EPISODES)  # the killed recorder's third episode is not there
    assert meta["fps"] == 30 and meta["robot_type"] == "fps_hand"
    assert meta["tasks"] == [TASKS["cube"].text] * len(EPISODES)
    for n, (seconds, _) in enumerate(EPISODES):
        mine = np.flatnonzero(episode == n)
        assert abs(len(mine) - 30 * seconds) < 0.25 * 30 * seconds, (n, len(mine))  # 30 frames a second
        done, success = read["next.done"][mine].ravel(), read["next.success"][mine].ravel()
        assert done[-1] and not done[:-1].any()  # the last frame ends the episode
        assert bool(success[-1]) == (n == 0)  # the grasp succeeded, the hand that never closed did not
    _assert_frames_are_postures_sent(read, sent)
    held = read["observation.fingertip_forces"][np.flatnonzero(episode == 0)[-30:]]  # the grasp's last second
    assert held[:, 1:].min() > 0.05  # the four fingertips on the cube
    lifted = read["observation.environment_state"][np.flatnonzero(episode == 0)[-1], 2]
    assert lifted > 0.075 + TASKS["cube"].lift_m  # the object's height [m]: up in the hand


def _assert_frames_are_postures_sent(read: dict, sent: dict) -> None:
    """Every frame's action and human angles are a posture the operator sent (or the initial pose a reset
    puts the target on until the next command arrives)."""
    n_joints = len(JOINT_NAMES)
    postures = np.stack([*sent["posture"], np.zeros(n_joints, dtype=np.float32)])  # (m, 20)
    lo, hi = load_hand("fps_hand").limits.T.astype(np.float32)
    sampled = {  # the targets are the commands sent, clipped into the robot's joint limits (robot/state's `target`)
        "action": (read["action"][:, :n_joints], np.clip(postures, lo, hi)),
        "observation.human_joints": (read["observation.human_joints"], postures),
    }
    for name, (values, sent_values) in sampled.items():
        gap = np.abs(values[:, None, :] - sent_values[None, :, :]).max(axis=2).min(axis=1)  # (frames,)
        assert gap.max() < 1e-6, f"{name}: a frame that is no posture sent ({gap.max():.2g} rad off)"


@pytest.mark.process
def test_an_mcap_recording_of_the_session_converts_to_the_same_episodes(dataset, read, tmp_path) -> None:
    """`handmap recording lerobot` on the MCAP file recorded beside the live recorder: the same two
    episodes (the third, running when the recording ended, is not kept either), the same task texts and
    outcomes, 30 frames a second (no fewer than live), each frame a posture sent, pictures that decode."""
    _, sent, mcap = dataset
    out = tmp_path / "from-mcap"
    handmap = str(LEROBOT_PYTHON.parent / "handmap")
    run = subprocess.run([handmap, "recording", "lerobot", str(mcap), "-o", str(out)], capture_output=True,
                         text=True, timeout=deadline_s(300), cwd=tmp_path)  # fmt: skip
    assert run.returncode == 0, run.stderr[-3000:]
    assert f"the dataset {out} holds 2 episodes" in run.stdout, run.stdout
    converted = _read(out, tmp_path)
    assert converted["meta"] == {**read["meta"], "robot_type": "fps_hand"}
    states = read_recording(mcap).task_states
    for n in range(len(EPISODES)):  # offline the converter drops no frame of its own (a loaded live recorder does)
        running = [t for t, obj in states if obj["episode"] == n + 1 and obj["episode_running"]]
        live, offline = (np.flatnonzero(r["episode_index"] == n) for r in (read, converted))
        at_30_hz = 30 * (running[-1] - running[0]) / 1e9 + 1  # its first running state to its last, and the stop
        counts = (n, len(live), len(offline), at_30_hz)  # fewer only where the states themselves paused (> STALE_S)
        assert len(live) <= len(offline) + 1 <= at_30_hz + 2 and len(offline) >= 0.95 * at_30_hz, counts  # +1: phase
        assert bool(converted["next.success"][offline[-1]]) == bool(read["next.success"][live[-1]]) == (n == 0)
        assert converted["next.done"][offline[-1]] and not converted["next.done"][offline[:-1]].any()
    _assert_frames_are_postures_sent(converted, sent)
    assert converted["images"].shape == read["images"].shape and converted["images"].std() > 0.05


@pytest.mark.process
def test_the_scene_pictures_decode_and_show_the_object(read) -> None:
    """Each episode's first picture (the hand above the cube on the table) and the very last one (the
    open hand lying on it: the cube mostly hidden), decoded by LeRobotDataset: (3, h, w) in [0, 1]."""
    *firsts, last = read["images"]
    for image in [*firsts, last]:
        assert image.shape == (3, 240, 320) and image.std() > 0.05
    for image in firsts:
        red = (image[0] > 0.55) & (image[1] < 0.45) & (image[2] < 0.4)
        assert red.sum() > 300, int(red.sum())  # the cube, in view
    assert np.abs(last - firsts[-1]).mean() > 0.005  # the hand came down: another picture


@pytest.mark.process
@pytest.mark.browser
def test_the_dashboards_record_button_writes_the_episodes_its_task_folder_starts_and_stops(browser, tmp_path) -> None:
    """As an operator does it in `handmap demo --task cube`: Record tab, file format LeRobot, Record; once
    the status panel says the recorder is recording, the Task folder's start and stop; Stop and save.
    The folder in the recordings directory is a LeRobot dataset of that one episode (LeRobotDataset
    reads it back), and an episode started before the recording was ready is not in it."""
    recordings = tmp_path / "recordings"
    config = DashboardConfig(server=ServerConfig(port=free_tcp_port()), recordings=recordings)
    with demo_stack(config, robot=RobotNodeConfig(task="cube")) as stack, dashboard_page(stack, browser) as client:
        page, hand = client.page, stack.dashboard.hands[0]
        stack.glove.resume()
        assert pump(page, lambda: hand.task is not None and "episode 0 (seed 0): not running" in body_text(page))
        page.get_by_role("tab", name="Record").click()
        pick(page, "file format", "LeRobot")
        page.get_by_role("button", name="Record", exact=True).click()
        assert pump(page, lambda: "the recorder is starting" in body_text(page)), body_text(page)[-800:]
        assert pump(page, lambda: "(0 episodes, recording, 0 frames)" in body_text(page), timeout=deadline_s(120)), (
            hand.recorder.status()
        )
        page.get_by_role("button", name="start", exact=True).click()
        assert pump(page, lambda: "episode 0 (seed 0): running" in body_text(page)), body_text(page)[-800:]
        pump(page, lambda: False, timeout=2.0)  # two seconds of the episode
        page.get_by_role("button", name="stop", exact=True).click()
        assert pump(page, lambda: hand.recorder.status().rows == 1, timeout=deadline_s(60)), hand.recorder.status()
        page.get_by_role("button", name="Stop and save").click()
        assert pump(page, lambda: "saved 1 episode (finished" in body_text(page), timeout=deadline_s(60)), body_text(
            page
        )[-800:]
    (root,) = (p for p in recordings.iterdir() if p.is_dir())
    read = _read(root, tmp_path)
    assert read["meta"]["episodes"] == 1 and read["meta"]["tasks"] == [TASKS["cube"].text]
    assert 30 <= len(read["episode_index"]) <= 30 * 4  # about two seconds at 30 frames a second
    assert read["next.done"].ravel()[-1] and read["images"].shape[1:] == (3, 240, 320)


@pytest.mark.process
def test_converting_a_recording_without_a_task_says_what_to_record(tmp_path) -> None:
    path = tmp_path / "plain.mcap"
    writer = McapRecordingWriter(path.open("xb"), KEYS, JOINT_NAMES, Topics.of(KEYS))
    writer.joint_state(Topics.of(KEYS).glove, JOINT_NAMES, np.zeros(len(JOINT_NAMES)), time.time(), 0, time.time_ns())
    writer.close()
    handmap = str(LEROBOT_PYTHON.parent / "handmap")
    run = subprocess.run([handmap, "recording", "lerobot", str(path)], capture_output=True, text=True,
                         timeout=deadline_s(120), cwd=tmp_path)  # fmt: skip
    assert run.returncode != 0 and "no task states" in run.stderr and "--task cube" in run.stderr, run.stderr
    assert "Traceback" not in run.stderr and not (tmp_path / "plain-lerobot").exists()


@pytest.mark.process
def test_lerobots_own_trainer_trains_a_policy_on_the_dataset_unchanged(dataset, tmp_path) -> None:
    """`lerobot-train` (LeRobot's training script, the lerobot venv's) takes the recorded dataset as it is:
    ACT on the scene's camera, the state and the action, three steps on the CPU, offline (no hub, no
    pretrained backbone to download), a finite loss each step and the trained policy saved."""
    out = tmp_path / "train"
    argv = [str(LEROBOT_PYTHON.parent / "lerobot-train"), "--dataset.repo_id=handmap/task",
            f"--dataset.root={dataset[0]}", "--policy.type=act", "--policy.device=cpu", "--policy.push_to_hub=false",
            "--policy.pretrained_backbone_weights=null", "--steps=3", "--batch_size=2", "--save_freq=3",
            "--log_freq=1", "--num_workers=0", "--wandb.enable=false", f"--output_dir={out}"]  # fmt: skip
    run = subprocess.run(argv, capture_output=True, text=True, timeout=deadline_s(600), cwd=tmp_path,
                         env={**os.environ, "HF_HUB_OFFLINE": "1"})  # fmt: skip
    log = run.stdout + run.stderr
    assert run.returncode == 0, log[-3000:]
    assert f"dataset.num_episodes={len(EPISODES)}" in log, log[-3000:]
    losses = [float(m) for m in re.findall(r"step:\d+ .*?loss:([0-9.eE+-]+)", log)]
    assert len(losses) == 3 and all(np.isfinite(losses)), losses
    assert list(out.glob("checkpoints/*/pretrained_model/model.safetensors")), sorted(p.name for p in out.rglob("*"))
