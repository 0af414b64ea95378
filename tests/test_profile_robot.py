"""A URDF robot (a robot profile) on the network: the mapper commands it and reads its state by the
robot's own joint names, in its command order, always inside the URDF limits (mimic joints included).

Shadow and Allegro are skipped (saying so) where their URDFs are not on this machine.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest
from conftest import random_postures
from deadlines import COLD_START_S, wait_until
from node_util import KEYS, SETTLED, JointSender, mapper_setup, prime, processes, recording
from zenoh_util import endpoint, free_port, session

from app.hands.model import HandModel
from app.joints import JOINT_NAMES
from app.mapping.mapper import Mapper, MapperConfig
from app.transport.session import SessionConfig
from tests.test_chain import _profile
from tests.test_e2e import answers
from tests.test_profile_mapping import _inside_urdf_limits

URDF_ROBOTS = ("shadow_hand", "allegro_hand", "leap_hand")
STARTUP_S = COLD_START_S  # a first start compiles the kernels and computes the bounds


@pytest.mark.parametrize("name", URDF_ROBOTS)
def test_mapper_commands_a_profile_robot_by_its_joint_names(human: HandModel, name: str) -> None:
    profile = _profile(name)
    names = profile.command_order
    postures = random_postures(human, 40, seed=21, margin=0.3)  # some outside the human range of motion
    with mapper_setup(robot=name) as (node, hub, glove, rec):
        prime(node, glove, rec, postures[0])
        primed = node.glove.stats().taken
        n0, m0 = rec.count(KEYS.robot_command), rec.count(KEYS.mapper_metrics)
        for seq in range(1, len(postures)):
            glove.send(postures[seq], seq)
            assert wait_until(lambda s=seq: rec.count(KEYS.robot_command) >= n0 + s, timeout=10), "no command"
        raw = [json.loads(p) for _, p in rec.raw(KEYS.robot_command)[n0:]]
        commands = rec.joints(KEYS.robot_command, n0, names)
        assert wait_until(lambda: sum(m.get("seq", 0) >= 1 for m in rec.objects(KEYS.mapper_metrics, m0)) >= 39)
        metrics = [m for m in rec.objects(KEYS.mapper_metrics, m0) if m.get("seq", 0) >= 1]

        # robot/state travels by the robot's names too: the human 20 are refused and counted
        state = JointSender(hub, KEYS.robot_state, names)
        human_state = JointSender(hub, KEYS.robot_state)
        state.send(np.zeros(len(names)), 0)
        human_state.send(np.zeros(20), 1)
        assert wait_until(lambda: node.robot_state.stats().received == 1 and node.robot_state.stats().rejected == 1)
        assert node.robot_state.stats().rejected_by_reason == {"wrong_length": 1}
    assert all(m["name"] == list(names) for m in raw)
    assert [c.seq for c in commands] == list(range(1, len(postures)))
    theta = np.stack([c.position for c in commands])
    assert theta.shape == (len(postures) - 1, len(names))
    assert not [bad for q in theta for bad in _inside_urdf_limits(profile, q)]
    offline = Mapper(human, profile, MapperConfig())
    for _ in range(primed):
        offline.step(postures[0])
    expected = np.stack([offline.step(p).theta_r for p in postures[1:]])
    assert np.array_equal(theta, expected)  # the node's command is the Mapper's result, bit for bit
    for m in metrics:
        assert m["robot_joints"] == list(names) and len(m["theta_h"]) == len(JOINT_NAMES)
        assert len(m["theta_r"]) == len(m["theta_mapped"]) == len(m["k"]) == len(names)


@pytest.mark.process
@pytest.mark.parametrize("name", URDF_ROBOTS)
def test_glove_mapper_and_mujoco_robot_processes_by_joint_name(tmp_path: Path, name: str) -> None:
    """The real command line: `handmap mapper --robot NAME`, `handmap robot --robot NAME` (the URDF in
    MuJoCo), a demo glove; every command names the robot's joints and the robot settles on the last."""
    profile = _profile(name)
    names = profile.command_order
    port = free_port()
    at_mapper = ["--connect", endpoint(port)]
    with (
        processes(tmp_path) as start,
        session(SessionConfig(connect=(endpoint(port),))) as observer,
        recording(observer, KEYS.robot_command, KEYS.robot_state) as rec,
    ):
        mapper = start("mapper", "mapper", "--robot", name, "--engaged", "--listen", endpoint(port))
        robot = start("robot", "robot", "--robot", name, *at_mapper)
        assert wait_until(lambda: answers(observer) and rec.count(KEYS.robot_state) > 10, timeout=STARTUP_S), (
            mapper.log() + robot.log()
        )
        glove = start("glove", "glove", *at_mapper, "--rate", "100", "--duration", "2")
        assert glove.wait(STARTUP_S) == 0, glove.log()
        last = int(re.search(r"last seq (\d+)", glove.log()).group(1))  # type: ignore[union-attr]
        assert wait_until(lambda: json.loads(rec.raw(KEYS.robot_command)[-1][1])["seq"] == last, timeout=20)
        commands = rec.joints(KEYS.robot_command, 0, names)  # every one decodes by the robot's names

        def settled() -> bool:
            s = rec.joints(KEYS.robot_state, rec.count(KEYS.robot_state) - 1, names)
            return s[-1].extra["command_seq"] == last and np.abs(s[-1].extra["tracking_error"]).max() < SETTLED

        assert wait_until(settled, timeout=20), rec.joints(KEYS.robot_state, rec.count(KEYS.robot_state) - 1, names)
        final = rec.joints(KEYS.robot_state, rec.count(KEYS.robot_state) - 1, names)[-1]
        assert mapper.stop() == 0 and robot.stop() == 0
    assert len(commands) > 50 and all(json.loads(p)["name"] == list(names) for _, p in rec.raw(KEYS.robot_command))
    assert not [bad for c in commands for bad in _inside_urdf_limits(profile, c.position)]
    assert np.array_equal(final.extra["target"], commands[-1].position)
    assert "Traceback" not in mapper.log() + robot.log()
